"""``dualarm bench batch``: 16 short runs through the batch with 1 worker and with 2.

Figures: wall time of the runs phase (from starting the workers to the last outcome: worker
start-up included, the summary excluded) per worker count, the speed-up, and the per-run
overhead: worker start-up (start to ready: fork from the fork server, session), the session's
part of it (FMU load and any import the server did not preload, in the worker), FMU load alone
(measured in this process), the mean time of one run inside a worker, and the batch's own cost
per run (dispatch, recording: runs-phase time per run x workers, minus the mean run time). Also
the speed-up with each pool's start-up taken out of its runs phase (what longer batches
approach), and ``machine_speed_up``: what two processes of perfectly parallel pure-Python work
get on this machine, the ceiling against which ``speed_up`` is read.

The fork server is started first, as ``dualarm batch`` starts it before expanding its files
(its imports overlap that work there); ``fork_server_start_s`` is its start-up (interpreter and
preloaded imports, then one fork), paid once per process, and ``speed_up_with_fork_server_start``
the speed-up if each pool also paid it in full.
The summary's time (CSV, Markdown, plots) is reported apart. Target: speed-up >= 1.6 on 2 cores.
"""

from __future__ import annotations

import multiprocessing
import statistics
import tempfile
import time
from pathlib import Path
from typing import Any, Callable, Iterable

from dualarm.batch.driver import run_batch
from dualarm.batch.executors import FMUSession, Outcome, ProcessExecutor, Task, start_fork_server
from dualarm.batch.store import RunStore
from dualarm.batch.sweep import expand_raw
from dualarm.fmi import PlantFMU
from dualarm_fmu.build import build_fmu, built_source_sha256

RUNS = 16
WORKERS = (1, 2)
DURATION = 0.2   # s of simulated time per run
_FORKSERVER = multiprocessing.get_context("forkserver")
EXPERIMENT = {
    "name": "bench_batch", "seed": 1,
    "disturbance": {"kind": "authors", "random_phase": True},
    "controllers": [{"name": "ftsmc", "type": "ftsmc"}, {"name": "nn_ftsmc", "type": "nn_ftsmc"}],
    "timing": {"duration": DURATION, "control_period": 0.8e-3, "plant_step": 0.8e-3},
    "outputs": {"plots": [], "animation": False},
    "sweep": {"seeds": RUNS},
}


class _Timed:
    """Wraps an executor and measures the wall time of its run (the runs phase)."""

    def __init__(self, inner: ProcessExecutor) -> None:
        self.inner = inner
        self.seconds = 0.0

    def run(self, tasks: Iterable[Task], on_outcome: Callable[[Outcome], None]) -> None:
        start = time.perf_counter()
        try:
            self.inner.run(tasks, on_outcome)
        finally:
            self.seconds = time.perf_counter() - start


def measure() -> dict[str, Any]:
    """Run the 16-run batch with 1 and with 2 workers; returns the figures (seconds unless named)."""
    fork_server_s = _fork_server_start_seconds()   # first, as ``dualarm batch`` starts it
    fmu_path = build_fmu()
    sha = built_source_sha256(fmu_path)
    planned = expand_raw(EXPERIMENT, Path("<bench batch>"))
    out: dict[str, Any] = {"runs": len(planned), "simulated_s_per_run": DURATION}
    for jobs in WORKERS:
        with tempfile.TemporaryDirectory(prefix="dualarm-bench-batch-") as tmp:
            timed = _Timed(ProcessExecutor(FMUSession, fmu_path, jobs))
            start = time.perf_counter()
            result = run_batch(planned, Path(tmp), timed, sha)
            total = time.perf_counter() - start
            store = RunStore(Path(tmp))
            records = [store.status(d.name) for d in store.runs.iterdir()]
            run_s = statistics.mean(r["elapsed_s"] for r in records)
        pool = timed.inner
        out[f"workers_{jobs}"] = {
            "runs_phase_s": round(timed.seconds, 3),
            "summary_s": round(total - timed.seconds, 3),
            "failed": result.failed,
            "startup_s_per_worker": round(statistics.mean(pool.startup_s), 3),
            "session_open_s_per_worker": round(statistics.mean(pool.session_open_s), 3),
            "run_s_mean": round(run_s, 3),
            "batch_overhead_s_per_run": round(
                (timed.seconds - statistics.mean(pool.startup_s)) * jobs / len(planned) - run_s, 4),
        }
    one, two = out["workers_1"], out["workers_2"]
    out["speed_up"] = round(one["runs_phase_s"] / two["runs_phase_s"], 3)
    out["speed_up_target"] = 1.6
    out["speed_up_without_startup"] = round((one["runs_phase_s"] - one["startup_s_per_worker"])
                                            / (two["runs_phase_s"] - two["startup_s_per_worker"]), 3)
    out["fork_server_start_s"] = round(fork_server_s, 3)
    out["speed_up_with_fork_server_start"] = round((one["runs_phase_s"] + fork_server_s)
                                                   / (two["runs_phase_s"] + fork_server_s), 3)
    out["fmu_load_s"] = round(_fmu_load_seconds(fmu_path), 3)
    out["machine_speed_up"] = round(_machine_speed_up(), 3)
    return out


def _fork_server_start_seconds() -> float:
    """Wall time to start the workers' fork server (interpreter, the preloaded imports) and fork a first
    process from it, s; 0-ish if this process already runs one."""
    start = time.perf_counter()
    start_fork_server()
    probe = _FORKSERVER.Process(target=_spin, args=(1,))
    probe.start()
    probe.join()
    return time.perf_counter() - start


def _spin(n: int) -> None:
    """A CPU-bound pure-Python loop (no memory traffic, no I/O)."""
    s = 0.0
    for i in range(n):
        s += i * 0.5


def _machine_speed_up(n: int = 10_000_000, repeats: int = 5) -> float:
    """What this machine gives two spawned processes of perfectly parallel work: the ceiling for ``speed_up``.

    Wall time of the loop twice in this process over the wall time of it once in each of two worker
    processes started beforehand; the median of ``repeats`` alternated measurements (a shared
    machine is noisy). On the 2-vCPU development machine single ratios ranged 1.4-2.1.
    """
    context = multiprocessing.get_context("spawn")
    ratios = []
    with context.Pool(2) as pool:
        pool.map(_spin, [1, 1])                        # workers started before timing
        for _ in range(repeats):
            start = time.perf_counter()
            _spin(n)
            _spin(n)
            serial = time.perf_counter() - start
            start = time.perf_counter()
            pool.map(_spin, [n, n], chunksize=1)
            ratios.append(serial / (time.perf_counter() - start))
    return statistics.median(ratios)


def _fmu_load_seconds(fmu_path: Path, repeats: int = 3) -> float:
    """Fastest of ``repeats`` opens of the FMU in this process (extract, load, instantiate, close), s."""
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        PlantFMU(fmu_path).close()
        best = min(best, time.perf_counter() - start)
    return best
