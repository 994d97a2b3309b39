name: paper_table1
description: >-
  The paper's Table 1 experiment: FTSMC against NN-FTSMC carrying the object along the paper's
  quintic path (0.54 m, 1.4 m, 0 rad) -> (1.2 m, 1.9 m, 0.349 rad) in 2.0592 s, run for 3 s.
  The plant's masses and inertias are 1.3 x the controllers' nominal model (the paper's 30 %
  uncertainty); the authors' disturbance signals (their noise_add.m, docs/math.md) act on both arms,
  identically for both controllers (their code applied 5x to NN-FTSMC only). Paper gains:
  K1 = 100, gamma = (300, 600, 600), beta = (100, 100, 150), RBF N = 1000, centres in [-2, 2],
  width 30, Gamma = Gamma_0 = 200. Not given by the paper, chosen with evidence
  (`python -m dualarm.benchmarks.controllers evidence` reproduces the table): exponent m/n = 5/3, K2 = 5, K3 = 50, boundary layers 0.1 (K2 = K3 = 0
  makes NN-FTSMC unstable), object wrench = nominal model + network (network alone, eq. 8 as
  printed with W0hat(0) = 0, is unstable at 0.8 ms), features not normalised (normalising
  removes the improvement: it takes the networks' integral gain Gamma ||phi||^2 from 1.9e5 to 0.2). Control period 0.8 ms instead of the authors' 1 ms: at 1 ms with
  Gamma = 200 NN-FTSMC oscillates (its adaptive integral gain scales with Gamma N h); the
  ablations show 1 ms, and 1 ms with Gamma = 100. The plant's RK4 step equals the period.
  ftsmc_integral is FTSMC plus integral action on s and s_0 at the networks' own integral gain
  (Gamma ||phi||^2 at the first step, the rule of dualarm.network_analysis, in every ablation that
  changes the networks too) and timing: it tells what the networks add over integral action; the
  constant_features ablation holds the networks' features at their first value (the networks then are
  that integral term).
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
    gamma: [300, 600, 600]
    beta: [100, 100, 150]
    exponent: 1.6666666666666667
    K2: [5, 5, 5, 5, 5, 5]
    K3: [50, 50, 50]
    boundary_layer: 0.1
    boundary_layer_0: 0.1
  - name: nn_ftsmc
    type: nn_ftsmc
    K1: [100, 100, 100, 100, 100, 100]
    gamma: [300, 600, 600]
    beta: [100, 100, 150]
    exponent: 1.6666666666666667
    K2: [5, 5, 5, 5, 5, 5]
    K3: [50, 50, 50]
    boundary_layer: 0.1
    boundary_layer_0: 0.1
    rbf: {nodes: 1000, centres: [-2.0, 2.0], width: 30.0, normalised: false}
    Gamma: 200.0
    Gamma_0: 200.0
    arm_inputs: q_dq
    object_inputs: z_dz
    object_wrench: nominal+network
    adaptation_sign: derived
  - name: ftsmc_integral
    type: ftsmc_integral
    K1: [100, 100, 100, 100, 100, 100]
    gamma: [300, 600, 600]
    beta: [100, 100, 150]
    exponent: 1.6666666666666667
    K2: [5, 5, 5, 5, 5, 5]
    K3: [50, 50, 50]
    boundary_layer: 0.1
    boundary_layer_0: 0.1
    # the networks' integral gain Gamma ||phi||^2 at the first step, printed by
    # `python -m dualarm.network_analysis gains experiments/paper_table1.yaml`; their timing (forward Euler)
    integral_gain: 1.92e+5
    integral_gain_0: 1.98e+5
    discretisation: forward_euler
    gate: null
baseline: ftsmc
# The report compares this run with the paper's Table 1 and Figs. 2-5: its FTSMC is the controller of
# type ftsmc, its NN-FTSMC the one of type nn_ftsmc (README, "Comparing with the paper").
paper: table1
timing:
  duration: 3.0
  control_period: 0.8e-3
  plant_step: 0.8e-3
outputs:
  plots: all
  animation: true
divergence:
  max_abs_error: [0.1, 0.1, 0.5]
ablations:
  - name: period_1ms
    set: {timing.control_period: 1.0e-3, timing.plant_step: 1.0e-3}
  - name: period_1ms_Gamma_100
    set: {timing.control_period: 1.0e-3, timing.plant_step: 1.0e-3,
          controllers.nn_ftsmc.Gamma: 100.0, controllers.nn_ftsmc.Gamma_0: 100.0,
          controllers.ftsmc_integral.integral_gain: 9.61e+4, controllers.ftsmc_integral.integral_gain_0: 9.89e+4}
  - name: normalised_features
    set: {controllers.nn_ftsmc.rbf.normalised: true,
          controllers.ftsmc_integral.integral_gain: 0.2, controllers.ftsmc_integral.integral_gain_0: 0.2}
  - name: exponent_7_5
    set: {controllers.ftsmc.exponent: 1.4, controllers.nn_ftsmc.exponent: 1.4, controllers.ftsmc_integral.exponent: 1.4}
  - name: Gamma_100
    set: {controllers.nn_ftsmc.Gamma: 100.0, controllers.nn_ftsmc.Gamma_0: 100.0,
          controllers.ftsmc_integral.integral_gain: 9.61e+4, controllers.ftsmc_integral.integral_gain_0: 9.89e+4}
  - name: network_only_object_wrench
    set: {controllers.nn_ftsmc.object_wrench: network}
  - name: constant_features
    set: {controllers.nn_ftsmc.constant_features: true}
