"""Family 5: mistakes on the command line and refusals of the file system are one line
on stderr and exit status 2, never a traceback."""
from __future__ import annotations

import errno
import os
import subprocess
import sys
import time

import pytest

from sbaes.cli import main


def _run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def _argparse(capsys, *argv):
    with pytest.raises(SystemExit) as info:
        main(list(argv))
    out, err = capsys.readouterr()
    return info.value.code, out, err


@pytest.mark.parametrize("argv, message", [
    (["frobnicate"], "invalid choice: 'frobnicate'"),
    (["label", "die_on_table", "--samples", "x"], "expected a whole number, got 'x'"),
    (["label", "die_on_table", "--samples", "9" * 400], "expected a number <= 100000000"),
    (["label", "die_on_table", "--samples", "0"], "expected a number >= 1"),
    (["label", "die_on_table"], "the following arguments are required: --samples"),
    (["learn", "die_on_table", "--threshold", "2"], "expected a number in (0, 1)"),
    (["label", "die_on_table", "--samples", "5", "--seed", "-1"], "expected a seed >= 0"),
])
def test_argparse_errors_are_one_line(capsys, argv, message):
    code, out, err = _argparse(capsys, *argv)
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and message in err and "--help" in err
    assert "usage:" not in err


def test_help_still_prints_the_usage(capsys):
    code, out, _ = _argparse(capsys, "label", "--help")
    assert code == 0 and "usage:" in out


def test_run_directory_that_is_a_file(capsys, tmp_path):
    (tmp_path / "f").write_text("x")
    code, _, err = _run(capsys, "limits", "die_on_table", "--run", str(tmp_path / "f"))
    assert code == 2 and err.count("\n") == 1 and "is a file" in err
    code, _, err = _run(capsys, "limits", "die_on_table", "--run", str(tmp_path / "f" / "run"))
    assert code == 2 and err.count("\n") == 1 and str(tmp_path / "f") in err


def test_run_directory_in_proc(capsys):
    code, _, err = _run(capsys, "limits", "die_on_table", "--run", "/proc/sbaes-run")
    assert code == 2 and err.count("\n") == 1 and "/proc/sbaes-run" in err


def test_disk_full_while_writing_limits_keeps_the_description(capsys, tmp_path, monkeypatch):
    run = tmp_path / "run"
    assert _run(capsys, "describe", "die_on_table", "--run", str(run))[0] == 0
    description = (run / "description.lp").read_text()
    real_fsync = os.fsync

    def full(fd):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    monkeypatch.setattr(os, "fsync", full)
    code, _, err = _run(capsys, "limits", "die_on_table", "--run", str(run))
    monkeypatch.setattr(os, "fsync", real_fsync)
    assert code == 2 and err.count("\n") == 1 and "No space left on device" in err
    assert (run / "description.lp").read_text() == description
    assert not (run / "limits.json").exists()
    assert not [p for p in run.iterdir() if p.name.startswith(".tmp-")]


@pytest.mark.parametrize("observed, message", [
    ("at_rest(1,2,3)", "at_rest takes 1 argument(s), got 3"),
    ("at_rest(1)", "expected names of bodies as arguments"),
    ("levitating(die)", "unknown predicate"),
    ("on(die,\"table\")", "expected names of bodies"),
])
def test_observed_atoms_are_checked_against_the_vocabulary(observed, message):
    from sbaes.cli.args import parse_atoms
    from sbaes.errors import InputError
    with pytest.raises(InputError, match=message.replace("(", r"\(").replace(")", r"\)")):
        parse_atoms(observed)


def test_unreachable_ray_address_fails_fast():
    pytest.importorskip("ray")
    from sbaes.errors import SbaesError
    from sbaes.sampling.executors import check_reachable
    start = time.perf_counter()
    with pytest.raises(SbaesError, match="cannot reach the Ray cluster at 127.0.0.1:1"):
        check_reachable("127.0.0.1:1")
    with pytest.raises(SbaesError, match="expected host:port"):
        check_reachable("nonsense")
    assert time.perf_counter() - start < 5


@pytest.mark.slow
def test_no_traceback_from_a_subprocess(tmp_path):
    (tmp_path / "f").write_text("x")
    proc = subprocess.run([sys.executable, "-m", "sbaes", "limits", "die_on_table", "--run",
                           str(tmp_path / "f" / "x")], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1


@pytest.mark.parametrize("data, message", [(b"\x00\xff\xfe", "binary"),
                                           (b"end(\xff).", "not UTF-8 text")])
def test_a_binary_description_in_the_run_is_refused(capsys, tmp_path, data, message):
    (tmp_path / "description.lp").write_bytes(data)
    code, _, err = _run(capsys, "limits", "die_on_table", "--run", str(tmp_path))
    assert code == 2 and err.count("\n") == 1 and message in err and "description.lp" in err
