"""ASP export: integer facts + safe_release.lp agree with Region.contains."""
from __future__ import annotations

import numpy as np
import pytest
from clingo import Function, Number
from support.export import DIE_LIMITS, DIE_TABLE_FRAME, die_document, document, release_from, write_run

from sbaes.logic.solver import solve
from sbaes.planning import RULES, export_release, inward, write_asp

PARAMS = ("x", "y", "z", "roll", "pitch", "yaw")


def test_inward_rounding_snaps_float_noise_and_otherwise_shrinks():
    assert inward(-0.24000000000000002, 0.19999999999999996) == (-240, 200)
    assert inward(-0.2404, 0.2406) == (-240, 240)
    assert inward(0.0001, 0.0009) == (1, 0)       # no integer inside: empty, lo > hi
    assert inward(-3.1416, 3.1416) == (-3141, 3141)


def _random_document(rng: np.random.Generator) -> dict:
    dims = tuple(rng.choice(PARAMS, size=int(rng.integers(1, 4)), replace=False))
    boxes = []
    for _ in range(int(rng.integers(1, 6))):
        box = {}
        for d in dims:
            lo, hi = DIE_LIMITS[d]
            a, b = np.sort(rng.uniform(lo, hi, 2))
            box[d] = [float(a), float(b) + 1e-3]
        boxes.append(box)
    lo, hi = DIE_LIMITS[dims[0]]
    half = {d: list(DIE_LIMITS[d]) for d in dims}
    half[dims[0]] = [lo, (lo + hi) / 2 + 0.0001234]
    # The small region holds all (the intersection) and more: all's boxes and a half space.
    small = (dims, [*boxes, half])
    narrow = {**DIE_LIMITS, "z": [0.004, 0.2], "yaw": [-1.0, 1.0]}
    doc = document("die_on_table", "release_on", "die", "table", narrow,
                   (dims, boxes), sizes={"small": small}, frame=DIE_TABLE_FRAME)
    # The small size has its own (wider) limits, which its membership must use; the common
    # limits are the sizes' intersection.
    doc["limits_by_size"] = {"small": DIE_LIMITS, "middle": narrow, "large": narrow}
    return doc


def _edges(region, p: str) -> np.ndarray:
    edges = list(region.limits[p])
    if p in region.dims:
        edges += [v for b in region.boxes for v in b[p]]
    return np.array(edges) * 1000


def _candidates(release, rng, n):
    lim = release.region.limits
    pts = np.column_stack([rng.integers(lim[p][0] - 30, lim[p][1] + 31, n) for p in PARAMS])
    return pts


@pytest.mark.parametrize("seed", range(4))
def test_asp_membership_matches_region_contains(tmp_path, seed):
    rng = np.random.default_rng(seed)
    run = write_run(tmp_path, _random_document(rng))
    release = release_from(run, "die_on_table")
    facts_file = write_asp([release], tmp_path / "safe_region.lp")
    from sbaes.io.safe_region import load_safe_region
    sr = load_safe_region(run / "safe_region.json")
    pts = _candidates(release, rng, 3000)
    # Only the inward rounding may differ: keep points at least 1 unit from every edge.
    far = np.ones(len(pts), dtype=bool)
    for j, p in enumerate(PARAMS):
        for region in (sr.all, sr.regions["small"]):
            far &= np.all(np.abs(pts[:, j][:, None] - _edges(region, p)[None, :]) > 1.0, axis=1)
    pts = pts[far]
    assert len(pts) > 1000
    cands = [Function("release_candidate", [Function("die"), Function("table"),
                                            *(Number(int(v)) for v in pt)]) for pt in pts]
    atoms = solve([RULES, facts_file], cands)
    got_all = {tuple(a.number for a in s.arguments[2:]) for s in atoms if s.name == "safe_release"}
    got_small = {tuple(a.number for a in s.arguments[3:]) for s in atoms
                 if s.name == "safe_release_size" and s.arguments[2].name == "small"}
    want_all = sr.all.contains(pts / 1000.0)
    want_small = sr.regions["small"].contains(pts / 1000.0)
    assert want_all.any() and not want_all.all()
    for pt, a, s in zip(map(tuple, pts.tolist()), want_all, want_small):
        assert (pt in got_all) == bool(a), pt
        assert (pt in got_small) == bool(s), pt


def test_facts_are_integers_and_name_every_box(tmp_path):
    release = release_from(write_run(tmp_path, die_document()), "die_on_table")
    text = write_asp([release], tmp_path / "f.lp").read_text()
    body = [line for line in text.splitlines() if line and not line.startswith("%")]
    assert not any("." in line[:-1] for line in body)            # no float anywhere
    assert "safe_interval(box(release_on,die,table,all,1),x,-200,200)." in body
    assert "release_limit(release_on,die,table,z,0,300)." in body
    assert sum(line.startswith("safe_box(") for line in body) == 2
    assert "safe_region_status(release_on,die,table,passed)." in body


def test_failed_region_is_exported_with_a_warning(tmp_path):
    release = release_from(write_run(tmp_path, die_document(passed=False)), "die_on_table")
    paths = export_release(release, tmp_path).paths
    for path in paths:
        if path.suffix in (".lp", ".pddl"):
            assert "FAILED validation" in path.read_text(), path
    assert "safe_region_status(release_on,die,table,failed)." in (tmp_path / "safe_region.lp").read_text()
