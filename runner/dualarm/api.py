"""The Python API: load an experiment, run it in memory or into a run folder, open run and batch folders.

Everything here goes through the functions the command line uses (``dualarm run`` is
:func:`load_experiment` + :func:`dualarm.experiment.run_experiment`, as :func:`run` is), so a run
from Python and one from the shell give the same numbers and the same folders.

Units: positions m, angles rad, time s, torques N m, forces N (``docs/math.md``). Timeseries columns
are the CSV header's with ``name[i]`` written ``name_i`` (``z[1]`` -> ``z_1``, 1-based), so that
``frame.z_1`` and ``frame.query("t > 1")`` work.
"""

from __future__ import annotations

import copy
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import yaml

from dualarm.config import (ConfigError, ExperimentConfig, apply_overrides, load_experiment as _load_file, set_key,
                            validate)
from dualarm.experiment import RunResult, kept_timeseries, run_experiment, run_status
from dualarm.metrics_file import read_metrics
from dualarm.results import RunDirError, metrics_rows

__all__ = ["Run", "load_experiment", "open_batch", "open_run", "run"]

#: Where a config given as a mapping is said to come from in error messages.
MAPPING_SOURCE = "<mapping>"
_INDEXED = re.compile(r"(.+)\[([0-9]+)\]")


def load_experiment(source: str | Path | Mapping[str, Any],
                    overrides: Sequence[str] | Mapping[str, Any] | None = None) -> ExperimentConfig:
    """Read and validate an experiment, as ``dualarm validate`` / ``dualarm run`` do.

    Parameters
    ----------
    source : path of an experiment file (YAML), or the experiment itself as a mapping (the file's content:
        ``{"name": ..., "controllers": [...], ...}``; not modified)
    overrides : ``["timing.duration=0.5", ...]`` as ``--set`` takes them (values parsed as YAML scalars), or a
        mapping ``{"timing.duration": 0.5, "ablations": []}`` of dotted keys to Python values

    Returns
    -------
    ExperimentConfig
        Frozen and fully validated; ``config.model_dump(mode="json")`` is the resolved experiment.

    Raises
    ------
    dualarm.config.ConfigError
        With every problem found, each line ``<file>: <key path>: expected ..., got ...``.
    """
    if isinstance(overrides, Mapping):
        raw = _raw(source)
        problems = []
        for key, value in overrides.items():
            try:
                set_key(raw, key, copy.deepcopy(value))
            except ValueError as exc:
                problems.append(f"{_source(source)} (override {key}): {exc}")
        if problems:
            raise ConfigError(problems)
        return validate(raw, _source(source))
    if isinstance(source, Mapping):
        raw = apply_overrides(copy.deepcopy(dict(source)), list(overrides or ()), MAPPING_SOURCE)
        return validate(raw, MAPPING_SOURCE)
    return _load_file(source, list(overrides or ()))


def _source(source: str | Path | Mapping[str, Any]) -> str:
    return MAPPING_SOURCE if isinstance(source, Mapping) else str(source)


def _raw(source: str | Path | Mapping[str, Any]) -> dict:
    from dualarm.config import load_raw

    return copy.deepcopy(dict(source)) if isinstance(source, Mapping) else load_raw(source)


