"""The FMU's ``modelDescription.xml``, from the variable table of :mod:`dualarm_plant.flat`, for both backends.

- Value references: inputs (``tau``, ``tau_d``), then outputs, then parameters, in ``flat`` order.
- Inputs: ``continuous``, start the torques that hold the object at the default pose (:func:`input_starts`;
  disturbances 0). Parameters: ``fixed``, start = the default, exact (``repr``), and
  ``min``/``max`` equal to what the FMU accepts (:func:`parameter_range`: lengths and masses
  >= the least positive double, gravity >= 0, ``max_condition`` >= the least double above 1, elbows in
  [-1, 1] and codes such as ``grasp`` in [0, 1], read as the nearer code; ``grasp`` is a structural parameter
  in effect, FMI 2.0 having no such causality). Outputs: ``continuous``, ``initial="calculated"``
  (they are computed from the parameters at initialization), no start.
- ``ModelStructure/Outputs``: every output with ``dependencies=""``: outputs change only in
  ``fmi2DoStep`` (the inputs are held over the step), so no output depends directly on an input.
- ``ModelStructure/InitialUnknowns``: every output, with the inputs and parameters it depends on at
  initialization, found by perturbing each of them in the numpy plant (:func:`initial_dependencies`,
  :func:`input_dependencies`: ddz, F and Fz follow the torques set in initialization mode).
- The GUID is derived from the source hash: identical sources give an identical description.
"""

from __future__ import annotations

import math
from dataclasses import replace
from functools import lru_cache
from xml.etree import ElementTree as ET

import numpy as np
from dualarm_plant import Plant, PlantConfig, PlantError, flat

MODEL_NAME = "DualArmPlant"
DESCRIPTION = ("Dual-arm plant: two planar 3R arms holding one object by rigid grasps or point contacts (grasp), "
               "fixed-step RK4 between communication points")
#: How to build sources/ (a comment in SourceFiles; FMI 2.0 has no element for compiler flags or libraries).
BUILD_NOTE = (" Compile these C99 files into a shared library named DualArmPlant with -ffp-contract=off (for the "
              "exact agreement with the Python reference), and link the C maths library where it is separate "
              "(-lm on Linux): the equations call sin, cos, acos, atan2, sqrt and ceil. Not with -ffast-math "
              "(the sources refuse it: their NaN and overflow checks need IEEE arithmetic). ")
#: Log categories of the native FMU, in the order of plant_instance.c's da_log_category_names (a test checks):
#: fmi2SetDebugLogging switches each on or off; warnings and above start on, logCalls with loggingOn.
LOG_CATEGORIES = {
    "logCalls": "Debug messages: the calls (on with loggingOn).",
    "logStatusWarning": "Messages with status fmi2Warning (on unless switched off).",
    "logStatusDiscard": "Messages with status fmi2Discard: refused steps and why (on unless switched off).",
    "logStatusError": "Messages with status fmi2Error: misuse, bad parameters (on unless switched off).",
    "logStatusFatal": "Messages with status fmi2Fatal (never: no function returns it).",
}

INPUT_SCALARS = [s for sig in flat.INPUTS for s in sig.scalars()]
OUTPUT_SCALARS = [s for sig in flat.OUTPUTS for s in sig.scalars()]
VR_OUTPUTS = len(INPUT_SCALARS)
VR_PARAMETERS = VR_OUTPUTS + len(OUTPUT_SCALARS)

#: flat's checks as closed ranges [min, max] that admit exactly the accepted values: FMI 2.0 bounds are
#: inclusive, so "> 0" is min = the least positive double and "> 1" the least double above 1; a sign or a code
#: accepts its whole range, read as the nearer code (flat.unflatten, plant_instance.c).
_RANGES = {"positive": (5e-324, math.inf), "nonnegative": (0.0, math.inf), "sign": (-1.0, 1.0),
           "above_one": (math.nextafter(1.0, 2.0), math.inf)}


def guid(source_sha256: str) -> str:
    """A GUID in the usual ``{8-4-4-4-12}`` form, the start of the source hash."""
    h = source_sha256
    return "{" + f"{h[0:8]}-{h[8:12]}-{h[12:16]}-{h[16:20]}-{h[20:32]}" + "}"


