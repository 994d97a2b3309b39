"""Kinematics and dynamics of two planar 3R arms.

The formulas use absolute link angles ``phi = T q`` (``phi_k = q_1 + ... + q_k``),
where a planar chain's terms are short, and map to joint coordinates with the
constant matrix ``T`` (lower triangular ones):

- Jacobian     ``J = Jphi T`` with columns ``Jphi[:, k] = [-l_k sin phi_k, l_k cos phi_k, delta_k3]``;
- mass matrix  ``H = T^T Mphi T`` with ``Mphi_jk = c_jk cos(phi_j - phi_k)``;
- Coriolis     ``C = T^T Cphi T`` with ``Cphi_jk = kappa_jk phidot_k``, ``kappa_jk = c_jk sin(phi_j - phi_k)``,
  the Christoffel-symbol matrix (so ``Hdot - 2 C`` is skew-symmetric);
- gravity      ``G = T^T Gphi`` with ``Gphi_j = g_j cos(phi_j)``.

with constants, for link j of an arm (masses m, lengths l, centre-of-mass
distances lc, inertias I about the centre of mass):

- ``c_jj = m_j lc_j^2 + I_j + l_j^2 sum_{k>j} m_k``
- ``c_jk = l_j (m_k lc_k + l_k sum_{i>k} m_i)`` for ``j < k`` (symmetric)
- ``g_j = g (m_j lc_j + l_j sum_{k>j} m_k)``

The per-arm functions (``*_arm``) work on Python floats: they are the one
implementation, used by the closed chain's hot path and, through
:class:`PlanarArms`, by every array-valued caller. Per-arm arrays are stacked on
a leading axis of length 2: joint angles ``q`` (2, 3) rad, matrices (2, 3, 3).
"""

from __future__ import annotations

import math

import numpy as np

from .errors import UnreachablePoseError
from .params import PlantParams

#: phi = T q for one arm: absolute link angles from relative joint angles.
T = np.tril(np.ones((3, 3)))


class ArmConstants:
    """Constants of one arm, as Python floats.

    Attributes
    ----------
    l1, l2, l3 : m  link lengths
    base_x, base_y : m  first joint
    elbow : +1 or -1  sign of q2 on the inverse-kinematics branch
    c11, c12, c13, c22, c23, c33 : kg m^2  mass coefficients ``c_jk``
    g1, g2, g3 : N m  gravity coefficients ``g_j``
    """

    __slots__ = ("l1", "l2", "l3", "base_x", "base_y", "elbow", "c11", "c12", "c13", "c22", "c23", "c33",
                 "g1", "g2", "g3", "_two_l1l2", "_l1sq_plus_l2sq")

    def __init__(self, params: PlantParams, arm: int) -> None:
        l = [float(v) for v in params.link_lengths[arm]]
        m = [float(v) for v in params.link_masses[arm]]
        lc = [float(v) for v in params.link_com[arm]]
        inertia = [float(v) for v in params.link_inertias[arm]]
        outboard = [m[1] + m[2], m[2], 0.0]                          # sum_{k>j} m_k
        c = [[0.0] * 3 for _ in range(3)]
        for j in range(3):
            c[j][j] = m[j] * lc[j] ** 2 + inertia[j] + l[j] ** 2 * outboard[j]
            for k in range(j + 1, 3):
                c[j][k] = l[j] * (m[k] * lc[k] + l[k] * outboard[k])
        grav = [params.gravity * (m[j] * lc[j] + l[j] * outboard[j]) for j in range(3)]
        self.l1, self.l2, self.l3 = l
        self.base_x, self.base_y = (float(v) for v in params.bases[arm])
        self.elbow = float(params.elbows[arm])
        self.c11, self.c12, self.c13 = c[0]
        self.c22, self.c23, self.c33 = c[1][1], c[1][2], c[2][2]
        self.g1, self.g2, self.g3 = grav
        self._two_l1l2 = 2.0 * l[0] * l[1]
        self._l1sq_plus_l2sq = l[0] ** 2 + l[1] ** 2


