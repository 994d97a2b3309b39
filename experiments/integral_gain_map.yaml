# ftsmc_integral's gain, chosen on the tuning set (the stability map's conditions) by the rule that chose
# nn_ftsmc_robust's: the largest integral gain of {1e4, 2e4, 4e4} that is ok in every cell where FTSMC is ok.
#   dualarm batch experiments/integral_gain_map.yaml --jobs 2 --out reports/integral_gain_map
#   python -m dualarm.batch.cell_map reports/integral_gain_map    # the status map per gain
# Trapezoidal integration and the gate 0.5 are nn_ftsmc_robust's (its module docstring gives why).
name: integral_gain_map
description: >-
  The stability map's cells (control period {0.5, 0.8, 1.0, 1.5, 2.0} ms x mass factor {1.0, 1.3, 1.6, 2.0} x
  start {on the path, the paper's offset} x the authors' disturbance x {1, 5}), FTSMC and ftsmc_integral at
  integral gains 1e4, 2e4 and 4e4 (the same on s and s_0; trapezoidal, gate 0.5), layers 1.0.
seed: 1
uncertainty:
  mass_factor: 1.3
disturbance:
  kind: authors
  scale: 1.0
controllers:
  - {name: ftsmc, type: ftsmc, boundary_layer: 1.0, boundary_layer_0: 1.0}
  - {name: ftsmc_integral_1e4, type: ftsmc_integral, boundary_layer: 1.0, boundary_layer_0: 1.0,
     integral_gain: 1.0e+4, integral_gain_0: 1.0e+4}
  - {name: ftsmc_integral_2e4, type: ftsmc_integral, boundary_layer: 1.0, boundary_layer_0: 1.0,
     integral_gain: 2.0e+4, integral_gain_0: 2.0e+4}
  - {name: ftsmc_integral_4e4, type: ftsmc_integral, boundary_layer: 1.0, boundary_layer_0: 1.0,
     integral_gain: 4.0e+4, integral_gain_0: 4.0e+4}
timing:
  duration: 3.0
  control_period: 1.0e-3
  plant_step: 1.0e-3
metrics:
  window: [1.0, null]
outputs:
  plots: []
  animation: false
  stability: false     # the rule needs the simulated statuses only
sweep:
  zip:
    - {timing.control_period: [0.5e-3, 0.8e-3, 1.0e-3, 1.5e-3, 2.0e-3],
       timing.plant_step: [0.5e-3, 0.8e-3, 1.0e-3, 1.5e-3, 2.0e-3]}
  grid:
    uncertainty.mass_factor: [1.0, 1.3, 1.6, 2.0]
    plant.initial.z: [[0.54, 1.4, 0.0], [0.562, 1.417, 0.0]]
    disturbance.scale: [1.0, 5.0]
