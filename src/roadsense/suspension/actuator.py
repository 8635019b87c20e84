"""The MR damper's current response: how a commanded current reaches the damper.

Two models (control.actuator), both of the same time constant control.response_time_s:
- `delay`: a pure delay, the command of response_time_s ago (zero-order hold);
- `lag`: a first-order lag, di/dt = (command - i) / tau, exact for a command held over each step.

The default, a 20 ms pure delay, is assumed: LORD's RD-8041 datasheet gives a response time under 15 ms
(to 63 %, amplifier dependent) and the paper models none. A run starts with the damper at its first
command (no transient from 0 A). The same step function drives the semi-active closed loop
(semi_active.py) and every open-loop current schedule (the route, the baselines' replay), so the GA
(constant currents: no response at all), the baselines and the route see the same actuator.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba as nb
import numpy as np

MODELS = ("delay", "lag")


@dataclass(frozen=True)
class Actuator:
    model: str = "delay"
    time_s: float = 0.0

    def __post_init__(self):
        if self.model not in MODELS:
            raise ValueError(f"control.actuator '{self.model}' is not one of {list(MODELS)}")
        if self.time_s < 0:
            raise ValueError(f"control.response_time_s = {self.time_s} must be >= 0")

    @staticmethod
    def of(cfg, time_s: float | None = None) -> "Actuator":
        """control.actuator at control.response_time_s (or at time_s: the study's delay axis)."""
        c = cfg.control
        return Actuator(c.actuator, c.response_time_s if time_s is None else float(time_s))

    def kernel_args(self, dt: float) -> tuple[int, float]:
        """(delay in steps, lag gain per step): what the numba kernels take."""
        if self.model == "delay":
            return int(round(self.time_s / dt)), 1.0
        return 0, 1.0 if self.time_s == 0 else 1.0 - math.exp(-dt / self.time_s)

    @property
    def label(self) -> str:
        return f"{self.time_s * 1e3:g} ms {'delay' if self.model == 'delay' else 'lag'}"


@nb.njit(inline="always")
def respond(buf, n, cmd, delay, gain, applied):
    """The current the damper has at step n, given the command issued at step n. buf: ring of delay + 1
    past commands (filled with the first command at n = 0); applied: the lag's state (the current before)."""
    if n == 0:
        buf[:] = cmd
        return cmd
    buf[n % (delay + 1)] = cmd
    target = buf[(n + 1) % (delay + 1)] if delay > 0 else cmd
    return applied + gain * (target - applied)


@nb.njit(cache=True)
def _apply(commands, delay, gain, out):
    buf = np.empty(delay + 1)
    applied = 0.0
    for n in range(commands.shape[0]):
        applied = respond(buf, n, commands[n], delay, gain, applied)
        out[n] = applied


def apply(commands: np.ndarray, dt: float, actuator: Actuator) -> np.ndarray:
    """The applied current per step for a commanded current per step."""
    cmd = np.ascontiguousarray(commands, dtype=np.float64)
    out = np.empty_like(cmd)
    if cmd.size:
        _apply(cmd, *actuator.kernel_args(dt), out)
    return out
