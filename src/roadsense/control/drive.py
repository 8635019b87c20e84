"""A route driven by the quarter car: its road input, the passive reference and the route's score."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..suspension import metrics
from ..suspension import quarter_car as qc
from . import route as rt


@dataclass(frozen=True)
class RouteSetup:
    """The route as driven: its road input, step times, segment under the wheel, kept steps, and the score."""

    route: rt.Route
    road_half: np.ndarray
    t: np.ndarray
    segment: np.ndarray
    keep: np.ndarray
    weights: np.ndarray
    dur: np.ndarray
    passive: dict       # the Table 3 passive car's trace on the route
    passive_rms: np.ndarray

    def score(self, cfg, tr) -> tuple[np.ndarray, float]:
        """Per-segment RMS and the score the GA minimises, on the route: eq. 4.1 + the travel penalty."""
        g = cfg.ga
        n_seg = len(self.route.roads)
        r = rt.segment_rms(tr, self.segment, self.keep, n_seg)
        excess = rt.time_mean(rt.travel_excess(r, g.deflection_sigmas, g.travel_limit_m), self.dur)
        return r, rt.route_objective(r, self.passive_rms, self.weights, self.dur)[1] + g.penalty * excess


def drive(cfg, route: rt.Route) -> RouteSetup:
    """The route's road input and step grid, and the passive car driven over it."""
    dt = cfg.simulation.dt_s
    road_half = route.road_half(dt)
    t = np.arange((len(road_half) - 1) // 2) * dt
    segment = route.segment_at(route.position(t))
    keep = t >= cfg.simulation.settle_s
    n_seg = len(route.roads)
    weights = np.array([cfg.road(r).weights for r in route.roads], dtype=float)
    dur = np.array([np.sum(keep & (segment == j)) * dt for j in range(n_seg)])
    passive = qc.trace(road_half, dt, metrics.car_from(cfg), qc.Damper.passive(cfg.car.passive_damping_n_s_per_m))
    return RouteSetup(route, road_half, t, segment, keep, weights, dur, passive,
                      rt.segment_rms(passive, segment, keep, n_seg))
