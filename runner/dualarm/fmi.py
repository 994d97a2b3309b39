"""The plant FMU through fmpy: the only module of the runner that touches fmpy.

An FMI 2.0 FMU (``fmi2SetReal``, ``fmi2DoStep``, ``fmi2GetReal``) or an FMI 3.0 one (``fmi3SetFloat64``,
``fmi3DoStep``, ``fmi3GetFloat64``, its arrays such as ``tau`` one value reference each), read from the model
description: the same steps give the same numbers (the same C). Value references are resolved once; each
step sets all inputs in one call and ``read`` gets all outputs in one call, through buffers allocated once.
Those three per-step calls go to the library's functions directly (``argtypes`` unset, every argument a
ctypes object made beforehand, the status checked here as fmpy checks it): fmpy's wrappers and ctypes'
argument conversion cost more than a native FMU's whole step.

>>> with PlantFMU("build/DualArmPlant.fmu") as fmu:          # doctest: +SKIP
...     fmu.initialize({"gravity": 0.0})
...     fmu.step(0.0, 1e-3, tau=np.zeros(6), tau_d=np.zeros(6))
...     z = fmu.read()[PlantFMU.OUTPUTS["z"]]
"""

from __future__ import annotations

import ctypes
import shutil
import tempfile
from pathlib import Path
from typing import Mapping

import numpy as np
from dualarm_plant import flat
from dualarm_fmu.archive import extract
from dualarm_fmu.build import load_fmu
from fmpy import read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (FMU2Slave, calloc, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, fmi2Component, fmi2Real, fmi2True,
                       fmi2ValueReference, fmi2Warning, free)
from fmpy.fmi3 import FMU3Slave, fmi3Boolean, fmi3Float64

_STATUS = ("ok", "warning", "discard", "error", "fatal", "pending")


def _covered(md) -> list[tuple[int, list[str]]]:
    """(value reference, the flat scalar names it holds) of each model variable: one name in FMI 2.0, an FMI 3.0
    array's elements (``tau`` -> ``tau[1]``..``tau[6]``)."""
    stems = {**{sig.key: [s.name for s in sig.scalars()] for sig in (*flat.INPUTS, *flat.OUTPUTS)},
             **{f.stem: [s.name for s in f.scalars()] for f in flat.FIELDS}}
    return [(v.valueReference, stems.get(v.name, [v.name]) if getattr(v, "dimensions", None) else [v.name])
            for v in md.modelVariables]


def _refs(covered: list[tuple[int, list[str]]], names: list[str], fmu_path: Path) -> list[int]:
    """The value references that hold ``names`` in this order (each whole array once)."""
    owner = {n: (vr, held) for vr, held in covered for n in held}
    missing = [n for n in names if n not in owner]
    if missing:
        raise ValueError(f"{fmu_path}: not a DualArmPlant FMU of this version, missing {missing}")
    refs, order = [], []
    for n in names:
        vr, held = owner[n]
        if vr not in refs:
            refs.append(vr)
            order += held
    if order != names:
        raise ValueError(f"{fmu_path}: not a DualArmPlant FMU of this version (its variables hold {order}, "
                         f"expected {names})")
    return refs


def _slices(signals: tuple[flat.Signal, ...]) -> dict[str, slice]:
    out, k = {}, 0
    for s in signals:
        out[s.key] = slice(k, k + s.size)
        k += s.size
    return out


class FMUError(RuntimeError):
    """An FMI call failed.

    Attributes
    ----------
    function : name of the FMI function, e.g. ``"fmi2DoStep"``
    status : FMI status (2 discard, 3 error, 4 fatal). For ``fmi2ExitInitializationMode`` it is
        the status the FMU logged: pythonfmu returns OK from that call whatever the slave does.
    time : s, the communication point (start time for initialization)
    messages : the FMU's log lines during the call
    """

    def __init__(self, function: str, status: int, time: float, messages: list[str]) -> None:
        label = _STATUS[status] if 0 <= status < len(_STATUS) else "illegal"
        detail = "\n".join(messages) if messages else "no log message"
        super().__init__(f"{function} failed with status {status} ({label}) at t = {time:.9g} s:\n{detail}")
        self.function = function
        self.status = status
        self.time = time
        self.messages = list(messages)


