"""The research question of the paper's networks: is there an RBF setting under which they learn a
state-dependent term and beat integral action (``ftsmc_integral``) on held-out conditions?

Two commands:

- ``python -m dualarm.benchmarks.rbf_search plan [--out FILE]`` writes the batch file
  ``experiments/rbf_search.yaml``. The inputs' range along the path is measured on the tuning condition
  (the held-out file's base: the paper's path, the authors' disturbance, plant 1.3 x nominal, 1 ms, the
  map's gains; it is a cell of the stability map) by a run of ``ftsmc_integral``, and every setting's
  centres and widths are placed relative to it, per coordinate:

  - inputs (both networks): the measured state ``[q, dq]`` / ``[z, dz]``, the errors ``[e, de]``, the
    reference ``[z_d, dz_d]``, the sliding variables ``s`` / ``s_0`` (:data:`INPUT_FAMILIES`);
  - centres over each coordinate's range ``[min, max]`` along that run, on the box's diagonal or as a
    Latin hypercube (``layout``);
  - widths ``f x (max - min)`` per coordinate, f in :data:`WIDTH_FACTORS`;
  - features normalised or not; N = 1000 nodes;

  plus the paper's layer (centres in [-2, 2] in every coordinate, width 30) as a reference row. Every
  setting runs with ``nn_ftsmc_robust``'s normalised law (the output at the current features integrates
  ``k_I = 2e4`` times its sliding variable whatever the basis, so a setting differs from ``ftsmc_integral``
  only by what the features add), on the tuning case and on held-out cases of ``experiments/heldout.yaml``
  (:data:`HELDOUT_CASES`); ``ftsmc_integral`` runs on the same cases.
- ``python -m dualarm.benchmarks.rbf_search table OUT [--brief]`` prints the evidence from the batch
  (``dualarm batch experiments/rbf_search.yaml --jobs 2 --out OUT``): per setting, its RMSE against
  ``ftsmc_integral`` on the tuning case and on each held-out case, and whether what it learned depends
  on the state (the features' energy off one constant vector, the learned function's variation over
  the run's states, from :mod:`dualarm.network_analysis`). ``--brief`` keeps, per input family and width,
  the setting best on the tuning case (what tuning on it would choose); the verdict below either table
  is over every setting.
"""

from __future__ import annotations

import argparse
import copy
import json
import math
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import yaml

from dualarm.config import load_raw, validate
from dualarm.config.loading import load_record
from dualarm.experiment import simulate
from dualarm.inprocess_plant import InProcessPlant
from dualarm.metrics import AXES
from dualarm.files import write_text

ROOT = Path(__file__).resolve().parents[3]
HELDOUT = ROOT / "experiments" / "heldout.yaml"
PLAN = ROOT / "experiments" / "rbf_search.yaml"
#: The tuning case: the held-out file's base condition (a cell of the stability map).
TUNING = "tuning"
#: Held-out cases the search is scored on: a subset of experiments/heldout.yaml's (to keep the batch in minutes) and
#: :data:`REPEATED`.
HELDOUT_CASES = ("noise_s1", "heavy_object", "random_params_s1", "long_path", "long_path_no_disturbance")
#: The condition most favourable to learning a function of the state: the 10 s out-and-back path of the held-out
#: set without external disturbance, so the unknown term is the model error alone (a function of the state and
#: its derivatives) and every state is visited again; defined here, not in experiments/heldout.yaml.
REPEATED = {"name": "long_path_no_disturbance",
            "set": {"timing.duration": 10.0, "disturbance": {"kind": "none"},
                    "trajectory": {"waypoints": [[0.54, 1.4, 0.0], [1.2, 1.9, 0.349], [0.54, 1.4, 0.0],
                                                 [1.2, 1.9, 0.349], [0.54, 1.4, 0.0]],
                                   "durations": [2.0592, 2.0592, 2.0592, 2.0592]}}}
#: Network inputs: family -> (arm_inputs, object_inputs).
INPUT_FAMILIES = {"state": ("q_dq", "z_dz"), "error": ("e_de", "e_de"), "reference": ("zd_dzd", "zd_dzd"),
                  "sliding": ("s", "s")}
