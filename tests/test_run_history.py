"""Every run kept: a run of other settings moves the earlier one into history/, an identical one refreshes it;
``dualarm runs`` lists them newest first; versions.json records time, host, git, dependencies and the run key."""

from __future__ import annotations

import json
import os
import subprocess
from datetime import datetime, timezone
from importlib import metadata
from pathlib import Path

import pytest
import yaml

import dualarm
from dualarm.controllers import user_code
import dualarm.provenance
from dualarm.cli import main
from dualarm.results import HISTORY, OutDirError, atomic_run_dir, check_replaceable
from dualarm.run_history import find_runs, retire

FAST = {"name": "kept", "controllers": [{"name": "ftsmc", "type": "ftsmc"}, {"name": "nn_ftsmc", "type": "nn_ftsmc"}],
        "timing": {"duration": 0.02, "control_period": 0.8e-3, "plant_step": 0.8e-3},
        "outputs": {"plots": [], "animation": False, "stability": False}}


@pytest.fixture()
def experiment(tmp_path: Path) -> Path:
    path = tmp_path / "kept.yaml"
    path.write_text(yaml.safe_dump(FAST))
    return path


def _run(experiment: Path, *sets: str, capsys=None) -> int:
    args = ["run", str(experiment), "--json"]
    for s in sets:
        args += ["--set", s]
    return main(args)


def _history(folder: Path) -> list[Path]:
    return sorted((folder / HISTORY).iterdir()) if (folder / HISTORY).is_dir() else []


