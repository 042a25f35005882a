"""Every command shown in README.md and docs/ (but the tutorial: tests/test_tutorial.py),
executed in order, in a copy of the project, after the demo, as a newcomer would.

A block with a line ``# tests: OPTIONS`` runs its commands with those options in place
of the ones shown (fewer samples); the docs say so where they show such a block.
``$`` lines are commands whose output follows: the lines before the safe region's
(which depend on the run) must be what the command prints now. Benchmarks are
measurements of minutes: for them the test checks that the script takes the options
shown. ``make`` and ``. .venv/bin/activate`` are shell set-up: the demo itself runs
first (``sbaes.demo``, with few samples). Every ```` ```python ```` block runs where it
stands, in a fresh namespace, with the copy as working directory (``python certified``:
tests/test_certified_region.py).
"""
from __future__ import annotations

import argparse
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from sbaes import demo
from sbaes.cli import build_parser, main
from sbaes.io.experiments import PROJECT_ROOT

pytestmark = pytest.mark.slow

FENCE = re.compile(r"^```([^\n]*)\n(.*?)^```", re.S | re.M)
INDENTED = re.compile(r"^    ((?:\$ )?(?:sbaes|\.venv/bin/python|python -m clingo) .*)$", re.M)
COMMAND = re.compile(r"^(?:\$ )?(?:sbaes|\.venv/bin/python|python -m clingo|make|echo|\.) ")
PLACEHOLDER = re.compile(r"SIMULATION|\[--|<\w+>|\.\.\.|\| describe")
DEMO = ["300", "--validation-samples", "50", "--workers", "2", "--points", "2000"]


def documents() -> list[Path]:
    docs = sorted(p for p in (PROJECT_ROOT / "docs").glob("*.md") if p.name != "tutorial.md")
    return [PROJECT_ROOT / "README.md", *docs]


def blocks(path: Path):
    """``(info, lines)`` of every fenced block and every indented command, in order."""
    text = path.read_text(encoding="utf-8")
    found = [(m.start(), m.group(1).split(), m.group(2).splitlines()) for m in FENCE.finditer(text)]
    fenced = [(m.start(), m.end()) for m in FENCE.finditer(text)]
    for m in INDENTED.finditer(text):
        if not any(a <= m.start() < b for a, b in fenced):
            found.append((m.start(), [], [m.group(1)]))
    return [(info, lines) for _, info, lines in sorted(found, key=lambda f: f[0])]


def _strip_comment(line: str) -> str:
    return re.sub(r"\s+#\s.*$", "", line).strip()


def reduce(argv: list[str], options: list[str]) -> list[str]:
    """``argv`` with each ``--option value`` of ``options`` replacing the shown one."""
    given = dict(zip(options[::2], options[1::2]))
    out, i = [], 0
    while i < len(argv):
        if argv[i] in given:
            i += 2
            continue
        out.append(argv[i])
        i += 1
    verb = _verbs()[out[1]]
    known = {s for a in verb._actions for s in a.option_strings}
    return out + [x for k, v in given.items() if k in known for x in (k, v)]


def commands():
    """``(document, argv-or-pipeline, shown output lines, reduced options)`` in order."""
    for path in documents():
        for info, lines in blocks(path):
            if info[:2] == ["lp", "file"]:
                yield path, ("file", info[2], "\n".join(lines) + "\n"), [], []
                continue
            if info[:1] == ["python"]:
                if len(info) == 1:          # ``python certified``: tests/test_certified_region.py
                    yield path, ("python", path.name, "\n".join(lines) + "\n"), [], []
                continue
            if info and info[0] not in ("sh", "console"):
                continue
            options: list[str] = []
            current = None
            for line in lines:
                if line.startswith("# tests:"):
                    options = line.split(":", 1)[1].split()
                    continue
                if COMMAND.match(line):
                    if current:
                        yield current
                    current = None
                    text = _strip_comment(line.removeprefix("$ "))
                    if PLACEHOLDER.search(text.split(" | python")[0]):
                        continue           # a synopsis, checked by test_synopsis_*
                    current = (path, text, [], options)
                elif current is not None and current[1] and line.strip():
                    current[2].append(line)
            if current:
                yield current


def _check_bench(command: str) -> None:
    argv = shlex.split(command)[1:]
    script = PROJECT_ROOT / argv[0]
    assert script.exists(), command
    helptext = subprocess.run([sys.executable, str(script), "--help"], capture_output=True,
                              text=True, timeout=120, cwd=PROJECT_ROOT).stdout
    for option in (a for a in argv[1:] if a.startswith("--")):
        assert option in helptext, f"{command}: {option} not among the script's options"


def _run_sbaes(argv: list[str], capsys) -> tuple[int, str, str]:
    code = main(argv)
    return code, *capsys.readouterr()


EXTRAS = ("unified_planning", "matplotlib", "ray")     # a block needing an extra not installed
EXPECTED = {"run": (0, 1), "learn": (0, 1), "predict": (0, 1), "diagnose": (0, 1),
            "validate": (0, 1)}


