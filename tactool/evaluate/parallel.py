"""Running independent tasks: in this process, in worker processes, or on a Dask cluster.

Algorithm 1 is 4 full models + 40 leave-one-out models per run, all independent, so it is a
list of tasks. :func:`run_tasks` returns their results in submission order whatever executes
them, so results do not depend on ``jobs`` or the scheduler. Each task limits BLAS/OpenMP to
one thread: the workers are the parallelism, and K-means' threads would oversubscribe the cores.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import Any

from tactool.errors import InputError

log = logging.getLogger(__name__)


def single_threaded(fn: Callable[..., Any], *args: Any) -> Any:
    """Call ``fn(*args)`` with native thread pools limited to 1 (a task body in a worker)."""
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # pragma: no cover - threadpoolctl comes with scikit-learn
        return fn(*args)
    with threadpool_limits(limits=1):
        return fn(*args)


def run_tasks(fn: Callable[..., Any], tasks: Sequence[tuple[Any, ...]], *, jobs: int = 1,
              scheduler: str | None = None, advance: Callable[[int], None] | None = None) -> list[Any]:  # fmt: skip
    """``[fn(*t) for t in tasks]``, computed by ``jobs`` processes or the Dask ``scheduler``.

    ``fn`` must be a module-level function (it is sent to other processes). ``advance(1)`` is
    called as each task finishes. ``scheduler`` is a Dask distributed address, e.g.
    ``tcp://127.0.0.1:8786``; it needs the optional ``dask`` extra.
    """
    advance = advance or (lambda n=1: None)
    results: list[Any] = [None] * len(tasks)
    if scheduler:
        return _run_dask(fn, tasks, scheduler, advance)
    if jobs <= 1 or len(tasks) <= 1:
        for i, t in enumerate(tasks):
            results[i] = fn(*t)
            advance(1)
        return results
    import multiprocessing

    # forkserver: workers do not inherit the parent's threads or open files (safe under Dask/pytest too)
    context = multiprocessing.get_context("forkserver")
    with ProcessPoolExecutor(max_workers=jobs, mp_context=context) as pool:
        futures = {pool.submit(single_threaded, fn, *t): i for i, t in enumerate(tasks)}
        for fut in as_completed(futures):
            results[futures[fut]] = fut.result()
            advance(1)
    return results


def _run_dask(fn: Callable[..., Any], tasks: Sequence[tuple[Any, ...]], scheduler: str,
              advance: Callable[[int], None]) -> list[Any]:  # fmt: skip
    try:
        from distributed import Client
        from distributed import as_completed as dask_completed
    except ImportError:
        raise InputError("--scheduler needs Dask: pip install 'tactool[dask]'") from None
    try:
        client = Client(scheduler, timeout="10s", set_as_default=False)
    except (OSError, TimeoutError) as exc:
        raise InputError(f"cannot reach the Dask scheduler at {scheduler}: {exc}") from None
    results: list[Any] = [None] * len(tasks)
    try:
        futures = [client.submit(single_threaded, fn, *t, pure=False) for t in tasks]
        index = {f.key: i for i, f in enumerate(futures)}
        for fut in dask_completed(futures, loop=client.loop):
            results[index[fut.key]] = fut.result()
            advance(1)
    finally:
        client.close()
    return results
