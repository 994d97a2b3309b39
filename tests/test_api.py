"""The Python API (dualarm.load_experiment, run, open_run, open_batch) and outputs.timeseries, on real short runs."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml

import dualarm
from dualarm.batch.driver import run_batch
from dualarm.batch.executors import FMUSession, execute
from dualarm.batch.sweep import expand_raw
from dualarm.cli import main
from dualarm.config import ConfigError
from dualarm.results import RunDirError
from dualarm.run_history import find_runs
from dualarm.timeseries_keep import BATCH_DEFAULT, kept_rows
from dualarm_fmu.build import built_source_sha256, default_path

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "experiments" / "paper_table1.yaml"
EXAMPLE = ROOT / "examples" / "own_plot.py"
#: 0.04 s of the two-controller case at the paper's 0.8 ms: 51 rows per controller, no drawing.
SMALL = {"name": "small", "controllers": [{"name": "ftsmc", "type": "ftsmc"}, {"name": "nn_ftsmc", "type": "nn_ftsmc"}],
         "timing": {"duration": 0.04, "control_period": 0.8e-3, "plant_step": 0.8e-3},
         "outputs": {"plots": [], "animation": False, "stability": False}}


def test_load_experiment_takes_a_file_or_a_mapping_with_either_kind_of_override():
    from_file = dualarm.load_experiment(PAPER, ["timing.duration=0.5", "ablations=[]"])
    from_dict = dualarm.load_experiment(PAPER, {"timing.duration": 0.5, "ablations": []})
    assert from_file == from_dict and from_file.timing.duration == 0.5 and from_file.ablations == ()
    raw = yaml.safe_load(PAPER.read_text())
    from_mapping = dualarm.load_experiment(raw, ["timing.duration=0.5", "ablations=[]"])
    assert from_mapping == from_file
    assert raw["timing"].get("duration") != 0.5, "the caller's mapping is not modified"
    with pytest.raises(ConfigError) as bad:
        dualarm.load_experiment(SMALL, {"timing.duration": -1, "controllers.0.nonsense": 1})
    assert any(e.startswith("<mapping>: timing.duration: expected a positive number") for e in bad.value.errors)
    assert any("controllers[0]" in e and "nonsense" in e for e in bad.value.errors), bad.value.errors


def test_a_run_in_memory_writes_nothing_and_gives_frames(use_fmu, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    run = dualarm.run(dualarm.load_experiment(SMALL))
    assert list(tmp_path.iterdir()) == [], "nothing written in the working directory"
    assert run.path is None and run.status == "ok" and run.controllers == ["ftsmc", "nn_ftsmc"]
    assert run.config == dualarm.load_experiment(SMALL).model_dump(mode="json")
    metrics = run.metrics
    assert list(metrics.index) == ["ftsmc", "nn_ftsmc"] and metrics.index.name == "controller"
    assert metrics.loc["nn_ftsmc", "rmse_x"] == run.results["controllers"]["nn_ftsmc"]["rmse"]["x"]
    assert np.isnan(metrics.loc["ftsmc", "improvement_pct_x"]), "no improvement of the baseline over itself"
    assert metrics["rmse_x"].dtype == float
    frame = run.timeseries("nn_ftsmc")
    assert frame.columns[0] == "t" and {"z_1", "z_d_3", "e_1", "tau_6", "F_int_6"} <= set(frame.columns)
    assert len(frame) == 51 and frame.t.iloc[-1] == pytest.approx(0.04)
    np.testing.assert_allclose(frame.e_1, frame.z_d_1 - frame.z_1, rtol=0, atol=1e-15)
    rmse = np.sqrt(np.mean(frame[["e_1", "e_2", "e_3"]].to_numpy() ** 2, axis=0))
    np.testing.assert_allclose(rmse, metrics.loc["nn_ftsmc", ["rmse_x", "rmse_y", "rmse_theta"]].to_numpy(float),
                               rtol=1e-12)
    with pytest.raises(KeyError, match="ftsmc, nn_ftsmc"):
        run.timeseries("pid")


def test_a_run_into_a_folder_reads_back_as_the_same_frames(use_fmu, tmp_path):
    config = dualarm.load_experiment(SMALL, {"outputs.timeseries": "every 7 steps"})
    run = dualarm.run(config, out=tmp_path / "small")
    again = dualarm.open_run(tmp_path / "small")
    assert again.path == tmp_path / "small" == run.path and again.status == run.status == "ok"
    assert again.config == run.config and again.versions == run.versions and again.results == run.results
    pd.testing.assert_frame_equal(again.metrics, run.metrics)
    for name in run.controllers:
        memory, folder = run.timeseries(name), again.timeseries(name)
        assert list(memory.columns) == list(folder.columns)
        # the CSV holds 12 significant digits
        np.testing.assert_allclose(folder.to_numpy(float), memory.to_numpy(float), rtol=1e-11, atol=1e-300)
        # every 7th of the 51 steps (0, 7, ..., 49) and the last (50)
        np.testing.assert_allclose(folder.t, kept_rows(51, 7) * 0.8e-3, rtol=1e-12)
        assert list(kept_rows(51, 7)) == [0, 7, 14, 21, 28, 35, 42, 49, 50]
    full = dualarm.run(dualarm.load_experiment(SMALL))
    np.testing.assert_array_equal(full.timeseries("ftsmc").to_numpy()[kept_rows(51, 7)],
                                  run.timeseries("ftsmc").to_numpy())
    assert full.results["controllers"] == run.results["controllers"], "metrics come from every step, whatever is kept"


def test_timeseries_none_keeps_no_files_and_the_report_says_so(use_fmu, tmp_path):
    config = dualarm.load_experiment(SMALL, {"outputs.timeseries": "none", "outputs.plots": "all"})
    run = dualarm.run(config, out=tmp_path / "none")
    assert not (tmp_path / "none" / "timeseries").exists() and not (tmp_path / "none" / "plots").exists()
    assert "No timeseries kept" in (tmp_path / "none" / "report.md").read_text()
    again = dualarm.open_run(tmp_path / "none")
    pd.testing.assert_frame_equal(again.metrics, run.metrics)
    with pytest.raises(LookupError, match="outputs.timeseries: none"):
        again.timeseries("ftsmc")
    assert main(["report", str(tmp_path / "none")]) == 0


@pytest.mark.parametrize("value, canonical", [("full", "full"), ("none", "none"), ("every 10 steps", "every 10 steps"),
                                              ("every 1 step", "full"), ("every 3 step", "every 3 steps")])
def test_timeseries_settings_are_read_canonically(value, canonical):
    assert dualarm.load_experiment(SMALL, {"outputs.timeseries": value}).outputs.timeseries == canonical


@pytest.mark.parametrize("value", ["every", "every 0 steps", "every -2 steps", "10", 10, "all", None, "every 2.5 steps"])
def test_a_bad_timeseries_setting_is_a_config_error_naming_key_expected_and_found(value, tmp_path, capsys):
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump({**SMALL, "outputs": {"timeseries": value}}))
    assert main(["validate", str(path)]) == 2
    err = capsys.readouterr().err
    assert f'{path}: outputs.timeseries: expected "full", "none" or "every N steps"' in err, err
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == 2 and not (tmp_path / "out").exists()


def test_the_schema_accepts_exactly_the_settings_validate_accepts():
    jsonschema = pytest.importorskip("jsonschema")
    from dualarm.config import json_schema

    schema = json_schema()
    for value, ok in [("full", True), ("none", True), ("every 10 steps", True), ("every 1 step", True),
                      ("every", False), (10, False), ("every 2.5 steps", False)]:
        errors = list(jsonschema.Draft202012Validator(schema).iter_errors({**SMALL, "outputs": {"timeseries": value}}))
        assert (not errors) == ok, (value, errors[:1])


def test_a_batch_keeps_every_10th_step_unless_its_file_says(tmp_path):
    sweep = {**SMALL, "sweep": {"grid": {"uncertainty.mass_factor": [1.0, 1.3]}}}
    assert BATCH_DEFAULT == "every 10 steps"
    assert {r.config.outputs.timeseries for r in expand_raw(sweep, Path("s.yaml"))} == {"every 10 steps"}
    full = {**sweep, "outputs": {**SMALL["outputs"], "timeseries": "full"}}
    assert {r.config.outputs.timeseries for r in expand_raw(full, Path("s.yaml"))} == {"full"}
    assert dualarm.load_experiment(SMALL).outputs.timeseries == "full", "dualarm run and dualarm.run: full"


class _InlineExecutor:
    """The batch's executor protocol in this process (one FMU session, runs in order)."""

    def __init__(self, fmu_path: Path) -> None:
        self.fmu_path = fmu_path

    def run(self, tasks, on_outcome) -> None:
        session = FMUSession(self.fmu_path)
        try:
            for task in tasks:
                on_outcome(execute(session, task))
        finally:
            session.close()


