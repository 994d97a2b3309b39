# paper_table1 over the plant's mass factor, without copying it:
#   dualarm show examples/extends/paper_mass_sweep.yaml       (the merged experiment, every default filled in)
#   dualarm batch examples/extends/paper_mass_sweep.yaml --out reports/paper_mass_sweep
extends: ../../experiments/paper_table1.yaml   # relative to this file's folder
name: paper_mass_sweep                         # its own name, so its results go to their own folder
ablations: []                                  # lists replace: no ablations here
outputs: {plots: [], animation: false}         # mappings merge: outputs.stability stays paper_table1's
sweep:
  grid: {uncertainty.mass_factor: [1.0, 1.3, 1.6]}
