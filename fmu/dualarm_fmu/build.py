"""Build the ``DualArmPlant`` FMU, only when its sources change: the native backend (C) or the Python one.

Backends
--------
``native`` (default): the plant's equations in C (``dualarm_fmu/native/dualarm_model.c``) and the FMI
layer (``fmi2_functions.c``) compiled by the system C compiler (:mod:`dualarm_fmu.native_build`) into
``binaries/<platform>/DualArmPlant.<so|dylib|dll>``, needing libc and libm only. ``sources/`` carries
every C file (with the generated ``config.h`` and the FMI 2.0 headers) and the model description
lists them in ``SourceFiles``, so a tool on another platform can compile the FMU itself.

``python``: a pythonfmu FMU that runs :mod:`dualarm_fmu.slave` on the copy of the plant package shipped
in ``resources/`` (names unique to the sources' hash: two builds never share a module). It borrows
Python and numpy from its host (fmu/README.md). pythonfmu's builder imports the slave and leaves it in
``sys.modules``, so that step runs in a child process (``python -m dualarm_fmu.build``).

Both: the model description comes from :mod:`dualarm_fmu.model_description`; the GUID is a hash of the
sources, stored in full in ``resources/dualarm_build.json`` with the backend and the sha256 of every
other member as built (``members``); the zip has fixed
timestamps and sorted members, so identical sources give identical FMU bytes (with the same compiler).
``platforms`` (``dualarm build-fmu --platforms all|LIST``): the native FMU with a library for each listed
platform folder, cross-compiled by zig (:mod:`dualarm_fmu.cross_build`); without it, the host's C
compiler builds this machine's library only (the fast everyday build).

A build takes a lock beside its output (``.<name>.lock``, removed afterwards; concurrent builds take
turns), writes an exclusive temporary file beside it and renames it into place
(:func:`dualarm.files.atomic_file`). An existing FMU is rebuilt when its source hash differs or when it
is damaged (:func:`fmu_problem`: an archive breaking :mod:`dualarm_fmu.archive`'s bounds, a member
missing, unlisted or not the bytes the record's sha256 was taken of, e.g. a changed GUID or an overwritten
library). A host loads an FMU with :func:`load_fmu`: the file read once, hashed and checked, so what it
extracts is what it hashed. A path given by the caller (``build-fmu --out PATH``) is replaced only when it
holds an FMU built by dualarm (its build record readable, :func:`build_info`): a file of the user's, a link
or a folder there is refused (:class:`dualarm.files.NotOursError`), nothing written; the cache's own path
is dualarm's, and a damaged file there is rebuilt whatever it holds.

Default location: ``<cache>/fmu/DualArmPlant-<backend>.fmu`` (:func:`dualarm_fmu.native_build.cache_dir`:
``$DUALARM_CACHE_DIR``, else ``$XDG_CACHE_HOME/dualarm``, else ``~/.cache/dualarm``), the same
whatever the working directory.
"""

from __future__ import annotations

import argparse
import hashlib
import io
import json
import os
import shutil
import subprocess
import sys
import tempfile
import zipfile
import zlib
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from typing import BinaryIO, Sequence

import dualarm_plant

from dualarm.files import NotOursError, PathNameError, atomic_file, check_name, environment_line, held_lock
from dualarm_fmu import cross_build, fmi3_description, model_description, native_build, slave
from dualarm_fmu.archive import MAX_TOTAL_BYTES, ArchiveError, check_members, extract, member_sha256, read_member

PLANT_DIR = Path(dualarm_plant.__file__).parent
SLAVE_FILE = Path(slave.__file__)
FMU_DIR = Path(__file__).parent
BUILD_INFO = "resources/dualarm_build.json"
#: Largest build record read (bytes): ours are under 2 KB.
MAX_BUILD_INFO_BYTES = 64 * 2**10
BACKENDS = ("native", "python")
_TAG_LENGTH = 16
_ZIP_TIME = (1980, 1, 1, 0, 0, 0)
#: The C files of the native FMU, in the order they are compiled (config.h is generated): the equations, the
#: FMI-version-neutral instance layer, then the version-neutral model exchange layer and each FMI version's
#: plumbing (FMI 2.0's shared and co-simulation functions, its model exchange ones; FMI 3.0's, in one file).
MODEL_FILES = ("dualarm_model.c", "point_contact.c", "plant_instance.c")
FMI_SOURCES = {2: ("model_exchange.c", "fmi2_functions.c", "fmi2_model_exchange.c"),
               3: ("model_exchange.c", "fmi3_functions.c")}