def test_every_command_in_the_docs_runs(project_copy, monkeypatch, capsys):
    for folder in ("bench", "sbaes"):
        (project_copy / folder).symlink_to(PROJECT_ROOT / folder)
    monkeypatch.chdir(project_copy)
    # The demo's default seed is fixed, so its outcome is too: 300 releases per size give
    # 2 bins per parameter, no cell reaches 0.9, the region is empty and fails (exit 1).
    assert demo.run(DEMO) == 1
    out, err = capsys.readouterr()
    assert "The whole pipeline on die_on_table, 300 releases per size:" in out
    assert "die_on_table: the safe region over (x, y) is empty" in out
    assert "sbaes: validation FAILED for the intersection" in err and "--samples 450" in err
    assert "Results: runs/die_on_table/ (safe_region.json, report.md" in out
    assert "grows this run to 60000 per size" in out.splitlines()[-1]
    ran, last_code = [], None
    for path, command, shown, options in commands():
        where = f"{path.name}: {command}"
        if isinstance(command, tuple) and command[0] == "python":
            _run_python(command[2], f"{command[1]}: the Python block at '{command[2].splitlines()[0]}'",
                        capsys)
            ran.append(command)
            continue
        if isinstance(command, tuple):
            (project_copy / command[1]).write_text(command[2])
            continue
        if command.startswith(("make ", ". .venv")):
            continue
        if command.startswith("echo $?"):
            assert shown and int(shown[0]) == last_code, where
            continue
        if command.startswith(".venv/bin/python bench/"):
            _check_bench(command)
            ran.append(command)
            continue
        if command.startswith("python -m clingo"):
            argv = shlex.split(command)[3:]
            proc = subprocess.run([sys.executable, "-m", "clingo", *argv], capture_output=True,
                                  text=True, timeout=120)
            assert proc.returncode in (0, 10, 20, 30), (where, proc.stderr)
            assert "SATISFIABLE" in proc.stdout, (where, proc.stdout)
            assert "error" not in proc.stderr.lower() and "could not" not in proc.stderr, (where, proc.stderr)
            ran.append(command)
            continue
        sbaes_part, _, pipe = command.partition(" | ")
        argv = shlex.split(sbaes_part.replace(" DIR", " runs/doc_dir"))
        assert argv[0] == "sbaes", where
        argv = reduce(argv, options) if options else argv
        assert argv[1] not in ("run", "learn") or "--validation-samples" in argv, \
            f"{where}: 2000 validation releases per region are too many for a test; add a '# tests:' line"
        for option, cap in (("--samples", 2000), ("--validation-samples", 500)):
            if option in argv:
                assert int(argv[argv.index(option) + 1]) <= cap, \
                    f"{where}: too big for a test; give its block a '# tests:' line"
        last_code, out, err = _run_sbaes(argv[1:], capsys)
        assert last_code in EXPECTED.get(argv[1], (0,)), (where, out, err)
        if pipe:
            proc = subprocess.run(shlex.split(pipe.replace("python", sys.executable, 1)),
                                  input=out, capture_output=True, text=True, timeout=60)
            assert proc.returncode == 0, (where, proc.stderr)
        elif shown and not options:
            _same_until_the_region(out, shown, where)
        ran.append(command)
    assert len(ran) >= 20
    assert {c[1] for c in ran if isinstance(c, tuple)} >= {"learning.md", "sampling.md", "planning.md"}


def _run_python(code: str, where: str, capsys) -> None:
    """A Python block of the docs, run as a reader would paste it (fresh namespace, the
    copy as the working directory)."""
    if '"enhsp"' in code and shutil.which("java") is None:
        return                       # as tests/test_export_planning.py: ENHSP needs Java
    try:
        exec(compile(code, where, "exec"), {"__name__": "__docs__"})
    except ModuleNotFoundError as exc:
        if exc.name not in EXTRAS:
            raise AssertionError(f"{where} fails: {exc}") from exc
    except Exception as exc:  # noqa: BLE001 - the block's own failure, shown with its place
        raise AssertionError(f"{where} fails: {type(exc).__name__}: {exc}") from exc
    capsys.readouterr()


def _same_until_the_region(out: str, shown: list[str], where: str) -> None:
    lines = out.splitlines()
    for i, want in enumerate(shown):
        if "safe region (" in want or i >= len(lines):
            break
        assert lines[i] == want, f"{where}\nline {i}: printed {lines[i]!r}\n      shown   {want!r}"


def _verbs():
    action = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    return action.choices


def test_synopsis_in_the_readme_names_every_option_of_every_verb():
    text = (PROJECT_ROOT / "README.md").read_text()
    block = next(lines for info, lines in blocks(PROJECT_ROOT / "README.md")
                 if any(line.startswith("sbaes describe SIMULATION") for line in lines))
    entries, current = {}, None
    for line in block:
        m = re.match(r"sbaes (\w+)\s", line)
        if m:
            current = m.group(1)
        if current:
            entries[current] = entries.get(current, "") + " " + line.split("# ")[0]
    assert set(entries) == set(_verbs()), text[:0]
    for name, parser in _verbs().items():
        for action in parser._actions:
            longs = [s for s in action.option_strings if s.startswith("--") and s != "--help"]
            if longs and longs[0] != "--out":
                assert longs[0] in entries[name], f"README synopsis of {name} lacks {longs[0]}"


def test_cli_md_headings_name_only_options_the_verbs_have():
    text = (PROJECT_ROOT / "docs" / "cli.md").read_text()
    for heading in re.findall(r"^### `sbaes (\w+) ([^`]*)`", text, re.M):
        name, rest = heading
        known = {s for a in _verbs()[name]._actions for s in a.option_strings}
        for option in re.findall(r"--[a-z][a-z-]*", rest):
            assert option in known, f"docs/cli.md: sbaes {name} has no {option}"
