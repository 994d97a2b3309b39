"""Nothing of the user's lost (issue 12, writes): the one writer, hashes in the manifest, swaps, batch run
folders, build-fmu --out, and environment failures (full or read-only disks, no inodes, names, paths) that
exit 2 with one line and leave nothing behind.

The file-system conditions are real where the machine allows: as root, a small tmpfs is mounted for a full
disk or no inodes and a read-only one for EROFS (skipped with the reason otherwise); symlinks are real.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from batch_fakes import BASE, FMU_SHA, FakeSession
from run_dir_factory import make_run_dir
from test_output_safety import PAPER, SHORT, snapshot, write_own_run

import dualarm.batch.executors
import dualarm.results
import dualarm_fmu.build
from dualarm.batch.driver import run_batch
from dualarm.batch.executors import ProcessExecutor
from dualarm.batch.store import RunStore, pack_dir, plan_ids
from dualarm.batch.sweep import expand_raw
from dualarm.cli import main
from dualarm.files import NotOursError, atomic_file, check_name, PathNameError, write_text
from dualarm.results import MANIFEST, OutDirError, atomic_run_dir, check_replaceable, manifest_entries, remove_run_dir


def one_line_error(capsys) -> str:
    """stderr of the last command, checked to be one plain line (no traceback)."""
    err = capsys.readouterr().err.strip()
    assert "Traceback" not in err and len(err.splitlines()) == 1, err
    return err


# ------------------------------------------------------------------------------------------- the writer
def test_a_link_at_the_target_is_replaced_never_written_through(tmp_path):
    victim = tmp_path / "bashrc"
    victim.write_text("precious")
    (tmp_path / "out.txt").symlink_to(victim)
    write_text(tmp_path / "out.txt", "new")
    assert victim.read_text() == "precious"
    assert not (tmp_path / "out.txt").is_symlink() and (tmp_path / "out.txt").read_text() == "new"


def test_links_planted_at_the_old_fixed_temporary_names_are_never_followed(tmp_path, capsys):
    """Temporaries are unique and created with O_EXCL | O_NOFOLLOW: links at the names of before stay unused."""
    run = make_run_dir(tmp_path / "run", outputs={"plots": ["x"], "animation": True})
    victim = tmp_path / "bashrc"
    victim.write_text("precious")
    (run / "plots").mkdir()
    for name in ("plots/.fig3_x.png.tmp", ".animation.tmp.gif", ".report.md.tmp"):
        (run / name).symlink_to(victim)
    assert main(["report", str(run)]) == 0, capsys.readouterr().err
    assert victim.read_text() == "precious"
    assert (run / "plots" / "fig3_x.png").read_bytes()[:4] == b"\x89PNG"


def test_no_write_follows_a_link_below_the_folder_it_owns(tmp_path):
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    run = tmp_path / "run"
    run.mkdir()
    (run / "plots").symlink_to(elsewhere)
    with pytest.raises(NotOursError, match="plots is a symbolic link or not a folder"):
        write_text(run / "plots" / "a.png", "x", inside=run)
    (run / "timeseries").write_text("a file where a folder goes")
    with pytest.raises(NotOursError, match="timeseries is a symbolic link or not a folder"):
        write_text(run / "timeseries" / "a.csv", "x", inside=run)
    assert list(elsewhere.iterdir()) == []
    write_text(run / "new" / "deep" / "a.csv", "x", inside=run)     # real folders are created
    assert (run / "new" / "deep" / "a.csv").read_text() == "x"


@pytest.mark.parametrize("exc", [OSError(28, "No space left on device"), KeyboardInterrupt()])
def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path, exc):
    (tmp_path / "a.txt").write_text("old")
    with pytest.raises(type(exc)):
        with atomic_file(tmp_path / "a.txt") as handle:
            handle.write(b"half")
            raise exc
    assert [p.name for p in tmp_path.iterdir()] == ["a.txt"] and (tmp_path / "a.txt").read_text() == "old"


@pytest.mark.parametrize("path, message", [(".", "names no file or folder"), ("/", "names no file or folder"),
                                           ("x/..", "names no file or folder"), ("n" * 300, "300 bytes long"),
                                           ("n" * 240, "240 bytes long")])
def test_names_that_cannot_take_our_temporaries_are_refused(path, message):
    with pytest.raises(PathNameError, match=message):
        check_name(Path(path))


# ---------------------------------------------------------------------------- hashes in the manifest
def _our_run_with_report(base: Path) -> Path:
    with atomic_run_dir(base / "run") as tmp:
        (tmp / "report.md").write_text("# report\n")
        (tmp / "metrics.csv").write_text("controller,rmse\nftsmc,1\n")
    return base / "run"


@pytest.mark.parametrize("name", ["report.md", "metrics.csv"])
def test_an_edit_to_a_listed_file_is_kept_and_its_replacement_refused(tmp_path, use_fmu, capsys, name):
    run = _our_run_with_report(tmp_path)
    entry = manifest_entries(run)[name]
    assert entry[0] == (run / name).stat().st_size and len(entry[1]) == 64, "size and sha256 recorded"
    edited = (run / name).read_text().replace("1", "2").replace("#", "!")   # same size, other bytes
    (run / name).write_text(edited)
    before = snapshot(tmp_path)
    assert main(["run", str(PAPER), "--out", str(run), *SHORT]) == 2
    err = one_line_error(capsys)
    assert f"{name} changed since dualarm wrote it" in err and "your edits are kept" in err, err
    assert snapshot(tmp_path) == before, "nothing touched, no temporary or lock left"
    (run / name).unlink()                                  # a listed file removed: nothing of the user's to keep
    check_replaceable(run)


def test_report_refuses_to_redraw_over_an_edited_report(tmp_path, capsys):
    run = make_run_dir(tmp_path / "run", outputs={"plots": ["x"], "animation": False})
    assert main(["report", str(run)]) == 0
    capsys.readouterr()
    text = (run / "report.md").read_text()
    (run / "report.md").write_text(text.replace("Redrawn", "REDRAWN"))
    assert main(["report", str(run)]) == 2
    assert "report.md changed since dualarm wrote it" in one_line_error(capsys)
    assert "REDRAWN" in (run / "report.md").read_text()


def test_a_redraw_keeps_the_recorded_hash_of_files_it_did_not_write(tmp_path, capsys):
    """An edit to metrics.csv must not become ours by a redraw rewriting the manifest."""
    made = make_run_dir(tmp_path / "made", outputs={"plots": [], "animation": False})
    with atomic_run_dir(tmp_path / "run") as tmp:        # as a simulation writes it: every file listed
        shutil.copytree(made, tmp, dirs_exist_ok=True)
        (tmp / "metrics.csv").write_text("controller\nftsmc\n")
    run = tmp_path / "run"
    assert main(["report", str(run)]) == 0
    (run / "metrics.csv").write_text("CONTROLLER\nFTSMC\n")      # edited after the redraw, same size
    assert main(["report", str(run)]) == 0, "report does not rewrite metrics.csv"
    capsys.readouterr()
    with pytest.raises(OutDirError, match="metrics.csv changed since dualarm wrote it"):
        check_replaceable(run)


def test_a_manifest_of_an_older_version_lists_sizes_and_is_still_ours(tmp_path):
    run = write_own_run(tmp_path / "run")
    manifest = json.loads((run / MANIFEST).read_text())
    manifest["files"] = {name: entry["size"] for name, entry in manifest["files"].items()}
    (run / MANIFEST).write_text(json.dumps(manifest))
    assert manifest_entries(run)["metrics.json"] == (3, None)
    write_own_run(run, "new")
    assert (run / "metrics.json").read_text() == "new"


def test_a_temporary_left_by_a_killed_writer_is_ours_but_a_link_by_its_name_is_not(tmp_path):
    run = write_own_run(tmp_path / "run")
    (run / "timeseries" / ".a.csv.tmp-0123456789ab").write_text("half")    # SIGKILL during a write
    check_replaceable(run)
    (tmp_path / "victim").write_text("precious")
    (run / "timeseries" / ".b.csv.tmp-0123456789ab").symlink_to(tmp_path / "victim")
    with pytest.raises(OutDirError, match="did not write"):
        check_replaceable(run)


def test_an_empty_folder_of_the_users_inside_a_run_folder_is_not_ours(tmp_path):
    run = write_own_run(tmp_path / "run")
    (run / "my_thesis").mkdir()
    with pytest.raises(OutDirError, match="holds files dualarm did not write \\(my_thesis\\)"):
        check_replaceable(run)


# ------------------------------------------------------------------------------------- the swap race
def _swap_with(monkeypatch, users: Path, ours_moved_to: Path) -> None:
    """Between the last check and the rename aside, a process puts the user's folder in place of ours."""
    def swap(out_dir: Path) -> None:
        os.rename(out_dir, ours_moved_to)
        os.rename(users, out_dir)
    monkeypatch.setattr(dualarm.results, "_before_rename_aside", swap)


