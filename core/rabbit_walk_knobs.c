/* rabbit_walk_knobs.c -- low-level glue of the controller: the knob maps (a single gait's
 * characterization, a gait family's spline chart), their validity, u_io and the HZD fixed
 * point. */
#include "rabbit_walk_internal.h"

int rabbit_wi_u_io(rabbit_walk* w, const double* q, const double* dq, const double* beta,
                   const double* dbeta, double* u) {
  const double** arg = w->work.arg;
  arg[RABBIT_WI_CTL(U_IO_ARG_Q)] = q;
  arg[RABBIT_WI_CTL(U_IO_ARG_DQ)] = dq;
  arg[RABBIT_WI_CTL(U_IO_ARG_BETA)] = beta;
  arg[RABBIT_WI_CTL(U_IO_ARG_DBETA)] = dbeta;
  arg[RABBIT_WI_CTL(U_IO_ARG_GAINS)] = w->model.gains;
  rabbit_wi_clear_res(w, RABBIT_WI_CTL(U_IO_N_OUT));
  w->work.res[RABBIT_WI_CTL(U_IO_RES_U)] = u;
  return rabbit_wi_call(w, RABBIT_WALK_FN_U_IO);
}

int rabbit_wi_decoupling(rabbit_walk* w, const double* x, double* A) {
  const double** arg = w->work.arg;
  arg[RABBIT_WI_CTL(U_IO_ARG_Q)] = x;
  arg[RABBIT_WI_CTL(U_IO_ARG_DQ)] = x + 5;
  arg[RABBIT_WI_CTL(U_IO_ARG_BETA)] = w->data.beta;
  arg[RABBIT_WI_CTL(U_IO_ARG_DBETA)] = w->data.dbeta;
  arg[RABBIT_WI_CTL(U_IO_ARG_GAINS)] = w->model.gains;
  rabbit_wi_clear_res(w, RABBIT_WI_CTL(U_IO_N_OUT));
  w->work.res[RABBIT_WI_CTL(U_IO_RES_LGLFY)] = A;
  return rabbit_wi_call(w, RABBIT_WALK_FN_U_IO);
}

int rabbit_walk_hzd(rabbit_walk* w, const double* beta, double* step_time, double* delta2) {
  w->work.arg[RABBIT_WI_GAIT(HZD_ARG_BETA)] = beta;
  rabbit_wi_clear_res(w, RABBIT_WI_GAIT(HZD_N_OUT));
  w->work.res[RABBIT_WI_GAIT(HZD_RES_STEP_TIME)] = step_time;
  w->work.res[RABBIT_WI_GAIT(HZD_RES_DELTA2)] = delta2;
  return rabbit_wi_call(w, RABBIT_WALK_FN_HZD);
}

/* c(pace) and dc/dpace of the family spline, pace clipped to the members' range. */
static void family_chart(const rabbit_walk* w, double pace, double* c, double* dc) {
  const rabbit_walk_config* g = &w->model.cfg;
  const int S = g->family_n_segments, n = w->model.n_chart;
  const double lo = g->family_breaks[0], hi = g->family_breaks[S];
  double p = pace < lo ? lo : (pace > hi ? hi : pace), s;
  int i = 0, j;
  while (i < S - 1 && g->family_breaks[i + 1] <= p) ++i;
  s = p - g->family_breaks[i];
  for (j = 0; j < n; ++j) {
    const double a3 = g->family_coeffs[(0 * S + i) * n + j];
    const double a2 = g->family_coeffs[(1 * S + i) * n + j];
    const double a1 = g->family_coeffs[(2 * S + i) * n + j];
    const double a0 = g->family_coeffs[(3 * S + i) * n + j];
    c[j] = ((a3 * s + a2) * s + a1) * s + a0;
    if (dc) dc[j] = (3.0 * a3 * s + 2.0 * a2) * s + a1;
  }
}

