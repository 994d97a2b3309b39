"""A robust NN-FTSMC: the paper's networks and control law with an adaptation that holds where FTSMC holds.

Why the paper's law fails (measured, and predicted by ``dualarm stability``): with width 30 over
centres in [-2, 2] the RBF features hardly change along the motion, so each network acts as an
integral term of gain ``Gamma ||phi||^2 ~ Gamma N`` (2e5 for the paper's 200 x 1000) on its sliding
variable. Against ``K1 = 100`` and the chain's inertia that loop is lightly damped; a heavier plant
(less effective damping: the nominal model under-compensates ``gamma edot``), a longer control
period (one step of delay in the weights) or the large sliding variable of a reaching phase (the
weights integrate it) push it over. Three changes, each backed by the stability map's evidence
(``dualarm batch experiments/stability_map.yaml``, its summary's map table and heatmaps):

1. **Normalised gain.** ``W += -k_I h phi s^T / ||phi||^2``: each step moves the network's output
   by ``-k_I h s``, so the integral gain is ``k_I`` whatever N, the width or feature normalisation
   (for the paper's features the same law as Gamma = k_I / ||phi||^2). ``k_I = 2e4`` N m per rad/s
   per s (arm), N per m/s per s (object): the predictor puts the stability limit of the paper's
   law near 1.1e5-2.2e5 (Gamma = 110-220 at 0.8 ms, by mass factor) and the map shows 4e4 already
   breaks at mass factor 2; 1e4 leaves the improvement below 90 % at mass factor 1 (y: 87.6 % at
   0.5 ms).
2. **Update first.** The torque of step k uses the weights updated with ``s_k``: the integral loop
   loses the step of delay the paper's ordering has (at 1 ms and ``ω ~ 450 rad/s`` that delay is
   26 deg of phase). With it ``k_I = 2e4`` holds from 0.5 to 2 ms and mass factors 1-2.
3. **Gated reaching.** No adaptation while any ``|s_0,i|`` exceeds ``gate`` x ``boundary_layer_0``:
   in the reaching phase from an initial error the weights would integrate a sliding variable that
   the switching terms are driving to the layer anyway (without the gate, 2 ms, mass 2, the paper's
   offset start: a limit cycle).

Leakage (sigma-modification) and weight projection were not needed on the map: gated, normalised
integral action with a bounded gain does not drift over the 3 s runs.
"""

from __future__ import annotations

from typing import Annotated

import numpy as np
from pydantic import Field

from .base import register
from .nn_ftsmc import NNFTSMC, NetworksSettings

Positive = Annotated[float, Field(gt=0.0, allow_inf_nan=False)]
NonNegative = Annotated[float, Field(ge=0.0, allow_inf_nan=False)]


class NNFTSMCRobustSettings(NetworksSettings):
    """The networks of NN-FTSMC with a normalised, gated adaptation.

    Attributes
    ----------
    integral_gain : k_I of the arm network, N m per (rad/s) per s: ``Dhat`` moves by ``-k_I h s`` per step (2e4)
    integral_gain_0 : k_I of the object network, N (N m) per (m/s) per s, on ``s_0`` (2e4)
    gate : adaptation only while every ``|s_0,i| <= gate * boundary_layer_0`` (1)
    """

    integral_gain: NonNegative = 2e4
    integral_gain_0: NonNegative = 2e4
    gate: Positive = 1.0


@register("nn_ftsmc_robust")
class NNFTSMCRobust(NNFTSMC):
    """NN-FTSMC with normalised, update-first, reaching-gated adaptation (module docstring)."""

    Settings = NNFTSMCRobustSettings
    adaptation_gains = ("integral_gain", "integral_gain_0")
    update_first = True

    def reset(self) -> None:
        """Zero both networks' weights and the sliding variables of the previous step."""
        super().reset()
        self._s_prev = np.zeros(6)
        self._s0_prev = np.zeros(3)

    def linear_state(self, features: tuple[np.ndarray, ...]) -> np.ndarray:
        """The networks' outputs at ``features`` (9,), then ``s_{k-1}`` (6,) and ``s_0,k-1`` (3,)."""
        return np.concatenate([super().linear_state(features), self._s_prev, self._s0_prev])

    def set_linear_state(self, state: np.ndarray, features: tuple[np.ndarray, ...]) -> None:
        """Inverse of :meth:`linear_state`."""
        super().set_linear_state(state[:9], features)
        self._s_prev, self._s0_prev = state[9:15].copy(), state[15:18].copy()

    def _adapt(self, phi: np.ndarray, phi_0: np.ndarray, s: np.ndarray, s_0: np.ndarray) -> None:
        """``W += -k_I h phi (s_k + s_{k-1})^T / (2 ||phi||^2)`` for each network (trapezoidal), unless
        ``s_0`` is outside the gate."""
        st = self.settings
        s = s.reshape(6)
        s_avg, s0_avg = 0.5 * (s + self._s_prev), 0.5 * (s_0 + self._s0_prev)
        self._s_prev, self._s0_prev = s.copy(), s_0.copy()
        if float(np.max(np.abs(s_0))) > st.gate * st.boundary_layer_0:
            return
        h = self.period
        self.arm_net.adapt(phi, s_avg, -st.integral_gain * h / float(np.dot(phi, phi)))
        self.object_net.adapt(phi_0, s0_avg, -st.integral_gain_0 * h / float(np.dot(phi_0, phi_0)))
