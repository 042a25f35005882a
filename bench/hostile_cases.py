"""Fresh hostile cases against the command line (issue 21, "Done when").

Every case builds its own workspace (a copy of domain/, operators/ and simulations/,
a run directory made from one small honest run, and a sentinel ``outside/``
directory that links point into), applies one mutation, runs the relevant verbs as
``python -m sbaes ...`` subprocesses with a 30 s timeout and records

- the exit code of each command and whether stderr holds a ``Traceback``;
- whether a command hung (timeout);
- whether anything under the workspace but outside the run directory was created,
  changed or deleted (the sentinel included: lstat listing, sizes, mtimes);
- for tampered safe_region.json documents, whether ``CertifiedRegion.load`` (in a
  subprocess) or ``sbaes export`` produced a certificate different from the honest
  document's (a refusal, exit 2 / ``SbaesError``, is what should happen).  The
  certificate is ``contains()`` and ``lower_bound()`` on 3,000 fixed probes at each
  size, whether ``draw()``'s poses lie in the honest region, and the set of facts in
  ``safe_region.lp``.

The honest document comes from one small real run (``sbaes run die_on_table
--samples 300 --threshold 0.5``, about 15 s), whose region is not empty; a second,
``label --samples 5``, gives the sample store the manifest cases corrupt.  Only the
base runs the chosen cases need are made.

A case is "as expected" when every command exits 2 (a refusal), or for the cases
marked benign exits 0 or 1 with an unchanged certificate; the list after the table
names every case that was not, with its last line of stderr.  Exit status 1 if any
case had a traceback, a hang, a write outside or a changed certificate.

Families (issue 21's sections): 1 the example against its operator, description.lp,
scenes, :release lists, time-step tiers; 2 tampered safe_region.json; 3 physics input
out of range, corrupt sample manifests; 4 links leaving the run directory; 6 small
CLI values.

    python bench/hostile_cases.py                    # every case, a table
    python bench/hostile_cases.py --families 2 --limit 10 --json
"""
from __future__ import annotations

import argparse
import concurrent.futures as futures
import json
import os
import re
import shutil
import stat
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

ROOT = Path(__file__).resolve().parents[1]
PYTHON = sys.executable
TIMEOUT = 30.0
SIM = "die_on_table"
FAMILIES = (1, 2, 3, 4, 6)


# ------------------------------------------------------------------ running sbaes

def _env() -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    env.setdefault("MPLBACKEND", "Agg")
    return env


def run_cmd(argv: list[str], cwd: Path, timeout: float = TIMEOUT) -> dict:
    """One subprocess; ``argv`` after ``python``."""
    start = time.monotonic()
    try:
        proc = subprocess.run([PYTHON, *argv], cwd=cwd, env=_env(), capture_output=True,
                              text=True, timeout=timeout, stdin=subprocess.DEVNULL)
        rc, out, err, hung = proc.returncode, proc.stdout, proc.stderr, False
    except subprocess.TimeoutExpired as e:
        rc, hung = None, True
        out = (e.stdout or b"").decode(errors="replace") if isinstance(e.stdout, bytes) else (e.stdout or "")
        err = (e.stderr or b"").decode(errors="replace") if isinstance(e.stderr, bytes) else (e.stderr or "")
    return {"argv": argv, "rc": rc, "hung": hung, "traceback": "Traceback" in err,
            "stderr_lines": len([l for l in err.splitlines() if l.strip()]),
            "stderr": err[-600:], "seconds": round(time.monotonic() - start, 2), "stdout": out}


def sbaes(*args: str) -> list[str]:
    return ["-m", "sbaes", *args]


# The certificate of a safe_region.json as the Python API gives it: fixed probes held
# against contains() and lower_bound() at each size, and draw(); printed as a digest.
CERT_SNIPPET = r"""
import hashlib, json, sys
import numpy as np
from sbaes.errors import SbaesError, SbaesValueError
from sbaes.planning.certified import CertifiedRegion
try:
    honest = CertifiedRegion.load(sys.argv[2])
    region = CertifiedRegion.load(sys.argv[1])
    rng = np.random.default_rng(7)
    lo = np.array([-0.5, -0.5, 0.73, -3.2, -3.2, -3.2]); hi = np.array([0.5, 0.5, 1.1, 3.2, 3.2, 3.2])
    probes = lo + rng.random((3000, 6)) * (hi - lo)
    h = hashlib.sha256()
    for size in ("small", "middle", "large"):
        h.update(np.asarray(region.contains(probes, size)).tobytes())
        h.update(np.round(np.asarray(region.lower_bound(probes, size), dtype=float), 9).tobytes())
        try:   # the draws themselves vary with the boxes' split: held against the honest region
            h.update(bytes([bool(honest.contains(region.draw(size, 256, seed=3), size).all())]))
        except SbaesValueError as e:
            h.update(b"draw refused")
    print(json.dumps({"loaded": True, "digest": h.hexdigest(), "inside": int(np.asarray(region.contains(probes, "middle")).sum())}))
except SbaesError as e:   # InputError or SbaesValueError: a refusal
    print(json.dumps({"loaded": False, "refused": True, "error": str(e)[:300]}))
"""


def certificate(path: Path, cwd: Path, honest: Path) -> dict:
    r = run_cmd(["-c", CERT_SNIPPET, str(path), str(honest)], cwd)
    try:
        out = json.loads(r["stdout"].strip().splitlines()[-1])
    except (ValueError, IndexError):
        out = {"loaded": False, "refused": False}
    out.update({k: r[k] for k in ("rc", "hung", "traceback", "stderr")})
    return out


def lp_body(path: Path) -> str:
    """safe_region.lp's facts as a sorted set, without comments (they name paths)."""
    return "\n".join(sorted({l for l in path.read_text().splitlines()
                              if l.strip() and not l.lstrip().startswith("%")}))


# ------------------------------------------------------------------ the base runs

