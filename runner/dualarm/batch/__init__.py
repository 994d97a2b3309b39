"""``dualarm batch``: sweeps and Monte Carlo seeds over experiment files, in parallel, resumable, on Dask.

Modules: ``sweep`` (expansion of ``sweep:`` blocks), ``store`` (hash-named run directories and
their finished marker), ``executors`` (process pool forked from a preloaded fork server), ``dask_executor`` (a Dask cluster),
``summary`` (summary.csv, summary.md, plots), ``driver`` (one batch end to end).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import sys
from pathlib import Path

from dualarm.cli import EXIT_BAD_INPUT, EXIT_OK, EXIT_RUN_FAILED

DEFAULT_OUT = Path("reports/batch")


def _usage_error(message: str) -> int:
    print(f"dualarm batch: error: {message}", file=sys.stderr)
    return EXIT_BAD_INPUT


def cli_batch(args: argparse.Namespace) -> int:
    """``dualarm batch FILE...``: exit 0 when no run errored (a diverged run is a result), 1 when one did,
    2 bad input (nothing written), 130 / 143 after Ctrl-C / SIGTERM (the summary of what finished written).

    A batch (not a dry run) takes the lock of ``--out`` before any slow work (the workers' fork server,
    reading the files, building the FMU): a second batch on the same folder is refused at once. When
    ``--out``'s parent folder does not exist yet, no other batch can hold its lock and nothing is
    created before the files are read: the lock is then taken after them, creating the parent.
    """
    from dualarm.files import PathNameError, check_name
    from dualarm.results import OutDirError, run_dir_lock

    if args.jobs is not None and args.jobs < 1:
        return _usage_error(f"--jobs must be at least 1, got {args.jobs}")
    if (args.executor == "dask") != (args.scheduler is not None):
        return _usage_error("--scheduler ADDRESS goes with --executor dask, and --executor dask needs it")
    out = Path(args.out or DEFAULT_OUT)
    try:
        check_name(out)
    except PathNameError as exc:
        return _usage_error(str(exc))
    if out.exists() and not out.is_dir() or any(p.exists() and not p.is_dir() for p in out.parents):
        return _usage_error(f"--out {out}: exists and is not a folder (or is inside a file)")
    with contextlib.ExitStack() as held:
        try:
            lock_now = not args.dry_run and out.parent.is_dir()
            if lock_now:
                held.enter_context(run_dir_lock(out))
            return _batch(args, out, lock_later=held if not args.dry_run and not lock_now else None)
        except OutDirError as exc:
            return _usage_error(str(exc))


def _batch(args: argparse.Namespace, out: Path, lock_later: contextlib.ExitStack | None) -> int:
    """:func:`cli_batch` once its arguments are checked and, unless ``lock_later`` is given (to take it into,
    once the files are read), ``out``'s lock is held (or not needed: a dry run)."""
    from dualarm.batch.executors import FMUSession, ProcessExecutor, start_fork_server
    from dualarm.batch.store import RunStore, foreign_entries, plan_ids
    from dualarm.batch.sweep import expand_files
    from dualarm.cli import EXIT_INTERRUPTED, EXIT_TERMINATED, Terminated
    from dualarm.batch.summary import check_summary
    from dualarm.config import ConfigError
    from dualarm_fmu.build import build_fmu, built_source_sha256
    from dualarm.results import OutDirError, run_dir_lock

    if args.executor == "process" and not args.dry_run:
        start_fork_server()   # the workers' imports, in the background while this process expands the files
    foreign = foreign_entries(out) if out.is_dir() else []
    if foreign:
        shown = ", ".join(foreign[:5]) + (f" and {len(foreign) - 5} more" if len(foreign) > 5 else "")
        return _usage_error(f"--out {out}: not a batch folder written by dualarm (it holds {shown}); "
                            "nothing touched. Give a new or empty folder, or an earlier batch's")
    try:
        if out.is_dir():
            RunStore(out).check()    # runs/ and plots/ ours, not links: before anything is run or written
            check_summary(out)
    except OutDirError as exc:
        return _usage_error(f"--out {out}: {exc}")
    try:
        planned = expand_files(args.files, args.overrides, confirmed=args.yes)
    except ConfigError as exc:
        for error in exc.errors:
            print(error, file=sys.stderr)
        return EXIT_BAD_INPUT
    if lock_later is not None:
        lock_later.enter_context(run_dir_lock(out))
    versions = sorted({run.config.plant.fmi for run in planned})
    if len(versions) > 1:
        return _usage_error("a batch steps one FMU: its runs ask for FMI versions "
                            f"{' and '.join(map(str, versions))} (plant.fmi); run them as two batches")
    fmu_path = build_fmu(fmi=versions[0] if versions else 2)
    sha = built_source_sha256(fmu_path)
    if sha is None:
        return _usage_error(f"{fmu_path} carries no source hash (not built by dualarm build-fmu)")

    if args.dry_run:
        store = RunStore(out)
        listing = []
        for run, rid in zip(planned, plan_ids(planned, sha)):
            state = (store.status(rid) or {}).get("status", "pending")
            if store.damage(rid) is not None:
                state = "damaged"
            listing.append({"run_id": rid, "state": state, "file": str(run.source), "index": run.index,
                            "params": run.params, "seed": run.seed})
        if args.json:
            print(json.dumps({"runs": len(listing), "dry_run": True, "list": listing}))
        else:
            from dualarm.terminal_table import terminal_table
            print(terminal_table(["run id", "state", "file[run]", "swept", "seed"],
                                 [[item["run_id"], item["state"], f"{item['file']}[{item['index']}]",
                                   ", ".join(f"{k}={v}" for k, v in item["params"].items()), item["seed"]]
                                  for item in listing]))
            print(f"{len(listing)} runs")
        return EXIT_OK

    if args.executor == "dask":
        try:
            from dualarm.batch.dask_executor import DaskExecutor, SchedulerUnreachable
        except ImportError as exc:
            return _usage_error(f"--executor dask needs the dask extra (pip install 'dualarm[dask]'): {exc}")
        executor = DaskExecutor(FMUSession, fmu_path, args.scheduler)
        try:
            executor.connect()
        except SchedulerUnreachable as exc:
            return _usage_error(str(exc))
    todo = RunStore(out).todo(plan_ids(planned, sha), args.force)
    # the summary's pandas, matplotlib, scipy.stats: imported while the fork server still imports its own
    from dualarm.batch.driver import batch_counts, run_batch

    if args.executor != "dask":
        executor = ProcessExecutor(FMUSession, fmu_path, args.jobs)
        if todo:
            executor.start(min(executor.size, len(todo)))   # workers load the FMU while this process goes on

    from dualarm.progress import Progress, progress_mode

    try:
        with Progress("batch", progress_mode(getattr(args, "quiet", False))) as progress:
            result = run_batch(planned, out, executor, sha, force=args.force, progress=progress)
    except KeyboardInterrupt as stop:
        counts = batch_counts(planned, out, sha, todo)
        print(f"{'terminated' if isinstance(stop, Terminated) else 'interrupted'}: " + counts.line(), file=sys.stderr)
        if args.json:
            print(json.dumps({**counts.as_json(), "interrupted": True}))
        return EXIT_TERMINATED if isinstance(stop, Terminated) else EXIT_INTERRUPTED
    finally:
        executor.shutdown()
    print(json.dumps(result.as_json()) if args.json else result.line())
    return EXIT_RUN_FAILED if result.failed else EXIT_OK
