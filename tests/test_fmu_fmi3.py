"""The FMI 3.0 FMU and model exchange: fmpy validates the FMI 3.0 FMU; its co-simulation agrees with the FMI 2.0
FMU's over 1 s (fmpy's simulate_fmu, and the runner's PlantFMU); fmpy's model exchange run (CVode, rtol 1e-10)
agrees with co-simulation over 1 s; leaving the workspace ends a model exchange run with the reason logged; the
runner steps either version with identical results."""

from __future__ import annotations

import ctypes
import json
from pathlib import Path

import numpy as np
import pytest
from dualarm_plant import flat
from fmpy import read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu

from dualarm.cli import main
from dualarm.fmi import PlantFMU

PAPER = Path(__file__).resolve().parents[1] / "experiments" / "paper_table1.yaml"
OUTPUTS = [s.name for sig in flat.OUTPUTS for s in sig.scalars()]
#: 1 s of motion: the holding torques plus 0.5 N m sinusoids (the object moves centimetres and a fraction of a rad)
STEPS, H = 1000, 1e-3
#: The runs through fmpy's simulate_fmu (constant inputs, so that both interfaces see the same ones): no gravity,
#: an initial velocity and constant torques; the object moves 4 cm, 19 cm and 0.54 rad in 1 s. (With gravity
#: the unforced plant falls away from its holding pose, turning up to 3 rad: CVode's own error at rtol 1e-10 then
#: reaches 3e-6 in F and ddz, 2e-8 at rtol 1e-12.)
MOVING = {"gravity": 0.0, "dz0[1]": 0.05, "dz0[2]": -0.03, "dz0[3]": 0.2}
TORQUES = np.array([0.5, -0.3, 0.2, -0.5, 0.3, -0.2])


@pytest.fixture(scope="module")
def versions(fmu_path, fmu3_path) -> dict[int, Path]:
    return {2: fmu_path, 3: fmu3_path}


def _start_values(fmi: int, tau: np.ndarray) -> dict:
    """Torques and the moving start, by each version's variable names (FMI 3.0: tau is one array)."""
    torques = {"tau": list(tau)} if fmi == 3 else {f"tau[{k + 1}]": float(v) for k, v in enumerate(tau)}
    return {**torques, **MOVING}


def _outputs(result, fmi: int) -> np.ndarray:
    """simulate_fmu's result as (rows, 31) in flat's output order (FMI 3.0's arrays spread out)."""
    columns = []
    for name in result.dtype.names[1:]:
        values = result[name]
        columns += [values[:, k] for k in range(values.shape[1])] if values.ndim == 2 else [values]
    return np.column_stack(columns)


def _simulate(path: Path, fmi: int, fmi_type: str, **options) -> np.ndarray:
    """simulate_fmu over 1 s from the MOVING start with TORQUES, every output every 10 ms."""
    names = [sig.key if (fmi == 3 and len(set(sig.units)) == 1 and sig.size > 1) else s.name
             for sig in flat.OUTPUTS for s in sig.scalars()]
    output = list(dict.fromkeys(names))
    result = simulate_fmu(str(path), fmi_type=fmi_type, stop_time=1.0, output_interval=0.01, output=output,
                          start_values=_start_values(fmi, TORQUES), **options)
    assert result["time"][-1] == pytest.approx(1.0)
    return _outputs(result, fmi)


def test_fmpy_validates_the_fmi3_fmu_and_its_arrays(fmu3_path):
    assert validate_fmu(str(fmu3_path)) == [], "fmpy.validation.validate_fmu"
    md = read_model_description(str(fmu3_path), validate=True)
    assert md.fmiVersion == "3.0" and md.coSimulation and md.modelExchange
    variables = {v.name: v for v in md.modelVariables}
    assert variables["tau"].shape == (6,) and variables["q"].shape == (6,) and variables["link_lengths"].shape == (2, 3)
    assert variables["z[1]"].shape == () and variables["z[3]"].unit == "rad", "mixed units stay scalars"
    assert [v.name for v in md.modelVariables if v.causality == "independent"] == ["time"]
    assert md.numberOfContinuousStates == 6
    assert [u.variable.derivative.name for u in md.derivatives] == ["z[1]", "z[2]", "z[3]", "dz[1]", "dz[2]", "dz[3]"]