NATIVE_SOURCES = (*MODEL_FILES, *FMI_SOURCES[2])
NATIVE_HEADERS = ("dualarm_model.h", "point_contact.h", "plant_instance.h", "model_exchange.h")
FMI_PLUMBING_HEADERS = {2: ("fmi2_states.h",), 3: ()}
#: The standard's headers per FMI version, shipped in sources/.
FMI_HEADERS = {2: ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h"),
               3: ("fmi3Functions.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h")}
FMI_VERSIONS = (2, 3)


class FMUBuildError(RuntimeError):
    """The FMU could not be built (the message says why: no compiler, a compiler or pythonfmu error)."""


def _fmi_headers_dir(fmi: int = 2) -> Path:
    """Where the standard's headers of FMI version ``fmi`` are: fmpy's copy of FMI 2.0's, the vendored FMI 3.0
    ones (``native/fmi3/``, from modelica/Reference-FMUs' include/, 2-clause BSD)."""
    if fmi == 3:
        return native_build.NATIVE_DIR / "fmi3"
    import fmpy
    return Path(fmpy.__file__).parent / "c-code"


def native_sources(fmi: int = 2) -> tuple[str, ...]:
    """The C files of the native FMU of FMI version ``fmi``, in compile order."""
    return (*MODEL_FILES, *FMI_SOURCES[fmi])


def platform_folder(fmi: int = 2) -> tuple[str, str]:
    """``binaries/`` folder (of FMI version ``fmi``) and shared-library suffix of this machine."""
    import platform as host
    machine = {"amd64": "x86_64", "arm64": "aarch64"}.get(host.machine().lower(), host.machine().lower())
    if sys.platform.startswith("win"):
        return ("win64" if fmi == 2 else f"{machine}-windows"), ".dll"
    if sys.platform == "darwin":
        return ("darwin64" if fmi == 2 else f"{machine}-darwin"), ".dylib"
    return ("linux64" if fmi == 2 else f"{machine}-linux"), ".so"


def default_path(backend: str = "native", platforms: Sequence[str] | None = None, fmi: int = 2) -> Path:
    """Where ``build_fmu`` puts the FMU of ``backend`` and FMI version ``fmi`` (cross-built for ``platforms``)
    when no path is given."""
    version = "-fmi3" if fmi == 3 else ""
    cross = f"-{'+'.join(platforms)}" if platforms else ""
    return native_build.cache_dir() / "fmu" / f"DualArmPlant-{backend}{version}{cross}.fmu"


def default_backend() -> str:
    """``native`` when a C compiler is available, else ``python`` (with a one-line warning on stderr)."""
    if native_build.find_compiler() is not None:
        return "native"
    print("dualarm: no C compiler ($CC or cc); using the Python FMU backend (install gcc for the native one)",
          file=sys.stderr)
    return "python"


def source_sha256(plant_dir: Path = PLANT_DIR, backend: str = "native", platforms: Sequence[str] | None = None,
                  fmi: int = 2) -> str:
    """SHA-256 of everything that determines the FMU of ``backend`` and FMI version ``fmi`` (its GUID is derived
    from it); with ``platforms``, also the folders, the cross-builder and zig's version."""
    h = hashlib.sha256(f"backend={backend}\0".encode())
    if fmi != 2:   # FMI 2.0's hash as it always was
        h.update(f"fmi={fmi}\0".encode())
        files_extra = [("fmi3_description.py", Path(fmi3_description.__file__))]
    else:
        files_extra = []
    if platforms:
        h.update(f"platforms={','.join(platforms)}\0zig={cross_build.zig_version()}\0".encode())
        h.update(Path(cross_build.__file__).read_bytes())
    files = [(f"plant/{p.relative_to(plant_dir).as_posix()}", p) for p in sorted(plant_dir.rglob("*.py"))
             if "__pycache__" not in p.parts]
    files += [("model_description.py", Path(model_description.__file__)), ("build.py", Path(__file__)), *files_extra]
    if backend == "python":
        files.append(("slave.py", SLAVE_FILE))
        h.update(metadata.version("pythonfmu").encode())
    else:
        files += [(f"native/{p.name}", p) for p in sorted(native_build.NATIVE_DIR.glob("*.[ch]"))]
        files += [(f"fmi/{name}", _fmi_headers_dir(fmi) / name) for name in FMI_HEADERS[fmi]]
        h.update(" ".join(native_build.CFLAGS).encode())
    for name, path in files:
        h.update(name.encode() + b"\0" + path.read_bytes() + b"\0")
    return h.hexdigest()


