"""Issue 12, the reading side: every file read back is bounded, the cache verifies what it loads, and the
smaller cases (batch --json, a second batch, merge keys, control characters, another version's folder).

Every hostile input is made here from small pieces: alias bombs, deep nesting, flat lists of a megabyte,
zip bombs (zeros that deflate a thousandfold), truncated and overwritten libraries, FMUs with a changed
GUID or an absolute member name. No assert is on time.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

import pytest
import yaml
from run_dir_factory import make_run_dir
from test_batch_safety import fake_cli  # noqa: F401 - the fixture
from test_config_hostile import CONTROLLERS, bounded_run

import dualarm.batch.executors
import dualarm.batch.sweep
import dualarm_fmu.build
from dualarm.cli import main
from dualarm.config import ConfigError, load_experiment, load_raw
from dualarm.config.loading import MAX_DEPTH, MAX_NODES, Bounds, FileProblem, _BoundedLoader, load_record
from dualarm.experiment import versions
from dualarm.fmi import PlantFMU
from dualarm.results import run_dir_lock
from dualarm_fmu import archive, native_build
from dualarm_fmu.build import (BUILD_INFO, FMUDamaged, build_fmu, default_path, fmu_problem, fmu_sha256,
                               load_fmu)

LIBRARY = "binaries/linux64/DualArmPlant.so"
pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the native FMU of these tests is linux64")


# ------------------------------------------------------------------------------------------ YAML and JSON
def _flat_list(items: int = 499_000) -> str:
    return "[" + ",".join(["1"] * items) + "]"


def test_a_flat_megabyte_list_is_refused_before_anything_is_composed(tmp_path, monkeypatch):
    composed = []
    compose = _BoundedLoader.get_single_node

    def spy(loader):
        composed.append(loader)
        return compose(loader)
    monkeypatch.setattr(_BoundedLoader, "get_single_node", spy)
    path = tmp_path / "flat.yaml"
    path.write_text("name: t\n" + CONTROLLERS + "description: " + _flat_list() + "\n")
    assert 990_000 < path.stat().st_size <= 1_000_000
    small = tmp_path / "small.yaml"
    small.write_text("name: t\n" + CONTROLLERS)
    for file, sets, files_composed in ((path, [], 0), (small, ["description=" + _flat_list()], 1)):
        composed.clear()
        with pytest.raises(ConfigError) as info:
            load_experiment(file, sets)
        assert len(composed) == files_composed, "the list is refused before it is composed (the small file is)"
        [error] = info.value.errors
        assert f"a document of more than {MAX_NODES} YAML nodes" in error, error[:600]
        assert error.startswith(f"{file}") and ("line 3" in error or "--set description=[1,1," in error), error[:600]
        assert len(error) < 700, "the message shows a prefix of the value, not the megabyte"


def test_merge_keys_are_supported_and_counted(tmp_path, capsys):
    path = tmp_path / "merge.yaml"
    path.write_text("name: t\nbase: &b {type: ftsmc, K2: [1, 1, 1, 1, 1, 1]}\ncontrollers:\n"
                    "  - {name: f, <<: *b, K2: [2, 2, 2, 2, 2, 2]}\n")
    raw = load_raw(path)
    assert raw["controllers"] == [{"name": "f", "type": "ftsmc", "K2": [2] * 6}], "the key written beside wins"
    assert "could not determine a constructor" not in capsys.readouterr().err
    bomb = tmp_path / "merge_bomb.yaml"      # merged aliases count as what they stand for
    small = "name: t\n" + CONTROLLERS + "x: " + _bomb(levels=4) + "\n"          # 12 345 nodes: loads
    bomb.write_text(small)
    load_raw(bomb)
    bomb.write_text(small + "".join(f"y{i}: {{<<: {{k: *a3}}}}\n" for i in range(9)))   # 9 x 11 111 more
    with pytest.raises(ConfigError, match=f"a document of more than {MAX_NODES} YAML nodes"):
        load_raw(bomb)


@pytest.mark.parametrize("text, expected", [
    ("[" * 2000 + "]" * 2000, f"(file): expected valid JSON, got nesting deeper than {MAX_DEPTH} levels"),
    ("[" * 60 + "]" * 60, f"(file): expected valid JSON, got nesting deeper than {MAX_DEPTH} levels"),
    ("[" + ",".join(["0"] * 1001) + "]", "(file): expected valid JSON, got more than 1000 JSON values"),
    ('{"a": 1,\n "b": }', "line 2: expected valid JSON, got Expecting value"),
    ('{"a": 1' + "0" * 5000 + "}", "(file): expected valid JSON, got a value Python can hold"),
    (" " * 5000, "(file): expected a file of at most 4096 bytes (the limit), got more"),
])
def test_records_are_read_within_bounds(tmp_path, text, expected):
    path = tmp_path / "metrics.json"
    path.write_text(text)
    with pytest.raises(FileProblem) as info:
        load_record(path, Bounds(max_bytes=4096 if text.isspace() else 100_000, max_nodes=1000))
    assert str(info.value).startswith(f"{path}: {expected}"), str(info.value)[:300]
    with pytest.raises(FileProblem) as info:
        load_record(tmp_path / "absent.json")
    assert info.value.missing


def _bomb(levels: int = 9) -> str:
    """A flow list defining nested anchors inline: 10**levels strings from well under a kilobyte."""
    items = ["&a0 [" + ", ".join(["lol"] * 10) + "]"]
    items += [f"&a{i} [" + ", ".join([f"*a{i - 1}"] * 10) + "]" for i in range(1, levels)]
    return "[" + ", ".join(items) + "]"


def test_report_on_a_received_folder_with_an_alias_bomb_in_a_controller_exits_2(tmp_path):
    run = make_run_dir(tmp_path / "run", duration=0.1, ablations=False, outputs={"plots": [], "animation": False})
    config = yaml.safe_load((run / "config.yaml").read_text())
    config["controllers"][0]["K2"] = "BOMB"
    text = yaml.safe_dump(config, sort_keys=False).replace("BOMB", _bomb())
    assert len(_bomb()) < 1024
    (run / "config.yaml").write_text(text)
    line = next(i for i, s in enumerate(text.splitlines(), 1) if "&a0" in s)
    result = bounded_run("report", str(run))
    assert result.returncode == 2 and "Traceback" not in result.stderr, result.stderr[-2000:]
    assert f"{run / 'config.yaml'}: line {line}: expected valid YAML, got a document of more than" in result.stderr
    assert not (run / "report.md").exists()


@pytest.mark.parametrize("name, content", [
    ("metrics.json", '{"baseline": ' + "[" * 100_000 + "]" * 100_000 + "}"),
    ("config.yaml", "name: deep\ndescription: " + "[" * 5000 + "]" * 5000 + "\n"),
    ("versions.json", "[" * 3000 + "]" * 3000),
])
def test_report_on_deeply_nested_files_exits_2_without_recursion_error(tmp_path, capsys, name, content):
    run = make_run_dir(tmp_path / "run", duration=0.1, ablations=False, outputs={"plots": [], "animation": False})
    (run / name).write_text(content)
    assert main(["report", str(run)]) == 2
    err = capsys.readouterr().err
    assert f"{run / name}: " in err and f"nesting deeper than {MAX_DEPTH} levels" in err, err[:2000]
    assert "RecursionError" not in err and len(err) < 1000


# ------------------------------------------------------------------------------------------ the FMU archive
def rezip(src: Path, dst: Path, replace: dict[str, bytes] | None = None, add: dict[str, bytes] | None = None,
          rehash: bool = False) -> Path:
    """A copy of the FMU ``src`` with members replaced or added (valid CRCs, as a tool rezipping it would
    write); with ``rehash`` the build record's member hashes are updated to match."""
    replace, add = dict(replace or {}), dict(add or {})
    with zipfile.ZipFile(src) as z:
        members = {item.filename: z.read(item) for item in z.infolist()}
    members.update(replace)
    members.update(add)
    if rehash:
        info = json.loads(members[BUILD_INFO])
        info["members"] = {n: hashlib.sha256(b).hexdigest() for n, b in members.items() if n != BUILD_INFO}
        members[BUILD_INFO] = json.dumps(info).encode()
    with zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as z:
        for name, data in members.items():
            z.writestr(name, data)
    return dst


