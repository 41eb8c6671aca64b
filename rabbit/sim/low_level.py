"""The FLBS low level's building blocks as single calls of the generated C
(`rabbit_control_m<M>_*`): u_io, the closed-loop vector field, the monitor (guard, stance
reaction, hip, tracking errors) and one RK4 span (`LowLevel`). A whole run is the C core's
(`rabbit.sim.commanded`, `rabbit.walk.Walker`).

Per control tick of length dt (default 1 ms) one call of `rabbit_control_m<M>_step`
integrates x = (q, dq, u) by fixed-step RK4 (`substeps` substeps, h = dt / substeps) with
the gait beta(t) = beta + dbeta (t - t_tick) moving linearly inside the tick.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .._binding import named
from .._library import Library, load_library
from .options import HybridOptions


@dataclass
class Monitor:
    """The monitor outputs at a state: swing foot, stance reaction, hip, tracking errors."""

    foot_p: np.ndarray
    foot_v: np.ndarray
    grf: np.ndarray
    hip: np.ndarray
    y: np.ndarray
    dy: np.ndarray
    S_L: np.ndarray
    V_L: float


def _monitor_of(fn, out: tuple) -> Monitor:
    """The monitor outputs of a step or monitor call, by port name."""
    names = [f.name for f in dataclasses.fields(Monitor)]
    values = named(fn, out, *names)
    return Monitor(*values[:-1], float(values[-1][0]))


def or_zeros(value, shape) -> np.ndarray:
    """`value` as a float array, zeros of `shape` when it is None."""
    return np.zeros(shape) if value is None else np.asarray(value, dtype=float)


class LowLevel:
    """The FLBS-controlled RABBIT for Bezier degree M, one generated C call at a time."""

    def __init__(
        self,
        M: int,
        options: HybridOptions | None = None,
        *,
        library: Library | None = None,
        model: str | Path = "rabbit",
        backend: str = "auto",
    ):
        self.M = M
        self.options = options or HybridOptions()
        self.library = library if library is not None else load_library(model, backend)
        pre = f"rabbit_control_m{M}"
        self._step = self.library[f"{pre}_step"]
        self._u_io = self.library[f"{pre}_u_io"]
        self._monitor = self.library[f"{pre}_monitor"]
        self._vf = self.library[f"{pre}_vector_field"]
        self._gains = self.options.gains.as_vector()
        limit = self.options.torque_limit
        self._limit = None if limit is None or not limit > 0 else float(limit)
        self._opts = np.array([self.options.eps, 0.0 if self._limit is None else self._limit])

    def applied_torque(self, u) -> np.ndarray:
        """The joint torque the plant applies for the controller's u: u clipped to
        +-torque_limit (the saturation in the generated vector field), u without a limit."""
        u = np.asarray(u, dtype=float)
        return u.copy() if self._limit is None else np.clip(u, -self._limit, self._limit)

    def u_io(self, q, dq, beta, dbeta=None) -> np.ndarray:
        """Input-output linearizing u (S_L = 0) at (q, dq) [N m]."""
        return self._u_io(q, dq, beta, or_zeros(dbeta, np.shape(beta)), self._gains)[0]

    def initial_state(self, q, dq, beta, dbeta=None) -> np.ndarray:
        """x0 = (q, dq, u_io(q, dq)): the closed loop starts with S_L = 0."""
        q = np.asarray(q, dtype=float)
        dq = np.asarray(dq, dtype=float)
        return np.concatenate([q, dq, self.u_io(q, dq, beta, dbeta)])

    def vector_field(self, x, beta, dbeta=None, tau_dist=None) -> dict[str, np.ndarray]:
        """dx/dt and diagnostics (y, dy, ddy, S_L, V_L, dV_closed, dV) at x."""
        out = self._vf(
            x,
            beta,
            or_zeros(dbeta, np.shape(beta)),
            self._gains,
            or_zeros(tau_dist, (4,)),
            self._opts,
        )
        names = ("dx", "y", "dy", "ddy", "S_L", "V_L", "dV_closed", "dV")
        return dict(zip(names, out, strict=True))

    def monitor(self, x, beta, dbeta=None, tau_dist=None) -> Monitor:
        """Guard, stance reaction, hip and tracking errors at x."""
        out = self._monitor(
            x,
            beta,
            or_zeros(dbeta, np.shape(beta)),
            self._gains,
            or_zeros(tau_dist, (4,)),
            self._opts,
        )
        return _monitor_of(self._monitor, out)

    def integrate(self, x, beta, dbeta, tau_dist, duration: float, substeps: int | None = None):
        """One C call: (x, beta, monitor) at t + duration, RK4 with h = duration / substeps."""
        n = self.options.substeps if substeps is None else substeps
        out = self._step(
            x, beta, dbeta, self._gains, tau_dist, self._opts, duration, n, np.zeros(4)
        )
        x_next, beta_next = named(self._step, out, "x_next", "beta_next")
        return x_next, beta_next, _monitor_of(self._step, out)
