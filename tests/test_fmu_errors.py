"""Bad input never crashes the host: each gets discard or an error, a log line saying what and when.

Both backends (the ``any_fmu`` fixture):
- NaN / inf inputs, torques that drive an arm out of reach or past the condition limit: ``fmi2DoStep``
  returns ``fmi2Discard``, the state is unchanged. The native FMU then follows the standard's state table
  (tests/test_fmu_state_machine.py): the instance is in stepFailed, and another ``fmi2DoStep`` is an
  error until ``fmi2SetFMUstate`` (or ``fmi2Reset``); pythonfmu steps on;
- an unreachable initial pose or an invalid parameter: ``fmi2ExitInitializationMode`` fails with a
  logged ``fmi2Error``, and every ``fmi2DoStep`` is refused until ``fmi2Reset``: with ``fmi2Error``
  by the native FMU (the instance is in the error state), with ``fmi2Discard`` by the
  pythonfmu one (pythonfmu cannot return fmi2Error from a step without destroying the instance);
- a set of an output, of a fixed parameter after initialization, or of an unknown value
  reference: logged, nothing changes; the native FMU returns ``fmi2Error`` (and is in the error state:
  each case here starts from a fresh initialization), pythonfmu returns OK.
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
    if fmu.backend == "native":   # stepFailed: no doStep without fmi2SetFMUstate
        with pytest.raises(FMUError) as retry:
            fmu.step(10 * H, H, holding_torque, np.zeros(6))
        assert retry.value.status == 3 and "must not be called in state stepFailed" in retry.value.messages[-1]
    else:
        fmu.step(10 * H, H, holding_torque, np.zeros(6))  # pythonfmu's instance steps on with good input
    _assert_usable_after_reset(fmu, holding_torque)


@pytest.mark.parametrize("h", [-1e-3, 0.0, math.nan])
def test_bad_step_size_is_refused(fmu, holding_torque, h):
    """A step size that is not a positive number: fmi2Error from the native FMU (a misuse, as the
    Reference-FMUs), fmi2Discard from pythonfmu's."""
    fmu.initialize()
    with pytest.raises(FMUError) as info:
        fmu.step(0.0, h, holding_torque, np.zeros(6))
    if fmu.backend == "native":
        assert info.value.status == 3
        assert any(f"communicationStepSize = {h!r} s is not a positive" in m for m in info.value.messages)
    else:
        assert info.value.status == 2
        assert any("doStep from t = 0 s" in m and f"h = {h!r} s" in m and "ValueError" in m
                   for m in info.value.messages)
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
    ({"elbows[2]": 1.5}, "elbows[2]: expected +1 or -1"),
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
    if fmu.backend == "native":
        assert step_info.value.status == 3 and "must not be called in state error" in step_info.value.messages[-1]
    else:
        assert step_info.value.status == 2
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
    error log line naming the variable; values stay as they were and nothing is fatal."""
    from fmpy import read_model_description

    backend, fmu_path = any_fmu
    refused = 3 if backend == "native" else 0
    refs = {v.name: v.valueReference for v in read_model_description(str(fmu_path)).modelVariables}
    cases = [("setReal", [refs["z[1]"]], [9.0], "z[1] is an output and cannot be set"),
             ("setReal", [refs["gravity"]], [1.0], "gravity is a fixed parameter after initialization"),
             ("setReal", [9999], [1.0], "no variable has value reference 9999"),
             ("getReal", [9999], None, "returning NaN")]
    with PlantFMU(fmu_path) as fmu:
        for function, vrs, values, message in cases:
            fmu.initialize()
            before = fmu.read()
            assert _call(fmu, function, vrs, *([values] if values else [])) == refused
            assert any(message in m and m.startswith("[error]") for m in fmu.messages), (message, fmu.messages)
            np.testing.assert_array_equal(fmu.read(), before, err_msg=f"outputs after the refused {message}")
        if backend == "native":   # a refused set applies none of its values, the valid ones included
            fmu.initialize()
            assert _call(fmu, "setReal", [refs["tau[1]"], refs["z[1]"]], [5.0, 9.0]) == 3
            assert fmu._fmu.getReal([refs["tau[1]"]]) == [float(read_model_description(str(fmu_path))
                                                             .modelVariables[refs["tau[1]"]].start)]
    assert set(flat.flatten(PlantConfig())) <= set(refs)


def test_a_step_from_the_wrong_time_is_an_error(fmu_path, holding_torque):
    with PlantFMU(fmu_path) as fmu:
        fmu.initialize()
        fmu.step(0.0, H, holding_torque, np.zeros(6))
        before = fmu.read()
        with pytest.raises(FMUError) as info:
            fmu.step(0.5, H, holding_torque, np.zeros(6))
        assert info.value.status == 3 and "but the FMU is at t = 0.001" in info.value.messages[-1]
        np.testing.assert_array_equal(fmu.read(), before)
