"""The loop of Fig. 8 on a route: road segments -> camera frames -> predicted type -> damper current.

Pure functions (no files, no MLflow): stages/control.py wires them to the DAG.

- A route is segments of the configured roads, each cut from that road's profile (consecutive
  cuts for repeated types) and driven at that road's speed, so the Table 4 currents are used at
  the conditions they were optimised for. Elevations are shifted so each segment starts where the
  previous one ended (no step at the joins).
- The camera takes a frame every 1 / frame_rate_hz seconds of the road preview_m ahead of the
  wheel, one photo per photo_every_m of road shifted across as the car moves (consecutive frames are
  correlated, as a real camera's are); a switching rule (majority of the last k predictions) picks a road type, whose current
  is commanded until the next frame and reaches the damper through the actuator (suspension/actuator.py).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

RMS_KEYS = {"body_accel": "body_accel_m_s2", "suspension_deflection": "suspension_deflection_m",
            "tyre_deflection": "tyre_deflection_m"}


@dataclass(frozen=True)
class Route:
    roads: tuple[str, ...]        # road of each segment, in driving order
    start_m: np.ndarray           # segment start along the route (len S + 1: the last entry is the end)
    start_s: np.ndarray           # time the wheel reaches each segment start (len S + 1)
    speed_m_s: np.ndarray         # per segment
    distance_m: np.ndarray        # stitched profile: distance along the route ...
    elevation_m: np.ndarray       # ... and elevation

    @property
    def duration_s(self) -> float:
        return float(self.start_s[-1])

    def position(self, t: np.ndarray) -> np.ndarray:
        """Distance of the wheel along the route at times t (piecewise constant speed)."""
        t = np.clip(np.asarray(t, dtype=float), 0.0, self.duration_s)
        j = np.clip(np.searchsorted(self.start_s, t, side="right") - 1, 0, len(self.roads) - 1)
        return self.start_m[j] + self.speed_m_s[j] * (t - self.start_s[j])

    def segment_at(self, s: np.ndarray) -> np.ndarray:
        """Segment index at route distances s (the end of the route belongs to the last segment)."""
        return np.clip(np.searchsorted(self.start_m, s, side="right") - 1, 0, len(self.roads) - 1)

    def road_half(self, dt: float) -> np.ndarray:
        """Elevation under the wheel at t = 0, dt/2, dt, ... (2N+1 samples; quarter_car's input)."""
        n_steps = int(np.floor(self.duration_s / dt + 1e-9))
        return np.interp(self.position(np.arange(2 * n_steps + 1) * (dt / 2)), self.distance_m, self.elevation_m)


def build(segments: list[tuple[str, float]], profiles: dict[str, tuple[np.ndarray, np.ndarray]],
          speeds: dict[str, float]) -> Route:
    """Stitch the route from (road, length) segments; profiles[road] = (distance, elevation)."""
    offset = {r: 0.0 for r in profiles}
    dist, elev, last = [], [], 0.0
    starts = [0.0]
    for j, (road, length) in enumerate(segments):
        d, z = profiles[road]
        available = d[-1] - d[0]
        if length > available:
            raise ValueError(f"control.route.{j}.length_m = {length:g} is longer than road '{road}' "
                             f"({available:g} m; raise roads.{road}.length_m)")
        if offset[road] + length > available:   # used up: start the next cut from the beginning again
            offset[road] = 0.0
        lo = d[0] + offset[road]
        keep = (d >= lo) & (d <= lo + length)
        piece = z[keep] - z[keep][0] + last     # continuous at the join
        dist.append(starts[-1] + (d[keep] - lo))
        elev.append(piece)
        last = piece[-1]
        offset[road] += length
        starts.append(starts[-1] + length)
    distance, elevation = np.concatenate(dist), np.concatenate(elev)
    order = np.concatenate([[True], np.diff(distance) > 0])   # np.interp needs increasing x
    speed = np.array([speeds[r] for r, _ in segments], dtype=float)
    lengths = np.diff(starts)
    return Route(tuple(r for r, _ in segments), np.array(starts), np.concatenate([[0.0], np.cumsum(lengths / speed)]),
                 speed, distance[order], elevation[order])


def frame_times(route: Route, rate_hz: float) -> np.ndarray:
    return np.arange(0.0, route.duration_s, 1.0 / rate_hz)


def seen_segments(route: Route, times: np.ndarray, preview_m: float) -> np.ndarray:
    """Segment the camera sees at each frame time: preview_m ahead of the wheel."""
    return route.segment_at(np.minimum(route.position(times) + preview_m, route.start_m[-1]))


def photo_stretches(route: Route, times: np.ndarray, preview_m: float, photo_every_m: float):
    """Which photo each frame shows and how far across it: the camera takes one photo per photo_every_m of
    each segment (counted from the segment's start) and consecutive frames show that photo shifted as
    the car moves. Returns (stretch id per frame: equal ids = the same photo, fraction in [0, 1))."""
    seen = np.minimum(route.position(times) + preview_m, route.start_m[-1])
    seg = route.segment_at(seen)
    along = (seen - route.start_m[seg]) / photo_every_m
    k = np.floor(along).astype(int)
    _, ids = np.unique(np.stack([seg, k], axis=1), axis=0, return_inverse=True)
    return ids.ravel(), along - k


def majority_vote(predicted: np.ndarray, k: int) -> np.ndarray:
    """Commanded class after each frame: the most frequent of the last k predictions; a tie goes
    to the class predicted most recently (so a 1-frame window follows the CNN exactly)."""
    out = np.empty_like(predicted)
    for i in range(len(predicted)):
        window = predicted[max(0, i - k + 1): i + 1]
        values, counts = np.unique(window, return_counts=True)
        tied = set(values[counts == counts.max()].tolist())
        out[i] = next(p for p in window[::-1] if p in tied)
    return out


def schedule(step_times: np.ndarray, event_times: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Value commanded at each step: the latest event at or before t (the first one before that)."""
    idx = np.searchsorted(event_times, step_times, side="right") - 1
    return values[np.clip(idx, 0, len(values) - 1)]


def segment_rms(trace: dict[str, np.ndarray], segment: np.ndarray, keep: np.ndarray, n_segments: int) -> np.ndarray:
    """RMS of (body accel, suspension deflection, tyre deflection) per segment, shape (S, 3); steps
    outside `keep` (the start-up transient) are left out. NaN where a segment keeps no step."""
    out = np.full((n_segments, 3), np.nan)
    for j in range(n_segments):
        m = keep & (segment == j)
        if m.any():
            out[j] = [np.sqrt(np.mean(trace[col][m] ** 2)) for col in RMS_KEYS.values()]
    return out


def time_mean(values: np.ndarray, durations: np.ndarray) -> float:
    """Time-weighted mean over segments, skipping segments without kept steps (NaN)."""
    ok = ~np.isnan(values)
    return float(np.sum(values[ok] * durations[ok]) / np.sum(durations[ok]))


def travel_excess(rms: np.ndarray, sigmas: float, limit_m: float) -> np.ndarray:
    """Per segment, how far sigmas x RMS suspension deflection exceeds the travel limit (the GA's constraint)."""
    return np.maximum(0.0, sigmas * rms[:, 1] / limit_m - 1.0)


def route_objective(rms: np.ndarray, passive: np.ndarray, weights: np.ndarray, durations: np.ndarray) -> tuple[np.ndarray, float]:
    """eq. 4.1 per segment (its own weights, its own passive reference) and their time-weighted mean."""
    eq41 = weights[:, 0] * rms[:, 0] / passive[:, 0] + weights[:, 1] * rms[:, 2] / passive[:, 2]
    return eq41, time_mean(eq41, durations)
