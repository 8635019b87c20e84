# The tests' own params file (tests/conftest.py): params.yaml as the tests expect it, so that an edit to the
# project's params.yaml changes no test. Change it with the tests that read it.
# roadsense — the one file you edit.
# Presets in conf/preset/<name>.yaml are layered on top of this file and change only the keys
# they name: `default` (this file as is, laptop scale), `tiny` (tests) and `paper` (full size).
# Precedence: this file < preset < command-line overrides (Hydra syntax, e.g. ga.population=100).
preset: default
# Threads of each parallel stage (images, augment, autoencoder, decode, classifier, ablation, predict, assumptions,
# verdict; the others use 1: evaluate, control, camera and response kept ~1 core busy on 2, benchmarks/pipeline_wall.py,
# so on one thread they leave the other core to another job). Part of the results: a sum split over another count
# rounds differently.
# Under `snakemake -jN` two such stages run side by side when 2 x this <= N.
stage_threads: 2

car:                              # Table 3
  body_mass_kg: 410.0
  wheel_mass_kg: 40.0
  # Table 3 prints 2000 N/m: body mode 0.35 Hz, 2 m static deflection, at odds with the paper's
  # "natural frequency range between 1 Hz and 2 Hz". We use 20000 N/m (1.1 Hz with the passive
  # damper). Set 2000 to run Table 3 literally.
  spring_n_per_m: 20000.0
  tyre_n_per_m: 185000.0
  passive_damping_n_s_per_m: 1700.0
  # The paper's tyre is linear: it pulls the wheel down when the wheel would leave the road. true makes it
  # unilateral. Either way every study reports the share of time the linear tyre would be in tension.
  tyre_lift_off: false

simulation:
  dt_s: 0.001                     # RK4 step; halving it moves every RMS by < 0.5 % (tested)
  settle_s: 1.0                   # start-up transient excluded from every RMS and PSD
  welch_segment_s: 4.0            # Welch segment length for the Fig. 12 PSDs: 0.25 Hz bins, 5 in the 1-2 Hz band
                                  # of the body-PSD claim (2 s gave 3); the 9 s after settling give 3 segments

mr_damper:
  # eq. 2.2's sgn(x) is regularised as tanh(x / sign_smoothing_m): with the hard sign the relay term
  # chatters at the step frequency near x = 0 (RMS body accel +28 % at 2 A on class A, not converging
  # with the step). 10 um converges to the sliding solution. 0 = hard sign.
  sign_smoothing_m: 1.0e-05
  # eq. 2.2's k*x term (5100 N/m at 0 A, in parallel with the spring). Kept, as the paper writes it;
  # it stiffens the semi-active car against the passive one. false drops it (see reports/).
  stiffness_term: true
  # f0 (gas preload, -257 N at 0 A) is a constant force at a constant current, balanced by the static
  # equilibrium. Dropping it is exact only if the car's static equilibrium sits at eq. 2.2's sgn(x) switch,
  # i.e. if x in eq. 2.2 is measured from the loaded ride height (the test rig's centre). Kept (true), the car
  # settles ~1 cm extended at 0 A, so sgn(x) no longer switches at the equilibrium (quarter_car.py).
  include_f0: false

damper_test:                      # Fig. 3: the test rig's sinusoidal displacement input
  currents_a: [0.0, 0.5, 1.0, 1.5, 2.0]
  frequencies_hz: [0.5, 1.0, 2.0]
  amplitude_m: 0.02               # 20 mm, as in section 2.2

iso8608:                          # road synthesis (ISO 8608 displacement PSD Gd(n) = Gd(n0) (n/n0)^-w)
  n0_cycles_per_m: 0.1
  waviness: 2.0
  band_cycles_per_m: [0.011, 2.83]
  gd_n0_m3:                       # geometric mean of each class
    A: 1.6e-05
    B: 6.4e-05
    C: 2.56e-04
    D: 1.024e-03

