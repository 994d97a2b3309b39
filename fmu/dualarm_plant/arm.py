"""Kinematics and dynamics of two planar 3R arms, evaluated for both arms at once.

Every function takes per-arm arrays stacked on a leading axis of length 2:
joint angles ``q`` have shape (2, 3) (rad), matrices (2, 3, 3).

The formulas use absolute link angles ``phi = T q`` (``phi_k = q_1 + ... + q_k``)
where a planar chain's terms are short, then map back to joint coordinates with
the constant matrix ``T``:

- mass matrix  ``H = T^T M(phi) T`` with ``M_jk = c_jk cos(phi_j - phi_k)``;
- Coriolis     ``C = T^T Cphi T`` with ``Cphi_jk = c_jk sin(phi_j - phi_k) phidot_k``,
  the Christoffel-symbol matrix (so ``Hdot - 2 C`` is skew-symmetric);
- gravity      ``G = T^T [g_j cos(phi_j)]``.

with constants, for link j of an arm (masses m, lengths l, centre-of-mass
distances lc, inertias I about the centre of mass):

- ``c_jj = m_j lc_j^2 + I_j + l_j^2 sum_{k>j} m_k``
- ``c_jk = l_j (m_k lc_k + l_k sum_{i>k} m_i)`` for ``j < k`` (symmetric)
- ``g_j = g (m_j lc_j + l_j sum_{k>j} m_k)``
"""

from __future__ import annotations

import numpy as np

from .errors import UnreachablePoseError
from .params import PlantParams

#: phi = T q for one arm: absolute link angles from relative joint angles.
T = np.tril(np.ones((3, 3)))
_T_T = np.ascontiguousarray(T.T)


def _chain_constants(masses: np.ndarray, lengths: np.ndarray, com: np.ndarray,
                     inertias: np.ndarray, gravity: float) -> tuple[np.ndarray, np.ndarray]:
    """Mass coefficients ``c`` (2, 3, 3), kg m^2, and gravity coefficients (2, 3), N m."""
    outboard = np.cumsum(masses[:, ::-1], axis=1)[:, ::-1] - masses  # sum_{k>j} m_k
    c = np.empty((2, 3, 3))
    for j in range(3):
        c[:, j, j] = masses[:, j] * com[:, j] ** 2 + inertias[:, j] + lengths[:, j] ** 2 * outboard[:, j]
        for k in range(j + 1, 3):
            c[:, j, k] = c[:, k, j] = lengths[:, j] * (masses[:, k] * com[:, k] + lengths[:, k] * outboard[:, k])
    grav = gravity * (masses * com + lengths * outboard)
    return c, grav


