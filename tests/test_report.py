"""The report (plots, animation, report.md) from a fabricated run directory: no simulation."""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import numpy as np
from numpy.testing import assert_allclose
from PIL import Image

from dualarm.animation import frame_times, joint_points
from dualarm.cli import main
from dualarm.plots import MAX_POINTS, envelope
from dualarm.paper import TABLE1_IMPROVEMENT as PAPER_IMPROVEMENT, TABLE1_RMSE as PAPER_RMSE
from dualarm.report import write_report
from dualarm_plant import PlanarArms, PlantParams
from run_dir_factory import make_run_dir

AXES = ("x", "y", "theta")
ALL_PLOTS = {"fig2_disturbance", "fig3_x", "fig4_y", "fig5_theta", "fig6_object_wrench", "joint_torques",
             "contact_forces", "internal_forces", "estimates_nn_ftsmc", "sliding_variables", "paper_figs2-5"}
# report.md prints measured numbers with 4 significant digits: relative rounding error <= 5e-4
PRINT_RTOL = 5e-4
# tests other than the first draw a few plots only: the drawing code is shared by all of them
FEW = {"plots": ["x", "estimates"], "animation": True}


def _table_row(report: str, heading: str, first_cell: str) -> list[str]:
    """Cells of the row starting with ``first_cell`` in the first table after ``heading``."""
    section = report.split(heading, 1)[1]
    for line in section.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if line.startswith("|") and cells[0] == first_cell:
            return cells
    raise AssertionError(f"no row {first_cell!r} after {heading!r}")


def _header(report: str, heading: str) -> list[str]:
    line = next(l for l in report.split(heading, 1)[1].splitlines() if l.startswith("|"))
    return [c.strip() for c in line.strip().strip("|").split("|")]


def test_write_report_writes_every_file_with_the_metrics(tmp_path):
    run = make_run_dir(tmp_path / "run")
    report_path = write_report(run)
    assert report_path == run / "report.md"

    pngs = sorted(run.glob("plots/*.png"))
    assert {p.stem for p in pngs} == ALL_PLOTS
    for p in pngs:
        with Image.open(p) as im:
            assert im.format == "PNG" and min(im.size) > 200, f"{p.name}: {im.format} {im.size}"
            assert np.asarray(im.convert("L")).std() > 1.0, f"{p.name} is a blank image"
    with Image.open(run / "animation.gif") as gif:
        assert gif.format == "GIF"
        assert gif.n_frames == frame_times(0.4).size

    report = report_path.read_text()
    metrics = json.loads((run / "metrics.json").read_text())
    header = _header(report, "### RMSE beside the paper's Table 1")
    for axis, unit in zip(AXES, ("m", "m", "rad")):
        row = dict(zip(header, _table_row(report, "### RMSE beside the paper's Table 1", f"{axis} ({unit})")))
        for name in ("ftsmc", "nn_ftsmc"):
            assert_allclose(float(row[f"{name} (ours)"]), metrics["controllers"][name]["rmse"][axis],
                            rtol=PRINT_RTOL, err_msg=f"RMSE {name} {axis}: report.md vs metrics.json")
        assert float(row["FTSMC (paper)"]) == PAPER_RMSE["ftsmc"][axis]
        assert float(row["NN-FTSMC (paper)"]) == PAPER_RMSE["nn_ftsmc"][axis]
        assert_allclose(float(row["improvement nn_ftsmc vs ftsmc (ours, %)"]),
                        metrics["improvement_pct"]["nn_ftsmc"][axis], rtol=PRINT_RTOL,
                        err_msg=f"improvement {axis}: report.md vs metrics.json")
        assert float(row["improvement (paper, %)"]) == PAPER_IMPROVEMENT[axis]
    assert "0.003" in report and "75.7" in report and "59.01" in report and "68.62" in report

    ablation = _table_row(report, "## Ablations", "normalised_rbf")
    assert ablation[2] == "ftsmc"
    assert_allclose(float(ablation[4]), metrics["ablations"][0]["controllers"]["ftsmc"]["rmse"]["x"],
                    rtol=PRINT_RTOL, err_msg="ablation RMSE x: report.md vs metrics.json")

    links = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", report)
    assert len(links) == len(ALL_PLOTS) + 1, links
    for link in links:
        assert (run / link).is_file(), f"report.md links to missing {link}"
    assert metrics["controllers"]["nn_ftsmc"]["status"] == "ok"
    assert "None: every controller ran to the end." in report
    assert json.loads((run / "versions.json").read_text())["fmu_sha256"] in report


