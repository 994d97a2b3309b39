# The labelled set of the torque check (dualarm.oscillation): python -m dualarm.benchmarks.oscillation
# (dualarm bench oscillation prints the same tables as one JSON line or key: value lines).
#
# Each case is one controller of one experiment file of experiments/ with `set` overrides (dotted keys, as an
# ablation's `set`), run through the loop of `dualarm run` (the plant FMU). `label` was given by looking at
# the run's torques after the 0.5 s start transient (`python -m dualarm.benchmarks.oscillation --plots DIR`
# draws every case as it was labelled: the torques over the run, a 50 ms zoom at `zoom` s, the torque
# spectrum after the start transient; no detector output on them):
#   smooth       the torques do what the path and the disturbance make them do;
#   oscillating  an oscillation the disturbance does not have, visible in the torques or the zoom (a limit
#                cycle, or a self-excited oscillation that grows or dies out).
# `seen` says what the torques showed. A physically absurd torque is not a label: it is the bound
# divergence.max_torque_factor (10 x what the path needs), which the bench checks separately.
# `split`: the limit-cycle amplitude was chosen by its rule on the `tuning` cases only. The `held_out` cases
# hold issue 14's counter-examples, which motivated the criterion's design, so they are not blind for it.
# `kind` groups the cases in the README's table.
#
# Every case must finish inside its error bound (a run the loop stops is not the torque check's).

paths:
  out_and_back: &out_and_back
    trajectory.waypoints: [[0.54, 1.4, 0.0], [1.2, 1.9, 0.349], [0.54, 1.4, 0.0]]
    trajectory.durations: [5.0, 5.0]
    timing.duration: 10.0
  out_and_back_4s: &out_and_back_4s
    trajectory.waypoints: [[0.54, 1.4, 0.0], [1.2, 1.9, 0.349], [0.54, 1.4, 0.0]]
    trajectory.durations: [4.0, 4.0]
    timing.duration: 10.0
  four_waypoints: &four_waypoints
    trajectory.waypoints: [[0.54, 1.4, 0.0], [1.0, 1.6, 0.2], [1.2, 1.9, 0.349], [0.8, 1.8, 0.1]]
    trajectory.durations: [2.0, 2.0, 2.0]
    timing.duration: 8.0

