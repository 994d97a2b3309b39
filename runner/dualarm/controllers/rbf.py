"""Gaussian radial-basis-function network with one linear output layer, adapted online.

Features ``phi_j(x) = exp(-sum_i (x_i - c_ji)^2 / (2 b_i^2))``, j = 1..N, for an input x (n,).
Centres and widths:

- the paper's layout: every centre has the same value ``c_j`` (``linspace(low, high, N)``) in every
  coordinate and one width b for all (``centres: [low, high]``, ``width``);
- per coordinate: ``centre_ranges`` gives each coordinate its own ``(low, high)`` and ``widths`` its
  own ``b_i`` (e.g. the range of a joint angle along the path and of a joint rate, which differ by
  orders of magnitude); the N centres are placed in that box on its diagonal
  (``layout: diagonal``, ``c_ji = low_i + (high_i - low_i) j / (N - 1)``) or as a seeded Latin hypercube
  (``layout: random``: in each coordinate the N values are the midpoints of N equal strata of
  ``[low_i, high_i]``, shuffled independently per coordinate, so every coordinate's centres cover its
  range evenly while the centres fill the box rather than one line).

Both evaluate as one matrix product and one ``exp``: the exponent of centre j is linear in a few
"moments" of the input, ``exponent_j = m(x) . B[:, j]``:

- shared centres and width: ``m = [sum(x), x^T x, n]``, ``B = [c / b^2, -1 / (2 b^2), -c^2 / (2 b^2)]``
  (3 rows; from ``||x - c_j 1||^2 = x^T x - 2 c_j sum(x) + n c_j^2``);
- per coordinate: ``m = [x_1 .. x_n, sum_i x_i^2 / b_i^2, 1]``,
  ``B = [c_ji / b_i^2 (n rows), -1/2, -sum_i c_ji^2 / (2 b_i^2)]`` (n + 2 rows).

:class:`RBFLayer` evaluates the features of several inputs (networks with the same hidden-layer
settings) in one product: each input's moments fill its own block of rows. Optionally the features
are normalised, ``phi / sum(phi)`` (the authors' code). Output ``y = W^T phi`` with weights W (N, m).

Shared centres on the diagonal are equally spaced, ``c_j = c_0 + j d``, so the exponent is a quadratic in
the node index, ``k_0 + k_1 j + k_2 j^2`` with ``k_0 = -||x - c_0 1||^2 / (2 b^2)``, ``k_1 = d (sum(x) - n c_0) / b^2``
and ``k_2 = -n d^2 / (2 b^2)`` (the last does not depend on x). With ``j = p M + q`` (``M = ceil(sqrt(N))``) the
features are ``phi_j = exp(k_0 + k_1 q) exp(k_1 M p) exp(k_2 j^2)``: two short ``exp`` of M values, an outer
product and a product with the stored ``exp(k_2 j^2)``, instead of N exponentials (``np.exp`` of float64 is
scalar libm on CPUs without AVX-512: ~11 ns a value here, 2 x 1000 a step). Each feature takes a few
roundings and no recurrence, so it equals the direct ``exp`` to a few ulps (``tests/test_controllers.py``).
This is used while ``|k_0| + |k_1| (N - 1) + |k_2| (N - 1)^2 <= FACTORED_EXPONENT_BOUND`` (no factor can over-
or underflow, and the exponent stays above :data:`MIN_EXPONENT`); otherwise the general product and ``exp``.

:meth:`RBFNetwork.step` (a control step: features, output, weight update, weight norm) runs in C
(:mod:`.rbf_native`, ``native/rbf_step.c``: the same arithmetic from this layer's arrays, one call per network;
~10 µs against ~40 µs of numpy calls at 1000 nodes) when a C compiler is available, else in numpy with
:class:`RBFLayer`; the two agree to round-off (``tests/test_rbf_native.py``).
"""

from __future__ import annotations

import math
from typing import Annotated, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator
from scipy.linalg.blas import dger

from .rbf_native import ADAPT_FIRST, NORMALISED_GAIN, NativeStep, rbf_library


#: Range of the width b. ``1 / (2 b^2)`` and its products with the squared centres must stay finite
#: (b = 1e308 overflowed b^2, b = 1e-308 divided by zero; at 1e-9 with |c| <= 1e6 they stay below 1e30);
#: above 1e6 the features of the inputs' range (|x| up to ~10: rad, rad/s, m, m/s) are all 1, and below
#: 1e-9 even inputs of the size of the tracking errors (~1e-6 m) are all at the floor, so the network
#: cannot tell inputs apart.
MIN_WIDTH, MAX_WIDTH = 1e-9, 1e6
#: A centre value: finite, |c| <= 1e6 (with MAX_WIDTH the exponents stay finite).
Centre = Annotated[float, Field(ge=-1e6, le=1e6, allow_inf_nan=False)]
Width = Annotated[float, Field(ge=MIN_WIDTH, le=MAX_WIDTH, allow_inf_nan=False)]
#: Most input coordinates a per-coordinate layout may list (the networks' inputs have at most 12).
MAX_COORDINATES = 64


