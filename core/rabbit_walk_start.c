/* rabbit_walk_start.c -- a walker's start and state: rabbit_walk_init (validate, bind, the
 * model's derived values, the start on the periodic orbit), rabbit_walk_set_state, and the
 * getters and the external command. */
#include <limits.h>

#include "rabbit_walk_internal.h"

/* Post-impact state on the periodic HZD orbit of beta: q+ = (theta+, beta_0),
 * dq+ = Phi' dtheta+, dtheta+ = sqrt(2 delta2 zeta-) / (1^T D(q+) Phi'); u = u_io. */
static int orbit_start(rabbit_walk* w, const double* beta, double* x) {
  const int M = w->model.M;
  const double th_p = beta[4 * M + 3], th_m = beta[3];
  double d2 = NAN, zeta = NAN, D[25], dphi[5], inertia = 0.0, r, th_dot, zero[RABBIT_WALK_NB_MAX];
  int i, j, rc;
  w->work.arg[RABBIT_WI_GAIT(HZD_ARG_BETA)] = beta;
  rabbit_wi_clear_res(w, RABBIT_WI_GAIT(HZD_N_OUT));
  w->work.res[RABBIT_WI_GAIT(HZD_RES_DELTA2)] = &d2;
  w->work.res[RABBIT_WI_GAIT(HZD_RES_ZETA_MINUS)] = &zeta;
  if ((rc = rabbit_wi_call(w, RABBIT_WALK_FN_HZD)) != 0) return rc;
  if (!(d2 > 0.0 && zeta > 0.0)) {
    snprintf(w->data.fall_detail, sizeof w->data.fall_detail,
             "the start gait has no periodic orbit (delta2 = %g, zeta- = %g)", d2, zeta);
    return RABBIT_WALK_ERR_GAIT;
  }
  x[0] = th_p;
  dphi[0] = 1.0;
  for (i = 0; i < 4; ++i) {
    x[i + 1] = beta[i];
    dphi[i + 1] = M * (beta[4 + i] - beta[i]) / (th_m - th_p);
  }
  w->work.arg[RABBIT_MASS_MATRIX_ARG_Q] = x;
  rabbit_wi_clear_res(w, RABBIT_MASS_MATRIX_N_OUT);
  w->work.res[RABBIT_MASS_MATRIX_RES_D] = D;
  if ((rc = rabbit_wi_call(w, RABBIT_WALK_FN_MASS_MATRIX)) != 0) return rc;
  for (j = 0; j < 5; ++j) {
    r = 0.0;
    for (i = 0; i < 5; ++i) r += D[i + 5 * j];
    inertia += r * dphi[j];
  }
  th_dot = sqrt(2.0 * d2 * zeta) / inertia;
  for (i = 0; i < 5; ++i) x[5 + i] = dphi[i] * th_dot;
  memset(zero, 0, sizeof zero);
  return rabbit_wi_u_io(w, x, x + 5, beta, zero, x + 10);
}

/* The model: cfg validated, the functions of degree M, the derived sizes and gains. */
static int init_model(rabbit_walk* w, const rabbit_walk_config* cfg) {
  rabbit_walk_model* m = &w->model;
  double every;
  int rc;
  m->cfg = *cfg;
  m->M = cfg->M;
  if (rabbit_wi_bind(m, m->M) != 0) {
    snprintf(w->data.fall_detail, sizeof w->data.fall_detail,
             "no generated functions for M = %d", cfg->M);
    return RABBIT_WALK_ERR_DEGREE;
  }
  m->nb = RABBIT_N_BETA(m->M);
  m->nk = cfg->knob_map == RABBIT_WALK_KNOBS_FAMILY ? 3 : 2;
  m->n_chart = cfg->family_n_chart;
  if ((rc = rabbit_wi_check_config(w)) != 0) return rc;
  memcpy(m->gains, cfg->gains, sizeof m->gains);
  m->opts[0] = cfg->eps;
  m->opts[1] = cfg->torque_limit > 0.0 ? cfg->torque_limit : 0.0;
  every = floor(cfg->update_period / cfg->dt + 0.5); /* clamped before the cast: no UB */
  m->every = every < 1.0 ? 1 : every > INT_MAX ? INT_MAX : (int)every;
  m->period = m->every * cfg->dt;
  m->alpha_nom[0] = cfg->alpha1;
  m->alpha_nom[1] = cfg->alpha2;
  return 0;
}

/* The internal high level at its start knobs k0. */
static int init_high_level(rabbit_walk* w) {
  rabbit_walk_data* d = &w->data;
  double F;
  int rc;
  if ((rc = rabbit_walk_knobs(w, d->kc, d->beta_now, &F, d->jac)) != 0) return rc;
  d->speed = F;
  d->v_demand = d->step_demand = F; /* until the caller sets a demand: hold the start speed */
  d->dv_demand = 0.0;
  d->alpha[0] = w->model.alpha_nom[0];
  d->alpha[1] = w->model.alpha_nom[1];
  d->sh_v1 = d->sh_v = d->ref_v = d->speed;
  memcpy(d->kf, d->kc, sizeof d->kf);
  memcpy(d->k_cmd, d->kc, sizeof d->kc);
  memcpy(d->k_from, d->kc, sizeof d->kc);
  d->log_psi = d->log_alpha[0] = d->log_alpha[1] = d->log_v_des = d->log_y_norm = 0.0;
  return rabbit_wi_set_prediction(w);
}