cases:
  # ------------------------------------------------------------------ limit cycles that start and stop mid-run
  - {name: issue_out_and_back_1.65ms, kind: limit cycle mid-run, split: held_out, label: oscillating, zoom: 3.0,
     seen: "period-2 alternation from about 2.6 s to 7.8 s, up to 1e5 N m; smooth before and after",
     file: stability_map.yaml, controller: ftsmc,
     set: {<<: *out_and_back, timing.control_period: 1.65e-3, timing.plant_step: 1.65e-3, disturbance.scale: 5.0}}
  - {name: issue_four_waypoints_1.65ms, kind: limit cycle mid-run, split: held_out, label: oscillating, zoom: 3.0,
     seen: "alternation from about 1.7 s to 5.9 s, up to 1.4e5 N m",
     file: stability_map.yaml, controller: ftsmc,
     set: {<<: *four_waypoints, timing.control_period: 1.65e-3, timing.plant_step: 1.65e-3, disturbance.scale: 5.0}}
  - {name: issue_random_seed3_1.65ms, kind: limit cycle mid-run, split: held_out, label: oscillating, zoom: 3.0,
     seen: "alternation from about 2.4 s to 8 s, up to 2e5 N m",
     file: stability_map.yaml, controller: ftsmc,
     set: {<<: *out_and_back, timing.control_period: 1.65e-3, timing.plant_step: 1.65e-3, disturbance.scale: 5.0,
           uncertainty.random: {low: 0.9, high: 1.1}, seed: 3}}
  - {name: out_and_back_1.6ms, kind: limit cycle mid-run, split: tuning, label: oscillating, zoom: 4.0,
     seen: "alternation from about 3 s to 7.6 s, up to 3.6e3 N m",
     file: stability_map.yaml, controller: ftsmc,
     set: {<<: *out_and_back, timing.control_period: 1.6e-3, timing.plant_step: 1.6e-3, disturbance.scale: 5.0}}
  - {name: out_and_back_1.7ms, kind: limit cycle mid-run, split: held_out, label: oscillating, zoom: 3.0,
     seen: "alternation from about 2.5 s to 8 s, up to 2e5 N m",
     file: stability_map.yaml, controller: ftsmc,
     set: {<<: *out_and_back, timing.control_period: 1.7e-3, timing.plant_step: 1.7e-3, disturbance.scale: 5.0}}
  - {name: out_and_back_4s_1.65ms, kind: limit cycle mid-run, split: tuning, label: oscillating, zoom: 3.0,
     seen: "alternation from about 2.2 s to 6.3 s, up to 1.1e5 N m",
     file: stability_map.yaml, controller: ftsmc,
     set: {<<: *out_and_back_4s, timing.control_period: 1.65e-3, timing.plant_step: 1.65e-3, disturbance.scale: 5.0}}
  - {name: random_seed3_1.5ms, kind: limit cycle mid-run, split: tuning, label: oscillating, zoom: 4.0,
     seen: "alternation from about 3.3 s to 7.4 s, up to 1.4e3 N m",
     file: stability_map.yaml, controller: ftsmc,
     set: {<<: *out_and_back, timing.control_period: 1.5e-3, timing.plant_step: 1.5e-3, disturbance.scale: 5.0,
           uncertainty.random: {low: 0.9, high: 1.1}, seed: 3}}
  - {name: random_seed3_1.55ms, kind: limit cycle mid-run, split: held_out, label: oscillating, zoom: 4.0,
     seen: "alternation from about 2.9 s to 7.7 s, up to 8.5e3 N m",
     file: stability_map.yaml, controller: ftsmc,
     set: {<<: *out_and_back, timing.control_period: 1.55e-3, timing.plant_step: 1.55e-3, disturbance.scale: 5.0,
           uncertainty.random: {low: 0.9, high: 1.1}, seed: 3}}
  - {name: robust_integral_gain_2e5, kind: limit cycle mid-run, split: tuning, label: oscillating, zoom: 0.8,
     seen: "a 45 Hz oscillation growing from the start to 300 N m, stopping at about 1.15 s; smooth after",
     file: stability_map.yaml, controller: nn_ftsmc_robust,
     set: {controllers.nn_ftsmc_robust.integral_gain: 2.0e+5, timing.duration: 6.0}}
  - {name: robust_integral_gain_2e5_mass_1.6, kind: oscillation in the start transient only, split: held_out, label: smooth, zoom: 0.8,
     seen: "an oscillation up to 300 N m before 0.3 s only; smooth after the start transient",
     file: stability_map.yaml, controller: nn_ftsmc_robust,
     set: {controllers.nn_ftsmc_robust.integral_gain: 2.0e+5, timing.duration: 6.0, uncertainty.mass_factor: 1.6}}
  - {name: paper_nn_offset_0.5ms, kind: limit cycle mid-run, split: tuning, label: oscillating, zoom: 1.0,
     seen: "a 50-60 Hz oscillation of hundreds of N m dying out by about 1.8 s; a squeeze of 1000 N m stays",
     file: stability_map.yaml, controller: nn_ftsmc,
     set: {timing.control_period: 0.5e-3, timing.plant_step: 0.5e-3, uncertainty.mass_factor: 1.0,
           plant.initial.z: [0.562, 1.417, 0.0]}}
  - {name: paper_nn_offset_0.4ms, kind: limit cycle mid-run, split: held_out, label: oscillating, zoom: 0.7,
     seen: "a 55 Hz ripple of about 20 N m at 0.7 s, gone by about 0.9 s; a squeeze of 500 N m stays",
     file: stability_map.yaml, controller: nn_ftsmc,
     set: {timing.control_period: 0.4e-3, timing.plant_step: 0.4e-3, uncertainty.mass_factor: 1.0,
           plant.initial.z: [0.562, 1.417, 0.0]}}
  # ------------------------------------------------------------------ limit cycles that last to the end
  - {name: ftsmc_layers_0.1_1ms, kind: limit cycle to the end, split: tuning, label: oscillating, zoom: 2.0,
     seen: "alternation from about 1.1 s to the end, 75 N m",
     file: paper_table1.yaml, controller: ftsmc,
     set: {timing.control_period: 1.0e-3, timing.plant_step: 1.0e-3}}
  - {name: ftsmc_layers_0.1_0.96ms, kind: limit cycle to the end, split: held_out, label: oscillating, zoom: 2.0,
     seen: "alternation from about 1.25 s to the end, 65 N m",
     file: paper_table1.yaml, controller: ftsmc,
     set: {timing.control_period: 0.96e-3, timing.plant_step: 0.96e-3}}
  - {name: ftsmc_layers_0.1_0.9ms, kind: limit cycle to the end, split: tuning, label: oscillating, zoom: 2.0,
     seen: "alternation from about 1.65 s to the end, 50 N m",
     file: paper_table1.yaml, controller: ftsmc,
     set: {timing.control_period: 0.9e-3, timing.plant_step: 0.9e-3}}
  - {name: map_ftsmc_2ms_mass_1.6, kind: limit cycle to the end, split: tuning, label: oscillating, zoom: 2.0,
     seen: "alternation from about 1.3 s to the end, up to 2e4 N m",
     file: stability_map.yaml, controller: ftsmc,
     set: {timing.control_period: 2.0e-3, timing.plant_step: 2.0e-3, uncertainty.mass_factor: 1.6}}
  - {name: map_ftsmc_2ms_mass_1.6_offset_x5, kind: limit cycle to the end, split: held_out, label: oscillating, zoom: 2.0,
     seen: "alternation from about 1.3 s to the end, up to 2e4 N m",
     file: stability_map.yaml, controller: ftsmc,
     set: {timing.control_period: 2.0e-3, timing.plant_step: 2.0e-3, uncertainty.mass_factor: 1.6,
           plant.initial.z: [0.562, 1.417, 0.0], disturbance.scale: 5.0}}
  - {name: map_robust_2ms_mass_1.6_x5, kind: limit cycle to the end, split: held_out, label: oscillating, zoom: 2.0,
     seen: "alternation from about 1.3 s to the end, up to 2e4 N m",
     file: stability_map.yaml, controller: nn_ftsmc_robust,
     set: {timing.control_period: 2.0e-3, timing.plant_step: 2.0e-3, uncertainty.mass_factor: 1.6, disturbance.scale: 5.0}}
  - {name: map_robust_2ms_mass_1.6_offset, kind: limit cycle to the end, split: tuning, label: oscillating, zoom: 2.0,
     seen: "alternation from about 1.35 s to the end, up to 2e4 N m",
     file: stability_map.yaml, controller: nn_ftsmc_robust,
     set: {timing.control_period: 2.0e-3, timing.plant_step: 2.0e-3, uncertainty.mass_factor: 1.6,
           plant.initial.z: [0.562, 1.417, 0.0]}}
  - {name: ftsmc_1.9ms_mass_1.6, kind: limit cycle to the end, split: tuning, label: oscillating, zoom: 2.5,
     seen: "alternation from about 1.75 s to the end, 1e3 N m",
     file: stability_map.yaml, controller: ftsmc,
     set: {timing.control_period: 1.9e-3, timing.plant_step: 1.9e-3, uncertainty.mass_factor: 1.6}}
  - {name: map_paper_nn_0.8ms_mass_1.0, kind: limit cycle to the end, split: tuning, label: oscillating, zoom: 2.5,
     seen: "a 40 Hz oscillation of 1e4 N m with its harmonics through the run",
     file: stability_map.yaml, controller: nn_ftsmc,
     set: {timing.control_period: 0.8e-3, timing.plant_step: 0.8e-3, uncertainty.mass_factor: 1.0}}
  - {name: map_paper_nn_1ms_mass_1.0_x5, kind: limit cycle to the end, split: held_out, label: oscillating, zoom: 2.5,
     seen: "an irregular 40 Hz oscillation of 1e4-5e4 N m through the run",
     file: stability_map.yaml, controller: nn_ftsmc,
     set: {uncertainty.mass_factor: 1.0, disturbance.scale: 5.0}}
  - {name: map_paper_nn_0.5ms_offset, kind: limit cycle to the end, split: held_out, label: oscillating, zoom: 2.5,
     seen: "an irregular oscillation of 1e4-6e4 N m through the run",
     file: stability_map.yaml, controller: nn_ftsmc,
     set: {timing.control_period: 0.5e-3, timing.plant_step: 0.5e-3, plant.initial.z: [0.562, 1.417, 0.0]}}
  - {name: paper_nn_offset_0.3ms_mass_1.3, kind: limit cycle to the end, split: held_out, label: oscillating, zoom: 2.0,
     seen: "an irregular oscillation of 1e4-3e4 N m through the run",
     file: stability_map.yaml, controller: nn_ftsmc,
     set: {timing.control_period: 0.3e-3, timing.plant_step: 0.3e-3, plant.initial.z: [0.562, 1.417, 0.0]}}
  - {name: map_paper_nn_Gamma_70_10s, kind: limit cycle to the end, split: tuning, label: oscillating, zoom: 2.0,
     seen: "a 30 Hz oscillation of about 5 N m at 2 s, growing to 1e4 N m by 8 s",
     file: stability_map.yaml, controller: nn_ftsmc,
     set: {timing.duration: 10.0, controllers.nn_ftsmc.Gamma: 70.0, controllers.nn_ftsmc.Gamma_0: 70.0}}
  - {name: map_paper_nn_Gamma_68_10s, kind: limit cycle to the end, split: held_out, label: oscillating, zoom: 5.0,
     seen: "a 30 Hz oscillation visible from about 2 s, growing to 60 N m by 10 s",
     file: stability_map.yaml, controller: nn_ftsmc,
     set: {timing.duration: 10.0, controllers.nn_ftsmc.Gamma: 68.0, controllers.nn_ftsmc.Gamma_0: 68.0}}
  # ------------------------------------------------------------------ smooth rejection of sinusoidal ripple
  - {name: issue_ripple_1.5Hz_60Hz_1.35ms, kind: smooth ripple, split: held_out, label: smooth, zoom: 2.0,
     seen: "the 1.5 Hz swing and the 60 Hz ripple (1 N m) of the disturbance, nothing else",
     file: stability_map.yaml, controller: ftsmc,
     set: {timing.control_period: 1.35e-3, timing.plant_step: 1.35e-3, disturbance.kind: sinusoids,
           disturbance.sinusoids: [{amplitude: 5.0, frequency: 1.5}, {amplitude: 1.0, frequency: 60.0}]}}
  - {name: issue_ripple_1.5Hz_60Hz_1.35ms_robust, kind: smooth ripple, split: held_out, label: smooth, zoom: 2.0,
     seen: "the 1.5 Hz swing and the 60 Hz ripple (1 N m) of the disturbance, nothing else",
     file: stability_map.yaml, controller: nn_ftsmc_robust,
     set: {timing.control_period: 1.35e-3, timing.plant_step: 1.35e-3, disturbance.kind: sinusoids,
           disturbance.sinusoids: [{amplitude: 5.0, frequency: 1.5}, {amplitude: 1.0, frequency: 60.0}]}}
  - {name: ripple_100Hz, kind: smooth ripple, split: tuning, label: smooth, zoom: 2.0,
     seen: "the disturbance's 100 Hz ripple (1 N m)",
     file: stability_map.yaml, controller: ftsmc,
     set: {disturbance.kind: sinusoids, disturbance.sinusoids: [{amplitude: 1.0, frequency: 100.0}]}}
  - {name: ripple_150Hz_2Nm, kind: smooth ripple, split: tuning, label: smooth, zoom: 2.0,
     seen: "the disturbance's 150 Hz ripple (2 N m)",
     file: stability_map.yaml, controller: ftsmc,
     set: {disturbance.kind: sinusoids, disturbance.sinusoids: [{amplitude: 2.0, frequency: 150.0}]}}
  - {name: ripple_250Hz_0.8ms, kind: smooth ripple, split: tuning, label: smooth, zoom: 2.0,
     seen: "the disturbance's 250 Hz ripple (1 N m)",
     file: stability_map.yaml, controller: ftsmc,
     set: {timing.control_period: 0.8e-3, timing.plant_step: 0.8e-3, disturbance.kind: sinusoids,
           disturbance.sinusoids: [{amplitude: 1.0, frequency: 250.0}]}}
  - {name: ripple_400Hz_near_nyquist, kind: smooth ripple, split: tuning, label: smooth, zoom: 2.0,
     seen: "the disturbance's 400 Hz ripple (3 N m), a beat pattern on the 1 ms samples",
     file: stability_map.yaml, controller: ftsmc,
     set: {disturbance.kind: sinusoids, disturbance.sinusoids: [{amplitude: 3.0, frequency: 400.0}]}}
  - {name: ripple_60Hz_3Nm_robust, kind: smooth ripple, split: held_out, label: smooth, zoom: 2.0,
     seen: "the disturbance's 60 Hz ripple (3 N m)",
     file: stability_map.yaml, controller: nn_ftsmc_robust,
     set: {disturbance.kind: sinusoids, disturbance.sinusoids: [{amplitude: 3.0, frequency: 60.0}]}}
  - {name: ripple_30Hz_5Nm, kind: smooth ripple, split: held_out, label: smooth, zoom: 2.0,
     seen: "the disturbance's 30 Hz ripple (5 N m)",
     file: stability_map.yaml, controller: ftsmc,
     set: {disturbance.kind: sinusoids, disturbance.sinusoids: [{amplitude: 5.0, frequency: 30.0}]}}
  - {name: ripple_200Hz_paper_nn, kind: smooth ripple, split: held_out, label: smooth, zoom: 2.0,
     seen: "the disturbance's 200 Hz ripple (1 N m)",
     file: paper_table1.yaml, controller: nn_ftsmc,
     set: {disturbance.kind: sinusoids, disturbance.sinusoids: [{amplitude: 1.0, frequency: 200.0}]}}
  # ------------------------------------------------------------------ band-limited noise
  - {name: issue_noise_50Hz_seed1, kind: noise, split: held_out, label: smooth, zoom: 2.0,
     seen: "noise up to 50 Hz as the disturbance's, nothing above its band",
     file: stability_map.yaml, controller: ftsmc,
     set: {disturbance.kind: noise, disturbance.noise: {rms: 2.0, cutoff: 50.0}, seed: 1}}
  - {name: issue_noise_50Hz_seed2, kind: noise, split: held_out, label: smooth, zoom: 2.0,
     seen: "noise up to 50 Hz as the disturbance's, nothing above its band",
     file: stability_map.yaml, controller: ftsmc,
     set: {disturbance.kind: noise, disturbance.noise: {rms: 2.0, cutoff: 50.0}, seed: 2}}
  - {name: issue_noise_50Hz_seed3, kind: noise, split: held_out, label: smooth, zoom: 2.0,
     seen: "noise up to 50 Hz as the disturbance's, nothing above its band",
     file: stability_map.yaml, controller: ftsmc,
     set: {disturbance.kind: noise, disturbance.noise: {rms: 2.0, cutoff: 50.0}, seed: 3}}
  - {name: noise_20Hz_robust_seed1, kind: noise, split: tuning, label: smooth, zoom: 2.0,
     seen: "noise up to 20 Hz, nothing above its band",
     file: stability_map.yaml, controller: nn_ftsmc_robust,
     set: {disturbance.kind: noise, disturbance.noise: {rms: 2.0, cutoff: 20.0}, seed: 1}}
  - {name: noise_20Hz_robust_seed2, kind: noise, split: tuning, label: smooth, zoom: 2.0,
     seen: "noise up to 20 Hz, nothing above its band",
     file: stability_map.yaml, controller: nn_ftsmc_robust,
     set: {disturbance.kind: noise, disturbance.noise: {rms: 2.0, cutoff: 20.0}, seed: 2}}
  - {name: noise_20Hz_robust_seed3, kind: noise, split: tuning, label: smooth, zoom: 2.0,
     seen: "noise up to 20 Hz, nothing above its band",
     file: stability_map.yaml, controller: nn_ftsmc_robust,
     set: {disturbance.kind: noise, disturbance.noise: {rms: 2.0, cutoff: 20.0}, seed: 3}}
  - {name: noise_100Hz, kind: noise, split: tuning, label: smooth, zoom: 2.0,
     seen: "noise up to 100 Hz, nothing above its band",
     file: stability_map.yaml, controller: ftsmc,
     set: {disturbance.kind: noise, disturbance.noise: {rms: 1.0, cutoff: 100.0}, seed: 1}}
  - {name: noise_300Hz_0.8ms, kind: noise, split: tuning, label: smooth, zoom: 2.0,
     seen: "noise up to 300 Hz, nothing above its band",
     file: stability_map.yaml, controller: ftsmc,
     set: {timing.control_period: 0.8e-3, timing.plant_step: 0.8e-3, disturbance.kind: noise,
           disturbance.noise: {rms: 0.5, cutoff: 300.0, components: 256}, seed: 4}}
  - {name: noise_5Hz_5Nm, kind: noise, split: held_out, label: smooth, zoom: 2.0,
     seen: "slow noise swings of 10 N m, smooth",
     file: stability_map.yaml, controller: ftsmc,
     set: {disturbance.kind: noise, disturbance.noise: {rms: 5.0, cutoff: 5.0}, seed: 1}}
  - {name: noise_50Hz_offset_robust, kind: noise, split: held_out, label: smooth, zoom: 2.0,
     seen: "a reaching spike of 1e3 N m before 0.1 s, then noise up to 50 Hz",
     file: stability_map.yaml, controller: nn_ftsmc_robust,
     set: {disturbance.kind: noise, disturbance.noise: {rms: 2.0, cutoff: 50.0}, seed: 5,
           plant.initial.z: [0.562, 1.417, 0.0]}}
  # ------------------------------------------------------------------ slow drift
  - {name: slow_0.05Hz_10Nm_10s, kind: slow drift, split: tuning, label: smooth, zoom: 5.0,
     seen: "smooth: the path, then the slow swing of the disturbance",
     file: stability_map.yaml, controller: ftsmc,
     set: {timing.duration: 10.0, disturbance.kind: sinusoids, disturbance.sinusoids: [{amplitude: 10.0, frequency: 0.05}]}}
  - {name: slow_0.05Hz_10Nm_10s_robust, kind: slow drift, split: held_out, label: smooth, zoom: 5.0,
     seen: "smooth: the path, then the slow swing of the disturbance",
     file: stability_map.yaml, controller: nn_ftsmc_robust,
     set: {timing.duration: 10.0, disturbance.kind: sinusoids, disturbance.sinusoids: [{amplitude: 10.0, frequency: 0.05}]}}
  - {name: mass_2_slow_0.1Hz_15Nm, kind: slow drift, split: tuning, label: smooth, zoom: 5.0,
     seen: "smooth: the path, then the slow swing of the disturbance",
     file: stability_map.yaml, controller: nn_ftsmc_robust,
     set: {timing.duration: 10.0, uncertainty.mass_factor: 2.0, disturbance.kind: sinusoids,
           disturbance.sinusoids: [{amplitude: 15.0, frequency: 0.1}]}}
  - {name: paper_nn_hold_10s, kind: slow drift, split: tuning, label: smooth, zoom: 5.0,
     seen: "smooth: slow swings of a few N m while holding after the path",
     file: paper_table1.yaml, controller: nn_ftsmc, set: {timing.duration: 10.0}}
  - {name: paper_nn_1ms_Gamma_100_hold_10s, kind: slow drift, split: held_out, label: smooth, zoom: 5.0,
     seen: "smooth: slow swings of a few N m while holding after the path",
     file: paper_table1.yaml, controller: nn_ftsmc,
     set: {timing.duration: 10.0, timing.control_period: 1.0e-3, timing.plant_step: 1.0e-3,
           controllers.nn_ftsmc.Gamma: 100.0, controllers.nn_ftsmc.Gamma_0: 100.0}}
  - {name: heavy_object, kind: slow drift, split: held_out, label: smooth, zoom: 2.0,
     seen: "smooth",
     file: stability_map.yaml, controller: ftsmc, set: {plant.object_mass: 3.0}}
  - {name: paper_nn_0.92ms_growing_6s, kind: small growing oscillation, split: held_out, label: oscillating, zoom: 5.75,
     seen: "a 110 Hz ripple of about 0.3 N m in the zoom at 5.75 s, growing (0.92 ms is past the predicted 0.9125 ms)",
     file: paper_table1.yaml, controller: nn_ftsmc,
     set: {timing.duration: 6.0, timing.control_period: 0.92e-3, timing.plant_step: 0.92e-3}}
  - {name: paper_nn_offset_0.3ms_squeeze, kind: absurd squeeze, split: tuning, label: smooth, zoom: 1.0,
     seen: "the start oscillation has died out by 0.5 s; smooth after, with a squeeze of 340 N m (25 N m hold the object)",
     file: stability_map.yaml, controller: nn_ftsmc,
     set: {timing.control_period: 0.3e-3, timing.plant_step: 0.3e-3, uncertainty.mass_factor: 1.0,
           plant.initial.z: [0.562, 1.417, 0.0]}}
  - {name: paper_nn_offset_0.3ms_squeeze_x5, kind: absurd squeeze, split: held_out, label: smooth, zoom: 1.0,
     seen: "the start oscillation has died out by 0.5 s; smooth after, with a squeeze of 340 N m",
     file: stability_map.yaml, controller: nn_ftsmc,
     set: {timing.control_period: 0.3e-3, timing.plant_step: 0.3e-3, uncertainty.mass_factor: 1.0,
           plant.initial.z: [0.562, 1.417, 0.0], disturbance.scale: 5.0}}
  # ------------------------------------------------------------------ torque spikes (the authors' point-contact plant)
  - {name: authors_plant_ftsmc, kind: torque spike, split: held_out, label: smooth, zoom: 0.62,
     seen: "smooth but for spikes of 2e5 N m at 0.04 s and 2.8e4 N m for 3 ms at 0.625 s, where the plant's E passes near singular",
     file: paper_authors_model.yaml, controller: ftsmc, set: {}}
  - {name: authors_plant_ftsmc_authors_code, kind: torque spike, split: held_out, label: smooth, zoom: 0.62,
     seen: "smooth but for spikes at 0.04 s and 0.625 s (4.2e4 N m), as the FTSMC's",
     file: paper_authors_model.yaml, controller: ftsmc_authors_code, set: {}}
  # ------------------------------------------------------------------ smooth runs in the paper's and the map's conditions
  - {name: paper_table1_ftsmc, kind: smooth, split: tuning, label: smooth, zoom: 2.0,
     seen: "smooth",
     file: paper_table1.yaml, controller: ftsmc, set: {}}
  - {name: paper_table1_nn, kind: smooth, split: held_out, label: smooth, zoom: 2.0,
     seen: "smooth (a small ripple before 0.3 s)",
     file: paper_table1.yaml, controller: nn_ftsmc, set: {}}
  - {name: paper_conditions_ftsmc, kind: smooth, split: tuning, label: smooth, zoom: 2.0,
     seen: "a reaching spike of 1e3 N m at the start, smooth after",
     file: paper_conditions.yaml, controller: ftsmc, set: {}}
  - {name: paper_conditions_robust, kind: smooth, split: held_out, label: smooth, zoom: 2.0,
     seen: "a reaching spike of 1e3 N m at the start, smooth after",
     file: paper_conditions.yaml, controller: nn_ftsmc_robust, set: {}}
  - {name: ftsmc_layers_0.1_0.88ms, kind: smooth, split: held_out, label: smooth, zoom: 2.0,
     seen: "smooth (the spectrum has a Nyquist line of 1e-2, invisible in the torques; 0.88 ms is just past the predicted 0.875 ms)",
     file: paper_table1.yaml, controller: ftsmc,
     set: {timing.control_period: 0.88e-3, timing.plant_step: 0.88e-3}}
  - {name: offset_5cm_ftsmc, kind: smooth, split: tuning, label: smooth, zoom: 1.0,
     seen: "a reaching spike of 2e3 N m at the start, smooth after",
     file: stability_map.yaml, controller: ftsmc, set: {plant.initial.z: [0.58, 1.43, 0.0]}}
  - {name: offset_5cm_robust_x5, kind: smooth, split: held_out, label: smooth, zoom: 1.0,
     seen: "a reaching spike of 2e3 N m at the start, smooth after",
     file: stability_map.yaml, controller: nn_ftsmc_robust,
     set: {plant.initial.z: [0.58, 1.43, 0.0], disturbance.scale: 5.0}}
  - {name: map_ftsmc_1.5ms_mass_2, kind: smooth, split: tuning, label: smooth, zoom: 2.0,
     seen: "smooth",
     file: stability_map.yaml, controller: ftsmc,
     set: {timing.control_period: 1.5e-3, timing.plant_step: 1.5e-3, uncertainty.mass_factor: 2.0}}
  - {name: map_robust_2ms_mass_2_x5, kind: smooth, split: held_out, label: smooth, zoom: 2.0,
     seen: "smooth",
     file: stability_map.yaml, controller: nn_ftsmc_robust,
     set: {timing.control_period: 2.0e-3, timing.plant_step: 2.0e-3, uncertainty.mass_factor: 2.0, disturbance.scale: 5.0}}
  - {name: map_paper_nn_0.5ms_mass_1.0, kind: smooth, split: tuning, label: smooth, zoom: 2.0,
     seen: "a small ripple before 0.4 s, smooth after",
     file: stability_map.yaml, controller: nn_ftsmc,
     set: {timing.control_period: 0.5e-3, timing.plant_step: 0.5e-3, uncertainty.mass_factor: 1.0}}
