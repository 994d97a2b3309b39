"""Computed-torque PD baseline in object coordinates, on the same nominal model as FTSMC.

Commanded acceleration ``zddot_c = zddot_d + K_d edot_p + K_p e_p``; with the nominal chain
``M_0 = A^T H_0 A + H_z0``, the torque

``tau = H_0 A zddot_c + b_0 + J_B^T E^+ (H_z0 zddot_c + g_z0)``,  ``b_0 = H_0 Adot zdot + C_0 qdot + G_0``

gives ``M_0 zddot = M_0 zddot_c`` on the nominal plant (Lemma 1: ``A^T J_B^T E^+ = I``),
so the error obeys ``eddot + K_d edot + K_p e = 0`` when the model is exact.
"""

from __future__ import annotations

import numpy as np

from dualarm_plant import PlantParams

from .base import Controller, ControllerSettings, Measurement, Reference, register
from .ftsmc import Vec3
from .nominal_model import nominal_chain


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
        self.chain = nominal_chain(nominal)
        self._Kp = np.array(settings.Kp)
        self._Kd = np.array(settings.Kd)

    def step(self, t: float, meas: Measurement, ref: Reference) -> np.ndarray:
        """Joint torques tau (6,), N m."""
        chain = self.chain
        terms = chain.terms(meas.z, meas.dz, meas.q)
        ddz_c = ref.ddz_d + self._Kd * (ref.dz_d - meas.dz) + self._Kp * (ref.z_d - meas.z)
        Fz_d = chain.body.wrench(ddz_c)
        # H A zddot_c + b = H (A zddot_c + Adot zdot) + C qdot + G: the reference torques of (zdot, zddot_c)
        tau = chain.reference_torques(terms, meas.dz, ddz_c)
        tau += chain.contact_torques(terms, Fz_d)
        self._diagnostics[:3] = ddz_c
        self._diagnostics[3:] = Fz_d
        return tau.reshape(6)