def _with_guid(fmu: Path, dst: Path, rehash: bool = False) -> Path:
    with zipfile.ZipFile(fmu) as z:
        xml = z.read("modelDescription.xml").decode()
    guid = xml.split('guid="', 1)[1].split('"', 1)[0]
    return rezip(fmu, dst, {"modelDescription.xml": xml.replace(guid, "{00000000-0000-0000-0000-000000000000}")
                            .encode()}, rehash=rehash)


@pytest.fixture
def private_tmp(tmp_path, monkeypatch) -> Path:
    """TMPDIR for this process only: what PlantFMU extracts goes there, and must be gone after a failure."""
    folder = tmp_path / "tmpdir"
    folder.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(folder))
    return folder


def _bombs(fmu_path: Path, tmp_path: Path) -> dict[str, tuple[Path, str]]:
    """name -> (a damaged copy of the FMU, what fmu_problem must say)."""
    record = json.loads(zipfile.ZipFile(fmu_path).read(BUILD_INFO))
    padded = json.dumps({**record, "pad": " " * 200_000}).encode()     # 200 KB of record, deflated to 1 KB
    return {
        "zeros": (rezip(fmu_path, tmp_path / "zeros.fmu", add={"resources/zeros.bin": bytes(3 * 2**20)}),
                  "member 'resources/zeros.bin' decompresses"),
        "record": (rezip(fmu_path, tmp_path / "record.fmu", {BUILD_INFO: padded}), f"no build record {BUILD_INFO}"),
        "record_bomb": (rezip(fmu_path, tmp_path / "record_bomb.fmu", {BUILD_INFO: padded + bytes(2 * 2**20)}),
                        f"member '{BUILD_INFO}' decompresses"),
        "absolute": (rezip(fmu_path, tmp_path / "absolute.fmu", add={"/tmp/dualarm-planted": b"x"}),
                     "member '/tmp/dualarm-planted' is not a relative path inside the archive"),
        "climbing": (rezip(fmu_path, tmp_path / "climbing.fmu", add={"resources/../../x": b"x"}),
                     "member 'resources/../../x' is not a relative path inside the archive"),
        "guid": (_with_guid(fmu_path, tmp_path / "guid.fmu"), "member modelDescription.xml differs from the one built"),
        "library": (rezip(fmu_path, tmp_path / "library.fmu",
                          {LIBRARY: zipfile.ZipFile(fmu_path).read(LIBRARY)[:-4096] + bytes(4096)}),
                    f"member {LIBRARY} differs from the one built"),
        "unlisted": (rezip(fmu_path, tmp_path / "unlisted.fmu", add={"resources/extra.txt": b"x"}),
                     "members the build record does not list: ['resources/extra.txt']"),
    }


