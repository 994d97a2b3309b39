"""Where the work of one run executes: worker processes on the machine's other cores, or this process.

``dualarm run`` splits its job into tasks (each controller run, each controller's stability prediction, each
plot, the animation) and hands them to :func:`executor`: a ``concurrent.futures.ProcessPoolExecutor`` of
forked workers (forked before this process opens an FMU, so none is shared; each worker opens its own
on its first simulation, :func:`worker_fmu`, and closes it when it exits), or, for one job, an
:class:`InlineExecutor` that runs each task when it is submitted, in this process (a batch's workers, which
are already one per core). The results do not depend on where a task ran: every task is a pure function of
its arguments.

Interrupts: workers ignore SIGINT (Ctrl-C reaches the whole process group; the parent decides), and the parent,
unwinding from Ctrl-C or SIGTERM, cancels what has not started and waits for the tasks running (a controller
run or a plot: about a second).
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import multiprocessing as mp
import os
import signal
from multiprocessing.util import Finalize
from pathlib import Path
from typing import Any, Callable, Iterator

#: FMU path -> (the open PlantFMU of this process, the finaliser that closes it at exit or None if not ours)
_FMUS: dict[str, tuple[Any, Finalize | None]] = {}


class InlineExecutor(cf.Executor):
    """An executor that runs each task in this process when it is submitted (a future already done)."""

    def submit(self, fn: Callable, /, *args: Any, **kwargs: Any) -> cf.Future:
        future: cf.Future = cf.Future()
        try:
            future.set_result(fn(*args, **kwargs))
        except Exception as exc:  # handed to whoever waits on the future, as a process pool would
            future.set_exception(exc)
        return future


def available_cores() -> int:
    """Cores this process may run on (its CPU affinity)."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def _worker_start() -> None:
    from threadpoolctl import threadpool_limits

    # each worker is one core's worth: BLAS threads of their own would spin-wait against the other workers
    threadpool_limits(limits=1)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    _FMUS.clear()          # a forked worker owns no FMU of its parent


@contextlib.contextmanager
def executor(jobs: int, fmu: Any = None, fmu_path: Path | None = None) -> Iterator[cf.Executor]:
    """An executor for one run's tasks: ``jobs`` forked worker processes, or this process when ``jobs`` <= 1 or
    the platform cannot fork. ``fmu`` (an open PlantFMU of ``fmu_path``) is used by tasks run in this process."""
    if fmu is not None and fmu_path is not None:
        _FMUS[str(fmu_path)] = (fmu, None)           # the caller's: used, never closed here
    if jobs <= 1 or "fork" not in mp.get_all_start_methods():
        try:
            yield InlineExecutor()
        finally:
            if fmu is not None:
                _FMUS.pop(str(fmu_path), None)
            else:
                close_fmus()
        return
    pool = cf.ProcessPoolExecutor(max_workers=jobs, mp_context=mp.get_context("fork"), initializer=_worker_start)
    try:
        yield pool
    except BaseException:
        pool.shutdown(wait=True, cancel_futures=True)
        raise
    else:
        pool.shutdown(wait=True)


def worker_fmu(fmu_path: Path) -> Any:
    """This process's open PlantFMU of ``fmu_path`` (opened on first use, closed when the process exits)."""
    key = str(fmu_path)
    if key not in _FMUS:
        from dualarm.fmi import PlantFMU

        fmu = PlantFMU(Path(fmu_path), instance_name=f"plant-{os.getpid()}")
        _FMUS[key] = (fmu, Finalize(fmu, fmu.close, exitpriority=10))   # run by multiprocessing at a worker's exit
    return _FMUS[key][0]


def close_fmus() -> None:
    """Close the FMUs :func:`worker_fmu` opened in this process (not a caller's)."""
    while _FMUS:
        _, (_, close) = _FMUS.popitem()
        if close is not None:
            close()
