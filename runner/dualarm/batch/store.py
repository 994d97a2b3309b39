"""Run directories of a batch: named by a hash, finished only when their marker is written and intact.

Layout of a batch directory ``DIR``::

    DIR/runs/<run id>/          one run, the files of a single ``dualarm run`` plus batch.json
    DIR/summary.csv, cells.csv, summary.md, plots/

The run id is the first 16 hex digits of ``sha256(canonical JSON of the resolved config + "\\n" +
FMU source sha256)``, followed by ``"\\n" + the controllers' code sha256`` when the config names a
controller of the user's (``type: module:Class``: the module's file, or its package's files,
``dualarm.controllers.user_code.code_sha256``), so that editing the module re-runs its runs; canonical JSON = ``json.dumps(config.model_dump(mode="json"), sort_keys=True,
separators=(",", ":"))``, and the FMU source sha256 is the hash of the sources the FMU was built
from, stored inside it (``dualarm_fmu.build.built_source_sha256``). It depends neither on the FMU
file's bytes (a rebuild of the same sources keeps every id) nor on the working directory: the
same config on the same plant sources always lands in the same directory, and a changed plant
never reuses an old result.

``batch.json`` is written last, atomically (temp file + ``os.replace``), with the run's status:
``ok``, ``diverged``, ``oscillating`` or any other status a run reports (a result: the run
finished) or ``error`` (an exception, a crashed worker, a controller that raised), which is
retried by the next batch. A directory without ``batch.json`` is half-written (interrupted) and
is redone; so is a finished one that is damaged (its manifest's files missing or resized,
metrics.json unreadable or of the wrong shape), after saying so.

Ownership, as for ``dualarm run`` (:mod:`dualarm.results`): a run folder is cleared for a new attempt
only if it holds nothing but its manifest's files, unchanged, and ``batch.json``
(:func:`dualarm.results.remove_run_dir`: checked, moved aside, checked again, deleted); a file of the
user's in it, or a listed file the user edited, refuses that run (:class:`dualarm.results.OutDirError`)
and nothing is deleted. ``runs/`` itself must be a folder (not a link) holding run folders and our
temporaries only (:meth:`RunStore.check`), and every record is written without following a link
(:mod:`dualarm.files`).
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import re
import shutil
import tarfile
from pathlib import Path
from typing import TYPE_CHECKING, Any, Mapping, Sequence

from dualarm.config import ExperimentConfig
from dualarm.config.loading import FileProblem, load_record
from dualarm.controllers.user_code import code_sha256
from dualarm.metrics_file import read_metrics
from dualarm.files import open_folder, temporary_name
from dualarm.results import MANIFEST, OutDirError, RunDirError, damage, remove_run_dir, write_json

if TYPE_CHECKING:
    from dualarm.batch.sweep import PlannedRun

MARKER = "batch.json"
ERROR = "error"
RUN_ID_DIGITS = 16


def canonical_json(config: ExperimentConfig) -> str:
    """The resolved config as canonical JSON (sorted keys, no spaces); the input of the run hash."""
    return json.dumps(config.model_dump(mode="json"), sort_keys=True, separators=(",", ":"), allow_nan=False)


def run_id(config: ExperimentConfig, fmu_source_sha256: str) -> str:
    """The run's directory name: 16 hex digits of sha256(canonical config JSON + "\\n" + FMU source sha256
    [+ "\\n" + the user's controller code sha256])."""
    code = code_sha256(config.model_dump(mode="json"))
    text = canonical_json(config) + "\n" + fmu_source_sha256 + ("" if code is None else "\n" + code)
    digest = hashlib.sha256(text.encode()).hexdigest()
    return digest[:RUN_ID_DIGITS]


def plan_ids(planned: Sequence["PlannedRun"], fmu_source_sha256: str) -> list[str]:
    """The run id of every planned run (equal configs share an id and run once)."""
    return [run_id(run.config, fmu_source_sha256) for run in planned]


def pack_dir(path: Path) -> bytes:
    """A directory's files as an uncompressed tar archive (relative names)."""
    buffer = io.BytesIO()
    with tarfile.open(fileobj=buffer, mode="w") as tar:
        for item in sorted(path.rglob("*")):
            tar.add(item, arcname=str(item.relative_to(path)), recursive=False)
    return buffer.getvalue()


#: What a batch writes at the top of its folder (summary.write_summary, RunStore).
BATCH_ENTRIES = frozenset({"runs", "summary.csv", "cells.csv", "summary.md", "plots", MANIFEST})
_RUN_FOLDER = re.compile(f"[0-9a-f]{{{RUN_ID_DIGITS}}}")
_RUN_TEMPORARY = re.compile(f"\\.[0-9a-f]{{{RUN_ID_DIGITS}}}\\.((tmp|old)-[0-9a-f]+|lock)")
_OUR_TEMPORARY = re.compile(r"\.(runs|summary\.csv|cells\.csv|summary\.md|manifest\.json)\.(tmp|lock)-[0-9a-f]+"
                            r"|\.(runs|plots)\.lock")


def foreign_entries(root: Path) -> list[str]:
    """Names at the top of ``root`` that a batch did not write (empty if ``root`` is absent or ours).

    A batch folder holds ``runs/``, ``summary.csv``, ``cells.csv``, ``summary.md``, ``plots/`` and its
    ``manifest.json`` only (and, after a killed batch, its temporary files): anything else is the user's, and a
    batch refuses to write there.
    """
    try:
        names = sorted(p.name for p in Path(root).iterdir())
    except FileNotFoundError:
        return []
    return [n for n in names if n not in BATCH_ENTRIES and not _OUR_TEMPORARY.fullmatch(n)]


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
        """The run's ``batch.json`` contents, or None if it has none (never ran, half-written, unreadable)."""
        try:
            record = load_record(self.run_dir(rid) / MARKER)
        except FileProblem:
            return None
        return record if isinstance(record, dict) and isinstance(record.get("status"), str) else None

    def damage(self, rid: str) -> str | None:
        """What is wrong with a run recorded as finished (files missing or resized, metrics.json unreadable
        or of the wrong shape), or None if it is intact or not recorded as finished."""
        record = self.status(rid)
        if record is None or record["status"] == ERROR:
            return None
        problem = damage(self.run_dir(rid))
        if problem is None:
            try:
                read_metrics(self.run_dir(rid) / "metrics.json")
            except RunDirError as exc:
                problem = str(exc)
        return problem

    def is_finished(self, rid: str) -> bool:
        """True if the run produced its results (any status but ``error``) and they are intact."""
        record = self.status(rid)
        return record is not None and record["status"] != ERROR and self.damage(rid) is None

    def todo(self, ids: Sequence[str], force: bool = False) -> list[str]:
        """The distinct ids among ``ids``, in order, that still have to run (all of them with ``force``)."""
        return [rid for rid in dict.fromkeys(ids) if force or not self.is_finished(rid)]

    def check(self) -> None:
        """Raise :class:`OutDirError` unless ``runs/`` is absent or a folder (not a link) holding only run
        folders (named by their ids) and the temporaries and locks of their writers."""
        if not os.path.lexists(self.runs):
            return
        if self.runs.is_symlink() or not self.runs.is_dir():
            raise OutDirError(f"{self.runs} is a symbolic link or not a folder; a batch writes its runs only into "
                              "a runs folder of its own (nothing written; remove or rename it)")
        foreign = sorted(p.name for p in self.runs.iterdir()
                         if not (_RUN_FOLDER.fullmatch(p.name) and p.is_dir() and not p.is_symlink())
                         and not _RUN_TEMPORARY.fullmatch(p.name))
        if foreign:
            shown = ", ".join(foreign[:5]) + (f" and {len(foreign) - 5} more" if len(foreign) > 5 else "")
            raise OutDirError(f"{self.runs} holds entries a batch did not write ({shown}); nothing written "
                              "(move them out)")

    def clear(self, rid: str) -> Path:
        """Remove what an earlier attempt left of run ``rid`` if it is all ours; returns its (absent) directory.

        Raises
        ------
        OutDirError
            The run folder holds a file of the user's or a listed file changed since it was written:
            nothing deleted (:func:`dualarm.results.remove_run_dir`).
        """
        path = self.run_dir(rid)
        os.close(open_folder(self.runs, inside=self.root))   # runs/ made, never through a link
        remove_run_dir(path, also={MARKER})
        return path

    def unpack(self, rid: str, archive: bytes) -> None:
        """Install a run directory sent as a tar archive (by a remote worker), atomically."""
        os.close(open_folder(self.runs, inside=self.root))
        staging = temporary_name(self.run_dir(rid), "tmp")
        os.mkdir(staging)   # mode 0777 minus the umask, like every run folder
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
        write_json(self.run_dir(rid) / MARKER, dict(record), inside=self.root)
