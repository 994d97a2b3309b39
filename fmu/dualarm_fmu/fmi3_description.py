"""The FMI 3.0 FMU's ``modelDescription.xml`` and ``sources/buildDescription.xml``, from the variables of
:func:`dualarm_fmu.model_description.variables` (the table the FMI 2.0 description is made from).

- Value references: a variable's is its first element's in FMI 2.0 (``tau`` 0, ``tau_d`` 6, ``z[1]`` 12, ...),
  so the C serves both versions from one flat table; ``time`` (the independent variable FMI 3.0 requires)
  comes after it.
- Arrays where every element has one unit: ``tau``, ``tau_d``, ``q``, ``dq`` (6), the per-arm parameters
  (``link_lengths`` 2x3, ``bases`` 2x2, ...), ``object_size``, ``q0``. Signals whose elements have several
  units (``z``: m, m, rad; ``dz``, ``ddz``, ``F``, ``Fz``, ``z0``, ``dz0``) stay scalars with their FMI 2.0
  names (``z[1]``), under the ``flat`` naming convention (no name is parsed as an array access).
- Model exchange and co-simulation. The continuous states are ``z[1..3]`` and ``dz[1..3]`` (the rigid grasp's
  ``[z, dz]``); ``dz[k]`` carries ``derivative`` = the value reference of ``z[k]``, ``ddz[k]`` that of ``dz[k]``.
- ``ModelStructure``: Output and ContinuousStateDerivative with model exchange's dependencies on states and
  inputs, InitialUnknown with the inputs and parameters each output depends on (as in FMI 2.0, per array).
"""

from __future__ import annotations

from xml.etree import ElementTree as ET

from dualarm_fmu import model_description as md

#: Capabilities both FMI 3.0 interfaces declare.
_COMMON = {"modelIdentifier": md.MODEL_NAME, "needsExecutionTool": "false",
           "canBeInstantiatedOnlyOncePerProcess": "false", "canGetAndSetFMUState": "true",
           "canSerializeFMUState": "true", "providesDirectionalDerivatives": "false",
           "providesAdjointDerivatives": "false", "providesPerElementDependencies": "false"}
#: The FMI 2.0 log categories under FMI 3.0's status names.
LOG_CATEGORIES = {name.replace("fmi2", "fmi3"): text.replace("fmi2", "fmi3") for name, text in md.LOG_CATEGORIES.items()}


def _by_scalar() -> dict[str, md.Variable]:
    return {s.name: v for v in md.variables() for s in v.scalars}


def _vr(variable: md.Variable, k: int) -> int:
    """FMI 3.0 value reference of element k (an array's own for every element)."""
    return variable.vr if variable.is_array else variable.vr + k


def _refs(scalars) -> str:
    """The FMI 3.0 value references of these scalars, each once, in ascending order."""
    owner = _by_scalar()
    refs: list[int] = []
    for s in scalars:
        v = owner[s.name]
        r = _vr(v, v.scalars.index(s))
        if r not in refs:
            refs.append(r)
    return " ".join(map(str, sorted(refs)))


def _declarations() -> list[tuple[md.Variable, int]]:
    """(variable, element) of each FMI 3.0 declaration: element 0 for an array, every element otherwise."""
    return [(v, k) for v in md.variables() for k in (range(1) if v.is_array else range(len(v.scalars)))]


def model_variables() -> ET.Element:
    """``ModelVariables``: ``time``, then every variable in value-reference order."""
    mv = ET.Element("ModelVariables")
    ET.SubElement(mv, "Float64", name="time", valueReference=str(md.VR_TIME), causality="independent",
                  variability="continuous", description="simulation time [s]", unit="s")
    of_state = {d: state for state, d in md.DERIVATIVES.items()}
    by_name = {v.name: v for v in md.variables()}
    for v, k in _declarations():
        s = v.scalars[k]
        attrs = {"name": v.name if v.is_array else s.name, "valueReference": str(_vr(v, k)),
                 "description": f"{v.description} [{s.unit or '1'}]" if v.is_array else s.description,
                 "causality": v.causality, "variability": v.variability}
        if v.initial:
            attrs["initial"] = v.initial
        if s.unit:
            attrs["unit"] = s.unit
        for key, value in (("min", v.low), ("max", v.high)):
            if value is not None:
                attrs[key] = value
        if v.starts:
            attrs["start"] = " ".join(v.starts) if v.is_array else v.starts[k]
        if v.name in of_state:
            state = by_name[of_state[v.name]]
            attrs["derivative"] = str(_vr(state, k))
        element = ET.SubElement(mv, "Float64", attrs)
        if v.is_array:
            for n in v.shape:
                ET.SubElement(element, "Dimension", start=str(n))
    return mv


