"""The native FMU follows the FMI 2.0 state machine (FMI 2.0.4, section 4.2.4, co-simulation), and the smaller
points of conformance: own saved states restorable, messages naming variables, declared ranges equal to what is
accepted, no fmi2OK with non-finite outputs, t0 outputs from the torques set in initialization mode, logging
categories, an absolute time tolerance.

The state table: the C host ``tests/c_host/state_table.c`` calls each of the 31 instance functions in each of the
seven states it can bring an instance to (instantiated, initializationMode, stepComplete, stepFailed after a
non-finite input and after the plant left its workspace, terminated, error after a failed initialization), then
four probes that tell which state the instance is in afterwards. ``ALLOWED`` below is the standard's table,
transcribed; the FMU's masks (fmi2_functions.c) are not read. stepInProgress, stepCanceled and fatal cannot be
entered: the FMU never returns fmi2Pending or fmi2Fatal.
"""

from __future__ import annotations

import math
import subprocess
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from dualarm_plant import Plant, PlantConfig, flat
from fmpy import extract, read_model_description
from fmu_host_io import compile_host
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import fmi2LastSuccessfulTime, fmi2Terminated

from dualarm.fmi import FMUError, PlantFMU

H = 1e-3
SOURCE = Path(__file__).parent / "c_host" / "state_table.c"

I, M, C, F, T, E = "instantiated", "initializationMode", "stepComplete", "stepFailed", "terminated", "error"
LIVE = {I, M, C, F, T, E}
#: The standard's table (co-simulation columns of the reachable states): where each function may be called.
ALLOWED = {
    "fmi2SetDebugLogging": LIVE, "fmi2SetupExperiment": {I}, "fmi2EnterInitializationMode": {I},
    "fmi2ExitInitializationMode": {M}, "fmi2Terminate": {C, F}, "fmi2Reset": LIVE, "fmi2FreeInstance": LIVE,
    **{f"fmi2Get{t}": {M, C, F, T, E} for t in ("Real", "Integer", "Boolean", "String")},
    **{f"fmi2Set{t}": {I, M, C} for t in ("Real", "Integer", "Boolean", "String")},
    **{f: LIVE for f in ("fmi2GetFMUstate", "fmi2SetFMUstate", "fmi2FreeFMUstate", "fmi2SerializedFMUstateSize",
                         "fmi2SerializeFMUstate", "fmi2DeSerializeFMUstate")},
    "fmi2GetDirectionalDerivative": {M, C, F, T, E}, "fmi2SetRealInputDerivatives": {I, M, C},
    "fmi2GetRealOutputDerivatives": {C, F, T, E}, "fmi2DoStep": {C}, "fmi2CancelStep": set(),
    **{f"fmi2Get{t}Status": {C, F, T} for t in ("", "Real", "Integer", "Boolean", "String")},
}
#: What an allowed call returns: fmi2Error where a capability flag is false, fmi2Discard for a status kind the
#: FMU does not provide (the standard's words for fmi2GetXXXStatus), else fmi2OK.
UNSUPPORTED = {"fmi2GetDirectionalDerivative", "fmi2SetRealInputDerivatives", "fmi2GetRealOutputDerivatives",
               "fmi2CancelStep"}
NO_SUCH_STATUS = {"fmi2GetStatus", "fmi2GetIntegerStatus", "fmi2GetStringStatus"}
#: Where an allowed fmi2OK call takes the instance (else it stays); fmi2SetFMUstate restores a stepComplete state.
GOES_TO = {"fmi2EnterInitializationMode": M, "fmi2ExitInitializationMode": C, "fmi2Terminate": T,
           "fmi2Reset": I, "fmi2SetFMUstate": C, "fmi2DoStep": C}
#: The probes' results (fmi2GetReal, fmi2SetReal of an input, fmi2Terminate, fmi2GetBooleanStatus) in each state.
SIGNATURE = {I: "0100", M: "1100", C: "1111", F: "1011", T: "1001", E: "1000"}


@pytest.fixture(scope="module")
def unpacked(fmu_path, tmp_path_factory):
    root = Path(extract(str(fmu_path), unzipdir=str(tmp_path_factory.mktemp("unpacked"))))
    md = read_model_description(str(fmu_path))
    return root / "binaries" / "linux64" / "DualArmPlant.so", md


