"""NN-FTSMC's networks stepped in C (``dualarm/controllers/native/rbf_step.c``) against a plain numpy reference.

The reference network evaluates every feature with its own ``np.exp`` of ``-sum_i (x_i - c_ji)^2 / (2 b_i^2)``
(floored at MIN_EXPONENT, optionally normalised), its output as ``phi @ W`` and its update as ``W += g outer(phi,
u)``: the textbook formulas, none of the shipped code's factoring. Both controllers are stepped along the paper's
path with measurements off it, and their torques, weights and weight norms compared.

Tolerance 1e-12 relative: each feature differs by a few ulps (libm's exp against numpy's, each within 1 ulp; the
factored evaluation adds a few roundings; the expansion of the exponent cancels terms of size <= ~10 here, ~1e-15
absolute), the outputs and norms sum 1000 terms in another order (~1e-16 x sqrt(N) relative each), and the
weights integrate these differences over the steps: ~1e-14 after 300 steps, 1e-12 leaves a margin that still
catches any real difference (a wrong feature, gain or ordering changes the torques at 1e-6 or more).
"""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from dualarm.controllers import CONTROLLERS, Measurement, Reference
from dualarm.controllers.rbf import MIN_EXPONENT, centre_matrix, width_vector
from dualarm.controllers.rbf_native import rbf_library
from dualarm.trajectory import QuinticPath
from dualarm_fmu.native_build import find_compiler
from dualarm_plant import ClosedChain, PlantParams

pytestmark = pytest.mark.skipif(find_compiler() is None, reason="no C compiler: the networks run in numpy")


class _DirectNetwork:
    """A plain numpy stand-in for RBFNetwork with its step's interface."""

    def __init__(self, net) -> None:
        n = net.n_inputs
        self.settings = net.settings
        self.centres, self.widths = centre_matrix(net.settings, n), width_vector(net.settings, n)
        self.weights = np.zeros_like(net.weights)
        self.phi = np.zeros(net.settings.nodes)
        self.stepped_norm = 0.0

    def reset(self) -> None:
        self.weights[:] = 0.0

    def features(self, x) -> np.ndarray:
        exponent = -np.sum((np.asarray(x)[None, :] - self.centres) ** 2 / (2.0 * self.widths**2), axis=1)
        phi = np.exp(np.maximum(exponent, MIN_EXPONENT))
        self.phi = phi / phi.sum() if self.settings.normalised else phi
        return self.phi

    def step(self, x, u, gain, update_first=False, normalised_gain=False) -> np.ndarray:
        if x is not None:
            self.features(x)
        phi = self.phi
        g = gain / np.sum(phi * phi) if normalised_gain else gain
        if u is not None and update_first:
            self.weights += g * np.outer(phi, u)
        y = phi @ self.weights
        if u is not None and not update_first:
            self.weights += g * np.outer(phi, u)
        self.stepped_norm = float(np.sqrt(np.sum(self.weights**2)))
        return y


PER_COORDINATE = {"centre_ranges": [[-3.0, 3.0]] * 6, "widths": [1.5, 2.0, 2.5, 3.0, 3.5, 4.0], "layout": "random",
                  "seed": 4, "nodes": 300, "normalised": True}
CASES = {"paper": ("nn_ftsmc", {}),
         "robust (normalised gain, update first, gated)": ("nn_ftsmc_robust", {}),
         "held features": ("nn_ftsmc", {"constant_features": True}),
         "per-coordinate random layout, normalised": ("nn_ftsmc", {"arm_inputs": "e_de", "rbf": PER_COORDINATE}),
         "narrow (the unfactored exponents)": ("nn_ftsmc", {"rbf": {"width": 0.3}, "Gamma": 1e4, "Gamma_0": 1e4})}


@pytest.mark.parametrize("case", CASES)
def test_nn_ftsmc_in_c_gives_the_direct_numpy_torques(case):
    kind, changes = CASES[case]
    cls = CONTROLLERS[kind]
    settings, params, h = cls.Settings(**changes), PlantParams(), 0.8e-3
    fast, reference = cls(settings, params, h), cls(settings, params, h)
    assert rbf_library() is not None and all(net._native is not None for net in fast.networks), "the C step is used"
    reference.arm_net, reference.object_net = (_DirectNetwork(net) for net in reference.networks)
    reference.networks = (reference.arm_net, reference.object_net)
    fast.reset()
    reference.reset()
    chain = ClosedChain(params)
    t = np.arange(300) * h
    z_d, dz_d, ddz_d = QuinticPath().evaluate(t)
    rng = np.random.default_rng(3)
    for k in range(t.size):
        scale = 2e-5 if k < 150 else 2e-3          # the robust law adapts, then its gate holds at some steps
        z = z_d[k] + rng.normal(0.0, scale, 3)
        dz = dz_d[k] + rng.normal(0.0, 10 * scale, 3)
        terms = chain.terms(z, dz)
        meas, ref = Measurement(z, dz, terms.q.reshape(6), terms.dq.reshape(6)), Reference(z_d[k], dz_d[k], ddz_d[k])
        tau, tau_ref = fast.step(float(t[k]), meas, ref), reference.step(float(t[k]), meas, ref)
        assert_allclose(tau, tau_ref, rtol=1e-12, atol=1e-12 * np.max(np.abs(tau_ref)), err_msg=f"torques, step {k}")
        assert_allclose(fast.diagnostics(), reference.diagnostics(), rtol=1e-12, atol=1e-12 * np.max(np.abs(tau_ref)),
                        err_msg=f"diagnostics (s, Dhat, F_z^d, weight norms), step {k}")
    for net, ref_net in zip(fast.networks, reference.networks):
        assert np.max(np.abs(ref_net.weights)) > 0.0, "the weights must have moved"
        assert_allclose(net.weights, ref_net.weights, rtol=0, atol=1e-12 * np.max(np.abs(ref_net.weights)))
    features = fast.network_features(meas, ref)
    for phi, ref_phi in zip(features, reference.network_features(meas, ref)):
        assert_allclose(phi, ref_phi, rtol=1e-12, err_msg="network_features")


def test_the_numpy_step_gives_the_c_step():
    """Without a compiler the networks step in numpy (the fallback): the same numbers."""
    settings, params, h = CONTROLLERS["nn_ftsmc_robust"].Settings(), PlantParams(), 0.8e-3
    fast, numpy_only = (CONTROLLERS["nn_ftsmc_robust"](settings, params, h) for _ in range(2))
    for net in numpy_only.networks:
        net._native = None
    chain = ClosedChain(params)
    t = np.arange(100) * h
    z_d, dz_d, ddz_d = QuinticPath().evaluate(t)
    for k in range(t.size):
        z, dz = z_d[k] + 3e-5, dz_d[k] - 1e-3        # |s_0| below the gate: the law adapts
        terms = chain.terms(z, dz)
        meas, ref = Measurement(z, dz, terms.q.reshape(6), terms.dq.reshape(6)), Reference(z_d[k], dz_d[k], ddz_d[k])
        tau, tau_np = fast.step(float(t[k]), meas, ref), numpy_only.step(float(t[k]), meas, ref)
        assert_allclose(tau, tau_np, rtol=1e-12, atol=1e-12 * np.max(np.abs(tau_np)), err_msg=f"step {k}")
    assert np.max(np.abs(fast.arm_net.weights)) > 0.0