def fmu_sha256(path: Path) -> str:
    """SHA-256 of the FMU file's bytes."""
    return native_build.file_sha256(path)


def _record(archive: zipfile.ZipFile) -> dict | None:
    """The build record of a checked archive (at most :data:`MAX_BUILD_INFO_BYTES`), or None if it has none."""
    try:
        info = json.loads(read_member(archive, BUILD_INFO, MAX_BUILD_INFO_BYTES))
    except (KeyError, ValueError, RecursionError):   # ArchiveError is a ValueError
        return None
    return info if isinstance(info, dict) and isinstance(info.get("source_sha256"), str) else None


def build_info(path: Path) -> dict | None:
    """The build record inside an FMU built here (source_sha256, backend, members, ...), or None if there is
    none (or the archive breaks :mod:`dualarm_fmu.archive`'s rules)."""
    try:
        with zipfile.ZipFile(path) as z:
            check_members(z)
            return _record(z)
    except (OSError, ArchiveError, zipfile.BadZipFile, zlib.error, EOFError):
        return None


def built_source_sha256(path: Path) -> str | None:
    """The source hash stored in an FMU built here (what identifies its behaviour), or None."""
    info = build_info(path)
    return info["source_sha256"] if info else None


def fmu_problem(path: Path) -> str | None:
    """Why the FMU at ``path`` is unusable, or None if it is intact: missing, not a readable zip, an archive
    breaking :mod:`dualarm_fmu.archive`'s rules (names, sizes, ratio), no build record, a member missing,
    one the record does not list, or one whose bytes differ from those the record's sha256 was taken of
    when it was built (a changed GUID, an overwritten library, a failed CRC)."""
    try:
        with zipfile.ZipFile(path) as z:
            return archive_problem(z)
    except FileNotFoundError:
        return "missing"
    except (OSError, zipfile.BadZipFile, zlib.error, EOFError) as exc:
        return f"not a readable zip file ({exc})"


def archive_problem(z: zipfile.ZipFile) -> str | None:
    """:func:`fmu_problem` of an open archive."""
    try:
        members = {item.filename: item for item in check_members(z) if not item.is_dir()}
    except ArchiveError as exc:
        return str(exc)
    info = _record(z)
    if info is None:
        return f"no build record {BUILD_INFO}"
    expected = {"modelDescription.xml", BUILD_INFO}
    fmi = info.get("fmi", 2)
    if fmi not in FMI_VERSIONS:
        return f"build record names unknown FMI version {fmi!r}"
    if info.get("backend", "python") == "native":
        if isinstance(info.get("platforms"), dict):   # cross-built: every folder it names
            table = cross_build.platforms(fmi)
            unknown = sorted(set(info["platforms"]) - set(table))
            if unknown:
                return f"build record names unknown platforms {unknown}"
            libraries = [f"{folder}/DualArmPlant{table[folder].suffix}" for folder in info["platforms"]]
        else:
            folder, suffix = platform_folder(fmi)
            libraries = [f"{folder}/DualArmPlant{suffix}"]
        expected |= {*(f"binaries/{name}" for name in libraries), *(f"sources/{n}" for n in native_sources(fmi))}
    hashes = info.get("members")
    if not isinstance(hashes, dict):
        return "the build record has no member hashes (built by an older dualarm)"
    missing = sorted((expected | set(hashes)) - set(members))
    if missing:
        return f"members missing: {missing}"
    unlisted = sorted(set(members) - set(hashes) - {BUILD_INFO})
    if unlisted:
        return f"members the build record does not list: {unlisted[:5]}"
    for name, digest in sorted(hashes.items()):
        try:
            found = member_sha256(z, members[name])
        except ArchiveError as exc:
            return str(exc)
        if found != digest:
            return f"member {name} differs from the one built (sha256 {found[:16]}..., {str(digest)[:16]}... when built)"
    return None


