/* rabbit_walk.c -- the closed loop of RABBIT in C (see rabbit_walk.h). Strict C99; links
 * only the generated functions of librabbit and libm; no globals, no allocation. */
#include "rabbit_walk.h"

#include <float.h>
#include <math.h>
#include <stdio.h>
#include <string.h>

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

static int config_error(rabbit_walk* w, const char* what);

/* ================================================================== generated functions */

#define WALK_API_OF(M, FAMILY, FAMILY_BETA)                                             \
  {                                                                                   \
    rabbit_control_m##M##_step, rabbit_control_m##M##_step1, rabbit_control_m##M##_du,     \
        rabbit_control_m##M##_u_io,                                                     \
        rabbit_control_m##M##_monitor,                                                  \
        rabbit_gait_m##M##_hzd, rabbit_gait_m##M##_speed, rabbit_gait_m##M##_margins,   \
        rabbit_gait_m##M##_speed_char, rabbit_gait_m##M##_characterize, FAMILY,         \
        FAMILY_BETA                                                                   \
  }

static int find_api(int M, rabbit_walk_api* api) {
  switch (M) {
#ifdef RABBIT_HAS_M3
    case 3: {
#ifdef RABBIT_HAS_FAMILY_M3
      const rabbit_walk_api a = WALK_API_OF(3, rabbit_gait_m3_family, rabbit_gait_m3_family_beta);
#else
      const rabbit_walk_api a = WALK_API_OF(3, NULL, NULL);
#endif
      *api = a;
      return 0;
    }
#endif
#ifdef RABBIT_HAS_M4
    case 4: {
#ifdef RABBIT_HAS_FAMILY_M4
      const rabbit_walk_api a = WALK_API_OF(4, rabbit_gait_m4_family, rabbit_gait_m4_family_beta);
#else
      const rabbit_walk_api a = WALK_API_OF(4, NULL, NULL);
#endif
      *api = a;
      return 0;
    }
#endif
#ifdef RABBIT_HAS_M5
    case 5: {
#ifdef RABBIT_HAS_FAMILY_M5
      const rabbit_walk_api a = WALK_API_OF(5, rabbit_gait_m5_family, rabbit_gait_m5_family_beta);
#else
      const rabbit_walk_api a = WALK_API_OF(5, NULL, NULL);
#endif
      *api = a;
      return 0;
    }
#endif
#ifdef RABBIT_HAS_M6
    case 6: {
#ifdef RABBIT_HAS_FAMILY_M6
      const rabbit_walk_api a = WALK_API_OF(6, rabbit_gait_m6_family, rabbit_gait_m6_family_beta);
#else
      const rabbit_walk_api a = WALK_API_OF(6, NULL, NULL);
#endif
      *api = a;
      return 0;
    }
#endif
    default:
      return RABBIT_WALK_ERR_DEGREE;
  }
}

static int call(rabbit_walk* w, rabbit_walk_fn f) {
  const rabbit_walk_api* a = &w->api;
  const int i = f == a->step || f == a->step1 || f == a->du ? 0
                : f == a->u_io ? 1
                : f == a->monitor ? 2
                : f == a->hzd ? 3
                : f == a->speed ? 4
                : f == a->margins ? 5
                : f == a->speed_char ? 6
                : f == a->characterize ? 7
                : f == a->family ? 8
                : f == a->family_beta ? 9
                : f == rabbit_impact_map || f == w->plant.impact_map ? 10
                : 11;
  w->calls[i] += 1;
  return f(w->arg, w->res, w->iw, w->w, 0) == 0 ? 0 : RABBIT_WALK_ERR_CALL;
}

const char* rabbit_walk_call_name(int i) {
  switch (i) {
    case 0: return "step";
    case 1: return "u_io";
    case 2: return "monitor";
    case 3: return "hzd";
    case 4: return "speed";
    case 5: return "margins";
    case 6: return "speed_char";
    case 7: return "characterize";
    case 8: return "family";
    case 9: return "family_beta";
    case 10: return "impact_map";
    case 11: return "model";
    default: return NULL;
  }
}

int rabbit_walk_calls(const rabbit_walk* w, long long* counts) {
  memcpy(counts, w->calls, sizeof w->calls);
  return RABBIT_WALK_N_CALLS;
}

static void clear_res(rabbit_walk* w, int n) {
  int i;
  for (i = 0; i < n; ++i) w->res[i] = NULL;
}

static void set_ctl_args(rabbit_walk* w, const double* x, const double* beta,
                         const double* dbeta) {
  w->arg[0] = x;
  w->arg[1] = beta;
  w->arg[2] = dbeta;
  w->arg[3] = w->gains;
  w->arg[4] = w->tau;
  w->arg[5] = w->opts;
}

/* rabbit_control_m<M>_step over h from x with (beta, dbeta, tau): x_next, beta_next and
 * the monitor at x_next (any output may be NULL). */
static int observe(rabbit_walk* w, const double* x, const double* beta, const double* dbeta,
                   rabbit_walk_monitor* m);

/* dx/dt = (dq, plant ddq at the saturated u + tau, the controller's du/dt) at x, beta. */
static int plant_dx(rabbit_walk* w, const double* x, const double* beta, const double* dbeta,
                    double* dx) {
  const double lim = w->cfg.torque_limit;
  double u[RABBIT_NU];
  int i, rc;
  for (i = 0; i < RABBIT_NU; ++i)
    u[i] = lim > 0.0 ? (x[10 + i] > lim ? lim : (x[10 + i] < -lim ? -lim : x[10 + i])) : x[10 + i];
  w->arg[0] = x;
  w->arg[1] = x + 5;
  w->arg[2] = u;
  w->arg[3] = w->tau;
  w->arg[4] = w->plant.params; /* parametric plant: its last input (else unused) */
  clear_res(w, 1);
  w->res[0] = dx + 5;
  if ((rc = call(w, w->plant.forward_dynamics)) != 0) return rc;
  w->arg[0] = x;
  w->arg[1] = beta;
  w->arg[2] = dbeta;
  w->arg[3] = w->gains;
  w->arg[4] = w->opts;
  clear_res(w, 1);
  w->res[0] = dx + 10;
  if ((rc = call(w, w->api.du)) != 0) return rc;
  memcpy(dx, x + 5, 5 * sizeof(double));
  return 0;
}

/* Classical RK4 over h on a plant other than the model (the same scheme as the generated
 * step: beta(t) = beta + dbeta t inside the step). */
static int plant_step(rabbit_walk* w, const double* x, const double* beta, const double* dbeta,
                      double h, double* x_next, double* beta_next, rabbit_walk_monitor* m) {
  double k[4][RABBIT_NX], xs[RABBIT_NX], bs[RABBIT_WALK_NB_MAX], bn[RABBIT_WALK_NB_MAX];
  const double c[4] = {0.0, 0.5, 0.5, 1.0};
  int s, i, rc;
  for (s = 0; s < 4; ++s) {
    for (i = 0; i < RABBIT_NX; ++i) xs[i] = s == 0 ? x[i] : x[i] + c[s] * h * k[s - 1][i];
    for (i = 0; i < w->nb; ++i) bs[i] = beta[i] + dbeta[i] * (c[s] * h);
    if ((rc = plant_dx(w, xs, bs, dbeta, k[s])) != 0) return rc;
  }
  for (i = 0; i < RABBIT_NX; ++i)
    xs[i] = x[i] + h / 6.0 * (k[0][i] + 2.0 * k[1][i] + 2.0 * k[2][i] + k[3][i]);
  for (i = 0; i < w->nb; ++i) bn[i] = beta[i] + dbeta[i] * h;
  if (x_next) memcpy(x_next, xs, sizeof xs);
  if (beta_next) memcpy(beta_next, bn, (size_t)w->nb * sizeof(double));
  return m ? observe(w, xs, bn, dbeta, m) : 0;
}

static int integrate(rabbit_walk* w, const double* x, const double* beta, const double* dbeta,
                     double h, double* x_next, double* beta_next, rabbit_walk_monitor* m) {
  const double n = w->cfg.substeps;
  if (w->has_plant) return plant_step(w, x, beta, dbeta, h, x_next, beta_next, m);
  const int one = n == 1.0, o = one ? 2 : 3; /* step1 has no n input nor n_used output */
  set_ctl_args(w, x, beta, dbeta);
  w->arg[6] = &h;
  w->arg[7] = &n;
  clear_res(w, 11);
  w->res[0] = x_next;
  w->res[1] = beta_next;
  if (m) {
    w->res[o + 0] = m->foot_p;
    w->res[o + 1] = m->foot_v;
    w->res[o + 2] = m->grf;
    w->res[o + 3] = m->hip;
    w->res[o + 4] = m->y;
    w->res[o + 5] = m->dy;
    w->res[o + 6] = m->S_L;
    w->res[o + 7] = &m->V_L;
  }
  return call(w, one ? w->api.step1 : w->api.step);
}

static int monitor(rabbit_walk* w, const double* x, const double* beta, const double* dbeta,
                   rabbit_walk_monitor* m) {
  set_ctl_args(w, x, beta, dbeta);
  clear_res(w, 8);
  w->res[0] = m->foot_p;
  w->res[1] = m->foot_v;
  w->res[2] = m->grf;
  w->res[3] = m->hip;
  w->res[4] = m->y;
  w->res[5] = m->dy;
  w->res[6] = m->S_L;
  w->res[7] = &m->V_L;
  return call(w, w->api.monitor);
}