class RBFSettings(BaseModel):
    """Hidden layer of an RBF network.

    Attributes
    ----------
    nodes : N, number of neurons (1000)
    centres : (low, high); centre j is ``linspace(low, high, N)[j]`` in every input coordinate (the paper)
    centre_ranges : one (low, high) per input coordinate, in the input's units, instead of ``centres``
        (None: ``centres`` in every coordinate)
    width : b (30), in the units of the inputs, in [MIN_WIDTH, MAX_WIDTH]
    widths : one b_i per input coordinate instead of ``width`` (None: ``width`` in every coordinate)
    layout : "diagonal" (centre j at fraction j / (N - 1) of every coordinate's range; the paper's with
        shared centres) | "random" (a Latin hypercube in the box of ranges, drawn from ``seed``)
    seed : seed of the random layout
    normalised : divide the features by their sum (the authors' code), or not (the paper)
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    nodes: Annotated[int, Field(ge=1, le=100_000, strict=True)] = 1000
    centres: tuple[Centre, Centre] = (-2.0, 2.0)
    centre_ranges: Annotated[tuple[tuple[Centre, Centre], ...], Field(min_length=1, max_length=MAX_COORDINATES)] \
        | None = None
    width: Width = 30.0
    widths: Annotated[tuple[Width, ...], Field(min_length=1, max_length=MAX_COORDINATES)] | None = None
    layout: Literal["diagonal", "random"] = "diagonal"
    seed: Annotated[int, Field(ge=0, lt=2**32, strict=True)] = 0
    normalised: bool = False

    @model_validator(mode="after")
    def _consistent(self) -> "RBFSettings":
        for low, high in (self.centres, *(self.centre_ranges or ())):
            if not low <= high:
                raise ValueError(f"centres must be (low, high) with low <= high, got {[low, high]}")
        if self.centre_ranges is not None and self.widths is not None and \
                len(self.centre_ranges) != len(self.widths):
            raise ValueError(f"centre_ranges and widths must have one entry per input coordinate, got "
                             f"{len(self.centre_ranges)} and {len(self.widths)}")
        return self

    @property
    def coordinates(self) -> int | None:
        """The input dimension the per-coordinate settings are for, or None if any dimension fits."""
        listed = self.centre_ranges if self.centre_ranges is not None else self.widths
        return None if listed is None else len(listed)

    @property
    def shared(self) -> bool:
        """Every centre has one value in all coordinates and one width serves all (the 3-moment evaluation)."""
        return self.centre_ranges is None and self.widths is None and self.layout == "diagonal"

    def check_inputs(self, n: int, what: str = "the network", hint: str = "") -> None:
        """Raise ValueError if per-coordinate settings do not have ``n`` entries (``what`` names the network,
        ``hint`` is appended to the message)."""
        if self.coordinates is not None and self.coordinates != n:
            raise ValueError(f"{what} has {n} inputs but its RBF settings list {self.coordinates} coordinates "
                             f"(centre_ranges, widths){hint}")


def centre_matrix(settings: RBFSettings, n: int) -> np.ndarray:
    """The centres ``c_ji`` (N, n) of a layer with ``settings`` for inputs of dimension n."""
    settings.check_inputs(n)
    N = settings.nodes
    ranges = np.array(settings.centre_ranges if settings.centre_ranges is not None else [settings.centres] * n)
    low, span = ranges[:, 0], ranges[:, 1] - ranges[:, 0]
    if settings.layout == "diagonal":
        fraction = np.linspace(0.0, 1.0, N)[:, None] * np.ones(n)
    else:
        rng = np.random.default_rng(settings.seed)
        fraction = (np.stack([rng.permutation(N) for _ in range(n)], axis=1) + 0.5) / N
    return low + span * fraction


def width_vector(settings: RBFSettings, n: int) -> np.ndarray:
    """The widths ``b_i`` (n,) for inputs of dimension n."""
    settings.check_inputs(n)
    return np.array(settings.widths if settings.widths is not None else [settings.width] * n)


#: Features are floored at exp(-230) ~ 1e-100. Far from every centre (narrow widths, many nodes:
#: the authors' 8000 nodes of width 10) a feature underflows into the subnormal range and the
#: weight law copies it into the weights; subnormal arithmetic is slow on x86 (measured here:
#: np.exp of 16000 values 1.7 ms with subnormal results vs 18 µs; the 8000 x 6 BLAS rank-1 update
#: 275 µs with subnormal operands vs 10 µs). The floor keeps every operand normal and changes an
#: output by less than 1e-100 |W|.
MIN_EXPONENT = -230.0
#: Largest total size of the exponent's three terms for the factored evaluation (module docstring): every
#: partial product stays within exp(+-200), and no feature falls to the floor :data:`MIN_EXPONENT`.
FACTORED_EXPONENT_BOUND = 200.0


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
        self.n_inputs = tuple(n_inputs)
        self._shared, self._normalised = settings.shared, settings.normalised
        N = settings.nodes
        if self._shared:
            # exponent_j = -(x^T x - 2 c_j sum(x) + n c_j^2) / (2 b^2) = [sum(x), x^T x, n] @ basis[:, j]
            c = np.linspace(settings.centres[0], settings.centres[1], N)
            inv_2b2 = 1.0 / (2.0 * settings.width**2)
            self._basis = np.stack([2.0 * inv_2b2 * c, np.full_like(c, -inv_2b2), -inv_2b2 * c**2])
            self._moments = np.zeros((len(n_inputs), 3))
            self._moments[:, 2] = n_inputs
            self._inverse_squares: list[np.ndarray] = []
            self._factored = _FactoredGaussians(settings.centres, settings.width, N, self.n_inputs)
        else:
            # exponent_j = x . (c_j / b^2) - sum(x^2 / b^2) / 2 - sum(c_j^2 / b^2) / 2, one block of rows per input
            blocks, self._inverse_squares, self._offsets = [], [], []
            for n in n_inputs:
                c, w = centre_matrix(settings, n), 1.0 / width_vector(settings, n) ** 2
                blocks.append(np.vstack([(c * w).T, np.full(N, -0.5), -0.5 * (c * c) @ w]))
                self._offsets.append(sum(len(b) for b in blocks[:-1]))
                self._inverse_squares.append(w)
            self._basis = np.vstack(blocks)
            self._moments = np.zeros((len(n_inputs), len(self._basis)))
            for i, (n, o) in enumerate(zip(n_inputs, self._offsets)):
                self._moments[i, o + n + 1] = 1.0
        self.phi = np.zeros((len(n_inputs), N))

    def features(self, *x: list[float]) -> np.ndarray:
        """``phi(x_i)`` (k, N), row i for input ``x_i`` (n_i Python floats: the moments are cheaper on floats than
        as numpy reductions at this size); the returned array is reused by the next call."""
        moments, phi = self._moments, self.phi
        if self._shared:
            for i, x_i in enumerate(x):
                moments[i, 0] = sum(x_i)
                moments[i, 1] = math.hypot(*x_i) ** 2     # x^T x; hypot is one C call, accurate to ~1 ulp
            if self._factored.evaluate(moments, phi):
                if self._normalised:
                    phi /= phi.sum(axis=1, keepdims=True)
                return phi
        else:
            for i, (x_i, o, w) in enumerate(zip(x, self._offsets, self._inverse_squares)):
                n = len(x_i)
                moments[i, o:o + n] = x_i
                moments[i, o + n] = np.dot(np.square(x_i), w)
        np.dot(moments, self._basis, out=phi)           # np.dot: less call overhead than np.matmul here
        np.maximum(phi, MIN_EXPONENT, out=phi)
        np.exp(phi, out=phi)
        if self._normalised:
            phi /= phi.sum(axis=1, keepdims=True)
        return phi


class _FactoredGaussians:
    """The factored evaluation of shared, equally spaced centres (module docstring), for k inputs at once.

    Parameters
    ----------
    centres : (c_0, c_last) of ``linspace(c_0, c_last, N)``
    width : b
    nodes : N
    n_inputs : each input's dimension n_i
    """

    def __init__(self, centres: tuple[float, float], width: float, nodes: int, n_inputs: tuple[int, ...]) -> None:
        k, N = len(n_inputs), nodes
        self.c0, self.inv_b2 = float(centres[0]), 1.0 / width**2
        self.d = (float(centres[1]) - self.c0) / (N - 1) if N > 1 else 0.0
        self.n = [float(n) for n in n_inputs]
        self.M = M = math.isqrt(N - 1) + 1                       # M^2 >= N
        self.P = P = -(-N // M)                                  # rows of the (P, M) block, P M >= N
        self.N = N
        j = np.arange(N, dtype=float)
        self.k2 = [-n * self.d**2 * self.inv_b2 / 2.0 for n in self.n]
        self.quadratic = np.exp(np.array(self.k2)[:, None] * (j * j))     # exp(k_2 j^2), (k, N)
        self.scale = np.concatenate([np.arange(M, dtype=float), np.arange(P, dtype=float) * M])   # [q, p M]
        self.k0, self.k1 = np.empty((k, 1)), np.empty((k, 1))
        self.exponents = np.empty((k, M + P))
        self.block = np.empty((k, P, M))
        self.largest = [float(N - 1), float(N - 1) ** 2]

    def evaluate(self, moments: np.ndarray, phi: np.ndarray) -> bool:
        """Write the features into ``phi`` (k, N) from each input's ``[sum(x), x^T x, n]`` (rows of ``moments``);
        False (``phi`` untouched) when an input's exponent terms pass :data:`FACTORED_EXPONENT_BOUND`."""
        c0, d, inv_b2 = self.c0, self.d, self.inv_b2
        j_max, j2_max = self.largest
        for i, (n, k2) in enumerate(zip(self.n, self.k2)):
            total, square = moments[i, 0], moments[i, 1]
            k0 = -(square - 2.0 * c0 * total + n * c0 * c0) * (0.5 * inv_b2)    # -||x - c_0 1||^2 / (2 b^2)
            k1 = d * (total - n * c0) * inv_b2
            if abs(k0) + abs(k1) * j_max - k2 * j2_max > FACTORED_EXPONENT_BOUND:
                return False
            self.k0[i, 0], self.k1[i, 0] = k0, k1
        M, block, e = self.M, self.block, self.exponents
        np.multiply(self.k1, self.scale, out=e)                   # [k_1 q, k_1 M p]
        e[:, :M] += self.k0
        np.exp(e, out=e)                                          # [exp(k_0 + k_1 q), exp(k_1 M p)]
        np.multiply(e[:, M:, None], e[:, None, :M], out=block)
        np.multiply(block.reshape(len(self.n), -1)[:, :self.N], self.quadratic, out=phi)
        return True


