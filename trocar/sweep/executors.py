"""Where the runs of a sweep execute: in this process, on local processes, or on a Dask cluster.

Every executor runs the same function, ``run_chunk(tasks)``, on chunks of ``(index, key,
RunConfig)`` and yields the outcome rows of each chunk as it completes (any order). A run's result
depends only on its ``RunConfig`` (seed included), never on the executor or the order, so the
same sweep gives the same numbers everywhere.

- ``SerialExecutor()``: in this process (calibration, debugging, the single-process benchmark).
- ``LocalExecutor(workers=None)``: a process pool on all cores (default); each worker loads the
  robots once and keeps them (forked from a parent that already loaded them where it can).
- ``DaskExecutor(address)``: ``distributed.Client(address)`` on an existing cluster, or
  ``DaskExecutor(client=client)``. Needs ``pip install "dask[distributed]"``.
"""

from __future__ import annotations

import multiprocessing
import os
import socket
import threading
import time
import traceback
import warnings
from collections.abc import Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from typing import TYPE_CHECKING, Any, NamedTuple, Self

from trocar.errors import ConfigurationError

if TYPE_CHECKING:
    import distributed

    from trocar.run_config import RunConfig

__all__ = [
    "DaskExecutor",
    "LocalExecutor",
    "SerialExecutor",
    "Task",
    "make_executor",
    "run_chunk",
    "run_task",
]


class Task(NamedTuple):
    """One run to execute."""

    index: int  # type: ignore[assignment]  # the field shadows tuple.index, as it always did
    """The run's index in the sweep."""
    key: str
    """The run's key (``trocar.sweep.spec.run_key``)."""
    config: RunConfig
    """Its ``trocar.experiment.RunConfig``."""
    prefer_compiled: bool = True
    """Run it on the compiled loop when its configuration has one (the same results to
    round-off); False: the straightforward loop."""


_LOCAL = threading.local()


def _robots() -> dict[Any, Any]:
    """This thread's cache of loaded robots: a ``Robot`` holds Pinocchio scratch data, so threads
    (a Dask worker with several threads) must not share one."""
    cache = getattr(_LOCAL, "robots", None)
    if cache is None:
        cache = _LOCAL.robots = {}
    return cache


def warm(robot_names: Iterable[str]) -> None:
    """Load ``robot_names`` into this thread's cache (pool initializer; cheap when inherited)."""
    from trocar.robot import load_robot

    cache = _robots()
    for name in robot_names:
        if name and name not in cache:
            cache[name] = load_robot(name)


def _worker_name() -> str:
    return f"{socket.gethostname()}:{os.getpid()}:{threading.get_ident() % 10000}"


def run_task(task: Task) -> dict[str, Any]:
    """Run one task; returns its outcome row (never raises for a failing run): ``run_index``,
    ``run_key``, ``status`` ('ok', 'diverged', 'error'), ``error``, ``metrics`` (dict or None),
    ``simulated_time_s``, ``sim_wall_time_s``, ``wall_time_s``, ``cpu_time_s`` (CPU time of the
    run's thread), ``worker``."""
    from trocar.experiment import run_experiment

    t0 = time.perf_counter()
    c0 = time.thread_time()
    row: dict[str, Any] = {"run_index": task.index, "run_key": task.key, "worker": _worker_name()}
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            result = run_experiment(
                task.config, log_path=None, robots=_robots(), prefer_compiled=task.prefer_compiled
            )
    except Exception as exc:  # a failing run is a row, never the end of the sweep
        from trocar.errors import TrocarError

        error = f"{type(exc).__name__}: {exc}"
        if not isinstance(exc, TrocarError):
            error += "\n" + traceback.format_exc(limit=6)
        row.update(
            status="error",
            error=error,
            metrics=None,
            simulated_time_s=0.0,
            sim_wall_time_s=0.0,
        )
    else:
        row["metrics"] = None if result.metrics is None else result.metrics.as_dict()
        row["simulated_time_s"] = float(result.simulated_time_s)
        row["sim_wall_time_s"] = float(result.wall_time_s)
        if result.diverged is not None:
            d = result.diverged
            row.update(
                status="diverged",
                error=f"diverged at tick {d.step} (t = {d.time_s:.4f} s): {d.reason}",
            )
        else:
            row.update(status="ok", error="")
    row["wall_time_s"] = time.perf_counter() - t0
    row["cpu_time_s"] = time.thread_time() - c0
    return row


def run_chunk(tasks: list[Task]) -> list[dict[str, Any]]:
    """Run ``tasks`` in order in this process; one outcome row each."""
    return [run_task(t) for t in tasks]


