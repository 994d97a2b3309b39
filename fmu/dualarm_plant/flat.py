"""The plant's FMU variables as flat scalars: ``PlantConfig <-> {name: float}``, inputs and outputs.

One table serves the FMU slave (it declares these variables) and the runner (it sets parameters
by these names). Names are FMI structured names with 1-based indices: ``link_lengths[i,j]`` is
arm i's link j, ``tau[k]`` is joint k of the flat 6-vector (arm 1 joints 1-3, then arm 2).

>>> values = flatten(PlantConfig())
>>> values["link_lengths[1,2]"], values["z0[2]"]
(0.8, 1.4)
>>> unflatten({"gravity": 0.0}).params.gravity
0.0
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import Mapping

import numpy as np

from .closed_chain import ClosedChain
from .errors import UnreachablePoseError
from .params import InitialState, IntegratorSettings, PlantConfig, PlantParams
from .plant import PlantOutputs

# SI base-unit exponents of every unit used below (for the model description's UnitDefinitions).
UNITS: dict[str, dict[str, int]] = {
    "m": {"m": 1},
    "kg": {"kg": 1},
    "s": {"s": 1},
    "rad": {"rad": 1},
    "kg.m2": {"kg": 1, "m": 2},
    "m/s": {"m": 1, "s": -1},
    "m/s2": {"m": 1, "s": -2},
    "rad/s": {"rad": 1, "s": -1},
    "rad/s2": {"rad": 1, "s": -2},
    "N": {"kg": 1, "m": 1, "s": -2},
    "N.m": {"kg": 1, "m": 2, "s": -2},
}

_ARM = ("arm 1", "arm 2")
_LINK = ("link 1", "link 2", "link 3")
_XY = ("x", "y")
_POSE = ("x", "y", "theta")
_JOINT = tuple(f"arm {a} joint {j}" for a in (1, 2) for j in (1, 2, 3))


@dataclass(frozen=True)
class Scalar:
    """One FMU variable.

    Attributes
    ----------
    name : FMI structured name, e.g. ``link_lengths[1,2]``
    unit : key of :data:`UNITS`, or "" if dimensionless
    description : what it is, ending with its unit in brackets
    """

    name: str
    unit: str
    description: str


@dataclass(frozen=True)
class Field:
    """One field of :class:`PlantConfig`, flattened to scalars in C order.

    Attributes
    ----------
    group : "params", "initial" or "integrator" (attribute of PlantConfig)
    attr : attribute of that group
    stem : FMU name before the index, e.g. ``z0`` for ``initial.z``
    labels : per axis, a label for each index (empty for a scalar)
    units : unit of each element along the last axis (one entry: all elements)
    description : what the field is
    check : "positive", "nonnegative", "sign" (+1 or -1), "above_one", "code" (one of ``codes``' numbers)
        or "" (any finite value)
    codes : for a field whose value is a name (check "code"): (name, number) pairs, the number being the
        FMU variable's value for that name
    """

    group: str
    attr: str
    stem: str
    labels: tuple[tuple[str, ...], ...]
    units: tuple[str, ...]
    description: str
    check: str = ""
    codes: tuple[tuple[str, float], ...] = ()

    @property
    def meaning(self) -> str:
        """The description, with the names of the codes (``grasp model (0 = rigid, 1 = point_contact)``)."""
        codes = ", ".join(f"{number:g} = {name}" for name, number in self.codes)
        return f"{self.description} ({codes})" if codes else self.description

    @property
    def shape(self) -> tuple[int, ...]:
        """Shape of the field's value."""
        return tuple(len(axis) for axis in self.labels)

    def scalars(self) -> list[Scalar]:
        """The field's FMU variables, in C order."""
        if not self.labels:
            return [Scalar(self.stem, self.units[0], f"{self.meaning} [{self.units[0] or '1'}]")]
        out = []
        for index in itertools.product(*(range(len(axis)) for axis in self.labels)):
            unit = self.units[index[-1] % len(self.units)]
            where = ", ".join(axis[i] for axis, i in zip(self.labels, index))
            name = f"{self.stem}[{','.join(str(i + 1) for i in index)}]"
            out.append(Scalar(name, unit, f"{self.description}, {where} [{unit or '1'}]"))
        return out


FIELDS: tuple[Field, ...] = (
    Field("params", "link_lengths", "link_lengths", (_ARM, _LINK), ("m",), "joint-to-joint link length", "positive"),
    Field("params", "link_masses", "link_masses", (_ARM, _LINK), ("kg",), "link mass", "positive"),
    Field("params", "link_com", "link_com", (_ARM, _LINK), ("m",),
          "distance from a link's proximal joint to its centre of mass", "nonnegative"),
    Field("params", "link_inertias", "link_inertias", (_ARM, _LINK), ("kg.m2",),
          "link inertia about its centre of mass", "nonnegative"),
    Field("params", "bases", "bases", (_ARM, _XY), ("m",), "world position of the arm's first joint"),
    Field("params", "elbows", "elbows", (_ARM,), ("",), "sign of q2 on the arm's inverse-kinematics branch (+1 or -1)",
          "sign"),
    Field("params", "grasp_points", "grasp_points", (_ARM, _XY), ("m",), "hand contact point in the object frame"),
    Field("params", "hand_angles", "hand_angles", (_ARM,), ("rad",),
          "hand angle offset alpha_i (phi_Ei = theta + alpha_i)"),
    Field("params", "object_mass", "object_mass", (), ("kg",), "object mass", "positive"),
    Field("params", "object_inertia", "object_inertia", (), ("kg.m2",),
          "object inertia about its centre of mass", "positive"),
    Field("params", "object_size", "object_size", (("width", "height"),), ("m",),
          "object box size (drawing; the width is the point contact's L)", "nonnegative"),
    Field("params", "gravity", "gravity", (), ("m/s2",), "gravitational acceleration, along -y", "nonnegative"),
    Field("initial", "z", "z0", (_POSE,), ("m", "m", "rad"), "initial object pose"),
    Field("initial", "dz", "dz0", (_POSE,), ("m/s", "m/s", "rad/s"), "initial object velocity"),
    Field("integrator", "step", "integrator_step", (), ("s",),
          "largest internal RK4 step; a communication step h is split into ceil(h / step) equal steps", "positive"),
    Field("integrator", "max_condition", "max_condition", (), ("",),
          "largest arm Jacobian condition number the plant steps into (else it discards the step)", "above_one"),
    # The grasp model (structural: the point contact's state has the joint angles too) and its options.
    Field("params", "grasp", "grasp", (), ("",), "grasp model", "code", (("rigid", 0.0), ("point_contact", 1.0))),
    Field("params", "point_contact_E", "point_contact_E", (), ("",),
          "point contact: sign of E(3,4) L/2 in the grasp matrix", "code", (("corrected", -1.0), ("printed", 1.0))),
    Field("params", "point_contact_Y2", "point_contact_Y2", (), ("",),
          "point contact: arm 2's tangential offset Y2 with cos(theta), or sin(theta) as the authors' code",
          "code", (("corrected", 0.0), ("printed", 1.0))),
    Field("initial", "q", "q0", (_JOINT,), ("rad",),
          "initial joint angle, used by the point contact only (its joint angles are states)"),
)

PARAMETERS: tuple[Scalar, ...] = tuple(s for f in FIELDS for s in f.scalars())


@dataclass(frozen=True)
class Signal:
    """A vector input or output of the FMU.

    Attributes
    ----------
    key : name stem (``tau``) and key of ``dualarm.fmi.PlantFMU.OUTPUTS``
    units : unit of each element (one entry: all elements)
    description : what it is
    size : number of elements; 1 gives a scalar variable named ``key`` (no index)
    """

    key: str
    size: int
    units: tuple[str, ...]
    description: str

    def scalars(self) -> list[Scalar]:
        """The signal's FMU variables, ``key[1]``..``key[size]``."""
        if self.size == 1:
            return [Scalar(self.key, self.units[0], f"{self.description} [{self.units[0] or '1'}]")]
        out = []
        for k in range(self.size):
            unit = self.units[k % len(self.units)]
            out.append(Scalar(f"{self.key}[{k + 1}]", unit, f"{self.description}, element {k + 1} [{unit or '1'}]"))
        return out


INPUTS: tuple[Signal, ...] = (
    Signal("tau", 6, ("N.m",), "joint torque, arm 1 joints 1-3 then arm 2"),
    Signal("tau_d", 6, ("N.m",), "external disturbance torque (opposes tau), arm 1 joints 1-3 then arm 2"),
)

# In the order of PlantOutputs' fields (output_values relies on it).
OUTPUTS: tuple[Signal, ...] = (
    Signal("z", 3, ("m", "m", "rad"), "object pose x, y, theta"),
    Signal("dz", 3, ("m/s", "m/s", "rad/s"), "object velocity"),
    Signal("ddz", 3, ("m/s2", "m/s2", "rad/s2"), "object acceleration"),
    Signal("q", 6, ("rad",), "joint angle, arm 1 joints 1-3 then arm 2"),
    Signal("dq", 6, ("rad/s",), "joint rate, arm 1 joints 1-3 then arm 2"),
    Signal("F", 6, ("N", "N", "N.m"), "wrench of each arm on the object (fx, fy, moment), arm 1 then arm 2"),
    Signal("Fz", 3, ("N", "N", "N.m"), "total wrench at the object centre, E F"),
    Signal("condition", 1, ("",), "worst arm Jacobian condition number (Frobenius norm)"),
)

OUTPUT_SIZE = sum(s.size for s in OUTPUTS)


def output_values(outputs: PlantOutputs) -> list[float]:
    """The plant's outputs as OUTPUT_SIZE floats in :data:`OUTPUTS` order.

    For callers that hold a ``PlantOutputs``; the FMU slave takes ``Plant.output_floats()``, the
    same floats without the arrays. The order is spelled out rather than looped (a list built
    from ``tolist`` is about 3 times faster than a numpy concatenate here);
    ``tests/test_fmu_flat.py`` checks it against :data:`OUTPUTS` and ``Plant.output_floats``.
    """
    o = outputs
    return [*o.z.tolist(), *o.dz.tolist(), *o.ddz.tolist(), *o.q.tolist(), *o.dq.tolist(), *o.F.tolist(),
            *o.Fz.tolist(), float(o.condition)]


def initialization_failed(t: float, exc: BaseException) -> str:
    """What the FMU says when its parameters or initial pose are refused at time t (s)."""
    return f"initialization at t = {t:.9g} s failed: {type(exc).__name__}: {exc}"


def step_refused(t: float, reason: str) -> str:
    """What the FMU says when it cannot step at all from time t (s) (not initialized, or it failed)."""
    return f"doStep from t = {t:.9g} s refused: {reason}"


def step_discarded(t: float, h: float, exc: BaseException) -> str:
    """What the FMU says when the plant refuses the step from t by h (s); the state is kept."""
    return f"doStep from t = {t:.9g} s with h = {h!r} s discarded, state kept: {type(exc).__name__}: {exc}"


def flatten(config: PlantConfig) -> dict[str, float]:
    """FMU parameter name -> value for every quantity of ``config`` (units as in :data:`PARAMETERS`).

    ``q0`` is ``config.initial.q``; when that is None, the joint angles that place the hands at their grasp
    points at ``z0`` (inverse kinematics), which are the rigid grasp's at t = 0 (the rigid FMU does not use
    them; where ``z0`` is out of reach they are the default configuration's).

    Raises UnreachablePoseError for a point contact without ``initial.q`` whose ``z0`` is out of reach.
    """
    values: dict[str, float] = {}
    for f in FIELDS:
        raw = getattr(getattr(config, f.group), f.attr)
        if f.codes:
            raw = dict(f.codes)[raw]
        elif f.attr == "q" and raw is None:
            raw = _joint_angles_at_start(config)
        flat = np.asarray(raw, dtype=float).reshape(-1)
        for scalar, value in zip(f.scalars(), flat, strict=True):
            values[scalar.name] = float(value)
    return values


def _joint_angles_at_start(config: PlantConfig) -> tuple[float, ...]:
    """The joint angles holding the hands at their grasp points at ``config.initial.z`` (6 floats)."""
    try:
        return tuple(ClosedChain(config.params).configuration(np.asarray(config.initial.z, dtype=float))
                     .reshape(6).tolist())
    except UnreachablePoseError:
        if config.params.point_contact:
            raise UnreachablePoseError("the point contact's initial joint angles (initial.q) are not given, and "
                                       f"the hands cannot reach their grasp points at z0 = {list(config.initial.z)}"
                                       ) from None
        return _DEFAULT_Q0


_DEFAULT_Q0 = tuple(ClosedChain(PlantParams()).configuration(np.asarray(InitialState().z)).reshape(6).tolist())
_DEFAULTS = flatten(PlantConfig())


def input_starts() -> tuple[float, ...]:
    """Start values of the FMU's inputs (tau[1..6], tau_d[1..6]), N m: the torques that hold the default
    plant still at its start pose, so that a run with no inputs set keeps the object where it is.

    ``tau = b + J^T E^+ g_z`` at ``z0`` with ``dz = 0``: the arms' gravity torques plus the least-norm contact
    wrenches that carry the object's weight (``ClosedChain.reference_torques``, ``contact_torques``), so that
    ``M zddot = A^T (tau - b) - g_z = 0`` to round-off; the disturbances start at 0.
    """
    return _INPUT_STARTS


def _holding_torques(config: PlantConfig) -> tuple[float, ...]:
    chain = ClosedChain(config.params)
    still = np.zeros(3)
    terms = chain.terms(np.asarray(config.initial.z, dtype=float), still)
    weight = np.array([0.0, config.params.object_mass * config.params.gravity, 0.0])
    tau = chain.reference_torques(terms, still, still).reshape(6) + chain.contact_torques(terms, weight).reshape(6)
    return tuple(float(v) for v in tau)


_INPUT_STARTS = (*_holding_torques(PlantConfig()), *([0.0] * 6))


def unflatten(values: Mapping[str, float]) -> PlantConfig:
    """The PlantConfig with these parameter values; parameters not given keep their defaults.

    Raises
    ------
    ValueError
        Listing every unknown name and every value that is not finite or breaks its field's
        rule (lengths and masses positive, elbows +1 or -1, ...).
    """
    problems = [f"unknown parameter {name!r}" for name in values if name not in _DEFAULTS]
    merged = {**_DEFAULTS, **{k: v for k, v in values.items() if k in _DEFAULTS}}
    groups: dict[str, dict[str, object]] = {"params": {}, "initial": {}, "integrator": {}}
    for f in FIELDS:
        scalars = f.scalars()
        flat = []
        for s in scalars:
            try:
                value = float(merged[s.name])
            except (TypeError, ValueError):
                problems.append(f"{s.name}: expected a number, got {merged[s.name]!r}")
                value = math.nan
            else:
                value = _nearest_code(f, value)
                problem = _check(f.check, value, f.codes)
                if problem:
                    problems.append(f"{s.name}: expected {problem}, got {value!r}")
            flat.append(value)
        if f.check == "sign":
            flat = [int(v) if v in (-1.0, 1.0) else v for v in flat]
        if f.codes:
            flat = [next((name for name, number in f.codes if number == v), v) for v in flat]
        groups[f.group][f.attr] = _nest(flat, f.shape)
    if problems:
        raise ValueError("bad plant parameters: " + "; ".join(problems))
    if groups["params"]["grasp"] != "point_contact":
        groups["initial"]["q"] = None              # the rigid grasp's joint angles follow from z0
    return PlantConfig(params=PlantParams(**groups["params"]), initial=InitialState(**groups["initial"]),
                       integrator=IntegratorSettings(**groups["integrator"]))


def _nearest_code(field: Field, value: float) -> float:
    """A sign (+1 or -1) or a code's number within the field's range [least, greatest] read as the nearer one
    (the greater on a tie): a Real FMU parameter can only declare a range, and accepts all of it. Any other
    value is returned as it is."""
    if field.codes:
        numbers = sorted(number for _, number in field.codes)
    else:
        numbers = [-1.0, 1.0] if field.check == "sign" else []
    if not numbers or not numbers[0] <= value <= numbers[-1]:
        return value
    return min(reversed(numbers), key=lambda number: abs(number - value))


def _check(rule: str, value: float, codes: tuple[tuple[str, float], ...] = ()) -> str:
    """What ``value`` should have been under ``rule`` (and ``codes``, for rule "code"), or "" if it is fine."""
    if not math.isfinite(value):
        return "a finite number"
    if rule == "code" and value not in [number for _, number in codes]:
        return " or ".join(f"{number:g} ({name})" for name, number in codes)
    if rule == "positive" and not value > 0.0:
        return "a positive number"
    if rule == "nonnegative" and not value >= 0.0:
        return "a number >= 0"
    if rule == "sign" and value not in (-1.0, 1.0):
        return "+1 or -1"
    if rule == "above_one" and not value > 1.0:
        return "a number > 1"
    return ""


def _nest(flat: list, shape: tuple[int, ...]):
    """Tuples of ``shape`` from a C-ordered flat list (a scalar for shape ())."""
    if not shape:
        return flat[0]
    step = len(flat) // shape[0]
    if len(shape) == 1:
        return tuple(flat)
    return tuple(_nest(flat[i * step:(i + 1) * step], shape[1:]) for i in range(shape[0]))
