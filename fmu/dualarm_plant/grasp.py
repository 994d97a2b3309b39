"""Rigid-grasp geometry: where the hands are, the velocity maps W_i, and the grasp matrix E.

Object pose ``z = [x, y, theta]``. Hand i holds contact point ``r_i`` (object frame)
at angle ``alpha_i`` to the object: ``p_i = [x, y] + R(theta) r_i``,
``phi_Ei = theta + alpha_i``.
"""

from __future__ import annotations

import math

import numpy as np

from .params import PlantParams


class Grasp:
    """Two rigid grasps on one planar object.

    Parameters
    ----------
    params : PlantParams
        Uses ``grasp_points`` and ``hand_angles``.
    """

    def __init__(self, params: PlantParams) -> None:
        self.points = np.array(params.grasp_points, dtype=float)   # (2, 2) m, object frame
        self.hand_angles = np.array(params.hand_angles, dtype=float)  # (2,) rad

    def lever_arms(self, theta: float) -> np.ndarray:
        """``R(theta) r_i``, shape (2, 2), m: object centre to contact, world axes."""
        c, s = math.cos(theta), math.sin(theta)
        r = self.points
        return np.stack([c * r[:, 0] - s * r[:, 1], s * r[:, 0] + c * r[:, 1]], axis=1)

    def hand_poses(self, z: np.ndarray, lever: np.ndarray) -> np.ndarray:
        """Hand poses ``p_i`` (2, 3), (m, m, rad), for object pose z (3,) and its lever arms."""
        p = np.empty((2, 3))
        p[:, :2] = z[:2] + lever
        p[:, 2] = z[2] + self.hand_angles
        return p


def point_maps(lever: np.ndarray) -> np.ndarray:
    """``W_i = [[1, 0, -(R r_i)_y], [0, 1, (R r_i)_x], [0, 0, 1]]``, shape (2, 3, 3).

    ``pdot_i = W_i zdot``. ``lever`` is ``R r_i``, shape (2, 2), m.
    """
    W = np.zeros((2, 3, 3))
    W[:, 0, 0] = W[:, 1, 1] = W[:, 2, 2] = 1.0
    W[:, 0, 2] = -lever[:, 1]
    W[:, 1, 2] = lever[:, 0]
    return W


def grasp_matrix(W: np.ndarray) -> np.ndarray:
    """``E = [W_1^T, W_2^T]``, shape (3, 6): total wrench ``F_z = E F`` at the object centre."""
    return np.concatenate([W[0].T, W[1].T], axis=1)


def grasp_pseudoinverse(E: np.ndarray) -> np.ndarray:
    """``E^+ = E^T (E E^T)^-1``, shape (6, 3): the least-norm contact wrenches for a total wrench."""
    return E.T @ np.linalg.inv(E @ E.T)


def internal_wrench(E: np.ndarray, E_pinv: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Squeeze part of the contact wrenches, ``(I - E^+ E) F``, shape (6,): in the null space of E."""
    return F - E_pinv @ (E @ F)
