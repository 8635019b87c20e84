"""The stage registry: one description of the DAG that both front ends read.

The Snakefile's rules take their inputs, outputs, params and command from here
(`SnakemakeView`), and dvc.yaml is generated from here (`roadsense dvc-yaml`; a test checks the
committed file is current). A `{road}` in a per-road stage is that stage's wildcard; in an
all-roads stage it expands over every configured road.
"""

from __future__ import annotations

import glob
import importlib
import shlex
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from . import paths, repo_root

# only the active preset is a dep (dvc.yaml interpolates params.yaml's `preset`): editing another reruns nothing
CONF_FILES = ["conf/roadsense.yaml", "conf/preset/${preset}.yaml"]
# what the CLI runs around every stage: the config it composes, the threads it pins (the rest of a stage's code is
# derived from its imports: imports.code_deps)
CORE_CODE = ["src/roadsense/config.py", "src/roadsense/threads.py"]


@dataclass(frozen=True)
class Stage:
    name: str
    help: str
    func: str                      # "module:function", called as func(cfg) or func(cfg, road)
    per_road: bool
    deps: tuple[str, ...]          # data inputs (code deps are derived from the stage module's imports)
    outs: tuple[str, ...]
    params: tuple[str, ...]        # param keys the stage reads (the subtree Snakemake tracks)
    metrics: tuple[str, ...] = ()  # outputs that are DVC metrics
    parallel: bool = False         # runs on the `stage_threads` param's count of threads (else on 1)
    torch: bool = False            # runs torch on classifier.device (the SLURM profile gives it a GPU)
    mem_mb: int = 1000
    runtime_min: int = 10
    photos: str = ""               # "data": data.source's photo folders are inputs; "predict": predict.images, .labelled
    enabled: Callable | None = None  # cfg -> bool: the stage is in the DAG only when this holds (default: always)

    def __post_init__(self):
        if self.parallel and "stage_threads" not in self.params:  # the count changes a reduction's rounding
            object.__setattr__(self, "params", (*self.params, "stage_threads"))

    def thread_count(self, cfg) -> int:
        """What the stage runs on: 1, or for a parallel stage the config's `stage_threads`."""
        return cfg.stage_threads if self.parallel else 1

    def active(self, cfg) -> bool:
        return self.enabled is None or bool(self.enabled(cfg))

    @property
    def cmd(self) -> str:
        return f"roadsense {self.name}" + (" --road {road}" if self.per_road else "")

    def run(self, cfg, *args) -> None:
        module, func = self.func.split(":")
        getattr(importlib.import_module(module), func)(cfg, *args)

    def out_paths(self, roads: list[str], road: str | None = None) -> list[str]:
        """Outputs and metrics files, for one road of a per-road stage (else over every road)."""
        return _expand((*self.outs, *self.metrics), roads, road)

    def code_entries(self) -> list[str]:
        """The code deps, relative to the repo root: CORE_CODE and what the stage's module imports (imports.code_deps:
        package folders and single files). DVC takes them as they are (folders hashed whole, .dvcignore leaves out
        __pycache__)."""
        from .imports import code_deps

        return list(dict.fromkeys((*CORE_CODE, *code_deps(self.func.split(":")[0]))))

    def code_files(self) -> list[str]:
        """code_entries with folders expanded to their .py files (Snakemake's inputs are files)."""
        root = repo_root()
        out = []
        for entry in self.code_entries():
            if (root / entry).is_dir():
                out += sorted(str(Path(p).relative_to(root)) for p in glob.glob(str(root / entry / "**/*.py"), recursive=True))
            else:
                out.append(entry)
        return out


# leaf keys, so that editing a road's GA weights does not rerun its profile synthesis
ROAD_PROFILE_KEYS = tuple(f"roads.{{road}}.{k}" for k in ("source", "iso_class", "speed_m_s", "length_m", "seed", "csv",
                                                           "repeat", "crg", "crg_lateral_m"))
