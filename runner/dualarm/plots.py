"""The report's figures: disturbance, tracking, object wrench (the paper's Figs. 2-6) and the signals behind
them, as PNG files; titles carry the paper's figure numbers only for a run compared with the paper.

Every figure is drawn on a pyplot-free :class:`matplotlib.figure.Figure` (Agg canvas),
so drawing never touches global state or a display. Lines are decimated to a
min/max envelope of at most :data:`MAX_POINTS` points, which keeps every peak of a
chattering signal and so does not change the picture.

Drawing cost (``dualarm bench figures``): the plots of one :class:`Layout` (Figs. 3-5; the three
per-joint grids; the 3 x 3 grids) are drawn one after the other on one figure (:class:`Sheets`),
whose axes and ticks, most of a figure's cost, are then made once; each PNG is the same, pixel
for pixel, as from a new figure. PNGs are encoded from the canvas as RGB at zlib level 3
(:func:`save_png`).
"""

from __future__ import annotations

import textwrap
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Callable, Iterator, Sequence

import numpy as np

from dualarm.files import atomic_file
from dualarm.plot_names import PLOT_NAMES

if TYPE_CHECKING:   # matplotlib is imported when the first figure is drawn (a run may draw none)
    import pandas as pd
    from matplotlib.axes import Axes
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from PIL import Image


#: Largest number of points drawn per line (a min/max envelope above it).
MAX_POINTS = 1500

#: Resolution of every PNG, dots per inch (a paper's figures want 150 or more).
DPI = 150
#: Figure margins, inches (fixed margins draw about a third faster than a constrained layout).
_MARGINS = {"left": 1.0, "right": 0.15, "top": 0.55, "bottom": 0.5}
#: ``Axes.set_title`` keyword: the title at the axes' top, where matplotlib puts it when no tick labels are on top
#: (none are here), without measuring every tick label each draw to find out (a third of a title's cost).
TITLE_AT_TOP = {"y": 1.0}
AXES = ("x", "y", "theta")
_AXIS_UNITS = {"x": "m", "y": "m", "theta": "rad"}
_AXIS_SYMBOL = {"x": "x", "y": "y", "theta": r"\theta"}
_FIG_NUMBER = {"x": 3, "y": 4, "theta": 5}
_WRENCH = (("force x", "N"), ("force y", "N"), ("moment", "N m"))
_REFERENCE_STYLE = {"color": "k", "linestyle": "--", "linewidth": 1.2}


@dataclass(frozen=True)
class PlotData:
    """What the figures are drawn from.

    Attributes
    ----------
    experiment : the experiment's name (in every title).
    runs : controller name -> its timeseries (the run directory's CSV columns), config order.
    diverged : controller name -> time at which its run stopped, s (diverged runs only).
    paper : the paper's role ("ftsmc", "nn_ftsmc") -> the controller standing for it; empty for a run
        not compared with the paper (no paper figure numbers, no ``paper_figures`` page).
    """

    experiment: str
    runs: dict[str, pd.DataFrame]
    diverged: dict[str, float]
    paper: dict[str, str] = field(default_factory=dict)

    def figure(self, number: int) -> str:
        """``"Fig. <number> - "`` for a run compared with the paper, else nothing (a title's prefix)."""
        return f"Fig. {number} - " if self.paper else ""


def columns(frame: pd.DataFrame, name: str, size: int) -> np.ndarray:
    """Signal ``name`` as an (N, size) array from columns ``name[1..size]`` (or ``name`` if size is 1)."""
    cols = [name] if size == 1 else [f"{name}[{i}]" for i in range(1, size + 1)]
    return frame[cols].to_numpy(dtype=float)


def has_signal(frame: pd.DataFrame, name: str) -> bool:
    """True if the timeseries holds signal ``name`` (scalar or vector)."""
    return name in frame.columns or f"{name}[1]" in frame.columns


