"""Where many independent jobs run: in this process, in a local pool of processes, or on a Dask
distributed cluster, behind one function, :func:`run_jobs`.

``run_jobs(function, jobs, execution, common)`` calls ``function(common, job)`` for every job
and yields ``(index, result)`` as each one finishes; :class:`Workers` keeps the same workers
for several rounds of jobs (a training's rollouts, one round per update). ``common`` is data
every job reads (the benchmark's scenarios, say): it is sent once to each worker, not once
per job. The jobs start in the order given (a pool hands them out in that order; on a cluster
the earlier job has the higher priority), so a caller that wants the longest first puts them
first.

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
    if not execution.cluster and execution.workers > 1:
        execution = Execution(min(execution.workers, len(jobs)))
    return _run_once(function, jobs, execution, common)


def _run_once(function, jobs, execution, common):
    with Workers(execution, common) as workers:
        yield from workers.run(function, jobs)


class Workers:
    """The workers of one :class:`Execution`, kept for several rounds of jobs (a training's
    rollouts, one round per update): ``with Workers(execution, common) as w: w.run(f, jobs)``.
    ``common`` goes to each worker once, when it starts; a worker process lives until the end of
    the ``with``, so that what a job keeps in its process (built environments) serves the next."""

    def __init__(self, execution: Execution = Execution(), common: Any = None):
        self.execution, self.common = execution, common
        self._pool = self._client = self._shared = None

    def __enter__(self) -> "Workers":
        if self.execution.cluster:
            self._client = connect(self.execution.cluster)
            # Every worker gets ``common`` once; the tasks refer to it.
            self._shared = self._client.scatter(_Box(self.common), broadcast=True, hash=False)
        elif self.execution.workers > 1:
            self._pool = ProcessPoolExecutor(max_workers=self.execution.workers,
                                             mp_context=multiprocessing.get_context("spawn"),
                                             initializer=_remember, initargs=(self.common,))
        return self

    def __exit__(self, *exc) -> None:
        if self._pool is not None:  # a failure, Ctrl-C or a caller that stopped reading: cancel the rest
            self._pool.shutdown(wait=True, cancel_futures=True)
        if self._client is not None:
            self._client.close()

    def run(self, function: Callable[[Any, Any], Any], jobs: Sequence) -> Iterator[tuple[int, Any]]:
        """``(index, function(common, jobs[index]))`` for every job, as each finishes (see :func:`run_jobs`)."""
        if self._client is not None:
            return _on_cluster(self._client, self._shared, function, jobs)
        if self._pool is not None:
            return _in_pool(self._pool, function, jobs)
        return ((i, function(self.common, job)) for i, job in enumerate(jobs))


# --- a local pool -----------------------------------------------------------------------------

_COMMON: Any = None  # a pool worker's copy of ``common``, set once when the worker starts


def _remember(common: Any) -> None:
    global _COMMON
    _COMMON = common


def _call_with_common(function: Callable, job: Any) -> Any:
    return function(_COMMON, job)


def _in_pool(pool: ProcessPoolExecutor, function: Callable, jobs: Sequence) -> Iterator[tuple[int, Any]]:
    # The pool's queue is first in, first out: submitted in order, the jobs start in order.
    pending = {pool.submit(_call_with_common, function, job): i for i, job in enumerate(jobs)}
    try:
        while pending:
            done, _ = wait(pending, return_when=FIRST_COMPLETED)
            for future in sorted(done, key=pending.get):
                yield pending.pop(future), future.result()
    finally:  # the caller stopped reading, or a job failed: the rest is not started
        for future in pending:
            future.cancel()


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


def _on_cluster(client, shared, function: Callable, jobs: Sequence) -> Iterator[tuple[int, Any]]:
    import distributed

    futures: list = []
    try:
        run = uuid.uuid4().hex[:8]  # task keys of this round only: two rounds or runs on one cluster never mix
        futures = [client.submit(_call_unboxed, function, shared, job, key=f"mappohr-{run}-{i}", pure=False,
                                 priority=len(jobs) - i) for i, job in enumerate(jobs)]
        index = {future.key: i for i, future in enumerate(futures)}
        for future in distributed.as_completed(futures, loop=client.loop):
            yield index[future.key], future.result()
    finally:
        client.cancel(futures)