def test_damaged_fmus_are_found_refused_at_load_and_rebuilt_leaving_no_temp_folder(fmu_path, tmp_path,
                                                                                     private_tmp, monkeypatch):
    monkeypatch.setenv("DUALARM_CACHE_DIR", str(tmp_path / "cache"))
    cached = default_path("native")
    cached.parent.mkdir(parents=True)
    assert fmu_problem(fmu_path) is None
    for name, (path, expected) in _bombs(fmu_path, tmp_path).items():
        assert expected in (fmu_problem(path) or ""), (name, fmu_problem(path))
        with pytest.raises(FMUDamaged, match="^" + str(path)):
            PlantFMU(path)
        assert not any(private_tmp.iterdir()), f"{name}: a temporary folder was left"
        shutil.copyfile(path, cached)                   # the same damage in the cache: rebuilt by the next build
        assert build_fmu(backend="native") == cached
        assert fmu_problem(cached) is None and fmu_sha256(cached) == fmu_sha256(fmu_path), f"{name}: rebuilt"
    assert not Path("/tmp/dualarm-planted").exists()


def test_member_and_total_sizes_are_bounded(fmu_path, tmp_path, monkeypatch):
    noise = os.urandom(300_000)                          # incompressible: no ratio to catch it
    big = rezip(fmu_path, tmp_path / "big.fmu", add={"resources/noise.bin": noise})
    assert "resources/noise.bin" in fmu_problem(big), "listed nowhere, so refused anyway"
    monkeypatch.setattr(archive, "MAX_MEMBER_BYTES", 200_000)
    assert "member 'resources/noise.bin' decompresses to 300000 bytes, at most 200000 expected" in fmu_problem(big)
    monkeypatch.setattr(archive, "MAX_MEMBER_BYTES", 10**9)
    monkeypatch.setattr(archive, "MAX_TOTAL_BYTES", 250_000)
    assert "members decompress to more than 250000 bytes together" in fmu_problem(big)


