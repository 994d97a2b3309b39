"""ftsmc_integral and the integral action the networks share with it: discretisation, gate, constant features,
and the networks at the paper's settings reduced to integral terms."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from dualarm.benchmarks.controllers import closed_loop
from dualarm.controllers import FTSMCIntegral, NNFTSMC, Measurement, Reference
from dualarm.controllers.integral_action import SlidingIntegrand
from dualarm.trajectory import QuinticPath
from dualarm_plant import ClosedChain, PlantParams

H = 1e-3


def _measurement(t: float, dz_offset: float) -> tuple[Measurement, Reference]:
    """On the path at time t, the object's velocity off by ``dz_offset`` (m/s, rad/s) on every axis."""
    z_d, dz_d, ddz_d = (v[0] for v in QuinticPath().evaluate(np.array([t])))
    dz = dz_d + dz_offset
    terms = ClosedChain(PlantParams()).terms(z_d, dz)
    return Measurement(z_d, dz, terms.q.reshape(6), terms.dq.reshape(6)), Reference(z_d, dz_d, ddz_d)


def test_integrand_discretisations_and_gate():
    s, s_0 = np.arange(6.0), np.array([0.1, -0.12, 0.05])
    forward = SlidingIntegrand("forward_euler", None)
    assert not forward.update_first
    u, u_0 = forward(s, 10 * s_0)
    assert_allclose(u, s, rtol=0)
    assert_allclose(u_0, 10 * s_0, rtol=0)
    assert forward.linear_state().shape == (0,)
    trapezoid = SlidingIntegrand("trapezoidal", 0.15)
    assert trapezoid.update_first
    assert trapezoid(s, np.array([0.1, -0.16, 0.0])) is None, "|s_0,2| = 0.16 > 0.15: gated"
    u, u_0 = trapezoid(2 * s, s_0)
    assert_allclose(u, 1.5 * s, rtol=1e-15, err_msg="(s_k + s_{k-1}) / 2, the previous sample taken while gated")
    assert_allclose(u_0, 0.5 * (s_0 + np.array([0.1, -0.16, 0.0])), rtol=1e-15)
    assert_allclose(trapezoid.linear_state(), np.concatenate([2 * s, s_0]), rtol=0)


@pytest.mark.parametrize("discretisation", ["forward_euler", "trapezoidal"])
def test_ftsmc_integral_integrates_the_sliding_variables(discretisation):
    """Dhat after k steps at a constant s: -k_I h k s (forward Euler: the torque of step k integrates the steps
    before it; trapezoidal: up to it, the first sample halved)."""
    k_I, k_I0 = 3e3, 5e2
    ctrl = FTSMCIntegral(FTSMCIntegral.Settings(integral_gain=k_I, integral_gain_0=k_I0, gate=None,
                                                discretisation=discretisation), PlantParams(), H)
    ctrl.reset()
    meas, ref = _measurement(0.7, 1e-3)
    nominal = FTSMCIntegral(FTSMCIntegral.Settings(integral_gain=0.0, integral_gain_0=0.0), PlantParams(), H)
    ctrl.step(0.7, meas, ref)
    nominal.step(0.7, meas, ref)
    s, s_0 = ctrl.diagnostics()[:6], ctrl.diagnostics()[6:9]
    for k in range(1, 4):
        d = ctrl.diagnostics()
        steps = (k - 1) if discretisation == "forward_euler" else (k - 0.5)
        assert_allclose(d[9:15], -k_I * H * steps * s, rtol=1e-12, atol=1e-15, err_msg=f"Dhat at step {k}")
        assert_allclose(d[15:18] - nominal.diagnostics()[15:18], -k_I0 * H * steps * s_0, rtol=1e-12, atol=1e-15,
                        err_msg=f"object integral at step {k}")
        ctrl.step(0.7, meas, ref)
    ctrl.reset()
    ctrl.step(0.7, meas, ref)
    assert_allclose(ctrl.diagnostics()[9:15], 0.0 if discretisation == "forward_euler" else -0.5 * k_I * H * s,
                    rtol=1e-12, atol=1e-15, err_msg="reset zeroes the integral and the trapezoid's memory")