def test_fmi2_fmu_declares_model_exchange_with_states_z_and_dz(fmu_path):
    assert validate_fmu(str(fmu_path)) == []
    md = read_model_description(str(fmu_path), validate=True)
    assert md.modelExchange is not None and md.numberOfContinuousStates == 6
    assert [u.variable.name for u in md.derivatives] == ["dz[1]", "dz[2]", "dz[3]", "ddz[1]", "ddz[2]", "ddz[3]"]
    assert [u.variable.derivative.name for u in md.derivatives] == ["z[1]", "z[2]", "z[3]", "dz[1]", "dz[2]", "dz[3]"]


def test_fmi3_cosimulation_agrees_with_fmi2_through_fmpy(versions):
    """fmpy's simulate_fmu, 1 s, each version with its own variable names."""
    runs = {fmi: _simulate(path, fmi, "CoSimulation") for fmi, path in versions.items()}
    difference = np.abs(runs[3] - runs[2]) / (1.0 + np.abs(runs[2]))
    print(f"FMI 3.0 vs FMI 2.0 co-simulation through simulate_fmu, 1 s: max relative difference {difference.max():.3g}")
    assert np.ptp(runs[2][:, 2]) > 0.1, "the object turns (the run is not at rest)"
    assert difference.max() <= 1e-12


def test_fmi3_cosimulation_agrees_with_fmi2_through_the_runner(versions, holding_torque):
    """PlantFMU steps both: a parameter inside an FMI 3.0 array set, inputs changing every step."""
    runs = {}
    for fmi, path in versions.items():
        with PlantFMU(path) as fmu:
            assert fmu.fmi == fmi
            fmu.initialize({"link_masses[2,3]": 1.1, "gravity": 9.7, "z0[1]": 0.545})
            rows = [fmu.read()]
            for k in range(STEPS):
                t = k * H
                fmu.step(t, H, holding_torque + 0.5 * np.sin(2 * np.pi * t + np.arange(6)),
                         0.1 * np.cos(3 * t + np.arange(6)))
                rows.append(fmu.read())
        runs[fmi] = np.array(rows)
    difference = np.abs(runs[3] - runs[2]) / (1.0 + np.abs(runs[2]))
    print(f"FMI 3.0 vs FMI 2.0 through PlantFMU, 1000 steps: max relative difference {difference.max():.3g}")
    assert np.ptp(runs[2][:, 0]) > 0.01, "the object moves"
    assert difference.max() <= 1e-12


@pytest.mark.parametrize("fmi", [2, 3])
def test_model_exchange_agrees_with_cosimulation(versions, fmi):
    """fmpy's ModelExchange run (CVode, rtol 1e-10) against co-simulation (RK4 in 1 ms steps, whose own error
    is about 1e-11: fmu/README.md), 1 s, every output every 10 ms. Measured: 4e-8."""
    cs = _simulate(versions[fmi], fmi, "CoSimulation")
    me = _simulate(versions[fmi], fmi, "ModelExchange", solver="CVode", relative_tolerance=1e-10)
    difference = np.abs(me - cs) / (1.0 + np.abs(cs))
    worst = np.unravel_index(difference.argmax(), difference.shape)
    print(f"FMI {fmi}.0 model exchange vs co-simulation, 1 s: max relative difference {difference.max():.3g} "
          f"({OUTPUTS[worst[1]]} at t = {worst[0] * 0.01:.2f} s)")
    assert np.ptp(cs[:, 2]) > 0.1
    assert difference.max() <= 1e-6


#: What _collect received. fmpy's FMI 2.0 logger proxy keeps the last logger given to simulate_fmu in a global
#: (its default callbacks call it from then on), so the logger must outlive the test: a module-level function.
LOGGED: list[str] = []


def _collect(*args) -> None:
    LOGGED.append(args[-1].decode() if isinstance(args[-1], bytes) else str(args[-1]))


@pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")   # fmpy's callback re-raises
@pytest.mark.parametrize("fmi", [2, 3])
def test_leaving_the_workspace_ends_a_model_exchange_run(versions, fmi):
    """With no torques the arms drop the object: the run stops at the workspace's edge with the reason logged."""
    messages = LOGGED
    messages.clear()
    start = {"tau": [0.0] * 6} if fmi == 3 else {f"tau[{k}]": 0.0 for k in range(1, 7)}
    # fmpy raises the FMU's fmi2Discard / fmi3Discard, or CVode fails on it inside its right-hand side
    with pytest.raises((FMICallException, RuntimeError)) as info:
        simulate_fmu(str(versions[fmi]), fmi_type="ModelExchange", stop_time=3.0, relative_tolerance=1e-8,
                     start_values=start, logger=_collect)
    refused = [m for m in messages if "leave the plant's workspace" in m]
    print(f"FMI {fmi}.0 model exchange at the workspace's edge: {type(info.value).__name__}: {info.value}; "
          f"{len(refused)} refusal(s) logged, the first: {refused[:1]}")
    assert refused and all("PoseError" in m for m in refused), messages
    assert "discard" in str(info.value) or "t = 0.4" in str(info.value), "stopped where the arms drop the object"


def test_the_runner_steps_either_version_with_identical_results(versions, tmp_path, monkeypatch):
    """``dualarm run`` with plant.fmi 2 and 3: the same timeseries bytes and metrics."""
    monkeypatch.setattr("dualarm.experiment.build_fmu", lambda fmi=2: versions[fmi])
    outs = {}
    for fmi in (2, 3):
        outs[fmi] = tmp_path / f"fmi{fmi}"
        assert main(["run", str(PAPER), "--out", str(outs[fmi]), "--set", "timing.duration=0.05",
                     "--set", "ablations=[]", "--set", "outputs.stability=false", "--set", f"plant.fmi={fmi}"]) == 0
    series = sorted(p.name for p in (outs[2] / "timeseries").iterdir())
    assert series and series == sorted(p.name for p in (outs[3] / "timeseries").iterdir())
    for name in series:
        assert (outs[2] / "timeseries" / name).read_bytes() == (outs[3] / "timeseries" / name).read_bytes(), name
    metrics = [json.loads((outs[fmi] / "metrics.json").read_text())["controllers"] for fmi in (2, 3)]
    for m in metrics:
        for c in m.values():
            c.pop("wall_time_s", None)
    assert metrics[0] == metrics[1]


@pytest.mark.parametrize("fmi", [2, 3])
def test_model_exchange_state_round_trip_and_another_interfaces_state_is_refused(versions, fmi, tmp_path):
    """A model exchange FMU state restores the states it saved; a co-simulation instance refuses it, saying why."""
    from fmpy import extract
    from fmpy.fmi2 import (FMU2Model, FMU2Slave, calloc, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                           fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, free)
    from fmpy.fmi3 import FMU3Model, FMU3Slave
    path = versions[fmi]
    md = read_model_description(str(path))
    common = dict(guid=md.guid, unzipDirectory=extract(str(path), str(tmp_path / "x")),
                  modelIdentifier=md.modelExchange.modelIdentifier)
    model, slave = (FMU3Model, FMU3Slave) if fmi == 3 else (FMU2Model, FMU2Slave)
    model, slave = model(instanceName="me", **common), slave(instanceName="cs", **common)
    prefix = f"fmi{fmi}"
    state = "FMUState" if fmi == 3 else "FMUstate"
    messages: list[str] = []
    if fmi == 2:
        callbacks = fmi2CallbackFunctions()
        callbacks.logger = fmi2CallbackLoggerTYPE(lambda env, name, status, category, text: messages.append(text))
        callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    for fmu in (model, slave):
        if fmi == 3:
            fmu.instantiate(logMessage=lambda env, status, category, text: messages.append(text))
        else:
            fmu.instantiate(callbacks=callbacks)
        if fmi == 2:
            fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
    model.updateDiscreteStates() if fmi == 3 else model.newDiscreteStates()
    model.enterContinuousTimeMode()

    def states() -> list[float]:
        x = (ctypes.c_double * 6)()
        getattr(model, f"{prefix}GetContinuousStates")(model.component, x, 6)
        return list(x)

    x0 = states()
    saved = getattr(model, f"get{state}")()
    model.setContinuousStates((ctypes.c_double * 6)(*[v + 0.001 for v in x0]), 6)
    assert states() != x0
    getattr(model, f"set{state}")(saved)
    assert states() == x0, "the saved states are back"
    serialized = getattr(model, f"serialize{state}")(saved)
    with pytest.raises(FMICallException, match="status 3"):
        getattr(slave, f"deserialize{state}" if fmi == 3 else "deSerializeFMUstate")(serialized)
    assert any(b"a state of a model exchange instance, this one is co-simulation" in m for m in messages), messages
    for fmu in (model, slave):
        fmu.freeInstance()
