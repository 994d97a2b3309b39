"""The held-out table and the RBF search: their figures from batch outputs, and the generated search file kept current."""

import json
import math
from pathlib import Path

import pandas as pd
import pytest

from dualarm.batch.sweep import expand_files
from dualarm.benchmarks import heldout, rbf_search

ROOT = Path(__file__).resolve().parents[1]


def _row(case: str, off_path: bool, rmse: dict, status: dict | None = None) -> dict:
    row = {"run_id": case, "sweep:case": case, "start_off_path": off_path}
    for name, values in rmse.items():
        row[f"{name}.status"] = (status or {}).get(name, "ok")
        for metric in ("rmse", "window_rmse"):
            scale = 0.5 if metric == "window_rmse" else 1.0
            for a, v in zip(("x", "y", "theta"), values):
                row[f"{name}.{metric}.{a}"] = scale * v
    return row


def test_heldout_improvements_use_the_window_off_path_and_name_statuses():
    names = ("ftsmc", "ftsmc_integral", "nn_ftsmc_robust", "nn_ftsmc_robust_constant")
    frame = pd.DataFrame([
        _row("on", False, dict(zip(names, ([1.0, 2.0, 4.0], [0.1, 0.1, 0.8], [0.1, 0.1, 0.8], [0.1, 0.1, 0.8])))),
        _row("off", True, dict(zip(names, ([1.0, 1.0, 1.0], [0.05, 0.05, 0.05], [0.04, 0.05, 0.05],
                                           [0.04, 0.05, 0.05])))),
        _row("bad", False, dict(zip(names, ([1.0] * 3,) * 4)), status={"nn_ftsmc_robust": "oscillating"})])
    rows = {r["case"]: r for r in heldout.case_rows(frame)}
    on = rows["on"]["improvement"]["nn_ftsmc_robust vs FTSMC"]
    assert on == pytest.approx({"x": 90.0, "y": 95.0, "theta": 80.0})
    assert rows["off"]["window"] and rows["off"]["baseline_rmse"] == pytest.approx({"x": 0.5, "y": 0.5, "theta": 0.5})
    assert rows["off"]["improvement"]["nn_ftsmc_robust vs ftsmc_integral"]["x"] == pytest.approx(20.0)
    assert rows["bad"]["improvement"]["nn_ftsmc_robust vs FTSMC"] is None
    text = heldout.markdown(list(rows.values()))
    assert "| off (t >= 1 s) |" in text and "nn_ftsmc_robust oscillating" in text
    assert "at least 90 % better than FTSMC on every axis in 1 of 3 cases" in text
    assert "Below that: on (theta 80 %)" in text and "Not ok (no figure): bad" in text


def test_the_search_file_is_what_its_plan_command_writes():
    assert (ROOT / "experiments" / "rbf_search.yaml").read_text() == rbf_search.plan(), \
        "regenerate: python -m dualarm.benchmarks.rbf_search plan"
    runs = expand_files([ROOT / "experiments" / "rbf_search.yaml"])
    cases = [rbf_search.TUNING, *rbf_search.HELDOUT_CASES]
    settings = 1 + len(rbf_search.INPUT_FAMILIES) * len(rbf_search.WIDTH_FACTORS) * len(rbf_search.LAYOUTS) * 2
    assert len(runs) == len(cases) * settings
    assert all([c.name for c in r.config.controllers] == ["ftsmc_integral", "nn"] for r in runs)
    heldout_runs = {r.params["case"]: r.config for r in expand_files([ROOT / "experiments" / "heldout.yaml"])}
    first = {r.params["case"]: r.config for r in runs if r.params["description"] == rbf_search.PAPER_LAYER}
    for case in set(rbf_search.HELDOUT_CASES) & set(heldout_runs):      # the held-out batch's conditions
        a, b = first[case], heldout_runs[case]
        for section in ("uncertainty", "disturbance", "trajectory", "timing", "plant", "seed"):
            assert getattr(a, section) == getattr(b, section), (case, section)
        assert a.controllers[0] == b.controllers[1], "the held-out file's ftsmc_integral"
    assert first[rbf_search.TUNING].controllers[1].settings == heldout_runs["noise_s1"].controllers[2].settings, \
        "the paper's layer under the robust law is nn_ftsmc_robust as shipped"


