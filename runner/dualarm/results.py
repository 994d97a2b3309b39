"""Writing a run directory atomically: everything goes to a temporary sibling, then one rename.

Layout (the brief's run-directory format)::

    config.yaml, versions.json, timeseries/<controller>.csv, metrics.json, metrics.csv

A reader never sees a half-written directory: :func:`atomic_run_dir` yields a temporary
directory next to the target and moves it into place with ``os.replace`` only when the
block finishes without an exception (an existing run directory is replaced as a whole).
Single files are written with :func:`write_text_atomic` (temp file + ``os.replace``).
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import os
import shutil
import tempfile
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path

import numpy as np
import yaml

from dualarm.metrics import AXES


def write_text_atomic(path: Path, text: str) -> Path:
    """Write ``text`` to ``path`` through a temporary file in the same directory and ``os.replace``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="") as f:
            f.write(text)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
    return path


@contextlib.contextmanager
def atomic_run_dir(out_dir: Path) -> Iterator[Path]:
    """Yield a temporary directory that becomes ``out_dir`` when the block succeeds.

    On an exception the temporary directory is removed and ``out_dir`` is left as it was.
    """
    out_dir = Path(out_dir)
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.", suffix=".tmp", dir=out_dir.parent))
    try:
        yield tmp
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    old = None
    if out_dir.exists():
        old = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.", suffix=".old", dir=out_dir.parent))
        os.replace(out_dir, old / "run")
    os.replace(tmp, out_dir)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def column_names(blocks: Sequence[tuple[str, int]]) -> list[str]:
    """CSV header: ``t``-like size-1 names as is, vectors as ``name[1]..name[n]`` (1-based)."""
    names: list[str] = []
    for name, size in blocks:
        names += [name] if size == 1 else [f"{name}[{i}]" for i in range(1, size + 1)]
    return names


def write_timeseries(path: Path, header: Sequence[str], data: np.ndarray) -> Path:
    """One controller's timeseries as CSV (``%.12g``: more digits than any signal's accuracy)."""
    buf = io.StringIO()
    np.savetxt(buf, data, delimiter=",", header=",".join(header), comments="", fmt="%.12g")
    return write_text_atomic(path, buf.getvalue())


def write_config(path: Path, resolved: Mapping) -> Path:
    """``config.yaml``: the resolved config, loadable again with ``dualarm.config.load_raw``."""
    return write_text_atomic(path, yaml.safe_dump(dict(resolved), sort_keys=False, allow_unicode=True))


def write_json(path: Path, obj: object) -> Path:
    """Pretty JSON (NaN written as null is not JSON's job: callers pass finite numbers or None)."""
    return write_text_atomic(path, json.dumps(obj, indent=2, allow_nan=False) + "\n")


def metrics_rows(metrics: Mapping) -> tuple[list[str], list[list[object]]]:
    """``metrics.csv`` content: one row per controller."""
    header = ["controller", "status", "t_end"]
    header += [f"rmse_{a}" for a in AXES] + [f"max_abs_error_{a}" for a in AXES]
    header += ["rms_torque", "rms_internal_force"] + [f"improvement_pct_{a}" for a in AXES]
    header += ["window_t0", "window_t1"] + [f"window_rmse_{a}" for a in AXES] + [f"window_max_abs_error_{a}" for a in AXES]
    header += [f"window_improvement_pct_{a}" for a in AXES] + ["error"]
    rows = []
    for name, m in metrics["controllers"].items():
        imp = metrics["improvement_pct"].get(name) or {}
        wimp = metrics.get("improvement_pct_window", {}).get(name) or {}
        w = m["window"]
        rows.append([name, m["status"], m["t_end"], *(m["rmse"][a] for a in AXES),
                     *(m["max_abs_error"][a] for a in AXES), m["rms_torque"], m["rms_internal_force"],
                     *(imp.get(a, "") for a in AXES), *w["t"], *(w["rmse"][a] for a in AXES),
                     *(w["max_abs_error"][a] for a in AXES), *(wimp.get(a, "") for a in AXES), m["error"] or ""])
    return header, rows


def write_metrics_csv(path: Path, metrics: Mapping) -> Path:
    """``metrics.csv``: one row per controller (improvement columns empty for the baseline)."""
    header, rows = metrics_rows(metrics)
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(header)
    writer.writerows(rows)
    return write_text_atomic(path, buf.getvalue())