/* The monitor at x: the controller's errors; on another plant, its foot, reaction, hip. */
static int observe(rabbit_walk* w, const double* x, const double* beta, const double* dbeta,
                   rabbit_walk_monitor* m) {
  double ddq[5], points[10], u[RABBIT_NU];
  const double lim = w->cfg.torque_limit;
  int i, rc = monitor(w, x, beta, dbeta, m);
  if (rc != 0 || !w->has_plant) return rc;
  const double* params = w->plant.params; /* non-NULL: the last input of each function */
  w->arg[0] = x;
  w->arg[1] = x + 5;
  w->arg[2] = params;
  clear_res(w, 2);
  w->res[0] = m->foot_p;
  w->res[1] = m->foot_v;
  if ((rc = call(w, w->plant.swing_foot)) != 0) return rc;
  for (i = 0; i < RABBIT_NU; ++i)
    u[i] = lim > 0.0 ? (x[10 + i] > lim ? lim : (x[10 + i] < -lim ? -lim : x[10 + i])) : x[10 + i];
  w->arg[2] = u;
  w->arg[3] = w->tau;
  w->arg[4] = params;
  clear_res(w, 1);
  w->res[0] = ddq;
  if ((rc = call(w, w->plant.forward_dynamics)) != 0) return rc;
  w->arg[2] = ddq;
  w->arg[3] = params;
  clear_res(w, 1);
  w->res[0] = m->grf;
  if ((rc = call(w, w->plant.stance_force)) != 0) return rc;
  w->arg[0] = x;
  w->arg[1] = params;
  clear_res(w, 2);
  w->res[0] = points;
  if ((rc = call(w, w->plant.kinematics)) != 0) return rc;
  m->hip[0] = points[2]; /* points (2 x 5, column-major): knee_st, hip, head, ... */
  m->hip[1] = points[3];
  return 0;
}

void rabbit_walk_set_plant(rabbit_walk* w, const rabbit_walk_plant* plant) {
  const int par = plant != NULL && plant->params != NULL;
  w->has_plant = plant != NULL && (plant->forward_dynamics != NULL || par);
  w->plant.params = par ? plant->params : NULL;
  if (par) { /* the parametric functions; NULL members: this library's */
    w->plant.forward_dynamics =
        plant->forward_dynamics ? plant->forward_dynamics : rabbit_plant_forward_dynamics;
    w->plant.stance_force = plant->stance_force ? plant->stance_force : rabbit_plant_stance_force;
    w->plant.swing_foot = plant->swing_foot ? plant->swing_foot : rabbit_plant_swing_foot;
    w->plant.kinematics = plant->kinematics ? plant->kinematics : rabbit_plant_kinematics;
    w->plant.impact_map = plant->impact_map ? plant->impact_map : rabbit_plant_impact_map;
    observe(w, w->x, w->beta, w->dbeta, &w->mon);
    return;
  }
  w->plant.forward_dynamics = w->has_plant ? plant->forward_dynamics : rabbit_forward_dynamics;
  w->plant.stance_force = w->has_plant && plant->stance_force ? plant->stance_force : rabbit_stance_force;
  w->plant.swing_foot = w->has_plant && plant->swing_foot ? plant->swing_foot : rabbit_swing_foot;
  w->plant.kinematics = w->has_plant && plant->kinematics ? plant->kinematics : rabbit_kinematics;
  w->plant.impact_map = w->has_plant && plant->impact_map ? plant->impact_map : rabbit_impact_map;
  observe(w, w->x, w->beta, w->dbeta, &w->mon);
}

static int u_io(rabbit_walk* w, const double* q, const double* dq, const double* beta,
                const double* dbeta, double* u) {
  w->arg[0] = q;
  w->arg[1] = dq;
  w->arg[2] = beta;
  w->arg[3] = dbeta;
  w->arg[4] = w->gains;
  clear_res(w, 1);
  w->res[0] = u;
  return call(w, w->api.u_io);
}

int rabbit_walk_hzd(rabbit_walk* w, const double* beta, double* step_time, double* delta2) {
  w->arg[0] = beta;
  clear_res(w, 6);
  w->res[1] = step_time;
  w->res[3] = delta2;
  return call(w, w->api.hzd);
}

/* ================================================================== knob maps */

/* c(pace) and dc/dpace of the family spline, pace clipped to the members' range. */
static void family_chart(const rabbit_walk* w, double pace, double* c, double* dc) {
  const rabbit_walk_config* g = &w->cfg;
  const int S = (int)g->family_n_segments, n = w->n_chart;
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
  double c[RABBIT_WALK_CHART_MAX], dc[RABBIT_WALK_CHART_MAX];
  if (!jac) { /* beta alone: the cheaper map without the forward-mode Jacobian */
    family_chart(w, k[0], c, NULL);
    w->arg[0] = c;
    w->arg[1] = k + 1;
    w->arg[2] = w->cfg.family_knees;
    clear_res(w, 1);
    w->res[0] = beta;
    return call(w, w->api.family_beta);
  }
  family_chart(w, k[0], c, dc);
  w->arg[0] = c;
  w->arg[1] = dc;
  w->arg[2] = k + 1;
  w->arg[3] = w->cfg.family_knees;
  clear_res(w, 2);
  w->res[0] = beta;
  w->res[1] = jac;
  return call(w, w->api.family);
}

static int knob_beta(rabbit_walk* w, const double* k, double* beta) {
  if (w->cfg.knob_map == RABBIT_WALK_KNOBS_FAMILY) return family_beta(w, k, beta, NULL);
  w->arg[0] = k;
  w->arg[1] = w->cfg.beta_nom;
  clear_res(w, 2);
  w->res[0] = beta;
  return call(w, w->api.characterize);
}

int rabbit_walk_knobs(rabbit_walk* w, const double* k, double* beta, double* F, double* dF) {
  double jac[RABBIT_WALK_NB_MAX * RABBIT_WALK_NK], dFdb[RABBIT_WALK_NB_MAX];
  int rc, i, j;
  if (w->cfg.knob_map == RABBIT_WALK_KNOBS_FAMILY) {
    if ((rc = family_beta(w, k, beta, jac)) != 0) return rc;
    w->arg[0] = beta;
    clear_res(w, 2);
    w->res[0] = F;
    w->res[1] = dFdb;
    if ((rc = call(w, w->api.speed)) != 0) return rc;
    for (j = 0; j < RABBIT_WALK_NK; ++j) {
      double s = 0.0;
      for (i = 0; i < w->nb; ++i) s += dFdb[i] * jac[i + w->nb * j];
      dF[j] = s;
    }
    return 0;
  }
  w->arg[0] = k;
  w->arg[1] = w->cfg.beta_nom;
  clear_res(w, 3);
  w->res[0] = F;
  w->res[1] = dF;
  w->res[2] = beta;
  return call(w, w->api.speed_char);
}

