"""Integral action on the sliding variables: what is integrated at each control step, and when.

Shared by ``ftsmc_integral`` (an explicit integral term) and the adaptation laws of the NN-FTSMC
networks (an integral term in weight space: with features that do not move, ``W^T phi`` integrates
``-Gamma ||phi||^2 s``). The integrands are the sliding variables ``s`` (6,) and ``s_0`` (3,); two
discretisations of ``I(t) = int u dt`` on the control grid ``t_k = k h``:

- ``forward_euler``: the term used at step k integrates ``u_0 .. u_{k-1}`` (``I_k = I_{k-1} + h u_{k-1}``):
  the state is updated after the torque is computed (the paper's NN-FTSMC, weights updated after use).
- ``trapezoidal``: the term used at step k integrates up to ``u_k`` (``I_k = I_{k-1} + h (u_k + u_{k-1}) / 2``):
  updated before the torque (``nn_ftsmc_robust``: one step less delay in the integral loop).

Optional gate (conditional integration, an anti-windup): nothing is integrated at a step where any
``|s_0,i|`` exceeds ``gate_width`` (the reaching phase from an initial error, which the switching terms
drive into the boundary layer anyway). The trapezoid's previous sample is updated at every step, gated
or not.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

Discretisation = Literal["forward_euler", "trapezoidal"]


class SlidingIntegrand:
    """The integrands ``(u, u_0)`` of one control step, or None where the gate holds the integral.

    Parameters
    ----------
    discretisation : "forward_euler" | "trapezoidal"
    gate_width : (m/s, m/s, rad/s) bound on every ``|s_0,i|`` for integrating, or None (always integrate)
    """

    def __init__(self, discretisation: Discretisation, gate_width: float | None) -> None:
        self.discretisation = discretisation
        self.gate_width = gate_width
        self.reset()

    @property
    def update_first(self) -> bool:
        """The integral is updated with this step's sample before the torque uses it (trapezoidal)."""
        return self.discretisation == "trapezoidal"

    def reset(self) -> None:
        """Forget the previous samples (zero, as the sliding variables before the first step)."""
        self._s_prev = np.zeros(6)
        self._s0_prev = np.zeros(3)

    def __call__(self, s: np.ndarray, s_0: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """``(u, u_0)`` for sliding variables ``s`` (6,) rad/s and ``s_0`` (3,), or None if gated."""
        if self.discretisation == "trapezoidal":
            u, u_0 = 0.5 * (s + self._s_prev), 0.5 * (s_0 + self._s0_prev)
            self._s_prev, self._s0_prev = s.copy(), s_0.copy()
        else:
            u, u_0 = s, s_0
        if self.gate_width is not None and float(np.max(np.abs(s_0))) > self.gate_width:
            return None
        return u, u_0

    # The stability predictor's linear model (``dualarm.stability``): the trapezoid's memory is state.
    def linear_state(self) -> np.ndarray:
        """The previous samples ``[s_{k-1}, s_0,k-1]`` (9,) for the trapezoid, nothing (0,) for forward Euler."""
        if self.discretisation == "trapezoidal":
            return np.concatenate([self._s_prev, self._s0_prev])
        return np.zeros(0)

    def set_linear_state(self, state: np.ndarray) -> None:
        """Inverse of :meth:`linear_state`."""
        if self.discretisation == "trapezoidal":
            self._s_prev, self._s0_prev = state[:6].copy(), state[6:9].copy()
