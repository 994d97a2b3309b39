"""Closed-chain dynamics against MuJoCo with a hard grasp constraint, and the paper's identities."""

import numpy as np

from dualarm_plant import ClosedChain, PlantParams, grasp_matrix, grasp_pseudoinverse, internal_wrench
from mujoco_reference import MujocoChain

PARAMS = PlantParams()
CHAIN = ClosedChain(PARAMS)


def _random_states(n: int, seed: int = 7) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Object poses over the paper's path region, velocities, and torques around a static load."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        z = np.array([rng.uniform(0.5, 1.25), rng.uniform(1.35, 1.95), rng.uniform(-0.1, 0.4)])
        dz = rng.uniform(-1.0, 1.0, size=3)
        tau = np.array([40.0, 15.0, 3.0, 40.0, 15.0, 3.0]) + rng.normal(0.0, 10.0, size=6)
        out.append((z, dz, tau))
    return out


def test_acceleration_and_wrenches_match_mujoco_kkt():
    """zddot and F from ClosedChain against MuJoCo's mass matrix, bias forces and grasp Jacobians (KKT).

    1e-9 of the largest component: both are direct solves in double precision of systems
    with condition numbers below ~1e4 here, so the expected difference is ~1e-12.
    Also joint rates A zdot against MuJoCo's Jacobians, and the kinetic energy
    1/2 zdot^T M zdot against MuJoCo's 1/2 nudot^T M_9x9 nudot.
    """
    mj = MujocoChain(PARAMS)
    for z, dz, tau in _random_states(30):
        nu, dnu = mj.initial_state(z, dz)
        terms = CHAIN.terms(z, dz)
        where = f"z = {z.tolist()}, dz = {dz.tolist()}, tau = {tau.tolist()}"
        np.testing.assert_allclose(terms.dq.reshape(6), dnu[:6], rtol=0, atol=1e-12 * np.abs(dnu).max(),
                                   err_msg=f"qdot = A zdot, {where}")
        nuddot, F_ref = mj.forward(nu, dnu, tau)
        zddot = CHAIN.acceleration(terms, tau.reshape(2, 3))
        np.testing.assert_allclose(zddot, nuddot[6:], rtol=0, atol=1e-9 * np.abs(nuddot[6:]).max(),
                                   err_msg=f"zddot, {where}")
        qddot = terms.A @ zddot + terms.Adz
        np.testing.assert_allclose(qddot.reshape(6), nuddot[:6], rtol=0, atol=1e-9 * np.abs(nuddot).max(),
                                   err_msg=f"qddot = A zddot + Adot zdot, {where}")
        F = CHAIN.wrenches(terms, zddot, tau.reshape(2, 3)).reshape(6)
        np.testing.assert_allclose(F, F_ref, rtol=0, atol=1e-9 * np.abs(F_ref).max(), err_msg=f"F, {where}")
        M9 = mj.mass_matrix(nu)
        np.testing.assert_allclose(CHAIN.kinetic_energy(terms), 0.5 * dnu @ M9 @ dnu, rtol=1e-12,
                                   err_msg=f"kinetic energy, {where}")


def test_lemma_1_and_object_balance():
    """A^T J_B^T = E and A^T J_B^T E^+ = I to 1e-12; E F = H_z zddot + g_z to 1e-9; F_int in null(E).

    Lemma 1 is an algebraic identity (A_i^T J_i^T = W_i^T), so only rounding separates
    the sides (entries of order 1). E F against the object's Newton-Euler equation
    mixes forces of order 10-100 N: 1e-9 relative to them.
    """
    for z, dz, tau in _random_states(30, seed=11):
        t = CHAIN.terms(z, dz)
        E = grasp_matrix(t.W)
        E_pinv = grasp_pseudoinverse(E)
        A = t.A.reshape(6, 3)
        JB_T = np.zeros((6, 6))
        JB_T[:3, :3], JB_T[3:, 3:] = t.J[0].T, t.J[1].T
        np.testing.assert_allclose(A.T @ JB_T, E, rtol=0, atol=1e-12, err_msg=f"A^T J_B^T = E at z = {z.tolist()}")
        np.testing.assert_allclose(A.T @ JB_T @ E_pinv, np.eye(3), rtol=0, atol=1e-12,
                                   err_msg=f"A^T J_B^T E^+ = I at z = {z.tolist()}")
        zddot = CHAIN.acceleration(t, tau.reshape(2, 3))
        F = CHAIN.wrenches(t, zddot, tau.reshape(2, 3)).reshape(6)
        Fz = CHAIN.body.H_z @ zddot + CHAIN.body.g_z
        np.testing.assert_allclose(E @ F, Fz, rtol=0, atol=1e-9 * np.abs(F).max(),
                                   err_msg=f"E F = H_z zddot + g_z at z = {z.tolist()}")
        np.testing.assert_allclose(E @ internal_wrench(E, E_pinv, F), 0.0, rtol=0, atol=1e-12 * np.abs(F).max(),
                                   err_msg="internal wrench not in the null space of E")


