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

The slowest mode: the eigenvalue ``lambda`` of largest modulus (the spectral radius, at the worst pose)
grows or decays by ``|lambda|`` per period, so its amplitude doubles (``|lambda| > 1``) or halves in
``h ln 2 / |ln |lambda||`` seconds; it turns by ``arg lambda`` per period, i.e. it oscillates at
``|arg lambda| / (2 pi h)`` Hz (the Nyquist frequency for a period-2 alternation). A loop with
``|lambda| = 1 + 1e-5`` at 1 ms is "unstable, doubling in 69 s": unseen in a 3 s run.

The verdict is local: it holds near the path, with the sliding variables ``s``, ``s_0`` inside their
boundary layers, where the saturations are linear. Two checks say when a run leaves that range, each as a
plain note beside the verdict (``notes``), for controllers whose signals include ``s`` / ``s_0`` and whose
settings have ``boundary_layer`` / ``boundary_layer_0`` (FTSMC and the NN-FTSMCs):

- the start: a ``plant.initial.z`` off the path's first point puts the first step's sliding variables
  at ``start_layer_ratio`` x their layers (one controller step at the start state); past 1 the reaching
  phase is nonlinear (saturated switching terms, networks adapting on large errors), and a loop the model
  calls stable can diverge there (the paper's NN-FTSMC from the paper's offset at 0.8 ms);
- the disturbance: the linear model's own response to the run's disturbance ``tau_d(t)`` plus the
  controller's model error at the pose (its torque on the path minus the plant's need there: a constant
  push, as the nominal model is not the plant), over the first :data:`RESPONSE_STEPS` periods from rest on
  the path, at every pose where the model is stable, takes the sliding variables to
  ``disturbance_layer_ratio`` x their layers; past 1 the disturbance is large for the model (measured on
  paper_table1, disturbance x 1, 5, 10, 20: 0.23, 0.57, 1.01, 1.89 against 0.21, 0.47, 0.84, 3.2 simulated
  for FTSMC).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np
from scipy.linalg import eig

from dualarm_plant import ClosedChain, Plant, PlantState

from .config import ControllerSpec, ExperimentConfig
from .disturbance import make_disturbance
from .controllers import Controller, Measurement, Reference
from .native_model import NativePlant, stepping_plant
from .torque_need import path_torque
from .trajectory import QuinticPath

#: Poses along the path the loop is linearised at (fractions of the path's duration).
POSE_FRACTIONS = (0.0, 0.25, 0.5, 0.75, 1.0)
#: Difference steps: pose (m, m, rad), velocity, torque (N m), network output.
STEP_Z, STEP_DZ, STEP_TAU, STEP_D = 1e-7, 1e-6, 1e-4, 1e-4
#: A mode counts if its eigenvector's plant part and its left eigenvector's torque input are above
#: this, relative (difference noise is ~1e-9; the modes left out are exactly 0 in exact arithmetic).
PBH_TOL = 1e-6
#: Periods of the linear model's response to the disturbance (the disturbance note): 20 s at 1 ms.
RESPONSE_STEPS = 20000
#: Signals of the sliding variables and the settings of their boundary layers (the linear range checked).
LAYER_SIGNALS = (("s", "boundary_layer"), ("s_0", "boundary_layer_0"))
#: Searches: step factor of the bracket, relative width of the final interval, largest factor tried.
GROW, REL_TOL, MAX_FACTOR = 1.5, 1e-2, 64.0


@dataclass(frozen=True)
class Mode:
    """The slowest mode of the loop (the eigenvalue of largest modulus at the worst pose).

    Attributes
    ----------
    modulus : |lambda|, the spectral radius
    frequency_hz : |arg lambda| / (2 pi h), Hz
    period_s : h, the control period it was computed at
    """

    modulus: float
    frequency_hz: float
    period_s: float

    @property
    def time_s(self) -> float:
        """Doubling time (unstable) or halving time (stable) of its amplitude, s (inf at |lambda| = 1)."""
        rate = math.log(self.modulus) if self.modulus > 0.0 else -math.inf
        return math.inf if rate == 0.0 else self.period_s * math.log(2.0) / abs(rate)

    def describe(self) -> str:
        """``"unstable, doubling in 40 s (at 12 Hz)"`` / ``"stable, halving in 0.05 s (at 301 Hz)"``."""
        word = "unstable, doubling" if self.modulus > 1.0 else "stable, halving"
        if self.modulus == 1.0:
            return f"on the limit, neither growing nor decaying (at {self.frequency_hz:.3g} Hz)"
        return f"{word} in {_seconds(self.time_s)} (at {self.frequency_hz:.3g} Hz)"


