/* rabbit_walk_robust.c -- the low level's robustness: contact-constrained torques (the
 * torque filter of rabbit_torque_filter.h, on the controller's model) with anti-windup. */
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

int rabbit_wi_filter_torque(rabbit_walk* w, double* x, int* changed) {
  static const double zero[RABBIT_NU] = {0.0, 0.0, 0.0, 0.0};
  const rabbit_walk_config* g = &w->model.cfg;
  rabbit_walk_stats* s = &w->data.stats;
  rabbit_torque_filter_params p;
  double F0[2], Fu[2 * RABBIT_NU], u[RABBIT_NU];
  int i, st, rc;
  *changed = 0;
  if (!g->torque_filter) return 0;
  memset(&p, 0, sizeof p);
  p.limit = g->torque_limit;
  p.normal_force_min = g->filter_normal_min;
  p.mu_c = g->friction > 0.0 ? g->friction_margin * g->friction : 0.0;
  for (i = 0; i < RABBIT_NU; ++i) p.weight[i] = 1.0;
  if ((rc = reaction_affine(w, x, zero, F0, Fu)) != 0) return rc;
  st = rabbit_torque_filter(&p, F0, Fu, x + 10, u, NULL);
  /* st < 0 (a non-finite state; never seen otherwise): u is the clipped command and the
   * fall checks see the state diverge */
  for (i = 0; i < RABBIT_NU; ++i) {
    s->peak_abs_u_cmd = fmax(s->peak_abs_u_cmd, fabs(x[10 + i]));
    s->peak_abs_u = fmax(s->peak_abs_u, fabs(u[i]));
  }
  if (st == RABBIT_TF_ACTIVE || st == RABBIT_TF_INFEASIBLE) s->filter_ticks += 1;
  if (st == RABBIT_TF_INACTIVE) return 0;
  memcpy(x + 10, u, sizeof u); /* anti-windup: the integrated u restarts from the applied */
  *changed = 1;
  return 0;
}