class PlantFMU:
    """One instance of the DualArmPlant FMU.

    Parameters
    ----------
    fmu_path : Path
        The FMU file, FMI 2.0 or 3.0 (co-simulation): read once and checked
        (:func:`dualarm_fmu.build.load_fmu`: bounded archive, every member the bytes its build record's sha256
        was taken of), then extracted from those bytes into a temporary folder (removed by ``close``, and on
        every failure here).
    instance_name : str

    Raises
    ------
    dualarm_fmu.build.FMUDamaged
        The file fails the checks (nothing is extracted, no folder is left).

    Attributes
    ----------
    OUTPUTS : dict[str, slice]
        Slices of ``read()``'s array: ``z, dz, ddz, q, dq, F, Fz, condition``.
    messages : list[str]
        Every log line of this instance, ``"[status] category: message"``.
    fmi : int
        The FMU's FMI major version, 2 or 3.
    sha256 : str
        Of the FMU file's bytes as read here: what this instance runs.
    build_info : dict
        The FMU's build record (``source_sha256``, ``backend``, ...).
    """

    OUTPUTS: dict[str, slice] = _slices(flat.OUTPUTS)

    def __init__(self, fmu_path: Path, instance_name: str = "plant") -> None:
        self.messages: list[str] = []
        self._used = False
        self._fatal = False
        self._unzipdir = None
        self._fmu = None
        loaded = load_fmu(fmu_path)
        self.sha256, self.build_info = loaded.sha256, loaded.info
        self._unzipdir = tempfile.mkdtemp(prefix="dualarm-fmu-")
        try:
            extract(loaded.archive, Path(self._unzipdir))
            self._open(fmu_path, instance_name)
        except BaseException:
            shutil.rmtree(self._unzipdir, ignore_errors=True)
            self._unzipdir = None
            raise

    def _open(self, fmu_path: Path, instance_name: str) -> None:
        """Resolve the value references from the extracted model description and instantiate the FMU."""
        md = read_model_description(self._unzipdir)
        self.fmi = 3 if md.fmiVersion.startswith("3") else 2
        covered = _covered(md)
        inputs = [s.name for sig in flat.INPUTS for s in sig.scalars()]
        outputs = [s.name for sig in flat.OUTPUTS for s in sig.scalars()]
        vr_in, vr_out = _refs(covered, inputs, fmu_path), _refs(covered, outputs, fmu_path)
        #: parameter name -> (value reference, element, elements there)
        self._parameter_refs = {n: (vr, held.index(n), len(held)) for vr, held in covered for n in held
                                if n in {s.name for s in flat.PARAMETERS}}
        self._vr_in = (fmi2ValueReference * len(vr_in))(*vr_in)
        self._vr_out = (fmi2ValueReference * len(vr_out))(*vr_out)
        self._in = (fmi2Real * len(inputs))()
        self._out = (fmi2Real * len(outputs))()
        self._in_array = np.ctypeslib.as_array(self._in)
        self._out_array = np.ctypeslib.as_array(self._out)
        try:
            fmu = self._instantiate(md, instance_name)
        except Exception as exc:
            raise FMUError(f"fmi{self.fmi}Instantiate", 4, 0.0, self.messages + [repr(exc)]) from exc
        self._fmu = fmu
        # Own function objects (``dll[name]`` makes a new one; fmpy's keep their argtypes).
        real = "Real" if self.fmi == 2 else "Float64"
        self._names = tuple(f"fmi{self.fmi}{name}" for name in (f"Set{real}", "DoStep", f"Get{real}"))
        self._c = fmi2Component(fmu.component)
        self._set_real, self._do_step, self._get_real = (fmu.dll[name] for name in self._names)
        for function in (self._set_real, self._do_step, self._get_real):
            function.restype = ctypes.c_int
        n_in, n_out = ctypes.c_size_t(len(inputs)), ctypes.c_size_t(len(outputs))
        if self.fmi == 3:   # (instance, vr, nvr, values, nValues); doStep's four results by reference
            self._set_args = (self._c, self._vr_in, ctypes.c_size_t(len(vr_in)), self._in, n_in)
            self._get_args = (self._c, self._vr_out, ctypes.c_size_t(len(vr_out)), self._out, n_out)
            self._step_flags = (fmi3Boolean(True), *(ctypes.byref(x) for x in (fmi3Boolean(), fmi3Boolean(),
                                                                                 fmi3Boolean(), fmi3Float64())))
        else:               # (component, vr, nvr, values)
            self._set_args = (self._c, self._vr_in, n_in, self._in)
            self._get_args = (self._c, self._vr_out, n_out, self._out)
            self._step_flags = (ctypes.c_int(fmi2True),)

    def _instantiate(self, md, instance_name: str):
        """fmpy's FMU2Slave or FMU3Slave, instantiated with this object's logger (the library unloaded on failure)."""
        common = dict(guid=md.guid, unzipDirectory=self._unzipdir, modelIdentifier=md.coSimulation.modelIdentifier,
                      instanceName=instance_name)
        fmu = FMU3Slave(**common) if self.fmi == 3 else FMU2Slave(**common)
        try:
            if self.fmi == 3:
                fmu.instantiate(loggingOn=True, logMessage=self._log3)
            else:
                self._callbacks = fmi2CallbackFunctions()
                self._callbacks.logger = fmi2CallbackLoggerTYPE(self._log)
                self._callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
                self._callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
                fmu.instantiate(callbacks=self._callbacks, loggingOn=True)
            # every category but the per-call debug log: logCalls, on with loggingOn, would call back into
            # Python three times a step (doubling the step's cost) and grow ``messages`` by three lines a step
            if "logCalls" in {getattr(c, "name", c) for c in md.logCategories}:
                fmu.setDebugLogging(False, ["logCalls"])
        except Exception:
            fmu.freeLibrary()
            raise
        return fmu

    def _log(self, env, instance_name, status, category, message) -> None:
        """FMI 2.0's logger: the message is a printf format (a literal % doubled)."""
        self._log3(env, status, category, (message or b"").replace(b"%%", b"%"))

    def _log3(self, env, status, category, message) -> None:
        """FMI 3.0's logger: the message is plain text."""
        text = (message or b"").decode("utf-8", "replace")
        label = _STATUS[status] if 0 <= status < len(_STATUS) else str(status)
        self.messages.append(f"[{label}] {(category or b'').decode('utf-8', 'replace')}: {text}")

    def _fail(self, exc: FMICallException, time: float, first: int) -> FMUError:
        # After fmi2Fatal pythonfmu has already released the Python instance: any further call on
        # it (even terminate or free) would touch freed memory, so the instance is abandoned.
        if exc.status >= 4 and not self._fatal:
            self._fatal = True
            self._refuse_steps("the instance was lost to an earlier fmi2Fatal; make a new PlantFMU", 4)
        return FMUError(exc.function, exc.status, time, self.messages[first:])

    def _refuse_steps(self, reason: str, status: int) -> None:
        """From now on step and read fail with ``status`` and ``reason`` logged, never calling the library
        (the direct calls have no instance check of their own)."""
        def refuse(*_args) -> int:
            self.messages.append(f"[{_STATUS[status]}] PlantFMU: {reason}")
            return status
        self._set_real = self._do_step = self._get_real = refuse

    def initialize(self, parameters: Mapping[str, float] = {}, start_time: float = 0.0,
                   inputs: np.ndarray | None = None) -> None:
        """Reset if already used, set parameters (names of ``dualarm_plant.flat``) and ``inputs`` (tau and tau_d,
        (12,), N m; default: the FMU's start values, the holding torques), enter and exit initialization. The
        inputs held at the start time set the outputs ddz, F and Fz there.

        Raises
        ------
        ValueError
            If a parameter name is not one of this FMU's parameters (nothing is called then).
        FMUError
            If an FMI call fails or the FMU logs an error while initializing (e.g. an unreachable
            initial pose).
        """
        unknown = sorted(set(parameters) - set(self._parameter_refs))
        if unknown:
            raise ValueError(f"unknown FMU parameters {unknown}; known: {sorted(self._parameter_refs)}")
        if self._fatal:
            raise FMUError("fmi2Reset", 4, start_time, ["the instance was lost to an earlier fmi2Fatal; "
                                                        "make a new PlantFMU"])
        first = len(self.messages)
        fmu = self._fmu
        try:
            if self._used:
                fmu.reset()
            self._used = True
            if self.fmi == 3:
                fmu.enterInitializationMode(startTime=start_time)
                self._set_parameters3(parameters)
                if inputs is not None:
                    fmu.setFloat64(list(self._vr_in), np.asarray(inputs, dtype=float).reshape(12).tolist())
                fmu.exitInitializationMode()   # into step mode (the instance has no event mode)
            else:
                fmu.setupExperiment(startTime=start_time)
                fmu.enterInitializationMode()
                if parameters:
                    names = list(parameters)
                    fmu.setReal([self._parameter_refs[n][0] for n in names], [float(parameters[n]) for n in names])
                if inputs is not None:
                    fmu.setReal(list(self._vr_in), np.asarray(inputs, dtype=float).reshape(12).tolist())
                fmu.exitInitializationMode()
        except FMICallException as exc:
            raise self._fail(exc, start_time, first) from None
        errors = [m for m in self.messages[first:] if m.startswith(("[error]", "[fatal]"))]
        if errors:
            raise FMUError("fmi2ExitInitializationMode", 3, start_time, self.messages[first:])

    def _set_parameters3(self, parameters: Mapping[str, float]) -> None:
        """FMI 3.0: each array that holds a given parameter set whole (its other elements as the FMU has them)."""
        arrays: dict[int, list[float]] = {}
        for name, value in parameters.items():
            vr, k, n = self._parameter_refs[name]
            if vr not in arrays:
                arrays[vr] = list(self._fmu.getFloat64([vr], n)) if n > 1 else [0.0]
            arrays[vr][k] = float(value)
        if arrays:
            self._fmu.setFloat64(list(arrays), [x for values in arrays.values() for x in values])

    def step(self, t: float, h: float, tau: np.ndarray, tau_d: np.ndarray) -> None:
        """Set tau (6,) and tau_d (6,), N m, in one call, then ``fmi2DoStep(t, h)``.

        Raises
        ------
        FMUError
            With status 2 (discard) if the plant refused the step (non-finite input, negative
            step, singular or unreachable pose); the FMU's state is then unchanged.
        """
        self._in_array[:6] = tau
        self._in_array[6:] = tau_d
        first = len(self.messages)
        status = self._set_real(*self._set_args)
        if status > fmi2Warning:
            raise self._fail(FMICallException(self._names[0], status), t, first)
        status = self._do_step(self._c, ctypes.c_double(t), ctypes.c_double(h), *self._step_flags)
        if status > fmi2Warning:
            raise self._fail(FMICallException(self._names[1], status), t, first)

    def read(self) -> np.ndarray:
        """All outputs, (31,), in one ``fmi2GetReal`` (``fmi3GetFloat64``) call; slice with ``OUTPUTS``."""
        first = len(self.messages)
        status = self._get_real(*self._get_args)
        if status > fmi2Warning:
            raise self._fail(FMICallException(self._names[2], status), float("nan"), first)
        return self._out_array.copy()

    def close(self) -> None:
        """Terminate and free the instance, unload the library, remove the extracted files."""
        fmu, self._fmu = self._fmu, None
        if fmu is not None and not self._fatal:
            try:
                if self._used:
                    fmu.terminate()
            except FMICallException:
                pass  # terminate after a discarded step may refuse; freeing is what matters
            fmu.freeInstance()
        if fmu is not None:
            self._refuse_steps("the instance is closed", 3)
        if self._unzipdir is not None:
            shutil.rmtree(self._unzipdir, ignore_errors=True)
            self._unzipdir = None

    def __enter__(self) -> "PlantFMU":
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()
