"""Does semi-active control pay, and under which assumptions? The paper's question, answered with intervals.

An assumption set fixes what the paper leaves open and what decides the answer: the actuator's response time
(control.actuator's model), the reference car of eq. 4.1's ratios (Table 3's passive car; the MR damper at 0 A;
or Table 3's passive car against an MR car whose spring gives up k(0 A) = 5 100 N/m), eq. 2.2's k x term, and
the GA's travel limit. For each set and ISO 8608 road:

1. Tuning, on `tune_realisations` realisations of the road: every law of semi_active.py (and `constant`, the
   Table 4 strategy) gets its gain by a bracketed sweep (`bracket`): the configured grid, extended past an
   edge until the best gain is interior or at a physical bound, then refined around it. Two tunings: one gain
   for every road (the best mean objective over the roads: a car tuned once) and a road-scheduled gain (the
   best on that road: the paper's idea, Table 4, applied to each law). `constant` scheduled is Table 4.
2. Judging, on `realisations` other realisations (per-road seeds: no two roads' inputs are alike): each
   tuned strategy's objective (eq. 4.1 against the set's reference plus the travel penalty, so the
   reference scores 1) per realisation, a paired ratio, and its mean with a t-interval. A verdict is
   "beats" when the interval lies below 1, "worse" above 1, else "no difference".
The best semi-active law of a set and road is picked on the tuning realisations, then judged on the others.

Pure functions of the config; stages/verdict.py writes the files.
"""

from __future__ import annotations

import dataclasses
import itertools
from dataclasses import dataclass

import numpy as np
import pandas as pd

from ..io import InputError
from ..roads import iso8608, profile
from . import actuator as act
from .assumptions import grid_around
from . import metrics, mr_damper
from .intervals import call, interval
from . import quarter_car as qc
from . import semi_active as sa

STRATEGIES = ("constant", *sa.LAWS[1:])   # `constant` first: scheduled = Table 4, one gain = the best fixed current
DAMPING_CAP = 1.0e6   # N s/m: F = c vb asks for more than 2 A gives at any vb above ~5 mm/s (law saturated)
REFERENCES = {"table3": "Table 3 passive", "mr_0a": "MR at 0 A", "k0_out": "Table 3 passive, k(0 A) out of the spring"}


@dataclass(frozen=True)
class VerdictSet:
    response_time_s: float
    reference: str          # table3 | mr_0a | k0_out
    stiffness_term: bool
    travel_limit_m: float

    @property
    def setup(self) -> tuple[float, bool, bool]:
        """What the semi-active simulation depends on: (response time, k x on, spring gives up k(0 A))."""
        return self.response_time_s, self.stiffness_term, self.reference == "k0_out"

    @property
    def label(self) -> str:
        return (f"{self.response_time_s * 1e3:g} ms, {REFERENCES[self.reference]}, k·x "
                f"{'on' if self.stiffness_term else 'off'}, travel {self.travel_limit_m * 1e3:g} mm")

    def row(self) -> dict:
        return dataclasses.asdict(self)


KEYS = [f.name for f in dataclasses.fields(VerdictSet)]


def headline_set(cfg) -> VerdictSet:
    """params.yaml's own assumptions."""
    return VerdictSet(float(cfg.control.response_time_s), "table3", cfg.mr_damper.stiffness_term,
                      float(cfg.ga.travel_limit_m))


def paper_set(cfg) -> VerdictSet:
    """The paper's conditions: no actuator dynamics, Table 3's passive reference, eq. 2.2 with its k x term."""
    return VerdictSet(0.0, "table3", True, float(cfg.ga.travel_limit_m))


def verdict_sets(cfg) -> list[VerdictSet]:
    """Response time x reference x k x (k(0 A) out of the spring only with k x on), at params.yaml's travel
    limit; the travel limits at params.yaml's other assumptions; params.yaml's own set first."""
    v, head = cfg.verdict, headline_set(cfg)
    sets = [VerdictSet(float(t), ref, kx, head.travel_limit_m)
            for t, ref, kx in itertools.product(v.response_times_s, v.references, v.stiffness_term)
            if kx or ref != "k0_out"]
    sets += [dataclasses.replace(head, travel_limit_m=float(lim)) for lim in v.travel_limits_m]
    return list(dict.fromkeys([head, *sets]))


