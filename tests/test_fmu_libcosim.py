"""A second FMI importer: libcosimpy (Open Simulation Platform's libcosim) gives fmpy's trajectory."""

from __future__ import annotations

import numpy as np
from dualarm_plant import flat
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
from libcosimpy.CosimManipulator import CosimManipulator
from libcosimpy.CosimObserver import CosimObserver
from libcosimpy.CosimSlave import CosimLocalSlave

from dualarm.fmi import PlantFMU

STEP_NS = 1_000_000  # libcosim counts time in integer nanoseconds: 1 ms
H = 1e-3
STEPS = 300


def _libcosim_time(k: int) -> float:
    """Communication point k as libcosim passes it to the FMU: nanoseconds / 1e9.

    libcosim's step size is the difference of two such times, so it is not always exactly 1 ms
    (step 8: 0.009 - 0.008 = 0.0009999999999999992 s); fmpy is given the same numbers.
    """
    return k * STEP_NS / 1e9


def _inputs(k: int, hold: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Torque and disturbance at step k: holding torque plus sinusoids (the chain moves)."""
    t = k * H
    tau = hold + 0.8 * np.sin(2 * np.pi * 1.5 * t + np.arange(6))
    tau_d = 0.3 * np.cos(2 * np.pi * 2.0 * t + 0.5 * np.arange(6))
    return tau, tau_d


def test_libcosim_and_fmpy_give_the_same_trajectory(any_fmu, holding_torque):
    fmu_path = any_fmu[1]
    log_output_level(CosimLogLevel.ERROR)
    execution = CosimExecution.from_step_size(STEP_NS)
    index = execution.add_local_slave(CosimLocalSlave(fmu_path=str(fmu_path), instance_name="plant"))
    refs = {v.name.decode(): v.reference for v in execution.slave_variables(index)}
    inputs = [refs[s.name] for sig in flat.INPUTS for s in sig.scalars()]
    outputs = [refs[s.name] for sig in flat.OUTPUTS for s in sig.scalars()]
    manipulator = CosimManipulator.create_override()
    observer = CosimObserver.create_last_value()
    execution.add_manipulator(manipulator)
    execution.add_observer(observer)
    cosim = []
    for k in range(STEPS):
        tau, tau_d = _inputs(k, holding_torque)
        assert manipulator.slave_real_values(index, inputs, [*tau, *tau_d])
        assert execution.step(), f"libcosim step {k} failed"
        cosim.append(observer.last_real_values(index, outputs))
    cosim = np.array(cosim)

    reference = []
    with PlantFMU(fmu_path) as fmu:
        fmu.initialize()
        for k in range(STEPS):
            t = _libcosim_time(k)
            fmu.step(t, _libcosim_time(k + 1) - t, *_inputs(k, holding_torque))
            reference.append(fmu.read())
    reference = np.array(reference)

    z = PlantFMU.OUTPUTS["z"]
    assert np.ptp(reference[:, z], axis=0).max() > 1e-3, "the object should move during the comparison"
    # Same FMU, same inputs, same communication points: identical arithmetic, so equal bits.
    np.testing.assert_array_equal(cosim, reference, err_msg="libcosim vs fmpy, all outputs, 300 steps")
