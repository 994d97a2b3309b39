"""What makes the ``DualArmPlant`` FMU: the C sources, the model description, the builders, the pythonfmu slave.

- :mod:`dualarm_fmu.build`: ``build_fmu`` (native or python backend), the build record, damage checks;
- :mod:`dualarm_fmu.model_description`: ``modelDescription.xml`` and ``config.h`` from ``dualarm_plant.flat``;
- :mod:`dualarm_fmu.native_build`: the C compiler, its flags and the per-user cache;
- :mod:`dualarm_fmu.slave`: the pythonfmu slave of the python backend (no physics: it calls ``dualarm_plant``);
- ``native/``: the plant's equations in C (``dualarm_model.c``) and the FMI 2.0 plumbing (``fmi2_functions.c``).

The host side (loading the FMU through fmpy, the C equations in-process) lives in the ``dualarm`` runner.
"""