STAGES: dict[str, Stage] = {s.name: s for s in [
    Stage("road",
          help="synthesise (ISO 8608) or import (CSV) one road profile",
          func="roadsense.stages.suspension:road",
          per_road=True,
          deps=(),
          outs=(paths.ROAD_CSV, paths.ROAD_META),
          params=(*ROAD_PROFILE_KEYS, "iso8608", "simulation.dt_s")),
    Stage("damper",
          help="MR-damper test-rig loops (Fig. 3 data)",
          func="roadsense.stages.suspension:damper",
          per_road=False,
          deps=(),
          outs=(paths.DAMPER_LOOPS,),
          params=("damper_test", "mr_damper")),
    Stage("ga",
          help="GA-optimise the MR-damper current for one road (eq. 4.1)",
          func="roadsense.stages.suspension:optimise",
          per_road=True,
          deps=(paths.ROAD_CSV,),
          outs=(paths.GA_RESULT, paths.GA_HISTORY),
          params=("roads.{road}.speed_m_s", "roads.{road}.weights", "car", "simulation", "mr_damper", "ga"),
          mem_mb=1000,
          runtime_min=20),
    Stage("simulate",
          help="passive vs semi-active time series, PSDs and RMS on one road",
          func="roadsense.stages.suspension:simulate",
          per_road=True,
          deps=(paths.ROAD_CSV, paths.GA_RESULT),
          outs=(paths.SIM_TIMESERIES, paths.SIM_PSD, paths.SIM_RMS),
          params=("roads.{road}.speed_m_s", "car", "simulation", "mr_damper")),
    Stage("suspension_report",
          help="Table 4 next to the paper's, RMS table, Figs. 3/4b/11/12",
          func="roadsense.stages.suspension:report",
          per_road=False,
          deps=(paths.DAMPER_LOOPS, paths.ROAD_CSV, paths.GA_RESULT, paths.SIM_TIMESERIES, paths.SIM_PSD, paths.SIM_RMS),
          outs=(paths.TABLE4_CSV, paths.RMS_CSV, paths.TABLE4_MD, paths.FIG3, paths.FIG4B, paths.FIG11, paths.FIG12),
          params=("roads", "ga"),
          metrics=(paths.SUSPENSION_METRICS,)),
]}
STAGES.update({s.name: s for s in [
    Stage("images",
          help="make (synthetic) or read (folder) the road images; split originals train/val",
          func="roadsense.stages.vision:images",
          per_road=False,
          deps=(),
          outs=(paths.ORIGINALS,),
          params=("data",),
          photos="data",
          # two processes render the generator's images; both cores held through augment too, so that the
          # 2-thread autoencoder after it starts at once (a 1-thread job on the other core would make it wait
          # for a moment when both are free: pipeline_wall.py measured 49-224 s)
          parallel=True,
          mem_mb=2000),
    Stage("augment",
          help="Table 2 augmentation of each split into memory-mapped shards",
          func="roadsense.stages.vision:augment",
          per_road=False,
          deps=(paths.ORIGINALS,),
          outs=(paths.AUG_TRAIN, paths.AUG_VAL, paths.FIG7_SAMPLES),
          params=("augment", "data.real_weight", "data.auto_contrast"),
          parallel=True,   # holds the second core for the autoencoder (see images); its own work is one thread
          mem_mb=2000,
          runtime_min=30),
    Stage("autoencoder",
          help="train the tied-weight sigmoid autoencoder (section 3.1)",
          func="roadsense.stages.vision:autoencoder",
          per_road=False,
          deps=(paths.AUG_TRAIN, paths.AUG_VAL),
          outs=(paths.AE_MODEL, paths.AE_HISTORY, paths.AE_SAMPLES),
          params=("autoencoder", "classifier.device", "classifier.init", "data.auto_contrast"),
          metrics=(paths.AE_METRICS,),
          parallel=True,
          torch=True,
          mem_mb=4000,
          runtime_min=60),
    Stage("decode",
          help="pass every augmented image through the autoencoder (the CNN's decoded input)",
          func="roadsense.stages.vision:decode",
          per_road=False,
          deps=(paths.AE_MODEL, paths.AUG_TRAIN, paths.AUG_VAL),
          outs=(paths.DEC_TRAIN, paths.DEC_VAL),
          params=("autoencoder.seed", "autoencoder.precision", "augment.shard_size", "classifier.device"),
          parallel=True,
          torch=True,
          mem_mb=4000,
          runtime_min=30),
    Stage("classifier",
          help="train the VGG16-BN of Table 1 (checkpoint per epoch, resumes)",
          func="roadsense.stages.vision:classifier",
          per_road=False,
          deps=(paths.AUG_TRAIN, paths.AUG_VAL, paths.DEC_TRAIN, paths.DEC_VAL),
          outs=(paths.CNN_MODEL, paths.CNN_HISTORY),
          params=("classifier", "data.auto_contrast"),
          parallel=True,
          torch=True,
          mem_mb=4000,
          runtime_min=120),
    Stage("evaluate",
          help="accuracy, per-class scores, confusion matrix, 12 random validation predictions",
          func="roadsense.stages.vision:evaluate",
          per_road=False,
          deps=(paths.CNN_MODEL, paths.AUG_VAL, paths.DEC_VAL),
          outs=(paths.CONFUSION, paths.PER_CLASS, paths.PREDICTION_SAMPLES),
          params=("classifier", "data.auto_contrast"),
          metrics=(paths.CLASSIFIER_METRICS,),
          # holds the second core (its own work is seconds) so that the 2-thread ablation after it starts at once:
          # on one thread, the 1-thread jobs that became ready kept one core busy and ablation waited 158 s
          # (pipeline_wall.py, default preset); its priority x threads (smk_rules) puts it before them
          parallel=True,
          torch=True,
          mem_mb=4000,
          runtime_min=20),
    Stage("vision_report",
          help="contact sheet, Figs. 7/9/10, reconstructions, confusion matrix, classifier report",
          func="roadsense.stages.vision:report",
          per_road=False,
          deps=(paths.ORIGINALS, paths.FIG7_SAMPLES, paths.AE_SAMPLES, paths.AE_METRICS, paths.CNN_HISTORY,
           paths.PREDICTION_SAMPLES, paths.CONFUSION, paths.PER_CLASS, paths.CLASSIFIER_METRICS),
          outs=(paths.FIG_CROP, paths.FIG_CONTACT, paths.FIG7, paths.FIG_AE, paths.FIG9, paths.FIG10, paths.FIG_CONFUSION, paths.CLASSIFIER_MD),
          params=("data", "augment", "autoencoder.hidden", "classifier")),
]})


