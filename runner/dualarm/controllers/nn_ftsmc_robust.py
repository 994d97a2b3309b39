"""A robust NN-FTSMC: the paper's networks and control law with an adaptation that holds where FTSMC holds.

What it is: with the paper's RBF settings (width 30 over centres in [-2, 2]) the features hardly
change along the motion (< 0.8 % per feature along the paper's path), so each network is in effect an
integral term on its sliding variable. This variant makes that integral term well-behaved; at these
settings it is ``ftsmc_integral`` (FTSMC plus gated, trapezoidal integral action of gain ``k_I``) up to
the features' small motion (``dualarm.network_analysis`` measures it; the held-out table in the README
compares the two).

Why the paper's law fails (measured, and predicted by ``dualarm stability``): the integral gain is
``Gamma ||phi||^2 ~ Gamma N`` (2e5 for the paper's 200 x 1000). Against ``K1 = 100`` and the chain's
inertia that loop is lightly damped; a heavier plant (less effective damping: the nominal model
under-compensates ``gamma edot``), a longer control period (one step of delay in the weights) or the
large sliding variable of a reaching phase (the weights integrate it) push it over. Three changes,
chosen on the stability map (``dualarm batch experiments/stability_map.yaml``: its conditions are the
tuning set; the README states the variant's figures on held-out conditions only):

1. **Normalised gain.** ``W += -k_I h phi u^T / ||phi||^2``: each step moves the network's output
   by ``-k_I h u``, so the integral gain is ``k_I`` whatever N, the width or feature normalisation
   (for the paper's features the same law as Gamma = k_I / ||phi||^2). ``k_I = 2e4`` N m per rad/s
   per s (arm), N per m/s per s (object): the predictor puts the stability limit of the paper's
   law near 1.1e5-2.2e5 (Gamma = 110-220 at 0.8 ms, by mass factor) and the map shows 4e4 already
   breaks at mass factor 2; 1e4 leaves the improvement below 90 % at mass factor 1 (y: 87.6 % at
   0.5 ms).
2. **Trapezoidal, update first** (:mod:`.integral_action`). The torque of step k uses the weights
   updated with ``(s_k + s_{k-1}) / 2``: the integral loop loses the step of delay the paper's ordering
   has (at 1 ms and ``ω ~ 450 rad/s`` that delay is 26 deg of phase). With it ``k_I = 2e4`` holds from
   0.5 to 2 ms and mass factors 1-2.
3. **Gated reaching.** No adaptation while any ``|s_0,i|`` exceeds ``gate`` x ``boundary_layer_0``:
   in the reaching phase from an initial error the weights would integrate a sliding variable that
   the switching terms are driving to the layer anyway (without the gate, 2 ms, mass 2, the paper's
   offset start: a limit cycle). ``gate = 0.5``: with 1.0 the adaptation starting at the layer's edge
   left the whole-run RMSE of 9 of the map's 32 offset cells where FTSMC holds up to 0.55 % above
   FTSMC's (theta, 2 ms, mass 2); with 0.5 (and with 0.2) it is at or below FTSMC's on every axis of
   every such cell (least whole-run improvement +0.002 %), the windows' improvements unchanged.

Leakage (sigma-modification) and weight projection were not needed on the map: gated, normalised
integral action with a bounded gain does not drift over the 3 s runs.
"""

from __future__ import annotations

from typing import Annotated

import numpy as np
from pydantic import Field

from .base import register
from .integral_action import SlidingIntegrand
from .nn_ftsmc import NNFTSMC, NetworksSettings

Positive = Annotated[float, Field(gt=0.0, allow_inf_nan=False)]
NonNegative = Annotated[float, Field(ge=0.0, allow_inf_nan=False)]


class NNFTSMCRobustSettings(NetworksSettings):
    """The networks of NN-FTSMC with a normalised, gated adaptation.

    Attributes
    ----------
    integral_gain : k_I of the arm network, N m per (rad/s) per s: ``Dhat`` moves by ``-k_I h u`` per step (2e4)
    integral_gain_0 : k_I of the object network, N (N m) per (m/s) per s, on ``s_0`` (2e4)
    gate : adaptation only while every ``|s_0,i| <= gate * boundary_layer_0`` (0.5)
    """

    integral_gain: NonNegative = 2e4
    integral_gain_0: NonNegative = 2e4
    gate: Positive = 0.5


@register("nn_ftsmc_robust")
class NNFTSMCRobust(NNFTSMC):
    """NN-FTSMC with normalised, trapezoidal (update-first), reaching-gated adaptation (module docstring)."""

    Settings = NNFTSMCRobustSettings
    adaptation_gains = ("integral_gain", "integral_gain_0")
    normalised_gain = True

    def _integrand(self, settings: NNFTSMCRobustSettings) -> SlidingIntegrand:
        """Trapezoidal (update first), gated at ``gate * boundary_layer_0``."""
        return SlidingIntegrand("trapezoidal", settings.gate * settings.boundary_layer_0)

    def _adaptation_gains(self, settings: NNFTSMCRobustSettings) -> tuple[float, float]:
        """``W += -k_I h phi u^T / ||phi||^2`` for each network: the gains before the division by ``||phi||^2``."""
        return -settings.integral_gain * self.period, -settings.integral_gain_0 * self.period

    def integral_gains(self, features: tuple[np.ndarray, np.ndarray]) -> tuple[float, float]:
        """``(k_I, k_I0)``: the normalised law moves the output at the current features by ``-k_I h u``."""
        return self.settings.integral_gain, self.settings.integral_gain_0
