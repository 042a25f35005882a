"""Fault injection on a labelling run: SIGKILLs, corrupt chunks and manifests, a full disk.

Labels die_on_table once without interruption (the reference), then again in a
fresh run directory while faults hit it:

* the labelling process (its own session: main, forkserver, resource tracker,
  workers) is SIGKILLed at a random moment, ``--kills`` times, and restarted;
* every few kills a random finished chunk file is truncated or has bytes
  flipped, and now and then the manifest is cut in half (the store then asks
  for the manifest to be deleted; the run does so and resumes);
* where a tmpfs can be mounted (root), the run is continued on a scratch
  filesystem too small for it: it must stop with exit status 2 and a store
  that resumes elsewhere.

After every fault the store is checked: no size holds more rows than asked,
``(size, sample_id)`` is unique, every stored row equals the reference row, and
10 s after a kill no process of the killed run is alive.  When the run has
completed, the rows per size must be exact and the whole store identical to
the reference; then a new faulty run starts until all kills are spent.

    python bench/faults.py [--samples N] [--chunk C] [--kills K] [--workers W] [--seed S] [--json]

With --json the only thing on stdout is
``{"kills", "recoveries", "rows_lost", "rows_duplicated", "orphans", "identical", ...}``;
progress goes to stderr.
"""
from __future__ import annotations

import argparse
import hashlib
import json
import os
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pyarrow as pa
import pyarrow.compute  # noqa: F401  (pa.compute)
import pyarrow.parquet as pq

EXPERIMENT = "die_on_table"
SIZES = ("small", "middle", "large")
ORPHAN_GRACE = 10.0