# One entry per road type. The paper measured its four profiles (Fig. 4b) but did not publish them:
# by default we synthesise an ISO 8608 profile of the stated class. `source: csv` reads a measured
# profile (columns distance_m, elevation_m) from `csv` instead; `source: crg` the long section of an OpenCRG
# file `crg` at crg_lateral_m. Speeds are ours (the paper is silent).
# weights = (w1, w2) of eq. 4.1 from Table 4; paper_current_a is Table 4's result, for comparison.
roads:
  asphalt: {source: iso8608, iso_class: A, speed_m_s: 20.0, length_m: 200.0, seed: 11, csv: null, repeat: false,
            crg: null, crg_lateral_m: 0.0, weights: [0.7, 0.3], paper_current_a: 0.0489}
  cement:  {source: iso8608, iso_class: B, speed_m_s: 20.0, length_m: 200.0, seed: 12, csv: null, repeat: false,
            crg: null, crg_lateral_m: 0.0, weights: [0.6, 0.4], paper_current_a: 0.0887}
  gravel:  {source: iso8608, iso_class: C, speed_m_s: 15.0, length_m: 150.0, seed: 13, csv: null, repeat: false,
            crg: null, crg_lateral_m: 0.0, weights: [0.3, 0.7], paper_current_a: 0.1976}
  pebble:  {source: iso8608, iso_class: D, speed_m_s: 10.0, length_m: 100.0, seed: 14, csv: null, repeat: false,
            crg: null, crg_lateral_m: 0.0, weights: [0.2, 0.8], paper_current_a: 0.3094}

ga:                               # section 4.2: one GA per road over the MR-damper current
  population: 200
  generations: 50
  elites: 20                      # passed on unchanged (no crossover, no mutation, not re-evaluated)
  crossover_p: 0.3
  mutation_p: 0.1
  mutation_sigma_a: 0.2           # Gaussian mutation step (the paper is silent)
  tournament_size: 2              # parent selection (the paper is silent)
  current_bounds_a: [0.0, 2.0]
  seed: 2021
  # Suspension-deflection constraint (the paper names it but gives no number): the damper must keep
  # deflection_sigmas x RMS suspension deflection within the travel limit; each 1 % over adds
  # penalty/100 to the eq. 4.1 objective.
  travel_limit_m: 0.10
  deflection_sigmas: 3.0
  penalty: 10.0

# ---------------------------------------------------------------- vision half (sections 3, 4.1)
data:
  # `synthetic` = the built-in procedural road photos (vision/synth.py), one class per road above;
  # or a folder <root>/<class>/*.{png,jpg,jpeg,bmp} of your own photos (relative paths: from the repo
  # root; put it under data/ and `dvc add` it, README "Your own photos and road profiles"); or a list of both,
  # e.g. [synthetic, data/photos/mine], to add your photos to the generator's.
  source: synthetic
  # folder class name -> road (a key of `roads`); a name not listed maps to itself. These two are
  # OpenStreetMap's surface= names for the paper's cement and pebble roads.
  class_roads: {concrete: cement, cobblestone: pebble}
  # Which part of a photo is the road, the same in training (folder photos, the generator's scenes), predict and
  # the route (vision/crop.py): center (the centred square: close-ups of the surface) | road (the lane ahead of a
  # forward-looking camera: road_region, rectified to a top-down square or its inscribed box) | [x0, y0, x1, y1]
  # (a box in image fractions from the top left). The generator's surface photos (scene: false) are used whole.
  crop: center
  # The lane ahead in image fractions: far (top) and near (bottom) edges from the top of the frame, their widths
  # as shares of the frame's width. Assumed, for a windscreen camera looking ahead with the bonnet below 0.92
  # (not fitted to any photo): measure your camera's and set them.
  road_region: {top: 0.62, bottom: 0.92, top_width: 0.2, bottom_width: 0.6, center_x: 0.5, rectify: true}
  # synthetic: true renders each photo as a car's forward view (vision/scene.py: the surface in perspective under
  # a horizon, sky, verges, vehicles ahead, a bonnet), then takes data.crop of it; false: top-down surface photos
  scene: false
  image_size: 64                  # square side in px (paper: 228)
  originals_per_class: 1200       # synthetic only: how many distinct photos per class (more originals,
                                  # not more augmented copies, is what lifts validation accuracy:
                                  # benchmarks/recognition_sweep.py, docs/benchmarks.md)
  val_fraction: 0.25              # originals held out BEFORE augmenting (paper: 10 000 of 40 000 after)
  test_fraction: 0.05             # originals held out of training AND validation: the closed loop's camera
                                  # sees only these (never trained on, never used to choose a param)
  skip_bad_files: false           # folder source: skip bad files (listed in the log and meta.json) instead of failing
  # data.source = [synthetic, a folder]: augmentation draws each training original of a folder (a real photo)
  # this many times as often as a synthetic one (their share of a class's augment.train_per_class samples);
  # 1 = every original alike. A handful of real photos among 900 synthetic ones per class is ~1 % of the
  # training samples at 1 (benchmarks/sim_to_real.py --parts few --real-weights 1,20)
  real_weight: 1.0
  auto_contrast: false
  min_side_px: 16                 # a photo smaller than this a side is a bad file (a 1x1 px image says nothing)
  max_megapixels: 50              # a photo larger than this is a bad file (refused before it is decoded)
  seed: 7

