"""The plant's physical parameters: one frozen object for the whole dual-arm system.

Defaults are the geometry of ``docs/math.md``: the authors' links and
masses, links as uniform rods, arm 2's base at (1.6, 0) m, grasp points at
-0.25 / +0.25 m along the object's axis, hand angles theta + 35 deg and
theta + 75 deg, and a 1 kg, 0.5 x 0.1 m box.

Per-arm quantities are tuples indexed ``[arm][link]`` (arm 0 is the paper's arm 1).

Two grasp models (``PlantParams.grasp``): ``"rigid"`` (math.md: each hand welded to its grasp point, the
closed chain has 3 degrees of freedom) and ``"point_contact"`` (the authors' Simulink model, their
``dyna3.m``/``Cp_system_ref.m``/``Gp_system_ref.m``: each hand constrained only along the object's normal,
joint angles integrated from ``qdot = A zdot``; ``fmu/dualarm_plant/point_contact.py``).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

Triple = tuple[float, float, float]
Pair = tuple[float, float]
Sextuple = tuple[float, float, float, float, float, float]

#: The grasp models, and the two readings of the authors' code a point contact can take.
GRASPS = ("rigid", "point_contact")
READINGS = ("corrected", "printed")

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
        Width and height of the box (the inertia is given separately). The rigid grasp only draws it;
        the point contact's grasp matrix has the width as its L (the tangential forces' lever arm L/2).
    gravity : m/s^2
        Acting along -y.
    grasp : "rigid" | "point_contact"
        The grasp model (a structural choice: the point contact's state has the joint angles too).
    point_contact_E : "corrected" | "printed"
        Point contact only: E(3,4) = -L/2 ("corrected", as the authors' ``F_force.m`` has it) or +L/2
        ("printed", as their plant ``dyna3.m``, ``Gp_system*.m`` and controller have it). With
        "printed", E is singular wherever Y_1 = Y_2 (both hands at one tangential offset).
    point_contact_Y2 : "corrected" | "printed"
        Point contact only: arm 2's tangential offset ``Y_2 = (x - x_2) sin th - (y - y_2) cos th``
        ("corrected") or with ``sin th`` for ``cos th`` ("printed", their ``Y2_position.m``).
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
    grasp: str = "rigid"
    point_contact_E: str = "corrected"
    point_contact_Y2: str = "corrected"

    def __post_init__(self) -> None:
        for name, allowed in (("grasp", GRASPS), ("point_contact_E", READINGS), ("point_contact_Y2", READINGS)):
            if getattr(self, name) not in allowed:
                raise ValueError(f"{name}: expected one of {', '.join(allowed)}, got {getattr(self, name)!r}")

    @property
    def point_contact(self) -> bool:
        """Whether the grasp is the authors' point contact."""
        return self.grasp == "point_contact"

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
    q : (6,), rad, or None
        Joint angles at t = 0, arm 1 joints 1-3 then arm 2. Only the point contact has them as states
        of their own (the authors' Simulink integrator ``q``); None places the hands at their grasp
        points by inverse kinematics at ``z``. The rigid grasp derives them from ``z`` and ignores this.
    """

    z: Triple = (0.54, 1.4, 0.0)
    dz: Triple = (0.0, 0.0, 0.0)
    q: Sextuple | None = None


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
