"""FMU state: get/set and serialize/deserialize restore the whole internal state, bit for bit.

These tests drive fmpy's FMU2Slave directly (not dualarm.fmi), so they also check the FMI
state functions as any host sees them, for both backends (``any_fmu``).
"""

from __future__ import annotations

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (FMU2Slave, calloc, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, free)
from dualarm_plant import flat

H = 1e-3
_INPUTS = [s.name for sig in flat.INPUTS for s in sig.scalars()]
_OUTPUTS = [s.name for sig in flat.OUTPUTS for s in sig.scalars()]


class Instance:
    """A raw fmpy instance of the FMU, with its log lines."""

    def __init__(self, fmu_path, unzipdir, name: str, parameters: dict[str, float] | None = None) -> None:
        md = read_model_description(str(fmu_path))
        self.refs = {v.name: v.valueReference for v in md.modelVariables}
        self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir,
                             modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        self.messages: list[str] = []
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = fmi2CallbackLoggerTYPE(
            lambda env, inst, status, cat, msg: self.messages.append(f"{status}: {msg.decode()}"))
        self.callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self.callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self.fmu.instantiate(callbacks=self.callbacks, loggingOn=True)
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        if parameters:
            self.fmu.setReal([self.refs[n] for n in parameters], list(parameters.values()))
        self.fmu.exitInitializationMode()

    def step(self, t: float, tau: np.ndarray) -> None:
        self.fmu.setReal([self.refs[n] for n in _INPUTS], [*tau, *np.zeros(6)])
        self.fmu.doStep(t, H)

    def outputs(self) -> np.ndarray:
        return np.array(self.fmu.getReal([self.refs[n] for n in _OUTPUTS]))

    def close(self) -> None:
        self.fmu.terminate()
        self.fmu.freeInstance()


@pytest.fixture(scope="module")
def unzipdir(any_fmu, tmp_path_factory):
    return extract(str(any_fmu[1]), unzipdir=str(tmp_path_factory.mktemp("unzipped")))


def _torque(k: int, hold: np.ndarray) -> np.ndarray:
    """A torque that moves the chain (holding torque plus a few N m varying with the step index)."""
    return hold + 3.0 * np.sin(0.02 * k + np.arange(6))


def _run(inst: Instance, k0: int, n: int, hold: np.ndarray) -> np.ndarray:
    rows = []
    for k in range(k0, k0 + n):
        inst.step(k * H, _torque(k, hold))
        rows.append(inst.outputs())
    return np.array(rows)


def test_get_set_state_in_memory_is_bit_identical(any_fmu, unzipdir, holding_torque):
    inst = Instance(any_fmu[1], unzipdir, "in_memory")
    _run(inst, 0, 50, holding_torque)
    at_snapshot = inst.outputs()
    state = inst.fmu.getFMUstate()
    first = _run(inst, 50, 100, holding_torque)
    inst.fmu.setFMUstate(state)
    np.testing.assert_array_equal(inst.outputs(), at_snapshot,
                                  err_msg="outputs right after setFMUstate (held torques included)")
    second = _run(inst, 50, 100, holding_torque)
    inst.fmu.setFMUstate(state)  # a state can be restored more than once
    third = _run(inst, 50, 100, holding_torque)
    inst.fmu.freeFMUstate(state)
    inst.close()
    assert not np.array_equal(first[0], first[-1]), "the chain should move during the test"
    np.testing.assert_array_equal(second, first, err_msg="outputs stepping on from a restored state")
    np.testing.assert_array_equal(third, first, err_msg="outputs after restoring the same state twice")


def test_serialized_state_restores_into_another_instance(any_fmu, unzipdir, holding_torque):
    """The whole state travels: an instance with other parameters takes over gravity = 3 m/s^2."""
    fmu_path = any_fmu[1]
    source = Instance(fmu_path, unzipdir, "source", {"gravity": 3.0})
    _run(source, 0, 40, holding_torque)
    state = source.fmu.getFMUstate()
    data = source.fmu.serializeFMUstate(state)
    source.fmu.freeFMUstate(state)
    expected = _run(source, 40, 80, holding_torque)
    source.close()

    target = Instance(fmu_path, unzipdir, "target")  # default gravity 9.81
    _run(target, 0, 5, np.zeros(6))
    restored = target.fmu.deSerializeFMUstate(data)
    target.fmu.setFMUstate(restored)
    target.fmu.freeFMUstate(restored)
    got = _run(target, 40, 80, holding_torque)
    gravity = target.fmu.getReal([target.refs["gravity"]])[0]
    target.close()
    assert gravity == 3.0, "the parameters are part of the state"
    np.testing.assert_array_equal(got, expected, err_msg="outputs after a serialize / deserialize round trip")


