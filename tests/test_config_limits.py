"""Sizes, ranges and code in configs: what validate refuses before anything is allocated or run."""

from __future__ import annotations

import warnings
from pathlib import Path

import pytest
import yaml

from dualarm.batch.sweep import expand_files
from dualarm.cli import main
from dualarm.config import ConfigError, load_experiment, validate
from dualarm.config.limits import (CONFIRM_BATCH_RUNS, MAX_BATCH_RUNS, MAX_RUN_BYTES, MAX_STEPS, MAX_SUBSTEPS,
                                   run_memory_bytes, signal_width)
from dualarm.controllers import controller_class
from dualarm.experiment import simulate
from dualarm.inprocess_plant import InProcessPlant

from test_config_hostile import bounded_run

PAPER = Path(__file__).resolve().parents[1] / "experiments" / "paper_table1.yaml"
TWO = [{"name": "ftsmc", "type": "ftsmc"}, {"name": "nn_ftsmc", "type": "nn_ftsmc"}]


def errors_of(path: Path, *sets: str) -> list[str]:
    with pytest.raises(ConfigError) as info:
        load_experiment(path, list(sets))
    return info.value.errors


@pytest.mark.parametrize("setting, limit", [
    ("timing.duration=1.0e7", f"at most {MAX_STEPS} control periods per run"),
    ("timing.control_period=1.0e-9", f"at most {MAX_STEPS} control periods per run"),
    ("timing.plant_step=1.0e-9", f"at most {MAX_SUBSTEPS} plant RK4 steps per control period"),
    ("timing.plant_step=1.0e-308", f"at most {MAX_SUBSTEPS} plant RK4 steps per control period"),
])
def test_time_grids_past_the_limits_are_refused(setting, limit):
    errors = errors_of(PAPER, setting)
    assert any(e.startswith(f"{PAPER}: timing: expected {limit}") for e in errors), errors


def test_the_run_memory_estimate_counts_controllers_and_ablations():
    # 300 s of paper_table1 (three controllers) with its seven ablations: about 6.5 GiB estimated, past the
    # limit; 150 s fits, and so does 300 s without the ablations (an eighth of the tables)
    errors = errors_of(PAPER, "timing.duration=300")
    assert any(f"{PAPER}: timing: expected a run whose timeseries fit in 4 GiB" in e and "and 7 ablations" in e
               for e in errors), errors
    load_experiment(PAPER, ["timing.duration=150"])
    config = load_experiment(PAPER, ["timing.duration=300", "ablations=[]"])
    rows = 300 / config.timing.control_period + 1
    widths = [signal_width(c.cls) for c in config.controllers]
    assert widths == [59 + 12, 59 + 20, 59 + 18], "base columns + each controller's signals"
    assert run_memory_bytes([config]) == pytest.approx(8 * rows * sum(widths) + 60 * rows * max(widths))
    assert run_memory_bytes([config]) < MAX_RUN_BYTES


@pytest.mark.parametrize("sweep, count", [
    ({"grid": {"disturbance.scale": {"start": 0, "stop": 1, "step": 1e-12}}}, "1e+12"),
    ({"seeds": 100_000_000}, "1e+08"),
    ({"grid": {"disturbance.scale": {"start": 0, "stop": 1, "num": 10**30}}}, "1e+30"),
    ({"grid": {f"controllers.ftsmc.K3.{i}": [1.0, 2.0] for i in range(3)}, "seeds": 20_000}, "1.6e+05"),
])
def test_sweeps_are_counted_not_built(tmp_path, sweep, count):
    # in a subprocess under a memory limit: building the list of 1e12 runs would fail, not hang
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump({"name": "s", "controllers": TWO, "sweep": sweep}))
    result = bounded_run("validate", str(path))
    assert result.returncode == 2 and "Traceback" not in result.stderr, result.stderr[-2000:]
    assert f"{path}: sweep: expected at most {MAX_BATCH_RUNS} runs per batch" in result.stderr, result.stderr
    assert f"got {count} runs" in result.stderr, result.stderr