/* beta(k) and, if jac is given, dbeta/dk (nb x 3, column-major). */
static int family_beta(rabbit_walk* w, const double* k, double* beta, double* jac) {
  const double** arg = w->work.arg;
  double** res = w->work.res;
  double c[RABBIT_WALK_CHART_MAX], dc[RABBIT_WALK_CHART_MAX];
  if (!jac) { /* beta alone: the cheaper map without the forward-mode Jacobian */
    family_chart(w, k[0], c, NULL);
    arg[RABBIT_WI_GAIT(FAMILY_BETA_ARG_CHART)] = c;
    arg[RABBIT_WI_GAIT(FAMILY_BETA_ARG_OFFSETS)] = k + 1;
    arg[RABBIT_WI_GAIT(FAMILY_BETA_ARG_KNEES)] = w->model.cfg.family_knees;
    rabbit_wi_clear_res(w, RABBIT_WI_GAIT(FAMILY_BETA_N_OUT));
    res[RABBIT_WI_GAIT(FAMILY_BETA_RES_BETA)] = beta;
    return rabbit_wi_call(w, RABBIT_WALK_FN_FAMILY_BETA);
  }
  family_chart(w, k[0], c, dc);
  arg[RABBIT_WI_GAIT(FAMILY_ARG_CHART)] = c;
  arg[RABBIT_WI_GAIT(FAMILY_ARG_CHART_RATE)] = dc;
  arg[RABBIT_WI_GAIT(FAMILY_ARG_OFFSETS)] = k + 1;
  arg[RABBIT_WI_GAIT(FAMILY_ARG_KNEES)] = w->model.cfg.family_knees;
  rabbit_wi_clear_res(w, RABBIT_WI_GAIT(FAMILY_N_OUT));
  res[RABBIT_WI_GAIT(FAMILY_RES_BETA)] = beta;
  res[RABBIT_WI_GAIT(FAMILY_RES_JAC)] = jac;
  return rabbit_wi_call(w, RABBIT_WALK_FN_FAMILY);
}

int rabbit_wi_knob_beta(rabbit_walk* w, const double* k, double* beta) {
  if (w->model.cfg.knob_map == RABBIT_WALK_KNOBS_FAMILY) return family_beta(w, k, beta, NULL);
  w->work.arg[RABBIT_WI_GAIT(CHARACTERIZE_ARG_BETA_C)] = k;
  w->work.arg[RABBIT_WI_GAIT(CHARACTERIZE_ARG_BETA_NOM)] = w->model.cfg.beta_nom;
  rabbit_wi_clear_res(w, RABBIT_WI_GAIT(CHARACTERIZE_N_OUT));
  w->work.res[RABBIT_WI_GAIT(CHARACTERIZE_RES_BETA)] = beta;
  return rabbit_wi_call(w, RABBIT_WALK_FN_CHARACTERIZE);
}

/* The family map: beta(k), F and dF/dk = dF/dbeta dbeta/dk. */
static int family_knobs(rabbit_walk* w, const double* k, double* beta, double* F, double* dF) {
  double jac[RABBIT_WALK_NB_MAX * RABBIT_WALK_NK], dFdb[RABBIT_WALK_NB_MAX];
  const int nb = w->model.nb;
  int rc, i, j;
  if ((rc = family_beta(w, k, beta, jac)) != 0) return rc;
  w->work.arg[RABBIT_WI_GAIT(SPEED_ARG_BETA)] = beta;
  rabbit_wi_clear_res(w, RABBIT_WI_GAIT(SPEED_N_OUT));
  w->work.res[RABBIT_WI_GAIT(SPEED_RES_SPEED)] = F;
  w->work.res[RABBIT_WI_GAIT(SPEED_RES_JAC)] = dFdb;
  if ((rc = rabbit_wi_call(w, RABBIT_WALK_FN_SPEED)) != 0) return rc;
  for (j = 0; j < RABBIT_WALK_NK; ++j) {
    double s = 0.0;
    for (i = 0; i < nb; ++i) s += dFdb[i] * jac[i + nb * j];
    dF[j] = s;
  }
  return 0;
}