def test_diverged_controller_shows_with_time_and_cause(tmp_path):
    run = make_run_dir(tmp_path / "run", diverge="nn_ftsmc", outputs=FEW)
    report = write_report(run).read_text()
    m = json.loads((run / "metrics.json").read_text())["controllers"]["nn_ftsmc"]
    assert m["status"] == "diverged"
    assert f"**nn_ftsmc**: diverged at t = {m['t_end']:.4g} s: {m['error']}" in report
    header = _header(report, "### RMSE beside the paper's Table 1")
    row = dict(zip(header, _table_row(report, "### RMSE beside the paper's Table 1", "x (m)")))
    assert row["nn_ftsmc (ours)"].endswith("(diverged)")
    assert row["improvement nn_ftsmc vs ftsmc (ours, %)"] == "-"
    assert (run / "plots" / "fig3_x.png").is_file() and (run / "animation.gif").is_file()


def test_outputs_block_selects_plots_and_animation(tmp_path):
    run = make_run_dir(tmp_path / "run", outputs={"plots": ["x", "theta", "estimates"], "animation": False})
    report = write_report(run).read_text()
    assert {p.name for p in (run / "plots").glob("*.png")} == {"fig3_x.png", "fig5_theta.png",
                                                               "estimates_nn_ftsmc.png"}
    assert not (run / "animation.gif").exists()
    assert "animation.gif" not in report


def test_report_is_deterministic_and_redraws_from_the_cli(tmp_path, capsys):
    a = make_run_dir(tmp_path / "a", outputs=FEW)
    b = tmp_path / "b"
    shutil.copytree(a, b)
    write_report(a)
    for _ in range(2):   # the second redraw goes over existing outputs and must give the same files
        assert main(["report", str(b)]) == 0
        assert capsys.readouterr().out.strip() == str(b / "report.md")
    files = sorted(p.relative_to(a) for p in a.rglob("*") if p.is_file())
    assert Path("report.md") in files and Path("animation.gif") in files
    for rel in files:
        assert (a / rel).read_bytes() == (b / rel).read_bytes(), f"{rel} differs between identical runs"


def test_cli_report_on_a_non_run_directory_exits_2_naming_the_missing_file(tmp_path, capsys):
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main(["report", str(empty)]) == 2
    assert "missing config.yaml" in capsys.readouterr().err
    assert list(empty.iterdir()) == [], "a failed report wrote files"

    run = make_run_dir(tmp_path / "run", outputs=FEW)
    (run / "timeseries" / "nn_ftsmc.csv").unlink()
    assert main(["report", str(run)]) == 2
    assert "missing timeseries/nn_ftsmc.csv" in capsys.readouterr().err
    assert not (run / "report.md").exists() and not (run / "plots").exists()

    (run / "metrics.json").unlink()
    assert main(["report", str(run)]) == 2
    assert "missing metrics.json" in capsys.readouterr().err


def test_joint_points_end_at_the_plant_forward_kinematics():
    arms = PlanarArms(PlantParams())
    rng = np.random.default_rng(3)
    for _ in range(5):
        q = rng.uniform(-np.pi, np.pi, (2, 3))
        points = joint_points(arms, q)
        assert_allclose(points[:, -1], arms.forward_kinematics(q)[:, :2], atol=1e-12,
                        err_msg="last joint point vs PlanarArms.forward_kinematics hand position")
        assert_allclose(np.linalg.norm(np.diff(points, axis=1), axis=2), arms.lengths, atol=1e-12,
                        err_msg="distance between consecutive joint points vs link lengths")


def test_envelope_keeps_every_extreme_and_bounds_the_points():
    t = np.linspace(0.0, 3.0, 3751)
    y = np.sin(7 * t)
    y[1234], y[2345] = 5.0, -4.0        # single-sample spikes
    td, yd = envelope(t, y)
    assert td.size <= MAX_POINTS + 2
    assert yd.max() == 5.0 and yd.min() == -4.0
    assert td[0] == t[0] and td[-1] == t[-1] and np.all(np.diff(td) > 0)
    short_t, short_y = envelope(t[:100], y[:100])
    assert short_t.size == 100 and np.array_equal(short_y, y[:100])