def test_a_folder_swapped_in_before_the_replacement_is_put_back_and_the_run_refused(tmp_path, monkeypatch):
    run = write_own_run(tmp_path / "run")
    users = tmp_path / "users"
    users.mkdir()
    (users / "thesis.tex").write_text("precious")
    _swap_with(monkeypatch, users, tmp_path / "ours")
    with pytest.raises(OutDirError, match="changed while dualarm was replacing it"):
        with atomic_run_dir(run) as tmp:
            (tmp / "metrics.json").write_text("new")
    assert (run / "thesis.tex").read_text() == "precious", "the user's folder put back"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ours", "run"], "no temporary, aside folder or lock"


def test_a_folder_swapped_in_before_a_batch_clears_a_run_is_put_back(tmp_path, monkeypatch):
    run = write_own_run(tmp_path / "runs" / "0123456789abcdef")
    users = tmp_path / "users"
    users.mkdir()
    (users / "notes.txt").write_text("precious")
    _swap_with(monkeypatch, users, tmp_path / "ours")
    with pytest.raises(OutDirError, match="changed while dualarm was replacing it"):
        remove_run_dir(run, also={"batch.json"})
    assert (run / "notes.txt").read_text() == "precious"


def test_a_users_folder_left_aside_by_a_killed_writer_is_not_removed_as_a_leftover(tmp_path):
    aside = tmp_path / ".run.old-0123456789ab"       # killed between moving a swapped-in folder aside and back
    aside.mkdir()
    (aside / "thesis.tex").write_text("precious")
    ours = write_own_run(tmp_path / ".run.old-ba9876543210")   # one of ours: a leftover, removed
    write_own_run(tmp_path / "run")
    assert (aside / "thesis.tex").read_text() == "precious" and not ours.exists()


