"""Load params.yaml + a preset + command-line overrides (Hydra), validate once (pydantic).

The one way to get a config: `load(overrides)`. Every error comes back as a one-line
`InputError` naming the key, the value and what is allowed; nothing is written before it.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any, Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from . import repo_root
from .io import InputError, one_line, sha256_of

Positive = Annotated[float, Field(gt=0)]
Probability = Annotated[float, Field(ge=0, le=1)]
Current = Annotated[float, Field(ge=0, le=2)]  # the RD-8041-1 takes 0-2 A
Precision = Literal["auto", "fp32", "bf16"]     # vision.torch_utils.uses_bf16 says what auto resolves to


class Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class CarCfg(Strict):
    body_mass_kg: Positive
    wheel_mass_kg: Positive
    spring_n_per_m: Positive
    tyre_n_per_m: Positive
    passive_damping_n_s_per_m: Positive
    tyre_lift_off: bool             # unilateral tyre (the wheel may leave the road); false: linear tyre


class SimulationCfg(Strict):
    dt_s: Annotated[float, Field(gt=0, le=0.01)]
    settle_s: Annotated[float, Field(ge=0)]
    welch_segment_s: Positive


class MrDamperCfg(Strict):
    sign_smoothing_m: Annotated[float, Field(ge=0, le=1e-3)]
    stiffness_term: bool
    include_f0: bool          # keep eq. 2.2's preload f0 (moves the static equilibrium off the sgn(x) switch)


class DamperTestCfg(Strict):
    currents_a: list[Current] = Field(min_length=1)
    frequencies_hz: list[Positive] = Field(min_length=1)
    amplitude_m: Positive


class Iso8608Cfg(Strict):
    n0_cycles_per_m: Positive
    waviness: Positive
    band_cycles_per_m: tuple[Positive, Positive]
    gd_n0_m3: dict[str, Positive]

    @field_validator("band_cycles_per_m")
    @classmethod
    def _band_increasing(cls, v):
        if v[0] >= v[1]:
            raise ValueError(f"must be [low, high] with low < high, got {list(v)}")
        return v


class RoadCfg(Strict):
    source: Literal["iso8608", "csv", "crg"]
    iso_class: str
    speed_m_s: Positive
    length_m: Positive
    seed: Annotated[int, Field(ge=0)]
    csv: str | None
    repeat: bool           # csv, crg: tile a section shorter than length_m (roads/measured.py: seams cross-faded)
    crg: str | None = None          # source crg: an OpenCRG file (roads/crg.py)
    crg_lateral_m: float = 0.0      # ... the wheel track's lateral offset from its reference line (v, + left)
    weights: tuple[Probability, Probability]
    paper_current_a: Current | None

    @model_validator(mode="after")
    def _check(self):
        if abs(sum(self.weights) - 1.0) > 1e-9:
            raise ValueError(f"weights {list(self.weights)} must sum to 1 (eq. 4.1: w1 + w2 = 1)")
        if self.source == "csv" and not self.csv:
            raise ValueError("source is csv but no csv path is given")
        if self.source == "crg" and not self.crg:
            raise ValueError("source is crg but no crg path is given (crg: path/to/road.crg)")
        return self

    @property
    def measured_file(self) -> str | None:
        """The file a measured road is read from (None for a synthesised one)."""
        return {"csv": self.csv, "crg": self.crg}.get(self.source)


class GaCfg(Strict):
    population: Annotated[int, Field(ge=2)]
    generations: Annotated[int, Field(ge=1)]
    elites: Annotated[int, Field(ge=0)]
    crossover_p: Probability
    mutation_p: Probability
    mutation_sigma_a: Positive
    tournament_size: Annotated[int, Field(ge=1)]
    current_bounds_a: tuple[Current, Current]
    seed: Annotated[int, Field(ge=0)]
    travel_limit_m: Positive
    deflection_sigmas: Positive
    penalty: Annotated[float, Field(ge=0)]

    @model_validator(mode="after")
    def _check(self):
        if self.elites >= self.population:
            raise ValueError(f"elites ({self.elites}) must be < population ({self.population})")
        lo, hi = self.current_bounds_a
        if lo >= hi:
            raise ValueError(f"current_bounds_a [{lo}, {hi}] must have low < high")
        return self


Fraction = Annotated[float, Field(ge=0, le=1)]


class RoadRegionCfg(Strict):
    """data.road_region: the lane ahead in image fractions (vision/crop.py RoadRegion)."""
    top: Fraction
    bottom: Fraction
    top_width: Annotated[float, Field(gt=0, le=1)]
    bottom_width: Annotated[float, Field(gt=0, le=1)]
    center_x: Fraction
    rectify: bool

    @model_validator(mode="after")
    def _check(self):
        if self.top >= self.bottom:
            raise ValueError(f"top ({self.top}) must be above bottom ({self.bottom}): fractions of the height from the top")
        for edge, width in (("top", self.top_width), ("bottom", self.bottom_width)):
            if self.center_x - width / 2 < -1e-9 or self.center_x + width / 2 > 1 + 1e-9:
                raise ValueError(f"the {edge} edge (center_x {self.center_x} +- {edge}_width {width} / 2) leaves the frame")
        return self


class DataCfg(Strict):
    source: str | Annotated[list[str], Field(min_length=1)]
    # center | road | [x0, y0, x1, y1] in image fractions (vision/crop.py)
    crop: str | list[float]
    road_region: RoadRegionCfg
    scene: bool                 # the generator renders forward-view scenes (vision/scene.py), then data.crop
    class_roads: dict[str, str]
    image_size: Annotated[int, Field(ge=32, le=1024)]  # five 2x2 pools need >= 32 px
    originals_per_class: Annotated[int, Field(ge=2)]
    val_fraction: Annotated[float, Field(gt=0, lt=1)]
    test_fraction: Annotated[float, Field(ge=0, lt=1)]   # originals only the closed loop's camera sees
    skip_bad_files: bool
    real_weight: Positive       # a folder's (real) training original drawn this often against a synthetic one
    auto_contrast: bool         # each image mapped to one grey mean and spread before the recogniser (vision/exposure.py)
    min_side_px: Annotated[int, Field(ge=1)]
    max_megapixels: Positive
    seed: Annotated[int, Field(ge=0)]

    @field_validator("source")
    @classmethod
    def _distinct(cls, v):
        entries = [v] if isinstance(v, str) else v
        if len(set(entries)) != len(entries):
            raise ValueError(f"lists an entry twice: {entries}")
        return v

    @field_validator("crop")
    @classmethod
    def _crop(cls, v):
        if isinstance(v, str):
            if v not in ("center", "road"):
                raise ValueError("expected center, road or a box [x0, y0, x1, y1]")
        elif not (len(v) == 4 and all(0 <= x <= 1 for x in v) and v[0] < v[2] and v[1] < v[3]):
            raise ValueError(f"a box is [x0, y0, x1, y1] in fractions 0-1 of the width and height from the top left, "
                             f"x0 < x1 and y0 < y1; got {v}")
        return v


class SemiActiveCfg(Strict):
    laws: list[Literal["sky_onoff", "skyhook", "groundhook", "hybrid", "add"]] = Field(min_length=1)
    current_gains_a: list[Current] = Field(min_length=1)      # on-current sweep of the on-off laws
    damping_gains_n_s_per_m: list[Positive] = Field(min_length=1)  # gain sweep of the continuous laws
    hybrid_mix: Probability
    constant_grid: Annotated[int, Field(ge=2)]


class AssumptionsCfg(Strict):
    seeds: Annotated[int, Field(ge=1)]
    seed0: Annotated[int, Field(ge=0)]
    speeds_m_s: list[Positive] = Field(min_length=1)
    roughness: list[Literal["lower", "geomean", "upper"]] = Field(min_length=1)
    stiffness_term: list[bool] = Field(min_length=1)
    spring_n_per_m: list[Positive] = Field(min_length=1)
    passive: list[Literal["table3", "mr_0a"]] = Field(min_length=1)
    scan_coarse: Annotated[int, Field(ge=3)]
    scan_fine: Annotated[int, Field(ge=3)]


class VerdictCfg(Strict):
    realisations: Annotated[int, Field(ge=2)]       # fresh road realisations per road: the intervals' samples
    tune_realisations: Annotated[int, Field(ge=1)]  # other realisations the gains and currents are tuned on
    seed0: Annotated[int, Field(ge=0)]
    response_times_s: list[Annotated[float, Field(ge=0)]] = Field(min_length=1)
    references: list[Literal["table3", "mr_0a", "k0_out"]] = Field(min_length=1)
    stiffness_term: list[bool] = Field(min_length=1)
    travel_limits_m: list[Positive] = Field(min_length=1)
    refine_rounds: Annotated[int, Field(ge=0)]
    confidence: Annotated[float, Field(gt=0.5, lt=1)]
    route_realisations: Annotated[int, Field(ge=2)]
    real_photo_accuracy: Probability                # frame accuracy of the route's "real photos" row without predict


class PredictCfg(Strict):
    images: str | None            # a photo folder (flat or <class>/ folders): the DAG's predict stage runs on it
    adapt: Literal["none", "bn", "tent", "stats"]  # label-free adaptation (vision/adapt.py; stats: vision/head.py)
    adapt_min_images: Annotated[int, Field(ge=1)]  # fewer photos: too few for their statistics, refused
    adapt_max_share: Annotated[float, Field(gt=0, le=1)]  # one road predicted for more than this share: refused
    tent_epochs: Annotated[int, Field(ge=1)]
    tent_lr: Positive
    seed: Annotated[int, Field(ge=0)]           # TENT's batch order, the head's cross-validation folds
    labelled: str | None          # <class>/ folders of the same camera: a head fitted on them reads images out
    head_c: list[Positive] = Field(min_length=1)  # the heads' inverse L2 strengths (cross-validated; stats: on val)
    head_folds: Annotated[int, Field(ge=2)]     # its folds (fewer where a road has fewer photos)
    head_views: list[Literal["identity", "hflip", "vflip", "rot90", "rot270"]] = Field(min_length=1)

    @model_validator(mode="after")
    def _check(self):
        if self.labelled is not None and self.adapt != "none":
            raise ValueError(f"adapt is {self.adapt} and labelled is set: they are alternatives (a head is fitted on "
                             "the trained CNN's statistics); set adapt: none or labelled: null")
        return self


class CameraCfg(Strict):
    corruptions: list[Literal["dark", "fog", "motion_blur", "dirt", "overexposure", "blackout"]] = Field(min_length=1)
    severities: list[Annotated[int, Field(ge=1, le=5)]] = Field(min_length=1)
    gate_margin: Annotated[float, Field(ge=0)]   # the quality gate's range: clean photos' 0.5-99.5 % +- this x it
    gate_stats: list[Literal["brightness", "contrast", "sharpness", "anisotropy"]] = Field(min_length=1)
    feature_gate_quantile: Annotated[float, Field(gt=0, le=1)] | None   # the feature gate's threshold; null: off
    mapped_view: bool   # each frame also read auto-contrast mapped: the fused filter's second camera view
    seed: Annotated[int, Field(ge=0)]


class FusionFitCfg(Strict):
    """The fused filter's weighting, chosen on validation routes (fusion/route.py fit): every combination."""
    routes: Annotated[int, Field(ge=1, le=1000)]                      # validation route realisations
    response_evidence: Annotated[list[Annotated[float, Field(gt=0, le=1)]], Field(min_length=1)]
    trust_scale: Annotated[list[Annotated[float, Field(gt=0, le=1)] | None], Field(min_length=1)]  # null: no check
    agreement_s: Annotated[list[Positive], Field(min_length=1)]       # the camera's agreement, averaged over
    clean_tolerance: Positive     # the margins' units: fused - camera, camera clean
    failing_tolerance: Positive   # fused - the better branch, camera failing


