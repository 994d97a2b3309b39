"""``dualarm build-fmu --platforms all``: one FMU with linux64, win64 and darwin64 (universal x86_64 + arm64)
binaries cross-built by zig, checked here without those platforms.

- Byte-reproducible: a second build (its sources compiled afresh) gives the same FMU and library bytes.
- Each binary read as its platform's loader would: the ELF with binutils (``readelf``, ``nm``), the PE
  DLL with ``pefile``, the universal Mach-O with ``macholib`` (slices, load commands, symbol table), its
  export trie and the arm64 slice's code-signature page hashes by the small readers below. Exports: the
  fmi2* functions only; imports: the system's C library only.
- Run: the linux64 library by the C host here; the win64 DLL by the same host cross-built for Windows,
  under wine (Debian's ``wine64``); an aarch64-linux library (FMI 3.0's folder, from the same table and
  sources) by the host cross-built for aarch64, under qemu-user (Debian's ``qemu-user``, glibc from
  ``libc6-arm64-cross``). Each is held to the x86_64 results within :data:`RTOL`.

The darwin64 slices cannot run here: their checks are static.
"""

from __future__ import annotations

import hashlib
import os
import re
import shutil
import struct
import subprocess
import zipfile
from pathlib import Path

import fmpy
import numpy as np
import pytest
from fmpy import read_model_description, supported_platforms
from fmpy.validation import validate_fmu
from fmu_host_io import SOURCE, Unpacked, compile_host, host_numbers, host_stdin

from dualarm.cli import main
from dualarm_fmu import cross_build, native_build
from dualarm_fmu.build import NATIVE_SOURCES, build_fmu, build_info, fmu_problem, fmu_sha256

#: Minutes of cold zig builds, wine and qemu: run with `pytest -m slow` (pyproject.toml).
pytestmark = pytest.mark.slow

pytest.importorskip("ziglang", reason="cross-building needs zig: pip install 'dualarm[cross]'")

ALL = cross_build.parse_platforms("all")
H = 1e-3
STEPS = 40
#: Another platform's build differs from x86_64 Linux only in its libm (sin, cos, acos, atan2, each within an
#: ulp or two of exact in any libm in use) and not in the arithmetic (IEEE doubles, -ffp-contract=off: no fused
#: multiply-add anywhere). Ulp-level differences grown over 1 s of motion stay far below 1e-12 relative
#: (measured: wine's 5e-15 over "1 s", qemu's none); a wrong build (other flags or sources, a broken loader)
#: is off by many orders more.
RTOL = 1e-12
#: Runs of tests/c_host/fmu_host.c that work on any platform ("cycles" reads Linux's /proc): name -> (scenario,
#: steps of 1 ms, torque offset from holding, N m). "1 s": the object moves about 0.4 m and 2.2 rad.
RUNS = {**{s: (s, STEPS, 0.5) for s in ("step", "two", "reset", "state", "reload", "nolog")},
        "1 s": ("step", 1000, 0.5)}
FMI_HEADERS = Path(fmpy.__file__).parent / "c-code"


@pytest.fixture(scope="module", autouse=True)
def zig_cache(tmp_path_factory):
    """zig's cache (~64 MB) in pytest's temporary folder, which pytest prunes, unless $ZIG_GLOBAL_CACHE_DIR
    names one (a developer's warm cache): this module's first build then starts cold, as on a new machine."""
    with pytest.MonkeyPatch.context() as mp:
        if not os.environ.get("ZIG_GLOBAL_CACHE_DIR"):
            mp.setenv("ZIG_GLOBAL_CACHE_DIR", str(tmp_path_factory.mktemp("zig_cache")))
        yield


@pytest.fixture(scope="module")
def cross_fmu(tmp_path_factory) -> Path:
    return build_fmu(tmp_path_factory.mktemp("cross") / "DualArmPlant.fmu", platforms=ALL)


@pytest.fixture(scope="module")
def unpacked(cross_fmu, tmp_path_factory) -> dict[str, Unpacked]:
    folder = tmp_path_factory.mktemp("cross_unpacked")
    table = cross_build.platforms()
    return {name: Unpacked(cross_fmu, folder, name, table[name].suffix) for name in ALL}


