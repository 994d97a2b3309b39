"""Gaussian radial-basis-function network with one linear output layer, adapted online.

Features ``phi_j(x) = exp(-||x - c_j 1||^2 / (2 b^2))``, j = 1..N, where every centre has
the same value ``c_j`` in every input coordinate (the paper's ``linspace(-2, 2, N)``).
That structure makes the exponents of one input the product of its moments ``[sum(x), x^T x, n]``
with a fixed (3, N) basis, ``||x - c_j 1||^2 = sum(x^2) - 2 c_j sum(x) + n c_j^2``, so
:class:`RBFLayer` evaluates the features of several inputs (networks sharing centres and width)
in one matrix product and one ``exp``.
Optionally the features are normalised, ``phi / sum(phi)`` (the authors' code).
Output ``y = W^T phi`` with weights W (N, m).
"""

from __future__ import annotations

import math
from typing import Annotated

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator
from scipy.linalg.blas import dger


#: Range of the width b. ``1 / (2 b^2)`` and its products with the squared centres must stay finite
#: (b = 1e308 overflowed b^2, b = 1e-308 divided by zero); and outside [1e-6, 1e6] the features of
#: the inputs' range (|x| up to ~10: rad, rad/s, m, m/s) are all 1 or all at the floor, so the network
#: cannot tell inputs apart.
MIN_WIDTH, MAX_WIDTH = 1e-6, 1e6
#: A centre value: finite, |c| <= 1e6 (with MAX_WIDTH the exponents stay finite).
Centre = Annotated[float, Field(ge=-1e6, le=1e6, allow_inf_nan=False)]


class RBFSettings(BaseModel):
    """Hidden layer of an RBF network.

    Attributes
    ----------
    nodes : N, number of neurons (1000)
    centres : (low, high); centre j is ``linspace(low, high, N)[j]`` in every input coordinate
    width : b (30), in the units of the inputs, in [MIN_WIDTH, MAX_WIDTH]
    normalised : divide the features by their sum (the authors' code), or not (the paper)
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    nodes: Annotated[int, Field(ge=1, le=100_000, strict=True)] = 1000
    centres: tuple[Centre, Centre] = (-2.0, 2.0)
    width: Annotated[float, Field(ge=MIN_WIDTH, le=MAX_WIDTH, allow_inf_nan=False)] = 30.0
    normalised: bool = False

    @model_validator(mode="after")
    def _ordered(self) -> "RBFSettings":
        if not self.centres[0] <= self.centres[1]:
            raise ValueError(f"centres must be (low, high) with low <= high, got {list(self.centres)}")
        return self


#: Features are floored at exp(-230) ~ 1e-100. Far from every centre (narrow widths, many nodes:
#: the authors' 8000 nodes of width 10) a feature underflows into the subnormal range and the
#: weight law copies it into the weights; subnormal arithmetic is slow on x86 (measured here:
#: np.exp of 16000 values 1.7 ms with subnormal results vs 18 µs; the 8000 x 6 BLAS rank-1 update
#: 275 µs with subnormal operands vs 10 µs). The floor keeps every operand normal and changes an
#: output by less than 1e-100 |W|.
MIN_EXPONENT = -230.0


class RBFLayer:
    """The hidden layer of one or more networks with the same settings, evaluated together.

    Parameters
    ----------
    settings : RBFSettings
    n_inputs : tuple of int
        Dimension of each network's input, in the order :meth:`features` takes them.
    """

    def __init__(self, settings: RBFSettings, n_inputs: tuple[int, ...]) -> None:
        self.settings = settings
        self.centres = c = np.linspace(settings.centres[0], settings.centres[1], settings.nodes)
        inv_2b2 = 1.0 / (2.0 * settings.width**2)
        # exponent_j = -(x^T x - 2 c_j sum(x) + n c_j^2) / (2 b^2) = [sum(x), x^T x, n] @ basis[:, j]
        self._basis = np.stack([2.0 * inv_2b2 * c, np.full_like(c, -inv_2b2), -inv_2b2 * c**2])
        self._moments = np.zeros((len(n_inputs), 3))
        self._moments[:, 2] = n_inputs
        self.phi = np.zeros((len(n_inputs), settings.nodes))

    def features(self, *x: list[float]) -> np.ndarray:
        """``phi(x_i)`` (k, N), row i for input ``x_i`` (n_i Python floats: the two moments are cheaper on
        floats than as numpy reductions at this size); the returned array is reused by the next call."""
        moments, phi = self._moments, self.phi
        for i, x_i in enumerate(x):
            moments[i, 0] = sum(x_i)
            moments[i, 1] = math.hypot(*x_i) ** 2         # x^T x; hypot is one C call, accurate to ~1 ulp
        np.dot(moments, self._basis, out=phi)           # np.dot: less call overhead than np.matmul here
        np.maximum(phi, MIN_EXPONENT, out=phi)
        np.exp(phi, out=phi)
        if self.settings.normalised:
            phi /= phi.sum(axis=1, keepdims=True)
        return phi


class RBFNetwork:
    """Features, output and weights of one network.

    Parameters
    ----------
    settings : RBFSettings
    n_inputs : int
        Dimension n of the input x.
    n_outputs : int
        Dimension m of the output y.
    """

    def __init__(self, settings: RBFSettings, n_inputs: int, n_outputs: int) -> None:
        self.settings = settings
        self.n_inputs = n_inputs
        self.layer = RBFLayer(settings, (n_inputs,))
        self.centres = self.layer.centres
        self.weights = np.zeros((settings.nodes, n_outputs), order="F")   # Fortran order: BLAS rank-1 update in place

    def reset(self) -> None:
        """Zero the weights."""
        self.weights[:] = 0.0

    def features(self, x: np.ndarray) -> np.ndarray:
        """``phi(x)`` (N,) for one input x (n,); the returned array is reused by the next call."""
        return self.layer.features(np.asarray(x, dtype=float).tolist())[0]

    def output(self, phi: np.ndarray) -> np.ndarray:
        """``W^T phi`` (m,)."""
        return np.dot(phi, self.weights)

    def weight_norm(self) -> float:
        """Frobenius norm of W."""
        w = self.weights.ravel(order="K")
        return math.sqrt(np.dot(w, w))                  # np.dot: less call overhead than @ here

    def adapt(self, phi: np.ndarray, rate: np.ndarray, gain: float = 1.0) -> None:
        """``W += gain phi rate^T``, in place: one forward-Euler step of the weight law (rate (m,) per unit
        feature; BLAS forms ``gain * rate_j`` once per column, as the caller would)."""
        self.weights = dger(gain, phi, rate, a=self.weights, overwrite_a=1)