WIDTH_FACTORS = (0.1, 0.3, 1.0, 3.0)
LAYOUTS = ("diagonal", "random")
NODES = 1000
BASELINE = "ftsmc_integral"
NETWORK = "nn"
#: The network controller's law: nn_ftsmc_robust's (normalised, trapezoidal, gated), the map's layers.
LAW = {"name": NETWORK, "type": "nn_ftsmc_robust", "boundary_layer": 1.0, "boundary_layer_0": 1.0}
#: The paper's layer under that law (nn_ftsmc_robust as shipped): a reference row.
PAPER_LAYER = "paper_layer"


def _sig(v: float) -> float:
    """4 significant digits (the plan's figures: far finer than the width factors' steps)."""
    return float(f"{v:.4g}")


def tuning_ranges() -> dict[str, list[tuple[float, float]]]:
    """Per input (q_dq, z_dz, e_de, zd_dzd, s, s_0): each coordinate's (min, max) over a run of the held-out
    file's ftsmc_integral on its base condition."""
    raw = load_raw(HELDOUT)
    base = {k: v for k, v in raw.items() if k != "sweep"}
    base["controllers"] = [c for c in raw["controllers"] if c["name"] == BASELINE]
    base["baseline"] = None
    config = validate(base, str(HELDOUT))
    run = simulate(InProcessPlant(), config.controllers[0], config)
    col = {n: i for i, n in enumerate(run.header)}

    def block(name: str, size: int) -> np.ndarray:
        return run.data[:, col[f"{name}[1]"]:col[f"{name}[1]"] + size]

    signals = {"q_dq": np.hstack([block("q", 6), block("dq", 6)]), "z_dz": np.hstack([block("z", 3), block("dz", 3)]),
               "e_de": np.hstack([block("e", 3), block("dz_d", 3) - block("dz", 3)]),
               "zd_dzd": np.hstack([block("z_d", 3), block("dz_d", 3)]), "s": block("s", 6), "s_0": block("s_0", 3)}
    return {k: [(_sig(lo), _sig(hi)) for lo, hi in zip(v.min(axis=0), v.max(axis=0))] for k, v in signals.items()}


def _layer(ranges: list[tuple[float, float]], factor: float, layout: str, normalised: bool) -> dict:
    return {"nodes": NODES, "centre_ranges": [list(r) for r in ranges],
            "widths": [_sig(factor * (hi - lo)) for lo, hi in ranges], "layout": layout, "normalised": normalised}


def settings_grid(ranges: dict[str, list[tuple[float, float]]]) -> list[dict]:
    """Every setting of the network controller: ``{description, arm_inputs, object_inputs, rbf, rbf_0}``, the
    paper's layer first."""
    out = [{"description": PAPER_LAYER, "arm_inputs": "q_dq", "object_inputs": "z_dz", "rbf": {}, "rbf_0": None}]
    for family, (arm, obj) in INPUT_FAMILIES.items():
        for factor in WIDTH_FACTORS:
            for layout in LAYOUTS:
                for normalised in (False, True):
                    out.append({"description": f"{family}, width {factor:g} x range, {layout}"
                                + (", normalised" if normalised else ""),
                                "arm_inputs": arm, "object_inputs": obj,
                                "rbf": _layer(ranges[arm], factor, layout, normalised),
                                "rbf_0": _layer(ranges["s_0" if obj == "s" else obj], factor, layout, normalised)})
    return out


HEADER = """\
# Generated by `python -m dualarm.benchmarks.rbf_search plan` (do not edit; a test keeps it current).
# The RBF settings searched for networks that learn a state-dependent term and beat ftsmc_integral:
#   dualarm batch experiments/rbf_search.yaml --jobs 2 --out reports/rbf_search
#   python -m dualarm.benchmarks.rbf_search table reports/rbf_search      # the README's table
# Centres and widths per coordinate, relative to each input's range along the tuning run (module docstring).
"""


def plan() -> str:
    """The text of ``experiments/rbf_search.yaml``: the held-out file's base, its controllers ftsmc_integral and the
    network controller, the cases, and one zip group over the network's settings (``description`` names each)."""
    raw = load_raw(HELDOUT)
    cases = {c["name"]: c for c in raw["sweep"]["cases"]}
    cases[REPEATED["name"]] = REPEATED
    grid = settings_grid(tuning_ranges())
    doc = {"name": "rbf_search",
           "description": "One RBF setting of the network controller against ftsmc_integral (this key names it).",
           **{k: copy.deepcopy(v) for k, v in raw.items() if k not in ("name", "description", "controllers", "sweep")},
           "controllers": [copy.deepcopy(c) for c in raw["controllers"] if c["name"] == BASELINE] + [dict(LAW)],
           "baseline": BASELINE,
           "sweep": {"cases": [{"name": TUNING, "set": {}}] + [copy.deepcopy(cases[n]) for n in HELDOUT_CASES],
                     "zip": [{"description": [g["description"] for g in grid],
                              **{f"controllers.{NETWORK}.{key}": [g[key] for g in grid]
                                 for key in ("arm_inputs", "object_inputs", "rbf", "rbf_0")}}]}}
    doc["outputs"] = {**doc.get("outputs", {}), "stability": False}
    return HEADER + yaml.safe_dump(doc, sort_keys=False, default_flow_style=None, width=120)