def realisation(cfg, road: str, seed: int) -> np.ndarray:
    """One fresh ISO 8608 realisation of a road's class at its length and speed: the kernels' road input."""
    d, z = profile.synthesise(cfg, road, seed)
    return profile.time_signal(d, z, cfg.road(road).speed_m_s, cfg.simulation.dt_s)


def semi_car(cfg, k0_out: bool) -> qc.Car:
    """The MR car: params.yaml's, or with k(0 A) taken out of its spring."""
    car = metrics.car_from(cfg)
    k0 = float(mr_damper.coefficients(0.0)["k"])
    return dataclasses.replace(car, spring_n_per_m=car.spring_n_per_m - k0) if k0_out else car


def gain_bounds(cfg, law: str) -> tuple[float, float, bool]:
    """(lowest, highest, log-spaced) gain of a law: currents within ga.current_bounds_a, dampings in [0, cap]."""
    if sa.GAIN_UNIT[law] == "A":
        lo, hi = cfg.ga.current_bounds_a
        return float(lo), float(hi), False
    return 0.0, DAMPING_CAP, True


def start_grid(cfg, law: str) -> np.ndarray:
    s = cfg.semi_active
    if law == "constant":
        return np.linspace(*cfg.ga.current_bounds_a, s.constant_grid)
    return np.asarray(s.current_gains_a if sa.GAIN_UNIT[law] == "A" else s.damping_gains_n_s_per_m, dtype=float)


def _proposals(g: np.ndarray, j: int, lo: float, hi: float, log: bool) -> tuple[list[float], str]:
    """Gains to add around the best point g[j] of a sorted grid, and the bracket's state now."""
    tol = 1e-9 * max(1.0, abs(hi))
    if j == 0 and g[0] > lo + tol:          # best at the low edge: extend down, the bound itself included (a
        new = [lo, g[0] / 4, g[0] / 2] if log else [lo, 0.5 * (lo + g[0])]   # geometric step never reaches 0)
        return new, "edge"
    if j == len(g) - 1 and g[-1] < hi - tol:
        new = [min(hi, g[-1] * 2), min(hi, g[-1] * 4)] if log else [0.5 * (g[-1] + hi), hi]
        return new, "edge"
    state = "lower bound" if j == 0 else "upper bound" if j == len(g) - 1 else "interior"
    mid = (lambda a, b: float(np.sqrt(a * b))) if log and g[max(j - 1, 0)] > 0 else (lambda a, b: 0.5 * (a + b))
    return ([mid(g[j - 1], g[j])] if j > 0 else []) + ([mid(g[j], g[j + 1])] if j < len(g) - 1 else []), state


def bracket(objectives, problems: dict[str, tuple], rounds: int) -> dict[str, list[tuple[float, float, str]]]:
    """Minimise several objectives over the gain of each of several laws, each law on a shared, growing grid.

    problems: law -> (start grid, lowest gain, highest gain, log-spaced). objectives({law: gains}) ->
    {law: (K, len(gains)) array}: one batch for every law (one kernel call per road). Each round adds, per
    objective, the gains that extend an edge best point outward or refine around an interior (or bound) one.
    Returns per law and objective (best gain, its value, state): "interior", "lower bound" / "upper bound" (the
    best is at a physical bound), or "edge" (still at the grid's edge after the last round: not bracketed)."""
    grids = {law: np.unique(np.clip(np.asarray(g, dtype=float), lo, hi)) for law, (g, lo, hi, _) in problems.items()}
    for r in range(rounds + 1):
        f = objectives(grids)
        out, new = {}, {}
        for law, g in grids.items():
            _, lo, hi, log = problems[law]
            picks = [int(np.argmin(row)) for row in f[law]]
            props = [_proposals(g, j, lo, hi, log) for j in picks]
            out[law] = [(float(g[j]), float(f[law][k, j]), state) for k, (j, (_, state)) in enumerate(zip(picks, props))]
            new[law] = np.unique(np.concatenate([g, *[np.asarray(p, dtype=float) for p, _ in props]]))
        if r == rounds:
            return out
        grids = new
    return out