class PlanarArms:
    """Two planar 3R arms with fixed bases.

    Parameters
    ----------
    params : PlantParams
        Only the arm fields (links, bases, elbows) and gravity are used.
    """

    def __init__(self, params: PlantParams) -> None:
        self.lengths = np.array(params.link_lengths, dtype=float)          # (2, 3) m
        self.bases = np.array(params.bases, dtype=float)                   # (2, 2) m
        self.elbows = np.array(params.elbows, dtype=float)                 # (2,)
        self.mass_coeff, self.grav_coeff = _chain_constants(
            np.array(params.link_masses, dtype=float), self.lengths,
            np.array(params.link_com, dtype=float),
            np.array(params.link_inertias, dtype=float), params.gravity)
        l1, l2, l3 = self.lengths.T
        self._l1l2 = l1 * l2
        self._l1sq_plus_l2sq = l1**2 + l2**2

    # ------------------------------------------------------------------ kinematics
    def forward_kinematics(self, q: np.ndarray) -> np.ndarray:
        """Hand poses ``p = [x_E, y_E, phi_E]``, shape (2, 3), (m, m, rad), from q (2, 3)."""
        phi = np.cumsum(q, axis=1)
        p = np.empty((2, 3))
        p[:, 0] = self.bases[:, 0] + np.sum(self.lengths * np.cos(phi), axis=1)
        p[:, 1] = self.bases[:, 1] + np.sum(self.lengths * np.sin(phi), axis=1)
        p[:, 2] = phi[:, 2]
        return p

    def inverse_kinematics(self, p: np.ndarray) -> np.ndarray:
        """Joint angles (2, 3), rad, placing each hand at pose ``p`` (2, 3), on its elbow branch.

        Wrist point = hand point - l3 [cos phi, sin phi]; then 2R inverse kinematics
        with ``q2 = elbow * arccos(...)``.

        Raises
        ------
        UnreachablePoseError
            If a wrist point lies outside its arm's annulus of reach.
        """
        phi = p[:, 2]
        l3 = self.lengths[:, 2]
        wx = p[:, 0] - l3 * np.cos(phi) - self.bases[:, 0]
        wy = p[:, 1] - l3 * np.sin(phi) - self.bases[:, 1]
        cos_q2 = (wx * wx + wy * wy - self._l1sq_plus_l2sq) / (2.0 * self._l1l2)
        if not np.all(np.abs(cos_q2) <= 1.0):  # also catches NaN
            arm = int(np.argmax(~(np.abs(cos_q2) <= 1.0)))
            raise UnreachablePoseError(
                f"arm {arm + 1} cannot reach hand pose {p[arm].tolist()} "
                f"(wrist at distance {np.hypot(wx[arm], wy[arm]):.4g} m from its base)")
        q2 = self.elbows * np.arccos(cos_q2)
        l1, l2 = self.lengths[:, 0], self.lengths[:, 1]
        q1 = np.arctan2(wy, wx) - np.arctan2(l2 * np.sin(q2), l1 + l2 * np.cos(q2))
        return np.stack([q1, q2, phi - q1 - q2], axis=1)

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """Hand Jacobians ``J = d p / d q``, shape (2, 3, 3); rows (m, m, 1) per rad."""
        return self.jacobian_phi(np.cumsum(q, axis=1)) @ T

    def jacobian_phi(self, phi: np.ndarray) -> np.ndarray:
        """Jacobian with respect to absolute link angles, ``d p / d phi``, shape (2, 3, 3)."""
        J = np.zeros((2, 3, 3))
        J[:, 0] = -self.lengths * np.sin(phi)
        J[:, 1] = self.lengths * np.cos(phi)
        J[:, 2, 2] = 1.0
        return J

    def jacobian_inverse(self, q: np.ndarray) -> np.ndarray:
        """``J^-1``, shape (2, 3, 3), in closed form.

        With ``D = l1 l2 sin(q2)`` (the Jacobian's determinant), the absolute-angle
        Jacobian inverts as
        ``[[l2 c2, l2 s2, l2 l3 sin(phi3-phi2)], [-l1 c1, -l1 s1, -l1 l3 sin(phi3-phi1)], [0, 0, D]] / D``
        and ``J^-1 = T^-1 Jphi^-1``. Singular (division by zero) at ``sin q2 = 0``.
        """
        return self.jacobian_inverse_phi(np.cumsum(q, axis=1))

    def jacobian_inverse_phi(self, phi: np.ndarray) -> np.ndarray:
        """``J^-1`` (2, 3, 3) from absolute link angles ``phi`` (2, 3)."""
        l1, l2, l3 = self.lengths.T
        c, s = np.cos(phi), np.sin(phi)
        inv_det = 1.0 / (self._l1l2 * np.sin(phi[:, 1] - phi[:, 0]))
        row1 = np.stack([l2 * c[:, 1], l2 * s[:, 1], l2 * l3 * np.sin(phi[:, 2] - phi[:, 1])], axis=1)
        row2 = -np.stack([l1 * c[:, 0], l1 * s[:, 0], l1 * l3 * np.sin(phi[:, 2] - phi[:, 0])], axis=1)
        Jinv = np.empty((2, 3, 3))
        Jinv[:, 0] = row1 * inv_det[:, None]
        Jinv[:, 1] = (row2 - row1) * inv_det[:, None]
        Jinv[:, 2] = -row2 * inv_det[:, None]
        Jinv[:, 2, 2] += 1.0
        return Jinv

    def jacobian_dot(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """Time derivative of the Jacobian, shape (2, 3, 3), for joint rates dq (2, 3) rad/s."""
        phi, dphi = np.cumsum(q, axis=1), np.cumsum(dq, axis=1)
        Jd = np.zeros((2, 3, 3))
        Jd[:, 0] = -self.lengths * np.cos(phi) * dphi
        Jd[:, 1] = -self.lengths * np.sin(phi) * dphi
        return Jd @ T

    # -------------------------------------------------------------------- dynamics
    def dynamics(self, q: np.ndarray, dq: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Mass matrix H (2, 3, 3) kg m^2, Coriolis matrix C (2, 3, 3) kg m^2/s, gravity G (2, 3) N m.

        Each arm obeys ``H qddot + C qdot + G = tau_net``.
        """
        phi, dphi = np.cumsum(q, axis=1), np.cumsum(dq, axis=1)
        diff = phi[:, :, None] - phi[:, None, :]
        H = _T_T @ (self.mass_coeff * np.cos(diff)) @ T
        C = _T_T @ (self.mass_coeff * np.sin(diff) * dphi[:, None, :]) @ T
        G = np.cumsum((self.grav_coeff * np.cos(phi))[:, ::-1], axis=1)[:, ::-1]  # T^T g
        return H, C, G
