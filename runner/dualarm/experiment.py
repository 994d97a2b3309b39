"""Run one experiment: every controller against the plant FMU, recorded, scored, written, reported.

The co-simulation loop, per controller (same FMU instance, re-initialised for each):

- the FMU gets the *perturbed* plant parameters (``ExperimentConfig.plant_config``), the
  controller the nominal ones (``simulate`` also takes :class:`dualarm.inprocess_plant.InProcessPlant`,
  the FMU's physics behind the same interface, for loops that need no FMU);
- fixed control period h, grid ``t_k = t0 + k h`` (k = 0..K, K = floor(duration / h));
- at each t_k: read all FMU outputs (one call), check divergence, ``tau_k = controller.step``,
  then one FMU step over ``[t_k, t_k + h)`` with ``tau_k`` held (zero-order hold) and the
  disturbance ``tau_d(t_k)`` (evaluated on the grid once, the same for every controller);
- every signal goes into preallocated arrays; the internal wrench is computed after the run.

Recorded rows: row k holds the FMU's outputs at t_k (``ddz``, ``F``, ``Fz`` there are the
plant's outputs with the torques of the previous period still held, as the FMU reports them;
at k = 0 with zero torques), ``tau_k`` and the controller's diagnostics of that step.

Divergence: a non-finite output or torque, an ``FMUError`` in a step (e.g. the plant refusing a
pose), an ``ArithmeticError`` in the controller, or ``|z_d - z|`` past ``divergence.max_abs_error``
stops that controller at t_k; its status becomes "diverged" with the cause and ``t_end``, its
partial timeseries is kept, and the other controllers still run.

Torque check (``dualarm.oscillation``): a run that reaches the end inside the bound but sits in a
limit cycle anywhere after ``divergence.start_transient`` gets status "oscillating", with the cause
and the onset ``t_oscillation``; one whose torque passes ``divergence.max_torque_factor`` x the
torque the path needs (``dualarm.torque_need``) gets "diverged" (physically absurd) with its cause;
neither is ok (exit 1 for a main run). Every controller's ``torque_check`` entry records the
criterion's numbers (limit cycles, largest excess, peak torque ratio, the need).

Metrics are computed over the whole run and over ``metrics.window`` (``window`` in each controller's
metrics, ``improvement_pct_window`` beside ``improvement_pct``).

Errors: anything else that goes wrong for one controller (the FMU refusing to initialise, e.g. an
unreachable ``plant.initial.z``; a controller that cannot be constructed, raises any other
exception, or returns torques of another shape than (6,)) stops that controller with status
"error" and the cause, in the same way; the other controllers' results are kept and written.
"""

from __future__ import annotations

import json
import math
from concurrent.futures import Executor, Future
import platform
import sys
import time
import warnings
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import Any, Iterable, Sequence

import numpy as np
from threadpoolctl import threadpool_limits

from dualarm.cli import raise_if_stopped
from dualarm.config import ConfigError, ControllerSpec, ExperimentConfig, load_experiment, validate, variant_raw
from dualarm.controllers import Measurement, Reference
from dualarm.controllers.user_code import config_code
from dualarm.disturbance import make_disturbance
from dualarm.fmi import FMUError, PlantFMU
from dualarm_fmu.build import FMUDamaged, build_fmu
from dualarm.inprocess_plant import InProcessPlant
from dualarm.native_model import loaded_library_sha256
from dualarm.progress import Progress, progress_mode
from dualarm.report import draw_figures, write_report
from dualarm.run_pool import available_cores, executor, worker_fmu
from dualarm.metrics import AXES, controller_metrics, improvements, internal_wrenches, window_metrics
from dualarm.network_analysis import analyse
from dualarm.oscillation import check
from dualarm.stability import prediction, stability_warnings
from dualarm.files import NotOursError, PathNameError
from dualarm.results import (atomic_run_dir, column_names, write_config, write_json,
                             write_metrics_csv, write_timeseries)
