"""Statistics of a study: survival per class with its 95 % Wilson interval, the magnitude
of 50 % survival (interpolated, and from a logistic fit), speed errors of survivors.

Wilson score interval of k successes in n trials at z = 1.95996 (95 %):
    centre = (p + z^2 / 2n) / (1 + z^2 / n),
    half   = z / (1 + z^2 / n) * sqrt(p (1 - p) / n + z^2 / 4n^2),   p = k / n;
unlike the normal (Wald) interval it stays inside [0, 1] and is not empty at k = 0 or n.
"""

from __future__ import annotations

import math
from collections import Counter

import numpy as np

Z95 = 1.959963984540054
"""The two-sided 95 % quantile of the standard normal distribution."""


def wilson_interval(k: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval (low, high) of k successes in n trials; (nan, nan) for n = 0."""
    if n <= 0:
        return math.nan, math.nan
    if not 0 <= k <= n:
        raise ValueError(f"need 0 <= k <= n, got k = {k}, n = {n}")
    p = k / n
    z2 = z * z
    denom = 1.0 + z2 / n
    centre = (p + z2 / (2 * n)) / denom
    half = z / denom * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n))
    lo = 0.0 if k == 0 else max(0.0, centre - half)  # exact ends: no rounding residue
    hi = 1.0 if k == n else min(1.0, centre + half)
    return lo, hi


def _label(x: float) -> str:
    return f"{x:g}"


def class_table(rows: list[dict]) -> list[dict]:
    """Per class (sorted by its centre): trials, survived, survival_rate, ci95 [low, high],
    fall causes, speed error of the survivors (mean, median, max) [m/s]."""
    by: dict[float, list[dict]] = {}
    for r in rows:
        by.setdefault(float(r["class"]), []).append(r)
    out = []
    for x in sorted(by):
        rs = by[x]
        n = len(rs)
        k = sum(int(r["survived"]) for r in rs)
        lo, hi = wilson_interval(k, n)
        err = np.array([float(r["speed_error"]) for r in rs if int(r["survived"])])
        err = err[np.isfinite(err)]
        causes = Counter(r["fall_cause"] for r in rs if not int(r["survived"]))
        out.append(
            {
                "class": x,
                "label": _label(x),
                "trials": n,
                "survived": k,
                "survival_rate": k / n,
                "ci95": [lo, hi],
                "fall_causes": dict(sorted(causes.items())),
                "speed_error_mean": float(err.mean()) if err.size else math.nan,
                "speed_error_median": float(np.median(err)) if err.size else math.nan,
                "speed_error_max": float(err.max()) if err.size else math.nan,
            }
        )
    return out


INTERPOLATION = (
    "linear interpolation of the class survival rates between the last class, in increasing "
    "order, whose rate is >= 0.5 and the next class, whose rate is < 0.5 (where the rate "
    "first falls through 50 %)"
)


def crossing(table: list[dict], level: float = 0.5) -> dict:
    """Where the class survival rates first fall below `level`: {value, bracket, method}
    (value None, with the reason, when they do not cross)."""
    xs = [t["class"] for t in table]
    ps = [t["survival_rate"] for t in table]
    out = {"level": level, "method": INTERPOLATION, "value": None, "bracket": None}
    if not xs:
        out["reason"] = "no trials"
        return out
    if ps[0] < level:
        out["reason"] = f"the survival rate is below {level:g} already in the smallest class"
        return out
    for j in range(1, len(xs)):
        if ps[j] < level:
            x0, x1, p0, p1 = xs[j - 1], xs[j], ps[j - 1], ps[j]
            out["value"] = x0 + (p0 - level) / (p0 - p1) * (x1 - x0)
            out["bracket"] = [x0, x1]
            return out
    out["reason"] = f"the survival rate stays >= {level:g} up to the largest class"
    return out


def logistic_fit(x: np.ndarray, y: np.ndarray) -> dict:
    """Maximum-likelihood logistic curve P(survive | x) = 1 / (1 + exp(-(a + b x))) fitted
    to the trials (Newton's method); its 50 % point -a / b with a 95 % interval (delta
    method). value None with a reason when
    the data do not determine it (one outcome only, or perfectly separated classes)."""
    out = {
        "method": "maximum-likelihood logistic regression of survived on the class centre "
        "over all trials; value = -a / b",
        "value": None,
    }
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    if x.size == 0 or y.min() == y.max():
        out["reason"] = "all trials have the same outcome"
        return out
    scale = float(np.max(np.abs(x))) or 1.0
    X = np.column_stack([np.ones_like(x), x / scale])
    w = np.zeros(2)
    converged = False
    for _ in range(100):
        p = 1.0 / (1.0 + np.exp(-(X @ w)))
        grad = X.T @ (y - p)
        H = (X * (p * (1 - p))[:, None]).T @ X
        try:
            dw = np.linalg.solve(H, grad)
        except np.linalg.LinAlgError:
            break
        w += dw
        if np.max(np.abs(dw)) < 1e-10:
            converged = True
            break
        if np.max(np.abs(w)) > 1e3:
            break
    if not converged or w[1] == 0:
        out["reason"] = "the fit does not converge (the outcomes are separated by the class)"
        return out
    a, b = float(w[0]), float(w[1]) / scale
    m50 = -a / b
    # delta method: cov(a, b) = H^-1 at the optimum (in scaled units: b_s = b * scale)
    p = 1.0 / (1.0 + np.exp(-(X @ w)))
    cov = np.linalg.inv((X * (p * (1 - p))[:, None]).T @ X)
    g = np.array([-1.0 / w[1], w[0] / w[1] ** 2]) * scale  # d m50 / d (a, b_s)
    se = float(np.sqrt(g @ cov @ g))
    out.update(value=m50, a=a, b=b, ci95=[m50 - Z95 * se, m50 + Z95 * se])
    out["ci_method"] = "delta method on the fit's Fisher information (95 %, normal)"
    return out