# the GA keys the verdict study scores with (it never runs the GA: not its seed, population, operators)
GA_SCORING = ("ga.current_bounds_a", "ga.travel_limit_m", "ga.deflection_sigmas", "ga.penalty")
FIGURES = tuple(paths.FIGURES)
STAGES.update({s.name: s for s in [
    Stage("ablation",
          help="the CNN on the other input (raw vs decoded), same budget: accuracy and time",
          func="roadsense.stages.vision:ablation",
          per_road=False,
          deps=(paths.AUG_TRAIN, paths.AUG_VAL, paths.DEC_TRAIN, paths.DEC_VAL, paths.CNN_HISTORY,
           paths.CLASSIFIER_METRICS, paths.AE_METRICS),
          outs=(paths.ABLATION_HISTORY, paths.FIG_ABLATION),
          params=("classifier",),
          metrics=(paths.ABLATION_METRICS,),
          parallel=True,
          torch=True,
          mem_mb=4000,
          runtime_min=120),
    Stage("control",
          help="recognition in the loop (Fig. 8) on a route vs passive, best fixed current and oracle",
          func="roadsense.stages.control:control",
          per_road=False,
          deps=(paths.ROAD_CSV, paths.GA_RESULT, paths.AE_MODEL, paths.CNN_MODEL, paths.ORIGINALS),
          outs=(paths.CONTROL_TIMESERIES, paths.CONTROL_FRAMES, paths.CONTROL_SEGMENTS, paths.CONTROL_VOTE_DELAY,
           paths.FIG_ROUTE),
          params=("control", "roads", "car", "simulation", "mr_damper", "classifier", "autoencoder.precision",
           "data.auto_contrast", "ga.current_bounds_a", "ga.travel_limit_m", "ga.deflection_sigmas", "ga.penalty"),
          metrics=(paths.CONTROL_METRICS,),
          torch=True,
          mem_mb=2000,
          runtime_min=20),
    Stage("predict",
          help="the trained recogniser on photos it never saw (predict.images): predictions, accuracy, confusion",
          func="roadsense.stages.predict:cli",
          per_road=False,
          deps=(paths.AE_MODEL, paths.CNN_MODEL, paths.GA_RESULT, paths.CAMERA_METRICS, paths.ORIGINALS),
          outs=(paths.PREDICTIONS, paths.FIG_PREDICT_CONFUSION),
          params=("predict", "data.class_roads", "data.crop", "data.road_region", "data.skip_bad_files", "data.min_side_px",
                  "data.max_megapixels", "data.auto_contrast", "classifier", "autoencoder.precision"),
          metrics=(paths.PREDICT_METRICS,),
          parallel=True,
          torch=True,
          mem_mb=2000,
          photos="predict",
          enabled=lambda cfg: cfg.predict.images is not None),
    Stage("baselines",
          help="semi-active controllers (skyhook, groundhook, hybrid, ADD) and constant currents on one road",
          func="roadsense.stages.baselines:sweep",
          per_road=True,
          deps=(paths.ROAD_CSV, paths.GA_RESULT),
          outs=(paths.BASELINE_SWEEP,),
          params=("roads.{road}.speed_m_s", "roads.{road}.weights", "roads.{road}.paper_current_a", "car", "simulation",
           "mr_damper", "ga", "semi_active", "verdict.refine_rounds", "control.actuator", "control.response_time_s")),
    Stage("baselines_report",
          help="one tuned gain per controller, per road and on the route; Pareto fronts",
          func="roadsense.stages.baselines:report",
          per_road=False,
          deps=(paths.BASELINE_SWEEP, paths.ROAD_CSV, paths.GA_RESULT, paths.VERDICT_TUNED),
          outs=(paths.BASELINE_TABLE, paths.FIG_PARETO),
          params=("roads", "car", "simulation", "mr_damper", "ga", "semi_active", "control.route", "control.actuator", "control.response_time_s"),
          metrics=(paths.BASELINE_METRICS,)),
    Stage("assumptions",
          help="Table 4 and the section 4.2 claims over road realisations, speed, roughness, k x, spring, "
          "passive reference",
          func="roadsense.stages.assumptions:stage",
          per_road=False,
          deps=(paths.TABLE4_CSV,),
          outs=(paths.ASSUMPTIONS_OPTIMAL, paths.ASSUMPTIONS_CLAIMS, paths.ASSUMPTIONS_CLAIM_VERDICTS,
                                paths.ASSUMPTIONS_MD, paths.FIG_ASSUMPTIONS_SPEED),
          params=("assumptions", "roads", "car", "simulation", "mr_damper", "iso8608", "ga", "verdict.confidence"),
          metrics=(paths.ASSUMPTIONS_METRICS,),
          # one thread: on two it used 1.2 cores (110 CPU s in 90 s, alone at the DAG's end); on one it runs
          # beside another 1-thread job
          runtime_min=30),
    Stage("verdict",
          help="does semi-active control pay? every law tuned and judged with intervals over response time, "
          "reference car, k x and travel limit",
          func="roadsense.stages.verdict:verdict",
          per_road=False,
          deps=(),
          outs=(paths.VERDICT_TUNED, paths.VERDICT_JUDGED, paths.VERDICT_SUMMARY, paths.VERDICT_BEST, paths.VERDICT_OPTIMA,
           paths.FIG_VERDICT_MAP),
          params=("verdict", "roads", "car", "simulation", "mr_damper", "iso8608", *GA_SCORING, "semi_active",
           "control.actuator", "control.response_time_s", "assumptions.scan_coarse", "assumptions.scan_fine"),
          metrics=(paths.VERDICT_METRICS,),
          parallel=True,
          runtime_min=30),
    Stage("verdict_route",
          help="the route (Fig. 8) over fresh realisations with intervals, recognition at the CNN's and "
          "at real photos' error rates; reports/verdict.md",
          func="roadsense.stages.verdict:route",
          per_road=False,
          deps=(paths.VERDICT_TUNED, paths.VERDICT_SUMMARY, paths.VERDICT_BEST, paths.VERDICT_OPTIMA, paths.CONFUSION,
           paths.PREDICT_METRICS),
          outs=(paths.VERDICT_ROUTE, paths.VERDICT_ROUTE_SUMMARY, paths.VERDICT_MD),
          params=("verdict", "roads", "car", "simulation", "mr_damper", "iso8608", *GA_SCORING, "semi_active", "control",
           "assumptions.scan_coarse", "assumptions.scan_fine", "predict.images"),
          runtime_min=20),
    Stage("camera",
          help="the trained recogniser on its test photos under darkness, fog, motion blur, lens dirt, "
          "overexposure and blackout, severity 1-5: accuracy and calibrated ECE",
          func="roadsense.stages.camera:robustness",
          per_road=False,
          deps=(paths.AE_MODEL, paths.CNN_MODEL, paths.ORIGINALS),
          outs=(paths.CAMERA_CORRUPTION, paths.CAMERA_PROBABILITIES, paths.FIG_CAMERA),
          params=("camera", "classifier", "autoencoder.precision", "data.auto_contrast", "verdict.confidence"),
          metrics=(paths.CAMERA_METRICS,),
          torch=True,
          mem_mb=2000),
    Stage("response_data",
          help="the car's sensor signals (body and wheel accel, deflection, speed) over fresh ISO 8608 drives of "
          "each road's class, at the GA's currents",
          func="roadsense.stages.response:data",
          per_road=False,
          deps=(paths.GA_RESULT,),
          outs=(paths.RESPONSE_DRIVES,),
          params=("response", "roads", "car", "simulation", "mr_damper", "iso8608"),
          mem_mb=2000),
    Stage("response",
          help="recognise the road from the car's response: linear band-power model and 1-D CNN, calibrated; "
          "accuracy against window length and speed",
          func="roadsense.stages.response:recogniser",
          per_road=False,
          deps=(paths.RESPONSE_DRIVES,),
          outs=(paths.RESPONSE_MODEL, paths.RESPONSE_ROUTE_MODEL, paths.RESPONSE_PREDICTIONS, paths.RESPONSE_WINDOWS, paths.RESPONSE_SPEEDS,
           paths.RESPONSE_CONFUSION, paths.RESPONSE_RELIABILITY, paths.FIG_RESPONSE),
          params=("response", "roads", "iso8608.gd_n0_m3", "verdict.confidence", "fusion.response_window_s"),
          metrics=(paths.RESPONSE_METRICS,),
          mem_mb=3000),
    Stage("fusion",
          help="camera and response fused along the route (a filter with failure states, its weighting fitted on "
          "validation routes) against each alone and their average, the camera clean and failing: accuracy, time to "
          "switch, route objective",
          func="roadsense.stages.fusion:stage",
          per_road=False,
          deps=(paths.RESPONSE_ROUTE_MODEL, paths.CAMERA_PROBABILITIES, paths.GA_RESULT),
          outs=(paths.FUSION_ROUTE, paths.FUSION_SUMMARY, paths.FUSION_FIT, paths.FIG_FUSION),
          params=("fusion", "control", "response", "roads", "car", "simulation", "mr_damper", "iso8608", *GA_SCORING,
           "verdict.confidence"),
          metrics=(paths.FUSION_METRICS,),
          mem_mb=2000),
    Stage("reproduction",
          help="reports/reproduction.md: our numbers next to the paper's, claims, decisions",
          func="roadsense.stages.reproduction:report",
          per_road=False,
          deps=(paths.TABLE4_CSV, paths.SIM_PSD, paths.AE_METRICS, paths.CLASSIFIER_METRICS, paths.ABLATION_METRICS,
           paths.CONTROL_METRICS, paths.CONTROL_VOTE_DELAY, paths.CONTROL_SEGMENTS, paths.PREDICT_METRICS,
           paths.BASELINE_TABLE, paths.ASSUMPTIONS_METRICS, paths.ASSUMPTIONS_CLAIM_VERDICTS, paths.VERDICT_SUMMARY,
           paths.VERDICT_BEST, paths.VERDICT_OPTIMA, paths.VERDICT_ROUTE_SUMMARY, paths.RESPONSE_METRICS,
           paths.RESPONSE_WINDOWS, paths.RESPONSE_SPEEDS, paths.CAMERA_METRICS, paths.CAMERA_CORRUPTION, paths.FUSION_SUMMARY, paths.FUSION_METRICS,
           *FIGURES),
          outs=(paths.REPRODUCTION_MD,),
          params=("car", "simulation", "mr_damper", "iso8608", "roads", "ga", "data", "autoencoder", "classifier", "control",
           "semi_active", "assumptions", "verdict", "predict", "response", "camera", "fusion")),
]})


