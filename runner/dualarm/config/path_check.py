"""The path check: waypoints reachable and the sampled path clear of singular poses."""

from __future__ import annotations

import json
from collections.abc import Mapping

import numpy as np
from pydantic import ConfigDict, Field, ValidationError

from dualarm.trajectory import QuinticPath, TrajectorySettings
from dualarm_plant import ClosedChain, PlantError

from .fields import Seed, _Model
from .messages import _show
from .schema import PlantSection, UncertaintySection


_KINEMATIC_FIELDS = ("link_lengths", "bases", "elbows", "grasp_points", "hand_angles")


def _path_condition(chain: ClosedChain, z_d: np.ndarray) -> np.ndarray:
    """Worst arm Jacobian condition number at each pose of ``z_d`` (N, 3), at rest; raises PlantError."""
    evaluate, condition = chain.evaluate, chain.condition
    return np.array([condition(evaluate(x, y, theta, 0.0, 0.0, 0.0)) for x, y, theta in z_d.tolist()])


class _PathInputs(_Model):
    """What the path check depends on: the sections of an experiment that fix geometry and path."""

    model_config = ConfigDict(extra="ignore", frozen=True)

    seed: Seed | None = None
    plant: PlantSection = PlantSection()
    uncertainty: UncertaintySection = UncertaintySection()
    trajectory: TrajectorySettings = Field(default_factory=TrajectorySettings)


def _check_path(raw: Mapping, source: str) -> list[str]:
    """Waypoints reachable and the sampled path clear of singular poses, for nominal and plant geometry.

    Runs whenever the sections it needs are valid, even if other parts of the file are not
    (so these errors are listed with the rest). The path is sampled at 1000 points (2 ms apart
    on the paper's path), then 200 more around the worst sample, so a path that grazes a
    singular pose between samples is still caught.
    """
    try:
        inputs = _PathInputs.model_validate(raw)
    except ValidationError:
        return []     # reported by the full validation
    return [f"{source}: {problem}" for problem in _path_problems(inputs)]


#: Memo of :func:`_geometry_problems`: (trajectory JSON, kinematic fields, max_condition) -> problems.
#: The check depends on nothing else, so a sweep over masses, seeds or gains checks its path once.
_PATH_PROBLEMS: dict[tuple, list[tuple[str, str]]] = {}
_PATH_MEMO_SIZE = 256


def _path_problems(config: _PathInputs) -> list[str]:
    """The problems of :func:`_check_path`, each ``<key path>: expected ..., got ...``.

    None for the point contact: its joint angles are states, not inverse kinematics of the path, so no pose
    of the path is out of reach in advance (the plant refuses a singular pose when the run gets there).
    """
    if config.plant.grasp == "point_contact":
        return []
    limit = config.plant.max_condition
    nominal = config.plant.params()
    plant = config.uncertainty.perturb(nominal, config.seed)
    geometries = [("", nominal)]
    if any(getattr(nominal, f) != getattr(plant, f) for f in _KINEMATIC_FIELDS):
        geometries = [(" (nominal geometry)", nominal), (" (plant geometry)", plant)]
    path_key = json.dumps(config.trajectory.model_dump(mode="json"), sort_keys=True)
    errors: list[str] = []
    for which, params in geometries:
        key = (path_key, tuple(getattr(params, f) for f in _KINEMATIC_FIELDS), limit)
        if key not in _PATH_PROBLEMS:
            if len(_PATH_PROBLEMS) >= _PATH_MEMO_SIZE:
                _PATH_PROBLEMS.clear()
            _PATH_PROBLEMS[key] = _geometry_problems(config.trajectory, ClosedChain(params), limit)
        errors.extend(head + which + tail for head, tail in _PATH_PROBLEMS[key])
    return errors


def _geometry_problems(trajectory: TrajectorySettings, chain: ClosedChain, limit: float) -> list[tuple[str, str]]:
    """The path's problems on one geometry, each split where the geometry's name goes: (head, tail)."""
    problems: list[tuple[str, str]] = []
    for j, wp in enumerate(trajectory.waypoints):
        try:
            chain.configuration(np.asarray(wp, dtype=float))
        except PlantError as exc:
            problems.append((f"trajectory.waypoints[{j}]: expected a pose both arms can reach",
                             f", got {_show(list(wp))} ({exc})"))
    if problems:
        return problems
    path = QuinticPath(trajectory)
    t = np.linspace(0.0, path.duration, 1000)
    try:
        cond = _path_condition(chain, path.evaluate(t)[0])
        k = int(np.argmax(cond))
        t = np.concatenate([t, np.linspace(t[max(k - 1, 0)], t[min(k + 1, t.size - 1)], 200)])
        cond = np.concatenate([cond, _path_condition(chain, path.evaluate(t[1000:])[0])])
    except PlantError as exc:
        return [("trajectory: expected a path both arms can follow", f", got: {exc}")]
    k = int(np.argmax(cond))
    if not cond[k] <= limit:
        z_k = path.evaluate(t[k:k + 1])[0][0]
        problems.append(("trajectory: expected a path clear of singular poses",
                         f" (arm Jacobian condition <= plant.max_condition = {limit:g}), got condition "
                         f"{cond[k]:.3g} at t = {t[k]:.4f} s, z_d = {_show(z_k.round(6).tolist())}"))
    return problems
