import re

import pytest

from roadsense import config
from roadsense.io import InputError


def test_default_and_presets_compose():
    default = config.load()
    tiny = config.load(["preset=tiny"])
    assert default.preset == "default" and tiny.preset == "tiny"
    assert tiny.ga.population < default.ga.population
    assert tiny.car == default.car  # presets change only the keys they name
    assert config.load(["preset=tiny", "ga.population=30"]).ga.population == 30  # overrides win


@pytest.mark.parametrize("override, expect", [
    ("ga.elites=200", "elites (200) must be < population (200)"),
    ("ga.current_bounds_a=[0,3]", "ga.current_bounds_a.1 = 3"),
    ("ga.current_bounds_a=[1.5,0.5]", "low < high"),
    ("ga.crossover_p=1.5", "ga.crossover_p = 1.5"),
    ("ga.mutation_p=-0.1", "ga.mutation_p = -0.1"),
    ("car.body_mass_kg=0", "car.body_mass_kg = 0"),
    ("car.tyre_n_per_m=-5", "car.tyre_n_per_m"),
    ("roads.asphalt.speed_m_s=0", "roads.asphalt.speed_m_s = 0"),
    ("simulation.dt_s=0", "simulation.dt_s = 0"),
    ("ga.population=abc", "ga.population = 'abc'"),
    ("roads.asphalt.weights=[0.5,0.6]", "must sum to 1"),
    ("roads.asphalt.iso_class=Z", "iso_class 'Z'"),
    ("ga.popsize=3", "Could not override 'ga.popsize'"),
    ("+ga.popsize=3", "unknown key 'ga.popsize'"),
    ("preset=huge", "no conf/preset/huge.yaml"),
    ("control.route=[{road:tarmac,length_m:10}]", "control.route.0.road 'tarmac' is not a configured road"),
    ("control.route=[]", "control.route"),
    ("control.vote_frames=0", "control.vote_frames = 0"),
    ("autoencoder.init=random", "autoencoder.init = 'random'"),
    ("autoencoder.precision=fp16", "autoencoder.precision = 'fp16': Input should be 'auto', 'fp32' or 'bf16'"),
    ("classifier.precision=half", "classifier.precision = 'half'"),
    ("augment.camera_p=1.5", "augment.camera_p = 1.5"),
    ("augment.camera_jpeg_quality=[90,30]", "low <= high"),
    ("data.crop=road_ahead", "data.crop = 'road_ahead': expected center, road or a box [x0, y0, x1, y1]"),
    ("data.crop=[0.5,0,0.2,1]", "data.crop = [0.5, 0, 0.2, 1]: a box is [x0, y0, x1, y1]"),
    ("data.road_region.top=0.95", "data.road_region: top (0.95) must be above bottom (0.92)"),
    ("data.road_region.center_x=0.9", "the bottom edge (center_x 0.9 +- bottom_width 0.6 / 2) leaves the frame"),
    ("roads.gravel.length_m=10", "roads.gravel.length_m = 10 m is 0.67 s at 15 m/s; the simulation needs at least 75 m"),
])
def test_bad_values_are_one_line_errors_naming_key_and_value(override, expect):
    with pytest.raises(InputError) as err:
        config.load([override])
    msg = str(err.value)
    assert expect in msg and "\n" not in msg


def test_unknown_key_in_params_file(tmp_path):
    text = re.sub(r"^(ga:.*\n)", r"\1  popsize: 3\n", config.params_path().read_text(), flags=re.M)
    p = tmp_path / "params.yaml"
    p.write_text(text)
    with pytest.raises(InputError, match=r"params.yaml: unknown key 'ga.popsize'"):
        config.load(params_file=p)


def test_subtree_is_plain_dicts():
    cfg = config.load()
    sub = cfg.subtree("ga", "roads.asphalt.weights")
    assert sub["ga"]["population"] == 200 and sub["roads.asphalt.weights"] == [0.7, 0.3]
    assert cfg.params_hash() == config.load().params_hash() != config.load(["ga.seed=1"]).params_hash()


def test_a_class_folder_maps_to_a_road_exactly_first_then_regardless_of_case():
    from roadsense.sources import road_of

    roads = ["asphalt", "cement", "gravel", "pebble"]
    assert road_of("gravel", {"Gravel": "pebble"}, roads) == "gravel"        # an exact road beats a folded key
    assert road_of("Gravel", {"Gravel": "pebble"}, roads) == "pebble"        # the exact key first
    assert road_of("GRAVEL", {}, roads) == "gravel"
    assert road_of("Concrete", {"concrete": "cement"}, roads) == "cement"
    assert road_of("snow", {"concrete": "cement"}, roads) == "snow"          # no road: as it is


def test_a_bad_override_is_blamed_on_the_override_not_the_params_file(tmp_path):
    with pytest.raises(InputError, match=r"^override: roads.gravel.weights"):
        config.load(["roads.gravel.weights=[0.4,-1]"])
    broken = tmp_path / "params.yaml"
    broken.write_text(re.sub(r"^(  elites:).*$", r"\1 -3", config.params_path().read_text(), count=1, flags=re.M))
    with pytest.raises(InputError, match=r"^params.yaml: "):
        config.load(["ga.population=100"], params_file=broken)
