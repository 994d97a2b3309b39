"""Hostile experiment files: refused with exit 2, file and line, in bounded time and memory.

Every hostile file is generated here. The cases that hung or grew past gigabytes before run in a
subprocess under an address-space limit and a generous timeout, so a regression fails (MemoryError,
TimeoutExpired) instead of hanging the suite; no assert is on time.
"""

from __future__ import annotations

import os
import resource
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from dualarm.config import ConfigError, load_raw
from dualarm.config.loading import MAX_DEPTH, MAX_FILE_BYTES, MAX_NODES

#: Address space for a subprocess: the interpreter with numpy, scipy and pydantic imported needs
#: ~0.5 GiB of it; before the fix the billion-laughs file needed more than 4 GiB.
ADDRESS_SPACE = 2 * 2**30
#: A subprocess that takes longer than this has hung (each case takes about a second).
TIMEOUT_S = 120

CONTROLLERS = "controllers: [{name: f, type: ftsmc}]\n"


def _limit_memory() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (ADDRESS_SPACE, ADDRESS_SPACE))


def bounded_run(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    """``python -m dualarm ARGS`` with :data:`ADDRESS_SPACE` and :data:`TIMEOUT_S`."""
    return subprocess.run([sys.executable, "-m", "dualarm", *args], capture_output=True, text=True,
                          timeout=TIMEOUT_S, preexec_fn=_limit_memory, cwd=cwd,
                          env={**os.environ, "PYTHONPATH": str(cwd or "")})


def laughs(levels: int = 9) -> str:
    """Nested aliases, each list repeating the previous one ten times: 10**levels items from < 1 KB."""
    lines = ["a0: &a0 [" + ", ".join(["lol"] * 10) + "]"]
    lines += [f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 10) + "]" for i in range(1, levels)]
    return "\n".join(lines) + f"\nname: *a{levels - 1}\n" + CONTROLLERS


def hostile_files(tmp_path: Path) -> dict[str, tuple[Path, str]]:
    """name -> (file, text its error must contain)."""
    files: dict[str, tuple[Path, str]] = {}

    def add(name: str, content: str | bytes, expected: str) -> None:
        path = tmp_path / f"{name}.yaml"
        path.write_bytes(content if isinstance(content, bytes) else content.encode())
        files[name] = (path, expected)

    text = laughs()
    assert len(text) < 1024
    # line 5 holds a4, the first list past the limit (10**5 strings and 11111 lists)
    add("laughs", text, f"line 5: expected valid YAML, got a document of more than {MAX_NODES} YAML nodes")
    add("not_utf8", b"name: t\ndescription: \xff\xfe\n" + CONTROLLERS.encode(),
        "line 2: expected UTF-8 text, got the byte 0xff")
    add("mapping_key", "name: t\n? {a: 1}\n: 2\n" + CONTROLLERS, "line 2: expected valid YAML, got a mapping as a key")
    add("list_key", "name: t\n? [1, 2]\n: 2\n" + CONTROLLERS, "line 2: expected valid YAML, got a list as a key")
    add("deep", "name: t\n" + CONTROLLERS + "description: " + "[" * 5000 + "]" * 5000 + "\n",
        f"line 3: expected valid YAML, got nesting deeper than {MAX_DEPTH} levels")
    add("recursive", "name: t\nx: &r [1, *r]\n" + CONTROLLERS, "line 2: expected valid YAML, got an alias inside")
    add("huge_int", "name: t\nseed: 1" + "0" * 5000 + "\n" + CONTROLLERS, "line 2: expected valid YAML, got a value")
    add("control_char", "name: t\ndescription: \"\x01\"\n" + CONTROLLERS, "line 2: expected valid YAML, got a character")
    add("too_big", "name: t\n" + CONTROLLERS + "#" * MAX_FILE_BYTES + "\n",
        f"(file): expected an experiment file of at most {MAX_FILE_BYTES} bytes")
    os.mkfifo(tmp_path / "fifo.yaml")
    files["fifo"] = (tmp_path / "fifo.yaml", "(file): expected a regular experiment file, got a FIFO")
    (tmp_path / "folder.yaml").mkdir()
    files["folder"] = (tmp_path / "folder.yaml", "(file): expected a regular experiment file, got a directory")
    files["dev_zero"] = (Path("/dev/zero"), "(file): expected a regular experiment file, got a device")
    return files