def model_structure() -> ET.Element:
    """``ModelStructure``: Output, ContinuousStateDerivative, InitialUnknown."""
    ms = ET.Element("ModelStructure")
    outputs = [(v, k) for v, k in _declarations() if v.causality == "output"]
    for v, k in outputs:
        ET.SubElement(ms, "Output", valueReference=str(_vr(v, k)), dependencies=_dependencies(v, k))
    by_name = {v.name: v for v in md.variables()}
    for state in md.STATES:
        derivative = by_name[md.DERIVATIVES[state]]
        for k in range(len(derivative.scalars)):
            ET.SubElement(ms, "ContinuousStateDerivative", valueReference=str(_vr(derivative, k)),
                          dependencies=_dependencies(derivative, k))
    scalars = {s.name: s for v in md.variables() for s in v.scalars}
    initial = md.initial_dependencies()   # inputs and parameters
    for v, k in outputs:
        elements = v.scalars if v.is_array else (v.scalars[k],)
        depends = [scalars[p] for s in elements for p in initial[s.name]]
        ET.SubElement(ms, "InitialUnknown", valueReference=str(_vr(v, k)), dependencies=_refs(depends))
    return ms


def _dependencies(variable: md.Variable, k: int) -> str:
    """Model exchange's knowns of element k (of every element, for an array)."""
    elements = range(len(variable.scalars)) if variable.is_array else (k,)
    return _refs([d for j in elements for d in md.output_dependencies(variable, j)])


def model_description(source_sha256: str, version: str) -> bytes:
    """The FMI 3.0 model description (instantiation token: the FMI 2.0 GUID of the same source hash)."""
    root = ET.Element("fmiModelDescription", {
        "fmiVersion": "3.0", "modelName": md.MODEL_NAME, "instantiationToken": md.guid(source_sha256),
        "description": md.DESCRIPTION, "author": "dualarm project", "version": version,
        "generationTool": f"dualarm {version} (native backend, FMI 3.0)", "variableNamingConvention": "flat"})
    ET.SubElement(root, "ModelExchange", {**_COMMON, "needsCompletedIntegratorStep": "false",
                                          "providesEvaluateDiscreteStates": "false"})
    ET.SubElement(root, "CoSimulation", {
        **_COMMON, "canHandleVariableCommunicationStepSize": "true", "maxOutputDerivativeOrder": "0",
        "providesIntermediateUpdate": "false", "mightReturnEarlyFromDoStep": "false",
        "canReturnEarlyAfterIntermediateUpdate": "false", "hasEventMode": "false",
        "providesEvaluateDiscreteStates": "false"})
    root.append(md.unit_definitions())
    root.append(md.log_categories(LOG_CATEGORIES))
    ET.SubElement(root, "DefaultExperiment", md.DEFAULT_EXPERIMENT)
    root.append(model_variables())
    root.append(model_structure())
    return md.serialise(root)


def build_description(source_files: list[str]) -> bytes:
    """``sources/buildDescription.xml``: the C files, the flag the exact agreement needs, and libm."""
    root = ET.Element("fmiBuildDescription", fmiVersion="3.0")
    config = ET.SubElement(root, "BuildConfiguration", modelIdentifier=md.MODEL_NAME,
                           description=md.BUILD_NOTE.strip())
    files = ET.SubElement(config, "SourceFileSet", language="C99", compilerOptions="-ffp-contract=off")
    for name in source_files:
        ET.SubElement(files, "SourceFile", name=name)
    ET.SubElement(config, "Library", name="m", description="the C maths library, where it is separate (-lm on Linux)")
    return md.serialise(root)