augment:                          # Table 2 (ranges at 228 px; shift scales with image size)
  train_per_class: 1200           # paper: 7 500 (30 000 train over 4 classes)
  val_per_class: 200              # paper: 2 500 (10 000 validation)
  rotation_deg: 20.0
  crop_angle_deg: 20.0
  shift_px: 40.0
  brightness: 0.5
  hflip_p: 0.5
  vflip_p: 0.5
  # Table 2 lists the ops with their ranges, Fig. 7 shows each op on its own: `all` (default) reads Table 2 as one
  # random transform, every op on every variant (more variety per copy); `one` gives each variant one op, chosen
  # uniformly. The Table 2 values drawn are the same in both modes.
  mode: all
  # Camera realism, TRAINING split only (not in the paper; for real photos): with probability
  # camera_p a Table 2 variant is also shrunk to U(camera_min_scale, 1) of the frame and back
  # (real patches are often 50-150 px), blurred by U(0, camera_blur_px) px at 64 px, given a
  # per-channel gain U(1 -/+ camera_colour), noise of std U(0, camera_noise) and a JPEG at a
  # quality in camera_jpeg_quality. Validation stays the generator's own images. 0 turns it off.
  camera_p: 0.0
  camera_min_scale: 0.4
  camera_blur_px: 1.0
  camera_colour: 0.08
  camera_noise: 0.02
  camera_jpeg_quality: [30, 90]
  shard_size: 1024                # images per memory-mapped shard
  seed: 8