def test_open_batch_gives_one_row_per_run_and_controller(fmu_path, tmp_path):
    sweep = {**SMALL, "sweep": {"grid": {"uncertainty.mass_factor": [1.0, 1.3]}}}
    planned = expand_raw(sweep, Path("sweep.yaml"))
    result = run_batch(planned, tmp_path, _InlineExecutor(fmu_path), built_source_sha256(fmu_path))
    assert (result.ran, result.failed) == (2, 0)
    frame = dualarm.open_batch(tmp_path)
    assert len(frame) == 4 and list(frame.columns[:8]) == ["run_id", "file", "experiment", "index", "seed",
                                                           "run_status", "uncertainty.mass_factor", "controller"]
    assert sorted(frame["uncertainty.mass_factor"].unique()) == [1.0, 1.3]
    assert set(frame.controller) == {"ftsmc", "nn_ftsmc"} and set(frame.experiment) == {"small"}
    for rid, rows in frame.groupby("run_id"):
        run = dualarm.open_run(tmp_path / "runs" / rid)
        pd.testing.assert_frame_equal(rows.set_index("controller")[run.metrics.columns], run.metrics,
                                      check_names=False)
        assert len(run.timeseries("ftsmc")) == len(kept_rows(51, 10)), "the batch's runs keep every 10th step"
    listed = find_runs(tmp_path)
    assert sorted(Path(e.path).name for e in listed) == sorted(frame.run_id.unique()), "the batch's runs, not itself"
    assert {tuple(e.overrides) for e in listed} == {("uncertainty.mass_factor=1.0",), ("uncertainty.mass_factor=1.3",)}
    # the analysis a user writes: the mean RMSE per controller and mass factor
    table = frame.pivot_table(index="uncertainty.mass_factor", columns="controller", values="rmse_x")
    assert table.shape == (2, 2) and table.notna().all().all()
    with pytest.raises(RunDirError, match="not a batch folder"):
        dualarm.open_batch(tmp_path / "runs")


