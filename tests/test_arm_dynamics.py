"""One planar 3R arm: kinematics against finite differences, dynamics against MuJoCo."""

import math

import mujoco
import numpy as np
import pytest

from dualarm_plant import ClosedChain, PlanarArms, PlantParams
from mujoco_reference import arm_xml

PARAMS = PlantParams()
ARMS = PlanarArms(PARAMS)
RNG_SEED = 20261213


def _random_arm_states(n: int, rng: np.random.Generator) -> list[tuple[np.ndarray, np.ndarray]]:
    """Joint angles and rates (2, 3) away from the elbow singularity (|sin q2| > 0.2)."""
    states = []
    while len(states) < n:
        q = rng.uniform(-math.pi, math.pi, size=(2, 3))
        if np.all(np.abs(np.sin(q[:, 1])) > 0.2):
            states.append((q, rng.uniform(-3.0, 3.0, size=(2, 3))))
    return states


@pytest.mark.parametrize("arm", [0, 1])
def test_dynamics_match_mujoco(arm):
    """H (mj_fullM), C qdot + G (qfrc_bias) and G (qfrc_bias at qvel = 0) of one arm, 1e-9 relative.

    Both sides are closed forms or recursive Newton-Euler in double precision with
    entries of order 1-100; agreement to 1e-9 of the largest entry leaves a margin of
    about 1e4 over rounding.
    """
    model = mujoco.MjModel.from_xml_string(arm_xml(PARAMS, arms=(arm,), with_object=False))
    data = mujoco.MjData(model)
    Hm = np.zeros((3, 3))
    for q, dq in _random_arm_states(20, np.random.default_rng(RNG_SEED + arm)):
        H, C, G = ARMS.dynamics(q, dq)
        data.qpos[:], data.qvel[:] = q[arm], dq[arm]
        mujoco.mj_forward(model, data)
        mujoco.mj_fullM(model, data, Hm)
        bias = data.qfrc_bias.copy()
        data.qvel[:] = 0.0
        mujoco.mj_forward(model, data)
        gravity = data.qfrc_bias.copy()
        where = f"arm {arm + 1} at q = {q[arm].tolist()}, dq = {dq[arm].tolist()}"
        np.testing.assert_allclose(H[arm], Hm, rtol=0, atol=1e-9 * np.abs(Hm).max(), err_msg=f"H, {where}")
        np.testing.assert_allclose(C[arm] @ dq[arm] + G[arm], bias, rtol=0, atol=1e-9 * np.abs(bias).max(),
                                   err_msg=f"C qdot + G, {where}")
        np.testing.assert_allclose(G[arm], gravity, rtol=0, atol=1e-9 * np.abs(gravity).max(),
                                   err_msg=f"G, {where}")


def test_coriolis_is_christoffel_matrix():
    """C_kj = sum_i Gamma_kij qdot_i with Christoffel symbols from dH/dq, and Hdot - 2C skew-symmetric.

    dH/dq by central differences with step 1e-5 rad: truncation ~ 1e-10 |H'''| and
    rounding ~ 1e-16 |H| / 1e-5 ~ 1e-11, so 1e-8 (absolute, H entries ~ 1-10 kg m^2)
    is a safe bound that a wrong term (order 1) cannot meet.
    """
    eps = 1e-5
    for q, dq in _random_arm_states(10, np.random.default_rng(RNG_SEED)):
        _, C, _ = ARMS.dynamics(q, dq)
        dH = np.empty((2, 3, 3, 3))                    # dH[a, i] = dH_a / dq_i
        for i in range(3):
            step = np.zeros((2, 3))
            step[:, i] = eps
            dH[:, i] = (ARMS.dynamics(q + step, dq)[0] - ARMS.dynamics(q - step, dq)[0]) / (2 * eps)
        for a in range(2):
            # Gamma[k, j, i] = 1/2 (dH_kj/dq_i + dH_ki/dq_j - dH_ji/dq_k)
            d = dH[a].transpose(1, 2, 0)               # d[k, j, i] = dH_kj / dq_i
            gamma = 0.5 * (d + np.einsum("kij->kji", d) - np.einsum("jik->kji", d))
            np.testing.assert_allclose(C[a], gamma @ dq[a], rtol=0, atol=1e-8,
                                       err_msg=f"C against Christoffel symbols, arm {a + 1}, q = {q[a].tolist()}")
            Hdot = d @ dq[a]
            N = Hdot - 2 * C[a]
            np.testing.assert_allclose(N + N.T, 0.0, rtol=0, atol=1e-8,
                                       err_msg=f"Hdot - 2C not skew-symmetric, arm {a + 1}, q = {q[a].tolist()}")


