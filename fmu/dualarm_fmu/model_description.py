"""The FMU's ``modelDescription.xml``, from the variable table of :mod:`dualarm_plant.flat`, for both backends.

- Value references: inputs (``tau``, ``tau_d``), then outputs, then parameters, in ``flat`` order.
- Inputs: ``continuous``, start the torques that hold the object at the default pose (``flat.input_starts``;
  disturbances 0). Parameters: ``fixed``, start = the default, exact (``repr``), and
  ``min``/``max`` equal to what the FMU accepts (:func:`parameter_range`: lengths and masses
  >= the least positive double, gravity >= 0, ``max_condition`` >= the least double above 1, elbows in
  [-1, 1] and codes such as ``grasp`` in [0, 1], read as the nearer code; ``grasp`` is a structural parameter
  in effect, FMI 2.0 having no such causality). Outputs: ``continuous``, ``initial="calculated"``
  (they are computed from the parameters at initialization), no start.
- Model exchange (the native FMU): the continuous states are ``z[1..3]``, ``dz[1..3]`` (:data:`STATES`);
  ``dz[k]`` and ``ddz[k]`` carry ``derivative`` (``ModelStructure/Derivatives``).
- ``ModelStructure/Outputs``: with model exchange, each output's dependencies on the states and inputs there
  (:data:`OUTPUT_KNOWNS`: z on itself, ddz, F, Fz on every state and input, ...); in co-simulation the outputs
  change only in a step (the inputs are held over it), which the same declaration covers (dependencies may be a
  superset). Without model exchange (the python backend) every output has ``dependencies=""``.
- ``ModelStructure/InitialUnknowns``: every output, with the inputs and parameters it depends on at
  initialization, found by perturbing each of them in the numpy plant (:func:`initial_dependencies`,
  :func:`input_dependencies`: ddz, F and Fz follow the torques set in initialization mode).
- The GUID is derived from the source hash: identical sources give an identical description.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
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
#: FMI 3.0's independent variable ``time`` (FMI 2.0 has none): the value reference after the flat table's.
VR_TIME = VR_PARAMETERS + len(flat.PARAMETERS)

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


@dataclass(frozen=True)
class Variable:
    """One signal or field of :mod:`dualarm_plant.flat` as the model descriptions declare it.

    FMI 2.0 declares it as its ``scalars`` (value references ``vr``, ``vr + 1``, ...); FMI 3.0 as one array
    of ``shape`` with value reference ``vr`` when every element has one unit (:attr:`is_array`), else as the
    same scalars. Either way the value reference of element k is ``vr + k`` in the C's flat table.

    Attributes
    ----------
    name : the stem (``tau``, ``link_lengths``)
    vr : value reference of the first element
    shape : () for a scalar, (6,) for ``q``, (2, 3) for ``link_lengths``
    scalars : the elements in C order (FMI 2.0 names, units, descriptions)
    description : what the whole variable is
    causality : "input", "output" or "parameter"
    variability : "continuous" or "fixed"
    initial : "calculated" for outputs, else None (the default of the causality)
    starts : the elements' start values (``repr``), or None (outputs)
    low, high : the declared range (``min``, ``max``) of every element, or None
    """

    name: str
    vr: int
    shape: tuple[int, ...]
    scalars: tuple[flat.Scalar, ...]
    description: str
    causality: str
    variability: str
    initial: str | None
    starts: tuple[str, ...] | None
    low: str | None
    high: str | None

    @property
    def is_array(self) -> bool:
        """An FMI 3.0 array: more than one element, all of one unit."""
        return len(self.scalars) > 1 and len({s.unit for s in self.scalars}) == 1


@lru_cache(maxsize=1)
def variables() -> tuple[Variable, ...]:
    """Every variable in value-reference order: inputs, outputs, parameters (flat's order within each)."""
    out, vr = [], 0
    for causality, signals in (("input", flat.INPUTS), ("output", flat.OUTPUTS)):
        for sig in signals:
            scalars = tuple(sig.scalars())
            starts = tuple(repr(v) for v in flat.input_starts()[vr:vr + sig.size]) if causality == "input" else None
            out.append(Variable(sig.key, vr, () if sig.size == 1 else (sig.size,), scalars, sig.description, causality,
                                "continuous", "calculated" if causality == "output" else None, starts, None, None))
            vr += sig.size
    defaults = flat.flatten(PlantConfig())
    for f in flat.FIELDS:
        low, high = (None if math.isinf(b) else repr(b) for b in parameter_range(f))
        scalars = tuple(f.scalars())
        out.append(Variable(f.stem, vr, f.shape, scalars, f.meaning, "parameter", "fixed", None,
                            tuple(repr(defaults[s.name]) for s in scalars), low, high))
        vr += len(scalars)
    return tuple(out)


#: Model exchange's continuous states, in order: the rigid grasp's ``[z, dz]``; each state's derivative is
#: the output one step down this chain (der(z) = dz, der(dz) = ddz).
STATES = ("z", "dz")
DERIVATIVES = {"z": "dz", "dz": "ddz"}
#: The knowns each output depends on in model exchange (the states it is a function of; "inputs": also
#: tau and tau_d). "own": output element k is state element k. In co-simulation the outputs change only
#: in a step, so these dependencies are the model exchange ones (a superset is allowed).
OUTPUT_KNOWNS = {"z": ("own",), "dz": ("own",), "ddz": ("z", "dz", "inputs"), "q": ("z",), "dq": ("z", "dz"),
                 "F": ("z", "dz", "inputs"), "Fz": ("z", "dz", "inputs"), "condition": ("z",)}


def output_dependencies(variable: Variable, k: int) -> list[flat.Scalar]:
    """The knowns (states, inputs) element ``k`` of an output or derivative ``variable`` depends on in model
    exchange, as scalars."""
    by_name = {v.name: v for v in variables()}
    out: list[flat.Scalar] = []
    for known in OUTPUT_KNOWNS[variable.name]:
        if known == "own":
            out.append(variable.scalars[k])
        elif known == "inputs":
            out += [s for v in variables() if v.causality == "input" for s in v.scalars]
        else:
            out += list(by_name[known].scalars)
    return out


def _variable(parent: ET.Element, name: str, vr: int, description: str, causality: str, variability: str,
              real: dict[str, str | None], initial: str | None = None) -> None:
    attrs = {"name": name, "valueReference": str(vr), "description": description, "causality": causality,
             "variability": variability}
    if initial:
        attrs["initial"] = initial
    var = ET.SubElement(parent, "ScalarVariable", attrs)
    ET.SubElement(var, "Real", {k: v for k, v in real.items() if v is not None})


def model_variables(model_exchange: bool = False) -> ET.Element:
    """The FMI 2.0 ``ModelVariables`` element (value references 0.. in the order inputs, outputs, parameters);
    with ``model_exchange``, dz and ddz name the states they are derivatives of (``derivative``)."""
    mv = ET.Element("ModelVariables")
    index = {s.name: i + 1 for i, s in enumerate(s for v in variables() for s in v.scalars)}
    of_state = {d: state for state, d in DERIVATIVES.items()} if model_exchange else {}
    by_name = {v.name: v for v in variables()}
    for v in variables():
        for k, s in enumerate(v.scalars):
            real = {"unit": s.unit or None, "start": v.starts[k] if v.starts else None, "min": v.low, "max": v.high}
            if v.name in of_state:
                real["derivative"] = str(index[by_name[of_state[v.name]].scalars[k].name])
            _variable(mv, s.name, v.vr + k, s.description, v.causality, v.variability, real, v.initial)
    return mv


def parameter_range(field: flat.Field) -> tuple[float, float]:
    """The closed range [min, max] of a parameter field's values that the FMU accepts (+-inf: unbounded)."""
    if field.codes:
        numbers = [number for _, number in field.codes]
        return min(numbers), max(numbers)
    return _RANGES.get(field.check, (-math.inf, math.inf))


def model_structure(model_exchange: bool = False) -> ET.Element:
    """FMI 2.0 ``ModelStructure``: Outputs, with model exchange Derivatives (and the outputs' dependencies on
    states and inputs; without it none: outputs change only in a step), and InitialUnknowns (the inputs and
    parameters each output depends on at initialization)."""
    index = {s.name: i + 1 for i, s in enumerate(s for v in variables() for s in v.scalars)}
    deps = initial_dependencies()
    outputs = [v for v in variables() if v.causality == "output"]
    by_name = {v.name: v for v in variables()}
    ms = ET.Element("ModelStructure")
    element = ET.SubElement(ms, "Outputs")
    for v in outputs:
        for k, s in enumerate(v.scalars):
            known = output_dependencies(v, k) if model_exchange else []
            ET.SubElement(element, "Unknown", index=str(index[s.name]),
                          dependencies=" ".join(map(str, sorted(index[d.name] for d in known))))
    if model_exchange:
        element = ET.SubElement(ms, "Derivatives")
        for state in STATES:
            derivative = by_name[DERIVATIVES[state]]
            for k, s in enumerate(derivative.scalars):
                ET.SubElement(element, "Unknown", index=str(index[s.name]), dependencies=" ".join(
                    map(str, sorted(index[d.name] for d in output_dependencies(derivative, k)))))
    initial = ET.SubElement(ms, "InitialUnknowns")
    for v in outputs:
        for s in v.scalars:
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


#: Capabilities both FMI 2.0 interfaces (co-simulation, model exchange) declare.
_FMI2_COMMON = {"modelIdentifier": MODEL_NAME, "needsExecutionTool": "false",
                "canBeInstantiatedOnlyOncePerProcess": "false", "canNotUseMemoryManagementFunctions": "false",
                "canGetAndSetFMUstate": "true", "canSerializeFMUstate": "true", "providesDirectionalDerivative": "false"}
DEFAULT_EXPERIMENT = {"startTime": "0.0", "stopTime": "3.0", "stepSize": "0.001"}


def native_model_description(source_sha256: str, version: str, source_files: list[str],
                             model_exchange: bool = True) -> bytes:
    """The native FMU's FMI 2.0 model description: co-simulation and (``model_exchange``) model exchange (needs
    no execution tool; sources listed for other platforms)."""
    root = ET.Element("fmiModelDescription", {
        "fmiVersion": "2.0", "modelName": MODEL_NAME, "guid": guid(source_sha256), "description": DESCRIPTION,
        "author": "dualarm project", "version": version, "generationTool": f"dualarm {version} (native backend)",
        "variableNamingConvention": "structured", "numberOfEventIndicators": "0"})
    interfaces = []
    if model_exchange:
        interfaces.append(ET.SubElement(root, "ModelExchange", {**_FMI2_COMMON,
                                                                "completedIntegratorStepNotNeeded": "true"}))
    interfaces.append(ET.SubElement(root, "CoSimulation", {
        **_FMI2_COMMON, "canHandleVariableCommunicationStepSize": "true", "canInterpolateInputs": "false",
        "maxOutputDerivativeOrder": "0", "canRunAsynchronuously": "false"}))
    for interface in interfaces:
        files = ET.SubElement(interface, "SourceFiles")
        files.append(ET.Comment(BUILD_NOTE))
        for name in source_files:
            ET.SubElement(files, "File", name=name)
    root.append(unit_definitions())
    root.append(log_categories(LOG_CATEGORIES))
    ET.SubElement(root, "DefaultExperiment", DEFAULT_EXPERIMENT)
    root.append(model_variables(model_exchange))
    root.append(model_structure(model_exchange))
    return serialise(root)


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
    return serialise(root)


def serialise(root: ET.Element) -> bytes:
    """The XML document of ``root``, indented, with its declaration."""
    ET.indent(root, "  ")
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True) + b"\n"


def config_header(source_sha256: str, fmi: int = 2) -> str:
    """``config.h`` of the native FMU: GUID, value-reference layout, variable names, parameter defaults; for
    FMI 3.0 also the value reference of ``time`` and each FMI 3.0 variable's element count by its value
    reference (``da_fmi3_sizes``: 0 where no variable starts)."""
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
        "};", ""]
    if fmi == 3:
        sizes = [0] * len(names)
        for v in variables():
            for k in (range(1) if v.is_array else range(len(v.scalars))):
                sizes[v.vr + k] = len(v.scalars) if v.is_array else 1
        lines += [f"#define DA_VR_TIME {VR_TIME}", "",
                  "/* FMI 3.0: elements of the variable with this value reference (0: none starts here). */",
                  "static const unsigned char da_fmi3_sizes[DA_N_VARIABLES] = {",
                  *(f"    {n},  /* {name} */" for n, name in zip(sizes, names)), "};", ""]
    lines += ["#endif", ""]
    return "\n".join(lines)


def _c_double(value: float) -> str:
    """A C expression for a double: hexadecimal (exact), HUGE_VAL for infinities."""
    return ("-HUGE_VAL" if value < 0 else "HUGE_VAL") if math.isinf(value) else float.hex(value)
