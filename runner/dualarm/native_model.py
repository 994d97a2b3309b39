"""The plant's C equations (``dualarm_plant/native/dualarm_model.c``) in this process, through ctypes.

The same C that the native FMU runs, compiled alone as a library (:func:`dualarm.native_build.model_library`).
:class:`NativeChain` evaluates the closed chain at a state; :class:`NativePlant` steps it like
``dualarm_plant.Plant``. The C structs are opaque buffers here (their sizes come from the library).
Errors are the plant package's: ``UnreachablePoseError``, ``SingularPoseError``, ``NonFiniteError``,
and ``ValueError`` for a bad parameter or step size.

>>> plant = NativePlant(PlantConfig())                      # doctest: +SKIP
>>> plant.step(tau, np.zeros(6), 1e-3); plant.outputs()[:3]  # doctest: +SKIP
"""

from __future__ import annotations

import ctypes
from functools import lru_cache

import numpy as np
from dualarm_plant import NonFiniteError, PlantConfig, PlantParams, SingularPoseError, UnreachablePoseError, flat

from dualarm.native_build import model_library

_MESSAGE_SIZE = 512
_ERRORS = {1: UnreachablePoseError, 2: SingularPoseError, 3: NonFiniteError, 4: ValueError}
_D = ctypes.POINTER(ctypes.c_double)
_P = ctypes.c_void_p


@lru_cache(maxsize=1)
def library() -> ctypes.CDLL:
    """The compiled model (built into the cache on first use; raises NativeBuildError without a compiler)."""
    lib = ctypes.CDLL(str(model_library()))
    status_fns = {"da_check_parameters": [_D], "da_chain_evaluate": [_P, _D, _D, _P],
                  "da_chain_zddot": [_P, _D, _D], "da_plant_init": [_P, _D], "da_plant_step": [_P, _D, _D, ctypes.c_double],
                  "da_plant_outputs": [_P, _D], "da_plant_set": [_P, ctypes.c_double, _D, _D, _D, _D]}
    for name, args in status_fns.items():
        fn = getattr(lib, name)
        fn.argtypes = [*args, ctypes.c_char_p, ctypes.c_size_t]
        fn.restype = ctypes.c_int
    for name, args in {"da_chain_init": [_P, _D], "da_chain_wrenches": [_P, _P, _D, _D, _D],
                       "da_chain_joint_rates": [_P, _D, _D], "da_chain_reference_torques": [_P, _P, _D, _D, _D],
                       "da_chain_contact_torques": [_P, _P, _D, _D]}.items():
        fn = getattr(lib, name)
        fn.argtypes, fn.restype = args, None
    lib.da_chain_condition.argtypes, lib.da_chain_condition.restype = [_P, _P], ctypes.c_double
    for name in ("da_chain_size", "da_chain_state_size", "da_plant_size"):
        getattr(lib, name).restype = ctypes.c_size_t
    return lib


def _vector(values, size: int) -> ctypes.Array:
    array = np.ascontiguousarray(values, dtype=float).reshape(size)
    return (ctypes.c_double * size)(*array.tolist())


def _raise(status: int, message: ctypes.Array) -> None:
    if status:
        raise _ERRORS.get(status, RuntimeError)(message.value.decode("utf-8", "replace"))


def parameter_vector(config: PlantConfig) -> ctypes.Array:
    """The 49 parameters of ``config`` in ``flat.PARAMETERS`` order, as the C model takes them."""
    values = flat.flatten(config)
    return _vector([values[s.name] for s in flat.PARAMETERS], len(flat.PARAMETERS))


