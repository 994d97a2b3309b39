"""dualarm_plant.flat: one table between PlantConfig and the FMU's flat variable names."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from dualarm_plant import InitialState, IntegratorSettings, Plant, PlantConfig, PlantParams, flat


def test_flatten_unflatten_round_trip_of_a_changed_config():
    config = PlantConfig(params=PlantParams().scaled(1.3), initial=InitialState(z=(0.55, 1.41, 0.02)),
                         integrator=IntegratorSettings(step=5e-4, max_condition=200.0))
    values = flat.flatten(config)
    assert list(values) == [s.name for s in flat.PARAMETERS]
    assert values["link_masses[2,1]"] == 1.5 * 1.3 and values["z0[3]"] == 0.02 and values["elbows[1]"] == -1.0
    assert flat.unflatten(values) == config


def test_unflatten_keeps_defaults_for_names_not_given():
    assert flat.unflatten({}) == PlantConfig()
    assert flat.unflatten({"bases[2,1]": 1.5}).params.bases == ((0.0, 0.0), (1.5, 0.0))


def test_unflatten_reports_every_problem_at_once():
    with pytest.raises(ValueError) as info:
        flat.unflatten({"gravity": float("nan"), "elbows[2]": 1.5, "link_lengths[1,3]": -0.6, "mass": 1.0})
    message = str(info.value)
    for expected in ("unknown parameter 'mass'", "gravity: expected a finite number",
                     "elbows[2]: expected +1 or -1", "link_lengths[1,3]: expected a positive number"):
        assert expected in message, message


def test_names_are_unique_and_units_are_defined():
    scalars = [*flat.PARAMETERS, *(s for sig in (*flat.INPUTS, *flat.OUTPUTS) for s in sig.scalars())]
    names = [s.name for s in scalars]
    assert len(names) == len(set(names))
    assert {s.unit for s in scalars if s.unit} <= set(flat.UNITS)


def test_output_values_follow_the_outputs_table():
    plant = Plant(PlantConfig())
    plant.step(np.ones(6), np.zeros(6), 1e-3)
    outputs = plant.outputs()
    packed = np.array(flat.output_values(outputs))
    k = 0
    for signal in flat.OUTPUTS:
        np.testing.assert_array_equal(packed[k:k + signal.size], np.ravel(getattr(outputs, signal.key)),
                                      err_msg=f"output_values: {signal.key}")
        k += signal.size
    assert k == flat.OUTPUT_SIZE == 31


def test_float_entry_points_of_the_fmu_slave_match_step_and_outputs_bit_for_bit():
    """The slave steps with Plant.step_floats and reads Plant.output_floats; the runner's in-process
    plant uses step and outputs. Same floats, so the two must agree exactly, step after step."""
    rng = np.random.default_rng(7)
    by_array, by_floats = Plant(PlantConfig()), Plant(PlantConfig())
    for k in range(5):
        tau, tau_d = rng.normal(0.0, 2.0, 6), rng.normal(0.0, 0.5, 6)
        by_array.step(tau, tau_d, 1e-3)
        by_floats.step_floats(tau.tolist(), tau_d.tolist(), 1e-3)
        expected = flat.output_values(by_array.outputs())
        assert by_floats.output_floats() == expected, f"step {k}"
        assert flat.output_values(by_floats.outputs()) == expected, f"step {k}, outputs() of the float path"
    assert all(type(v) is float for v in by_floats.output_floats())
    with pytest.raises(ValueError, match="6 entries"):
        by_floats.step_floats([0.0] * 5, [0.0] * 6, 1e-3)
    with pytest.raises(ValueError, match="step size"):
        by_floats.step_floats([0.0] * 6, [0.0] * 6, -1e-3)
    assert by_floats.output_floats() == expected, "a refused step changed the state"


def test_every_config_field_is_an_fmu_parameter():
    """A field added to PlantParams, InitialState or IntegratorSettings must get a row in flat.FIELDS."""
    for group, cls in (("params", PlantParams), ("initial", InitialState), ("integrator", IntegratorSettings)):
        declared = {f.attr for f in flat.FIELDS if f.group == group}
        assert declared == {f.name for f in dataclasses.fields(cls)}, group
