"""End to end: a short paper experiment through the FMU writes every output; a diverging run is recorded."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from numpy.testing import assert_allclose

from dualarm.cli import main
from dualarm_fmu import native_build
from dualarm.config import load_experiment, load_raw, validate
from dualarm.disturbance import make_disturbance
from dualarm.metrics import AXES
from dualarm.trajectory import QuinticPath
from dualarm_plant import ClosedChain

PAPER = Path(__file__).resolve().parents[1] / "experiments" / "paper_table1.yaml"
SHORT = ["timing.duration=0.2",
         "ablations=[{name: Gamma_100, set: {controllers.nn_ftsmc.Gamma: 100.0}},"
         " {name: huge_K1, set: {controllers.ftsmc.K1: [1.0e+5, 1.0e+5, 1.0e+5, 1.0e+5, 1.0e+5, 1.0e+5]}}]"]


def vector(frame: pd.DataFrame, name: str, size: int) -> np.ndarray:
    return frame[[f"{name}[{i}]" for i in range(1, size + 1)]].to_numpy()


@pytest.fixture(scope="module")
def short_run(tmp_path_factory, fmu_path):
    """``dualarm run experiments/paper_table1.yaml`` for 0.2 s with one ablation; (exit code, out dir, json line)."""
    import dualarm.experiment
    saved = dualarm.experiment.build_fmu
    dualarm.experiment.build_fmu = lambda fmi=2: fmu_path
    try:
        out = tmp_path_factory.mktemp("run") / "paper_short"
        args = ["run", str(PAPER), "--out", str(out), "--json"]
        for s in SHORT:
            args += ["--set", s]
        import contextlib
        import io
        buf = io.StringIO()
        with contextlib.redirect_stdout(buf):
            code = main(args)
    finally:
        dualarm.experiment.build_fmu = saved
    return code, out, buf.getvalue()


def test_short_paper_run_writes_every_output_file(short_run):
    code, out, printed = short_run
    assert code == 0, f"a diverging ablation is a finding, not a failed run: {printed}"
    for name in ("config.yaml", "versions.json", "metrics.json", "metrics.csv", "report.md", "animation.gif",
                 "timeseries/ftsmc.csv", "timeseries/nn_ftsmc.csv"):
        assert (out / name).is_file() and (out / name).stat().st_size > 0, f"{name} missing or empty"
    assert list((out / "plots").glob("*.png")), "plots written"
    assert not [p for p in out.parent.iterdir() if p.name.startswith(".")], "no temporary directories left"
    line = json.loads(printed.strip().splitlines()[-1])
    assert line["out_dir"] == str(out) and line["failed"] is False
    assert line["metrics"]["controllers"]["nn_ftsmc"]["status"] == "ok"
    versions = json.loads((out / "versions.json").read_text())
    assert set(versions) == {"dualarm", "fmu_backend", "fmu_source_sha256", "fmu_sha256", "native_model_sha256",
                             "numpy", "fmpy", "pythonfmu", "python", "time", "host", "platform", "git_commit",
                             "git_dirty", "settings_sha256", "code_sha256", "run_key", "file", "overrides",
                             "dependencies"}
    assert versions["fmu_backend"] == "native", "the session FMU is the native one"
    assert len(versions["fmu_sha256"]) == 64
    assert versions["native_model_sha256"] == native_build.model_library()[1], "the controllers' nominal model"


def test_the_networks_are_analysed_and_compared_with_integral_action(short_run):
    _, out, _ = short_run
    metrics = json.loads((out / "metrics.json").read_text())
    assert set(metrics["networks"]) == {"nn_ftsmc"}, "only the network controller is analysed"
    nn = metrics["networks"]["nn_ftsmc"]
    assert nn["samples"] == 251, "every step of a 0.2 s run"
    assert nn["arm"]["feature_change"] < 0.01 and nn["object"]["min_cosine"] > 0.99999
    report = (out / "report.md").read_text()
    section = report[report.index("### What the networks add"):]
    assert "| nn_ftsmc | arm | q_dq | " in section and "| nn_ftsmc | object | z_dz | " in section
    rmse = metrics["controllers"]["nn_ftsmc"]["rmse"]
    assert f"| nn_ftsmc | ftsmc_integral | {rmse['x']:.4g}, {rmse['y']:.4g}, {rmse['theta']:.4g} vs " in section
    assert "integral_gain 1.92e+05, integral_gain_0 1.98e+05, forward_euler, gate None" in section
    assert "Relative to integral action the networks lower the RMSE by " in section


def test_timeseries_columns_grid_and_signals(short_run):
    _, out, _ = short_run
    config = validate(load_raw(out / "config.yaml"), "config.yaml")
    assert config == load_experiment(PAPER, SHORT), "config.yaml is the resolved config"
    h = config.timing.control_period
    for name, signals in (("ftsmc", ["s[1]", "s_0[3]", "Fz_d[3]"]),
                          ("nn_ftsmc", ["s[6]", "s_0[1]", "Dhat[6]", "Fz_d[1]", "W_norm", "W0_norm"])):
        frame = pd.read_csv(out / "timeseries" / f"{name}.csv")
        base = ["t", "z[1]", "z[2]", "z[3]", "z_d[1]", "z_d[2]", "z_d[3]", "e[1]", "e[2]", "e[3]"]
        assert list(frame.columns[:10]) == base, "brief's column order"
        for col in ["F_int[6]", "condition", "tau_d[6]", "Fz[3]", "ddz[3]", "dq[6]", *signals]:
            assert col in frame.columns, f"{name}: column {col} missing"
        k = np.arange(len(frame))
        assert len(frame) == config.timing.steps + 1 == 251
        assert_allclose(frame["t"], k * h, rtol=1e-11, atol=0, err_msg="t = t0 + k h (CSV has 12 digits)")
        t = frame["t"].to_numpy()
        z_d = QuinticPath(config.trajectory).evaluate(k * h)[0]
        assert_allclose(vector(frame, "z_d", 3), z_d, rtol=1e-11, err_msg="reference on the grid")
        assert_allclose(vector(frame, "e", 3), z_d - vector(frame, "z", 3), atol=1e-11, err_msg="e = z_d - z")
        tau_d = make_disturbance(config.disturbance, config.seed).evaluate(t)
        assert_allclose(vector(frame, "tau_d", 6), tau_d, rtol=1e-10, atol=1e-12,
                        err_msg="the same disturbance on the grid for every controller")


def test_fmu_got_the_perturbed_plant_and_held_torques(short_run):
    # Row 1's ddz is the plant's acceleration at state 1 with tau_0 and tau_d_0 still held. The 1.3x
    # plant reproduces it to the CSV's 12 digits; the nominal plant misses it (masses differ).
    _, out, _ = short_run
    config = validate(load_raw(out / "config.yaml"), "config.yaml")
    frame = pd.read_csv(out / "timeseries" / "ftsmc.csv")
    row = frame.iloc[1]
    z, dz = np.array([row[f"z[{i}]"] for i in (1, 2, 3)]), np.array([row[f"dz[{i}]"] for i in (1, 2, 3)])
    net = (vector(frame, "tau", 6)[0] - vector(frame, "tau_d", 6)[0]).reshape(2, 3)
    ddz = vector(frame, "ddz", 3)[1]
    chain = ClosedChain(config.plant_config().params)
    assert_allclose(chain.acceleration(chain.terms(z, dz), net), ddz, rtol=1e-7, atol=1e-8,
                    err_msg="FMU acceleration = perturbed plant with the held torques (CSV rounding)")
    nominal = ClosedChain(config.nominal_params())
    assert not np.allclose(nominal.acceleration(nominal.terms(z, dz), net), ddz, rtol=1e-3), \
        "the nominal model must not explain the FMU's motion"


def test_metrics_match_the_timeseries_and_ablation_reuses_identical_runs(short_run):
    _, out, _ = short_run
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["baseline"] == "ftsmc"
    for name in ("ftsmc", "nn_ftsmc"):
        frame = pd.read_csv(out / "timeseries" / f"{name}.csv")
        e = vector(frame, "e", 3)
        m = metrics["controllers"][name]
        assert m["status"] == "ok" and m["error"] is None and m["t_end"] == pytest.approx(0.2, abs=1e-12)
        assert_allclose([m["rmse"][a] for a in AXES], np.sqrt(np.mean(e**2, axis=0)), rtol=1e-9,
                        err_msg=f"{name}: RMSE from the written errors")
        assert_allclose(m["rms_torque"], np.sqrt(np.mean(vector(frame, "tau", 6) ** 2)), rtol=1e-9)
    imp = metrics["improvement_pct"]["nn_ftsmc"]
    base, nn = metrics["controllers"]["ftsmc"]["rmse"], metrics["controllers"]["nn_ftsmc"]["rmse"]
    assert_allclose(imp["x"], 100 * (base["x"] - nn["x"]) / base["x"], rtol=1e-12)
    ab, unstable = metrics["ablations"]
    assert ab["name"] == "Gamma_100" and ab["set"] == {"controllers.nn_ftsmc.Gamma": 100.0}
    assert ab["controllers"]["ftsmc"] == metrics["controllers"]["ftsmc"], "unchanged controller: same run"
    assert ab["controllers"]["nn_ftsmc"]["rmse"] != nn, "changed controller re-run"
    assert unstable["controllers"]["ftsmc"]["status"] == "diverged" and unstable["controllers"]["ftsmc"]["error"]
    assert unstable["controllers"]["nn_ftsmc"] == metrics["controllers"]["nn_ftsmc"]
    assert unstable["improvement_pct"] == {"nn_ftsmc": None, "ftsmc_integral": None}
    rows = pd.read_csv(out / "metrics.csv")
    assert list(rows["controller"]) == ["ftsmc", "nn_ftsmc", "ftsmc_integral"]
    assert_allclose(rows["rmse_x"][:2], [base["x"], nn["x"]], rtol=1e-12)


def test_diverging_controller_is_recorded_and_exits_1(tmp_path, use_fmu, capsys):
    out = tmp_path / "div"
    code = main(["run", str(PAPER), "--out", str(out), "--json", "--set", "timing.duration=0.1",
                 "--set", "ablations=[]", "--set", "outputs.animation=false",
                 "--set", "controllers.ftsmc.K1=[1e5, 1e5, 1e5, 1e5, 1e5, 1e5]"])
    assert code == 1, "a diverged controller makes the run exit 1"
    metrics = json.loads((out / "metrics.json").read_text())
    bad, good = metrics["controllers"]["ftsmc"], metrics["controllers"]["nn_ftsmc"]
    assert bad["status"] == "diverged" and bad["error"], bad
    assert "t = " in bad["error"], "the cause names the time"
    assert 0 <= bad["t_end"] < 0.1
    assert good["status"] == "ok" and good["t_end"] == pytest.approx(0.1, abs=1e-12), "the other one still ran"
    frame = pd.read_csv(out / "timeseries" / "ftsmc.csv")
    assert_allclose(frame["t"].iloc[-1], bad["t_end"], rtol=1e-12, err_msg="partial timeseries up to t_end")
    assert metrics["improvement_pct"]["nn_ftsmc"] is None, "no improvement % against a diverged baseline"
    line = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert line["failed"] is True and line["errors"][0].startswith("ftsmc: ")


def test_tracking_bound_stops_a_run_with_time_and_cause(tmp_path, use_fmu):
    out = tmp_path / "bound"
    code = main(["run", str(PAPER), "--out", str(out), "--set", "timing.duration=0.1", "--set", "ablations=[]",
                 "--set", "outputs.animation=false", "--set", "divergence.max_abs_error=[1.0e-6, 1.0, 1.0]"])
    assert code == 1
    m = json.loads((out / "metrics.json").read_text())["controllers"]["ftsmc"]
    assert m["status"] == "diverged" and m["error"].startswith("tracking error |e_x|")
    assert "past the bound 1e-06" in m["error"] and f"t = {m['t_end']:.6g} s" in m["error"]
    frame = pd.read_csv(out / "timeseries" / "ftsmc.csv")
    e_x = frame["e[1]"].to_numpy()
    assert abs(e_x[-1]) > 1e-6 and np.all(np.abs(e_x[:-1]) <= 1e-6), "stopped at the first sample past the bound"


def test_an_earlier_run_of_ours_is_replaced_whole_and_a_foreign_file_in_it_refused(tmp_path, use_fmu, capsys):
    out = tmp_path / "again"
    args = ["run", str(PAPER), "--out", str(out), "--set", "ablations=[]", "--set", "outputs.animation=false",
            "--set", "outputs.plots=[x]"]
    assert main(args + ["--set", "timing.duration=0.03"]) == 0
    assert main(args + ["--set", "timing.duration=0.02"]) == 0, "a run folder of ours is replaced"
    assert yaml.safe_load((out / "config.yaml").read_text())["timing"]["duration"] == 0.02
    assert sorted(p.name for p in tmp_path.iterdir()) == ["again"], "no temporary siblings or lock left"
    (out / "my_notes.txt").write_text("mine")
    before = sorted(p.relative_to(out) for p in out.rglob("*"))
    capsys.readouterr()
    assert main(args + ["--set", "timing.duration=0.01"]) == 2
    err = capsys.readouterr().err
    assert f"{out} holds files dualarm did not write (my_notes.txt)" in err, err
    assert sorted(p.relative_to(out) for p in out.rglob("*")) == before, "nothing touched"
    assert yaml.safe_load((out / "config.yaml").read_text())["timing"]["duration"] == 0.02


def test_a_run_without_a_baseline_controller_is_written_and_reported(tmp_path, use_fmu):
    out = tmp_path / "no_baseline"
    code = main(["run", str(PAPER), "--out", str(out), "--set", "timing.duration=0.05", "--set", "ablations=[]",
                 "--set", "outputs.animation=false", "--set", "outputs.plots=[]",
                 "--set", "controllers=[{name: robust, type: nn_ftsmc_robust}]", "--set", "baseline=null",
                 "--set", "paper=null"])
    assert code == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["baseline"] is None
    assert main(["report", str(out)]) == 0, "a metrics.json without a baseline reads back"
