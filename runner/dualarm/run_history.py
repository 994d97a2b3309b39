"""Every run kept: a run folder holds the latest run, the earlier runs it replaced in ``history/``.

``dualarm run FILE`` writes ``reports/<name>/`` (or ``--out DIR``) as before, so ``reports/<name>/report.md``
is always the latest run of that name. When an earlier run folder of ours is there:

- if it ran the same settings on the same code (equal ``run_key`` in versions.json,
  :mod:`dualarm.provenance`), the new run replaces it: re-running an experiment refreshes it;
- otherwise it is kept, moved whole into the new folder as ``history/<time>-<run key>/`` (its start time,
  UTC, ``20261217T080312Z``, then its key's first 12 hex digits), beside the runs it had kept itself.

Each ``history/`` entry is a complete run folder of its own (its manifest, its report, readable by
``dualarm report`` and :func:`dualarm.open_run`), and ``history/`` is owned by the same rule as the rest
(``dualarm.results.check_replaceable``): a file of the user's there makes a new run refuse, nothing touched.

:func:`find_runs` lists run folders under a folder for ``dualarm runs`` (:func:`cli_runs`), newest first.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Callable, Iterator
from dataclasses import asdict, dataclass, field
from datetime import datetime, timezone
from pathlib import Path

import yaml

from dualarm.metrics import AXES
from dualarm.results import HISTORY, MANIFEST, manifest_entries

EXIT_OK, EXIT_BAD_INPUT = 0, 2
#: Hex digits of a run key in a history entry's name.
NAME_KEY_DIGITS = 12
#: Deepest folder :func:`find_runs` looks into below its root (``DIR/batch/runs/<id>/`` is 3, a history entry
#: of it would be 5), and the most folders it visits.
MAX_DEPTH, MAX_FOLDERS = 5, 100_000
#: Largest versions.json, metrics.json or batch.json read while listing (bytes).
MAX_RECORD_BYTES = 4_000_000
_SKIPPED = {"timeseries", "plots"}   # folders of a run that hold no runs


def _record(path: Path) -> dict:
    """A small JSON file of a run folder as a dict, or {} when it is missing, too large or malformed."""
    try:
        with open(path, "rb") as f:
            data = f.read(MAX_RECORD_BYTES + 1)
        value = json.loads(data) if len(data) <= MAX_RECORD_BYTES else None
    except (OSError, ValueError, RecursionError):
        return {}
    return value if isinstance(value, dict) else {}


def retire(old: Path, new: Path) -> Callable[[], None]:
    """Keep what must be kept of the earlier run folder ``old`` in the new one ``new`` (module docstring).

    ``old`` was moved aside and checked ours by ``dualarm.results.atomic_run_dir``; its ``history/`` goes
    into ``new``, and ``old`` itself too unless it ran the same settings on the same code. Returns the
    function that moves everything back (the swap failed).
    """
    moves: list[tuple[Path, Path]] = []

    def move(src: Path, dst: Path) -> None:
        os.rename(src, dst)
        moves.append((src, dst))

    def undo() -> None:
        for src, dst in reversed(moves):
            os.rename(dst, src)
        moves.clear()

    if manifest_entries(old) is None:     # an empty folder: nothing to keep
        return undo
    try:
        if (old / HISTORY).is_dir():
            move(old / HISTORY, new / HISTORY)
        before = _record(old / "versions.json")
        key = before.get("run_key")
        if key is None or key != _record(new / "versions.json").get("run_key"):
            (new / HISTORY).mkdir(exist_ok=True)
            move(old, _free_name(new / HISTORY, entry_name(old, before)))
    except BaseException:
        undo()
        raise
    return undo


def entry_name(folder: Path, versions: dict) -> str:
    """``<time>-<run key>`` of a run folder kept in history (the manifest's time when versions.json has none,
    ``unknown`` for a run written before run keys)."""
    stamp = _time(folder, versions).strftime("%Y%m%dT%H%M%SZ")
    return f"{stamp}-{str(versions.get('run_key') or 'unknown')[:NAME_KEY_DIGITS]}"


def _free_name(folder: Path, name: str) -> Path:
    """``folder / name``, or ``name-2``, ``name-3`` ... when taken."""
    path, n = folder / name, 1
    while os.path.lexists(path):
        n += 1
        path = folder / f"{name}-{n}"
    return path


def _time(folder: Path, versions: dict) -> datetime:
    """The run's start (versions.json ``time``), else its manifest's modification time, UTC."""
    try:
        return datetime.fromisoformat(str(versions["time"]).replace("Z", "+00:00")).astimezone(timezone.utc)
    except (KeyError, ValueError):
        try:
            return datetime.fromtimestamp((folder / MANIFEST).stat().st_mtime, timezone.utc)
        except OSError:
            return datetime.fromtimestamp(0, timezone.utc)


@dataclass(frozen=True)
class RunEntry:
    """One run folder, as ``dualarm runs`` lists it.

    Attributes
    ----------
    path : the run folder
    name : the experiment's name (its metrics' folder name when config.yaml is unreadable)
    time : start, UTC ISO 8601 (``2026-12-17T08:03:12.345Z``)
    settings : the resolved settings' sha256 (first 12 hex digits; None for a run written before it was recorded)
    run_key : settings and code (:func:`dualarm.provenance.run_key`), or None
    overrides : the ``--set`` overrides it ran with, or a batch run's swept values (``key=value``)
    status : "ok" or how the run failed ("diverged", "oscillating", "error"); "damaged" when unreadable
    latest : False for a run kept in a ``history/`` folder
    rmse : controller -> {"x", "y" (m), "theta" (rad)} of the run's whole-run RMSE (None when not finished)
    """

    path: str
    name: str
    time: str
    settings: str | None
    run_key: str | None
    overrides: list[str]
    status: str
    latest: bool
    rmse: dict[str, dict[str, float | None]] = field(default_factory=dict)


def _entry(folder: Path) -> RunEntry:
    from dualarm.experiment import run_status

    versions = _record(folder / "versions.json")
    metrics = _record(folder / "metrics.json")
    controllers = metrics.get("controllers") if isinstance(metrics.get("controllers"), dict) else {}
    statuses = [m.get("status") for m in controllers.values() if isinstance(m, dict)]
    status = run_status(s for s in statuses if isinstance(s, str)) if statuses else "damaged"
    rmse = {name: {a: (m.get("rmse") or {}).get(a) for a in AXES}
            for name, m in controllers.items() if isinstance(m, dict) and isinstance(m.get("rmse"), dict)}
    overrides = versions.get("overrides")
    if not isinstance(overrides, list) or not overrides:     # a batch's run: its swept values
        params = _record(folder / "batch.json").get("params")
        overrides = [f"{k}={json.dumps(v)}" for k, v in params.items()] if isinstance(params, dict) else []
    settings = versions.get("settings_sha256")
    return RunEntry(path=str(folder), name=_name(folder), time=_iso(_time(folder, versions)),
                    settings=settings[:NAME_KEY_DIGITS] if isinstance(settings, str) else None,
                    run_key=versions.get("run_key") if isinstance(versions.get("run_key"), str) else None,
                    overrides=[str(o) for o in overrides], status=status, latest=folder.parent.name != HISTORY,
                    rmse=rmse)


def _iso(moment: datetime) -> str:
    """``2026-12-17T08:03:12.345Z``."""
    return moment.isoformat(timespec="milliseconds").replace("+00:00", "Z")


def _name(folder: Path) -> str:
    from dualarm.config.loading import parse_yaml

    try:
        config = parse_yaml((folder / "config.yaml").read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, yaml.YAMLError, RecursionError):   # a label only: damage falls back
        config = None
    name = config.get("name") if isinstance(config, dict) else None
    return name if isinstance(name, str) else folder.name


def _run_folders(root: Path) -> Iterator[Path]:
    """Folders under ``root`` (itself included) whose manifest of ours lists a metrics.json, at most :data:`MAX_DEPTH` below it,
    visiting at most :data:`MAX_FOLDERS` folders; links are not followed."""
    todo, visited = [(root, 0)], 0
    while todo and visited < MAX_FOLDERS:
        folder, depth = todo.pop()
        visited += 1
        if "metrics.json" in (manifest_entries(folder) or {}):   # a run's manifest (a batch folder has one too)
            yield folder
        if depth == MAX_DEPTH:
            continue
        try:
            children = [p for p in folder.iterdir() if p.is_dir() and not p.is_symlink()
                        and p.name not in _SKIPPED and not p.name.startswith(".")]
        except OSError:
            continue
        todo += [(p, depth + 1) for p in sorted(children, reverse=True)]


def find_runs(root: Path) -> list[RunEntry]:
    """Every run folder under ``root`` (``dualarm run`` folders, their history, a batch's ``runs/``), newest first."""
    entries = [_entry(folder) for folder in _run_folders(Path(root))]
    return sorted(entries, key=lambda e: (e.time, e.path), reverse=True)


def _headline(entry: RunEntry) -> str:
    parts = []
    for name, r in entry.rmse.items():
        values = " ".join("-" if r[a] is None else f"{r[a]:.3g}" for a in AXES)
        parts.append(f"{name} {values}")
    return "RMSE x y theta: " + " | ".join(parts) if parts else "no metrics"


def runs_text(entries: list[RunEntry]) -> str:
    """The listing of ``dualarm runs``: one line per run (time, name, settings hash, status, folder), then its
    overrides and headline metrics indented."""
    if not entries:
        return "no runs"
    width = max(len(e.name) for e in entries)
    status_width = max(len(e.status) for e in entries)
    lines = []
    for e in entries:
        kept = "" if e.latest else "  (kept)"
        lines.append(f"{e.time.replace('T', ' ')[:19]}Z  {e.name:<{width}}  {e.settings or '-':<{NAME_KEY_DIGITS}}  "
                     f"{e.status:<{status_width}}  {e.path}{kept}")
        if e.overrides:
            lines.append("    --set " + " --set ".join(e.overrides))
        lines.append("    " + _headline(e))
    return "\n".join(lines)


def cli_runs(args: argparse.Namespace) -> int:
    """``dualarm runs [DIR] [--json]``: exit 0 with the listing, 2 if DIR is not a folder."""
    if not Path(args.dir).is_dir():
        print(f"dualarm runs: {args.dir} is not a folder", file=sys.stderr)
        return EXIT_BAD_INPUT
    entries = find_runs(args.dir)
    print(json.dumps({"runs": [asdict(e) for e in entries]}) if args.json else runs_text(entries))
    return EXIT_OK