/* (pace, torso angle at impact, step length) of k (pace NaN for a single gait). */
static void knob_physical(const rabbit_walk* w, const double* k, double* phys) {
  double c[RABBIT_WALK_CHART_MAX];
  if (w->cfg.knob_map == RABBIT_WALK_KNOBS_FAMILY) {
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
  const rabbit_walk_config* g = &w->cfg;
  double phys[3];
  if (g->knob_map == RABBIT_WALK_KNOBS_FAMILY) {
    const int S = (int)g->family_n_segments;
    if (!(g->family_breaks[0] <= k[0] && k[0] <= g->family_breaks[S])) return 0;
  }
  knob_physical(w, k, phys);
  return g->torso_bounds[0] <= phys[1] && phys[1] <= g->torso_bounds[1] &&
         g->step_bounds[0] <= phys[2] && phys[2] <= g->step_bounds[1];
}

static int on_valid_segment(const rabbit_walk* w, const double* k) {
  const int i = (int)w->cfg.valid_knob;
  int j;
  if (i < 0 || i >= w->nk || !(w->cfg.valid_range[0] <= k[i] && k[i] <= w->cfg.valid_range[1]))
    return 0;
  for (j = 0; j < w->nk; ++j)
    if (j != i && k[j] != w->cfg.k0[j]) return 0;
  return 1;
}

int rabbit_walk_valid(rabbit_walk* w, const double* k) {
  double beta[RABBIT_WALK_NB_MAX], mask;
  long bits;
  int rc;
  if (!in_domain(w, k)) return 0;
  if (on_valid_segment(w, k)) return 1; /* on the segment the start-up march verified */
  if ((rc = knob_beta(w, k, beta)) != 0) return rc;
  w->arg[0] = beta;
  w->arg[1] = w->cfg.limits;
  clear_res(w, 2);
  w->res[1] = &mask;
  if ((rc = call(w, w->api.margins)) != 0) return rc;
  bits = (long)floor(mask + 0.5);
  return (bits & (long)w->cfg.failure_bits) == 0;
}

/* ================================================================== impact location */

static int foot_height(rabbit_walk* w, const double* x, double s, double* g) {
  double xs[RABBIT_NX];
  rabbit_walk_monitor m;
  int rc = integrate(w, x, w->beta, w->dbeta, s, xs, NULL, &m);
  *g = m.foot_p[1];
  return rc;
}

/* Brent's method in the form of scipy.optimize.brentq (xtol = 1e-3 event_tol, rtol = 4 eps,
 * 200 iterations) on g(s) = foot_y(step(x, s)), bracket [0, h]. */
int rabbit_walk_locate_impact(rabbit_walk* w, const double* x, double h, double g0, double g1,
                              double* root) {
  const double xtol = 1e-3 * w->cfg.event_tol, rtol = 4.0 * DBL_EPSILON;
  double xpre = 0.0, xcur = h, xblk = 0.0, fpre = g0, fcur = g1, fblk = 0.0;
  double spre = 0.0, scur = 0.0, sbis, delta, stry, dpre, dblk;
  int i, rc;
  if (fcur == 0.0) {
    *root = xcur;
    return 0;
  }
  for (i = 0; i < 200; ++i) {
    if (fpre != 0.0 && fcur != 0.0 && (signbit(fpre) != signbit(fcur))) {
      xblk = xpre;
      fblk = fpre;
      spre = scur = xcur - xpre;
    }
    if (fabs(fblk) < fabs(fcur)) {
      xpre = xcur;
      xcur = xblk;
      xblk = xpre;
      fpre = fcur;
      fcur = fblk;
      fblk = fpre;
    }
    delta = (xtol + rtol * fabs(xcur)) / 2.0;
    sbis = (xblk - xcur) / 2.0;
    if (fcur == 0.0 || fabs(sbis) < delta) break;
    if (fabs(spre) > delta && fabs(fcur) < fabs(fpre)) {
      if (xpre == xblk) {
        stry = -fcur * (xcur - xpre) / (fcur - fpre);
      } else {
        dpre = (fpre - fcur) / (xpre - xcur);
        dblk = (fblk - fcur) / (xblk - xcur);
        stry = -fcur * (fblk * dblk - fpre * dpre) / (dblk * dpre * (fblk - fpre));
      }
      if (2.0 * fabs(stry) < fmin(fabs(spre), 3.0 * fabs(sbis) - delta)) {
        spre = scur;
        scur = stry;
      } else {
        spre = sbis;
        scur = sbis;
      }
    } else {
      spre = sbis;
      scur = sbis;
    }
    xpre = xcur;
    fpre = fcur;
    if (fabs(scur) > delta)
      xcur += scur;
    else
      xcur += (sbis > 0.0 ? delta : -delta);
    if ((rc = foot_height(w, x, xcur, &fcur)) != 0) return rc;
  }
  *root = xcur;
  return 0;
}

/* ================================================================== plant bookkeeping */

static void stats_reset(rabbit_walk_stats* s) {
  s->peak_abs_u = 0.0;
  s->peak_abs_torque = 0.0;
  s->min_normal_force = INFINITY;
  s->max_friction_ratio = 0.0;
  s->min_foot_y = INFINITY;
  s->slip_ticks = 0;
}

static void stats_add(rabbit_walk* w, const double* u, const rabbit_walk_monitor* m) {
  rabbit_walk_stats* s = &w->stats;
  double peak = 0.0, ratio, fx = m->grf[0], fy = m->grf[1];
  int i;
  for (i = 0; i < RABBIT_NU; ++i) peak = fmax(peak, fabs(u[i]));
  s->peak_abs_u = fmax(s->peak_abs_u, peak);
  if (w->cfg.torque_limit > 0.0 && peak > w->cfg.torque_limit) peak = w->cfg.torque_limit;
  s->peak_abs_torque = fmax(s->peak_abs_torque, peak);
  s->min_foot_y = fmin(s->min_foot_y, m->foot_p[1]);
  s->min_normal_force = fmin(s->min_normal_force, fy);
  ratio = fy > 0.0 ? fabs(fx) / fy : INFINITY;
  s->max_friction_ratio = fmax(s->max_friction_ratio, ratio);
}

static void set_fall(rabbit_walk* w, double t, int cause, const char* detail) {
  w->fall_cause = cause;
  w->fall_time = t;
  w->fall_step = w->step;
  snprintf(w->fall_detail, sizeof w->fall_detail, "%s", detail);
}

/* The stance friction cone at a sample: a violation (F_y > 0, |F_x| / F_y > mu) is counted;
 * in strict mode it is also a fall "slip" (returns 1). */
static int stance_slip(rabbit_walk* w, const rabbit_walk_monitor* m, double t,
                       const char* where) {
  const double mu = w->cfg.friction, fx = m->grf[0], fy = m->grf[1];
  char detail[RABBIT_WALK_DETAIL];
  if (!(mu > 0.0)) return 0;
  if (!(fy > 0.0 && fabs(fx) / fy > mu)) return 0;
  w->stats.slip_ticks += 1;
  if (w->cfg.contact_strict == 0.0) return 0;
  snprintf(detail, sizeof detail,
           "stance friction ratio |F_x| / F_y = %.4f > mu = %g at t = %.4f s (stance, %s; "
           "F = (%.1f, %.1f) N)",
           fabs(fx) / fy, mu, t, where, fx, fy);
  set_fall(w, t, RABBIT_WALK_FALL_SLIP, detail);
  return 1;
}

static int all_finite(const double* v, int n) {
  int i;
  for (i = 0; i < n; ++i)
    if (!isfinite(v[i])) return 0;
  return 1;
}

/* The fall criteria at the current sample (sets the fall; returns 1 on a fall). contact: also
 * the stance reaction's sign and friction cone (the model's own plant); an external plant
 * judges its real contact itself, so rabbit_walk_control checks the kinematic criteria only. */
static int check_fall(rabbit_walk* w, int contact);

static int check(rabbit_walk* w) { return check_fall(w, 1); }

static int check_fall(rabbit_walk* w, int contact) {
  const rabbit_walk_config* g = &w->cfg;
  const rabbit_walk_monitor* m = &w->mon;
  char d[RABBIT_WALK_DETAIL];
  int cause = 0;
  if (!all_finite(w->x, RABBIT_NX)) {
    cause = RABBIT_WALK_FALL_DIVERGED;
    snprintf(d, sizeof d, "the closed-loop state is not finite");
  } else if (m->hip[1] < g->hip_min) {
    cause = RABBIT_WALK_FALL_HIP_LOW;
    snprintf(d, sizeof d, "hip height %.4f m < %g m", m->hip[1], g->hip_min);
  } else if (w->x[5] <= g->theta_dot_min) {
    cause = RABBIT_WALK_FALL_THETA_DOT;
    snprintf(d, sizeof d, "dtheta/dt = %.4f rad/s <= %g rad/s", w->x[5], g->theta_dot_min);
  } else if (contact && m->grf[1] < g->normal_force_min) {
    cause = RABBIT_WALK_FALL_NORMAL_FORCE;
    snprintf(d, sizeof d, "stance normal force %.2f N < %g N", m->grf[1], g->normal_force_min);
  } else if (m->foot_p[1] < -g->scuff_depth) {
    cause = RABBIT_WALK_FALL_SCUFF;
    snprintf(d, sizeof d,
             "the swing foot is %.4f m below the ground at x = %.4f m (it reached the ground "
             "behind the stance foot)",
             -m->foot_p[1], m->foot_p[0]);
  } else if (w->t - w->t_step_start > g->max_step_time) {
    cause = RABBIT_WALK_FALL_NO_IMPACT;
    snprintf(d, sizeof d, "no impact within %g s of the step start", g->max_step_time);
  }
  if (cause == 0) return contact ? stance_slip(w, m, w->t, "at a control tick") : 0;
  set_fall(w, w->t, cause, d);
  return 1;
}

/* ================================================================== high level */

/* Exact step of v'' = w^2 (target - v) - 2 w v' over dt for a constant target. */
static void critically_damped(double* v, double* dv, double target, double wn, double dt) {
  const double e0 = *v - target, c2 = *dv + wn * e0, decay = exp(-wn * dt);
  *v = target + (e0 + c2 * dt) * decay;
  *dv = (c2 - wn * (e0 + c2 * dt)) * decay;
}

static double clampd(double v, double lo, double hi) { return v < lo ? lo : (v > hi ? hi : v); }

static double demand_value(const rabbit_walk_config* g, double s) {
  double v;
  int i;
  if (g->demand_kind == RABBIT_WALK_DEMAND_SINE)
    return g->demand_mean + g->demand_amplitude * sin(2.0 * M_PI * s / g->demand_period);
  v = g->demand_initial;
  for (i = 0; i < (int)g->demand_n_changes; ++i)
    if (s >= g->demand_changes[2 * i]) v = g->demand_changes[2 * i + 1];
  return v;
}

static double demand_derivative(const rabbit_walk_config* g, double s) {
  if (g->demand_kind == RABBIT_WALK_DEMAND_SINE) {
    const double wn = 2.0 * M_PI / g->demand_period;
    return g->demand_amplitude * wn * cos(wn * s);
  }
  return 0.0;
}

static double demand_of_step(const rabbit_walk_config* g, int i) {
  return g->demand_kind == RABBIT_WALK_DEMAND_SINE ? demand_value(g, i + 0.5)
                                                   : demand_value(g, (double)i);
}

static void critic_update(rabbit_walk* w, double e, double dt) {
  const rabbit_walk_config* g = &w->cfg;
  int i;
  if (w->has_prev) {
    const double raw = (e - w->e_prev) / dt, a = dt / (g->filter_time + dt);
    w->rate += a * (raw - w->rate);
  }
  w->e_prev = e;
  w->has_prev = 1;
  if (g->critic_enabled == 0.0) return;
  w->u_psi = ((w->rate > g->rate_band && e > g->error_floor) || e > g->E_max) ? 1 : 0;
  w->dpsi = -(1.0 / g->delta_l) * (1 - w->u_psi) * w->psi + g->delta_m * w->u_psi * (1 - w->psi);
  w->psi = clampd(w->psi + dt * w->dpsi, 0.0, 1.0);
  if (w->psi > 0.6) {
    w->alpha[0] = w->alpha[1] = 0.01;
  } else if (0.35 < w->psi && w->psi < 0.55) {
    if (w->dpsi > 0) /* decay, floored at alpha_min, but never raised to it */
      for (i = 0; i < 2; ++i)
        w->alpha[i] = fmax(w->alpha[i] * (1 - g->decrease * dt), fmin(w->alpha[i], g->alpha_min));
  } else if (w->psi < 0.2) {
    for (i = 0; i < 2; ++i) w->alpha[i] = fmin(w->alpha[i] + g->increase * dt, w->alpha_nom[i]);
  }
}

void rabbit_walk_critic(rabbit_walk* w, double e_psi, double dt, double* psi, double* alpha) {
  critic_update(w, e_psi, dt);
  if (psi) *psi = w->psi;
  if (alpha) {
    alpha[0] = w->alpha[0];
    alpha[1] = w->alpha[1];
  }
}

void rabbit_walk_follow(double* v, double* dv, double target, double tau, double dt) {
  critically_damped(v, dv, target, 1.0 / tau, dt);
}

/* Two cascaded critically damped stages toward clamp(v_des) (docs/control.md). */
static void shaper_update(rabbit_walk* w, double v_des, double dv_des, double dt) {
  const rabbit_walk_config* g = &w->cfg;
  const double lo = g->speed_min, hi = g->speed_max, v_c = clampd(v_des, lo, hi);
  double v1_old;
  if (g->demand_filter <= 0.0) {
    w->sh_v = v_c;
    w->sh_dv = (lo < v_des && v_des < hi) ? dv_des : 0.0;
    return;
  }
  v1_old = w->sh_v1;
  critically_damped(&w->sh_v1, &w->sh_dv1, v_c, 1.0 / g->demand_filter, dt);
  critically_damped(&w->sh_v, &w->sh_dv, 0.5 * (v1_old + w->sh_v1), 1.0 / g->demand_filter, dt);
}

static void shaper_led(const rabbit_walk* w, double lead, double* v, double* dv) {
  const rabbit_walk_config* g = &w->cfg;
  const double tau = g->demand_filter;
  double ddv, vv;
  if (lead <= 0.0 || tau <= 0.0) {
    *v = w->sh_v;
    *dv = w->sh_dv;
    return;
  }
  ddv = (w->sh_v1 - w->sh_v) / (tau * tau) - 2.0 * w->sh_dv / tau;
  vv = w->sh_v + lead * w->sh_dv;
  if (!(g->speed_min <= vv && vv <= g->speed_max)) {
    *v = clampd(vv, g->speed_min, g->speed_max);
    *dv = 0.0;
    return;
  }
  *v = vv;
  *dv = w->sh_dv + lead * ddv;
}

/* The reference eq. 30 tracks: toward clip(target, lo, hi) with rate <= max_rate. */
static void reference_update(rabbit_walk* w, double target, double dtarget, double lo, double hi,
                             double dt) {
  const rabbit_walk_config* g = &w->cfg;
  const double v_t = clampd(target, lo, hi);
  const double dv_t = (lo < target && target < hi) ? dtarget : 0.0;
  double dv = dv_t + (v_t - w->ref_v) / fmax(g->reference_tau, dt);
  if (g->max_rate > 0.0 && fabs(dv) > g->max_rate) dv = copysign(g->max_rate, dv);
  w->ref_v += dv * dt;
  w->ref_dv = dv;
}

/* (F_lo, F_hi): orbit speeds within speed_tube of the last step's walked speed. */
static void tube(const rabbit_walk* w, double* lo, double* hi) {
  const rabbit_walk_config* g = &w->cfg;
  const double t = g->speed_tube;
  *lo = g->speed_min;
  *hi = g->speed_max;
  if (t <= 0.0 || !w->has_walked) return;
  *lo = fmin(fmax(w->v_walked / (1.0 + t), g->speed_min), g->speed_max);
  *hi = fmax(fmin(w->v_walked / fmax(1.0 - t, 1e-6), g->speed_max), g->speed_min);
}

/* Phase window of the knob rate: (2 / e) sin^2(pi sigma / e) on [0, e], 0 after. */
static double window(const rabbit_walk* w, double sigma) {
  const double e = w->cfg.impact_window;
  double s;
  if (e >= 1.0) return 1.0;
  if (!(sigma < e)) return 0.0;
  s = sin(M_PI * sigma / e);
  return 2.0 / e * s * s;
}

/* The window's integral over the rest of the step, int_sigma^1 window ds. */
static double window_left(const rabbit_walk* w, double sigma) {
  const double e = w->cfg.impact_window;
  if (e >= 1.0) return 1.0 - sigma;
  if (!(sigma < e)) return 0.0;
  return (e - sigma) / e + sin(2.0 * M_PI * sigma / e) / (2.0 * M_PI);
}

/* Largest fraction f in [0, 1] (bisection) with kc + f step valid; quick: 1 or 0. */
static int valid_fraction(rabbit_walk* w, const double* step, int quick, double* f) {
  double k[RABBIT_WALK_NK], lo = 0.0, hi = 1.0, mid;
  int i, j, v;
  for (j = 0; j < w->nk; ++j) k[j] = w->kc[j] + step[j];
  if ((v = rabbit_walk_valid(w, k)) < 0) return v;
  if (v) {
    *f = 1.0;
    return 0;
  }
  if (quick) {
    *f = 0.0;
    return 0;
  }
  for (i = 0; i < (int)w->cfg.saturation_bisections; ++i) {
    mid = 0.5 * (lo + hi);
    for (j = 0; j < w->nk; ++j) k[j] = w->kc[j] + mid * step[j];
    if ((v = rabbit_walk_valid(w, k)) < 0) return v;
    if (v)
      lo = mid;
    else
      hi = mid;
  }
  *f = lo;
  return 0;
}

static double sign(double v) { return v > 0.0 ? 1.0 : (v < 0.0 ? -1.0 : 0.0); }

/* eq. 28-30 over dt: the knobs' step along the scaled minimum-norm direction over the active
 * knobs, then (two or more active) each active knob alone; cut to the valid region. */
static int law_update(rabbit_walk* w, double v_des, double dv_des, double dt) {
  const rabbit_walk_config* g = &w->cfg;
  const double e = w->speed - v_des;
  const double s_h = e + w->alpha[0] * w->integral;
  const double demand = dv_des - w->alpha[0] * e - w->alpha[1] * s_h;
  double fraction = 0.0, best[RABBIT_WALK_NK] = {0.0, 0.0, 0.0}, step[RABBIT_WALK_NK], f;
  double target[RABBIT_WALK_NK], beta[RABBIT_WALK_NB_MAX];
  int sets, set, j, rc, n_active = 0, was;
  const int pinned = w->pinned != 0 && (double)w->pinned == sign(demand);
  for (j = 0; j < w->nk; ++j) n_active += g->active[j] != 0.0;
  sets = n_active > 1 ? 1 + n_active : 1;
  for (set = 0; set < sets; ++set) {
    double norm = 0.0;
    int chosen = -1, count = 0;
    if (set > 0) /* the set-th active knob alone */
      for (j = 0; j < w->nk; ++j)
        if (g->active[j] != 0.0 && ++count == set) chosen = j;
    for (j = 0; j < w->nk; ++j) {
      const int on = set == 0 ? g->active[j] != 0.0 : j == chosen;
      const double Js = on ? w->jac[j] * g->knob_scales[j] : 0.0;
      norm += Js * Js;
    }
    if (norm == 0.0) continue;
    for (j = 0; j < w->nk; ++j) {
      const int on = set == 0 ? g->active[j] != 0.0 : j == chosen;
      const double sc = g->knob_scales[j];
      step[j] = on ? dt * (sc * (w->jac[j] * sc / norm) * demand) : 0.0;
    }
    if ((rc = valid_fraction(w, step, pinned, &f)) != 0) return rc;
    if (f > fraction) {
      fraction = f;
      memcpy(best, step, sizeof best);
    }
    if (f == 1.0) break;
  }
  for (j = 0; j < w->nk; ++j) target[j] = w->kc[j] + fraction * best[j];
  w->pinned = fraction == 0.0 ? (int)sign(demand) : 0;
  was = w->saturated;
  w->saturated = fraction < 1.0 && fabs(e) > g->saturation_tol * fabs(v_des);
  if (w->saturated && !was) w->saturation_events += 1;
  if (!w->saturated && fabs(e) < g->integral_band) w->integral += e * dt;
  memcpy(w->kc, target, sizeof target);
  return rabbit_walk_knobs(w, w->kc, beta, &w->speed, w->jac);
}

/* Step time and lag T / (-ln delta2) of the gait the robot is on (its HZD fixed point). */
static int set_prediction(rabbit_walk* w) {
  double T = NAN, d2 = NAN;
  int rc = rabbit_walk_hzd(w, w->beta_now, &T, &d2);
  if (rc != 0) return rc;
  d2 = clampd(d2, 1e-6, 1.0 - 1e-6);
  w->t_pred = T;
  w->lag = T / -log(d2);
  return 0;
}

/* The high level at a tick start: critic, eq. 28-30 every period, knob follower, pulses. */
static int supervise(rabbit_walk* w) {
  const rabbit_walk_config* g = &w->cfg;
  const rabbit_walk_monitor* m = &w->mon;
  const int M = w->M;
  const double th_p = w->beta[4 * M + 3], th_m = w->beta[3];
  double e_psi = 0.0, sigma, dsigma, s, v_des, k_next[RABBIT_WALK_NK];
  double beta_next[RABBIT_WALK_NB_MAX];
  int i, rc, on;
  w->has_last = 1;
  w->last_t = w->t;
  w->last_x = m->foot_p[0];
  w->last_vx = m->foot_v[0];
  w->last_t_start = w->t_step_start;
  for (i = 0; i < RABBIT_NU; ++i) e_psi += m->y[i] * m->y[i] + m->dy[i] * m->dy[i];
  e_psi = sqrt(e_psi);
  critic_update(w, e_psi, g->dt);
  sigma = clampd((w->x[0] - th_p) / (th_m - th_p), 0.0, 1.0);
  dsigma = w->x[5] / (th_m - th_p);
  s = w->step + sigma;
  v_des = demand_value(g, s);
  if (w->hl_k % w->every == 0) {
    const double trust = w->alpha[0] / w->alpha_nom[0];
    const double lead = (g->lead * w->lag + g->shaping_delay * g->demand_filter) * trust;
    const int measured = g->feedback != 0.0;
    double target, dtarget, lo, hi, win;
    int out_of_range;
    shaper_update(w, v_des, demand_derivative(g, s) * dsigma, w->period);
    shaper_led(w, lead, &target, &dtarget);
    if (measured) target += w->bias;
    if (measured && w->bias_known && w->has_walked) {
      const double lam = exp(-w->t_pred / w->lag);
      target -= g->feedback_lag * lam / (1.0 - lam) * (w->v_walked - w->sh_v);
    }
    tube(w, &lo, &hi);
    reference_update(w, target, dtarget, lo, hi, w->period);
    memcpy(w->k_from, w->k_cmd, sizeof w->k_cmd);
    win = window(w, sigma);
    if (measured) w->ff_pending += w->ref_dv * w->period;
    if (win > 0.0) {
      const double dtw = win * w->period;
      double dv_ff = w->ref_dv;
      if (measured) { /* what the reference moved, released over the window left */
        const double left = window_left(w, sigma);
        const double share = left > 0.0 ? fmin(1.0, win * dsigma * w->period / left) : 1.0;
        dv_ff = share * w->ff_pending / dtw;
        w->ff_pending -= share * w->ff_pending;
      }
      if ((rc = law_update(w, w->ref_v, dv_ff, dtw)) != 0) return rc;
      memcpy(w->k_cmd, w->kc, sizeof w->kc);
    }
    out_of_range = !(g->speed_min * (1 - g->reach_tol) <= v_des &&
                     v_des <= g->speed_max * (1 + g->reach_tol));
    w->step_saturated |= w->saturated || out_of_range;
    w->step_out_of_range |= out_of_range;
  }
  w->hl_k += 1;
  /* beta over the next tick: from beta(k_f(t)) to beta(k_f(t + dt)) */
  if (g->knob_filter > 0.0) {
    for (i = 0; i < w->nk; ++i)
      critically_damped(&w->kf[i], &w->dkf[i], w->k_cmd[i], 1.0 / g->knob_filter, g->dt);
  } else {
    const double phase = (double)((w->hl_k - 1) % w->every + 1) / w->every;
    for (i = 0; i < w->nk; ++i) w->kf[i] = w->k_from[i] + phase * (w->k_cmd[i] - w->k_from[i]);
  }
  memcpy(k_next, w->kf, sizeof k_next);
  if ((rc = knob_beta(w, k_next, beta_next)) != 0) return rc;
  for (i = 0; i < w->nb; ++i) {
    w->beta[i] = w->beta_now[i];
    w->dbeta[i] = (beta_next[i] - w->beta_now[i]) / g->dt;
    w->beta_now[i] = beta_next[i];
  }
  on = g->dist_amplitude != 0.0 && g->dist_first_step <= w->step &&
       w->step < g->dist_first_step + g->dist_n_steps &&
       w->t - w->t_step_start >= g->dist_phase * w->t_pred &&
       w->t - w->t_step_start < (g->dist_phase + g->dist_share) * w->t_pred;
  for (i = 0; i < RABBIT_NU; ++i) w->tau[i] = on ? g->dist_amplitude * g->dist_joints[i] : 0.0;
  w->step_disturbed |= on;
  w->log_psi = w->psi;
  w->log_alpha[0] = w->alpha[0];
  w->log_alpha[1] = w->alpha[1];
  w->log_v_des = v_des;
  w->log_y_norm = e_psi;
  return 0;
}

/* The walked speed of the step that ended at t_imp, and the high level's step record. */
static int close_step(rabbit_walk* w, double t_imp, rabbit_walk_step* r) {
  const rabbit_walk_config* g = &w->cfg;
  double phys[3];
  if (g->high_level != RABBIT_WALK_HL_INTERNAL) {
    r->v_desired = r->v_recommended = r->pace = r->torso = r->step_length_c = NAN;
    r->psi = r->alpha1 = r->alpha2 = r->saturated = r->out_of_range = r->disturbed = NAN;
    return 0;
  }
  if (w->has_last) {
    const double duration = t_imp - w->last_t_start;
    if (duration > 0) {
      w->v_prev = w->v_walked;
      w->has_prev_walked = w->has_walked;
      w->v_walked = (w->last_x + w->last_vx * (t_imp - w->last_t)) / duration;
      w->has_walked = 1;
    }
  }
  /* measured feedback: the walked speed of a steady step corrects the model's F. Steady:
   * both F and the walked speed moved less than feedback_steady since the last step, so
   * the walked speed is no longer converging to the orbit (the zero dynamics' lag) */
  if (g->feedback != 0.0 && w->has_walked && w->has_F_closed && w->has_prev_walked &&
      fabs(w->speed - w->F_closed) < g->feedback_steady &&
      fabs(w->v_walked - w->v_prev) < g->feedback_steady) {
    w->bias += g->feedback_gain * ((w->speed - w->v_walked) - w->bias);
    w->bias_known = 1;
  }
  w->F_closed = w->speed;
  w->has_F_closed = 1;
  knob_physical(w, w->kc, phys);
  r->v_desired = demand_of_step(g, (int)r->index);
  r->v_recommended = w->speed;
  r->pace = phys[0];
  r->torso = phys[1];
  r->step_length_c = phys[2];
  r->psi = w->psi;
  r->alpha1 = w->alpha[0];
  r->alpha2 = w->alpha[1];
  r->saturated = w->step_saturated;
  r->out_of_range = w->step_out_of_range;
  r->disturbed = w->step_disturbed;
  w->step_saturated = w->saturated;
  w->step_out_of_range = 0;
  w->step_disturbed = 0;
  return set_prediction(w);
}

/* ================================================================== the walk */

static void fill_sample(const rabbit_walk* w, rabbit_walk_sample* s) {
  const rabbit_walk_monitor* m = &w->mon;
  const int internal = w->cfg.high_level == RABBIT_WALK_HL_INTERNAL;
  double phys[3] = {NAN, NAN, NAN};
  int i;
  s->t = w->t;
  memcpy(s->x, w->x, sizeof s->x);
  s->step = w->step;
  s->t_step_start = w->t_step_start;
  s->impact = w->impacted;
  memcpy(s->y, m->y, sizeof s->y);
  memcpy(s->dy, m->dy, sizeof s->dy);
  memcpy(s->S_L, m->S_L, sizeof s->S_L);
  s->V_L = m->V_L;
  memcpy(s->foot_p, m->foot_p, sizeof s->foot_p);
  memcpy(s->foot_v, m->foot_v, sizeof s->foot_v);
  memcpy(s->grf, m->grf, sizeof s->grf);
  memcpy(s->hip, m->hip, sizeof s->hip);
  for (i = 0; i < RABBIT_WALK_NK; ++i) s->knobs[i] = internal && i < w->nk ? w->kf[i] : NAN;
  if (internal) knob_physical(w, w->kf, phys);
  s->pace = phys[0];
  s->torso = phys[1];
  s->step_length = phys[2];
  s->psi = internal ? w->log_psi : NAN;
  s->alpha[0] = internal ? w->log_alpha[0] : NAN;
  s->alpha[1] = internal ? w->log_alpha[1] : NAN;
  s->v_desired = internal ? w->log_v_des : NAN;
  s->v_reference = internal ? w->ref_v : NAN;
  s->bias = internal ? w->bias : NAN;
  s->integral = internal ? w->integral : NAN;
  memcpy(s->tau, w->tau, sizeof s->tau);
  s->y_norm = internal ? w->log_y_norm : NAN;
}

void rabbit_walk_peek(const rabbit_walk* w, rabbit_walk_sample* s) { fill_sample(w, s); }

void rabbit_walk_get_state(const rabbit_walk* w, double* t, double* x, double* beta,
                           double* dbeta, double* tau, int* step, double* t_step_start,
                           int* complete, long* ticks) {
  if (t) *t = w->t;
  if (x) memcpy(x, w->x, sizeof w->x);
  if (beta) memcpy(beta, w->beta, (size_t)w->nb * sizeof(double));
  if (dbeta) memcpy(dbeta, w->dbeta, (size_t)w->nb * sizeof(double));
  if (tau) memcpy(tau, w->tau, sizeof w->tau);
  if (step) *step = w->step;
  if (t_step_start) *t_step_start = w->t_step_start;
  if (complete) *complete = w->complete;
  if (ticks) *ticks = w->ticks;
}

int rabbit_walk_fall(const rabbit_walk* w, double* time, int* step, const char** detail) {
  if (time) *time = w->fall_time;
  if (step) *step = w->fall_step;
  if (detail) *detail = w->fall_detail;
  return w->fall_cause;
}

/* The impact at xm (time t_imp, step length = swing-foot x): close the step record, apply
 * the impact map, start the next step; x_plus out. Returns 1 on a strict impact slip. */
static int impact(rabbit_walk* w, double t_imp, const double* xm, const double* beta_m,
                  double length, rabbit_walk_step* r, double* x_plus, int* rc) {
  double impulse[2], liftoff[2], fn, ratio;
  const double mu = w->cfg.friction;
  int slip;
  w->arg[0] = xm;
  w->arg[1] = xm + 5;
  w->arg[2] = w->plant.params; /* parametric plant: its last input (else unused) */
  clear_res(w, 4);
  w->res[0] = x_plus;
  w->res[1] = x_plus + 5;
  w->res[2] = impulse;
  w->res[3] = liftoff;
  if ((*rc = call(w, w->plant.impact_map)) != 0) return 0;
  if (w->cfg.reinit_u != 0.0) {
    if ((*rc = u_io(w, x_plus, x_plus + 5, beta_m, w->dbeta, x_plus + 10)) != 0) return 0;
  } else {
    memcpy(x_plus + 10, xm + 10, RABBIT_NU * sizeof(double));
  }
  fn = impulse[1];
  ratio = fn > 0 ? fabs(impulse[0]) / fn : INFINITY;
  r->index = w->step;
  r->t_start = w->t_step_start;
  r->t_impact = t_imp;
  r->step_length = length;
  r->step_time = t_imp - w->t_step_start;
  r->average_speed = r->step_time > 0 ? length / r->step_time : NAN;
  r->peak_abs_u = w->stats.peak_abs_u;
  r->peak_abs_torque = w->stats.peak_abs_torque;
  r->min_normal_force = w->stats.min_normal_force;
  r->max_friction_ratio = w->stats.max_friction_ratio;
  r->min_foot_y = w->stats.min_foot_y;
  r->impulse[0] = impulse[0];
  r->impulse[1] = impulse[1];
  r->impulse_friction_ratio = ratio;
  r->liftoff_vy = liftoff[1];
  r->complete = w->complete;
  r->slip_ticks = (double)w->stats.slip_ticks;
  slip = mu > 0.0 && !(ratio <= mu);
  r->impact_slip = slip;
  if ((*rc = close_step(w, t_imp, r)) != 0) return 0;
  w->n_records += 1;
  w->step += 1;
  w->t_step_start = t_imp;
  w->complete = 1;
  stats_reset(&w->stats);
  if (slip && w->cfg.contact_strict != 0.0) {
    char what[96], detail[RABBIT_WALK_DETAIL];
    if (fn > 0)
      snprintf(what, sizeof what, "impact impulse |P_x| / P_y = %.4f > mu = %g", ratio, mu);
    else
      snprintf(what, sizeof what, "impact impulse P_y = %.4g N s <= 0", fn);
    snprintf(detail, sizeof detail,
             "%s at t = %.4f s (impact; P = (%.3f, %.3f) N s on the new stance foot)", what,
             t_imp, impulse[0], fn);
    set_fall(w, t_imp, RABBIT_WALK_FALL_SLIP, detail);
    return 1;
  }
  return 0;
}

/* One tick of length h; returns 0 and sets *stop when the run must end at the state now
 * (n_steps closed, or a slip at an impact). A closed step goes to *r and *closed = 1. */
static int tick(rabbit_walk* w, double h, long n_steps, int* stop, int* closed,
                rabbit_walk_step* r) {
  double x1[RABBIT_NX], beta1[RABBIT_WALK_NB_MAX], xm[RABBIT_NX], beta_m[RABBIT_WALK_NB_MAX];
  double xp[RABBIT_NX], s;
  rabbit_walk_monitor m1, mm, mp;
  int rc;
  *stop = 0;
  *closed = 0;
  w->ticks += 1;
  w->impacted = 0;
  if ((rc = integrate(w, w->x, w->beta, w->dbeta, h, x1, beta1, &m1)) != 0) return rc;
  if (w->mon.foot_p[1] > 0.0 && m1.foot_p[1] <= 0.0 && all_finite(x1, RABBIT_NX)) {
    rc = rabbit_walk_locate_impact(w, w->x, h, w->mon.foot_p[1], m1.foot_p[1], &s);
    if (rc != 0) return rc;
    if ((rc = integrate(w, w->x, w->beta, w->dbeta, s, xm, beta_m, &mm)) != 0) return rc;
    if (mm.foot_p[0] > 0.0) { /* else: behind the stance foot, not an impact (see check) */
      const double t_imp = w->t + s;
      int slip;
      stats_add(w, xm + 10, &mm);
      if (stance_slip(w, &mm, t_imp, "just before the impact")) {
        w->t = t_imp;
        memcpy(w->x, xm, sizeof xm);
        w->mon = mm;
        memcpy(w->beta, beta_m, sizeof beta_m);
        *stop = 1;
        return 0;
      }
      slip = impact(w, t_imp, xm, beta_m, mm.foot_p[0], r, xp, &rc);
      if (rc != 0) return rc;
      *closed = 1;
      if ((rc = observe(w, xp, beta_m, w->dbeta, &mp)) != 0) return rc;
      stats_add(w, xp + 10, &mp);
      w->impacted = 1;
      if (!slip) slip = stance_slip(w, &mp, t_imp, "just after the impact");
      if (slip || (n_steps >= 0 && w->n_records >= n_steps)) {
        w->t = t_imp;
        memcpy(w->x, xp, sizeof xp);
        w->mon = mp;
        memcpy(w->beta, beta_m, sizeof beta_m);
        *stop = 1;
        return 0;
      }
      if (h - s > 0.0) {
        if ((rc = integrate(w, xp, beta_m, w->dbeta, h - s, x1, beta1, &m1)) != 0) return rc;
      } else {
        memcpy(x1, xp, sizeof xp);
        memcpy(beta1, beta_m, sizeof beta_m);
        m1 = mp;
      }
    }
  }
  memcpy(w->x, x1, sizeof x1);
  w->mon = m1;
  memcpy(w->beta, beta1, sizeof beta1);
  return 0;
}

static int emit_sample(rabbit_walk* w, rabbit_walk_output* out) {
  if (w->cfg.record == 0.0 || !w->sample_due) {
    w->sample_due = 0;
    return 0;
  }
  if (!out || !out->samples || out->n_samples >= out->samples_cap) return 1;
  fill_sample(w, &out->samples[out->n_samples++]);
  w->sample_due = 0;
  return 0;
}

static int sample_room(const rabbit_walk* w, const rabbit_walk_output* out) {
  if (w->cfg.record == 0.0 || !w->sample_due) return 1;
  return out && out->samples && out->n_samples < out->samples_cap;
}

int rabbit_walk_run(rabbit_walk* w, long n_steps, double t_end, rabbit_walk_output* out) {
  const rabbit_walk_config* g = &w->cfg;
  const int external = g->high_level != RABBIT_WALK_HL_INTERNAL;
  rabbit_walk_step rec;
  int rc, stop, closed;
  for (;;) {
    const int finished = w->fall_cause != 0 || w->done || !(w->t < t_end - 1e-12);
    if (finished) {
      if (emit_sample(w, out)) return RABBIT_WALK_FULL;
      return w->fall_cause != 0 ? RABBIT_WALK_FELL : RABBIT_WALK_DONE;
    }
    if (!sample_room(w, out)) return RABBIT_WALK_FULL;
    if (!out || !out->steps || out->n_steps >= out->steps_cap) return RABBIT_WALK_FULL;
    if (external) {
      if (w->hl_k % w->every == 0 && !w->awaiting) {
        w->awaiting = 1; /* the caller commands, then calls again */
        return RABBIT_WALK_UPDATE;
      }
      w->awaiting = 0;
      w->hl_k += 1;
    } else if ((rc = supervise(w)) != 0) {
      return rc;
    }
    emit_sample(w, out);
    {
      const double t_next = fmin(w->t0 + (double)(w->k + 1) * g->dt, t_end);
      if ((rc = tick(w, t_next - w->t, n_steps, &stop, &closed, &rec)) != 0) return rc;
      if (closed) out->steps[out->n_steps++] = rec;
      w->sample_due = 1;
      if (stop) {
        w->done = 1;
        continue;
      }
      w->k += 1;
      w->t = t_next;
    }
    stats_add(w, w->x + 10, &w->mon);
    check(w);
    if (closed && out->stop_each_step && w->fall_cause == 0) return RABBIT_WALK_STEP;
  }
}

int rabbit_walk_control(rabbit_walk* w, const double* x_measured, double* u_now,
                        double* u_next, double* tau_dist, rabbit_walk_output* out) {
  double x_pred[RABBIT_NX], beta_next[RABBIT_WALK_NB_MAX];
  int rc;
  if (w->cfg.high_level != RABBIT_WALK_HL_INTERNAL)
    return config_error(w, "rabbit_walk_control needs the internal high level");
  if (w->fall_cause != 0) return RABBIT_WALK_FELL;
  if (w->cfg.record != 0.0 && (!out || !out->samples || out->n_samples >= out->samples_cap))
    return RABBIT_WALK_FULL;
  memcpy(w->x, x_measured, 10 * sizeof(double));
  if ((rc = observe(w, w->x, w->beta, w->dbeta, &w->mon)) != 0) return rc;
  stats_add(w, w->x + 10, &w->mon);
  if (check_fall(w, 0)) return RABBIT_WALK_FELL;
  if ((rc = supervise(w)) != 0) return rc;
  w->sample_due = 1;
  emit_sample(w, out);
  if ((rc = integrate(w, w->x, w->beta, w->dbeta, w->cfg.dt, x_pred, beta_next, NULL)) != 0)
    return rc;
  if (u_now) memcpy(u_now, w->x + 10, RABBIT_NU * sizeof(double));
  if (u_next) memcpy(u_next, x_pred + 10, RABBIT_NU * sizeof(double));
  if (tau_dist) memcpy(tau_dist, w->tau, RABBIT_NU * sizeof(double));
  memcpy(w->x + 10, x_pred + 10, RABBIT_NU * sizeof(double));
  memcpy(w->beta, beta_next, (size_t)w->nb * sizeof(double));
  w->impacted = 0;
  w->ticks += 1;
  w->k += 1;
  w->t = w->t0 + (double)w->k * w->cfg.dt;
  return 0;
}

int rabbit_walk_touchdown(rabbit_walk* w, double t_impact, const double* x_pre,
                          const double* x_post, rabbit_walk_output* out) {
  rabbit_walk_monitor m;
  rabbit_walk_step* r;
  double x[RABBIT_NX];
  int rc;
  if (w->fall_cause != 0) return RABBIT_WALK_FELL;
  if (!out || !out->steps || out->n_steps >= out->steps_cap) return RABBIT_WALK_FULL;
  memcpy(x, x_pre, 10 * sizeof(double));
  memcpy(x + 10, w->x + 10, RABBIT_NU * sizeof(double));
  if ((rc = observe(w, x, w->beta, w->dbeta, &m)) != 0) return rc;
  r = &out->steps[out->n_steps];
  r->index = w->step;
  r->t_start = w->t_step_start;
  r->t_impact = t_impact;
  r->step_length = m.foot_p[0];
  r->step_time = t_impact - w->t_step_start;
  r->average_speed = r->step_time > 0 ? r->step_length / r->step_time : NAN;
  r->peak_abs_u = w->stats.peak_abs_u;
  r->peak_abs_torque = w->stats.peak_abs_torque;
  r->min_normal_force = w->stats.min_normal_force;
  r->max_friction_ratio = w->stats.max_friction_ratio;
  r->min_foot_y = w->stats.min_foot_y;
  r->impulse[0] = r->impulse[1] = r->impulse_friction_ratio = r->liftoff_vy = NAN;
  r->complete = w->complete;
  r->slip_ticks = (double)w->stats.slip_ticks;
  r->impact_slip = 0;
  if ((rc = close_step(w, t_impact, r)) != 0) return rc;
  out->n_steps += 1;
  w->n_records += 1;
  w->step += 1;
  w->t_step_start = t_impact;
  w->complete = 1;
  w->impacted = 1;
  stats_reset(&w->stats);
  memcpy(x, x_post, 10 * sizeof(double));
  if (w->cfg.reinit_u != 0.0 && (rc = u_io(w, x, x + 5, w->beta, w->dbeta, x + 10)) != 0)
    return rc;
  memcpy(w->x, x, sizeof x);
  return observe(w, w->x, w->beta, w->dbeta, &w->mon);
}

void rabbit_walk_command(rabbit_walk* w, const double* beta, const double* dbeta,
                         const double* tau) {
  if (beta) memcpy(w->beta, beta, (size_t)w->nb * sizeof(double));
  if (dbeta) memcpy(w->dbeta, dbeta, (size_t)w->nb * sizeof(double));
  if (tau) memcpy(w->tau, tau, RABBIT_NU * sizeof(double));
}

/* ================================================================== configuration */

void rabbit_walk_default_config(rabbit_walk_config* cfg) {
  static const double paper_gains[RABBIT_N_GAINS] = RABBIT_PAPER_GAINS;
  int i;
  memset(cfg, 0, sizeof *cfg);
  cfg->M = 5;
  cfg->dt = 1e-3;
  cfg->substeps = 1;
  cfg->eps = RABBIT_DEFAULT_EPS;
  memcpy(cfg->gains, paper_gains, sizeof paper_gains);
  cfg->reinit_u = 1;
  cfg->event_tol = 1e-9;
  cfg->torque_limit = 150.0;
  cfg->hip_min = 0.45;
  cfg->theta_dot_min = 0.0;
  cfg->normal_force_min = 0.0;
  cfg->max_step_time = 2.0;
  cfg->scuff_depth = 0.01;
  cfg->friction = 0.7;
  cfg->contact_strict = 1;
  cfg->record = 1;
  cfg->knob_map = RABBIT_WALK_KNOBS_FAMILY;
  cfg->active[0] = 1;
  cfg->knob_scales[0] = 1.0;
  cfg->knob_scales[1] = 0.3;
  cfg->knob_scales[2] = 0.05;
  cfg->torso_bounds[0] = 1.1;
  cfg->torso_bounds[1] = 2.2;
  cfg->step_bounds[0] = 0.3;
  cfg->step_bounds[1] = 0.9;
  cfg->limits[0] = 0.7;
  cfg->limits[1] = 20.0;
  cfg->limits[2] = 0.01;
  cfg->limits[3] = 150.0;
  cfg->failure_bits = RABBIT_MARGIN_FAILURE_BITS;
  cfg->valid_knob = 0;
  cfg->valid_range[0] = 1.0;
  cfg->valid_range[1] = 0.0;
  cfg->high_level = RABBIT_WALK_HL_INTERNAL;
  cfg->update_period = 0.01;
  cfg->alpha1 = cfg->alpha2 = 0.3;
  cfg->saturation_bisections = 6;
  cfg->saturation_tol = 1e-4;
  cfg->demand_filter = 0.2;
  cfg->knob_filter = 0.02;
  cfg->speed_tube = 0.3;
  cfg->impact_window = 0.75;
  cfg->max_rate = 0.5;
  cfg->reference_tau = 0.1;
  cfg->lead = 1.5;
  cfg->shaping_delay = 4.0;
  cfg->integral_band = 0.02;
  cfg->feedback = 0;
  cfg->feedback_gain = 0.5;
  cfg->feedback_steady = 0.01;
  cfg->feedback_lag = 0.5;
  cfg->speed_min = 0.0;
  cfg->speed_max = INFINITY;
  cfg->reach_tol = 1e-4;
  cfg->critic_enabled = 1;
  cfg->E_max = 0.05;
  cfg->rate_band = 0.05;
  cfg->error_floor = 0.005;
  cfg->filter_time = 0.01;
  cfg->delta_l = 0.5;
  cfg->delta_m = 2.0;
  cfg->decrease = 2.0;
  cfg->increase = 0.5;
  cfg->alpha_min = 0.05;
  cfg->demand_kind = RABBIT_WALK_DEMAND_STEPS;
  cfg->demand_initial = 1.0;
  cfg->demand_period = 30.0;
  for (i = 0; i < RABBIT_NU; ++i) cfg->dist_joints[i] = 1.0;
  cfg->dist_share = 0.2;
}

static int config_error(rabbit_walk* w, const char* what) {
  snprintf(w->fall_detail, sizeof w->fall_detail, "rabbit_walk config: %s", what);
  return RABBIT_WALK_ERR_CONFIG;
}

static int check_config(rabbit_walk* w) {
  const rabbit_walk_config* g = &w->cfg;
  int i;
  if (!(g->dt > 0.0 && isfinite(g->dt))) return config_error(w, "dt must be > 0");
  if (!(g->substeps >= 1 && g->substeps <= RABBIT_N_SUBSTEPS_MAX && g->substeps == floor(g->substeps)))
    return config_error(w, "substeps must be an integer in 1..RABBIT_N_SUBSTEPS_MAX");
  if (!(g->event_tol > 0.0)) return config_error(w, "event_tol must be > 0");
  if (g->knob_map != RABBIT_WALK_KNOBS_GAIT && g->knob_map != RABBIT_WALK_KNOBS_FAMILY)
    return config_error(w, "knob_map must be 0 (gait) or 1 (family)");
  if (g->knob_map == RABBIT_WALK_KNOBS_FAMILY) {
    const int S = (int)g->family_n_segments, n = (int)g->family_n_chart;
    if (!w->api.family) return config_error(w, "no generated family functions for this M");
    if (S < 1 || S > RABBIT_WALK_SEGMENTS_MAX || S != g->family_n_segments)
      return config_error(w, "family_n_segments must be in 1..RABBIT_WALK_SEGMENTS_MAX");
    if (n != 4 * (w->M - 1)) return config_error(w, "family_n_chart must be 4 (M - 1)");
    for (i = 0; i < S; ++i)
      if (!(g->family_breaks[i] < g->family_breaks[i + 1]))
        return config_error(w, "family_breaks must increase strictly");
  }
  if (g->high_level != RABBIT_WALK_HL_INTERNAL && g->high_level != RABBIT_WALK_HL_EXTERNAL)
    return config_error(w, "high_level must be 0 (internal) or 1 (external)");
  if (!(g->update_period > 0.0)) return config_error(w, "update_period must be > 0");
  if (g->demand_n_changes < 0 || g->demand_n_changes > RABBIT_WALK_CHANGES_MAX)
    return config_error(w, "demand_n_changes must be in 0..RABBIT_WALK_CHANGES_MAX");
  if (g->demand_kind == RABBIT_WALK_DEMAND_SINE && !(g->demand_period > 0.0))
    return config_error(w, "demand_period must be > 0");
  if (g->high_level == RABBIT_WALK_HL_INTERNAL && !(g->speed_min <= g->speed_max))
    return config_error(w, "speed_min must be <= speed_max");
  return 0;
}

/* Post-impact state on the periodic HZD orbit of beta: q+ = (theta+, beta_0),
 * dq+ = Phi' dtheta+, dtheta+ = sqrt(2 delta2 zeta-) / (1^T D(q+) Phi'); u = u_io. */
static int orbit_start(rabbit_walk* w, const double* beta, double* x) {
  const int M = w->M;
  const double th_p = beta[4 * M + 3], th_m = beta[3];
  double d2 = NAN, zeta = NAN, D[25], dphi[5], inertia = 0.0, r, th_dot, zero[RABBIT_WALK_NB_MAX];
  int i, j, rc;
  w->arg[0] = beta;
  clear_res(w, 6);
  w->res[3] = &d2;
  w->res[4] = &zeta;
  if ((rc = call(w, w->api.hzd)) != 0) return rc;
  if (!(d2 > 0.0 && zeta > 0.0)) {
    snprintf(w->fall_detail, sizeof w->fall_detail,
             "the start gait has no periodic orbit (delta2 = %g, zeta- = %g)", d2, zeta);
    return RABBIT_WALK_ERR_GAIT;
  }
  x[0] = th_p;
  dphi[0] = 1.0;
  for (i = 0; i < 4; ++i) {
    x[i + 1] = beta[i];
    dphi[i + 1] = M * (beta[4 + i] - beta[i]) / (th_m - th_p);
  }
  w->arg[0] = x;
  clear_res(w, 1);
  w->res[0] = D;
  if ((rc = call(w, rabbit_mass_matrix)) != 0) return rc;
  for (j = 0; j < 5; ++j) {
    r = 0.0;
    for (i = 0; i < 5; ++i) r += D[i + 5 * j];
    inertia += r * dphi[j];
  }
  th_dot = sqrt(2.0 * d2 * zeta) / inertia;
  for (i = 0; i < 5; ++i) x[5 + i] = dphi[i] * th_dot;
  memset(zero, 0, sizeof zero);
  return u_io(w, x, x + 5, beta, zero, x + 10);
}

int rabbit_walk_init(rabbit_walk* w, const rabbit_walk_config* cfg, const double* x0) {
  double F;
  int rc;
  memset(w, 0, sizeof *w);
  w->cfg = *cfg;
  w->M = (int)cfg->M;
  w->plant.forward_dynamics = rabbit_forward_dynamics;
  w->plant.stance_force = rabbit_stance_force;
  w->plant.swing_foot = rabbit_swing_foot;
  w->plant.kinematics = rabbit_kinematics;
  w->plant.impact_map = rabbit_impact_map;
  if (cfg->M != w->M || find_api(w->M, &w->api) != 0) {
    snprintf(w->fall_detail, sizeof w->fall_detail, "no generated functions for M = %g", cfg->M);
    return RABBIT_WALK_ERR_DEGREE;
  }
  w->nb = RABBIT_N_BETA(w->M);
  w->nk = cfg->knob_map == RABBIT_WALK_KNOBS_FAMILY ? 3 : 2;
  w->n_chart = (int)cfg->family_n_chart;
  if ((rc = check_config(w)) != 0) return rc;
  memcpy(w->gains, cfg->gains, sizeof w->gains);
  w->opts[0] = cfg->eps;
  w->opts[1] = cfg->torque_limit > 0.0 ? cfg->torque_limit : 0.0;
  w->every = (int)floor(cfg->update_period / cfg->dt + 0.5);
  if (w->every < 1) w->every = 1;
  w->period = w->every * cfg->dt;
  /* the high level at its start knobs */
  memcpy(w->kc, cfg->k0, sizeof w->kc);
  if (cfg->high_level != RABBIT_WALK_HL_INTERNAL) {
    if (!x0) return config_error(w, "an external high level needs the start state x0");
    return rabbit_walk_set_state(w, 0.0, x0, cfg->beta_nom, NULL, 0, 0.0, 1);
  }
  if ((rc = rabbit_walk_knobs(w, w->kc, w->beta_now, &F, w->jac)) != 0) return rc;
  w->speed = F;
  w->alpha_nom[0] = w->alpha[0] = cfg->alpha1;
  w->alpha_nom[1] = w->alpha[1] = cfg->alpha2;
  w->sh_v1 = w->sh_v = w->ref_v = w->speed;
  memcpy(w->kf, w->kc, sizeof w->kf);
  memcpy(w->k_cmd, w->kc, sizeof w->kc);
  memcpy(w->k_from, w->kc, sizeof w->kc);
  w->log_psi = w->log_alpha[0] = w->log_alpha[1] = w->log_v_des = w->log_y_norm = 0.0;
  if ((rc = set_prediction(w)) != 0) return rc;
  /* the robot */
  if (x0) {
    memcpy(w->x, x0, sizeof w->x);
  } else if ((rc = orbit_start(w, w->beta_now, w->x)) != 0) {
    return rc;
  }
  return rabbit_walk_set_state(w, 0.0, w->x, w->beta_now, NULL, 0, 0.0, 1);
}

int rabbit_walk_set_state(rabbit_walk* w, double t, const double* x, const double* beta,
                          const double* dbeta, int step, double t_step_start, int complete) {
  int rc;
  memmove(w->x, x, sizeof w->x);
  memmove(w->beta, beta, (size_t)w->nb * sizeof(double));
  if (dbeta)
    memmove(w->dbeta, dbeta, (size_t)w->nb * sizeof(double));
  else
    memset(w->dbeta, 0, sizeof w->dbeta);
  memset(w->tau, 0, sizeof w->tau);
  w->t0 = w->t = t;
  w->k = 0;
  w->step = step;
  w->t_step_start = t_step_start;
  w->complete = complete;
  w->impacted = 0;
  w->done = 0;
  w->fall_cause = RABBIT_WALK_FALL_NONE;
  w->fall_detail[0] = '\0';
  w->n_records = 0;
  w->awaiting = 0;
  w->hl_k = 0;
  stats_reset(&w->stats);
  if ((rc = observe(w, w->x, w->beta, w->dbeta, &w->mon)) != 0) return rc;
  stats_add(w, w->x + 10, &w->mon);
  w->sample_due = 1;
  check(w);
  return 0;
}

const char* rabbit_walk_strerror(int code) {
  switch (code) {
    case RABBIT_WALK_DONE: return "done";
    case RABBIT_WALK_FULL: return "an output buffer is full";
    case RABBIT_WALK_STEP: return "a step ended";
    case RABBIT_WALK_UPDATE: return "the external high level is due";
    case RABBIT_WALK_FELL: return "the robot fell";
    case RABBIT_WALK_ERR_CALL: return "a generated function returned an error";
    case RABBIT_WALK_ERR_DEGREE: return "no generated functions for this Bezier degree";
    case RABBIT_WALK_ERR_CONFIG: return "a configuration value is out of range";
    case RABBIT_WALK_ERR_GAIT: return "the start gait has no periodic orbit";
    default: return "unknown code";
  }
}

const char* rabbit_walk_fall_name(int cause) {
  switch (cause) {
    case RABBIT_WALK_FALL_NONE: return "none";
    case RABBIT_WALK_FALL_HIP_LOW: return "hip_low";
    case RABBIT_WALK_FALL_THETA_DOT: return "theta_dot_reversed";
    case RABBIT_WALK_FALL_NORMAL_FORCE: return "normal_force";
    case RABBIT_WALK_FALL_NO_IMPACT: return "no_impact";
    case RABBIT_WALK_FALL_SCUFF: return "scuff";
    case RABBIT_WALK_FALL_DIVERGED: return "diverged";
    case RABBIT_WALK_FALL_SLIP: return "slip";
    default: return "unknown";
  }
}

/* ================================================================== field tables */

typedef struct {
  char name[32]; /* an array, not a pointer: the tables stay read-only data */
  size_t offset, size;
} walk_field;

#define WF(T, f) {#f, offsetof(T, f), sizeof(((T*)0)->f)}

static const walk_field config_fields[] = {
    WF(rabbit_walk_config, M), WF(rabbit_walk_config, dt),
    WF(rabbit_walk_config, substeps), WF(rabbit_walk_config, eps),
    WF(rabbit_walk_config, gains), WF(rabbit_walk_config, reinit_u),
    WF(rabbit_walk_config, event_tol), WF(rabbit_walk_config, torque_limit),
    WF(rabbit_walk_config, hip_min), WF(rabbit_walk_config, theta_dot_min),
    WF(rabbit_walk_config, normal_force_min), WF(rabbit_walk_config, max_step_time),
    WF(rabbit_walk_config, scuff_depth), WF(rabbit_walk_config, friction),
    WF(rabbit_walk_config, contact_strict), WF(rabbit_walk_config, record),
    WF(rabbit_walk_config, knob_map), WF(rabbit_walk_config, active),
    WF(rabbit_walk_config, k0), WF(rabbit_walk_config, knob_scales),
    WF(rabbit_walk_config, torso_bounds), WF(rabbit_walk_config, step_bounds),
    WF(rabbit_walk_config, limits), WF(rabbit_walk_config, failure_bits),
    WF(rabbit_walk_config, valid_knob), WF(rabbit_walk_config, valid_range),
    WF(rabbit_walk_config, beta_nom), WF(rabbit_walk_config, family_n_chart),
    WF(rabbit_walk_config, family_n_segments), WF(rabbit_walk_config, family_knees),
    WF(rabbit_walk_config, family_breaks), WF(rabbit_walk_config, family_coeffs),
    WF(rabbit_walk_config, high_level), WF(rabbit_walk_config, update_period),
    WF(rabbit_walk_config, alpha1), WF(rabbit_walk_config, alpha2),
    WF(rabbit_walk_config, saturation_bisections), WF(rabbit_walk_config, saturation_tol),
    WF(rabbit_walk_config, demand_filter), WF(rabbit_walk_config, knob_filter),
    WF(rabbit_walk_config, speed_tube), WF(rabbit_walk_config, impact_window),
    WF(rabbit_walk_config, max_rate), WF(rabbit_walk_config, reference_tau),
    WF(rabbit_walk_config, lead), WF(rabbit_walk_config, shaping_delay),
    WF(rabbit_walk_config, integral_band), WF(rabbit_walk_config, feedback),
    WF(rabbit_walk_config, feedback_gain), WF(rabbit_walk_config, feedback_steady),
    WF(rabbit_walk_config, feedback_lag),
    WF(rabbit_walk_config, speed_min),
    WF(rabbit_walk_config, speed_max), WF(rabbit_walk_config, reach_tol),
    WF(rabbit_walk_config, critic_enabled), WF(rabbit_walk_config, E_max),
    WF(rabbit_walk_config, rate_band), WF(rabbit_walk_config, error_floor),
    WF(rabbit_walk_config, filter_time), WF(rabbit_walk_config, delta_l),
    WF(rabbit_walk_config, delta_m), WF(rabbit_walk_config, decrease),
    WF(rabbit_walk_config, increase), WF(rabbit_walk_config, alpha_min),
    WF(rabbit_walk_config, demand_kind), WF(rabbit_walk_config, demand_initial),
    WF(rabbit_walk_config, demand_n_changes), WF(rabbit_walk_config, demand_changes),
    WF(rabbit_walk_config, demand_mean), WF(rabbit_walk_config, demand_amplitude),
    WF(rabbit_walk_config, demand_period), WF(rabbit_walk_config, dist_amplitude),
    WF(rabbit_walk_config, dist_joints), WF(rabbit_walk_config, dist_share),
    WF(rabbit_walk_config, dist_phase),
    WF(rabbit_walk_config, dist_first_step), WF(rabbit_walk_config, dist_n_steps),
};

static const walk_field sample_fields[] = {
    WF(rabbit_walk_sample, t), WF(rabbit_walk_sample, x),
    WF(rabbit_walk_sample, step), WF(rabbit_walk_sample, t_step_start),
    WF(rabbit_walk_sample, impact), WF(rabbit_walk_sample, y),
    WF(rabbit_walk_sample, dy), WF(rabbit_walk_sample, S_L),
    WF(rabbit_walk_sample, V_L), WF(rabbit_walk_sample, foot_p),
    WF(rabbit_walk_sample, foot_v), WF(rabbit_walk_sample, grf),
    WF(rabbit_walk_sample, hip), WF(rabbit_walk_sample, knobs),
    WF(rabbit_walk_sample, pace), WF(rabbit_walk_sample, torso),
    WF(rabbit_walk_sample, step_length), WF(rabbit_walk_sample, psi),
    WF(rabbit_walk_sample, alpha), WF(rabbit_walk_sample, v_reference),
    WF(rabbit_walk_sample, bias), WF(rabbit_walk_sample, integral),
    WF(rabbit_walk_sample, v_desired),
    WF(rabbit_walk_sample, tau), WF(rabbit_walk_sample, y_norm),
};

static const walk_field step_fields[] = {
    WF(rabbit_walk_step, index), WF(rabbit_walk_step, t_start),
    WF(rabbit_walk_step, t_impact), WF(rabbit_walk_step, step_length),
    WF(rabbit_walk_step, step_time), WF(rabbit_walk_step, average_speed),
    WF(rabbit_walk_step, peak_abs_u), WF(rabbit_walk_step, peak_abs_torque),
    WF(rabbit_walk_step, min_normal_force), WF(rabbit_walk_step, max_friction_ratio),
    WF(rabbit_walk_step, min_foot_y), WF(rabbit_walk_step, impulse),
    WF(rabbit_walk_step, impulse_friction_ratio), WF(rabbit_walk_step, liftoff_vy),
    WF(rabbit_walk_step, complete), WF(rabbit_walk_step, slip_ticks),
    WF(rabbit_walk_step, impact_slip), WF(rabbit_walk_step, v_desired),
    WF(rabbit_walk_step, v_recommended), WF(rabbit_walk_step, pace),
    WF(rabbit_walk_step, torso), WF(rabbit_walk_step, step_length_c),
    WF(rabbit_walk_step, psi), WF(rabbit_walk_step, alpha1),
    WF(rabbit_walk_step, alpha2), WF(rabbit_walk_step, saturated),
    WF(rabbit_walk_step, out_of_range), WF(rabbit_walk_step, disturbed),
};

#define N_OF(a) ((int)(sizeof(a) / sizeof((a)[0])))

int rabbit_walk_fields(int which, int i, const char** name, long* offset, long* length) {
  const walk_field* table;
  int n;
  switch (which) {
    case 0: table = config_fields; n = N_OF(config_fields); break;
    case 1: table = sample_fields; n = N_OF(sample_fields); break;
    case 2: table = step_fields; n = N_OF(step_fields); break;
    default: return -1;
  }
  if (i < 0 || i >= n) return i == -1 ? n : -1;
  *name = table[i].name;
  *offset = (long)(table[i].offset / sizeof(double));
  *length = (long)(table[i].size / sizeof(double));
  return n;
}

long rabbit_walk_struct_doubles(int which) {
  switch (which) {
    case 0: return (long)(sizeof(rabbit_walk_config) / sizeof(double));
    case 1: return (long)(sizeof(rabbit_walk_sample) / sizeof(double));
    case 2: return (long)(sizeof(rabbit_walk_step) / sizeof(double));
    default: return -1;
  }
}

size_t rabbit_walk_sizeof(void) { return sizeof(rabbit_walk); }