def test_adot_against_finite_differences():
    """Adot y against (A(z + eps zdot) - A(z - eps zdot)) y / (2 eps), eps = 1e-6 s, 1e-7 absolute.

    Truncation eps^2 |A'''| ~ 1e-11 and rounding 1e-16 |A| / eps ~ 1e-9 for |A| up to ~10.
    """
    rng = np.random.default_rng(3)
    eps = 1e-6
    for z, dz, _ in _random_states(20, seed=5):
        y = rng.uniform(-1.0, 1.0, size=3)
        t = CHAIN.terms(z, dz)
        fd = (CHAIN.terms(z + eps * dz, dz).A - CHAIN.terms(z - eps * dz, dz).A) @ y / (2 * eps)
        np.testing.assert_allclose(CHAIN.adot_times(t, y), fd, rtol=0, atol=1e-7, err_msg=f"Adot y at z = {z.tolist()}")
        np.testing.assert_allclose(t.Adz, CHAIN.adot_times(t, dz), rtol=0, atol=1e-14, err_msg="Adz != Adot zdot")


def test_chain_terms_arrays_agree_with_their_definitions():
    """The arrays of ChainTerms against docs/math.md's definitions, assembled here with numpy (1e-12 absolute).

    ``J^-1 J = I``, ``A = J^-1 W``, ``qdot = A zdot``, ``phi = T q``, H, C, G as PlanarArms.dynamics(q, qdot),
    ``b = H Adot zdot + C qdot + G``, ``M = A^T H A + H_z``, hands at FK(q) = grasp poses.
    """
    for z, dz, _ in _random_states(10, seed=13):
        t = CHAIN.terms(z, dz)
        H, C, G = CHAIN.arms.dynamics(t.q, t.dq)
        A6 = t.A.reshape(6, 3)
        HB = np.zeros((6, 6))
        HB[:3, :3], HB[3:, 3:] = H
        checks = {
            "Jinv J": (t.Jinv @ t.J, np.broadcast_to(np.eye(3), (2, 3, 3))),
            "A = J^-1 W": (t.A, t.Jinv @ t.W),
            "dq = A dz": (t.dq, t.A @ dz),
            "phi = T q": (t.phi, np.cumsum(t.q, axis=1)),
            "dphi = T dq": (t.dphi, np.cumsum(t.dq, axis=1)),
            "H": (t.H, H), "C": (t.C, C), "G": (t.G, G),
            "b": (t.b, (H @ t.Adz[:, :, None])[:, :, 0] + (C @ t.dq[:, :, None])[:, :, 0] + G),
            "M": (t.M, A6.T @ HB @ A6 + CHAIN.body.H_z),
            "hand poses": (CHAIN.arms.forward_kinematics(t.q), CHAIN.grasp.hand_poses(z, t.lever)),
            "z, dz": (np.concatenate([t.z, t.dz]), np.concatenate([z, dz])),
        }
        for name, (got, expected) in checks.items():
            np.testing.assert_allclose(got, expected, rtol=0, atol=1e-12 * max(1.0, np.abs(expected).max()),
                                       err_msg=f"{name} at z = {z.tolist()}, dz = {dz.tolist()}")


def test_reference_model_grasp_jacobians_against_finite_differences():
    """The reference's own inputs: Jc = dc/dnu and Jcdot = dJc/dt (mj_jacSite, mj_jacDot) by central differences.

    Step 1e-6: truncation ~1e-12, rounding ~1e-16 / 1e-6 = 1e-10 for entries of order 1; bound 1e-8.
    """
    mj = MujocoChain(PARAMS)
    eps = 1e-6
    for z, dz, _ in _random_states(5, seed=17):
        nu, dnu = mj.initial_state(z, dz)
        mj.load(nu, dnu)
        Jc, Jcdot = mj.constraint_jacobian()
        fd = np.column_stack([(mj.constraint(nu + eps * e) - mj.constraint(nu - eps * e)) / (2 * eps)
                              for e in np.eye(9)])
        np.testing.assert_allclose(Jc, fd, rtol=0, atol=1e-8, err_msg="Jc against finite differences")
        mj.load(nu + eps * dnu, dnu)
        J_plus, _ = mj.constraint_jacobian()
        mj.load(nu - eps * dnu, dnu)
        J_minus, _ = mj.constraint_jacobian()
        np.testing.assert_allclose(Jcdot, (J_plus - J_minus) / (2 * eps), rtol=0, atol=1e-8,
                                   err_msg="Jcdot (mj_jacDot) against finite differences")