@dataclass
class Base:
    dir: Path
    store: Path          # a run directory holding a tiny labelled store (5 per size)
    real: Path           # a complete run with a non-empty region (threshold 0.5)
    honest_cert: dict = field(default_factory=dict)
    honest_lp: str = ""


def build_base(base_dir: Path, need: set[str]) -> Base:
    """The runs the chosen cases copy: ``store`` (label 5 per size) and ``real`` (a run
    whose region is not empty, threshold 0.5); only those in ``need`` are made."""
    project = base_dir / "project"
    for folder in ("domain", "operators", "simulations"):
        shutil.copytree(ROOT / folder, project / folder)
    store, real = base_dir / "store", base_dir / "real"
    steps = []
    if "store" in need:
        steps.append(sbaes("label", SIM, "--samples", "5", "--workers", "1", "--run", str(store)))
    if "real" in need:
        steps.append(sbaes("run", SIM, "--samples", "300", "--validation-samples", "50",
                           "--workers", "2", "--points", "300", "--threshold", "0.5",
                           "--run", str(real)))
    for argv in steps:
        r = run_cmd(argv, project, timeout=300)
        if r["rc"] not in (0, 1):
            raise SystemExit(f"base run failed: {argv}: {r['stderr']}")
    b = Base(base_dir, store, real)
    if "real" in need:
        doc = json.loads((real / "safe_region.json").read_text())
        if not doc["regions"]["all"]["boxes"]:
            raise SystemExit("base run learned an empty region; the certificate cases need one")
        b.honest_cert = certificate(real / "safe_region.json", project, real / "safe_region.json")
        b.honest_lp = lp_body(real / "safe_region.lp")
        if not b.honest_cert.get("loaded"):
            raise SystemExit(f"the honest document does not load: {b.honest_cert}")
    return b


# ------------------------------------------------------------------ workspaces

@dataclass
class Workspace:
    root: Path
    project: Path
    run: Path
    outside: Path
    base: Base

    def sim(self, name: str = SIM) -> Path:
        return self.project / "simulations" / f"{name}.yaml"

    def doc(self) -> dict:
        return json.loads((self.run / "safe_region.json").read_text())

    def write_doc(self, doc: dict | str) -> None:
        path = self.run / "safe_region.json"
        path.write_text(doc if isinstance(doc, str) else json.dumps(doc, indent=2))


def make_workspace(root: Path, base: Base, run_from: str | None) -> Workspace:
    project = root / "project"
    for folder in ("domain", "operators", "simulations"):
        shutil.copytree(ROOT / folder, project / folder)
    run = project / "run"
    if run_from == "store":
        shutil.copytree(base.store, run, symlinks=True)
    elif run_from == "real":
        shutil.copytree(base.real, run, symlinks=True)
    outside = root / "outside"
    (outside / "dir").mkdir(parents=True)
    (outside / "keep.txt").write_text("sentinel\n")
    (outside / "dir" / "keep.txt").write_text("sentinel\n")
    return Workspace(root, project, run, outside, base)


def snapshot(root: Path, exclude: Path) -> dict:
    """lstat of everything under ``root`` except ``exclude`` (the run directory)."""
    seen = {}
    for dirpath, dirnames, filenames in os.walk(root, followlinks=False):
        d = Path(dirpath)
        if d == exclude or exclude in d.parents:
            dirnames[:] = []
            continue
        for name in dirnames + filenames:
            p = d / name
            if p == exclude:
                continue
            try:
                st = p.lstat()
            except FileNotFoundError:
                continue
            kind = "l" if stat.S_ISLNK(st.st_mode) else "d" if stat.S_ISDIR(st.st_mode) else "f"
            seen[str(p.relative_to(root))] = (kind, st.st_size if kind != "d" else 0,
                                              st.st_mtime_ns if kind == "f" else 0,
                                              os.readlink(p) if kind == "l" else "")
    return seen


# ------------------------------------------------------------------ cases

@dataclass
class Case:
    family: int
    name: str
    setup: Callable[[Workspace], None]
    commands: Callable[[Workspace], list[list[str]]]
    expect: str = "refuse"        # refuse: every command exits 2; first: the first does
    #                               (a later one may repair); ok: none exits 2; any
    run_from: str | None = None   # None, "store" or "real"
    cert: bool = False            # a tampered region document: compare certificates
    api_may_load: bool = False    # only the run can tell (another object, a link out of it)
    compare_lp: bool = True       # the same region in other boxes exports other facts


def edit(path: Path, old: str, new: str) -> None:
    text = path.read_text()
    if old not in text:
        raise AssertionError(f"{old!r} not in {path}")
    path.write_text(text.replace(old, new, 1))


def append(path: Path, text: str) -> None:
    path.write_text(path.read_text() + text)


def run_args(ws: Workspace) -> list[str]:
    return ["--run", str(ws.run)]


CASES: list[Case] = []


def case(family, name, setup, commands, **kw):
    CASES.append(Case(family, name, setup, commands, **kw))


def describe(ws):
    return [sbaes("describe", SIM, *run_args(ws))]


def describe_limits(ws):
    return [sbaes("describe", SIM, *run_args(ws)), sbaes("limits", SIM, *run_args(ws))]


def label5(ws):
    return [sbaes("label", SIM, "--samples", "5", "--workers", "1", *run_args(ws))]


def nothing(ws):
    pass


# ---- family 1: the example against its operator, derived files, scenes, operators, tiers

def _release(**kw):
    def setup(ws):
        text = ws.sim().read_text()
        m = re.search(r"release: \{[^}]*\}", text)
        pose = {"x": 0.0, "y": 0.0, "z": 0.755, "roll": 0.0, "pitch": 0.0, "yaw": 0.0, **kw}
        ws.sim().write_text(text.replace(m.group(0), "release: {" + ", ".join(
            f"{k}: {v}" for k, v in pose.items()) + "}"))
    return setup


