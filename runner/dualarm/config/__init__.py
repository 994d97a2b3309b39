"""Experiment files: YAML in, a frozen, fully validated :class:`ExperimentConfig` out.

An experiment file is a YAML mapping (safe YAML, duplicate keys rejected, within the bounds of :mod:`.loading`) with the
top-level keys of :class:`ExperimentConfig`. Every key is checked; unknown keys are errors.
Every problem is collected and reported at once, each as
``<file>: <key path>: expected ..., got ...`` (a :class:`ConfigError`).

Overrides (``--set KEY=VALUE``, ablation ``set`` blocks)
---------------------------------------------------------
``KEY`` is a dotted path into the file's mapping. A list item is addressed by its 0-based
index (``controllers.1.K2`` or ``controllers[1].K2``) or, for lists of named items
(controllers, ablations), by its ``name`` (``controllers.nn_ftsmc.K2``). Missing
intermediate mappings are created (the validator then checks the key exists in the schema).
``VALUE`` is parsed as one safe YAML value (same bounds): ``5``, ``1.0e-3``, ``true``,
``null``, ``abc``, ``[300, 600, 600]``; it is never evaluated as code. Numbers are read as YAML 1.2 reads
them (``1e-3`` and ``1.0e4`` are floats, not YAML 1.1's strings); a quoted ``"1e-3"`` is a string, which
no number field accepts (the JSON Schema agrees).

Composition: ``extends: other.yaml`` (:mod:`.extends`) merges a file onto another before the overrides.

Mapping to the FMU
------------------
``plant`` holds the controller's *nominal* parameters (defaults = the FMU's defaults,
:class:`dualarm_plant.PlantParams`); the FMU gets them after ``uncertainty`` is applied
(``PlantParams.scaled`` / ``scaled_by``), through ``dualarm_plant.flat.flatten``.
``timing.plant_step`` is the FMU's RK4 step parameter: each control period h is split into
``ceil(h / plant_step)`` equal RK4 steps, so when h is not a multiple of it the plant
integrates with the slightly smaller step ``h / ceil(h / plant_step)``.

Modules: :mod:`.schema` (sections and their JSON Schema), :mod:`.fields` (field types),
:mod:`.loading` (YAML), :mod:`.extends` (``extends:``), :mod:`.overrides` (``--set``), :mod:`.checks` (complete validation),
:mod:`.path_check` (reachable, non-singular path), :mod:`.messages` (error lines), :mod:`.cli`.
"""

from .checks import load_experiment, validate, variant_raw
from .cli import EXIT_BAD_INPUT, EXIT_OK, cli_schema, cli_show, cli_validate
from .fields import Elbows, Name, Number, Positive
from .extends import Composed, load_composed
from .loading import load_raw
from .messages import ConfigError, format_path, pydantic_errors
from .overrides import apply_overrides, parse_key, set_key
from .schema import (Ablation, ControllerSpec, DivergenceSection, ExperimentConfig, InitialSection, MetricsSection,
                     OutputsSection, PaperSection, PlantSection, PlotNames, RandomFactors, Scalable, SweepRange,
                     SweepSection, SweepValues, TimingSection, UncertaintySection, json_schema)

__all__ = ["Ablation", "Composed", "ConfigError", "ControllerSpec", "DivergenceSection", "EXIT_BAD_INPUT", "EXIT_OK", "Elbows",
           "ExperimentConfig", "InitialSection", "MetricsSection", "Name", "Number", "OutputsSection", "PaperSection",
           "PlantSection", "PlotNames", "Positive", "RandomFactors", "Scalable", "SweepRange", "SweepSection",
           "SweepValues", "TimingSection", "UncertaintySection", "apply_overrides", "cli_schema", "cli_show", "cli_validate",
           "format_path", "json_schema", "load_composed", "load_experiment", "load_raw", "parse_key", "pydantic_errors", "set_key",
           "validate", "variant_raw"]