def test_a_batch_past_the_confirmation_threshold_needs_yes(tmp_path, capsys):
    path = tmp_path / "b.yaml"
    path.write_text(yaml.safe_dump({"name": "b", "controllers": TWO[:1], "timing": {"duration": 0.01},
                                    "sweep": {"seeds": CONFIRM_BATCH_RUNS + 1}}))
    assert main(["batch", str(path), "--dry-run", "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert f"batch: expected at most {CONFIRM_BATCH_RUNS} runs without --yes, got {CONFIRM_BATCH_RUNS + 1} runs" in err
    assert "controller steps in all" in err and "--yes" in err
    assert not (tmp_path / "out").exists(), "nothing is written"
    assert len(expand_files([path], confirmed=True)) == CONFIRM_BATCH_RUNS + 1


@pytest.mark.parametrize("setting, key, expected", [
    ("plant.initial.z=[5, 5, 0]", "plant.initial.z", "expected a pose both arms can reach (plant geometry)"),
    ("plant.max_condition=1.0001", "plant.initial.z", "condition <= plant.max_condition = 1.0001"),
    ("plant.gravity=-1", "plant.gravity", "expected a non-negative number"),
    ("plant.max_condition=0.5", "plant", "FMU accepts (after uncertainty), got bad plant parameters: "
                                         "max_condition: expected a number > 1"),
    ("controllers.nn_ftsmc.rbf.width=1.0e308", "controllers[1].rbf.width", "less than or equal to 1000000"),
    ("controllers.nn_ftsmc.rbf.width=1.0e-308", "controllers[1].rbf.width", "greater than or equal to 0.000000001"),
    ("controllers.nn_ftsmc.rbf.centres=[-.inf, 2]", "controllers[1].rbf.centres[0]", "finite number"),
    ("plant.object_inertia=1.0e308", "plant.object_inertia", "of magnitude <= 1e6"),
    ("uncertainty.mass_factor=1.0e308", "uncertainty.mass_factor", "of magnitude <= 1e3"),
])
def test_what_would_fail_at_run_time_is_a_config_error(setting, key, expected):
    errors = errors_of(PAPER, setting)
    assert any(e.startswith(f"{PAPER}: {key}: ") and expected in e for e in errors), errors


VALUES = ["1.0e308", "-1.0e308", "1.0e-308", ".nan", ".inf", "-.inf", "0", "-1"]
DISTURBANCES = {
    "sinusoids": {"kind": "sinusoids", "sinusoids": [{"amplitude": 1.0, "frequency": 2.0, "phase": 0.0}]},
    "noise": {"kind": "noise", "noise": {"rms": 1.0, "cutoff": 5.0, "components": 8}, "seed": 2},
}


def numeric_keys(obj, path=()):
    """Dotted keys of every number in a resolved config (every item of a list of mappings, the first of a list)."""
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield from numeric_keys(v, (*path, str(k)))
    elif isinstance(obj, (list, tuple)) and obj:
        items = enumerate(obj) if isinstance(obj[0], dict) else [(0, obj[0])]
        for i, v in items:
            yield from numeric_keys(v, (*path, str(i)))
    elif isinstance(obj, (int, float)) and not isinstance(obj, bool):
        yield ".".join(path)


@pytest.mark.parametrize("disturbance", DISTURBANCES)
def test_every_numeric_setting_at_extreme_values_is_a_config_error_or_a_run(tmp_path, disturbance):
    raw = {"name": "x", "seed": 1, "disturbance": DISTURBANCES[disturbance],
           "uncertainty": {"factors": {"link_masses": 1.0, "gravity": 1.0},
                           "random": {"fields": ["object_mass"], "low": 0.9, "high": 1.1}},
           "controllers": [*TWO, {"name": "ct", "type": "computed_torque"}],
           "timing": {"duration": 0.02, "control_period": 0.001, "plant_step": 0.001}}
    path = tmp_path / "x.yaml"
    path.write_text(yaml.safe_dump(raw))
    keys = list(numeric_keys(load_experiment(path).model_dump(mode="json")))
    assert len(keys) > 50 and "controllers.1.rbf.width" in keys and "timing.plant_step" in keys
    ran = 0
    for key in keys:
        for value in VALUES:
            try:
                config = load_experiment(path, [f"{key}={value}"])
            except ConfigError:
                continue
            ran += 1
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)   # a diverging run overflows on its way
                for spec in config.controllers:
                    status = simulate(InProcessPlant(), spec, config).metrics["status"]
                    assert status in ("ok", "diverged"), (key, value, spec.name, status)
    assert ran > 20, "the run half is exercised: some settings take some of these values (46 of them do)"


def write_module(tmp_path: Path, name: str, body: str, monkeypatch) -> None:
    (tmp_path / f"{name}.py").write_text(body)
    monkeypatch.syspath_prepend(str(tmp_path))


@pytest.mark.parametrize("body, found", [
    ("import sys\nsys.exit(0)\n", "SystemExit: 0"),
    ("raise RuntimeError('boom')\n", "RuntimeError: boom"),
    ("def broken(:\n", "SyntaxError"),
    ("import no_such_module_anywhere\n", "ModuleNotFoundError"),
])
def test_a_user_module_that_fails_on_import_is_a_config_error(tmp_path, monkeypatch, capsys, body, found):
    name = f"user_mod_{abs(hash(body))}"
    write_module(tmp_path, name, body, monkeypatch)
    path = tmp_path / "exp.yaml"
    path.write_text(yaml.safe_dump({"name": "t", "controllers": [{"name": "mine", "type": f"{name}:Mine"}]}))
    assert main(["validate", str(path)]) == 2
    err = capsys.readouterr().err
    assert (f'{path}: controllers[0].type: expected "module:ClassName" naming a Controller subclass' in err
            and f"importing '{name}' raised" in err), err
    assert found in err, err


def test_keyboard_interrupt_in_a_user_module_still_interrupts(tmp_path, monkeypatch):
    write_module(tmp_path, "user_mod_interrupt", "raise KeyboardInterrupt\n", monkeypatch)
    with pytest.raises(KeyboardInterrupt):
        controller_class("user_mod_interrupt:Mine")


def test_a_user_settings_model_that_raises_is_a_config_error(tmp_path, monkeypatch):
    write_module(tmp_path, "user_mod_settings", (
        "import numpy as np\nfrom pydantic import field_validator\n"
        "from dualarm.controllers import Controller, ControllerSettings\n"
        "class Mine(Controller):\n"
        "    class Settings(ControllerSettings):\n"
        "        k: float = 1.0\n"
        "        @field_validator('k')\n"
        "        @classmethod\n"
        "        def _k(cls, v):\n"
        "            raise RuntimeError('not a ValueError')\n"
        "    def step(self, t, meas, ref):\n"
        "        return np.zeros(6)\n"), monkeypatch)
    with pytest.raises(ConfigError, match=r"x\.yaml: controllers\[0\]: expected settings that "
                                          r"user_mod_settings:Mine\.Settings accepts, got an error from it: "
                                          r"RuntimeError: not a ValueError"):
        validate({"name": "t", "controllers": [{"name": "m", "type": "user_mod_settings:Mine", "k": 2.0}]}, "x.yaml")



def test_an_ablation_does_not_repeat_the_files_own_errors():
    # paper_table1 has six ablations; each inherits the bad width and the unreachable waypoint
    errors = errors_of(PAPER, "controllers.nn_ftsmc.rbf.width=1.0e308",
                       "trajectory.waypoints=[[5, 5, 0], [1.2, 1.9, 0.349]]")
    assert len([e for e in errors if "rbf.width" in e]) == 1, errors
    assert len([e for e in errors if "trajectory.waypoints[0]" in e]) == 1, errors
    errors = errors_of(PAPER, "ablations.0.set={controllers.nn_ftsmc.rbf.width: 1.0e308}")
    assert errors == [f"{PAPER}: ablations[0] (period_1ms): controllers[1].rbf.width: expected less than or equal "
                      f'to 1000000, got 1e+308'], "an ablation's own error is still listed (1.0e308 read as a float)"