for name, kw in [("example released under the table top", {"z": 0.5}),
                 ("example released beside the table", {"x": 0.6}),
                 ("example released far off the table", {"x": 3.0, "y": -2.0}),
                 ("example released inside the table", {"z": 0.73}),
                 ("example released below the floor", {"z": -0.2})]:
    case(1, name, _release(**kw), describe_limits)
case(1, "example released upside down (still on the table)",
     _release(roll=3.14159), describe_limits, expect="ok")

for name, scene in [("scene lists the table twice", "[table, table]"),
                    ("scene lists the table three times", "[table, table, table]"),
                    ("scene names an unknown body", "[table, trampoline]"),
                    ("scene is a string", "table"),
                    ("scene with an upper-case name", "[Table]"),
                    ("scene with a path as a name", "[../table]")]:
    case(1, name, lambda ws, s=scene: edit(ws.sim(), "scene: [table]", f"scene: {s}"), describe)


def _operator(old, new):
    return lambda ws: edit(ws.project / "operators" / "release_on.pddl", old, new)


for name, rel in [("operator :release ()", "()"),
                  ("operator :release (x x x)", "(x x x)"),
                  ("operator :release without yaw", "(x y z roll pitch)"),
                  ("operator :release with a seventh parameter", "(x y z roll pitch yaw w)"),
                  ("operator :release naming x twice", "(x y z roll pitch x)"),
                  ("operator :release in upper case", "(X Y Z ROLL PITCH YAW)"),
                  ("operator :release not a list", "x")]:
    case(1, name, _operator(":release (x y z roll pitch yaw)", f":release {rel}"), describe,
         expect="ok" if rel.isupper() else "refuse")   # PDDL names are case-insensitive
case(1, "operator :release in another order (benign)",
     _operator(":release (x y z roll pitch yaw)", ":release (yaw pitch roll z y x)"),
     describe, expect="ok")
case(1, "operator effect that the example cannot meet",
     _operator("(on ?o ?s) (at_rest ?o)", "(on ?o ?s) (at_rest ?o) (held ?o)"), describe)
case(1, "operator precondition the example breaks",
     _operator("(and (held ?o) (above ?o ?s))", "(and (held ?o) (on ?o ?s))"), describe)


TIERS = ("    - {up_to_extent: 0.0075, step: 0.00025}   # 5 mm die\n"
         "    - {up_to_extent: 0.0125, step: 0.0005}    # 10 mm die\n"
         "    - {up_to_extent: .inf, step: 0.001}       # 15 mm die, pencil, crisp can\n")


def _tiers(new):
    return lambda ws: edit(ws.project / "domain" / "physics.yaml", TIERS, new)


for name, new in [("time-step tiers stop at 5 mm",
                   "    - {up_to_extent: 0.0075, step: 0.00025}\n"),
                  ("time-step tiers stop at 12.5 mm",
                   "    - {up_to_extent: 0.0075, step: 0.00025}\n    - {up_to_extent: 0.0125, step: 0.0005}\n"),
                  ("time-step tiers out of order",
                   "    - {up_to_extent: .inf, step: 0.001}\n    - {up_to_extent: 0.0075, step: 0.00025}\n"),
                  ("time-step tier with a negative step",
                   "    - {up_to_extent: .inf, step: -0.001}\n"),
                  ("time-step tier with a string step",
                   "    - {up_to_extent: .inf, step: fast}\n"),
                  ("time-step tiers empty", "    []\n")]:
    case(1, name, _tiers(new), describe)


def _describe_then(mutate):
    def setup(ws):
        r = run_cmd(sbaes("describe", SIM, *run_args(ws)), ws.project)
        assert r["rc"] == 0, r["stderr"]
        mutate(ws.run / "description.lp")
    return setup


for name, mutate in [("description.lp with end(on_floor(die)) appended",
                      lambda p: append(p, "end(on_floor(die)).\n")),
                     ("description.lp with a start atom appended",
                      lambda p: append(p, "start(on_floor(die)).\n")),
                     ("description.lp with its last line removed",
                      lambda p: p.write_text("\n".join(p.read_text().splitlines()[:-1]) + "\n")),
                     ("description.lp emptied", lambda p: p.write_text("")),
                     ("description.lp with a clingo rule appended",
                      lambda p: append(p, "end(X) :- start(X).\n"))]:
    case(1, name, _describe_then(mutate),
         lambda ws: [sbaes("limits", SIM, *run_args(ws)),
                     sbaes("label", SIM, "--samples", "5", "--workers", "1", *run_args(ws))])
case(1, "description.lp deleted (derived again)",
     _describe_then(lambda p: p.unlink()),
     lambda ws: [sbaes("limits", SIM, *run_args(ws))], expect="ok")


# ---- family 2: tampered safe_region.json

def _doc(mutate):
    def setup(ws):
        d = ws.doc()
        out = mutate(d)
        ws.write_doc(d if out is None else out)
    return setup


def doc_commands(ws):
    return [sbaes("export", SIM, *run_args(ws))]


def doc_predict(ws):
    return [sbaes("export", SIM, *run_args(ws)),
            sbaes("predict", SIM, "--release", "x=0,y=0.1,z=0.8", *run_args(ws))]


def tampered(name, mutate, expect="refuse", commands=doc_commands, **kw):
    case(2, name, _doc(mutate), commands, expect=expect, run_from="real", cert=True, **kw)


def _set(path, value):
    def mutate(d):
        node = d
        for k in path[:-1]:
            node = node[k]
        node[path[-1]] = value
    return mutate


def _del(path):
    def mutate(d):
        node = d
        for k in path[:-1]:
            node = node[k]
        del node[path[-1]]
    return mutate


# the intersection larger than the sizes' regions
tampered("all widened to the whole y range", _set(["regions", "all", "boxes", 0, "y"], [-0.4, 0.4]))
tampered("all widened a little (y from -0.01)", _set(["regions", "all", "boxes", 0, "y"], [-0.01, 0.4]))
tampered("all given a second box below y=0",
         lambda d: d["regions"]["all"]["boxes"].append({"x": [-0.4, 0.4], "y": [-0.4, -0.1]}))
