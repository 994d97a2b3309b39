"""Running a batch's runs: the work of one run in a worker, and a pool of worker processes.

Workers are forked from a multiprocessing *fork server* that has imported :data:`PRELOAD` (the run
loop, the report, the FMU layer: numpy, pandas, pydantic, scipy, fmpy) once, so a worker starts
in milliseconds instead of re-importing them for ~1 s (a spawned interpreter did). The server
is a fresh single-threaded interpreter, never a fork of the caller, so none of the caller's
threads or open FMUs leak into a worker. :func:`start_fork_server` starts it early (``dualarm
batch`` does so first thing), so its imports overlap the caller's own work.

A worker opens a *session* once (the real one loads the FMU, ``FMUSession``) and runs many
configs through it; ``run_experiment`` resets the FMU between runs (``PlantFMU.initialize``).
Only the session *factory* (a class or top-level function, pickled by reference) and the FMU's
path cross the process boundary, never an FMU object. Any factory with the ``Session`` shape
works, which is how the tests run the executors without simulating.
"""

from __future__ import annotations

import multiprocessing as mp
from multiprocessing import forkserver
import os
import signal
import socket
import time
import traceback
from collections import deque
from dataclasses import dataclass, field
from multiprocessing.connection import Connection, wait
from pathlib import Path
from typing import Callable, Iterable, Protocol

from dualarm.config import ExperimentConfig

POLL_SECONDS = 0.2
SHUTDOWN_SECONDS = 10.0
PARENT_CHECK_SECONDS = 2.0
PREFETCH = 2        # tasks held by a worker: the one it runs and the next
#: Modules the fork server imports once for every worker (what a run needs; see the module docstring).
PRELOAD = ("dualarm.batch.executors", "dualarm.experiment", "dualarm.fmi")
_CONTEXT = mp.get_context("forkserver")
_CONTEXT.set_forkserver_preload(list(PRELOAD))


def start_fork_server() -> None:
    """Start the workers' fork server now, if it is not running; returns at once (it imports in the background)."""
    forkserver.ensure_running()


class Session(Protocol):
    """What a worker holds between runs."""

    def run(self, config: ExperimentConfig, out_dir: Path) -> object:
        """Run one config into ``out_dir`` (which does not exist yet); returns a RunResult-like object
        with ``.status: str`` ("ok", "diverged", "oscillating", ... or "error") and ``.errors: list[str]``."""

    def close(self) -> None:
        """Release the session's resources (the FMU instance)."""


SessionFactory = Callable[[Path], Session]


class FMUSession:
    """The real session: one ``PlantFMU`` per worker, every run through ``run_experiment``.

    Parameters
    ----------
    fmu_path : the FMU file on this worker's file system
    """

    def __init__(self, fmu_path: Path) -> None:
        from dualarm.experiment import run_experiment   # preloaded by the fork server: no import cost here
        from dualarm.fmi import PlantFMU

        self._run_experiment = run_experiment
        self.fmu_path = Path(fmu_path)
        self.fmu = PlantFMU(self.fmu_path, instance_name=f"plant-{os.getpid()}")

    def run(self, config: ExperimentConfig, out_dir: Path) -> object:
        return self._run_experiment(config, out_dir, fmu=self.fmu, fmu_path=self.fmu_path)

    def close(self) -> None:
        self.fmu.close()


@dataclass(frozen=True)
class Task:
    """One run to do: its id, resolved config, and where the worker writes it."""

    run_id: str
    config: ExperimentConfig
    out_dir: Path


@dataclass(frozen=True)
class Outcome:
    """What became of a task.

    Attributes
    ----------
    run_id : the task's id
    status : the run's status ("ok", "diverged", "oscillating", ...: finished, a result) or "error"
        (an exception, a crash, a controller that raised: retried by the next batch)
    errors : error messages (the run's divergence causes, or a traceback)
    elapsed_s : wall time of the run in the worker, s
    worker : "host:pid" of the worker
    archive : the run directory as a tar archive, when the worker wrote it elsewhere (Dask); else None
    """

    run_id: str
    status: str
    errors: list[str] = field(default_factory=list)
    elapsed_s: float = 0.0
    worker: str = ""
    archive: bytes | None = None


