"""Bad input never crashes the host: each gets discard or an error, a log line saying what and when.

Both backends (the ``any_fmu`` fixture):
- NaN / inf inputs, a negative step, torques that drive an arm out of reach or past the
  condition limit: ``fmi2DoStep`` returns ``fmi2Discard``, the state is unchanged;
- an unreachable initial pose or an invalid parameter: ``fmi2ExitInitializationMode`` fails with a
  logged ``fmi2Error``, and every ``fmi2DoStep`` is refused until ``fmi2Reset``: with ``fmi2Error``
  by the native FMU (a step after a failed initialization is a misuse), with ``fmi2Discard`` by the
  pythonfmu one (pythonfmu cannot return fmi2Error from a step without destroying the instance);
- a set of an output, of a fixed parameter after initialization, or of an unknown value
  reference: logged, nothing changes; the native FMU returns ``fmi2Error`` (pythonfmu returns OK).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from dualarm_plant import Plant, PlantConfig, flat

from dualarm.fmi import FMUError, PlantFMU

H = 1e-3
Z = PlantFMU.OUTPUTS["z"]


@pytest.fixture()
def fmu(any_fmu):
    with PlantFMU(any_fmu[1]) as f:
        f.backend = any_fmu[0]
        yield f


def _assert_usable_after_reset(fmu: PlantFMU, hold: np.ndarray) -> None:
    """After initialize (fmi2Reset), 20 steps match the in-process plant bit for bit."""
    fmu.initialize()
    plant = Plant(PlantConfig())
    for k in range(20):
        fmu.step(k * H, H, hold, np.zeros(6))
        plant.step(hold, np.zeros(6), H)
    np.testing.assert_array_equal(fmu.read()[Z], plant.outputs().z, err_msg="z after reset and 20 steps")


@pytest.mark.parametrize("where,value", [("tau", math.nan), ("tau_d", math.inf), ("tau", -math.inf)])
def test_non_finite_input_is_discarded_and_state_kept(fmu, holding_torque, where, value):
    fmu.initialize()
    for k in range(10):
        fmu.step(k * H, H, holding_torque, np.zeros(6))
    before = fmu.read()
    tau, tau_d = holding_torque.copy(), np.zeros(6)
    (tau if where == "tau" else tau_d)[2] = value
    with pytest.raises(FMUError) as info:
        fmu.step(10 * H, H, tau, tau_d)
    err = info.value
    assert (err.function, err.status, err.time) == ("fmi2DoStep", 2, 10 * H)
    assert any("doStep from t = 0.01 s" in m and "NonFiniteError" in m for m in err.messages), err.messages
    np.testing.assert_array_equal(fmu.read(), before, err_msg="outputs after a discarded step")
    fmu.step(10 * H, H, holding_torque, np.zeros(6))  # the same instance steps on with good input
    _assert_usable_after_reset(fmu, holding_torque)


@pytest.mark.parametrize("h", [-1e-3, 0.0, math.nan])
def test_bad_step_size_is_discarded(fmu, holding_torque, h):
    fmu.initialize()
    with pytest.raises(FMUError) as info:
        fmu.step(0.0, h, holding_torque, np.zeros(6))
    assert info.value.status == 2
    assert any("doStep from t = 0 s" in m and f"h = {h!r} s" in m and "ValueError" in m for m in info.value.messages)
    _assert_usable_after_reset(fmu, holding_torque)


@pytest.mark.parametrize("parameters,expected", [
    ({}, ("UnreachablePoseError", "SingularPoseError")),   # out of reach, or singular on the way
    ({"max_condition": 15.0}, ("SingularPoseError",)),  # start pose: 7.9
])
def test_torque_into_singular_or_unreachable_pose_is_discarded(fmu, holding_torque, parameters, expected):
    """A large constant torque on arm 1 stretches it until the plant refuses the step."""
    fmu.initialize(parameters)
    tau = holding_torque + np.array([0.0, 60.0, 0.0, 0.0, 0.0, 0.0])
    with pytest.raises(FMUError) as info:
        for k in range(5000):
            fmu.step(k * H, H, tau, np.zeros(6))
            last_good = fmu.read()
    err = info.value
    assert err.status == 2 and 0.0 < err.time < 5.0
    assert any(f"doStep from t = {err.time:.9g} s" in m and any(e in m for e in expected) for m in err.messages), \
        err.messages
    np.testing.assert_array_equal(fmu.read(), last_good, err_msg="outputs after the refused step")
    _assert_usable_after_reset(fmu, holding_torque)


@pytest.mark.parametrize("parameters,expected", [
    ({"z0[1]": 5.0}, "UnreachablePoseError"),
    ({"elbows[2]": 0.5}, "elbows[2]: expected +1 or -1"),
    ({"integrator_step": -1e-3}, "integrator_step: expected a positive number"),
])
def test_bad_initial_configuration_is_an_error_and_steps_are_discarded(fmu, holding_torque, parameters, expected):
    with pytest.raises(FMUError) as info:
        fmu.initialize(parameters)
    err = info.value
    assert (err.function, err.status, err.time) == ("fmi2ExitInitializationMode", 3, 0.0)
    assert any(m.startswith("[error]") and "initialization at t = 0 s failed" in m and expected in m
               for m in err.messages), err.messages
    assert np.all(np.isnan(fmu.read())), "outputs of a failed initialization are NaN, not stale numbers"
    with pytest.raises(FMUError) as step_info:
        fmu.step(0.0, H, holding_torque, np.zeros(6))
    assert step_info.value.status == (3 if fmu.backend == "native" else 2)
    assert "refused" in step_info.value.messages[-1] and expected in step_info.value.messages[-1]
    _assert_usable_after_reset(fmu, holding_torque)


def test_unknown_parameter_is_refused_before_any_call(fmu):
    with pytest.raises(ValueError, match="unknown FMU parameters \\['gravityy'\\]"):
        fmu.initialize({"gravityy": 0.0})


def _call(fmu: PlantFMU, function: str, *args):
    """Call fmpy's wrapper; the status: 0 when it returned, the FMICallException's status when it raised."""
    from fmpy.fmi1 import FMICallException
    try:
        getattr(fmu._fmu, function)(*args)
    except FMICallException as exc:
        return exc.status
    return 0


def test_setting_an_output_or_unknown_reference_is_logged_and_ignored(any_fmu):
    """A host that writes an output or a fixed parameter, or uses an unknown value reference, gets an
    error log line; values stay as they were and nothing is fatal."""
    from fmpy import read_model_description

    backend, fmu_path = any_fmu
    refused = 3 if backend == "native" else 0
    refs = {v.name: v.valueReference for v in read_model_description(str(fmu_path)).modelVariables}
    with PlantFMU(fmu_path) as fmu:
        fmu.initialize()
        before = fmu.read()
        assert _call(fmu, "setReal", [refs["z[1]"]], [9.0]) == refused
        assert _call(fmu, "setReal", [refs["gravity"]], [1.0]) == refused
        np.testing.assert_array_equal(fmu.read(), before, err_msg="outputs after setReal on z[1]")
        assert any("z[1] is an output and cannot be set" in m for m in fmu.messages), fmu.messages
        assert any("gravity is a fixed parameter after initialization" in m for m in fmu.messages), fmu.messages
        assert _call(fmu, "setReal", [9999], [1.0]) == refused
        assert any("no variable has value reference 9999" in m for m in fmu.messages), fmu.messages
        assert _call(fmu, "getReal", [9999]) == refused
        assert fmu.messages[-1].startswith("[error]") and "getreal" in fmu.messages[-1].lower(), fmu.messages
        np.testing.assert_array_equal(fmu.read(), before, err_msg="outputs after the refused calls")
        if backend == "native":   # a refused set applies none of its values, the valid ones included
            assert _call(fmu, "setReal", [refs["tau[1]"], refs["z[1]"]], [5.0, 9.0]) == 3
            assert fmu._fmu.getReal([refs["tau[1]"]]) == [0.0]
    assert set(flat.flatten(PlantConfig())) <= set(refs)


def test_terminated_only_when_the_simulation_really_ended(fmu_path, holding_torque):
    """fmi2Terminated: false after a discarded step (the state is kept, a retry may succeed), true once
    the stop time is reached; a step past the stop time is discarded."""
    from fmpy.fmi2 import fmi2LastSuccessfulTime, fmi2Terminated

    with PlantFMU(fmu_path) as fmu:
        raw = fmu._fmu
        raw.setupExperiment(startTime=0.0, stopTime=5 * H)
        raw.enterInitializationMode()
        raw.exitInitializationMode()
        fmu._used = True
        fmu.step(0.0, H, holding_torque, np.zeros(6))
        with pytest.raises(FMUError):
            fmu.step(H, H, np.full(6, math.nan), np.zeros(6))
        assert not raw.getBooleanStatus(fmi2Terminated), "a discard does not end the simulation"
        assert raw.getRealStatus(fmi2LastSuccessfulTime) == H
        for k in range(1, 5):   # the retry succeeds, and so does the rest up to the stop time
            fmu.step(k * H, H, holding_torque, np.zeros(6))
            assert raw.getBooleanStatus(fmi2Terminated) == (k == 4)
        with pytest.raises(FMUError) as info:
            fmu.step(5 * H, H, holding_torque, np.zeros(6))
        assert info.value.status == 2 and "past the stop time" in info.value.messages[-1]


def test_a_step_from_the_wrong_time_is_an_error(fmu_path, holding_torque):
    with PlantFMU(fmu_path) as fmu:
        fmu.initialize()
        fmu.step(0.0, H, holding_torque, np.zeros(6))
        before = fmu.read()
        with pytest.raises(FMUError) as info:
            fmu.step(0.5, H, holding_torque, np.zeros(6))
        assert info.value.status == 3 and "but the FMU is at t = 0.001" in info.value.messages[-1]
        np.testing.assert_array_equal(fmu.read(), before)


def test_unsupported_calls_are_errors_with_a_reason(fmu_path):
    """What the model description says the FMU cannot do is refused with fmi2Error and the flag named."""
    from fmpy.fmi2 import fmi2LastSuccessfulTime, fmi2Terminated

    with PlantFMU(fmu_path) as fmu:
        fmu.initialize()
        assert _call(fmu, "getRealStatus", fmi2Terminated) == 3
        assert "only fmi2LastSuccessfulTime is a Real status" in fmu.messages[-1]
        assert _call(fmu, "getDirectionalDerivative", [12], [0], [1.0]) == 3
        assert "providesDirectionalDerivative is false" in fmu.messages[-1]
        assert _call(fmu, "getIntegerStatus", fmi2LastSuccessfulTime) == 3
        assert "there is no Integer status" in fmu.messages[-1]
        fmu.step(0.0, H, np.zeros(6), np.zeros(6))   # the instance goes on
