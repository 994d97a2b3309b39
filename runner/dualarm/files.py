"""Every file dualarm writes goes through this module: atomic, exclusive, never through a link.

One way to write a file, used by every writer (run folders, report, plots, animation, metrics, batch
records and summary, the FMU and its cache, ``build-fmu --out``):

- :func:`atomic_file` (and :func:`write_bytes`, :func:`write_text`): the data goes to a temporary
  sibling ``.<name>.tmp-<12 hex>`` created with ``O_CREAT | O_EXCL | O_NOFOLLOW`` (a new file, never
  an existing one or a planted link), then renamed onto the target in one step (``os.replace`` replaces
  a link standing at the target, it never writes through it). On any exception the temporary is removed
  and the target is left as it was. Files get mode 0666 minus the umask.
- ``inside=FOLDER``: the folder dualarm owns (a run folder, its temporary, a batch folder, the cache).
  Every folder between it and the file is opened with ``O_NOFOLLOW`` (created when missing): a link or
  a file standing for one of them raises :class:`NotOursError`, nothing written. Without ``inside`` the
  parent folders are the caller's choice (``--out a/b/c``) and are created as given.
- :func:`held_lock`: an exclusive ``flock`` on a lock file, removed on release (a waiter that opened the
  file before its removal sees it no longer names its file and starts again); :class:`BusyError` when
  another process holds it and ``wait`` is False.
- :func:`check_name`: a path whose last component can take our temporaries (not ``''``, ``.``, ``..``
  or ``/``, short enough for ``.<name>.tmp-<hex>``), checked before anything is written.
- :func:`sha256_file`: what a manifest records of each file (``dualarm.results``).
- :func:`describe_os_error`: the one line ``dualarm`` prints for a file system that refuses (exit 2);
  :func:`environment_line`: that refusal found in a compiler's output.

>>> write_text(run_dir / "plots" / "a.txt", "hi", inside=run_dir)   # doctest: +SKIP
>>> with atomic_file(path) as f:                                      # doctest: +SKIP
...     fig.savefig(f, format="png")
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import hashlib
import os
import re
import secrets
from collections.abc import Iterator
from pathlib import Path
from typing import BinaryIO

#: Characters our temporary and lock names add to a name: ".", ".tmp-" or ".old-" and 12 hex digits.
NAME_OVERHEAD = 1 + 5 + 12
_NAME_MAX = 255
_TEMPORARY = re.compile(r"\..+\.tmp-[0-9a-f]{12}")
_DIR_FLAGS = os.O_RDONLY | os.O_DIRECTORY | getattr(os, "O_CLOEXEC", 0)
_NEW_FILE = os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW | getattr(os, "O_CLOEXEC", 0)


class NotOursError(Exception):
    """A write would go through a link, or over something dualarm did not write; nothing was written."""


class PathNameError(ValueError):
    """A path given to write names no file or folder of its own, or too long a name (:func:`check_name`)."""


class BusyError(NotOursError):
    """Another process holds the lock (its path in ``lock``)."""

    def __init__(self, lock: Path) -> None:
        super().__init__(f"another dualarm process holds {lock}")
        self.lock = lock


def temporary_name(path: Path, kind: str = "tmp") -> Path:
    """``.<name>.<kind>-<12 hex>`` beside ``path`` (not created): a name no other writer picks."""
    return path.with_name(f".{path.name}.{kind}-{secrets.token_hex(6)}")


def is_leftover(path: Path) -> bool:
    """True for a regular file named as :func:`atomic_file`'s temporaries (``.<name>.tmp-<12 hex>``): what a
    writer killed outright (SIGKILL, power loss) leaves; any other exit removes it."""
    return _TEMPORARY.fullmatch(Path(path).name) is not None and Path(path).is_file() and not Path(path).is_symlink()


def check_name(path: Path, what: str = "--out") -> None:
    """Raise :class:`PathNameError` unless the last component of ``path`` names a file or folder that our
    temporaries can stand beside.

    Refused: ``''`` (``.``, ``/``), ``..`` (``x/..`` would name ``x``'s parent), and names too long for
    ``.<name>.tmp-<hex>`` (255 bytes at most on the usual file systems).
    """
    name = Path(path).name
    if name in ("", ".", ".."):
        raise PathNameError(f"{what} {path}: names no file or folder of its own (give a path like reports/NAME)")
    size = len(os.fsencode(name))
    if size + NAME_OVERHEAD > _NAME_MAX:
        raise PathNameError(f"{what} {path}: the name is {size} bytes long; at most {_NAME_MAX - NAME_OVERHEAD} "
                            "(the file system's limit less our temporary names)")


def open_folder(folder: Path, *, inside: Path | None = None, create: bool = True) -> int:
    """A file descriptor of ``folder`` (close it), created when missing if ``create``.

    With ``inside`` (created if missing and ``create``), ``folder`` must be ``inside`` or below it, and
    every folder below ``inside`` is opened without following a link (:class:`NotOursError` for a link
    or a file in the way).
    """
    folder = Path(folder)
    if inside is None:
        if create:
            folder.mkdir(parents=True, exist_ok=True)
        return os.open(folder, _DIR_FLAGS)
    inside = Path(inside)
    parts = folder.relative_to(inside).parts
    if ".." in parts:
        raise ValueError(f"{folder} is not inside {inside}")
    if create:
        inside.mkdir(parents=True, exist_ok=True)
    fd = os.open(inside, _DIR_FLAGS)
    try:
        where = inside
        for part in parts:
            where = where / part
            try:
                step = os.open(part, _DIR_FLAGS | os.O_NOFOLLOW, dir_fd=fd)
            except FileNotFoundError:
                if not create:
                    raise
                with contextlib.suppress(FileExistsError):
                    os.mkdir(part, 0o777, dir_fd=fd)
                step = _open_below(fd, part, where)
            except OSError as exc:
                _raise_if_not_a_folder(exc, where)
                raise
            os.close(fd)
            fd = step
    except BaseException:
        os.close(fd)
        raise
    return fd


def _open_below(fd: int, part: str, where: Path) -> int:
    try:
        return os.open(part, _DIR_FLAGS | os.O_NOFOLLOW, dir_fd=fd)
    except OSError as exc:
        _raise_if_not_a_folder(exc, where)
        raise


def _raise_if_not_a_folder(exc: OSError, where: Path) -> None:
    if exc.errno in (errno.ELOOP, errno.ENOTDIR):
        raise NotOursError(f"{where} is a symbolic link or not a folder; dualarm writes only into folders "
                           "of its own (nothing written there; remove or rename it)") from None


@contextlib.contextmanager
def atomic_file(path: Path, *, inside: Path | None = None) -> Iterator[BinaryIO]:
    """Yield a new binary file that replaces ``path`` when the block ends without an exception.

    Parameters
    ----------
    path : the file to write (whatever stands there, a file or a link, is replaced, never written through)
    inside : the folder dualarm owns that holds ``path``: no folder below it may be a link (module docstring)

    Raises
    ------
    NotOursError
        A folder between ``inside`` and ``path`` is a link or a file.
    OSError
        The file system refused (read-only, full, permissions, a name too long): nothing is left behind.
    """
    path = Path(path)
    fd_dir = open_folder(path.parent, inside=inside)
    try:
        while True:
            tmp = temporary_name(path).name
            try:
                fd = os.open(tmp, _NEW_FILE, 0o666, dir_fd=fd_dir)
                break
            except FileExistsError:
                continue
            except OSError as exc:   # named by the file meant, not by its temporary relative to the folder
                raise OSError(exc.errno, exc.strerror, str(path)) from None
        try:
            with os.fdopen(fd, "wb") as handle:
                yield handle
            os.replace(tmp, path.name, src_dir_fd=fd_dir, dst_dir_fd=fd_dir)
        except BaseException as exc:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(tmp, dir_fd=fd_dir)
            if isinstance(exc, OSError) and exc.errno is not None and exc.filename in (None, tmp):
                raise OSError(exc.errno, exc.strerror, str(path)) from None   # the file meant, not its temporary
            raise
    finally:
        os.close(fd_dir)


def write_bytes(path: Path, data: bytes, *, inside: Path | None = None) -> Path:
    """Write ``data`` to ``path`` atomically (:func:`atomic_file`); returns ``path``."""
    with atomic_file(path, inside=inside) as handle:
        handle.write(data)
    return Path(path)


def write_text(path: Path, text: str, *, inside: Path | None = None) -> Path:
    """Write ``text`` as UTF-8 (newlines as given) to ``path`` atomically (:func:`atomic_file`); returns ``path``."""
    return write_bytes(path, text.encode("utf-8"), inside=inside)


def sha256_file(path: Path) -> str:
    """SHA-256 of a file's bytes (hex), read without following a link at ``path``."""
    h = hashlib.sha256()
    fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW | getattr(os, "O_CLOEXEC", 0))
    with os.fdopen(fd, "rb") as handle:
        for chunk in iter(lambda: handle.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


_HINTS = {errno.ENOSPC: "the disk is full or out of inodes", errno.EDQUOT: "over the disk quota",
          errno.EROFS: "a read-only file system", errno.EACCES: "no permission", errno.EPERM: "not permitted",
          errno.ENAMETOOLONG: "a name too long for the file system",
          errno.ENOTDIR: "a file stands where a folder is needed", errno.EEXIST: "a file stands where a folder is needed",
          errno.EISDIR: "a folder stands where a file is needed"}


def describe_os_error(exc: OSError) -> str:
    """One line for an error of the file system: the paths involved, its reason and what it means.

    >>> describe_os_error(OSError(28, "No space left on device", "out/a.csv"))
    'out/a.csv: No space left on device (the disk is full or out of inodes)'
    """
    paths = " -> ".join(str(p) for p in (exc.filename, exc.filename2) if p is not None)
    reason = exc.strerror or str(exc) or type(exc).__name__
    hint = _HINTS.get(exc.errno)
    shown = hint is not None and reason.lower() not in hint.lower()
    return (f"{paths}: " if paths else "") + reason + (f" ({hint})" if shown else "")


def environment_line(text: str) -> str | None:
    """The first line of a tool's output (a compiler's, a linker's) that reports one of the file system's
    refusals above (``No space left on device``, ``Read-only file system``, ...), or None."""
    reasons = [os.strerror(code) for code in _HINTS]
    return next((line.strip() for line in text.splitlines() if any(r in line for r in reasons)), None)


@contextlib.contextmanager
def held_lock(lock: Path, *, wait: bool = False) -> Iterator[None]:
    """Hold an exclusive ``flock`` on the file ``lock`` (created), removed on release.

    ``wait=False`` raises :class:`BusyError` at once when another process holds it; ``wait=True``
    takes turns. Removing the file on release never lets two holders in: a process that opened it
    before the removal finds, once it has the lock, that the path no longer names its file, and
    starts again. The lock file is created without following a link (a link there, or a file that holds
    data, is refused with :class:`NotOursError`: lock files of ours are empty).
    """
    lock = Path(lock)
    while True:
        try:
            fd = os.open(lock, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | getattr(os, "O_CLOEXEC", 0), 0o666)
        except OSError as exc:
            if exc.errno == errno.ELOOP:
                raise NotOursError(f"{lock} is a symbolic link; dualarm's lock files are its own "
                                   "(remove the link)") from None
            raise
        held = False
        try:
            if os.fstat(fd).st_size:          # ours are always empty: a file of the user's by that name stays
                raise NotOursError(f"{lock} is not a lock file of dualarm's (it holds data); nothing written "
                                   "(move it away)")
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | (0 if wait else fcntl.LOCK_NB))
            except OSError as exc:
                if exc.errno not in (errno.EWOULDBLOCK, errno.EAGAIN):
                    raise
                raise BusyError(lock) from None
            held = True
            try:
                same = os.stat(lock, follow_symlinks=False).st_ino == os.fstat(fd).st_ino
            except FileNotFoundError:
                same = False
            if same:
                break
            held = False   # the holder before us removed that file: start again on a new one
        except BaseException:
            # Interrupted or refused before the lock was ours to use: a lock we hold is released with
            # its file, as on a normal exit; one we do not hold is left to its holder.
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
