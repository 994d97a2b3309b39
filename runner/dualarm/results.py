"""Run folders: written whole into a temporary sibling, marked as ours by a manifest, swapped in under a lock.

Layout (the brief's run-directory format)::

    config.yaml, versions.json, timeseries/<controller>.csv, metrics.json, metrics.csv,
    report.md, plots/*.png, animation.gif, manifest.json (written last)

``manifest.json`` is the marker of a run folder written by dualarm: ``{"written_by": "dualarm",
"files": {path: size}}`` lists every file we wrote (relative POSIX path, size in bytes), which
also tells a damaged folder (a listed file missing or of another size, :func:`damage`).
:func:`atomic_run_dir` only ever replaces a folder that is absent, empty, or carries our
manifest *and holds nothing but the files it lists*; anything else at the target (a file, a
link, a folder with a user's files, a run folder to which the user added a file) is refused
with :class:`OutDirError`, nothing touched. The new folder is built in ``.<name>.tmp-<hex>``
next to the target and renamed into place in one step (an old run folder of ours is renamed
aside first, then removed), all under an exclusive ``fcntl.flock`` on the sibling lock file
``.<name>.lock`` (removed on release); a second writer is refused at once rather than made to
wait (``OutDirError`` naming the lock). A reader never sees
a half-written folder; after an exception (Ctrl-C, SIGTERM, a failed write) the temporary
folder is removed, and temporaries of writers killed outright are removed by the next writer
under the lock. Folders and files are created with the default modes, so the umask decides
their permissions. Single files are written with :func:`write_text_atomic` (a unique
temporary name in the same folder, then ``os.replace``).
"""

from __future__ import annotations

import contextlib
import csv
import errno
import fcntl
import io
import json
import os
import secrets
import shutil
from collections.abc import Iterable, Iterator, Mapping, Sequence
from pathlib import Path, PurePosixPath

import numpy as np
import yaml

from dualarm.config.loading import SafeDumper
from dualarm.metrics import AXES

MANIFEST = "manifest.json"
WRITTEN_BY = "dualarm"
#: Files an out-folder error message names before "and N more".
LISTED_FILES = 5


class OutDirError(Exception):
    """An output folder cannot be written: something not ours is there, or another process holds it."""


def unique_sibling(path: Path, kind: str) -> Path:
    """``.<name>.<kind>-<hex>`` next to ``path`` (not created)."""
    return path.with_name(f".{path.name}.{kind}-{secrets.token_hex(6)}")