# ------------------------------------------------------------------------------------------------ table
def _runs(out: Path) -> list[dict]:
    """Per finished run of the batch: case, setting (its description), and per controller its status and RMSE
    (over the metrics window for a run that starts off its path), with the network analysis of the network."""
    frame = pd.read_csv(out / "summary.csv")
    rows = []
    for _, r in frame.iterrows():
        path = out / "runs" / str(r["run_id"]) / "metrics.json"
        if not path.is_file():
            continue
        metrics = load_record(path)     # bounded, as every file read back from a batch
        window = bool(r.get("start_off_path"))
        result = {"case": r.get("sweep:case"), "setting": r.get("sweep:description"),
                  "networks": (metrics.get("networks") or {}).get(NETWORK)}
        for name in (BASELINE, NETWORK):
            m = metrics["controllers"].get(name) or {"status": "not run"}
            result[name] = {"status": m["status"],
                            "rmse": ((m.get("window") or {}).get("rmse") if window else m.get("rmse"))}
        rows.append(result)
    return rows


def _ratio(a: dict | None, b: dict | None) -> float:
    """The worst axis's RMSE ratio a / b (< 1: a is better on every axis), NaN if either is missing."""
    if not a or not b or any(a.get(x) is None or not b.get(x) for x in AXES):
        return math.nan
    return max(a[x] / b[x] for x in AXES)


def table_rows(out: Path) -> list[dict]:
    """Per network setting: its worst-axis RMSE ratio to ftsmc_integral per case (ftsmc_integral run beside it in
    the same run), statuses, and the state-dependence figures over its runs."""
    settings: dict[str, dict] = {}
    for r in _runs(Path(out)):
        s = settings.setdefault(r["setting"], {"setting": r["setting"], "ratio": {}, "status": {}, "networks": {}})
        net, base = r[NETWORK], r[BASELINE]
        s["status"][r["case"]] = net["status"] if base["status"] == "ok" else f"{BASELINE} {base['status']}"
        s["ratio"][r["case"]] = _ratio(net["rmse"], base["rmse"]) if net["status"] == base["status"] == "ok" \
            else math.nan
        s["networks"][r["case"]] = r["networks"]
    rows = []
    for s in settings.values():
        held = [s["ratio"].get(c, math.nan) for c in HELDOUT_CASES]
        nets = [n for n in s["networks"].values() if n]
        s["beats_on"] = sum(1 for v in held if v < 1.0)
        s["best_held_out"] = min((v for v in held if math.isfinite(v)), default=math.nan)
        s["off_axis_energy"] = max((n[k]["off_axis_energy"] for n in nets for k in ("arm", "object")), default=math.nan)
        s["learned_variation"] = max((n[k]["learned_variation"] for n in nets for k in ("arm", "object")),
                                     default=math.nan)
        rows.append(s)
    return rows


def _fmt(v: float) -> str:
    return "-" if v is None or (isinstance(v, float) and not math.isfinite(v)) else f"{v:.3g}"


def brief(rows: list[dict]) -> list[dict]:
    """Per input family and width factor, the setting (layout, normalisation) best on the tuning case: the
    choice a user tuning on that case would make; the paper's layer first."""
    groups: dict[str, list[dict]] = {}
    for s in rows:
        groups.setdefault(",".join(s["setting"].split(",")[:2]), []).append(s)      # "family, width f x range"

    def tuned(s: dict) -> float:
        v = s["ratio"].get(TUNING, math.nan)
        return v if math.isfinite(v) else math.inf

    return [min(g, key=tuned) for g in groups.values()]


