"""Contact robust to a torque pulse d in a box (numpy, runtime): the option of a GaitTarget
(`robust_torque`, `robust_torque_sign`, `robust_torque_window`) and its margin on a gait.

At a state (q, dq) the stuck stance reaction is affine in the joint torque,
F = F0 + Fu (u + d) (rabbit_stance_reaction_affine), and every contact condition is a row
a . d + b >= 0 of it:

    F_y - F_min >= 0,   mu F_y - F_x >= 0,   mu F_y + F_x >= 0.

Over the box d in [lo, hi]^4 (centre c = (lo + hi) / 2, half-width r = (hi - lo) / 2) the
worst value of a row is exactly b + c sum(a) - r |a|_1, the value at the worst of its 16
corners: this is what the optimizer holds and what `robust_margins` reports. The worst
friction ratio |F_x| / F_y over the box is a ratio of affine functions, so it also peaks
at a corner; it is evaluated at the 16 corners.
"""

from __future__ import annotations

import itertools
import math

import numpy as np

SIGNS = ("both", "positive", "negative", "all-joints", "all-joints-both")
"""d in [-D, D]^4, [0, D]^4, [-D, 0]^4, or d = t D (1, 1, 1, 1) with t in [0, 1] (the
paper's pulse, +D on all joints: the segment from 0 to its one corner) or t in [-1, 1]
(the pulse's onset and, as seen by a low level that has cancelled it, its release)."""
SEGMENTS = ("all-joints", "all-joints-both")
"""The signs whose set is a segment along (1, 1, 1, 1), not a box."""
MAX_BOX = 1000.0
"""Largest accepted box size [N m] (a guard against a mistyped value)."""


def check_option(d_max, sign: str = "both", window=(0.0, 1.0), what: str = "robust_torque"):
    """Raise ValueError naming the problem unless (d_max, sign, window) is a valid option."""
    if isinstance(d_max, bool) or not isinstance(d_max, (int, float)):
        raise ValueError(f"{what} = {d_max!r}: must be a number of N m (0 = off)")
    if not math.isfinite(d_max) or not 0.0 <= d_max <= MAX_BOX:
        raise ValueError(
            f"{what} = {d_max!r}: the torque box half-width must be finite and in "
            f"[0, {MAX_BOX:g}] N m (0 = off)"
        )
    if sign not in SIGNS:
        raise ValueError(f"{what}_sign = {sign!r}: must be one of {', '.join(SIGNS)}")
    try:
        lo, hi = (float(w) for w in window)
    except (TypeError, ValueError):
        raise ValueError(
            f"{what}_window = {window!r}: must be two phases (start, end) in [0, 1]"
        ) from None
    if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 <= lo < hi <= 1.0):
        raise ValueError(
            f"{what}_window = {window!r}: needs 0 <= start < end <= 1 (the phase sigma)"
        )


def box_bounds(d_max: float, sign: str = "both") -> tuple[float, float]:
    """(lo, hi) of the per-joint interval of the box ("all-joints": of the segment's t D)."""
    return {
        "both": (-d_max, d_max),
        "positive": (0.0, d_max),
        "negative": (-d_max, 0.0),
        "all-joints": (0.0, d_max),
        "all-joints-both": (-d_max, d_max),
    }[sign]


def worst_shift(a_sum, a_l1, lo: float, hi: float, sign: str):
    """The worst of a . d over the set, from sum(a) and |a|_1 (or their smoothed values):
    c sum(a) - r |a|_1 for a box; for the segment t D 1, min(0, D sum(a)), written as
    c sum(a) - r |sum(a)| with the same c, r (a_l1 is then |sum(a)|)."""
    c, r = 0.5 * (lo + hi), 0.5 * (hi - lo)
    return c * a_sum - r * a_l1


def contact_rows(F, Fu, mu: float, min_normal_force: float):
    """(b, a): the contact rows at u + 0, b (3, n) and a (3, 4, n), for reactions F (2, n)
    and Fu (2, 4, n): normal force above the minimum, then the two sides of the cone."""
    F = np.asarray(F, dtype=float)
    Fu = np.asarray(Fu, dtype=float)
    b = np.stack([F[1] - min_normal_force, mu * F[1] - F[0], mu * F[1] + F[0]])
    a = np.stack([Fu[1], mu * Fu[1] - Fu[0], mu * Fu[1] + Fu[0]])
    return b, a


def worst_rows(F, Fu, lo, hi, mu: float, min_normal_force: float, sign: str = "both"):
    """The worst value over the set of d of each contact row (3, n) [N], exact."""
    b, a = contact_rows(F, Fu, mu, min_normal_force)
    a_sum = a.sum(axis=1)
    a_l1 = np.abs(a_sum) if sign in SEGMENTS else np.abs(a).sum(axis=1)
    return b + worst_shift(a_sum, a_l1, lo, hi, sign)


def corners(lo: float, hi: float, sign: str = "both") -> np.ndarray:
    """The corners of the set: 16 of [lo, hi]^4 (16, 4), or the segment's 2 (2, 4)."""
    if sign in SEGMENTS:
        return np.array([[lo] * 4, [hi] * 4], dtype=float)
    return np.array(list(itertools.product((lo, hi), repeat=4)), dtype=float)