class SerialExecutor:
    """Runs the chunks one after another in this process."""

    name = "serial"
    workers = 1

    def map_chunks(self, chunks: Iterable[list[Task]]) -> Iterator[list[dict[str, Any]]]:
        for chunk in chunks:
            yield run_chunk(chunk)

    def close(self) -> None:
        """Nothing to release."""

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class LocalExecutor(SerialExecutor):
    """A pool of ``workers`` processes (default: every core). At most ``2 × workers`` chunks are in
    flight, so an interruption loses only those."""

    name = "local"

    def __init__(self, workers: int | None = None, robot_names: Iterable[str] = ()) -> None:
        n = (os.cpu_count() or 1) if workers is None else int(workers)
        if n < 1:
            raise ConfigurationError(f"workers must be >= 1, got {workers}")
        self.workers = n
        self.robot_names = tuple(robot_names)
        self._pool: ProcessPoolExecutor | None = None

    def _ensure_pool(self) -> ProcessPoolExecutor:
        if self._pool is None:
            methods = multiprocessing.get_all_start_methods()
            # fork: workers inherit the imported modules and the parent's loaded robots
            ctx = multiprocessing.get_context("fork" if "fork" in methods else None)
            warm(self.robot_names)
            self._pool = ProcessPoolExecutor(
                max_workers=self.workers,
                mp_context=ctx,
                initializer=warm,
                initargs=(self.robot_names,),
            )
        return self._pool

    def map_chunks(self, chunks: Iterable[list[Task]]) -> Iterator[list[dict[str, Any]]]:
        pool = self._ensure_pool()
        it = iter(chunks)
        pending = set()
        try:
            for chunk in it:
                pending.add(pool.submit(run_chunk, chunk))
                if len(pending) >= 2 * self.workers:
                    break
            while pending:
                done, pending = wait(pending, return_when=FIRST_COMPLETED)
                for fut in done:
                    nxt = next(it, None)
                    if nxt is not None:
                        pending.add(pool.submit(run_chunk, nxt))
                    yield fut.result()
        finally:
            for fut in pending:
                fut.cancel()

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None


class DaskExecutor(SerialExecutor):
    """The chunks as tasks of a Dask cluster: ``DaskExecutor("tcp://host:8786")`` connects a
    ``distributed.Client``; ``DaskExecutor(client=c)`` uses (and does not close) ``c``."""

    name = "dask"

    def __init__(
        self, address: str | None = None, client: distributed.Client | None = None
    ) -> None:
        try:
            import distributed
        except ImportError as exc:
            raise ConfigurationError(
                'the Dask executor needs dask.distributed: pip install "dask[distributed]"'
            ) from exc
        if client is None and not address:
            raise ConfigurationError("DaskExecutor: give a scheduler address or a client")
        self._own = client is None
        if client is None:
            try:
                client = distributed.Client(address, timeout=30)
            except OSError as exc:
                raise ConfigurationError(
                    f"cannot reach the Dask scheduler at {address!r}: {exc}; start one with "
                    "`dask scheduler` and workers with `dask worker ADDRESS`"
                ) from exc
        self.client = client
        self.address = getattr(client.scheduler, "address", address)
        self._distributed = distributed

    @property
    def workers(self) -> int:  # type: ignore[override]  # read from the cluster, not set
        """Threads of the cluster (for chunk sizes and the time estimate)."""
        return max(1, sum(self.client.nthreads().values()))

    def map_chunks(self, chunks: Iterable[list[Task]]) -> Iterator[list[dict[str, Any]]]:
        it = iter(chunks)
        limit = 2 * self.workers
        futures = [self.client.submit(run_chunk, c, pure=False) for c in _take(it, limit)]
        ac = self._distributed.as_completed(futures)
        try:
            for fut in ac:
                for c in _take(it, 1):
                    futures.append(self.client.submit(run_chunk, c, pure=False))
                    ac.add(futures[-1])
                yield fut.result()
        finally:
            for fut in futures:
                if not fut.done():
                    fut.cancel()

    def close(self) -> None:
        if self._own:
            self.client.close()


def _take(it: Iterator[Any], n: int) -> list[Any]:
    out = []
    for _ in range(n):
        x = next(it, None)
        if x is None:
            break
        out.append(x)
    return out


def make_executor(
    workers: int | None = None, dask: str | None = None, robot_names: Iterable[str] = ()
) -> SerialExecutor:
    """The executor the CLI options name: Dask at ``dask``, else ``workers`` local processes
    (1: in this process)."""
    if dask:
        return DaskExecutor(dask)
    if workers == 1:
        return SerialExecutor()
    return LocalExecutor(workers, robot_names=robot_names)