class FMUDamaged(ValueError):
    """An FMU failed :func:`archive_problem`'s checks when it was loaded (the message says which)."""


@dataclass(frozen=True)
class LoadedFMU:
    """An FMU file read once and checked: what a host extracts and loads is these bytes.

    Attributes
    ----------
    path : the file read
    archive : the zip over ``data`` (checked by :func:`archive_problem`)
    sha256 : of the file's bytes as read
    info : its build record
    """

    path: Path
    archive: zipfile.ZipFile
    sha256: str
    info: dict


def load_fmu(path: Path) -> LoadedFMU:
    """Read the FMU at ``path`` once (at most :data:`dualarm_fmu.archive.MAX_TOTAL_BYTES`), hash it and check it.

    Raises
    ------
    FMUDamaged
        Missing, unreadable, too large, or failing :func:`archive_problem` (naming the problem).
    """
    path = Path(path)
    try:
        with open(path, "rb") as f:
            data = f.read(MAX_TOTAL_BYTES + 1)
    except OSError as exc:
        raise FMUDamaged(f"{path}: cannot be read ({exc.strerror or exc})") from None
    if len(data) > MAX_TOTAL_BYTES:
        raise FMUDamaged(f"{path}: larger than {MAX_TOTAL_BYTES} bytes")
    try:
        z = zipfile.ZipFile(io.BytesIO(data))
    except (zipfile.BadZipFile, zlib.error, EOFError, OSError) as exc:
        raise FMUDamaged(f"{path}: not a readable zip file ({exc})") from None
    problem = archive_problem(z)
    if problem is not None:
        raise FMUDamaged(f"{path}: {problem}")
    return LoadedFMU(path, z, hashlib.sha256(data).hexdigest(), _record(z))


