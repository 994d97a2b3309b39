"""One batch from planned runs to summary: skip what is finished, run the rest, record, summarise."""

from __future__ import annotations

import sys
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterable, Protocol, Sequence

from dualarm.batch.executors import Outcome, Task
from dualarm.batch.store import ERROR, RunStore, plan_ids
from dualarm.batch.summary import write_summary
from dualarm.batch.sweep import PlannedRun
from dualarm.progress import Progress
from dualarm.results import OutDirError

NOT_RUN = "not run"
#: Statuses of a finished run that always appear in ``--json`` (0 if none); others appear when they occur.
RESULT_STATUSES = ("ok", "diverged", "oscillating")


class Executor(Protocol):
    """Runs tasks, reporting each outcome in the calling process (ProcessExecutor, DaskExecutor)."""

    def run(self, tasks: Iterable[Task], on_outcome: Callable[[Outcome], None]) -> None: ...


@dataclass(frozen=True)
class BatchResult:
    """Counts of a batch (``--json``): runs planned, ran now, skipped (finished before), damaged (finished
    before but damaged, so run again), refused (their folder holds a file of the user's: not run, nothing
    deleted), the number of runs per status, and the summary.csv path.

    ``failed`` counts the runs that errored (status "error"; retried by the next batch), did not run, or
    were refused; a diverged or oscillating run is a result, counted under its status.
    """

    runs: int
    ran: int
    skipped: int
    damaged: int
    statuses: dict[str, int]
    summary: Path
    refused: int = 0

    @property
    def failed(self) -> int:
        return sum(n for status, n in self.statuses.items() if status in (ERROR, NOT_RUN)) + self.refused

    def as_json(self) -> dict:
        counts = {status: n for status, n in self.statuses.items() if status not in (ERROR, NOT_RUN)}
        return {"runs": self.runs, "ran": self.ran, "skipped": self.skipped, "damaged": self.damaged,
                "refused": self.refused, **{status: counts.pop(status, 0) for status in RESULT_STATUSES}, **counts,
                "failed": self.failed, "summary": str(self.summary)}

    def line(self) -> str:
        """The one-line text summary."""
        counts = ", ".join(f"{n} {status}" for status, n in self.statuses.items())
        damaged = f" ({self.damaged} damaged, run again)" if self.damaged else ""
        refused = f", {self.refused} refused (files of yours in their folders)" if self.refused else ""
        return (f"{self.runs} runs: {self.ran} ran{damaged}, {self.skipped} skipped{refused}; {counts}; "
                f"summary: {self.summary} and {self.summary.with_suffix('.md')}")


def batch_counts(planned: Sequence[PlannedRun], out: Path, fmu_source_sha256: str, todo: Sequence[str], *,
                 damaged: int = 0, refused: Sequence[str] = ()) -> BatchResult:
    """The counts of ``out`` as it stands (also after an interrupt): every planned run by its recorded
    status; ``todo`` are the ids this batch set out to run (cleared before it ran them), so those
    with a record now ran, and the others were skipped; ``refused`` the ids of ``todo`` whose folder
    was not ours to clear (not run: counted apart from the statuses their old records give)."""
    store = RunStore(out)
    unique = [rid for rid in dict.fromkeys(plan_ids(planned, fmu_source_sha256)) if rid not in refused]
    statuses = Counter((store.status(rid) or {}).get("status", NOT_RUN) for rid in unique)
    ordered = {s: statuses.pop(s) for s in (*RESULT_STATUSES, ERROR, NOT_RUN) if s in statuses}
    ran = sum(1 for rid in todo if rid not in refused and store.status(rid) is not None)
    return BatchResult(len(unique) + len(refused), ran, len(unique) + len(refused) - len(todo), damaged,
                       {**ordered, **statuses}, Path(out) / "summary.csv", len(refused))


def run_batch(planned: Sequence[PlannedRun], out: Path, executor: Executor, fmu_source_sha256: str, *,
              force: bool = False, progress: bool | Progress = False) -> BatchResult:
    """Run a batch into ``out``: every planned run not yet finished (all with ``force``), then the summary.

    A finished run that is damaged (``RunStore.damage``) is reported on stderr and run again. A run
    whose folder is not ours to clear (a file of the user's in it, a listed file edited:
    ``RunStore.clear``) is refused: reported on stderr, not run, nothing deleted; the others go on. On
    an interrupt (KeyboardInterrupt, which ``dualarm`` also raises on SIGTERM) the summary of what
    finished is written and the interrupt goes on.

    Parameters
    ----------
    planned : the expanded runs (``sweep.expand_files``)
    out : the batch directory
    executor : where the runs execute
    fmu_source_sha256 : the FMU's source hash (part of every run id)
    force : re-run finished runs
    progress : the batch's progress, stages "runs" and "summary" (:class:`dualarm.progress.Progress`, closed by
        the caller); True: a bar on stderr, closed here
    """
    store = RunStore(out)
    ids = plan_ids(planned, fmu_source_sha256)
    unique = dict(zip(ids, planned))
    damaged = {rid: problem for rid in unique if (problem := store.damage(rid)) is not None}
    for rid, problem in damaged.items():
        print(f"run {rid} was finished but is damaged ({problem}); running it again", file=sys.stderr)
    todo = store.todo(ids, force)
    tasks, refused = [], []
    for rid in todo:
        try:
            tasks.append(Task(rid, unique[rid].config, store.clear(rid)))
        except OutDirError as exc:
            refused.append(rid)
            print(f"run {rid} refused, not run: {exc}", file=sys.stderr)

    shown = progress if isinstance(progress, Progress) else Progress("batch", "bar" if progress else "quiet")
    shown.stage("runs", len(tasks))

    def record(outcome: Outcome) -> None:
        run = unique[outcome.run_id]
        if outcome.archive is not None:
            try:
                store.unpack(outcome.run_id, outcome.archive)
            except OutDirError as exc:   # the user put a file in its folder meanwhile: kept, run refused
                refused.append(outcome.run_id)
                shown.message(f"run {outcome.run_id} refused, not installed: {exc}")
                shown.advance("runs")
                return
        store.mark(outcome.run_id, {
            "status": outcome.status, "errors": outcome.errors, "run_id": outcome.run_id,
            "file": str(run.source), "index": run.index, "params": run.params, "seed": run.seed,
            "fmu_source_sha256": fmu_source_sha256, "elapsed_s": outcome.elapsed_s, "worker": outcome.worker})
        shown.advance("runs")
        if outcome.status != "ok":   # on stderr (Progress.message): stdout carries the result only
            last = outcome.errors[-1].strip().splitlines() if outcome.errors else []
            shown.message(f"run {outcome.run_id} {outcome.status}: " + (last[-1] if last else "no cause recorded"))

    try:
        try:
            executor.run(tasks, record)
        except KeyboardInterrupt:  # summarise what finished (the rest shows as "not run"), then stop
            write_summary(planned, ids, store)
            raise
        shown.stage("summary", 1)
        write_summary(planned, ids, store)
        shown.advance("summary")
    finally:
        if shown is not progress:
            shown.close()
    return batch_counts(planned, out, fmu_source_sha256, todo, damaged=len(damaged), refused=refused)