def test_other_settings_keep_the_earlier_run_and_the_same_settings_refresh_it(use_fmu, experiment, tmp_path,
                                                                             monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    latest = tmp_path / "reports" / "kept"
    assert _run(experiment) == 0
    first = json.loads((latest / "versions.json").read_text())
    assert _run(experiment, "controllers.ftsmc.K1=[5,5,5,5,5,5]") == 0
    [kept] = _history(latest)
    assert kept.name.endswith(first["run_key"][:12]) and kept.name.startswith(first["time"].replace("-", "")
                                                                               .replace(":", "")[:15])
    assert json.loads((kept / "versions.json").read_text()) == first, "the earlier run kept whole"
    assert dualarm.open_run(kept).config["controllers"][0].get("K1") != [5, 5, 5, 5, 5, 5]
    assert dualarm.open_run(latest).config["controllers"][0]["K1"] == [5.0] * 6, "the latest run at the usual path"
    second = json.loads((latest / "versions.json").read_text())
    assert second["run_key"] != first["run_key"] and second["settings_sha256"] != first["settings_sha256"]
    assert second["code_sha256"] == first["code_sha256"]

    assert _run(experiment, "controllers.ftsmc.K1=[5,5,5,5,5,5]") == 0    # identical: refreshed in place
    assert _history(latest) == [kept]
    assert json.loads((latest / "versions.json").read_text())["run_key"] == second["run_key"]
    assert _run(experiment) == 0                                        # back to the first settings
    assert len(_history(latest)) == 2, "the K1 run is kept too"
    assert main(["report", str(latest)]) == 0 and main(["report", str(kept)]) == 0, "both folders readable"
    check_replaceable(latest)                   # history/ of ours: the folder is still ours to replace

    capsys.readouterr()
    assert main(["runs", "--json"]) == 0
    listed = json.loads(capsys.readouterr().out)["runs"]
    assert [r["latest"] for r in listed] == [True, False, False]
    assert [r["time"] for r in listed] == sorted((r["time"] for r in listed), reverse=True), "newest first"
    assert listed[0]["path"] == str(Path("reports") / "kept") and listed[0]["overrides"] == []
    assert listed[1]["overrides"] == ["controllers.ftsmc.K1=[5,5,5,5,5,5]"]
    assert listed[0]["settings"] == first["settings_sha256"][:12] == listed[2]["settings"]
    assert set(listed[0]["rmse"]) == {"ftsmc", "nn_ftsmc"} and listed[0]["status"] == "ok"
    assert main(["runs"]) == 0
    text = capsys.readouterr().out
    assert text.count("kept") >= 3 and "(kept)" in text and "--set controllers.ftsmc.K1=[5,5,5,5,5,5]" in text


def test_changed_code_keeps_the_earlier_run(use_fmu, experiment, tmp_path, monkeypatch):
    out = tmp_path / "out"
    assert main(["run", str(experiment), "--out", str(out)]) == 0
    monkeypatch.setattr(dualarm.provenance, "code_sha256", lambda config: "0" * 64)
    assert main(["run", str(experiment), "--out", str(out)]) == 0
    assert len(_history(out)) == 1, "same settings, other code: kept"


def test_a_file_of_the_users_in_history_makes_the_next_run_refuse(use_fmu, experiment, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["run", str(experiment), "--out", str(out)]) == 0
    assert main(["run", str(experiment), "--out", str(out), "--set", "timing.duration=0.016"]) == 0
    [kept] = _history(out)
    (kept / "notes.txt").write_text("mine")
    before = sorted(p.relative_to(out).as_posix() for p in out.rglob("*"))
    assert main(["run", str(experiment), "--out", str(out), "--set", "timing.duration=0.024"]) == 2
    assert "notes.txt" in capsys.readouterr().err
    assert sorted(p.relative_to(out).as_posix() for p in out.rglob("*")) == before, "nothing touched"
    (kept / "notes.txt").unlink()
    (out / HISTORY / "mine.txt").write_text("mine")      # a loose file in history/ is not ours either
    with pytest.raises(OutDirError, match="history"):
        check_replaceable(out)


def test_a_failed_swap_puts_everything_back(tmp_path):
    out = tmp_path / "run"
    for key in ("a", "b"):
        with atomic_run_dir(out, retire=retire) as tmp:
            (tmp / "versions.json").write_text(json.dumps({"run_key": key,
                                                           "time": f"2026-01-01T00:00:0{ord(key) - 96}.000Z"}))
    before = sorted(p.relative_to(out).as_posix() for p in out.rglob("*"))
    assert [p.name for p in _history(out)] == ["20260101T000001Z-a"]

    class Boom(Exception):
        pass

    def failing(old: Path, new: Path):
        undo = retire(old, new)
        assert (new / HISTORY / "20260101T000002Z-b").is_dir() and (new / HISTORY / "20260101T000001Z-a").is_dir()
        undo()
        raise Boom

    with pytest.raises(Boom):
        with atomic_run_dir(out, retire=failing) as tmp:
            (tmp / "versions.json").write_text(json.dumps({"run_key": "c"}))
    assert sorted(p.relative_to(out).as_posix() for p in out.rglob("*")) == before
    assert json.loads((out / "versions.json").read_text())["run_key"] == "b"
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")], "no temporary left"


def test_versions_record_time_host_git_and_every_dependency(use_fmu, tmp_path):
    dualarm.provenance.git_state.cache_clear()   # read once per process: read it for this run
    before = datetime.now(timezone.utc).replace(microsecond=0)
    run = dualarm.run(dualarm.load_experiment(FAST))
    v = run.versions
    assert v["time"].endswith("Z") and len(v["time"]) == len("2026-12-17T08:03:12.345Z")
    assert before <= datetime.fromisoformat(v["time"].replace("Z", "+00:00")) <= datetime.now(timezone.utc)
    assert v["host"] == os.uname().nodename and v["platform"]
    installed = {d.metadata["Name"].lower().replace("_", "-"): d.version for d in metadata.distributions()}
    assert v["dependencies"] == dict(sorted(installed.items())) and v["dependencies"]["numpy"] == v["numpy"]
    root = Path(dualarm.__file__).resolve().parent
    try:   # a checkout holding the package (tracked there), as an editable install of a clone is
        subprocess.run(["git", "-C", str(root), "ls-files", "--error-unmatch", "__init__.py"], capture_output=True,
                       check=True)
        commit = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True,
                                check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        commit = None
    assert v["git_commit"] == commit and (v["git_dirty"] is None) == (commit is None)
    assert v["run_key"] == dualarm.provenance.run_key(v["settings_sha256"], v["code_sha256"], v["fmu_source_sha256"])


def test_without_git_the_commit_is_null(monkeypatch):
    dualarm.provenance.git_state.cache_clear()
    monkeypatch.setenv("PATH", "/nonexistent")
    try:
        assert dualarm.provenance.git_state() == (None, None)
    finally:
        dualarm.provenance.git_state.cache_clear()


def test_a_controller_modules_source_is_part_of_the_code_hash(tmp_path, monkeypatch):
    module = tmp_path / "my_ctrl_for_hash.py"
    module.write_text("from dualarm.controllers.ftsmc import FTSMC\n\nclass Mine(FTSMC):\n    pass\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    config = dualarm.load_experiment({**FAST, "controllers": [{"name": "ftsmc", "type": "my_ctrl_for_hash:Mine"}]})
    first = dualarm.provenance.code_sha256(config)
    assert first != dualarm.provenance.code_sha256(dualarm.load_experiment(FAST)), "the module's code counts"
    module.write_text(module.read_text() + "# edited\n")
    user_code._CODE.clear()                      # a new process reads the module again (a run's code is read once)
    assert dualarm.provenance.code_sha256(config) != first


def test_runs_lists_a_batch_folder_and_refuses_a_file(tmp_path, capsys):
    assert find_runs(tmp_path) == []
    assert main(["runs", str(tmp_path)]) == 0 and capsys.readouterr().out.strip() == "no runs"
    (tmp_path / "f").write_text("x")
    assert main(["runs", str(tmp_path / "f")]) == 2
