"""Paper-size GA speed: 4 roads x 200 individuals x 50 generations on 10 s of road at 1 ms.

Prints wall time, integrator steps, ns per step per individual, and checks that the optimum's
RMS values move < 0.5 % when the step is halved. Run: python benchmarks/ga_speed.py [--threads N]
"""

import argparse
import time

import numba
import numpy as np

from roadsense import config
from roadsense.roads import profile
from roadsense.suspension import ga, metrics


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--threads", type=int, default=numba.config.NUMBA_NUM_THREADS)
    args = ap.parse_args()
    numba.set_num_threads(args.threads)
    cfg = config.load(["preset=paper"])
    g = cfg.ga
    objectives = {}
    for name, r in cfg.roads.items():
        dist, elev, _ = profile.build(cfg, name)
        objectives[name] = metrics.Objective(profile.time_signal(dist, elev, r.speed_m_s, cfg.simulation.dt_s), cfg,
                                             r.weights)
    objectives["asphalt"](np.array([0.1]))  # compile / load the kernel outside the timing
    steps = 0
    t0 = time.perf_counter()
    results = {}
    for name, obj in objectives.items():
        res = ga.minimize(obj, tuple(g.current_bounds_a), g.population, g.generations, g.elites, g.crossover_p,
                          g.mutation_p, g.mutation_sigma_a, g.tournament_size, g.seed)
        n_steps = (len(obj.road_half) - 1) // 2
        steps += res.n_evaluations * n_steps
        results[name] = res
    wall = time.perf_counter() - t0
    print(f"threads={args.threads}  roads={len(objectives)}  population={g.population}  generations={g.generations}")
    print(f"wall time (all roads): {wall:.2f} s")
    print(f"integrator steps (individual-steps, elites not re-evaluated): {steps:.3e}")
    print(f"ns per integrator step per individual (wall): {wall / steps * 1e9:.2f}")
    worst = 0.0
    for name, res in results.items():
        r = cfg.road(name)
        dist, elev, _ = profile.build(cfg, name)
        dt = cfg.simulation.dt_s
        fine = config.load(["preset=paper", f"simulation.dt_s={dt / 2}"])
        dist_f, elev_f, _ = profile.build(fine, name)
        coarse = objectives[name].rms([res.best_x])[0]
        ref = metrics.Objective(profile.time_signal(dist_f, elev_f, r.speed_m_s, dt / 2), fine, r.weights).rms([res.best_x])[0]
        dev = np.abs(coarse / ref - 1).max()
        worst = max(worst, dev)
        print(f"  {name:8s} best current {res.best_x:.4f} A  objective {res.best_f:.4f}  "
              f"max RMS change at dt/2: {dev * 100:.3f} %")
    print(f"step convergence: worst RMS change at dt/2 = {worst * 100:.3f} % (bound 0.5 %)")


if __name__ == "__main__":
    main()
