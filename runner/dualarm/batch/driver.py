"""One batch from planned runs to summary: skip what is finished, run the rest, record, summarise."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterable, Protocol, Sequence

from tqdm import tqdm

from dualarm.batch.executors import Outcome, Task
from dualarm.batch.store import RunStore, plan_ids
from dualarm.batch.summary import write_summary
from dualarm.batch.sweep import PlannedRun


class Executor(Protocol):
    """Runs tasks, reporting each outcome in the calling process (ProcessExecutor, DaskExecutor)."""

    def run(self, tasks: Iterable[Task], on_outcome: Callable[[Outcome], None]) -> None: ...


@dataclass(frozen=True)
class BatchResult:
    """Counts of a batch (``--json``): runs planned, ran now, skipped (finished before), failed (now
    failed or error, including finished runs that had failed), and the summary.csv path."""

    runs: int
    ran: int
    skipped: int
    failed: int
    summary: Path

    def as_json(self) -> dict:
        return {"runs": self.runs, "ran": self.ran, "skipped": self.skipped, "failed": self.failed,
                "summary": str(self.summary)}


def run_batch(planned: Sequence[PlannedRun], out: Path, executor: Executor, fmu_sha256: str, *,
              force: bool = False, progress: bool = False) -> BatchResult:
    """Run a batch into ``out``: every planned run not yet finished (all with ``force``), then the summary.

    Parameters
    ----------
    planned : the expanded runs (``sweep.expand_files``)
    out : the batch directory
    executor : where the runs execute
    fmu_sha256 : the FMU's hash (part of every run id)
    force : re-run finished runs
    progress : show a progress bar with an ETA (stderr)
    """
    store = RunStore(out)
    ids = plan_ids(planned, fmu_sha256)
    unique = dict(zip(ids, planned))
    todo = store.todo(ids, force)
    tasks = [Task(rid, unique[rid].config, store.clear(rid)) for rid in todo]

    with tqdm(total=len(tasks), unit="run", desc="batch", disable=not progress) as bar:
        def record(outcome: Outcome) -> None:
            run = unique[outcome.run_id]
            if outcome.archive is not None:
                store.unpack(outcome.run_id, outcome.archive)
            store.mark(outcome.run_id, {
                "status": outcome.status, "errors": outcome.errors, "run_id": outcome.run_id,
                "file": str(run.source), "index": run.index, "params": run.params, "seed": run.seed,
                "fmu_sha256": fmu_sha256, "elapsed_s": outcome.elapsed_s, "worker": outcome.worker})
            bar.update(1)
            if outcome.status != "ok":
                bar.write(f"run {outcome.run_id} {outcome.status}: " + (outcome.errors[-1].strip().splitlines() or [""])[-1])

        try:
            executor.run(tasks, record)
        except KeyboardInterrupt:  # summarise what finished (the rest shows as "not run"), then stop
            write_summary(planned, ids, store)
            raise

    summary = write_summary(planned, ids, store)
    failed = sum(1 for rid in unique if (store.status(rid) or {}).get("status") != "ok")
    finished_before = len(unique) - len(todo)
    return BatchResult(len(unique), len(todo), finished_before, failed, summary)
