"""The FMU's ``sources/`` build anywhere as its model description says, and stand up to random use.

- A build of ``sources/*.c`` alone, with no flag but ``-shared -fPIC`` (as ``fmpy compile`` or a user's own
  build does it, without the project's ``-fvisibility=hidden``), exports the fmi2* functions only: every
  da_* function is hidden by its declaration (``DA_API``/``DA_INTERNAL`` in dualarm_model.h).
- ``-ffast-math`` stops the build with an ``#error`` (it would compile the NaN and overflow checks out).
- The model description's ``SourceFiles`` and fmu/README.md say to link the C maths library.
- Fuzzing: ``sources/`` and ``tests/c_host/fuzz.c`` built with ``-fsanitize=address,undefined`` (any report
  aborts), random FMI call sequences for a few seconds per seed: no report, no crash, no status above
  fmi2Error (the FMU never returns fmi2Fatal or fmi2Pending).
"""

from __future__ import annotations

import shutil
import subprocess
import zipfile
from pathlib import Path

import pytest
from fmpy import read_model_description

FUZZ = Path(__file__).parent / "c_host" / "fuzz.c"
README = Path(__file__).parents[1] / "fmu" / "README.md"


@pytest.fixture(scope="module")
def sources(fmu_path, tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("sources")
    with zipfile.ZipFile(fmu_path) as z:
        z.extractall(folder)
    return folder / "sources"


@pytest.fixture(scope="module")
def compiler() -> str:
    found = shutil.which("gcc") or shutil.which("cc")
    if found is None:
        pytest.skip("no C compiler")
    return found


def _c_files(sources: Path) -> list[str]:
    return sorted(p.name for p in sources.glob("*.c"))


def test_a_plain_build_of_sources_exports_only_fmi_functions(sources, compiler, tmp_path):
    library = tmp_path / "DualArmPlant.so"
    subprocess.run([compiler, "-shared", "-fPIC", "-O2", *_c_files(sources), "-o", str(library), "-lm"],
                   cwd=sources, check=True, capture_output=True, text=True)
    shipped = sources.parent / "binaries" / "linux64" / "DualArmPlant.so"   # built with -fvisibility=hidden
    exported, expected = (set(subprocess.run(["nm", "-D", "--defined-only", str(path)], capture_output=True,
                                             text=True, check=True).stdout.split()[2::3])
                          for path in (library, shipped))
    assert exported == expected and all(name.startswith("fmi2") for name in exported), exported ^ expected
    assert {"fmi2Instantiate", "fmi2DoStep", "fmi2GetReal"} <= exported


def test_fast_math_is_refused_at_compile_time(sources, compiler, tmp_path):
    proc = subprocess.run([compiler, "-shared", "-fPIC", "-ffast-math", *_c_files(sources), "-o",
                           str(tmp_path / "x.so"), "-lm"], cwd=sources, capture_output=True, text=True)
    assert proc.returncode != 0 and "without -ffast-math" in proc.stderr, proc.stderr


def test_the_model_description_and_readme_say_to_link_libm(fmu_path):
    with zipfile.ZipFile(fmu_path) as z:
        xml = z.read("modelDescription.xml").decode()
    assert "link the C maths library" in xml and "-lm" in xml
    readme = " ".join(README.read_text().split())
    assert "link the C maths library where it is separate (`-lm` on Linux" in readme


@pytest.mark.parametrize("seed", [1, 2])
def test_random_call_sequences_under_address_and_undefined_behaviour_sanitizers(sources, compiler, tmp_path,
                                                                               fmu_path, seed):
    fuzz = tmp_path / "fuzz"
    proc = subprocess.run([compiler, "-std=c99", "-g", "-O1", "-Wall", "-Wextra", "-Werror", "-ffp-contract=off",
                           "-fsanitize=address,undefined", "-fno-sanitize-recover=all", "-I", str(sources),
                           *(str(sources / f) for f in _c_files(sources)), str(FUZZ), "-o", str(fuzz), "-lm"],
                          capture_output=True, text=True)
    if proc.returncode != 0 and "asan" in proc.stderr.lower():
        pytest.skip(f"the compiler's sanitizer runtime is missing: {proc.stderr[-300:]}")
    assert proc.returncode == 0, proc.stderr
    md = read_model_description(str(fmu_path))
    run = subprocess.run([str(fuzz), md.guid, str(len(md.modelVariables)), "2", str(seed)], capture_output=True,
                         text=True, timeout=120, env={"ASAN_OPTIONS": "detect_leaks=1:abort_on_error=0"})
    assert run.returncode == 0, run.stdout + run.stderr[-3000:]
    counts = dict(zip(run.stdout.split()[::2], map(int, run.stdout.split()[1::2])))
    assert counts["calls"] > 10_000 and counts["ok"] > 0 and counts["discard"] > 0 and counts["error"] > 0, counts