@lru_cache(maxsize=1)
def initial_dependencies() -> dict[str, tuple[str, ...]]:
    """Output name -> the parameters that change it at initialization.

    Each parameter in turn is moved (relative 1e-3 plus 1e-3, an elbow flipped, a code such as
    ``grasp`` set to another of its codes) at the default configuration, at one with a moving initial
    velocity (so that velocity-dependent terms are not hidden by zero rates) and at that one with the
    point-contact grasp and arm 1's first joint turned by 0.01 rad (whose outputs depend on ``q0`` and
    the object's width, and whose E is regular with either sign of E(3,4)); an output depends on
    it if it changes at any base point, or if the moved configuration is refused (the outputs then
    depend on it for being defined at all).
    ``condition`` is the worse of the two arms' condition numbers: a small move shows only the worse
    arm's parameters, so it is given every parameter that any joint angle depends on.
    """
    names = [s.name for s in OUTPUT_SCALARS]
    moving = flat.flatten(replace(PlantConfig(), initial=replace(PlantConfig().initial, dz=(0.05, -0.03, 0.2))))
    # the point contact with arm 1's hand moved along the object (Y_1 != Y_2): regular with either E
    bases = [flat.flatten(PlantConfig()), moving, {**moving, "grasp": 1.0, "q0[1]": moving["q0[1]"] + 0.01}]
    codes = {s.name: [number for _, number in f.codes] for f in flat.FIELDS if f.codes for s in f.scalars()}
    depends: dict[str, list[str]] = {n: [] for n in names}
    for p in flat.PARAMETERS:
        changed = set()
        for base in bases:
            reference = Plant(flat.unflatten(base)).output_floats()
            value = base[p.name]
            if p.name in codes:
                moved = next(number for number in codes[p.name] if number != value)
            elif p.name.startswith("elbows"):
                moved = -value
            else:
                moved = value * (1 + 1e-3) + 1e-3
            try:
                out = Plant(flat.unflatten({**base, p.name: moved})).output_floats()
            except (PlantError, ValueError):
                changed.update(names)
                continue
            changed.update(n for n, a, b in zip(names, reference, out) if a != b and not (math.isnan(a) and math.isnan(b)))
        for n in names:
            if n in changed:
                depends[n].append(p.name)
    geometry = {p for n in names if n.startswith("q[") for p in depends[n]} | set(depends["condition"])
    depends["condition"] = [p.name for p in flat.PARAMETERS if p.name in geometry]
    inputs = input_dependencies()
    return {n: (*inputs[n], *depends[n]) for n in names}


def input_dependencies() -> dict[str, tuple[str, ...]]:
    """Output name -> the inputs that change it at initialization (the torques set in initialization mode are
    held at the start time: ddz, F and Fz follow them). Each input in turn is moved by 1 N m from its start
    value at the default configuration and at both grasps (the rigid's and the point contact's)."""
    names = [s.name for s in OUTPUT_SCALARS]
    depends: dict[str, list[str]] = {n: [] for n in names}
    starts = flat.input_starts()
    for config in (PlantConfig(), flat.unflatten({**flat.flatten(PlantConfig()), "grasp": 1.0})):
        plant = Plant(config)
        state = plant.get_state()
        reference = _outputs_with_inputs(plant, state, starts)
        for k, s in enumerate(INPUT_SCALARS):
            moved = _outputs_with_inputs(plant, state, [*starts[:k], starts[k] + 1.0, *starts[k + 1:]])
            for n, a, b in zip(names, reference, moved):
                if a != b and s.name not in depends[n]:
                    depends[n].append(s.name)
    return {n: tuple(s.name for s in INPUT_SCALARS if s.name in v) for n, v in depends.items()}


def _outputs_with_inputs(plant: Plant, state, inputs) -> list[float]:
    plant.set_state(replace(state, tau=np.array(inputs[:6]), tau_d=np.array(inputs[6:])))
    return plant.output_floats()


