import numpy as np
import pytest

from roadsense import config
from roadsense.roads import profile
from roadsense.suspension import ga, metrics

PAPER = dict(population=200, generations=50, elites=20, crossover_p=0.3, mutation_p=0.1,
             mutation_sigma=0.2, tournament_size=2)


def rastrigin_1d(x):
    return (x - 1.234) ** 2 + 0.05 * (1 - np.cos(12 * (x - 1.234)))


def test_best_objective_never_worsens_and_bounds_hold():
    seen = []

    def f(x):
        seen.append(x.copy())
        return rastrigin_1d(x)

    res = ga.minimize(f, (0.0, 2.0), seed=3, **PAPER)
    assert np.all(np.diff(res.history["best_f"]) <= 0)
    assert len(res.history["best_f"]) == PAPER["generations"] + 1
    allx = np.concatenate(seen)
    assert allx.min() >= 0.0 and allx.max() <= 2.0
    # elites are not re-evaluated: first call is the population, then P - E per generation
    assert [len(s) for s in seen] == [200] + [180] * 50
    assert res.n_evaluations == 200 + 180 * 50


def test_ga_with_elites_keeps_the_best_individual_unchanged():
    res = ga.minimize(rastrigin_1d, (0.0, 2.0), seed=0, **{**PAPER, "generations": 5})
    assert res.best_f == pytest.approx(rastrigin_1d(np.array([res.best_x]))[0])


def test_ga_is_seeded():
    a = ga.minimize(rastrigin_1d, (0.0, 2.0), seed=1, **{**PAPER, "generations": 5})
    b = ga.minimize(rastrigin_1d, (0.0, 2.0), seed=1, **{**PAPER, "generations": 5})
    assert a.best_x == b.best_x and np.array_equal(a.history["mean_f"], b.history["mean_f"])


def test_ga_finds_the_brute_force_optimum_of_the_real_objective_within_0_01_a():
    cfg = config.load(["roads.gravel.length_m=30", "simulation.welch_segment_s=1.0"])  # a short road: one PSD segment
    road = cfg.road("gravel")
    dist, elev, _ = profile.build(cfg, "gravel")
    obj = metrics.Objective(profile.time_signal(dist, elev, road.speed_m_s, cfg.simulation.dt_s), cfg, road.weights)
    grid = np.linspace(0.0, 2.0, 2001)
    best_grid = grid[np.argmin(obj(grid))]
    res = ga.minimize(obj, (0.0, 2.0), seed=cfg.ga.seed, **PAPER)
    assert abs(res.best_x - best_grid) <= 0.01, (res.best_x, best_grid)