def test_the_gate_holds_the_integral_in_a_reaching_phase():
    ctrl = FTSMCIntegral(FTSMCIntegral.Settings(), PlantParams(), H)   # gate 0.5 x boundary layer 0.1
    meas, ref = _measurement(0.7, 0.06)                  # |s_0| = 0.06 > 0.05
    for _ in range(3):
        ctrl.step(0.7, meas, ref)
    assert_allclose(ctrl.diagnostics()[9:15], 0.0, atol=0, err_msg="no integration outside the gate")


def test_robust_networks_with_constant_features_are_ftsmc_integral():
    """nn_ftsmc_robust with its features held is ftsmc_integral at the same gain, discretisation and gate: the
    normalised law moves the output by -k_I h u exactly (up to rounding)."""
    run = dict(duration=0.5, period=1e-3, plant_step=1e-3)
    held = closed_loop("nn_ftsmc_robust", {"constant_features": True}, **run)
    integral = closed_loop("ftsmc_integral", **run)
    assert held.status == integral.status == "ok"
    # the two sum the same increments in another order: ~1e-16 relative per step, ~5e-13 after 500
    assert_allclose(held.tau, integral.tau, rtol=1e-9, atol=1e-9, err_msg="torques")
    assert_allclose(held.diagnostics[:, 9:15], integral.diagnostics[:, 9:15], rtol=1e-8, atol=1e-10,
                    err_msg="Dhat vs the integral")


def test_paper_networks_with_constant_features_are_the_matched_integral():
    """The paper's law with features held at phi_0 is ftsmc_integral, forward Euler, at k_I = Gamma ||phi_0||^2."""
    ctrl = NNFTSMC(NNFTSMC.Settings(constant_features=True), PlantParams(), 0.8e-3)
    ctrl.reset()
    meas, ref = _measurement(0.0, 0.0)
    phi, phi_0 = ctrl.network_features(meas, ref)
    gains = ctrl.integral_gains((phi, phi_0))
    assert_allclose(gains, (200.0 * phi @ phi, 200.0 * phi_0 @ phi_0), rtol=1e-15)
    run = dict(duration=0.5, period=0.8e-3, plant_step=0.8e-3, mass_factor=1.0)
    # closed_loop starts at the default plant's initial state at rest, where the features were taken
    held = closed_loop("nn_ftsmc", {"constant_features": True}, **run)
    integral = closed_loop("ftsmc_integral", {"integral_gain": gains[0], "integral_gain_0": gains[1], "gate": None,
                                              "discretisation": "forward_euler"}, **run)
    assert held.status == integral.status == "ok"
    assert_allclose(held.tau, integral.tau, rtol=1e-9, atol=1e-9, err_msg="torques")
    moving = closed_loop("nn_ftsmc", **run)
    # the features move by < 1 % along the path: the loop differs by less than 1 % of the integral's work
    assert np.max(np.abs(moving.tau - integral.tau)) < 1e-2 * np.max(np.abs(integral.diagnostics[:, 9:15]))


def test_constant_features_are_the_first_steps():
    ctrl = NNFTSMC(NNFTSMC.Settings(constant_features=True, rbf={"nodes": 50, "width": 2.0, "normalised": True}),
                   PlantParams(), H)
    ctrl.reset()
    first, later = _measurement(0.0, 0.0), _measurement(1.0, 0.0)
    before = ctrl.network_features(*later)
    ctrl.step(0.0, *first)
    held = ctrl.network_features(*later)
    assert_allclose(held[0], ctrl.network_features(*first)[0], rtol=0, err_msg="held at the first step's")
    assert np.max(np.abs(before[0] - held[0])) > 1e-3, "features that do move at width 2, normalised"
    ctrl.reset()
    assert_allclose(ctrl.network_features(*later)[0], before[0], rtol=0, err_msg="a reset forgets them")