def _seconds(x: float) -> str:
    return f"{x * 1e3:.3g} ms" if x < 0.1 else f"{x:.3g} s"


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
    mode : the slowest mode, :class:`Mode`
    start_offset : (m, rad) the largest position and angle offset of plant.initial.z from the path's start
    start_layer_ratio : the first step's largest |s| / layer (None: no layers known); 0 on the path
    disturbance_layer_ratio : the linear model's largest |s| / layer under the run's disturbance (None: no
        layers known, no disturbance, or no stable pose)
    notes : plain sentences on where the run leaves the range the model holds in (an off-path start inside it
        is noted too)
    in_range : the run stays where the model holds: on the path or a start inside the linear range, and no
        disturbance past it (False when an off-path start cannot be checked: no layers known)
    """

    spectral_radius: float
    stable: bool
    max_period_s: float | None
    max_gain: float | None
    worst_time_s: float
    mode: Mode
    start_offset: tuple[float, float] = (0.0, 0.0)
    start_layer_ratio: float | None = None
    disturbance_layer_ratio: float | None = None
    notes: tuple[str, ...] = ()
    in_range: bool = True

    def as_json(self) -> dict:
        """The ``--json`` entry: spectral_radius, stable, max_period_s, max_gain, the slowest mode, the range checks
        and the notes."""
        return {"spectral_radius": self.spectral_radius, "stable": self.stable, "max_period_s": self.max_period_s,
                "max_gain": self.max_gain, "slowest_mode": {
                    "modulus": self.mode.modulus, "frequency_hz": self.mode.frequency_hz,
                    ("doubling_time_s" if self.mode.modulus > 1.0 else "halving_time_s"): _finite_or_none(self.mode.time_s),
                    "description": self.mode.describe()},
                "start_offset": {"position_m": self.start_offset[0], "angle_rad": self.start_offset[1]},
                "start_layer_ratio": self.start_layer_ratio, "disturbance_layer_ratio": self.disturbance_layer_ratio,
                "in_range": self.in_range, "notes": list(self.notes)}


def _finite_or_none(x: float) -> float | None:
    return x if math.isfinite(x) else None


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
        #: per (period, gain factor): per pose (Phi, B, the layer rows of d(s / layer)/d(state), worst eigenvalue)
        self._loops: dict[tuple[float, float], list] = {}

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
        """``d(tau, c_next, s / layer)/d(x, c)`` ((6 + n + m), (6 + n)) of one controller step, ``c`` (n,) the
        controller's linear state (``linear_state``: e.g. network outputs at the pose's features; none for a
        static law), ``s / layer`` (m,) its sliding variables over their boundary layers (:func:`layer_rows`;
        m = 0 without them)."""
        stateful = hasattr(ctrl, "linear_state")
        features = ctrl.network_features(self._measurement(x), ref) if stateful else ()
        n = len(ctrl.linear_state(features)) if stateful else 0
        rows, widths = layer_rows(ctrl)

        def g(v: np.ndarray) -> np.ndarray:
            ctrl.reset()
            if stateful:
                ctrl.set_linear_state(v[6:], features)
            tau = np.asarray(ctrl.step(t, self._measurement(x + v[:6]), ref), dtype=float)
            layers = ctrl.diagnostics()[rows] / widths
            return np.concatenate([tau, ctrl.linear_state(features) if stateful else [], layers])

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
                self._plant_jacobians(plant, t, np.concatenate([z, dz]), path_torque(self.chain, z, dz, ddz), h)
                for t, (z, dz, ddz) in zip(self.times, self.references)]
        return self._plant_cache[h]

    def _radius(self, h: float, gain_factor: float) -> tuple[float, float]:
        worst, worst_t = 0.0, self.times[0]
        for t, (_, _, _, lam, _) in zip(self.times, self.loops(h, gain_factor)):
            if abs(lam) > worst:
                worst, worst_t = abs(lam), t
        return worst, worst_t

    def loops(self, h: float, gain_factor: float = 1.0) -> list[tuple[np.ndarray, np.ndarray, np.ndarray, complex,
                                                                      np.ndarray]]:
        """Per pose: ``Phi`` ((6 + n), (6 + n)), ``B`` (6, 6), the rows ``d(s / layer)/d(state)`` (m, (6 + n)), the
        observed eigenvalue of largest modulus and the model error (6,), N m: the controller's torque on the path
        minus the torque the plant needs there (the controller's nominal model is not the plant), at period h
        and gain factor."""
        key = (h, gain_factor)
        if key not in self._loops:
            ctrl = self._controller(h, gain_factor)
            out = []
            for t, (z, dz, ddz), (A, B) in zip(self.times, self.references, self._plant_maps(h)):
                x = np.concatenate([z, dz])
                L, n = self._controller_jacobian(ctrl, t, x, Reference(z_d=z, dz_d=dz, ddz_d=ddz))
                Phi = np.zeros((6 + n, 6 + n))
                Phi[:6, :6] = A + B @ L[:6, :6]
                Phi[:6, 6:] = B @ L[:6, 6 : 6 + n]
                Phi[6:, :] = L[6 : 6 + n, :]
                ctrl.reset()
                on_path = np.asarray(ctrl.step(t, self._measurement(x), Reference(z_d=z, dz_d=dz, ddz_d=ddz)), float)
                out.append((Phi, B, L[6 + n :, :], _observed_eigenvalue(Phi, B),
                            on_path - path_torque(self.chain, z, dz, ddz)))
            self._loops[key] = out
        return self._loops[key]

    # ---------------------------------------------------------------- where the model holds
    def start_layer_ratio(self) -> float | None:
        """The first step's largest ``|s| / layer`` at the run's start state (None without layers)."""
        ctrl = self._controller(self.config.timing.control_period, 1.0)
        rows, widths = layer_rows(ctrl)
        if not len(rows):
            return None
        init = self.config.plant.initial
        z, dz, ddz = self.references[0]
        ctrl.step(0.0, self._measurement(np.concatenate([init.z, init.dz])), Reference(z_d=z, dz_d=dz, ddz_d=ddz))
        return float(np.max(np.abs(ctrl.diagnostics()[rows] / widths)))

    def disturbance_layer_ratio(self) -> float | None:
        """The linear model's largest ``|s| / layer`` over its response, from rest on the path, to the run's
        disturbance plus the pose's model error (its first :data:`RESPONSE_STEPS` periods), maximised over the
        stable poses; None if there are no layers or no stable pose."""
        h = self.config.timing.control_period
        steps = min(self.config.timing.steps, RESPONSE_STEPS)
        tau_d = make_disturbance(self.config.disturbance, self.config.seed).evaluate(np.arange(steps) * h)
        worst = None
        for Phi, B, S, lam, model_error in self.loops(h):
            if not len(S) or abs(lam) >= 1.0:
                continue
            Bw = np.zeros((Phi.shape[0], 6))
            Bw[:6] = B
            drive = (tau_d + model_error) @ Bw.T     # (steps, 6 + n): the push per period
            X = np.empty((steps, Phi.shape[0]))     # the states after each period
            x = np.zeros(Phi.shape[0])
            for k in range(steps):
                x = X[k] = Phi @ x + drive[k]
            peak = float(np.max(np.abs(X @ S.T)))
            worst = peak if worst is None else max(worst, peak)
        return worst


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


def layer_rows(ctrl: Controller) -> tuple[np.ndarray, np.ndarray]:
    """Indices of the controller's sliding variables in its ``diagnostics()`` and their boundary layers (each
    of :data:`LAYER_SIGNALS` the controller has as a signal and as a setting); empty arrays without them."""
    rows, widths, start = [], [], 0
    names = dict(LAYER_SIGNALS)
    for name, size in ctrl.signals.items():
        layer = getattr(ctrl.settings, names[name], None) if name in names else None
        if isinstance(layer, (int, float)) and layer > 0:
            rows += range(start, start + size)
            widths += [float(layer)] * size
        start += size
    return np.array(rows, dtype=int), np.array(widths)


def _observed_eigenvalue(Phi: np.ndarray, B: np.ndarray) -> complex:
    """The eigenvalue of largest |lambda| of Phi over the modes the plant state sees (C v != 0, C = [I_6, 0]) and
    that a torque at the plant input excites (w^H [B; 0] != 0), w and v the left and right eigenvectors."""
    lam, w, v = eig(Phi, left=True, right=True)
    Bw = np.zeros((Phi.shape[0], B.shape[1]))
    Bw[:6] = B
    Bn = np.linalg.norm(Bw)
    best = 0.0 + 0.0j
    for i in range(len(lam)):
        seen = np.linalg.norm(v[:6, i]) > PBH_TOL * np.linalg.norm(v[:, i])
        excited = np.linalg.norm(w[:, i].conj() @ Bw) > PBH_TOL * np.linalg.norm(w[:, i]) * Bn
        if seen and excited and abs(lam[i]) > abs(best):
            best = complex(lam[i])
    return best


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
    worst = max((lam for _, _, _, lam, _ in loop.loops(h)), key=abs)
    mode = Mode(modulus=abs(worst), frequency_hz=abs(np.angle(worst)) / (2.0 * math.pi * h), period_s=h)
    offset = np.asarray(config.plant.initial.z, dtype=float) - np.asarray(loop.references[0][0])
    start_offset = (float(np.hypot(offset[0], offset[1])), float(abs(offset[2])))
    start_ratio = loop.start_layer_ratio()
    dist_ratio = loop.disturbance_layer_ratio()
    return Verdict(spectral_radius=radius, stable=radius < 1.0, max_period_s=max_period, max_gain=max_gain,
                   worst_time_s=worst_t, mode=mode, start_offset=start_offset, start_layer_ratio=start_ratio,
                   disturbance_layer_ratio=dist_ratio, notes=_notes(start_offset, start_ratio, dist_ratio),
                   in_range=_in_range(start_offset, start_ratio, dist_ratio))


def _in_range(start_offset: tuple[float, float], start_ratio: float | None, dist_ratio: float | None) -> bool:
    off_path = start_offset[0] > 1e-9 or start_offset[1] > 1e-9
    start_ok = not off_path or (start_ratio is not None and start_ratio <= 1.0)
    return start_ok and (dist_ratio is None or dist_ratio <= 1.0)


def _notes(start_offset: tuple[float, float], start_ratio: float | None, dist_ratio: float | None) -> tuple[str, ...]:
    """The plain notes of a verdict: where the run leaves the range the linear model holds in."""
    notes = []
    position, angle = start_offset
    if position > 1e-9 or angle > 1e-9:
        where = f"the start is {position * 1e3:.3g} mm" + (f" and {angle:.3g} rad" if angle > 1e-9 else "") + " off the path"
        if start_ratio is None:
            notes.append(f"{where}: the model is linearised on the path and does not cover the reaching phase")
        elif start_ratio > 1.0:
            notes.append(f"{where}: the first step's sliding variables are {start_ratio:.3g} x their boundary layers, "
                         "outside the linear range of the model, which cannot speak for the reaching phase")
        else:
            notes.append(f"{where}, inside the linear range (first step's |s| at {start_ratio:.2g} x the layers)")
    if dist_ratio is not None and dist_ratio > 1.0:
        notes.append(f"the disturbance is large for the model: its linear response to it (and to the controller's "
                     f"model error) takes the sliding variables to {dist_ratio:.3g} x their boundary layers, outside "
                     "the linear range where it holds")
    return tuple(notes)


def predict_all(config: ExperimentConfig) -> dict[str, Verdict]:
    """Verdicts of every controller of ``config``, by name."""
    return {spec.name: predict(config, spec) for spec in config.controllers}


def predictions(config: ExperimentConfig) -> dict[str, dict]:
    """``{name: verdict as JSON (+ worst_time_s)}`` for metrics.json; a controller the model cannot be
    built for (e.g. a pose the plant refuses, a user controller that raises) gets ``{"error": ...}``."""
    return {spec.name: prediction(config, spec) for spec in config.controllers}


def prediction(config: ExperimentConfig, spec: ControllerSpec) -> dict:
    """One controller's entry of :func:`predictions`."""
    try:
        v = predict(config, spec)
    except Exception as exc:      # noqa: BLE001 - the prediction is advice; the run must go on
        return {"error": f"{type(exc).__name__}: {exc}"}
    return {**v.as_json(), "worst_time_s": v.worst_time_s}


