"""The closed chain's float-level products for the controllers against the ChainTerms arrays they stand for."""

import numpy as np
from numpy.testing import assert_allclose

from dualarm_plant import ClosedChain, PlantParams, grasp_matrix, grasp_pseudoinverse

CHAIN = ClosedChain(PlantParams())


def _states(n: int, seed: int = 3):
    """Object states over the paper's path region with object-space vectors to multiply."""
    rng = np.random.default_rng(seed)
    for _ in range(n):
        z = np.array([rng.uniform(0.5, 1.25), rng.uniform(1.35, 1.95), rng.uniform(-0.1, 0.4)])
        yield z, rng.uniform(-1.0, 1.0, 3), rng.uniform(-1.0, 1.0, 3), rng.uniform(-20.0, 20.0, 3)


def test_joint_rates_are_A_times_y():
    # entries of A are ~1-10 1/m, y ~1: a 3-term dot product differs by a few ulp of ~10
    for z, dz, y, _ in _states(20):
        terms = CHAIN.terms(z, dz)
        assert_allclose(CHAIN.joint_rates(terms, y), terms.A @ y, rtol=0, atol=1e-13, err_msg=f"A y at z = {z}")
        assert_allclose(CHAIN.joint_rates(terms, dz), terms.dq, rtol=0, atol=1e-13, err_msg=f"A zdot = qdot at z = {z}")


def test_reference_torques_are_the_inverse_dynamics_of_the_arrays():
    """f = H (A zddot_r + Adot zdot_r) + C A zdot_r + G, and f = b for zdot_r = zdot, zddot_r = 0."""
    for z, dz, dz_r, ddz_r in _states(20, seed=4):
        terms = CHAIN.terms(z, dz)
        ddq_r = terms.A @ ddz_r + CHAIN.adot_times(terms, dz_r)
        dq_r = terms.A @ dz_r
        f = (terms.H @ ddq_r[:, :, None] + terms.C @ dq_r[:, :, None])[:, :, 0] + terms.G
        # torques ~10-100 N m from products of entries ~1-100: 1e-12 relative to the largest
        atol = 1e-12 * np.abs(f).max()
        assert_allclose(CHAIN.reference_torques(terms, dz_r, ddz_r), f, rtol=0, atol=atol,
                        err_msg=f"H qddot_r + C qdot_r + G at z = {z}")
        assert_allclose(CHAIN.reference_torques(terms, dz, np.zeros(3)), terms.b, rtol=0,
                        atol=1e-12 * np.abs(terms.b).max(), err_msg=f"f(zdot, 0) = b at z = {z}")


def test_contact_torques_are_J_transpose_E_pseudoinverse():
    for z, dz, _, F_z in _states(20, seed=5):
        terms = CHAIN.terms(z, dz)
        F = (grasp_pseudoinverse(grasp_matrix(terms.W)) @ F_z).reshape(2, 3, 1)
        expected = (terms.J.transpose(0, 2, 1) @ F)[:, :, 0]
        # wrenches ~10 N through a 3x3 solve (condition ~10) and lever arms ~1 m: 1e-12 relative
        assert_allclose(CHAIN.contact_torques(terms, F_z), expected, rtol=0, atol=1e-12 * np.abs(expected).max(),
                        err_msg=f"J_B^T E^+ F_z at z = {z}")
