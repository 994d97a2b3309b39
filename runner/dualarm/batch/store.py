"""Run directories of a batch: named by a hash, finished only when their marker is written.

Layout of a batch directory ``DIR``::

    DIR/runs/<run id>/          one run, the files of a single ``dualarm run`` plus batch.json
    DIR/summary.csv, summary.md, plots/

The run id is the first 16 hex digits of ``sha256(canonical JSON of the resolved config + "\\n" +
FMU sha256)``; canonical JSON = ``json.dumps(config.model_dump(mode="json"), sort_keys=True,
separators=(",", ":"))``. The same config on the same FMU always lands in the same directory, and
a changed FMU never reuses an old result.

``batch.json`` is written last, atomically (temp file + ``os.replace``), with the run's status:
``ok`` or ``failed`` (the run finished; a controller diverged) mark the run finished; ``error``
(an exception or a crashed worker, no results) records the error and is retried by the next
batch. A directory without ``batch.json`` is half-written (interrupted) and is redone.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import shutil
import tarfile
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING, Any, Mapping, Sequence

from dualarm.config import ExperimentConfig

if TYPE_CHECKING:
    from dualarm.batch.sweep import PlannedRun

MARKER = "batch.json"
FINISHED_STATUSES = ("ok", "failed")
RUN_ID_DIGITS = 16


def canonical_json(config: ExperimentConfig) -> str:
    """The resolved config as canonical JSON (sorted keys, no spaces); the input of the run hash."""
    return json.dumps(config.model_dump(mode="json"), sort_keys=True, separators=(",", ":"), allow_nan=False)


def run_id(config: ExperimentConfig, fmu_sha256: str) -> str:
    """The run's directory name: 16 hex digits of sha256(canonical config JSON + "\\n" + FMU sha256)."""
    digest = hashlib.sha256((canonical_json(config) + "\n" + fmu_sha256).encode()).hexdigest()
    return digest[:RUN_ID_DIGITS]


def plan_ids(planned: Sequence["PlannedRun"], fmu_sha256: str) -> list[str]:
    """The run id of every planned run (equal configs share an id and run once)."""
    return [run_id(run.config, fmu_sha256) for run in planned]


def write_text_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` so that readers see the old file or the whole new one, never a part."""
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_json_atomic(path: Path, data: Any) -> None:
    """``write_text_atomic`` of indented JSON."""
    write_text_atomic(path, json.dumps(data, indent=2) + "\n")


def pack_dir(path: Path) -> bytes:
    """A directory's files as an uncompressed tar archive (relative names)."""
    buffer = io.BytesIO()
    with tarfile.open(fileobj=buffer, mode="w") as tar:
        for item in sorted(path.rglob("*")):
            tar.add(item, arcname=str(item.relative_to(path)), recursive=False)
    return buffer.getvalue()


class RunStore:
    """The ``runs/`` folder of a batch directory.

    Parameters
    ----------
    root : the batch directory (created on first write)
    """

    def __init__(self, root: Path) -> None:
        self.root = Path(root)
        self.runs = self.root / "runs"

    def run_dir(self, rid: str) -> Path:
        """The directory of run ``rid`` (may not exist)."""
        return self.runs / rid

    def status(self, rid: str) -> dict[str, Any] | None:
        """The run's ``batch.json`` contents, or None if it has none (never ran, or half-written)."""
        try:
            return json.loads((self.run_dir(rid) / MARKER).read_text())
        except (FileNotFoundError, json.JSONDecodeError):
            return None

    def is_finished(self, rid: str) -> bool:
        """True if the run produced its results (status ``ok`` or ``failed``)."""
        status = self.status(rid)
        return status is not None and status.get("status") in FINISHED_STATUSES

    def todo(self, ids: Sequence[str], force: bool = False) -> list[str]:
        """The distinct ids among ``ids``, in order, that still have to run (all of them with ``force``)."""
        return [rid for rid in dict.fromkeys(ids) if force or not self.is_finished(rid)]

    def clear(self, rid: str) -> Path:
        """Remove whatever an earlier attempt left of run ``rid``; returns its (absent) directory."""
        path = self.run_dir(rid)
        if path.exists():
            shutil.rmtree(path)
        self.runs.mkdir(parents=True, exist_ok=True)
        return path

    def unpack(self, rid: str, archive: bytes) -> None:
        """Install a run directory sent as a tar archive (by a remote worker), atomically."""
        self.runs.mkdir(parents=True, exist_ok=True)
        staging = Path(tempfile.mkdtemp(prefix=f".{rid}.", dir=self.runs))
        try:
            with tarfile.open(fileobj=io.BytesIO(archive), mode="r") as tar:
                tar.extractall(staging, filter="data")
            self.clear(rid)
            os.replace(staging, self.run_dir(rid))
        except BaseException:
            shutil.rmtree(staging, ignore_errors=True)
            raise

    def mark(self, rid: str, record: Mapping[str, Any]) -> None:
        """Write the run's ``batch.json`` (last, atomically); creates the directory for an error record."""
        path = self.run_dir(rid)
        path.mkdir(parents=True, exist_ok=True)
        write_json_atomic(path / MARKER, dict(record))
