"""Where many independent jobs run: in this process, in a local pool of processes, or on a Dask
distributed cluster, behind one function, :func:`run_jobs`.

``run_jobs(function, jobs, execution, common)`` calls ``function(common, job)`` for every job
and yields ``(index, result)`` as each one finishes. ``common`` is data every job reads (the
benchmark's scenarios, say): it is sent once to each worker, not once per job. The jobs start
in the order given (a pool hands them out in that order; on a cluster the earlier job has the
higher priority), so a caller that wants the longest first puts them first.

The result of a job does not depend on where it ran: a job gets everything it needs from
``common`` and itself, and leaves nothing behind for the next one. Local workers are spawned,
not forked, so that a worker never inherits the threads of a parent that has loaded torch or
numba (a forked child can deadlock on their locks).

Dask (``pip install "mappohr[cluster]"``) is imported only when a cluster address is given.
"""

from __future__ import annotations

import multiprocessing
import uuid
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass
from typing import Any, Callable, Iterator, Sequence

from .errors import InputError

CLUSTER_EXTRA = 'pip install "mappohr[cluster]"'


@dataclass(frozen=True)
class Execution:
    """Where jobs run: ``cluster`` (a Dask scheduler address such as ``tcp://host:8786``), else
    ``workers`` local processes; one worker runs the jobs in this process, one after another."""

    workers: int = 1
    cluster: str | None = None

    def __post_init__(self):
        if self.workers < 1:
            raise InputError.one("--workers", "", f"expected at least 1 worker, got {self.workers}")

    def describe(self) -> str:
        """A few words for people: where the jobs run."""
        if self.cluster:
            return f"the Dask cluster at {self.cluster}"
        return "this process" if self.workers == 1 else f"{self.workers} local worker processes"


def run_jobs(function: Callable[[Any, Any], Any], jobs: Sequence, execution: Execution = Execution(),
             common: Any = None) -> Iterator[tuple[int, Any]]:
    """``(index, function(common, jobs[index]))`` for every job, as each finishes. A job that raises
    stops the run: the exception comes out here and the jobs not yet started are cancelled.
    ``function`` must be importable by name (a module-level function) for workers to call it."""
    if not jobs:
        return iter(())
    if execution.cluster:
        return _on_cluster(function, jobs, execution.cluster, common)
    if execution.workers == 1:
        return ((i, function(common, job)) for i, job in enumerate(jobs))
    return _in_pool(function, jobs, min(execution.workers, len(jobs)), common)


# --- a local pool -----------------------------------------------------------------------------

_COMMON: Any = None  # a pool worker's copy of ``common``, set once when the worker starts


def _remember(common: Any) -> None:
    global _COMMON
    _COMMON = common


def _call_with_common(function: Callable, job: Any) -> Any:
    return function(_COMMON, job)


def _in_pool(function: Callable, jobs: Sequence, workers: int, common: Any) -> Iterator[tuple[int, Any]]:
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"),
                               initializer=_remember, initargs=(common,))
    try:
        # The pool's queue is first in, first out: submitted in order, the jobs start in order.
        pending = {pool.submit(_call_with_common, function, job): i for i, job in enumerate(jobs)}
        while pending:
            done, _ = wait(pending, return_when=FIRST_COMPLETED)
            for future in sorted(done, key=pending.get):
                yield pending.pop(future), future.result()
    finally:  # a failure, Ctrl-C or a caller that stops reading: cancel what has not started
        pool.shutdown(wait=True, cancel_futures=True)


# --- a Dask cluster ---------------------------------------------------------------------------

@dataclass(frozen=True)
class _Box:
    """``common`` wrapped, so that Dask scatters it as one object (it splits lists and dicts)."""

    value: Any


def _call_unboxed(function: Callable, box: _Box, job: Any) -> Any:
    return function(box.value, job)


def connect(address: str, timeout: float = 30.0):
    """A ``distributed.Client`` on the scheduler at ``address``; a clear one-line error when Dask
    is not installed or the scheduler does not answer within ``timeout`` seconds."""
    try:
        import distributed
    except ImportError:
        raise InputError.one("--cluster", "", f"needs Dask distributed, which is not installed: "
                             f"{CLUSTER_EXTRA}") from None
    try:
        return distributed.Client(address, timeout=timeout, set_as_default=False)
    except (OSError, TimeoutError, ValueError) as err:
        raise InputError.one("--cluster", "", f"no Dask scheduler answers at {address}: {err}") from None


def _on_cluster(function: Callable, jobs: Sequence, address: str, common: Any) -> Iterator[tuple[int, Any]]:
    import distributed

    client = connect(address)
    futures: list = []
    try:
        # Every worker gets ``common`` once; the tasks refer to it.
        shared = client.scatter(_Box(common), broadcast=True, hash=False)
        run = uuid.uuid4().hex[:8]  # task keys of this run only: two runs on one cluster never mix
        futures = [client.submit(_call_unboxed, function, shared, job, key=f"mappohr-{run}-{i}", pure=False,
                                 priority=len(jobs) - i) for i, job in enumerate(jobs)]
        index = {future.key: i for i, future in enumerate(futures)}
        for future in distributed.as_completed(futures, loop=client.loop):
            yield index[future.key], future.result()
    finally:
        client.cancel(futures)
        client.close()
