"""The assumption study: its scan finds the GA's optimum, its shared kernel calls equal one Objective per
set, the roughness bounds are the class's realisation scaled, and the summary's bands."""

import numpy as np
import pandas as pd
import pytest

from roadsense import config
from roadsense.roads import iso8608, profile
from roadsense.suspension import assumptions as A
from roadsense.suspension import ga, metrics


@pytest.fixture(scope="module")
def cfg():
    return config.load([])


# the full default GA per road (~20 s each): one road in `make test`, the others in the full tier
@pytest.mark.parametrize("road", ["gravel", pytest.param("cement", marks=pytest.mark.full),
                                  pytest.param("pebble", marks=pytest.mark.full)])
def test_scan_finds_the_ga_optimum_within_0_01_a(cfg, road):
    r, g = cfg.road(road), cfg.ga
    d, z, _ = profile.build(cfg, road)
    obj = metrics.Objective(profile.time_signal(d, z, r.speed_m_s, cfg.simulation.dt_s), cfg, r.weights)
    best = ga.minimize(obj, tuple(g.current_bounds_a), g.population, g.generations, g.elites, g.crossover_p,
                       g.mutation_p, g.mutation_sigma_a, g.tournament_size, g.seed)
    a = cfg.assumptions
    current, f = A.scan(obj, tuple(g.current_bounds_a), a.scan_coarse, a.scan_fine)
    assert abs(current - best.best_x) <= 0.01
    assert f <= best.best_f + 1e-3


def test_shared_kernel_calls_equal_one_objective_per_set(cfg):
    r = cfg.road("gravel")
    d, z = A.realisation(cfg, "gravel", 1000, profile.spacing_m(r.speed_m_s, cfg.simulation.dt_s))
    road_half = profile.time_signal(np.arange(len(z)) * (d[1] - d[0]), z, r.speed_m_s, cfg.simulation.dt_s)
    sets = [A.AssumptionSet("geomean", st, 20000.0, p) for st in (True, False) for p in ("table3", "mr_0a")]
    got = A.Road(cfg, road_half, 20000.0, r.weights).optimise(sets)
    for s in sets:
        scfg = cfg.model_copy(update={"mr_damper": cfg.mr_damper.model_copy(update={"stiffness_term": s.stiffness_term})})
        obj = metrics.Objective(road_half, scfg, r.weights)
        if s.passive == "mr_0a":
            obj.passive = obj.rms([0.0])[0]
        current, f = A.scan(obj, tuple(cfg.ga.current_bounds_a), cfg.assumptions.scan_coarse, cfg.assumptions.scan_fine)
        assert got[s]["current_a"] == pytest.approx(current, abs=1e-12)
        assert got[s]["objective"] == pytest.approx(f, rel=1e-12)
    assert len({round(v["current_a"], 4) for v in got.values()}) > 1   # the sets do differ


def test_roughness_bounds_scale_one_realisation(cfg):
    iso = cfg.iso8608
    _, z1 = iso8608.synthesize(50.0, 0.01, 2.56e-4, iso.band_cycles_per_m, 3, iso.n0_cycles_per_m, iso.waviness)
    _, z2 = iso8608.synthesize(50.0, 0.01, 2.56e-4 * A.ROUGHNESS["upper"], iso.band_cycles_per_m, 3,
                               iso.n0_cycles_per_m, iso.waviness)
    np.testing.assert_allclose(z2, z1 * np.sqrt(A.ROUGHNESS["upper"]), rtol=1e-12, atol=1e-15)


def test_summary_bands_and_paper_inside(cfg):
    rows = [{"roughness": "geomean", "stiffness_term": True, "spring_n_per_m": 20000.0, "passive": "table3",
             "headline": True, "road": road, "seed": s, "speed_m_s": 20.0, "own_speed": True, "current_a": c}
            for road, values in {"asphalt": np.linspace(0.0, 0.1, 21), "pebble": np.linspace(0.0, 0.2, 21)}.items()
            for s, c in enumerate(values)]
    rows.append({**rows[0], "own_speed": False, "speed_m_s": 5.0, "current_a": 2.0})   # speed sweep: not in the band
    t = A.summary(cfg, pd.DataFrame(rows)).set_index("road")
    assert t.loc["asphalt", "median_a"] == pytest.approx(0.05)
    assert t.loc["asphalt", "p5_a"] == pytest.approx(0.005) and t.loc["asphalt", "p95_a"] == pytest.approx(0.095)
    assert bool(t.loc["asphalt", "paper_inside"]) is True    # 0.0489 in [0.005, 0.095]
    assert bool(t.loc["pebble", "paper_inside"]) is False    # 0.3094 above 0.19


def test_the_headline_set_is_always_studied(cfg):
    c = cfg.model_copy(update={"car": cfg.car.model_copy(update={"spring_n_per_m": 15000.0})})
    sets = A.assumption_sets(c)
    assert A.headline_set(c) in sets and A.headline_set(c).spring_n_per_m == 15000.0
    assert len(sets) == 1 + 3 * 2 * 2 * 2


def test_the_claim_counts_read_as_english():
    from roadsense.report.assumptions import claim_counts

    def counts(h, f, u):
        return claim_counts({"headline_claims_holds": h, "headline_claims_fails": f, "headline_claims_undecided": u})
    assert counts(5, 2, 1) == "5 claims hold, 2 fail and 1 is undecided"
    assert counts(1, 1, 0) == "1 claim holds, 1 fails and 0 are undecided"
