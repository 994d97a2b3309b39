"""The factored evaluation of the paper's RBF features (``dualarm.controllers.rbf``) against a plain numpy reference.

The reference is the textbook formula ``exp(-||x - c_j||^2 / (2 b^2))`` with one ``np.exp`` per feature; the
factored evaluation must give the same features to round-off, and NN-FTSMC stepped with it the same torques.
"""

import numpy as np
from numpy.testing import assert_allclose

from dualarm.controllers import NNFTSMC, Measurement, Reference, RBFSettings
from dualarm.controllers.rbf import MIN_EXPONENT, RBFLayer, centre_matrix
from dualarm.trajectory import QuinticPath
from dualarm_plant import ClosedChain, PlantParams


def _direct(settings: RBFSettings, x: np.ndarray) -> np.ndarray:
    c = centre_matrix(settings, x.size)
    exponent = -np.sum((x[None, :] - c) ** 2, axis=1) / (2.0 * settings.width**2)
    return np.exp(np.maximum(exponent, MIN_EXPONENT))


class _DirectLayer:
    """An RBFLayer stand-in that evaluates every feature with its own exp (the reference)."""

    def __init__(self, settings: RBFSettings, n_inputs: tuple[int, ...]) -> None:
        self.settings, self.n_inputs = settings, n_inputs

    def features(self, *x):
        return np.array([_direct(self.settings, np.asarray(x_i, dtype=float)) for x_i in x])


def test_factored_features_equal_the_direct_formula():
    rng = np.random.default_rng(7)
    cases = [RBFSettings(), RBFSettings(nodes=777, centres=(-1.0, 3.0), width=3.0), RBFSettings(nodes=1),
             RBFSettings(nodes=2, width=0.5), RBFSettings(nodes=1000, width=0.05)]
    for settings in cases:
        layer = RBFLayer(settings, (12, 6))
        used = 0
        for scale in (0.1, 1.0, 3.0):
            x, x0 = rng.normal(0.0, scale, 12), rng.normal(0.0, scale, 6)
            phi = layer.features(x.tolist(), x0.tolist()).copy()
            used += layer._factored.evaluate(layer._moments, np.empty_like(phi))
            # both sum a few terms of size |exponent| (<= FACTORED_EXPONENT_BOUND = 200 when factored) to ~1 ulp
            # each: a relative error of the features of at most ~1e-13; the paper's exponents are below 1
            assert_allclose(phi[0], _direct(settings, x), rtol=1e-12, err_msg=f"arm, {settings}, scale {scale}")
            assert_allclose(phi[1], _direct(settings, x0), rtol=1e-12, err_msg=f"object, {settings}, scale {scale}")
        if settings.width >= 3.0:
            assert used == 3, f"wide features must take the factored path ({settings})"
    narrow = RBFLayer(RBFSettings(nodes=1000, width=0.05), (12, 6))
    x = np.full(12, 2.0)
    narrow.features(x.tolist(), x[:6].tolist())
    assert not narrow._factored.evaluate(narrow._moments, narrow.phi.copy()), "narrow widths exceed the bound"


def test_nn_ftsmc_with_factored_features_gives_the_reference_torques():
    """The paper's NN-FTSMC (1000 nodes, two networks) stepped 400 times along the path with measurements off it,
    once as shipped and once with every feature from its own exp: torques and weights agree to ~1e-12."""
    params = PlantParams()
    settings = NNFTSMC.Settings()
    fast, reference = NNFTSMC(settings, params, 0.8e-3), NNFTSMC(settings, params, 0.8e-3)
    reference.layers = (_DirectLayer(settings.rbf, (12, 6)),)
    fast.reset()
    reference.reset()
    chain = ClosedChain(params)
    t = np.arange(400) * 0.8e-3
    z_d, dz_d, ddz_d = QuinticPath().evaluate(t)
    rng = np.random.default_rng(3)
    for k in range(t.size):
        z = z_d[k] + rng.normal(0.0, 1e-3, 3)
        dz = dz_d[k] + rng.normal(0.0, 1e-2, 3)
        terms = chain.terms(z, dz)
        meas, ref = Measurement(z, dz, terms.q.reshape(6), terms.dq.reshape(6)), Reference(z_d[k], dz_d[k], ddz_d[k])
        tau, tau_ref = fast.step(float(t[k]), meas, ref), reference.step(float(t[k]), meas, ref)
        # the weights integrate ~1e-15-relative differences of the features over the steps: 1e-12 of the torques
        assert_allclose(tau, tau_ref, rtol=1e-12, atol=1e-12 * np.max(np.abs(tau_ref)), err_msg=f"torques, step {k}")
    for net, ref_net in zip(fast.networks, reference.networks):
        assert np.max(np.abs(ref_net.weights)) > 0.0, "the weights must have moved"
        assert_allclose(net.weights, ref_net.weights, rtol=0, atol=1e-12 * np.max(np.abs(ref_net.weights)))