@dataclass(frozen=True)
class Run:
    """One experiment's results: its resolved config, status, metrics and timeseries.

    Made by :func:`run` (from memory) or :func:`open_run` (from a run folder); both give the same frames
    (a folder's numbers are its CSV's, written to 12 significant digits).

    Attributes
    ----------
    config : the resolved experiment (``config.yaml``'s content): a plain dict
    status : "ok" when every controller finished ok, else "error", "diverged" or the first other status
        (e.g. "oscillating"), as :func:`dualarm.experiment.run_status`
    path : the run folder, or None for a run kept in memory only
    versions : ``versions.json``'s content (what made the results)
    results : ``metrics.json``'s content (per controller metrics, improvements, ablations, stability, networks)
    """

    config: dict
    status: str
    path: Path | None
    versions: dict
    results: dict
    _frames: Mapping[str, pd.DataFrame] = field(repr=False)

    @property
    def controllers(self) -> list[str]:
        """The controllers' names, in the config's order."""
        return list(self.results["controllers"])

    @property
    def metrics(self) -> pd.DataFrame:
        """One row per controller (index ``controller``), the columns of ``metrics.csv``.

        ``status``, ``t_end`` (s), ``rmse_x``, ``rmse_y`` (m), ``rmse_theta`` (rad), ``max_abs_error_*`` (same
        units), ``rms_torque`` (N m), ``rms_internal_force`` (N), ``improvement_pct_*`` (% over the baseline;
        NaN for the baseline itself), ``window_t0``, ``window_t1`` (s), ``window_rmse_*``,
        ``window_max_abs_error_*``, ``window_improvement_pct_*``, ``error`` (None when ok).
        """
        return metrics_frame(self.results)

    def timeseries(self, controller: str) -> pd.DataFrame:
        """One controller's recorded signals: one row per kept control step (``outputs.timeseries``).

        Columns: ``t`` (s), then ``z_1..z_3`` (object pose x, y m, theta rad), ``z_d_*``, ``e_*`` (z_d - z),
        ``dz_*``, ``dz_d_*``, ``ddz_*``, ``q_1..q_6`` (joint angles, rad; arm 1 then arm 2), ``dq_*``,
        ``tau_1..tau_6`` (N m), ``tau_d_*`` (disturbance, N m), ``F_1..F_6``, ``Fz_*``, ``F_int_*`` (N, N m),
        ``condition``, then the controller's own signals (e.g. ``s_1..s_6``, weight norms).

        Raises
        ------
        KeyError
            If ``controller`` is not one of :attr:`controllers`.
        LookupError
            If the run kept no timeseries (``outputs.timeseries: none``).
        """
        if controller not in self.results["controllers"]:
            raise KeyError(f"no controller {controller!r} in this run (controllers: {', '.join(self.controllers)})")
        if controller not in self._frames:
            raise LookupError(f"this run kept no timeseries (outputs.timeseries: "
                              f"{(self.config.get('outputs') or {}).get('timeseries')}); set outputs.timeseries "
                              "to full or every N steps to keep them")
        return self._frames[controller].copy()


def api_columns(header: Sequence[str]) -> list[str]:
    """A timeseries header with ``name[i]`` as ``name_i``; raises ValueError if two names become one."""
    names = [_INDEXED.sub(r"\1_\2", h) for h in header]
    if len(set(names)) != len(names):
        raise ValueError(f"timeseries columns that are equal once [i] is written _i: {header}")
    return names


def metrics_frame(results: Mapping[str, Any]) -> pd.DataFrame:
    """``metrics.csv`` as a DataFrame indexed by controller (see :attr:`Run.metrics`), from metrics.json's content."""
    header, rows = metrics_rows(results)
    frame = pd.DataFrame(rows, columns=header).set_index("controller")
    for column in frame.columns:
        if column == "error":
            frame[column] = pd.Series([e or None for e in frame[column]], index=frame.index, dtype=object)
        elif column != "status":
            frame[column] = pd.to_numeric(frame[column].replace("", np.nan))
    return frame


def _from_result(config: ExperimentConfig, result: RunResult) -> Run:
    frames = {}
    for name, r in result.runs.items():
        rows = kept_timeseries(config, r)
        if rows is not None:
            frames[name] = pd.DataFrame(rows, columns=api_columns(r.header))
    return Run(config=config.model_dump(mode="json"), status=result.status, path=result.out_dir,
               versions=result.versions, results=result.metrics, _frames=frames)


def run(config: ExperimentConfig | str | Path | Mapping[str, Any], out: str | Path | None = None, *,
        progress: bool = False) -> Run:
    """Run an experiment: every controller and ablation through the plant FMU.

    Parameters
    ----------
    config : a validated config (:func:`load_experiment`), or what :func:`load_experiment` takes
    out : None: nothing is written, the results are in the returned :class:`Run` only (the plant FMU and the
        nominal-model library are still built into the per-user cache, ``$DUALARM_CACHE_DIR`` or
        ``~/.cache/dualarm``, when missing). A folder: the run folder ``dualarm run --out`` writes (config.yaml,
        versions.json, metrics, timeseries, plots, report.md, manifest.json), under the same rules: an earlier
        run there of other settings or code is kept in its ``history/`` (``dualarm.run_history``).
    progress : a progress bar on stderr

    Returns
    -------
    Run
        Its ``status`` is "ok" or says how the run failed; a failed controller does not raise.

    Raises
    ------
    dualarm.config.ConfigError
        If the config is invalid, or has a sweep block (run sweeps with ``dualarm batch``).
    dualarm.results.OutDirError
        If ``out`` is not dualarm's to write (a file, a folder of yours) or another process writes it.
    """
    file = None if isinstance(config, (ExperimentConfig, Mapping)) else str(config)
    if not isinstance(config, ExperimentConfig):
        config = load_experiment(config)
    if config.sweep is not None:
        raise ConfigError([f"{config.name}: sweep: expected no sweep block for dualarm.run (run sweeps with "
                           "'dualarm batch'), got a sweep"])
    result = run_experiment(config, None if out is None else Path(out), progress=progress, file=file)
    return _from_result(config, result)


