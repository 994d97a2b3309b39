"""Fixed-step classical Runge-Kutta (RK4) for ``xdot = f(x)`` with inputs held."""

from __future__ import annotations

from typing import Callable

import numpy as np

Derivative = Callable[[np.ndarray], np.ndarray]


def rk4_step(f: Derivative, x: np.ndarray, h: float, k1: np.ndarray | None = None) -> np.ndarray:
    """One RK4 step of size h from state x; returns the new state (x is not modified).

    Parameters
    ----------
    f : callable
        ``f(x) -> xdot``, same shape as x.
    x : ndarray
    h : float, s
    k1 : ndarray, optional
        ``f(x)`` if the caller has it already (saves one evaluation).
    """
    if k1 is None:
        k1 = f(x)
    k2 = f(x + (0.5 * h) * k1)
    k3 = f(x + (0.5 * h) * k2)
    k4 = f(x + h * k3)
    return x + (h / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)
