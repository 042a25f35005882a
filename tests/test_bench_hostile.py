"""bench/hostile_cases.py on a few cases: no traceback, no hang, nothing written outside."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
BENCH = str(ROOT / "bench" / "hostile_cases.py")

pytestmark = pytest.mark.slow       # subprocesses of sbaes


def test_a_few_hostile_cases_are_refused_cleanly():
    # Family 1's scene cases need no base run (about 12 s); the whole bench takes minutes.
    out = subprocess.run([sys.executable, BENCH, "--families", "1", "--only", "scene",
                          "--json"], capture_output=True, text=True, timeout=240, cwd=ROOT)
    doc = json.loads(out.stdout)
    total = doc["table"][-1]
    assert total["cases"] >= 6 and total["exit-2 refusals"] == total["cases"]
    assert (total["tracebacks"], total["hangs"], total["writes outside"],
            total["certificates changed"]) == (0, 0, 0, 0), out.stdout
    assert out.returncode == 0
