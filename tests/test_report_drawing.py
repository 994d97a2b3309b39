"""How the report's plots are drawn: several plots of one layout on one figure, the PNG encoding."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from dualarm.plots import (DPI, PAPER_PAGE_AXES, PlotData, axes_drawn, drawn_plots, plot_groups, planned_plots,
                           save_png, write_plot, write_plots)
from dualarm.report import load_run
from run_dir_factory import make_run_dir


@pytest.fixture(scope="module")
def data(tmp_path_factory) -> PlotData:
    record = load_run(make_run_dir(tmp_path_factory.mktemp("drawing") / "run"))
    first = next(iter(record.runs))
    # one controller marked diverged: its vertical line and legend entry are drawn, and must be wiped
    return PlotData(experiment="drawing", runs=record.runs, diverged={first: 0.25}, paper=record.paper)


def _pixels(path: Path) -> np.ndarray:
    with Image.open(path) as im:
        return np.asarray(im)


def test_plots_of_one_layout_are_grouped_in_drawing_order(data):
    groups = plot_groups(data, planned_plots(data))
    assert [s for g in groups for s in g] == planned_plots(data), "every plot once, in drawing order"
    assert ["fig3_x", "fig4_y", "fig5_theta"] in groups
    assert ["joint_torques", "contact_forces", "internal_forces"] in groups
    assert ["estimates_nn_ftsmc", "sliding_variables"] in groups
    assert ["fig2_disturbance"] in groups and ["paper_figs2-5"] in groups and ["fig6_object_wrench"] in groups


def test_the_axes_counted_for_scheduling_are_the_axes_drawn(data):
    """The pool is given the plot groups with the most axes first (``axes_drawn``): the count is each figure's."""
    for stem in planned_plots(data):
        (_, fig), = drawn_plots(data, [stem])
        assert axes_drawn(data, [stem]) == len(fig.axes), stem
    assert axes_drawn(data, ["paper_figs2-5"]) == PAPER_PAGE_AXES
    assert axes_drawn(data, ["fig3_x", "fig4_y"]) == 2 * axes_drawn(data, ["fig3_x"])


@pytest.mark.parametrize("group", [["fig4_y", "fig3_x"], ["internal_forces", "joint_torques"],
                                   ["sliding_variables", "estimates_nn_ftsmc"]])
def test_plots_drawn_on_one_figure_are_the_plots_drawn_alone(data, tmp_path, group):
    """A figure reused for the next plot of its layout leaves nothing of the plot before (lines, divergence
    markers, legend, axis labels and their sizes, title, limits): every pixel as on a new figure. The order is
    the reverse of the report's, so each plot is drawn on the other's leftovers."""
    shared = write_plots(data, group, tmp_path / "shared")
    for stem, path in zip(group, shared):
        alone = write_plot(data, stem, tmp_path / "alone")
        a, b = _pixels(path), _pixels(alone)
        assert a.shape == b.shape and np.array_equal(a, b), \
            f"{stem}: {np.count_nonzero(np.any(a != b, axis=-1))} pixels differ from the plot drawn alone"


def test_an_unknown_plot_is_refused_before_anything_is_drawn(data, tmp_path):
    with pytest.raises(KeyError):
        write_plots(data, ["fig3_x", "no_such_plot"], tmp_path)
    assert not (tmp_path / "fig3_x.png").exists()


def _figure(facecolor: str, dpi: int = DPI):
    from matplotlib.figure import Figure

    fig = Figure(figsize=(2.0, 1.5), dpi=dpi, facecolor=facecolor)
    fig.add_subplot().plot([0, 1], [1, 0], color="C1")
    return fig


def test_save_png_writes_the_drawn_pixels_as_rgb_at_the_dpi(tmp_path):
    fig = _figure("white")
    path = save_png(fig, tmp_path / "a.png")
    rgba = np.asarray(fig.canvas.buffer_rgba())
    with Image.open(path) as im:
        assert im.mode == "RGB" and im.size == (300, 225)
        # PNG stores whole pixels per metre: 150 dpi = 5905.5 /m is written 5906, read back 150.012 dpi
        assert im.info["dpi"] == pytest.approx((DPI, DPI), abs=0.5 / 39.37)
        assert np.array_equal(np.asarray(im), rgba[:, :, :3]), "lossless: the canvas's pixels"


def test_save_png_refuses_what_it_would_change(tmp_path):
    with pytest.raises(ValueError, match="opaque"):
        save_png(_figure("none"), tmp_path / "clear.png")
    with pytest.raises(ValueError, match="dpi"):
        save_png(_figure("white", dpi=72), tmp_path / "low.png")
    assert not list(tmp_path.iterdir()), "nothing written"