def stability_warnings(predicted: dict[str, dict]) -> list[str]:
    """One line per controller predicted unstable at the config's period (with its slowest mode), and one per
    controller whose run leaves the model's range (its notes)."""
    lines = []
    for name, p in predicted.items():
        if "error" in p:
            continue
        if not p["stable"]:
            lines.append(f"{name}: predicted unstable at this control period ({p['slowest_mode']['description']}; "
                         f"spectral radius {p['spectral_radius']:.6g} at t = {p['worst_time_s']:.3g} s; largest stable "
                         "period " + (f"{p['max_period_s'] * 1e3:.3g} ms)" if p["max_period_s"] is not None
                                      else "none found)"))
        if not p["in_range"]:
            lines += [f"{name}: the prediction ({'stable' if p['stable'] else 'unstable'}) may not hold: {note}"
                      for note in p["notes"]]
    return lines


def _table(verdicts: dict[str, Verdict], period: float) -> str:
    from .terminal_table import terminal_table

    rows = [[name, f"{v.spectral_radius:.6g}", str(v.stable),
             f"{v.max_period_s * 1e3:.4g}" if v.max_period_s is not None else None,
             f"{v.max_gain:.4g}" if v.max_gain is not None else None, f"{v.worst_time_s:.3g}", v.mode.describe()]
            for name, v in verdicts.items()]
    lines = [f"control period {period * 1e3:g} ms",
             terminal_table(["controller", "radius", "stable", "max period ms", "max gain", "worst t s",
                             "slowest mode"], rows)]
    notes = [f"{name}: {note}" for name, v in verdicts.items() for note in v.notes]
    return "\n".join(lines + (["", "where the model cannot speak:" if any(not v.in_range for v in verdicts.values())
                                else "notes:"] + notes if notes else []))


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
