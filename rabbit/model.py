"""rabbit.Model: the compiled single-support dynamics, kinematics and impact map of a biped.

    D(q) ddq + C(q, dq) dq + G(q) = B (u + tau_dist)

q are absolute link angles (stance tibia, stance femur, torso, swing femur, swing tibia),
clockwise from the backward horizontal; the stance foot is the origin.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rabbit_codegen.constants import RELABEL, input_matrix
from rabbit_codegen.params import ModelParams

from ._library import Library, load_library

POINT_NAMES = ("knee_st", "hip", "head", "knee_sw", "foot_sw")


@dataclass(frozen=True)
class ImpactResult:
    """Post-impact state (legs relabeled) and what the impact did."""

    q_plus: np.ndarray  # [rad]
    dq_plus: np.ndarray  # [rad/s]
    impulse: np.ndarray  # (x, y) [N s] on the new stance foot
    liftoff_velocity: np.ndarray  # (x, y) [m/s] of the old stance foot; y >= 0 to lift off


class Model:
    """Compiled functions of one model file. Use `Model.load("rabbit")`."""

    def __init__(self, library: Library):
        self._lib = library
        self.params: ModelParams = library.params
        self.input_matrix: np.ndarray = input_matrix()
        self.relabel_matrix: np.ndarray = RELABEL.copy()
        f = library.functions
        self._D = f["rabbit_mass_matrix"]
        self._C = f["rabbit_coriolis_matrix"]
        self._G = f["rabbit_gravity_vector"]
        self._h = f["rabbit_bias"]
        self._fd = f["rabbit_forward_dynamics"]
        self._grf = f["rabbit_stance_force"]
        self._kin = f["rabbit_kinematics"]
        self._foot = f["rabbit_swing_foot"]
        self._energy = f["rabbit_energy"]
        self._impact = f["rabbit_impact_map"]
        self._zero4 = np.zeros(4)
        self._fd_batch = None
        from ._binding import BatchedCall, NativeFunction, forward_dynamics_call

        if isinstance(self._fd, NativeFunction):
            # The fast path, bound per object (an instance attribute shadows the method
            # below, which documents it and serves the CasADi backend): no bound-method
            # call, per-thread buffers of its own.
            self.forward_dynamics = forward_dynamics_call(self._fd)
            self.forward_dynamics.__doc__ = Model.forward_dynamics.__doc__
            prefix = "rabbit_forward_dynamics_batch"
            chunks = {
                int(name[len(prefix) :]): fn
                for name, fn in f.items()
                if name.startswith(prefix) and name[len(prefix) :].isdigit()
            }
            self._fd_batch = BatchedCall(self._fd, chunks)

    @classmethod
    def load(cls, model: str | Path = "rabbit", *, backend: str = "auto") -> Model:
        """Load a built-in model by name ("rabbit", "rabbit-uniform"), a .toml or a .urdf file.

        backend: "auto" (compiled C, CasADi if no compiler), "native" or "casadi".
        """
        return cls(load_library(model, backend))

    @property
    def backend(self) -> str:
        return self._lib.backend

    @property
    def library(self) -> Library:
        return self._lib

    def mass_matrix(self, q) -> np.ndarray:
        """D(q) [kg m^2] (5x5)."""
        return self._D(q)[0]

    def coriolis_matrix(self, q, dq) -> np.ndarray:
        """C(q, dq) (5x5), Christoffel form."""
        return self._C(q, dq)[0]

    def gravity_vector(self, q) -> np.ndarray:
        """G(q) = dV/dq [N m]."""
        return self._G(q)[0]

    def bias(self, q, dq) -> np.ndarray:
        """C(q, dq) dq + G(q) [N m]."""
        return self._h(q, dq)[0]

    def forward_dynamics(self, q, dq, u=None, tau_dist=None) -> np.ndarray:
        """ddq [rad/s^2] for joint torques u and joint disturbance torques tau_dist [N m].

        q, dq: (5,); u, tau_dist: (4,) or None (zero); returns a new (5,) array. Wrong sizes
        and NaN/inf inputs raise ValueError naming the input. Thread-safe: the buffers are
        per thread.

        The native backend's fast path takes finite float64 numpy arrays of exactly these
        shapes: about 0.55 us from Python through a small CPython extension compiled once
        (rabbit._fastcall; the ctypes path, about 1.2 us, serves where it cannot be built,
        or with RABBIT_NO_EXTENSION=1). Lists, column vectors, other dtypes and strided
        arrays are converted on the checked path (about 2.3 us). For many states at once
        use `forward_dynamics_batch` (about 0.23 us per state); with the inputs written in
        place, `forward_dynamics_prepared` (about 0.59 us, unchecked).
        """
        u = self._zero4 if u is None else u
        tau_dist = self._zero4 if tau_dist is None else tau_dist
        return self._fd(q, dq, u, tau_dist)[0]

    def forward_dynamics_prepared(self):
        """An unchecked, copy-free forward dynamics call on arrays it owns (native backend).

        `fd = model.forward_dynamics_prepared()`; write `fd.q`, `fd.dq`, `fd.u`,
        `fd.tau_dist` in place (e.g. `fd.q[:] = q`, or compute into them with `out=`), then
        `ddq = fd()` (about 0.55 us: the ctypes call alone). Nothing is validated: NaN in
        gives NaN out. `fd.ddq` is overwritten by the next call. Not for sharing between
        threads: each thread prepares its own.
        """
        from ._binding import NativeFunction, PreparedForwardDynamics

        if not isinstance(self._fd, NativeFunction):
            raise RuntimeError(
                f"forward_dynamics_prepared needs the native backend (this model: {self.backend})"
            )
        return PreparedForwardDynamics(self._fd)

    def forward_dynamics_batch(self, Q, DQ, U, TAU=None, *, out=None) -> np.ndarray:
        """ddq of N states at once: row k is forward_dynamics(Q[k], DQ[k], U[k], TAU[k]).

        Q, DQ: (N, 5) [rad], [rad/s]; U, TAU: (N, 4) [N m] (TAU None: zero). Returns (N, 5)
        [rad/s^2], or fills `out` (a C-contiguous float64 (N, 5) array). The native backend
        runs the generated rabbit_forward_dynamics_batch<K> (a serial CasADi map: one C
        loop over K states) chunk by chunk, the last states zero-padded to the smallest
        chunk; the GIL is released during each chunk, and concurrent calls share nothing.
        The batch kernel solves D ddq = rhs by LDL^T where the single call uses QR: rows
        agree with `forward_dynamics` to rounding (about 1e-14 relative). A NaN or inf
        input raises ValueError naming the input and the row.
        """
        if Q is None or DQ is None:
            raise TypeError("forward_dynamics_batch needs Q and DQ")
        arrays = {"Q": Q, "DQ": DQ, "U": U, "TAU": TAU}
        rows = {"Q": 5, "DQ": 5, "U": 4, "TAU": 4}
        n = None
        for name, value in arrays.items():
            if value is None:
                continue
            a = np.ascontiguousarray(value, dtype=float)
            if a.ndim != 2 or a.shape[1] != rows[name] or (n is not None and a.shape[0] != n):
                want = f"({'N' if n is None else n}, {rows[name]})"
                raise ValueError(
                    f"forward_dynamics_batch: {name} needs shape {want}, got {a.shape}"
                )
            n = a.shape[0]
            arrays[name] = a
        if out is None:
            out = np.empty((n, 5))
        elif not (
            isinstance(out, np.ndarray)
            and out.shape == (n, 5)
            and out.dtype == np.float64
            and out.flags.c_contiguous
            and out.flags.writeable
        ):
            raise ValueError(
                f"forward_dynamics_batch: out= needs a writable C-contiguous float64 ({n}, 5) array"
            )
        if n == 0:
            return out
        if self._fd_batch is not None:
            self._fd_batch(list(arrays.values()), [out])
        else:  # CasADi backend: the interpreted function, mapped over the N states
            full = [np.zeros((n, 4)) if a is None else a for a in arrays.values()]
            ddq = self._fd._f.map(n, "serial")(*(a.T for a in full))
            out[...] = np.asarray(ddq, dtype=float).T
        if not (np.isfinite(out.sum()) or np.isfinite(out).all()):
            for name, a in arrays.items():
                if a is None:
                    continue
                bad = np.flatnonzero(~np.isfinite(a).all(axis=1))
                if bad.size:
                    raise ValueError(
                        f"forward_dynamics_batch: {name} contains NaN or inf in row {bad[0]}"
                        + (f" (and {bad.size - 1} more rows)" if bad.size > 1 else "")
                        + f": {a[bad[0]]}"
                    )
        return out

    def stance_force(self, q, dq, ddq) -> np.ndarray:
        """Ground reaction on the stance foot (F_x, F_y) [N]."""
        return self._grf(q, dq, ddq)[0]

    def kinematics(self, q) -> dict[str, np.ndarray]:
        """Joint positions (knee_st, hip, head, knee_sw, foot_sw) and 'com', each (x, y) [m]."""
        points, com = self._kin(q)
        out = {name: points[:, i] for i, name in enumerate(POINT_NAMES)}
        out["com"] = com
        return out

    def swing_foot(self, q, dq) -> tuple[np.ndarray, np.ndarray]:
        """Swing-foot position [m] and velocity [m/s]."""
        return self._foot(q, dq)

    def energy(self, q, dq) -> tuple[float, float]:
        """Kinetic and potential energy [J]."""
        T, V, _ = self._energy(q, dq)
        return float(T[0]), float(V[0])

    def angular_momentum(self, q, dq) -> float:
        """xi2 = 1^T D(q) dq, the angular momentum about the stance foot (clockwise positive)."""
        return float(self._energy(q, dq)[2][0])

    def impact_map(self, q, dq) -> ImpactResult:
        """Rigid impact of the swing foot, then relabeling (7-DOF model)."""
        qp, dqp, impulse, liftoff = self._impact(q, dq)
        return ImpactResult(qp, dqp, impulse, liftoff)

    def relabel(self, x) -> np.ndarray:
        """q -> (q5, q4, q3, q2, q1); its own inverse."""
        return self.relabel_matrix @ np.asarray(x, dtype=float)