def available_cores() -> int:
    """Cores this process may run on (its CPU affinity), the default number of workers."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def worker_name() -> str:
    """``host:pid`` of this process."""
    return f"{socket.gethostname()}:{os.getpid()}"


def execute(session: Session, task: Task, out_dir: Path | None = None) -> Outcome:
    """Run one task through a session, turning any exception into an ``error`` outcome.

    Parameters
    ----------
    session : the worker's session
    task : what to run
    out_dir : where to write the run (default ``task.out_dir``)
    """
    start = time.perf_counter()
    try:
        result = session.run(task.config, task.out_dir if out_dir is None else out_dir)
        status, errors = result.status, [str(e) for e in result.errors]
    except Exception:  # a run's bug must not end the batch; the traceback is its record
        status, errors = "error", [traceback.format_exc()]
    return Outcome(task.run_id, status, errors, time.perf_counter() - start, worker_name())


def _worker_main(factory: SessionFactory, fmu_path: Path, tasks: Connection, results: Connection, slot: int) -> None:
    """A pool worker: open the session once, then run tasks until a None arrives (or the parent dies).

    Tasks and messages go through pipes (``send`` returns once the message is in the pipe; no feeder
    thread, so neither side can be left waiting on one at exit after a signal), so a worker that dies in a
    run has delivered the outcome of every run before it.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent decides what an interrupt stops
    signal.signal(signal.SIGTERM, _stop_worker)   # the parent stopping a busy worker: unwind, temporaries removed
    start = time.perf_counter()
    try:
        session = factory(fmu_path)
    except Exception:
        results.send(("init_failed", slot, traceback.format_exc()))
        return
    results.send(("ready", slot, time.perf_counter() - start))
    try:
        while (task := _next_task(tasks)) is not None:
            results.send(("done", slot, execute(session, task)))
    finally:
        session.close()


def _stop_worker(signum: int, frame: object) -> None:
    raise SystemExit(128 + signum)


def _next_task(tasks: Connection) -> Task | None:
    """The next task, or None when told to stop or when the process that started this one is gone (killed)."""
    while True:
        try:
            if tasks.poll(PARENT_CHECK_SECONDS):
                return tasks.recv()
        except EOFError:                                 # the parent closed its end
            return None
        if not mp.parent_process().is_alive():           # the batch's process, not the fork server
            return None


@dataclass
class _Worker:
    process: mp.Process
    tasks: Connection       # the parent's write end of the worker's task pipe
    results: Connection
    inflight: deque[Task] = field(default_factory=deque)   # sent, not yet reported; the first is running
    ready: bool = False
    spawned_at: float = 0.0


