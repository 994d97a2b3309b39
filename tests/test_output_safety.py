"""Run folders: --out never replaces what is not ours, writes are whole, locked, umask-respecting, cleaned up."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from dualarm.cli import main
from dualarm.results import (MANIFEST, OutDirError, atomic_run_dir, check_replaceable, damage, read_manifest,
                             run_dir_lock)

PAPER = Path(__file__).resolve().parents[1] / "experiments" / "paper_table1.yaml"
# --quiet: no progress lines on stderr, which the tests read for the one error line
SHORT = ["--set", "timing.duration=0.01", "--set", "ablations=[]", "--set", "outputs.animation=false",
         "--set", "outputs.plots=[]", "--quiet"]


def snapshot(root: Path) -> dict[str, tuple]:
    """Every entry under ``root`` (itself included): kind, content (files), mode and mtime."""
    out = {}
    for path in [root, *sorted(root.rglob("*"))]:
        st = path.lstat()
        content = path.read_bytes() if path.is_file() and not path.is_symlink() else None
        out[str(path.relative_to(root))] = (path.is_symlink(), path.is_dir(), content, st.st_mode, st.st_mtime_ns)
    return out


def write_own_run(path: Path, text: str = "old") -> Path:
    """A run folder of ours (through atomic_run_dir) holding metrics.json with ``text``."""
    with atomic_run_dir(path) as tmp:
        (tmp / "metrics.json").write_text(text)
        (tmp / "timeseries").mkdir()
        (tmp / "timeseries" / "a.csv").write_text("t\n0\n")
    return path


def _folder_with_a_users_file(base: Path) -> Path:
    (base / "mine").mkdir()
    (base / "mine" / "notes.txt").write_text("precious")
    return base / "mine"


def _a_file(base: Path) -> Path:
    (base / "notes.txt").write_text("precious")
    return base / "notes.txt"


def _a_folder_of_earlier_runs(base: Path) -> Path:
    write_own_run(base / "reports" / "paper_table1")
    return base / "reports"


def _a_link_to_a_folder(base: Path) -> Path:
    (base / "elsewhere").mkdir()
    (base / "link").symlink_to(base / "elsewhere")
    return base / "link"


def _our_run_with_a_users_file(base: Path) -> Path:
    run = write_own_run(base / "run")
    (run / "timeseries" / "my_analysis.py").write_text("print(1)")
    return run


def _a_folder_with_a_forged_manifest(base: Path) -> Path:
    (base / "forged").mkdir()
    (base / "forged" / MANIFEST).write_text('{"files": []}')
    (base / "forged" / "data.csv").write_text("1,2")
    return base / "forged"


@pytest.mark.parametrize("make, message", [
    (_folder_with_a_users_file, "is not a run folder written by dualarm"),
    (_a_file, "exists and is not a folder"),
    (_a_folder_of_earlier_runs, "is not a run folder written by dualarm"),
    (_a_link_to_a_folder, "exists and is a symbolic link"),
    (_our_run_with_a_users_file, "holds files dualarm did not write (timeseries/my_analysis.py)"),
    (_a_folder_with_a_forged_manifest, "is not a run folder written by dualarm"),
])
def test_run_out_onto_anything_not_ours_exits_2_and_touches_nothing(tmp_path, use_fmu, capsys, make, message):
    target = make(tmp_path)
    before = snapshot(tmp_path)
    assert main(["run", str(PAPER), "--out", str(target), *SHORT]) == 2
    err = capsys.readouterr().err
    assert message in err and str(target) in err and "Traceback" not in err, err
    assert snapshot(tmp_path) == before, "nothing touched, no temporary or lock file left"


def test_default_out_under_a_file_named_reports_exits_2(tmp_path, use_fmu, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "reports").write_text("not a folder")
    assert main(["run", str(PAPER), *SHORT]) == 2
    assert "cannot create the folder reports" in capsys.readouterr().err
    assert (tmp_path / "reports").read_text() == "not a folder"


def test_an_empty_folder_and_an_earlier_run_of_ours_are_written(tmp_path, use_fmu):
    (tmp_path / "empty").mkdir()
    assert main(["run", str(PAPER), "--out", str(tmp_path / "empty"), *SHORT]) == 0
    listed = read_manifest(tmp_path / "empty")
    assert {"config.yaml", "versions.json", "metrics.json", "metrics.csv", "report.md",
            "timeseries/ftsmc.csv", "timeseries/nn_ftsmc.csv"} <= set(listed)
    assert damage(tmp_path / "empty") is None
    check_replaceable(tmp_path / "empty")   # ours now: may be replaced
    assert main(["run", str(PAPER), "--out", str(tmp_path / "empty"), *SHORT]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["empty"]


@pytest.mark.parametrize("umask, folder, file", [(0o022, 0o755, 0o644), (0o077, 0o700, 0o600), (0o002, 0o775, 0o664)])
def test_folders_and_files_follow_the_umask(tmp_path, umask, folder, file):
    old = os.umask(umask)
    try:
        write_own_run(tmp_path / "run")
    finally:
        os.umask(old)
    run = tmp_path / "run"
    assert (run.stat().st_mode & 0o777, (run / "timeseries").stat().st_mode & 0o777) == (folder, folder)
    for name in ("metrics.json", MANIFEST, "timeseries/a.csv"):
        assert (run / name).stat().st_mode & 0o777 == file, name


@pytest.mark.parametrize("exc", [RuntimeError("write failed"), KeyboardInterrupt()])
def test_an_error_or_interrupt_while_writing_keeps_the_old_run_and_leaves_no_temporary(tmp_path, exc):
    run = write_own_run(tmp_path / "run", "old")
    before = snapshot(run)
    with pytest.raises(type(exc)):
        with atomic_run_dir(run) as tmp:
            (tmp / "metrics.json").write_text("new")
            raise exc
    assert snapshot(run) == before
    assert [p.name for p in tmp_path.iterdir()] == ["run"], "no temporary folder or lock file left"


def test_a_users_file_put_in_the_target_during_the_run_is_kept_and_the_run_refused(tmp_path):
    target = tmp_path / "run"
    with pytest.raises(OutDirError, match="is not a run folder written by dualarm"):
        with atomic_run_dir(target) as tmp:
            (tmp / "metrics.json").write_text("new")
            target.mkdir()
            (target / "mine.txt").write_text("mine")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]
    assert [p.name for p in target.iterdir()] == ["mine.txt"]


def test_leftovers_of_a_killed_writer_are_removed_by_the_next_one(tmp_path):
    (tmp_path / ".run.tmp-0123456789ab").mkdir()
    (tmp_path / ".run.tmp-0123456789ab" / "metrics.json").write_text("half")
    (tmp_path / ".other.tmp-0123456789ab").mkdir()   # another folder's: not touched
    write_own_run(tmp_path / "run")
    assert sorted(p.name for p in tmp_path.iterdir()) == [".other.tmp-0123456789ab", "run"]


def test_a_second_writer_is_refused_while_the_first_holds_the_lock(tmp_path, use_fmu, capsys):
    out = tmp_path / "run"
    holder = subprocess.Popen(
        [sys.executable, "-c", "import sys; from dualarm.results import run_dir_lock\n"
         f"with run_dir_lock({str(out)!r}):\n    print('locked', flush=True); sys.stdin.read()"],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "locked"
        assert main(["run", str(PAPER), "--out", str(out), *SHORT]) == 2
        err = capsys.readouterr().err
        assert f"another dualarm process is writing {out}" in err, err
        with pytest.raises(OutDirError, match="another dualarm process"):
            with run_dir_lock(out):
                pass
    finally:
        holder.communicate("")
    assert holder.returncode == 0
    assert not out.exists() and sorted(p.name for p in tmp_path.iterdir()) == [], "lock file removed on release"
    assert main(["run", str(PAPER), "--out", str(out), *SHORT]) == 0, "free again once the first is done"


def test_the_lock_serialises_writers_in_one_process_too(tmp_path):
    with run_dir_lock(tmp_path / "run"):
        with pytest.raises(OutDirError):
            with atomic_run_dir(tmp_path / "run"):
                pass
    write_own_run(tmp_path / "run")


def test_sigterm_during_a_run_exits_143_and_leaves_no_temporary_folder(tmp_path):
    # the child builds (or reuses) its FMU in the session's private cache (DUALARM_CACHE_DIR, conftest)
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "dualarm", "run", str(PAPER), "--out", str(out),
                             "--set", "timing.duration=3.0", "--set", "ablations=[]"],
                            cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while not list(tmp_path.glob(".out.tmp-*")) and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    assert proc.poll() is None, proc.communicate()
    time.sleep(0.5)                         # simulating now
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143, err
    assert "terminated" in err and "Traceback" not in err, err
    assert not out.exists()
    assert not [p.name for p in tmp_path.iterdir() if p.name.startswith(".out.")], "no temporary folder or lock"


def test_a_manifest_naming_files_outside_its_folder_is_not_ours(tmp_path, capsys):
    run = make_run_dir_with_manifest(tmp_path)
    victim = tmp_path / "victim.png"
    victim.write_bytes(b"keep me")
    manifest = json.loads((run / MANIFEST).read_text())
    manifest["files"]["plots/../../victim.png"] = 7
    (run / MANIFEST).write_text(json.dumps(manifest))
    assert read_manifest(run) is None
    with pytest.raises(OutDirError, match="not a run folder written by dualarm"):
        check_replaceable(run)
    main(["report", str(run)])
    capsys.readouterr()
    assert victim.read_bytes() == b"keep me"


def make_run_dir_with_manifest(base: Path) -> Path:
    """A fabricated run folder (tests/run_dir_factory.py) redrawn once, so it carries our manifest."""
    from run_dir_factory import make_run_dir

    run = make_run_dir(base / "run", outputs={"plots": ["x"], "animation": False})
    assert main(["report", str(run)]) == 0
    return run
