"""``dualarm bench oscillation``: the torque check (:mod:`dualarm.oscillation`) on its labelled set.

The set is ``oscillation_cases.yaml`` beside this module: runs of the repository's experiment files with
overrides, each labelled ``smooth`` or ``oscillating`` by looking at its torques (the file says how). Every
case is simulated by the loop of ``dualarm run`` against the plant FMU (about a minute of CPU for the whole
set) and the check's verdict (a limit cycle found or not) compared with its label:

- the confusion tables (label x verdict), for the ``tuning`` cases and for the ``held_out`` ones, and per kind;
- the statuses per label, and the physically absurd bound: every case whose torque after the start
  transient passes ``divergence.max_torque_factor`` x its need must be not ok (``absurd_not_ok``);
- the rule behind ``divergence.limit_cycle_amplitude``, on the tuning cases only: the geometric mean of the
  largest excess of a run labelled without a limit cycle and the smallest of a run labelled with one
  (``limit_cycle_amplitude_rule``), beside the value in use and the margins of both splits;
- the same separation for other disturbance allowances G (:data:`GAINS`; ``dualarm.oscillation`` uses 3),
  on the tuning cases.

``python -m dualarm.benchmarks.oscillation [--plots DIR] [--markdown] [--cases NAME ...]`` prints the
per-case table and the confusion tables as Markdown (the README's), and with ``--plots`` draws each case's
torques as they were labelled (no verdict on them).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from ..config import load_raw, validate, variant_raw
from ..config.schema import Ablation
from ..experiment import simulate
from ..files import atomic_file
from ..fmi import PlantFMU
from ..oscillation import window_excess
from .stability import EXPERIMENTS

CASES_FILE = Path(__file__).with_name("oscillation_cases.yaml")
LABELS = ("smooth", "oscillating")
#: Columns of the confusion tables: the check's verdicts, and "stopped" (the loop stopped the run).
VERDICTS = ("smooth", "oscillating", "stopped")
#: The statuses a case can get ("stopped": the loop stopped it inside its error bound's check).
STATUSES = ("ok", "oscillating", "diverged", "stopped")
SPLITS = ("tuning", "held_out")
#: Disturbance allowances compared on the tuning cases.
GAINS = (1.0, 2.0, 3.0, 5.0)


@dataclass(frozen=True)
class Case:
    """One labelled run: ``file`` (in experiments/) with ``set`` overrides, its ``controller``, its ``label``."""

    name: str
    kind: str
    split: str
    label: str
    file: str
    controller: str
    set: dict
    zoom: float

    def config(self):
        """The validated experiment config of the case."""
        source = EXPERIMENTS / self.file
        raw = variant_raw(load_raw(source), Ablation(name=self.name, set=self.set), str(source))
        return validate(raw, f"{self.file} ({self.name})")


def load_cases(path: Path = CASES_FILE) -> list[Case]:
    """The cases of ``path``, each checked (label, split, keys)."""
    entries = load_raw(path)["cases"]
    cases = []
    for entry in entries:
        case = Case(**{k: entry[k] for k in Case.__dataclass_fields__})
        if case.label not in LABELS or case.split not in SPLITS:
            raise ValueError(f"{path}: case {case.name}: label {case.label!r} or split {case.split!r} unknown")
        cases.append(case)
    names = [c.name for c in cases]
    if len(set(names)) != len(names):
        raise ValueError(f"{path}: case names repeat")
    return cases


@dataclass
class CaseResult:
    """A simulated case: its status (``stopped`` if the loop stopped it), the check's numbers and, for the
    plots and the gain comparison, its torques."""

    case: Case
    status: str
    cause: str | None
    largest_excess: float | None
    peak_ratio: float | None
    limit_cycles: list
    t: np.ndarray
    tau: np.ndarray
    tau_d: np.ndarray
    start: float
    need: float
    seconds: float

    @property
    def verdict(self) -> str:
        """"oscillating" if the check found a limit cycle, "smooth" if not, "stopped" if the loop stopped the run."""
        return "stopped" if self.status == "stopped" else "oscillating" if self.limit_cycles else "smooth"

    @property
    def correct(self) -> bool:
        return self.verdict == self.case.label


def run_case(case: Case, fmu: PlantFMU) -> CaseResult:
    """Simulate one case through ``fmu``."""
    config = case.config()
    spec = next(s for s in config.controllers if s.name == case.controller)
    started = time.perf_counter()
    run = simulate(fmu, spec, config)
    m = run.metrics
    check = m.get("torque_check") or {}
    col = {name: i for i, name in enumerate(run.header)}
    tau = run.data[:, [col[f"tau[{j}]"] for j in range(1, 7)]]
    tau_d = run.data[:, [col[f"tau_d[{j}]"] for j in range(1, 7)]]
    finished = m["status"] in ("ok", "oscillating") or (m["status"] == "diverged" and check)
    return CaseResult(case=case, status=m["status"] if finished else "stopped", cause=m["error"],
                      largest_excess=check.get("largest_excess"), peak_ratio=check.get("peak_torque_ratio"),
                      limit_cycles=check.get("limit_cycles", []), t=run.data[:, col["t"]], tau=tau, tau_d=tau_d,
                      start=config.divergence.start_transient, need=check.get("torque_need", math.nan),
                      seconds=time.perf_counter() - started)


def run_cases(cases: Sequence[Case], progress: bool = False) -> list[CaseResult]:
    """Every case, through one FMU (built on demand, as ``dualarm run`` does)."""
    from dualarm_fmu.build import build_fmu

    fmu = PlantFMU(build_fmu())
    try:
        out = []
        for case in cases:
            out.append(run_case(case, fmu))
            if progress:
                r = out[-1]
                print(f"{case.name}: {r.status} ({r.seconds:.2f} s)", file=sys.stderr, flush=True)
        return out
    finally:
        fmu.close()


def confusion(results: Sequence[CaseResult], column: str = "verdict") -> dict[str, dict[str, int]]:
    """``{label: {verdict: count}}`` over ``results`` (``column="status"``: ``{label: {status: count}}``)."""
    table = {label: dict.fromkeys(VERDICTS if column == "verdict" else STATUSES, 0) for label in LABELS}
    for r in results:
        table[r.case.label][getattr(r, column)] += 1
    return table


def _has_cycle(r: CaseResult) -> bool:
    return r.case.label == "oscillating"


def separation(results: Sequence[CaseResult], gain: float | None = None) -> dict[str, float | None]:
    """The largest excess (over the need) of the finished runs labelled without a limit cycle and the smallest
    of those labelled with one; with ``gain``, recomputed for that disturbance allowance."""
    def excess(r: CaseResult) -> float:
        if gain is None:
            return r.largest_excess
        w = window_excess(r.t, r.tau, r.tau_d, float(r.t[0]) + r.start, gain=gain)
        return float(w.rms.max() / r.need) if len(w.rms) else 0.0

    finished = [r for r in results if r.status != "stopped" and r.largest_excess is not None]
    without = [excess(r) for r in finished if not _has_cycle(r)]
    with_ = [excess(r) for r in finished if _has_cycle(r)]
    high, low = (max(without) if without else None), (min(with_) if with_ else None)
    return {"largest_without_cycle": high, "smallest_with_cycle": low,
            "ratio": (low / high) if high and low else None}


def measure(cases: Sequence[Case] | None = None, results: Sequence[CaseResult] | None = None) -> dict[str, Any]:
    """The confusion tables per split and per kind, the tuning rule and the gain comparison."""
    from ..config.schema import DivergenceSection

    results = list(results) if results is not None else run_cases(cases if cases is not None else load_cases())
    defaults = DivergenceSection()
    in_use = defaults.limit_cycle_amplitude
    out: dict[str, Any] = {"cases": len(results)}
    for split in SPLITS:
        part = [r for r in results if r.case.split == split]
        out[split] = {"cases": len(part), "correct": sum(r.correct for r in part), "confusion": confusion(part),
                      "statuses": confusion(part, "status"), "separation": separation(part)}
    absurd = [r for r in results if r.peak_ratio is not None and r.peak_ratio > defaults.max_torque_factor]
    out["absurd_not_ok"] = f"{sum(r.status != 'ok' for r in absurd)} of {len(absurd)}"
    out["kinds"] = {kind: {"cases": sum(r.case.kind == kind for r in results),
                           "correct": sum(r.correct for r in results if r.case.kind == kind),
                           "labels": sorted({r.case.label for r in results if r.case.kind == kind})}
                    for kind in dict.fromkeys(r.case.kind for r in results)}
    tuning = out["tuning"]["separation"]
    if tuning["largest_without_cycle"] and tuning["smallest_with_cycle"]:
        out["limit_cycle_amplitude_rule"] = float(f"{math.sqrt(tuning['largest_without_cycle'] * tuning['smallest_with_cycle']):.2g}")
    out["limit_cycle_amplitude_in_use"] = in_use
    tuned = [r for r in results if r.case.split == "tuning"]
    out["gains_on_tuning"] = {f"{g:g}": separation(tuned, gain=g) for g in GAINS}
    out["wrong"] = [f"{r.case.name} ({r.case.split}): labelled {r.case.label}, found {r.verdict}" for r in results
                    if not r.correct]
    out["seconds"] = round(sum(r.seconds for r in results), 1)
    return out


# ---------------------------------------------------------------------------------------------- printing
def _g(x: float | None) -> str:
    return "-" if x is None else f"{x:.3g}"


def markdown(results: Sequence[CaseResult], summary: dict[str, Any]) -> list[str]:
    """The confusion tables (tuning, held-out), the per-kind counts and the per-case table, in Markdown."""
    lines = []
    for split in SPLITS:
        s = summary[split]
        lines += [f"{split.replace('_', '-')} cases: {s['correct']} of {s['cases']} right; largest excess of a "
                  f"smooth run {_g(s['separation']['largest_without_cycle'])}, smallest of an oscillating one "
                  f"{_g(s['separation']['smallest_with_cycle'])} (x the need)", "",
                  "| label \\ found | " + " | ".join(VERDICTS) + " | status: " + ", ".join(STATUSES[:3]) + " |",
                  "|---|" + "---:|" * len(VERDICTS) + "---|"]
        for label, row in s["confusion"].items():
            st = s["statuses"][label]
            lines.append(f"| {label} | " + " | ".join(str(row[v]) for v in VERDICTS) + " | "
                         + ", ".join(str(st[x]) for x in STATUSES[:3]) + " |")
        lines.append("")
    lines += ["| kind | cases | labels | right |", "|---|---:|---|---:|"]
    for kind, k in summary["kinds"].items():
        lines.append(f"| {kind} | {k['cases']} | {', '.join(k['labels'])} | {k['correct']} |")
    lines += ["", "| case | kind | split | label | found | status | largest excess (x need) | peak torque (x need) "
              "| limit cycles (s) |", "|---|---|---|---|---|---|---:|---:|---|"]
    for r in results:
        cycles = ", ".join(f"{a:.3g}-{b:.3g}" for a, b in r.limit_cycles) or "-"
        lines.append(f"| {r.case.name} | {r.case.kind} | {r.case.split} | {r.case.label} | {r.verdict} | {r.status} "
                     f"| {_g(r.largest_excess)} | {_g(r.peak_ratio)} | {cycles} |")
    return lines


def plot(r: CaseResult, path: Path) -> None:
    """The torques of one case as they were labelled: the whole run on a symmetric log scale, a 50 ms zoom at the
    case's ``zoom``, the spectrum after the start transient; nothing of the check's verdict."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    ok = np.all(np.isfinite(r.tau), axis=1)
    t, tau = r.t[ok], r.tau[ok]
    fig = Figure(figsize=(15, 3.4), dpi=70, layout="constrained")
    FigureCanvasAgg(fig)
    a, b, c = fig.subplots(1, 3)
    a.plot(t, tau, linewidth=0.7)
    a.set_yscale("symlog", linthresh=50.0)
    a.axvline(r.start, color="grey", linestyle=":")
    a.set_title(f"{r.case.name} (the start transient ends at the dotted line)", fontsize=9)
    a.set_xlabel("t (s)")
    a.set_ylabel("tau (N m)")
    z = min(max(r.case.zoom, t[0]), t[-1] - 0.05)
    m = (t >= z) & (t < z + 0.05)
    b.plot(t[m], tau[m], ".-", markersize=2, linewidth=0.7)
    b.set_title(f"{z:.3g}-{z + 0.05:.3g} s", fontsize=9)
    late = t >= r.start
    if late.sum() > 8:
        x = tau[late] - tau[late].mean(axis=0)
        spectrum = np.sum(np.abs(np.fft.rfft(x * np.hanning(len(x))[:, None], axis=0)) ** 2, axis=1)
        c.semilogy(np.fft.rfftfreq(len(x), t[1] - t[0]), spectrum + 1e-30, linewidth=0.7)
        c.set_xlabel("Hz")
        c.set_title("torque spectrum after the start transient (joints summed)", fontsize=9)
    with atomic_file(path) as handle:
        fig.savefig(handle, format="png")


