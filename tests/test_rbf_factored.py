"""The factored evaluation of the paper's RBF features (``dualarm.controllers.rbf``) against a plain numpy reference.

The reference is the textbook formula ``exp(-||x - c_j||^2 / (2 b^2))`` with one ``np.exp`` per feature; the
factored evaluation must give the same features to round-off (NN-FTSMC's torques against a direct reference:
``tests/test_rbf_native.py``).
"""

import numpy as np
from numpy.testing import assert_allclose

from dualarm.controllers import RBFSettings
from dualarm.controllers.rbf import MIN_EXPONENT, RBFLayer, centre_matrix


def _direct(settings: RBFSettings, x: np.ndarray) -> np.ndarray:
    c = centre_matrix(settings, x.size)
    exponent = -np.sum((x[None, :] - c) ** 2, axis=1) / (2.0 * settings.width**2)
    return np.exp(np.maximum(exponent, MIN_EXPONENT))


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