def test_a_failed_instantiation_removes_the_extracted_folder(fmu_path, tmp_path, private_tmp):
    # a changed GUID whose record was updated to match: the checks pass, the FMU refuses to instantiate
    path = _with_guid(fmu_path, tmp_path / "consistent.fmu", rehash=True)
    assert fmu_problem(path) is None
    with pytest.raises(Exception) as info:
        PlantFMU(path)
    assert not isinstance(info.value, FMUDamaged), "it passed the archive checks"
    assert not any(private_tmp.iterdir())


def test_a_cached_fmu_with_a_changed_guid_is_rebuilt_by_the_next_build(fmu_path, tmp_path, monkeypatch):
    monkeypatch.setenv("DUALARM_CACHE_DIR", str(tmp_path / "cache"))
    cached = default_path("native")
    cached.parent.mkdir(parents=True)
    _with_guid(fmu_path, cached)
    assert build_fmu(backend="native") == cached
    assert fmu_problem(cached) is None and fmu_sha256(cached) == fmu_sha256(fmu_path)
    assert sorted(p.name for p in cached.parent.iterdir() if not p.name.endswith(".lock")) == [cached.name]


def test_versions_name_the_fmu_that_was_loaded_not_the_file_there_now(fmu_path, tmp_path):
    path = tmp_path / "DualArmPlant.fmu"
    path.write_bytes(fmu_path.read_bytes())
    loaded = fmu_sha256(path)
    with PlantFMU(path) as fmu:
        path.write_bytes(b"another checkout's FMU")      # rebuilt by someone else while this run goes on
        fmu.initialize()
        record = versions(fmu)
    assert record["fmu_sha256"] == loaded == load_fmu(fmu_path).sha256
    assert record["fmu_source_sha256"] == load_fmu(fmu_path).info["source_sha256"]