def build_fmu(out: Path | None = None, force: bool = False, *, backend: str | None = None,
              plant_dir: Path = PLANT_DIR, platforms: Sequence[str] | None = None, fmi: int = 2) -> Path:
    """Build the FMU at ``out`` unless it is intact and was built from the current sources.

    Parameters
    ----------
    out : Path, optional
        Where the FMU goes (parent folders are created); default :func:`default_path` of the backend.
        A file already there is replaced only if it is an FMU built by dualarm (:func:`check_fmu_target`).
    force : bool
        Rebuild even if the sources did not change.
    backend : "native" | "python", optional
        Default: :func:`default_backend` (native when there is a C compiler).
    plant_dir : Path
        The plant package folder the python backend ships (default: the installed ``dualarm_plant``);
        the native backend always builds the installed package's C sources and tables.
    platforms : sequence of str, optional
        ``binaries/`` folders to cross-build with zig (:data:`dualarm_fmu.cross_build.PLATFORMS`, e.g.
        ``("linux64", "win64", "darwin64")``; FMI 3.0's for ``fmi=3``); native backend only. Default: this
        machine's, by its C compiler.
    fmi : 2 | 3
        FMI version: 2.0 (co-simulation and model exchange; the python backend is 2.0 only) or 3.0 (native:
        co-simulation and model exchange, arrays).

    Returns
    -------
    Path
        ``out``.

    Raises
    ------
    FMUBuildError
        If the backend cannot build (no compiler for ``native``, a compiler or pythonfmu failure).
    NotOursError
        ``out`` holds something dualarm did not build (a file of the user's, a link, a folder).
    dualarm.files.PathNameError
        ``out`` names no file of its own (``.``, ``..``, ``/``) or too long a name.
    """
    if fmi not in FMI_VERSIONS:
        raise ValueError(f"unknown FMI version {fmi!r}; known: 2, 3")
    platforms = _check_platforms(platforms, fmi)
    backend = backend or ("native" if platforms or fmi == 3 else default_backend())
    if backend not in BACKENDS:
        raise ValueError(f"unknown FMU backend {backend!r}; known: {', '.join(BACKENDS)}")
    if backend == "native" and Path(plant_dir) != PLANT_DIR:
        raise ValueError("plant_dir is for the python backend; the native one builds the installed dualarm_plant")
    if platforms and backend != "native":
        raise ValueError("platforms are for the native backend (the python FMU borrows its host's Python)")
    if fmi == 3 and backend != "native":
        raise ValueError("FMI 3.0 is built by the native backend (pythonfmu makes FMI 2.0 FMUs)")
    ours = out is None                    # the cache's path: anything there is ours to rebuild
    out = Path(out) if out is not None else default_path(backend, platforms, fmi)
    check_name(out)
    check_fmu_target(out, cache=ours)
    try:
        digest = source_sha256(plant_dir, backend, platforms, fmi)
    except cross_build.CrossBuildError as exc:
        raise FMUBuildError(str(exc)) from None
    if not force and built_source_sha256(out) == digest and fmu_problem(out) is None:
        return out                        # intact and current: nothing to write (a read-only cache serves)
    out.parent.mkdir(parents=True, exist_ok=True)
    with held_lock(out.with_name(f".{out.name}.lock"), wait=True):
        if not force and built_source_sha256(out) == digest and fmu_problem(out) is None:
            return out
        check_fmu_target(out, cache=ours)   # again under the lock
        with tempfile.TemporaryDirectory(prefix=f".{out.name}.", dir=out.parent) as tmp:
            stage = Path(tmp, "stage")
            stage.mkdir()
            if backend == "native":
                _stage_native(stage, digest, platforms, fmi)
            else:
                _stage_python(stage, Path(tmp), digest, plant_dir)
            info = {"source_sha256": digest, "backend": backend, "dualarm": metadata.version("dualarm"),
                    "members": {p.relative_to(stage).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
                                for p in sorted(stage.rglob("*")) if p.is_file()}}
            if fmi != 2:
                info["fmi"] = fmi
            if platforms:
                table = cross_build.platforms(fmi)
                info["platforms"] = {folder: " ".join(table[folder].targets) for folder in platforms}
                info["zig"] = cross_build.zig_version()
            (stage / BUILD_INFO).parent.mkdir(exist_ok=True)
            (stage / BUILD_INFO).write_text(json.dumps(info, indent=1, sort_keys=True) + "\n")
            with atomic_file(out) as handle:
                _write_zip(stage, handle)
    return out


def check_fmu_target(out: Path, *, cache: bool = False) -> None:
    """Raise :class:`NotOursError` unless ``out`` is absent or a file that dualarm may replace by an FMU.

    Never a folder or a link; outside the cache (``cache`` False: a path the user gave) only a file
    carrying dualarm's build record (:func:`build_info`), so that ``--out thesis.pdf`` keeps the thesis.
    """
    out = Path(out)
    if not os.path.lexists(out):
        return
    if out.is_symlink() or not out.is_file():
        kind = "a symbolic link" if out.is_symlink() else "a folder" if out.is_dir() else "not a regular file"
        raise NotOursError(f"{out} is {kind}; build-fmu writes an FMU file (give a file path, e.g. "
                           f"{out / 'DualArmPlant.fmu' if out.is_dir() else 'DualArmPlant.fmu'}); nothing written")
    if not cache and build_info(out) is None:
        raise NotOursError(f"{out} exists and is not an FMU built by dualarm (no {BUILD_INFO}); it is kept and "
                           "nothing was written (choose another --out)")


def _check_platforms(platforms: Sequence[str] | None, fmi: int = 2) -> tuple[str, ...] | None:
    """``platforms`` (folders of FMI version ``fmi``) in table order, or None for the host build; ValueError
    naming unknown folders."""
    if platforms is None:
        return None
    if isinstance(platforms, str):
        raise TypeError("platforms is a sequence of folder names; parse 'all' or a list with "
                        "dualarm_fmu.cross_build.parse_platforms")
    return cross_build.parse_platforms(",".join(platforms), fmi)