autoencoder:                      # section 3.1: dense, tied weights, sigmoid encoder and decoder
  # Real photos (pavement-photos-dev, 75 train originals/class, split seeds 7 / 1): 4096 units code 3 767
  # directions instead of 1 713 and lift the start's val PSNR from 25.15 to 25.87 dB (seed 7). Synthetic:
  # 1024 (300 originals, 600 train/class): 22.6 dB, CNN 0.83; 3072: 24.13 vs 24.11 dB at 2048, no gain
  hidden: 4096
  init: pca_staircase             # pca_staircase (principal directions, see vision/autoencoder.py) | glorot
                                  # glorot (hidden 1024, 600 train/class): 13.25 dB val PSNR, CNN on its output 0.54
  init_samples: 4800              # training images the principal directions come from: all 4 x 1 200 at this
                                  # preset (synthetic: 2048 gave 0.5 dB lower val PSNR than 4096)
  weight_decay: 1.0e-06           # lambda of J(W, b)
  epochs: 2                       # the staircase start does most of the work (hidden 1024: 5 epochs 22.65 dB val, 2 epochs 22.58)
  # 128 as in the paper preset: the step (two 12 288 x 4 096 matmuls forward and back, tied, and the optimiser's
  # pass over the 50 M weights, shared by twice the images) reached 49.5-53.2 % of the fp32 matmul peak, 64 reached
  # 36.1-49.5 % (benchmarks/roofline.py autoencoder.batch_size=..., docs/benchmarks.md)
  batch_size: 128
  # Adam (the paper is silent), kept small so training fine-tunes the staircase start instead of undoing it:
  # Adam moves every weight by ~lr a step, and the start's weights are ~0.04. On real photos (seed 7) the start
  # alone: 25.15 dB, CNN on its output 0.78; 2 epochs at 1e-3: 23.64 dB, 0.69; at 1e-4: 25.45 dB, 0.72
  # (hidden 4096: start 25.87 dB, 0.80; 1e-4: 26.22 dB, 0.76): PSNR rises but the decoded photos lose colour
  # and the CNN accuracy falls. 1e-2 (synthetic) gave 14.6 dB, CNN 0.25.
  lr: 1.0e-05
  seed: 9
  precision: fp32                 # auto | fp32 | bf16 for training, decode and recognition (see classifier.precision;
                                  # bf16 gave no speed-up for this dense model at 64 px: docs/benchmarks.md)

classifier:                       # section 3.2, Table 1 (VGG16-BN topology at any width)
  input: decoded                  # decoded (paper: CNN on the autoencoder's output) | raw
  # Start the autoencoder and this CNN from a trained recogniser instead of from scratch: a folder holding
  # autoencoder.pt and classifier.pt, as `roadsense export-recogniser --out DIR` writes them after a run (sim-to-real:
  # train on data.source=synthetic, export, then train on your photo folder with init: DIR). The files are inputs
  # of the two stages (an edit reruns them); the ablation's CNN still starts from scratch. null: from scratch.
  init: null
  width: 0.125                    # conv channel scale (paper: 1.0 -> 64 ... 512)
  fc_width: 256                   # FC hidden size (paper: 4096)
  dropout: 0.5
  epochs: 12
  batch_size: 64                  # paper: 128
  lr: 0.001                       # Adam
  val_every: 25                   # iterations between validation passes (Fig. 9 curves)
  seed: 10
  device: auto                    # auto (CUDA if present) | cpu | cuda; the autoencoder runs here too
  # auto | fp32 | bf16 autocast for training, evaluation and recognition; weights and optimiser state stay
  # fp32. auto = bf16 on CUDA and on CPUs with AMX-BF16 / AVX512-BF16 (/proc/cpuinfo flags), else fp32.
  # CPU runs are identical run to run at a fixed thread count either way. fp32 by default: the docs' numbers
  # are fp32. Measured (`recognition_sweep.py`, docs/benchmarks.md): bf16 0.9513 vs fp32 0.9550 decoded, 129 -> 99 s
  precision: fp32

control:                          # the loop of Fig. 8 on a route: camera -> AE -> CNN -> road type -> Table 4 current
  route:                          # segments in driving order; each is cut from that road's profile and driven at its speed
    - {road: asphalt, length_m: 80.0}
    - {road: gravel, length_m: 45.0}
    - {road: cement, length_m: 80.0}
    - {road: pebble, length_m: 30.0}
    - {road: asphalt, length_m: 80.0}
    - {road: pebble, length_m: 30.0}
    - {road: cement, length_m: 80.0}
    - {road: gravel, length_m: 45.0}
  frame_rate_hz: 10.0             # camera frames per second; they show test originals (data.test_fraction):
  preview_m: 3.0                  # the camera sees the road this far ahead of the wheel
  vote_frames: 3                  # switching rule: majority of the last k predictions (ties: the newest wins)
  # How a commanded current reaches the damper (suspension/actuator.py), the same in the GA, the semi-active
  # laws and the route: `delay` (pure delay) or `lag` (first-order, time constant response_time_s). Assumed:
  # the paper models none; LORD's RD-8041 datasheet gives < 15 ms response, amplifier dependent.
  actuator: delay
  response_time_s: 0.02
  photo_every_m: 4.0              # one photo per 4 m of road; consecutive frames show it shifted as the car
  frame_shift_px: 40.0            # moves (this far over photo_every_m, at 228 px; scales with image size)
  vote_grid: [1, 3, 5]            # the vote length x response time table (reports/reproduction.md)
  delay_grid_s: [0.0, 0.02, 0.05]
  fixed_grid: 201                 # currents scanned for the best single fixed current on the whole route
  seed: 15                        # which validation image each frame shows

