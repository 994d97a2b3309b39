"""Rigid-grasp geometry: where the hands are, the velocity maps W_i, and the grasp matrix E.

Every function takes a stack of poses too: leading axes (``...``) broadcast, so a whole
recorded run is processed in one call.

Object pose ``z = [x, y, theta]``. Hand i holds contact point ``r_i`` (object frame)
at angle ``alpha_i`` to the object: ``p_i = [x, y] + R(theta) r_i``,
``phi_Ei = theta + alpha_i``.
"""

from __future__ import annotations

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

    def lever_arms(self, theta: float | np.ndarray) -> np.ndarray:
        """``R(theta) r_i``, shape (..., 2, 2), m: object centre to contact, world axes.

        ``theta`` : object angle, rad, scalar or shape (...).
        """
        theta = np.asarray(theta, dtype=float)[..., None]
        c, s = np.cos(theta), np.sin(theta)
        r = self.points
        return np.stack([c * r[:, 0] - s * r[:, 1], s * r[:, 0] + c * r[:, 1]], axis=-1)

    def hand_poses(self, z: np.ndarray, lever: np.ndarray) -> np.ndarray:
        """Hand poses ``p_i`` (2, 3), (m, m, rad), for object pose z (3,) and its lever arms."""
        p = np.empty((2, 3))
        p[:, :2] = z[:2] + lever
        p[:, 2] = z[2] + self.hand_angles
        return p


def point_maps(lever: np.ndarray) -> np.ndarray:
    """``W_i = [[1, 0, -(R r_i)_y], [0, 1, (R r_i)_x], [0, 0, 1]]``, shape (..., 2, 3, 3).

    ``pdot_i = W_i zdot``. ``lever`` is ``R r_i``, shape (..., 2, 2), m.
    """
    W = np.zeros(lever.shape[:-1] + (3, 3))
    W[..., 0, 0] = W[..., 1, 1] = W[..., 2, 2] = 1.0
    W[..., 0, 2] = -lever[..., 1]
    W[..., 1, 2] = lever[..., 0]
    return W


def grasp_matrix(W: np.ndarray) -> np.ndarray:
    """``E = [W_1^T, W_2^T]``, shape (..., 3, 6): total wrench ``F_z = E F`` at the object centre.

    ``W`` : point maps, shape (..., 2, 3, 3).
    """
    return np.concatenate([np.swapaxes(W[..., 0, :, :], -1, -2), np.swapaxes(W[..., 1, :, :], -1, -2)], axis=-1)


def grasp_pseudoinverse(E: np.ndarray) -> np.ndarray:
    """``E^+ = E^T (E E^T)^-1``, shape (..., 6, 3): the least-norm contact wrenches for a total wrench."""
    E_T = np.swapaxes(E, -1, -2)
    return E_T @ np.linalg.inv(E @ E_T)


def internal_wrench(E: np.ndarray, E_pinv: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Squeeze part of the contact wrenches, ``(I - E^+ E) F``, shape (..., 6): in the null space of E.

    ``E`` (..., 3, 6), ``E_pinv`` (..., 6, 3), ``F`` (..., 6) contact wrenches (N, N, N m per arm).
    """
    return F - (E_pinv @ (E @ F[..., None]))[..., 0]
