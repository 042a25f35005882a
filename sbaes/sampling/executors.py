"""Where chunks are labelled: in this process, in a local process pool, or on a Ray cluster.

All executors share one small interface, ``map_unordered(fn, tasks)``, which
yields ``(task, fn(task))`` as results arrive and keeps at most
``2 × workers`` tasks in flight, so memory stays flat however many chunks a run
has. Results never depend on the executor: each task carries its own seed.

If the consumer stops early (an error, Ctrl-C, ``break``), outstanding work is
cancelled and running workers are stopped, so nothing keeps computing unseen.
"""
from __future__ import annotations

import abc
import logging
import multiprocessing
import signal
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


def _ignore_sigint() -> None:
    # Ctrl-C reaches the whole process group; only the parent decides what to do.
    signal.signal(signal.SIGINT, signal.SIG_IGN)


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
                                             initializer=_ignore_sigint)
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
            ray.init(address=address, num_cpus=num_cpus, include_dashboard=False,
                     log_to_driver=False, ignore_reinit_error=True, logging_level=logging.WARNING)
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
