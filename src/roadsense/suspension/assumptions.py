"""The assumption study: Table 4 and the claims of section 4.2 over what the paper leaves unstated.

For every ISO 8608 road, `assumptions.seeds` fresh realisations of its class (seeds seed0, seed0 + 1, ..., each
mixed with the road's name: iso8608.realisation_seed) are
driven under every assumption set — roughness within the class (Gd(n0) at the class's lower bound, geometric
mean or upper bound: geomean / 2, x 1, x 2), eq. 2.2's k x term on/off, the suspension spring, and the passive
reference (Table 3's 1 700 N s/m damper, or the MR damper at 0 A) — at the road's own speed, and the
headline set (params.yaml's) also over `assumptions.speeds_m_s`. Per (set, road, seed) the optimal constant
current comes from a two-level scan (coarse grid, then a fine grid around the best point: the GA's optimum
within 0.01 A, tested), and the claims of section 4.2 are checked per seed with reproduction.claims.

One realisation is synthesised per (road, seed) at the finest spacing any speed needs and resampled to each
speed, and the roughness bounds scale its elevation by sqrt(factor): every set sees the same roads.
"""

from __future__ import annotations

import dataclasses
import itertools
from dataclasses import dataclass

import numpy as np
import pandas as pd
from tqdm import tqdm

from ..roads import iso8608, profile
from . import claims as claims_mod
from . import metrics
from . import quarter_car as qc

ROUGHNESS = {"lower": 0.5, "geomean": 1.0, "upper": 2.0}   # x the class's geometric-mean Gd(n0)


@dataclass(frozen=True)
class AssumptionSet:
    roughness: str
    stiffness_term: bool
    spring_n_per_m: float
    passive: str            # "table3" | "mr_0a"

    @property
    def label(self) -> str:
        return (f"{self.roughness} Gd, k·x {'on' if self.stiffness_term else 'off'}, spring {self.spring_n_per_m:g}, "
                f"passive {'Table 3' if self.passive == 'table3' else 'MR 0 A'}")


def assumption_sets(cfg) -> list[AssumptionSet]:
    """The grid of assumptions.*, with params.yaml's own set added if the grid lacks it."""
    a = cfg.assumptions
    sets = [AssumptionSet(*combo) for combo in
            itertools.product(a.roughness, a.stiffness_term, [float(k) for k in a.spring_n_per_m], a.passive)]
    return sets if headline_set(cfg) in sets else [headline_set(cfg), *sets]


def headline_set(cfg) -> AssumptionSet:
    """params.yaml's own assumptions."""
    return AssumptionSet("geomean", cfg.mr_damper.stiffness_term, float(cfg.car.spring_n_per_m), "table3")


def grid_around(bounds, best: float, step: float, n: int) -> np.ndarray:
    return np.linspace(max(bounds[0], best - step), min(bounds[1], best + step), n)


def scan(objective, bounds: tuple[float, float], coarse: int, fine: int) -> tuple[float, float]:
    """The current minimising objective (batched over currents): a coarse grid, then a fine one around its best."""
    grid = np.linspace(*bounds, coarse)
    fine_grid = grid_around(bounds, float(grid[int(np.argmin(objective(grid)))]), grid[1] - grid[0], fine)
    f = objective(fine_grid)
    j = int(np.argmin(f))
    return float(fine_grid[j]), float(f[j])


