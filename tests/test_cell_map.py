"""The status map of a swept batch (dualarm.batch.cell_map) on a hand-made summary frame."""

import pandas as pd

from dualarm.batch import cell_map

AXES = ("x", "y", "theta")


def _row(period, mass, seed, off, statuses, predicted, whole, window):
    row = {"sweep:timing.control_period": period, "sweep:timing.plant_step": period,
           "sweep:uncertainty.mass_factor": mass, "seed": seed, "start_off_path": off, "baseline": "base"}
    for name, status in statuses.items():
        row[f"{name}.status"] = status
        row[f"{name}.predicted"] = predicted[name]
    for a, w, v in zip(AXES, whole, window):
        row[f"nn.improvement_pct.{a}"] = w
        row[f"nn.improvement_pct_window.{a}"] = v
    return row


def _frame():
    ok = {"base": "ok", "nn": "ok"}
    rows = [
        # on the path: the whole-run improvement counts; two seeds pooled (least improvement 91)
        _row(1e-3, 1.0, 0, False, ok, {"base": "stable", "nn": "stable"}, (95, 92, 93), (1, 1, 1)),
        _row(1e-3, 1.0, 1, False, ok, {"base": "stable", "nn": "stable"}, (94, 91, 99), (1, 1, 1)),
        # off the path: the window's improvement counts
        _row(2e-3, 1.0, 0, True, ok, {"base": "stable", "nn": "stable"}, (0.1, 0.2, 0.3), (97, 96, 98)),
        # nn oscillates in one seed: the cell is oscillating, no improvement; predicted unstable: agrees
        _row(1e-3, 2.0, 0, False, ok, {"base": "stable", "nn": "unstable"}, (90, 90, 90), (1, 1, 1)),
        _row(1e-3, 2.0, 1, False, {"base": "ok", "nn": "oscillating"}, {"base": "stable", "nn": "unstable"},
             (None,) * 3, (None,) * 3),
        # baseline diverged, predicted stable: disagrees; nn without a status (its run errored) is "error"
        _row(2e-3, 2.0, 0, False, {"base": "diverged", "nn": None}, {"base": "stable", "nn": None},
             (None,) * 3, (None,) * 3),
    ]
    return pd.DataFrame(rows)


def test_zip_partner_is_not_an_axis_and_seeds_are_pooled():
    frame = _frame()
    assert cell_map.independent_keys(frame) == ["timing.control_period", "uncertainty.mass_factor"]
    cells = {(c["point"]["timing.control_period"], c["point"]["uncertainty.mass_factor"]): c
             for c in cell_map.cells(frame, ["base", "nn"])}
    assert len(cells) == 4
    assert cells[(1e-3, 1.0)]["controllers"]["nn"] == {"status": "ok", "predicted": True, "improvement": 91.0,
                                                       "radii": (), "in_range": None}
    assert cells[(2e-3, 1.0)]["controllers"]["nn"]["improvement"] == 96.0          # window, off the path
    assert cells[(1e-3, 2.0)]["controllers"]["nn"] == {"status": "oscillating", "predicted": False,
                                                       "improvement": None, "radii": (), "in_range": None}
    assert cells[(2e-3, 2.0)]["controllers"]["nn"]["status"] == "error"
    assert cells[(2e-3, 2.0)]["controllers"]["base"]["status"] == "diverged"


def test_summary_counts_and_agreement():
    s = cell_map.summary(cell_map.cells(_frame(), ["base", "nn"]))
    base, nn = s["controllers"]["base"], s["controllers"]["nn"]
    assert (base["ok"], base["diverged"], base["predictor_agrees"]) == (3, 1, "3 of 4")
    assert (nn["ok"], nn["oscillating"], nn["error"]) == (2, 1, 1)
    assert nn["ok_where_baseline_ok"] == "2 of 3"
    assert nn["least_improvement_pct"] == 91.0
    assert nn["predictor_agrees"] == "3 of 3"                                       # the errored cell has none
    table = "\n".join(cell_map.markdown(cell_map.cells(_frame(), ["base", "nn"])))
    assert "| nn | 2 | 1 | 0 | 1 | 2 of 3 | 91.0 | 3 of 3 | - | - |" in table


def test_repeated_predictions_and_the_model_s_range_are_counted():
    """Cells that differ only in the start repeat one prediction (same spectral radius); the off-path cells are
    outside the model's range, and agreement is counted over the others too."""
    rows = []
    for period, radius in ((1e-3, 0.9), (2e-3, 1.2)):
        for off in (False, True):
            status = "ok" if radius < 1 or off else "diverged"      # off the path, unstable: ok (the model is wrong)
            row = _row(period, 1.0, 0, off, {"base": "ok", "nn": status}, {"base": "stable", "nn":
                       "stable" if radius < 1 else "unstable"}, (95, 95, 95), (95, 95, 95))
            row["sweep:plant.initial.z"] = str([0.562, 1.417, 0.0] if off else [0.54, 1.4, 0.0])
            row["nn.predicted_radius"], row["nn.prediction_in_range"] = radius, not off
            row["base.predicted_radius"], row["base.prediction_in_range"] = 0.5, not off
            rows.append(row)
    s = cell_map.summary(cell_map.cells(pd.DataFrame(rows), ["base", "nn"]))
    nn = s["controllers"]["nn"]
    assert s["keys_not_in_prediction"] == ["plant.initial.z"]
    assert (nn["predictor_agrees"], nn["distinct_predictions"], nn["agrees_where_model_holds"]) == ("3 of 4", 2, "2 of 2")
    assert s["controllers"]["base"]["distinct_predictions"] == 1


