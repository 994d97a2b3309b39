"""Computed-torque PD baseline in object coordinates, on the same nominal model as FTSMC.

Commanded acceleration ``zddot_c = zddot_d + K_d edot_p + K_p e_p``; with the nominal chain
``M_0 = A^T H_0 A + H_z0``, the torque

``tau = H_0 A zddot_c + b_0 + J_B^T E^+ (H_z0 zddot_c + g_z0)``,  ``b_0 = H_0 Adot zdot + C_0 qdot + G_0``

gives ``M_0 zddot = M_0 zddot_c`` on the nominal plant (Lemma 1: ``A^T J_B^T E^+ = I``),
so the error obeys ``eddot + K_d edot + K_p e = 0`` when the model is exact.
"""

from __future__ import annotations

import numpy as np

from dualarm_plant import ClosedChain, PlantParams, grasp_matrix
from dualarm_plant.closed_chain import solve_spd3

from .base import Controller, ControllerSettings, Measurement, Reference, register
from .ftsmc import Vec3


class ComputedTorqueSettings(ControllerSettings):
    """PD gains on the object pose error.

    Attributes
    ----------
    Kp : (3,)  1/s^2 (10^4: natural frequency 100 rad/s)
    Kd : (3,)  1/s (200: critically damped)
    """

    Kp: Vec3 = (1.0e4,) * 3
    Kd: Vec3 = (200.0,) * 3


@register("computed_torque")
class ComputedTorque(Controller):
    """Computed torque with PD feedback on the nominal model."""

    Settings = ComputedTorqueSettings
    signals = {"ddz_c": 3, "Fz_d": 3}

    def __init__(self, settings: ComputedTorqueSettings, nominal: PlantParams, period: float) -> None:
        super().__init__(settings, nominal, period)
        self.chain = ClosedChain(nominal)
        self._Kp = np.array(settings.Kp)
        self._Kd = np.array(settings.Kd)

    def step(self, t: float, meas: Measurement, ref: Reference) -> np.ndarray:
        """Joint torques tau (6,), N m."""
        terms = self.chain.terms(meas.z, meas.dz)
        ddz_c = ref.ddz_d + self._Kd * (ref.dz_d - meas.dz) + self._Kp * (ref.z_d - meas.z)
        body = self.chain.body
        Fz_d = body.H_z.diagonal() * ddz_c + body.g_z
        E = grasp_matrix(terms.W)
        F_d = E.T @ solve_spd3(E @ E.T, Fz_d)
        JtF = (terms.J.transpose(0, 2, 1) @ F_d.reshape(2, 3, 1))[:, :, 0]
        tau = (terms.H @ (terms.A @ ddz_c)[:, :, None])[:, :, 0] + terms.b + JtF
        self._diagnostics[:3] = ddz_c
        self._diagnostics[3:] = Fz_d
        return tau.reshape(6)
