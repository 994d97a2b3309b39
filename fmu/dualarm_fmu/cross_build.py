"""Cross-compile the native FMU's library for every desktop platform with zig (PyPI ``ziglang``).

``dualarm build-fmu --platforms all`` (or a list of folders) fills the FMU's ``binaries/<folder>/``
from this one machine: ``zig cc`` compiles the same ``sources/`` with the same flags as the host build
(:data:`dualarm_fmu.native_build.CFLAGS`) for each target of :data:`PLATFORMS`, all targets at once
(as many processes as cores). The table is (FMI version, folder, zig targets):

- FMI 2.0: ``linux64`` (x86_64), ``win64``, ``darwin64``: one universal dylib holding x86_64 and
  arm64 (FMI 2.0 names no folder for Apple silicon; hosts there load ``darwin64``).
- FMI 3.0: ``x86_64-linux``, ``aarch64-linux``, ``x86_64-windows``, ``x86_64-darwin``, ``aarch64-darwin``,
  one architecture each, as the standard names them.

Targets: glibc 2.17 symbol versions (any glibc Linux since 2012, as manylinux2014), Windows with the
Universal CRT (part of Windows 10 and later), macOS 10.13 on x86_64 and 11.0 on arm64 (the first macOS
for Apple silicon). Each library needs only the system's C library (and libm on Linux).

Reproducible: identical sources and zig version give identical bytes, on any machine and in any folder.

- ``-s``: no debug information, so no path and no PDB (a PE with a CodeView entry names its PDB's path).
- PE: zig's linker writes a hash of the image as its time stamp (a ``REPRO`` debug entry, lld's
  ``/Brepro``), never the clock.
- Mach-O: ``-install_name @rpath/DualArmPlant.dylib``: without it the install name is the output's
  (temporary, absolute) path, and the UUID, a hash of the image, changes with it. The arm64 slice carries
  the ad-hoc code signature that Apple silicon requires (zig's linker writes it; page hashes only).
- zig's global cache (the C libraries and CRT it builds once per target and flags: the first Windows
  build takes about 100 s of CPU) is ``$ZIG_GLOBAL_CACHE_DIR``, else ``<cache>/zig``; each build compiles
  the sources afresh in its own local cache, so a build is never a copy of an earlier one's objects.
"""

from __future__ import annotations

import importlib.util
import os
import shlex
import struct
import subprocess
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Sequence

from dualarm_fmu import native_build


@dataclass(frozen=True)
class Platform:
    """One ``binaries/`` folder of an FMI version and the zig targets whose libraries it holds."""

    fmi: int                  #: FMI major version (2 or 3) whose folder this is
    folder: str               #: the standard's folder name, ``binaries/<folder>/``
    targets: tuple[str, ...]  #: zig targets; several are joined into one universal Mach-O
    suffix: str               #: shared-library suffix: .so, .dll, .dylib


_LINUX_X86_64, _LINUX_AARCH64 = "x86_64-linux-gnu.2.17", "aarch64-linux-gnu.2.17"
_WINDOWS_X86_64 = "x86_64-windows-gnu"
_MACOS_X86_64, _MACOS_ARM64 = "x86_64-macos.10.13", "aarch64-macos.11.0"

#: Every platform the FMU can carry, per FMI version, in the order ``all`` builds them.
PLATFORMS = (
    Platform(2, "linux64", (_LINUX_X86_64,), ".so"),
    Platform(2, "win64", (_WINDOWS_X86_64,), ".dll"),
    Platform(2, "darwin64", (_MACOS_X86_64, _MACOS_ARM64), ".dylib"),
    Platform(3, "x86_64-linux", (_LINUX_X86_64,), ".so"),
    Platform(3, "aarch64-linux", (_LINUX_AARCH64,), ".so"),
    Platform(3, "x86_64-windows", (_WINDOWS_X86_64,), ".dll"),
    Platform(3, "x86_64-darwin", (_MACOS_X86_64,), ".dylib"),
    Platform(3, "aarch64-darwin", (_MACOS_ARM64,), ".dylib"),
)

#: Flags after CFLAGS, by target kind (see the module docstring for why each makes the bytes reproducible).
COMMON_FLAGS = ("-s",)
DARWIN_FLAGS = ("-Wl,-install_name,@rpath/{library}",)

_MACHO_MAGIC_64 = 0xFEEDFACF
_FAT_MAGIC = 0xCAFEBABE
#: Slices of a universal binary start at 16 KiB boundaries (arm64's page size; a multiple of x86_64's).
FAT_ALIGN = 14


class CrossBuildError(RuntimeError):
    """zig is not installed or does not run, or a cross-compile failed or warned (the message says which)."""


def platforms(fmi: int = 2) -> dict[str, Platform]:
    """The platforms of FMI version ``fmi``, by folder name."""
    return {p.folder: p for p in PLATFORMS if p.fmi == fmi}


def parse_platforms(text: str, fmi: int = 2) -> tuple[str, ...]:
    """``all`` or a comma-separated list of folder names -> the folders in table order.

    Raises ValueError naming every unknown name and the known ones.
    """
    known = platforms(fmi)
    names = [n.strip() for n in text.split(",") if n.strip()]
    if names == ["all"]:
        return tuple(known)
    unknown = [n for n in names if n not in known]
    if unknown or not names:
        raise ValueError(f"unknown platform(s) {', '.join(unknown) or repr(text)} for FMI {fmi}.0; "
                         f"known: all, {', '.join(known)}")
    return tuple(f for f in known if f in names)