class FusionCfg(Strict):
    route_realisations: Annotated[int, Field(ge=2, le=1000)]   # reported realisations 0.. (validation: from 1000)
    failure_start: Annotated[float, Field(ge=0, lt=1)]     # the camera fails from this share of the route ...
    failure_share: Annotated[float, Field(gt=0, le=1)]     # ... for this share of it
    change_rate_per_s: Positive                            # the filter's road-change prior
    camera_fail_rate_per_s: Annotated[float, Field(ge=0)]  # each branch fails (both 0: no failure states,
    response_fail_rate_per_s: Annotated[float, Field(ge=0)]  # the plain product)
    recover_rate_per_s: Positive                           # a failed branch comes back
    camera_evidence: Annotated[float, Field(gt=0, le=1)]   # share of a photo's evidence counted (over its frames)
    fit: FusionFitCfg
    response_window_s: Positive                            # the response recogniser's window on the route
    seed0: Annotated[int, Field(ge=0)]
    seed: Annotated[int, Field(ge=0)]

    @model_validator(mode="after")
    def _check(self):
        if self.failure_start + self.failure_share > 1 + 1e-9:
            raise ValueError(f"failure_start + failure_share = {self.failure_start + self.failure_share:g} must be <= 1 "
                             "(the failing stretch ends with the route at the latest)")
        return self