def inverse_kinematics_arm(k: ArmConstants, x_E: float, y_E: float, c3: float, s3: float,
                           phi3: float) -> tuple[float, float, float, float, float, float, float, float]:
    """Place one hand at ``(x_E, y_E)`` with angle ``phi3`` (``c3, s3`` its cosine and sine) on the elbow branch.

    Wrist point ``w`` = hand point - l3 [c3, s3] - base; ``cos q2 = (|w|^2 - l1^2 - l2^2) / (2 l1 l2)``,
    ``sin q2 = elbow sqrt(1 - cos^2 q2)``; link 1 points along w turned by
    ``-beta = -atan2(l2 sin q2, l1 + l2 cos q2)``, link 2 along link 1 turned by q2.

    Returns
    -------
    c1, s1, c2, s2 : cosines and sines of phi1, phi2
    cos_q2, sin_q2 : of the elbow angle (``sin q2 = sin(phi2 - phi1)``, the Jacobian's determinant / (l1 l2))
    q1, q2 : rad  (``q3 = phi3 - q1 - q2``)

    Raises
    ------
    UnreachablePoseError
        If the wrist point lies outside the annulus of reach (also for NaN input).
    """
    wx = x_E - k.l3 * c3 - k.base_x
    wy = y_E - k.l3 * s3 - k.base_y
    w2 = wx * wx + wy * wy
    cos_q2 = (w2 - k._l1sq_plus_l2sq) / k._two_l1l2
    if not -1.0 <= cos_q2 <= 1.0:
        raise UnreachablePoseError(f"hand pose [{x_E!r}, {y_E!r}, {phi3!r}] out of reach "
                                   f"(wrist at distance {math.sqrt(w2):.4g} m from the base)")
    sin_q2 = k.elbow * math.sqrt(1.0 - cos_q2 * cos_q2)
    k1 = k.l1 + k.l2 * cos_q2                     # w = |w| [cos(phi1 + beta), sin(phi1 + beta)], |w|^2 = k1^2 + k2^2
    k2 = k.l2 * sin_q2
    c1 = (wx * k1 + wy * k2) / w2
    s1 = (wy * k1 - wx * k2) / w2
    c2 = c1 * cos_q2 - s1 * sin_q2
    s2 = s1 * cos_q2 + c1 * sin_q2
    q1 = math.atan2(wy, wx) - math.atan2(k2, k1)
    q2 = k.elbow * math.acos(cos_q2)
    return c1, s1, c2, s2, cos_q2, sin_q2, q1, q2


def jacobian_inverse_phi_arm(k: ArmConstants, c1: float, s1: float, c2: float, s2: float, c3: float, s3: float,
                             sin_q2: float) -> tuple[float, float, float, float, float, float]:
    """First two rows of ``Jphi^-1`` (``phidot = Jphi^-1 pdot``); its third row is ``[0, 0, 1]``.

    ``l1 phidot1 [-s1, c1] + l2 phidot2 [-s2, c2] = v - l3 omega [-s3, c3]``, solved with
    ``det = l1 l2 sin(phi2 - phi1) = l1 l2 sin q2`` (division by zero at the elbow singularity).

    Returns ``j00, j01, j02, j10, j11, j12`` (rad/m for the first two columns, 1 for the third).
    """
    d1 = 1.0 / (k.l1 * sin_q2)
    d2 = -1.0 / (k.l2 * sin_q2)
    j00, j01 = c2 * d1, s2 * d1
    j10, j11 = c1 * d2, s1 * d2
    return j00, j01, k.l3 * (j00 * s3 - j01 * c3), j10, j11, k.l3 * (j10 * s3 - j11 * c3)


def dynamics_phi_arm(k: ArmConstants, c1: float, s1: float, c2: float, s2: float, c3: float, s3: float,
                     cos_q2: float, sin_q2: float) -> tuple[float, float, float, float, float, float,
                                                            float, float, float]:
    """Configuration-dependent dynamics terms of one arm in absolute link angles.

    Returns
    -------
    m12, m13, m23 : kg m^2  off-diagonal ``Mphi_jk = c_jk cos(phi_j - phi_k)`` (the diagonal is ``c_jj``)
    kappa12, kappa13, kappa23 : kg m^2  ``kappa_jk = c_jk sin(phi_j - phi_k)`` (``kappa_kj = -kappa_jk``)
    G1, G2, G3 : N m  ``Gphi_j = g_j cos(phi_j)``
    """
    return (k.c12 * cos_q2, k.c13 * (c1 * c3 + s1 * s3), k.c23 * (c2 * c3 + s2 * s3),
            -k.c12 * sin_q2, k.c13 * (s1 * c3 - c1 * s3), k.c23 * (s2 * c3 - c2 * s3),
            k.g1 * c1, k.g2 * c2, k.g3 * c3)