def markdown(rows: list[dict], sort: bool = True) -> str:
    """The search table: one row per setting, sorted by its tuning-case ratio (``sort``) or as given."""
    cases = [TUNING, *HELDOUT_CASES]
    head = (["setting"] + [f"{c} RMSE / ftsmc_integral" for c in cases]
            + ["held-out cases better than ftsmc_integral", "features' energy off one constant vector (max)",
               "learned function's variation (max)"])
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    ordered = sorted(rows, key=lambda s: (math.isnan(s["ratio"].get(TUNING, math.nan)),
                                          s["ratio"].get(TUNING, math.nan))) if sort else rows
    for s in ordered:
        cells = [s["setting"]]
        for c in cases:
            st = s["status"].get(c, "not run")
            cells.append(_fmt(s["ratio"].get(c, math.nan)) if st == "ok" else st)
        cells += [f"{s['beats_on']} of {len(HELDOUT_CASES)}", _fmt(s["off_axis_energy"]), _fmt(s["learned_variation"])]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines + ["", verdict(rows)])


def verdict(rows: list[dict]) -> str:
    """What the search found, in plain words, from the figures."""
    n_held = len(HELDOUT_CASES)
    state = [s for s in rows if s["learned_variation"] > 0.05]
    winners = [s for s in rows if s["beats_on"] == n_held]
    text = [f"{len(rows)} settings; {len(state)} learned a state-dependent term (the learned function varies by more "
            f"than 5 % of its size over a run's states); {len(winners)} beat ftsmc_integral on every axis of all "
            f"{n_held} held-out cases"
            + (" (" + "; ".join(f"{s['setting']}: by {100 * (1 - max(s['ratio'][c] for c in HELDOUT_CASES)):.2g} "
                                f"to {100 * (1 - s['best_held_out']):.2g} %" for s in winners) + ")" if winners else "")
            + "."]
    finite = [(v, s["setting"], c) for s in rows for c, v in s["ratio"].items() if c != TUNING and math.isfinite(v)]
    if finite:
        v, setting, case = min(finite)
        text.append(f"The largest gain over ftsmc_integral on any held-out case: {100 * (1 - v):.3g} % on the worst "
                    f"axis ({setting}, {case}).")
    failing = [s["setting"] for s in rows if any(st != "ok" for st in s["status"].values())]
    if failing:
        text.append(f"{len(failing)} settings are not ok (oscillating or diverged) in at least one case.")
    ranked = [s for s in rows if math.isfinite(s["ratio"].get(TUNING, math.nan))]
    if ranked:
        best = min(ranked, key=lambda s: s["ratio"][TUNING])
        held = ", ".join(f"{c} {_fmt(best['ratio'].get(c, math.nan)) if best['status'].get(c) == 'ok' else best['status'].get(c)}"
                         for c in HELDOUT_CASES)
        text.append(f"Chosen on the tuning case alone, the best setting is {best['setting']} (RMSE ratio "
                    f"{_fmt(best['ratio'][TUNING])}); held out it gives {held}.")
    return " ".join(text)


def main(argv: list[str] | None = None) -> int:
    """``python -m dualarm.benchmarks.rbf_search plan [--out FILE] | table OUT [--json]``."""
    parser = argparse.ArgumentParser(prog="python -m dualarm.benchmarks.rbf_search")
    sub = parser.add_subparsers(dest="what", required=True)
    p = sub.add_parser("plan", help="write experiments/rbf_search.yaml")
    p.add_argument("--out", type=Path, default=PLAN)
    t = sub.add_parser("table", help="the search table from a batch of it")
    t.add_argument("out", type=Path)
    t.add_argument("--brief", action="store_true",
                   help="per input family and width, only the setting best on the tuning case")
    t.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    if args.what == "plan":
        if args.out.exists() and not args.out.read_text(encoding="utf-8").startswith(HEADER.splitlines()[0]):
            print(f"python -m dualarm.benchmarks.rbf_search: {args.out} exists and is not a file this command wrote; "
                  "not overwritten", file=sys.stderr)
            return 2
        write_text(args.out, plan())
        print(args.out)
        return 0
    if not (args.out / "summary.csv").is_file():
        print(f"python -m dualarm.benchmarks.rbf_search: {args.out / 'summary.csv'}: no batch summary", file=sys.stderr)
        return 2
    rows = table_rows(args.out)
    if args.brief:
        shown = brief(rows)
        text = markdown(shown, sort=False).split("\n\n")[0] + "\n\n" + verdict(rows)
    print(json.dumps(brief(rows) if args.brief else rows, default=str) if args.json else
          (text if args.brief else markdown(rows)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
