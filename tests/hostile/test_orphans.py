"""Family 7: when ``sbaes label`` is SIGKILLed, none of its processes outlive it."""
from __future__ import annotations

import importlib.util
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest


def _bench_faults():
    """bench/faults.py, which owns listing a session's processes (bench/ is not a package)."""
    path = Path(__file__).resolve().parents[2] / "bench" / "faults.py"
    spec = importlib.util.spec_from_file_location("bench_faults", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


session_members = _bench_faults().session_members


def wait_for(predicate, timeout: float, step: float = 0.1) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(step)
    return predicate()


@pytest.mark.slow
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_sigkill_of_label_leaves_no_process_behind(tmp_path):
    run = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, "-m", "sbaes", "label", "die_on_table",
                             "--samples", "40000", "--workers", "2", "--run", str(run)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    try:
        # main, forkserver and two workers at least; then let the workers get going
        assert wait_for(lambda: len(session_members(proc.pid)) >= 4, timeout=60), \
            "the label run never started its workers"
        time.sleep(1.0)
        before = session_members(proc.pid)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
        gone = wait_for(lambda: not session_members(proc.pid), timeout=10)
        assert gone, f"still alive 10 s after SIGKILL: {session_members(proc.pid)} of {before}"
    finally:
        for pid in session_members(proc.pid):
            os.kill(pid, signal.SIGKILL)