class RBFNetwork:
    """Output and weights of one network, stepped in C (:mod:`.rbf_native`) or, without a C compiler, in numpy.

    Parameters
    ----------
    settings : RBFSettings
    n_inputs : int
        Dimension n of the input x.
    n_outputs : int
        Dimension m of the output y.

    Attributes
    ----------
    weights : (N, m) array, Fortran order, updated in place (assign into it, never rebind it)
    """

    def __init__(self, settings: RBFSettings, n_inputs: int, n_outputs: int) -> None:
        self.settings = settings
        self.n_inputs = n_inputs
        self.layer = RBFLayer(settings, (n_inputs,))
        self.weights = np.zeros((settings.nodes, n_outputs), order="F")   # Fortran order: BLAS rank-1 update in place
        lib = rbf_library()
        self._native = None if lib is None else NativeStep(lib, self.layer, self.weights, FACTORED_EXPONENT_BOUND,
                                                           MIN_EXPONENT)
        self._norm = 0.0

    def reset(self) -> None:
        """Zero the weights."""
        self.weights[:] = 0.0
        self._norm = 0.0

    @property
    def phi(self) -> np.ndarray:
        """The features (N,) of the last :meth:`features` or :meth:`step` (reused by the next one)."""
        return self.layer.phi[0] if self._native is None else self._native.phi

    def features(self, x: np.ndarray) -> np.ndarray:
        """``phi(x)`` (N,) for one input x (n,); the returned array is reused by the next call."""
        x = np.asarray(x, dtype=float).tolist()
        if self._native is None:
            return self.layer.features(x)[0]
        self._native(x, None, 0.0, 0)
        return self._native.phi

    def step(self, x: list[float] | None, u: np.ndarray | None, gain: float, update_first: bool = False,
             normalised_gain: bool = False) -> np.ndarray:
        """One control step: the features of x (n Python floats; None: keep :attr:`phi`), the output ``W^T phi``
        (m,) returned, and, unless ``u`` (m,) is None, the update ``W += g phi u^T`` with ``g = gain`` (or
        ``gain / (phi . phi)`` if ``normalised_gain``), after the output or, if ``update_first``, before it."""
        if self._native is not None:
            y = self._native(x, u, gain, (ADAPT_FIRST if update_first else 0)
                             | (NORMALISED_GAIN if normalised_gain else 0))
            self._norm = self._native.norm
            return y
        phi = self.layer.features(x)[0] if x is not None else self.layer.phi[0]
        if u is not None:
            g = gain / float(np.dot(phi, phi)) if normalised_gain else gain
            if update_first:
                self.adapt(phi, u, g)
            y = self.output(phi)
            if not update_first:
                self.adapt(phi, u, g)
        else:
            y = self.output(phi)
        self._norm = self.weight_norm()
        return y

    @property
    def stepped_norm(self) -> float:
        """``||W||_F`` after the last :meth:`step` (0 after a reset)."""
        return self._norm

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
        dger(gain, phi, rate, a=self.weights, overwrite_a=1)
