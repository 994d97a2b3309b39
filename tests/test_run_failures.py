"""What fails during a run is a recorded failure of that controller: exit 1, metrics.json with the cause."""

from __future__ import annotations

import json
import textwrap
from pathlib import Path

import pandas as pd
import pytest
import yaml

from dualarm.cli import main
from dualarm.config import ExperimentConfig
from dualarm.experiment import run_experiment, run_status

BASE = {"name": "failures", "seed": 1,
        "controllers": [{"name": "ftsmc", "type": "ftsmc"}, {"name": "nn_ftsmc", "type": "nn_ftsmc"}],
        "timing": {"duration": 0.02, "control_period": 0.8e-3, "plant_step": 0.8e-3},
        "outputs": {"plots": ["x", "torques"], "animation": False}}

USER_CONTROLLERS = '''
import numpy as np
from dualarm.controllers.ftsmc import FTSMC

class RaisesLater(FTSMC):
    def step(self, t, meas, ref):
        if t > 0.005:
            raise KeyError("lost a key")
        return super().step(t, meas, ref)

class ThreeTorques(FTSMC):
    def step(self, t, meas, ref):
        return super().step(t, meas, ref)[:3]

class NoTorques(FTSMC):
    def step(self, t, meas, ref):
        return None

class BrokenInit(FTSMC):
    def __init__(self, *args):
        raise RuntimeError("cannot start")
'''


def controllers_of(out: Path) -> dict:
    return json.loads((out / "metrics.json").read_text())["controllers"]


def test_user_controllers_that_raise_or_return_the_wrong_shape_fail_alone(tmp_path, use_fmu, monkeypatch, capsys):
    module = tmp_path / "user_ctrl_9b.py"
    module.write_text(textwrap.dedent(USER_CONTROLLERS))
    monkeypatch.syspath_prepend(str(tmp_path))
    experiment = dict(BASE, controllers=[
        {"name": "ftsmc", "type": "ftsmc"},
        {"name": "raises", "type": "user_ctrl_9b:RaisesLater"},
        {"name": "three", "type": "user_ctrl_9b:ThreeTorques"},
        {"name": "none", "type": "user_ctrl_9b:NoTorques"},
        {"name": "broken", "type": "user_ctrl_9b:BrokenInit"},
        {"name": "nn_ftsmc", "type": "nn_ftsmc"}])
    path = tmp_path / "user.yaml"
    path.write_text(yaml.safe_dump(experiment))
    out = tmp_path / "out"
    assert main(["run", str(path), "--out", str(out), "--json"]) == 1
    captured = capsys.readouterr()
    assert "Traceback" not in captured.err
    m = controllers_of(out)
    assert m["ftsmc"]["status"] == m["nn_ftsmc"]["status"] == "ok", "the others' results are kept"
    assert m["ftsmc"]["rmse"]["x"] > 0 and m["nn_ftsmc"]["t_end"] == pytest.approx(0.02, abs=1e-12)
    assert m["raises"]["status"] == "error"
    assert m["raises"]["error"].startswith("controller 'raises' failed at t = 0.0056 s: KeyError: 'lost a key'")
    assert m["three"]["status"] == "error" and m["three"]["error"] == \
        "controller 'three' failed at t = 0 s: returned torques of shape (3,), expected (6,)"
    assert m["none"]["status"] == "error" and "shape (), expected (6,)" in m["none"]["error"]
    assert m["broken"]["status"] == "error" and m["broken"]["error"] == \
        "controller 'broken' could not be set up: RuntimeError: cannot start"
    frame = pd.read_csv(out / "timeseries" / "raises.csv")
    assert frame["t"].iloc[-1] == pytest.approx(0.0056, abs=1e-12), "its timeseries up to the failure"
    assert len(pd.read_csv(out / "timeseries" / "broken.csv")) == 0
    assert "raises" in (out / "report.md").read_text()
    line = json.loads(captured.out.strip().splitlines()[-1])
    assert line["failed"] is True and len(line["errors"]) == 4


def test_an_fmu_initialization_failure_is_recorded_not_raised(tmp_path, fmu_path):
    # schema only (validate may refuse this pose before a run): the run itself must record the failure
    config = ExperimentConfig.model_validate(dict(BASE, plant={"initial": {"z": [5.0, 5.0, 0.0]}}))
    result = run_experiment(config, tmp_path / "out", fmu_path=fmu_path)
    assert result.failed and result.status == "error"
    for name, m in controllers_of(tmp_path / "out").items():
        assert m["status"] == "error" and m["error"].startswith("FMU initialization failed: FMUError"), m
        assert "out of reach" in m["error"]
    assert (tmp_path / "out" / "report.md").is_file()


def test_run_status_ranks_error_over_diverged_over_other_results():
    assert run_status(["ok", "ok"]) == "ok"
    assert run_status(["ok", "oscillating"]) == "oscillating"
    assert run_status(["oscillating", "diverged", "ok"]) == "diverged"
    assert run_status(["diverged", "error"]) == "error"