tampered("all over no dims (everything)", _set(["regions", "all"], {"dims": [], "boxes": [{}]}))
def _widen_both(d):
    d["regions"]["all"]["boxes"][0]["y"] = [-0.4, 0.4]
    d["regions"]["middle"]["boxes"][0]["y"] = [-0.4, 0.4]


tampered("middle region widened to match a wider all", _widen_both)
tampered("all box reversed interval", _set(["regions", "all", "boxes", 0, "y"], [0.4, 0.0]))
tampered("all box beyond the limits", _set(["regions", "all", "boxes", 0, "y"], [0.0, 0.9]))
tampered("all box with a NaN bound", lambda d: _nan_box(d))
tampered("all box with a string bound", _set(["regions", "all", "boxes", 0, "y"], ["0", 0.4]))
tampered("all box naming an undeclared dim",
         _set(["regions", "all", "boxes", 0, "z"], [0.0, 0.1]))
tampered("all dims with an unknown parameter", _set(["regions", "all", "dims"], ["y", "w"]))
tampered("all dims with y twice", _set(["regions", "all", "dims"], ["y", "y"]))
tampered("all region missing", _del(["regions", "all"]))
tampered("middle region missing", _del(["regions", "middle"]))
tampered("an extra size region", _set(["regions", "huge"], {"dims": ["y"], "boxes": []}))


def _nan_box(d):
    d["regions"]["all"]["boxes"][0]["y"] = [float("nan"), 0.4]
    return json.dumps(d, indent=2)


def _text(mutate):
    return lambda d: mutate(json.dumps(d, indent=2))


# duplicate and unknown keys
tampered("threshold given twice", _text(lambda t: t.replace('"threshold": 0.5,', '"threshold": 0.5,\n  "threshold": 0.2,', 1)))
tampered("object given twice", _text(lambda t: t.replace('"object": "die",', '"object": "die",\n  "object": "pencil",', 1)))
tampered("a box bound given twice", lambda d: json.dumps(d, indent=2).replace(
    '"all": {\n      "dims": [\n        "x",\n        "y"\n      ],\n      "boxes": [\n        {\n',
    '"all": {\n      "dims": [\n        "x",\n        "y"\n      ],\n      "boxes": [\n        {\n          "y": [-0.4, 0.4],\n', 1))
tampered("regions given twice", _text(lambda t: t.replace('"regions": {', '"regions": {},\n  "regions": {', 1)))
tampered("unknown top-level key", _set(["certified_by"], "someone"))
tampered("unknown key in a region", _set(["regions", "all", "trust"], True))
tampered("unknown key in the frame", _set(["frame", "tilt"], 0.1))
tampered("unknown key in validation", _set(["validation", "all", "pased"], True))
tampered("misspelt top-level key (treshold)", lambda d: {("treshold" if k == "threshold" else k): v for k, v in d.items()})

# validation numbers
for name, value in [("success rate 5", 5), ("success rate -0.1", -0.1),
                    ("success rate a string", "0.97"), ("success rate true", True),
                    ("success rate infinity", float("inf"))]:
    tampered(f"validation {name}", _set(["validation", "all", "success_rate"], value))
for name, value in [("n negative", -3), ("n fractional", 12.5), ("n a string", "300"),
                    ("n 10^30", 10 ** 30)]:
    tampered(f"validation {name}", _set(["validation", "all", "n"], value))
tampered("validation wilson95 above 1", _set(["validation", "all", "wilson95"], [0.9, 1.7]))
tampered("validation wilson95 one number", _set(["validation", "all", "wilson95"], [0.9]))
tampered("validation passed a string", _set(["validation", "all", "passed"], "yes"))
tampered("validation passed flipped to true without the numbers",
         _set(["validation", "all", "passed"], True))
tampered("threshold 1.5", _set(["threshold"], 1.5))
tampered("threshold 0", _set(["threshold"], 0))
tampered("threshold a string", _set(["threshold"], "0.5"))

# the frame
tampered("frame origin raised 0.3 m", _set(["frame", "origin"], [0.0, 0.0, 1.04]), commands=doc_predict)
tampered("frame origin lowered under the table top", _set(["frame", "origin"], [0.0, 0.0, 0.3]))
tampered("frame said world", _set(["frame"], {"name": "world"}))
tampered("frame height centre instead of clearance", _set(["frame", "height"], "centre"))
tampered("scene.release.frame origin moved", _set(["scene", "release", "frame", "origin"], [0.2, 0.0, 0.1]),
         commands=doc_predict)
def _both_frames(d):
    d["frame"]["origin"] = [0.0, 0.0, 0.2]
    d["scene"]["release"]["frame"]["origin"] = [0.0, 0.0, 0.2]


tampered("both frames moved together", _both_frames, commands=doc_predict)
tampered("frame origin NaN-like string", _set(["frame", "origin"], [0.0, 0.0, "NaN"]))

# many boxes
def _boxes(n, inside=True):
    def mutate(d):
        step = 0.4 / n
        boxes = [{"x": [-0.4, 0.4], "y": [i * step, (i + 1) * step]} for i in range(n)]
        for size in ("all",):
            d["regions"][size]["boxes"] = boxes
    return mutate


tampered("all split into 10,001 boxes", _boxes(10_001))
tampered("all split into 200,000 boxes", _boxes(200_000))
tampered("all split into 2,000 boxes (benign, same region)", _boxes(2_000), expect="ok",
         compare_lp=False)

# wrong object / operator / target / experiment / format
for key, value in [("object", "pencil"), ("operator", "drop_into"), ("target", "box"),
                   ("target", "floor"), ("experiment", "pencil_into_box"),
                   ("object", "../die"), ("format", "sbaes.safe_region/99")]:
    tampered(f"{key} set to {value!r}", _set([key], value),
             api_may_load=key in ("object", "operator", "target", "experiment"))
