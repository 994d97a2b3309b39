"""Compile the plant's C sources with the system C compiler, and the per-user cache they go to.

The compiler is ``$CC`` (split like a shell word list, e.g. ``CC="ccache gcc"``), else ``cc`` on
``PATH``. Flags: C99, ``-O2``, warnings on (``-Wall -Wextra``), and ``-ffp-contract=off`` so that no
multiply-add is fused: the C then rounds like the Python reference, operation by operation.

The cache (built FMUs, the model library the tests and controllers load) lives in
``$DUALARM_CACHE_DIR``, else ``$XDG_CACHE_HOME/dualarm``, else ``~/.cache/dualarm``: one place per
user that does not move with the working directory.
"""

from __future__ import annotations

import hashlib
import os
import shlex
import shutil
import subprocess
import tempfile
from pathlib import Path
from typing import Mapping, Sequence

#: The plant's C sources: the equations (dualarm_model.c/.h, the point contact's point_contact.c/.h) and the
#: FMI layer (fmi2_functions.c).
NATIVE_DIR = Path(__file__).parent / "native"
MODEL_SOURCES = (NATIVE_DIR / "dualarm_model.c", NATIVE_DIR / "point_contact.c")
MODEL_HEADERS = (NATIVE_DIR / "dualarm_model.h", NATIVE_DIR / "point_contact.h")

CFLAGS = ("-std=c99", "-O2", "-Wall", "-Wextra", "-ffp-contract=off", "-fPIC", "-fvisibility=hidden")


class NativeBuildError(RuntimeError):
    """No C compiler, or the compiler failed (the message carries its output)."""


def cache_dir() -> Path:
    """The per-user cache folder (not created here)."""
    if os.environ.get("DUALARM_CACHE_DIR"):
        return Path(os.environ["DUALARM_CACHE_DIR"])
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "dualarm"


def find_compiler() -> list[str] | None:
    """The C compiler command (``$CC`` or ``cc``), or None if there is none."""
    words = shlex.split(os.environ.get("CC", "")) or ["cc"]
    found = shutil.which(words[0])
    return [found, *words[1:]] if found else None


def require_compiler() -> list[str]:
    """The C compiler command; raises NativeBuildError naming what to install when there is none."""
    compiler = find_compiler()
    if compiler is None:
        wanted = os.environ.get("CC") or "cc"
        raise NativeBuildError(f"no C compiler: {wanted!r} is not on PATH. Install one (Debian/Ubuntu: "
                               "'apt-get install gcc'; Fedora: 'dnf install gcc'; macOS: 'xcode-select --install'), "
                               "or set CC; or build the Python backend with 'dualarm build-fmu --backend python'")
    return compiler


def compile_shared(sources: Sequence[Path | str], out: Path, include_dirs: Sequence[Path] = (),
                   defines: Sequence[str] = (), cwd: Path | None = None, *, compiler: Sequence[str] | None = None,
                   flags: Sequence[str] = (), env: Mapping[str, str] | None = None, record: Path | None = None) -> str:
    """Compile C ``sources`` into the shared library ``out`` (written atomically); returns the compiler's warnings.

    With ``record``, the sha256 of the library built is written there (hex, one line) right after the
    library is renamed into place: the hash :func:`recorded_sha256` checks before the library is used.

    With ``cwd``, the compiler runs there and ``sources`` are names relative to it: no absolute path
    reaches the library, so the same sources give the same bytes wherever they are built.
    ``compiler`` (default :func:`require_compiler`), ``flags`` (after :data:`CFLAGS`) and ``env`` are for
    cross-compilers (:mod:`dualarm_fmu.cross_build`); files the compiler writes beside ``out`` (import
    libraries, debug databases) are discarded.

    Raises
    ------
    NativeBuildError
        If there is no compiler or it fails.
    """
    compiler = list(compiler) if compiler is not None else require_compiler()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    # The linker creates the file with the umask's permissions; a private sibling folder keeps a
    # partial library from ever standing at ``out``, and concurrent builds from sharing a file.
    with tempfile.TemporaryDirectory(prefix=f".{out.name}.", dir=out.parent) as tmp:
        partial = Path(tmp, out.name).resolve()
        cmd = [*compiler, *CFLAGS, *flags, *(f"-I{d}" for d in include_dirs), *(f"-D{d}" for d in defines),
               "-shared", *map(str, sources), "-o", str(partial), "-lm"]
        proc = subprocess.run(cmd, capture_output=True, text=True, cwd=cwd, env=env)
        if proc.returncode != 0:
            raise NativeBuildError(f"the C compiler failed ({shlex.join(cmd)}):\n{proc.stdout}{proc.stderr}")
        digest = Path(tmp, "sha256")
        if record is not None:
            digest.write_text(file_sha256(partial) + "\n")
        os.replace(partial, out)
        if record is not None:
            os.replace(digest, record)
    return proc.stderr


def file_sha256(path: Path) -> str:
    """SHA-256 of a file's bytes, read in chunks."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def recorded_sha256(path: Path, record: Path) -> str | None:
    """The sha256 of the file at ``path`` when it equals the one written in ``record`` when it was built, else
    None (either file missing or unreadable, or the file changed: truncated, overwritten)."""
    try:
        expected = record.read_text(encoding="ascii", errors="replace")[:200].strip()
        found = file_sha256(path)
    except OSError:
        return None
    return found if found == expected else None


def sources_sha256(paths: Sequence[Path], extra: bytes = b"") -> str:
    """SHA-256 of files' names and bytes (and ``extra``): what a cached build is keyed by."""
    h = hashlib.sha256()
    for p in paths:
        h.update(Path(p).name.encode() + b"\0" + Path(p).read_bytes() + b"\0")
    h.update(extra)
    return h.hexdigest()


def cached_library(path: Path, sources: Sequence[Path], include_dirs: Sequence[Path] = (),
                   defines: Sequence[str] = ()) -> tuple[Path, str]:
    """The library ``path`` in the cache compiled from ``sources``, and its sha256, checked before it is used.

    The sha256 of the library as built is kept beside it (``<name>.sha256``). The library is compiled
    when it is missing, and again when its bytes no longer match that record (truncated, overwritten,
    the record missing): a damaged library is rebuilt, never loaded (loading a truncated one kills the
    process with SIGBUS). ``path`` carries the key of the sources (the caller's hash in its name).

    Raises NativeBuildError without a compiler, or when the library still does not match after a rebuild.
    """
    record = path.with_name(path.name + ".sha256")
    found = recorded_sha256(path, record)
    if found is None:
        compile_shared(sources, path, include_dirs=include_dirs, defines=defines, record=record)
        found = recorded_sha256(path, record)
        if found is None:
            raise NativeBuildError(f"{path} does not match its record {record.name} right after it was built "
                                   "(another process replacing it?); try again")
    return path, found


def model_library() -> tuple[Path, str]:
    """The plant's equations as a shared library in the cache (``dualarm_model-<hash of the sources>.so``) and
    its sha256, checked against the one recorded when it was built (:func:`cached_library`).

    Raises NativeBuildError without a compiler.
    """
    digest = sources_sha256([*MODEL_SOURCES, *MODEL_HEADERS], " ".join(CFLAGS).encode())
    return cached_library(cache_dir() / "native" / f"dualarm_model-{digest[:16]}.so", MODEL_SOURCES,
                          include_dirs=[NATIVE_DIR], defines=["DA_EXPORT_MODEL"])
