"""Batch statuses, exit codes, signals, damaged runs, bad --out and Dask addresses; run ids that survive a rebuild."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest
import yaml
from batch_fakes import BASE, FMU_SHA, FakeSession

import dualarm.batch.executors
import dualarm_fmu.build
from dualarm.batch.driver import run_batch
from dualarm.batch.executors import ProcessExecutor
from dualarm.batch.store import RunStore, plan_ids
from dualarm.batch.summary import write_summary
from dualarm.batch.sweep import expand_raw
from dualarm.cli import main
from dualarm_fmu.build import build_fmu, built_source_sha256, source_sha256
from dualarm.results import run_dir_lock


@pytest.fixture
def fake_cli(monkeypatch, fake_fmu, tmp_path):
    """``dualarm batch`` with the fake session (no simulation); returns a function writing a sweep file."""
    monkeypatch.setattr(dualarm.batch.executors, "FMUSession", FakeSession)
    monkeypatch.setattr(dualarm_fmu.build, "build_fmu", lambda *args, **kwargs: fake_fmu)
    monkeypatch.setattr(dualarm_fmu.build, "built_source_sha256", lambda path: FMU_SHA)

    def sweep_file(scales) -> Path:
        path = tmp_path / "sweep.yaml"
        path.write_text(yaml.safe_dump(dict(BASE, sweep={"grid": {"disturbance.scale": list(scales)}})))
        return path
    return sweep_file


def planned(scales):
    return expand_raw(dict(BASE, sweep={"grid": {"disturbance.scale": list(scales)}}), Path("fake.yaml"))


def last_json(capsys) -> dict:
    return json.loads(capsys.readouterr().out.strip().splitlines()[-1])


def test_exit_0_when_runs_only_diverge_and_1_when_one_errors(tmp_path, fake_cli, capsys):
    out = tmp_path / "out"
    assert main(["batch", str(fake_cli([0.0, 5.0])), "--out", str(out), "--jobs", "2", "--json"]) == 0
    line = last_json(capsys)
    assert (line["ok"], line["diverged"], line["oscillating"], line["failed"]) == (1, 1, 0, 0)
    out1 = tmp_path / "out1"
    assert main(["batch", str(fake_cli([0.0, 13.0])), "--out", str(out1), "--jobs", "2", "--json"]) == 0
    line = last_json(capsys)
    assert (line["ok"], line["diverged"], line["oscillating"], line["failed"]) == (1, 0, 1, 0)
    assert sorted(pd.read_csv(out1 / "summary.csv")["status"]) == ["ok", "oscillating"]
    out2 = tmp_path / "out2"
    assert main(["batch", str(fake_cli([0.0, 5.0, 7.0])), "--out", str(out2), "--jobs", "2", "--json"]) == 1
    line = last_json(capsys)
    assert (line["ok"], line["diverged"], line["failed"]) == (1, 1, 1), "failed counts errors only"


def test_sigterm_writes_the_summary_of_what_finished_and_exits_143(tmp_path, fake_cli, capsys):
    out = tmp_path / "out"
    # the run at scale 11 sends SIGTERM to the batch; one worker, so the runs after it never start
    code = main(["batch", str(fake_cli([0.0, 1.0, 11.0, 2.0, 3.0, 4.0, 6.0, 8.0])), "--out", str(out),
                 "--jobs", "1", "--json"])
    assert code == 143
    captured = capsys.readouterr()
    assert "terminated: 8 runs" in captured.err and "Traceback" not in captured.err, captured.err
    line = json.loads(captured.out.strip().splitlines()[-1])
    # the run before scale 11 finished; the outcome of the next one may still be in the pipe
    assert line["interrupted"] is True and line["ok"] >= 1 and line["failed"] >= 1, line
    assert line["ran"] == line["ok"] + line["diverged"] and line["skipped"] == 0, line
    table = pd.read_csv(out / "summary.csv")
    assert len(table) == 8 and "not run" in set(table["status"]) and (table["status"] == "ok").sum() == line["ok"]
    store = RunStore(out)
    # A worker stopped between creating a run's lock file and locking it may leave that (empty, unlocked) file:
    # the next writer reuses it. No temporary run folder may stay.
    leftovers = [p.name for p in store.runs.iterdir() if p.name.startswith(".") and not p.name.endswith(".lock")]
    assert leftovers == [], "no temporary folders"


def test_a_damaged_finished_run_is_run_again_unless_a_listed_file_changed(tmp_path, fake_fmu, capsys):
    """A listed file missing: nothing of the user's, run again. A listed file changed (corrupt, or edited: the
    manifest's sha256 cannot tell): kept, the run refused naming the file; once moved away, run again."""
    runs = planned([0.0, 1.0, 2.0, 3.0])
    out = tmp_path / "b"
    first = run_batch(runs, out, ProcessExecutor(FakeSession, fake_fmu, jobs=1), FMU_SHA)
    assert first.ran == 4
    store = RunStore(out)
    ids = plan_ids(runs, FMU_SHA)
    (store.run_dir(ids[0]) / "metrics.json").write_text("{trunc")                      # corrupt
    (store.run_dir(ids[1]) / "versions.json").unlink()                                   # missing file
    shaped = store.run_dir(ids[2]) / "metrics.json"
    original = shaped.read_text()
    metrics = json.loads(original)
    metrics["controllers"] = ["wrong"]
    text = json.dumps(metrics)
    shaped.write_text(text.ljust(len(original)))       # the size the manifest lists, the wrong shape
    write_summary(runs, ids, store)                    # never a blocker: the rows say what is wrong
    table = pd.read_csv(out / "summary.csv")
    assert list(table["status"]) == ["damaged", "ok", "damaged", "ok"], "metrics.json of run 1 is intact"
    capsys.readouterr()
    second = run_batch(runs, out, ProcessExecutor(FakeSession, fake_fmu, jobs=1), FMU_SHA)
    err = capsys.readouterr().err
    for rid in ids[:3]:
        assert f"run {rid} was finished but is damaged" in err, err
    assert "versions.json is missing" in err and "controllers: input should be a valid dictionary" in err
    for rid in (ids[0], ids[2]):
        assert f"run {rid} refused, not run: " in err and "metrics.json changed since dualarm wrote it" in err, err
    assert (second.ran, second.skipped, second.damaged, second.refused, second.failed) == (1, 1, 3, 2, 2)
    assert (store.run_dir(ids[0]) / "metrics.json").read_text() == "{trunc", "kept"
    assert (store.run_dir(ids[2]) / "metrics.json").read_text() == text.ljust(len(original)), "kept"
    for rid in (ids[0], ids[2]):
        store.run_dir(rid).rename(tmp_path / rid)     # the user moves them away: the next batch runs them
    third = run_batch(runs, out, ProcessExecutor(FakeSession, fake_fmu, jobs=1), FMU_SHA)
    assert (third.ran, third.refused, third.failed) == (2, 0, 0)
    assert set(pd.read_csv(third.summary)["status"]) == {"ok"}
    assert all(store.is_finished(rid) for rid in ids)


