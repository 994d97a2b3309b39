"""The paper's Figs. 2-5 redrawn from a run, in the paper's layout, to hold beside ``paper_figs2-5.png``.

One PNG, laid out as the paper's page: Fig. 2 (the disturbance on each arm's joints 1-3, "Noises")
across the top, Figs. 3 and 4 (object x and y against the reference) side by side, Fig. 5 (theta)
across the bottom; the reference ("SP") a red dashed line; controllers in config order green, blue,
purple, orange, ... (paper_table1 and paper_conditions list FTSMC first: FTSMC green and NN-FTSMC blue,
as in the paper), each drawn thinner than the one before it so that coinciding lines stay visible.
The y range of Figs. 3-5 is that of the reference and of the runs that did not diverge; a diverged
run is drawn up to its end (clipped) and named with its end time in the legend.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from dualarm.plots import DPI, PlotData, columns, envelope

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

#: MATLAB's default line colours, green first: the paper's FTSMC green, NN-FTSMC blue.
COLOURS = ("#77AC30", "#0072BD", "#7E2F8E", "#D95319", "#4DBEEE", "#EDB120")
#: The paper's Fig. 2 colours for joints 1, 2, 3.
JOINT_COLOURS = ("#0072BD", "#D95319", "#77AC30")
REFERENCE = {"color": "red", "linestyle": "--", "linewidth": 2.2}
#: Line width of the first controller; each next one is drawn this much thinner (not below 1).
WIDTH, WIDTH_STEP = 3.2, 0.8
CAPTIONS = {"x": "Fig. 3. The trajectory of the object in x-axis", "y": "Fig. 4. The trajectory of the object in y-axis",
            "theta": "Fig. 5. The rotation angle of the object"}
UNITS = {"x": "x (m)", "y": "y (m)", "theta": r"$\theta$ (rad)"}


def _label(data: PlotData, name: str) -> str:
    return f"{name} (diverged at {data.diverged[name]:.3g} s)" if name in data.diverged else name


def _trajectory(ax: Axes, data: PlotData, i: int, axis: str) -> None:
    """Object coordinate ``i`` of every controller against the reference, the y range set by the runs that held."""
    first = next(iter(data.runs.values()))
    t_ref, ref = first["t"].to_numpy(), first[f"z_d[{i + 1}]"].to_numpy()
    shown = [ref]
    for k, (name, frame) in enumerate(data.runs.items()):
        t, z = frame["t"].to_numpy(), frame[f"z[{i + 1}]"].to_numpy()
        ax.plot(*envelope(t, z), color=COLOURS[k % len(COLOURS)], linewidth=max(1.0, WIDTH - WIDTH_STEP * k),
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
    ax.set_title(CAPTIONS[axis], fontsize="medium", fontweight="bold")
    ax.legend(fontsize="small", loc="lower right")
    ax.grid(True, linestyle=":", alpha=0.6)


def _disturbance(ax: Axes, data: PlotData) -> None:
    """Fig. 2: the disturbance torques on joints 1-3 of arm 1 (and of arm 2 where they differ)."""
    name, frame = next(iter(data.runs.items()))
    t, tau_d = frame["t"].to_numpy(), columns(frame, "tau_d", 6)
    same = np.allclose(tau_d[:, :3], tau_d[:, 3:])
    for arm in (0,) if same else (0, 1):
        for joint in range(3):
            ax.plot(*envelope(t, tau_d[:, 3 * arm + joint]), color=JOINT_COLOURS[joint], linewidth=2.2,
                    linestyle="-" if arm == 0 else "--",
                    label=f"joint {joint + 1}" + (" (both arms)" if same else f", arm {arm + 1}"))
    ax.set_xlim(float(t[0]), float(t[-1]))
    ax.set_xlabel("Time (s)")
    ax.set_ylabel("Noises (N m)")
    ax.set_title(f"Fig. 2. External disturbances (as applied to {name})", fontsize="medium", fontweight="bold")
    ax.legend(fontsize="small", ncol=3, loc="upper left")
    ax.grid(True, linestyle=":", alpha=0.6)


def plot_paper_figures(data: PlotData) -> Figure:
    """Figs. 2-5 of ``data`` on one page in the paper's layout (11 x 12 inches)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11.0, 12.0), dpi=DPI)
    FigureCanvasAgg(fig)
    grid = fig.add_gridspec(3, 2, left=0.08, right=0.98, bottom=0.05, top=0.94, hspace=0.42, wspace=0.22)
    _disturbance(fig.add_subplot(grid[0, :]), data)
    for i, (axis, cell) in enumerate(zip(("x", "y", "theta"), (grid[1, 0], grid[1, 1], grid[2, :]))):
        _trajectory(fig.add_subplot(cell), data, i, axis)
    fig.suptitle(f"{data.experiment}: the paper's Figs. 2-5 in its layout (ours, rigid-grasp plant)")
    return fig