def _fake_batch(out: Path, runs: list[tuple[str, str, tuple, tuple, dict | None]]) -> None:
    """runs: (case, setting, (network status, rmse), (ftsmc_integral status, rmse), network analysis)."""
    rows = []
    for i, (case, setting, net, base, networks) in enumerate(runs):
        rid = f"r{i}"
        (out / "runs" / rid).mkdir(parents=True)
        controllers = {name: {"status": status, "rmse": rmse, "window": {"rmse": rmse}}
                       for name, (status, rmse) in (("ftsmc_integral", base), ("nn", net))}
        metrics = {"controllers": controllers, "networks": {"nn": networks} if networks else {}}
        (out / "runs" / rid / "metrics.json").write_text(json.dumps(metrics))
        rows.append({"run_id": rid, "sweep:case": case, "sweep:description": setting, "start_off_path": False})
    pd.DataFrame(rows).to_csv(out / "summary.csv", index=False)


def test_search_table_ratios_and_state_dependence(tmp_path, monkeypatch):
    monkeypatch.setattr(rbf_search, "HELDOUT_CASES", ("a", "b"))
    one = {"x": 1.0, "y": 1.0, "theta": 1.0}
    ok = ("ok", one)
    nets = {"arm": {"off_axis_energy": 0.3, "learned_variation": 0.4},
            "object": {"off_axis_energy": 0.1, "learned_variation": 0.2}}
    flat = {k: {"off_axis_energy": 0.0, "learned_variation": 0.0} for k in ("arm", "object")}
    _fake_batch(tmp_path, [
        ("tuning", "local", ("ok", {"x": 0.5, "y": 0.9, "theta": 0.8}), ok, nets),
        ("a", "local", ("ok", {"x": 0.5, "y": 0.5, "theta": 0.5}), ok, nets),
        ("b", "local", ("diverged", None), ok, None),
        ("tuning", "flat", ok, ok, flat),
        ("a", "flat", ("ok", {"x": 1.2, "y": 1.0, "theta": 1.0}), ok, flat),
        ("b", "flat", ("ok", {"x": 0.9, "y": 0.9, "theta": 0.9}), ("oscillating", one), flat)])
    rows = {r["setting"]: r for r in rbf_search.table_rows(tmp_path)}
    assert rows["local"]["ratio"]["tuning"] == pytest.approx(0.9), "the worst axis"
    assert math.isnan(rows["local"]["ratio"]["b"]) and rows["local"]["status"]["b"] == "diverged"
    assert rows["flat"]["status"]["b"] == "ftsmc_integral oscillating" and math.isnan(rows["flat"]["ratio"]["b"])
    assert rows["local"]["beats_on"] == 1 and rows["flat"]["beats_on"] == 0
    assert rows["local"]["off_axis_energy"] == 0.3 and rows["local"]["learned_variation"] == 0.4
    text = rbf_search.markdown(list(rows.values()))
    assert text.index("| local |") < text.index("| flat |"), "sorted by the tuning case's ratio"
    assert "1 learned a state-dependent term" in text and "0 beat ftsmc_integral on every axis of all 2" in text
    assert "largest gain over ftsmc_integral on any held-out case: 50 % on the worst axis (local, a)" in text


def test_brief_keeps_per_family_and_width_the_setting_best_on_the_tuning_case():
    def row(name: str, tuning: float) -> dict:
        return {"setting": name, "ratio": {"tuning": tuning}}
    rows = [row("paper_layer", 1.0), row("state, width 1 x range, diagonal", 0.99),
            row("state, width 1 x range, random, normalised", 0.98), row("state, width 3 x range, random", 1.0),
            row("error, width 1 x range, diagonal", math.nan), row("error, width 1 x range, random", math.nan)]
    assert [r["setting"] for r in rbf_search.brief(rows)] == [
        "paper_layer", "state, width 1 x range, random, normalised", "state, width 3 x range, random",
        "error, width 1 x range, diagonal"]
