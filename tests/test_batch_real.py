"""The batch with the real runner: FMU sessions in spawned workers and on a loopback Dask cluster, and the CLI."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest
import yaml
from numpy.testing import assert_allclose

import dualarm_fmu.build
from dualarm.batch.driver import run_batch
from dualarm.batch.executors import FMUSession, ProcessExecutor
from dualarm.batch.store import RunStore
from dualarm.batch.sweep import derive_seeds, expand_raw
from dualarm.cli import main
from dualarm_fmu.build import built_source_sha256, fmu_sha256

EXPERIMENT = {
    "name": "real_batch", "seed": 4,
    "disturbance": {"kind": "authors", "scale": 3.0, "random_phase": True},
    "controllers": [{"name": "ftsmc", "type": "ftsmc"}, {"name": "nn_ftsmc", "type": "nn_ftsmc"}],
    "timing": {"duration": 0.08, "control_period": 0.8e-3, "plant_step": 0.8e-3},
    "outputs": {"plots": [], "animation": False},
    "sweep": {"grid": {"uncertainty.mass_factor": [1.0, 1.3]}, "seeds": 2},
}


@pytest.fixture(scope="module")
def planned():
    return expand_raw(EXPERIMENT, Path("real.yaml"))


@pytest.fixture(scope="module")
def pool_batch(tmp_path_factory, planned, fmu_path):
    out = tmp_path_factory.mktemp("pool")
    return run_batch(planned, out, ProcessExecutor(FMUSession, fmu_path, jobs=2), built_source_sha256(fmu_path)), out


def test_real_runs_record_their_seed_fmu_and_metrics(pool_batch, planned, fmu_path):
    result, out = pool_batch
    assert (result.runs, result.ran, result.failed) == (4, 4, 0)
    table = pd.read_csv(result.summary)
    store = RunStore(out)
    assert set(table["seed"]) == set(derive_seeds(4, 2))
    for _, row in table.iterrows():
        run_dir = store.run_dir(row["run_id"])
        config = yaml.safe_load((run_dir / "config.yaml").read_text())
        assert config["seed"] == row["seed"], "the seed is in the run's resolved config"
        assert config["uncertainty"]["mass_factor"] == row["sweep:uncertainty.mass_factor"]
        versions = json.loads((run_dir / "versions.json").read_text())
        assert versions["fmu_sha256"] == fmu_sha256(fmu_path)
        assert versions["fmu_source_sha256"] == built_source_sha256(fmu_path)
        metrics = json.loads((run_dir / "metrics.json").read_text())
        for name in ("ftsmc", "nn_ftsmc"):
            for axis in ("x", "y", "theta"):
                assert row[f"{name}.rmse.{axis}"] == pytest.approx(metrics["controllers"][name]["rmse"][axis],
                                                                   rel=1e-15), "CSV round trip of a float"
    # the seed reaches the disturbance: two seeds at one mass factor give different errors
    one_factor = table[table["sweep:uncertainty.mass_factor"] == 1.3]
    assert one_factor["ftsmc.rmse.x"].nunique() == 2


def test_real_dask_cluster_gives_the_same_summary_as_the_process_pool(pool_batch, planned, fmu_path, tmp_path):
    distributed = pytest.importorskip("distributed")
    from dualarm.batch.dask_executor import DaskExecutor

    result, out = pool_batch
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        executor = DaskExecutor(FMUSession, fmu_path, cluster.scheduler_address)
        dask = run_batch(planned, tmp_path, executor, built_source_sha256(fmu_path))
    assert (dask.ran, dask.failed) == (4, 0)
    assert len(executor.workers_used) == 2
    # the same FMU and configs on another host process must give bit-identical results
    assert (tmp_path / "summary.csv").read_text() == (out / "summary.csv").read_text()
    assert (tmp_path / "summary.md").read_text() == (out / "summary.md").read_text()
    for rid in pd.read_csv(dask.summary)["run_id"]:
        a = pd.read_csv(tmp_path / "runs" / rid / "timeseries" / "nn_ftsmc.csv")
        b = pd.read_csv(out / "runs" / rid / "timeseries" / "nn_ftsmc.csv")
        assert_allclose(a.to_numpy(), b.to_numpy(), rtol=0, atol=0, err_msg="Dask vs pool timeseries")


def test_cli_config_errors_exit_2_and_write_nothing(tmp_path, capsys):
    good = tmp_path / "good.yaml"
    good.write_text(yaml.safe_dump(EXPERIMENT))
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump(dict(EXPERIMENT, sweep={"grid": {"uncertainty.mass_factor": [1.0, 0.0]},
                                                          "seeds": 0})))
    out = tmp_path / "out"
    assert main(["batch", str(good), str(bad), "--out", str(out), "--set", "timing.duration=-1"]) == 2
    err = capsys.readouterr().err
    assert f"{good}" in err and f"{bad}" in err and "duration" in err and "seeds" in err, err
    assert not out.exists(), "nothing written on a config error"


def test_cli_json_counts_a_divergence_as_a_result_and_resume_skips_it(tmp_path, fmu_path, monkeypatch, capsys):
    monkeypatch.setattr(dualarm_fmu.build, "build_fmu", lambda *args, **kwargs: fmu_path)
    experiment = dict(EXPERIMENT, sweep={"zip": [{"divergence.max_abs_error": [[0.1, 0.1, 0.5], [1e-9, 1e-9, 1e-9]]}]})
    path = tmp_path / "e.yaml"
    path.write_text(yaml.safe_dump(experiment))
    out = tmp_path / "out"
    args = ["batch", str(path), "--out", str(out), "--jobs", "2", "--json"]
    assert main(args) == 0, "a diverged run is a result: exit 0 when no run errored"
    first = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert first == {"runs": 2, "ran": 2, "skipped": 0, "damaged": 0, "refused": 0, "ok": 1, "diverged": 1,
                     "oscillating": 0, "failed": 0, "summary": str(out / "summary.csv")}
    table = pd.read_csv(out / "summary.csv")
    assert sorted(table["status"]) == ["diverged", "ok"]
    assert "past the bound" in table.loc[table["status"] == "diverged", "error"].item()
    assert main(args) == 0
    second = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert (second["ran"], second["skipped"], second["diverged"]) == (0, 2, 1), "resume skips finished runs"
    assert main(args + ["--force", "--dry-run"]) == 0
    listing = capsys.readouterr().out
    assert listing.count("ok") + listing.count("diverged") >= 2