class SplitCounts(Strict):
    train: Annotated[int, Field(ge=1)]
    val: Annotated[int, Field(ge=1)]
    test: Annotated[int, Field(ge=1)]


class SensorCfg(Strict):
    body_accel: Annotated[float, Field(ge=0)]    # m/s^2
    wheel_accel: Annotated[float, Field(ge=0)]   # m/s^2
    deflection: Annotated[float, Field(ge=0)]    # m


class ResponseCfg(Strict):
    roads: list[str] | None                          # the classes (null: every configured road)
    speeds_m_s: list[Positive] = Field(min_length=1)          # trained on (and tested at)
    test_speeds_m_s: list[Positive]                           # tested at only
    realisations: SplitCounts                                  # drives per road, split and speed
    roughness: Literal["geomean", "class"]
    drive_s: Positive
    sample_rate_hz: Annotated[float, Field(ge=20, le=1000)]
    current_switch_s: Positive
    noise: SensorCfg
    bias: SensorCfg
    speed_noise: Annotated[float, Field(ge=0, lt=0.5)]
    signals: list[Literal["body_accel", "wheel_accel", "deflection"]] = Field(min_length=1)
    window_s: Positive
    window_grid_s: list[Positive] = Field(min_length=1)
    model: Literal["linear", "cnn"]
    l2: Annotated[float, Field(ge=0)]
    cnn_epochs: Annotated[int, Field(ge=1)]
    cnn_batch_size: Annotated[int, Field(ge=1)]
    cnn_lr: Positive
    seed0: Annotated[int, Field(ge=0)]
    seed: Annotated[int, Field(ge=0)]

    @model_validator(mode="after")
    def _check(self):
        longest = max(self.window_s, *self.window_grid_s)
        if self.drive_s < longest + 1.0:  # features.WARMUP_S of filter start-up, then one window
            raise ValueError(f"drive_s = {self.drive_s:g} must be at least the longest window ({longest:g} s) + 1 s")
        both = sorted(set(self.speeds_m_s) & set(self.test_speeds_m_s))
        if both:   # the report calls test_speeds_m_s 'never trained on'
            raise ValueError(f"test_speeds_m_s {both} are also in speeds_m_s: test speeds must be speeds never "
                             f"trained on")
        return self