def _zig_host(target: str, out: Path, source: Path = SOURCE, include: Path = FMI_HEADERS) -> Path:
    """A C host (tests/c_host/fmu_host.c, or ``source`` with the headers in ``include``) cross-compiled by zig for
    ``target``, with the FMU's flags: zig then reuses the C runtime it built for the FMU (other flags would build
    Windows' again, ~100 s of CPU)."""
    linux = ["-D_POSIX_C_SOURCE=200809L"] if "-linux" in target else []
    libs = ["-ldl", "-lm"] if "-linux" in target else []
    proc = subprocess.run([*cross_build.zig_command(), "cc", "-target", target, *native_build.CFLAGS,
                           *cross_build.COMMON_FLAGS, "-Werror", *linux, "-I", str(include), str(source), "-o",
                           str(out), *libs], capture_output=True, text=True,
                          env=cross_build.zig_environment(out.parent / "zig-cache"), timeout=1200)
    assert proc.returncode == 0, proc.stderr
    return out


@pytest.fixture(scope="module")
def host(tmp_path_factory) -> Path:
    """The C host compiled for this machine (x86_64 Linux) by its C compiler."""
    return compile_host(SOURCE, tmp_path_factory.mktemp("host") / "fmu_host")


def _host_run(command: list[str], fmu: Unpacked, library: str, run: str, holding_torque: np.ndarray,
              env: dict[str, str] | None = None) -> np.ndarray:
    """One of :data:`RUNS` by the host ``command`` on ``library`` (a path as that host names it)."""
    scenario, steps, offset = RUNS[run]
    proc = subprocess.run([*command, library, fmu.guid, "NULL", scenario],
                          input=host_stdin(fmu, holding_torque + offset, steps, H), env=env or {},
                          capture_output=True, text=True, timeout=300)
    return host_numbers(proc)


@pytest.fixture(scope="module")
def x86_64_results(host, unpacked, holding_torque) -> dict[str, np.ndarray]:
    """Every run of :data:`RUNS` by the host here on the cross-built linux64 library (empty environment)."""
    fmu = unpacked["linux64"]
    return {run: _host_run([str(host)], fmu, str(fmu.library), run, holding_torque) for run in RUNS}


# --- the build -------------------------------------------------------------------------------------------------


def test_all_platforms_build_twice_to_the_same_bytes(cross_fmu, tmp_path, capsys):
    again = tmp_path / "again" / "DualArmPlant.fmu"
    assert main(["build-fmu", "--platforms", "all", "--out", str(again)]) == 0
    out = capsys.readouterr().out
    assert f"(built; backend native; platforms linux64, win64, darwin64; sha256 {fmu_sha256(cross_fmu)})" in out
    assert fmu_sha256(again) == fmu_sha256(cross_fmu), "a second build gives the same FMU bytes"
    for folder in ALL:
        line = re.search(rf"binaries/{folder}/DualArmPlant\S+ +(\d+) bytes, sha256 ([0-9a-f]{{64}})", out)
        assert line, f"build-fmu lists {folder}'s library:\n{out}"
    with zipfile.ZipFile(cross_fmu) as a, zipfile.ZipFile(again) as b:
        libraries = sorted(n for n in a.namelist() if n.startswith("binaries/"))
        assert [n.split("/")[1] for n in libraries] == sorted(ALL)
        for name in libraries:
            assert a.read(name) == b.read(name), f"{name}: byte-identical"
    assert main(["build-fmu", "--platforms", "linux64,win64,darwin64", "--out", str(again)]) == 0
    assert "(up to date;" in capsys.readouterr().out


def test_cross_fmu_is_valid_and_names_its_platforms(cross_fmu):
    assert validate_fmu(str(cross_fmu)) == []
    assert set(supported_platforms(str(cross_fmu))) == {"c-code", *ALL}
    info = build_info(cross_fmu)
    assert info["platforms"] == {"linux64": "x86_64-linux-gnu.2.17", "win64": "x86_64-windows-gnu",
                                 "darwin64": "x86_64-macos.10.13 aarch64-macos.11.0"}
    assert info["zig"] == cross_build.zig_version() and fmu_problem(cross_fmu) is None


