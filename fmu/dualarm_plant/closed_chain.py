"""Closed-chain dynamics of two arms rigidly holding one object, in the object's coordinates.

The chain has three degrees of freedom, the object pose ``z``. Joint angles follow
from ``z`` by inverse kinematics, so the grasp constraint holds exactly.

With ``A_i = J_i^-1 W_i`` (``qdot = A zdot``) and ``qddot = A zddot + Adot zdot``
(``shared/design/math.md``):

- ``M(z) = A^T H A + H_z``                                   (3, 3)
- ``b = H Adot zdot + C qdot + G``                           (6,), the velocity and gravity terms
- ``M zddot = A^T (tau - tau_d - b) - g_z``
- ``F = J_B^-T (tau - tau_d - b - H A zddot)``               (6,), wrenches on the object

Every per-arm quantity is stacked on a leading axis of length 2.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .arm import T, PlanarArms
from .errors import SingularPoseError
from .grasp import Grasp, point_maps
from .params import PlantParams
from .rigid_object import RigidObject


@dataclass(frozen=True, eq=False)
class ChainTerms:
    """Everything about the closed chain at one state ``(z, dz)`` that does not depend on torque.

    Attributes
    ----------
    z, dz : (3,)  object pose (m, m, rad) and velocity
    q, dq : (2, 3)  joint angles (rad) and rates (rad/s), arm on axis 0
    phi, dphi : (2, 3)  absolute link angles ``T q`` and their rates
    lever : (2, 2)  ``R r_i``, m
    W : (2, 3, 3)  point maps
    J, Jinv : (2, 3, 3)  arm Jacobians and their inverses
    A : (2, 3, 3)  ``A_i = J_i^-1 W_i``; the paper's 6x3 ``A`` is ``A.reshape(6, 3)``
    Adz : (2, 3)  ``Adot zdot``, rad/s^2
    H, C : (2, 3, 3)  arm mass and Coriolis matrices
    G : (2, 3)  arm gravity torques, N m
    b : (2, 3)  ``H Adot zdot + C qdot + G``, N m
    M : (3, 3)  closed-chain mass matrix in object coordinates
    """

    z: np.ndarray
    dz: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    phi: np.ndarray
    dphi: np.ndarray
    lever: np.ndarray
    W: np.ndarray
    J: np.ndarray
    Jinv: np.ndarray
    A: np.ndarray
    Adz: np.ndarray
    H: np.ndarray
    C: np.ndarray
    G: np.ndarray
    b: np.ndarray
    M: np.ndarray

    def condition(self) -> float:
        """Worst Frobenius-norm condition number ``||J_i||_F ||J_i^-1||_F`` of the two arms.

        It bounds the 2-norm condition number from above (by at most a factor 3)
        and grows as ``1 / |sin q_i2|`` near the elbow singularity.
        """
        return float(np.max(np.sqrt(np.sum(self.J**2, axis=(1, 2)) * np.sum(self.Jinv**2, axis=(1, 2)))))


class ClosedChain:
    """Forward dynamics of the dual-arm/object chain.

    Parameters
    ----------
    params : PlantParams
    """

    def __init__(self, params: PlantParams) -> None:
        self.params = params
        self.arms = PlanarArms(params)
        self.grasp = Grasp(params)
        self.body = RigidObject(params)

    def configuration(self, z: np.ndarray) -> np.ndarray:
        """Joint angles (2, 3), rad, that hold the object at pose z (3,).

        Raises ``UnreachablePoseError`` if a hand pose is out of reach.
        """
        lever = self.grasp.lever_arms(float(z[2]))
        return self.arms.inverse_kinematics(self.grasp.hand_poses(z, lever))

    def terms(self, z: np.ndarray, dz: np.ndarray) -> ChainTerms:
        """All torque-independent terms at state (z, dz).

        Raises
        ------
        UnreachablePoseError
            If an arm cannot reach its hand pose.
        SingularPoseError
            If an arm is exactly singular (``sin q2 = 0``).
        """
        arms = self.arms
        lever = self.grasp.lever_arms(float(z[2]))
        q = arms.inverse_kinematics(self.grasp.hand_poses(z, lever))
        phi = np.cumsum(q, axis=1)
        if not np.all(np.sin(q[:, 1])):
            raise SingularPoseError(f"arm elbow fully stretched or folded at z = {z.tolist()}")
        W = point_maps(lever)
        J = arms.jacobian_phi(phi) @ T
        Jinv = arms.jacobian_inverse_phi(phi)
        A = Jinv @ W
        dq = A @ dz                                   # (2, 3)
        dphi = np.cumsum(dq, axis=1)
        Adz = self._adot_times(Jinv, lever, phi, dphi, dz)
        H, C, G = arms.dynamics(q, dq)
        b = np.einsum("aij,aj->ai", H, Adz) + np.einsum("aij,aj->ai", C, dq) + G
        M = np.einsum("aji,ajk,akl->il", A, H, A) + self.body.H_z
        return ChainTerms(z=z, dz=dz, q=q, dq=dq, phi=phi, dphi=dphi, lever=lever, W=W, J=J, Jinv=Jinv, A=A,
                          Adz=Adz, H=H, C=C, G=G, b=b, M=M)

    def adot_times(self, terms: ChainTerms, y: np.ndarray) -> np.ndarray:
        """``Adot y`` (2, 3) for an object-space vector y (3,), with Wdot and Jdot at the state's velocities.

        ``qddot_r = A zddot_r + Adot zdot_r`` in the controllers; ``terms.Adz`` is ``Adot zdot``.
        """
        return self._adot_times(terms.Jinv, terms.lever, terms.phi, terms.dphi, y)

    def _adot_times(self, Jinv: np.ndarray, lever: np.ndarray, phi: np.ndarray,
                    dphi: np.ndarray, y: np.ndarray) -> np.ndarray:
        # Adot_i y = J_i^-1 (Wdot_i y - Jdot_i A_i y), evaluated at the actual velocities:
        #   Wdot_i y = -omega y_theta [(R r_i)_x, (R r_i)_y, 0]
        #   Jdot_i v = -[sum_k l_k cos(phi_k) dphi_k (T v)_k, sum_k l_k sin(phi_k) dphi_k (T v)_k, 0]
        # where v = A_i y, the joint rates that y asks for.
        Wy = np.empty((2, 3))
        Wy[:, 0] = y[0] - lever[:, 1] * y[2]
        Wy[:, 1] = y[1] + lever[:, 0] * y[2]
        Wy[:, 2] = y[2]
        weight = dphi * np.cumsum(np.einsum("aij,aj->ai", Jinv, Wy), axis=1)   # dphi_k (T A y)_k
        omega_y = dphi[:, 2] * y[2]                  # omega y_theta (phi_3 = theta + alpha_i)
        rhs = np.zeros((2, 3))
        rhs[:, 0] = np.sum(self.arms.lengths * np.cos(phi) * weight, axis=1) - omega_y * lever[:, 0]
        rhs[:, 1] = np.sum(self.arms.lengths * np.sin(phi) * weight, axis=1) - omega_y * lever[:, 1]
        return np.einsum("aij,aj->ai", Jinv, rhs)

    def acceleration(self, terms: ChainTerms, tau_net: np.ndarray) -> np.ndarray:
        """Object acceleration zddot (3,), (m/s^2, m/s^2, rad/s^2).

        ``tau_net`` : (2, 3), N m: joint torques minus disturbance torques, ``tau - tau_d``.
        """
        rhs = np.einsum("aij,ai->j", terms.A, tau_net - terms.b) - self.body.g_z
        return solve_spd3(terms.M, rhs)

    def wrenches(self, terms: ChainTerms, zddot: np.ndarray, tau_net: np.ndarray) -> np.ndarray:
        """Contact wrenches F (2, 3), (N, N, N m): arm i's wrench on the object at its contact.

        ``zddot`` (3,) from ``acceleration``; ``tau_net = tau - tau_d`` (2, 3), N m.
        """
        net = tau_net - terms.b - np.einsum("aij,ajk,k->ai", terms.H, terms.A, zddot)
        return np.einsum("aji,aj->ai", terms.Jinv, net)

    def kinetic_energy(self, terms: ChainTerms) -> float:
        """Total kinetic energy ``1/2 zdot^T M zdot`` of arms and object, J."""
        return 0.5 * float(terms.dz @ terms.M @ terms.dz)


def solve_spd3(M: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Solve ``M x = r`` for a symmetric positive definite 3x3 M by a closed-form Cholesky.

    Raises ``SingularPoseError`` if M is not positive definite.
    """
    (m00, m01, m02), (_, m11, m12), (_, _, m22) = M.tolist()
    r0, r1, r2 = r.tolist()
    if not m00 > 0.0:
        raise SingularPoseError(f"closed-chain mass matrix not positive definite: {M.tolist()}")
    l00 = m00 ** 0.5
    l10, l20 = m01 / l00, m02 / l00
    d1 = m11 - l10 * l10
    if not d1 > 0.0:
        raise SingularPoseError(f"closed-chain mass matrix not positive definite: {M.tolist()}")
    l11 = d1 ** 0.5
    l21 = (m12 - l20 * l10) / l11
    d2 = m22 - l20 * l20 - l21 * l21
    if not d2 > 0.0:
        raise SingularPoseError(f"closed-chain mass matrix not positive definite: {M.tolist()}")
    l22 = d2 ** 0.5
    y0 = r0 / l00
    y1 = (r1 - l10 * y0) / l11
    y2 = (r2 - l20 * y0 - l21 * y1) / l22
    x2 = y2 / l22
    x1 = (y1 - l21 * x2) / l11
    x0 = (y0 - l10 * x1 - l20 * x2) / l00
    return np.array([x0, x1, x2])
