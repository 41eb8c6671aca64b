"""Independent numpy references for the VHC / HZD tests (test_vhc, test_speed_map, test_gait_api).

Written from SPEC sections 3-5 alone, not from codegen/: Bezier polynomials, the constraint
manifold q = Phi(theta), the outputs y = h0(q) - h_d(sigma) and, for the closed loop, an
input-output linearizing controller u = (LgLf y)^-1 (-Lf2y - Kp y - Kd dy) on the compiled
model (rabbit.Model: D, C dq + G, forward dynamics, impact map). A walk integrates single
support with scipy's DOP853 and stops at the real guard (swing foot y = 0 moving down),
located by scipy's event search on the dense output, then applies the model's impact map.
"""

from __future__ import annotations

from dataclasses import dataclass
from math import comb

import numpy as np
from conftest import position
from scipy.integrate import quad, solve_ivp

# ---------------------------------------------------------------- Bezier VHCs (SPEC section 4)


def bezier(beta: np.ndarray, s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """h(s), dh/ds, d2h/ds2 of h(s) = sum_k beta_k C(M,k) s^k (1-s)^(M-k) (4-vectors)."""
    beta = np.asarray(beta, dtype=float)
    M = beta.shape[1] - 1

    def basis(n: int) -> np.ndarray:
        return np.array([comb(n, k) * s**k * (1 - s) ** (n - k) for k in range(n + 1)])

    d1 = M * np.diff(beta, axis=1)
    d2 = (M - 1) * np.diff(d1, axis=1)
    return beta @ basis(M), d1 @ basis(M - 1), d2 @ basis(M - 2)


def phase_limits(beta) -> tuple[float, float]:
    """(theta+, theta-) of an impact-invariant beta: theta+ = beta[3, M], theta- = beta[3, 0]."""
    return float(beta[3, -1]), float(beta[3, 0])


def desired(theta: float, beta) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """h_d and its first two derivatives with respect to theta (sigma not clipped)."""
    tp, tm = phase_limits(beta)
    span = tm - tp
    h, dh, ddh = bezier(beta, (theta - tp) / span)
    return h, dh / span, ddh / span**2


def manifold(theta: float, beta) -> tuple[np.ndarray, np.ndarray]:
    """q = Phi(theta) and Phi'(theta)."""
    h, dh, _ = desired(theta, beta)
    return np.r_[theta, h], np.r_[1.0, dh]


def outputs(q, dq, beta) -> tuple[np.ndarray, np.ndarray]:
    """y = q2..5 - h_d(q1), dy = dq2..5 - h_d'(q1) dq1."""
    q, dq = np.asarray(q, dtype=float), np.asarray(dq, dtype=float)
    h, dh, _ = desired(q[0], beta)
    return q[1:] - h, dq[1:] - dh * dq[0]


def orbit_pre_impact_state(model, beta, zeta_minus: float) -> tuple[np.ndarray, np.ndarray]:
    """(q-, dq-) on the manifold at theta- with xi2 = 1^T D dq = sqrt(2 zeta-)."""
    _, tm = phase_limits(beta)
    q, dphi = manifold(tm, beta)
    inertia = float(np.ones(5) @ model.mass_matrix(q) @ dphi)
    return q, dphi * np.sqrt(2.0 * zeta_minus) / inertia


def free_data(beta) -> tuple[np.ndarray, np.ndarray]:
    """(q-, interior columns beta_2..beta_{M-1}): q- = (theta-, beta_M) (SPEC section 4)."""
    beta = np.asarray(beta, dtype=float)
    return np.r_[beta[3, 0], beta[:, -1]], beta[:, 2:-1].copy()


def relabel(x) -> np.ndarray:
    """q -> (q5, q4, q3, q2, q1) (SPEC section 3)."""
    return np.asarray(x, dtype=float)[::-1].copy()


# ---------------------------------------------------------------- poses on the guard


def guard_pose(p, q1: float, q2: float, q3: float, q4: float, q5_near: float) -> np.ndarray:
    """q- with the swing tibia angle q5 (branch nearest q5_near) that puts the foot at y = 0.

    foot_y = l_t sin q1 + l_f sin q2 - l_f sin q4 - l_t sin q5 (SPEC section 3).
    """
    lt, lf = p.tibia.length, p.femur.length
    s5 = (lt * np.sin(q1) + lf * np.sin(q2) - lf * np.sin(q4)) / lt
    if abs(s5) > 1:
        raise ValueError("the swing foot cannot reach the ground")
    branches = np.array([np.arcsin(s5), np.pi - np.arcsin(s5)])
    return np.array([q1, q2, q3, q4, branches[np.argmin(np.abs(branches - q5_near))]])


def leg_angles(p, foot, hip, knee_sign: float) -> tuple[float, float]:
    """(tibia, femur) absolute angles of a leg from its foot to the hip (two-link IK)."""
    lt, lf = p.tibia.length, p.femur.length
    v = np.asarray(hip, dtype=float) - np.asarray(foot, dtype=float)
    d = np.hypot(*v)
    gamma = np.arccos((lt**2 + d**2 - lf**2) / (2 * lt * d))
    tibia = np.arctan2(v[1], -v[0]) + knee_sign * gamma
    knee = np.asarray(foot) + lt * np.array([-np.cos(tibia), np.sin(tibia)])
    w = np.asarray(hip) - knee
    return float(tibia), float(np.arctan2(w[1], -w[0]))


def pose_from_points(p, hip, step_length: float, torso: float) -> np.ndarray:
    """q- with the stance foot at 0, the swing foot at (step_length, 0), both knees on the side
    (knee_sign = +1) of the committed gaits."""
    q1, q2 = leg_angles(p, (0.0, 0.0), hip, +1.0)
    q5, q4 = leg_angles(p, (step_length, 0.0), hip, +1.0)
    return np.array([q1, q2, torso, q4, q5])


def shifted_interior(beta_nom, q_minus) -> np.ndarray:
    """Interior columns of beta_nom moved with the end columns (k/M blend of their changes)."""
    q_nom, interior = free_data(beta_nom)
    M = np.asarray(beta_nom).shape[1] - 1
    d_end = q_minus[1:] - q_nom[1:]
    d_start = relabel(q_minus)[1:] - relabel(q_nom)[1:]
    return np.array(
        [interior[:, k - 2] + (1 - k / M) * d_start + (k / M) * d_end for k in range(2, M)]
    ).T


def swing_foot_height(p, q) -> float:
    return float(position(p, "foot_sw", q)[1])


# ---------------------------------------------------------------- HZD by adaptive quadrature


def impact_delta(model, beta) -> float:
    """delta = 1^T D(q+) dq+ / 1^T D(q-) dq- on the manifold (any dtheta- > 0)."""
    _, tm = phase_limits(beta)
    q, dphi = manifold(tm, beta)
    imp = model.impact_map(q, dphi)
    return model.angular_momentum(imp.q_plus, imp.dq_plus) / model.angular_momentum(q, dphi)


def zero_dynamics_work(model, beta):
    """W(theta) = int_{theta+}^{theta} I kappa2, I = 1^T D(Phi) Phi', kappa2 = -1^T G(Phi).

    Returns (W as a callable of theta (dense output of DOP853), I as a callable).
    """
    tp, tm = phase_limits(beta)

    def inertia(theta):
        q, dphi = manifold(theta, beta)
        return float(np.ones(5) @ model.mass_matrix(q) @ dphi)

    def kappa2(theta):
        return -float(np.sum(model.gravity_vector(manifold(theta, beta)[0])))

    sol = solve_ivp(
        lambda th, _w: [inertia(th) * kappa2(th)],
        (tp, tm),
        [0.0],
        method="DOP853",
        rtol=1e-13,
        atol=1e-10,
        dense_output=True,
    )
    return (lambda theta: float(sol.sol(theta)[0])), inertia


def hzd_reference(model, beta) -> dict:
    """Fixed point of the HZD by adaptive integration (scipy), from SPEC section 5 alone.

    zeta- = W(theta-) / (1 - delta^2); T = int I / sqrt(2 (delta^2 zeta- + W)) dtheta (QUADPACK).
    """
    tp, tm = phase_limits(beta)
    W, inertia = zero_dynamics_work(model, beta)
    W_minus = W(tm)
    delta2 = impact_delta(model, beta) ** 2
    zeta_minus = W_minus / (1 - delta2)
    zeta_plus = delta2 * zeta_minus

    def dt_dtheta(theta):
        return inertia(theta) / np.sqrt(2 * (zeta_plus + W(theta)))

    step_time = quad(dt_dtheta, tp, tm, epsabs=0, epsrel=1e-12, limit=200)[0]
    step_length = float(position(model.params, "foot_sw", manifold(tm, beta)[0])[0])
    return {
        "W_minus": W_minus,
        "delta2": delta2,
        "zeta_minus": zeta_minus,
        "step_time": step_time,
        "step_length": step_length,
        "speed": step_length / step_time,
    }


# ---------------------------------------------------------------- closed-loop walk


@dataclass(frozen=True)
class StepResult:
    step_time: float  # [s] from the previous impact (or start) to this impact
    step_length: float  # swing-foot x at impact [m]
    zeta_minus: float  # (1^T D q dq)^2 / 2 just before impact
    max_abs_y: float  # max |y| at the integrator's output points during the step
    q_minus: np.ndarray
    dq_minus: np.ndarray

    @property
    def speed(self) -> float:
        return self.step_length / self.step_time


class IOLinearizingWalker:
    """u = (LgLf y)^-1 (-Lf2y - Kp y - Kd dy) on the compiled model, DOP853, guard events."""

    def __init__(self, model, beta, kp: float = 400.0, kd: float = 40.0, rtol: float = 1e-11):
        self.model = model
        self.beta = np.asarray(beta, dtype=float)
        self.kp, self.kd, self.rtol = kp, kd, rtol
        self.B = model.input_matrix

    def control(self, q, dq) -> np.ndarray:
        D = self.model.mass_matrix(q)
        h = self.model.bias(q, dq)
        hd, dhd, ddhd = desired(q[0], self.beta)
        H = np.hstack([-dhd[:, None], np.eye(4)])
        y = q[1:] - hd
        dy = H @ dq
        # ddy = H ddq - h_d'' dq1^2, ddq = D^-1 (B u - h)
        lgl = H @ np.linalg.solve(D, self.B)
        lf2 = H @ np.linalg.solve(D, -h) - ddhd * dq[0] ** 2
        return np.linalg.solve(lgl, -lf2 - self.kp * y - self.kd * dy)

    def rhs(self, _t, x) -> np.ndarray:
        q, dq = x[:5], x[5:]
        return np.r_[dq, self.model.forward_dynamics(q, dq, self.control(q, dq))]

    def guard(self, _t, x) -> float:
        return float(self.model.swing_foot(x[:5], x[5:])[0][1])

    guard.terminal = True
    guard.direction = -1

    def step(self, q, dq, t_max: float = 3.0) -> StepResult:
        """Integrate single support from (q, dq) to the next guard event."""
        sol = solve_ivp(
            self.rhs,
            (0.0, t_max),
            np.r_[q, dq],
            method="DOP853",
            events=self.guard,
            rtol=self.rtol,
            atol=self.rtol,
        )
        if sol.status != 1 or len(sol.t_events[0]) == 0:
            raise AssertionError(f"no impact within {t_max} s: {sol.message}")
        t_imp, x_imp = sol.t_events[0][0], sol.y_events[0][0]
        q_m, dq_m = x_imp[:5], x_imp[5:]
        foot, foot_v = self.model.swing_foot(q_m, dq_m)
        if not (foot[0] > 0 and foot_v[1] < 0):
            raise AssertionError(f"the swing foot struck at x = {foot[0]}, vy = {foot_v[1]}")
        ys = [np.max(np.abs(outputs(x[:5], x[5:], self.beta)[0])) for x in sol.y.T]
        xi2 = self.model.angular_momentum(q_m, dq_m)
        return StepResult(t_imp, float(foot[0]), 0.5 * xi2**2, float(max(ys)), q_m, dq_m)

    def walk(self, q_plus, dq_plus, n_steps: int) -> list[StepResult]:
        """n_steps steps from the post-impact state (q_plus, dq_plus), model impact in between."""
        steps = []
        q, dq = np.asarray(q_plus, dtype=float), np.asarray(dq_plus, dtype=float)
        for _ in range(n_steps):
            s = self.step(q, dq)
            steps.append(s)
            imp = self.model.impact_map(s.q_minus, s.dq_minus)
            q, dq = imp.q_plus, imp.dq_plus
        return steps