def test_a_missing_platform_library_is_damage(cross_fmu, tmp_path):
    out = tmp_path / "damaged.fmu"
    with zipfile.ZipFile(cross_fmu) as src, zipfile.ZipFile(out, "w") as dst:
        for item in src.infolist():
            if item.filename != "binaries/win64/DualArmPlant.dll":
                dst.writestr(item, src.read(item))
    assert "binaries/win64/DualArmPlant.dll" in fmu_problem(out)


def test_bad_platform_lists_are_refused_before_building(tmp_path, capsys):
    out = tmp_path / "X.fmu"
    assert main(["build-fmu", "--platforms", "linux64,beos", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "unknown platform(s) beos" in err and "known: all, linux64, win64, darwin64" in err
    assert main(["build-fmu", "--platforms", "all", "--backend", "python", "--out", str(out)]) == 2
    assert "native backend" in capsys.readouterr().err
    assert not out.exists()


def test_without_zig_the_message_says_what_to_install(tmp_path, capsys, monkeypatch):
    real = cross_build.importlib.util.find_spec
    monkeypatch.setattr(cross_build.importlib.util, "find_spec", lambda name: None if name == "ziglang" else real(name))
    assert main(["build-fmu", "--platforms", "win64", "--out", str(tmp_path / "X.fmu")]) == 1
    assert "pip install 'dualarm[cross]'" in capsys.readouterr().err and not (tmp_path / "X.fmu").exists()


# --- linux64 (ELF, x86_64) -------------------------------------------------------------------------------------


def _elf(library: Path) -> dict[str, object]:
    """Machine, needed libraries, run paths, exported and imported symbols (with glibc versions) of an ELF."""
    if shutil.which("readelf") is None or shutil.which("nm") is None:
        pytest.skip("binutils (readelf, nm) is not installed")
    header = subprocess.run(["readelf", "-h", "-d", str(library)], capture_output=True, text=True, check=True).stdout
    nm = ["nm", "-D", "--with-symbol-versions"]
    defined = subprocess.run([*nm, "--defined-only", str(library)], capture_output=True, text=True, check=True).stdout
    undefined = subprocess.run([*nm, "--undefined-only", str(library)], capture_output=True, text=True,
                               check=True).stdout
    return {"machine": re.search(r"Machine:\s+(.+)", header).group(1).strip(),
            "needed": re.findall(r"\(NEEDED\)\s+Shared library: \[(.+)\]", header),
            "runpath": re.findall(r"\((?:RPATH|RUNPATH)\)", header),
            "exports": {line.split()[-1].split("@")[0] for line in defined.splitlines() if line.strip()},
            "imports": {line.split()[-1] for line in undefined.splitlines() if line.strip()}}


def _fmi2_exports(unpacked) -> set[str]:
    return _elf(unpacked["linux64"].library)["exports"]


def _check_elf(library: Path, machine: str, exports: set[str]) -> None:
    elf = _elf(library)
    assert elf["machine"] == machine
    assert set(elf["needed"]) <= {"libc.so.6", "libm.so.6"} and not elf["runpath"], elf
    assert elf["exports"] == exports
    versions = {tuple(map(int, v.split("@")[-1].removeprefix("GLIBC_").split("."))) for v in elf["imports"]}
    assert all(name.count("@GLIBC_") == 1 for name in elf["imports"]) and max(versions) <= (2, 17), (
        f"every import from glibc 2.17 or older (runs on any glibc Linux since 2012): {sorted(elf['imports'])}")


def test_linux64_exports_fmi2_only_and_needs_libc_and_libm(unpacked):
    exports = _fmi2_exports(unpacked)
    assert len(exports) >= 30 and all(name.startswith("fmi2") for name in exports)
    _check_elf(unpacked["linux64"].library, "Advanced Micro Devices X86-64", exports)


def test_linux64_library_agrees_with_the_host_compilers_fmu(x86_64_results, fmu_path, holding_torque):
    """The zig-built linux64 library against the everyday build's (this machine's C compiler), through fmpy."""
    from dualarm.fmi import PlantFMU
    tau = holding_torque + 0.5
    with PlantFMU(fmu_path) as fmu:
        fmu.initialize({})
        for k in range(STEPS):
            fmu.step(k * H, H, tau, np.zeros(6))
        expected = fmu.read()
    np.testing.assert_allclose(x86_64_results["step"], expected, rtol=RTOL, atol=RTOL)
    assert abs(x86_64_results["1 s"][0] - x86_64_results["step"][0]) > 0.1, "1 s: the object moves (x, m)"


# --- win64 (PE) ------------------------------------------------------------------------------------------------


def test_win64_dll_exports_fmi2_only_and_imports_windows_only(unpacked):
    pefile = pytest.importorskip("pefile")
    pe = pefile.PE(str(unpacked["win64"].library))
    assert pe.FILE_HEADER.Machine == pefile.MACHINE_TYPE["IMAGE_FILE_MACHINE_AMD64"] and pe.is_dll()
    assert {s.name.decode() for s in pe.DIRECTORY_ENTRY_EXPORT.symbols} == _fmi2_exports(unpacked)
    dlls = {entry.dll.decode().lower() for entry in pe.DIRECTORY_ENTRY_IMPORT}
    assert all(d == "kernel32.dll" or d.startswith("api-ms-win-crt-") for d in dlls), (
        f"Windows' own libraries only (kernel32, the Universal CRT): {sorted(dlls)}")
    debug = {d.struct.Type for d in getattr(pe, "DIRECTORY_ENTRY_DEBUG", [])}
    assert debug <= {pefile.DEBUG_TYPE["IMAGE_DEBUG_TYPE_REPRO"]}, "no CodeView entry (it would name a PDB path)"


def _wine() -> str:
    found = shutil.which("wine64") or next((p for p in ("/usr/lib/wine/wine64",) if Path(p).exists()), None)
    if found is None:
        pytest.skip("wine is not installed (Debian: apt-get install wine64)")
    return found


@pytest.fixture(scope="module")
def wine(tmp_path_factory):
    """wine64 and the environment of a fresh prefix (removed afterwards, its wineserver stopped)."""
    exe = _wine()
    prefix = tmp_path_factory.mktemp("wine") / "prefix"
    env = {"WINEPREFIX": str(prefix), "WINEDEBUG": "-all", "WINEDLLOVERRIDES": "mscoree,mshtml=",
           "HOME": str(prefix.parent), "PATH": "/usr/bin:/bin"}
    proc = subprocess.run([exe, "wineboot", "--init"], env=env, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    yield exe, env
    server = shutil.which("wineserver") or str(Path(exe).with_name("wineserver"))
    subprocess.run([server, "-k"], env=env, capture_output=True, timeout=60)
    shutil.rmtree(prefix, ignore_errors=True)


@pytest.fixture(scope="module")
def windows_host(tmp_path_factory) -> Path:
    return _zig_host("x86_64-windows-gnu", tmp_path_factory.mktemp("windows_host") / "fmu_host.exe")


@pytest.mark.parametrize("run", RUNS)
def test_win64_dll_runs_under_wine_and_agrees_with_x86_64_linux(wine, windows_host, unpacked, x86_64_results,
                                                                holding_torque, run):
    exe, env = wine
    dll = "Z:" + str(unpacked["win64"].library).replace("/", "\\")
    got = _host_run([exe, str(windows_host)], unpacked["win64"], dll, run, holding_torque, env=env)
    np.testing.assert_allclose(got, x86_64_results[run], rtol=RTOL, atol=RTOL, err_msg=f"wine: {run}")


# --- darwin64 (universal Mach-O: x86_64 + arm64) ---------------------------------------------------------------

CPU_X86_64, CPU_ARM64 = 0x01000007, 0x0100000C
#: zig's Mach-O linker also exports the image's own header and DSO handle: linker-defined, never an FMI
#: function, and bound within the image (two-level namespace), so no other image can be given them.
MACHO_LINKER_SYMBOLS = {"__mh_dylib_header", "___dso_handle"}


def _uleb128(data: bytes, i: int) -> tuple[int, int]:
    value = shift = 0
    while True:
        byte = data[i]
        i += 1
        value |= (byte & 0x7F) << shift
        shift += 7
        if byte < 0x80:
            return value, i


def export_trie(trie: bytes, node: int = 0, prefix: str = "") -> set[str]:
    """The names in a Mach-O export trie (what dyld's dlsym looks up): each node holds its terminal's size
    (and, if non-zero, the export), then its edges: a label and a child's offset."""
    size, i = _uleb128(trie, node)
    names = {prefix} if size else set()
    i += size
    edges, i = trie[i], i + 1
    for _ in range(edges):
        end = trie.index(b"\0", i)
        label, (child, i) = trie[i:end].decode(), _uleb128(trie, end + 1)
        names |= export_trie(trie, child, prefix + label)
    return names


def code_signature_problems(image: bytes, dataoff: int, datasize: int) -> list[str]:
    """Check an ad-hoc code signature as the kernel does on Apple silicon: each page's SHA-256 against the
    CodeDirectory's slot."""
    blob = image[dataoff:dataoff + datasize]
    magic, _, count = struct.unpack_from(">III", blob)
    if magic != 0xFADE0CC0:
        return ["not an embedded signature"]
    directories = [off for _, off in (struct.unpack_from(">II", blob, 12 + 8 * k) for k in range(count))
                   if struct.unpack_from(">I", blob, off)[0] == 0xFADE0C02]
    if not directories:
        return ["no CodeDirectory"]
    cd = directories[0]
    (_, _, _, _, hash_offset, _, _, slots, limit, hash_size, hash_type, _, page_log2) = struct.unpack_from(
        ">IIIIIIIIIBBBB", blob, cd)
    if hash_type != 2 or hash_size != 32:
        return [f"hash type {hash_type} size {hash_size}, not SHA-256"]
    page = 1 << page_log2
    problems = [] if limit == dataoff and slots == -(-limit // page) else [f"covers {limit} bytes in {slots} slots"]
    for k in range(slots):
        stored = blob[cd + hash_offset + 32 * k:cd + hash_offset + 32 * (k + 1)]
        if hashlib.sha256(image[k * page:min((k + 1) * page, limit)]).digest() != stored:
            problems.append(f"page {k} hash")
    return problems


def test_darwin64_is_one_universal_dylib_of_x86_64_and_arm64(unpacked):
    macho = pytest.importorskip("macholib.MachO")
    from macholib.mach_o import MH_DYLIB
    from macholib.SymbolTable import SymbolTable
    path = unpacked["darwin64"].library
    data = path.read_bytes()
    fat = macho.MachO(str(path))
    assert fat.fat is not None and fat.fat.nfat_arch == 2
    slices = {h.header.cputype: h for h in fat.headers}
    assert set(slices) == {CPU_X86_64, CPU_ARM64}
    expected_exports = {"_" + name for name in _fmi2_exports(unpacked)}
    min_os = {CPU_X86_64: (10, 13), CPU_ARM64: (11, 0)}
    for cpu, h in slices.items():
        assert h.offset % (1 << cross_build.FAT_ALIGN) == 0 and h.offset + h.size <= len(data)
        assert h.header.filetype == MH_DYLIB
        commands = {}
        for lc, cmd, payload in h.commands:
            commands.setdefault(lc.get_cmd_name(), []).append((cmd, payload))
        name = lambda payload: payload.rstrip(b"\0").decode()   # noqa: E731
        assert [name(p) for _, p in commands["LC_ID_DYLIB"]] == ["@rpath/DualArmPlant.dylib"]
        assert [name(p) for _, p in commands["LC_LOAD_DYLIB"]] == ["/usr/lib/libSystem.B.dylib"]
        assert not {"LC_RPATH", "LC_LOAD_WEAK_DYLIB", "LC_REEXPORT_DYLIB"} & set(commands)
        version = commands["LC_BUILD_VERSION"][0][0].minos if "LC_BUILD_VERSION" in commands else (
            commands["LC_VERSION_MIN_MACOSX"][0][0].version)   # the form for targets before 10.14
        assert (version >> 16, (version >> 8) & 0xFF) == min_os[cpu]
        info = commands["LC_DYLD_INFO_ONLY"][0][0]
        image = data[h.offset:h.offset + h.size]
        trie = export_trie(image[info.export_off:info.export_off + info.export_size])
        assert trie == expected_exports | MACHO_LINKER_SYMBOLS, sorted(trie ^ expected_exports)
        table = SymbolTable(fat, h)
        assert {n.decode() for _, n in table.extdefsyms} == trie
        ordinals = {n.decode(): (s.n_desc >> 8) & 0xFF for s, n in table.undefsyms}
        assert ordinals and set(ordinals.values()) == {1}, f"every import bound to libSystem: {ordinals}"
        if cpu == CPU_ARM64:   # Apple silicon loads only signed code
            signature = commands["LC_CODE_SIGNATURE"][0][0]
            assert code_signature_problems(image, signature.dataoff, signature.datasize) == []
            tampered = bytearray(image)
            tampered[h.header.sizeofcmds + 64] ^= 1   # one byte of code on page 0
            assert code_signature_problems(bytes(tampered), signature.dataoff, signature.datasize) == ["page 0 hash"]


def test_universal_macho_writer_lays_out_slices_as_lipo(unpacked):
    data = unpacked["darwin64"].library.read_bytes()
    magic, count = struct.unpack_from(">II", data)
    arches = [struct.unpack_from(">iIIII", data, 8 + 20 * k) for k in range(count)]
    slices = [data[offset:offset + size] for _, _, offset, size, _ in arches]
    assert magic == 0xCAFEBABE and cross_build.universal_macho(slices) == data
    assert [a[0] for a in arches] == [CPU_X86_64, CPU_ARM64] and {a[4] for a in arches} == {14}
    with pytest.raises(ValueError, match="thin little-endian 64-bit"):
        cross_build.universal_macho([data])


# --- aarch64-linux (FMI 3.0's folder) under qemu-user ----------------------------------------------------------

AARCH64_SYSROOT = Path("/usr/aarch64-linux-gnu")


@pytest.fixture(scope="module")
def aarch64_library(unpacked, tmp_path_factory) -> Path:
    """The aarch64-linux library from the cross FMU's sources/ by the table's FMI 3.0 row (the FMI 2.0
    plumbing until FMI 3.0's is there): the same zig path the FMI 3.0 FMU's binaries take."""
    dest = tmp_path_factory.mktemp("aarch64")
    built = cross_build.build_libraries(["aarch64-linux"], NATIVE_SOURCES, unpacked["linux64"].root / "sources",
                                        dest, "DualArmPlant", fmi=3)
    return built["aarch64-linux"]


def test_aarch64_linux_library_exports_fmi2_only_and_needs_libc_and_libm(aarch64_library, unpacked):
    _check_elf(aarch64_library, "AArch64", _fmi2_exports(unpacked))


def _qemu_host(folder: Path, source: Path = SOURCE, include: Path = FMI_HEADERS) -> list[str]:
    """The command that runs a C host cross-built for aarch64 Linux under qemu-user (skipped without them)."""
    qemu = shutil.which("qemu-aarch64")
    if qemu is None or not (AARCH64_SYSROOT / "lib" / "ld-linux-aarch64.so.1").exists():
        pytest.skip("qemu-user or the aarch64 glibc is not installed (Debian: apt-get install qemu-user "
                    "libc6-arm64-cross)")
    host = _zig_host("aarch64-linux-gnu.2.17", folder / source.stem, source, include)
    return [qemu, "-L", str(AARCH64_SYSROOT), str(host)]


@pytest.fixture(scope="module")
def qemu(tmp_path_factory) -> list[str]:
    return _qemu_host(tmp_path_factory.mktemp("aarch64_host"))


@pytest.mark.parametrize("run", RUNS)
def test_aarch64_linux_library_runs_under_qemu_and_agrees_with_x86_64(qemu, aarch64_library, unpacked,
                                                                       x86_64_results, holding_torque, run):
    got = _host_run(qemu, unpacked["linux64"], str(aarch64_library), run, holding_torque)
    np.testing.assert_allclose(got, x86_64_results[run], rtol=RTOL, atol=RTOL, err_msg=f"qemu: {run}")


# --- FMI 3.0: every platform in its standard folder, aarch64-linux under qemu ------------------------------------

ALL3 = cross_build.parse_platforms("all", fmi=3)
FMI3_HEADERS = native_build.NATIVE_DIR / "fmi3"
SOURCE3 = SOURCE.with_name("fmu3_host.c")


@pytest.fixture(scope="module")
def cross3_fmu(tmp_path_factory) -> Path:
    """``build-fmu --fmi 3 --platforms all`` (zig's cache warm from the FMI 2.0 build's targets)."""
    return build_fmu(tmp_path_factory.mktemp("cross3") / "DualArmPlant-fmi3.fmu", platforms=ALL3, fmi=3)


@pytest.fixture(scope="module")
def unpacked3(cross3_fmu, tmp_path_factory) -> dict[str, Unpacked]:
    folder = tmp_path_factory.mktemp("cross3_unpacked")
    table = cross_build.platforms(3)
    return {name: Unpacked(cross3_fmu, folder, name, table[name].suffix) for name in ALL3}


def test_fmi3_all_platforms_build_twice_to_the_same_bytes(cross3_fmu, tmp_path, capsys):
    again = tmp_path / "again" / "DualArmPlant-fmi3.fmu"
    assert main(["build-fmu", "--fmi", "3", "--platforms", "all", "--out", str(again)]) == 0
    out = capsys.readouterr().out
    assert (f"(built; backend native; FMI 3.0; platforms {', '.join(ALL3)}; sha256 {fmu_sha256(cross3_fmu)})"
            in out)
    assert fmu_sha256(again) == fmu_sha256(cross3_fmu), "a second build gives the same FMU bytes"
    print(out)
    with zipfile.ZipFile(cross3_fmu) as a, zipfile.ZipFile(again) as b:
        libraries = sorted(n for n in a.namelist() if n.startswith("binaries/"))
        assert [n.split("/")[1] for n in libraries] == sorted(ALL3), "FMI 3.0's standard folders, one each"
        for name in libraries:
            assert a.read(name) == b.read(name), f"{name}: byte-identical"
            assert re.search(rf"{re.escape(name)} +\d+ bytes, sha256 {hashlib.sha256(a.read(name)).hexdigest()}", out)


def test_fmi3_cross_fmu_is_valid(cross3_fmu):
    assert validate_fmu(str(cross3_fmu)) == []
    info = build_info(cross3_fmu)
    assert info["fmi"] == 3 and info["platforms"]["aarch64-darwin"] == "aarch64-macos.11.0"
    assert fmu_problem(cross3_fmu) is None


def _fmi3_exports(unpacked3) -> set[str]:
    """The x86_64-linux library's exports: every function fmi3Functions.h declares, nothing else."""
    exports = _elf(unpacked3["x86_64-linux"].library)["exports"]
    declared = set(re.findall(r"^FMI3_Export fmi3\w+TYPE\s+(fmi3\w+);", (FMI3_HEADERS / "fmi3Functions.h").read_text(),
                              re.M))
    assert len(declared) > 70 and exports == declared, sorted(exports ^ declared)
    return exports


def test_fmi3_binaries_export_fmi3_only_and_import_the_system_only(unpacked3):
    exports = _fmi3_exports(unpacked3)
    _check_elf(unpacked3["x86_64-linux"].library, "Advanced Micro Devices X86-64", exports)
    _check_elf(unpacked3["aarch64-linux"].library, "AArch64", exports)
    pefile = pytest.importorskip("pefile")
    pe = pefile.PE(str(unpacked3["x86_64-windows"].library))
    assert pe.FILE_HEADER.Machine == pefile.MACHINE_TYPE["IMAGE_FILE_MACHINE_AMD64"] and pe.is_dll()
    assert {s.name.decode() for s in pe.DIRECTORY_ENTRY_EXPORT.symbols} == exports
    dlls = {entry.dll.decode().lower() for entry in pe.DIRECTORY_ENTRY_IMPORT}
    assert all(d == "kernel32.dll" or d.startswith("api-ms-win-crt-") for d in dlls), sorted(dlls)
    macho = pytest.importorskip("macholib.MachO")
    for folder, cpu in (("x86_64-darwin", CPU_X86_64), ("aarch64-darwin", CPU_ARM64)):
        path = unpacked3[folder].library
        image = path.read_bytes()
        thin = macho.MachO(str(path))
        assert thin.fat is None and [h.header.cputype for h in thin.headers] == [cpu], "one architecture each"
        commands = {lc.get_cmd_name(): (cmd, payload) for lc, cmd, payload in thin.headers[0].commands}
        assert commands["LC_LOAD_DYLIB"][1].rstrip(b"\0") == b"/usr/lib/libSystem.B.dylib"
        info = commands["LC_DYLD_INFO_ONLY"][0]
        trie = export_trie(image[info.export_off:info.export_off + info.export_size])
        assert trie == {"_" + name for name in exports} | MACHO_LINKER_SYMBOLS, sorted(trie)
        if cpu == CPU_ARM64:
            signature = commands["LC_CODE_SIGNATURE"][0]
            assert code_signature_problems(image, signature.dataoff, signature.datasize) == []


#: Runs of tests/c_host/fmu3_host.c: name -> (scenario, steps, h s, torque offset from holding, N m).
RUNS3 = {"step": ("step", STEPS, H, 0.5), "state": ("state", STEPS, H, 0.5), "me": ("me", 200, 1e-4, 0.5),
         "1 s": ("step", 1000, H, 0.5)}


def _host3_run(command: list[str], fmu: Unpacked, library: str, run: str, holding_torque: np.ndarray) -> np.ndarray:
    scenario, steps, h, offset = RUNS3[run]
    md = read_model_description(str(fmu.root))
    inputs = [v for v in md.modelVariables if v.causality == "input"]
    outputs = [v for v in md.modelVariables if v.causality == "output"]
    size = lambda v: int(np.prod(v.shape)) if v.shape else 1   # noqa: E731
    u = [float(x) for x in (*(holding_torque + offset), *np.zeros(6))]
    stdin = " ".join(map(str, [steps, repr(h), len(inputs), *(v.valueReference for v in inputs),
                               sum(map(size, inputs)), *map(repr, u), len(outputs),
                               *(v.valueReference for v in outputs), sum(map(size, outputs))]))
    proc = subprocess.run([*command, library, md.guid, scenario], input=stdin, env={}, capture_output=True,
                          text=True, timeout=300)
    return host_numbers(proc)


@pytest.fixture(scope="module")
def host3(tmp_path_factory) -> Path:
    """fmu3_host.c for this machine by its C compiler."""
    return compile_host(SOURCE3, tmp_path_factory.mktemp("host3") / "fmu3_host", FMI3_HEADERS)


@pytest.fixture(scope="module")
def x86_64_results3(host3, unpacked3, holding_torque) -> dict[str, np.ndarray]:
    fmu = unpacked3["x86_64-linux"]
    return {run: _host3_run([str(host3)], fmu, str(fmu.library), run, holding_torque) for run in RUNS3}


def test_fmi3_x86_64_linux_library_agrees_with_the_runner_on_the_fmi2_fmu(x86_64_results3, fmu_path,
                                                                          holding_torque):
    """The zig-built FMI 3.0 library in a C host against the everyday FMI 2.0 FMU through PlantFMU."""
    from dualarm.fmi import PlantFMU
    with PlantFMU(fmu_path) as fmu:
        fmu.initialize({})
        for k in range(STEPS):
            fmu.step(k * H, H, holding_torque + 0.5, np.zeros(6))
        expected = fmu.read()
    np.testing.assert_allclose(x86_64_results3["step"], expected, rtol=RTOL, atol=RTOL)
    np.testing.assert_array_equal(x86_64_results3["state"], x86_64_results3["step"])
    assert abs(x86_64_results3["1 s"][0] - x86_64_results3["step"][0]) > 0.1, "1 s: the object moves (x, m)"


@pytest.fixture(scope="module")
def qemu3(tmp_path_factory) -> list[str]:
    return _qemu_host(tmp_path_factory.mktemp("aarch64_host3"), SOURCE3, FMI3_HEADERS)


@pytest.mark.parametrize("run", RUNS3)
def test_fmi3_aarch64_linux_library_runs_under_qemu_and_agrees_with_x86_64(qemu3, unpacked3, x86_64_results3,
                                                                            holding_torque, run):
    fmu = unpacked3["aarch64-linux"]
    got = _host3_run(qemu3, fmu, str(fmu.library), run, holding_torque)
    difference = np.max(np.abs(got - x86_64_results3[run]) / (1 + np.abs(x86_64_results3[run])))
    print(f"FMI 3.0 aarch64-linux under qemu, {run}: max relative difference to x86_64 {difference:.3g}")
    np.testing.assert_allclose(got, x86_64_results3[run], rtol=RTOL, atol=RTOL, err_msg=f"qemu: {run}")
