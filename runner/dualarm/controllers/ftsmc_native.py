"""The FTSMC law (:class:`dualarm.controllers.ftsmc.FTSMC`'s ``_sliding`` and ``_torques``) in C
(``native/ftsmc_law.c``), two ctypes calls a control step on a :class:`dualarm.native_model.NativeChain`.

The Python law makes some thirty numpy and ctypes calls a step (~35 µs); the C does the same arithmetic, in the
same order, in two (the controller's estimates, computed in Python between them, stay overridable), and agrees
with the Python bit for bit (``tests/test_ftsmc_native.py``). Nothing is converted per call: the functions'
``argtypes`` stay unset, every argument is a ctypes object made once on buffers allocated once, and the
results are read from numpy views of those buffers.
"""

from __future__ import annotations

import ctypes

import numpy as np

from ..native_model import _MESSAGE_SIZE, NativeChain, raise_for_status
from .native_library import controllers_library

#: Offsets of the signals in the buffer da_ftsmc_sliding writes (ftsmc_law.c's enum).
E, DE, DZ_R, DDZ_R, S_0, S, N_SIGNALS = 0, 3, 6, 9, 12, 15, 21


class _Gains(ctypes.Structure):
    """Mirror of ``da_ftsmc_gains`` (ftsmc_law.c)."""

    _fields_ = [("gamma", ctypes.c_double * 3), ("beta", ctypes.c_double * 3), ("a", ctypes.c_double),
                ("K1", ctypes.c_double * 6), ("K2", ctypes.c_double * 6), ("K3", ctypes.c_double * 3),
                ("inv_width", ctypes.c_double), ("inv_width_0", ctypes.c_double), ("authors", ctypes.c_int),
                ("point_contact", ctypes.c_int)]


class FTSMCLaw:
    """The law of one controller with ``settings`` (:class:`.ftsmc.FTSMCSettings`) on ``chain``.

    :meth:`sliding` returns what ``FTSMC._sliding`` returns; :meth:`torques` what ``FTSMC._torques`` does, for
    the last :meth:`sliding`'s pose (its terms live in this object's buffer until the next call).
    """

    def __init__(self, lib: ctypes.CDLL, chain: NativeChain, settings) -> None:
        lib.da_ftsmc_gains_size.restype = ctypes.c_int
        if lib.da_ftsmc_gains_size() != ctypes.sizeof(_Gains):
            raise RuntimeError(f"ftsmc_law.c: da_ftsmc_gains is {lib.da_ftsmc_gains_size()} bytes, its mirror "
                               f"{ctypes.sizeof(_Gains)}")
        lib.da_ftsmc_sliding.restype = ctypes.c_int
        lib.da_ftsmc_torques.restype = None
        self._sliding_fn, self._torques_fn = lib.da_ftsmc_sliding, lib.da_ftsmc_torques
        st = settings
        self._gains = _Gains(gamma=(ctypes.c_double * 3)(*st.gamma), beta=(ctypes.c_double * 3)(*st.beta),
                             a=st.exponent, K1=(ctypes.c_double * 6)(*st.K1), K2=(ctypes.c_double * 6)(*st.K2),
                             K3=(ctypes.c_double * 3)(*st.K3), inv_width=1.0 / st.boundary_layer,
                             inv_width_0=1.0 / st.boundary_layer_0,
                             authors=int(st.reference_acceleration == "authors"),
                             point_contact=int(chain.point_contact))
        self.terms = chain.new_state()                    # the model's terms at the last pose
        self._measured = (ctypes.c_double * 21)()
        self._signals = (ctypes.c_double * N_SIGNALS)()
        self._estimates = (ctypes.c_double * 9)()          # F_z^d (3), then Dhat (6)
        self._tau = (ctypes.c_double * 6)()
        self._message = ctypes.create_string_buffer(_MESSAGE_SIZE)
        measured = np.ctypeslib.as_array(self._measured)
        self._z, self._dz, self._q = measured[0:3], measured[3:6], measured[6:12]
        self._ref = measured[12:21]
        self._signal_array = np.ctypeslib.as_array(self._signals)
        estimates = np.ctypeslib.as_array(self._estimates)
        self._wrench, self._Dhat = estimates[0:3], estimates[3:9]
        self._tau_array = np.ctypeslib.as_array(self._tau)
        g, c = ctypes.byref(self._gains), chain.handle
        self._sliding_args = (c, g, self._measured, self.terms, self._signals, self._message,
                              ctypes.c_size_t(_MESSAGE_SIZE))
        self._torques_args = (c, g, self.terms, self._signals, self._estimates,
                              (ctypes.c_double * 6).from_buffer(self._estimates, 24), self._tau)

    def sliding(self, z: np.ndarray, dz: np.ndarray, q: np.ndarray, z_d: np.ndarray, dz_d: np.ndarray,
                ddz_d: np.ndarray) -> tuple:
        """``(terms, e, de, dz_r, ddz_r, s_0, s)`` at the measurement (z, dz (3,), q (6,)) and the reference
        (z_d, dz_d, ddz_d (3,)): ``e, de, dz_r, ddz_r`` 3 floats each, ``s_0`` (3,), ``s`` (2, 3) new arrays.

        Raises
        ------
        UnreachablePoseError, SingularPoseError
            As :meth:`dualarm.native_model.NativeChain.terms`.
        """
        self._z[:] = z
        self._dz[:] = dz
        self._q[:] = q
        self._ref[0:3] = z_d
        self._ref[3:6] = dz_d
        self._ref[6:9] = ddz_d
        status = self._sliding_fn(*self._sliding_args)
        if status:
            raise_for_status(status, self._message)
        signals = self._signal_array
        listed = signals[:S_0].tolist()
        return (self.terms, listed[E:DE], listed[DE:DZ_R], listed[DZ_R:DDZ_R], listed[DDZ_R:S_0],
                signals[S_0:S].copy(), signals[S:].reshape(2, 3).copy())

    def torques(self, Dhat: np.ndarray | float, Fz_d: np.ndarray) -> np.ndarray:
        """tau (6,), N m, by eq. 21 with the estimates ``Dhat`` ((2, 3) or 0.0) and ``Fz_d`` (3,), for the last
        :meth:`sliding`; a new array."""
        self._wrench[:] = Fz_d
        self._Dhat[:] = Dhat if isinstance(Dhat, float) else Dhat.reshape(6)
        self._torques_fn(*self._torques_args)
        return self._tau_array.copy()


def ftsmc_law(chain, settings) -> FTSMCLaw | None:
    """The C law for a controller on ``chain``, or None when ``chain`` is a Python model (no compiler) or the
    controllers' library cannot be built (then the Python law runs)."""
    if not isinstance(chain, NativeChain):
        return None
    lib = controllers_library()
    return None if lib is None else FTSMCLaw(lib, chain, settings)