def _write_zip(stage: Path, dest: BinaryIO) -> None:
    """Zip ``stage`` into the file ``dest`` reproducibly: sorted members, fixed time stamps and permissions."""
    with zipfile.ZipFile(dest, "w", zipfile.ZIP_DEFLATED) as z:
        for path in sorted(p for p in stage.rglob("*") if p.is_file()):
            info = zipfile.ZipInfo(path.relative_to(stage).as_posix(), date_time=_ZIP_TIME)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.create_system = 3
            info.external_attr = (0o755 if path.suffix in (".so", ".dylib", ".dll") else 0o644) << 16
            z.writestr(info, path.read_bytes(), compresslevel=9)


def _stage_native(stage: Path, digest: str, platforms: tuple[str, ...] | None = None, fmi: int = 2) -> None:
    """sources/ (C files, config.h, FMI headers; FMI 3.0: buildDescription.xml), binaries/<platform>/ (this
    machine's, or each of ``platforms`` cross-built), modelDescription.xml."""
    sources = stage / "sources"
    sources.mkdir()
    files = native_sources(fmi)
    for name in (*files, *NATIVE_HEADERS, *FMI_PLUMBING_HEADERS[fmi]):
        shutil.copyfile(native_build.NATIVE_DIR / name, sources / name)
    for name in FMI_HEADERS[fmi]:
        shutil.copyfile(_fmi_headers_dir(fmi) / name, sources / name)
    (sources / "config.h").write_text(model_description.config_header(digest, fmi))
    if platforms:
        try:
            cross_build.build_libraries(platforms, files, sources, stage / "binaries", "DualArmPlant", fmi)
        except cross_build.CrossBuildError as exc:
            raise FMUBuildError(str(exc)) from None
    else:
        _compile_host_library(stage, sources, fmi)
    version = metadata.version("dualarm")
    if fmi == 3:
        (sources / "buildDescription.xml").write_bytes(fmi3_description.build_description([*files]))
        description = fmi3_description.model_description(digest, version)
    else:
        description = model_description.native_model_description(digest, version, [*files])
    (stage / "modelDescription.xml").write_bytes(description)


def _compile_host_library(stage: Path, sources: Path, fmi: int = 2) -> None:
    """binaries/<this platform>/DualArmPlant.<suffix> by the host's C compiler."""
    folder, suffix = platform_folder(fmi)
    library = stage / "binaries" / folder / f"DualArmPlant{suffix}"
    try:
        warnings = native_build.compile_shared(native_sources(fmi), library, cwd=sources)
    except native_build.NativeBuildError as exc:
        raise FMUBuildError(str(exc)) from None
    if warnings.strip():
        raise FMUBuildError(f"the C compiler warned (the FMU's C must compile cleanly):\n{warnings}")