# ------------------------------------------------------------------------------------------ the native library
def test_a_damaged_native_library_is_rebuilt_before_it_is_loaded(tmp_path, monkeypatch):
    monkeypatch.setenv("DUALARM_CACHE_DIR", str(tmp_path / "cache"))
    path, digest = native_build.model_library()
    record = path.with_name(path.name + ".sha256")
    assert record.read_text().strip() == digest == native_build.file_sha256(path)
    good = path.read_bytes()
    damages = {"truncated": good[: len(good) // 3], "overwritten": good[:4096] + bytes(8192) + good[4096 + 8192:]}
    for name, data in damages.items():
        path.write_bytes(data)
        assert native_build.recorded_sha256(path, record) is None, name
        assert native_build.model_library() == (path, digest), f"{name}: rebuilt, the same bytes"
        assert path.read_bytes() == good
    record.unlink()
    assert native_build.model_library() == (path, digest) and record.is_file(), "no record: rebuilt"
    # a process that loads a truncated library: rebuilt first, never SIGBUS
    path.write_bytes(good[: len(good) // 2])
    code = ("from dualarm.native_model import NativePlant, loaded_library_sha256\n"
            "NativePlant()\nprint(loaded_library_sha256())\n")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300,
                            env={**os.environ, "DUALARM_CACHE_DIR": str(tmp_path / "cache")})
    assert result.returncode == 0, (result.returncode, result.stderr[-2000:])
    assert result.stdout.strip() == digest and path.read_bytes() == good
    leftovers = [p.name for p in path.parent.iterdir() if p.name not in (path.name, record.name)]
    assert leftovers == [], "no temporary folder left"


# ------------------------------------------------------------------------------------------ smaller
def test_batch_json_prints_json_only_on_stdout(tmp_path, fake_cli, capsys):  # noqa: F811
    assert main(["batch", str(fake_cli([0.0, 13.0])), "--out", str(tmp_path / "out"), "--json"]) == 0
    captured = capsys.readouterr()
    lines = captured.out.strip().splitlines()
    assert len(lines) == 1 and json.loads(lines[0])["oscillating"] == 1, captured.out
    assert " oscillating: " in captured.err, "the run's message goes to stderr"


def test_a_second_batch_is_refused_before_any_slow_work(tmp_path, fake_cli, capsys, monkeypatch):  # noqa: F811
    def slow(*_args, **_kwargs):
        raise AssertionError("slow work started before the lock was taken")
    path = fake_cli([0.0])
    for module, name in ((dualarm.batch.sweep, "expand_files"), (dualarm_fmu.build, "build_fmu"),
                         (dualarm.batch.executors, "start_fork_server")):
        monkeypatch.setattr(module, name, slow)
    out = tmp_path / "out"
    with run_dir_lock(out):
        assert main(["batch", str(path), "--out", str(out)]) == 2
    assert f"another dualarm process is writing {out}" in capsys.readouterr().err
    assert not out.exists() and not (tmp_path / ".out.lock").exists(), "nothing written, the lock file removed"


def _run_for_report(tmp_path: Path) -> Path:
    return make_run_dir(tmp_path / "run", duration=0.1, ablations=False, outputs={"plots": [], "animation": False})


def test_control_characters_of_the_config_are_escaped_in_the_report(tmp_path, capsys):
    run = _run_for_report(tmp_path)
    config = yaml.safe_load((run / "config.yaml").read_text())
    config["description"] = "clear\x1b[2J bell\x07 reversed\u202e end"
    (run / "config.yaml").write_text(yaml.safe_dump(config, sort_keys=False))
    assert main(["report", str(run)]) == 0, capsys.readouterr().err
    text = (run / "report.md").read_text()
    assert "clear\\x1b[2J bell\\x07 reversed\\u202e end" in text
    assert not any(c in text for c in "\x1b\x07\u202e\r")


def test_a_report_notes_a_folder_written_by_another_version(tmp_path, capsys):
    run = _run_for_report(tmp_path)
    assert main(["report", str(run)]) == 0
    assert "Note: this folder was written by" not in (run / "report.md").read_text(), "the same version: no note"
    record = json.loads((run / "versions.json").read_text())
    (run / "versions.json").write_text(json.dumps({**record, "dualarm": "0.0.7"}))
    assert main(["report", str(run)]) == 0, capsys.readouterr().err
    assert "Note: this folder was written by dualarm 0.0.7; this report is drawn by dualarm" in \
        (run / "report.md").read_text()
