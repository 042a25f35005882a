"""Where chunks are labelled: in this process, in a local process pool, or on a Ray cluster.

All executors share one small interface, ``map_unordered(fn, tasks)``, which
yields ``(task, fn(task))`` as results arrive and keeps at most
``2 × workers`` tasks in flight, so memory stays flat however many chunks a run
has. Results never depend on the executor: each task carries its own seed.

If the consumer stops early (an error, Ctrl-C, ``break``), outstanding work is
cancelled and running workers are stopped, so nothing keeps computing unseen.
If the main process is killed outright (SIGKILL, out of memory), each local
worker notices within moments and exits: its parent is the forkserver, so it
watches the main process itself (a pidfd), and dies with the forkserver
(``PR_SET_PDEATHSIG``); the forkserver and the resource tracker then exit once
no process holds their pipes.
"""
from __future__ import annotations

import abc
import ctypes
import logging
import multiprocessing
import os
import select
import signal
import socket
import sys
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from itertools import islice
from typing import Any, TypeVar

from sbaes.errors import SbaesError, SbaesValueError

T = TypeVar("T")
R = TypeVar("R")

IN_FLIGHT_PER_WORKER = 2


def _note(exc: BaseException, task: Any) -> None:
    name = getattr(task, "name", None) or repr(task)
    if hasattr(exc, "add_note"):
        exc.add_note(f"(while labelling {name})")


class Executor(abc.ABC):
    """Runs a picklable top-level ``fn`` over tasks; use as a context manager."""

    workers: int

    @abc.abstractmethod
    def map_unordered(self, fn: Callable[[T], R], tasks: Iterable[T]) -> Iterator[tuple[T, R]]:
        """Yield ``(task, fn(task))`` in completion order; an exception in ``fn`` is re-raised here."""

    def close(self) -> None:
        """Release workers; idempotent."""

    def terminate(self) -> None:
        """Stop workers at once, abandoning running tasks (used on Ctrl-C); idempotent."""
        self.close()

    def __enter__(self) -> Executor:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is not None and issubclass(exc_type, KeyboardInterrupt):
            self.terminate()
        else:
            self.close()


PARENT_POLL_SECONDS = 0.5
_PR_SET_PDEATHSIG = 1


def _die_with_parent() -> None:
    """Ask Linux to SIGKILL this process when its parent (the forkserver) exits."""
    if not sys.platform.startswith("linux"):
        return
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    except (OSError, AttributeError):  # pragma: no cover - no usable libc
        pass


def _watch(pid: int) -> None:
    """Exit this process as soon as the process ``pid`` is gone.

    A pool worker's parent is the forkserver, which outlives a SIGKILLed main
    process; without this a worker would compute on for as long as it has work."""
    try:
        fd = os.pidfd_open(pid)
    except (AttributeError, OSError):
        fd = None
    if fd is not None:
        # A pidfd becomes readable when the process exits, and survives pid reuse.
        select.select([fd], [], [])
        os._exit(1)
    while True:  # pragma: no cover - kernels before 5.3
        time.sleep(PARENT_POLL_SECONDS)
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            os._exit(1)
        except PermissionError:
            pass


def _worker_init(main_pid: int) -> None:
    # Ctrl-C reaches the whole process group; only the parent decides what to do.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _die_with_parent()
    if os.getppid() == 1 or not _alive(main_pid):
        os._exit(1)
    threading.Thread(target=_watch, args=(main_pid,), name="sbaes-parent-watch",
                     daemon=True).start()


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _check_workers(workers: Any) -> int:
    if not isinstance(workers, int) or isinstance(workers, bool) or workers < 1:
        raise SbaesValueError(f"The 'workers' parameter must be an int >= 1. Got {workers!r} instead.")
    return workers


