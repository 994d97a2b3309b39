"""The paper's Figs. 2-5 as digitised (``dualarm.paper_digitise``): Fig. 2's disturbance, the path, Table 1.

The committed samples were digitised from the image of the paper's page (``python -m dualarm.paper_digitise
PNG``); these tests hold the project's models to them.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from dualarm.config import load_experiment
from dualarm.disturbance import DisturbanceSettings, make_disturbance
from dualarm.paper import TABLE1_RMSE
from dualarm.paper_digitise import PANELS, digitise, read_digitised
from dualarm.experiment import ablation_configs
from dualarm.report import write_report
from dualarm.trajectory import QuinticPath
from run_dir_factory import make_run_dir

DIGITISED = read_digitised()
#: A pixel of each panel in data units (N m; m, m, rad), from the panels' calibration.
PIXEL = {fig: abs((p.y_grid[1][1] - p.y_grid[0][1]) / (p.y_grid[1][0] - p.y_grid[0][0])) for fig, p in PANELS.items()}


def _fig2(joint: int) -> tuple[np.ndarray, np.ndarray]:
    t, value, visible = DIGITISED[("fig2", f"joint {joint}")]
    return t[visible == 1], value[visible == 1]


def test_paper_fig2_kind_is_the_papers_fig2_within_a_pixel():
    model = make_disturbance(DisturbanceSettings(kind="paper_fig2"))
    for joint in (1, 2, 3):
        t, value = _fig2(joint)
        ours = model.evaluate(t)
        assert np.array_equal(ours[:, joint - 1], ours[:, joint + 2]), "the same on both arms"
        rms = np.sqrt(np.mean((value - ours[:, joint - 1]) ** 2))
        # the digitiser reads a line's centre to within a pixel (0.21 N m); measured 0.07 (joint 3) to 0.16 N m
        assert rms < PIXEL["fig2"], f"joint {joint}: RMS {rms:.3g} N m from the paper's Fig. 2"


def test_the_papers_fig2_is_5_5_and_10_times_the_authors_signals():
    """Least-squares factor of each digitised curve on the authors' d1, d2, d3: 5, 5 and 10, not 5 on joint 3."""
    authors = make_disturbance(DisturbanceSettings(kind="authors"))
    for joint, factor in ((1, 5.0), (2, 5.0), (3, 10.0)):
        t, value = _fig2(joint)
        d = authors.evaluate(t)[:, joint - 1]
        fitted = float(d @ value / (d @ d))
        # calibration of the axis from grid lines 145 px apart, read to 0.5 px: 0.4 % (measured 4.99, 4.99, 9.96)
        assert fitted == pytest.approx(factor, rel=0.01), f"joint {joint}: factor {fitted:.4g}"
    t, value = _fig2(3)
    half = 5.0 * authors.evaluate(t)[:, 2]    # what `authors` x 5 (paper_conditions before) applied
    assert np.max(np.abs(half)) == pytest.approx(0.5 * np.max(np.abs(value)), rel=0.05)


def test_the_papers_reference_is_our_default_path_within_a_pixel():
    """The SP curve, where it shows, lies on QuinticPath() (the paper's text): a check of the calibration."""
    path = QuinticPath()
    for i, fig in enumerate(("fig3", "fig4", "fig5")):
        t, value, visible = DIGITISED[(fig, "SP")]
        seen = visible == 1
        rms = np.sqrt(np.mean((path.evaluate(t[seen])[0][:, i] - value[seen]) ** 2))
        assert seen.sum() > 80 and rms < PIXEL[fig], f"{fig}: SP {rms:.3g} from the path ({seen.sum()} samples)"


def test_table1_ftsmc_is_the_rmse_of_the_papers_plotted_ftsmc_curves():
    """The digitised FTSMC curves against the path over 0-3 s give Table 1's FTSMC column (measured 0.0118,
    0.0100, 0.0566 against 0.0122, 0.0102, 0.0564): Table 1 is the RMSE of the plotted runs, in m and rad."""
    path = QuinticPath()
    for i, (fig, axis) in enumerate((("fig3", "x"), ("fig4", "y"), ("fig5", "theta"))):
        t, value, visible = DIGITISED[(fig, "FTSMC")]
        assert visible.all() and t[0] < 0.02 and t[-1] > 2.98, "FTSMC is drawn on top: seen in every column"
        grid = np.linspace(0.0, 3.0, 3001)
        e = np.interp(grid, t, path.evaluate(t)[0][:, i] - value)
        # a pixel of quantisation noise adds at most ~0.3 px RMS to an RMSE of ~3 px (x) to ~22 px (theta)
        assert np.sqrt(np.mean(e ** 2)) == pytest.approx(TABLE1_RMSE["ftsmc"][axis], rel=0.05), axis