def test_run_refuses_a_sweep_and_takes_a_path(use_fmu, tmp_path):
    with pytest.raises(ConfigError, match="sweep"):
        dualarm.run({**SMALL, "sweep": {"seeds": 2}})
    path = tmp_path / "small.yaml"
    path.write_text(yaml.safe_dump(SMALL))
    run = dualarm.run(path, out=tmp_path / "out")
    assert run.versions["file"] == str(path) and run.versions["overrides"] == []
    assert (tmp_path / "out" / "manifest.json").is_file()


def test_open_run_refuses_what_is_not_a_run_folder(tmp_path):
    with pytest.raises(RunDirError, match="no such directory"):
        dualarm.open_run(tmp_path / "absent")


def test_the_example_script_runs_in_a_fresh_folder(fmu_path, tmp_path):
    # the script builds its FMU on demand into the cache; give it the session's, as a user would have it built
    cached = default_path("native")
    if not cached.exists():
        cached.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(fmu_path, cached)
    work = tmp_path / "work"
    work.mkdir()
    done = subprocess.run([sys.executable, str(EXAMPLE), "--duration", "0.05", "--out-dir", "out"], cwd=work,
                          capture_output=True, text=True, timeout=300, env={**os.environ, "MPLBACKEND": "Agg"})
    assert done.returncode == 0, done.stderr
    assert sorted(p.name for p in work.iterdir()) == ["out"], "the script writes only where it is told"
    assert (work / "out" / "plot.png").stat().st_size > 10_000
    assert (work / "out" / "runs" / "short" / "report.md").is_file()
    assert "nn_ftsmc" in done.stdout and "largest difference in e_1" in done.stdout
