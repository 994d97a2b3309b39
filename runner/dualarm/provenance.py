"""Where a run came from, for ``versions.json``: when, where, from which code, settings and command.

:func:`provenance` gives the keys a run adds to its versions:

- ``time``: the run's start, UTC, ISO 8601 to the millisecond (``2026-12-17T08:03:12.345Z``);
- ``host`` (``socket.gethostname``) and ``platform`` (``platform.platform``);
- ``git_commit`` and ``git_dirty`` of the checkout dualarm was imported from, when it is one (an
  editable install of a clone, its package tracked there); both null when it is not, or git is absent
  or fails;
- ``dependencies``: every distribution installed in the Python environment, name -> version
  (``importlib.metadata``), sorted by name;
- ``settings_sha256``: sha256 of the resolved config's canonical JSON (``dualarm.batch.store.canonical_json``);
- ``code_sha256``: sha256 over the source files of the dualarm, dualarm_plant and dualarm_fmu packages and of
  the top-level module or package of every ``module:Class`` controller of the config (the digest the batch's
  run ids take, :func:`dualarm.controllers.user_code.code_sha256`);
- ``run_key``: 16 hex digits of sha256(settings, code, FMU source hashes): two runs with equal keys ran the
  same settings on the same code, so one may replace the other (``dualarm.run_history``);
- ``file`` and ``overrides``: the experiment file and the ``--set`` overrides (or the API's) it was run with.

The environment's distributions and the checkout's git state are read once per process (a batch worker
runs many configs in one environment).
"""

from __future__ import annotations

import functools
import hashlib
import platform
import socket
import subprocess
from collections.abc import Sequence
from datetime import datetime, timezone
from importlib import metadata
from pathlib import Path
from typing import Any

from dualarm.config import ExperimentConfig
from dualarm.controllers import user_code

#: Source files hashed into ``code_sha256``.
CODE_SUFFIXES = (".py", ".c", ".h")
#: Packages whose sources are the code of every run.
CODE_PACKAGES = ("dualarm", "dualarm_plant", "dualarm_fmu")
#: Hex digits of a run key.
RUN_KEY_DIGITS = 16
#: Seconds a git command may take before the commit is recorded as unknown.
GIT_TIMEOUT_S = 5.0


def utc_now() -> str:
    """The current time, UTC, ISO 8601 to the millisecond: ``2026-12-17T08:03:12.345Z``."""
    return datetime.now(timezone.utc).isoformat(timespec="milliseconds").replace("+00:00", "Z")


def provenance(config: ExperimentConfig, fmu_source_sha256: str, *, started: str,
               file: str | None = None, overrides: Sequence[str] = ()) -> dict[str, Any]:
    """The provenance keys of a run's versions.json (module docstring); ``started`` from :func:`utc_now`."""
    from dualarm.batch.store import canonical_json

    settings = hashlib.sha256(canonical_json(config).encode()).hexdigest()
    code = code_sha256(config)
    commit, dirty = git_state()
    return {"time": started, "host": socket.gethostname(), "platform": platform.platform(),
            "git_commit": commit, "git_dirty": dirty, "settings_sha256": settings, "code_sha256": code,
            "run_key": run_key(settings, code, fmu_source_sha256), "file": file, "overrides": list(overrides),
            "dependencies": dependencies()}


def run_key(settings_sha256: str, code_sha256: str, fmu_source_sha256: str) -> str:
    """:data:`RUN_KEY_DIGITS` hex digits of sha256 of the three hashes: equal for runs of the same settings and code."""
    text = "\n".join((settings_sha256, code_sha256, fmu_source_sha256))
    return hashlib.sha256(text.encode()).hexdigest()[:RUN_KEY_DIGITS]


def code_sha256(config: ExperimentConfig) -> str:
    """sha256 over (relative name, bytes) of every source file of :data:`CODE_PACKAGES`, then the digest of the
    config's own controller code (:func:`dualarm.controllers.user_code.code_sha256`: every ``module:Class``
    type's top-level module or package, as recorded in versions.json's ``controller_code``)."""
    digest = hashlib.sha256()
    for name, path in _package_sources():
        digest.update(name.encode() + b"\0" + hashlib.sha256(path.read_bytes()).digest())
    own = user_code.code_sha256(config.model_dump(mode="json"))
    if own is not None:
        digest.update(b"controller code\0" + own.encode())
    return digest.hexdigest()


@functools.lru_cache(maxsize=1)
def _package_sources() -> tuple[tuple[str, Path], ...]:
    """(package-relative name, path) of every source file of the packages, sorted (listed once per process)."""
    found = []
    for package in CODE_PACKAGES:
        root = Path(__import__(package).__file__).parent
        found += [(f"{package}/{p.relative_to(root).as_posix()}", p) for p in root.rglob("*")
                  if p.suffix in CODE_SUFFIXES and p.is_file() and "__pycache__" not in p.parts]
    return tuple(sorted(found))


@functools.lru_cache(maxsize=1)
def dependencies() -> dict[str, str]:
    """Every distribution installed in this environment: normalised name -> version, sorted by name."""
    found = {}
    for dist in metadata.distributions():
        fields = dist.metadata               # parsed once per distribution (``dist.version`` would parse it again)
        name = fields.get("Name")
        if name:
            found[name.lower().replace("_", "-")] = fields.get("Version")
    return dict(sorted(found.items()))


@functools.lru_cache(maxsize=1)
def git_state() -> tuple[str | None, bool | None]:
    """(commit, dirty) of the git checkout holding the dualarm package, or (None, None) when it is not in one,
    git is absent or fails. Dirty: a tracked file differs from the commit (untracked files do not count)."""
    where = Path(__file__).resolve().parent
    try:
        _git(where, "ls-files", "--error-unmatch", "__init__.py")   # tracked: a clone, not a venv inside a repo
        commit = _git(where, "rev-parse", "HEAD")
        changed = _git(where, "status", "--porcelain", "--untracked-files=no")
    except (OSError, subprocess.SubprocessError):
        return None, None
    return commit, bool(changed)


def _git(where: Path, *args: str) -> str:
    done = subprocess.run(["git", "-C", str(where), *args], capture_output=True, text=True, timeout=GIT_TIMEOUT_S,
                          check=True)
    return done.stdout.strip()