class Road:
    """One road realisation at one speed, roughness and spring, for the sets that differ only in the damper
    (k x on/off) or in the reference car (Table 3 damper / MR at 0 A): their RMS come from shared kernel calls."""

    def __init__(self, cfg, road_half, spring_n_per_m: float, weights):
        self.cfg, self.road_half, self.weights = cfg, road_half, weights
        self.car = dataclasses.replace(metrics.car_from(cfg), spring_n_per_m=float(spring_n_per_m))
        self.dt, self.skip = cfg.simulation.dt_s, cfg.simulation.settle_s
        self._traces: dict = {}

    def damper(self, currents, stiffness: bool) -> qc.Damper:
        return metrics.mr_damper_from(self.cfg, currents, stiffness, self.car.spring_n_per_m)

    def reference(self, s: AssumptionSet) -> qc.Damper:
        return (qc.Damper.passive(self.cfg.car.passive_damping_n_s_per_m) if s.passive == "table3"
                else self.damper([0.0], s.stiffness_term))

    def rms(self, dampers: list[qc.Damper]) -> list[np.ndarray]:
        """RMS per damper group, from one kernel call."""
        r = qc.rms(self.road_half, self.dt, self.car, qc.Damper.concat(dampers), self.skip)
        return np.split(r, np.cumsum([len(d) for d in dampers])[:-1])

    def optimise(self, sets: list[AssumptionSet]) -> dict[AssumptionSet, dict]:
        """Per set: the optimal current (coarse + fine scan), its objective and RMS ratios."""
        a, g = self.cfg.assumptions, self.cfg.ga
        grid = np.linspace(*g.current_bounds_a, a.scan_coarse)
        refs = self.rms([self.reference(s) for s in sets])
        coarse = self.rms([self.damper(grid, s.stiffness_term) for s in sets])
        fines = [grid_around(g.current_bounds_a, float(grid[np.argmin(metrics.score(r, ref[0], self.weights, g)["objective"])]),
                              grid[1] - grid[0], a.scan_fine) for r, ref in zip(coarse, refs)]
        fine = self.rms([self.damper(f, s.stiffness_term) for f, s in zip(fines, sets)])
        out = {}
        for s, f, r, ref in zip(sets, fines, fine, refs):
            t = metrics.score(r, ref[0], self.weights, g)
            j = int(np.argmin(t["objective"]))
            out[s] = {"current_a": float(f[j]), "objective": float(t["objective"][j]),
                      **{f"ratio_{m}": float(t[f"ratio_{m}"][j]) for m in metrics.METRICS}}
        return out

    def psds(self, s: AssumptionSet, current: float) -> dict:
        """Semi-active / passive PSDs of body accel and tyre deflection, as the simulate stage computes them."""
        sim = self.cfg.simulation
        out = {}
        for strat, key, damper in (("passive", ("ref", s.passive, s.stiffness_term if s.passive == "mr_0a" else None),
                                    self.reference(s)),
                                   ("semi_active", ("mr", current, s.stiffness_term), self.damper([current], s.stiffness_term))):
            if key not in self._traces:
                tr = qc.trace(self.road_half, sim.dt_s, self.car, damper)
                keep = tr["time_s"] >= sim.settle_s
                self._traces[key] = {m: metrics.psd(tr[col][keep], sim.dt_s, sim.welch_segment_s)
                                     for m, col in (("body_accel", "body_accel_m_s2"), ("tyre_deflection", "tyre_deflection_m"))}
            for m, v in self._traces[key].items():
                out[(strat, m)] = v
        return out


def band_ratio(psds: dict, column: str, band: tuple[float, float]) -> float:
    f, semi = psds[("semi_active", column)]
    return metrics.band_ratio(f, semi, psds[("passive", column)][1], band)


def realisation(cfg, name: str, seed: int, dx: float) -> tuple[np.ndarray, np.ndarray]:
    return profile.synthesise(cfg, name, iso8608.realisation_seed(seed, name), dx)


def _row(s: AssumptionSet, head: AssumptionSet, name: str, seed: int, speed: float, own: bool, res: dict) -> dict:
    return {"roughness": s.roughness, "stiffness_term": s.stiffness_term, "spring_n_per_m": s.spring_n_per_m,
            "passive": s.passive, "headline": s == head, "road": name, "seed": seed, "speed_m_s": speed,
            "own_speed": own, **res}