# A job's wall in seconds at the default preset (one job of a per-road stage), the weights of the scheduling
# priorities: `python benchmarks/pipeline_wall.py --project <a clean-clone make reproduce>` on a 2-core AMD EPYC
# (no AMX), rounded. Only their ratios matter; runtime_min, an upper bound for SLURM, weighted a 100 s stage like
# a 10 s one (verdict 30 min, camera 10), and the 2-thread verdict ran last, alone, with the 1-thread chain
# response -> fusion after it. A stage not listed weighs WALL_S_DEFAULT.
WALL_S = {"road": 3, "damper": 2, "ga": 10, "simulate": 3, "suspension_report": 6, "images": 14, "augment": 4,
          "autoencoder": 91, "decode": 15, "classifier": 113, "evaluate": 4, "vision_report": 5, "ablation": 110,
          "control": 9, "baselines": 11, "baselines_report": 5, "assumptions": 36, "verdict": 100,
          "verdict_route": 11, "camera": 47, "response_data": 15, "response": 48, "fusion": 39, "reproduction": 3}
WALL_S_DEFAULT = 10


def priorities(stages: dict[str, Stage] | None = None) -> dict[str, int]:
    """Each stage's scheduling priority: the longest chain of job walls (WALL_S) from it to the end of the DAG,
    itself included ("highest level first" list scheduling). Under `snakemake -jN` the critical path
    (images -> augment -> autoencoder -> classifier -> ...) then starts as soon as it can, instead of waiting
    behind shorter side branches that were ready first (docs/benchmarks.md: 239 s lost before autoencoder).
    smk_rules multiplies it by the threads a rule holds (Snakemake sums the priorities of the jobs it starts)."""
    stages = STAGES if stages is None else stages
    consumers = {a: [b for b in stages.values() if set(b.deps) & {*stages[a].outs, *stages[a].metrics}]
                 for a in stages}
    memo: dict[str, int] = {}

    def level(name: str) -> int:
        if name not in memo:
            memo[name] = WALL_S.get(name, WALL_S_DEFAULT) + max((level(b.name) for b in consumers[name]), default=0)
        return memo[name]

    return {name: level(name) for name in stages}