class AugmentCfg(Strict):
    train_per_class: Annotated[int, Field(ge=1)]
    val_per_class: Annotated[int, Field(ge=1)]
    rotation_deg: Annotated[float, Field(ge=0, le=180)]
    crop_angle_deg: Annotated[float, Field(ge=0, le=45)]
    shift_px: Annotated[float, Field(ge=0)]
    brightness: Annotated[float, Field(ge=0, lt=1)]
    hflip_p: Probability
    vflip_p: Probability
    mode: Literal["all", "one"]   # every Table 2 op on each variant, or one op per variant (Fig. 7)
    camera_p: Probability  # training-only camera realism (augment.CameraRanges), not in the paper
    camera_min_scale: Annotated[float, Field(gt=0, le=1)]
    camera_blur_px: Annotated[float, Field(ge=0, le=10)]
    camera_colour: Annotated[float, Field(ge=0, lt=1)]
    camera_noise: Annotated[float, Field(ge=0, le=0.5)]
    camera_jpeg_quality: tuple[Annotated[int, Field(ge=1, le=100)], Annotated[int, Field(ge=1, le=100)]]
    shard_size: Annotated[int, Field(ge=1)]
    seed: Annotated[int, Field(ge=0)]

    @model_validator(mode="after")
    def _check(self):
        lo, hi = self.camera_jpeg_quality
        if lo > hi:
            raise ValueError(f"camera_jpeg_quality [{lo}, {hi}] must have low <= high")
        return self