from dualarm import run_history, timeseries_keep
from dualarm.provenance import provenance, utc_now
from dualarm.terminal_table import terminal_table
from dualarm.timeseries_columns import BASE_COLUMNS
from dualarm.torque_need import TorqueNeed, torque_need
from dualarm.trajectory import QuinticPath
from dualarm_plant.flat import flatten

EXIT_OK, EXIT_RUN_FAILED, EXIT_BAD_INPUT = 0, 1, 2
T0 = 0.0   # s, start of every run



@dataclass
class RunResult:
    """What ``run_experiment`` produced.

    Attributes
    ----------
    out_dir : the run directory, or None for a run kept in memory only
    metrics : the content of metrics.json
    failed : True if a controller of the main run did not finish "ok" (exit code 1). A diverging
        ablation variant is a finding, recorded in ``metrics["ablations"]``, not a failure.
    errors : one line per such controller of the main run
    runs : controller name -> its simulated run (every control step, whatever ``outputs.timeseries`` keeps)
    versions : the content of versions.json
    """

    out_dir: Path | None
    metrics: dict
    failed: bool
    errors: list[str] = field(default_factory=list)
    runs: dict[str, "ControllerRun"] = field(default_factory=dict, repr=False)
    versions: dict = field(default_factory=dict)

    @property
    def status(self) -> str:
        """The run's status for a batch: :func:`run_status` of its main controllers."""
        return run_status(m["status"] for m in self.metrics["controllers"].values())


def run_status(statuses: Iterable[str]) -> str:
    """One status for a run from its controllers': "error" if one errored, else "diverged" if one
    diverged, else the first other status that is not "ok" (e.g. "oscillating"), else "ok"."""
    statuses = list(statuses)
    for status in ("error", "diverged", *statuses):
        if status in statuses and status != "ok":
            return status
    return "ok"


@dataclass
class ControllerRun:
    """One controller's simulated run: the timeseries table, its metrics, and the controller as the run left it
    (its final weights and integrals; None if it could not be set up, and in the runs of :func:`run_experiment`,
    whose tasks do not send it back: :func:`simulate_task`)."""

    name: str
    header: list[str]
    data: np.ndarray
    metrics: dict
    seconds: float
    controller: Any = None


@dataclass(frozen=True)
class _Grid:
    """Everything shared by the controllers of one config: time grid, reference, disturbance."""

    t: np.ndarray
    z_d: np.ndarray
    dz_d: np.ndarray
    ddz_d: np.ndarray
    tau_d: np.ndarray
    parameters: dict
    need: TorqueNeed

    @classmethod
    def of(cls, config: ExperimentConfig) -> "_Grid":
        h, K = config.timing.control_period, config.timing.steps
        t = T0 + np.arange(K + 1) * h
        path = QuinticPath(config.trajectory)
        z_d, dz_d, ddz_d = path.evaluate(t)
        tau_d = make_disturbance(config.disturbance, config.seed).evaluate(t)
        plant = config.plant_config()
        need = torque_need(plant, path, config.timing.duration, tau_d)
        return cls(t=t, z_d=z_d, dz_d=dz_d, ddz_d=ddz_d, tau_d=tau_d, parameters=flatten(plant), need=need)