def test_inverse_kinematics_round_trip():
    """FK(IK(p)) = p to 1e-12 m / rad, and IK picks each arm's elbow branch (q2 sign = elbow)."""
    rng = np.random.default_rng(RNG_SEED)
    for q, _ in _random_arm_states(50, rng):
        q_branch = q.copy()
        q_branch[:, 1] = np.abs(q[:, 1]) * ARMS.elbows       # put q on the configured branch
        p = ARMS.forward_kinematics(q_branch)
        q_ik = ARMS.inverse_kinematics(p)
        np.testing.assert_allclose(ARMS.forward_kinematics(q_ik), p, rtol=0, atol=1e-12,
                                   err_msg=f"FK(IK(p)) != p for q = {q_branch.tolist()}")
        np.testing.assert_array_equal(np.sign(q_ik[:, 1]), ARMS.elbows, err_msg="IK left the elbow branch")
        # Same joint angles up to multiples of 2 pi.
        np.testing.assert_allclose(np.angle(np.exp(1j * (q_ik - q_branch))), 0.0, rtol=0, atol=1e-9,
                                   err_msg=f"IK joint angles differ from {q_branch.tolist()}")


def test_start_pose_joint_angles():
    """At the paper's start pose arm 1 has q2 < 0 and arm 2 q2 > 0, near docs/math.md's q(0).

    docs/math.md's earlier figure q(0) = [2.5455, -1.8794, -0.0553, 1.7510, 1.5963, -2.0384] rad is rounded
    and slightly off: FK of those angles puts both hands 3 mm to the right of the grasp
    points (x = 0.293 / 0.793 m instead of 0.29 / 0.79 m), which moves q by up to 3.6e-3
    rad. So the bound is 5e-3 rad.
    """
    q = ClosedChain(PARAMS).configuration(np.array([0.54, 1.4, 0.0]))
    assert q[0, 1] < 0 < q[1, 1], f"elbow branches: q = {q.tolist()}"
    q_math_md = np.array([2.5455, -1.8794, -0.0553, 1.7510, 1.5963, -2.0384])
    np.testing.assert_allclose(q.reshape(6), q_math_md, rtol=0, atol=5e-3,
                               err_msg="q(0) against docs/math.md's rounded figure")


def test_jacobian_and_its_derivative_against_finite_differences():
    """J = dp/dq and Jdot = dJ/dt by central differences (step 1e-6), 1e-8 absolute.

    Truncation ~ eps^2 |p'''| ~ 1e-12 and rounding ~ 1e-16 / 1e-6 = 1e-10 for entries of order 1.
    Also J^-1 J = I to 1e-12 (|sin q2| > 0.2 keeps the condition number below ~30).
    """
    eps = 1e-6
    for q, dq in _random_arm_states(20, np.random.default_rng(RNG_SEED)):
        J = ARMS.jacobian(q)
        for i in range(3):
            step = np.zeros((2, 3))
            step[:, i] = eps
            fd = (ARMS.forward_kinematics(q + step) - ARMS.forward_kinematics(q - step)) / (2 * eps)
            np.testing.assert_allclose(J[:, :, i], fd, rtol=0, atol=1e-8, err_msg=f"J column {i}, q = {q.tolist()}")
        fd_dot = (ARMS.jacobian(q + eps * dq) - ARMS.jacobian(q - eps * dq)) / (2 * eps)
        np.testing.assert_allclose(ARMS.jacobian_dot(q, dq), fd_dot, rtol=0, atol=1e-8,
                                   err_msg=f"Jdot, q = {q.tolist()}")
        np.testing.assert_allclose(ARMS.jacobian_inverse(q) @ J, np.broadcast_to(np.eye(3), (2, 3, 3)),
                                   rtol=0, atol=1e-12, err_msg=f"J^-1 J, q = {q.tolist()}")