def _variable(parent: ET.Element, name: str, vr: int, description: str, causality: str, variability: str,
              real: dict[str, str], initial: str | None = None) -> None:
    attrs = {"name": name, "valueReference": str(vr), "description": description, "causality": causality,
             "variability": variability}
    if initial:
        attrs["initial"] = initial
    var = ET.SubElement(parent, "ScalarVariable", attrs)
    ET.SubElement(var, "Real", {k: v for k, v in real.items() if v is not None})


def model_variables() -> ET.Element:
    """The ``ModelVariables`` element (value references 0.. in the order inputs, outputs, parameters)."""
    mv = ET.Element("ModelVariables")
    defaults = flat.flatten(PlantConfig())
    for vr, (s, start) in enumerate(zip(INPUT_SCALARS, flat.input_starts())):
        _variable(mv, s.name, vr, s.description, "input", "continuous", {"unit": s.unit or None, "start": repr(start)})
    for k, s in enumerate(OUTPUT_SCALARS):
        _variable(mv, s.name, VR_OUTPUTS + k, s.description, "output", "continuous", {"unit": s.unit or None},
                  initial="calculated")
    vr = VR_PARAMETERS
    for f in flat.FIELDS:
        low, high = (None if math.isinf(b) else repr(b) for b in parameter_range(f))
        for s in f.scalars():
            _variable(mv, s.name, vr, s.description, "parameter", "fixed",
                      {"unit": s.unit or None, "start": repr(defaults[s.name]), "min": low, "max": high})
            vr += 1
    return mv


def parameter_range(field: flat.Field) -> tuple[float, float]:
    """The closed range [min, max] of a parameter field's values that the FMU accepts (+-inf: unbounded)."""
    if field.codes:
        numbers = [number for _, number in field.codes]
        return min(numbers), max(numbers)
    return _RANGES.get(field.check, (-math.inf, math.inf))


def model_structure() -> ET.Element:
    """``ModelStructure``: Outputs (no direct feedthrough) and InitialUnknowns (parameter dependencies)."""
    index = {s.name: i + 1 for i, s in enumerate([*INPUT_SCALARS, *OUTPUT_SCALARS, *flat.PARAMETERS])}
    deps = initial_dependencies()
    ms = ET.Element("ModelStructure")
    outputs = ET.SubElement(ms, "Outputs")
    for s in OUTPUT_SCALARS:
        ET.SubElement(outputs, "Unknown", index=str(index[s.name]), dependencies="")
    initial = ET.SubElement(ms, "InitialUnknowns")
    for s in OUTPUT_SCALARS:
        ET.SubElement(initial, "Unknown", index=str(index[s.name]),
                      dependencies=" ".join(str(index[p]) for p in deps[s.name]))
    return ms


def unit_definitions() -> ET.Element:
    """``UnitDefinitions`` for every unit the variables use."""
    units = ET.Element("UnitDefinitions")
    used = {s.unit for s in [*INPUT_SCALARS, *OUTPUT_SCALARS, *flat.PARAMETERS] if s.unit}
    for name in sorted(used):
        unit = ET.SubElement(units, "Unit", name=name)
        ET.SubElement(unit, "BaseUnit", {k: str(v) for k, v in flat.UNITS[name].items()})
    return units


def log_categories(categories: dict[str, str]) -> ET.Element:
    """``LogCategories`` from name -> description."""
    element = ET.Element("LogCategories")
    for name, text in categories.items():
        ET.SubElement(element, "Category", name=name, description=text)
    return element