def active_stages(cfg) -> dict[str, Stage]:
    """The stages in this config's DAG (predict only when predict.images is set)."""
    return {n: s for n, s in STAGES.items() if s.active(cfg)}


def stage_photo_folders(cfg, stage: Stage) -> list[str]:
    """The photo folders a stage reads (as written in the config)."""
    from .sources import folders

    if stage.photos == "data":
        return folders(cfg.data.source)
    if stage.photos == "predict" and cfg.predict.images:
        return [cfg.predict.images] + ([cfg.predict.labelled] if cfg.predict.labelled else [])
    return []


def photo_folders(cfg) -> list[str]:
    """Every photo folder this config's DAG reads (the Snakefile keeps a manifest of each)."""
    return list(dict.fromkeys(f for s in active_stages(cfg).values() for f in stage_photo_folders(cfg, s)))


def _live(cfg, deps: list[str]) -> list[str]:
    """Drop the deps that only an inactive stage would make (reproduction reads predict's metrics if it runs)."""
    off = {p for s in STAGES.values() if not s.active(cfg) for p in (*s.outs, *s.metrics)}
    return [d for d in deps if d not in off]


def _profile_dep(cfg, road: str) -> list[str]:
    """A measured road's CSV or .crg (editing it reruns that road's stages)."""
    f = cfg.roads[road].measured_file
    return [f] if f else []


