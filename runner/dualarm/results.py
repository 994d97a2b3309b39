"""Run folders: written whole into a temporary sibling, marked as ours by a manifest, swapped in under a lock.

Layout (the brief's run-directory format)::

    config.yaml, versions.json, timeseries/<controller>.csv, metrics.json, metrics.csv,
    report.md, plots/*.png, animation.gif, manifest.json (written last)

``manifest.json`` is the marker of a run folder written by dualarm: ``{"written_by": "dualarm",
"files": {path: {"size": bytes, "sha256": hex}}}`` lists every file we wrote (relative POSIX path),
which also tells a damaged folder (a listed file missing or of another size, :func:`damage`) and a
file changed since we wrote it (:func:`changed_files`: an edited ``report.md`` or ``metrics.csv``).
A manifest of an older version lists sizes only (``{path: bytes}``); it is read, and its files are
compared by size.

Ownership (:func:`check_replaceable`): a folder may be replaced or removed only if it is absent,
empty, or carries our manifest *and holds nothing but the files it lists, unchanged* (plus the
names a caller adds, e.g. a batch's ``batch.json``, and a ``history/`` folder of earlier run folders
each of which passes the same check); anything else at the target (a file, a link, a
folder with a user's files or folders, a run folder to which the user added a file or whose listed
file the user edited) is refused with :class:`OutDirError`, nothing touched.

:func:`atomic_run_dir` builds the new folder in ``.<name>.tmp-<hex>`` next to the target and renames
it into place in one step, under an exclusive ``flock`` on the sibling lock file ``.<name>.lock``
(:func:`dualarm.files.held_lock`, removed on release; a second writer is refused at once,
``OutDirError`` naming the lock). An old run folder of ours is renamed aside to ``.<name>.old-<hex>``
first and checked again there (:func:`remove_run_dir`): if something swapped another folder in
between the last check and the rename, that folder is put back and the replacement refused. A reader
never sees a half-written folder; after an exception (Ctrl-C, SIGTERM, a failed write) the temporary
folder is removed, and temporaries of writers killed outright are removed by the next writer under
the lock. Every file is written by :mod:`dualarm.files` (exclusive temporaries, never through a link).
Folders and files are created with the default modes, so the umask decides their permissions.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import os
import shutil
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from pathlib import Path, PurePosixPath

import numpy as np
import yaml

from dualarm.files import (BusyError, NotOursError, check_name, held_lock, is_leftover, sha256_file, temporary_name,
                           write_text)
from dualarm.metrics import AXES

MANIFEST = "manifest.json"
#: The folder of a run folder that keeps the earlier runs it replaced (``dualarm.run_history``): each entry a
#: run folder of ours, owned on its own.
HISTORY = "history"
WRITTEN_BY = "dualarm"
#: The folders of a run folder's layout (older versions left them empty when nothing was drawn in them).
RUN_FOLDERS = ("plots", "timeseries")
#: Files an out-folder error message names before "and N more".
LISTED_FILES = 5


class OutDirError(NotOursError):
    """An output folder cannot be written: something not ours is there, or another process holds it."""


def files_under(folder: Path) -> set[str]:
    """Every entry that is not a folder (files, links, anything else) under ``folder``, as relative
    POSIX paths, the manifest excluded."""
    found = set()
    for root, dirs, files in os.walk(folder):
        links = [d for d in dirs if os.path.islink(os.path.join(root, d))]   # a link to a folder is an entry
        for name in [*files, *links]:
            found.add(Path(root, name).relative_to(folder).as_posix())
    found.discard(MANIFEST)
    return found


def _folders_under(folder: Path) -> set[str]:
    """Every real folder under ``folder`` (relative POSIX paths)."""
    found = set()
    for root, dirs, _files in os.walk(folder):
        found |= {Path(root, d).relative_to(folder).as_posix() for d in dirs if not os.path.islink(os.path.join(root, d))}
    return found


def manifest_entries(folder: Path) -> dict[str, tuple[int, str | None]] | None:
    """The files our manifest in ``folder`` lists: relative path -> (size in bytes, sha256 or None for a
    manifest of an older version), or None if it has no valid manifest of ours."""
    from dualarm.config.loading import FileProblem, load_record   # here: the config package takes seconds to
                                                                  # import, and a batch locks before that
    try:
        data = load_record(Path(folder) / MANIFEST)
    except FileProblem:
        return None
    files = data.get("files") if isinstance(data, dict) else None
    if data.get("written_by") != WRITTEN_BY or not isinstance(files, dict):
        return None
    entries = {}
    for name, value in files.items():
        if not (isinstance(name, str) and _inside(name)):
            return None
        if type(value) is int:
            entries[name] = (value, None)
        elif isinstance(value, dict) and type(value.get("size")) is int and isinstance(value.get("sha256"), str):
            entries[name] = (value["size"], value["sha256"])
        else:
            return None
    return entries


def read_manifest(folder: Path) -> dict[str, int] | None:
    """The files (relative path -> size in bytes) our manifest in ``folder`` lists, or None if it has
    no valid manifest of ours."""
    entries = manifest_entries(folder)
    return None if entries is None else {name: size for name, (size, _) in entries.items()}


def _inside(name: str) -> bool:
    """True for a relative path that stays inside its folder (no "..", not absolute): what we list."""
    parts = PurePosixPath(name).parts
    return bool(parts) and not PurePosixPath(name).is_absolute() and ".." not in parts and "\0" not in name


def write_manifest(folder: Path, files: Iterable[str],
                   keep: Mapping[str, tuple[int, str | None]] | None = None) -> Path:
    """Mark ``folder`` as a run folder of ours listing ``files`` with their sizes and sha256 (atomically;
    write it last). ``keep``: entries of an earlier manifest (:func:`manifest_entries`) listed as they
    were, for files this writer did not write (a redraw keeps what the simulation recorded)."""
    folder = Path(folder)
    listed: dict[str, object] = {name: size if digest is None else {"size": size, "sha256": digest}
                                 for name, (size, digest) in (keep or {}).items()}
    listed |= {name: {"size": (folder / name).lstat().st_size, "sha256": sha256_file(folder / name)}
               for name in files}
    return write_json(folder / MANIFEST, {"written_by": WRITTEN_BY, "files": dict(sorted(listed.items()))},
                      inside=folder)


def damage(folder: Path) -> str | None:
    """What is wrong with a run folder of ours (no manifest, a listed file missing or resized), or None."""
    own = read_manifest(folder)
    if own is None:
        return f"no valid {MANIFEST}"
    for name, size in sorted(own.items()):
        try:
            found = (Path(folder) / name).lstat().st_size
        except OSError:
            return f"{name} is missing"
        if found != size:
            return f"{name} has {found} bytes, {size} when written"
    return None


def changed_files(folder: Path, names: Iterable[str] | None = None, *, hashes: bool = True) -> list[str]:
    """The files our manifest in ``folder`` lists (of ``names``, default all) that are present but not
    as we wrote them: another size, another sha256 (read only with ``hashes``), or no longer a regular
    file (a link put there)."""
    entries = manifest_entries(folder) or {}
    changed = []
    for name in sorted(entries if names is None else set(names) & set(entries)):
        size, digest = entries[name]
        path = Path(folder) / name
        try:
            st = path.lstat()
        except FileNotFoundError:
            continue                      # a listed file removed: nothing of the user's to keep
        if not os.path.isfile(path) or path.is_symlink() or st.st_size != size \
                or (hashes and digest is not None and sha256_file(path) != digest):
            changed.append(name)
    return changed


def _listing(names: Iterable[str]) -> str:
    names = sorted(names)
    shown = ", ".join(names[:LISTED_FILES])
    return shown + (f" and {len(names) - LISTED_FILES} more" if len(names) > LISTED_FILES else "")


def check_replaceable(out_dir: Path, also: Iterable[str] = (), *, hashes: bool = True) -> None:
    """Raise :class:`OutDirError` unless ``out_dir`` is absent, an empty folder, or a run folder of ours
    holding only the files its manifest lists, as written (and the names in ``also``, which may stand
    in a folder without a manifest: a batch's ``batch.json``). ``hashes=False`` compares the listed
    files' sizes only (a quick check before the decisive one)."""
    out_dir = Path(out_dir)
    if not os.path.lexists(out_dir):
        return
    if out_dir.is_symlink() or not out_dir.is_dir():
        kind = "a symbolic link" if out_dir.is_symlink() else "not a folder"
        raise OutDirError(f"{out_dir} exists and is {kind}; nothing was written (choose another --out)")
    also = set(also)
    own = manifest_entries(out_dir)
    entries = files_under(out_dir) | ({MANIFEST} if own is None and os.path.lexists(out_dir / MANIFEST) else set())
    if own is None and entries - also:
        raise OutDirError(f"{out_dir} exists and is not a run folder written by dualarm (no valid {MANIFEST}); "
                          "nothing was written (choose a new or empty folder for --out)")
    own = own or {}
    ours = {parent.as_posix() for name in own for parent in PurePosixPath(name).parents} | set(RUN_FOLDERS)
    kept_files, kept_folders = _kept_history(out_dir, hashes) if own else (set(), set())
    extra = {n for n in entries - set(own) - also - kept_files if not is_leftover(out_dir / n)}   # a killed writer's: ours
    extra |= {d for d in _folders_under(out_dir) if d not in ours and d not in kept_folders}
    if extra:
        raise OutDirError(f"{out_dir} holds files dualarm did not write ({_listing(extra)}); nothing was written "
                          "(move them out of the folder or choose another --out)")
    changed = changed_files(out_dir, hashes=hashes)
    if changed:
        raise OutDirError(f"{out_dir}: {_listing(changed)} changed since dualarm wrote it; nothing was written "
                          "(your edits are kept: move the folder or the file away, or choose another --out)")


def _kept_history(out_dir: Path, hashes: bool = True) -> tuple[set[str], set[str]]:
    """The files and folders (relative to ``out_dir``) of the run folders of ours in its ``history/`` (a real
    folder), each replaceable on its own; anything else there is not counted, so it shows as not ours.

    Raises
    ------
    OutDirError
        From :func:`check_replaceable` of a run folder in ``history/`` (a file of the user's added to it).
    """
    history = Path(out_dir) / HISTORY
    if history.is_symlink() or not history.is_dir():
        return set(), set()
    files, folders = set(), {HISTORY}
    for entry in history.iterdir():
        if entry.is_symlink() or not entry.is_dir() or manifest_entries(entry) is None:
            continue
        check_replaceable(entry, hashes=hashes)
        prefix = f"{HISTORY}/{entry.name}"
        files |= {f"{prefix}/{name}" for name in files_under(entry) | {MANIFEST}}
        folders |= {prefix} | {f"{prefix}/{name}" for name in _folders_under(entry)}
    return files, folders


@contextlib.contextmanager
def run_dir_lock(out_dir: Path) -> Iterator[None]:
    """Hold the exclusive lock of ``out_dir`` (``fcntl.flock`` on ``.<name>.lock`` beside it).

    Refuses at once with :class:`OutDirError` if another process holds it; the lock file is removed on
    release (:func:`dualarm.files.held_lock`).
    """
    out_dir = Path(out_dir)
    lock = out_dir.with_name(f".{out_dir.name}.lock")
    try:
        out_dir.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutDirError(f"cannot create the folder {out_dir.parent}: {exc.strerror}") from None
    try:
        with held_lock(lock):
            yield
    except BusyError:
        raise OutDirError(f"another dualarm process is writing {out_dir} (it holds {lock}); "
                          "wait for it to finish or choose another --out") from None


def _remove_leftovers(out_dir: Path) -> None:
    """Temporary siblings of ``out_dir`` left by writers that were killed outright (call under the lock).

    A folder moved aside (``.old-``) is removed only if it is a run folder of ours
    (:func:`check_replaceable`): a writer killed between moving a swapped-in folder aside and putting it
    back leaves the user's folder there, and it stays.
    """
    for kind in ("tmp", "old"):
        for stale in out_dir.parent.glob(f".{out_dir.name}.{kind}-*"):
            if not stale.is_dir() or stale.is_symlink():
                continue
            if kind == "old":
                try:
                    check_replaceable(stale)
                except OutDirError:
                    continue
            shutil.rmtree(stale, ignore_errors=True)


def _move_aside(out_dir: Path, also: Iterable[str]) -> Path | None:
    """Rename ``out_dir`` (checked ours) to ``.<name>.old-<hex>`` and check it again there; returns that
    path (None if ``out_dir`` is absent). If what was moved is not ours (another folder was swapped in
    after the check), it is renamed back and :class:`OutDirError` raised."""
    check_replaceable(out_dir, also, hashes=False)
    if not os.path.lexists(out_dir):
        return None
    old = temporary_name(out_dir, "old")
    _before_rename_aside(out_dir)
    os.rename(out_dir, old)
    try:
        check_replaceable(old, also)
    except OutDirError:
        os.rename(old, out_dir)          # the folder goes back where it was, untouched
        raise OutDirError(f"{out_dir} changed while dualarm was replacing it (another folder was put in its "
                          "place); it was put back untouched and nothing was written") from None
    return old


def _before_rename_aside(out_dir: Path) -> None:
    """Nothing: the point between the last check of ``out_dir`` and its rename, where tests swap folders."""


def remove_run_dir(out_dir: Path, also: Iterable[str] = ()) -> None:
    """Remove a run folder of ours (:func:`check_replaceable` with ``also``): renamed aside, checked again
    there, then deleted; anything else is refused with :class:`OutDirError`, nothing deleted."""
    old = _move_aside(Path(out_dir), also)
    if old is not None:
        shutil.rmtree(old)


#: What :func:`atomic_run_dir` calls with the earlier run folder (moved aside, checked ours) and the new
#: temporary folder before the swap, to move what is kept of the earlier one into the new one; it returns a
#: function that moves it all back (called if the swap fails).
Retire = Callable[[Path, Path], Callable[[], None]]


def _swap_in(tmp: Path, out_dir: Path, retire: Retire | None = None) -> None:
    """Rename ``tmp`` to ``out_dir``; a run folder of ours already there is moved aside first (and checked
    again, :func:`_move_aside`), handed to ``retire``, then removed (what ``retire`` did not move away)."""
    old = _move_aside(out_dir, ())
    if old is None:
        os.rename(tmp, out_dir)
        return
    undo = None
    try:
        if retire is not None:
            undo = retire(old, tmp)
        os.rename(tmp, out_dir)
    except BaseException:
        if undo is not None:
            undo()
        os.rename(old, out_dir)
        raise
    shutil.rmtree(old, ignore_errors=True)


@contextlib.contextmanager
def atomic_run_dir(out_dir: Path, *, retire: Retire | None = None) -> Iterator[Path]:
    """Yield a new temporary folder that becomes ``out_dir`` (with its manifest) when the block succeeds.

    ``out_dir`` is checked (:func:`check_replaceable`, with the files' hashes) on entry, again under
    :func:`run_dir_lock` and before it is moved aside for the swap (sizes), and again, with the hashes,
    once moved aside. On an exception the temporary folder
    is removed and ``out_dir`` is left as it was. ``retire`` (:data:`Retire`, e.g.
    :func:`dualarm.run_history.retire`) decides what of an earlier run folder at ``out_dir`` is kept.

    Raises
    ------
    OutDirError
        ``out_dir`` is not ours to replace, or another process is writing it.
    dualarm.files.PathNameError
        ``out_dir`` names no folder of its own (``.``, ``..``, ``/``) or too long a name
        (:func:`dualarm.files.check_name`).
    """
    out_dir = Path(out_dir)
    check_name(out_dir)
    check_replaceable(out_dir)               # before the lock too: a refusal creates nothing, not even a lock file
    with run_dir_lock(out_dir):
        check_replaceable(out_dir, hashes=False)
        _remove_leftovers(out_dir)
        tmp = temporary_name(out_dir, "tmp")
        os.mkdir(tmp)                        # mode 0777 minus the umask
        try:
            yield tmp
            write_manifest(tmp, files_under(tmp))
            _swap_in(tmp, out_dir, retire)
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise


def column_names(blocks: Sequence[tuple[str, int]]) -> list[str]:
    """CSV header: ``t``-like size-1 names as is, vectors as ``name[1]..name[n]`` (1-based)."""
    names: list[str] = []
    for name, size in blocks:
        names += [name] if size == 1 else [f"{name}[{i}]" for i in range(1, size + 1)]
    return names


def write_timeseries(path: Path, header: Sequence[str], data: np.ndarray, *, inside: Path | None = None) -> Path:
    """One controller's timeseries as CSV (``%.12g``: more digits than any signal's accuracy); ``inside``: the
    folder of ours holding ``path`` (:func:`dualarm.files.atomic_file`), as for every writer here."""
    buf = io.StringIO()
    np.savetxt(buf, data, delimiter=",", header=",".join(header), comments="", fmt="%.12g")
    return write_text(path, buf.getvalue(), inside=inside)


def write_config(path: Path, resolved: Mapping, *, inside: Path | None = None) -> Path:
    """``config.yaml``: the resolved config, loadable again with ``dualarm.config.load_raw``."""
    from dualarm.config.loading import SafeDumper   # here: see manifest_entries
    return write_text(path, yaml.dump(dict(resolved), Dumper=SafeDumper, sort_keys=False, allow_unicode=True),
                      inside=inside)


def write_json(path: Path, obj: object, *, inside: Path | None = None) -> Path:
    """Pretty JSON (NaN written as null is not JSON's job: callers pass finite numbers or None)."""
    return write_text(path, json.dumps(obj, indent=2, allow_nan=False) + "\n", inside=inside)


def metrics_rows(metrics: Mapping) -> tuple[list[str], list[list[object]]]:
    """``metrics.csv`` content: one row per controller."""
    header = ["controller", "status", "t_end"]
    header += [f"rmse_{a}" for a in AXES] + [f"max_abs_error_{a}" for a in AXES]
    header += ["rms_torque", "rms_internal_force"] + [f"improvement_pct_{a}" for a in AXES]
    header += ["window_t0", "window_t1"] + [f"window_rmse_{a}" for a in AXES] + [f"window_max_abs_error_{a}" for a in AXES]
    header += [f"window_improvement_pct_{a}" for a in AXES] + ["error"]
    rows = []
    for name, m in metrics["controllers"].items():
        imp = metrics["improvement_pct"].get(name) or {}
        wimp = metrics.get("improvement_pct_window", {}).get(name) or {}
        w = m["window"]
        rows.append([name, m["status"], m["t_end"], *(m["rmse"][a] for a in AXES),
                     *(m["max_abs_error"][a] for a in AXES), m["rms_torque"], m["rms_internal_force"],
                     *(imp.get(a, "") for a in AXES), *w["t"], *(w["rmse"][a] for a in AXES),
                     *(w["max_abs_error"][a] for a in AXES), *(wimp.get(a, "") for a in AXES), m["error"] or ""])
    return header, rows


def write_metrics_csv(path: Path, metrics: Mapping, *, inside: Path | None = None) -> Path:
    """``metrics.csv``: one row per controller (improvement columns empty for the baseline)."""
    header, rows = metrics_rows(metrics)
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(header)
    writer.writerows(rows)
    return write_text(path, buf.getvalue(), inside=inside)


class RunDirError(ValueError):
    """A folder is not a readable run folder (a file is missing, damaged or malformed)."""
