"""The stepping plant: conservation, equilibrium, errors, state snapshots, integrator error."""

import dataclasses

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from dualarm_plant import (ClosedChain, InitialState, IntegratorSettings, NonFiniteError, Plant, PlantConfig,
                           PlantParams, SingularPoseError, UnreachablePoseError, grasp_matrix, grasp_pseudoinverse)
from mujoco_reference import simulate_reference

H_STEP = 1e-3          # communication step, s
Z0 = np.array(PlantConfig().initial.z)


def balancing_torques(params: PlantParams, z: np.ndarray) -> np.ndarray:
    """Joint torques (6,) that hold the object still at pose z: ``G + J^T E^+ g_z``."""
    chain = ClosedChain(params)
    t = chain.terms(np.asarray(z, dtype=float), np.zeros(3))
    F = (grasp_pseudoinverse(grasp_matrix(t.W)) @ chain.body.g_z).reshape(2, 3)
    return (t.G + np.einsum("aji,aj->ai", t.J, F)).reshape(6)


TAU0 = balancing_torques(PlantParams(), Z0)


def run(plant: Plant, tau_fn, tau_d_fn, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Step n times with inputs sampled at t_k = k h; object poses (n + 1, 3) and joint angles (n + 1, 6)."""
    z, q = [plant.outputs().z], [plant.outputs().q]
    for k in range(n):
        t = k * H_STEP
        plant.step(tau_fn(t), tau_d_fn(t), H_STEP)
        z.append(plant.outputs().z)
        q.append(plant.outputs().q)
    return np.array(z), np.array(q)


def test_kinetic_energy_conserved_without_torque_or_gravity():
    """tau = 0, g = 0, initial velocity: relative drift of 1/2 zdot^T M zdot < 1e-8 over 2 s (default RK4 1 ms)."""
    config = PlantConfig(params=PlantParams(gravity=0.0), initial=InitialState(dz=(0.3, -0.2, 0.5)))
    plant = Plant(config)
    e0 = plant.chain.kinetic_energy(plant.chain.terms(Z0, np.array(config.initial.dz)))
    drift = 0.0
    for _ in range(2000):
        plant.step(np.zeros(6), np.zeros(6), H_STEP)
        out = plant.outputs()
        drift = max(drift, abs(plant.chain.kinetic_energy(plant.chain.terms(out.z, out.dz)) / e0 - 1.0))
    assert np.linalg.norm(plant.outputs().z - Z0) > 0.1, "the object should have moved"
    assert drift < 1e-8, f"kinetic energy drifted by {drift:.3g} (relative)"


def test_gravity_balancing_torques_hold_the_object():
    """tau = G + J^T E^+ g_z at the start pose: |z - z0| < 1e-9 over 1 s (and ddz ~ 0)."""
    plant = Plant()
    z, _ = run(plant, lambda t: TAU0, lambda t: np.zeros(6), 1000)
    np.testing.assert_allclose(z, np.broadcast_to(Z0, z.shape), rtol=0, atol=1e-9, err_msg="object moved")
    np.testing.assert_allclose(plant.outputs().ddz, 0.0, rtol=0, atol=1e-9, err_msg="ddz at equilibrium")


def _profile(amplitude: np.ndarray, omega: np.ndarray, phase: np.ndarray, offset: np.ndarray):
    return lambda t: offset + amplitude * np.sin(omega * t + phase)


#: A vigorous profile (0.14 m, 0.86 rad of motion in 1 s) for the integrator-error figure.
VIGOROUS_TAU = _profile(np.array([3.0, 2.0, 0.5, 3.0, 2.0, 0.5]), np.array([3.0, 5.0, 7.0, 4.0, 6.0, 8.0]),
                        np.arange(6.0), TAU0)
VIGOROUS_TAU_D = _profile(np.full(6, 0.5), np.full(6, 2.0), np.arange(6.0) + np.pi / 2, np.zeros(6))


def test_integrator_error_against_fine_and_independent_integration():
    """Default RK4 at 1 ms against RK4 at 1/16 ms and against the MuJoCo/KKT reference (DOP853, rtol 1e-12).

    Measured here (vigorous profile, 1 s): max |error| 9.6e-9 m in position,
    1.5e-8 rad in theta, 3.9e-7 rad in the joints (q = IK(z) amplifies z errors by up
    to max |A| = 22 on this path, whose worst Jacobian condition number is 86);
    the fine RK4 and the reference agree to 2e-13. The error is deterministic, so the
    bounds are the measurement rounded up by less than 2x: a change that degrades the
    integrator's order or the dynamics shows up far above them.
    """
    z, q = run(Plant(), VIGOROUS_TAU, VIGOROUS_TAU_D, 1000)
    fine = Plant(dataclasses.replace(PlantConfig(), integrator=IntegratorSettings(step=H_STEP / 16)))
    z_fine, q_fine = run(fine, VIGOROUS_TAU, VIGOROUS_TAU_D, 1000)
    ref = simulate_reference(VIGOROUS_TAU, VIGOROUS_TAU_D, H_STEP * np.arange(1001), Z0, np.zeros(3))
    assert ref.max_residual < 1e-10, f"reference grasp residual {ref.max_residual:.3g}"
    assert np.abs(z[-1] - Z0).max() > 0.1, "profile should move the object"
    for name, other_z, other_q in (("fine RK4", z_fine, q_fine), ("MuJoCo reference", ref.z, ref.q)):
        pos, ang, joints = (np.abs(z - other_z)[:, :2].max(), np.abs(z - other_z)[:, 2].max(),
                            np.abs(q - other_q).max())
        print(f"RK4 1 ms vs {name}: position {pos:.3g} m, theta {ang:.3g} rad, joints {joints:.3g} rad")
        assert pos < 1.5e-8 and ang < 2.5e-8 and joints < 6e-7, (name, pos, ang, joints)
    np.testing.assert_allclose(z_fine, ref.z, rtol=0, atol=1e-12, err_msg="fine RK4 against the reference")


torques = st.lists(st.floats(-0.25, 0.25), min_size=6, max_size=6).map(np.array)
rates = st.lists(st.floats(0.5, 10.0), min_size=6, max_size=6).map(np.array)
phases = st.lists(st.floats(0.0, 2 * np.pi), min_size=6, max_size=6).map(np.array)
disturbances = st.lists(st.floats(-0.1, 0.1), min_size=6, max_size=6).map(np.array)


@settings(max_examples=3, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(amplitude=torques, omega=rates, phase=phases, d_amplitude=disturbances, d_omega=rates)
def test_plant_follows_independent_model(amplitude, omega, phase, d_amplitude, d_omega):
    """Plant against the MuJoCo/KKT reference over 1 s, inputs held on the 1 ms grid: 1e-9 m and rad.

    The open-loop chain is unstable, so the inputs stay close to balance: torques within
    0.25 N m of the balancing torques, disturbances within 0.1 N m. In a sweep of 40
    such profiles (4 with every amplitude at its bound) all stayed in reach for 1 s
    (up to 1.1 rad of rotation) and RK4 at 1 ms stayed within 2.7e-11 m / rad of RK4
    at 1/8 ms; 1e-9 leaves a margin of ~40. (With 0.5 N m / 0.2 N m, 4 of 40 left
    reach and the error reached 5e-8 near the condition limit.)
    """
    tau_fn = _profile(amplitude, omega, phase, TAU0)
    tau_d_fn = _profile(d_amplitude, d_omega, np.zeros(6), np.zeros(6))
    z, _ = run(Plant(), tau_fn, tau_d_fn, 1000)
    ref = simulate_reference(tau_fn, tau_d_fn, H_STEP * np.arange(1001), Z0, np.zeros(3))
    np.testing.assert_allclose(z, ref.z, rtol=0, atol=1e-9, err_msg="plant against the MuJoCo reference")


def _same_state(plant: Plant, snapshot) -> bool:
    now = plant.get_state()
    return (now.t == snapshot.t and np.array_equal(now.x, snapshot.x) and np.array_equal(now.tau, snapshot.tau)
            and np.array_equal(now.tau_d, snapshot.tau_d))


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
@pytest.mark.parametrize("which", ["tau", "tau_d"])
def test_non_finite_input_is_refused(bad, which):
    plant = Plant()
    plant.step(TAU0, np.zeros(6), H_STEP)
    before, outputs = plant.get_state(), plant.outputs()
    inputs = {"tau": TAU0.copy(), "tau_d": np.zeros(6)}
    inputs[which][4] = bad
    with pytest.raises(NonFiniteError, match=r"t = 0\.001"):
        plant.step(inputs["tau"], inputs["tau_d"], H_STEP)
    assert _same_state(plant, before), "state changed by a refused step"
    assert plant.outputs() is outputs


def _drive_until_failure(plant: Plant, tau: np.ndarray, max_steps: int):
    for _ in range(max_steps):
        before = plant.get_state()
        try:
            plant.step(tau, np.zeros(6), H_STEP)
        except (UnreachablePoseError, SingularPoseError) as error:
            return error, before
    raise AssertionError("the torque never drove an arm out of reach")


@pytest.mark.parametrize("push,error_type", [((0, 0, 0, 60, 0, 0), UnreachablePoseError),
                                              ((-60, 0, 0, 0, 0, 0), SingularPoseError)])
def test_torque_that_leaves_reach_is_refused_and_reset_recovers(push, error_type):
    """A large shoulder torque, held: arm 2 is pulled out of reach (0.28 s), arm 1 stretched
    past the condition limit (0.29 s). The failing step raises with the time, leaves the
    state as it was, and reset() works."""
    plant = Plant()
    error, before = _drive_until_failure(plant, TAU0 + np.array(push, dtype=float), 1000)
    assert isinstance(error, error_type), repr(error)
    assert "in the step from t = " in str(error), str(error)
    assert _same_state(plant, before), "state changed by a refused step"
    plant.reset()
    assert plant.time == 0.0
    np.testing.assert_array_equal(plant.outputs().z, Z0, err_msg="reset did not restore z0")
    plant.step(TAU0, np.zeros(6), H_STEP)
    assert plant.time == H_STEP


@pytest.mark.parametrize("h", [0.0, -1e-3, np.nan, np.inf])
def test_bad_step_size_is_a_value_error(h):
    plant = Plant()
    before = plant.get_state()
    with pytest.raises(ValueError, match="step size"):
        plant.step(TAU0, np.zeros(6), h)
    assert _same_state(plant, before)


def test_state_snapshot_gives_bit_identical_continuation():
    """get_state / set_state (also into another Plant): outputs after restoring are bit-identical."""
    plant = Plant()
    run(plant, VIGOROUS_TAU, VIGOROUS_TAU_D, 50)
    snapshot = plant.get_state()

    def continue_(p: Plant) -> list[np.ndarray]:
        out = []
        for k in range(50, 100):
            p.step(VIGOROUS_TAU(k * H_STEP), VIGOROUS_TAU_D(k * H_STEP), H_STEP)
            o = p.outputs()
            out.append(np.concatenate([o.z, o.dz, o.ddz, o.q, o.dq, o.F, o.Fz, [o.condition, p.time]]))
        return out

    first = continue_(plant)
    plant.set_state(snapshot)
    again = continue_(plant)
    other = Plant()
    other.set_state(snapshot)
    elsewhere = continue_(other)
    np.testing.assert_array_equal(np.array(first), np.array(again), err_msg="restored continuation differs")
    np.testing.assert_array_equal(np.array(first), np.array(elsewhere), err_msg="continuation in another Plant")
