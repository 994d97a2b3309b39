"""The plant's physical parameters: one frozen object for the whole dual-arm system.

Defaults are the geometry of ``docs/math.md``: the authors' links and
masses, links as uniform rods, arm 2's base at (1.6, 0) m, grasp points at
-0.25 / +0.25 m along the object's axis, hand angles theta + 35 deg and
theta + 75 deg, and a 1 kg, 0.5 x 0.1 m box.

Per-arm quantities are tuples indexed ``[arm][link]`` (arm 0 is the paper's arm 1).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

Triple = tuple[float, float, float]
Pair = tuple[float, float]

_LINK_LENGTHS: Triple = (1.0, 0.8, 0.6)
_LINK_MASSES: Triple = (1.5, 1.2, 1.0)


def _rod_inertia(mass: float, length: float) -> float:
    """Inertia of a uniform rod about its centre, kg m^2."""
    return mass * length**2 / 12.0


@dataclass(frozen=True)
class PlantParams:
    """Physical parameters of two planar 3R arms rigidly grasping one object.

    Attributes
    ----------
    link_lengths : ((3,), (3,)), m
        Joint-to-joint lengths of each arm's links.
    link_masses : ((3,), (3,)), kg
    link_com : ((3,), (3,)), m
        Distance from a link's proximal joint to its centre of mass, along the link.
    link_inertias : ((3,), (3,)), kg m^2
        Link inertia about its centre of mass (axis normal to the plane).
    bases : ((2,), (2,)), m
        World position of each arm's first joint.
    elbows : (2,), +1 or -1
        Sign of q2 on each arm's inverse-kinematics branch.
    grasp_points : ((2,), (2,)), m
        Contact point r_i of each hand in the object frame.
    hand_angles : (2,), rad
        alpha_i: hand angle phi_Ei = theta + alpha_i.
    object_mass : kg
    object_inertia : kg m^2
        About the object's centre of mass.
    object_size : (2,), m
        Width and height of the box (drawing only; the inertia is given separately).
    gravity : m/s^2
        Acting along -y.
    """

    link_lengths: tuple[Triple, Triple] = (_LINK_LENGTHS, _LINK_LENGTHS)
    link_masses: tuple[Triple, Triple] = (_LINK_MASSES, _LINK_MASSES)
    link_com: tuple[Triple, Triple] = (
        tuple(l / 2 for l in _LINK_LENGTHS),
        tuple(l / 2 for l in _LINK_LENGTHS),
    )
    link_inertias: tuple[Triple, Triple] = (
        tuple(_rod_inertia(m, l) for m, l in zip(_LINK_MASSES, _LINK_LENGTHS)),
        tuple(_rod_inertia(m, l) for m, l in zip(_LINK_MASSES, _LINK_LENGTHS)),
    )
    bases: tuple[Pair, Pair] = ((0.0, 0.0), (1.6, 0.0))
    elbows: tuple[int, int] = (-1, 1)
    grasp_points: tuple[Pair, Pair] = ((-0.25, 0.0), (0.25, 0.0))
    hand_angles: Pair = (math.radians(35.0), math.radians(75.0))
    object_mass: float = 1.0
    object_inertia: float = 1.0 * (0.5**2 + 0.1**2) / 12.0
    object_size: Pair = (0.5, 0.1)
    gravity: float = 9.81

    def scaled(self, mass_factor: float) -> "PlantParams":
        """Return a copy whose masses and inertias (links and object) are multiplied.

        This is the paper's "30 % uncertainty": the plant is the controller's
        nominal model with ``mass_factor = 1.3``. Lengths and centres of mass stay.
        """
        return self.scaled_by(link_masses=mass_factor, link_inertias=mass_factor,
                              object_mass=mass_factor, object_inertia=mass_factor)

    def scaled_by(self, **factors: float) -> "PlantParams":
        """Return a copy with each named field multiplied by its factor.

        Fields of shape ((3,), (3,)) or (2,) are scaled element-wise.
        ``scaled_by(link_masses=1.3, object_inertia=0.8)``.
        """
        changes = {}
        for name, factor in factors.items():
            if name not in _SCALABLE:
                raise ValueError(f"cannot scale {name!r}; scalable: {sorted(_SCALABLE)}")
            changes[name] = _scale(getattr(self, name), factor)
        return dataclasses.replace(self, **changes)


_SCALABLE = {"link_masses", "link_inertias", "link_com", "link_lengths",
             "object_mass", "object_inertia", "gravity"}


def _scale(value, factor: float):
    if isinstance(value, tuple):
        return tuple(_scale(v, factor) for v in value)
    return value * factor


@dataclass(frozen=True)
class InitialState:
    """Object pose and velocity at t = 0.

    Attributes
    ----------
    z : (3,), (m, m, rad)
        Object centre x, y and angle theta. Default: the paper's start pose.
    dz : (3,), (m/s, m/s, rad/s)
    """

    z: Triple = (0.54, 1.4, 0.0)
    dz: Triple = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class IntegratorSettings:
    """Fixed-step RK4 between communication points.

    Attributes
    ----------
    step : s
        Largest internal step; a communication step is split into
        ``ceil(h / step)`` equal RK4 steps.
    max_condition : 1
        The plant refuses to step into a pose whose worst arm Jacobian condition
        number exceeds this (a pose this close to a singularity needs torques the
        model cannot trust).
    """

    step: float = 1e-3
    max_condition: float = 1e3


@dataclass(frozen=True)
class PlantConfig:
    """Everything the plant FMU is parameterised by."""

    params: PlantParams = field(default_factory=PlantParams)
    initial: InitialState = field(default_factory=InitialState)
    integrator: IntegratorSettings = field(default_factory=IntegratorSettings)
