"""The plant's C equations (``dualarm_fmu/native/dualarm_model.c``) in this process, through ctypes.

The same C that the native FMU runs, compiled alone as a library (:func:`dualarm_fmu.native_build.model_library`).
:class:`NativeChain` is the plant's model with ``ClosedChain``'s methods, or ``PointContactChain``'s for the
point-contact grasp (the controllers' nominal model, :func:`dualarm.controllers.nominal_model.nominal_chain`);
:class:`NativePlant` steps it like ``dualarm_plant.Plant``. The C structs are opaque buffers here (their sizes come from the library).
Errors are the plant package's: ``UnreachablePoseError``, ``SingularPoseError``, ``NonFiniteError``,
and ``ValueError`` for a bad parameter or step size.

>>> plant = NativePlant(PlantConfig())                      # doctest: +SKIP
>>> plant.step(tau, np.zeros(6), 1e-3); plant.outputs()[:3]  # doctest: +SKIP
"""

from __future__ import annotations

import ctypes
from functools import lru_cache

import numpy as np
from dualarm_plant import (NonFiniteError, Plant, PlantConfig, PlantParams, PlantState, RigidObject,
                           SingularPoseError, UnreachablePoseError, flat)

from dualarm_fmu.native_build import NativeBuildError, model_library

_MESSAGE_SIZE = 512
_ERRORS = {1: UnreachablePoseError, 2: SingularPoseError, 3: NonFiniteError, 4: ValueError}
_D = ctypes.POINTER(ctypes.c_double)
_P = ctypes.c_void_p


@lru_cache(maxsize=1)
def _checked_library() -> tuple[str, str]:
    """The model library's path and sha256, checked against its build record before it is first loaded
    (:func:`dualarm_fmu.native_build.model_library`: rebuilt when damaged), once per process."""
    path, digest = model_library()
    return str(path), digest


def loaded_library_sha256() -> str | None:
    """The sha256 of the model library this process loaded, or None if it loaded none."""
    return _checked_library()[1] if _checked_library.cache_info().currsize else None


@lru_cache(maxsize=1)
def _fast_library() -> ctypes.CDLL:
    """A second handle on the model library whose functions keep ``argtypes`` unset (no per-call argument
    conversion): for :class:`NativeChain`'s hot path, where every argument is already a ctypes object."""
    lib = ctypes.CDLL(_checked_library()[0])
    for name in ("da_chain_evaluate", "da_chain_zddot", "da_pc_evaluate", "da_pc_zddot"):
        getattr(lib, name).restype = ctypes.c_int
    for name in ("da_chain_joint_rates", "da_chain_reference_torques", "da_chain_contact_torques",
                 "da_chain_wrenches", "da_pc_joint_rates", "da_pc_reference_torques", "da_pc_contact_torques",
                 "da_pc_wrenches"):
        getattr(lib, name).restype = None
    return lib


@lru_cache(maxsize=1)
def library() -> ctypes.CDLL:
    """The compiled model (built into the cache on first use, checked before it is loaded; raises
    NativeBuildError without a compiler)."""
    lib = ctypes.CDLL(_checked_library()[0])
    status_fns = {"da_check_parameters": [_D], "da_chain_evaluate": [_P, _D, _D, _P],
                  "da_chain_zddot": [_P, _D, _D], "da_pc_evaluate": [_P, _D, _D, _D, _P], "da_pc_zddot": [_P, _D, _D],
                  "da_plant_init": [_P, _D], "da_plant_step": [_P, _D, _D, ctypes.c_double],
                  "da_plant_outputs": [_P, _D], "da_plant_set": [_P, ctypes.c_double, _D, _D, _D]}
    for name, args in status_fns.items():
        fn = getattr(lib, name)
        fn.argtypes = [*args, ctypes.c_char_p, ctypes.c_size_t]
        fn.restype = ctypes.c_int
    for name, args in {"da_chain_init": [_P, _D], "da_chain_wrenches": [_P, _P, _D, _D, _D],
                       "da_chain_joint_rates": [_P, _D, _D], "da_chain_reference_torques": [_P, _P, _D, _D, _D],
                       "da_chain_contact_torques": [_P, _P, _D, _D], "da_pc_wrenches": [_P, _P, _D, _D],
                       "da_pc_joint_rates": [_P, _D, _D], "da_pc_reference_torques": [_P, _D, _D, _D],
                       "da_pc_contact_torques": [_P, _D, _D]}.items():
        fn = getattr(lib, name)
        fn.argtypes, fn.restype = args, None
    for name in ("da_chain_condition", "da_pc_condition"):
        getattr(lib, name).argtypes, getattr(lib, name).restype = [_P, _P], ctypes.c_double
    lib.da_plant_state.argtypes, lib.da_plant_state.restype = [_P, ctypes.POINTER(ctypes.c_double), _D, _D, _D], None
    lib.da_plant_state_size.argtypes, lib.da_plant_state_size.restype = [_P], ctypes.c_int
    for name in ("da_chain_size", "da_chain_state_size", "da_pc_state_size", "da_plant_size"):
        getattr(lib, name).restype = ctypes.c_size_t
    return lib


