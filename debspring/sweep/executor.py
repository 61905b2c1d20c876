"""Independent tasks on dask.distributed: a LocalCluster on this machine, or a given cluster.

* ``Executor(workers=N)`` starts a :class:`distributed.LocalCluster` of N worker processes
  with one thread each and BLAS pinned to one thread (``OPENBLAS_NUM_THREADS``,
  ``OMP_NUM_THREADS``, ``MKL_NUM_THREADS`` = 1 in every worker's environment, set before
  the worker starts): a task is one core's work, with no oversubscription.
* ``Executor(scheduler="tcp://host:8786")`` connects to a running cluster (its workers,
  their threads and environment are that cluster's).
* ``Executor()`` with neither runs every task here, one after another (the serial path;
  dask is not imported).

A worker that dies mid-task (killed, out of memory) is restarted by its nanny and the
scheduler gives the task to another worker; a task that has been on ``allowed_failures + 1``
workers that died is given up (:class:`distributed.KilledWorker`), which
:meth:`Executor.as_completed` returns as that task's error while the others go on. A task
that raises is retried ``retries`` times (the dask ``retries=`` of ``Client.submit``).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator, Sequence
from typing import Any

#: What :meth:`Executor.as_completed` yields: (job index, result, error or None).
Outcome = tuple[int, Any, "BaseException | None"]
#: Environment of every LocalCluster worker: one BLAS / OpenMP thread.
PINNED_ENV = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


class Executor:
    """Runs independent tasks serially, on a LocalCluster, or on a given scheduler.

    Parameters
    ----------
    workers : int, optional
        Worker processes of the LocalCluster (>= 1). Ignored with ``scheduler``.
    scheduler : str, optional
        Address of a running dask scheduler, e.g. ``"tcp://10.0.0.5:8786"``.
    allowed_failures : int, optional
        LocalCluster only: how many dying workers a task may take with it before it is
        given up (default: dask's ``distributed.scheduler.allowed-failures``, 3).

    Use as a context manager; with neither ``workers`` nor ``scheduler`` it is serial.
    """

    def __init__(self, workers: int | None = None, scheduler: str | None = None,
                 allowed_failures: int | None = None) -> None:
        if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int)
                                    or workers < 1):
            raise ValueError(f"workers must be an integer >= 1, got {workers!r}")
        if scheduler is not None and (not isinstance(scheduler, str) or not scheduler.strip()):
            raise ValueError(f"scheduler must be a scheduler address such as "
                             f"'tcp://host:8786', got {scheduler!r}")
        if allowed_failures is not None and (not isinstance(allowed_failures, int)
                                             or allowed_failures < 0):
            raise ValueError(f"allowed_failures must be an integer >= 0, got {allowed_failures!r}")
        self.workers = workers
        self.scheduler = scheduler
        self.allowed_failures = allowed_failures
        self.client = None
        self._cluster = None

    @property
    def serial(self) -> bool:
        """True when tasks run in this process."""
        return self.workers is None and self.scheduler is None

    @property
    def local(self) -> bool:
        """True when this executor started its own LocalCluster."""
        return self.scheduler is None and self.workers is not None

    def __enter__(self) -> "Executor":
        if self.serial:
            return self
        try:
            from distributed import Client
        except ImportError as exc:
            raise ImportError("a dask executor needs dask.distributed: pip install "
                              "'debspring[sweep]'") from exc
        if self.scheduler is not None:
            self.client = Client(self.scheduler)
        else:
            self._cluster = _local_cluster(self.workers, self.allowed_failures)
            self.client = Client(self._cluster)
        return self

    def __exit__(self, *exc: object) -> None:
        if self.client is not None:
            self.client.close()
        if self._cluster is not None:
            self._cluster.close()
        self.client = self._cluster = None

    def n_workers(self) -> int:
        """Workers connected now (1 when serial)."""
        if self.client is None:
            return 1
        return len(self.client.scheduler_info()["workers"])

    def worker_pids(self) -> dict[str, int]:
        """Process id of every worker, by address (this process when serial)."""
        if self.client is None:
            return {"serial": os.getpid()}
        return self.client.run(os.getpid)

    def describe(self) -> str:
        """One line saying where the tasks run."""
        if self.serial:
            return "serially in one process"
        if self.local:
            return (f"a dask LocalCluster of {self.workers} worker processes, 1 thread each, "
                    "BLAS pinned to 1 thread")
        return f"the dask cluster at {self.scheduler} ({self.n_workers()} workers)"

    def as_completed(self, fn: Callable[..., Any], jobs: Sequence[tuple], retries: int = 0,
                     priority: Sequence[float] | None = None,
                     max_in_flight: int | None = None) -> Iterator[Outcome]:
        """Run ``fn(*job)`` for every job; yield ``(index, result, error)`` as each finishes.

        ``error`` is the exception a task ended with (after its retries), or a
        :class:`distributed.KilledWorker` when dask gave it up; ``result`` is then None.
        ``priority`` (higher first) orders the queue; ``max_in_flight`` caps how many tasks
        are submitted at once (e.g. one per core for timed runs). Serially the jobs run in
        order and an exception is yielded the same way. Leaving the loop early (or Ctrl-C)
        cancels the tasks not finished.
        """
        if self.client is None:
            for i, job in enumerate(jobs):
                try:
                    yield i, fn(*job), None
                except Exception as exc:  # the caller decides; the same contract as dask's
                    yield i, None, exc
            return
        yield from self._distributed(fn, jobs, retries, priority, max_in_flight)

    def _distributed(self, fn, jobs, retries, priority, max_in_flight):
        from distributed import as_completed
        order = list(range(len(jobs)))
        if priority is not None:
            order.sort(key=lambda i: -priority[i])
        limit = len(order) if max_in_flight is None else max(1, int(max_in_flight))
        index: dict[str, int] = {}
        outstanding: dict[str, Any] = {}
        pending = iter(order)

        def submit(i: int):
            fut = self.client.submit(fn, *jobs[i], retries=retries, pure=False,
                                     priority=0 if priority is None else priority[i])
            index[fut.key] = i
            outstanding[fut.key] = fut
            return fut
        queue = as_completed([submit(i) for _, i in zip(range(limit), pending)])
        try:
            for fut in queue:
                i = index[fut.key]
                if fut.status == "finished":
                    value, error = fut.result(), None
                else:
                    value, error = None, fut.exception()
                del outstanding[fut.key]
                fut.release()
                nxt = next(pending, None)
                if nxt is not None:
                    queue.add(submit(nxt))
                yield i, value, error
        finally:
            if outstanding:
                self.client.cancel(list(outstanding.values()))

    def map(self, fn: Callable[..., Any], jobs: Sequence[tuple],
            priority: Sequence[float] | None = None, max_in_flight: int | None = None,
            progress: str | None = None) -> list[Any]:
        """``[fn(*job) for job in jobs]``, run on the executor; the first error is raised."""
        from tqdm import tqdm
        results: list[Any] = [None] * len(jobs)
        bar = tqdm(total=len(jobs), desc=progress, disable=progress is None, leave=False)
        try:
            for i, value, error in self.as_completed(fn, jobs, 0, priority, max_in_flight):
                if error is not None:
                    raise error
                results[i] = value
                bar.update()
        finally:
            bar.close()
        return results


def _local_cluster(workers: int, allowed_failures: int | None):
    """A LocalCluster of ``workers`` one-thread processes with BLAS pinned to one thread,
    each given one task at a time: with dask's default worker saturation (1.1) a worker
    may hold a second task queued behind its running one, and a worker that dies then
    takes that task down with it (seen: an invalid point of the sweep's failure test
    marked 'worker-died' beside the point that killed its worker)."""
    import dask
    from distributed import LocalCluster
    settings: dict[str, Any] = {"distributed.nanny.pre-spawn-environ": dict(
        dask.config.get("distributed.nanny.pre-spawn-environ", {}), **PINNED_ENV),
        "distributed.scheduler.worker-saturation": 1.0}
    if allowed_failures is not None:
        settings["distributed.scheduler.allowed-failures"] = allowed_failures
    with dask.config.set(settings):
        return LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                            dashboard_address=":0", env=dict(PINNED_ENV))