def jacobian_matrix(k: ArmConstants, c1: float, s1: float, c2: float, s2: float, c3: float,
                    s3: float) -> tuple[float, ...]:
    """Joint-space Jacobian ``J = Jphi T``, 9 floats row by row."""
    x3, y3 = -k.l3 * s3, k.l3 * c3
    x2, y2 = x3 - k.l2 * s2, y3 + k.l2 * c2
    return x2 - k.l1 * s1, x2, x3, y2 + k.l1 * c1, y2, y3, 1.0, 1.0, 1.0


def jacobian_inverse_matrix(jinv_phi: tuple[float, ...]) -> tuple[float, ...]:
    """Joint-space ``J^-1 = T^-1 Jphi^-1``, 9 floats row by row, from :func:`jacobian_inverse_phi_arm`'s rows."""
    j00, j01, j02, j10, j11, j12 = jinv_phi
    return j00, j01, j02, j10 - j00, j11 - j01, j12 - j02, -j10, -j11, 1.0 - j12


def t_congruence(X: tuple[float, ...]) -> tuple[float, ...]:
    """``T^T X T`` for a 3x3 matrix X given as 9 floats row by row: entry (j, k) is ``sum_{a >= j, b >= k} X_ab``."""
    x00, x01, x02, x10, x11, x12, x20, x21, x22 = X
    u10, u11, u12 = x10 + x20, x11 + x21, x12 + x22          # sum over rows a >= 1
    u00, u01, u02 = x00 + u10, x01 + u11, x02 + u12          # a >= 0
    s01, s11, s21 = u01 + u02, u11 + u12, x21 + x22
    return u00 + s01, s01, u02, u10 + s11, s11, u12, x20 + s21, s21, x22


def mass_matrix(k: ArmConstants, dyn: tuple[float, ...]) -> tuple[float, ...]:
    """Joint-space ``H = T^T Mphi T`` (9 floats, row by row) from :func:`dynamics_phi_arm`."""
    m12, m13, m23 = dyn[:3]
    return t_congruence((k.c11, m12, m13, m12, k.c22, m23, m13, m23, k.c33))


def coriolis_matrix(dyn: tuple[float, ...], dphi1: float, dphi2: float, dphi3: float) -> tuple[float, ...]:
    """Joint-space ``C = T^T Cphi T``, ``Cphi_jk = kappa_jk phidot_k`` (9 floats, row by row)."""
    k12, k13, k23 = dyn[3:6]
    return t_congruence((0.0, k12 * dphi2, k13 * dphi3, -k12 * dphi1, 0.0, k23 * dphi3,
                         -k13 * dphi1, -k23 * dphi2, 0.0))


def gravity_torques(dyn: tuple[float, ...]) -> tuple[float, float, float]:
    """Joint-space ``G = T^T Gphi`` (3 floats, N m) from :func:`dynamics_phi_arm`."""
    G1, G2, G3 = dyn[6:]
    return G1 + G2 + G3, G2 + G3, G3


