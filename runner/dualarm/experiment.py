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
import platform
import sys
import time
import warnings
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import Any, Iterable

import numpy as np
from threadpoolctl import threadpool_limits

from dualarm.cli import raise_if_stopped
from dualarm.config import ConfigError, ControllerSpec, ExperimentConfig, load_experiment, validate, variant_raw
from dualarm.controllers import Measurement, Reference
from dualarm.controllers.user_code import config_code
from dualarm.disturbance import make_disturbance
from dualarm.fmi import FMUError, PlantFMU
from dualarm_fmu.build import build_fmu, build_info, fmu_sha256
from dualarm.inprocess_plant import InProcessPlant
from dualarm.report import write_report
from dualarm.metrics import AXES, controller_metrics, improvements, internal_wrenches, window_metrics
from dualarm.network_analysis import analyse_runs
from dualarm.oscillation import check
from dualarm.stability import predictions, stability_warnings
from dualarm.files import NotOursError, PathNameError
from dualarm.results import (atomic_run_dir, column_names, write_config, write_json,
                             write_metrics_csv, write_timeseries)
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
    out_dir : the run directory
    metrics : the content of metrics.json
    failed : True if a controller of the main run did not finish "ok" (exit code 1). A diverging
        ablation variant is a finding, recorded in ``metrics["ablations"]``, not a failure.
    errors : one line per such controller of the main run
    """

    out_dir: Path
    metrics: dict
    failed: bool
    errors: list[str] = field(default_factory=list)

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
    (its final weights and integrals; None if it could not be set up)."""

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
             grid: _Grid | None = None, progress: Any = None) -> ControllerRun:
    """Run one controller through the plant FMU over the config's grid and score it.

    Parameters
    ----------
    fmu : PlantFMU or InProcessPlant
        Re-initialised here with ``grid.parameters`` (the perturbed plant).
    spec : ControllerSpec
    config : ExperimentConfig
    grid : _Grid, optional
        ``_Grid.of(config)`` (made here if not given; callers running several controllers share one).
    progress : tqdm bar or None, advanced by one per control period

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
    Y = np.full((K + 1, max(part.stop for part in outputs.values())), np.nan)
    tau = np.full((K + 1, 6), np.nan)
    status, error, k_end, reported = "ok", None, K, 0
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
        z = y[sz]
        e = z_d[k] - z
        e_x, e_y, e_theta = e.tolist()            # three float comparisons: cheaper than numpy's on 3 values
        if not math.isfinite(y.sum()):            # NaN or inf anywhere (cheaper than np.isfinite on 31 values)
            status, error = "diverged", f"non-finite plant output at t = {t[k]:.6g} s"
        elif abs(e_x) > bound_x or abs(e_y) > bound_y or abs(e_theta) > bound_theta:
            i = int(np.argmax(np.abs(e) / bound))
            status, error = "diverged", (f"tracking error |e_{AXES[i]}| = {abs(e[i]):.4g} past the bound "
                                         f"{bound[i]:g} at t = {t[k]:.6g} s")
        else:
            try:
                u = controller.step(times[k], Measurement(z, y[sdz], y[sq], y[sdq]),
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
                if not math.isfinite(u.sum()):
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
        if progress is not None and k % 100 == 99:
            progress.update(100)
            reported += 100
    if progress is not None:
        progress.update(K + 1 - reported)   # the rest of this run's steps (all of them if it stopped early)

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


def versions(fmu_path: Path) -> dict[str, str]:
    """Versions that made a run: project, the FMU (backend, source hash, file sha256), numpy, fmpy, pythonfmu,
    python."""
    info = build_info(fmu_path) or {}
    return {"dualarm": metadata.version("dualarm"), "fmu_backend": info.get("backend", "unknown"),
            "fmu_source_sha256": info.get("source_sha256", "unknown"), "fmu_sha256": fmu_sha256(fmu_path),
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


def _run_all(fmu: PlantFMU, config: ExperimentConfig, cache: dict, progress: Any) -> dict[str, ControllerRun]:
    """Every controller of ``config``; a run whose inputs equal a cached one is taken from ``cache``."""
    grid = None
    runs = {}
    shared = _shared_key(config)
    for spec in config.controllers:
        key = (shared, json.dumps({**spec.model_dump(mode="json"), "name": None}, sort_keys=True))
        if key not in cache:
            grid = grid or _Grid.of(config)
            cache[key] = simulate(fmu, spec, config, grid, progress)
        runs[spec.name] = cache[key]
    return runs


def ablation_configs(config: ExperimentConfig) -> list[ExperimentConfig]:
    """The config of each ablation variant (the resolved config with the variant's ``set``)."""
    resolved = config.model_dump(mode="json")
    return [validate(variant_raw(resolved, ab), f"ablation {ab.name}") for ab in config.ablations]


def run_experiment(config: ExperimentConfig, out_dir: Path, *, fmu: PlantFMU | None = None,
                   fmu_path: Path | None = None, progress: bool = False) -> RunResult:
    """Simulate every controller (and every ablation), write the run directory atomically, draw the report.

    Parameters
    ----------
    config : ExperimentConfig
        Validated (``dualarm.config.validate``); a sweep block is ignored here.
    out_dir : Path
        The run directory: created, or replaced as a whole if it is an earlier run folder of ours
        (``dualarm.results.atomic_run_dir``); checked and locked before anything is simulated.
    fmu : PlantFMU, optional
        An open FMU to reuse (the batch); otherwise one is opened from ``fmu_path``.
    fmu_path : Path, optional
        The FMU file; default: built on demand by ``build_fmu()`` (rebuilt if missing or stale).
    progress : bool
        Show a tqdm progress bar on stderr.

    Returns
    -------
    RunResult

    Raises
    ------
    dualarm.results.OutDirError
        ``out_dir`` is something else (a file, a folder with other files) or another process writes it.
    """
    fmu_path = Path(fmu_path) if fmu_path is not None else build_fmu()
    variants = ablation_configs(config)
    total = sum((c.timing.steps + 1) * len(c.controllers) for c in [config, *variants])
    with atomic_run_dir(out_dir) as tmp:   # out_dir checked and locked before anything is simulated
        runs, ablations = _simulate_all(config, variants, fmu, fmu_path, total if progress else 0)
        controllers = {name: r.metrics for name, r in runs.items()}
        metrics = {"baseline": config.baseline_name, "controllers": controllers,
                   "improvement_pct": improvements(controllers, config.baseline_name),
                   "improvement_pct_window": improvements(controllers, config.baseline_name, window=True),
                   "ablations": ablations,
                   "wall_time_s": {name: round(r.seconds, 3) for name, r in runs.items()},
                   # the predictor's verdict per controller (0.3-2 s each)
                   "stability": predictions(config) if config.outputs.stability else {},
                   "networks": analyse_runs(config, runs)}   # what the RBF networks did along the run
        write_config(tmp / "config.yaml", config.model_dump(mode="json"), inside=tmp)
        write_json(tmp / "versions.json", {**versions(fmu_path), **controller_code_versions(config)}, inside=tmp)
        for name, r in runs.items():
            write_timeseries(tmp / "timeseries" / f"{name}.csv", r.header, r.data, inside=tmp)
        write_json(tmp / "metrics.json", _finite(metrics), inside=tmp)
        write_metrics_csv(tmp / "metrics.csv", metrics, inside=tmp)
        write_report(tmp, simulated=True)
    errors = [f"{name}: {m['error']}" for name, m in controllers.items() if m["status"] != "ok"]
    return RunResult(out_dir=Path(out_dir), metrics=metrics, failed=bool(errors), errors=errors)


def _simulate_all(config: ExperimentConfig, variants: list[ExperimentConfig], fmu: PlantFMU | None,
                  fmu_path: Path, bar_steps: int) -> tuple[dict[str, ControllerRun], list[dict]]:
    """The main run's controllers and each ablation's metrics (an FMU opened here if ``fmu`` is None)."""
    bar = None
    if bar_steps:
        from tqdm import tqdm
        bar = tqdm(total=bar_steps, unit="step", desc=config.name, file=sys.stderr, leave=False)
    own = fmu is None
    if own:
        fmu = PlantFMU(fmu_path)
    cache: dict = {}
    try:
        runs = _run_all(fmu, config, cache, bar)
        ablations = []
        for ab, variant in zip(config.ablations, variants):
            vruns = _run_all(fmu, variant, cache, bar)
            vmetrics = {name: r.metrics for name, r in vruns.items()}
            ablations.append({"name": ab.name, "set": ab.set, "controllers": vmetrics,
                              "improvement_pct": improvements(vmetrics, variant.baseline_name),
                              "improvement_pct_window": improvements(vmetrics, variant.baseline_name, window=True)})
    finally:
        if bar is not None:
            bar.close()
        if own:
            fmu.close()
    return runs, ablations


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
        result = run_experiment(config, out_dir, progress=sys.stderr.isatty() and not args.json)
    except (NotOursError, PathNameError) as exc:
        print(f"dualarm run: {exc}", file=sys.stderr)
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