def test_digitiser_reads_curves_drawn_at_known_values(tmp_path):
    """The digitiser on a page drawn here: Fig. 2's panel with three known curves in the paper's colours."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    panel = PANELS["fig2"]
    width, height = 997, 928                                  # the page's size in pixels
    fig = Figure(figsize=(width / 100, height / 100), dpi=100)
    FigureCanvasAgg(fig)
    (c0, t0), (c1, t1) = panel.x_grid
    (r0, v0), (r1, v1) = panel.y_grid
    # axes placed so that data (t, value) lands on the panel's calibrated pixels (rows counted from the top)
    x_lo, x_hi = t0 - c0 * (t1 - t0) / (c1 - c0), t0 + (width - c0) * (t1 - t0) / (c1 - c0)
    y_hi, y_lo = v0 - r0 * (v1 - v0) / (r1 - r0), v0 + (height - r0) * (v1 - v0) / (r1 - r0)
    ax = fig.add_axes((0, 0, 1, 1), xlim=(x_lo, x_hi), ylim=(y_lo, y_hi))
    ax.set_axis_off()
    t = np.linspace(0.0, 3.0, 601)
    truth = {"joint 1": 8 * np.sin(2 * t), "joint 2": 12 * np.cos(3 * t) - 2, "joint 3": 3 * np.sin(5 * t + 1)}
    for (name, value), colour in zip(truth.items(), ("#0072BD", "#FF0000", "#77AC30")):
        ax.plot(t, value, color=colour, linewidth=3, antialiased=False)
    fig.savefig(tmp_path / "page.png", dpi=100)
    rgb = np.asarray(Image.open(tmp_path / "page.png").convert("RGB"))
    samples = [s for s in digitise(rgb) if s[0] == "fig2"]
    for name, value in truth.items():
        got = np.array([(s[2], s[3]) for s in samples if s[1] == name and s[4] == 1])
        assert got.shape[0] > 450, f"{name}: {got.shape[0]} columns seen"
        err = got[:, 1] - np.interp(got[:, 0], t, value)
        # rendering puts a line within a pixel of its value (0.21 N m); crossings hide a few columns
        assert np.sqrt(np.mean(err ** 2)) < PIXEL["fig2"], f"{name}: RMS {np.sqrt(np.mean(err ** 2)):.3g}"


def test_the_figure_page_shows_the_papers_errors_beside_ours(tmp_path):
    run = make_run_dir(tmp_path / "run", outputs={"plots": ["paper_figures"], "animation": False})
    write_report(run)
    with Image.open(run / "plots" / "paper_figs2-5.png") as im:
        assert im.size == (1650, 2400), im.size   # 11 x 16 inches at 150 dpi: five rows of panels


#: Experiment files that run "the paper's conditions": their disturbance, and every ablation's, is Fig. 2's.
PAPER_CONDITIONS = [p for p in ("paper_conditions.yaml", "paper_authors_model.yaml")
                    if (Path(__file__).resolve().parents[1] / "experiments" / p).is_file()]


@pytest.mark.parametrize("name", PAPER_CONDITIONS)
def test_the_files_of_the_papers_conditions_apply_fig2s_disturbance(name):
    """Up to its sign (the authors add it to the torque, this FMU subtracts it), on every joint and in every
    ablation: e.g. the authors' signals x 5 would give half of Fig. 2's joint 3, a scale of 5 on paper_fig2
    five times all of it."""
    config = load_experiment(Path(__file__).resolve().parents[1] / "experiments" / name)
    labels = ["the file", *(f"ablation {a.name}" for a in config.ablations)]
    for label, variant in zip(labels, [config, *ablation_configs(config)]):
        disturbance = make_disturbance(variant.disturbance, variant.seed)
        for joint in (1, 2, 3):
            t, value = _fig2(joint)
            ours = disturbance.evaluate(t)[:, [joint - 1, joint + 2]]
            sign = np.sign(ours[:, 0] @ value) or 1.0
            rms = np.sqrt(np.mean((sign * ours - value[:, None]) ** 2))
            assert rms < PIXEL["fig2"], f"{name} ({label}): joint {joint} is {rms:.3g} N m RMS from Fig. 2"