# One BLAS thread in the time loop: its vectors are small, and on a busy machine OpenBLAS threads
# spin-waiting for each other made an 8000-node NN-FTSMC step 25x slower (9 ms instead of 0.4 ms).
@threadpool_limits.wrap(limits=1, user_api="blas")
def simulate(fmu: PlantFMU | InProcessPlant, spec: ControllerSpec, config: ExperimentConfig,
             grid: _Grid | None = None) -> ControllerRun:
    """Run one controller through the plant FMU over the config's grid and score it.

    Parameters
    ----------
    fmu : PlantFMU or InProcessPlant
        Re-initialised here with ``grid.parameters`` (the perturbed plant).
    spec : ControllerSpec
    config : ExperimentConfig
    grid : _Grid, optional
        ``_Grid.of(config)`` (made here if not given; callers running several controllers share one).

    Returns
    -------
    ControllerRun
        ``data`` (rows 0..k_end, columns ``header``) and ``metrics`` with status, error, t_end.
    """
    started = time.perf_counter()
    grid = grid if grid is not None else _Grid.of(config)
    h, K = config.timing.control_period, config.timing.steps
    nominal = config.nominal_params()
    outputs = fmu.OUTPUTS
    sz, sdz, sq, sdq = outputs["z"], outputs["dz"], outputs["q"], outputs["dq"]
    bound = np.asarray(config.divergence.max_abs_error)
    bound_x, bound_y, bound_theta = bound.tolist()
    t, z_d, dz_d, ddz_d, tau_d = grid.t, grid.z_d, grid.dz_d, grid.ddz_d, grid.tau_d
    times = t.tolist()                            # Python floats for the controller and the FMU
    desired = z_d.tolist()                        # the tracking check on floats: cheaper than numpy's on 3 values
    iz = range(sz.start, sz.stop)
    Y = np.full((K + 1, max(part.stop for part in outputs.values())), np.nan)
    tau = np.full((K + 1, 6), np.nan)
    status, error, k_end = "ok", None, K
    signals: dict[str, int] = {}
    controller = None
    try:
        controller = spec.cls(spec.settings, nominal, h)
        controller.reset()
        signals = dict(controller.signals)
    except Exception as exc:  # a user's controller may raise anything; it fails this controller only
        raise_if_stopped()
        status, error, k_end = "error", f"controller {spec.name!r} could not be set up: {_cause(exc)}", -1
    diag = np.full((K + 1, sum(signals.values())), np.nan)
    if status == "ok":
        try:
            fmu.initialize(grid.parameters, start_time=T0)
            y = fmu.read()
        except Exception as exc:  # FMUError (e.g. an unreachable plant.initial.z) or the FMU layer's own
            raise_if_stopped()
            status, error, k_end = "error", f"FMU initialization failed: {_cause(exc)}", -1
    for k in range(K + 1 if status == "ok" else 0):
        Y[k] = y
        values = y.tolist()
        e_x, e_y, e_theta = (d - values[i] for d, i in zip(desired[k], iz))
        if not math.isfinite(sum(values)):        # NaN or inf anywhere (cheaper than np.isfinite on 31 values)
            status, error = "diverged", f"non-finite plant output at t = {t[k]:.6g} s"
        elif abs(e_x) > bound_x or abs(e_y) > bound_y or abs(e_theta) > bound_theta:
            e = z_d[k] - y[sz]
            i = int(np.argmax(np.abs(e) / bound))
            status, error = "diverged", (f"tracking error |e_{AXES[i]}| = {abs(e[i]):.4g} past the bound "
                                         f"{bound[i]:g} at t = {t[k]:.6g} s")
        else:
            try:
                u = controller.step(times[k], Measurement(y[sz], y[sdz], y[sq], y[sdq]),
                                    Reference(z_d[k], dz_d[k], ddz_d[k]))
                if np.shape(u) != (6,):
                    raise _WrongShape(f"returned torques of shape {np.shape(u)}, expected (6,)")
                tau[k] = u
                diag[k] = controller.diagnostics()
            except (ArithmeticError, np.linalg.LinAlgError) as exc:
                raise_if_stopped()
                status, error = "diverged", f"controller failed at t = {t[k]:.6g} s: {_cause(exc)}"
            except Exception as exc:  # a bug or a wrong shape in a (user's) controller: this controller only
                raise_if_stopped()
                cause = str(exc) if isinstance(exc, _WrongShape) else _cause(exc)
                status, error = "error", f"controller {spec.name!r} failed at t = {t[k]:.6g} s: {cause}"
            else:
                u = tau[k]
                if not math.isfinite(sum(u.tolist())):
                    status, error = "diverged", f"non-finite torque from the controller at t = {t[k]:.6g} s"
        if status != "ok":
            k_end = k
            break
        if k == K:
            break
        try:
            fmu.step(times[k], h, u, tau_d[k])
            y = fmu.read()
        except FMUError as exc:
            raise_if_stopped()
            status, error, k_end = "diverged", f"FMU error in the step from t = {t[k]:.6g} s: {exc}", k
            break
        except Exception as exc:  # the FMU layer failing otherwise is not a plant's divergence
            raise_if_stopped()
            status, error, k_end = "error", f"FMU failed in the step from t = {t[k]:.6g} s: {_cause(exc)}", k
            break

    n = k_end + 1
    Y, tau, diag = Y[:n], tau[:n], diag[:n]
    e = z_d[:n] - Y[:, sz]
    F = Y[:, outputs["F"]]
    finite = np.all(np.isfinite(Y), axis=1)
    F_int = np.full((n, 6), np.nan)
    F_int[finite] = internal_wrenches(Y[finite][:, sz][:, 2], F[finite], nominal)
    columns = {"t": t[:n, None], "z": Y[:, sz], "z_d": z_d[:n], "e": e, "dz": Y[:, sdz], "dz_d": dz_d[:n],
               "ddz": Y[:, outputs["ddz"]], "q": Y[:, sq], "dq": Y[:, sdq], "tau": tau, "tau_d": tau_d[:n],
               "F": F, "Fz": Y[:, outputs["Fz"]], "F_int": F_int,
               "condition": Y[:, outputs["condition"]].reshape(n, 1)}
    blocks = [*BASE_COLUMNS, *signals.items()]
    data = np.hstack([*(columns[name].reshape(n, size) for name, size in BASE_COLUMNS), diag])
    has_tau = np.all(np.isfinite(tau), axis=1)
    with warnings.catch_warnings():   # no torque sample (failed at its first step): NaN, written as null
        warnings.simplefilter("ignore", RuntimeWarning)
        scored = controller_metrics(e[finite], tau[has_tau], F_int[finite]) if finite.any() else NO_METRICS
    t_oscillation, torque_check = None, None
    if status == "ok":
        d = config.divergence
        found = check(t[:n], tau, tau_d[:n], grid.need, d.start_transient, d.limit_cycle_amplitude, d.max_torque_factor)
        torque_check = found.as_json()
        if found.status != "ok":
            status, error = found.status, found.cause
            t_oscillation = found.onset if found.status == "oscillating" else None
    metrics = {"status": status, "error": error, "t_end": float(t[max(k_end, 0)]), "t_oscillation": t_oscillation,
               **scored, "window": window_metrics(t[:n][finite], e[finite], config.metrics.window),
               "torque_check": torque_check}
    return ControllerRun(name=spec.name, header=column_names(blocks), data=data, metrics=_finite(metrics),
                         seconds=time.perf_counter() - started, controller=controller)


