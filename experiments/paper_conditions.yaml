# The paper's own conditions in our rigid-grasp plant:  dualarm run experiments/paper_conditions.yaml
# (docs/authors-model.md): the run starts about 2 cm off the path, as the paper's Figs. 3-4 do
# (object at (0.562, 1.417, 0), the reference from (0.54, 1.40, 0)); the disturbance the paper's Fig. 2 plots
# (kind paper_fig2: 5 d1, 5 d2, 10 d3, on both controllers); the authors' 1 ms period; the paper's K1, gamma, beta,
# RBF N = 1000, width 30, Gamma = Gamma_0 = 200. K2 = 5, K3 = 50 with boundary layers 1.0: with layers 0.1
# FTSMC sits in a chattering limit cycle at 1 ms (`dualarm stability`: largest stable period 0.875 ms).
name: paper_conditions
description: >-
  The paper's figure conditions: 2 cm initial offset, Fig. 2's disturbance (5 d1, 5 d2, 10 d3), 1 ms,
  the paper's gains; FTSMC, the paper's NN-FTSMC and the robust NN-FTSMC (nn_ftsmc_robust). Metrics over
  the whole run (the paper's Table 1) and over t >= 1 s (after the reaching phase).
seed: 1
plant:
  initial:
    z: [0.562, 1.417, 0.0]
uncertainty:
  mass_factor: 1.3
trajectory:
  waypoints: [[0.54, 1.4, 0.0], [1.2, 1.9, 0.349]]
  durations: [2.0592]
disturbance:
  kind: paper_fig2
controllers:
  - name: ftsmc
    type: ftsmc
    boundary_layer: 1.0
    boundary_layer_0: 1.0
  - name: nn_ftsmc
    type: nn_ftsmc
    boundary_layer: 1.0
    boundary_layer_0: 1.0
    Gamma: 200.0
    Gamma_0: 200.0
  - name: nn_ftsmc_robust
    type: nn_ftsmc_robust
    boundary_layer: 1.0
    boundary_layer_0: 1.0
baseline: ftsmc
# The report compares this run with the paper's Table 1 and Figs. 2-5: its FTSMC is the controller of
# type ftsmc, its NN-FTSMC the one of type nn_ftsmc (README, "Comparing with the paper").
paper: table1
timing:
  duration: 3.0
  control_period: 1.0e-3
  plant_step: 1.0e-3
metrics:
  window: [1.0, null]
outputs:
  plots: [paper_figures, disturbance, x, y, theta, torques, estimates]
  animation: false
divergence:
  max_abs_error: [0.1, 0.1, 0.5]
ablations:
  - name: authors_plant
    set:
      plant.grasp: point_contact
      plant.point_contact_E: printed
      plant.point_contact_Y2: printed
      plant.bases: [[0.0, 0.0], [1.0858, 0.0]]
      plant.object_size: [0.5, 0.5]
      plant.object_inertia: 0.005208333333333333
      plant.gravity: 9.8
      plant.initial.q: [2.356194490192345, 4.974188368183839, 5.235987755982989,
                        0.7853981633974483, 1.3089969389957472, 1.0471975511965976]
      disturbance.scale: -1.0
      timing.plant_step: 2.5e-4
      controllers.ftsmc.K2: [0, 0, 0, 0, 0, 0]
      controllers.ftsmc.K3: [0, 0, 0]