class AutoencoderCfg(Strict):
    hidden: Annotated[int, Field(ge=1)]
    init: Literal["pca_staircase", "glorot"]
    init_samples: Annotated[int, Field(ge=2)]
    weight_decay: Annotated[float, Field(ge=0)]
    epochs: Annotated[int, Field(ge=1)]
    batch_size: Annotated[int, Field(ge=1)]
    lr: Positive
    seed: Annotated[int, Field(ge=0)]
    precision: Precision


class ClassifierCfg(Strict):
    input: Literal["decoded", "raw"]
    init: str | None            # a folder of trained models to start from (vision/pretrained.py); None: scratch
    width: Annotated[float, Field(gt=0, le=4)]
    fc_width: Annotated[int, Field(ge=1)]
    dropout: Annotated[float, Field(ge=0, lt=1)]
    epochs: Annotated[int, Field(ge=1)]
    batch_size: Annotated[int, Field(ge=1)]
    lr: Positive
    val_every: Annotated[int, Field(ge=1)]
    seed: Annotated[int, Field(ge=0)]
    device: Literal["auto", "cpu", "cuda"]
    precision: Precision


class SegmentCfg(Strict):
    road: str
    length_m: Positive


class ControlCfg(Strict):
    route: list[SegmentCfg] = Field(min_length=1)
    frame_rate_hz: Positive
    preview_m: Annotated[float, Field(ge=0)]
    vote_frames: Annotated[int, Field(ge=1)]
    actuator: Literal["delay", "lag"]               # how a commanded current reaches the damper (actuator.py)
    response_time_s: Annotated[float, Field(ge=0)]  # ... its delay or lag time constant
    photo_every_m: Positive          # the camera shows one test photo per this much road ...
    frame_shift_px: Annotated[float, Field(ge=0)]  # ... shifted this far across it (at 228 px) as the car moves
    vote_grid: list[Annotated[int, Field(ge=1)]] = Field(min_length=1)       # vote length x delay table
    delay_grid_s: list[Annotated[float, Field(ge=0)]] = Field(min_length=1)
    fixed_grid: Annotated[int, Field(ge=2)]
    seed: Annotated[int, Field(ge=0)]