def zig_command() -> list[str]:
    """The command that runs zig: the ``ziglang`` package's (``python -m ziglang``)."""
    if importlib.util.find_spec("ziglang") is None:
        raise CrossBuildError("cross-building needs zig from PyPI: pip install 'dualarm[cross]' (the ziglang package)")
    return [sys.executable, "-m", "ziglang"]


@lru_cache(maxsize=1)
def zig_version() -> str:
    """zig's version, e.g. ``0.17.1`` (part of the FMU's source hash: another zig gives other bytes)."""
    proc = subprocess.run([*zig_command(), "version"], capture_output=True, text=True)
    if proc.returncode != 0:
        raise CrossBuildError(f"zig does not run ({shlex.join(zig_command())} version):\n{proc.stderr}")
    return proc.stdout.strip()


def zig_environment(local_cache: Path) -> dict[str, str]:
    """The environment zig runs in: its global cache ``$ZIG_GLOBAL_CACHE_DIR``, else ``<cache>/zig`` (made
    here), and ``local_cache`` for the objects of this compile."""
    cache = Path(os.environ.get("ZIG_GLOBAL_CACHE_DIR") or native_build.cache_dir() / "zig")
    cache.mkdir(parents=True, exist_ok=True)
    return {**os.environ, "ZIG_GLOBAL_CACHE_DIR": str(cache), "ZIG_LOCAL_CACHE_DIR": str(local_cache)}


def target_flags(target: str, library: str) -> tuple[str, ...]:
    """The flags after CFLAGS for one zig target, building ``library`` (its file name)."""
    darwin = tuple(f.format(library=library) for f in DARWIN_FLAGS) if "-macos" in target else ()
    return (*COMMON_FLAGS, *darwin)


def build_libraries(folders: Sequence[str], sources: Sequence[str], cwd: Path, dest: Path, name: str,
                    fmi: int = 2) -> dict[str, Path]:
    """Cross-compile ``sources`` (names relative to ``cwd``) for each platform folder into
    ``dest/<folder>/<name><suffix>``; every target compiles at once, one process per core.

    Returns folder -> library path. Raises CrossBuildError if zig is missing, a compile fails or warns.
    """
    table = platforms(fmi)
    jobs = [(table[f], target) for f in folders for target in table[f].targets]
    compiler = [*zig_command(), "cc"]
    with tempfile.TemporaryDirectory(prefix="dualarm-cross-") as tmp:
        def compile_one(job: tuple[Platform, str]) -> Path:
            platform, target = job
            library = f"{name}{platform.suffix}"
            out = Path(tmp, target, library)
            env = zig_environment(Path(tmp, target, "cache"))
            try:
                warnings = native_build.compile_shared(sources, out, cwd=cwd, compiler=[*compiler, "-target", target],
                                                       flags=target_flags(target, library), env=env)
            except native_build.NativeBuildError as exc:
                raise CrossBuildError(f"{platform.folder} ({target}): {exc}") from None
            if warnings.strip():
                raise CrossBuildError(f"{platform.folder} ({target}): the compiler warned (the FMU's C must "
                                      f"compile cleanly):\n{warnings}")
            return out

        # The slowest first: a cold cache builds Windows' C runtime (~100 s) while the rest compile.
        order = sorted(jobs, key=lambda job: not job[1].endswith("-windows-gnu"))
        with ThreadPoolExecutor(max_workers=max(1, min(len(order), os.cpu_count() or 1))) as pool:
            built = dict(zip(order, pool.map(compile_one, order)))
        result = {}
        for folder in folders:
            platform = table[folder]
            slices = [built[(platform, t)].read_bytes() for t in platform.targets]
            path = dest / folder / f"{name}{platform.suffix}"
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_bytes(slices[0] if len(slices) == 1 else universal_macho(slices))
            path.chmod(0o755)
            result[folder] = path
    return result


def universal_macho(slices: Sequence[bytes]) -> bytes:
    """A universal (fat) Mach-O file holding thin 64-bit Mach-O ``slices`` (what Apple's ``lipo -create`` writes).

    The big-endian fat header (magic, count), one ``fat_arch`` per slice (CPU type and subtype read from
    the slice, offset, size, alignment 2^14), then each slice at the next 16 KiB boundary (zeros between).
    """
    count = len(slices)
    align = 1 << FAT_ALIGN
    offset = -(-(8 + 20 * count) // align) * align
    header, body = [struct.pack(">II", _FAT_MAGIC, count)], []
    for data in slices:
        magic, cputype, cpusubtype = struct.unpack_from("<IiI", data)
        if magic != _MACHO_MAGIC_64:
            raise ValueError("a slice of a universal Mach-O must be a thin little-endian 64-bit Mach-O")
        header.append(struct.pack(">iIIII", cputype, cpusubtype, offset, len(data), FAT_ALIGN))
        body.append(data)
        offset += -(-len(data) // align) * align
    out = bytearray(b"".join(header))
    for data in body:
        out += bytes(-len(out) % align) + data
    return bytes(out)
