# When does NN-FTSMC beat FTSMC as the model gets worse?  dualarm batch experiments/sweep_uncertainty.yaml
# The plant's masses and inertias are the controllers' nominal x uncertainty.mass_factor, 1.0 (exact
# model) to 1.6 in steps of 0.1; at each factor 10 Monte Carlo seeds randomise the time offsets of
# the authors' disturbance signals (disturbance.random_phase), identical for both controllers of a run.
# Otherwise the paper experiment (experiments/paper_table1.yaml): 3 s path, 0.8 ms control period.
name: sweep_uncertainty
description: >-
  Plant mass/inertia factor 1.0-1.6 x 10 disturbance-phase seeds, FTSMC vs NN-FTSMC (paper gains),
  the authors' disturbance at scale 1.
seed: 2024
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
  plots: []          # per-run figures off: the batch summary draws the comparison
  animation: false
sweep:
  grid:
    uncertainty.mass_factor: {start: 1.0, stop: 1.6, step: 0.1}
  seeds: 10