class Config(Strict):
    preset: str
    stage_threads: Annotated[int, Field(ge=1)]   # threads of each parallel stage (torch, the assumption study)
    car: CarCfg
    simulation: SimulationCfg
    mr_damper: MrDamperCfg
    damper_test: DamperTestCfg
    iso8608: Iso8608Cfg
    roads: dict[str, RoadCfg] = Field(min_length=1)
    ga: GaCfg
    data: DataCfg
    augment: AugmentCfg
    autoencoder: AutoencoderCfg
    classifier: ClassifierCfg
    control: ControlCfg
    semi_active: SemiActiveCfg
    assumptions: AssumptionsCfg
    verdict: VerdictCfg
    predict: PredictCfg
    response: ResponseCfg
    camera: CameraCfg
    fusion: FusionCfg

    @model_validator(mode="after")
    def _classes_known(self):
        for j, seg in enumerate(self.control.route):
            if seg.road not in self.roads:
                raise ValueError(f"control.route.{j}.road '{seg.road}' is not a configured road {sorted(self.roads)}")
        need_s = self.simulation.settle_s + self.simulation.welch_segment_s   # the transient skipped + one PSD segment
        for name, road in self.roads.items():
            if road.source == "iso8608" and road.iso_class not in self.iso8608.gd_n0_m3:
                raise ValueError(f"roads.{name}.iso_class '{road.iso_class}' is not in iso8608.gd_n0_m3 "
                                 f"{sorted(self.iso8608.gd_n0_m3)}")
            if road.length_m < road.speed_m_s * need_s:  # else `road` passes and `ga` fails on a road with no time left
                raise ValueError(f"roads.{name}.length_m = {road.length_m:g} m is {road.length_m / road.speed_m_s:.2f} s "
                                 f"at {road.speed_m_s:g} m/s; the simulation needs at least {road.speed_m_s * need_s:g} m "
                                 f"(simulation.settle_s + welch_segment_s = {need_s:g} s)")
        r = self.response
        ratio = 1.0 / (self.simulation.dt_s * r.sample_rate_hz)
        if abs(ratio - round(ratio)) > 1e-6:
            raise ValueError(f"response.sample_rate_hz = {r.sample_rate_hz:g} must divide the simulation's rate "
                             f"(1 / simulation.dt_s = {1 / self.simulation.dt_s:g} Hz)")
        if r.drive_s < self.fusion.response_window_s + 1.0:
            raise ValueError(f"fusion.response_window_s = {self.fusion.response_window_s:g} must be at most "
                             f"response.drive_s - 1 s = {r.drive_s - 1.0:g} s (the recogniser trains on those windows)")
        for name in r.roads or []:
            if name not in self.roads:
                raise ValueError(f"response.roads: '{name}' is not a configured road {sorted(self.roads)}")
        for name in r.roads or list(self.roads):
            if self.roads[name].iso_class not in self.iso8608.gd_n0_m3:
                raise ValueError(f"response: road '{name}' has iso_class '{self.roads[name].iso_class}', not in "
                                 f"iso8608.gd_n0_m3 {sorted(self.iso8608.gd_n0_m3)} (its drives are ISO 8608 "
                                 f"realisations of its class)")
        from .sources import check, resolve

        check(self.data.source, self.data.class_roads, list(self.roads), sorted({s.road for s in self.control.route}))
        if self.predict.images is not None and not resolve(self.predict.images).is_dir():
            raise ValueError(f"predict.images: '{self.predict.images}' is not a folder of photos")
        return self

    def road(self, name: str) -> RoadCfg:
        if name not in self.roads:
            raise InputError(f"road '{name}' is not configured; roads in params.yaml: {', '.join(self.roads)}")
        return self.roads[name]

    def subtree(self, *keys: str) -> dict[str, Any]:
        """Plain-dict params for dotted keys (e.g. 'ga', 'roads.asphalt'): what a stage uses and logs."""
        data = self.model_dump(mode="json")
        out = {}
        for key in keys:
            node = data
            for part in key.split("."):
                node = node[part]
            out[key] = node
        return out

    def params_hash(self) -> str:
        return sha256_of(self.model_dump(mode="json"))[:12]


def params_path() -> Path:
    return repo_root() / "params.yaml"


def load(overrides: list[str] | tuple[str, ...] = (), params_file: str | Path | None = None) -> Config:
    """Compose params.yaml + conf/preset/<preset>.yaml + overrides and validate.

    The preset comes from a `preset=<name>` override, else from params.yaml's `preset` key.
    """
    from hydra import compose, initialize_config_dir
    from hydra.core.config_store import ConfigStore
    from hydra.errors import HydraException
    from omegaconf import OmegaConf
    from omegaconf.errors import OmegaConfBaseException

    path = Path(params_file) if params_file else params_path()
    base = _read_params(path)
    overrides = list(overrides)
    preset = next((o.split("=", 1)[1] for o in overrides if o.startswith("preset=")), base.pop("preset", "default"))
    base.pop("preset", None)
    overrides = [o for o in overrides if not o.startswith("preset=")]
    conf_dir = repo_root() / "conf"
    if not (conf_dir / "preset" / f"{preset}.yaml").is_file():
        known = sorted(p.stem for p in (conf_dir / "preset").glob("*.yaml"))
        raise InputError(f"{path.name}: preset = '{preset}': no conf/preset/{preset}.yaml; known presets: {', '.join(known)}")
    ConfigStore.instance().store(name="roadsense_base", node=OmegaConf.create(base))
    try:
        with initialize_config_dir(str(conf_dir), version_base=None):
            composed = compose("roadsense", overrides=[f"preset={preset}", *overrides])
    except (HydraException, OmegaConfBaseException) as exc:
        raise InputError(f"override rejected: {one_line(exc)}") from None
    data = OmegaConf.to_container(composed, resolve=True)
    data["preset"] = preset
    return validate(data, source=path.name, overridden={o.lstrip("+~").split("=", 1)[0] for o in overrides})


def _leaves(d, prefix: str = "") -> dict[str, Any]:
    if not isinstance(d, dict):
        return {prefix.rstrip("."): d}
    out = {}
    for k, v in d.items():
        out.update(_leaves(v, f"{prefix}{k}."))
    return out


