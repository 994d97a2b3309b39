"""Predicted stability of each controller of an experiment: a linearised sampled-data model of the loop.

The model, per controller, at poses along the path (frozen time ``t_j``):

- plant: the one-period map ``x_{k+1} = f(x_k, tau_k)`` of the plant the experiment runs (perturbed
  parameters, the same RK4 sub-steps: ``ceil(h / plant_step)`` per period, torque held = zero-order
  hold), ``x = [z, dz]`` (6,), linearised by forward differences at the reference state
  ``x* = [z_d(t_j), dz_d(t_j)]`` and the torque that makes the real plant follow the path there
  (its inverse dynamics: ``f_0 + J_B^T E^+ (H_z zddot_d + g_z)`` with the plant's parameters);
- controller: its ``step`` linearised by forward differences in the measurement (``q``, ``dq`` from
  ``z``, ``dz`` by the plant's inverse kinematics) at the same instant, inside its boundary layers;
- controller state: a controller with ``linear_state(features)`` / ``set_linear_state(c, features)``
  (NN-FTSMC and its robust variant) exposes a small state ``c``. For an RBF network whose features
  hardly change over the motion (width 30 over centres in [-2, 2]: ``phi`` varies by < 1 % along
  the paper's path) that is its output ``d = W^T phi*`` at the pose's features ``phi*``: the model
  sets ``W = phi* d^T / ||phi*||^2`` (output ``d`` there), steps the controller and reads the next
  output ``phi*^T W_{k+1}``, so the step's update, whatever its law (gain, normalisation, gating,
  ordering), enters the model as it is coded. For the paper's law this is the integral term
  ``d_{k+1} = d_k - Gamma h ||phi*||^2 s_k`` of gain ``Gamma ||phi*||^2 ~ Gamma N``. A controller
  without these methods is taken as static (its ``step`` after ``reset``).

The closed loop ``[dx; d]_{k+1} = Phi [dx; d]_k`` has
``Phi = [[A_d + B_d L_x, B_d L_d], [D_x, D_d]]``; its spectral radius, over the modes that the plant
state sees and a joint torque disturbance excites (PBH tests; e.g. network outputs in the null
space of ``A^T``, which only squeeze the object, are left out), maximised over the poses, is the
verdict: stable below 1. ``max_period_s`` is where it crosses 1 as the control period grows (the
controller re-made for each period), ``max_gain`` the same for the adaptation gains at the
config's period, all gains of the controller's ``adaptation_gains`` scaled together (the value
reported is the first one's).

The verdict is local: it holds near the path (tracking errors inside the boundary layers); a
large initial error (the reaching phase) is outside it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np
from scipy.linalg import eig

from dualarm_plant import ClosedChain, Plant, PlantState

from .config import ControllerSpec, ExperimentConfig
from .controllers import Controller, Measurement, Reference
from .native_model import NativePlant, stepping_plant
from .trajectory import QuinticPath

#: Poses along the path the loop is linearised at (fractions of the path's duration).
POSE_FRACTIONS = (0.0, 0.25, 0.5, 0.75, 1.0)
#: Difference steps: pose (m, m, rad), velocity, torque (N m), network output.
STEP_Z, STEP_DZ, STEP_TAU, STEP_D = 1e-7, 1e-6, 1e-4, 1e-4
#: A mode counts if its eigenvector's plant part and its left eigenvector's torque input are above
#: this, relative (difference noise is ~1e-9; the modes left out are exactly 0 in exact arithmetic).
PBH_TOL = 1e-6
#: Searches: step factor of the bracket, relative width of the final interval, largest factor tried.
GROW, REL_TOL, MAX_FACTOR = 1.5, 1e-2, 64.0


@dataclass(frozen=True)
class Verdict:
    """The predictor's answer for one controller.

    Attributes
    ----------
    spectral_radius : largest modulus of the closed loop's eigenvalues at the config's period, over the poses
    stable : spectral_radius < 1
    max_period_s : largest control period (s) with a stable loop, the plant's RK4 step rule kept;
        None if none was found in [h / 64, 64 h]
    max_gain : largest stable value of the first adaptation gain at the config's period (the others
        scaled in proportion); None for a controller without adaptation
    worst_time_s : the pose (s along the path) with the largest spectral radius
    """

    spectral_radius: float
    stable: bool
    max_period_s: float | None
    max_gain: float | None
    worst_time_s: float

    def as_json(self) -> dict:
        """The ``--json`` entry: spectral_radius, stable, max_period_s, max_gain."""
        return {"spectral_radius": self.spectral_radius, "stable": self.stable, "max_period_s": self.max_period_s,
                "max_gain": self.max_gain}


class _Loop:
    """The linearised loop of one controller of one config, for any period and gain factor."""

    def __init__(self, config: ExperimentConfig, spec: ControllerSpec) -> None:
        if config.plant.grasp == "point_contact":
            raise NotImplementedError("the predictor's model is the rigid grasp's (state [z, dz], joint angles by "
                                      "inverse kinematics); the point-contact plant (state [z, dz, q]) is not modelled")
        self.config, self.spec = config, spec
        pc = config.plant_config()
        self.plant_config = pc
        self.chain = ClosedChain(pc.params)
        path = QuinticPath(config.trajectory)
        end = min(config.timing.duration, path.duration)           # path time, 0 at the start of the run
        self.times = [f * end for f in POSE_FRACTIONS]
        self.references = [tuple(a[0] for a in path.evaluate(np.array([t]))) for t in self.times]
        self._plant_cache: dict[float, list] = {}
        self._radius_cache: dict[tuple[float, float], tuple[float, float]] = {}

    # ---------------------------------------------------------------- plant
    def _plant_jacobians(self, plant: Plant | NativePlant, t: float, x: np.ndarray, tau: np.ndarray,
                         h: float) -> tuple[np.ndarray, np.ndarray]:
        """``A_d = df/dx`` (6, 6) and ``B_d = df/dtau`` (6, 6) of the one-period map at (x, tau)."""
        zero = np.zeros(6)

        def f(x_: np.ndarray, tau_: np.ndarray) -> np.ndarray:
            plant.set_state(PlantState(t=t, x=x_, tau=tau_, tau_d=zero))
            plant.step(tau_, zero, h)
            return plant.get_state().x

        steps = np.array([STEP_Z] * 3 + [STEP_DZ] * 3)
        J = _forward(lambda v: f(x + v[:6], tau + v[6:]), np.concatenate([steps, np.full(6, STEP_TAU)]))
        return J[:, :6], J[:, 6:]

    def _operating_torque(self, z: np.ndarray, dz: np.ndarray, ddz: np.ndarray) -> np.ndarray:
        """The torque (6,) with which the plant itself follows the path at (z, dz, ddz): its inverse dynamics."""
        chain = self.chain
        terms = chain.terms(z, dz)
        return (chain.reference_torques(terms, dz, ddz) + chain.contact_torques(terms, chain.body.wrench(ddz))).reshape(6)

    def _measurement(self, x: np.ndarray) -> Measurement:
        terms = self.chain.terms(x[:3], x[3:])
        return Measurement(z=x[:3].copy(), dz=x[3:].copy(), q=terms.q.reshape(6), dq=terms.dq.reshape(6))

    # ---------------------------------------------------------------- controller
    def _controller(self, h: float, gain_factor: float) -> Controller:
        settings = self.spec.settings
        names = getattr(self.spec.cls, "adaptation_gains", ())
        if names and gain_factor != 1.0:
            settings = settings.model_copy(update={n: getattr(settings, n) * gain_factor for n in names})
        ctrl = self.spec.cls(settings, self.config.nominal_params(), h)
        ctrl.reset()
        return ctrl

    def _controller_jacobian(self, ctrl: Controller, t: float, x: np.ndarray,
                             ref: Reference) -> tuple[np.ndarray, int]:
        """``d(tau, c_next)/d(x, c)`` ((6 + n), (6 + n)) of one controller step, ``c`` (n,) the controller's
        linear state (``linear_state``: e.g. network outputs at the pose's features; none for a static law)."""
        stateful = hasattr(ctrl, "linear_state")
        features = ctrl.network_features(self._measurement(x), ref) if stateful else ()
        n = len(ctrl.linear_state(features)) if stateful else 0

        def g(v: np.ndarray) -> np.ndarray:
            ctrl.reset()
            if stateful:
                ctrl.set_linear_state(v[6:], features)
            tau = np.asarray(ctrl.step(t, self._measurement(x + v[:6]), ref), dtype=float)
            return np.concatenate([tau, ctrl.linear_state(features)]) if stateful else tau

        steps = np.array([STEP_Z] * 3 + [STEP_DZ] * 3 + [STEP_D] * n)
        return _forward(g, steps), n

    # ---------------------------------------------------------------- the loop
    def radius(self, h: float, gain_factor: float = 1.0) -> tuple[float, float]:
        """Largest spectral radius over the poses, and the pose time, at period h and gain factor."""
        key = (h, gain_factor)
        if key not in self._radius_cache:
            self._radius_cache[key] = self._radius(h, gain_factor)
        return self._radius_cache[key]

    def _plant_maps(self, h: float) -> list[tuple[np.ndarray, np.ndarray]]:
        """``(A_d, B_d)`` at every pose for period h (cached: the gain search reuses them)."""
        if h not in self._plant_cache:
            plant = stepping_plant(self.plant_config)
            self._plant_cache[h] = [
                self._plant_jacobians(plant, t, np.concatenate([z, dz]), self._operating_torque(z, dz, ddz), h)
                for t, (z, dz, ddz) in zip(self.times, self.references)]
        return self._plant_cache[h]

    def _radius(self, h: float, gain_factor: float) -> tuple[float, float]:
        ctrl = self._controller(h, gain_factor)
        worst, worst_t = 0.0, self.times[0]
        for t, (z, dz, ddz), (A, B) in zip(self.times, self.references, self._plant_maps(h)):
            x = np.concatenate([z, dz])
            L, n = self._controller_jacobian(ctrl, t, x, Reference(z_d=z, dz_d=dz, ddz_d=ddz))
            Phi = np.zeros((6 + n, 6 + n))
            Phi[:6, :6] = A + B @ L[:6, :6]
            Phi[:6, 6:] = B @ L[:6, 6:]
            Phi[6:, :] = L[6:, :]
            r = _observed_radius(Phi, B)
            if r > worst:
                worst, worst_t = r, t
        return worst, worst_t


def _forward(f: Callable[[np.ndarray], np.ndarray], steps: np.ndarray) -> np.ndarray:
    """Jacobian of f at 0 by forward differences, one column per entry of ``steps`` (the maps are smooth
    at these scales: second-order terms are ~1e-7 of the first-order ones)."""
    f0 = f(np.zeros(len(steps)))
    cols = []
    for i, s in enumerate(steps):
        d = np.zeros(len(steps))
        d[i] = s
        cols.append((f(d) - f0) / s)
    return np.column_stack(cols)


def _observed_radius(Phi: np.ndarray, B: np.ndarray) -> float:
    """Largest |lambda| of Phi over the modes the plant state sees (C v != 0, C = [I_6, 0]) and that a
    torque at the plant input excites (w^H [B; 0] != 0), w and v the left and right eigenvectors."""
    lam, w, v = eig(Phi, left=True, right=True)
    Bw = np.zeros((Phi.shape[0], B.shape[1]))
    Bw[:6] = B
    Bn = np.linalg.norm(Bw)
    radius = 0.0
    for i in range(len(lam)):
        seen = np.linalg.norm(v[:6, i]) > PBH_TOL * np.linalg.norm(v[:, i])
        excited = np.linalg.norm(w[:, i].conj() @ Bw) > PBH_TOL * np.linalg.norm(w[:, i]) * Bn
        if seen and excited:
            radius = max(radius, abs(lam[i]))
    return float(radius)


def _boundary(stable: Callable[[float], bool], start: float) -> float | None:
    """Largest x with ``stable(x)`` in [start / MAX_FACTOR, start * MAX_FACTOR] by bracketing then bisection
    (the stable set taken as an interval from 0); None if even the smallest x is unstable."""
    lo = hi = start
    if stable(start):
        while stable(hi * GROW):
            hi *= GROW
            if hi > start * MAX_FACTOR:
                return hi
        lo, hi = hi, hi * GROW
    else:
        while not stable(lo / GROW):
            lo /= GROW
            if lo < start / MAX_FACTOR:
                return None
        lo, hi = lo / GROW, lo
    while hi - lo > REL_TOL * lo:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if stable(mid) else (lo, mid)
    return lo


def predict(config: ExperimentConfig, spec: ControllerSpec) -> Verdict:
    """The :class:`Verdict` of one controller of ``config``."""
    loop = _Loop(config, spec)
    h = config.timing.control_period
    radius, worst_t = loop.radius(h)
    max_period = _boundary(lambda p: loop.radius(p)[0] < 1.0, h)
    names = getattr(spec.cls, "adaptation_gains", ())
    max_gain = None
    if names:
        base = getattr(spec.settings, names[0])
        if base > 0.0:
            factor = _boundary(lambda g: loop.radius(h, g)[0] < 1.0, 1.0)
            max_gain = None if factor is None else factor * base
    return Verdict(spectral_radius=radius, stable=radius < 1.0, max_period_s=max_period, max_gain=max_gain,
                   worst_time_s=worst_t)


def predict_all(config: ExperimentConfig) -> dict[str, Verdict]:
    """Verdicts of every controller of ``config``, by name."""
    return {spec.name: predict(config, spec) for spec in config.controllers}


def predictions(config: ExperimentConfig) -> dict[str, dict]:
    """``{name: verdict as JSON (+ worst_time_s)}`` for metrics.json; a controller the model cannot be
    built for (e.g. a pose the plant refuses, a user controller that raises) gets ``{"error": ...}``."""
    out: dict[str, dict] = {}
    for spec in config.controllers:
        try:
            v = predict(config, spec)
        except Exception as exc:      # noqa: BLE001 - the prediction is advice; the run must go on
            out[spec.name] = {"error": f"{type(exc).__name__}: {exc}"}
        else:
            out[spec.name] = {**v.as_json(), "worst_time_s": v.worst_time_s}
    return out


def unstable_warnings(predicted: dict[str, dict]) -> list[str]:
    """One line per controller predicted unstable at the config's period."""
    return [f"{name}: predicted unstable at this control period (spectral radius {p['spectral_radius']:.4f} "
            f"at t = {p['worst_time_s']:.3g} s; largest stable period "
            + (f"{p['max_period_s'] * 1e3:.3g} ms)" if p["max_period_s"] is not None else "none found)")
            for name, p in predicted.items() if "error" not in p and not p["stable"]]


def _table(verdicts: dict[str, Verdict], period: float) -> str:
    lines = [f"control period {period * 1e3:g} ms",
             f"{'controller':<18} {'radius':>8} {'stable':>7} {'max period ms':>14} {'max gain':>10} {'worst t s':>10}"]
    for name, v in verdicts.items():
        mp = f"{v.max_period_s * 1e3:.4g}" if v.max_period_s is not None else "-"
        mg = f"{v.max_gain:.4g}" if v.max_gain is not None else "-"
        lines.append(f"{name:<18} {v.spectral_radius:8.4f} {str(v.stable):>7} {mp:>14} {mg:>10} {v.worst_time_s:10.3g}")
    return "\n".join(lines)


def cli_stability(args) -> int:
    """``dualarm stability FILE [--set K=V ...] [--json]``: the predicted stability of each controller.

    Exit codes: 0 (whatever the verdicts), 2 config error. A sweep block is ignored: the base config
    is analysed.
    """
    import json
    import sys

    from .config import ConfigError, load_experiment
    try:
        config = load_experiment(args.file, args.overrides or [])
    except ConfigError as exc:
        print("\n".join(exc.errors), file=sys.stderr)
        return 2
    if config.plant.grasp == "point_contact":
        out = predictions(config)       # each {"error": why not}
        if args.json:
            print(json.dumps({"controllers": out}))
        else:
            print("\n".join(f"{name}: not predicted: {p['error']}" for name, p in out.items()))
        return 0
    verdicts = predict_all(config)
    if args.json:
        print(json.dumps({"controllers": {name: v.as_json() for name, v in verdicts.items()}}))
    else:
        print(_table(verdicts, config.timing.control_period))
    return 0