def _stage_python(stage: Path, tmp: Path, digest: str, plant_dir: Path) -> None:
    """pythonfmu's FMU (built in a child process), unpacked, with this project's model description."""
    tag = digest[:_TAG_LENGTH]
    src = tmp / "python_src"
    package = src / (slave.PACKAGE_PREFIX + tag)
    shutil.copytree(plant_dir, package, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    script = src / f"{slave.MODULE_PREFIX}{tag}.py"
    shutil.copy2(SLAVE_FILE, script)
    raw = tmp / "raw.fmu"
    # The child imports what this process imports: same interpreter, same -S (no site) flag.
    flags = ["-S"] if sys.flags.no_site else []
    proc = subprocess.run([sys.executable, *flags, "-m", "dualarm_fmu.build", str(script), str(package), str(raw)],
                          cwd=tmp, capture_output=True, text=True)
    if proc.returncode != 0:
        raise FMUBuildError(f"pythonfmu failed to build the FMU:\n{proc.stdout}{proc.stderr}")
    with zipfile.ZipFile(raw) as z:
        extract(z, stage)
    md = stage / "modelDescription.xml"
    md.write_bytes(model_description.complete_python_description(md.read_bytes(), digest))


def _build_with_pythonfmu(script: Path, package: Path, dest: Path) -> None:
    """Run pythonfmu's builder in this (child) process."""
    from pythonfmu.builder import FmuBuilder

    FmuBuilder.build_FMU(script, dest=dest, project_files=[package], canGetAndSetFMUstate=True,
                         canSerializeFMUstate=True)


def variables_markdown() -> str:
    """The FMU's variables as a Markdown table (fmu/README.md carries it; a test keeps it current)."""
    from dualarm_plant import flat

    defaults = flat.flatten(dualarm_plant.PlantConfig())
    rows = ["| Name | Causality | Unit | Default | Meaning |", "|---|---|---|---|---|"]

    def units(us: tuple[str, ...]) -> str:
        return ", ".join(u or "1" for u in us)

    starts = iter(flat.input_starts())
    for causality, signals in (("input", flat.INPUTS), ("output", flat.OUTPUTS)):
        for sig in signals:
            name = sig.key if sig.size == 1 else f"{sig.key}[1..{sig.size}]"
            default = ", ".join(f"{next(starts):.6g}" for _ in range(sig.size)) if causality == "input" else ""
            rows.append(f"| `{name}` | {causality} | {units(sig.units)} | {default} | {sig.description} |")
    for f in flat.FIELDS:
        name = f.stem + ("[" + ",".join(f"1..{len(axis)}" for axis in f.labels) + "]" if f.labels else "")
        index = " x ".join("(" + ", ".join(axis) + ")" for axis in f.labels)
        values = ", ".join(f"{defaults[s.name]:.6g}" for s in f.scalars())
        meaning = f.meaning + (f"; index: {index}" if index else "")
        rows.append(f"| `{name}` | parameter | {units(f.units)} | {values} | {meaning} |")
    return "\n".join(rows) + "\n"


def cli_build_fmu(args: argparse.Namespace) -> int:
    """``dualarm build-fmu [--out PATH] [--force] [--backend native|python] [--fmi 2|3] [--platforms all|LIST]``:
    build if needed, print the path, backend (FMI 3.0 when so, and platforms) and the file's SHA-256."""
    fmi = args.fmi
    if fmi == 3 and args.backend == "python":
        print("build-fmu: --fmi 3 is built by the native backend (pythonfmu makes FMI 2.0 FMUs)", file=sys.stderr)
        return 2
    try:
        platforms = cross_build.parse_platforms(args.platforms, fmi) if args.platforms else None
        if platforms and args.backend == "python":
            raise ValueError("--platforms is for the native backend (the python FMU borrows its host's Python)")
    except ValueError as exc:
        print(f"build-fmu: --platforms: {exc}", file=sys.stderr)
        return 2
    try:
        backend = args.backend or ("native" if platforms or fmi == 3 else default_backend())
        out = Path(args.out) if args.out else default_path(backend, platforms, fmi)
        check_name(out)
        check_fmu_target(out, cache=not args.out)
        fresh = (not args.force and built_source_sha256(out) == source_sha256(backend=backend, platforms=platforms,
                                                                              fmi=fmi)
                 and fmu_problem(out) is None)
        build_fmu(args.out, force=args.force, backend=backend, platforms=platforms, fmi=fmi)
    except (NotOursError, PathNameError) as exc:
        print(f"build-fmu: {exc}", file=sys.stderr)
        return 2
    except (FMUBuildError, cross_build.CrossBuildError) as exc:
        refused = environment_line(str(exc))       # a full or read-only disk: the environment, exit 2
        print(f"build-fmu: {refused or exc}" + (f" (building {out})" if refused else ""), file=sys.stderr)
        return 2 if refused else 1
    where = f"; platforms {', '.join(platforms)}" if platforms else ""
    version = "; FMI 3.0" if fmi == 3 else ""
    print(f"{out} ({'up to date' if fresh else 'built'}; backend {backend}{version}{where}; sha256 {fmu_sha256(out)})")
    if platforms:
        with zipfile.ZipFile(out) as z:
            for item in sorted(z.infolist(), key=lambda i: i.filename):
                if item.filename.startswith("binaries/"):
                    digest = hashlib.sha256(z.read(item)).hexdigest()
                    print(f"  {item.filename}  {item.file_size} bytes, sha256 {digest}")
    return 0


if __name__ == "__main__":
    _script, _package, _dest = sys.argv[1:]
    sys.path.insert(0, str(Path(_package).parent))
    _build_with_pythonfmu(Path(_script), Path(_package), Path(_dest))