def check_not_shadowed(preset: str) -> None:
    """A params.yaml edit since the last commit (`dvc exp run -S key=value` makes one) to a key that the
    active preset sets would be silently overridden by the preset, while `dvc exp show` lists the edited
    value: refuse it in one line instead."""
    import subprocess

    preset_file = repo_root() / "conf" / "preset" / f"{preset}.yaml"
    set_by_preset = _leaves(yaml.safe_load(preset_file.read_text()) or {}) if preset_file.is_file() else {}
    if not set_by_preset:
        return
    head = subprocess.run(["git", "show", "HEAD:params.yaml"], cwd=repo_root(), capture_output=True, text=True)
    if head.returncode != 0:
        return  # not a git checkout, or params.yaml not committed: nothing to compare with
    before, now = _leaves(yaml.safe_load(head.stdout) or {}), _leaves(_read_params(params_path()))
    for key in sorted(k for k in now if now[k] != before.get(k)):
        hit = next((p for p in set_by_preset if key == p or key.startswith(p + ".") or p.startswith(key + ".")), None)
        if hit:
            raise InputError(f"params.yaml: {key} = {now[key]!r} has no effect: the active preset '{preset}' sets "
                             f"{hit} (conf/preset/{preset}.yaml), and a preset wins over params.yaml; set it "
                             f"there, or use a key the preset leaves alone")


def validate(data: dict, source: str = "params.yaml", overridden: set[str] = frozenset()) -> Config:
    """The Config of `data` (read from `source`); a key in `overridden` is blamed on the override, not the file."""
    try:
        return Config.model_validate(data)
    except ValidationError as exc:
        key = ".".join(str(p) for p in exc.errors()[0]["loc"])
        given = any(key == o or key.startswith(o + ".") or o.startswith(key + ".") for o in overridden)
        raise InputError(_one_line(exc, "override" if given else source)) from None


def _read_params(path: Path) -> dict:
    if not path.is_file():
        raise InputError(f"{path}: params file not found")
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise InputError(f"{path}: not valid YAML ({one_line(exc)})") from None
    if not isinstance(data, dict):
        raise InputError(f"{path}: expected a mapping of sections at the top level")
    return data


def _one_line(exc: ValidationError, source: str) -> str:
    err = exc.errors()[0]
    key = ".".join(str(p) for p in err["loc"])
    msg = err["msg"].removeprefix("Value error, ")
    if err["type"] == "extra_forbidden":
        return f"{source}: unknown key '{key}' (not a roadsense param; check the spelling)"
    if err["type"] == "missing":
        return f"{source}: missing key '{key}'"
    if not key:  # a check across sections names its keys itself
        return f"{source}: {msg}"
    value = err.get("input")
    shown = "" if isinstance(value, dict) else f" = {value!r}"
    return f"{source}: {key}{shown}: {msg}"


SCHEMA_PATH = "workflow/schemas/config.schema.yaml"
SCHEMA_HEADER = "# Generated by `roadsense config-schema` from src/roadsense/config.py: edit the model, not this file.\n"


def snakemake_schema() -> dict:
    """JSON schema of Snakemake's `config` (params.yaml plus --config preset/overrides), from the same model
    that validates the composed config; the Snakefile checks it with snakemake.utils.validate."""
    schema = {"$schema": "https://json-schema.org/draft/2020-12/schema",
              "description": "roadsense params.yaml (src/roadsense/config.py: Config)", **Config.model_json_schema()}
    schema["properties"]["overrides"] = {"type": "array", "items": {"type": "string"},
                                         "description": "Hydra overrides, e.g. ga.population=50 (--config only)"}
    return schema


def render_schema() -> str:
    return SCHEMA_HEADER + yaml.safe_dump(snakemake_schema(), sort_keys=False, width=120)


def write_schema(check: bool = False) -> int:
    from .io import write_text

    path = repo_root() / SCHEMA_PATH
    if check:
        if not (path.is_file() and path.read_text() == render_schema()):
            print(f"{SCHEMA_PATH} is not current: run `roadsense config-schema`")
            return 1
        return 0
    write_text(path, render_schema())
    return 0