def test_a_lock_name_taken_by_a_users_file_or_link_is_refused_and_kept(tmp_path, use_fmu, capsys):
    victim = tmp_path / "bashrc"
    victim.write_text("precious")
    for planted in ("link", "file"):
        lock = tmp_path / ".out.lock"
        lock.symlink_to(victim) if planted == "link" else lock.write_text("my notes")
        assert main(["run", str(PAPER), "--out", str(tmp_path / "out"), *SHORT]) == 2
        assert str(lock) in one_line_error(capsys)
        assert victim.read_text() == "precious" and os.path.lexists(lock) and not (tmp_path / "out").exists()
        lock.unlink()


_SWAPPER = """
import contextlib, os, sys
run, users, spare, stop = sys.argv[1:]
print("started", flush=True)
while not os.path.exists(stop):
    try:
        os.rename(run, spare); os.rename(users, run); os.rename(spare, users)
    except OSError:
        for a, b in ((spare, run), (spare, users)):   # put a half-done exchange right
            with contextlib.suppress(OSError):
                os.rename(a, b)
"""


def test_a_process_swapping_folders_while_runs_are_replaced_never_gets_the_users_folder_deleted(tmp_path):
    """The race of the issue, for real: another process exchanges the run folder and the user's folder in a
    loop while 40 replacements run (main's logic lost the user's folder in about 1 trial of 10 like this one;
    the hook test above is the deterministic case). The user's file survives, wherever it ends up."""
    run, users, spare, stop = tmp_path / "run", tmp_path / "users", tmp_path / "spare", tmp_path / "stop"
    write_own_run(run)
    users.mkdir()
    (users / "thesis.tex").write_text("precious")
    swapper = subprocess.Popen([sys.executable, "-c", _SWAPPER, str(run), str(users), str(spare), str(stop)],
                               stdout=subprocess.PIPE, text=True)
    try:
        assert swapper.stdout.readline().strip() == "started"
        for _ in range(40):
            with contextlib.suppress(OutDirError, OSError):
                write_own_run(run, "new")
    finally:
        stop.write_text("")
        swapper.communicate(timeout=30)
    found = list(tmp_path.rglob("thesis.tex"))
    assert len(found) == 1 and found[0].read_text() == "precious", found


