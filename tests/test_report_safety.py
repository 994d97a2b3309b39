"""``dualarm report`` keeps files it did not write and refuses damaged run folders with exit 2."""

from __future__ import annotations

import json

import pytest
import yaml

from dualarm.cli import main
from dualarm.results import MANIFEST, read_manifest
from run_dir_factory import make_run_dir

FEW = {"plots": ["x", "y"], "animation": False}


def report(run, capsys) -> tuple[int, str]:
    code = main(["report", str(run)])
    return code, capsys.readouterr().err


def test_redraw_keeps_a_users_png_and_removes_only_its_own_stale_plots(tmp_path, capsys):
    run = make_run_dir(tmp_path / "run", outputs=FEW)
    assert report(run, capsys)[0] == 0
    assert {"plots/fig3_x.png", "plots/fig4_y.png", "report.md"} <= set(read_manifest(run))
    (run / "plots" / "mine.png").write_bytes(b"my own figure")
    config = yaml.safe_load((run / "config.yaml").read_text())
    config["outputs"]["plots"] = ["x"]
    (run / "config.yaml").write_text(yaml.safe_dump(config))
    assert report(run, capsys)[0] == 0
    assert (run / "plots" / "mine.png").read_bytes() == b"my own figure", "the user's PNG is kept"
    assert not (run / "plots" / "fig4_y.png").exists(), "our plot the config no longer asks for is removed"
    listed = read_manifest(run)
    assert "plots/fig4_y.png" not in listed and "plots/mine.png" not in listed and "plots/fig3_x.png" in listed


def test_a_users_file_at_a_path_to_draw_is_refused_not_overwritten(tmp_path, capsys):
    run = make_run_dir(tmp_path / "run", outputs=FEW)
    (run / "plots").mkdir()
    (run / "plots" / "fig3_x.png").write_bytes(b"the user's")
    code, err = report(run, capsys)
    assert code == 2 and "would overwrite files dualarm did not write: plots/fig3_x.png" in err, err
    assert (run / "plots" / "fig3_x.png").read_bytes() == b"the user's"
    assert not (run / "report.md").exists() and not (run / MANIFEST).exists()


@pytest.mark.parametrize("metrics, message", [
    ([1, 2], "(top level): input should be a valid dictionary"),
    ({"baseline": "ftsmc", "controllers": [1, 2]}, "controllers: input should be a valid dictionary"),
    ({"controllers": {}}, "baseline: required, missing"),
    ("MUTATE_RMSE", "controllers.ftsmc.rmse.x: input should be a valid number, got 'small'"),
    ("DROP_STATUS", "controllers.nn_ftsmc.status: required, missing"),
])
def test_metrics_json_of_the_wrong_shape_exits_2_naming_the_key(tmp_path, capsys, metrics, message):
    run = make_run_dir(tmp_path / "run", outputs=FEW)
    good = json.loads((run / "metrics.json").read_text())
    if metrics == "MUTATE_RMSE":
        good["controllers"]["ftsmc"]["rmse"]["x"] = "small"
        metrics = good
    elif metrics == "DROP_STATUS":
        del good["controllers"]["nn_ftsmc"]["status"]
        metrics = good
    (run / "metrics.json").write_text(json.dumps(metrics))
    code, err = report(run, capsys)
    assert code == 2 and "Traceback" not in err
    assert f"{run / 'metrics.json'}: {message}" in err, err


@pytest.mark.parametrize("cut", ["mid_line", "whole_lines", "header_only"])
def test_a_truncated_timeseries_exits_2(tmp_path, capsys, cut):
    run = make_run_dir(tmp_path / "run", outputs=FEW)
    path = run / "timeseries" / "ftsmc.csv"
    text = path.read_text()
    lines = text.splitlines(keepends=True)
    kept = {"mid_line": text[: len(text) // 2], "whole_lines": "".join(lines[: len(lines) // 2]),
            "header_only": lines[0]}[cut]
    path.write_text(kept)
    code, err = report(run, capsys)
    assert code == 2 and f"{path}: truncated or damaged" in err, err
    assert not (run / "report.md").exists()


def test_a_damaged_run_folder_of_ours_is_refused_naming_the_file(tmp_path, capsys):
    run = make_run_dir(tmp_path / "run", outputs=FEW)
    assert report(run, capsys)[0] == 0
    (run / "report.md").write_text("edited")       # listed in the manifest with another size
    code, err = report(run, capsys)
    assert code == 2 and f"{run} is damaged: report.md has 6 bytes" in err, err