class LocalExecutor(Executor):
    """In-process for ``workers == 1`` (simplest to debug), else a forkserver process pool.

    Never ``fork``: pybullet clients and threads do not survive it.
    """

    def __init__(self, workers: int = 1) -> None:
        self.workers = _check_workers(workers)
        self._pool: ProcessPoolExecutor | None = None

    def _get_pool(self) -> ProcessPoolExecutor:
        if self._pool is None:
            self._pool = ProcessPoolExecutor(max_workers=self.workers,
                                             mp_context=multiprocessing.get_context("forkserver"),
                                             initializer=_worker_init,
                                             initargs=(os.getpid(),))
        return self._pool

    def map_unordered(self, fn, tasks):
        if self.workers == 1:
            for task in tasks:
                try:
                    result = fn(task)
                except Exception as exc:
                    _note(exc, task)
                    raise
                yield task, result
            return
        yield from self._map_pool(fn, iter(tasks))

    def _map_pool(self, fn, tasks: Iterator):
        pool = self._get_pool()
        limit = IN_FLIGHT_PER_WORKER * self.workers
        pending: dict[Future, Any] = {}
        finished = False
        try:
            for task in islice(tasks, limit):
                pending[pool.submit(fn, task)] = task
            while pending:
                done, _ = wait(pending, return_when=FIRST_COMPLETED)
                for future in done:
                    task = pending.pop(future)
                    try:
                        result = future.result()
                    except BrokenProcessPool as exc:
                        raise SbaesError(f"a labelling worker died unexpectedly while labelling "
                                         f"{getattr(task, 'name', task)}; finished chunks are kept, "
                                         f"run again to resume") from exc
                    except Exception as exc:
                        _note(exc, task)
                        raise
                    for follow in islice(tasks, 1):
                        pending[pool.submit(fn, follow)] = follow
                    yield task, result
            finished = True
        finally:
            if not finished:
                self.terminate()

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def terminate(self) -> None:
        pool, self._pool = self._pool, None
        if pool is None:
            return
        if hasattr(pool, "terminate_workers"):  # Python >= 3.14
            pool.terminate_workers()
            return
        # Kill the workers first, then shut down: the pool's manager thread sees
        # them die and exits.  The other order can leave it waiting forever on a
        # result pipe, and the interpreter then hangs at exit joining it.
        processes = list((getattr(pool, "_processes", None) or {}).values())
        for process in processes:
            process.terminate()
        for process in processes:
            process.join(timeout=5)
        pool.shutdown(wait=True, cancel_futures=True)

    def __repr__(self) -> str:
        return f"LocalExecutor(workers={self.workers})"


CONNECT_TIMEOUT = 3.0


def check_reachable(address: str, timeout: float = CONNECT_TIMEOUT) -> None:
    """Refuse within ``timeout`` seconds a Ray address nothing listens on (``ray.init``
    would retry for half a minute, then fail with a traceback)."""
    if address in ("auto", "local"):
        return
    hostport = address.split("://", 1)[1] if "://" in address else address
    host, sep, port_text = hostport.rpartition(":")
    if not sep or not host or not port_text.isdigit() or not 0 < int(port_text) < 65536:
        raise SbaesValueError(f"--address: expected host:port (or ray://host:port, auto), "
                              f"got {address!r}")
    try:
        socket.create_connection((host.strip("[]"), int(port_text)), timeout=timeout).close()
    except OSError as exc:
        reason = "timed out" if isinstance(exc, TimeoutError) else (exc.strerror or str(exc))
        raise SbaesError(f"cannot reach the Ray cluster at {address} ({reason} after at "
                         f"most {timeout:g} s); is it running?") from None
    if "://" not in address:
        _ask_gcs(address, timeout)


def _ask_gcs(address: str, timeout: float) -> None:
    """Ask the GCS at ``address`` for its cluster id, the first call ``ray.init`` makes:
    something else listening there (a proxy, another service) is refused at once."""
    try:
        import grpc
        from ray.core.generated import gcs_service_pb2, gcs_service_pb2_grpc
    except ImportError:  # pragma: no cover - Ray without its generated stubs
        return
    channel = grpc.insecure_channel(address)
    try:
        gcs_service_pb2_grpc.NodeInfoGcsServiceStub(channel).GetClusterId(
            gcs_service_pb2.GetClusterIdRequest(), timeout=timeout)
    except grpc.RpcError as exc:
        detail = " ".join((exc.details() or "").split())[:120]
        raise SbaesError(f"no Ray cluster answers at {address} ({exc.code().name}: {detail})"
                         ) from None
    finally:
        channel.close()