def run(cfg, progress: bool = True) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(optimal currents, claim quantities per seed) over every assumption set, road and seed; see the module
    docstring."""
    a, dt = cfg.assumptions, cfg.simulation.dt_s
    roads = [n for n, r in cfg.roads.items() if r.source == "iso8608"]
    sets, head = assumption_sets(cfg), headline_set(cfg)
    groups = {}
    for s in sets:   # sets that share the road input (roughness) and the car (spring)
        groups.setdefault((s.roughness, s.spring_n_per_m), []).append(s)
    dx = profile.spacing_m(min([*a.speeds_m_s, *(cfg.road(n).speed_m_s for n in roads)]), dt)
    rows, claim_rows = [], []
    bar = tqdm(total=a.seeds * len(roads), desc="assumptions", unit="road", disable=not progress, mininterval=2.0)
    for seed in range(a.seed0, a.seed0 + a.seeds):
        own: dict[AssumptionSet, list[dict]] = {s: [] for s in sets}
        psds: dict[tuple[AssumptionSet, str], dict] = {}
        for name in roads:
            r = cfg.road(name)
            d, z = realisation(cfg, name, seed, dx)
            for (rough, spring), members in groups.items():
                road = Road(cfg, profile.time_signal(d, z * np.sqrt(ROUGHNESS[rough]), r.speed_m_s, dt), spring, r.weights)
                for s, res in road.optimise(members).items():
                    rows.append(_row(s, head, name, seed, r.speed_m_s, True, res))
                    own[s].append(rows[-1])
                    psds[(s, name)] = road.psds(s, res["current_a"])
            for speed in (v for v in a.speeds_m_s if v != r.speed_m_s):   # the speed sweep, params.yaml's set only
                road = Road(cfg, profile.time_signal(d, z * np.sqrt(ROUGHNESS[head.roughness]), speed, dt),
                            head.spring_n_per_m, r.weights)
                rows.append(_row(head, head, name, seed, speed, False, road.optimise([head])[head]))
            bar.update()
        for s in sets:
            ratio = lambda rd, col, band, s=s: band_ratio(psds[(s, rd)], col, band)  # noqa: E731
            claim_rows += claims_mod.long_rows(
                claims_mod.claims(pd.DataFrame(own[s]), ratio), roughness=s.roughness, stiffness_term=s.stiffness_term,
                spring_n_per_m=s.spring_n_per_m, passive=s.passive, headline=s == head, seed=seed)
    bar.close()
    return pd.DataFrame(rows), pd.DataFrame(claim_rows)


def band(values: pd.Series) -> tuple[float, float, float]:
    """Median and 5-95 % band."""
    return tuple(float(v) for v in np.percentile(values, [50, 5, 95]))


def summary(cfg, optimal: pd.DataFrame) -> pd.DataFrame:
    """Per set and road at the road's own speed: median and 5-95 % band of the optimal current, and whether the
    paper's current lies inside the band."""
    rows = []
    keys = ["roughness", "stiffness_term", "spring_n_per_m", "passive", "headline"]
    for key, g in optimal[optimal["own_speed"]].groupby(keys, sort=False):
        for road, gr in g.groupby("road", sort=False):
            med, lo, hi = band(gr["current_a"])
            paper = cfg.road(road).paper_current_a
            rows.append({**dict(zip(keys, key)), "road": road, "median_a": med, "p5_a": lo, "p95_a": hi,
                         "paper_a": paper, "paper_inside": None if paper is None else bool(lo <= paper <= hi)})
    return pd.DataFrame(rows)


SET_KEYS = ["roughness", "stiffness_term", "spring_n_per_m", "passive", "headline"]


def claim_verdicts(cfg, claim_values: pd.DataFrame) -> pd.DataFrame:
    """Per set and claim: each quantity's mean [interval] over the seeds and the verdict (claims.judge)."""
    rows = []
    for key, g in claim_values.groupby(SET_KEYS, sort=False):
        for r in claims_mod.judge(g, cfg.verdict.confidence).to_dict("records"):
            rows.append({**dict(zip(SET_KEYS, key)), **r})
    return pd.DataFrame(rows)