@pytest.fixture(scope="module")
def table(unpacked, tmp_path_factory) -> list[list[str]]:
    host = compile_host(SOURCE, tmp_path_factory.mktemp("state_table") / "state_table")
    library, md = unpacked
    refs = {v.name: v.valueReference for v in md.modelVariables}
    run = subprocess.run(["env", "-i", str(host), str(library), md.guid, str(refs["tau[1]"]),
                          str(refs["link_lengths[1,1]"])], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    return [line.split() for line in run.stdout.splitlines()]


def test_every_function_in_every_state_follows_the_standards_table(table):
    assert table[:2] == [["-", "fmi2GetTypesPlatform", "default"], ["-", "fmi2GetVersion", "2.0"]]
    cells = table[2:]
    states = {row[0] for row in cells}
    assert {row[1] for row in cells} == set(ALLOWED) and len(ALLOWED) == 31
    assert states == {I, M, C, F, "stepFailedEnd", T, E} and len(cells) == 31 * 7
    wrong = []
    for state, function, status, refused, probes in cells:
        standard_state = F if state == "stepFailedEnd" else state
        if function == "fmi2FreeInstance":
            expected = ("-1", "0", "freed")
        elif standard_state not in ALLOWED[function]:
            expected = ("3", "1", SIGNATURE[E])          # refused: fmi2Error, and the error state
        else:
            code = 3 if function in UNSUPPORTED else 2 if function in NO_SUCH_STATUS else 0
            after = E if code == 3 else GOES_TO.get(function, standard_state)
            expected = (str(code), "0", SIGNATURE[after])
        if (status, refused, probes) != expected:
            wrong.append(f"{function} in {state}: got status {status}, refused {refused}, probes {probes}; "
                         f"expected {expected}")
    assert not wrong, "\n".join(wrong)


def _call(function, *args) -> int:
    """0 if the call returned, else the status it raised with."""
    try:
        function(*args)
    except FMICallException as exc:
        return exc.status
    return 0


@pytest.fixture()
def fmu(fmu_path):
    with PlantFMU(fmu_path) as f:
        yield f


_MD: list = []   # the model description, read once


@pytest.fixture(autouse=True)
def _model_description(fmu_path):
    if not _MD:
        _MD.append(read_model_description(str(fmu_path)))


def refs() -> dict[str, int]:
    """Variable name -> value reference."""
    return {v.name: v.valueReference for v in _MD[0].modelVariables}


def test_a_retry_after_a_discard_goes_through_set_fmu_state(fmu):
    raw, r = fmu._fmu, refs()
    fmu.initialize()
    fmu.step(0.0, H, np.array(flat.input_starts()[:6]), np.zeros(6))
    state = raw.getFMUstate()
    with pytest.raises(FMUError) as info:
        fmu.step(H, H, np.full(6, math.nan), np.zeros(6))
    assert info.value.status == 2
    assert not raw.getBooleanStatus(fmi2Terminated), "a non-finite input does not end the run"
    assert raw.getRealStatus(fmi2LastSuccessfulTime) == H
    assert _call(raw.doStep, H, H) == 3 and "must not be called in state stepFailed" in fmu.messages[-1]
    raw.setFMUstate(state)   # from the error state the saved state brings it back
    hold = np.array(flat.input_starts()[:6])
    for k in range(1, 4):
        fmu.step(k * H, H, hold, np.zeros(6))
    plant = Plant(PlantConfig())
    for _ in range(4):
        plant.step(hold, np.zeros(6), H)
    np.testing.assert_array_equal(fmu.read()[PlantFMU.OUTPUTS["z"]], plant.outputs().z)
    raw.freeFMUstate(state)


def test_leaving_the_workspace_ends_the_run_once(fmu):
    """Open-loop zero torques: the object falls; the step that leaves the workspace is discarded with
    fmi2Terminated true and the reason logged once; every further step is an fmi2Error."""
    raw = fmu._fmu
    fmu.initialize()
    with pytest.raises(FMUError) as info:
        for k in range(5000):
            fmu.step(k * H, H, np.zeros(6), np.zeros(6))
    t = info.value.time
    assert info.value.status == 2 and 0.3 < t < 0.5
    assert raw.getBooleanStatus(fmi2Terminated)
    assert raw.getRealStatus(fmi2LastSuccessfulTime) == pytest.approx(t, abs=1e-12)   # the sum of the steps
    ends = [m for m in fmu.messages if "leaves its workspace" in m]
    assert len(ends) == 1 and ("UnreachablePoseError" in ends[0] or "SingularPoseError" in ends[0]), ends
    assert np.all(np.isfinite(fmu.read())), "the outputs are those of the last good state"
    first = len(fmu.messages)
    for _ in range(3):
        assert _call(raw.doStep, t, H) == 3
    assert len([m for m in fmu.messages if "leaves its workspace" in m]) == 1
    refusals = [m for m in fmu.messages[first:] if "must not be called" in m]
    assert len(refusals) == 2 and "further refused calls are not logged" in refusals[1], refusals
    assert np.all(np.isnan(fmu.read())), "a host that goes on past the end reads NaN, not frozen outputs"


def test_a_state_saved_after_a_failed_initialization_is_restorable(fmu):
    raw, r = fmu._fmu, refs()
    raw.setupExperiment(startTime=0.0)
    raw.enterInitializationMode()
    raw.setReal([r["gravity"]], [-1.0])
    fmu._used = True
    assert _call(raw.exitInitializationMode) == 3
    state = raw.getFMUstate()
    blob = raw.serializeFMUstate(state)
    first = len(fmu.messages)
    raw.setFMUstate(state)                      # its own state: accepted (back in the error state)
    copy = raw.deSerializeFMUstate(blob)
    raw.setFMUstate(copy)
    assert not [m for m in fmu.messages[first:] if m.startswith("[error]")], fmu.messages[first:]
    assert raw.getReal([r["gravity"]]) == [-1.0]
    assert _call(raw.doStep, 0.0, H) == 3 and "must not be called in state error" in fmu.messages[-1]
    raw.freeFMUstate(state)
    raw.freeFMUstate(copy)


def test_messages_name_variables_never_parameter_indices(fmu):
    raw, r = fmu._fmu, refs()
    raw.setupExperiment(startTime=0.0)
    raw.enterInitializationMode()
    raw.setReal([r["gravity"], r["link_masses[2,1]"]], [math.nan, 0.0])
    fmu._used = True
    assert _call(raw.exitInitializationMode) == 3
    text = "\n".join(fmu.messages)
    assert "gravity: expected a finite number" in text and "link_masses[2,1]: expected a positive number" in text
    assert "parameter 4" not in text and "parameter 1" not in text


def test_declared_ranges_are_exactly_what_is_accepted(fmu_path):
    """At each declared min and max the parameter is accepted (no complaint about it, whatever the plant makes of
    the value); one double outside, it is refused by name."""
    md = read_model_description(str(fmu_path))
    bounded = [v for v in md.modelVariables if v.causality == "parameter" and (v.min is not None or v.max is not None)]
    assert {v.name for v in bounded} >= {"link_lengths[1,1]", "link_masses[1,1]", "gravity", "max_condition",
                                         "elbows[1]", "grasp", "point_contact_E", "point_contact_Y2"}
    with PlantFMU(fmu_path) as fmu:
        raw = fmu._fmu
        for v in bounded:
            for bound, outward in ((v.min, -math.inf), (v.max, math.inf)):
                if bound is None:
                    continue
                for value, accepted in ((float(bound), True), (math.nextafter(float(bound), outward), False)):
                    first = len(fmu.messages)
                    if fmu._used:
                        raw.reset()
                    fmu._used = True
                    raw.setupExperiment(startTime=0.0)
                    raw.enterInitializationMode()
                    raw.setReal([v.valueReference], [value])
                    _call(raw.exitInitializationMode)
                    named = any(f"{v.name}: expected" in m for m in fmu.messages[first:])
                    assert named != accepted, (v.name, value, fmu.messages[first:])
    assert float(next(v for v in md.modelVariables if v.name == "link_masses[1,1]").min) == 5e-324
    assert float(next(v for v in md.modelVariables if v.name == "max_condition").min) == math.nextafter(1.0, 2.0)


@pytest.mark.parametrize("elbow,branch", [(0.2, 1.0), (0.0, 1.0), (-0.7, -1.0)])
def test_a_code_within_its_range_is_read_as_the_nearer_code(fmu, elbow, branch):
    fmu.initialize({"elbows[2]": elbow})
    np.testing.assert_array_equal(fmu.read(), _held(Plant(flat.unflatten({"elbows[2]": branch}))))


def _held(plant: Plant) -> list[float]:
    """The plant's outputs with the FMU's input start values held."""
    starts = np.array(flat.input_starts())
    plant.set_state(replace(plant.get_state(), tau=starts[:6], tau_d=starts[6:]))
    return plant.output_floats()


def test_absurd_finite_inputs_never_give_ok_with_non_finite_outputs(fmu):
    raw, r = fmu._fmu, refs()
    with pytest.raises(FMUError) as info:
        fmu.initialize({"gravity": 1e308})
    assert any("is not finite" in m for m in info.value.messages), info.value.messages
    fmu.initialize()
    tau = np.full(6, 1e308)
    with pytest.raises(FMUError) as step:
        fmu.step(0.0, 1e-300, tau, np.zeros(6))
    assert step.value.status == 2
    assert np.all(np.isfinite(raw.getReal(list(range(r["z[1]"], r["condition"] + 1)))))


def test_t0_outputs_follow_the_torques_set_in_initialization_mode(fmu):
    """ddz, F and Fz at the start time are those of the inputs set in initialization mode (the numpy plant's
    with those torques held), and with no input set the object is held (ddz ~ 0)."""
    raw, r = fmu._fmu, refs()
    fmu.initialize()
    ddz = raw.getReal([r["ddz[1]"], r["ddz[2]"], r["ddz[3]"]])
    assert max(abs(a) for a in ddz) < 1e-12, ddz
    raw.reset()
    raw.setupExperiment(startTime=0.0)
    raw.enterInitializationMode()
    tau = [1.0, -2.0, 0.5, 3.0, 0.25, -1.0]
    raw.setReal([r[f"tau[{k}]"] for k in range(1, 7)], tau)
    in_init = raw.getReal(list(range(r["z[1]"], r["condition"] + 1)))
    raw.exitInitializationMode()
    after = raw.getReal(list(range(r["z[1]"], r["condition"] + 1)))
    plant = Plant(PlantConfig())
    plant.set_state(replace(plant.get_state(), tau=np.array(tau), tau_d=np.zeros(6)))
    assert in_init == after == plant.output_floats()


def test_set_debug_logging_honours_its_categories(fmu):
    raw = fmu._fmu
    fmu.initialize()
    raw.setDebugLogging(False, ["logStatusDiscard"])
    first = len(fmu.messages)
    with pytest.raises(FMUError):
        fmu.step(0.0, H, np.full(6, math.nan), np.zeros(6))
    assert not [m for m in fmu.messages[first:] if m.startswith("[discard]")], "discard messages switched off"
    raw.reset()
    raw.setDebugLogging(True, ["logCalls"])
    first = len(fmu.messages)
    fmu.initialize()
    assert any(m.startswith("[ok] logCalls") for m in fmu.messages[first:]), fmu.messages[first:]
    assert _call(raw.setDebugLogging, True, ["logNoSuchCategory"]) == 3
    assert "unknown log category logNoSuchCategory" in fmu.messages[-1]
    declared = [getattr(c, "name", c) for c in _MD[0].logCategories]
    assert declared == ["logCalls", "logStatusWarning", "logStatusDiscard", "logStatusError", "logStatusFatal"]


@pytest.mark.parametrize("start", [0.0, 1e6])
def test_the_communication_point_has_an_absolute_tolerance(fmu, start):
    """At t = 1e6 s a step 9 ms off is refused (the old relative check let it pass); round-off is accepted."""
    hold = np.array(flat.input_starts()[:6])
    fmu.initialize(start_time=start)
    fmu.step(start, H, hold, np.zeros(6))
    t = start + H
    fmu.step(math.nextafter(t, math.inf), H, hold, np.zeros(6))   # one ulp off: round-off of a host's t += h
    with pytest.raises(FMUError) as info:
        fmu.step(t + H + 9e-3, H, hold, np.zeros(6))
    assert info.value.status == 3 and "but the FMU is at" in info.value.messages[-1]


def test_past_the_stop_time_is_an_error_and_terminated_true_at_it(fmu):
    raw = fmu._fmu
    hold = np.array(flat.input_starts()[:6])
    raw.setupExperiment(startTime=0.0, stopTime=3 * H)
    raw.enterInitializationMode()
    raw.exitInitializationMode()
    fmu._used = True
    for k in range(3):
        assert not raw.getBooleanStatus(fmi2Terminated)
        fmu.step(k * H, H, hold, np.zeros(6))
    assert raw.getBooleanStatus(fmi2Terminated)
    with pytest.raises(FMUError) as info:
        fmu.step(3 * H, H, hold, np.zeros(6))
    assert info.value.status == 3 and "past the stop time" in info.value.messages[-1]
