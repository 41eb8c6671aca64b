/* rabbit_walk_robust.c -- the low level's robustness, on the controller's model at the
 * measured state: the generalized-momentum disturbance observer (De Luca and Mattone 2003)
 * and the contact-constrained torques (the torque filter of rabbit_torque_filter.h; where
 * only the torque limit binds, the outputs' metric of rabbit_torque_box.h) with anti-windup,
 * which together make the torque the plant applies over a tick. */
#include "rabbit_torque_box.h"
#include "rabbit_torque_filter.h"
#include "rabbit_walk_internal.h"

/* The stance reaction F = F0 + Fu u of the controller's model at x with the joint
 * disturbance tau (Fu column-major 2 x 4). */
static int reaction_affine(rabbit_walk* w, const double* x, const double* tau, double* F0,
                           double* Fu) {
  const double** arg = w->work.arg;
  arg[RABBIT_STANCE_REACTION_AFFINE_ARG_Q] = x;
  arg[RABBIT_STANCE_REACTION_AFFINE_ARG_DQ] = x + 5;
  arg[RABBIT_STANCE_REACTION_AFFINE_ARG_TAU_DIST] = tau;
  rabbit_wi_clear_res(w, RABBIT_STANCE_REACTION_AFFINE_N_OUT);
  w->work.res[RABBIT_STANCE_REACTION_AFFINE_RES_F0] = F0;
  w->work.res[RABBIT_STANCE_REACTION_AFFINE_RES_FU] = Fu;
  return rabbit_wi_call(w, RABBIT_WALK_FN_REACTION_AFFINE);
}

/* B u with B = (dphi/dq)^T, phi = (q2 - q1, q3 - q2, q3 - q4, q4 - q5). */
static void input_map(const double* u, double* Bu) {
  Bu[0] = -u[0];
  Bu[1] = u[0] - u[1];
  Bu[2] = u[1] + u[2];
  Bu[3] = u[3] - u[2];
  Bu[4] = -u[3];
}

/* The observer at the tick start (state x at time t): r = K_O (p - p0 - I), with
 * I += h (B u_applied + n + r) over the tick just ended (B u and n by the trapezoid of the
 * tick's ends, r of its start: r contracts by 1 - K_O h a tick toward B tau_dist), and
 * dhat from r = B dhat + c a: a stance foot accelerating at ddx_f adds -c ddx_f to the
 * pinned model's residual (c = M dx_com/dq), which no joint torque can make (1^T B = 0,
 * 1^T c = -M y_com), so it is taken off before B^+. (Re)started with r = 0. */
static int observer_update(rabbit_walk* w, const double* x) {
  rabbit_walk_data* d = &w->data;
  const double K = w->model.cfg.observer_gain;
  const double** arg = w->work.arg;
  double n[5], p[5], c[5], rb[5], u_end[RABBIT_NU], Bu_end[5], sr = 0.0, sc = 0.0, h;
  int i, rc;
  arg[RABBIT_MOMENTUM_RATE_FREE_ARG_Q] = x;
  arg[RABBIT_MOMENTUM_RATE_FREE_ARG_DQ] = x + 5;
  rabbit_wi_clear_res(w, RABBIT_MOMENTUM_RATE_FREE_N_OUT);
  w->work.res[RABBIT_MOMENTUM_RATE_FREE_RES_N] = n;
  w->work.res[RABBIT_MOMENTUM_RATE_FREE_RES_P] = p;
  w->work.res[RABBIT_MOMENTUM_RATE_FREE_RES_C] = c;
  if ((rc = rabbit_wi_call(w, RABBIT_WALK_FN_MOMENTUM_RATE)) != 0) return rc;
  if (!d->obs_ready) {
    memcpy(d->obs_p0, p, sizeof p);
    memset(d->obs_I, 0, sizeof d->obs_I);
    memset(d->obs_r, 0, sizeof d->obs_r);
    d->obs_ready = 1;
  } else {
    h = d->t - d->obs_t;
    rabbit_wi_plant_torque(w, x + 10, u_end); /* the torque at the tick's end */
    input_map(u_end, Bu_end);
    for (i = 0; i < 5; ++i)
      d->obs_I[i] += h * (0.5 * (d->obs_Bu[i] + Bu_end[i] + d->obs_n[i] + n[i]) + d->obs_r[i]);
    for (i = 0; i < 5; ++i) d->obs_r[i] = K * (p[i] - d->obs_p0[i] - d->obs_I[i]);
  }
  memcpy(d->obs_n, n, sizeof n);
  d->obs_t = d->t;
  /* r = B d + c a: a slide's part a c (1^T B = 0, 1^T c = -M y_com) comes off first */
  for (i = 0; i < 5; ++i) {
    sr += d->obs_r[i];
    sc += c[i];
  }
  for (i = 0; i < 5; ++i) rb[i] = d->obs_r[i] - (sr / sc) * c[i];
  d->dhat[0] = -rb[0];
  d->dhat[1] = -(rb[0] + rb[1]);
  d->dhat[2] = -(rb[3] + rb[4]);
  d->dhat[3] = -rb[4];
  return 0;
}