def _call(fn, task):
    return fn(task)


class RayExecutor(Executor):
    """Tasks as Ray remote calls; connects to ``address`` or starts a local Ray instance.

    Ray is imported here, not at module import, since it is an optional extra.
    A Ray instance this executor started is shut down by ``close``.
    """

    def __init__(self, address: str | None = None, num_cpus: int | None = None) -> None:
        try:
            import ray
        except ImportError as exc:
            raise SbaesError("the ray executor needs the 'ray' extra: pip install 'sbaes[ray]'") from exc
        if num_cpus is not None:
            _check_workers(num_cpus)
        self._ray = ray
        self._started = False
        if not ray.is_initialized():
            if address is not None:
                check_reachable(address)
            try:
                ray.init(address=address, num_cpus=num_cpus, include_dashboard=False,
                         log_to_driver=False, ignore_reinit_error=True,
                         logging_level=logging.WARNING)
            except (ConnectionError, TimeoutError, ValueError) as exc:
                raise SbaesError(f"cannot use the Ray cluster at {address or 'a local instance'}: "
                                 f"{' '.join(str(exc).split())[:200]}") from None
            self._started = True
        cpus = int(ray.cluster_resources().get("CPU", 1))
        self.workers = max(1, cpus if num_cpus is None or address is not None else min(cpus, num_cpus))
        self._remote = ray.remote(num_cpus=1, max_retries=0)(_call)

    def map_unordered(self, fn, tasks):
        ray = self._ray
        tasks = iter(tasks)
        fn_ref = ray.put(fn)
        limit = IN_FLIGHT_PER_WORKER * self.workers
        pending: dict[Any, Any] = {}
        finished = False
        try:
            for task in islice(tasks, limit):
                pending[self._remote.remote(fn_ref, task)] = task
            while pending:
                done, _ = ray.wait(list(pending), num_returns=1)
                for ref in done:
                    task = pending.pop(ref)
                    try:
                        result = ray.get(ref)
                    except ray.exceptions.RayTaskError as exc:
                        cause = exc.as_instanceof_cause()
                        _note(cause, task)
                        raise cause from None
                    except ray.exceptions.RayError as exc:
                        raise SbaesError(f"a Ray worker failed while labelling "
                                         f"{getattr(task, 'name', task)} ({type(exc).__name__}); "
                                         f"finished chunks are kept, run again to resume") from exc
                    for follow in islice(tasks, 1):
                        pending[self._remote.remote(fn_ref, follow)] = follow
                    yield task, result
            finished = True
        finally:
            if not finished:
                for ref in pending:
                    ray.cancel(ref, force=True)

    def close(self) -> None:
        if self._started:
            self._started = False
            self._ray.shutdown()

    def __repr__(self) -> str:
        return f"RayExecutor(workers={self.workers})"


EXECUTORS = ("local", "ray")


def make_executor(kind: str, workers: int = 1, address: str | None = None) -> Executor:
    """The executor named ``kind``: ``local`` (``workers`` processes) or ``ray`` (``address`` or a local instance).

    For Ray, ``workers`` caps the CPUs of a locally started instance; with an
    ``address`` the cluster's own CPUs are used.
    """
    if kind == "local":
        if address is not None:
            raise SbaesValueError("The 'address' parameter only applies to the ray executor.")
        return LocalExecutor(workers)
    if kind == "ray":
        _check_workers(workers)
        return RayExecutor(address=address, num_cpus=None if address else workers)
    raise SbaesValueError(f"The executor must be one of {list(EXECUTORS)}. Got {kind!r} instead.")