#: The metrics of a controller that has no finite sample (it failed before or at its first step).
NO_METRICS = {"rmse": dict.fromkeys(AXES), "max_abs_error": dict.fromkeys(AXES), "rms_torque": None,
              "rms_internal_force": None}


class _WrongShape(ValueError):
    """A controller returned torques of another shape than (6,)."""


def _cause(exc: BaseException) -> str:
    """``Type: message`` of an exception, for metrics.json."""
    return f"{type(exc).__name__}: {exc}"


def _finite(obj: Any) -> Any:
    """NaN and infinities as None (metrics of an empty or broken run), so the JSON stays JSON."""
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, float) and not np.isfinite(obj):
        return None
    return obj


def versions(fmu: PlantFMU) -> dict[str, str]:
    """Versions that made a run: project, the FMU the run loaded (backend, source hash, the sha256 of the bytes
    ``fmu`` read when it was opened), the native model library the controllers loaded (its sha256, checked
    before it was loaded, or "not loaded"), numpy, fmpy, pythonfmu, python."""
    info = fmu.build_info
    return {"dualarm": metadata.version("dualarm"), "fmu_backend": info.get("backend", "unknown"),
            "fmu_source_sha256": info.get("source_sha256", "unknown"), "fmu_sha256": fmu.sha256,
            "native_model_sha256": loaded_library_sha256() or "not loaded",
            "numpy": np.__version__, "fmpy": metadata.version("fmpy"), "pythonfmu": metadata.version("pythonfmu"),
            "python": platform.python_version()}