def _file_deps(cfg, stage: str) -> list[str]:
    """Files a stage reads that its params name: the measured roads response_data drives over (its other roads are
    synthesised), and the trained models classifier.init starts the autoencoder and the CNN from."""
    if stage == "response_data":
        return [f for r in (cfg.response.roads or cfg.roads) for f in _profile_dep(cfg, r)]
    if stage in ("autoencoder", "classifier"):
        from .vision.pretrained import init_files

        return [f for k, f in init_files(cfg).items() if k == stage]
    return []


def _expand(templates, roads, road: str | None) -> list[str]:
    out = []
    for t in templates:
        if "{road}" not in t:
            out.append(t)
        elif road is not None:
            out.append(t.replace("{road}", road))
        else:
            out += [t.replace("{road}", r) for r in roads]
    return out


REPORT_CATEGORY = {"suspension_report": "Suspension (Figs. 3, 4b, 11, 12)", "vision_report": "Recognition (Figs. 7, 9, 10)",
                   "ablation": "Ablation", "control": "Closed loop (Fig. 8)",
                   "baselines_report": "Semi-active baselines", "assumptions": "Assumption study",
                   "verdict": "Semi-active verdict", "response": "Recognition from the response",
                   "camera": "The camera under corruption", "fusion": "Camera and response fused"}
# CSV outputs shown as tables in `snakemake --report` (their captions render the CSV)
REPORT_TABLES = {paths.TABLE4_CSV: "Table 4 — GA-optimised current per road", paths.PER_CLASS: "Per-class scores",
                 paths.CONTROL_SEGMENTS: "Route segments (Fig. 8 run)"}
REPORT_CAPTIONS = "workflow/report"   # <figure or table file stem>.rst: what it shows, which params


def report_caption(path: str) -> Path:
    return repo_root() / REPORT_CAPTIONS / f"{Path(path).stem}.rst"


def snakemake_overrides(cli_config: dict, configfiles, params_preset: str = "default") -> list[str]:
    """The Hydra overrides a snakemake invocation asks for (`--config preset=NAME 'overrides=[...]'`;
    the preset defaults to params.yaml's).
    --configfile, and --config on any other key, would only change Snakemake's `config`, which no stage
    reads: refused in one line instead of silently ignored."""
    from .io import InputError

    use = "use --config preset=NAME and/or --config 'overrides=[\"ga.population=50\"]'"
    if configfiles:
        raise InputError(f"--configfile {' '.join(map(str, configfiles))}: not supported (params come from "
                         f"params.yaml, a preset and overrides); {use}")
    extra = sorted(set(cli_config) - {"preset", "overrides"})
    if extra:
        raise InputError(f"--config {', '.join(extra)}: not a --config key (it would be ignored); {use}")
    overrides = cli_config.get("overrides", [])
    if not isinstance(overrides, list) or not all(isinstance(o, str) for o in overrides):
        raise InputError(f"--config overrides={overrides!r}: expected a list of key=value strings; {use}")
    return [f"preset={cli_config.get('preset', params_preset)}", *overrides]


class SnakemakeView:
    """What the Snakefile's rules need, from the registry and the composed config."""

    def __init__(self, cfg, overrides: list[str]):
        self.cfg, self.roads = cfg, list(cfg.roads)
        self.overrides = list(overrides)   # quoted for the shell only once picked: _touches reads the raw key

    @property
    def active(self) -> set[str]:
        return set(active_stages(self.cfg))

    def live(self, path: str) -> list[str]:
        """[path], or [] when only a stage outside this config's DAG makes it (predict's metrics)."""
        return _live(self.cfg, [path])

    def extras(self, name: str):
        """The inputs beside the declared data deps: the photo folders' manifests (see manifest.py: Snakemake
        cannot see a photo replaced inside a folder), a measured road's CSV, the code files, and the stage's
        params file (refreshed here, see refresh_params: the composed values it reads, whether params.yaml or the
        preset set them)."""
        from .manifest import manifest_path

        s = STAGES[name]
        fixed = [manifest_path(f) for f in stage_photo_folders(self.cfg, s)] + s.code_files()
        if not s.per_road:
            return fixed + _file_deps(self.cfg, s.name) + [refresh_params(self.cfg, s)]

        def per_road(wildcards):
            profile = _profile_dep(self.cfg, wildcards.road) if s.name == "road" else []
            return fixed + profile + [refresh_params(self.cfg, s, wildcards.road)]

        return per_road

    def threads(self, name: str) -> int:
        return STAGES[name].thread_count(self.cfg)

    def _keys(self, name: str, road: str | None) -> list[str]:
        return stage_keys(STAGES[name], road)

    def stage_overrides(self, name: str):
        """The preset and the overrides that touch this stage's keys: passing only those keeps an
        override of one road's param from changing (and rerunning) every other rule."""

        def pick(road):
            keys = self._keys(name, road)
            return " ".join(shlex.quote(o) for o in self.overrides if o.startswith("preset=") or _touches(o, keys))

        if STAGES[name].per_road:
            return lambda wildcards: pick(wildcards.road)
        return pick(None)

    def targets(self) -> list[str]:
        return [p for s in active_stages(self.cfg).values() for p in _expand((*s.outs, *s.metrics), self.roads, None)]


