"""The controllers' nominal model: the closed chain's terms and products, from the plant's C kernel.

:func:`nominal_chain` gives a :class:`KernelChain` (the C functions of
``dualarm_plant/native/dualarm_model.c`` that the native FMU runs: ``da_chain_evaluate``,
``da_chain_joint_rates``, ``da_chain_reference_torques``, ``da_chain_contact_torques``), or, when no C
compiler is available, the Python :class:`dualarm_plant.ClosedChain` with a one-line warning. Both
offer what the controllers call, with the same shapes and units: ``terms(z, dz)``,
``joint_rates(terms, y)``, ``reference_torques(terms, dz_r, ddz_r)``, ``contact_torques(terms, F_z)``
(each (2, 3), N m or rad/s) and ``body`` (the nominal object). The C mirrors the Python's float code
operation by operation, so the two agree to round-off (bit for bit here;
``tests/test_nominal_model.py``). The kernel's ``terms`` is an opaque C state, not a
:class:`dualarm_plant.ChainTerms`: only the products use it.

The calls are the controllers' hot path (four per control step), so they go through the library's
functions without ctypes argument conversion (``argtypes`` unset, every argument a ctypes object
made once), inputs copied into buffers allocated once, and each result returned as a fresh array.
"""

from __future__ import annotations

import ctypes
import warnings
from functools import lru_cache

import numpy as np
from dualarm_plant import ClosedChain, PlantConfig, PlantParams, RigidObject

from ..native_build import NativeBuildError, model_library
from ..native_model import _raise as raise_for_status
from ..native_model import library, parameter_vector

_MESSAGE_SIZE = 512


@lru_cache(maxsize=1)
def _kernel() -> ctypes.CDLL | None:
    """The model library loaded with function objects of its own (their ``argtypes`` stay unset), or None
    without a C compiler (warned once)."""
    try:
        library()                                     # the checked binding; compiles the library if needed
    except NativeBuildError as exc:
        first_line = str(exc).splitlines()[0]
        warnings.warn(f"controllers use the Python nominal model (slower): {first_line}", RuntimeWarning,
                      stacklevel=3)
        return None
    lib = ctypes.CDLL(str(model_library()))           # same library, separate function objects
    lib.da_chain_evaluate.restype = ctypes.c_int
    for name in ("da_chain_joint_rates", "da_chain_reference_torques", "da_chain_contact_torques"):
        getattr(lib, name).restype = None
    return lib


def nominal_chain(params: PlantParams) -> "KernelChain | ClosedChain":
    """The nominal model of ``params`` for a controller: the C kernel's, or the Python one without a compiler."""
    return ClosedChain(params) if _kernel() is None else KernelChain(params)


class KernelChain:
    """The closed chain of ``params`` on the C kernel, with :class:`dualarm_plant.ClosedChain`'s controller methods.

    Parameters
    ----------
    params : PlantParams

    Attributes
    ----------
    params : PlantParams
    body : RigidObject  the nominal object (``body.wrench``)

    Raises
    ------
    NativeBuildError
        Without a C compiler (:func:`nominal_chain` falls back instead).
    ValueError
        If the kernel rejects a parameter.
    """

    def __init__(self, params: PlantParams) -> None:
        lib = _kernel()
        if lib is None:
            raise NativeBuildError("no C compiler for the nominal model's kernel")
        self.params = params
        self.body = RigidObject(params)
        self._message = ctypes.create_string_buffer(_MESSAGE_SIZE)
        self._message_size = ctypes.c_size_t(_MESSAGE_SIZE)
        checked = library()                           # the binding with argtypes, for the calls made once
        self._chain = ctypes.create_string_buffer(checked.da_chain_size())
        p = parameter_vector(PlantConfig(params=params))
        raise_for_status(checked.da_check_parameters(p, self._message, _MESSAGE_SIZE), self._message)
        checked.da_chain_init(self._chain, p)
        # A state as an array of doubles (the struct holds only doubles; size rounded up): cheaper to make
        # than a string buffer.
        self._State = ctypes.c_double * -(-checked.da_chain_state_size() // ctypes.sizeof(ctypes.c_double))
        self._evaluate = lib.da_chain_evaluate
        self._joint_rates = lib.da_chain_joint_rates
        self._reference_torques = lib.da_chain_reference_torques
        self._contact_torques = lib.da_chain_contact_torques
        self._in = (ctypes.c_double * 6)()            # two object-space vectors (3,) side by side
        self._a, self._b = (ctypes.c_double * 3).from_buffer(self._in), (ctypes.c_double * 3).from_buffer(self._in, 24)
        self._in_a, self._in_b = np.ctypeslib.as_array(self._a), np.ctypeslib.as_array(self._b)
        self._out = (ctypes.c_double * 6)()
        self._out_array = np.ctypeslib.as_array(self._out).reshape(2, 3)

    def terms(self, z: np.ndarray, dz: np.ndarray) -> ctypes.Array:
        """The chain's torque-independent terms at pose z (3,) and velocity dz (3,), as an opaque C state.

        Raises
        ------
        UnreachablePoseError, SingularPoseError
            As :meth:`dualarm_plant.ClosedChain.terms`.
        """
        state = self._State()
        self._in_a[:] = z
        self._in_b[:] = dz
        status = self._evaluate(self._chain, self._a, self._b, state, self._message, self._message_size)
        if status:
            raise_for_status(status, self._message)
        return state

    def joint_rates(self, terms: ctypes.Array, y) -> np.ndarray:
        """``A y`` (2, 3), rad/s, for an object-space vector y (3,)."""
        self._in_a[:] = y
        self._joint_rates(terms, self._a, self._out)
        return self._out_array.copy()

    def reference_torques(self, terms: ctypes.Array, dz_r, ddz_r) -> np.ndarray:
        """``H qddot_r + C qdot_r + G`` (2, 3), N m, for the object-space reference motion ``dz_r``, ``ddz_r`` (3,)."""
        self._in_a[:] = dz_r
        self._in_b[:] = ddz_r
        self._reference_torques(self._chain, terms, self._a, self._b, self._out)
        return self._out_array.copy()

    def contact_torques(self, terms: ctypes.Array, F_z) -> np.ndarray:
        """``J_B^T E^+ F_z`` (2, 3), N m, for the total object wrench ``F_z`` (3,), (N, N, N m)."""
        self._in_a[:] = F_z
        self._contact_torques(self._chain, terms, self._a, self._out)
        return self._out_array.copy()