def controller_code_versions(config: ExperimentConfig) -> dict[str, dict]:
    """``{"controller_code": {module: {path, sha256, files}}}`` for the user's ``module:Class`` controllers of
    the run and its ablations (``dualarm.controllers.user_code.config_code``); empty without any."""
    code = config_code(config.model_dump(mode="json"))
    return {"controller_code": code} if code else {}


def _shared_key(config: ExperimentConfig) -> str:
    """Everything but the controllers that a run depends on (two equal keys give equal runs)."""
    return json.dumps(config.model_dump(mode="json", exclude={"name", "description", "controllers", "baseline",
                                                              "outputs", "ablations", "sweep", "paper"}),
                      sort_keys=True)


#: The grids of the configs simulated last in this process, by :func:`_shared_key` (a run's ablations share some).
_GRIDS: dict[str, _Grid] = {}
_GRIDS_KEPT = 4


def _grid(config: ExperimentConfig, key: str) -> _Grid:
    if key not in _GRIDS:
        while len(_GRIDS) >= _GRIDS_KEPT:
            _GRIDS.pop(next(iter(_GRIDS)))
        _GRIDS[key] = _Grid.of(config)
    return _GRIDS[key]


def simulate_task(fmu_path: Path, config: ExperimentConfig, spec: ControllerSpec,
                  analysed: bool) -> tuple[ControllerRun, dict | None, dict[str, str]]:
    """One controller run through this process's FMU of ``fmu_path`` (:func:`dualarm.run_pool.worker_fmu`), a task
    of :func:`run_experiment`; with its network analysis (``dualarm.network_analysis``) when ``analysed``: the
    analysis needs the controller the run left, which is not sent back (``ControllerRun.controller`` is None);
    and the :func:`versions` of what ran it (this process's FMU and model library)."""
    fmu = worker_fmu(fmu_path)
    run = simulate(fmu, spec, config, _grid(config, _shared_key(config)))
    found = analyse(config, spec, run.header, run.data, run.controller) if analysed else None
    run.controller = None
    return run, found, versions(fmu)


def ablation_configs(config: ExperimentConfig) -> list[ExperimentConfig]:
    """The config of each ablation variant (the resolved config with the variant's ``set``)."""
    resolved = config.model_dump(mode="json")
    return [validate(variant_raw(resolved, ab), f"ablation {ab.name}") for ab in config.ablations]