def _touches(override: str, keys: list[str]) -> bool:
    key = override.split("=", 1)[0].lstrip("+~")
    return any(key == k or key.startswith(k + ".") or k.startswith(key + ".") for k in keys)


def stage_keys(stage: Stage, road: str | None) -> list[str]:
    return [k.replace("{road}", road) if road else k for k in stage.params]


def _job(stage: Stage, road: str | None) -> str:
    """The job's name in log, benchmark and params paths: `ga/gravel`, `damper`."""
    return stage.name + (f"/{road}" if stage.per_road else "")


def drop_benchmark(stage: Stage, road: str | None = None) -> None:
    """Under `dvc repro`: remove Snakemake's benchmark of the run whose outputs DVC is replacing. It no longer
    describes them, and Snakemake takes its mtime as an output's: left older than the new inputs, it would
    make Snakemake rerun what DVC just ran."""
    (repo_root() / paths.BENCHMARK.format(stage=_job(stage, road))).unlink(missing_ok=True)


def refresh_params(cfg, stage: Stage, road: str | None = None, mtime: float | None = None) -> str:
    """Write the config subtree `stage` reads to its params file if it changed; return the file.

    The file stands in for Snakemake's own params tracking: a param edit reaches Snakemake as this
    input's mtime (so only the stages that read the key rerun), and a stage run by `dvc repro`
    refreshes it once it succeeded, dated to its start (`mtime`; cli.py), so Snakemake sees DVC's
    outputs as newer and reruns nothing. Snakemake's `params:` would stay stale in .snakemake/ after a
    DVC run."""
    import json
    import os

    from .io import write_if_changed

    text = json.dumps(cfg.subtree(*stage_keys(stage, road)), indent=1, sort_keys=True) + "\n"
    path = paths.STAGE_PARAMS.format(stage=_job(stage, road))
    out = repo_root() / path
    if write_if_changed(out, text) and mtime is not None:
        os.utime(out, (mtime, mtime))
    return path


def config_stage() -> dict:
    """DVC's first stage: params.yaml (every key) and the conf files composed into results/config.yaml, the params
    file the other stages name their keys in. So `dvc exp show` / `dvc params diff` show the values a stage ran
    with (a preset's, where it overrides params.yaml), and a stage reruns when a value it reads changes, whether
    params.yaml or the preset changed it. Snakemake has no such rule: its stages' params files do this job."""
    from .imports import code_deps

    return {"cmd": f"roadsense config --out {paths.CONFIG}", "deps": code_deps("roadsense.config") + CONF_FILES,
            "params": [{"params.yaml": None}], "outs": [paths.CONFIG]}


def dvc_param_keys(cfg) -> dict[str, list[str]]:
    """Each active stage's keys as dvc.yaml names them in results/config.yaml: its registry keys, where one is a prefix
    of a key another stage names (`roads` and `roads.{road}.weights`), split into the keys under it. DVC reads the
    keys of all stages into one dict with dpath's merge, which appends a list read twice ([0.3, 0.7, 0.3, 0.7] in
    `dvc exp show`); over prefix-free keys each value is read once."""
    tree, roads = cfg.model_dump(mode="json"), list(cfg.roads)
    # over every stage, active or not: a stage's keys must not change when predict.images turns predict on (DVC
    # would take a new key list for changed params and rerun the stage)
    declared = {k.replace("{road}", r) for s in STAGES.values() for k in s.params for r in roads}

    def split(key: str) -> list[str]:
        concrete = [key.replace("{road}", r) for r in roads] if "{road}" in key else [key]
        if not any(d.startswith(c + ".") for c in concrete for d in declared):
            return [key]
        node = tree
        for part in concrete[0].split("."):   # every road has the same keys
            node = node[part]
        return [k for child in node for k in split(f"{key}.{child}")]

    return {n: [k for key in s.params for k in split(key)] for n, s in active_stages(cfg).items()}


def config_yaml(cfg) -> str:
    """The composed config as YAML: what `roadsense config` prints and results/config.yaml holds."""
    import yaml

    return yaml.safe_dump(cfg.model_dump(mode="json"), sort_keys=False)


