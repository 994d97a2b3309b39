# The paper's conditions on the authors' own plant:  dualarm run experiments/paper_authors_model.yaml
#
# The plant is the authors' Simulink model (plant.grasp: point_contact; dualarm_plant/point_contact.py has
# its equations): each hand pushes on one side of the object along its normal, the joint angles are
# integrated from qdot = A zdot, their object inertia M L^3 b / 12 (their M_term3_object.m, L = b = 0.5 m:
# 0.0052083 kg m^2), their grasp matrix with E(3,4) = +L/2 as their plant and controller print it, and their
# Y2_position.m (sin(theta) for cos(theta); with the printed E and a correct Y2, E is singular whenever both
# hands sit at one tangential offset, as at this start). Their geometry (parasyst3.m): arm 2's base at
# (1.0858, 0), g = 9.8; their Simulink integrator's joint angles at t = 0 (3 pi/4, 19 pi/12, 5 pi/3,
# pi/4, 5 pi/12, pi/3), which put the hands on the sides of the object at the path's start; the object
# starts 2 cm off the path at (0.562, 1.417, 0), as the paper's Figs. 3-4 do. The plant is 1.3 x the
# controllers' nominal model, as their *_ref.m blocks; the controllers' nominal model is the same
# point-contact model (nominal parameters), so their feedback acts through the rank-1 A.
#
# The disturbance is the one the paper's Fig. 2 plots (kind paper_fig2: 5 d1, 5 d2, 10 d3 of the authors'
# signals, as paper_conditions; their Simulink blocks apply 0.05 g on joint 3, docs/authors-model.md). The
# authors add it to the torque (robot_model_sm.m: control - Cp - Gp + noise), while this FMU's tau_d
# opposes tau: scale -1 applies their sign.
#
# Controllers (every 1 ms, the authors' Simulink step; the controller's torque held over each period):
# - ftsmc: this project's FTSMC with the paper's printed gains (K1 = 100, gamma = (300, 600, 600),
#   beta = (100, 100, 150), exponent 5/3 in the paper's 1 < m/n < 2). The paper does not give K2, K3; the
#   authors' code has no switching terms, so K2 = K3 = 0 (with paper_table1's K2 = 5, K3 = 50 the K3 term
#   through the nearly singular E drives the run off: ablation paper_table1_K2_K3).
# - nn_ftsmc: the same FTSMC plus the paper's two RBF networks (N = 1000, width 30, Gamma = Gamma_0 = 200).
# - ftsmc_authors_code: the authors' control law as their code has it (DAR_SMC_controller_noAdap.m, which
#   both loops of their Simulink model run): gamma = (300, 600, 900), exponent 2, K2 = K3 = 0 and their
#   reference acceleration (reference_acceleration: authors), sampled every 1 ms instead of at every
#   solver stage.
name: paper_authors_model
description: >-
  The paper's conditions (2 cm offset, Fig. 2's disturbance, 1 ms, the paper's gains) on the authors'
  point-contact plant as their Simulink code has it: FTSMC with the paper's gains, NN-FTSMC, and the
  authors' own control law. Metrics over the whole run, as the paper's Table 1.
seed: 1
plant:
  grasp: point_contact
  point_contact_E: printed
  point_contact_Y2: printed
  bases: [[0.0, 0.0], [1.0858, 0.0]]
  object_size: [0.5, 0.5]
  object_inertia: 0.005208333333333333
  gravity: 9.8
  initial:
    z: [0.562, 1.417, 0.0]
    q: [2.356194490192345, 4.974188368183839, 5.235987755982989,
        0.7853981633974483, 1.3089969389957472, 1.0471975511965976]
uncertainty:
  mass_factor: 1.3
trajectory:
  waypoints: [[0.54, 1.4, 0.0], [1.2, 1.9, 0.349]]
  durations: [2.0592]
disturbance:
  kind: paper_fig2
  scale: -1.0
controllers:
  - name: ftsmc
    type: ftsmc
    K1: [100, 100, 100, 100, 100, 100]
    gamma: [300, 600, 600]
    beta: [100, 100, 150]
    exponent: 1.6666666666666667
    K2: [0, 0, 0, 0, 0, 0]
    K3: [0, 0, 0]
  - name: nn_ftsmc
    type: nn_ftsmc
    K1: [100, 100, 100, 100, 100, 100]
    gamma: [300, 600, 600]
    beta: [100, 100, 150]
    exponent: 1.6666666666666667
    K2: [0, 0, 0, 0, 0, 0]
    K3: [0, 0, 0]
    rbf: {nodes: 1000, centres: [-2.0, 2.0], width: 30.0, normalised: false}
    Gamma: 200.0
    Gamma_0: 200.0
  - name: ftsmc_authors_code
    type: ftsmc
    K1: [100, 100, 100, 100, 100, 100]
    gamma: [300, 600, 900]
    beta: [100, 100, 150]
    exponent: 2.0
    K2: [0, 0, 0, 0, 0, 0]
    K3: [0, 0, 0]
    reference_acceleration: authors
baseline: ftsmc
# The report compares this run with the paper's Table 1 and Figs. 2-5: its FTSMC is ftsmc (the paper's
# printed gains), its NN-FTSMC nn_ftsmc; ftsmc_authors_code is compared with the FTSMC column too.
paper: {table: table1, ftsmc: ftsmc, nn_ftsmc: nn_ftsmc}
# 1 ms control period, the authors' Simulink step (torques held over it). The plant's RK4 step is 0.25 ms:
# near the nearly singular E its 1 ms step is not converged (ablation plant_step_1ms), 0.125 ms gives the
# same RMSE within 0.01 %.
timing:
  duration: 3.0
  control_period: 1.0e-3
  plant_step: 2.5e-4
outputs:
  plots: [paper_figures, disturbance, x, y, theta, torques]
  animation: false
divergence:
  max_abs_error: [0.1, 0.1, 0.5]
ablations:
  # The plant integrated with 1 ms RK4 steps: not converged (a different run).
  - name: plant_step_1ms
    set: {timing.plant_step: 1.0e-3}
  # The authors' controllers run at every solver stage of their Simulink model: their law sampled every 0.1 ms.
  - name: period_0.1ms
    set: {timing.control_period: 1.0e-4, timing.plant_step: 1.0e-4}
  # The sign error of their grasp matrix (and of Y2) corrected: E E^T well conditioned.
  - name: E_corrected
    set: {plant.point_contact_E: corrected, plant.point_contact_Y2: corrected}
  # A rectangle's inertia M (L^2 + b^2) / 12 for their M L^3 b / 12.
  - name: rectangle_inertia
    set: {plant.object_inertia: 0.041666666666666664}
  # paper_table1's switching gains on FTSMC and NN-FTSMC.
  - name: paper_table1_K2_K3
    set: {controllers.ftsmc.K2: [5, 5, 5, 5, 5, 5], controllers.ftsmc.K3: [50, 50, 50],
          controllers.nn_ftsmc.K2: [5, 5, 5, 5, 5, 5], controllers.nn_ftsmc.K3: [50, 50, 50]}
  # Features normalised to sum 1 (as the authors' W_der.m outputs them): the paper's NN-FTSMC otherwise
  # winds its weights up in the reaching phase.
  - name: nn_normalised_features
    set: {controllers.nn_ftsmc.rbf.normalised: true}