def test_batch_out_a_file_exits_2(tmp_path, fake_cli, capsys):
    target = tmp_path / "results.txt"
    target.write_text("mine")
    for out in (target, target / "sub"):
        assert main(["batch", str(fake_cli([0.0])), "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert f"--out {out}: exists and is not a folder" in err and "Traceback" not in err, err
    assert target.read_text() == "mine"


def test_batch_out_a_users_folder_is_refused_and_an_earlier_batch_folder_reused(tmp_path, fake_cli, capsys):
    mine = tmp_path / "mine"
    (mine / "plots").mkdir(parents=True)
    (mine / "notes.md").write_text("my notes")
    (mine / "summary.md").write_text("my summary")
    before = sorted(p.relative_to(mine).as_posix() for p in mine.rglob("*"))
    assert main(["batch", str(fake_cli([0.0])), "--out", str(mine)]) == 2
    err = capsys.readouterr().err
    assert "not a batch folder written by dualarm (it holds notes.md)" in err and "nothing touched" in err, err
    assert sorted(p.relative_to(mine).as_posix() for p in mine.rglob("*")) == before
    assert (mine / "summary.md").read_text() == "my summary"
    ours = tmp_path / "ours"
    assert main(["batch", str(fake_cli([0.0])), "--out", str(ours)]) == 0
    assert main(["batch", str(fake_cli([0.0])), "--out", str(ours)]) == 0, "an earlier batch's folder is ours"


def test_a_second_batch_on_the_same_out_is_refused(tmp_path, fake_cli, capsys):
    out = tmp_path / "out"
    with run_dir_lock(out):
        assert main(["batch", str(fake_cli([0.0])), "--out", str(out)]) == 2
    assert f"another dualarm process is writing {out}" in capsys.readouterr().err
    assert not out.exists()


def test_an_unreachable_dask_scheduler_is_a_clear_error(tmp_path, fake_cli, capsys):
    pytest.importorskip("distributed")
    code = main(["batch", str(fake_cli([0.0])), "--out", str(tmp_path / "out"), "--executor", "dask",
                 "--scheduler", "tcp://127.0.0.1:1"])
    err = capsys.readouterr().err
    assert code == 2 and "cannot reach the Dask scheduler at 'tcp://127.0.0.1:1' within 5 s" in err, err
    assert "Traceback" not in err and not (tmp_path / "out").exists()


def test_finished_runs_stay_finished_after_a_rebuild_and_from_another_working_directory(tmp_path, monkeypatch,
                                                                                        capsys):
    experiment = {"name": "identity", "controllers": [{"name": "ftsmc", "type": "ftsmc"}],
                  "timing": {"duration": 0.01, "control_period": 0.8e-3, "plant_step": 0.8e-3},
                  "outputs": {"plots": [], "animation": False}, "sweep": {"seeds": 2}}
    path = tmp_path / "identity.yaml"
    path.write_text(yaml.safe_dump(experiment))
    out = tmp_path / "out"
    args = ["batch", str(path), "--out", str(out), "--jobs", "1", "--json"]
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    monkeypatch.chdir(tmp_path / "a")
    assert main(args) == 0
    assert last_json(capsys)["ran"] == 2
    fmu = build_fmu(force=True)                       # the same sources rebuilt (the session's private cache)
    assert built_source_sha256(fmu) == source_sha256()
    monkeypatch.chdir(tmp_path / "b")                 # and another working directory
    assert main(args) == 0
    again = last_json(capsys)
    assert (again["ran"], again["skipped"]) == (0, 2), again


def test_a_batch_of_both_fmi_versions_is_refused_before_anything_is_written(tmp_path, fake_cli, capsys):
    """One batch steps one FMU: a sweep over plant.fmi is refused (exit 2), nothing written."""
    path = tmp_path / "both.yaml"
    path.write_text(yaml.safe_dump(dict(BASE, sweep={"grid": {"plant.fmi": [2, 3]}})))
    assert main(["batch", str(path), "--out", str(tmp_path / "out")]) == 2
    assert "FMI versions 2 and 3 (plant.fmi)" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()