def test_corrupt_serialized_state_is_logged_and_ignored(any_fmu, unzipdir, holding_torque):
    backend, fmu_path = any_fmu
    inst = Instance(fmu_path, unzipdir, "corrupt")
    _run(inst, 0, 10, holding_torque)
    before = inst.outputs()
    if backend == "python":   # pythonfmu returns OK whatever the slave does: the slave logs and ignores it
        bad = inst.fmu.deSerializeFMUstate(b"{not json")
        inst.fmu.setFMUstate(bad)
        inst.fmu.freeFMUstate(bad)
        assert any(m.startswith("3: setFMUstate failed") and "cannot deserialize" in m
                   for m in inst.messages), inst.messages
    else:                     # the native FMU refuses with fmi2Error, whatever is wrong with the bytes
        good = inst.fmu.getFMUstate()
        data = bytearray(inst.fmu.serializeFMUstate(good))
        inst.fmu.freeFMUstate(good)
        flipped = bytearray(data)
        flipped[len(data) // 2] ^= 0x40                        # one bit of a value: the checksum catches it
        foreign = bytearray(data)
        foreign[0:8] = b"OTHERFMU"
        cases = {"short": (b"{not json", "wrong size"), "flipped": (bytes(flipped), "checksum"),
                 "foreign": (bytes(foreign), "not an FMU state of DualArmPlant")}
        saved = inst.fmu.deSerializeFMUstate(bytes(data))
        for name, (blob, expected) in cases.items():
            with pytest.raises(FMICallException) as info:
                inst.fmu.deSerializeFMUstate(blob)
            assert info.value.status == 3, name
            assert "DeSerializeFMUstate" in inst.messages[-1] and expected in inst.messages[-1], (name, inst.messages)
            inst.fmu.setFMUstate(saved)   # an fmi2Error leaves the error state only this way (or fmi2Reset)
        inst.fmu.freeFMUstate(saved)
    np.testing.assert_array_equal(inst.outputs(), before, err_msg="outputs after setting a corrupt state")
    after = _run(inst, 10, 5, holding_torque)
    inst.close()
    assert np.all(np.isfinite(after)), "the instance steps on after the refused state"


def test_point_contact_state_carries_the_joint_angles(any_fmu, unzipdir):
    """The point contact's state has its joint angles too: a serialized state restores them into an
    instance that was set up with the rigid grasp's defaults, and both continue bit for bit."""
    from dualarm_plant import PlantConfig, PlantParams, PointContactChain
    params = PlantParams(grasp="point_contact", point_contact_E="printed", point_contact_Y2="printed",
                         bases=((0.0, 0.0), (1.0858, 0.0)), object_size=(0.5, 0.5), object_inertia=0.0052)
    config = PlantConfig(params=params, initial=PlantConfig().initial.__class__(
        z=(0.562, 1.417, 0.0), q=(2.356194490192345, 4.974188368183839, 5.235987755982989,
                                  0.7853981633974483, 1.3089969389957472, 1.0471975511965976)))
    values = flat.flatten(config)
    chain = PointContactChain(params)
    hold = chain.matrices(chain.terms(np.array(config.initial.z), np.zeros(3), np.array(config.initial.q)))["Gp"]
    source = Instance(any_fmu[1], unzipdir, "contact", values)
    _run(source, 0, 30, hold)
    state = source.fmu.getFMUstate()
    data = source.fmu.serializeFMUstate(state)
    source.fmu.freeFMUstate(state)
    expected = _run(source, 30, 40, hold)
    source.close()
    target = Instance(any_fmu[1], unzipdir, "rigid")
    restored = target.fmu.deSerializeFMUstate(data)
    target.fmu.setFMUstate(restored)
    target.fmu.freeFMUstate(restored)
    got = _run(target, 30, 40, hold)
    target.close()
    q = slice(9, 15)
    assert not np.array_equal(expected[0, q], expected[-1, q]), "the joint angles should move"
    np.testing.assert_array_equal(got, expected, err_msg="point contact after a serialize / deserialize round trip")
