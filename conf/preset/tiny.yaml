# @package _global_
# Tests: the whole DAG in seconds. Same code paths, tiny sizes.
stage_threads: 1      # at these sizes a torch stage is start-up more than work: two run side by side
roads:
  asphalt: {length_m: 40.0}
  cement: {length_m: 40.0}
  gravel: {length_m: 30.0}
  pebble: {length_m: 20.0}
simulation:
  settle_s: 0.5
  welch_segment_s: 0.5
damper_test:
  frequencies_hz: [1.0]
ga:
  population: 12
  generations: 4
  elites: 2
data:
  image_size: 32
  originals_per_class: 6
augment:
  train_per_class: 16
  val_per_class: 8
  shard_size: 24
autoencoder:
  hidden: 32
  epochs: 1
  batch_size: 16
classifier:
  width: 0.0625
  fc_width: 16
  epochs: 2
  batch_size: 16
  val_every: 2
control:
  route:
    - {road: asphalt, length_m: 15.0}
    - {road: gravel, length_m: 10.0}
    - {road: cement, length_m: 15.0}
    - {road: pebble, length_m: 8.0}
  fixed_grid: 11
assumptions:
  seeds: 2
  speeds_m_s: [10.0, 20.0]
  roughness: [geomean, upper]
  spring_n_per_m: [20000.0]
  scan_coarse: 9
  scan_fine: 5
semi_active:
  current_gains_a: [0.5, 2.0]
  damping_gains_n_s_per_m: [1000, 5000]
  constant_grid: 9
verdict:
  realisations: 3
  tune_realisations: 1
  response_times_s: [0.0, 0.02]
  references: [table3, k0_out]
  stiffness_term: [true]
  travel_limits_m: [0.05, 0.1]
  refine_rounds: 1
  route_realisations: 2
response:
  speeds_m_s: [10.0, 20.0]
  test_speeds_m_s: [15.0]
  realisations: {train: 2, val: 1, test: 1}
  drive_s: 4.0
  window_s: 1.0
  window_grid_s: [1.0, 2.0]
  cnn_epochs: 2
camera:
  severities: [1, 5]
fusion:
  route_realisations: 2
  response_window_s: 1.0
  failure_start: 0.5   # the tiny route is 3 s: the failing stretch must reach past the first response window
  failure_share: 0.5
  fit:                # two validation routes, two candidates
    routes: 2
    response_evidence: [1.0]
    trust_scale: [null, 1.0]
    agreement_s: [1.0]
