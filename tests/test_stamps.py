"""stamps.json: several verbs recording at once lose no stamp; its lock is not a way out."""
from __future__ import annotations

import multiprocessing

import pytest

from sbaes.errors import InputError
from sbaes.io.stamps import STAMPS_LOCK, Stamps


def _record_many(run_dir: str, who: int, times: int) -> None:
    for i in range(times):
        Stamps(run_dir).record(f"step-{who}-{i}", {"i": i}, [])


def test_verbs_recording_at_once_lose_no_stamp(tmp_path):
    context = multiprocessing.get_context("spawn")
    workers = [context.Process(target=_record_many, args=(str(tmp_path), w, 15)) for w in range(4)]
    for p in workers:
        p.start()
    for p in workers:
        p.join(60)
    assert all(p.exitcode == 0 for p in workers)
    stamps = Stamps(tmp_path)
    missing = [f"step-{w}-{i}" for w in range(4) for i in range(15) if f"step-{w}-{i}" not in stamps._steps]
    assert missing == []


def test_a_lock_file_that_is_a_link_is_refused_not_followed(tmp_path):
    run, outside = tmp_path / "run", tmp_path / "elsewhere"
    run.mkdir()
    (run / STAMPS_LOCK).symlink_to(outside)          # dangling: following it creates 'elsewhere'
    with pytest.raises(InputError, match="stamps' lock"):
        Stamps(run).record("describe", {}, [])
    assert not outside.exists()
