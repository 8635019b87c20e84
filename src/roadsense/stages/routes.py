"""control.route from the DAG's road profiles (results/roads/), driven: what the control and baselines stages share."""

from __future__ import annotations

import numpy as np
import pandas as pd

from .. import paths
from ..control import route as rt
from ..control.drive import RouteSetup, drive
from ..io import InputError


def _profiles(cfg, roads) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    out = {}
    for r in roads:
        frame = pd.read_csv(paths.fill(paths.ROAD_CSV, road=r))
        out[r] = frame["distance_m"].to_numpy(), frame["elevation_m"].to_numpy()
    return out


def route_setup(cfg) -> RouteSetup:
    """Stitch control.route from the road profiles and drive the passive car over it."""
    c = cfg.control
    used = sorted({s.road for s in c.route})
    try:
        route = rt.build([(s.road, s.length_m) for s in c.route], _profiles(cfg, used),
                         {r: cfg.road(r).speed_m_s for r in used})
    except ValueError as exc:
        raise InputError(f"params.yaml: {exc}") from None
    return drive(cfg, route)