def run_experiment(config: ExperimentConfig, out_dir: Path | None, *, fmu: PlantFMU | None = None,
                   fmu_path: Path | None = None, progress: bool | Progress = False, jobs: int = 1,
                   file: str | Path | None = None, overrides: Sequence[str] = ()) -> RunResult:
    """Simulate every controller (and every ablation); write the run directory atomically and draw the report.

    The job is split into tasks (:mod:`dualarm.run_pool`): each distinct controller run (an ablation's
    controller whose inputs equal the main run's, or another variant's, is run once), each controller's
    stability prediction, the plots of each layout (drawn one after the other on one figure,
    :func:`dualarm.report.draw_figures`) and the animation. The plots and the animation are drawn from the
    timeseries files as soon as the main run's controllers are written, while the ablations still simulate.

    Parameters
    ----------
    config : ExperimentConfig
        Validated (``dualarm.config.validate``); a sweep block is ignored here.
    out_dir : Path or None
        The run directory: created, or replaced as a whole if it is an earlier run folder of ours
        (``dualarm.results.atomic_run_dir``), which is kept in the new one's ``history/`` when its settings or
        code differ (``dualarm.run_history``); checked and locked before anything is simulated.
        None: nothing is written (the results are in the returned :class:`RunResult` only).
    fmu : PlantFMU, optional
        An open FMU to reuse (the batch); otherwise one is opened from ``fmu_path`` (in each worker).
    fmu_path : Path, optional
        The FMU file; default: built on demand by ``build_fmu(fmi=config.plant.fmi)`` (rebuilt if missing or
        stale).
    progress : bool or Progress
        The job's progress by stage (:class:`dualarm.progress.Progress`, closed by the caller); True: a bar on
        stderr, closed here.
    jobs : int
        Worker processes for the tasks (``dualarm run``: the cores); 1 runs everything in this process.
    file, overrides : the experiment file and the ``--set`` overrides the config was loaded with, recorded in
        versions.json (``dualarm.provenance``)

    Returns
    -------
    RunResult

    Raises
    ------
    dualarm.results.OutDirError
        ``out_dir`` is something else (a file, a folder with other files) or another process writes it.
    """
    fmu_path = Path(fmu_path) if fmu_path is not None else build_fmu(fmi=config.plant.fmi)
    origin = {"file": None if file is None else str(file), "overrides": list(overrides)}
    shown = progress if isinstance(progress, Progress) else Progress(config.name, "bar" if progress else "quiet")
    try:
        if out_dir is None:
            with executor(jobs, fmu, fmu_path) as pool:
                return _Simulation(config, pool, fmu_path, shown, origin).result(None)
        # out_dir checked and locked before anything is simulated
        with atomic_run_dir(out_dir, retire=run_history.retire) as tmp, executor(jobs, fmu, fmu_path) as pool:
            simulation = _Simulation(config, pool, fmu_path, shown, origin)
            runs = simulation.main_runs()
            write_run_inputs(tmp, config, runs)
            figures = draw_figures(tmp, {name: r.metrics for name, r in runs.items()}, pool, shown)  # as ablations run
            result = simulation.result(Path(out_dir))
            write_run_results(tmp, result)
            write_report(tmp, simulated=True, figures=figures, progress=shown)
    finally:
        if shown is not progress:
            shown.close()
    return result


class _Simulation:
    """Every controller run and stability prediction of ``config`` and its ablations, submitted to ``pool`` when
    made (:func:`_submit_simulations`); :meth:`main_runs` waits for the main run's controllers, :meth:`result`
    for everything and scores it (nothing written)."""

    def __init__(self, config: ExperimentConfig, pool: Executor, fmu_path: Path, progress: Progress,
                 origin: dict) -> None:
        self.config, self.origin, self.started = config, origin, utc_now()
        self.variants = ablation_configs(config)
        self.main, self.ablations = _submit_simulations(pool, config, self.variants, fmu_path, progress)
        self.stability: dict[str, Future] = {}
        if config.outputs.stability:   # the predictor's verdict per controller (0.3-2 s each)
            progress.stage("stability", len(config.controllers))
            self.stability = {spec.name: _counted(pool.submit(prediction, config, spec), progress, "stability")
                              for spec in config.controllers}

    def main_runs(self) -> dict[str, ControllerRun]:
        """The main run's controllers, name -> run (waits for them)."""
        return {name: future.result()[0] for name, future in self.main.items()}

    def result(self, out_dir: Path | None) -> RunResult:
        """The whole run scored (waits for every task), ``out_dir`` recorded in it."""
        config = self.config
        done = {name: future.result() for name, future in self.main.items()}
        runs = {name: run for name, (run, _, _) in done.items()}
        controllers = {name: r.metrics for name, r in runs.items()}
        ablations = []
        for ab, variant, futures in zip(config.ablations, self.variants, self.ablations):
            vmetrics = {name: future.result()[0].metrics for name, future in futures.items()}
            ablations.append({"name": ab.name, "set": ab.set, "controllers": vmetrics,
                              "improvement_pct": improvements(vmetrics, variant.baseline_name),
                              "improvement_pct_window": improvements(vmetrics, variant.baseline_name, window=True)})
        metrics = {"baseline": config.baseline_name, "controllers": controllers,
                   "improvement_pct": improvements(controllers, config.baseline_name),
                   "improvement_pct_window": improvements(controllers, config.baseline_name, window=True),
                   "ablations": ablations,
                   "wall_time_s": {name: round(r.seconds, 3) for name, r in runs.items()},
                   "stability": {name: future.result() for name, future in self.stability.items()},
                   # what the RBF networks did along the run
                   "networks": {name: found for name, (_, found, _) in done.items() if found is not None}}
        errors = [f"{name}: {m['error']}" for name, m in controllers.items() if m["status"] != "ok"]
        made_by = _tasks_versions([future.result()[2] for future in
                                   [*self.main.values(), *(f for futures in self.ablations for f in futures.values())]])
        made_by.update(controller_code_versions(config))
        made_by.update(provenance(config, made_by["fmu_source_sha256"], started=self.started, **self.origin))
        return RunResult(out_dir=out_dir, metrics=_finite(metrics), failed=bool(errors), errors=errors, runs=runs,
                         versions=made_by)


