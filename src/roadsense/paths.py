"""Every artifact path, in one place: stages write them, the DAG registry declares them.
Paths are relative to the project root (stages run there); `{road}` is the per-road wildcard."""

ROAD_CSV = "results/roads/{road}.csv"
ROAD_META = "results/roads/{road}.json"
DAMPER_LOOPS = "results/suspension/damper_loops.csv"
GA_RESULT = "results/suspension/ga/{road}.json"
GA_HISTORY = "results/suspension/ga/{road}_history.csv"
SIM_TIMESERIES = "results/suspension/sim/{road}_timeseries.csv"
SIM_PSD = "results/suspension/sim/{road}_psd.csv"
SIM_RMS = "results/suspension/sim/{road}_rms.json"
TABLE4_CSV = "results/suspension/table4.csv"
RMS_CSV = "results/suspension/rms.csv"
SUSPENSION_METRICS = "results/suspension/metrics.json"
TABLE4_MD = "reports/table4.md"
FIG3 = "reports/figures/fig3_mr_damper.png"
FIG4B = "reports/figures/fig4b_road_profiles.png"
FIG11 = "reports/figures/fig11_time_response.png"
FIG12 = "reports/figures/fig12_psd.png"
LOG = "results/logs/{stage}.log"
BENCHMARK = "results/benchmarks/{stage}.tsv"
STAGE_PARAMS = "results/params/{stage}.json"       # the params a stage read (dag.refresh_params)
CONFIG = "results/config.yaml"                     # the composed config: DVC's params file (dag.write_config)


def fill(template: str, **kw) -> str:
    return template.format(**kw)

# vision half
ORIGINALS = "data/originals"                      # images.npy, labels.npy, meta.json (classes, split)
AUGMENTED = "results/vision/augmented/{split}"    # memory-mapped shards (vision/shards.py)
FIG7_SAMPLES = "results/vision/fig7_variants.npz"
AE_MODEL = "results/vision/autoencoder/model.pt"
AE_HISTORY = "results/vision/autoencoder/history.csv"
AE_SAMPLES = "results/vision/autoencoder/reconstructions.npz"
AE_METRICS = "results/vision/autoencoder/metrics.json"
DECODED = "results/vision/decoded/{split}"
CNN_MODEL = "results/classifier/model.pt"
INIT_MODELS = {"autoencoder": "{init}/autoencoder.pt", "classifier": "{init}/classifier.pt"}  # classifier.init's files
CNN_HISTORY = "results/classifier/history.csv"
CNN_CHECKPOINTS = "results/checkpoints/classifier"  # not a declared output: survives an interrupted run
CLASSIFIER_METRICS = "results/classifier/metrics.json"
CONFUSION = "results/classifier/confusion.csv"
PER_CLASS = "results/classifier/per_class.csv"
PREDICTION_SAMPLES = "results/classifier/samples.npz"
FIG_CONTACT = "reports/figures/contact_sheet.png"
FIG_CROP = "reports/figures/crop.png"             # what data.crop takes of one photo per class
FIG7 = "reports/figures/fig7_augmentation.png"
FIG_AE = "reports/figures/autoencoder_reconstructions.png"
FIG9 = "reports/figures/fig9_training.png"
FIG10 = "reports/figures/fig10_predictions.png"
FIG_CONFUSION = "reports/figures/confusion_matrix.png"
CLASSIFIER_MD = "reports/classifier.md"
AUG_TRAIN, AUG_VAL = AUGMENTED.format(split="train"), AUGMENTED.format(split="val")
DEC_TRAIN, DEC_VAL = DECODED.format(split="train"), DECODED.format(split="val")
DIRECTORIES = {ORIGINALS, AUG_TRAIN, AUG_VAL, DEC_TRAIN, DEC_VAL}  # folder outputs

# ablation, closed loop, reproduction report
ABLATION_METRICS = "results/ablation/metrics.json"
ABLATION_HISTORY = "results/ablation/history.csv"       # the CNN trained on the other input
FIG_ABLATION = "reports/figures/ablation_input.png"
CONTROL_TIMESERIES = "results/control/route_timeseries.csv"
CONTROL_FRAMES = "results/control/frames.csv"
CONTROL_SEGMENTS = "results/control/segments.csv"
CONTROL_METRICS = "results/control/metrics.json"
CONTROL_VOTE_DELAY = "results/control/vote_delay.csv"   # route objective per vote length x response delay
FIG_ROUTE = "reports/figures/route_control.png"
REPRODUCTION_MD = "reports/reproduction.md"
PREDICTIONS = "results/predict/predictions.csv"         # the predict stage (predict.images set)
PREDICT_METRICS = "results/predict/metrics.json"
FIG_PREDICT_CONFUSION = "reports/figures/predict_confusion.png"

# semi-active baselines (stages/baselines.py)
BASELINE_SWEEP = "results/suspension/baselines/{road}.csv"     # every law x gain, constant currents, passive
BASELINE_TABLE = "results/suspension/baselines/table.csv"      # per road and the route: each law at its tuned gain
BASELINE_METRICS = "results/suspension/baselines/metrics.json"
FIG_PARETO = "reports/figures/semi_active_pareto.png"