def _vector(values, size: int) -> ctypes.Array:
    array = np.ascontiguousarray(values, dtype=float).reshape(size)
    return (ctypes.c_double * size)(*array.tolist())


def raise_for_status(status: int, message: ctypes.Array) -> None:
    if status:
        raise _ERRORS.get(status, RuntimeError)(message.value.decode("utf-8", "replace"))


def parameter_vector(config: PlantConfig) -> ctypes.Array:
    """The parameters of ``config`` in ``flat.PARAMETERS`` order, as the C model takes them."""
    values = flat.flatten(config)
    return _vector([values[s.name] for s in flat.PARAMETERS], len(flat.PARAMETERS))


class NativeChain:
    """The plant model of ``params`` in C, with :class:`dualarm_plant.ClosedChain`'s methods on a state (or
    :class:`dualarm_plant.point_contact.PointContactChain`'s, for ``params.grasp == "point_contact"``).

    ``terms(z, dz, q)`` evaluates the model into an opaque C state (a ctypes array; the rigid grasp derives
    q from z and ignores it, the point contact needs the measured joint angles); ``joint_rates``,
    ``reference_torques`` and ``contact_torques`` (each (2, 3), as ``ClosedChain``'s), ``zddot`` (3,),
    ``wrenches`` (6,) and ``condition`` use one. Shapes and units are ``ClosedChain``'s.

    These are the controllers' hot path (several calls a control step): the per-call functions come from
    a second handle on the library whose ``argtypes`` stay unset, every argument is a ctypes object made
    once, inputs are copied into buffers allocated once, and each result is returned as a new array.

    Attributes
    ----------
    params : PlantParams
    body : RigidObject  the object (``body.wrench``), as ``ClosedChain.body``

    Raises
    ------
    NativeBuildError
        Without a C compiler.
    ValueError
        If the C rejects a parameter.
    """

    def __init__(self, params: PlantParams) -> None:
        checked, lib = library(), _fast_library()
        self.params = params
        self.body = RigidObject(params)
        self._message = ctypes.create_string_buffer(_MESSAGE_SIZE)
        self._message_size = ctypes.c_size_t(_MESSAGE_SIZE)
        self._chain = ctypes.create_string_buffer(checked.da_chain_size())
        p = parameter_vector(PlantConfig(params=params))
        raise_for_status(checked.da_check_parameters(p, self._message, _MESSAGE_SIZE), self._message)
        checked.da_chain_init(self._chain, p)
        self.point_contact = params.point_contact
        kind = "pc" if self.point_contact else "chain"
        # A state as an array of doubles (the struct holds only doubles): cheaper to make than a string buffer.
        size = (checked.da_pc_state_size if self.point_contact else checked.da_chain_state_size)()
        self._State = ctypes.c_double * -(-size // ctypes.sizeof(ctypes.c_double))
        self._evaluate, self._zddot = getattr(lib, f"da_{kind}_evaluate"), getattr(lib, f"da_{kind}_zddot")
        self._joint_rates = getattr(lib, f"da_{kind}_joint_rates")
        self._reference_torques = getattr(lib, f"da_{kind}_reference_torques")
        self._contact_torques = getattr(lib, f"da_{kind}_contact_torques")
        self._wrenches = getattr(lib, f"da_{kind}_wrenches")
        self._condition = getattr(checked, f"da_{kind}_condition")
        self._model = () if self.point_contact else (self._chain,)   # the rigid products take the chain too
        self._in = (ctypes.c_double * 18)()           # inputs: two object-space vectors, 6 torques, 6 joint angles
        self._a = (ctypes.c_double * 3).from_buffer(self._in)
        self._b = (ctypes.c_double * 3).from_buffer(self._in, 24)
        self._tau = (ctypes.c_double * 6).from_buffer(self._in, 48)
        self._q = (ctypes.c_double * 6).from_buffer(self._in, 96)
        self._in_a, self._in_b = np.ctypeslib.as_array(self._a), np.ctypeslib.as_array(self._b)
        self._in_tau, self._in_q = np.ctypeslib.as_array(self._tau), np.ctypeslib.as_array(self._q)
        self._out = (ctypes.c_double * 6)()
        self._out3 = (ctypes.c_double * 3).from_buffer(self._out)
        self._out_array = np.ctypeslib.as_array(self._out)
        self._out_arms = self._out_array.reshape(2, 3)

    @property
    def handle(self) -> ctypes.Array:
        """The C chain (``DaChain``) the products take, for bindings of other C on this model."""
        return self._chain

    def new_state(self) -> ctypes.Array:
        """A zeroed buffer for one state of this grasp's terms (what :meth:`terms` returns)."""
        return self._State()

    def terms(self, z, dz, q=None) -> ctypes.Array:
        """The model's torque-independent terms at pose z (3,), velocity dz (3,) and joint angles q (6,), as an
        opaque C state (the rigid grasp ignores q; the point contact needs it).

        Raises
        ------
        UnreachablePoseError, SingularPoseError
            As :meth:`dualarm_plant.ClosedChain.terms` (and ``PointContactChain.terms``).
        """
        state = self.new_state()
        self._in_a[:] = z
        self._in_b[:] = dz
        if self.point_contact:
            if q is None:
                raise ValueError("the point-contact model needs the joint angles q (6,): they are states of their own")
            self._in_q[:] = np.ravel(q)
            status = self._evaluate(self._chain, self._a, self._b, self._q, state, self._message, self._message_size)
        else:
            status = self._evaluate(self._chain, self._a, self._b, state, self._message, self._message_size)
        if status:
            raise_for_status(status, self._message)
        return state

    def joint_rates(self, terms: ctypes.Array, y) -> np.ndarray:
        """``A y`` (2, 3), rad/s, for an object-space vector y (3,)."""
        self._in_a[:] = y
        self._joint_rates(terms, self._a, self._out)
        return self._out_arms.copy()

    def reference_torques(self, terms: ctypes.Array, dz_r, ddz_r) -> np.ndarray:
        """``H qddot_r + C qdot_r + G`` (2, 3), N m, for the object-space reference motion ``dz_r``, ``ddz_r`` (3,)."""
        self._in_a[:] = dz_r
        self._in_b[:] = ddz_r
        self._reference_torques(*self._model, terms, self._a, self._b, self._out)
        return self._out_arms.copy()

    def contact_torques(self, terms: ctypes.Array, F_z) -> np.ndarray:
        """``J_B^T E^+ F_z`` (2, 3), N m, for the total object wrench ``F_z`` (3,), (N, N, N m)."""
        self._in_a[:] = F_z
        self._contact_torques(*self._model, terms, self._a, self._out)
        return self._out_arms.copy()

    def zddot(self, terms: ctypes.Array, tau_net) -> np.ndarray:
        """Object acceleration (3,) for joint torques minus disturbances ``tau_net`` (6,), N m."""
        self._in_tau[:] = np.ravel(tau_net)
        status = self._zddot(terms, self._tau, self._out3, self._message, self._message_size)
        if status:
            raise_for_status(status, self._message)
        return self._out_array[:3].copy()

    def wrenches(self, terms: ctypes.Array, zddot, tau_net) -> np.ndarray:
        """Contact wrenches on the object (6,), (N, N, N m) per arm, for ``zddot`` (3,) and ``tau_net`` (6,)
        (the point contact's follow from zddot alone)."""
        self._in_a[:] = zddot
        if self.point_contact:
            self._wrenches(self._chain, terms, self._a, self._out)
        else:
            self._in_tau[:] = np.ravel(tau_net)
            self._wrenches(self._chain, terms, self._a, self._tau, self._out)
        return self._out_array.copy()

    def condition(self, terms: ctypes.Array) -> float:
        """Worst arm Jacobian condition number (Frobenius norm)."""
        return float(self._condition(self._chain, terms))


class NativePlant:
    """``dualarm_plant.Plant`` in C: ``step(tau, tau_d, h)``, ``get_state``/``set_state`` (``PlantState``, as
    ``Plant``'s; ``x`` has ``state_size`` entries) and ``outputs()`` (31,) in ``flat.OUTPUTS`` order."""

    def __init__(self, config: PlantConfig | None = None) -> None:
        self._lib = lib = library()
        self._message = ctypes.create_string_buffer(_MESSAGE_SIZE)
        self._plant = ctypes.create_string_buffer(lib.da_plant_size())
        raise_for_status(lib.da_plant_init(self._plant, parameter_vector(config or PlantConfig()), self._message,
                                 _MESSAGE_SIZE), self._message)
        self.state_size = int(lib.da_plant_state_size(self._plant))

    def step(self, tau, tau_d, h: float) -> None:
        """Advance by h s with tau (6,) and tau_d (6,), N m, held; raises as ``Plant.step`` (state kept)."""
        raise_for_status(self._lib.da_plant_step(self._plant, _vector(tau, 6), _vector(tau_d, 6), float(h), self._message,
                                       _MESSAGE_SIZE), self._message)

    def set_state(self, state: PlantState) -> None:
        """Restore a snapshot (``PlantState``, as ``Plant.set_state``): checked as after a step; raises as ``step``."""
        x = np.asarray(state.x, dtype=float).ravel()
        if x.size != self.state_size:
            raise ValueError(f"this plant's state has {self.state_size} entries, got {x.size}")
        raise_for_status(self._lib.da_plant_set(self._plant, float(state.t), _vector(x, x.size), _vector(state.tau, 6),
                                                _vector(state.tau_d, 6), self._message, _MESSAGE_SIZE), self._message)

    def get_state(self) -> PlantState:
        """A snapshot (``PlantState``: t, x = [z, dz] or [z, dz, q], the held tau and tau_d), as ``Plant.get_state``."""
        t, x, tau, tau_d = ctypes.c_double(), (ctypes.c_double * 12)(), (ctypes.c_double * 6)(), (ctypes.c_double * 6)()
        self._lib.da_plant_state(self._plant, ctypes.byref(t), x, tau, tau_d)
        return PlantState(t=t.value, x=np.array(x)[:self.state_size], tau=np.array(tau), tau_d=np.array(tau_d))

    def outputs(self) -> np.ndarray:
        """The 31 outputs at the current time."""
        out = (ctypes.c_double * flat.OUTPUT_SIZE)()
        raise_for_status(self._lib.da_plant_outputs(self._plant, out, self._message, _MESSAGE_SIZE), self._message)
        return np.array(out)


def stepping_plant(config: PlantConfig) -> "NativePlant | Plant":
    """The plant of ``config`` to step in this process: the C one (same numbers, 20x faster), or the numpy
    ``Plant`` where no C compiler is available. Both take ``set_state``/``step``/``get_state``."""
    try:
        return NativePlant(config)
    except NativeBuildError:
        return Plant(config)