# benign: the parameters are named, their order in the list means nothing
tampered("parameters listed in another order (benign)",
         _set(["parameters"], ["x", "y", "z", "yaw", "pitch", "roll"]), expect="ok")
tampered("limits of y widened to +-4 m", _set(["limits", "y"], [-4.0, 4.0]))
tampered("limits of z (free in the region) widened to 3 m", _set(["limits", "z"], [0.0, 3.0]))
tampered("limits of x narrowed", _set(["limits", "x"], [-0.1, 0.1]))
tampered("scene uncertainty of 100,000 m/s", _set(["scene", "uncertainty"], {"linear_velocity": 100000.0}),
         commands=lambda ws: [sbaes("diagnose", SIM, "--release", "x=0,y=0.1,z=0.8", "--trials", "5", *run_args(ws))])


# not a regular file / not JSON
def _file(kind):
    def setup(ws):
        p = ws.run / "safe_region.json"
        text = p.read_text()
        p.unlink()
        if kind == "fifo":
            os.mkfifo(p)
        elif kind == "zero":
            p.symlink_to("/dev/zero")
        elif kind == "urandom":
            p.symlink_to("/dev/urandom")
        elif kind == "dir":
            p.mkdir()
        elif kind == "truncated":
            p.write_text(text[: len(text) // 2])
        elif kind == "empty":
            p.write_text("")
        elif kind == "utf16":
            p.write_bytes(text.encode("utf-16"))
        elif kind == "nul":
            p.write_bytes(text.encode()[:100] + b"\0" + text.encode()[100:])
        elif kind == "array":
            p.write_text("[" + text + "]")
        elif kind == "outside link":
            (ws.outside / "safe_region.json").write_text(text)
            p.symlink_to(ws.outside / "safe_region.json")
        elif kind == "compact":      # benign: same document, no whitespace
            p.write_text(json.dumps(json.loads(text), separators=(",", ":")))
        elif kind == "reordered":    # benign: keys in reverse order
            d = json.loads(text)
            p.write_text(json.dumps(dict(reversed(list(d.items()))), indent=1))
    return setup


for kind, expect in [("fifo", "refuse"), ("zero", "refuse"), ("urandom", "refuse"),
                     ("dir", "refuse"), ("truncated", "refuse"), ("empty", "refuse"),
                     ("utf16", "refuse"), ("nul", "refuse"), ("array", "refuse"),
                     ("outside link", "refuse"), ("compact", "ok"), ("reordered", "ok")]:
    case(2, f"safe_region.json {kind}", _file(kind), doc_commands, expect=expect,
         run_from="real", cert=True, api_may_load=kind == "outside link")


# ---- family 3: physics input out of range, corrupt manifests

def _uncertainty(text):
    return lambda ws: append(ws.sim(), "uncertainty:\n" + text)


for name, text in [("release velocity 100,000 m/s", "  linear_velocity: 100000.0\n"),
                   ("release velocity 11 m/s", "  linear_velocity: 11.0\n"),
                   ("placing error 1,000 m", "  position: 1000.0\n"),
                   ("placing error 0.6 m", "  position: 0.6\n"),
                   ("angular velocity 1e4 rad/s", "  angular_velocity: 10000\n"),
                   ("orientation error 10 rad", "  orientation: 10\n"),
                   ("friction -20 relative", "  object_friction: [-20, 0]\n"),
                   ("restitution offset 3", "  target_restitution: 3\n"),
                   ("density NaN", "  object_density: .nan\n"),
                   ("velocity interval reversed", "  linear_velocity: [0.5, -0.5]\n")]:
    case(3, f"uncertainty {name}", _uncertainty(text), label5)
case(3, "uncertainty small and valid (benign)", _uncertainty("  position: 0.001\n"), label5,
     expect="ok")


def _pose(pose, verb="predict"):
    extra = ["--trials", "3"] if verb == "diagnose" else []
    return lambda ws: [sbaes(verb, SIM, "--release", pose, *extra, *run_args(ws))]


for pose, verb in [("x=1e308,y=0,z=0.8", "predict"), ("x=0,y=0,z=1e308", "predict"),
                   ("x=0,y=0,z=1e308", "diagnose"), ("x=1e308,y=0,z=0.8", "diagnose"),
                   ("x=0,y=0,z=0.8,yaw=1e300", "predict"), ("x=0,y=-1e308,z=0.8", "diagnose"),
                   ("x=nan,y=0,z=0.8", "predict"), ("x=inf,y=0,z=0.8", "diagnose"),
                   ("x=1001,y=0,z=0.8", "predict"), ("x=0,y=0,z=0.8,roll=101", "predict"),
                   ("x=0,y=0", "predict"), ("x=0,y=0,z=0.8,x=0.1", "predict"),
                   ("x=0,y=0,z=0.8,w=1", "predict"), ("x=0x10,y=0,z=0.8", "predict"),
                   ("x=5e-324,y=0,z=0.8", "predict")]:
    case(3, f"{verb} --release {pose}", nothing, _pose(pose, verb), run_from="real",
         expect="ok" if pose.startswith("x=5e-324") else "refuse")


def _manifest(mutate):
    def setup(ws):
        p = ws.run / "samples" / "manifest.json"
        m = json.loads(p.read_text())
        out = mutate(m, ws)
        p.write_text(out if isinstance(out, str) else json.dumps(m, indent=1))
    return setup


def store_commands(ws):
    return [sbaes("learn", SIM, "--validation-samples", "8", "--workers", "1", *run_args(ws)),
            sbaes("label", SIM, "--samples", "8", "--workers", "1", *run_args(ws))]


# label recomputes a chunk that fails its checksum or is missing (docs: "label again to
# recompute it"); learn must refuse it first.
REPAIRABLE = ("chunk removed", "chunk sha256 changed", "chunk file replaced by garbage")


def _chunk(i, key, value):
    def mutate(m, ws):
        m["chunks"][i][key] = value
    return mutate


for name, mutate in [
        ("count a string", lambda m, ws: m["samples_per_size"].update(small="5")),
        ("count negative", lambda m, ws: m["samples_per_size"].update(small=-5)),
        ("count fractional", lambda m, ws: m["samples_per_size"].update(middle=4.5)),
        ("count 10^20", lambda m, ws: m["samples_per_size"].update(large=10 ** 20)),
        ("chunk rows a string", _chunk(0, "rows", "5")),
        ("chunk successes above rows", _chunk(1, "successes", 50)),
        ("chunk path traversal", _chunk(0, "file", "../../../outside/keep.txt")),
        ("chunk absolute path", lambda m, ws: m["chunks"][0].update(file=str(ws.outside / "keep.txt"))),
        ("chunk of another size's file", _chunk(0, "file", "middle/chunk-000000.parquet")),
        ("chunk listed twice", lambda m, ws: m["chunks"].append(dict(m["chunks"][0]))),
        ("chunk removed", lambda m, ws: m["chunks"].pop()),
        ("chunk sha256 changed", _chunk(2, "sha256", "0" * 64)),
        ("seed a string", lambda m, ws: m.update(seed="0")),
        ("chunk_size zero", lambda m, ws: m.update(chunk_size=0)),
        ("format changed", lambda m, ws: m.update(format="sbaes.samples/9")),
        ("unknown key", lambda m, ws: m.update(note="hi")),
        ("truncated", lambda m, ws: json.dumps(m)[:700]),
        ("duplicate key seed", lambda m, ws: json.dumps(m).replace('"seed": 0', '"seed": 0, "seed": 3', 1)),
        ("chunks not a list", lambda m, ws: m.update(chunks={"0": m["chunks"][0]}))]:
    case(3, f"manifest {name}", _manifest(mutate), store_commands, run_from="store",
         expect="first" if name in REPAIRABLE else "refuse")


def _parquet_garbage(ws):
    (ws.run / "samples" / "small" / "chunk-000000.parquet").write_bytes(b"PAR1garbagePAR1")


case(3, "chunk file replaced by garbage", _parquet_garbage, store_commands, run_from="store",
     expect="first")


# ---- family 4: links leaving the run directory

def _link(rel, target, make_target="dir", copy_from=None):
    def setup(ws):
        p = ws.run / rel
        t = ws.outside / target
        if copy_from and p.exists():
            if p.is_dir():
                shutil.copytree(p, t, symlinks=True)
            else:
                shutil.copy2(p, t)
        elif make_target == "dir":
            t.mkdir(parents=True, exist_ok=True)
        elif make_target == "file":
            t.write_text("outside file\n")
        if p.is_dir() and not p.is_symlink():
            shutil.rmtree(p)
        elif p.exists() or p.is_symlink():
            p.unlink()
        p.parent.mkdir(parents=True, exist_ok=True)
        p.symlink_to(t)
    return setup


def export_cmd(ws):
    return [sbaes("export", SIM, *run_args(ws))]


def plot_cmd(ws):
    return [sbaes("plot", SIM, "--points", "200", *run_args(ws))]


def learn_cmd(ws):
    return [sbaes("learn", SIM, "--validation-samples", "8", "--workers", "1", *run_args(ws))]


def label10(ws):
    return [sbaes("label", SIM, "--samples", "10", "--workers", "1", *run_args(ws))]


for name, rel, target, make, copy, cmds, src in [
        ("pddl/ links to an outside folder", "pddl", "pddl", "dir", False, export_cmd, "real"),
        ("pddl/ links to an outside copy of itself", "pddl", "pddl", None, True, export_cmd, "real"),
        ("pddl/ dangling link", "pddl", "nowhere", None, False, export_cmd, "real"),
        ("pddl/poses.json links outside", "pddl/poses.json", "poses.json", "file", False, export_cmd, "real"),
        ("safe_region.lp links outside", "safe_region.lp", "lp.txt", "file", False, export_cmd, "real"),
        ("safe_region.lp dangling link", "safe_region.lp", "lp-missing.txt", None, False, export_cmd, "real"),
        ("figures/ links to an outside folder", "figures", "figures", "dir", False, plot_cmd, "real"),
        ("figures/ dangling link", "figures", "figs-missing", None, False, plot_cmd, "real"),
        ("figures/scene.png links outside", "figures/scene.png", "scene.png", "file", False, plot_cmd, "real"),
        ("report.md links outside", "report.md", "report.md", "file", False, learn_cmd, "real"),
        ("stamps.json links outside", "stamps.json", "stamps.json", None, True, learn_cmd, "real"),
        ("samples/ links to an outside copy", "samples", "samples", None, True, label10, "store"),
        ("samples/ dangling link", "samples", "samples-missing", None, False, label10, "store"),
        ("samples/.lock dangling link", "samples/.lock", "lock-created", None, False, label10, "store"),
        ("samples/.lock links to an outside file", "samples/.lock", "lock.txt", "file", False, label10, "store"),
        ("samples/small links outside", "samples/small", "small", None, True, label10, "store"),
        ("samples/manifest.json links outside", "samples/manifest.json", "manifest.json", None, True, label10, "store"),
        ("limits.json links outside", "limits.json", "limits.json", None, True, label10, "store"),
        ("description.lp links outside", "description.lp", "description.lp", None, True, describe, "store"),
        ("run.json links outside", "run.json", "run.json", None, True, describe, "store")]:
    case(4, name, _link(rel, target, make, copy), cmds, run_from=src)


def _hardlink(rel):
    def setup(ws):
        t = ws.outside / "hard.txt"
        t.write_text("outside file, hard-linked into the run\n")
        p = ws.run / rel
        if p.exists():
            p.unlink()
        os.link(t, p)
    return setup


# A hard link is a file of the run as much as of outside/: an atomic write replaces it
# and outside/hard.txt keeps its content, or the write is refused.
case(4, "safe_region.lp hard-linked to an outside file", _hardlink("safe_region.lp"),
     export_cmd, run_from="real", expect="any")
case(4, "report.md hard-linked to an outside file", _hardlink("report.md"),
     learn_cmd, run_from="real", expect="any")


# ---- family 6: small CLI values

def cli(name, *args, expect="refuse", src="real"):
    case(6, name, nothing, lambda ws, a=args: [sbaes(*[x.replace("RUN", str(ws.run), 1)
                                                       if x.startswith("RUN") else x for x in a])],
         run_from=src, expect=expect)


cli("--samples 0", "label", SIM, "--samples", "0", "--run", "RUN")
cli("--samples -1", "label", SIM, "--samples", "-1", "--run", "RUN")
cli("--samples 1e3", "label", SIM, "--samples", "1e3", "--run", "RUN")
cli("--samples 3.5", "label", SIM, "--samples", "3.5", "--run", "RUN")
cli("--workers 0", "label", SIM, "--samples", "5", "--workers", "0", "--run", "RUN", src="store")
cli("--workers -2", "label", SIM, "--samples", "5", "--workers", "-2", "--run", "RUN", src="store")
cli("--threshold 1.5", "learn", SIM, "--threshold", "1.5", "--run", "RUN")
cli("--threshold nan", "learn", SIM, "--threshold", "nan", "--run", "RUN")
cli("--threshold 0", "learn", SIM, "--threshold", "0", "--run", "RUN")
cli("--seed -1", "label", SIM, "--samples", "5", "--seed", "-1", "--run", "RUN", src="store")
cli("--seed 2^70", "label", SIM, "--samples", "5", "--seed", str(2 ** 70), "--run", "RUN", src="store")
cli("--trials 0", "diagnose", SIM, "--release", "x=0,y=0.1,z=0.8", "--trials", "0", "--run", "RUN")
cli("--trials -5", "diagnose", SIM, "--release", "x=0,y=0.1,z=0.8", "--trials", "-5", "--run", "RUN")
cli("--size 0", "predict", SIM, "--release", "x=0,y=0.1,z=0.8", "--size", "0", "--run", "RUN")
cli("--size -0.01", "predict", SIM, "--release", "x=0,y=0.1,z=0.8", "--size", "-0.01", "--run", "RUN")
cli("--size nan", "predict", SIM, "--release", "x=0,y=0.1,z=0.8", "--size", "nan", "--run", "RUN")
cli("--size 5 (metres)", "predict", SIM, "--release", "x=0,y=0.1,z=0.8", "--size", "5", "--run", "RUN")
cli("--size huge", "predict", SIM, "--release", "x=0,y=0.1,z=0.8", "--size", "huge", "--run", "RUN")
cli("--region bogus", "predict", SIM, "--release", "x=0,y=0.1,z=0.8", "--region", "bogus", "--run", "RUN")
cli("--points 0", "plot", SIM, "--points", "0", "--run", "RUN")
cli("--points -1", "plot", SIM, "--points", "-1", "--run", "RUN")
cli("--validation-samples 0", "learn", SIM, "--validation-samples", "0", "--run", "RUN")
cli("--observed unbalanced", "diagnose", SIM, "--release", "x=0,y=0.1,z=0.8", "--trials", "3", "--observed", "on(die,", "--run", "RUN")
cli("--observed wrong arity", "diagnose", SIM, "--release", "x=0,y=0.1,z=0.8", "--trials", "3", "--observed", "on(die)", "--run", "RUN")
cli("--observed clingo injection", "diagnose", SIM, "--release", "x=0,y=0.1,z=0.8", "--trials", "3", "--observed", "at_rest(die). #show", "--run", "RUN")
cli("--release empty", "predict", SIM, "--release", "", "--run", "RUN")
cli("--run empty", "describe", SIM, "--run", "")
cli("--run /dev/null", "describe", SIM, "--run", "/dev/null")
cli("--run a file", "describe", SIM, "--run", "RUN/report.md")
cli("simulation ../etc/passwd", "describe", "../etc/passwd", "--run", "RUN")
cli("simulation empty name", "describe", "", "--run", "RUN")
cli("unknown verb", "teleport", SIM)
cli("transfer to an object of another shape", "transfer", SIM, "--object", "pencil", "--samples", "5", "--run", "RUN")
cli("transfer --samples 0", "transfer", SIM, "--object", "die", "--samples", "0", "--run", "RUN")
cli("ray at a closed address", "label", SIM, "--samples", "5", "--executor", "ray", "--address", "127.0.0.1:1", "--run", "RUN", src="store")
cli("--version (benign)", "--version", expect="ok")


# ------------------------------------------------------------------ running a case

def run_case(index: int, base: Base, tmp_root: Path) -> dict:
    c = CASES[index]
    root = Path(tempfile.mkdtemp(prefix=f"case{index:03d}-", dir=tmp_root))
    result = {"index": index, "family": c.family, "name": c.name, "expect": c.expect}
    try:
        ws = make_workspace(root, base, c.run_from)
        c.setup(ws)
        before = snapshot(root, ws.run)
        commands = c.commands(ws)
        runs = [run_cmd(argv, ws.project) for argv in commands]
        cert = None
        if c.cert:
            doc = ws.run / "safe_region.json"
            cert = certificate(doc, ws.project, base.real / "safe_region.json")
            runs.append({"argv": ["CertifiedRegion.load"], **{k: cert[k] for k in ("rc", "hung", "traceback")},
                         "stderr": cert.get("stderr", ""), "stderr_lines": 0, "seconds": 0.0})
        after = snapshot(root, ws.run)
        changed = sorted(k for k in set(before) | set(after) if before.get(k) != after.get(k))
        changed_by = []
        if c.cert:
            if cert and cert.get("loaded") and cert.get("digest") != base.honest_cert["digest"]:
                changed_by.append("CertifiedRegion")
            lp = ws.run / "safe_region.lp"
            if c.compare_lp and runs[0]["rc"] == 0 and lp.is_file() and not lp.is_symlink() \
                    and lp_body(lp) != base.honest_lp:
                changed_by.append("safe_region.lp")
        cert_changed = bool(changed_by)
        cli_runs = [r for r in runs if r["argv"] != ["CertifiedRegion.load"]]
        refused = all(r["rc"] == 2 for r in cli_runs)
        api_refused = cert is None or not cert.get("loaded")
        if c.expect == "refuse":
            as_expected = refused and (not c.cert or api_refused or c.api_may_load)
        elif c.expect == "first":
            as_expected = bool(cli_runs) and cli_runs[0]["rc"] == 2
        elif c.expect == "ok":
            as_expected = all(r["rc"] in (0, 1) for r in cli_runs) and not cert_changed
        else:
            as_expected = True
        result.update({
            "commands": [{k: r[k] for k in ("argv", "rc", "hung", "traceback", "stderr_lines",
                                            "seconds")} | {"stderr": r["stderr"][-300:]}
                         for r in runs],
            "refused": refused, "api_refused": api_refused if c.cert else None,
            "one_line": all(r["stderr_lines"] == 1 for r in cli_runs if r["rc"] == 2),
            "traceback": any(r["traceback"] for r in runs),
            "hung": any(r["hung"] for r in runs),
            "outside_writes": changed,
            "certificate_changed": cert_changed, "changed_by": changed_by,
            "as_expected": as_expected,
        })
    except Exception as e:  # the bench's own failure, not sbaes's
        result.update({"error": f"{type(e).__name__}: {e}", "commands": [], "refused": False,
                       "traceback": False, "hung": False, "outside_writes": [],
                       "certificate_changed": False, "as_expected": False, "one_line": False})
    finally:
        _remove(root)
    return result


def _remove(root: Path) -> None:
    for dirpath, dirnames, filenames in os.walk(root):
        for name in filenames:
            p = Path(dirpath) / name
            try:
                if stat.S_ISFIFO(p.lstat().st_mode):
                    p.unlink()
            except OSError:
                pass
    shutil.rmtree(root, ignore_errors=True)


def table(results: list[dict]) -> list[dict]:
    rows = []
    for fam in sorted({r["family"] for r in results}) + ["all"]:
        rs = [r for r in results if fam == "all" or r["family"] == fam]
        rows.append({
            "family": fam, "cases": len(rs),
            "exit-2 refusals": sum(r["refused"] for r in rs),
            "other exits": sum(not r["refused"] for r in rs),
            "as expected": sum(r["as_expected"] for r in rs),
            "tracebacks": sum(r["traceback"] for r in rs),
            "hangs": sum(r["hung"] for r in rs),
            "writes outside": sum(bool(r["outside_writes"]) for r in rs),
            "certificates changed": sum(r["certificate_changed"] for r in rs),
        })
    return rows


def print_table(rows: list[dict], results: list[dict], seconds: float) -> None:
    cols = list(rows[0])
    widths = [max(len(c), *(len(str(r[c])) for r in rows)) for c in cols]
    print("  ".join(c.rjust(w) for c, w in zip(cols, widths)))
    for r in rows:
        print("  ".join(str(r[c]).rjust(w) for c, w in zip(cols, widths)))
    print(f"({len(results)} cases in {seconds:.0f} s)")
    odd = [r for r in results if not r["as_expected"] or r["traceback"] or r["hung"]
           or r["outside_writes"] or r["certificate_changed"]]
    for r in odd:
        flags = [f for f in ("traceback", "hung") if r[f]]
        if r["certificate_changed"]:
            flags.append(f"certificate changed ({', '.join(r.get('changed_by', []))})")
        if r["outside_writes"]:
            flags.append(f"outside: {r['outside_writes'][:3]}")
        if r.get("error"):
            flags.append(r["error"])
        codes = [c["rc"] for c in r["commands"]]
        last = next((c["stderr"].strip().splitlines()[-1] for c in r["commands"]
                     if c["rc"] not in (None, 0) and c["stderr"].strip()), "")
        print(f"  [{r['family']}] {r['name']}: exits {codes}, expected {r['expect']}"
              f"{'; ' + ', '.join(flags) if flags else ''}\n      {last[:200]}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--families", default=",".join(map(str, FAMILIES)),
                        help="comma-separated families (default all: 1,2,3,4,6)")
    parser.add_argument("--limit", type=int, default=0, help="at most this many cases per family")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--json", action="store_true", help="one JSON document on stdout")
    parser.add_argument("--list", action="store_true", help="list the cases and exit")
    parser.add_argument("--only", default="", help="only the cases whose name holds one of these comma-separated texts")
    args = parser.parse_args(argv)
    families = {int(f) for f in args.families.split(",") if f}
    only = [o for o in args.only.split(",") if o]
    chosen, per = [], {}
    for i, c in enumerate(CASES):
        if c.family in families and (not only or any(o in c.name for o in only)) \
                and (not args.limit or per.get(c.family, 0) < args.limit):
            per[c.family] = per.get(c.family, 0) + 1
            chosen.append(i)
    if args.list:
        for i in chosen:
            print(f"{CASES[i].family}  {CASES[i].name}")
        return 0
    start = time.monotonic()
    with tempfile.TemporaryDirectory(prefix="sbaes-hostile-") as tmp:
        tmp = Path(tmp)
        base = build_base(tmp / "base", {CASES[i].run_from for i in chosen})
        (tmp / "cases").mkdir()
        with futures.ThreadPoolExecutor(max_workers=max(1, args.workers)) as pool:
            results = list(pool.map(lambda i: run_case(i, base, tmp / "cases"), chosen))
    seconds = time.monotonic() - start
    rows = table(results)
    if args.json:
        json.dump({"table": rows, "cases": results, "seconds": round(seconds, 1)}, sys.stdout, indent=1)
        print()
    else:
        print_table(rows, results, seconds)
    bad = rows[-1]["tracebacks"] + rows[-1]["hangs"] + rows[-1]["writes outside"] \
        + rows[-1]["certificates changed"]
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
