"""Batch execution with a fake session (no simulation): failures, crashes, resume, --force, interrupts, Dask.

The fake sessions (tests/batch_fakes.py) write a run directory with metrics that are a known
function of the config, so the summary can be checked by hand. Behaviour by ``disturbance.scale``:
5 -> a controller diverges (status diverged), 7 -> the run raises, 9 -> the worker process dies.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import batch_fakes
import pandas as pd
import pytest
from batch_fakes import BASE, FMU_SHA, BrokenSession, FakeSession, fake_rmse

from dualarm.batch.driver import run_batch
from dualarm.batch.executors import ProcessExecutor
from dualarm.batch.store import MARKER, RunStore
from dualarm.batch.summary import mean_ci
from dualarm.batch.sweep import expand_raw


def planned(scales, seeds=None, factors=(1.0,)):
    sweep = {"grid": {"uncertainty.mass_factor": list(factors), "disturbance.scale": list(scales)}}
    if seeds:
        sweep["seeds"] = seeds
    return expand_raw(dict(BASE, seed=3, sweep=sweep), Path("fake.yaml"))


def test_failed_raising_and_crashing_runs_are_recorded_and_the_rest_finish(tmp_path, fake_fmu):
    runs = planned([0.0, 5.0, 7.0, 9.0, 1.0])
    executor = ProcessExecutor(FakeSession, fake_fmu, jobs=2)
    result = run_batch(runs, tmp_path / "b", executor, FMU_SHA)
    assert (result.runs, result.ran, result.skipped, result.failed) == (5, 5, 0, 2), "errors only"
    assert result.statuses == {"ok": 2, "diverged": 1, "error": 2}
    table = pd.read_csv(result.summary)
    status = dict(zip(table["sweep:disturbance.scale"], table["status"]))
    assert status == {0.0: "ok", 5.0: "diverged", 7.0: "error", 9.0: "error", 1.0: "ok"}
    error = dict(zip(table["sweep:disturbance.scale"], table["error"].fillna("")))
    assert "nn_ftsmc: diverged in the fake" in error[5.0]
    assert "RuntimeError: fake run raised" in error[7.0]
    assert "worker process died (exit code 3)" in error[9.0]
    store = RunStore(tmp_path / "b")
    crashed = table.loc[table["sweep:disturbance.scale"] == 9.0, "run_id"].item()
    assert json.loads((store.run_dir(crashed) / MARKER).read_text())["status"] == "error", "error kept in the run dir"
    # the worker that replaced the crashed one and the other worker finished the ok runs
    ok = table[table["status"] == "ok"]
    assert ok["nn_ftsmc.improvement_pct.x"].tolist() == pytest.approx([60.0, 60.0], rel=1e-12)

    again = run_batch(runs, tmp_path / "b", ProcessExecutor(FakeSession, fake_fmu, jobs=2), FMU_SHA)
    assert (again.ran, again.skipped, again.failed) == (2, 3, 2), "errors are retried; ok and diverged runs are finished"


def test_resume_skips_finished_and_redoes_half_written_runs_and_force_redoes_all(tmp_path, fake_fmu):
    runs = planned([0.0, 1.0, 2.0, 3.0])
    out = tmp_path / "b"
    first = run_batch(runs, out, ProcessExecutor(FakeSession, fake_fmu, jobs=1), FMU_SHA)
    assert (first.ran, first.skipped, first.failed) == (4, 0, 0)
    table = pd.read_csv(first.summary)
    store = RunStore(out)
    half_written, stray = table["run_id"][0], table["run_id"][1]
    (store.run_dir(half_written) / MARKER).unlink()          # killed before the marker
    store.run_dir(stray).rename(store.runs / f".{stray}.tmp-0123456789ab")   # killed while writing: only
    (store.runs / f".{stray}.tmp-0123456789ab" / "metrics.json").write_text("{trunc")  # its temporary is left
    assert not store.is_finished(half_written) and not store.is_finished(stray)

    second = run_batch(runs, out, ProcessExecutor(FakeSession, fake_fmu, jobs=1), FMU_SHA)
    assert (second.ran, second.skipped, second.failed) == (2, 2, 0)
    assert store.is_finished(half_written) and store.is_finished(stray)
    json.loads((store.run_dir(stray) / "metrics.json").read_text())
    assert pd.read_csv(second.summary).equals(table), "resumed batch, same summary"
    assert not any(store.runs.glob(".*.tmp-*")), "the killed writer's temporary removed"

    third = run_batch(runs, out, ProcessExecutor(FakeSession, fake_fmu, jobs=1), FMU_SHA)
    assert (third.ran, third.skipped) == (0, 4)
    forced = run_batch(runs, out, ProcessExecutor(FakeSession, fake_fmu, jobs=1), FMU_SHA, force=True)
    assert (forced.ran, forced.skipped) == (4, 0)
    workers = [json.loads((store.run_dir(r) / "versions.json").read_text())["worker_runs"] for r in table["run_id"]]
    assert sorted(workers) == [1, 2, 3, 4], "one worker, one session (FMU load) for all four runs"


def test_workers_that_cannot_load_the_fmu_fail_every_run_with_the_cause(tmp_path, fake_fmu):
    result = run_batch(planned([0.0, 1.0]), tmp_path / "b", ProcessExecutor(BrokenSession, fake_fmu, jobs=2),
                       FMU_SHA)
    assert (result.ran, result.failed) == (2, 2)
    table = pd.read_csv(result.summary)
    assert set(table["status"]) == {"error"}
    assert all("OSError: cannot load fake.fmu" in e for e in table["error"]), table["error"].tolist()


class _InterruptAfterFirst:
    """An executor that is interrupted (Ctrl-C in the parent) right after its first outcome."""

    def __init__(self, inner):
        self.inner = inner

    def run(self, tasks, on_outcome):
        def once(outcome):
            on_outcome(outcome)
            raise KeyboardInterrupt

        self.inner.run(tasks, once)


def test_interrupt_leaves_no_half_written_run_counted_and_resume_finishes(tmp_path, fake_fmu):
    runs = planned([0.0, 1.0, 2.0, 3.0, 4.0, 6.0])
    out = tmp_path / "b"
    executor = ProcessExecutor(FakeSession, fake_fmu, jobs=2)
    with pytest.raises(KeyboardInterrupt):
        run_batch(runs, out, _InterruptAfterFirst(executor), FMU_SHA)
    store = RunStore(out)
    finished = [d.name for d in store.runs.iterdir() if store.is_finished(d.name)]
    assert len(finished) == 1, "only the recorded run counts"
    partial = pd.read_csv(out / "summary.csv")
    assert sorted(partial["status"]) == ["not run"] * 5 + ["ok"], "the interrupted batch's summary says what ran"
    rest = run_batch(runs, out, ProcessExecutor(FakeSession, fake_fmu, jobs=1), FMU_SHA)
    assert (rest.ran, rest.skipped, rest.failed) == (5, 1, 0)


def test_summary_statistics_match_hand_computed_values(tmp_path, fake_fmu):
    runs = planned([0.0], seeds=4, factors=(1.0, 1.5))
    result = run_batch(runs, tmp_path / "b", ProcessExecutor(FakeSession, fake_fmu, jobs=1), FMU_SHA)
    table = pd.read_csv(result.summary)
    assert len(table) == 8 and set(table["status"]) == {"ok"}
    # hand computation for four samples 1, 2, 3, 4: mean 2.5, s = sqrt(5/3), t_{0.975,3} = 3.182446305
    s = mean_ci([1.0, 2.0, 3.0, 4.0])
    half = 3.182446305284263 * (5 / 3) ** 0.5 / 2
    assert (s.n, s.mean) == (4, 2.5)
    assert s.std == pytest.approx((5 / 3) ** 0.5, rel=1e-15)
    assert (s.lo, s.hi) == pytest.approx((2.5 - half, 2.5 + half), rel=1e-12)
    assert mean_ci([2.0]).n == 1 and mean_ci([]).n == 0
    # cells.csv: one row per (file, cell, controller), statistics over the cell's four seeds only
    cells = pd.read_csv(tmp_path / "b" / "cells.csv")
    assert len(cells) == 2 * 2 and set(cells["n"]) == {4} and set(cells["finished"]) == {4}
    assert {"sweep:uncertainty.mass_factor", "sweep:disturbance.scale", "controller", "ci"} <= set(cells.columns)
    values = [fake_rmse(r.config)["x"] for r in runs if r.config.uncertainty.mass_factor == 1.5]
    stats = mean_ci(values)
    row = cells[(cells["sweep:uncertainty.mass_factor"] == 1.5) & (cells["controller"] == "ftsmc")].iloc[0]
    assert (row["rmse.x.mean"], row["rmse.x.std"]) == pytest.approx((stats.mean, stats.std), rel=1e-12)
    assert (row["rmse.x.ci_low"], row["rmse.x.ci_high"]) == pytest.approx((stats.lo, stats.hi), rel=1e-12)
    assert row["ci"] == "student-t 95 %, 4 finished seeds"
    assert not any(c.startswith("ftsmc.") for c in cells.columns), "one row per controller, not columns"
    # summary.md tabulates the cells, never a statistic pooled over the grid
    text = (tmp_path / "b" / "summary.md").read_text()
    line = next(ln for ln in text.splitlines() if ln.startswith("| uncertainty.mass_factor = 1.5, disturbance.scale = 0 "
                                                                "| ftsmc | 4 | 4 |"))
    assert f"{stats.mean:.4g} [{stats.lo:.4g}, {stats.hi:.4g}]" in line
    assert "RMSE over all runs" not in text
    for name in ("fake_rmse_vs_uncertainty.mass_factor", "fake_improvement_vs_uncertainty.mass_factor"):
        assert (tmp_path / "b" / "plots" / f"{name}.png").stat().st_size > 1000
        assert f"plots/{name}.png" in text
    assert not (tmp_path / "b" / "plots" / "fake_rmse_distribution.png").exists(), "no pooled box over a grid"


def test_cells_with_one_seed_have_no_interval_and_say_so(tmp_path, fake_fmu):
    run_batch(planned([0.0, 2.0]), tmp_path / "b", ProcessExecutor(FakeSession, fake_fmu, jobs=1), FMU_SHA)
    cells = pd.read_csv(tmp_path / "b" / "cells.csv")
    assert set(cells["n"]) == {1} and set(cells["ci"]) == {"none: one finished seed"}
    assert cells["rmse.x.ci_low"].isna().all() and cells["rmse.x.mean"].notna().all()
    assert "No CI where a cell has fewer than two finished seeds" in (tmp_path / "b" / "summary.md").read_text()


def test_dask_cluster_gives_the_same_summary_as_the_process_pool(tmp_path, fake_fmu):
    cloudpickle = pytest.importorskip("cloudpickle")
    distributed = pytest.importorskip("distributed")
    from dualarm.batch.dask_executor import DaskExecutor

    cloudpickle.register_pickle_by_value(batch_fakes)  # the fake travels to the workers by value
    runs = planned([0.0, 5.0, 7.0])
    pool = run_batch(runs, tmp_path / "pool", ProcessExecutor(FakeSession, fake_fmu, jobs=2), FMU_SHA)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        executor = DaskExecutor(FakeSession, fake_fmu, cluster.scheduler_address)
        dask = run_batch(runs, tmp_path / "dask", executor, FMU_SHA)
    assert (dask.runs, dask.ran, dask.failed) == (pool.runs, pool.ran, pool.failed) == (3, 3, 1)
    assert dask.statuses == pool.statuses == {"ok": 1, "diverged": 1, "error": 1}
    assert (tmp_path / "dask" / "summary.csv").read_text() == (tmp_path / "pool" / "summary.csv").read_text()
    assert (tmp_path / "dask" / "summary.md").read_text() == (tmp_path / "pool" / "summary.md").read_text()
    sha = hashlib.sha256(fake_fmu.read_bytes()).hexdigest()
    store = RunStore(tmp_path / "dask")
    for rid in pd.read_csv(dask.summary).query("status != 'error'")["run_id"]:
        versions = json.loads((store.run_dir(rid) / "versions.json").read_text())
        assert versions["fmu_sha256"] == sha, "the FMU's bytes arrived intact on the worker"
