"""Issue 21, section 2: a region document is checked against itself.

Tampered safe_region.json files (an ``all`` larger than the regions it is the
intersection of, duplicated or unknown keys, validation numbers that are no
probabilities, a scene that says another frame, a million boxes, a FIFO or a
device in its place) are refused with one line naming the file and the key, in
the Python API (``InputError``) and the CLI (exit 2); ``draw`` refuses a bad ``n``.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from sbaes.cli import main
from sbaes.errors import InputError, SbaesValueError
from sbaes.io.experiments import PROJECT_ROOT
from sbaes.io.safe_region import load_safe_region
from sbaes.model.constants import SIZES
from sbaes.model.frame import WORLD
from sbaes.planning.certified import CertifiedRegion
from sbaes.planning.model import merge_boxes
from sbaes.sim.engine import EngineSettings
from sbaes.sim.scene_spec import scene_block
from support.documents import DIE_TABLE_FRAME, document, write_run
from support.export import DIE_LIMITS
from support.frames import experiment_frame

XY = ("x", "y")
SQUARE = (XY, [{"x": [-0.2, 0.2], "y": [-0.2, 0.2]}])


def _die(region=SQUARE, sizes=None, frame=DIE_TABLE_FRAME, **kw) -> dict:
    return document("die_on_table", "release_on", "die", "table", DIE_LIMITS, region,
                    sizes=sizes, frame=frame, **kw)


def _refused(tmp_path: Path, doc: dict | str, key: str) -> InputError:
    """Loading the document fails with one line naming the file and ``key``."""
    run = tmp_path / "run"
    run.mkdir(exist_ok=True)
    path = run / "safe_region.json"
    path.write_text(doc if isinstance(doc, str) else json.dumps(doc, indent=2))
    with pytest.raises(InputError) as info:
        load_safe_region(path)
    assert info.value.key == key, str(info.value)
    assert info.value.path == str(path) and "\n" not in str(info.value)
    return info.value


def _exit_2(tmp_path: Path, capsys, key: str) -> None:
    """``sbaes export`` on the run refuses it: exit 2, one line naming file and key."""
    assert main(["export", "die_on_table", "--run", str(tmp_path / "run")]) == 2
    _, err = capsys.readouterr()
    assert err.count("\n") == 1 and "safe_region.json" in err and key in err, err
    assert not (tmp_path / "run" / "safe_region.lp").exists()


# ---------------------------------------------------------------- all vs the sizes

def test_an_all_larger_than_the_sizes_is_refused(tmp_path, capsys):
    # Before: loaded; export certified the whole limits, contains() accepted what the
    # sizes' regions reject.
    whole = (XY, [{"x": [-0.4, 0.4], "y": [-0.4, 0.4]}])
    doc = _die(region=whole, sizes={s: SQUARE for s in SIZES})
    error = _refused(tmp_path, doc, "regions.all.boxes[0]")
    assert "outside the small region" in str(error)
    _exit_2(tmp_path, capsys, "regions.all.boxes[0]")
    with pytest.raises(InputError):
        CertifiedRegion.load(tmp_path / "run" / "safe_region.json")


def test_an_all_across_a_gap_of_a_size_is_refused(tmp_path):
    # The small region is two boxes with a 2 cm gap; one box of all spans the gap.
    split = (XY, [{"x": [-0.2, -0.01], "y": [-0.2, 0.2]}, {"x": [0.01, 0.2], "y": [-0.2, 0.2]}])
    doc = _die(region=(XY, [{"x": [-0.1, 0.1], "y": [-0.1, 0.1]}]),
               sizes={"small": split, "middle": SQUARE, "large": SQUARE})
    assert "small" in str(_refused(tmp_path, doc, "regions.all.boxes[0]"))


def test_an_all_that_constrains_less_than_a_size_is_refused(tmp_path):
    # The middle region also bounds z; all leaves z free: it holds releases middle does not.
    middle = (("x", "y", "z"), [{"x": [-0.2, 0.2], "y": [-0.2, 0.2], "z": [0.0, 0.1]}])
    doc = _die(sizes={"small": SQUARE, "middle": middle, "large": SQUARE})
    assert "middle" in str(_refused(tmp_path, doc, "regions.all.boxes[0]"))


def test_the_true_intersection_loads(tmp_path):
    # Different per-size regions, all their intersection in pieces (one box of all is
    # covered only by two boxes of small together), per-size limits wider than the common.
    small = (XY, [{"x": [-0.2, 0.0], "y": [-0.2, 0.2]}, {"x": [0.0, 0.2], "y": [-0.2, 0.2]}])
    middle = (XY, [{"x": [-0.1, 0.3], "y": [-0.2, 0.2]}])
    large = (("x", "y", "z"), [{"x": [-0.2, 0.2], "y": [-0.3, 0.1], "z": [0.0, 0.3]}])
    inter = (XY, [{"x": [-0.1, 0.2], "y": [-0.2, 0.0]}, {"x": [-0.1, 0.2], "y": [0.0, 0.1]}])
    doc = _die(region=inter, sizes={"small": small, "middle": middle, "large": large})
    doc["limits_by_size"] = {s: {p: [lo - 0.01, hi + 0.01] for p, (lo, hi) in DIE_LIMITS.items()}
                             for s in SIZES}
    path = write_run(tmp_path / "run", doc) / "safe_region.json"
    assert len(load_safe_region(path).all.boxes) == 2


def _continuous(doc: dict) -> dict:
    doc["size_mode"] = "continuous"
    doc["regions"]["range"] = doc["regions"]["all"]
    return doc


def test_a_continuous_run_keeps_one_region(tmp_path):
    # A continuous run writes its one region, range, as every region.
    path = write_run(tmp_path / "ok", _continuous(_die())) / "safe_region.json"
    assert load_safe_region(path).regions["range"] == load_safe_region(path).all
    doc = _continuous(_die())
    doc["regions"]["all"] = {"dims": ["x", "y"], "boxes": [{"x": [-0.4, 0.4], "y": [-0.4, 0.4]}]}
    _refused(tmp_path, doc, "regions.all")
    doc = _continuous(_die())
    doc["limits_by_size"] = {"range": {**DIE_LIMITS, "x": [-0.3, 0.3]}}   # limits wider than it
    _refused(tmp_path, doc, "limits")


# ---------------------------------------------------------------- strict JSON

def test_a_duplicated_key_is_refused(tmp_path):
    # Before: the last one won (safe_threshold(..., 200)).
    text = json.dumps(_die(), indent=2).replace('"threshold": 0.9,',
                                                '"threshold": 0.9,\n  "threshold": 0.2,', 1)
    assert "appears twice" in str(_refused(tmp_path, text, "threshold"))
    text = json.dumps(_die(), indent=2).replace('"x": [', '"x": [0, 0.1], "x": [', 1)
    assert text.count('"x": [0, 0.1], "x": [') == 1
    _refused(tmp_path, text, "limits.x")


@pytest.mark.parametrize("edit, key", [
    (lambda d: d.update(thresold=0.5), "thresold"),
    (lambda d: d["regions"]["all"].update(note="wider"), "regions.all.note"),
    (lambda d: d["regions"].update(huge={"dims": [], "boxes": [{}]}), "regions.huge"),
    (lambda d: d["limits"].update(w=[0, 1]), "limits.w"),
    (lambda d: d["validation"]["all"].update(passd=True), "validation.all.passd"),
    (lambda d: d["frame"].update(offset=[0, 0, 1]), "frame.offset"),
    (lambda d: d["samples"].update(tiny=4), "samples.tiny"),
])
def test_an_unknown_key_is_refused(tmp_path, edit, key):
    doc = _die()
    edit(doc)
    assert "unknown key" in str(_refused(tmp_path, doc, key))


# ---------------------------------------------------------------- validation numbers

@pytest.mark.parametrize("entry, key", [
    ({"wilson95": ["0.95", 1.0]}, "validation.all.wilson95"),     # raw ValueError before
    ({"wilson95": [5, 6]}, "validation.all.wilson95"),            # p_success = 5.0 before
    ({"wilson95": [0.5, 0.2]}, "validation.all.wilson95"),
    ({"success_rate": 1.5}, "validation.all.success_rate"),
    ({"success_rate": "high"}, "validation.all.success_rate"),
    ({"success_rate": 0.5, "wilson95": [0.9, 1.0]}, "validation.all.success_rate"),
    ({"n": -3}, "validation.all.n"),
    ({"n": 2.5}, "validation.all.n"),
    ({"threshold": 1.0}, "validation.all.threshold"),
    ({"by_size": {"small": {"n": 10, "wilson95": [5, 6]}}}, "validation.all.by_size.small.wilson95"),
])
def test_validation_numbers_are_checked(tmp_path, entry, key):
    doc = _die()
    doc["validation"]["all"].update(entry)
    _refused(tmp_path, doc, key)


def test_nan_in_a_bound_is_refused(tmp_path):
    # Before: p_success = nan.
    doc = _die()
    doc["validation"]["all"]["wilson95"] = [0.95, 1.0]
    text = json.dumps(doc, indent=2).replace("0.95,", "NaN,", 1)
    assert "NaN" in text
    _refused(tmp_path, text, "validation.all.wilson95")


# ---------------------------------------------------------------- the frame

def _with_scene(setup, frame) -> dict:
    doc = _die(frame=frame)
    doc["scene"] = scene_block(setup, experiment_frame(setup),
                               {"required": ["on(die,table)"], "forbidden": []},
                               EngineSettings(), {})
    return doc


def test_a_frame_the_scene_contradicts_is_refused(setups, tmp_path):
    # Before: CertifiedRegion followed scene.release.frame and ignored the checked frame.
    doc = _with_scene(setups["die_on_table"], WORLD)
    assert doc["scene"]["release"]["frame"]["name"] == "target"
    _refused(tmp_path, doc, "scene.release.frame")
    doc = _with_scene(setups["die_on_table"], DIE_TABLE_FRAME)
    doc["frame"]["origin"] = [0.0, 0.0, 0.0]
    _refused(tmp_path, doc, "scene.release.frame")


def test_certified_region_uses_the_document_frame(setups, tmp_path):
    # Before: without scene.release.frame a target-frame document was read as world poses,
    # and draw() returned releases under the table top (z = clearances of 5-50 mm).
    doc = _with_scene(setups["die_on_table"], DIE_TABLE_FRAME)
    del doc["scene"]["release"]["frame"]
    doc["regions"] = {k: {"dims": ["x", "y", "z"],
                          "boxes": [{"x": [-0.2, 0.2], "y": [-0.2, 0.2], "z": [0.005, 0.05]}]}
                      for k in doc["regions"]}
    region = CertifiedRegion.load(write_run(tmp_path / "run", doc) / "safe_region.json")
    poses = region.draw("middle", 50, seed=1)
    assert (poses[:, 2] > DIE_TABLE_FRAME.origin[2]).all()
    assert region.contains(poses, "middle").all()
    assert not region.contains(np.array([0.0, 0.0, 0.02, 0.0, 0.0, 0.0]), "middle")


# ---------------------------------------------------------------- size

def test_more_boxes_than_the_cap_are_refused(tmp_path):
    # Before: loaded; a million boxes took export past 90 s and 1.5 GB.
    boxes = [{"x": [-0.4 + i * 7e-5, -0.4 + i * 7e-5 + 5e-5], "y": [-0.1, 0.1]}
             for i in range(10_001)]
    doc = _die(region=(XY, boxes[:1]))
    doc["regions"]["all"]["boxes"] = boxes
    assert "at most 10,000" in str(_refused(tmp_path, doc, "regions.all.boxes"))


def _load_in_child(path: Path) -> subprocess.CompletedProcess:
    """load_safe_region in a child with 1 GB of memory and 30 s: a reader that blocks on a
    FIFO or reads /dev/zero without end fails this test rather than the machine."""
    code = ("import resource, sys\n"
            "resource.setrlimit(resource.RLIMIT_AS, (2**30, 2**30))\n"
            "from sbaes.errors import InputError\n"
            "from sbaes.io.safe_region import load_safe_region\n"
            "try:\n    load_safe_region(sys.argv[1])\n"
            "except InputError as exc:\n    print(exc)\n")
    env = {**os.environ, "PYTHONPATH": str(PROJECT_ROOT)}
    try:
        return subprocess.run([sys.executable, "-c", code, str(path)], capture_output=True,
                              text=True, timeout=30, env=env)
    except subprocess.TimeoutExpired:
        pytest.fail(f"load_safe_region({path}) did not return within 30 s")


def test_a_fifo_is_refused_without_blocking(tmp_path):
    # Before: open() waited for a writer for ever.
    path = tmp_path / "safe_region.json"
    os.mkfifo(path)
    start = time.monotonic()
    out = _load_in_child(path)
    assert out.stdout.strip() == f"{path}: not a regular file (a FIFO, device or directory); " \
                                 "not a safe region document", out.stderr[-300:]
    assert time.monotonic() - start < 30


def test_a_link_to_a_device_is_refused_before_reading(tmp_path):
    # Before: the size check saw 0 bytes and the read went on through gigabytes of zeros.
    path = tmp_path / "safe_region.json"
    path.symlink_to("/dev/zero")
    out = _load_in_child(path)
    assert "not a regular file" in out.stdout, out.stderr[-300:]


# ---------------------------------------------------------------- draw

@pytest.fixture(scope="module")
def certified(setups, tmp_path_factory):
    doc = _with_scene(setups["die_on_table"], DIE_TABLE_FRAME)
    run = write_run(tmp_path_factory.mktemp("run") / "die_on_table", doc)
    return CertifiedRegion.load(run / "safe_region.json")


@pytest.mark.parametrize("n", [-1, 2.5, "3", True, 10**6 + 1, None])
def test_draw_refuses_a_bad_n(certified, n):
    # Before: -1 gave no pose, 2.5 two, "3" three, 10**9 took the memory it asked for.
    with pytest.raises(SbaesValueError, match="number of poses"):
        certified.draw("middle", n)


def test_draw_takes_a_count(certified):
    assert certified.draw("middle", 0).shape == (0, 6)
    assert certified.draw("middle", np.int64(3), seed=2).shape == (3, 6)


# ---------------------------------------------------------------- many boxes, linear export

def test_many_touching_boxes_merge_to_one():
    # Above EXACT_MERGE boxes the merge is greedy on neighbour pairs: the same set, merged.
    cells = [{"x": (i, i + 1), "y": (j, j + 1)} for i in range(40) for j in range(40)]
    assert merge_boxes(cells, XY) == ({"x": (0, 40), "y": (0, 40)},)
    apart = [{"x": (3 * i, 3 * i + 1), "y": (0, 1)} for i in range(300)]
    assert merge_boxes(apart, XY) == tuple(apart)


@pytest.mark.slow
def test_the_run_stamps_do_not_read_a_fifo(tmp_path):
    # Before: `sbaes run` hashed safe_region.json (an output of learn, an input of export)
    # with read_bytes(), which blocks on a FIFO.
    from sbaes.io.stamps import file_digest
    os.mkfifo(tmp_path / "safe_region.json")
    (tmp_path / "zero").symlink_to("/dev/zero")
    code = ("import resource, sys\n"
            "resource.setrlimit(resource.RLIMIT_AS, (2**30, 2**30))\n"
            "from sbaes.io.stamps import file_digest\n"
            "print(file_digest(sys.argv[1]), file_digest(sys.argv[2]))\n")
    env = {**os.environ, "PYTHONPATH": str(PROJECT_ROOT)}
    try:
        out = subprocess.run([sys.executable, "-c", code, str(tmp_path / "safe_region.json"),
                              str(tmp_path / "zero")], capture_output=True, text=True,
                             timeout=30, env=env)
    except subprocess.TimeoutExpired:
        pytest.fail("file_digest of a FIFO did not return within 30 s")
    assert out.stdout.split() == ["None", "None"], out.stderr[-300:]
    (tmp_path / "plain").write_text("{}")
    assert file_digest(tmp_path / "plain") is not None