class NativeChain:
    """The closed chain of ``params`` in C: :meth:`evaluate` gives a state, the other methods use one.

    Shapes and units are those of ``dualarm_plant.ClosedChain``'s float methods.
    """

    def __init__(self, params: PlantParams) -> None:
        self._lib = lib = library()
        self._message = ctypes.create_string_buffer(_MESSAGE_SIZE)
        self._chain = ctypes.create_string_buffer(lib.da_chain_size())
        p = parameter_vector(PlantConfig(params=params))
        _raise(lib.da_check_parameters(p, self._message, _MESSAGE_SIZE), self._message)
        lib.da_chain_init(self._chain, p)

    def evaluate(self, z, dz) -> ctypes.Array:
        """A chain state (opaque buffer) at pose z (3,) and velocity dz (3,); raises as ``ClosedChain.evaluate``."""
        state = ctypes.create_string_buffer(self._lib.da_chain_state_size())
        _raise(self._lib.da_chain_evaluate(self._chain, _vector(z, 3), _vector(dz, 3), state, self._message,
                                           _MESSAGE_SIZE), self._message)
        return state

    def _call(self, name: str, *args, size: int = 6) -> np.ndarray:
        out = (ctypes.c_double * size)()
        getattr(self._lib, name)(*args, out)
        return np.array(out)

    def zddot(self, state, tau_net) -> np.ndarray:
        """Object acceleration (3,) for tau - tau_d (6,), N m."""
        out = (ctypes.c_double * 3)()
        _raise(self._lib.da_chain_zddot(state, _vector(tau_net, 6), out, self._message, _MESSAGE_SIZE), self._message)
        return np.array(out)

    def wrenches(self, state, zddot, tau_net) -> np.ndarray:
        """Contact wrenches on the object (6,), (N, N, N m) per arm."""
        return self._call("da_chain_wrenches", self._chain, state, _vector(zddot, 3), _vector(tau_net, 6))

    def condition(self, state) -> float:
        """Worst arm Jacobian condition number (Frobenius norm)."""
        return float(self._lib.da_chain_condition(self._chain, state))

    def joint_rates(self, state, y) -> np.ndarray:
        """``A y`` (6,) for an object-space vector y (3,)."""
        return self._call("da_chain_joint_rates", state, _vector(y, 3))

    def reference_torques(self, state, dz_r, ddz_r) -> np.ndarray:
        """``H qddot_r + C qdot_r + G`` (6,), N m."""
        return self._call("da_chain_reference_torques", self._chain, state, _vector(dz_r, 3), _vector(ddz_r, 3))

    def contact_torques(self, state, F_z) -> np.ndarray:
        """``J_B^T E^+ F_z`` (6,), N m."""
        return self._call("da_chain_contact_torques", self._chain, state, _vector(F_z, 3))


class NativePlant:
    """``dualarm_plant.Plant`` in C: ``step(tau, tau_d, h)`` and ``outputs()`` (31,) in ``flat.OUTPUTS`` order."""

    def __init__(self, config: PlantConfig | None = None) -> None:
        self._lib = lib = library()
        self._message = ctypes.create_string_buffer(_MESSAGE_SIZE)
        self._plant = ctypes.create_string_buffer(lib.da_plant_size())
        _raise(lib.da_plant_init(self._plant, parameter_vector(config or PlantConfig()), self._message,
                                 _MESSAGE_SIZE), self._message)

    def step(self, tau, tau_d, h: float) -> None:
        """Advance by h s with tau (6,) and tau_d (6,), N m, held; raises as ``Plant.step`` (state kept)."""
        _raise(self._lib.da_plant_step(self._plant, _vector(tau, 6), _vector(tau_d, 6), float(h), self._message,
                                       _MESSAGE_SIZE), self._message)

    def set_state(self, t: float, z, dz, tau, tau_d) -> None:
        """Make ``(t, z, dz)`` with held ``tau``, ``tau_d`` the current state (checked as after a step)."""
        _raise(self._lib.da_plant_set(self._plant, float(t), _vector(z, 3), _vector(dz, 3), _vector(tau, 6),
                                      _vector(tau_d, 6), self._message, _MESSAGE_SIZE), self._message)

    def outputs(self) -> np.ndarray:
        """The 31 outputs at the current time."""
        out = (ctypes.c_double * flat.OUTPUT_SIZE)()
        _raise(self._lib.da_plant_outputs(self._plant, out, self._message, _MESSAGE_SIZE), self._message)
        return np.array(out)
