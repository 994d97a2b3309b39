"""The held-out table: controllers compared case by case on conditions that did not choose their gains.

``python -m dualarm.benchmarks.heldout OUT [--json]`` reads the summary of a batch of
``experiments/heldout.yaml`` (``dualarm batch experiments/heldout.yaml --out OUT``: one run per
``sweep.cases`` entry) and prints, per case, the baseline's RMSE and the improvements

    100 (RMSE_b - RMSE_a) / RMSE_b   (%, per axis x, y, theta; negative: a is worse than b)

of each comparison in :data:`COMPARISONS`. For a run that starts off its path the figures are over
the metrics window (``metrics.window``, t >= 1 s in the file), as the stability map's: the reaching
phase from the initial error dominates the whole run. A controller whose status is not ok
(oscillating, diverged, error) is shown by its status instead of a figure. Statuses are the run's, as
``dualarm run`` labels them.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any, Sequence

import pandas as pd

from dualarm.metrics import AXES

#: (a, b, heading): improvement of controller a over controller b.
COMPARISONS: tuple[tuple[str, str, str], ...] = (
    ("ftsmc_integral", "ftsmc", "ftsmc_integral vs FTSMC"),
    ("nn_ftsmc_robust", "ftsmc", "nn_ftsmc_robust vs FTSMC"),
    ("nn_ftsmc_robust", "ftsmc_integral", "nn_ftsmc_robust vs ftsmc_integral"),
    ("nn_ftsmc_robust_constant", "nn_ftsmc_robust", "constant features vs nn_ftsmc_robust"),
)
BASELINE = "ftsmc"
#: The improvement the README once claimed for nn_ftsmc_robust over FTSMC on the path (%).
CLAIMED = 90.0


def read_summary(out: Path) -> pd.DataFrame:
    """``OUT/summary.csv`` of a batch, one row per run."""
    path = Path(out) / "summary.csv"
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no batch summary (run `dualarm batch experiments/heldout.yaml --out {out}`)")
    return pd.read_csv(path)


def _rmse(row: pd.Series, name: str) -> dict[str, float] | None:
    """The controller's RMSE per axis in a run (over the window if the run starts off its path), None if not ok."""
    if row.get(f"{name}.status") != "ok":
        return None
    metric = "window_rmse" if bool(row.get("start_off_path")) else "rmse"
    values = {a: row.get(f"{name}.{metric}.{a}") for a in AXES}
    return None if any(v is None or not math.isfinite(float(v)) for v in values.values()) else \
        {a: float(v) for a, v in values.items()}


def improvement(a: dict[str, float] | None, b: dict[str, float] | None) -> dict[str, float] | None:
    """``100 (b - a) / b`` per axis, None if either is missing."""
    if a is None or b is None:
        return None
    return {ax: 100.0 * (b[ax] - a[ax]) / b[ax] if b[ax] > 0 else math.nan for ax in AXES}


def case_rows(frame: pd.DataFrame, comparisons: Sequence[tuple[str, str, str]] = COMPARISONS) -> list[dict]:
    """Per run (case): its name, whether figures are over the window, statuses, the baseline's RMSE and each
    comparison's improvement (None where a controller is not ok or absent)."""
    rows = []
    names = sorted({n for a, b, _ in comparisons for n in (a, b)} | {BASELINE})
    for _, row in frame.iterrows():
        case = row.get("sweep:case")
        rmse = {n: _rmse(row, n) for n in names}
        rows.append({"case": case if isinstance(case, str) else str(row.get("run_id")),
                     "window": bool(row.get("start_off_path")),
                     "status": {n: row.get(f"{n}.status") for n in names if f"{n}.status" in row},
                     "baseline_rmse": rmse[BASELINE],
                     "improvement": {heading: improvement(rmse[a], rmse[b]) for a, b, heading in comparisons}})
    return rows


def _cells(values: dict[str, float] | None, status: str) -> str:
    if values is None:
        return status
    return ", ".join(f"{values[a]:.3g}" for a in AXES)


def markdown(rows: list[dict], comparisons: Sequence[tuple[str, str, str]] = COMPARISONS) -> str:
    """The table and a summary of where ``nn_ftsmc_robust`` keeps and loses its advantage."""
    head = (["case", "FTSMC RMSE x, y, theta (m, m, rad)"] + [f"{h} (%: x, y, theta)" for _, _, h in comparisons])
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        not_ok = ", ".join(f"{n} {s}" for n, s in r["status"].items() if s != "ok") or "-"
        cells = [r["case"] + (" (t >= 1 s)" if r["window"] else ""),
                 _cells(r["baseline_rmse"], f"FTSMC {r['status'].get(BASELINE)}")]
        for a, b, heading in comparisons:
            status = next((f"{n} {r['status'].get(n)}" for n in (a, b) if r["status"].get(n) != "ok"), not_ok)
            cells.append(_cells(r["improvement"][heading], status))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines + ["", summary_text(rows)])


def summary_text(rows: list[dict]) -> str:
    """Plain sentences: how many cases keep the claimed improvement, the least, and against integral action."""
    vs_ftsmc = [(r["case"], r["improvement"].get("nn_ftsmc_robust vs FTSMC")) for r in rows]
    vs_integral = [(r["case"], r["improvement"].get("nn_ftsmc_robust vs ftsmc_integral")) for r in rows]
    finished = [(c, v) for c, v in vs_ftsmc if v is not None]
    kept = [c for c, v in finished if min(v.values()) >= CLAIMED]
    lost = [f"{c} ({min(v, key=v.get)} {min(v.values()):.3g} %)" for c, v in finished if min(v.values()) < CLAIMED]
    failed = [c for c, v in vs_ftsmc if v is None]
    out = [f"nn_ftsmc_robust is at least {CLAIMED:g} % better than FTSMC on every axis in {len(kept)} of "
           f"{len(rows)} cases."]
    if lost:
        out.append("Below that: " + "; ".join(lost) + ".")
    if failed:
        out.append("Not ok (no figure): " + ", ".join(failed) + ".")
    gaps = [max(abs(x) for x in v.values()) for _, v in vs_integral if v is not None]
    if gaps:
        out.append(f"Against ftsmc_integral (FTSMC plus its integral action alone) its RMSE differs by at most "
                   f"{max(gaps):.3g} % on any axis of any case.")
    return " ".join(out)


def main(argv: list[str] | None = None) -> int:
    """``python -m dualarm.benchmarks.heldout OUT [--json]``."""
    parser = argparse.ArgumentParser(prog="python -m dualarm.benchmarks.heldout",
                                     description="The held-out table from a batch of experiments/heldout.yaml.")
    parser.add_argument("out", type=Path, help="the batch's --out folder")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    try:
        rows = case_rows(read_summary(args.out))
    except FileNotFoundError as exc:
        print(f"python -m dualarm.benchmarks.heldout: {exc}", file=sys.stderr)
        return 2
    print(json.dumps(rows, default=_json) if args.json else markdown(rows))
    return 0


def _json(value: Any) -> Any:
    return None if isinstance(value, float) and not math.isfinite(value) else str(value)


if __name__ == "__main__":
    raise SystemExit(main())
