"""The layers of docs/architecture.md hold: every import of every sbaes module (top-level
and inside functions) points to a lower layer, never up or sideways, and no two
packages import each other, directly or through others."""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1] / "sbaes"

# Lowest first.  A package may import only packages of lower layers; packages of one layer
# never import each other (sim and logic read the value objects only, never io; learn never
# touches sim or logic; the labeller, which runs both, sits above them).
LAYERS = (
    ("errors", "units"),
    ("model", "textfile"),
    ("io", "sim", "logic"),
    ("sampling", "learn", "planning", "witness"),
    ("labeller",),
    ("stages",),
    ("diagnosis", "figures"),
    ("cli",),
    ("demo", "__main__"),
)
LAYER = {package: level for level, packages in enumerate(LAYERS) for package in packages}

def module_name(path: Path, root: Path = ROOT) -> str:
    parts = path.relative_to(root.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def package_of(module: str) -> str:
    """``sbaes.io.files`` -> ``io``; ``sbaes.units`` -> ``units``; ``sbaes`` -> ``''``."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def imported(path: Path, root: Path = ROOT) -> set[str]:
    """The sbaes modules ``path`` imports anywhere in it (relative imports resolved)."""
    module = module_name(path, root)
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
        if isinstance(node, ast.Import):
            out.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[:len(package.split(".")) - (node.level - 1)]
                source = ".".join(base + ([node.module] if node.module else []))
            else:
                source = node.module or ""
            if source == "sbaes":          # from sbaes import stages: the names are modules
                out.update(f"sbaes.{alias.name}" for alias in node.names)
            else:
                out.add(source)
    return {m for m in out if m == "sbaes" or m.startswith("sbaes.")}


def edges() -> dict[tuple[str, str], list[str]]:
    """``(importing package, imported package)`` -> the modules that import so."""
    found: dict[tuple[str, str], list[str]] = {}
    for path in sorted(ROOT.rglob("*.py")):
        source = module_name(path)
        for target in imported(path):
            a, b = package_of(source), package_of(target)
            if a and b and a != b:
                found.setdefault((a, b), []).append(f"{source} -> {target}")
    return found


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """One cycle through each strongly connected group of more than one package."""
    index, low, stack, on_stack, groups = {}, {}, [], set(), []

    def visit(node: str) -> None:      # Tarjan's algorithm; a few dozen packages
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for nxt in sorted(graph.get(node, ())):
            if nxt not in index:
                visit(nxt)
                low[node] = min(low[node], low[nxt])
            elif nxt in on_stack:
                low[node] = min(low[node], index[nxt])
        if low[node] == index[node]:
            group = []
            while True:
                member = stack.pop()
                on_stack.discard(member)
                group.append(member)
                if member == node:
                    break
            if len(group) > 1:
                groups.append(sorted(group))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return groups


def test_every_package_has_a_layer():
    packages = {package_of(module_name(p)) for p in ROOT.rglob("*.py")} - {""}
    assert sorted(packages - set(LAYER)) == [], "place the new package in LAYERS and the docs"
    assert sorted(set(LAYER) - packages) == [], "a layer names a package that is gone"


def test_imports_point_to_lower_layers_only():
    wrong = []
    for (a, b), sites in sorted(edges().items()):
        if sites and LAYER.get(b, -1) >= LAYER.get(a, -1):
            wrong.append(f"{a} (layer {LAYER.get(a)}) imports {b} (layer {LAYER.get(b)}): "
                         f"{'; '.join(sites)}")
    assert wrong == []


def test_no_import_cycle_between_packages():
    graph: dict[str, set[str]] = {}
    for a, b in edges():
        graph.setdefault(a, set()).add(b)
    assert cycles(graph) == []


@pytest.mark.parametrize("source, expected", [
    ("import sbaes.sim.engine\n", {"sbaes.sim.engine"}),
    ("def f():\n    from sbaes.logic.solver import solve\n", {"sbaes.logic.solver"}),
    ("from sbaes import stages, io\n", {"sbaes.stages", "sbaes.io"}),
    ("from .files import plain\n", {"sbaes.io.files"}),
    ("from ..model import Setup\n", {"sbaes.model"}),
    ("import numpy\nfrom pathlib import Path\n", set()),
])
def test_imports_are_found_wherever_they_are_written(tmp_path, source, expected):
    path = tmp_path / "sbaes" / "io" / "reader.py"
    path.parent.mkdir(parents=True)
    path.write_text(source)
    assert imported(path, tmp_path / "sbaes") == expected


def test_a_cycle_is_found():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert cycles({"a": {"b"}, "b": set()}) == []