def _tasks_versions(found: list[dict[str, str]]) -> dict[str, str]:
    """One :func:`versions` for a run from its tasks' (each process opened the same FMU file): the first task's,
    with the sha256 of the model library that any of them loaded."""
    made_by = dict(found[0])
    loaded = [v["native_model_sha256"] for v in found if v["native_model_sha256"] != "not loaded"]
    if loaded:
        made_by["native_model_sha256"] = loaded[0]
    return made_by


def kept_timeseries(config: ExperimentConfig, run: ControllerRun) -> np.ndarray | None:
    """The rows of ``run.data`` that ``outputs.timeseries`` keeps (shape (m, len(run.header))), None for none."""
    step = timeseries_keep.stride(config.outputs.timeseries)
    return None if step is None else run.data[timeseries_keep.kept_rows(len(run.data), step)]


def write_run_inputs(folder: Path, config: ExperimentConfig, runs: dict[str, ControllerRun]) -> None:
    """The run's config.yaml and timeseries (as ``outputs.timeseries`` keeps them), into ``folder``: what its
    figures are drawn from (:func:`dualarm.report.draw_figures`)."""
    write_config(folder / "config.yaml", config.model_dump(mode="json"), inside=folder)
    for name, r in runs.items():
        rows = kept_timeseries(config, r)
        if rows is not None:
            write_timeseries(folder / "timeseries" / f"{name}.csv", r.header, rows, inside=folder)


def write_run_results(folder: Path, result: RunResult) -> None:
    """The run's versions.json, metrics.json and metrics.csv, into ``folder``."""
    write_json(folder / "versions.json", result.versions, inside=folder)
    write_json(folder / "metrics.json", result.metrics, inside=folder)
    write_metrics_csv(folder / "metrics.csv", result.metrics, inside=folder)


def _counted(future: Future, progress: Progress, stage: str) -> Future:
    """``future``, counted as one unit of ``stage`` when it is done."""
    future.add_done_callback(lambda _: progress.advance(stage))
    return future