semi_active:                      # the field's semi-active controllers on the same MR damper (suspension/semi_active.py):
  # the current limits are ga.current_bounds_a, the actuator control.actuator; each law's gain is swept per
  # road (the Pareto front), then ONE gain per law (the best mean objective over the roads, as one car is tuned
  # once) is compared per road and on control.route. The sweeps start from these grids and are extended and
  # refined (verdict.refine_rounds) until each best gain is interior or at a physical bound.
  laws: [sky_onoff, skyhook, groundhook, hybrid, add]
  current_gains_a: [0.02, 0.05, 0.1, 0.2, 0.3, 0.5, 0.75, 1.0, 1.5, 2.0]   # on-current of sky_onoff and add
  damping_gains_n_s_per_m: [100, 250, 500, 1000, 1500, 2000, 3000, 5000, 7500, 10000, 20000]  # skyhook, groundhook, hybrid
  hybrid_mix: 0.5                 # hybrid: share of skyhook (1 = skyhook, 0 = groundhook)
  constant_grid: 41               # constant currents across ga.current_bounds_a for the Pareto front

assumptions:                      # Table 4 under what the paper leaves unstated (suspension/assumptions.py, reports/assumptions.md)
  seeds: 20                       # fresh ISO 8608 realisations per road class (seeds seed0, seed0 + 1, ...)
  seed0: 1000
  speeds_m_s: [5.0, 10.0, 15.0, 20.0, 25.0, 30.0]   # optimal current against speed (params.yaml's set only)
  roughness: [lower, geomean, upper]                 # Gd(n0) at the class's lower bound, geometric mean, upper bound
  stiffness_term: [true, false]                      # eq. 2.2's k x term
  spring_n_per_m: [2000.0, 20000.0]                  # Table 3 prints 2 000; params.yaml uses 20 000
  passive: [table3, mr_0a]                           # the reference: Table 3's 1 700 N s/m damper, or the MR damper at 0 A
  scan_coarse: 21                 # constant currents across ga.current_bounds_a, then a fine grid around the best:
  scan_fine: 21                   # (+- one coarse step): 0.01 A steps at 0-2 A (equals the GA within 0.01 A: tests/suspension/test_assumptions.py)

verdict:                          # does semi-active control pay, and under which assumptions? (suspension/verdict.py,
                                  # reports/verdict.md). Every law is tuned on tune_realisations road realisations
                                  # and judged on `realisations` others (per-road seeds, none shared), as paired
                                  # ratios to the reference car with their `confidence` intervals.
  realisations: 20
  tune_realisations: 3
  seed0: 5000
  response_times_s: [0.0, 0.005, 0.01, 0.02]   # actuator axis (control.actuator's model): x the references below
  # the reference car of eq. 4.1's ratios: Table 3's passive car; the MR damper at 0 A; or Table 3's passive car
  # against an MR car whose spring gives up k(0 A) = 5 100 N/m (same static stiffness at 0 A)
  references: [table3, mr_0a, k0_out]
  stiffness_term: [true, false]                # eq. 2.2's k x term (crossed with the two axes above)
  travel_limits_m: [0.03, 0.05, 0.1]           # the GA's travel limit, varied at params.yaml's other assumptions
  refine_rounds: 3                             # gain-sweep refinements (extend past an edge, or refine around the best)
  confidence: 0.95
  route_realisations: 10                       # control.route, each on fresh realisations of its roads
  # frame accuracy of the route's "real photos" recogniser (errors spread evenly over the other roads) when
  # predict.images is not set; with it, the predict stage's confusion matrix is used. 0.6: the synthetic-trained
  # recogniser on real pavement photos, 0.6025 on 400 (`python benchmarks/sim_to_real.py --parts sim`, docs/benchmarks.md)
  real_photo_accuracy: 0.6