class PlanarArms:
    """Two planar 3R arms with fixed bases; array-valued kinematics and dynamics.

    Parameters
    ----------
    params : PlantParams
        Only the arm fields (links, bases, elbows) and gravity are used.

    Attributes
    ----------
    constants : (ArmConstants, ArmConstants)
    lengths : (2, 3), m
    bases : (2, 2), m
    elbows : (2,)
    """

    def __init__(self, params: PlantParams) -> None:
        self.constants = (ArmConstants(params, 0), ArmConstants(params, 1))
        self.lengths = np.array(params.link_lengths, dtype=float)
        self.bases = np.array(params.bases, dtype=float)
        self.elbows = np.array(params.elbows, dtype=float)

    @staticmethod
    def _links(q: np.ndarray) -> tuple[np.ndarray, list[list[float]]]:
        """phi (2, 3) and, per arm, ``[c1, s1, c2, s2, c3, s3]``."""
        phi = np.cumsum(np.asarray(q, dtype=float), axis=1)
        c, s = np.cos(phi).tolist(), np.sin(phi).tolist()
        return phi, [[c[a][0], s[a][0], c[a][1], s[a][1], c[a][2], s[a][2]] for a in range(2)]

    def forward_kinematics(self, q: np.ndarray) -> np.ndarray:
        """Hand poses ``p = [x_E, y_E, phi_E]``, shape (2, 3), (m, m, rad), from q (2, 3)."""
        phi = np.cumsum(q, axis=1)
        p = np.empty((2, 3))
        p[:, 0] = self.bases[:, 0] + np.sum(self.lengths * np.cos(phi), axis=1)
        p[:, 1] = self.bases[:, 1] + np.sum(self.lengths * np.sin(phi), axis=1)
        p[:, 2] = phi[:, 2]
        return p

    def inverse_kinematics(self, p: np.ndarray) -> np.ndarray:
        """Joint angles (2, 3), rad, placing each hand at pose ``p`` (2, 3) on its elbow branch.

        Raises
        ------
        UnreachablePoseError
            If a wrist point lies outside its arm's annulus of reach.
        """
        q = np.empty((2, 3))
        for a, (x_E, y_E, phi3) in enumerate(np.asarray(p, dtype=float).tolist()):
            try:
                *_, q1, q2 = inverse_kinematics_arm(self.constants[a], x_E, y_E, math.cos(phi3),
                                                    math.sin(phi3), phi3)
            except UnreachablePoseError as error:
                raise UnreachablePoseError(f"arm {a + 1}: {error}") from None
            q[a] = q1, q2, phi3 - q1 - q2
        return q

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """Hand Jacobians ``J = d p / d q``, shape (2, 3, 3); rows (m, m, 1) per rad."""
        _, links = self._links(q)
        return np.array([jacobian_matrix(k, *l) for k, l in zip(self.constants, links)]).reshape(2, 3, 3)

    def jacobian_inverse(self, q: np.ndarray) -> np.ndarray:
        """``J^-1``, shape (2, 3, 3), in closed form (singular at ``sin q2 = 0``)."""
        _, links = self._links(q)
        q2 = np.asarray(q, dtype=float)[:, 1].tolist()
        return np.array([jacobian_inverse_matrix(jacobian_inverse_phi_arm(k, *l, math.sin(s)))
                         for k, l, s in zip(self.constants, links, q2)]).reshape(2, 3, 3)

    def jacobian_dot(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """Time derivative of the Jacobian, shape (2, 3, 3), for joint rates dq (2, 3) rad/s."""
        phi, dphi = np.cumsum(q, axis=1), np.cumsum(dq, axis=1)
        Jd = np.zeros((2, 3, 3))
        Jd[:, 0] = -self.lengths * np.cos(phi) * dphi
        Jd[:, 1] = -self.lengths * np.sin(phi) * dphi
        return Jd @ T

    def dynamics(self, q: np.ndarray, dq: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Mass matrix H (2, 3, 3) kg m^2, Coriolis matrix C (2, 3, 3) kg m^2/s, gravity G (2, 3) N m.

        Each arm obeys ``H qddot + C qdot + G = tau_net``.
        """
        _, links = self._links(q)
        q = np.asarray(q, dtype=float)
        dphi = np.cumsum(np.asarray(dq, dtype=float), axis=1).tolist()
        H, C, G = np.empty((2, 3, 3)), np.empty((2, 3, 3)), np.empty((2, 3))
        for a, (k, l) in enumerate(zip(self.constants, links)):
            dyn = dynamics_phi_arm(k, *l, math.cos(q[a, 1]), math.sin(q[a, 1]))
            H[a] = np.reshape(mass_matrix(k, dyn), (3, 3))
            C[a] = np.reshape(coriolis_matrix(dyn, *dphi[a]), (3, 3))
            G[a] = gravity_torques(dyn)
        return H, C, G
