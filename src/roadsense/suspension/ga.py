"""A short vectorised real-coded GA with the paper's operators (section 4.2).

Why not a library: the paper's scheme is 20 elites copied unchanged (no crossover, no mutation),
crossover and mutation applied with fixed probabilities to the rest, one bounded real gene, and the
whole population evaluated in one batched call. That is ~40 lines of numpy; pymoo/DEAP/pygad would
need adapters to express "elites skip variation" and batch evaluation, and hide what runs.

Generation g: keep the `elites` best (with their cached fitness); fill the other P - E slots by
tournament selection, then arithmetic crossover of consecutive pairs with probability
`crossover_p`, then Gaussian mutation of each child with probability `mutation_p`, clipped to bounds.
The best objective therefore never worsens.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np


@dataclass(frozen=True)
class GaResult:
    best_x: float
    best_f: float
    history: dict[str, np.ndarray]  # per generation (0 = initial population): best_f, mean_f, best_x
    n_evaluations: int


def minimize(objective: Callable[[np.ndarray], np.ndarray], bounds: tuple[float, float], population: int,
             generations: int, elites: int, crossover_p: float, mutation_p: float, mutation_sigma: float,
             tournament_size: int, seed: int, progress: Callable[[int], None] | None = None) -> GaResult:
    """Minimise a batched objective f(x: (n,)) -> (n,) over x in bounds."""
    lo, hi = bounds
    rng = np.random.default_rng(seed)
    pop = rng.uniform(lo, hi, population)
    fit = np.asarray(objective(pop), dtype=float)
    n_eval = population
    hist = {"best_f": [], "mean_f": [], "best_x": []}

    def record():
        b = int(np.argmin(fit))
        hist["best_f"].append(fit[b])
        hist["mean_f"].append(fit.mean())
        hist["best_x"].append(pop[b])

    record()
    n_children = population - elites
    for gen in range(1, generations + 1):
        order = np.argsort(fit, kind="stable")
        keep = order[:elites]
        # tournament: the fittest of `tournament_size` random picks
        picks = rng.integers(0, population, (n_children, tournament_size))
        parents = picks[np.arange(n_children), np.argmin(fit[picks], axis=1)]
        children = pop[parents].copy()
        # arithmetic crossover on consecutive pairs
        n_pairs = n_children // 2
        a, b = children[0:2 * n_pairs:2], children[1:2 * n_pairs:2]
        cross = rng.random(n_pairs) < crossover_p
        mix = rng.random(n_pairs)
        new_a = np.where(cross, mix * a + (1 - mix) * b, a)
        new_b = np.where(cross, (1 - mix) * a + mix * b, b)
        children[0:2 * n_pairs:2], children[1:2 * n_pairs:2] = new_a, new_b
        # Gaussian mutation
        mutate = rng.random(n_children) < mutation_p
        children = np.where(mutate, children + rng.normal(0.0, mutation_sigma, n_children), children)
        children = np.clip(children, lo, hi)
        child_fit = np.asarray(objective(children), dtype=float)
        n_eval += n_children
        pop = np.concatenate([pop[keep], children])
        fit = np.concatenate([fit[keep], child_fit])
        record()
        if progress:
            progress(gen)
    b = int(np.argmin(fit))
    return GaResult(float(pop[b]), float(fit[b]), {k: np.asarray(v) for k, v in hist.items()}, n_eval)