def test_heatmaps_label_every_cell():
    cells = cell_map.cells(_frame(), ["base", "nn"])
    for field in ("status", "improvement"):
        fig = cell_map.plot(cells, field, "t")
        texts = [t.get_text() for ax in fig.axes for t in ax.texts]
        assert len(texts) == 2 * 4 and all(texts)                                   # 2 controllers x 4 cells
    status_texts = [t.get_text() for t in cell_map.plot(cells, "status", "t").axes[1].texts]
    assert "osc\npred U" in status_texts and "err\npred ?" in status_texts


def test_batch_summary_has_the_map_and_marks_runs_not_ok(tmp_path):
    """A swept fake batch (nn_ftsmc diverges at disturbance scale 5): summary.md has the map's table and
    heatmaps; the sweep plot against the scale marks the diverged runs."""
    from batch_fakes import FakeSession

    from dualarm.batch.driver import run_batch
    from dualarm.batch.executors import ProcessExecutor
    from dualarm.batch.summary import cell_statistics, controllers_of, plot_against
    from dualarm.batch.sweep import expand_raw

    fmu = tmp_path / "fake.fmu"
    fmu.write_bytes(b"not an fmu " * 100)
    raw = {"name": "fake", "controllers": [{"name": "ftsmc", "type": "ftsmc"}, {"name": "nn_ftsmc", "type": "nn_ftsmc"}],
           "timing": {"duration": 0.05}, "outputs": {"animation": False},
           "sweep": {"grid": {"uncertainty.mass_factor": [1.0, 1.5], "disturbance.scale": [0.0, 5.0]}}}
    result = run_batch(expand_raw(raw, tmp_path / "fake.yaml"), tmp_path / "b",
                       ProcessExecutor(FakeSession, fmu, jobs=1), "0" * 64)
    text = (tmp_path / "b" / "summary.md").read_text()
    assert "### Status map" in text
    assert "| nn_ftsmc | 2 | 0 | 2 | 0 | 2 of 4 |" in text          # ok at scale 0 only; no predictions recorded
    for field in ("status", "improvement"):
        assert (tmp_path / "b" / "plots" / f"fake_map_{field}.png").stat().st_size > 1000
        assert f"plots/fake_map_{field}.png" in text
    frame = pd.read_csv(result.summary).dropna(axis=1, how="all")
    cells = cell_statistics(frame)
    fig = plot_against(frame, cells, "disturbance.scale", controllers_of(frame), "rmse", "fake")
    legend = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert "diverged: runs (edge: controller)" in legend
    # one line per controller and value of the other axis: never averaged over the mass factors
    assert {"ftsmc, uncertainty.mass_factor = 1", "ftsmc, uncertainty.mass_factor = 1.5"} <= set(legend)
    assert fig.axes[0].get_xlabel() == "disturbance.scale (x the signal)"


def test_zipped_keys_get_one_plot_named_with_their_partner(tmp_path):
    from batch_fakes import FakeSession

    from dualarm.batch.driver import run_batch
    from dualarm.batch.executors import ProcessExecutor
    from dualarm.batch.sweep import expand_raw

    fmu = tmp_path / "fake.fmu"
    fmu.write_bytes(b"not an fmu " * 100)
    raw = {"name": "zipped", "controllers": [{"name": "ftsmc", "type": "ftsmc"}, {"name": "nn_ftsmc", "type": "nn_ftsmc"}],
           "timing": {"duration": 0.05}, "outputs": {"animation": False},
           "sweep": {"zip": [{"timing.control_period": [5e-4, 1e-3], "timing.plant_step": [5e-4, 1e-3]}]}}
    run_batch(expand_raw(raw, tmp_path / "z.yaml"), tmp_path / "b", ProcessExecutor(FakeSession, fmu, jobs=1), "0" * 64)
    plots = sorted(p.name for p in (tmp_path / "b" / "plots").glob("zipped_rmse_vs_*"))
    assert plots == ["zipped_rmse_vs_timing.control_period.png"], "a zip partner gets no duplicate plot"


def test_controller_names_with_dots_are_read_whole():
    from dualarm.batch.summary import controllers_of

    frame = pd.DataFrame(columns=["run_id", "ftsmc.rmse.x", "ftsmc.status", "state_w0.1_random.rmse.x",
                                  "state_w0.1_random.status"])
    assert controllers_of(frame) == ["ftsmc", "state_w0.1_random"]
