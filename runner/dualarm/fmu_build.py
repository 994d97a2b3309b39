"""Build the ``DualArmPlant`` FMU with pythonfmu, only when its sources change.

The FMU carries everything it imports from this project under names unique to its sources:
the plant package as ``resources/dualarm_plant_<tag>/`` and the slave script
(:mod:`dualarm.fmu_slave`) as ``resources/dualarm_plant_slave_<tag>.py``, where ``<tag>`` is
the start of the sources' SHA-256. The hash is stored in ``resources/dualarm_build.json``;
``build_fmu`` rebuilds only when it differs from the current sources' hash.

pythonfmu's builder imports the slave and leaves it in ``sys.modules``, so the build runs in a
child process (``python -m dualarm.fmu_build``); the caller's process stays clean. After
pythonfmu has written the FMU, units from :mod:`dualarm_plant.flat` are added to the model
description (``UnitDefinitions`` and ``unit`` attributes; pythonfmu's ``Real`` has none).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import shutil
import subprocess
import sys
import tempfile
import zipfile
from importlib import import_module, metadata
from pathlib import Path
from xml.etree import ElementTree as ET

import dualarm_plant

from . import fmu_slave

DEFAULT_OUT = Path("build/DualArmPlant.fmu")
PLANT_DIR = Path(dualarm_plant.__file__).parent
SLAVE_FILE = Path(fmu_slave.__file__)
BUILD_INFO = "resources/dualarm_build.json"
_TAG_LENGTH = 16


class FMUBuildError(RuntimeError):
    """pythonfmu could not build the FMU (the message carries its output)."""


def source_sha256(plant_dir: Path = PLANT_DIR) -> str:
    """SHA-256 of everything that determines the FMU: plant package, slave, this builder, pythonfmu's version."""
    h = hashlib.sha256()
    files = [(f"plant/{p.relative_to(plant_dir).as_posix()}", p) for p in sorted(plant_dir.rglob("*.py"))
             if "__pycache__" not in p.parts]
    files += [("fmu_slave.py", SLAVE_FILE), ("fmu_build.py", Path(__file__))]
    for name, path in files:
        h.update(name.encode() + b"\0" + path.read_bytes() + b"\0")
    h.update(metadata.version("pythonfmu").encode())
    return h.hexdigest()


def fmu_sha256(path: Path) -> str:
    """SHA-256 of the FMU file's bytes (recorded next to every run's results)."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def built_source_sha256(path: Path) -> str | None:
    """The source hash stored in an FMU built here, or None if there is none (or no readable FMU)."""
    try:
        with zipfile.ZipFile(path) as z:
            return json.loads(z.read(BUILD_INFO))["source_sha256"]
    except (OSError, KeyError, ValueError, zipfile.BadZipFile):
        return None


def build_fmu(out: Path = DEFAULT_OUT, force: bool = False, *, plant_dir: Path = PLANT_DIR) -> Path:
    """Build the FMU at ``out`` unless it exists and was built from the current sources.

    Parameters
    ----------
    out : Path
        Where the FMU goes (parent folders are created). Written atomically.
    force : bool
        Rebuild even if the sources did not change.
    plant_dir : Path
        The plant package folder to embed (default: the installed ``dualarm_plant``).

    Returns
    -------
    Path
        ``out``.

    Raises
    ------
    FMUBuildError
        If pythonfmu fails.
    """
    out = Path(out)
    digest = source_sha256(plant_dir)
    if not force and built_source_sha256(out) == digest:
        return out
    tag = digest[:_TAG_LENGTH]
    out.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="dualarm_fmu_") as tmp:
        stage = Path(tmp, "stage")
        package = stage / (fmu_slave.PACKAGE_PREFIX + tag)
        shutil.copytree(plant_dir, package, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
        script = stage / f"{fmu_slave.MODULE_PREFIX}{tag}.py"
        shutil.copy2(SLAVE_FILE, script)
        built = Path(tmp, "DualArmPlant.fmu")
        # The child imports what this process imports: same interpreter, same -S (no site) flag.
        flags = ["-S"] if sys.flags.no_site else []
        cmd = [sys.executable, *flags, "-m", "dualarm.fmu_build", str(script), str(package), str(built), digest]
        proc = subprocess.run(cmd, cwd=tmp, capture_output=True, text=True)
        if proc.returncode != 0:
            raise FMUBuildError(f"pythonfmu failed to build the FMU:\n{proc.stdout}{proc.stderr}")
        # A unique name in the target folder: concurrent builds (batch workers) never share a file,
        # and os.replace makes the FMU appear whole; an open reader keeps the file it opened.
        fd, partial = tempfile.mkstemp(prefix=f".{out.name}.", suffix=".partial", dir=out.parent)
        os.close(fd)
        shutil.copyfile(built, partial)
        os.chmod(partial, 0o644)  # mkstemp makes it private
        os.replace(partial, out)
    return out


def _build_here(script: Path, package: Path, dest: Path, digest: str) -> None:
    """Run pythonfmu's builder in this (child) process, then add units and the build info."""
    from pythonfmu.builder import FmuBuilder

    raw = dest.with_name("raw.fmu")
    FmuBuilder.build_FMU(script, dest=raw, project_files=[package],
                         canGetAndSetFMUstate=True, canSerializeFMUstate=True)
    flat = import_module(package.name + ".flat")
    slave = import_module(script.stem)
    info = {"source_sha256": digest, "tag": package.name[len(fmu_slave.PACKAGE_PREFIX):],
            "pythonfmu": metadata.version("pythonfmu")}
    with zipfile.ZipFile(raw) as src, zipfile.ZipFile(dest, "w", zipfile.ZIP_DEFLATED) as dst:
        for item in src.infolist():
            data = src.read(item)
            if item.filename == "modelDescription.xml":
                data = _complete_model_description(data, flat, slave.START_VALUES)
            dst.writestr(item, data)
        dst.writestr(BUILD_INFO, json.dumps(info, indent=1))


