"""The paper's Figs. 2-5 redrawn from a run, in the paper's layout, to hold beside the paper's page.

One PNG, laid out as the paper's page: Fig. 2 (the disturbance on each arm's joints 1-3, "Noises")
across the top, Figs. 3 and 4 (object x and y against the reference) side by side, Fig. 5 (theta)
across the bottom; the reference ("SP") a red dashed line; the controller standing for the paper's
FTSMC green and the one for its NN-FTSMC blue, as in the paper (``PlotData.paper``), the others purple,
orange, ... in config order, each drawn thinner than the one before it so that coinciding lines stay
visible. The y range of Figs. 3-5 is that of the reference and of the runs that did not diverge; a
diverged run is drawn up to its end (clipped) and named with its end time in the legend.

Beside the paper: Fig. 2 carries the paper's own curves (digitised, :mod:`dualarm.paper_digitise`) as
thin black lines, and under each of Figs. 3-5 an error panel holds ``e = SP - z`` of every run and the
paper's error for its FTSMC and NN-FTSMC (its curves, digitised, against its path), on one linear scale
that spans both: a lag of the paper's size is visible there whatever our errors are, and each run's
legend entry gives its largest |e|.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from dualarm.paper_digitise import Digitised, read_digitised
from dualarm.plots import DPI, TITLE_AT_TOP, PlotData, columns, envelope
from dualarm.trajectory import QuinticPath

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

#: The paper's colours of its FTSMC and NN-FTSMC (MATLAB's green and blue).
ROLE_COLOURS = {"ftsmc": "#77AC30", "nn_ftsmc": "#0072BD"}
#: MATLAB's other default line colours, for the controllers that stand for none of the paper's.
OTHER_COLOURS = ("#7E2F8E", "#D95319", "#4DBEEE", "#EDB120", "#A2142F")
#: The paper's Fig. 2 colours for joints 1, 2, 3 (read off its pixels: MATLAB's blue, pure red, MATLAB's green).
JOINT_COLOURS = ("#0072BD", "#FF0000", "#77AC30")
#: The paper's figure of each axis, and its units.
FIGURES = {"x": "fig3", "y": "fig4", "theta": "fig5"}
ERROR_UNITS = {"x": "m", "y": "m", "theta": "rad"}
#: A pixel of the paper's Figs. 3-5 (``dualarm.paper_digitise``).
RESOLUTION = {"x": "3.6 mm", "y": "2.6 mm", "theta": "2.6 mrad"}
#: Style of the paper's digitised curves (its errors in Figs. 3-5 take the role's colour).
PAPER_STYLE = {"linestyle": (0, (1, 1.2)), "linewidth": 1.6}
REFERENCE = {"color": "red", "linestyle": "--", "linewidth": 2.2}
#: Line width of the first controller; each next one is drawn this much thinner (not below 1).
WIDTH, WIDTH_STEP = 3.2, 0.8
CAPTIONS = {"x": "Fig. 3. The trajectory of the object in x-axis", "y": "Fig. 4. The trajectory of the object in y-axis",
            "theta": "Fig. 5. The rotation angle of the object"}
UNITS = {"x": "x (m)", "y": "y (m)", "theta": r"$\theta$ (rad)"}


def colours(data: PlotData) -> dict[str, str]:
    """Controller name -> line colour: the paper's colour for the controllers standing for its two, then
    :data:`OTHER_COLOURS` in config order."""
    roles = {n: r for r, n in data.paper.items()}
    others = iter(OTHER_COLOURS * (1 + len(data.runs) // len(OTHER_COLOURS)))
    return {n: ROLE_COLOURS[roles[n]] if n in roles else next(others) for n in data.runs}


def _label(data: PlotData, name: str) -> str:
    return f"{name} (diverged at {data.diverged[name]:.3g} s)" if name in data.diverged else name


def _trajectory(ax: Axes, data: PlotData, i: int, axis: str) -> None:
    """Object coordinate ``i`` of every controller against the reference, the y range set by the runs that held."""
    first = next(iter(data.runs.values()))
    t_ref, ref = first["t"].to_numpy(), first[f"z_d[{i + 1}]"].to_numpy()
    shown = [ref]
    colour = colours(data)
    for k, (name, frame) in enumerate(data.runs.items()):
        t, z = frame["t"].to_numpy(), frame[f"z[{i + 1}]"].to_numpy()
        ax.plot(*envelope(t, z), color=colour[name], linewidth=max(1.0, WIDTH - WIDTH_STEP * k),
                label=_label(data, name), zorder=2 + k)
        if name not in data.diverged:
            shown.append(z[np.isfinite(z)])
    ax.plot(*envelope(t_ref, ref), label="SP", zorder=10, **REFERENCE)
    lo, hi = min(float(np.min(s)) for s in shown), max(float(np.max(s)) for s in shown)
    pad = 0.05 * (hi - lo) if hi > lo else 0.05
    ax.set_ylim(lo - pad, hi + pad)
    ax.set_xlim(float(t_ref[0]), float(t_ref[-1]))
    ax.set_xlabel("Time (s)")
    ax.set_ylabel(UNITS[axis])
    ax.set_title(CAPTIONS[axis], fontsize="medium", fontweight="bold", **TITLE_AT_TOP)
    ax.legend(fontsize="small", loc="lower right")
    ax.grid(True, linestyle=":", alpha=0.6)


def _seen(t: np.ndarray, value: np.ndarray, visible: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A digitised curve with a break (NaN) at every sample hidden in the paper and every column left out."""
    value = np.where(visible == 1, value, np.nan)
    jump = np.where(np.diff(t) > 1.5 * np.median(np.diff(t)))[0] + 1
    return np.insert(t, jump, np.nan), np.insert(value, jump, np.nan)


