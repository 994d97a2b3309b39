# When does NN-FTSMC beat FTSMC as the disturbance grows?  dualarm batch experiments/sweep_disturbance.yaml
# The authors' disturbance signals scaled by 0 (none) to 10 in steps of 2, with the paper's 30 %
# model uncertainty; at each scale 10 Monte Carlo seeds randomise the signals' time offsets
# (disturbance.random_phase), identical for both controllers of a run.
# Otherwise the paper experiment (experiments/paper_table1.yaml): 3 s path, 0.8 ms control period.
name: sweep_disturbance
description: >-
  Authors' disturbance scale 0-10 x 10 phase seeds, FTSMC vs NN-FTSMC (paper gains), plant masses
  and inertias 1.3 x nominal.
seed: 2025
uncertainty:
  mass_factor: 1.3
disturbance:
  kind: authors
  scale: 1.0
  random_phase: true
controllers:
  - name: ftsmc
    type: ftsmc
  - name: nn_ftsmc
    type: nn_ftsmc
timing:
  duration: 3.0
  control_period: 0.8e-3
  plant_step: 0.8e-3
outputs:
  plots: []
  animation: false
sweep:
  grid:
    disturbance.scale: {start: 0, stop: 10, step: 2}
  seeds: 10