def write_text_atomic(path: Path, text: str) -> Path:
    """Write ``text`` to ``path`` through a unique temporary file in the same folder and ``os.replace``.

    Readers see the old file or the whole new one, never a part. The file gets mode 0666 minus
    the umask (the temporary is created with ``O_EXCL``, so two writers never share it).
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = unique_sibling(path, "tmp")
    try:
        with open(tmp, "x", encoding="utf-8", newline="") as f:
            f.write(text)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
    return path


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


def read_manifest(folder: Path) -> dict[str, int] | None:
    """The files (relative path -> size in bytes) our manifest in ``folder`` lists, or None if it has
    no valid manifest of ours."""
    try:
        data = json.loads((Path(folder) / MANIFEST).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    files = data.get("files") if isinstance(data, dict) else None
    if data.get("written_by") != WRITTEN_BY or not isinstance(files, dict) \
            or not all(isinstance(k, str) and _inside(k) and type(v) is int for k, v in files.items()):
        return None
    return files


def _inside(name: str) -> bool:
    """True for a relative path that stays inside its folder (no "..", not absolute): what we list."""
    parts = PurePosixPath(name).parts
    return bool(parts) and not PurePosixPath(name).is_absolute() and ".." not in parts and "\0" not in name


def write_manifest(folder: Path, files: Iterable[str]) -> Path:
    """Mark ``folder`` as a run folder of ours listing ``files`` with their sizes (atomically; write it last)."""
    folder = Path(folder)
    sizes = {name: (folder / name).lstat().st_size for name in sorted(files)}
    return write_json(folder / MANIFEST, {"written_by": WRITTEN_BY, "files": sizes})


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


def _listing(names: Iterable[str]) -> str:
    names = sorted(names)
    shown = ", ".join(names[:LISTED_FILES])
    return shown + (f" and {len(names) - LISTED_FILES} more" if len(names) > LISTED_FILES else "")


def check_replaceable(out_dir: Path) -> None:
    """Raise :class:`OutDirError` unless ``out_dir`` is absent, an empty folder, or a run folder of ours
    holding only the files its manifest lists."""
    out_dir = Path(out_dir)
    if not os.path.lexists(out_dir):
        return
    if out_dir.is_symlink() or not out_dir.is_dir():
        kind = "a symbolic link" if out_dir.is_symlink() else "not a folder"
        raise OutDirError(f"{out_dir} exists and is {kind}; nothing was written (choose another --out)")
    own = read_manifest(out_dir)
    if own is None and any(out_dir.iterdir()):
        raise OutDirError(f"{out_dir} exists and is not a run folder written by dualarm (no valid {MANIFEST}); "
                          "nothing was written (choose a new or empty folder for --out)")
    extra = files_under(out_dir) - set(own or ())
    if extra:
        raise OutDirError(f"{out_dir} holds files dualarm did not write ({_listing(extra)}); nothing was written "
                          "(move them out of the folder or choose another --out)")


@contextlib.contextmanager
def run_dir_lock(out_dir: Path) -> Iterator[None]:
    """Hold the exclusive lock of ``out_dir`` (``fcntl.flock`` on ``.<name>.lock`` beside it).

    Refuses at once with :class:`OutDirError` if another process holds it. The lock file is removed
    on release; a waiter that opened it before then finds, after locking, that the path no longer
    names its file and starts again, so removal never lets two holders in.
    """
    out_dir = Path(out_dir)
    lock = out_dir.with_name(f".{out_dir.name}.lock")
    try:
        out_dir.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutDirError(f"cannot create the folder {out_dir.parent}: {exc.strerror}") from None
    while True:
        fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o666)
        held = False
        try:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as exc:
                if exc.errno not in (errno.EWOULDBLOCK, errno.EAGAIN):
                    raise
                raise OutDirError(f"another dualarm process is writing {out_dir} (it holds {lock}); "
                                  "wait for it to finish or choose another --out") from None
            held = True
            try:
                same = os.stat(lock).st_ino == os.fstat(fd).st_ino
            except FileNotFoundError:
                same = False
            if same:
                break
            held = False   # the holder before us removed that file: start again on a new one
        except BaseException:
            # Interrupted (Ctrl-C, SIGTERM) or refused before the lock was ours to use: a lock we hold
            # is released with its file, as on a normal exit; one we do not hold is left to its holder.
            if held:
                with contextlib.suppress(FileNotFoundError):
                    os.unlink(lock)
            os.close(fd)
            raise
        os.close(fd)
    try:
        yield
    finally:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(lock)
        os.close(fd)


def _remove_leftovers(out_dir: Path) -> None:
    """Temporary siblings of ``out_dir`` left by writers that were killed outright (call under the lock)."""
    for kind in ("tmp", "old"):
        for stale in out_dir.parent.glob(f".{out_dir.name}.{kind}-*"):
            if stale.is_dir() and not stale.is_symlink():
                shutil.rmtree(stale, ignore_errors=True)


def _swap_in(tmp: Path, out_dir: Path) -> None:
    """Rename ``tmp`` to ``out_dir``; a folder already there is renamed aside first and removed after."""
    if not os.path.lexists(out_dir):
        os.rename(tmp, out_dir)
        return
    old = unique_sibling(out_dir, "old")
    os.rename(out_dir, old)
    try:
        os.rename(tmp, out_dir)
    except BaseException:
        os.rename(old, out_dir)
        raise
    shutil.rmtree(old, ignore_errors=True)


@contextlib.contextmanager
def atomic_run_dir(out_dir: Path) -> Iterator[Path]:
    """Yield a new temporary folder that becomes ``out_dir`` (with its manifest) when the block succeeds.

    ``out_dir`` is checked (:func:`check_replaceable`) on entry, again under :func:`run_dir_lock`,
    and again before the swap. On an exception the temporary folder is removed and ``out_dir`` is
    left as it was.

    Raises
    ------
    OutDirError
        ``out_dir`` is not ours to replace, or another process is writing it.
    """
    out_dir = Path(out_dir)
    check_replaceable(out_dir)               # before the lock too: a refusal creates nothing, not even a lock file
    with run_dir_lock(out_dir):
        check_replaceable(out_dir)
        _remove_leftovers(out_dir)
        tmp = unique_sibling(out_dir, "tmp")
        os.mkdir(tmp)                        # mode 0777 minus the umask
        try:
            yield tmp
            write_manifest(tmp, files_under(tmp))
            check_replaceable(out_dir)       # the user may have put something there meanwhile
            _swap_in(tmp, out_dir)
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise


def column_names(blocks: Sequence[tuple[str, int]]) -> list[str]:
    """CSV header: ``t``-like size-1 names as is, vectors as ``name[1]..name[n]`` (1-based)."""
    names: list[str] = []
    for name, size in blocks:
        names += [name] if size == 1 else [f"{name}[{i}]" for i in range(1, size + 1)]
    return names


def write_timeseries(path: Path, header: Sequence[str], data: np.ndarray) -> Path:
    """One controller's timeseries as CSV (``%.12g``: more digits than any signal's accuracy)."""
    buf = io.StringIO()
    np.savetxt(buf, data, delimiter=",", header=",".join(header), comments="", fmt="%.12g")
    return write_text_atomic(path, buf.getvalue())


def write_config(path: Path, resolved: Mapping) -> Path:
    """``config.yaml``: the resolved config, loadable again with ``dualarm.config.load_raw``."""
    return write_text_atomic(path, yaml.dump(dict(resolved), Dumper=SafeDumper, sort_keys=False, allow_unicode=True))


def write_json(path: Path, obj: object) -> Path:
    """Pretty JSON (NaN written as null is not JSON's job: callers pass finite numbers or None)."""
    return write_text_atomic(path, json.dumps(obj, indent=2, allow_nan=False) + "\n")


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


def write_metrics_csv(path: Path, metrics: Mapping) -> Path:
    """``metrics.csv``: one row per controller (improvement columns empty for the baseline)."""
    header, rows = metrics_rows(metrics)
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(header)
    writer.writerows(rows)
    return write_text_atomic(path, buf.getvalue())


class RunDirError(ValueError):
    """A folder is not a readable run folder (a file is missing, damaged or malformed)."""
