"""InProcessPlant: PlantFMU's interface on the in-process plant, bit-identical to the FMU for the same inputs."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_array_equal

from dualarm.benchmarks.controllers import closed_loop
from dualarm.fmi import FMUError, PlantFMU
from dualarm.inprocess_plant import InProcessPlant
from dualarm_plant import IntegratorSettings, PlantConfig, PlantParams, flat

H = 0.8e-3       # s, communication step
STEPS = 400


@pytest.fixture(scope="module")
def fmu(fmu_path):
    with PlantFMU(fmu_path) as instance:
        yield instance


def _parameters() -> dict[str, float]:
    """A perturbed plant whose RK4 step (0.3 ms) splits each communication step into 3."""
    return flat.flatten(PlantConfig(params=PlantParams().scaled(1.3), integrator=IntegratorSettings(step=0.3e-3)))


def _inputs(k: int, hold: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Torques that move the chain: holding torque plus a few N m varying with k; a disturbance."""
    j = np.arange(6)
    tau = hold * 1.3 + 3.0 * np.sin(0.02 * k + j)
    tau_d = 0.5 * np.cos(0.05 * k * (j + 1))
    return tau, tau_d


def test_outputs_are_bit_identical_to_the_fmu_over_hundreds_of_steps(fmu, holding_torque):
    plant = InProcessPlant()
    for run in range(2):                                  # the second run re-initialises both (fmi2Reset)
        fmu.initialize(_parameters())
        plant.initialize(_parameters())
        assert plant.OUTPUTS == PlantFMU.OUTPUTS
        y_fmu, y = fmu.read(), plant.read()
        assert_array_equal(y, y_fmu, err_msg=f"outputs at t = 0, run {run}")
        start = y.copy()
        for k in range(STEPS):
            tau, tau_d = _inputs(k, holding_torque)
            fmu.step(k * H, H, tau, tau_d)
            plant.step(k * H, H, tau, tau_d)
            y_fmu, y = fmu.read(), plant.read()
            # the same Plant code on the same doubles: no rounding difference is possible
            assert_array_equal(y, y_fmu, err_msg=f"outputs after step {k}, run {run}")
        moved = np.abs(y[PlantFMU.OUTPUTS["z"]] - start[PlantFMU.OUTPUTS["z"]])
        assert moved.max() > 1e-3, f"the inputs should move the object, moved {moved}"


def test_a_refused_step_is_a_discard_with_the_state_kept_in_both(fmu, holding_torque):
    plant = InProcessPlant()
    fmu.initialize(_parameters())
    plant.initialize(_parameters())
    for k in range(20):
        tau, tau_d = _inputs(k, holding_torque)
        fmu.step(k * H, H, tau, tau_d)
        plant.step(k * H, H, tau, tau_d)
    before = plant.read()
    bad = holding_torque.copy()
    bad[2] = np.nan
    for host in (fmu, plant):
        with pytest.raises(FMUError) as info:
            host.step(20 * H, H, bad, np.zeros(6))
        assert (info.value.function, info.value.status) == ("fmi2DoStep", 2), str(info.value)
    assert "NonFiniteError" in plant.messages[-1]
    assert_array_equal(plant.read(), before, err_msg="in-process outputs after the refused step")
    assert_array_equal(fmu.read(), before, err_msg="FMU outputs after the refused step")
    tau, tau_d = _inputs(20, holding_torque)
    for host in (fmu, plant):   # stepFailed: the next step's fmi2SetReal is refused (the state table)
        with pytest.raises(FMUError) as info:
            host.step(20 * H, H, tau, tau_d)
        assert (info.value.function, info.value.status) == ("fmi2SetReal", 3), str(info.value)
    assert_array_equal(plant.read(), fmu.read(), err_msg="outputs after the refused steps")


def test_bad_parameters_fail_as_in_the_fmu(fmu):
    plant = InProcessPlant()
    for host in (fmu, plant):
        with pytest.raises(ValueError, match=r"unknown FMU parameters \['link_mass'\]"):
            host.initialize({"link_mass": 1.0})
    unreachable = {"z0[1]": 5.0, "z0[2]": 5.0}            # 5 m away: beyond both arms' 2.4 m reach
    for host in (fmu, plant):
        with pytest.raises(FMUError) as info:
            host.initialize(unreachable)
        assert (info.value.function, info.value.status) == ("fmi2ExitInitializationMode", 3), str(info.value)
        assert np.all(np.isnan(host.read())), "outputs NaN after a failed initialization"
        with pytest.raises(FMUError) as info:
            host.step(0.0, H, np.zeros(6), np.zeros(6))
        assert (info.value.function, info.value.status) == ("fmi2SetReal", 3), str(info.value)
    assert "UnreachablePoseError" in plant.messages[-2], plant.messages
    for host in (fmu, plant):
        with pytest.raises(FMUError, match="object_mass") as info:
            host.initialize({"object_mass": -1.0})
        assert (info.value.function, info.value.status) == ("fmi2ExitInitializationMode", 3), str(info.value)


def test_the_closed_loop_gives_the_same_run_on_either_plant(fmu):
    """``simulate`` through the FMU and through the in-process plant: the same table, bit for bit."""
    run = dict(period=0.8e-3, duration=0.2)
    through_fmu = closed_loop("nn_ftsmc", plant=fmu, **run)
    in_process = closed_loop("nn_ftsmc", **run)
    assert through_fmu.status == in_process.status == "ok", (through_fmu.error, in_process.error)
    assert len(in_process.t) == 251
    for name in ("t", "e", "tau", "tau_d", "diagnostics"):
        assert_array_equal(getattr(in_process, name), getattr(through_fmu, name), err_msg=name)
    assert in_process.metrics == through_fmu.metrics