@dataclass
class ProcessExecutor:
    """A pool of worker processes (forked from the fork server), each with one session for all its runs.

    A worker that dies (segfault, kill, ``os._exit``) costs only the run it was doing, which is
    reported as an ``error`` outcome; the task queued behind it goes back to the pool and a new
    worker takes its place. Each worker holds up to :data:`PREFETCH` tasks (the one it runs and the
    next), so it never waits for the parent to record an outcome; near the end of a batch tasks go
    one at a time to whichever worker is free. :meth:`start` starts the workers before the tasks
    are known, so their start-up overlaps the caller's own work (``dualarm batch`` imports the summary side).
    The first worker of a process also waits for the fork server's imports unless :func:`start_fork_server`
    ran earlier.

    Parameters
    ----------
    factory : opens a worker's session from the FMU path (``FMUSession`` for real runs)
    fmu_path : the FMU file
    jobs : number of worker processes (default: all cores)

    Attributes
    ----------
    startup_s : per worker, wall time from start to ready (fork, imports not preloaded, session), s
    session_open_s : per worker, time spent opening the session (imports, FMU load) inside the worker, s
    """

    factory: SessionFactory
    fmu_path: Path
    jobs: int | None = None
    startup_s: list[float] = field(default_factory=list)
    session_open_s: list[float] = field(default_factory=list)
    _workers: dict[int, _Worker] | None = field(default=None, init=False, repr=False)
    _next_slot: int = field(default=0, init=False, repr=False)

    @property
    def size(self) -> int:
        """Number of workers the pool runs (``jobs``, default all cores)."""
        return self.jobs or available_cores()

    def start(self, count: int | None = None) -> None:
        """Spawn ``count`` workers (default :attr:`size`) now; no-op if the pool is already started."""
        if self._workers is not None:
            return
        self._workers = {}
        for _ in range(count or self.size):
            self._spawn()

    def _spawn(self) -> None:
        task_reader, task_writer = _CONTEXT.Pipe(duplex=False)
        reader, writer = _CONTEXT.Pipe(duplex=False)
        slot = self._next_slot
        proc = _CONTEXT.Process(target=_worker_main, name=f"dualarm-batch-{slot}", daemon=True,
                                args=(self.factory, self.fmu_path, task_reader, writer, slot))
        proc.start()
        writer.close()   # the worker holds the only write end: its death reads as end of file
        task_reader.close()
        self._workers[slot] = _Worker(proc, task_writer, reader, spawned_at=time.perf_counter())
        self._next_slot += 1

    def run(self, tasks: Iterable[Task], on_outcome: Callable[[Outcome], None]) -> None:
        """Run every task, calling ``on_outcome`` in this process as each one ends (in any order).

        The pool is started if :meth:`start` was not called, and shut down when this returns.
        """
        pending = list(tasks)[::-1]
        if not pending:
            self.shutdown()
            return
        self.start(min(self.size, len(pending)))
        workers = self._workers
        init_error: str | None = None

        def dispatch(worker: _Worker) -> None:
            while pending and (not worker.inflight or (len(worker.inflight) < PREFETCH
                                                       and len(pending) >= len(workers))):
                worker.inflight.append(pending.pop())
                worker.tasks.send(worker.inflight[-1])

        def handle(message: tuple) -> None:
            nonlocal init_error
            kind, slot, payload = message
            worker = workers.get(slot)
            if worker is None:  # sent by a worker already reported dead; its run is recorded as an error
                return
            if kind == "ready":
                worker.ready = True
                self.startup_s.append(time.perf_counter() - worker.spawned_at)
                self.session_open_s.append(payload)
                dispatch(worker)
            elif kind == "init_failed":
                init_error = payload
                worker.process.join()
                worker.results.close()
                worker.tasks.close()
                del workers[slot]
            else:
                worker.inflight.popleft()
                on_outcome(payload)
                dispatch(worker)

        def bury(slot: int) -> None:
            """A worker's process ended: handle what it sent, then its run in progress is an error."""
            nonlocal init_error
            worker = workers[slot]
            try:
                while slot in workers and worker.results.poll():
                    handle(worker.results.recv())
            except EOFError:
                pass
            if slot not in workers:
                return
            worker.process.join()
            dead = workers.pop(slot)
            worker.results.close()
            worker.tasks.close()
            if dead.inflight:
                task = dead.inflight.popleft()
                on_outcome(Outcome(task.run_id, "error",
                                   [f"worker process died (exit code {dead.process.exitcode}) during this run"],
                                   worker=f"{socket.gethostname()}:{dead.process.pid}"))
                pending.extend(reversed(dead.inflight))   # queued behind it, never started: run elsewhere
            if not dead.ready:
                init_error = f"worker process died during start-up (exit code {dead.process.exitcode})"
            elif pending:
                self._spawn()

        try:
            while pending or any(w.inflight for w in workers.values()):
                if not workers:  # every worker failed to open its session
                    while pending:
                        task = pending.pop()
                        on_outcome(Outcome(task.run_id, "error", [f"no worker could start:\n{init_error}"]))
                    break
                pipes = {w.results: slot for slot, w in workers.items()}
                ends = {w.process.sentinel: slot for slot, w in workers.items()}
                for ready in wait([*pipes, *ends], timeout=POLL_SECONDS):
                    slot = pipes.get(ready, ends.get(ready))
                    if slot not in workers:   # buried or removed earlier in this round
                        continue
                    if ready in pipes:
                        try:
                            handle(ready.recv())
                            continue
                        except EOFError:   # the worker is gone
                            pass
                    bury(slot)
        finally:
            self.shutdown()

    def shutdown(self) -> None:
        """Stop the pool: idle workers close their session and exit; busy ones (an interrupt) are stopped."""
        if self._workers is None:
            return
        workers, self._workers = self._workers, None
        for worker in workers.values():
            if worker.ready and not worker.inflight:
                try:
                    worker.tasks.send(None)
                except OSError:          # it died meanwhile: the join below finds it gone
                    pass
            else:
                worker.process.terminate()
        for worker in workers.values():
            worker.process.join(timeout=SHUTDOWN_SECONDS)
            if worker.process.is_alive():
                worker.process.kill()
                worker.process.join()
            worker.results.close()
            worker.tasks.close()