def _submit_simulations(pool: Executor, config: ExperimentConfig, variants: list[ExperimentConfig], fmu_path: Path,
                        progress: Progress) -> tuple[dict[str, Future], list[dict[str, Future]]]:
    """Submit every distinct controller run: the main run's (name -> future) first, then each ablation's; a run
    whose inputs equal one submitted before shares its future."""
    submitted: dict[tuple[str, str], Future] = {}
    todo: list[tuple[tuple[str, str], ExperimentConfig, ControllerSpec, bool]] = []

    def plan(cfg: ExperimentConfig, analysed: bool) -> dict[str, tuple[str, str]]:
        shared, keys = _shared_key(cfg), {}
        for spec in cfg.controllers:
            key = (shared, json.dumps({**spec.model_dump(mode="json"), "name": None}, sort_keys=True))
            if key not in {k for k, *_ in todo}:
                todo.append((key, cfg, spec, analysed))
            keys[spec.name] = key
        return keys

    main_keys = plan(config, True)
    variant_keys = [plan(variant, False) for variant in variants]
    progress.stage("simulations", len(todo))
    for key, cfg, spec, analysed in todo:
        submitted[key] = _counted(pool.submit(simulate_task, fmu_path, cfg, spec, analysed), progress, "simulations")
    return ({name: submitted[key] for name, key in main_keys.items()},
            [{name: submitted[key] for name, key in keys.items()} for keys in variant_keys])


def _summary(result: RunResult) -> str:
    rows = [[name, m["status"], *(None if m["rmse"][a] is None else f"{m['rmse'][a]:.4g}" for a in AXES)]
            for name, m in result.metrics["controllers"].items()]
    lines = [terminal_table(["controller", "status", *(f"rmse_{a}" for a in AXES)], rows)]
    for name, imp in result.metrics["improvement_pct"].items():
        if imp is not None:
            lines.append(f"improvement of {name} over {result.metrics['baseline']}: "
                         + ", ".join(f"{a} {imp[a]:.2f} %" for a in AXES))
    for name, imp in result.metrics["improvement_pct_window"].items():
        if imp is not None:
            lines.append(f"improvement of {name} over {result.metrics['baseline']} in the window: "
                         + ", ".join(f"{a} {imp[a]:.2f} %" for a in AXES))
    lines += [f"{name} {m['status']}: {m['error']}" for name, m in result.metrics["controllers"].items()
              if m["status"] != "ok"]
    lines += [f"ablation {a['name']}: {name} {m['status']} (recorded in metrics.json): {m['error']}"
              for a in result.metrics["ablations"] for name, m in a["controllers"].items() if m["status"] != "ok"]
    lines.append(f"results in {result.out_dir}/")
    return "\n".join(lines)


def cli_run(args: Any) -> int:
    """``dualarm run FILE [--out DIR] [--set K=V ...] [--json]``.

    Exit codes: 0 ok, 1 a controller diverged or failed (recorded in metrics.json), 2 config error or an
    ``--out`` that is not ours to replace (nothing written).
    """
    try:
        config = load_experiment(args.file, args.overrides or [], for_run=True)
    except ConfigError as exc:
        print("\n".join(exc.errors), file=sys.stderr)
        return EXIT_BAD_INPUT
    out_dir = args.out if args.out is not None else Path("reports") / config.name
    try:
        with Progress(config.name, progress_mode(getattr(args, "quiet", False))) as progress:
            result = run_experiment(config, out_dir, progress=progress, jobs=available_cores(), file=args.file,
                                    overrides=args.overrides or [])
    except (NotOursError, PathNameError) as exc:
        print(f"dualarm run: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except FMUDamaged as exc:   # changed between its check (or rebuild) and its load: nothing was written
        print(f"dualarm run: the FMU changed after it was checked: {exc}; run again to rebuild it", file=sys.stderr)
        return EXIT_BAD_INPUT
    for line in stability_warnings(result.metrics["stability"]):
        print(f"warning: {line}", file=sys.stderr)
    if args.json:
        files = sorted(str(p) for p in result.out_dir.rglob("*") if p.is_file())
        print(json.dumps({"out_dir": str(result.out_dir), "files": files, "failed": result.failed,
                          "errors": result.errors, "metrics": _finite(result.metrics)}))
    else:
        print(_summary(result))
    return EXIT_RUN_FAILED if result.failed else EXIT_OK