/* Only the limit acted (the filter's u = clip(cmd)): the torque in the box closest to cmd in
 * the outputs' metric |LgLfy (u - cmd)| instead (rabbit_torque_box.h), if the contact still
 * holds there (else the clipped u stays). */
static int output_metric_clip(rabbit_walk* w, const double* x,
                              const rabbit_torque_filter_params* p, const double* F0,
                              const double* Fu, const double* cmd, double* u) {
  double A[16], v[RABBIT_NU], Ft = F0[0], Fn = F0[1];
  int i, rc;
  if ((rc = rabbit_wi_decoupling(w, x, A)) != 0) return rc;
  if (rabbit_torque_box_lsq(A, cmd, p->limit, v) != RABBIT_TB_SOLVED) return 0;
  for (i = 0; i < RABBIT_NU; ++i) {
    Ft += Fu[2 * i] * v[i];
    Fn += Fu[2 * i + 1] * v[i];
  }
  if (!(Fn >= p->normal_force_min) || (p->mu_c > 0.0 && !(fabs(Ft) <= p->mu_c * Fn))) return 0;
  memcpy(u, v, sizeof v);
  return 0;
}

/* The commanded cmd -> the applied u: the filter, or the limit alone (*st as the filter's). */
static int apply_limits(rabbit_walk* w, const double* x, const double* cmd, double* u, int* st) {
  const rabbit_walk_config* g = &w->model.cfg;
  rabbit_torque_filter_params p;
  double F0[2], Fu[2 * RABBIT_NU];
  int i, rc;
  if (!g->torque_filter) {
    rabbit_wi_applied_torque(&w->model, cmd, u);
    *st = memcmp(u, cmd, RABBIT_NU * sizeof(double)) == 0 ? RABBIT_TF_INACTIVE : RABBIT_TF_CLIPPED;
    return 0;
  }
  memset(&p, 0, sizeof p);
  p.limit = g->torque_limit;
  p.normal_force_min = g->filter_normal_min;
  p.mu_c = g->friction > 0.0 ? g->friction_margin * g->friction : 0.0;
  for (i = 0; i < RABBIT_NU; ++i) p.weight[i] = 1.0;
  if ((rc = reaction_affine(w, x, w->data.dhat, F0, Fu)) != 0) return rc;
  /* st < 0 (a non-finite state; never seen otherwise): u is the clipped command and the
   * fall checks see the state diverge */
  *st = rabbit_torque_filter(&p, F0, Fu, cmd, u, NULL);
  return *st == RABBIT_TF_CLIPPED ? output_metric_clip(w, x, &p, F0, Fu, cmd, u) : 0;
}