# ----------------------------------------------------------------------------------- batch run folders
@pytest.fixture
def fake_batch(monkeypatch, fake_fmu, tmp_path):
    """``dualarm batch`` on the fake session (no simulation); returns (sweep file, out folder)."""
    monkeypatch.setattr(dualarm.batch.executors, "FMUSession", FakeSession)
    monkeypatch.setattr(dualarm_fmu.build, "build_fmu", lambda *args, **kwargs: fake_fmu)
    monkeypatch.setattr(dualarm_fmu.build, "built_source_sha256", lambda path: FMU_SHA)
    path = tmp_path / "sweep.yaml"
    path.write_text(yaml.safe_dump(dict(BASE, sweep={"grid": {"disturbance.scale": [0.0, 1.0]}})))
    return path, tmp_path / "b"


def _ids(sweep: Path) -> list[str]:
    return plan_ids(expand_raw(yaml.safe_load(sweep.read_text()), sweep), FMU_SHA)


def _batch(sweep: Path, out: Path, *more: str) -> list[str]:
    return ["batch", str(sweep), "--out", str(out), "--jobs", "1", "--json", *more]


@pytest.mark.parametrize("how", ["force", "damaged"])
def test_a_users_file_in_a_run_folder_refuses_that_run_only(fake_batch, capsys, how):
    sweep, out = fake_batch
    assert main(_batch(sweep, out)) == 0
    first, second = _ids(sweep)
    run = RunStore(out).run_dir(first)
    (run / "notes.txt").write_text("precious")
    if how == "damaged":
        (run / "versions.json").unlink()        # damaged: a resume runs it again, and must not delete notes.txt
    capsys.readouterr()
    assert main(_batch(sweep, out, *(["--force"] if how == "force" else []))) == 1
    captured = capsys.readouterr()
    assert f"run {first} refused, not run: " in captured.err and "notes.txt" in captured.err, captured.err
    counts = json.loads(captured.out.strip().splitlines()[-1])
    assert (counts["refused"], counts["failed"]) == (1, 1)
    assert (run / "notes.txt").read_text() == "precious"
    if how == "force":
        assert counts["ran"] == 1, "the other run went on"
        assert json.loads((RunStore(out).run_dir(second) / "batch.json").read_text())["status"] == "ok"


def test_runs_a_link_is_refused_before_anything_is_written(fake_batch, capsys):
    sweep, out = fake_batch
    assert main(_batch(sweep, out)) == 0
    users = out.parent / "users"
    users.mkdir()
    shutil.rmtree(out / "runs")
    (out / "runs").symlink_to(users)
    capsys.readouterr()
    assert main(_batch(sweep, out)) == 2
    assert "runs is a symbolic link or not a folder" in one_line_error(capsys)
    assert list(users.iterdir()) == []