class Study:
    """Every set's tuning and judging; simulations shared by the sets that differ only in scoring."""

    def __init__(self, cfg):
        self.cfg = cfg
        self.sets = verdict_sets(cfg)
        self.roads = [n for n, r in cfg.roads.items() if r.source == "iso8608"]
        if not self.roads:
            raise InputError("roads: the verdict study draws fresh ISO 8608 realisations, and every road is a measured "
                             "profile (source: csv or crg); give at least one road source: iso8608")
        v = cfg.verdict
        self.tune_seeds = {r: [iso8608.realisation_seed(v.seed0 + j, r) for j in range(v.tune_realisations)] for r in self.roads}
        self.eval_seeds = {r: [iso8608.realisation_seed(v.seed0 + j, r) for j in range(v.tune_realisations,
                                                                       v.tune_realisations + v.realisations)]
                           for r in self.roads}
        self._roads: dict[tuple[str, int], np.ndarray] = {}
        self._refs: dict[tuple, np.ndarray] = {}

    def road(self, name: str, seed: int) -> np.ndarray:
        key = (name, seed)
        if key not in self._roads:
            self._roads[key] = realisation(self.cfg, name, seed)
        return self._roads[key]

    def simulate(self, setup, road_half, gains: dict[str, list[float]]) -> dict[str, dict[str, np.ndarray]]:
        """Each law at its gains on one road, in one kernel call: per law the closed-loop results."""
        t, kx, k0_out = setup
        laws = [law for law in gains if len(gains[law])]
        if not laws:      # every gain asked for is cached already
            return {}
        settings = sa.Settings.concat([sa.Settings.of(law, gains[law]) for law in laws])
        # the kernel splits its settings into one contiguous block per thread: interleave the cheap on-off laws
        # and the costly force-inverting ones so that each thread gets its share of both
        order = np.concatenate([np.arange(0, len(settings), 2), np.arange(1, len(settings), 2)])
        settings = sa.Settings(settings.law[order], settings.gain[order])
        res = sa.configured(self.cfg, road_half, settings, car=semi_car(self.cfg, k0_out),
                            actuator=act.Actuator.of(self.cfg, t), stiffness=kx, skip_s=self.cfg.simulation.settle_s)
        back = np.argsort(order)
        res = {k: v[back] for k, v in res.items()}
        cuts = np.cumsum([len(gains[law]) for law in laws])[:-1]
        parts = {k: np.split(v, cuts) for k, v in res.items()}
        return {law: {k: parts[k][j] for k in parts} for j, law in enumerate(laws)}

    def reference(self, s: VerdictSet, name: str, seed: int) -> np.ndarray:
        """RMS of the set's reference car on one realisation."""
        key = ("mr0", s.stiffness_term) if s.reference == "mr_0a" else ("table3",)
        key = (*key, name, seed)
        if key not in self._refs:
            cfg = self.cfg
            damper = (metrics.mr_damper_from(cfg, [0.0], s.stiffness_term) if s.reference == "mr_0a"
                      else qc.Damper.passive(cfg.car.passive_damping_n_s_per_m))
            self._refs[key] = qc.ride(self.road(name, seed), cfg.simulation.dt_s, metrics.car_from(cfg), damper,
                                      cfg.simulation.settle_s)
        return self._refs[key]

    def score(self, s: VerdictSet, name: str, seed: int, rms: np.ndarray) -> dict[str, np.ndarray]:
        return metrics.score(rms, self.reference(s, name, seed)["rms"][0], self.cfg.road(name).weights, self.cfg.ga,
                             travel_limit_m=s.travel_limit_m)

    def tune(self, progress=None) -> pd.DataFrame:
        """Per set, law, tuning ("one" for every road, "scheduled" per road) and road: the tuned gain and the
        bracket's state."""
        rows = []
        problems = {law: (start_grid(self.cfg, law), *gain_bounds(self.cfg, law)) for law in STRATEGIES}
        for setup in dict.fromkeys(s.setup for s in self.sets):
            ids = [j for j, s in enumerate(self.sets) if s.setup == setup]
            cache: dict[tuple[str, int, str], dict[float, np.ndarray]] = {}

            def objectives(grids, setup=setup, ids=ids, cache=cache):
                per = {}   # (law, set, road) -> objective per gain, one row per tuning realisation
                for name in self.roads:
                    for seed in self.tune_seeds[name]:
                        known = {law: cache.setdefault((name, seed, law), {}) for law in grids}
                        todo = {law: [x for x in g if x not in known[law]] for law, g in grids.items()}
                        for law, res in self.simulate(setup, self.road(name, seed), todo).items():
                            known[law].update(zip(todo[law], res["rms"]))
                        for law, g in grids.items():
                            rms = np.array([known[law][x] for x in g])
                            for j in ids:
                                per.setdefault((law, j, name), []).append(
                                    self.score(self.sets[j], name, seed, rms)["objective"])
                out = {}
                for law in grids:
                    rows_ = []
                    for j in ids:
                        road_means = [np.mean(per[(law, j, n)], axis=0) for n in self.roads]
                        rows_ += [*road_means, np.mean(road_means, axis=0)]
                    out[law] = np.array(rows_)
                return out

            found = bracket(objectives, problems, self.cfg.verdict.refine_rounds)
            n = len(self.roads) + 1      # rows per set: each road's tuning objective, then their mean
            # the one gain's objective on each road alone (the simulations are cached): a road's best law is
            # chosen by its own tuning objective, and the mean over every road is no objective of that road
            one = {law: [res[k * n + n - 1][0] for k in range(len(ids))] for law, res in found.items()}
            at_one = objectives(one)
            for law, res in found.items():
                for k, j in enumerate(ids):
                    part = res[k * n:(k + 1) * n]
                    for name, (gain, obj, state) in zip([*self.roads, None], part):
                        for r, road in enumerate([name] if name else self.roads):
                            rows.append({"set": j, **self.sets[j].row(), "strategy": law,
                                         "tuning": "scheduled" if name else "one", "road": road, "gain": gain,
                                         "tune_objective": obj if name else float(at_one[law][k * n + r, k]),
                                         "bracket": state})
            if progress:
                progress()
        return pd.DataFrame(rows)

    def judge(self, tuned: pd.DataFrame, progress=None) -> pd.DataFrame:
        """Every tuned strategy, and the reference, on every judging realisation: objective, ratios, travel
        excess, share of time with the linear tyre in tension."""
        rows = []
        for setup in dict.fromkeys(s.setup for s in self.sets):
            ids = [j for j, s in enumerate(self.sets) if s.setup == setup]
            mine = tuned[tuned["set"].isin(ids)]
            for name in self.roads:
                here = mine[mine["road"] == name]
                by_law = {law: sorted(set(g["gain"])) for law, g in here.groupby("strategy", sort=False)}
                for seed in self.eval_seeds[name]:
                    results = self.simulate(setup, self.road(name, seed), by_law)
                    for law, g in here.groupby("strategy", sort=False):
                        res = results[law]
                        at = {x: j for j, x in enumerate(by_law[law])}
                        for set_id, gs in g.groupby("set", sort=False):
                            s = self.sets[set_id]
                            sc = self.score(s, name, seed, res["rms"])
                            for r in gs.itertuples():
                                rows.append(self._row(set_id, name, seed, law, r.tuning, r.gain, sc, at[r.gain],
                                                      res["tyre_tension_share"], res["mean_current_a"]))
                    for set_id in ids:
                        s = self.sets[set_id]
                        ref = self.reference(s, name, seed)
                        rows.append(self._row(set_id, name, seed, "reference", "—", np.nan,
                                              self.score(s, name, seed, ref["rms"]), 0, ref["tyre_tension_share"],
                                              [np.nan]))
                if progress:
                    progress()
        return pd.DataFrame(rows)

    def optimal_currents(self) -> pd.DataFrame:
        """Per set, road and judging realisation: the constant current that minimises that realisation's objective
        (assumptions.scan's coarse + fine grids: the GA's optimum within 0.01 A): where Table 4's currents fall
        under each set. A constant current has no actuator dynamics, so the sets that differ only in response
        time share one scan, and the sets on one car share the coarse grid's simulations."""
        a, rows = self.cfg.assumptions, []
        bounds = tuple(float(b) for b in self.cfg.ga.current_bounds_a)
        coarse = np.linspace(*bounds, a.scan_coarse)
        cars: dict[tuple, dict[tuple, list[int]]] = {}
        for j, s in enumerate(self.sets):
            cars.setdefault((s.stiffness_term, s.setup[2]), {}).setdefault((s.reference, s.travel_limit_m), []).append(j)
        for (kx, k0_out), scorings in cars.items():
            car = semi_car(self.cfg, k0_out)

            def rms(currents, road):
                d = metrics.mr_damper_from(self.cfg, currents, kx, car.spring_n_per_m)
                return qc.rms(road, self.cfg.simulation.dt_s, car, d, self.cfg.simulation.settle_s)

            for name in self.roads:
                for seed in self.eval_seeds[name]:
                    road = self.road(name, seed)
                    r_coarse = rms(coarse, road)
                    fines = {}
                    for key, ids in scorings.items():
                        best = coarse[int(np.argmin(self.score(self.sets[ids[0]], name, seed, r_coarse)["objective"]))]
                        fines[key] = grid_around(bounds, float(best), coarse[1] - coarse[0], a.scan_fine)
                    r_fine = np.split(rms(np.concatenate(list(fines.values())), road), len(fines))
                    for (key, ids), grid, r in zip(scorings.items(), fines.values(), r_fine):
                        f = self.score(self.sets[ids[0]], name, seed, r)["objective"]
                        k = int(np.argmin(f))
                        rows += [{"set": j, **self.sets[j].row(), "road": name, "seed": seed,
                                  "current_a": float(grid[k]), "objective": float(f[k])} for j in ids]
        return pd.DataFrame(rows).sort_values(["set", "road", "seed"], kind="stable").reset_index(drop=True)

    def _row(self, set_id, name, seed, law, tuning, gain, sc, j, tension, current) -> dict:
        return {"set": set_id, **self.sets[set_id].row(), "road": name, "seed": seed, "strategy": law,
                "tuning": tuning, "gain": gain, "objective": float(sc["objective"][j]), "eq41": float(sc["eq41"][j]),
                "constraint_excess": float(sc["constraint_excess"][j]),
                **{f"ratio_{m}": float(sc[f"ratio_{m}"][j]) for m in metrics.METRICS},
                "tyre_tension_share": float(tension[j]), "mean_current_a": float(current[j])}


