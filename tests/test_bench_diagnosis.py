"""bench/diagnosis.py: failed releases with a known cause, JSON alone on stdout with --json."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from support.documents import document, write_region_run, write_run

ROOT = Path(__file__).resolve().parents[1]
BENCH = str(ROOT / "bench" / "diagnosis.py")

pytestmark = pytest.mark.slow       # the benchmark script, run whole


def _bench(*argv, check=True):
    return subprocess.run([sys.executable, BENCH, "--workers", "1", "--check-trials", "20",
                           *argv], capture_output=True, text=True, timeout=300, cwd=ROOT,
                          check=check)


def test_cases_past_the_edge_are_named_and_repaired(tmp_path):
    run = write_region_run(tmp_path / "die")          # x, y in [-0.25, 0.25]: the table's is 0.3
    dump = tmp_path / "cases.jsonl"
    out = _bench("--n", "2", "--experiments", "die_on_table", "--run", f"die_on_table={run}",
                 "--dump", str(dump), "--json")
    doc = json.loads(out.stdout)                      # nothing but the document
    assert set(doc) == {"n", "cause_named", "repair_succeeds", "seconds_per_diagnosis"}
    assert doc["n"] == 2 and doc["cause_named"] == 1.0 and doc["repair_succeeds"] == 1.0
    cases = [json.loads(line) for line in dump.read_text().splitlines()]
    for c in cases:
        moved = abs(c["release"][c["cause"]])
        assert c["named"] == c["cause"] and 0.25 < moved <= 0.4     # past the box, in the limits
        assert c["chosen"] == "nearest" and c["depth"] == "nearest"
    assert json.loads(_bench("--summarize", str(dump), "--json").stdout) == doc


def test_a_region_without_a_failing_part_above_is_refused_not_looped(tmp_path):
    limits = {"x": [-0.312, 0.312], "y": [-0.4, 0.4], "z": [0.6, 1.256],
              "roll": [0.515, 0.715], "pitch": [0.424, 0.624], "yaw": [0.855, 1.055]}
    box = {"x": [-0.104, 0.104], "y": [-0.133, 0.133], "z": [0.819, 1.256]}   # up to the limit
    run = write_run(tmp_path / "incline", document(
        "die_on_inclined_table", "release_on", "die", "inclined_table", limits,
        (("x", "y", "z"), [box]), passed=False, n=0))
    out = _bench("--n", "1", "--experiments", "die_on_inclined_table",
                 "--run", f"die_on_inclined_table={run}", "--json", check=False)
    assert out.returncode == 2 and out.stdout == ""
    assert "too high on the incline" in out.stderr and "Traceback" not in out.stderr
