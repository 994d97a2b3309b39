"""``paper:``: a report compares a run with the paper only when its file says so, matching controllers by type."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
import yaml

from dualarm.cli import main
from dualarm.config import ConfigError, json_schema, load_experiment, validate
from dualarm.paper import ROLE_NAMES, TABLE1_RMSE
from dualarm.report import write_report
from run_dir_factory import make_run_dir

EXPERIMENTS = Path(__file__).resolve().parents[1] / "experiments"
PAPER = EXPERIMENTS / "paper_table1.yaml"
FEW = {"plots": "all", "animation": False}
#: What only a report compared with the paper says (headings, columns, the paper's figure page).
PAPER_MARKS = ("paper's Table 1", "(paper)", "How close to the paper", "Why the magnitudes", "paper_figs2-5",
               "Ratio of our RMSE", "Assumptions where the paper is silent", "authors-model")


def config(controllers: list[tuple[str, str]], paper, **extra) -> dict:
    return {"name": "t", "controllers": [{"name": n, "type": t} for n, t in controllers],
            "baseline": controllers[0][0], "paper": paper, **extra}


def errors_of(raw: dict) -> list[str]:
    with pytest.raises(ConfigError) as info:
        validate(raw, "exp.yaml")
    return info.value.errors


def test_paper_table1_matches_the_controllers_by_type():
    both = [("mine", "ftsmc"), ("learned", "nn_ftsmc"), ("robust", "nn_ftsmc_robust")]
    assert validate(config(both, "table1"), "x").paper_controllers == {"ftsmc": "mine", "nn_ftsmc": "learned"}
    assert validate(config(both[:1] + both[2:], "table1"), "x").paper_controllers == {"ftsmc": "mine"}, \
        "nn_ftsmc_robust is not the paper's NN-FTSMC"
    assert validate(config(both, None), "x").paper_controllers == {}
    assert validate({"name": "t", "controllers": [{"name": "a", "type": "ftsmc"}]}, "x").paper is None, \
        "a file without the key is not compared with the paper"
    two = [("lo", "ftsmc"), ("hi", "ftsmc"), ("nn", "nn_ftsmc")]
    named = validate(config(two, {"table": "table1", "ftsmc": "hi"}), "x")
    assert named.paper_controllers == {"ftsmc": "hi", "nn_ftsmc": "nn"}, "a named role, the other by type"
    assert named.model_dump(mode="json")["paper"] == {"table": "table1", "ftsmc": "hi", "nn_ftsmc": None}
    assert validate(config(both, "table1"), "x").model_dump(mode="json")["paper"] == "table1", "shorthand kept"


@pytest.mark.parametrize("controllers, paper, key, expected, got", [
    ([("a", "ftsmc")], "table2", "paper", "expected table1, a mapping (table, ftsmc, nn_ftsmc) or null",
     '"table2"'),
    ([("lo", "ftsmc"), ("hi", "ftsmc")], "table1", "paper.ftsmc",
     "the name of the controller that stands for the paper's FTSMC (controllers lo, hi are all of type ftsmc)",
     "nothing"),
    ([("a", "ftsmc")], {"table": "table1", "nn_ftsmc": "b"}, "paper.nn_ftsmc",
     "the name of a controller of type nn_ftsmc (none)", '"b"'),
    ([("a", "ftsmc"), ("r", "nn_ftsmc_robust")], {"table": "table1", "nn_ftsmc": "r"}, "paper.nn_ftsmc",
     "the name of a controller of type nn_ftsmc, the paper's NN-FTSMC law", '"r" of type nn_ftsmc_robust'),
    ([("ct", "computed_torque")], "table1", "paper",
     "a file with a controller of type ftsmc or nn_ftsmc to compare with the paper", "none"),
    ([("a", "ftsmc")], {"ftsmc": "a"}, "paper.table", "a value (required key)", "nothing"),
])
def test_paper_key_errors_name_the_key_what_was_expected_and_found(controllers, paper, key, expected, got):
    errors = errors_of(config(controllers, paper))
    assert any(e.startswith(f"exp.yaml: {key}: ") and expected in e and e.endswith(f"got {got}") for e in errors), \
        errors


def test_the_papers_figure_page_needs_paper_unless_all_plots_are_asked_for():
    (error,) = errors_of(config([("a", "ftsmc")], None, outputs={"plots": ["x", "paper_figures"]}))
    assert error.startswith("exp.yaml: outputs.plots: expected paper_figures only in a file with paper: table1")
    validate(config([("a", "ftsmc")], None, outputs={"plots": "all"}), "x")
    validate(config([("a", "ftsmc")], "table1", outputs={"plots": ["paper_figures"]}), "x")


def test_schema_documents_paper_and_the_shipped_files_set_it():
    prop = json_schema()["properties"]["paper"]
    assert {"enum": ["table1"]} in prop["anyOf"] and {"type": "null"} in prop["anyOf"], prop
    assert prop["default"] is None and "table1" in prop["description"]
    for name, expected in (("paper_table1", {"ftsmc": "ftsmc", "nn_ftsmc": "nn_ftsmc"}),
                           ("paper_conditions", {"ftsmc": "ftsmc", "nn_ftsmc": "nn_ftsmc"}),
                           ("sweep_uncertainty", {}), ("authors_code", {})):
        assert load_experiment(EXPERIMENTS / f"{name}.yaml").paper_controllers == expected, name
    assert load_experiment(PAPER, ["paper=null"]).paper is None


def test_a_report_without_paper_is_a_report_of_the_files_own_controllers(tmp_path):
    run = make_run_dir(tmp_path / "run", paper=None, outputs=FEW,
                       controllers=(("ftsmc_hi", "ftsmc"), ("learned", "nn_ftsmc")))
    report = write_report(run).read_text()
    for mark in PAPER_MARKS:
        assert mark not in report, f"{mark!r} in a report not compared with the paper"
    assert not (run / "plots" / "paper_figs2-5.png").exists()
    assert (run / "plots" / "fig3_x.png").is_file()
    metrics = json.loads((run / "metrics.json").read_text())["controllers"]
    header = next(line for line in report.split("### RMSE\n", 1)[1].splitlines() if line.startswith("|"))
    assert header.startswith("| tracking error | ftsmc_hi | learned | improvement learned vs ftsmc_hi (%) |"), header
    assert f"| x (m) | {metrics['ftsmc_hi']['rmse']['x']:.4g} | {metrics['learned']['rmse']['x']:.4g} |" in report
    assert "| compared with the paper | no (config `paper` is null)" in report
    assert "## Settings and modelling assumptions" in report and "docs/math.md" in report


def test_a_report_with_paper_puts_the_papers_columns_beside_the_controllers_that_stand_for_them(tmp_path):
    run = make_run_dir(tmp_path / "run", paper={"table": "table1", "ftsmc": "hi"},
                       outputs={"plots": ["paper_figures"], "animation": False},
                       controllers=(("lo", "ftsmc"), ("hi", "ftsmc"), ("learned", "nn_ftsmc")))
    report = write_report(run).read_text()
    header = next(line for line in report.split("### RMSE beside the paper's Table 1", 1)[1].splitlines()
                  if line.startswith("|"))
    cells = [c.strip() for c in header.strip("|").split("|")]
    assert cells[:6] == ["tracking error", "lo (ours)", "hi (ours)", "FTSMC (paper)", "learned (ours)",
                         "NN-FTSMC (paper)"], cells
    assert cells[-1] == "improvement (paper, %)"
    row = [c.strip() for c in next(line for line in report.split(header, 1)[1].splitlines()
                                   if line.startswith("| x (m)")).strip("|").split("|")]
    assert float(row[3]) == TABLE1_RMSE["ftsmc"]["x"] and float(row[5]) == TABLE1_RMSE["nn_ftsmc"]["x"]
    assert "| hi / FTSMC |" in report and "| learned / NN-FTSMC |" in report and "| lo / FTSMC |" not in report
    assert "FTSMC = hi, NN-FTSMC = learned" in report
    assert (run / "plots" / "paper_figs2-5.png").is_file()
    assert ROLE_NAMES["ftsmc"] == "FTSMC"


def test_no_report_names_a_file_outside_the_repository(tmp_path):
    for paper in ("table1", None):
        report = write_report(make_run_dir(tmp_path / str(paper), paper=paper,
                                           outputs={"plots": [], "animation": False})).read_text()
        assert not re.search(r"shared/|design/|\.\./", report), f"paper={paper}: a path outside the repository"
        for doc in re.findall(r"`(docs/[\w.-]+)`", report):
            assert (Path(__file__).resolve().parents[1] / doc).is_file(), f"report cites missing {doc}"


def test_only_dualarm_report_says_no_simulation(tmp_path, use_fmu, capsys):
    out = tmp_path / "run"
    assert main(["run", str(PAPER), "--out", str(out), "--set", "paper=null", "--set", "timing.duration=0.02",
                 "--set", "ablations=[]", "--set", "outputs={plots: all, animation: false}"]) == 0
    report = (out / "report.md").read_text()
    assert report.splitlines()[2].startswith("Results of a simulation by dualarm") and "no simulation" not in report
    ours = "\n".join(line for line in report.splitlines() if not line.startswith("| description |"))
    for mark in PAPER_MARKS:   # the file's own description speaks of the paper's Table 1
        assert mark not in ours, f"--set paper=null: {mark!r} in the report"
    assert yaml.safe_load((out / "config.yaml").read_text())["paper"] is None
    capsys.readouterr()
    assert main(["report", str(out)]) == 0
    redrawn = (out / "report.md").read_text()
    assert redrawn.splitlines()[2].startswith("Redrawn by `dualarm report` from this directory's saved files "
                                              "(no simulation)")
    assert redrawn.split("\n", 3)[3] == report.split("\n", 3)[3], "only the first line differs"