def summarise(judged: pd.DataFrame, tuned: pd.DataFrame, confidence: float) -> pd.DataFrame:
    """Per set, road, strategy and tuning: the mean paired ratio of its objective to the reference car's on the
    same realisation, with its interval and verdict, and the paired ratio to Table 4 (constant, scheduled). The
    reference's own objective is 1 only while it keeps inside the travel limit: past it, its penalty counts too,
    and a law is judged against that, not against 1 (at 30 mm the passive car's mean objective on pebble is 7.2)."""
    def objective_of(strategy, tuning=None):
        rows_ = judged[(judged["strategy"] == strategy) & ((judged["tuning"] == tuning) if tuning else True)]
        return rows_.set_index(["set", "road", "seed"])["objective"]

    ref, t4 = objective_of("reference"), objective_of("constant", "scheduled")
    rows = []
    group = ["set", *KEYS, "road", "strategy", "tuning"]
    for key, g in judged.groupby(group, sort=False):
        idx = g.set_index(["set", "road", "seed"]).index
        m, lo, hi = interval(g["objective"].to_numpy() / ref.reindex(idx).to_numpy(), confidence)
        tm, tlo, thi = interval(g["objective"].to_numpy() / t4.reindex(idx).to_numpy(), confidence)
        rows.append({**dict(zip(group, key)), "n": len(g), "gain": g["gain"].iloc[0],
                     "mean": m, "lo": lo, "hi": hi, "verdict": call(lo, hi),
                     "vs_table4_mean": tm, "vs_table4_lo": tlo, "vs_table4_hi": thi, "vs_table4": call(tlo, thi),
                     "max_constraint_excess": float(g["constraint_excess"].max()),
                     "tyre_tension_share": float(g["tyre_tension_share"].mean()),
                     "mean_current_a": float(g["mean_current_a"].mean())})
    out = pd.DataFrame(rows)
    states = tuned.set_index(["set", "road", "strategy", "tuning"])[["bracket", "tune_objective"]]
    return out.join(states, on=["set", "road", "strategy", "tuning"])


def best_semi_active(summary: pd.DataFrame) -> pd.DataFrame:
    """Per set and road: the semi-active law and tuning with the best TUNING objective (chosen before judging),
    with its judged interval, next to Table 4 (constant, scheduled), and the reference car's travel excess."""
    laws = summary[~summary["strategy"].isin(["constant", "reference"])]
    pick = laws.loc[laws.groupby(["set", "road"], sort=False)["tune_objective"].idxmin()]
    t4 = summary[(summary["strategy"] == "constant") & (summary["tuning"] == "scheduled")]
    t4 = t4.set_index(["set", "road"])[["gain", "mean", "lo", "hi", "verdict"]].add_prefix("table4_")
    ref = summary[summary["strategy"] == "reference"].set_index(["set", "road"])["max_constraint_excess"]
    return pick.join(t4, on=["set", "road"]).join(ref.rename("reference_excess"), on=["set", "road"]).reset_index(drop=True)
