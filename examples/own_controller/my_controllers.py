"""A controller of your own, next to the experiment file that names it (``pid.yaml``: ``type:
my_controllers:PIDComputedTorque``).

PID computed torque in object coordinates, on the controllers' nominal model: the commanded object
acceleration

    ddz_c = ddz_d + Kd (dz_d - dz) + Kp (z_d - z) + Ki integral(z_d - z) dt

is turned into joint torques the way ``dualarm.controllers.computed_torque`` does it: the torques that move
the arms along ``(dz, ddz_c)`` plus the torques whose contact wrenches give the object the wrench
``F_z = H_z ddz_c + g_z``. Run it with ``dualarm run examples/own_controller/pid.yaml`` from any folder.
"""

from __future__ import annotations

import numpy as np
from pydantic import Field

from dualarm.controllers import Controller, ControllerSettings, Measurement, Reference
from dualarm.controllers.nominal_model import nominal_chain
from dualarm_plant import PlantParams

Gains = tuple[float, float, float]


class PIDSettings(ControllerSettings):
    """Gains on the object pose error (x, y, theta); unknown keys in the YAML are errors."""

    Kp: Gains = Field((1.0e4, 1.0e4, 1.0e4), description="1/s^2")
    Kd: Gains = Field((200.0, 200.0, 200.0), description="1/s")
    Ki: Gains = Field((1.0e5, 1.0e5, 1.0e5), description="1/s^3; 0 turns the integral off")


class PIDComputedTorque(Controller):
    """PID on the object pose error, computed torque on the nominal model."""

    Settings = PIDSettings
    signals = {"ddz_c": 3, "integral_e": 3}     # recorded per step: timeseries columns ddz_c_1..3, integral_e_1..3

    def __init__(self, settings: PIDSettings, nominal: PlantParams, period: float) -> None:
        super().__init__(settings, nominal, period)
        self.chain = nominal_chain(nominal)       # the nominal model (C kernel, or Python without a compiler)
        self.Kp, self.Kd, self.Ki = (np.array(g) for g in (settings.Kp, settings.Kd, settings.Ki))
        self.integral = np.zeros(3)

    def reset(self) -> None:
        super().reset()
        self.integral[:] = 0.0

    def step(self, t: float, meas: Measurement, ref: Reference) -> np.ndarray:
        """Joint torques (6,), N m, held over [t, t + period)."""
        e = ref.z_d - meas.z                                    # (3,) m, m, rad
        self.integral += e * self.period                        # (3,) m s, m s, rad s
        ddz_c = ref.ddz_d + self.Kd * (ref.dz_d - meas.dz) + self.Kp * e + self.Ki * self.integral
        terms = self.chain.terms(meas.z, meas.dz, meas.q)       # the model at the measured state
        tau = self.chain.reference_torques(terms, meas.dz, ddz_c)                 # (2, 3) N m
        tau += self.chain.contact_torques(terms, self.chain.body.wrench(ddz_c))   # (2, 3) N m
        self._diagnostics[:3] = ddz_c
        self._diagnostics[3:] = self.integral
        return tau.reshape(6)