def log(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


# -- the labelling child ------------------------------------------------------------------

def child(run_dir: str, samples: int, chunk: int, workers: int, seed: int) -> int:
    from sbaes.errors import SbaesError
    from sbaes.io.experiments import load_setup
    from sbaes.stages import Run, label_step

    try:
        label_step(Run(load_setup(EXPERIMENT), Path(run_dir)), budget=samples, seed=seed,
                   workers=workers, chunk_size=chunk, progress=False)
    except SbaesError as exc:
        print(f"sbaes: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"sbaes: error: {exc.filename}: {exc.strerror}", file=sys.stderr)
        return 2
    return 0


def start(run_dir: Path, args) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, __file__, "--child", str(run_dir),
                             "--samples", str(args.samples), "--chunk", str(args.chunk),
                             "--workers", str(args.workers), "--seed", str(args.seed)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)


# -- processes of a run -------------------------------------------------------------------

def session_members(sid: int) -> list[int]:
    """Pids of the live (not zombie) processes in session ``sid``."""
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
        except OSError:
            continue
        fields = stat[stat.rindex(")") + 2:].split()
        if int(fields[3]) == sid and fields[0] != "Z":
            found.append(int(entry.name))
    return found


def orphans_after(sid: int, grace: float = ORPHAN_GRACE) -> int:
    """How many processes of session ``sid`` are still alive ``grace`` s after its leader
    died (they are killed then, so the next round starts clean)."""
    deadline = time.monotonic() + grace
    while time.monotonic() < deadline and session_members(sid):
        time.sleep(0.1)
    left = session_members(sid)
    for pid in left:
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    return len(left)


# -- the store ----------------------------------------------------------------------------

def rows(run_dir: Path) -> dict[str, pa.Table]:
    """The rows of every chunk the manifest lists and whose file matches its checksum
    (a chunk corrupted on purpose stays listed until the next run recomputes it)."""
    manifest = json.loads((run_dir / "samples" / "manifest.json").read_text())
    tables: dict[str, list[pa.Table]] = {s: [] for s in SIZES}
    for entry in manifest["chunks"]:
        data = (run_dir / "samples" / entry["file"]).read_bytes()
        if hashlib.sha256(data).hexdigest() == entry["sha256"]:
            tables[entry["size"]].append(pq.read_table(pa.BufferReader(data)))
    return {s: pa.concat_tables(t) if t else None for s, t in tables.items()}


def check(run_dir: Path, reference: dict[str, pa.Table], samples: int, *, complete: bool) -> dict:
    """Duplicated, lost (only when ``complete``) and differing rows against the reference."""
    out = {"duplicated": 0, "lost": 0, "different": 0, "extra": 0}
    if not (run_dir / "samples" / "manifest.json").exists():
        return out
    stored = rows(run_dir)
    for size in SIZES:
        table = stored[size]
        n = 0 if table is None else len(table)
        if table is not None:
            ids = table.column("sample_id").to_pylist()
            out["duplicated"] += len(ids) - len(set(ids))
            out["extra"] += sum(1 for i in ids if not 0 <= i < samples)
            ref = reference[size]
            order = pa.compute.sort_indices(table, [("sample_id", "ascending")])
            table = table.take(order)
            expected = ref.take(pa.array(table.column("sample_id").to_pylist()))
            if not table.select(ref.column_names).equals(expected):
                out["different"] += sum(1 for a, b in zip(table.to_pylist(), expected.to_pylist())
                                        if a != b)
        if complete:
            out["lost"] += max(0, samples - n)
    return out


def _sorted(table: pa.Table | None) -> pa.Table | None:
    if table is None:
        return None
    return table.take(pa.compute.sort_indices(table, [("sample_id", "ascending")]))


def corrupt_chunk(run_dir: Path, rng: random.Random) -> str | None:
    files = sorted((run_dir / "samples").glob("*/chunk-*.parquet"))
    if not files:
        return None
    path = rng.choice(files)
    data = bytearray(path.read_bytes())
    if rng.random() < 0.5:
        path.write_bytes(bytes(data[:len(data) // 2]))
        return f"truncated {path.relative_to(run_dir)}"
    for _ in range(8):
        i = rng.randrange(len(data))
        data[i] ^= 0xFF
    path.write_bytes(bytes(data))
    return f"flipped bytes of {path.relative_to(run_dir)}"


def corrupt_manifest(run_dir: Path) -> str | None:
    path = run_dir / "samples" / "manifest.json"
    if not path.exists():
        return None
    text = path.read_text()
    path.write_text(text[:len(text) // 2])
    return "cut the manifest in half"


# -- the bench ----------------------------------------------------------------------------

def finish(run_dir: Path, args, timeout: float = 900) -> subprocess.CompletedProcess:
    """Run the labelling to its end; a corrupt manifest is deleted, as the error asks."""
    for _ in range(3):
        proc = start(run_dir, args)
        _, err = proc.communicate(timeout=timeout)
        if proc.returncode == 0:
            return proc
        if "manifest.json is unreadable" in err:
            (run_dir / "samples" / "manifest.json").unlink()
            continue
        raise SystemExit(f"labelling failed (exit {proc.returncode}): {err.strip()[-400:]}")
    raise SystemExit("labelling did not recover from a corrupt manifest")


def disk_full(scratch_root: Path, run_dir: Path, reference, args) -> dict:
    """Continue a partial run on a tmpfs too small for it; it must stop with exit 2 and
    resume elsewhere.  Returns what happened, or why it could not be tried."""
    mount = scratch_root / "tmpfs"
    mount.mkdir()
    pages = sum(-(-p.stat().st_size // 4096) for p in run_dir.rglob("*") if p.is_file())
    size_kb = pages * 4 + 48   # what is there, and room for a few chunks more
    result = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size_kb}k", "tmpfs", str(mount)],
                            capture_output=True, text=True)
    if result.returncode != 0:
        return {"tried": False, "why": (result.stderr.strip() or "mount failed")[:200]}
    try:
        small = mount / "run"
        shutil.copytree(run_dir, small)
        proc = start(small, args)
        _, err = proc.communicate(timeout=600)
        message = err.strip().splitlines()[-1] if err.strip() else ""
        stopped = proc.returncode == 2 and "No space left" in message
        damaged = check(small, reference, args.samples, complete=False)
        shutil.rmtree(run_dir)
        shutil.copytree(small, run_dir)
    finally:
        subprocess.run(["umount", str(mount)], capture_output=True)
    return {"tried": True, "tmpfs_kb": size_kb, "exit": proc.returncode,
            "stopped_cleanly": stopped, "message": message[:200],
            "rows_duplicated": damaged["duplicated"], "rows_different": damaged["different"]}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--samples", type=int, default=300, help="releases per size (default 300)")
    parser.add_argument("--chunk", type=int, default=20, help="releases per chunk (default 20)")
    parser.add_argument("--kills", type=int, default=20, help="SIGKILLs to deliver (default 20)")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--seed", type=int, default=0, help="labelling seed and fault schedule")
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--child", metavar="RUN_DIR", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        return child(args.child, args.samples, args.chunk, args.workers, args.seed)

    rng = random.Random(args.seed)
    scratch = Path(tempfile.mkdtemp(prefix="sbaes-faults-"))
    try:
        t0 = time.perf_counter()
        ref_dir = scratch / "reference"
        finish(ref_dir, args)
        duration = time.perf_counter() - t0
        ref_rows = rows(ref_dir)
        reference = {s: _sorted(t) for s, t in ref_rows.items()}
        log(f"reference: {args.samples} releases per size in {duration:.1f} s")

        totals = {"kills": 0, "recoveries": 0, "rows_lost": 0, "rows_duplicated": 0,
                  "rows_different": 0, "orphans": 0, "chunk_corruptions": 0,
                  "manifest_corruptions": 0, "completed_runs": 0, "identical": True}
        events: list[str] = []
        disk = {"tried": False, "why": "not reached"}
        run_no = 0
        owed_chunk = owed_manifest = 0
        while totals["kills"] < args.kills:
            run_no += 1
            run_dir = scratch / f"faulty-{run_no}"
            attempts = 0
            while totals["kills"] < args.kills and attempts < 4 * args.kills:
                attempts += 1
                proc = start(run_dir, args)
                time.sleep(rng.uniform(0.2, duration))
                if proc.poll() is not None:          # finished before the kill: run complete
                    proc.communicate()
                    break
                os.kill(proc.pid, signal.SIGKILL)    # the main process only: workers must notice
                proc.communicate()
                totals["kills"] += 1
                totals["orphans"] += orphans_after(proc.pid)
                fault = ""
                # every 4th kill a chunk, every 7th the manifest (or as soon as there is one)
                owed_chunk += totals["kills"] % 4 == 0
                owed_manifest += totals["kills"] % 7 == 0
                if owed_manifest:
                    fault = corrupt_manifest(run_dir) or ""
                    owed_manifest -= bool(fault)
                    totals["manifest_corruptions"] += bool(fault)
                elif owed_chunk:
                    fault = corrupt_chunk(run_dir, rng) or ""
                    owed_chunk -= bool(fault)
                    totals["chunk_corruptions"] += bool(fault)
                if not fault:
                    state = check(run_dir, reference, args.samples, complete=False)
                    totals["rows_duplicated"] += state["duplicated"]
                    totals["rows_different"] += state["different"] + state["extra"]
                events.append(f"kill {totals['kills']}" + (f", {fault}" if fault else ""))
                log(events[-1])
            finish(run_dir, args)
            final = check(run_dir, reference, args.samples, complete=True)
            totals["completed_runs"] += 1
            totals["recoveries"] += 1
            totals["rows_lost"] += final["lost"]
            totals["rows_duplicated"] += final["duplicated"]
            totals["rows_different"] += final["different"]
            same = all(_sorted(rows(run_dir)[s]).equals(reference[s]) for s in SIZES)
            totals["identical"] = totals["identical"] and same and final["lost"] == 0
            log(f"run {run_no} complete: lost {final['lost']}, duplicated {final['duplicated']}, "
                f"identical {same}")
        disk_dir = scratch / "disk-full"
        disk_dir.mkdir()
        for name in ("run.json", "description.lp", "limits.json"):
            shutil.copy(ref_dir / name, disk_dir / name)
        disk = disk_full(scratch, disk_dir, reference, args)
        log(f"disk full: {disk}")
        if disk["tried"]:
            finish(disk_dir, args)
            final = check(disk_dir, reference, args.samples, complete=True)
            same = all(_sorted(rows(disk_dir)[s]).equals(reference[s]) for s in SIZES)
            disk["resumed_identical"] = same and final["lost"] == 0
            totals["identical"] = totals["identical"] and disk["resumed_identical"] \
                and disk["stopped_cleanly"]
        totals["recoveries"] = (totals["kills"] + totals["chunk_corruptions"]
                                + totals["manifest_corruptions"] + int(disk["tried"])
                                if totals["identical"] else 0)
        totals["disk_full"] = disk
        totals["samples_per_size"], totals["chunk"] = args.samples, args.chunk
        totals["workers"], totals["seconds"] = args.workers, round(time.perf_counter() - t0, 1)
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    if args.json:
        print(json.dumps(totals))
    else:
        print(json.dumps(totals, indent=2))
    return 0 if totals["identical"] and not totals["orphans"] else 1


if __name__ == "__main__":
    sys.exit(main())
