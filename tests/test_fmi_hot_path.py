"""PlantFMU's per-step calls (fmi2SetReal, fmi2DoStep, fmi2GetReal straight to the library) against fmpy's
FMU2Slave wrappers of the same functions, and after the instance is gone."""

from __future__ import annotations

import numpy as np
import pytest
from dualarm_plant import flat
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from dualarm.fmi import FMUError, PlantFMU

H = 1e-3
STEPS = 100


def _inputs(k: int, hold: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    t = k * H
    return hold + 0.8 * np.sin(2 * np.pi * 1.5 * t + np.arange(6)), 0.3 * np.cos(2 * np.pi * 2.0 * t + np.arange(6))


def test_direct_calls_give_fmpy_wrapper_outputs(any_fmu, holding_torque, tmp_path):
    fmu_path = any_fmu[1]
    md = read_model_description(str(fmu_path))
    refs = {v.name: v.valueReference for v in md.modelVariables}
    vr_in = [refs[s.name] for sig in flat.INPUTS for s in sig.scalars()]
    vr_out = [refs[s.name] for sig in flat.OUTPUTS for s in sig.scalars()]
    slave = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(fmu_path), str(tmp_path / "x")),
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName="wrapped")
    slave.instantiate()
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    wrapped = [slave.getReal(vr_out)]
    for k in range(STEPS):
        tau, tau_d = _inputs(k, holding_torque)
        slave.setReal(vr_in, [*tau, *tau_d])
        slave.doStep(currentCommunicationPoint=k * H, communicationStepSize=H)
        wrapped.append(slave.getReal(vr_out))
    slave.terminate()
    slave.freeInstance()
    direct = []
    with PlantFMU(fmu_path) as fmu:
        fmu.initialize()
        direct.append(fmu.read())
        for k in range(STEPS):
            fmu.step(k * H, H, *_inputs(k, holding_torque))
            direct.append(fmu.read())
    np.testing.assert_array_equal(np.array(direct), np.array(wrapped))


def test_a_refused_step_still_raises_with_the_fmu_log(fmu_path):
    with PlantFMU(fmu_path) as fmu:
        fmu.initialize()
        with pytest.raises(FMUError, match="fmi2DoStep failed with status 2") as info:
            fmu.step(0.0, H, np.full(6, np.nan), np.zeros(6))
        assert info.value.status == 2 and info.value.messages, "the refusal's reason comes from the FMU's log"


def test_step_and_read_after_close_raise_instead_of_calling_the_library(any_fmu):
    fmu = PlantFMU(any_fmu[1])
    fmu.initialize()
    fmu.close()
    with pytest.raises(FMUError, match="(?s)fmi2SetReal failed with status 3.*instance is closed"):
        fmu.step(0.0, H, np.zeros(6), np.zeros(6))
    with pytest.raises(FMUError, match="(?s)fmi2GetReal failed with status 3.*instance is closed"):
        fmu.read()
    fmu.close()                                            # closing twice is harmless


@pytest.mark.parametrize("fixture", ["fmu_path", "fmu3_path"])
def test_steps_log_nothing_and_refusals_still_log(request, holding_torque, fixture):
    """The per-call debug log (logCalls, which loggingOn switches on) stays off: it would call back into Python
    on every call and grow ``messages`` by three lines a step for the whole of a run (or a batch's FMU)."""
    with PlantFMU(request.getfixturevalue(fixture)) as fmu:
        fmu.initialize()
        first = len(fmu.messages)
        for k in range(STEPS):
            fmu.step(k * H, H, *_inputs(k, holding_torque))
            fmu.read()
        assert fmu.messages[first:] == []
        with pytest.raises(FMUError) as info:
            fmu.step(STEPS * H, H, np.full(6, np.nan), np.zeros(6))
        assert any("NonFiniteError" in m for m in info.value.messages), info.value.messages
