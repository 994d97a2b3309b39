name: authors_code
description: >-
  The authors' public MATLAB/Simulink variant for comparison with paper_table1: theta gain
  gamma_theta = 900 (text: 600), exponent m/n = 2 (text: 1 < m/n < 2), 8000 RBF nodes (text:
  1000) with width 10 (text: 30). Everything else as paper_table1 (0.8 ms period, 1.3 x plant,
  the authors' disturbance applied identically to both controllers, K2 = 5, K3 = 50, nominal +
  network object wrench). The controls engineer measured this variant unstable for NN-FTSMC
  at 0.8 ms: its adaptive gain Gamma |phi|^2 is about 6 x larger (|phi|^2 = 5654 vs 961); the
  run stops it at the divergence bound (exit code 1) and records the time and cause. The
  ablation Gamma_25 scales Gamma so that Gamma N equals paper_table1's (200 x 1000 / 8000).
seed: 1
uncertainty:
  mass_factor: 1.3
trajectory:
  waypoints: [[0.54, 1.4, 0.0], [1.2, 1.9, 0.349]]
  durations: [2.0592]
disturbance:
  kind: authors
  scale: 1.0
controllers:
  - name: ftsmc
    type: ftsmc
    K1: [100, 100, 100, 100, 100, 100]
    gamma: [300, 600, 900]
    beta: [100, 100, 150]
    exponent: 2.0
    K2: [5, 5, 5, 5, 5, 5]
    K3: [50, 50, 50]
    boundary_layer: 0.1
    boundary_layer_0: 0.1
  - name: nn_ftsmc
    type: nn_ftsmc
    K1: [100, 100, 100, 100, 100, 100]
    gamma: [300, 600, 900]
    beta: [100, 100, 150]
    exponent: 2.0
    K2: [5, 5, 5, 5, 5, 5]
    K3: [50, 50, 50]
    boundary_layer: 0.1
    boundary_layer_0: 0.1
    rbf: {nodes: 8000, centres: [-2.0, 2.0], width: 10.0, normalised: false}
    Gamma: 200.0
    Gamma_0: 200.0
    object_wrench: nominal+network
baseline: ftsmc
timing:
  duration: 3.0
  control_period: 0.8e-3
  plant_step: 0.8e-3
ablations:
  - name: Gamma_25
    # Gamma N as in paper_table1: 200 x 1000 / 8000 = 25 (measured stable, 3.9e-7 m RMSE x; `python -m dualarm.benchmarks.controllers evidence`)
    set: {controllers.nn_ftsmc.Gamma: 25.0, controllers.nn_ftsmc.Gamma_0: 25.0}