def open_run(path: str | Path) -> Run:
    """A run folder written by ``dualarm run``, :func:`run` or a batch (``<batch>/runs/<id>/``), read back.

    Raises
    ------
    dualarm.results.RunDirError
        If ``path`` is not a run folder or is damaged (the file and the problem named).
    """
    from dualarm.report import load_run

    record = load_run(Path(path))
    frames = {name: frame.set_axis(api_columns(list(frame.columns)), axis=1) for name, frame in record.runs.items()}
    return Run(config=record.config, status=run_status(m["status"] for m in record.metrics["controllers"].values()),
               path=record.run_dir, versions=record.versions, results=record.metrics, _frames=frames)


#: open_batch's columns before the swept settings: the run's, then the controller's.
BATCH_RUN_COLUMNS = ("run_id", "file", "experiment", "index", "seed", "run_status")


def open_batch(path: str | Path) -> pd.DataFrame:
    """A batch folder (``dualarm batch --out``) as one row per run and controller.

    The runs are those of the batch's ``summary.csv`` (the last batch written there), or every run under
    ``runs/`` when it has none. Columns: ``run_id``, ``file``, ``experiment``, ``index``, ``seed``,
    ``run_status`` ("ok", "diverged", ..., "error" for a run that raised, "not run"), then one column per
    swept setting named by its dotted key (e.g. ``uncertainty.mass_factor``; list values as tuples), then
    ``controller`` and the columns of :attr:`Run.metrics` (``status``, ``rmse_x`` ...). A run without
    results (error, not run, damaged) has one row with ``controller`` None.

    Raises
    ------
    dualarm.results.RunDirError
        If ``path`` is not a batch folder (no ``runs/``).
    """
    from dualarm.batch.store import RunStore

    store = RunStore(Path(path))
    if not store.runs.is_dir():
        raise RunDirError(f"{path} is not a batch folder written by dualarm batch: no runs/ folder")
    rows = []
    swept: dict[str, None] = {}
    for rid in _batch_run_ids(store):
        record = store.status(rid) or {"status": "not run"}
        params = {k: tuple(v) if isinstance(v, list) else v for k, v in (record.get("params") or {}).items()}
        swept.update(dict.fromkeys(params))
        head = {"run_id": rid, "file": record.get("file"), "experiment": None, "index": record.get("index"),
                "seed": record.get("seed"), "run_status": record["status"], **params}
        try:
            results = read_metrics(store.run_dir(rid) / "metrics.json") if store.is_finished(rid) else None
        except RunDirError:
            results = None
        if results is None:
            rows.append({**head, "run_status": "damaged" if store.damage(rid) else head["run_status"],
                         "controller": None})
            continue
        head["experiment"] = _experiment_name(store.run_dir(rid))
        rows += [{**head, **row} for row in metrics_frame(results).reset_index().to_dict(orient="records")]
    metric_columns = ["controller", *metrics_rows({"controllers": {}, "improvement_pct": {}})[0][1:]]
    return pd.DataFrame(rows, columns=[*BATCH_RUN_COLUMNS, *(k for k in swept if k not in BATCH_RUN_COLUMNS),
                                       *metric_columns])


def _batch_run_ids(store: Any) -> list[str]:
    """The run ids of the batch's summary.csv, or of every folder under runs/ when it has none (or is unreadable)."""
    summary = store.root / "summary.csv"
    try:
        ids = pd.read_csv(summary, usecols=["run_id"], dtype=str)["run_id"].dropna().tolist()
        return list(dict.fromkeys(ids))
    except (OSError, ValueError, pd.errors.ParserError, UnicodeDecodeError):   # none, or not one of ours
        pass
    return sorted(p.name for p in store.runs.iterdir() if p.is_dir() and not p.name.startswith("."))


def _experiment_name(run_dir: Path) -> str | None:
    from dualarm.config.loading import parse_yaml

    try:
        config = parse_yaml((run_dir / "config.yaml").read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, yaml.YAMLError):   # damaged: the name is a label, not a blocker
        return None
    return config.get("name") if isinstance(config, dict) else None
