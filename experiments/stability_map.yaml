# Where does each controller hold?  dualarm batch experiments/stability_map.yaml --jobs 2 --out reports/stability_map
# Control period x plant mass factor x start (on the path / the paper's offset) x disturbance scale,
# FTSMC, the paper's NN-FTSMC (Gamma = 200) and the robust NN-FTSMC (nn_ftsmc_robust), with the
# predictor's verdict (dualarm stability) recorded in every run's metrics.json beside the simulated status.
# Gains: the paper's K1, gamma, beta; K2 = 5, K3 = 50 with boundary layers 1.0 (with layers 0.1 FTSMC
# chatters at 1 ms: predicted largest stable period 0.875 ms); the plant's RK4 step equals the period.
name: stability_map
description: >-
  Control period {0.5, 0.8, 1.0, 1.5, 2.0} ms x mass factor {1.0, 1.3, 1.6, 2.0} x start {on the path,
  the paper's offset (0.562, 1.417, 0)} x the authors' disturbance x {1, 5}; FTSMC, NN-FTSMC (paper),
  NN-FTSMC robust. Improvement over the window t >= 1 s for the offset start (the reaching phase dominates
  the whole-run RMSE there).
seed: 1
uncertainty:
  mass_factor: 1.3
disturbance:
  kind: authors
  scale: 1.0
controllers:
  - name: ftsmc
    type: ftsmc
    boundary_layer: 1.0
    boundary_layer_0: 1.0
  - name: nn_ftsmc
    type: nn_ftsmc
    boundary_layer: 1.0
    boundary_layer_0: 1.0
  - name: nn_ftsmc_robust
    type: nn_ftsmc_robust
    boundary_layer: 1.0
    boundary_layer_0: 1.0
timing:
  duration: 3.0
  control_period: 1.0e-3
  plant_step: 1.0e-3
metrics:
  window: [1.0, null]
outputs:
  plots: []
  animation: false
sweep:
  zip:
    - {timing.control_period: [0.5e-3, 0.8e-3, 1.0e-3, 1.5e-3, 2.0e-3],
       timing.plant_step: [0.5e-3, 0.8e-3, 1.0e-3, 1.5e-3, 2.0e-3]}
  grid:
    uncertainty.mass_factor: [1.0, 1.3, 1.6, 2.0]
    plant.initial.z: [[0.54, 1.4, 0.0], [0.562, 1.417, 0.0]]
    disturbance.scale: [1.0, 5.0]