def test_a_users_entry_in_runs_is_refused(fake_batch, capsys):
    sweep, out = fake_batch
    assert main(_batch(sweep, out)) == 0
    (out / "runs" / "my_data.csv").write_text("1,2")
    capsys.readouterr()
    assert main(_batch(sweep, out)) == 2
    assert "holds entries a batch did not write (my_data.csv)" in one_line_error(capsys)


def test_plots_a_link_is_refused_and_the_users_png_kept(fake_batch, capsys):
    sweep, out = fake_batch
    assert main(_batch(sweep, out)) == 0
    users = out.parent / "figures"
    shutil.copytree(out / "plots", users)
    for png in users.iterdir():
        png.write_bytes(b"the user's figure")
    shutil.rmtree(out / "plots")
    (out / "plots").symlink_to(users)
    capsys.readouterr()
    assert main(_batch(sweep, out, "--force")) == 2
    assert "plots is a symbolic link or not a folder" in one_line_error(capsys)
    assert {p.read_bytes() for p in users.iterdir()} == {b"the user's figure"}


@pytest.mark.parametrize("change, message", [
    (lambda out: (out / "plots" / "mine.png").write_bytes(b"my figure"), "holds files a batch did not write"),
    (lambda out: (out / "summary.md").write_text((out / "summary.md").read_text().replace("|", "!")),
     "summary.md changed since dualarm wrote it"),
    (lambda out: (out / "cells.csv").write_text((out / "cells.csv").read_text().replace(",", ";")),
     "cells.csv changed since dualarm wrote it"),
])
def test_the_summary_is_not_written_over_a_users_file_or_edit(fake_batch, capsys, change, message):
    sweep, out = fake_batch
    assert main(_batch(sweep, out)) == 0
    listed = manifest_entries(out)
    assert {"summary.csv", "cells.csv", "summary.md"} <= set(listed) and any(n.startswith("plots/") for n in listed)
    change(out)
    before = snapshot(out)
    capsys.readouterr()
    assert main(_batch(sweep, out)) == 2
    assert message in one_line_error(capsys)
    assert snapshot(out) == before


def test_a_users_file_put_in_a_dask_run_folder_is_kept_when_its_archive_arrives(tmp_path):
    store = RunStore(tmp_path / "b")
    rid = "0123456789abcdef"
    store.run_dir(rid).mkdir(parents=True)
    (store.run_dir(rid) / "notes.txt").write_text("precious")
    sent = write_own_run(tmp_path / "worker" / rid)
    with pytest.raises(OutDirError, match="not a run folder written by dualarm"):
        store.unpack(rid, pack_dir(sent))
    assert (store.run_dir(rid) / "notes.txt").read_text() == "precious"
    assert sorted(p.name for p in store.runs.iterdir()) == [rid], "staging folder removed"


def test_run_batch_refuses_a_run_whose_folder_is_not_ours_and_counts_it(tmp_path, fake_fmu):
    runs = expand_raw(dict(BASE, sweep={"grid": {"disturbance.scale": [0.0, 1.0]}}), Path("fake.yaml"))
    ids = plan_ids(runs, FMU_SHA)
    store = RunStore(tmp_path / "b")
    store.run_dir(ids[0]).mkdir(parents=True)
    (store.run_dir(ids[0]) / "mine.txt").write_text("mine")
    result = run_batch(runs, tmp_path / "b", ProcessExecutor(FakeSession, fake_fmu, jobs=1), FMU_SHA)
    assert (result.ran, result.refused, result.failed) == (1, 1, 1)
    assert "1 refused" in result.line()


# --------------------------------------------------------------------------------------- build-fmu --out
def test_build_fmu_out_keeps_anything_that_is_not_an_fmu_of_ours(tmp_path, capsys):
    thesis = tmp_path / "thesis.pdf"
    thesis.write_bytes(b"%PDF my thesis")
    (tmp_path / "link.fmu").symlink_to(thesis)
    (tmp_path / "folder").mkdir()
    before = snapshot(tmp_path)
    for out, message in ((thesis, "is not an FMU built by dualarm"), (tmp_path / "link.fmu", "is a symbolic link"),
                         (tmp_path / "folder", "is a folder"), (Path("/"), "names no file or folder"),
                         (tmp_path / "x" / "..", "names no file or folder")):
        assert main(["build-fmu", "--out", str(out)]) == 2, out
        assert message in one_line_error(capsys)
    assert snapshot(tmp_path) == before, "nothing replaced, no lock file left"