def main(argv: list[str] | None = None) -> int:
    """``python -m dualarm.benchmarks.oscillation [--plots DIR] [--cases NAME ...]``."""
    parser = argparse.ArgumentParser(prog="python -m dualarm.benchmarks.oscillation")
    parser.add_argument("--plots", type=Path, help="draw every case's torques into this folder (one PNG a case)")
    parser.add_argument("--cases", nargs="+", help="only these cases")
    args = parser.parse_args(argv)
    cases = load_cases()
    if args.cases:
        unknown = set(args.cases) - {c.name for c in cases}
        if unknown:
            print(f"unknown cases: {', '.join(sorted(unknown))}", file=sys.stderr)
            return 2
        cases = [c for c in cases if c.name in args.cases]
    results = run_cases(cases, progress=True)
    summary = measure(results=results)
    print("\n".join(markdown(results, summary)))
    print(f"\nphysically absurd torques (> max_torque_factor x the need) not ok: {summary['absurd_not_ok']}")
    print(f"limit_cycle_amplitude: rule on the tuning cases {summary.get('limit_cycle_amplitude_rule')}, "
          f"in use {summary['limit_cycle_amplitude_in_use']}")
    for g, s in summary["gains_on_tuning"].items():
        print(f"G = {g}: largest excess without a limit cycle {_g(s['largest_without_cycle'])}, smallest with "
              f"{_g(s['smallest_with_cycle'])}, ratio {_g(s['ratio'])}")
    if args.plots:
        for r in results:
            plot(r, args.plots / f"{r.case.name}.png")
        print(f"plots: {args.plots}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