def _error(ax: Axes, data: PlotData, i: int, axis: str, digitised: Digitised) -> None:
    """Under Fig. 3, 4 or 5: e = SP - z of every run and of the paper's FTSMC and NN-FTSMC (``digitised``)."""
    colour = colours(data)
    shown = []
    for role, name in (("ftsmc", "FTSMC"), ("nn_ftsmc", "NN-FTSMC")):
        t, value, visible = digitised[(FIGURES[axis], name)]
        e = QuinticPath().evaluate(t)[0][:, i] - value   # against the paper's own path (its text)
        ax.plot(*_seen(t, e, visible), color=ROLE_COLOURS[role], label=f"paper {name}", zorder=1,
                **PAPER_STYLE)
        shown.append(e[visible == 1])
    for k, (name, frame) in enumerate(data.runs.items()):
        t, e = frame["t"].to_numpy(), frame[f"e[{i + 1}]"].to_numpy()
        finite = e[np.isfinite(e)]
        peak = f"{np.max(np.abs(finite)):.2g}" if finite.size else "-"
        ax.plot(*envelope(t, e), color=colour[name], linewidth=max(1.0, WIDTH - WIDTH_STEP * k) * 0.7, zorder=2 + k,
                label=f"{_label(data, name)} (max {peak} {ERROR_UNITS[axis]})")
        if name not in data.diverged:
            shown.append(finite)
    ax.axhline(0.0, **{**REFERENCE, "linewidth": 1.2})
    lo, hi = min(float(np.min(s, initial=0.0)) for s in shown), max(float(np.max(s, initial=0.0)) for s in shown)
    pad = 0.08 * (hi - lo) if hi > lo else 1e-3
    ax.set_ylim(lo - pad, hi + pad)
    ax.set_xlim(0.0, float(next(iter(data.runs.values()))["t"].iloc[-1]))
    ax.set_xlabel("Time (s)")
    ax.set_ylabel(f"SP - {axis} ({ERROR_UNITS[axis]})")
    ax.set_title(f"{CAPTIONS[axis].split('. The')[0]}, error; dotted: the paper's, digitised (+-{RESOLUTION[axis]}, "
                 "gaps where hidden)", fontsize="small", **TITLE_AT_TOP)
    ax.legend(fontsize="x-small", loc="best", ncol=1 if axis != "theta" else 2)
    ax.grid(True, linestyle=":", alpha=0.6)


def _disturbance(ax: Axes, data: PlotData, digitised: Digitised) -> None:
    """Fig. 2: the disturbance torques on joints 1-3 of arm 1 (and of arm 2 where they differ), and the paper's
    Fig. 2 (digitised) in thin black."""
    name, frame = next(iter(data.runs.items()))
    t, tau_d = frame["t"].to_numpy(), columns(frame, "tau_d", 6)
    same = np.allclose(tau_d[:, :3], tau_d[:, 3:])
    for arm in (0,) if same else (0, 1):
        for joint in range(3):
            ax.plot(*envelope(t, tau_d[:, 3 * arm + joint]), color=JOINT_COLOURS[joint], linewidth=2.2,
                    linestyle="-" if arm == 0 else "--",
                    label=f"joint {joint + 1}" + (" (both arms)" if same else f", arm {arm + 1}"))
    for joint in range(3):
        tp, value, _ = digitised[("fig2", f"joint {joint + 1}")]
        ax.plot(tp, value, color="black", label="the paper's Fig. 2 (digitised)" if joint == 0 else None,
                zorder=10, **PAPER_STYLE)
    ax.set_xlim(float(t[0]), float(t[-1]))
    ax.set_xlabel("Time (s)")
    ax.set_ylabel("Noises (N m)")
    ax.set_title(f"Fig. 2. External disturbances (as applied to {name})", fontsize="medium", fontweight="bold", **TITLE_AT_TOP)
    ax.legend(fontsize="small", ncol=4, loc="upper left")
    ax.grid(True, linestyle=":", alpha=0.6)


def plot_paper_figures(data: PlotData) -> Figure:
    """Figs. 2-5 of ``data`` on one page in the paper's layout, an error panel under each of Figs. 3-5
    (11 x 16 inches)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11.0, 16.0), dpi=DPI)
    FigureCanvasAgg(fig)
    grid = fig.add_gridspec(5, 2, left=0.08, right=0.98, bottom=0.04, top=0.95, hspace=0.5, wspace=0.22,
                            height_ratios=(1.0, 1.0, 0.75, 1.0, 0.75))
    digitised = read_digitised()
    _disturbance(fig.add_subplot(grid[0, :]), data, digitised)
    cells = {"x": (grid[1, 0], grid[2, 0]), "y": (grid[1, 1], grid[2, 1]), "theta": (grid[3, :], grid[4, :])}
    for i, (axis, (top, bottom)) in enumerate(cells.items()):
        _trajectory(fig.add_subplot(top), data, i, axis)
        _error(fig.add_subplot(bottom), data, i, axis, digitised)
    fig.suptitle(f"{data.experiment}: the paper's Figs. 2-5 in its layout (ours, rigid-grasp plant)")
    return fig