def test_hostile_files_are_refused_with_file_and_line_in_bounded_memory(tmp_path):
    files = hostile_files(tmp_path)
    result = bounded_run("validate", *(str(path) for path, _ in files.values()))
    assert result.returncode == 2, result.stderr[-2000:]
    assert "Traceback" not in result.stderr, result.stderr[-2000:]
    lines = result.stderr.splitlines()
    for name, (path, expected) in files.items():
        assert any(line.startswith(f"{path}: ") and expected in line for line in lines), (name, lines)
    assert all(len(line) < 600 for line in lines), "every message shows a bounded prefix of a value"


def test_aliases_within_the_node_limit_still_load(tmp_path):
    path = tmp_path / "ok.yaml"
    path.write_text(laughs(levels=4))                  # 10**4 items, under MAX_NODES
    raw = load_raw(path)
    assert len(raw["name"]) == 10 and raw["name"][0][0][0] == ["lol"] * 10


def test_duplicate_keys_are_still_refused(tmp_path):
    path = tmp_path / "dup.yaml"
    path.write_text("name: t\nname: u\n" + CONTROLLERS)
    with pytest.raises(ConfigError, match=r"line 2: expected valid YAML, got duplicate key 'name' \(first on line 1\)"):
        load_raw(path)


def test_an_override_is_parsed_within_the_same_bounds(tmp_path):
    path = tmp_path / "exp.yaml"
    path.write_text("name: t\n" + CONTROLLERS)
    deep = "[" * 200 + "]" * 200
    result = bounded_run("validate", str(path), "--set", f"description={deep}")
    assert result.returncode == 2 and f"nesting deeper than {MAX_DEPTH} levels" in result.stderr, result.stderr


def test_a_message_renders_a_bounded_prefix_of_a_huge_value():
    # the value a billion-laughs file builds: shared lists, 10**9 strings when expanded
    code = ("from dualarm.config.messages import SHOW_LIMIT, _show\n"
            "v = ['lol'] * 10\n"
            "for _ in range(8): v = [v] * 10\n"
            "text = _show(v)\n"
            "assert len(text) <= SHOW_LIMIT and text.endswith('...'), text\n"
            "assert _show(10 ** 5000).startswith('<an integer of ')\n"
            "assert len(_show('x' * 10 ** 7)) <= SHOW_LIMIT\n"
            "print(text)\n")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=TIMEOUT_S,
                            preexec_fn=_limit_memory)
    assert result.returncode == 0, result.stderr[-2000:]
    assert result.stdout.startswith('[' * 9 + '"lol", "lol"')


def test_found_values_keep_their_json_form():
    from dualarm.config.messages import _show
    assert _show({"a": [1, 2.5, None, True, "x"]}) == '{"a": [1, 2.5, null, true, "x"]}'
    assert _show(float("nan")) == "NaN"


def test_seeds_true_is_not_one(tmp_path):
    raw = yaml.safe_load("name: t\n" + CONTROLLERS + "sweep: {seeds: true}\n")
    from dualarm.config import validate
    with pytest.raises(ConfigError, match=r"x\.yaml: sweep\.seeds: expected an integer, got true"):
        validate(raw, "x.yaml")
    for bad in (True, -1, 1.5):
        with pytest.raises(ConfigError, match=r"x\.yaml: seed: expected"):
            validate(dict(raw, sweep=None, seed=bad), "x.yaml")