def worst_friction_ratio(F, Fu, lo: float, hi: float, sign: str = "both") -> np.ndarray:
    """max over the corners of |F_x| / F_y at each node (inf where some corner has F_y <= 0)."""
    F = np.asarray(F, dtype=float)
    Fu = np.asarray(Fu, dtype=float)
    Fd = F[:, None, :] + np.einsum("ijn,kj->ikn", Fu, corners(lo, hi, sign))
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(Fd[1] > 0, np.abs(Fd[0]) / Fd[1], np.inf)
    return ratio.max(axis=0)


def bezier(beta: np.ndarray, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """h_d(s) (4, n) and dh_d/ds (4, n) of the Bezier coefficients beta (4, M+1)."""
    M = beta.shape[1] - 1
    s = np.asarray(s, dtype=float)
    k = np.arange(M + 1)[:, None]
    binom = np.array([math.comb(M, int(j)) for j in k.ravel()], dtype=float)[:, None]
    basis = binom * s**k * (1 - s) ** (M - k)
    k1 = np.arange(M)[:, None]
    binom1 = np.array([math.comb(M - 1, int(j)) for j in k1.ravel()], dtype=float)[:, None]
    dbasis = binom1 * s**k1 * (1 - s) ** (M - 1 - k1)
    return beta @ basis, M * np.diff(beta, axis=1) @ dbasis


def orbit_states(gait, orbit: dict | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(q, dq) (5, n) at the nodes of the gait's orbit (gait.orbit(): the 65-node check)."""
    o = orbit or gait.orbit()
    span = gait.theta_minus - gait.theta_plus
    h, dh = bezier(gait.beta, o["sigma"])
    q = np.vstack([o["theta"], h])
    dq = np.vstack([np.ones_like(o["theta"]), dh / span]) * o["theta_dot"]
    return q, dq


def robust_margins(
    gait,
    d_max: float,
    sign: str = "both",
    window=(0.0, 1.0),
    *,
    mu: float = 0.7,
    min_normal_force: float = 20.0,
) -> dict:
    """The contact margins of `gait` on its 65-node orbit under u + d, d in the box, at the
    nodes whose phase sigma lies in `window`: the worst normal force and friction row [N]
    (>= 0: holds for every d in the box), the worst friction ratio and where it binds."""
    check_option(d_max, sign, window)
    lo, hi = box_bounds(float(d_max), sign)
    o = gait.orbit()
    q, dq = orbit_states(gait, o)
    affine = gait.library["rabbit_stance_reaction_affine"]
    Fu = np.stack([affine(q[:, j], dq[:, j], np.zeros(4))[1] for j in range(q.shape[1])], -1)
    F = np.vstack([o["fx"], o["fy"]])
    inside = (o["sigma"] >= window[0] - 1e-12) & (o["sigma"] <= window[1] + 1e-12)
    rows = worst_rows(F[:, inside], Fu[:, :, inside], lo, hi, mu, 0.0, sign)
    ratio = worst_friction_ratio(F[:, inside], Fu[:, :, inside], lo, hi, sign)
    sig = o["sigma"][inside]
    fn = rows[0]
    friction = rows[1:].min(axis=0)
    return {
        "box": [lo, hi],
        "sign": sign,
        "window": [float(window[0]), float(window[1])],
        "nodes": int(inside.sum()),
        "min_normal_force": float(fn.min()),
        "normal_force_margin": float(fn.min() - min_normal_force),
        "friction_margin": float(friction.min()),
        "max_friction_ratio": float(ratio.max()),
        "binding_phase": float(sig[np.argmin(np.minimum(fn - min_normal_force, friction))]),
        "valid": bool(fn.min() >= min_normal_force and friction.min() >= 0),
    }


def target_option(meta: dict) -> tuple[float, str, tuple[float, float]] | None:
    """(d_max, sign, window) stored in a gait or family file's target, or None (off)."""
    t = (meta or {}).get("target") or {}
    d = t.get("robust_torque") or 0.0
    if not d:
        return None
    window = tuple(t.get("robust_torque_window", (0.0, 1.0)))
    return float(d), t.get("robust_torque_sign", "both"), window


def report(found, option, n_per_segment: int = 16) -> dict:
    """The robust margins of a Gait, or of a GaitFamily's members and of its pace knob
    sampled n_per_segment times per segment (the worst point), for option (d_max, sign,
    window)."""
    d_max, sign, window = option
    if not hasattr(found, "members"):
        return robust_margins(found, d_max, sign, window)
    members = [
        {"speed": float(v), **robust_margins(g, d_max, sign, window)}
        for v, g in zip(found.speeds, found.members)
    ]
    paces = np.unique(
        np.concatenate(
            [np.linspace(a, b, n_per_segment + 1) for a, b in zip(found.speeds, found.speeds[1:])]
        )
    )
    scan = [robust_margins(found.gait([p, 0.0, 0.0]), d_max, sign, window) for p in paces]
    worst = min(
        range(len(scan)),
        key=lambda i: min(scan[i]["normal_force_margin"], scan[i]["friction_margin"]),
    )
    return {
        "box": members[0]["box"],
        "sign": sign,
        "window": members[0]["window"],
        "members": members,
        "scan": {
            "points": len(paces),
            "all_valid": all(s["valid"] for s in scan),
            "invalid_paces": [float(p) for p, s in zip(paces, scan) if not s["valid"]],
            "worst_pace": float(paces[worst]),
            "min_normal_force": min(s["min_normal_force"] for s in scan),
            "friction_margin": min(s["friction_margin"] for s in scan),
            "max_friction_ratio": max(s["max_friction_ratio"] for s in scan),
        },
    }