def test_build_fmu_out_replaces_an_fmu_of_ours_and_removes_its_lock(tmp_path, fmu_path, capsys):
    out = tmp_path / "DualArmPlant.fmu"
    shutil.copyfile(fmu_path, out)
    assert main(["build-fmu", "--out", str(out)]) == 0
    assert "up to date" in capsys.readouterr().out
    assert [p.name for p in tmp_path.iterdir()] == ["DualArmPlant.fmu"], "the lock file removed"


# ------------------------------------------------------------------------------- environment failures
@pytest.fixture
def mount(tmp_path):
    """Mount a tmpfs with the given options at a new folder (root only; skipped otherwise); unmounted after."""
    points = []

    def make(options: str) -> Path:
        point = tmp_path / f"mnt{len(points)}"
        point.mkdir()
        if os.geteuid() != 0 or shutil.which("mount") is None:
            pytest.skip("a real full or read-only file system needs a tmpfs mount, which needs root")
        done = subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(point)],
                              capture_output=True, text=True)
        if done.returncode != 0:
            pytest.skip(f"mount -t tmpfs is not permitted here: {done.stderr.strip()}")
        points.append(point)
        return point

    yield make
    for point in points:
        subprocess.run(["umount", "-l", str(point)], check=False)


@pytest.mark.parametrize("options, message", [("size=16k", "No space left on device"),
                                              ("size=10m,nr_inodes=5", "No space left on device"),
                                              ("size=1m,ro", "Read-only file system")])
def test_run_onto_a_full_or_read_only_disk_exits_2_and_leaves_nothing(mount, use_fmu, capsys, options, message):
    disk = mount(options)
    assert main(["run", str(PAPER), "--out", str(disk / "out"), *SHORT]) == 2
    assert message in one_line_error(capsys)
    assert list(disk.iterdir()) == [], "no temporary folder, file or lock left"


def test_a_full_disk_under_a_batch_exits_2_and_leaves_no_temporary(mount, fake_batch, capsys):
    sweep, _ = fake_batch
    disk = mount("size=24k")
    code = main(_batch(sweep, disk / "b"))
    assert code == 2, capsys.readouterr()
    assert "No space left on device" in capsys.readouterr().err
    leftovers = [p.name for p in disk.rglob("*") if ".tmp-" in p.name or ".old-" in p.name or p.name.endswith(".lock")]
    assert leftovers == []


def _cache_on_a_read_only_disk(base: Path, mount) -> Path:
    return mount("size=1m,ro") / "cache"


def _cache_a_file(base: Path, mount) -> Path:
    (base / "cache").write_text("a file")
    return base / "cache"


def _cache_with_a_file_for_its_fmu_folder(base: Path, mount) -> Path:
    (base / "cache").mkdir()
    (base / "cache" / "fmu").write_text("a file")
    return base / "cache"


@pytest.mark.parametrize("make_cache, message", [(_cache_on_a_read_only_disk, "Read-only file system"),
                                                 (_cache_a_file, "Not a directory"),
                                                 (_cache_with_a_file_for_its_fmu_folder, "File exists")])
def test_an_unusable_cache_folder_exits_2_naming_dualarm_cache_dir(tmp_path, mount, monkeypatch, capsys,
                                                                  make_cache, message):
    cache = make_cache(tmp_path, mount)
    monkeypatch.setenv("DUALARM_CACHE_DIR", str(cache))
    assert main(["build-fmu"]) == 2
    err = one_line_error(capsys)
    assert message in err and "set DUALARM_CACHE_DIR to a writable folder" in err, err