def write_config(cfg) -> str:
    """The composed config to results/config.yaml (`roadsense config --out`; Snakemake's onsuccess before it records
    the run in dvc.lock), rewritten only when it changed; the path."""
    from .io import write_if_changed

    write_if_changed(repo_root() / paths.CONFIG, config_yaml(cfg))
    return paths.CONFIG


def dvc_yaml(cfg) -> dict:
    """dvc.yaml as a dict: same stages, commands, deps (code and conf included), params and outs."""
    roads = list(cfg.roads)
    stages = {"config": config_stage()}
    keys = dvc_param_keys(cfg)
    for s in active_stages(cfg).values():
        # a measured road's CSV is a dep of that road's item only: foreach over a dict whose items name the
        # profile input (a synthesised road names its generator, already a dep: DVC accepts the repeat)
        by_dict = s.name == "road" and any(_profile_dep(cfg, r) for r in roads)
        item = ("${key}" if by_dict else "${item}") if s.per_road else None
        body = {
            # a 1-thread stage says so; a parallel one takes `stage_threads` from the composed config (a preset
            # may set it, and dvc.yaml sees only params.yaml), as under Snakemake (threads.py); the empty
            # value keeps a ROADSENSE_THREADS exported in the caller's shell from overriding it
            "cmd": f"ROADSENSE_THREADS={'' if s.parallel else 1} " + s.cmd.replace("{road}", item or ""),
            "deps": (_live(cfg, _expand(s.deps, roads, item)) + stage_photo_folders(cfg, s) + _file_deps(cfg, s.name)
                     + s.code_entries()),
            "params": [{paths.CONFIG: _KeyList(k.replace("{road}", item or "") for k in keys[s.name])}],
            "outs": _expand(s.outs, roads, item),
        }
        if s.metrics:
            body["metrics"] = _expand(s.metrics, roads, item)
        foreach = list(roads)
        if by_dict:
            foreach = {r: {"profile": (_profile_dep(cfg, r) or ["src/roadsense/roads"])[0]} for r in roads}
            body["deps"].append("${item.profile}")
        stages[s.name] = {"foreach": foreach, "do": body} if s.per_road else body
    ga_plots = {paths.GA_HISTORY.format(road=r): "best_f" for r in roads}
    return {
        "stages": stages,
        "plots": [
            {"GA convergence (best objective per generation)": {
                "template": "linear", "x": "generation", "y": ga_plots, "x_label": "generation",
                "y_label": "eq. 4.1 objective"}},
            {"CNN training (Fig. 9)": {"template": "linear", "x": "iteration",
                                       "y": {paths.CNN_HISTORY: ["train_acc", "val_acc"]}}},
            {"CNN loss (Fig. 9)": {"template": "linear", "x": "iteration",
                                   "y": {paths.CNN_HISTORY: ["train_loss", "val_loss"]}}},
            {"Autoencoder PSNR": {"template": "linear", "x": "epoch", "y": {paths.AE_HISTORY: "psnr_db"}}},
        ],
    }


HEADER = "# Generated by `roadsense dvc-yaml` from src/roadsense/dag.py: edit the registry, not this file.\n"


class _KeyList(list):
    """A stage's param keys: written on a few lines (flow style), not one line per key."""


def render_dvc_yaml(cfg) -> str:
    import yaml

    class Dumper(yaml.SafeDumper):
        pass

    Dumper.add_representer(_KeyList, lambda d, v: d.represent_sequence("tag:yaml.org,2002:seq", v, flow_style=True))
    return HEADER + yaml.dump(dvc_yaml(cfg), Dumper=Dumper, sort_keys=False, width=120)


def dvc_yaml_current(cfg) -> bool:
    path = repo_root() / "dvc.yaml"
    return path.is_file() and path.read_text() == render_dvc_yaml(cfg)


def write_dvc_yaml(check: bool = False) -> int:
    from . import config
    from .io import write_text

    cfg = config.load()
    if check:
        if not dvc_yaml_current(cfg):
            print("dvc.yaml is not current: run `roadsense dvc-yaml`")
            return 1
        return 0
    write_text(repo_root() / "dvc.yaml", render_dvc_yaml(cfg))
    for entry in _unversioned(cfg):
        print(f"note: {entry} is outside the project: DVC reruns when it changes but cannot version it (dvc push/pull "
              "will not carry it); copy it under data/ and `dvc add` it (README: Your own photos and road profiles)")
    return 0


def _unversioned(cfg) -> list[str]:
    """Photo folders and road CSVs the DAG reads from outside the repo."""
    from .sources import resolve

    inputs = photo_folders(cfg) + [r.measured_file for r in cfg.roads.values() if r.measured_file]
    root = repo_root()
    return [e for e in inputs if not resolve(e).resolve().is_relative_to(root)]
