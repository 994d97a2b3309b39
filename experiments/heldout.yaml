# Held-out conditions for the claims about nn_ftsmc_robust and ftsmc_integral. Both took their gains from the
# stability map (experiments/stability_map.yaml: control periods 0.5-2 ms, mass factors 1-2, on the path or
# the paper's 2 cm offset, the authors' disturbance x 1 and x 5); none of the cases below is on it, and the
# set was fixed before any of them was run.
#   dualarm batch experiments/heldout.yaml --jobs 2 --out reports/heldout
#   python -m dualarm.benchmarks.heldout reports/heldout        # the README's held-out table
name: heldout
description: >-
  FTSMC, FTSMC plus integral action (ftsmc_integral at nn_ftsmc_robust's gain, discretisation and gate),
  nn_ftsmc_robust, and nn_ftsmc_robust with its features held constant, on 14 conditions off the stability
  map: band-limited noise (3 seeds), 60 Hz ripple, a heavy and a light object, random per-parameter
  uncertainty (3 seeds), a 10 s out-and-back path, another path, a 5 cm offset start, and noise from the
  paper's offset start. The map's gains (layers 1.0), 1 ms, plant 1.3 x nominal unless the case says otherwise.
seed: 1
uncertainty:
  mass_factor: 1.3
disturbance:
  kind: authors
  scale: 1.0
controllers:
  - {name: ftsmc, type: ftsmc, boundary_layer: 1.0, boundary_layer_0: 1.0}
  - {name: ftsmc_integral, type: ftsmc_integral, boundary_layer: 1.0, boundary_layer_0: 1.0,
     integral_gain: 2.0e+4, integral_gain_0: 2.0e+4, discretisation: trapezoidal, gate: 0.5}
  - {name: nn_ftsmc_robust, type: nn_ftsmc_robust, boundary_layer: 1.0, boundary_layer_0: 1.0}
  - {name: nn_ftsmc_robust_constant, type: nn_ftsmc_robust, boundary_layer: 1.0, boundary_layer_0: 1.0,
     constant_features: true}
baseline: ftsmc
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
  cases:
    - {name: noise_s1, set: {seed: 11, disturbance: {kind: noise, noise: {rms: 2.0, cutoff: 5.0}}}}
    - {name: noise_s2, set: {seed: 12, disturbance: {kind: noise, noise: {rms: 2.0, cutoff: 5.0}}}}
    - {name: noise_s3, set: {seed: 13, disturbance: {kind: noise, noise: {rms: 2.0, cutoff: 5.0}}}}
    - name: ripple_60hz
      set:
        disturbance:
          kind: sinusoids
          sinusoids: [{amplitude: 3.0, frequency: 1.5}, {amplitude: 1.0, frequency: 60.0}]
    - {name: heavy_object, set: {uncertainty.factors: {object_mass: 3.0, object_inertia: 3.0}}}
    - {name: light_object, set: {uncertainty.factors: {object_mass: 0.3, object_inertia: 0.3}}}
    - name: random_params_s1
      set:
        seed: 21
        uncertainty:
          mass_factor: 1.0
          random: {fields: [link_masses, link_inertias, link_com, object_mass, object_inertia], low: 0.6, high: 1.6}
    - name: random_params_s2
      set:
        seed: 22
        uncertainty:
          mass_factor: 1.0
          random: {fields: [link_masses, link_inertias, link_com, object_mass, object_inertia], low: 0.6, high: 1.6}
    - name: random_params_s3
      set:
        seed: 23
        uncertainty:
          mass_factor: 1.0
          random: {fields: [link_masses, link_inertias, link_com, object_mass, object_inertia], low: 0.6, high: 1.6}
    - name: long_path
      set:
        timing.duration: 10.0
        trajectory:
          waypoints: [[0.54, 1.4, 0.0], [1.2, 1.9, 0.349], [0.54, 1.4, 0.0], [1.2, 1.9, 0.349], [0.54, 1.4, 0.0]]
          durations: [2.0592, 2.0592, 2.0592, 2.0592]
    - name: other_path
      set:
        timing.duration: 3.5
        plant.initial.z: [0.7, 1.55, 0.1]
        trajectory: {waypoints: [[0.7, 1.55, 0.1], [1.05, 1.75, -0.15], [0.8, 1.6, 0.2]], durations: [1.5, 1.5]}
    - {name: offset_5cm, set: {plant.initial.z: [0.59, 1.45, 0.0]}}
    - name: offset_noise
      set: {plant.initial.z: [0.562, 1.417, 0.0], seed: 11, disturbance: {kind: noise, noise: {rms: 2.0, cutoff: 5.0}}}
