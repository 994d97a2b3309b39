"""Dynamics of the grasped object: a planar rigid body, ``H_z zddot + C_z zdot + g_z = F_z``.

``H_z = diag(m_o, m_o, I_o)``, ``C_z = 0`` (planar body, pose at its centre of mass),
``g_z = [0, m_o g, 0]``.
"""

from __future__ import annotations

import numpy as np

from .params import PlantParams


class RigidObject:
    """Mass matrix and gravity wrench of the object.

    Attributes
    ----------
    H_z : ndarray, shape (3, 3), (kg, kg, kg m^2)
    g_z : ndarray, shape (3,), (N, N, N m)
    m_o : kg, I_o : kg m^2, weight : N  ``m_o g``, as Python floats
    """

    def __init__(self, params: PlantParams) -> None:
        self.H_z = np.diag([params.object_mass, params.object_mass, params.object_inertia])
        self.g_z = np.array([0.0, params.object_mass * params.gravity, 0.0])
        self.m_o, self.I_o = float(params.object_mass), float(params.object_inertia)
        self.weight = float(params.object_mass * params.gravity)

    def wrench(self, zddot: np.ndarray) -> np.ndarray:
        """Total wrench ``F_z = H_z zddot + g_z`` (3,) that gives the object acceleration zddot (3,)."""
        return np.array(self.wrench_floats(np.asarray(zddot, dtype=float).tolist()))

    def wrench_floats(self, zddot: tuple[float, float, float]) -> tuple[float, float, float]:
        """``F_z = H_z zddot + g_z`` on Python floats: zddot (3 floats) -> (N, N, N m)."""
        return self.m_o * zddot[0], self.m_o * zddot[1] + self.weight, self.I_o * zddot[2]