int rabbit_walk_knobs(rabbit_walk* w, const double* k, double* beta, double* F, double* dF) {
  double** res = w->work.res;
  if (w->model.cfg.knob_map == RABBIT_WALK_KNOBS_FAMILY) return family_knobs(w, k, beta, F, dF);
  w->work.arg[RABBIT_WI_GAIT(SPEED_CHAR_ARG_BETA_C)] = k;
  w->work.arg[RABBIT_WI_GAIT(SPEED_CHAR_ARG_BETA_NOM)] = w->model.cfg.beta_nom;
  rabbit_wi_clear_res(w, RABBIT_WI_GAIT(SPEED_CHAR_N_OUT));
  res[RABBIT_WI_GAIT(SPEED_CHAR_RES_SPEED)] = F;
  res[RABBIT_WI_GAIT(SPEED_CHAR_RES_JAC)] = dF;
  res[RABBIT_WI_GAIT(SPEED_CHAR_RES_BETA)] = beta;
  return rabbit_wi_call(w, RABBIT_WALK_FN_SPEED_CHAR);
}

void rabbit_wi_knob_physical(const rabbit_walk* w, const double* k, double* phys) {
  double c[RABBIT_WALK_CHART_MAX];
  if (w->model.cfg.knob_map == RABBIT_WALK_KNOBS_FAMILY) {
    family_chart(w, k[0], c, NULL);
    phys[0] = k[0];
    phys[1] = c[3] + k[1];
    phys[2] = c[0] + k[2];
  } else {
    phys[0] = NAN;
    phys[1] = k[0];
    phys[2] = k[1];
  }
}

static int in_domain(const rabbit_walk* w, const double* k) {
  const rabbit_walk_config* g = &w->model.cfg;
  double phys[3];
  if (g->knob_map == RABBIT_WALK_KNOBS_FAMILY) {
    const int S = g->family_n_segments;
    if (!(g->family_breaks[0] <= k[0] && k[0] <= g->family_breaks[S])) return 0;
  }
  rabbit_wi_knob_physical(w, k, phys);
  return g->torso_bounds[0] <= phys[1] && phys[1] <= g->torso_bounds[1] &&
         g->step_bounds[0] <= phys[2] && phys[2] <= g->step_bounds[1];
}

/* On the segment of one knob the start-up march verified (cfg.valid_knob, _range)? */
static int on_valid_segment(const rabbit_walk* w, const double* k) {
  const rabbit_walk_config* g = &w->model.cfg;
  const int i = g->valid_knob, nk = w->model.nk;
  int j;
  if (i < 0 || i >= nk || !(g->valid_range[0] <= k[i] && k[i] <= g->valid_range[1])) return 0;
  for (j = 0; j < nk; ++j)
    if (j != i && k[j] != g->k0[j]) return 0;
  return 1;
}

int rabbit_walk_valid(rabbit_walk* w, const double* k) {
  double beta[RABBIT_WALK_NB_MAX], mask;
  long bits;
  int rc;
  if (!in_domain(w, k)) return 0;
  if (on_valid_segment(w, k)) return 1; /* on the segment the start-up march verified */
  if ((rc = rabbit_wi_knob_beta(w, k, beta)) != 0) return rc;
  w->work.arg[RABBIT_WI_GAIT(MARGINS_ARG_BETA)] = beta;
  w->work.arg[RABBIT_WI_GAIT(MARGINS_ARG_LIMITS)] = w->model.cfg.limits;
  rabbit_wi_clear_res(w, RABBIT_WI_GAIT(MARGINS_N_OUT));
  w->work.res[RABBIT_WI_GAIT(MARGINS_RES_VIOLATIONS)] = &mask;
  if ((rc = rabbit_wi_call(w, RABBIT_WALK_FN_MARGINS)) != 0) return rc;
  bits = (long)floor(mask + 0.5);
  return (bits & (long)w->model.cfg.failure_bits) == 0L;
}