def envelope(t: np.ndarray, y: np.ndarray, max_points: int = MAX_POINTS) -> tuple[np.ndarray, np.ndarray]:
    """Decimate one line to at most ``max_points`` points, keeping each bucket's min and max in time order.

    Parameters
    ----------
    t : ndarray, shape (N,)
    y : ndarray, shape (N,)

    Returns
    -------
    (t, y) of the kept samples. Unchanged if N <= max_points.
    """
    n = t.size
    if n <= max_points:
        return t, y
    width = -(-n // (max_points // 2))             # samples per bucket (ceil)
    buckets = -(-n // width)
    padded = np.full(buckets * width, np.nan)
    padded[:n] = y
    rows = padded.reshape(buckets, width)
    finite = np.isfinite(rows)
    lo = np.argmin(np.where(finite, rows, np.inf), axis=1)
    hi = np.argmax(np.where(finite, rows, -np.inf), axis=1)
    start = np.arange(buckets) * width
    idx = np.unique(np.concatenate([start + lo, start + hi, [0, n - 1]]))
    idx = idx[idx < n]
    return t[idx], y[idx]


def _line(ax: Axes, t: np.ndarray, y: np.ndarray, **style) -> None:
    ax.plot(*envelope(t, y), **style)


def _colour(data: PlotData, name: str) -> str:
    return f"C{list(data.runs).index(name) % 10}"


#: Line styles of the controllers in config order (with :data:`WIDTHS`): curves that coincide stay visible.
LINE_STYLES = ("-", (0, (5, 2)), (0, (1, 1.5)), (0, (6, 2, 1, 2)))
#: Line width of each controller in config order, the first the widest, each drawn above the one before.
WIDTHS = (2.4, 1.5, 1.0, 0.8)


def controller_style(data: PlotData, name: str) -> dict:
    """Colour, line style, width and z-order of controller ``name``'s lines: the first solid and widest, each next
    one thinner, dashed or dotted and drawn above, so that a curve lying on another (Fig. 6's FTSMC under
    NN-FTSMC) shows as a wide band with a thin broken line on it."""
    k = list(data.runs).index(name)
    return {"color": _colour(data, name), "linestyle": LINE_STYLES[k % len(LINE_STYLES)],
            "linewidth": WIDTHS[min(k, len(WIDTHS) - 1)], "zorder": 2 + k}


def _mark_divergence(ax: Axes, data: PlotData, *, label: bool = False) -> None:
    for name, t_end in data.diverged.items():
        ax.axvline(t_end, color=_colour(data, name), linestyle=":", linewidth=1.0,
                   label=f"{name} diverged (t = {t_end:.4g} s)" if label else None)


@dataclass(frozen=True)
class Layout:
    """A figure's grid: (rows, cols) axes sharing x, ``size`` (width, height) inches, ``height_ratios`` of the rows."""

    rows: int
    cols: int
    size: tuple[float, float]
    height_ratios: tuple[float, ...] | None = None


def _new_figure(layout: Layout) -> tuple[Figure, np.ndarray]:
    """A figure of ``layout`` on an Agg canvas; the axes as a (rows, cols) array."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    w, h = layout.size
    fig = Figure(figsize=layout.size, dpi=DPI)
    FigureCanvasAgg(fig)
    fig.subplots_adjust(left=_MARGINS["left"] / w, right=1 - _MARGINS["right"] / w,
                        bottom=_MARGINS["bottom"] / h, top=1 - _MARGINS["top"] / h,
                        wspace=0.55 if layout.cols > 1 else 0.2, hspace=0.25)
    axes = fig.subplots(layout.rows, layout.cols, sharex=True, squeeze=False, height_ratios=layout.height_ratios)
    return fig, axes


def _wipe(fig: Figure, axes: np.ndarray) -> None:
    """Take off everything a plot function drew on a figure of :func:`_new_figure`, leaving it as new: lines,
    texts, patches, collections, legends, axis labels (and their font size), the title; limits autoscaled."""
    from matplotlib import rcParams

    for ax in axes.flat:
        for artist in (*ax.lines, *ax.texts, *ax.patches, *ax.collections):
            artist.remove()
        if ax.get_legend() is not None:
            ax.get_legend().remove()
        for label in (ax.xaxis.label, ax.yaxis.label):
            label.set_text("")
            label.set_fontsize(rcParams["axes.labelsize"])
        ax.relim()
        ax.set_autoscale_on(True)
        ax.autoscale_view()
    if fig._suptitle is not None:
        fig._suptitle.set_text("")


class Sheets:
    """Figures by :class:`Layout`, each handed out again, wiped (:func:`_wipe`), for the next plot of its layout:
    the axes and their ticks, the costliest part of a figure to make, are made once (the PNGs are the same as
    from a new figure; tests/test_report_drawing.py holds them to it). A plot must be saved before the next is drawn."""

    def __init__(self) -> None:
        self._made: dict[Layout, tuple[Figure, np.ndarray]] = {}

    def figure(self, layout: Layout) -> tuple[Figure, np.ndarray]:
        """A blank figure of ``layout`` and its (rows, cols) axes."""
        if layout in self._made:
            _wipe(*self._made[layout])
        else:
            self._made[layout] = _new_figure(layout)
        return self._made[layout]


#: zlib level of the PNGs: 3 encodes in about half the CPU time of Pillow's default 6; with the alpha channel
#: left out (every figure is opaque) the files stay about the size that level 6 gave with it.
PNG_COMPRESS_LEVEL = 3


def canvas_rgb(canvas: FigureCanvasAgg) -> Image.Image:
    """The pixels an Agg canvas holds now (after a draw), as an RGB image (its alpha channel dropped)."""
    from PIL import Image

    rgba = canvas.buffer_rgba()
    return Image.frombuffer("RGBA", rgba.shape[1::-1], rgba, "raw", "RGBA", 0, 1).convert("RGB")


def save_png(fig: Figure, path: Path, *, inside: Path | None = None) -> Path:
    """Write a figure to ``path`` atomically (:func:`dualarm.files.atomic_file`: an exclusive temporary,
    then rename; ``inside`` the folder of ours holding it, no link followed below it), at :data:`DPI`.

    The figure is drawn once on its Agg canvas and its pixels written as an 8-bit RGB PNG (an opaque figure's
    alpha is 255 everywhere, so nothing is lost) at :data:`PNG_COMPRESS_LEVEL`.

    Raises
    ------
    ValueError
        If the figure is not opaque (a transparent face colour) or not at :data:`DPI`.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    if fig.get_dpi() != DPI:
        raise ValueError(f"save_png draws at {DPI} dpi, the figure is at {fig.get_dpi()}")
    canvas = fig.canvas if isinstance(fig.canvas, FigureCanvasAgg) else FigureCanvasAgg(fig)
    canvas.draw()
    if not np.all(np.asarray(canvas.buffer_rgba())[:, :, 3] == 255):
        raise ValueError("save_png writes opaque figures only (alpha below 255 found)")
    image = canvas_rgb(canvas)
    with atomic_file(path, inside=inside) as handle:
        image.save(handle, format="PNG", compress_level=PNG_COMPRESS_LEVEL, dpi=(DPI, DPI))
    return path


def wrapped_title(fig: Figure, text: str, fontsize: float = 11.0) -> None:
    """``fig.suptitle(text)`` broken into lines that fit the figure's width (taking a glyph as 0.55 em wide on
    average, a little more than DejaVu Sans's), so that no title runs past the image's edges."""
    chars = max(20, int(fig.get_figwidth() * 72 / (0.55 * fontsize)))
    fig.suptitle("\n".join(textwrap.wrap(text, chars)), fontsize=fontsize)


def _finish(fig: Figure, axes: np.ndarray, title: str) -> Figure:
    fig.suptitle(title)
    for ax in axes[-1]:
        ax.set_xlabel("t (s)")
    for ax in axes.flat:
        ax.grid(True, alpha=0.3)
    return fig


def grid_layout(size: int, rows: int) -> Layout:
    """The layout of a (rows x size/rows) grid of one vector signal of ``size`` components."""
    cols = size // rows
    return Layout(rows, cols, (max(8.0, 3.3 * cols), 2.3 * rows + 0.6))


#: Layouts of the figures: Fig. 2, Figs. 3-5, Fig. 6, the per-joint and per-wrench grids, the 3 x 3 grids.
DISTURBANCE_LAYOUT = Layout(2, 1, (8.0, 5.0))
TRACKING_LAYOUT = Layout(2, 1, (8.0, 5.5), (3.0, 2.0))
WRENCH_LAYOUT = grid_layout(3, 3)
JOINT_LAYOUT = grid_layout(6, 2)
NINE_LAYOUT = Layout(3, 3, (10.0, 7.5))


def _per_controller_grid(data: PlotData, signal: str, size: int, labels: Sequence[tuple[str, str]],
                         title: str, rows: int, sheets: Sheets) -> Figure:
    """A (rows x size/rows) grid of one vector signal, one line per controller."""
    fig, axes = sheets.figure(grid_layout(size, rows))
    for name, frame in data.runs.items():
        t, y = frame["t"].to_numpy(), columns(frame, signal, size)
        for k, ax in enumerate(axes.flat):
            _line(ax, t, y[:, k], **controller_style(data, name), label=name)
    for k, ax in enumerate(axes.flat):
        ax.set_ylabel(f"{labels[k][0]} ({labels[k][1]})", fontsize="small")
        _mark_divergence(ax, data, label=k == 0)
    axes.flat[0].legend(fontsize="small")
    return _finish(fig, axes, title)


def _joint_labels(symbol: str, unit: str) -> list[tuple[str, str]]:
    return [(f"${symbol}_{{{arm}{joint}}}$", unit) for arm in (1, 2) for joint in (1, 2, 3)]


def _wrench_labels(symbol: str, sub: str = "") -> list[tuple[str, str]]:
    return [(f"${symbol}_{{{sub}{arm}}}$ {comp}", unit) for arm in (1, 2) for comp, unit in _WRENCH]


def plot_disturbance(data: PlotData, sheets: Sheets | None = None) -> Figure:
    """Fig. 2: the disturbance torques tau_d applied to each arm's joints (the first controller's record)."""
    name, frame = next(iter(data.runs.items()))
    t, tau_d = frame["t"].to_numpy(), columns(frame, "tau_d", 6)
    fig, axes = (sheets or Sheets()).figure(DISTURBANCE_LAYOUT)
    for arm, ax in enumerate(axes[:, 0]):
        for joint in range(3):
            _line(ax, t, tau_d[:, 3 * arm + joint], color=f"C{joint}", linewidth=1.0,
                  label=rf"$\tau_{{d,{arm + 1}{joint + 1}}}$")
        ax.set_ylabel(f"arm {arm + 1}: " + r"$\tau_d$ (N m)")
        ax.legend(fontsize="small", ncol=3)
    return _finish(fig, axes, f"{data.experiment}: {data.figure(2)}external disturbances (as applied to {name})")


def plot_tracking(data: PlotData, axis: str, sheets: Sheets | None = None) -> Figure:
    """Figs. 3-5: object coordinate ``axis`` (x, y or theta) of every controller against the reference,
    with the tracking error e = z_d - z below."""
    i = AXES.index(axis)
    unit, sym = _AXIS_UNITS[axis], _AXIS_SYMBOL[axis]
    fig, axes = (sheets or Sheets()).figure(TRACKING_LAYOUT)
    top, bottom = axes[:, 0]
    first = next(iter(data.runs.values()))
    _line(top, first["t"].to_numpy(), first[f"z_d[{i + 1}]"].to_numpy(), label="reference", **_REFERENCE_STYLE)
    for name, frame in data.runs.items():
        t = frame["t"].to_numpy()
        _line(top, t, frame[f"z[{i + 1}]"].to_numpy(), **controller_style(data, name), label=name)
        _line(bottom, t, frame[f"e[{i + 1}]"].to_numpy(), **controller_style(data, name), label=name)
    for ax in (top, bottom):
        _mark_divergence(ax, data, label=ax is top)
    top.set_ylabel(f"${sym}$ ({unit})")
    bottom.set_ylabel(f"$e_{{{sym}}} = {sym}_d - {sym}$ ({unit})")
    top.legend(fontsize="small")
    return _finish(fig, axes, f"{data.experiment}: {data.figure(_FIG_NUMBER[axis])}object {axis} and tracking error")


def plot_object_wrench(data: PlotData, sheets: Sheets | None = None) -> Figure:
    """Fig. 6: the total wrench F_z = E F at the object centre."""
    labels = [(f"$F_{{z}}$ {comp}", unit) for comp, unit in _WRENCH]
    return _per_controller_grid(data, "Fz", 3, labels, f"{data.experiment}: {data.figure(6)}total forces and moment "
                                "at the object centre", 3, sheets or Sheets())


def plot_torques(data: PlotData, sheets: Sheets | None = None) -> Figure:
    """Joint torques tau per arm and joint."""
    return _per_controller_grid(data, "tau", 6, _joint_labels(r"\tau", "N m"),
                                f"{data.experiment}: joint torques", 2, sheets or Sheets())


def plot_contact_forces(data: PlotData, sheets: Sheets | None = None) -> Figure:
    """Contact wrenches F_i that each hand exerts on the object."""
    return _per_controller_grid(data, "F", 6, _wrench_labels("F"),
                                f"{data.experiment}: contact wrenches on the object", 2, sheets or Sheets())


def plot_internal_forces(data: PlotData, sheets: Sheets | None = None) -> Figure:
    """Internal (squeeze) wrenches F_int = (I - E^+ E) F."""
    return _per_controller_grid(data, "F_int", 6, _wrench_labels("F", "int,"),
                                f"{data.experiment}: internal wrenches $(I - E^+E)F$", 2, sheets or Sheets())


def plot_estimates(data: PlotData, name: str, sheets: Sheets | None = None) -> Figure:
    """One network controller's (one with a ``Dhat`` signal) estimates: Dhat against the true disturbance tau_d per joint
    (rows 1-2; Dhat also carries the model error, so it need not equal tau_d), and the network's
    object wrench Fz_d against the measured F_z (row 3)."""
    frame = data.runs[name]
    t = frame["t"].to_numpy()
    fig, axes = (sheets or Sheets()).figure(NINE_LAYOUT)
    colour = _colour(data, name)
    if has_signal(frame, "Dhat"):
        dhat, tau_d = columns(frame, "Dhat", 6), columns(frame, "tau_d", 6)
        for k, ax in enumerate(axes[:2].flat):
            _line(ax, t, tau_d[:, k], label=r"true $\tau_d$", **_REFERENCE_STYLE)
            _line(ax, t, dhat[:, k], color=colour, linewidth=1.0, label=r"$\hat D$")
            ax.set_ylabel(f"joint {k // 3 + 1}.{k % 3 + 1} (N m)")
        axes[0, 0].legend(fontsize="small")
    if has_signal(frame, "Fz_d"):
        fz_d, fz = columns(frame, "Fz_d", 3), columns(frame, "Fz", 3)
        for k, ax in enumerate(axes[2]):
            _line(ax, t, fz[:, k], label="measured $F_z$", **_REFERENCE_STYLE)
            _line(ax, t, fz_d[:, k], color=colour, linewidth=1.0, label="desired $F_z^d$")
            ax.set_ylabel(f"$F_z$ {_WRENCH[k][0]} ({_WRENCH[k][1]})", fontsize="small")
        axes[2, 0].legend(fontsize="small")
    return _finish(fig, axes, f"{data.experiment}: {name} network estimates")


def plot_sliding(data: PlotData, sheets: Sheets | None = None) -> Figure:
    """Sliding variables: s_0 = dz - dz_r (row 1) and s = A s_0 per joint (rows 2-3)."""
    fig, axes = (sheets or Sheets()).figure(NINE_LAYOUT)
    s0_units = ("m/s", "m/s", "rad/s")
    for name, frame in data.runs.items():
        t, style = frame["t"].to_numpy(), controller_style(data, name)
        if has_signal(frame, "s_0"):
            for k, ax in enumerate(axes[0]):
                _line(ax, t, columns(frame, "s_0", 3)[:, k], **style, label=name)
        if has_signal(frame, "s"):
            for k, ax in enumerate(axes[1:].flat):
                _line(ax, t, columns(frame, "s", 6)[:, k], **style, label=name)
    for k, ax in enumerate(axes[0]):
        ax.set_ylabel(f"$s_{{0,{k + 1}}}$ ({s0_units[k]})")
    for k, ax in enumerate(axes[1:].flat):
        ax.set_ylabel(f"$s_{{{k // 3 + 1}{k % 3 + 1}}}$ (rad/s)")
    for k, ax in enumerate(axes.flat):
        _mark_divergence(ax, data, label=k == 0)
    axes[0, 0].legend(fontsize="small")
    return _finish(fig, axes, f"{data.experiment}: sliding variables")


_Draw = Callable[[Sheets], "Figure"]


def _figures(data: PlotData, which: Sequence[str]) -> list[tuple[str, Layout | None, _Draw]]:
    """(file stem, layout, drawing function) for every requested plot that the data can support; the layout
    None for a figure of its own (the paper's page)."""
    out: list[tuple[str, Layout | None, _Draw]] = []
    for plot in PLOT_NAMES:
        if plot not in which:
            continue
        if plot == "disturbance":
            out.append(("fig2_disturbance", DISTURBANCE_LAYOUT, lambda s: plot_disturbance(data, s)))
        elif plot in AXES:
            out.append((f"fig{_FIG_NUMBER[plot]}_{plot}", TRACKING_LAYOUT,
                        lambda s, a=plot: plot_tracking(data, a, s)))
        elif plot == "object_wrench":
            out.append(("fig6_object_wrench", WRENCH_LAYOUT, lambda s: plot_object_wrench(data, s)))
        elif plot == "torques":
            out.append(("joint_torques", JOINT_LAYOUT, lambda s: plot_torques(data, s)))
        elif plot == "contact_forces":
            out.append(("contact_forces", JOINT_LAYOUT, lambda s: plot_contact_forces(data, s)))
        elif plot == "internal_forces":
            out.append(("internal_forces", JOINT_LAYOUT, lambda s: plot_internal_forces(data, s)))
        elif plot == "estimates":
            for name, frame in data.runs.items():
                if has_signal(frame, "Dhat"):
                    out.append((f"estimates_{name}", NINE_LAYOUT, lambda s, n=name: plot_estimates(data, n, s)))
        elif plot == "sliding":
            if any(has_signal(f, "s_0") or has_signal(f, "s") for f in data.runs.values()):
                out.append(("sliding_variables", NINE_LAYOUT, lambda s: plot_sliding(data, s)))
        elif plot == "paper_figures" and data.paper:
            from dualarm.paper_figures import plot_paper_figures
            out.append(("paper_figs2-5", None, lambda s: plot_paper_figures(data)))
    return out


def planned_plots(data: PlotData, which: Sequence[str] = PLOT_NAMES) -> list[str]:
    """The file stems of the plots ``which`` asks for that the data supports, in drawing order (nothing drawn;
    ``estimates`` gives one per controller with a network, ``paper_figures`` one only for a run compared with the
    paper); :func:`write_plots` draws them."""
    return [stem for stem, _, _ in _figures(data, which)]


def _layouts(data: PlotData) -> dict[str, Layout | None]:
    """Every plot the data supports -> its layout (None: the paper's page, a figure of its own)."""
    return {stem: lay for stem, lay, _ in _figures(data, PLOT_NAMES)}


def plot_groups(data: PlotData, stems: Sequence[str]) -> list[list[str]]:
    """``stems`` (of :func:`planned_plots`) in groups of one layout, each group in drawing order, the groups in
    the order of their first plot: the plots to draw on one figure, one after the other (:func:`write_plots`)."""
    layout = _layouts(data)
    groups: dict[object, list[str]] = {}
    for stem in stems:
        groups.setdefault(layout[stem] if layout[stem] is not None else stem, []).append(stem)
    return list(groups.values())


#: Axes of the paper's page (:func:`dualarm.paper_figures.plot_paper_figures`: Fig. 2, then a panel and its error
#: panel for each of Figs. 3-5).
PAPER_PAGE_AXES = 7


def axes_drawn(data: PlotData, stems: Sequence[str]) -> int:
    """How many axes drawing ``stems`` (of :func:`planned_plots`) takes, which a group's drawing time follows
    (ticks and their labels are most of it): the pool is given the largest groups first, so that no long one is
    left to run alone at the end."""
    layout = _layouts(data)
    return sum(PAPER_PAGE_AXES if layout[stem] is None else layout[stem].rows * layout[stem].cols for stem in stems)


def write_plots(data: PlotData, stems: Sequence[str], out_dir: Path, *, inside: Path | None = None) -> list[Path]:
    """Draw the plots ``stems`` (of :func:`planned_plots`) into ``out_dir/<stem>.png``, in this order, those of one
    layout on one figure (:class:`Sheets`); returns their paths (``inside``: the run folder holding ``out_dir``; no
    link followed below it, :func:`dualarm.files.atomic_file`).

    Raises
    ------
    KeyError
        A stem is not a plot the data supports (nothing drawn).
    """
    return [save_png(fig, out_dir / f"{stem}.png", inside=inside) for stem, fig in drawn_plots(data, stems)]


def drawn_plots(data: PlotData, stems: Sequence[str]) -> Iterator[tuple[str, Figure]]:
    """(stem, figure) of each plot ``stems`` in turn, those of one layout on one figure (:class:`Sheets`): a
    figure is the plot's until the next one is drawn (save it first, :func:`save_png`).

    Raises
    ------
    KeyError
        A stem is not a plot the data supports (raised before anything is drawn).
    """
    known = {stem: draw for stem, _, draw in _figures(data, PLOT_NAMES)}
    draws = [known[stem] for stem in stems]
    sheets = Sheets()
    for stem, draw in zip(stems, draws):
        yield stem, draw(sheets)


def write_plot(data: PlotData, stem: str, out_dir: Path, *, inside: Path | None = None) -> Path:
    """Draw the plot ``stem`` (one of :func:`planned_plots`) into ``out_dir/<stem>.png`` on a figure of its own;
    returns the path (as :func:`write_plots`).

    Raises
    ------
    KeyError
        ``stem`` is not a plot the data supports.
    """
    return write_plots(data, [stem], out_dir, inside=inside)[0]