predict:                          # `roadsense predict` as a DAG stage: the trained recogniser on photos it never saw
  images: null                    # a folder (flat, or <class>/ folders mapped by data.class_roads); null = no stage
  # Label-free adaptation of the CNN to these photos (a new camera or city), saved beside the predictions as
  # model_adapted.pt (never over the trained one): none | bn (AdaBN: BatchNorm statistics re-estimated on the
  # photos) | tent (TENT: BN scale and shift moved to minimise the predictions' entropy, then AdaBN). It assumes
  # a mix of roads: on a folder of one road it normalises that road's look away (docs/own-data.md), so the
  # command refuses a folder the trained model reads as one road for more than adapt_max_share of the photos.
  # | stats: the CNN left as trained, its read-out replaced by one of its texture statistics (vision/head.py)
  # fitted on the training originals, each block standardised by these photos' own statistics (the same
  # assumption and guard; saved as readout_adapted.json instead).
  adapt: none
  adapt_min_images: 64            # fewer photos: refused (assumed, not measured: one batch of the recogniser)
  adapt_max_share: 0.8
  tent_epochs: 1
  tent_lr: 0.001                  # Adam on the BN affine parameters (TENT's value)
  seed: 16                        # TENT's batch order; the head's cross-validation folds
  labelled: null                  # labelled photos of the same camera: a read-out of the CNN fitted on them
  head_c: [0.1, 1.0, 10.0]
  head_folds: 5
  head_views: [identity, hflip, vflip, rot90, rot270]

response:                         # recognition from the car's own response (src/roadsense/response/)
  # Drives: fresh ISO 8608 realisations of each road's class (seeds seed0, seed0 + 1, ..., none shared between
  # splits) at each speed, the GA's per-road currents switched every current_switch_s, sensors with noise and a
  # per-drive bias. The test split also drives at test_speeds_m_s, never trained on.
  roads: null                     # the classes: null = every road above
  speeds_m_s: [5.0, 10.0, 15.0, 20.0, 25.0, 30.0]
  test_speeds_m_s: [7.5, 12.5, 17.5, 22.5, 27.5]
  realisations: {train: 8, val: 3, test: 3}   # drives per road, split and speed
  roughness: class                # geomean: Gd(n0) at the class's geometric mean (as the roads above); class:
                                  # log-uniform across the class (a factor 2 either side), neighbours then overlap
  drive_s: 20.0                   # seconds per drive after simulation.settle_s
  sample_rate_hz: 200.0           # the sensors' rate (anti-aliased from the 1 kHz simulation)
  current_switch_s: 2.0
  noise:                          # white, RMS at sample_rate_hz (assumed: no sensor's datasheet behind these)
    body_accel: 0.02
    wheel_accel: 0.1
    deflection: 2.0e-04
  bias:                           # per drive, N(0, this): mean removed by the band-pass features
    body_accel: 0.05
    wheel_accel: 0.2
    deflection: 2.0e-03
  speed_noise: 0.02               # relative error of the speed reading (per drive)
  signals: [body_accel, wheel_accel, deflection]
  window_s: 2.0                   # the recogniser's window
  window_grid_s: [0.5, 1.0, 2.0, 4.0]   # accuracy against window length
  model: linear                   # linear (band powers) | cnn (1-D CNN on the raw window); both are measured
  l2: 1.0e-04                     # linear: L2 on the weights
  cnn_epochs: 15
  cnn_batch_size: 128
  cnn_lr: 0.003
  seed0: 9000
  seed: 16