# assumption study (suspension/assumptions.py)
ASSUMPTIONS_OPTIMAL = "results/assumptions/optimal.csv"   # per set, road, seed (and speed): the optimal current
ASSUMPTIONS_CLAIMS = "results/assumptions/claims.csv"     # per set, seed, claim of section 4.2: its quantities
ASSUMPTIONS_CLAIM_VERDICTS = "results/assumptions/claim_verdicts.csv"   # per set and claim: intervals, verdict
ASSUMPTIONS_METRICS = "results/assumptions/metrics.json"
ASSUMPTIONS_MD = "reports/assumptions.md"
FIG_ASSUMPTIONS_SPEED = "reports/figures/assumptions_speed.png"

# the semi-active verdict (suspension/verdict.py)
VERDICT_TUNED = "results/verdict/tuned.csv"         # per set, strategy, tuning, road: the gain and its bracket
VERDICT_JUDGED = "results/verdict/judged.csv"       # ... and per judging realisation: objective and ratios
VERDICT_SUMMARY = "results/verdict/summary.csv"     # ... mean paired ratio, interval, verdict
VERDICT_OPTIMA = "results/verdict/optimal_currents.csv"  # per set, road, judging realisation: the best constant current
VERDICT_BEST = "results/verdict/best.csv"           # per set and road: the best law (chosen on tuning realisations)
VERDICT_ROUTE = "results/verdict/route.csv"         # per route realisation and strategy: the route objective
VERDICT_ROUTE_SUMMARY = "results/verdict/route_summary.csv"
VERDICT_METRICS = "results/verdict/metrics.json"
VERDICT_MD = "reports/verdict.md"
FIG_VERDICT_MAP = "reports/figures/verdict_map.png"

# recognition from the car's response (response/)
RESPONSE_DRIVES = "results/response/drives.npz"          # every drive's sensor signals, and its plan
RESPONSE_MODEL = "results/response/model.pt"             # the chosen recogniser, its temperature, its inputs
RESPONSE_ROUTE_MODEL = "results/response/model_route.pt"  # the same at fusion.response_window_s, for the route
RESPONSE_PREDICTIONS = "results/response/test_predictions.csv"
RESPONSE_WINDOWS = "results/response/window_length.csv"  # accuracy against window length
RESPONSE_SPEEDS = "results/response/speed.csv"           # accuracy against speed (trained and unseen speeds)
RESPONSE_CONFUSION = "results/response/confusion.csv"
RESPONSE_RELIABILITY = "results/response/reliability.csv"
RESPONSE_METRICS = "results/response/metrics.json"
FIG_RESPONSE = "reports/figures/response_recognition.png"

# the camera under corruption (vision/corrupt.py)
CAMERA_CORRUPTION = "results/camera/corruption.csv"     # per corruption x severity: accuracy, interval, ECE
CAMERA_METRICS = "results/camera/metrics.json"          # clean accuracy and ECE, the camera's temperature
CAMERA_PROBABILITIES = "results/camera/probabilities.npz"  # per test photo, clean and per corruption x severity; val/: the clean validation photos
FIG_CAMERA = "reports/figures/camera_corruption.png"

# camera + response fused along the route (fusion/)
FUSION_ROUTE = "results/fusion/route.csv"          # per realisation x camera condition x strategy
FUSION_SUMMARY = "results/fusion/summary.csv"      # per camera condition x strategy: means and intervals
FUSION_METRICS = "results/fusion/metrics.json"
FUSION_FIT = "results/fusion/fit.csv"              # the fused filter's candidates on the validation routes
FIG_FUSION = "reports/figures/fusion_route.png"

# every figure of the report, in reading order, with its title (reports/reproduction.md, snakemake --report)
FIGURES = {FIG3: "Fig. 3 — MR damper loops", FIG4B: "Fig. 4b — road profiles",
           FIG_CROP: "The part of each photo the recogniser sees (data.crop)",
           FIG_CONTACT: "Road image samples (contact sheet)", FIG7: "Fig. 7 — augmentation",
           FIG_AE: "Autoencoder reconstructions", FIG9: "Fig. 9 — CNN training", FIG10: "Fig. 10 — sample predictions",
           FIG_CONFUSION: "Confusion matrix", FIG_ABLATION: "Ablation — raw vs decoded CNN input",
           FIG11: "Fig. 11 — time responses", FIG12: "Fig. 12 — PSDs",
           FIG_ROUTE: "Fig. 8 run on a route — recognition in the loop",
           FIG_PARETO: "Semi-active controllers — body acceleration against tyre deflection",
           FIG_ASSUMPTIONS_SPEED: "Assumption study — optimal current against speed",
           FIG_VERDICT_MAP: "Where semi-active control pays — best law against response time and reference",
           FIG_CAMERA: "The camera under corruption — accuracy and calibration against severity",
           FIG_FUSION: "Camera and response fused on the route, the camera failing over a stretch",
           FIG_RESPONSE: "Recognition from the car's response — window length, speed, confusion, calibration"}


