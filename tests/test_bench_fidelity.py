"""bench/fidelity.py: through sbaes.sim and the postcondition, JSON alone on stdout with --json."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_fidelity_json_is_the_only_output_and_counts_every_release():
    out = subprocess.run(
        [sys.executable, str(ROOT / "bench" / "fidelity.py"), "--releases", "8", "--drops", "2",
         "--sizes", "middle", "--steps", "1000,2000", "--steps-only", "--json", "--quiet",
         "--processes", "1"],
        capture_output=True, text=True, timeout=300, cwd=ROOT, check=True)
    doc = json.loads(out.stdout)                      # nothing but the document
    assert doc["summary"] in out.stderr
    size = doc["sizes"]["middle"]
    assert sorted(r["rate"] for r in size["variants"].values()) == [1000, 2000]
    row = size["variants"][size["reference"]]
    assert row["agree_all"] == 100.0 and 0 <= row["success"] <= 100
    assert size["simulated_releases"] <= doc["releases"]


def test_fidelity_goes_around_nothing():
    source = (ROOT / "bench" / "fidelity.py").read_text()
    assert "_bullet" not in source and "import pybullet" not in source
    assert "global " not in source