def _complete_model_description(xml: bytes, flat, start_values) -> bytes:
    """The model description with ``UnitDefinitions``, a ``unit`` on every dimensioned Real, exact starts.

    pythonfmu writes start values with 16 significant digits, which can lose the last bit
    (``hand_angles[2]``); they are rewritten with ``repr``, which round-trips.
    """
    root = ET.fromstring(xml)
    scalars = [*flat.PARAMETERS, *(s for sig in (*flat.INPUTS, *flat.OUTPUTS) for s in sig.scalars())]
    unit_of = {s.name: s.unit for s in scalars}
    units = ET.Element("UnitDefinitions")
    for name in sorted({s.unit for s in scalars if s.unit}):
        unit = ET.SubElement(units, "Unit", name=name)
        ET.SubElement(unit, "BaseUnit", {k: str(v) for k, v in flat.UNITS[name].items()})
    children = list(root)
    root.insert(children.index(root.find("CoSimulation")) + 1, units)
    for var in root.iter("ScalarVariable"):
        real = var.find("Real")
        unit = unit_of[var.get("name")]
        if unit:
            real.set("unit", unit)
        if real.get("start") is not None:
            real.set("start", repr(float(start_values[int(var.get("valueReference"))])))
    ET.indent(root, "  ")
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


def variables_markdown() -> str:
    """The FMU's variables as a Markdown table (fmu/README.md carries it; a test keeps it current)."""
    from dualarm_plant import flat

    defaults = flat.flatten(dualarm_plant.PlantConfig())
    rows = ["| Name | Causality | Unit | Default | Meaning |", "|---|---|---|---|---|"]

    def units(us: tuple[str, ...]) -> str:
        return ", ".join(u or "1" for u in us)

    for causality, signals in (("input", flat.INPUTS), ("output", flat.OUTPUTS)):
        for sig in signals:
            name = sig.key if sig.size == 1 else f"{sig.key}[1..{sig.size}]"
            default = "0" if causality == "input" else ""
            rows.append(f"| `{name}` | {causality} | {units(sig.units)} | {default} | {sig.description} |")
    for f in flat.FIELDS:
        name = f.stem + ("[" + ",".join(f"1..{len(axis)}" for axis in f.labels) + "]" if f.labels else "")
        index = " x ".join("(" + ", ".join(axis) + ")" for axis in f.labels)
        values = ", ".join(f"{defaults[s.name]:.6g}" for s in f.scalars())
        meaning = f.description + (f"; index: {index}" if index else "")
        rows.append(f"| `{name}` | parameter | {units(f.units)} | {values} | {meaning} |")
    return "\n".join(rows) + "\n"


def cli_build_fmu(args: argparse.Namespace) -> int:
    """``dualarm build-fmu [--out PATH] [--force]``: build if needed, print the path and its SHA-256."""
    out = Path(args.out)
    fresh = not args.force and built_source_sha256(out) == source_sha256()
    try:
        build_fmu(out, force=args.force)
    except FMUBuildError as exc:
        print(f"build-fmu: {exc}", file=sys.stderr)
        return 1
    print(f"{out} ({'up to date' if fresh else 'built'}; sha256 {fmu_sha256(out)})")
    return 0


if __name__ == "__main__":
    _script, _package, _dest, _digest = sys.argv[1:]
    sys.path.insert(0, str(Path(_package).parent))
    _build_here(Path(_script), Path(_package), Path(_dest), _digest)