def test_a_permission_error_exits_2_with_one_line(tmp_path, use_fmu, monkeypatch, capsys):
    """As root no mode bit refuses: the same error raised at the same call (the lock file's open)."""
    real_open = os.open

    def refusing_open(path, *args, **kwargs):
        if str(path).endswith(".lock"):
            raise PermissionError(13, "Permission denied", str(path))
        return real_open(path, *args, **kwargs)
    monkeypatch.setattr(dualarm.files.os, "open", refusing_open)
    assert main(["run", str(PAPER), "--out", str(tmp_path / "out"), *SHORT]) == 2
    assert "Permission denied" in one_line_error(capsys)
    assert list(tmp_path.iterdir()) == []


def test_a_cache_too_full_for_the_compiler_exits_2_with_one_line(mount, monkeypatch, capsys):
    """The build's copy or the linker runs out of space (which one depends on the compiler's sizes)."""
    if shutil.which(os.environ.get("CC", "cc")) is None:
        pytest.skip("no C compiler: the native build is not attempted")
    cache = mount("size=200k")
    monkeypatch.setenv("DUALARM_CACHE_DIR", str(cache))
    assert main(["build-fmu", "--backend", "native"]) == 2
    assert "No space left on device" in one_line_error(capsys)
    assert [p for p in cache.rglob("*") if not p.is_dir()] == [], "no temporary file or lock left"


def test_a_read_only_cache_holding_a_current_fmu_serves_it(mount, fmu_path, monkeypatch, capsys):
    from dualarm_fmu.build import default_path
    cache = mount("size=4m")
    monkeypatch.setenv("DUALARM_CACHE_DIR", str(cache))
    default_path("native").parent.mkdir(parents=True)
    shutil.copyfile(fmu_path, default_path("native"))
    subprocess.run(["mount", "-o", "remount,ro", str(cache)], check=True)
    assert main(["build-fmu", "--backend", "native"]) == 0, capsys.readouterr().err
    assert "up to date" in capsys.readouterr().out


@pytest.mark.parametrize("out", [".", "/", "x/..", "n" * 300])
def test_paths_naming_no_folder_of_their_own_exit_2_creating_nothing(tmp_path, use_fmu, monkeypatch, capsys, out):
    monkeypatch.chdir(tmp_path)
    for command in (["run", str(PAPER), "--out", out, *SHORT], ["build-fmu", "--out", out]):
        assert main(command) == 2, command
        err = one_line_error(capsys)
        assert ("300 bytes long" if len(out) == 300 else "names no file or folder") in err, err
    assert list(tmp_path.iterdir()) == [], "x not created"


def test_report_dot_redraws_the_folder_it_is_run_in(tmp_path, monkeypatch, capsys):
    run = make_run_dir(tmp_path / "run", outputs={"plots": [], "animation": False})
    monkeypatch.chdir(run)
    assert main(["report", ".", "--quiet"]) == 0, capsys.readouterr().err
    assert (run / "report.md").is_file() and manifest_entries(run) is not None
    assert main(["report", "/"]) == 2
    assert "names no file or folder" in one_line_error(capsys)


# ------------------------------------------------------------------------------------------ baseline: null
def test_baseline_null_runs_and_reports_no_improvement(tmp_path, use_fmu, capsys):
    out = tmp_path / "run"
    overrides = [*SHORT, "--set", "baseline=null", "--set", "paper=null", "--set", "metrics.window=[0.0, null]"]
    assert main(["validate", str(PAPER), "--set", "baseline=null"]) == 0
    assert main(["run", str(PAPER), "--out", str(out), *overrides]) == 0, capsys.readouterr().err
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["baseline"] is None and all(v is None for v in metrics["improvement_pct"].values())
    report = (out / "report.md").read_text()
    assert "No baseline (config `baseline: null`)" in report and "improvement x, y, theta" not in report
    assert "improvement" not in report.split("### RMSE")[1].split("\n\n")[1], "no improvement column"
    assert main(["report", str(out)]) == 0