int rabbit_walk_init(rabbit_walk* w, const rabbit_walk_config* cfg, const double* x0) {
  rabbit_walk_data* d = &w->data;
  int rc;
  memset(w, 0, sizeof *w);
  if ((rc = init_model(w, cfg)) != 0) return rc;
  memcpy(d->kc, cfg->k0, sizeof d->kc);
  if (cfg->high_level != RABBIT_WALK_HL_INTERNAL) {
    if (x0) return rabbit_walk_set_state(w, 0.0, x0, cfg->beta_nom, NULL, 0, 0.0, 1);
    if ((rc = orbit_start(w, cfg->beta_nom, d->x)) != 0) return rc;
    return rabbit_walk_set_state(w, 0.0, d->x, cfg->beta_nom, NULL, 0, 0.0, 1);
  }
  if ((rc = init_high_level(w)) != 0) return rc;
  if (x0) {
    memcpy(d->x, x0, sizeof d->x);
  } else if ((rc = orbit_start(w, d->beta_now, d->x)) != 0) {
    return rc;
  }
  return rabbit_walk_set_state(w, 0.0, d->x, d->beta_now, NULL, 0, 0.0, 1);
}

int rabbit_walk_set_state(rabbit_walk* w, double t, const double* x, const double* beta,
                          const double* dbeta, int step, double t_step_start, int complete) {
  rabbit_walk_data* d = &w->data;
  const size_t nb = (size_t)w->model.nb * sizeof(double);
  int rc;
  memmove(d->x, x, sizeof d->x);
  memmove(d->beta, beta, nb);
  if (dbeta)
    memmove(d->dbeta, dbeta, nb);
  else
    memset(d->dbeta, 0, sizeof d->dbeta);
  memset(d->tau, 0, sizeof d->tau);
  d->disturbed = 0;
  d->t0 = d->t = t;
  d->k = 0;
  d->step = step;
  d->t_step_start = t_step_start;
  d->complete = complete;
  d->impacted = 0;
  d->done = 0;
  d->fall_cause = RABBIT_WALK_FALL_NONE;
  d->fall_detail[0] = '\0';
  d->n_records = 0;
  d->awaiting = 0;
  d->hl_k = 0;
  rabbit_wi_stats_reset(&d->stats);
  rabbit_wi_contact_new_step(w); /* the stance foot at rest: stuck */
  memset(d->tau_seen, 0, sizeof d->tau_seen);
  if ((rc = rabbit_wi_observe(w, d->x, d->beta, d->dbeta, &d->mon)) != 0) return rc;
  rabbit_wi_stats_add(w, d->x + 10, &d->mon);
  d->sample_due = 1;
  rabbit_wi_check_fall(w, 1);
  return 0;
}

/* ---- state */

void rabbit_walk_peek(const rabbit_walk* w, rabbit_walk_sample* s) { rabbit_wi_fill_sample(w, s); }

void rabbit_walk_get_state(const rabbit_walk* w, double* t, double* x, double* beta,
                           double* dbeta, double* tau, int* step, double* t_step_start,
                           int* complete, long* ticks) {
  const rabbit_walk_data* d = &w->data;
  const size_t nb = (size_t)w->model.nb * sizeof(double);
  if (t) *t = d->t;
  if (x) memcpy(x, d->x, sizeof d->x);
  if (beta) memcpy(beta, d->beta, nb);
  if (dbeta) memcpy(dbeta, d->dbeta, nb);
  if (tau) memcpy(tau, d->tau, sizeof d->tau);
  if (step) *step = d->step;
  if (t_step_start) *t_step_start = d->t_step_start;
  if (complete) *complete = d->complete;
  if (ticks) *ticks = d->ticks;
}

int rabbit_walk_fall(const rabbit_walk* w, double* time, int* step, const char** detail) {
  if (time) *time = w->data.fall_time;
  if (step) *step = w->data.fall_step;
  if (detail) *detail = w->data.fall_detail;
  return w->data.fall_cause;
}

void rabbit_walk_command(rabbit_walk* w, const double* beta, const double* dbeta,
                         const double* tau) {
  rabbit_walk_data* d = &w->data;
  const size_t nb = (size_t)w->model.nb * sizeof(double);
  if (beta) memcpy(d->beta, beta, nb);
  if (dbeta) memcpy(d->dbeta, dbeta, nb);
  if (tau) memcpy(d->tau, tau, sizeof d->tau);
}
