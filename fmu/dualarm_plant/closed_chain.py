"""Closed-chain dynamics of two arms rigidly holding one object, in the object's coordinates.

The chain has three degrees of freedom, the object pose ``z``. Joint angles follow
from ``z`` by inverse kinematics, so the grasp constraint holds exactly.

With ``A_i = J_i^-1 W_i`` (``qdot = A zdot``) and ``qddot = A zddot + Adot zdot``
(``docs/math.md``):

- ``M(z) = A^T H A + H_z``                                   (3, 3)
- ``b = H Adot zdot + C qdot + G``                           (6,), the velocity and gravity terms
- ``M zddot = A^T (tau - tau_d - b) - g_z``
- ``F = J_B^-T (tau - tau_d - b - H A zddot)``               (6,), wrenches on the object

The evaluation works in absolute link angles ``phi = T q`` (``arm.py``): with
``Aphi_i = T A_i = Jphi_i^-1 W_i``, ``H = T^T Mphi T`` and ``b = T^T bphi``, the
same quantities read ``M = sum_i Aphi_i^T Mphi_i Aphi_i + H_z``,
``A^T (tau - b) = sum_i Aphi_i^T (T^-T tau_i - bphi_i)`` and
``F_i = Jphi_i^-T (T^-T tau_i - bphi_i - Mphi_i Aphi_i zddot)``. ``T^-T tau = [tau1 - tau2, tau2 - tau3, tau3]``.
It runs on Python floats (3x3 closed forms are faster than numpy calls at this
size); :class:`ChainTerms` builds the documented arrays from those floats on first use.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .arm import (ArmConstants, PlanarArms, coriolis_matrix, dynamics_phi_arm, gravity_torques, inverse_kinematics_arm,
                  jacobian_inverse_matrix, jacobian_inverse_phi_arm, jacobian_matrix, mass_matrix)
from .errors import SingularPoseError, UnreachablePoseError
from .grasp import Grasp
from .params import PlantParams
from .rigid_object import RigidObject


class ArmTerms(NamedTuple):
    """Torque-independent terms of one arm in the chain (Python floats, absolute link angles)."""

    c1: float       # cos, sin of phi_1 .. phi_3
    s1: float
    c2: float
    s2: float
    c3: float
    s3: float
    cos_q2: float
    sin_q2: float
    q1: float       # joint angles, rad
    q2: float
    q3: float
    lever_x: float  # R(theta) r_i, m
    lever_y: float
    jinv: tuple     # rows 1-2 of Jphi^-1 (jacobian_inverse_phi_arm)
    a00: float      # rows 1-2 of Aphi = Jphi^-1 W (row 3 is [0, 0, 1])
    a01: float
    a02: float
    a10: float
    a11: float
    a12: float
    dphi1: float    # phidot = Aphi zdot, rad/s (dphi3 = omega)
    dphi2: float
    ddphi1: float   # Aphi_dot zdot, rad/s^2 (third entry 0)
    ddphi2: float
    dyn: tuple      # dynamics_phi_arm: m12, m13, m23, kappa12, kappa13, kappa23, Gphi1..3
    b1: float       # bphi = Mphi Aphi_dot zdot + Cphi phidot + Gphi, N m
    b2: float
    b3: float


def _phi_torques(k: ArmConstants, dyn: tuple, a1: float, a2: float, a3: float, r1: float, r2: float, r3: float,
                 dphi1: float, dphi2: float, omega: float) -> tuple[float, float, float]:
    """``Mphi a + Cphi r + Gphi`` for one arm in absolute link angles (3 floats, N m).

    ``a``: absolute link accelerations, rad/s^2; ``r``: absolute link rates, rad/s, that C multiplies;
    ``Cphi_jk = c_jk sin(phi_j - phi_k) phidot_k`` at the actual rates ``(dphi1, dphi2, omega)``.
    ``dyn`` is ``dynamics_phi_arm``'s (m12, m13, m23, kappa12, kappa13, kappa23, Gphi1..3).
    """
    m12, m13, m23, k12, k13, k23, G1, G2, G3 = dyn
    return (k.c11 * a1 + m12 * a2 + m13 * a3 + k12 * dphi2 * r2 + k13 * omega * r3 + G1,
            m12 * a1 + k.c22 * a2 + m23 * a3 - k12 * dphi1 * r1 + k23 * omega * r3 + G2,
            m13 * a1 + m23 * a2 + k.c33 * a3 - k13 * dphi1 * r1 - k23 * dphi2 * r2 + G3)


def _adot_phi_arm(k: ArmConstants, c1: float, s1: float, c2: float, s2: float, c3: float, s3: float, lever_x: float,
                  lever_y: float, jinv: tuple, dphi1: float, dphi2: float, omega: float, v1: float, v2: float,
                  y_theta: float) -> tuple[float, float]:
    """``(Aphi_dot y)_1, (Aphi_dot y)_2`` for ``Aphi y = [v1, v2, y_theta]`` (the third entry is 0).

    ``Adot_i y = J_i^-1 (Wdot_i y - Jdot_i A_i y)``: with ``Wdot_i y = -omega y_theta [(R r_i)_x, (R r_i)_y, 0]``
    and ``Jphi_dot v = -sum_k l_k phidot_k v_k [cos phi_k, sin phi_k, 0]`` (``phidot_3 = omega``).
    """
    w3 = omega * y_theta
    u_x = k.l1 * dphi1 * v1 * c1 + k.l2 * dphi2 * v2 * c2 + w3 * (k.l3 * c3 - lever_x)
    u_y = k.l1 * dphi1 * v1 * s1 + k.l2 * dphi2 * v2 * s2 + w3 * (k.l3 * s3 - lever_y)
    j00, j01, _, j10, j11, _ = jinv
    return j00 * u_x + j01 * u_y, j10 * u_x + j11 * u_y


def _aphi_times(t: ArmTerms, y0: float, y1: float, y2: float) -> tuple[float, float]:
    """``(Aphi y)_1, (Aphi y)_2`` for an object-space vector ``y``; the third entry of ``Aphi y`` is ``y2``."""
    return t.a00 * y0 + t.a01 * y1 + t.a02 * y2, t.a10 * y0 + t.a11 * y1 + t.a12 * y2


#: Builds a NamedTuple from a tuple of its fields without the keyword-capable constructor (faster).
_new_tuple = tuple.__new__


class ChainState(NamedTuple):
    """Result of one closed-chain evaluation (Python floats)."""

    z: tuple        # (x, y, theta)
    dz: tuple
    arms: tuple     # (ArmTerms, ArmTerms)
    M: tuple        # M00, M01, M02, M11, M12, M22
    Ab: tuple       # A^T b + g_z, N and N m


class _Lazy:
    """Non-data descriptor: computes an attribute on first access and stores it in the instance (no lock,
    unlike functools.cached_property in Python 3.11, which costs several times more per first access)."""

    def __init__(self, build, name: str) -> None:
        self.build, self.name = build, name

    def __get__(self, obj, owner=None):
        if obj is None:
            return self
        value = obj.__dict__[self.name] = self.build(obj)
        return value


class ChainTerms:
    """Everything about the closed chain at one state ``(z, dz)`` that does not depend on torque.

    The arrays are built on first access from the floats of one evaluation.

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
    state : ChainState  the floats it is built from
    """

    def __init__(self, chain: "ClosedChain", state: ChainState) -> None:
        self.chain = chain
        self.state = state

    def _per_arm(self, entries, size: int) -> np.ndarray:
        """Array (2, size) or (2, 3, 3) from ``entries(constants, arm_terms)`` (a tuple of floats) per arm."""
        k1, k2 = self.chain.arms.constants
        t1, t2 = self.state.arms
        flat = entries(k1, t1) + entries(k2, t2)
        return np.fromiter(flat, float, len(flat)).reshape((2, 3, 3) if size == 9 else (2, size))

    def _W(self) -> np.ndarray:
        return self._per_arm(lambda k, t: (1.0, 0.0, -t.lever_y, 0.0, 1.0, t.lever_x, 0.0, 0.0, 1.0), 9)

    def _J(self) -> np.ndarray:
        return self._per_arm(lambda k, t: jacobian_matrix(k, t.c1, t.s1, t.c2, t.s2, t.c3, t.s3), 9)

    def _Jinv(self) -> np.ndarray:
        return self._per_arm(lambda k, t: jacobian_inverse_matrix(t.jinv), 9)

    def _A(self) -> np.ndarray:
        # A = T^-1 Aphi; Aphi's third row is [0, 0, 1].
        return self._per_arm(lambda k, t: (t.a00, t.a01, t.a02, t.a10 - t.a00, t.a11 - t.a01, t.a12 - t.a02,
                                           -t.a10, -t.a11, 1.0 - t.a12), 9)

    def _H(self) -> np.ndarray:
        return self._per_arm(lambda k, t: mass_matrix(k, t.dyn), 9)

    def _C(self) -> np.ndarray:
        omega = self.state.dz[2]
        return self._per_arm(lambda k, t: coriolis_matrix(t.dyn, t.dphi1, t.dphi2, omega), 9)

    def _G(self) -> np.ndarray:
        return self._per_arm(lambda k, t: gravity_torques(t.dyn), 3)

    def _q(self) -> np.ndarray:
        return self._per_arm(lambda k, t: (t.q1, t.q2, t.q3), 3)

    def _dq(self) -> np.ndarray:
        omega = self.state.dz[2]
        return self._per_arm(lambda k, t: (t.dphi1, t.dphi2 - t.dphi1, omega - t.dphi2), 3)   # T^-1 phidot

    def _phi(self) -> np.ndarray:
        return self._per_arm(lambda k, t: (t.q1, t.q1 + t.q2, t.q1 + t.q2 + t.q3), 3)

    def _dphi(self) -> np.ndarray:
        omega = self.state.dz[2]
        return self._per_arm(lambda k, t: (t.dphi1, t.dphi2, omega), 3)

    def _Adz(self) -> np.ndarray:
        return self._per_arm(lambda k, t: (t.ddphi1, t.ddphi2 - t.ddphi1, -t.ddphi2), 3)

    def _b(self) -> np.ndarray:
        return self._per_arm(lambda k, t: (t.b1 + t.b2 + t.b3, t.b2 + t.b3, t.b3), 3)          # T^T bphi

    def _lever(self) -> np.ndarray:
        return self._per_arm(lambda k, t: (t.lever_x, t.lever_y), 2)

    def _z(self) -> np.ndarray:
        return np.array(self.state.z)

    def _dz(self) -> np.ndarray:
        return np.array(self.state.dz)

    def _M(self) -> np.ndarray:
        m00, m01, m02, m11, m12, m22 = self.state.M
        return np.array([[m00, m01, m02], [m01, m11, m12], [m02, m12, m22]])

    def condition(self) -> float:
        """Worst Frobenius-norm condition number ``||J_i||_F ||J_i^-1||_F`` of the two arms.

        It bounds the 2-norm condition number from above (by at most a factor 3)
        and grows as ``1 / |sin q_i2|`` near the elbow singularity.
        """
        return self.chain.condition(self.state)


# Each documented array ``X`` of ChainTerms is built by its method ``_X`` on first access.
for _name in ("z", "dz", "q", "dq", "phi", "dphi", "lever", "W", "J", "Jinv", "A", "Adz", "H", "C", "G", "b", "M"):
    setattr(ChainTerms, _name, _Lazy(getattr(ChainTerms, "_" + _name), _name))
del _name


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
        # Per arm: its constants and its grasp's r_x, r_y, cos alpha, sin alpha, alpha.
        self._arms_and_grasps = tuple(enumerate(zip(self.arms.constants, (
            (float(r[0]), float(r[1]), math.cos(alpha), math.sin(alpha), float(alpha))
            for r, alpha in zip(params.grasp_points, params.hand_angles)))))

    # ------------------------------------------------------------------ evaluation on floats
    def evaluate(self, x: float, y: float, theta: float, dx: float, dy: float, omega: float) -> ChainState:
        """All torque-independent terms at object pose ``(x, y, theta)`` and velocity ``(dx, dy, omega)``.

        Raises
        ------
        UnreachablePoseError
            If an arm cannot reach its hand pose.
        SingularPoseError
            If an arm is exactly singular (``sin q2 = 0``).
        """
        c, s = math.cos(theta), math.sin(theta)
        body = self.body
        m00, m11, m22 = body.m_o, body.m_o, body.I_o
        m01 = m02 = m12 = 0.0
        Ab0, Ab1, Ab2 = 0.0, body.weight, 0.0
        arms = []
        for a, (k, (r_x, r_y, c_alpha, s_alpha, alpha)) in self._arms_and_grasps:
            lx, ly = c * r_x - s * r_y, s * r_x + c * r_y
            c3, s3 = c * c_alpha - s * s_alpha, s * c_alpha + c * s_alpha
            try:
                c1, s1, c2, s2, cos_q2, sin_q2, q1, q2 = inverse_kinematics_arm(
                    k, x + lx, y + ly, c3, s3, theta + alpha)
            except UnreachablePoseError as error:
                raise UnreachablePoseError(f"arm {a + 1}: {error} at z = {[x, y, theta]}") from None
            if sin_q2 == 0.0:
                raise SingularPoseError(f"arm {a + 1} elbow fully stretched or folded at z = {[x, y, theta]}")
            jinv = jacobian_inverse_phi_arm(k, c1, s1, c2, s2, c3, s3, sin_q2)
            j00, j01, j02, j10, j11, j12 = jinv
            # Aphi = Jphi^-1 W_i, W_i's third column is [-(R r)_y, (R r)_x, 1].
            a02, a12 = j02 - ly * j00 + lx * j01, j12 - ly * j10 + lx * j11
            dphi1 = j00 * dx + j01 * dy + a02 * omega
            dphi2 = j10 * dx + j11 * dy + a12 * omega
            dd1, dd2 = _adot_phi_arm(k, c1, s1, c2, s2, c3, s3, lx, ly, jinv, dphi1, dphi2, omega,
                                     dphi1, dphi2, omega)
            dyn = dynamics_phi_arm(k, c1, s1, c2, s2, c3, s3, cos_q2, sin_q2)
            m12_, m13_, m23_ = dyn[:3]
            # bphi = Mphi Aphi_dot zdot + Cphi phidot + Gphi (Aphi_dot zdot's third entry is 0)
            b1, b2, b3 = _phi_torques(k, dyn, dd1, dd2, 0.0, dphi1, dphi2, omega, dphi1, dphi2, omega)
            arms.append(_new_tuple(ArmTerms, (c1, s1, c2, s2, c3, s3, cos_q2, sin_q2, q1, q2, theta + alpha - q1 - q2,
                                              lx, ly, jinv, j00, j01, a02, j10, j11, a12, dphi1, dphi2, dd1, dd2,
                                              dyn, b1, b2, b3)))
            # X = Mphi Aphi (rows 1-2 and X22), then M += Aphi^T X.
            X00, X01, X02 = k.c11 * j00 + m12_ * j10, k.c11 * j01 + m12_ * j11, k.c11 * a02 + m12_ * a12 + m13_
            X10, X11, X12 = m12_ * j00 + k.c22 * j10, m12_ * j01 + k.c22 * j11, m12_ * a02 + k.c22 * a12 + m23_
            X22 = m13_ * a02 + m23_ * a12 + k.c33
            m00 += j00 * X00 + j10 * X10
            m01 += j00 * X01 + j10 * X11
            m02 += j00 * X02 + j10 * X12
            m11 += j01 * X01 + j11 * X11
            m12 += j01 * X02 + j11 * X12
            m22 += a02 * X02 + a12 * X12 + X22
            Ab0 += j00 * b1 + j10 * b2
            Ab1 += j01 * b1 + j11 * b2
            Ab2 += a02 * b1 + a12 * b2 + b3
        return _new_tuple(ChainState, ((x, y, theta), (dx, dy, omega), tuple(arms), (m00, m01, m02, m11, m12, m22),
                                       (Ab0, Ab1, Ab2)))

    def zddot(self, state: ChainState, tau_net: list[float]) -> tuple[float, float, float]:
        """Object acceleration (3 floats) for joint torques minus disturbances ``tau_net`` (6 floats, N m).

        ``M zddot = sum_i Aphi_i^T T^-T tau_i - (A^T b + g_z)``.
        """
        r0, r1, r2 = state.Ab
        r0, r1, r2 = -r0, -r1, -r2
        for a, t in enumerate(state.arms):
            t1, t2, t3 = tau_net[3 * a], tau_net[3 * a + 1], tau_net[3 * a + 2]
            f1, f2 = t1 - t2, t2 - t3
            r0 += t.a00 * f1 + t.a10 * f2
            r1 += t.a01 * f1 + t.a11 * f2
            r2 += t.a02 * f1 + t.a12 * f2 + t3
        return _solve_spd3(*state.M, r0, r1, r2)

    def condition(self, state: ChainState) -> float:
        """Worst Frobenius-norm condition number ``||J_i||_F ||J_i^-1||_F`` of the two arms at ``state``."""
        worst = 0.0
        for k, t in zip(self.arms.constants, state.arms):
            product = condition_product(k, t.c1, t.s1, t.c2, t.s2, t.c3, t.s3, t.jinv)
            if product > worst:
                worst = product
        return math.sqrt(worst)

    # ------------------------------------------------------------------ array interface
    def configuration(self, z: np.ndarray) -> np.ndarray:
        """Joint angles (2, 3), rad, that hold the object at pose z (3,).

        Raises ``UnreachablePoseError`` if a hand pose is out of reach.
        """
        lever = self.grasp.lever_arms(float(z[2]))
        return self.arms.inverse_kinematics(self.grasp.hand_poses(np.asarray(z, dtype=float), lever))

    def terms(self, z: np.ndarray, dz: np.ndarray, q: np.ndarray | None = None) -> ChainTerms:
        """All torque-independent terms at state z (3,), dz (3,). Raises as :meth:`evaluate`.

        ``q``, the measured joint angles, is not used: the rigid grasp's follow from z (the argument is the
        point-contact model's, ``PointContactChain.terms``, whose joint angles are states of their own).
        """
        x, y, theta = np.asarray(z, dtype=float).tolist()       # Python floats; cheaper than float() per entry
        dx, dy, omega = np.asarray(dz, dtype=float).tolist()
        return ChainTerms(self, self.evaluate(x, y, theta, dx, dy, omega))

    def adot_times(self, terms: ChainTerms, y: np.ndarray) -> np.ndarray:
        """``Adot y`` (2, 3) for an object-space vector y (3,), with Wdot and Jdot at the state's velocities.

        ``qddot_r = A zddot_r + Adot zdot_r`` in the controllers; ``terms.Adz`` is ``Adot zdot``.
        """
        y0, y1, y2 = np.asarray(y, dtype=float).tolist()
        omega = terms.state.dz[2]
        out = []
        for k, t in zip(self.arms.constants, terms.state.arms):
            d1, d2 = _adot_phi_arm(k, t.c1, t.s1, t.c2, t.s2, t.c3, t.s3, t.lever_x, t.lever_y, t.jinv,
                                   t.dphi1, t.dphi2, omega, *_aphi_times(t, y0, y1, y2), y2)
            out += (d1, d2 - d1, -d2)                     # T^-1 (Aphi_dot y)
        return np.fromiter(out, float, 6).reshape(2, 3)

    # ------------------------------------------------------------------ products the controllers need
    # Each equals a product of ChainTerms arrays (tests/test_chain_products.py) without building them.
    def joint_rates(self, terms: ChainTerms, y: np.ndarray) -> np.ndarray:
        """``A y`` (2, 3) for an object-space vector y (3,): the joint rates of object velocity y.

        Equals ``terms.A @ y``; ``A zdot`` is ``terms.dq``.
        """
        y0, y1, y2 = np.asarray(y, dtype=float).tolist()
        out = []
        for t in terms.state.arms:
            p1, p2 = _aphi_times(t, y0, y1, y2)
            out += (p1, p2 - p1, y2 - p2)                 # T^-1 (Aphi y)
        return np.fromiter(out, float, 6).reshape(2, 3)

    def reference_torques(self, terms: ChainTerms, dz_r: np.ndarray, ddz_r: np.ndarray) -> np.ndarray:
        """``f = H qddot_r + C qdot_r + G`` (2, 3), N m, for object-space reference motion ``dz_r``, ``ddz_r`` (3,).

        ``qdot_r = A zdot_r`` and ``qddot_r = A zddot_r + Adot zdot_r``; H, C (at the state's velocity),
        G, A and Adot are those of ``terms``. In absolute link angles ``f = T^T (Mphi phiddot_r +
        Cphi phidot_r + Gphi)`` with ``phidot_r = Aphi zdot_r``, ``phiddot_r = Aphi zddot_r +
        Aphi_dot zdot_r``. With ``zdot_r = zdot`` and ``zddot_r = 0`` it is ``terms.b``.
        """
        v0, v1, v2 = np.asarray(dz_r, dtype=float).tolist()
        w0, w1, w2 = np.asarray(ddz_r, dtype=float).tolist()
        omega = terms.state.dz[2]
        out = []
        for k, t in zip(self.arms.constants, terms.state.arms):
            dphi1, dphi2 = t.dphi1, t.dphi2
            r1, r2 = _aphi_times(t, v0, v1, v2)           # phidot_r (third entry v2)
            d1, d2 = _adot_phi_arm(k, t.c1, t.s1, t.c2, t.s2, t.c3, t.s3, t.lever_x, t.lever_y, t.jinv,
                                   dphi1, dphi2, omega, r1, r2, v2)
            u1, u2 = _aphi_times(t, w0, w1, w2)
            # phiddot_r = (u1 + d1, u2 + d2, w2), phidot_r = (r1, r2, v2)
            f1, f2, f3 = _phi_torques(k, t.dyn, u1 + d1, u2 + d2, w2, r1, r2, v2, dphi1, dphi2, omega)
            out += (f1 + f2 + f3, f2 + f3, f3)            # T^T (...)
        return np.fromiter(out, float, 6).reshape(2, 3)

    def contact_torques(self, terms: ChainTerms, F_z: np.ndarray) -> np.ndarray:
        """``J_B^T E^+ F_z`` (2, 3), N m: joint torques that apply the least-norm contact wrenches
        ``E^+ F_z`` whose total at the object centre is ``F_z`` (3,), (N, N, N m).

        ``E E^T = sum_i W_i^T W_i = [[2, 0, -Sy], [0, 2, Sx], [-Sy, Sx, 2 + |R r_1|^2 + |R r_2|^2]]``
        (``S = R r_1 + R r_2``), ``F_i = W_i (E E^T)^-1 F_z`` and ``J_i^T F_i = T^T Jphi_i^T F_i``.
        Equals ``J^T`` (per arm) times ``grasp_pseudoinverse(grasp_matrix(terms.W)) @ F_z``.
        """
        t_1, t_2 = terms.state.arms
        m22 = 2.0 + t_1.lever_x ** 2 + t_1.lever_y ** 2 + t_2.lever_x ** 2 + t_2.lever_y ** 2
        y0, y1, y2 = _solve_spd3(2.0, 0.0, -(t_1.lever_y + t_2.lever_y), 2.0, t_1.lever_x + t_2.lever_x, m22,
                                 *np.asarray(F_z, dtype=float).tolist())
        out = []
        for k, t in zip(self.arms.constants, terms.state.arms):
            fx, fy = y0 - t.lever_y * y2, y1 + t.lever_x * y2       # F_i = W_i y (moment y2)
            u2 = k.l2 * (t.c2 * fy - t.s2 * fx)
            u3 = k.l3 * (t.c3 * fy - t.s3 * fx) + y2
            u23 = u2 + u3
            out += (k.l1 * (t.c1 * fy - t.s1 * fx) + u23, u23, u3)   # T^T Jphi^T F_i
        return np.fromiter(out, float, 6).reshape(2, 3)

    def acceleration(self, terms: ChainTerms, tau_net: np.ndarray) -> np.ndarray:
        """Object acceleration zddot (3,), (m/s^2, m/s^2, rad/s^2).

        ``tau_net`` : (2, 3), N m: joint torques minus disturbance torques, ``tau - tau_d``.
        """
        return np.array(self.zddot(terms.state, np.asarray(tau_net, dtype=float).reshape(6).tolist()))

    def wrench_floats(self, state: ChainState, zddot: tuple, tau_net: list[float]) -> list[float]:
        """Contact wrenches (6 floats: arm 1 fx, fy, m, then arm 2) on the object, N and N m.

        ``F_i = Jphi_i^-T (T^-T tau_i - bphi_i - Mphi_i Aphi_i zddot)``.
        """
        zx, zy, zt = zddot
        F = []
        for a, (k, t) in enumerate(zip(self.arms.constants, state.arms)):
            t1, t2, t3 = tau_net[3 * a], tau_net[3 * a + 1], tau_net[3 * a + 2]
            m12, m13, m23 = t.dyn[:3]
            p1 = t.a00 * zx + t.a01 * zy + t.a02 * zt     # Aphi zddot
            p2 = t.a10 * zx + t.a11 * zy + t.a12 * zt
            f1 = t1 - t2 - t.b1 - (k.c11 * p1 + m12 * p2 + m13 * zt)
            f2 = t2 - t3 - t.b2 - (m12 * p1 + k.c22 * p2 + m23 * zt)
            f3 = t3 - t.b3 - (m13 * p1 + m23 * p2 + k.c33 * zt)
            j00, j01, j02, j10, j11, j12 = t.jinv
            F += [j00 * f1 + j10 * f2, j01 * f1 + j11 * f2, j02 * f1 + j12 * f2 + f3]
        return F

    def wrenches(self, terms: ChainTerms, zddot: np.ndarray, tau_net: np.ndarray) -> np.ndarray:
        """Contact wrenches F (2, 3), (N, N, N m): arm i's wrench on the object at its contact.

        ``zddot`` (3,) from ``acceleration``; ``tau_net = tau - tau_d`` (2, 3), N m.
        """
        F = self.wrench_floats(terms.state, tuple(float(v) for v in zddot),
                               np.asarray(tau_net, dtype=float).reshape(6).tolist())
        return np.array(F).reshape(2, 3)

    def kinetic_energy(self, terms: ChainTerms) -> float:
        """Total kinetic energy ``1/2 zdot^T M zdot`` of arms and object, J."""
        return 0.5 * float(terms.dz @ terms.M @ terms.dz)


def condition_product(k: ArmConstants, c1: float, s1: float, c2: float, s2: float, c3: float, s3: float,
                      jinv: tuple) -> float:
    """``||J||_F^2 ||J^-1||_F^2`` of one arm's 3x3 Jacobian at absolute link angles (cosines and sines) with
    ``jinv`` the rows of :func:`jacobian_inverse_phi_arm`: the square of its Frobenius-norm condition number."""
    a, b, c, d, e, f, *_ = jacobian_matrix(k, c1, s1, c2, s2, c3, s3)   # last row 1, 1, 1
    g, h, i, l, m, n, o, p, r = jacobian_inverse_matrix(jinv)
    return ((a * a + b * b + c * c + d * d + e * e + f * f + 3.0)
            * (g * g + h * h + i * i + l * l + m * m + n * n + o * o + p * p + r * r))


def _solve_spd3(m00: float, m01: float, m02: float, m11: float, m12: float, m22: float,
                r0: float, r1: float, r2: float, what: str = "closed-chain mass matrix") -> tuple[float, float, float]:
    """Solve ``M x = r`` for a symmetric positive definite 3x3 M (upper triangle given) by closed-form Cholesky.

    Raises ``SingularPoseError`` if M (named ``what`` in the message) is not positive definite.
    """
    if not m00 > 0.0:
        raise SingularPoseError(f"{what} not positive definite (M00 = {m00!r})")
    l00 = math.sqrt(m00)
    l10, l20 = m01 / l00, m02 / l00
    d1 = m11 - l10 * l10
    if not d1 > 0.0:
        raise SingularPoseError(f"{what} not positive definite (pivot 2 = {d1!r})")
    l11 = math.sqrt(d1)
    l21 = (m12 - l20 * l10) / l11
    d2 = m22 - l20 * l20 - l21 * l21
    if not d2 > 0.0:
        raise SingularPoseError(f"{what} not positive definite (pivot 3 = {d2!r})")
    l22 = math.sqrt(d2)
    y0 = r0 / l00
    y1 = (r1 - l10 * y0) / l11
    y2 = (r2 - l20 * y0 - l21 * y1) / l22
    x2 = y2 / l22
    x1 = (y1 - l21 * x2) / l11
    x0 = (y0 - l10 * x1 - l20 * x2) / l00
    return x0, x1, x2


def solve_spd3(M: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Solve ``M x = r`` for a symmetric positive definite 3x3 M (3, 3) and r (3,); returns x (3,).

    Raises ``SingularPoseError`` if M is not positive definite.
    """
    (m00, m01, m02), (_, m11, m12), (_, _, m22) = np.asarray(M, dtype=float).tolist()
    return np.array(_solve_spd3(m00, m01, m02, m11, m12, m22, *np.asarray(r, dtype=float).tolist()))
