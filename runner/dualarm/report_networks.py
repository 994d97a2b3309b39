"""Report section "What the networks add": how far the RBF features moved along the run, the integral gain the
networks amount to, and their RMSE beside integral action (``ftsmc_integral``) and the constant-features ablation.

It reads ``metrics.json``'s ``networks`` entry (:mod:`dualarm.network_analysis`, computed when the run was
simulated) and the controllers' and ablations' RMSE; it returns Markdown lines for
``dualarm.report.render_markdown``, none for a run without network controllers.
"""

from __future__ import annotations

from typing import Any

from dualarm.metrics import AXES

INTEGRAL_TYPE = "ftsmc_integral"


def _num(v: Any, digits: int = 4) -> str:
    return "-" if v is None else f"{v:.{digits}g}"


def _pct(v: float) -> str:
    return f"{v:.2g} %" if abs(v) < 1 else f"{v:.3g} %"


def _gain(pair: list | None) -> str:
    if not pair:
        return "-"
    lo, hi = pair
    return _num(lo) if abs(hi - lo) <= 1e-9 * abs(hi) else f"{_num(lo)} to {_num(hi)}"


def _better(rmse: dict, reference: dict) -> str:
    """Per axis, how much lower ``rmse`` is than ``reference`` (%; negative: higher)."""
    cells = []
    for a in AXES:
        r, ref = rmse.get(a), reference.get(a)
        cells.append("-" if r is None or not ref else f"{100.0 * (ref - r) / ref:+.3g}")
    return ", ".join(cells)


def network_lines(record) -> list[str]:
    """The section's lines (none if the run has no network analysis)."""
    analysed = record.metrics.get("networks") or {}
    if not analysed:
        return []
    specs = {c.get("name"): c for c in record.config.get("controllers", []) if isinstance(c, dict)}
    ctrl = record.metrics["controllers"]
    lines = ["### What the networks add", "",
             "How far each network's features moved over this run (sampled control steps), the integral gain its "
             "adaptation law amounts to at those features, and how much the function it learned (its output with "
             "the final weights over the run's states) varies relative to its size. Features that do not move make "
             "a network an integral term on its sliding variable (`ftsmc_integral`).", "",
             "| controller | network | inputs | largest change of one feature | least cosine to the first step's "
             "features | energy off one constant vector | integral gain along the run | learned function's variation |",
             "|---|---|---|---|---|---|---|---|"]
    for name, figures in analysed.items():
        spec = specs.get(name, {})
        for net, inputs in (("arm", spec.get("arm_inputs", "q_dq")), ("object", spec.get("object_inputs", "z_dz"))):
            f = figures.get(net) or {}
            lines.append(f"| {name} | {net} | {inputs} | {_pct(100 * f.get('feature_change', 0.0))} | "
                         f"{f.get('min_cosine', float('nan')):.7f} | {_num(f.get('off_axis_energy'), 2)} | "
                         f"{_gain(f.get('integral_gain'))} | {_pct(100 * f.get('learned_variation', 0.0))} |")
    lines += ["", "Integral gain: N m per rad/s per s (arm), N per m/s per s (object); "
              + ", ".join(f"{n}: {f.get('samples')} steps sampled" for n, f in analysed.items()) + ".", ""]
    integral = [n for n, c in specs.items() if c.get("type") == INTEGRAL_TYPE and n in ctrl]
    rows, gaps = [], []
    for name in integral:
        for label, m in [(f"{n}", ctrl[n]) for n in analysed if n in ctrl] + _constant_feature_rows(record, analysed):
            if m["status"] != "ok" or ctrl[name]["status"] != "ok":
                rows.append(f"| {label} | {name} | {m['status']} vs {ctrl[name]['status']} | - |")
                continue
            rows.append(f"| {label} | {name} | " + ", ".join(_num(m["rmse"][a]) for a in AXES) + " vs "
                        + ", ".join(_num(ctrl[name]["rmse"][a]) for a in AXES) + f" | {_better(m['rmse'], ctrl[name]['rmse'])} |")
            if label in analysed:
                gaps += [(100.0 * (ctrl[name]["rmse"][a] - m["rmse"][a]) / ctrl[name]["rmse"][a], label, a)
                         for a in AXES if ctrl[name]["rmse"][a]]
    if rows:
        settings = "; ".join(f"{n}: integral_gain {_num(specs[n].get('integral_gain'))}, integral_gain_0 "
                             f"{_num(specs[n].get('integral_gain_0'))}, {specs[n].get('discretisation')}, gate "
                             f"{specs[n].get('gate')}" for n in integral)
        lines += ["Against integral action (" + settings + "):", "",
                  "| network controller | integral controller | RMSE x, y, theta (m, m, rad): network vs integral "
                  "| network lower by (%: x, y, theta) |", "|---|---|---|---|"] + rows
        lines += ["", "Negative: the network controller's RMSE is higher than integral action's."]
        if gaps:
            best, worst = max(gaps), min(gaps)
            lines += ["", f"Relative to integral action the networks lower the RMSE by {worst[0]:+.3g} % ({worst[1]}, "
                      f"{worst[2]}) to {best[0]:+.3g} % ({best[1]}, {best[2]}) (negative: higher)"
                      + (": at these settings they are integral action." if max(abs(best[0]), abs(worst[0])) < 1.0
                         else ".")]
        lines.append("")
    return lines


def _constant_feature_rows(record, analysed: dict) -> list[tuple[str, dict]]:
    """(label, metrics) of the network controllers in ablations that hold the features constant."""
    out = []
    for ab in record.metrics.get("ablations") or []:
        keys = [k for k, v in (ab.get("set") or {}).items() if k.endswith(".constant_features") and v is True]
        for name, m in (ab.get("controllers") or {}).items():
            if name in analysed and any(k.split(".")[1] == name for k in keys if k.count(".") >= 2):
                out.append((f"{name}, ablation {ab.get('name')}", m))
    return out