def native_model_description(source_sha256: str, version: str, source_files: list[str]) -> bytes:
    """The native FMU's model description (needs no execution tool; sources listed for other platforms)."""
    root = ET.Element("fmiModelDescription", {
        "fmiVersion": "2.0", "modelName": MODEL_NAME, "guid": guid(source_sha256), "description": DESCRIPTION,
        "author": "dualarm project", "version": version, "generationTool": f"dualarm {version} (native backend)",
        "variableNamingConvention": "structured", "numberOfEventIndicators": "0"})
    cs = ET.SubElement(root, "CoSimulation", {
        "modelIdentifier": MODEL_NAME, "needsExecutionTool": "false", "canHandleVariableCommunicationStepSize": "true",
        "canInterpolateInputs": "false", "maxOutputDerivativeOrder": "0", "canRunAsynchronuously": "false",
        "canBeInstantiatedOnlyOncePerProcess": "false", "canNotUseMemoryManagementFunctions": "false",
        "canGetAndSetFMUstate": "true", "canSerializeFMUstate": "true", "providesDirectionalDerivative": "false"})
    files = ET.SubElement(cs, "SourceFiles")
    files.append(ET.Comment(BUILD_NOTE))
    for name in source_files:
        ET.SubElement(files, "File", name=name)
    root.append(unit_definitions())
    root.append(log_categories(LOG_CATEGORIES))
    ET.SubElement(root, "DefaultExperiment", startTime="0.0", stopTime="3.0", stepSize="0.001")
    root.append(model_variables())
    root.append(model_structure())
    return _serialise(root)


def complete_python_description(xml: bytes, source_sha256: str) -> bytes:
    """pythonfmu's model description with this module's variables, structure, units and GUID.

    pythonfmu's CoSimulation element, log categories and default experiment are kept; its generation
    date is dropped (identical sources give an identical description).
    """
    root = ET.fromstring(xml)
    root.set("guid", guid(source_sha256))
    root.attrib.pop("generationDateAndTime", None)
    for tag in ("UnitDefinitions", "ModelVariables", "ModelStructure"):
        old = root.find(tag)
        if old is not None:
            root.remove(old)
    children = list(root)
    root.insert(children.index(root.find("CoSimulation")) + 1, unit_definitions())
    root.append(model_variables())
    root.append(model_structure())
    return _serialise(root)


def _serialise(root: ET.Element) -> bytes:
    ET.indent(root, "  ")
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True) + b"\n"


def config_header(source_sha256: str) -> str:
    """``config.h`` of the native FMU: GUID, value-reference layout, variable names, parameter defaults."""
    names = [s.name for s in [*INPUT_SCALARS, *OUTPUT_SCALARS, *flat.PARAMETERS]]
    defaults = flat.flatten(PlantConfig())
    lines = [
        "/* Generated by dualarm_fmu.model_description from dualarm_plant.flat: do not edit. */",
        "#ifndef DUALARM_CONFIG_H", "#define DUALARM_CONFIG_H", "", "#include <math.h>", "",
        f'#define DA_MODEL_GUID "{guid(source_sha256)}"',
        f"#define DA_VR_OUTPUTS {VR_OUTPUTS}", f"#define DA_VR_PARAMETERS {VR_PARAMETERS}",
        f"#define DA_N_VARIABLES {len(names)}", "",
        "static const char *const da_variable_names[DA_N_VARIABLES] = {",
        *(f'    "{n}",' for n in names), "};", "",
        "static const double da_parameter_defaults[DA_N_PARAMETERS] = {",
        *(f"    {float.hex(defaults[s.name])},  /* {s.name} = {defaults[s.name]!r} */" for s in flat.PARAMETERS),
        "};", "",
        "/* the declared min and max of each parameter: what the FMU accepts */",
        "static const double da_parameter_min[DA_N_PARAMETERS] = {",
        *(f"    {_c_double(parameter_range(f)[0])},  /* {s.name} */" for f in flat.FIELDS for s in f.scalars()),
        "};", "",
        "static const double da_parameter_max[DA_N_PARAMETERS] = {",
        *(f"    {_c_double(parameter_range(f)[1])},  /* {s.name} */" for f in flat.FIELDS for s in f.scalars()),
        "};", "",
        "/* the inputs' start values (the model description's) */",
        "static const double da_input_starts[DA_N_INPUTS] = {",
        *(f"    {float.hex(v)},  /* {s.name} = {v!r} */" for s, v in zip(INPUT_SCALARS, flat.input_starts())),
        "};", "", "#endif", ""]
    return "\n".join(lines)


def _c_double(value: float) -> str:
    """A C expression for a double: hexadecimal (exact), HUGE_VAL for infinities."""
    return ("-HUGE_VAL" if value < 0 else "HUGE_VAL") if math.isinf(value) else float.hex(value)
