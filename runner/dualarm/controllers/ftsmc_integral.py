"""FTSMC plus integral action on the sliding variables (``ftsmc_integral``): the baseline that tells
integral action apart from what the NN-FTSMC networks learn.

The paper's control law (eq. 21) with the network terms replaced by integrals:

- ``Dhat = -k_I int s dt`` (6,), N m, in place of the arm network's ``W^T phi(xbar)``;
- ``F_z^d = H_z0 zddot_r + g_z0 - k_I0 int s_0 dt`` (3,), in place of the object network on top of
  the nominal model;

discretised and gated as :mod:`.integral_action` states. With RBF features that do not move along
the motion (the paper's width 30 over centres in [-2, 2]: < 0.8 % per feature along the paper's path)
each network *is* this term with ``k_I = Gamma ||phi||^2``; with the normalised law of
``nn_ftsmc_robust`` it is this term with ``k_I = integral_gain``. So ``ftsmc_integral`` at the matched
gains is the networks with their state dependence taken away (``dualarm.network_analysis`` prints the
matched gains of a file's networks).
"""

from __future__ import annotations

from typing import Annotated

import numpy as np
from pydantic import Field

from dualarm_plant import PlantParams

from .base import Measurement, Reference, register
from .ftsmc import FTSMC, FTSMCSettings
from .integral_action import Discretisation, SlidingIntegrand

NonNegative = Annotated[float, Field(ge=0.0, allow_inf_nan=False)]
Positive = Annotated[float, Field(gt=0.0, allow_inf_nan=False)]


class FTSMCIntegralSettings(FTSMCSettings):
    """FTSMC gains plus the integral terms'.

    Attributes
    ----------
    integral_gain : k_I on ``s``, N m per (rad/s) per s (2e4: nn_ftsmc_robust's)
    integral_gain_0 : k_I0 on ``s_0``, N (N m) per (m/s) per s (2e4)
    discretisation : "trapezoidal" (nn_ftsmc_robust's, default) | "forward_euler" (the paper's NN-FTSMC's)
    gate : integrate only while every ``|s_0,i| <= gate * boundary_layer_0``; null: always (0.5, nn_ftsmc_robust's)
    """

    integral_gain: NonNegative = 2e4
    integral_gain_0: NonNegative = 2e4
    discretisation: Discretisation = "trapezoidal"
    gate: Positive | None = 0.5


@register("ftsmc_integral")
class FTSMCIntegral(FTSMC):
    """FTSMC plus integral action on ``s`` and ``s_0`` (module docstring)."""

    Settings = FTSMCIntegralSettings
    signals = {"s": 6, "s_0": 3, "Dhat": 6, "Fz_d": 3}
    #: Settings scaled together by the stability predictor's gain search (``dualarm.stability``).
    adaptation_gains: tuple[str, ...] = ("integral_gain", "integral_gain_0")

    def __init__(self, settings: FTSMCIntegralSettings, nominal: PlantParams, period: float) -> None:
        super().__init__(settings, nominal, period)
        gate = None if settings.gate is None else settings.gate * settings.boundary_layer_0
        self.integrand = SlidingIntegrand(settings.discretisation, gate)
        self._rate = -settings.integral_gain * self.period       # I += rate * u
        self._rate_0 = -settings.integral_gain_0 * self.period
        self.integral = np.zeros(6)      # int s dt scaled: the arm term Dhat, N m
        self.integral_0 = np.zeros(3)    # the object term, N (N m)

    def reset(self) -> None:
        """Zero the integrals and the integrand's memory."""
        super().reset()
        self.integral[:] = 0.0
        self.integral_0[:] = 0.0
        self.integrand.reset()

    def _estimates(self, meas: Measurement, ref: Reference, e: list[float], de: list[float], dz_r: list[float],
                   ddz_r: list[float], s: np.ndarray, s_0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``Dhat`` (2, 3) = the integral on ``s``, ``F_z^d`` (3,) = nominal object model + the integral on ``s_0``."""
        if self.integrand.update_first:
            self._integrate(s, s_0)
        Dhat, I_0 = self.integral.reshape(2, 3).copy(), self.integral_0.copy()
        if not self.integrand.update_first:
            self._integrate(s, s_0)
        return Dhat, I_0 + super()._estimates(meas, ref, e, de, dz_r, ddz_r, s, s_0)[1]

    def _integrate(self, s: np.ndarray, s_0: np.ndarray) -> None:
        u = self.integrand(s.reshape(6), s_0)
        if u is not None:
            self.integral += self._rate * u[0]
            self.integral_0 += self._rate_0 * u[1]

    # The stability predictor's linear model (``dualarm.stability``): the integrals and the integrand's memory.
    def network_features(self, meas: Measurement, ref: Reference) -> tuple:
        """No features: the state is the integrals themselves."""
        return ()

    def linear_state(self, features: tuple = ()) -> np.ndarray:
        """``[int s, int s_0]`` (9,), then the trapezoid's previous samples (9,) if trapezoidal."""
        return np.concatenate([self.integral, self.integral_0, self.integrand.linear_state()])

    def set_linear_state(self, state: np.ndarray, features: tuple = ()) -> None:
        """Inverse of :meth:`linear_state`."""
        self.integral, self.integral_0 = state[:6].copy(), state[6:9].copy()
        self.integrand.set_linear_state(state[9:])

    def _record(self, s: np.ndarray, s_0: np.ndarray, Dhat: np.ndarray, Fz_d: np.ndarray) -> None:
        d = self._diagnostics
        d[0:6] = s.reshape(6)
        d[6:9] = s_0
        d[9:15] = Dhat.reshape(6)
        d[15:18] = Fz_d
