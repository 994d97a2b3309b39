# A controller of your own beside its experiment file: dualarm run examples/own_controller/pid.yaml
# (from any folder: this file's folder is searched first for my_controllers.py).
# The paper's path, plant (1.3x the nominal masses) and disturbance, FTSMC against the PID.
name: own_controller
description: PID computed torque (my_controllers.py, beside this file) against FTSMC on the paper's path.
disturbance:
  kind: authors
controllers:
  - name: ftsmc
    type: ftsmc
  - name: pid
    type: my_controllers:PIDComputedTorque
    Ki: [1.0e5, 1.0e5, 1.0e5]
baseline: ftsmc
timing:
  duration: 3.0
  control_period: 0.8e-3
  plant_step: 0.8e-3
outputs:
  animation: false
