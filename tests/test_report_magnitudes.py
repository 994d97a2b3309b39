"""The report's magnitude section (``report_sections.magnitude_lines``): every figure from the run's files.

The run records here are made by hand (config and metrics as a run writes them); the section is text, so
the tests read the figures back out of it.
"""

from __future__ import annotations

import re
from types import SimpleNamespace

import pandas as pd
import yaml

from dualarm.config import load_experiment
from dualarm.paper import TABLE1_RMSE as PAPER_RMSE
from dualarm.report_sections import magnitude_lines

AXES = ("x", "y", "theta")


def _record(path: str, metrics: dict, **changes) -> SimpleNamespace:
    config = load_experiment(path).model_dump(mode="json")
    config.update(changes)
    return SimpleNamespace(config=config, metrics=metrics, runs={"ftsmc": pd.DataFrame()},
                           paper={"ftsmc": "ftsmc", "nn_ftsmc": "nn_ftsmc"})


def _metrics(rmse: dict[str, tuple], status: dict[str, str] | None = None, ablations: list | None = None) -> dict:
    status = status or {}
    return {"controllers": {name: {"status": status.get(name, "ok"), "error": None if status.get(name, "ok") == "ok"
                                   else "tracking error past the bound at t = 0.007 s",
                                   "rmse": dict(zip(AXES, values))} for name, values in rmse.items()},
            "improvement_pct": {}, "ablations": ablations or []}


def _text(record) -> str:
    return " ".join(magnitude_lines(record))


def test_a_rigid_run_takes_the_point_contact_figures_from_its_ablation():
    ablation = {"name": "authors_plant", "set": {"plant.grasp": "point_contact"}, "improvement_pct": {},
                "controllers": _metrics({"ftsmc": (0.01234, 0.01111, 0.05432), "nn_ftsmc": (0.5, 0.5, 0.5),
                                         "nn_ftsmc_robust": (0.1, 0.2, 0.3)},
                                        {"nn_ftsmc": "diverged"})["controllers"]}
    metrics = _metrics({"ftsmc": (0.0019, 0.00085, 0.00017), "nn_ftsmc": (0.04, 0.02, 0.009),
                        "nn_ftsmc_robust": (0.0019, 0.00085, 0.00017)}, {"nn_ftsmc": "diverged"}, [ablation])
    text = _text(_record("experiments/paper_conditions.yaml", metrics))
    assert "In the ablation authors_plant ftsmc has RMSE (0.01234, 0.01111, 0.05432)" in text
    ratios = ", ".join(f"{v / PAPER_RMSE['ftsmc'][a]:.4g}" for a, v in zip(AXES, (0.01234, 0.01111, 0.05432)))
    assert f"ratios {ratios}, within 1.5x on every axis" in text
    assert "In the ablation authors_plant nn_ftsmc diverged" in text
    assert "not reproduced by any of these runs" in text
    assert "In this run ftsmc has RMSE (0.0019, 0.00085, 0.00017)" in text and "rigid grasp" in text
    # the figures follow the files: other metrics, other numbers
    ablation["controllers"]["ftsmc"]["rmse"] = dict(zip(AXES, (0.03, 0.03, 0.03)))
    assert "RMSE (0.03, 0.03, 0.03)" in _text(_record("experiments/paper_conditions.yaml", metrics))


def test_a_rigid_run_without_a_point_contact_run_states_no_figure_for_it():
    metrics = _metrics({"ftsmc": (2e-5, 1.5e-5, 2e-6), "nn_ftsmc": (4e-7, 3e-7, 9e-8)})
    text = _text(_record("experiments/paper_table1.yaml", metrics))
    assert "paper_authors_model.yaml" in text
    numbers = set(re.findall(r"\d+(?:\.\d+)?(?:e-?\d+)?", text.replace("paper_table1", "")))
    rmse = dict(zip(AXES, (2e-5, 1.5e-5, 2e-6)))
    from_files = ({f"{v:.4g}" for v in rmse.values()} | {f"{rmse[a] / PAPER_RMSE['ftsmc'][a]:.4g}" for a in AXES}
                  | {f"{v:.4g}" for v in PAPER_RMSE["ftsmc"].values()})
    prose = {"0", "0.02", "1", "1.5", "3", "4", "5", "10", "20", "2"}   # Figs. 3-4, Fig. 2 (5 d1, 10 d3), 20 N m, 1.5x
    assert numbers <= from_files | prose, numbers - from_files - prose


def test_a_point_contact_run_reports_its_own_figures_and_the_nn_verdict():
    path = "experiments/paper_authors_model.yaml"
    metrics = _metrics({"ftsmc": (0.0096, 0.0109, 0.0562), "nn_ftsmc": (0.0031, 0.0045, 0.018),
                        "ftsmc_authors_code": (0.025, 0.034, 0.072)})
    text = _text(_record(path, metrics))
    assert "authors' point-contact model" in text and "+L/2 as their code prints it" in text
    assert re.search(r"its E has condition number \d+(\.\d+)? at t = 0", text), text
    assert "In this run ftsmc has RMSE (0.0096, 0.0109, 0.0562)" in text and "within 1.5x on every axis" in text
    assert "In this run ftsmc_authors_code has RMSE (0.025, 0.034, 0.072)" in text
    assert "NN-FTSMC column is reproduced within 1.5x" in text
    metrics["controllers"]["nn_ftsmc"]["rmse"] = dict(zip(AXES, (0.0078, 0.011, 0.0255)))
    assert "not reproduced by any of these runs" in _text(_record(path, metrics))


def test_the_module_has_no_port_figures():
    source = open("runner/dualarm/report_sections.py", encoding="utf-8").read()
    assert "PORT_" not in source and "0.0124" not in source and "0.0506" not in source
    assert yaml.safe_load(open("experiments/paper_authors_model.yaml"))["plant"]["grasp"] == "point_contact"


def test_a_run_that_ran_to_its_end_but_is_not_ok_keeps_its_ratios_and_says_why():
    """The authors' plant passes near a singular E: its FTSMC runs to the end with a torque spike past 10 x
    the need, so the torque check calls it diverged; the section still gives its ratios, and the status."""
    metrics = _metrics({"ftsmc": (0.0096, 0.0109, 0.0562), "nn_ftsmc": (0.5, 0.5, 0.5),
                        "ftsmc_authors_code": (0.025, 0.034, 0.072)}, {"ftsmc": "diverged", "nn_ftsmc": "diverged"})
    metrics["controllers"]["ftsmc"]["error"] = "physically absurd torque from t = 0.598 s"
    metrics["controllers"]["ftsmc"]["torque_check"] = {"limit_cycles": [], "spikes": [[0.6, 0.7]]}
    text = _text(_record("experiments/paper_authors_model.yaml", metrics))
    assert ("In this run ftsmc has RMSE (0.0096, 0.0109, 0.0562)" in text
            and "within 1.5x on every axis; it ran to the end but is diverged: physically absurd torque" in text)
    assert "In this run nn_ftsmc diverged (tracking error past the bound" in text     # stopped: no ratios