camera:                           # how the camera fails (vision/corrupt.py): its test photos under each corruption
  corruptions: [dark, fog, motion_blur, dirt, overexposure, blackout]
  severities: [1, 2, 3, 4, 5]
  # The image-quality gate (vision/quality.py): a frame whose statistics (gate_stats: brightness, contrast,
  # sharpness, anisotropy: the lean of its gradients toward the frame's vertical, where the car's motion smears it)
  # leave the clean validation photos' 0.5-99.5 % range, widened by gate_margin of it each side, gives the
  # recogniser no evidence. 0: the clean photos' own range (0.25 took in nearly every corrupted frame: the synthetic
  # photos' range is wide). Drop anisotropy for a camera whose clean roads have a strong directional texture.
  gate_margin: 0.0
  gate_stats: [brightness, contrast, sharpness, anisotropy]
  # The feature gate (vision/quality.py FeatureGate): a frame whose CNN features lie farther from the nearest road's
  # training features (Mahalanobis) than this quantile of the clean validation photos' gives no evidence either
  # (0.99 refuses about 1 clean frame in 100 by construction). Off (null): at the default preset it let 0.99 of the
  # fog/5 frames through and changed no fused figure by a point (docs/science.md).
  feature_gate_quantile: null
  mapped_view: true
  seed: 17

fusion:                           # camera + response along control.route (src/roadsense/fusion/)
  route_realisations: 10          # fresh realisations of the route's roads (the intervals' samples)
  failure_start: 0.3              # the camera fails over [start, start + share) of the route's duration
  failure_share: 0.4
  # The filter's priors, set from what a road and its sensors do, not fitted to any result: a road change every
  # 5 s, the camera failing about once a minute (every 50 s: fog, spray, dirt, glare), the accelerometers and the
  # deflection sensor ten times less often, and a failure lasting ~5 s.
  change_rate_per_s: 0.2
  camera_fail_rate_per_s: 0.02
  response_fail_rate_per_s: 0.002
  recover_rate_per_s: 0.2
  # The response recogniser's window on the route. A window reads the last road until it has passed wholly onto
  # the new one, so on this route's 3-4 s segments a 2 s window is wrong half the time (measured: 0.48 on the route
  # against 0.92 on single-road drives); the window grid's shortest (0.5 s) lags least, at 0.86 on one road.
  response_window_s: 0.5
  # A photo the camera shows over several frames is one observation: each of its frames counts 1 / (frames
  # showing it) of this (src/roadsense/fusion/trust.py).
  camera_evidence: 1.0
  # The fused filter's weighting, chosen on validation routes (realisations from 1000, the validation photos) so
  # that its worst margin is largest: fused - camera with the camera clean (in clean_tolerance units), and fused -
  # the better branch with the camera failing in three ways no corruption of the camera study makes (a photo's
  # probabilities replaced by another road's photo's, one other road all along, no frames), in failing_tolerance
  # units. response_evidence: the share of a response window's evidence counted per frame the camera sees (consecutive
  # 0.5 s windows are 80 % the same: 1 counts them as independent; on a frame the gate refuses it counts more, whole
  # once the camera has given nothing for agreement_s);
  # trust_scale: the camera counts fully while its agreement with the response is above this share of the clean
  # camera's height above chance, and fades to nothing at chance
  # (null: always fully); agreement_s: the agreement's averaging time.
  fit:
    routes: 10
    response_evidence: [1.0, 0.5, 0.25]
    trust_scale: [null, 1.0, 0.75]
    agreement_s: [1.0, 2.0]
    clean_tolerance: 0.005
    failing_tolerance: 0.01
  seed0: 7000
  seed: 18
