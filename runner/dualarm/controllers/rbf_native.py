"""One network step of :class:`dualarm.controllers.rbf.RBFNetwork` in C (``native/rbf_step.c``), through ctypes.

The numpy step costs ~40 µs a network at 1000 nodes, mostly numpy's per-call overhead (a dozen calls of 1-3 µs);
the C does the same arithmetic (features, output ``W^T phi``, weight update, ``||W||``) in one call. The
kernel is part of the controllers' library (:mod:`.native_library`, compiled into the per-user cache on first
use); without a C compiler :func:`rbf_library` returns None (with a one-line warning) and the networks stay in
numpy.

The call is cheap because nothing is converted per call: the function's ``argtypes`` stay unset, every pointer
is a ``ctypes.c_void_p`` made once on buffers allocated once (the layer's arrays, the weights, the features),
and the inputs are copied into a preallocated buffer.
"""

from __future__ import annotations

import ctypes
from functools import lru_cache

import numpy as np

from .native_library import controllers_library

FEATURES, ADAPT, ADAPT_FIRST, NORMALISED_GAIN = 1, 2, 4, 8      # da_rbf_step's mode bits


@lru_cache(maxsize=1)
def rbf_library() -> ctypes.CDLL | None:
    """The loaded kernel (:func:`.native_library.controllers_library`, ``da_rbf_step`` with ``argtypes`` unset),
    or None without a C compiler (warned once)."""
    lib = controllers_library()
    if lib is None:
        return None
    lib.da_rbf_step.restype = None
    lib.da_rbf_struct_size.restype = ctypes.c_int
    if lib.da_rbf_struct_size() != ctypes.sizeof(_Layer):
        raise RuntimeError(f"rbf_step.c: da_rbf is {lib.da_rbf_struct_size()} bytes, its mirror "
                           f"{ctypes.sizeof(_Layer)}")
    return lib


class _Layer(ctypes.Structure):
    """Mirror of ``da_rbf`` (rbf_step.c)."""

    _fields_ = [*((name, ctypes.c_int) for name in ("n", "N", "m", "R", "shared", "factored", "normalised",
                                                    "M", "P")),
                *((name, ctypes.c_double) for name in ("c0", "d", "inv_b2", "k2", "j_max", "j2_max", "bound",
                                                       "min_exponent")),
                *((name, ctypes.c_void_p) for name in ("basis", "inv_sq", "scale", "quadratic", "moments",
                                                       "exponents"))]


def _pointer(array: np.ndarray) -> ctypes.c_void_p:
    return ctypes.c_void_p(array.ctypes.data)


class NativeStep:
    """The C step of one network: the hidden layer of ``layer`` (an ``RBFLayer`` of one input), the weights
    ``weights`` (N, m) in Fortran order, updated in place (the array must stay the same object).

    After :meth:`__call__`, :attr:`phi` (N,) holds the features used and :attr:`norm` the weights' Frobenius norm.
    """

    def __init__(self, lib: ctypes.CDLL, layer, weights: np.ndarray, bound: float, min_exponent: float) -> None:
        if not (weights.flags.f_contiguous and weights.dtype == np.float64):
            raise ValueError("the weights must be a Fortran-ordered float64 array")
        (n,), (N, m) = layer.n_inputs, weights.shape
        self._fn = lib.da_rbf_step
        self.n, self.m = n, m
        f = getattr(layer, "_factored", None)
        self._keep = [np.ascontiguousarray(layer._basis), layer._inverse_squares[0] if layer._inverse_squares
                      else np.zeros(0), np.zeros(len(layer._basis)), weights]
        basis, inv_sq, moments = self._keep[:3]
        s = self._struct = _Layer(n=n, N=N, m=m, R=len(basis), shared=int(layer._shared), factored=int(f is not None),
                                  normalised=int(layer._normalised), min_exponent=min_exponent, bound=bound,
                                  basis=basis.ctypes.data, inv_sq=inv_sq.ctypes.data, moments=moments.ctypes.data)
        if f is not None:
            quadratic, exponents = np.ascontiguousarray(f.quadratic[0]), np.zeros(f.M + f.P)
            self._keep += [quadratic, f.scale, exponents]
            s.M, s.P, s.c0, s.d, s.inv_b2, s.k2 = f.M, f.P, f.c0, f.d, f.inv_b2, f.k2[0]
            s.j_max, s.j2_max = f.largest
            s.scale, s.quadratic, s.exponents = f.scale.ctypes.data, quadratic.ctypes.data, exponents.ctypes.data
        self.phi = np.zeros(N)
        self._x, self._u, self._y = np.zeros(n), np.zeros(m), np.zeros(m + 1)
        self._args = (ctypes.byref(s), _pointer(self._x), _pointer(self._u))
        self._out = (_pointer(self.phi), _pointer(weights), _pointer(self._y))
        self._gain = ctypes.c_double(0.0)

    @property
    def norm(self) -> float:
        """``||W||_F`` after the last step."""
        return float(self._y[self.m])

    def __call__(self, x: list[float] | None, u: np.ndarray | None, gain: float, mode: int) -> np.ndarray:
        """One step (``mode``: :data:`ADAPT_FIRST`, :data:`NORMALISED_GAIN` bits); ``x`` None keeps the features
        in :attr:`phi`, ``u`` None skips the update. Returns ``W^T phi`` (m,), a new array."""
        r, xp, up = self._args
        if x is not None:
            self._x[:] = x
            mode |= FEATURES
        if u is not None:
            self._u[:] = u
            self._gain.value = gain
            mode |= ADAPT
        self._fn(r, mode, xp, up, self._gain, *self._out)
        return self._y[:self.m].copy()