/* The step's peaks of the commanded and applied torque, and a tick where the filter acted. */
static void count(rabbit_walk* w, const double* cmd, const double* u, int st) {
  rabbit_walk_stats* s = &w->data.stats;
  int i;
  for (i = 0; i < RABBIT_NU; ++i) {
    s->peak_abs_u_cmd = fmax(s->peak_abs_u_cmd, fabs(cmd[i]));
    s->peak_abs_u = fmax(s->peak_abs_u, fabs(u[i]));
  }
  if (st == RABBIT_TF_ACTIVE || st == RABBIT_TF_INFEASIBLE) s->filter_ticks += 1;
}

/* The applied torque u from x on: the plant gets clip(clip(u(t)) + u_hold) over the tick,
 * u_hold = u - clip(x[10:14]) held (0 when neither the filter nor the limit acted). */
static void hold(rabbit_walk* w, const double* x, const double* u) {
  rabbit_walk_data* d = &w->data;
  double c[RABBIT_NU];
  int i;
  rabbit_wi_applied_torque(&w->model, x + 10, c);
  d->holding = 0;
  for (i = 0; i < RABBIT_NU; ++i) {
    d->u_hold[i] = u[i] - c[i];
    d->holding |= d->u_hold[i] != 0.0;
  }
  memcpy(d->u_applied, u, RABBIT_NU * sizeof(double));
  input_map(u, d->obs_Bu);
}

int rabbit_wi_low_level_torque(rabbit_walk* w, double* x, int* changed) {
  rabbit_walk_data* d = &w->data;
  double cmd[RABBIT_NU], u[RABBIT_NU];
  int i, st, rc;
  *changed = 0;
  if (!w->model.cfg.torque_filter && !(w->model.cfg.observer_gain > 0.0)) return 0;
  if (w->model.cfg.observer_gain > 0.0 && (rc = observer_update(w, x)) != 0) return rc;
  for (i = 0; i < RABBIT_NU; ++i) cmd[i] = x[10 + i] - d->dhat[i];
  if ((rc = apply_limits(w, x, cmd, u, &st)) != 0) return rc;
  count(w, cmd, u, st);
  if (w->model.cfg.torque_filter && st != RABBIT_TF_INACTIVE) {
    /* anti-windup: the integrated u restarts from the applied torque */
    for (i = 0; i < RABBIT_NU; ++i) x[10 + i] = u[i] + d->dhat[i];
    *changed = RABBIT_WI_CHANGED_X;
  }
  hold(w, x, u);
  if (d->holding) *changed |= RABBIT_WI_CHANGED_TORQUE;
  return 0;
}

int rabbit_wi_low_level_after_impact(rabbit_walk* w, double* x) {
  double u[RABBIT_NU];
  int st, rc;
  if (!w->model.cfg.torque_filter) return 0;
  if ((rc = apply_limits(w, x, x + 10, u, &st)) != 0) return rc; /* dhat = 0: just reset */
  count(w, x + 10, u, st);
  if (st == RABBIT_TF_INACTIVE) return 0;
  memcpy(x + 10, u, sizeof u); /* anti-windup, as at a tick start */
  hold(w, x, u);
  return 0;
}

int rabbit_wi_held_reaction(rabbit_walk* w, const double* x, double* grf) {
  const rabbit_walk_data* d = &w->data;
  double F0[2], Fu[2 * RABBIT_NU];
  int i, rc;
  if ((rc = reaction_affine(w, x, d->tau, F0, Fu)) != 0) return rc;
  grf[0] = F0[0];
  grf[1] = F0[1];
  for (i = 0; i < RABBIT_NU; ++i) {
    grf[0] += Fu[2 * i] * d->u_applied[i];
    grf[1] += Fu[2 * i + 1] * d->u_applied[i];
  }
  return 0;
}

void rabbit_wi_low_level_impact(rabbit_walk* w) {
  w->data.obs_ready = 0; /* reset: the observer restarts from the post-impact state */
  w->data.holding = 0;
  memset(w->data.dhat, 0, sizeof w->data.dhat);
}
