/* walker.c -- see walker.h. Plain C99; links only the generated library and libm. */
#include "walker.h"

#include <ctype.h>
#include <float.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#define WALKER_API_OF(M)                                                              \
  {                                                                                   \
    M, rabbit_control_m##M##_step, rabbit_control_m##M##_u_io,                        \
        rabbit_control_m##M##_monitor, rabbit_gait_m##M##_hzd, rabbit_gait_m##M##_speed, \
        rabbit_gait_m##M##_speed_char, rabbit_gait_m##M##_characterize                \
  }

int walker_find_api(int M, walker_api* api) {
  switch (M) {
#ifdef RABBIT_HAS_M3
    case 3: {
      const walker_api a = WALKER_API_OF(3);
      *api = a;
      return WALKER_OK;
    }
#endif
#ifdef RABBIT_HAS_M4
    case 4: {
      const walker_api a = WALKER_API_OF(4);
      *api = a;
      return WALKER_OK;
    }
#endif
#ifdef RABBIT_HAS_M5
    case 5: {
      const walker_api a = WALKER_API_OF(5);
      *api = a;
      return WALKER_OK;
    }
#endif
#ifdef RABBIT_HAS_M6
    case 6: {
      const walker_api a = WALKER_API_OF(6);
      *api = a;
      return WALKER_OK;
    }
#endif
    default:
      return WALKER_ERR_DEGREE;
  }
}

void walker_default_config(walker_config* cfg, double target) {
  static const double paper_gains[RABBIT_N_GAINS] = RABBIT_PAPER_GAINS;
  memset(cfg, 0, sizeof *cfg);
  cfg->target = target;
  cfg->damping = 0.5;
  cfg->max_torso_step = 0.02;
  cfg->dt = 1e-3;
  cfg->eps = RABBIT_DEFAULT_EPS;
  cfg->u_max = 0.0;
  cfg->event_tol = 1e-9;
  memcpy(cfg->gains, paper_gains, sizeof paper_gains);
  cfg->hip_min = 0.45;
  cfg->max_step_time = 2.0;
  cfg->scuff_depth = 0.01;
}

const char* walker_strerror(int code) {
  switch (code) {
    case WALKER_OK: return "ok";
    case WALKER_IMPACT: return "impact";
    case WALKER_ERR_CALL: return "a generated function returned an error";
    case WALKER_ERR_DEGREE: return "no generated functions for this Bezier degree";
    case WALKER_ERR_DIVERGED: return "the closed-loop state is not finite";
    case WALKER_ERR_HIP: return "the hip is too low (fall)";
    case WALKER_ERR_THETA: return "dtheta/dt <= 0: the robot falls back";
    case WALKER_ERR_FORCE: return "the stance normal force is negative";
    case WALKER_ERR_SCUFF: return "the swing foot is below the ground behind the stance foot";
    case WALKER_ERR_NO_IMPACT: return "no impact within max_step_time";
    case WALKER_ERR_GAIT: return "the gait has no periodic orbit";
    default: return "unknown error";
  }
}

/* ------------------------------------------------------------------ generated calls */

static int call(walker* w, walker_fn f) {
  return f(w->arg, w->res, w->iw, w->w, 0) == 0 ? WALKER_OK : WALKER_ERR_CALL;
}

static void clear_res(walker* w, int n) {
  int i;
  for (i = 0; i < n; ++i) w->res[i] = NULL;
}

/* rabbit_control_m<M>_step over duration h (1 substep) from x with the walker's gait:
 * x_next and the monitor at the end state. */
static int integrate(walker* w, const double* x, double h, double* x_next, double* foot,
                     double* hip, double* grf) {
  const double n = 1.0;
  w->arg[0] = x;
  w->arg[1] = w->beta;
  w->arg[2] = w->dbeta;
  w->arg[3] = w->cfg.gains;
  w->arg[4] = w->tau;
  w->arg[5] = w->opts;
  w->arg[6] = &h;
  w->arg[7] = &n;
  clear_res(w, 11);
  w->res[0] = x_next;
  w->res[3] = foot;
  w->res[5] = grf;
  w->res[6] = hip;
  return call(w, w->api.step);
}

static int monitor(walker* w, const double* x, double* foot, double* hip, double* grf) {
  w->arg[0] = x;
  w->arg[1] = w->beta;
  w->arg[2] = w->dbeta;
  w->arg[3] = w->cfg.gains;
  w->arg[4] = w->tau;
  w->arg[5] = w->opts;
  clear_res(w, 8);
  w->res[0] = foot;
  w->res[2] = grf;
  w->res[3] = hip;
  return call(w, w->api.monitor);
}

/* u = u_io(q, dq) for the walker's gait: S_L = 0 at (q, dq). */
static int u_io(walker* w, const double* q, const double* dq, double* u) {
  w->arg[0] = q;
  w->arg[1] = dq;
  w->arg[2] = w->beta;
  w->arg[3] = w->dbeta;
  w->arg[4] = w->cfg.gains;
  clear_res(w, 1);
  w->res[0] = u;
  return call(w, w->api.u_io);
}

/* (F, dF/dbeta_c, beta) at w->beta_c around beta_nom. */
static int speed_char(walker* w) {
  w->arg[0] = w->beta_c;
  w->arg[1] = w->beta_nom;
  clear_res(w, 3);
  w->res[0] = &w->F;
  w->res[1] = w->dF;
  w->res[2] = w->beta;
  return call(w, w->api.speed_char);
}

/* ------------------------------------------------------------------ impact location */

static int foot_height(walker* w, double s, double* y) {
  double x[RABBIT_NX], foot[2];
  int rc = integrate(w, w->x, s, x, foot, NULL, NULL);
  *y = foot[1];
  return rc;
}

/* s in (0, h] with foot_y(step(x, s)) = 0, given f(0) = g0 > 0 and f(h) = g1 <= 0 (the
 * tick itself). Brent's method in the form of scipy.optimize.brentq (the algorithm
 * rabbit.hybrid uses, with its tolerances), so both locate the same root. */
static int locate_impact(walker* w, double h, double g0, double g1, double* root) {
  const double xtol = 1e-3 * w->cfg.event_tol, rtol = 4.0 * DBL_EPSILON;
  const int maxiter = 200;
  double xpre = 0.0, xcur = h, xblk = 0.0, fpre = g0, fcur = g1, fblk = 0.0;
  double spre = 0.0, scur = 0.0, sbis, delta, stry, dpre, dblk;
  int i, rc;
  if (fcur == 0.0) {
    *root = xcur;
    return WALKER_OK;
  }
  for (i = 0; i < maxiter; ++i) {
    if (fpre != 0.0 && fcur != 0.0 && (signbit(fpre) != signbit(fcur))) {
      xblk = xpre; /* the bracket is [xcur, xblk] */
      fblk = fpre;
      spre = scur = xcur - xpre;
    }
    if (fabs(fblk) < fabs(fcur)) { /* xcur is the best estimate */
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
      if (xpre == xblk) { /* secant */
        stry = -fcur * (xcur - xpre) / (fcur - fpre);
      } else { /* inverse quadratic */
        dpre = (fpre - fcur) / (xpre - xcur);
        dblk = (fblk - fcur) / (xblk - xcur);
        stry = -fcur * (fblk * dblk - fpre * dpre) / (dblk * dpre * (fblk - fpre));
      }
      if (2.0 * fabs(stry) < fmin(fabs(spre), 3.0 * fabs(sbis) - delta)) {
        spre = scur; /* accept the interpolation */
        scur = stry;
      } else {
        spre = sbis; /* bisect */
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
    rc = foot_height(w, xcur, &fcur);
    if (rc != WALKER_OK) return rc;
  }
  *root = xcur;
  return WALKER_OK;
}

/* ------------------------------------------------------------------ walking */

static int all_finite(const double* v, int n) {
  int i;
  for (i = 0; i < n; ++i)
    if (!isfinite(v[i])) return 0;
  return 1;
}

/* The fall criteria of rabbit.hybrid.HybridSimulator._check at the current sample. */
static int check(const walker* w) {
  if (!all_finite(w->x, RABBIT_NX)) return WALKER_ERR_DIVERGED;
  if (w->hip[1] < w->cfg.hip_min) return WALKER_ERR_HIP;
  if (w->x[5] <= 0.0) return WALKER_ERR_THETA;
  if (w->grf[1] < 0.0) return WALKER_ERR_FORCE;
  if (w->foot[1] < -w->cfg.scuff_depth) return WALKER_ERR_SCUFF;
  if (w->t - w->t_step_start > w->cfg.max_step_time) return WALKER_ERR_NO_IMPACT;
  return WALKER_OK;
}

int walker_init(walker* w, const walker_config* cfg, int M, const double* beta_nom) {
  double guess[2], hzd_delta2, hzd_zeta, D[25], q[5], dphi[5], dq[5], r, inertia, th_dot;
  double theta_plus, theta_minus;
  int i, j, rc;
  memset(w, 0, sizeof *w);
  w->cfg = *cfg;
  rc = walker_find_api(M, &w->api);
  if (rc != WALKER_OK) return rc;
  w->nb = RABBIT_N_BETA(M);
  memcpy(w->beta_nom, beta_nom, (size_t)w->nb * sizeof(double));
  w->opts[0] = cfg->eps;
  w->opts[1] = cfg->u_max;

  /* beta_c of the nominal gait (the first input is only a guess; it is not used) */
  guess[0] = beta_nom[4 * M + 1];
  guess[1] = 0.5;
  w->arg[0] = guess;
  w->arg[1] = w->beta_nom;
  clear_res(w, 2);
  w->res[1] = w->beta_c;
  if ((rc = call(w, w->api.characterize)) != WALKER_OK) return rc;
  /* the gait walked: the characterized nominal gait, with its F and dF/dbeta_c */
  if ((rc = speed_char(w)) != WALKER_OK) return rc;
  if (!(w->cfg.target > 0.0)) w->cfg.target = w->F; /* no target: hold the speed */

  /* post-impact state on the periodic orbit (rabbit.hybrid.post_impact_orbit_state) */
  w->arg[0] = w->beta;
  clear_res(w, 6);
  w->res[3] = &hzd_delta2;
  w->res[4] = &hzd_zeta;
  if ((rc = call(w, w->api.hzd)) != WALKER_OK) return rc;
  if (!(hzd_delta2 > 0.0 && hzd_zeta > 0.0)) return WALKER_ERR_GAIT;
  theta_plus = w->beta[4 * M + 3];
  theta_minus = w->beta[3];
  q[0] = theta_plus;
  dphi[0] = 1.0;
  for (i = 0; i < 4; ++i) {
    q[i + 1] = w->beta[i];
    dphi[i + 1] = M * (w->beta[4 + i] - w->beta[i]) / (theta_minus - theta_plus);
  }
  w->arg[0] = q;
  clear_res(w, 1);
  w->res[0] = D;
  if ((rc = call(w, rabbit_mass_matrix)) != WALKER_OK) return rc;
  inertia = 0.0; /* I = 1^T D Phi' */
  for (j = 0; j < 5; ++j) {
    r = 0.0;
    for (i = 0; i < 5; ++i) r += D[i + 5 * j];
    inertia += r * dphi[j];
  }
  th_dot = sqrt(2.0 * hzd_delta2 * hzd_zeta) / inertia;
  for (i = 0; i < 5; ++i) dq[i] = dphi[i] * th_dot;
  memcpy(w->x, q, sizeof q);
  memcpy(w->x + 5, dq, sizeof dq);
  if ((rc = u_io(w, q, dq, w->x + 10)) != WALKER_OK) return rc;
  if ((rc = monitor(w, w->x, w->foot, w->hip, w->grf)) != WALKER_OK) return rc;
  w->t0 = w->t = 0.0;
  w->k = 0;
  w->step = 0;
  w->t_step_start = 0.0;
  return check(w);
}

/* The step ends at x(s) = xm: impact map, record, speed update, u+; x_plus out. */
static int impact(walker* w, double t_imp, const double* xm, double length,
                  walker_record* rec, double* x_plus) {
  double d;
  int rc;
  w->arg[0] = xm;
  w->arg[1] = xm + 5;
  clear_res(w, 4);
  w->res[0] = x_plus;
  w->res[1] = x_plus + 5;
  if ((rc = call(w, rabbit_impact_map)) != WALKER_OK) return rc;

  rec->index = w->step;
  rec->t_start = w->t_step_start;
  rec->t_impact = t_imp;
  rec->step_length = length;
  rec->step_time = t_imp - w->t_step_start;
  rec->speed = rec->step_time > 0.0 ? length / rec->step_time : NAN;
  rec->F = w->F;
  rec->torso = w->beta_c[0];

  /* speed update: damped Newton step on the torso angle, clipped; the new gait starts now */
  d = 0.0;
  if (w->dF[0] != 0.0) d = w->cfg.damping * (w->cfg.target - w->F) / w->dF[0];
  if (d > w->cfg.max_torso_step) d = w->cfg.max_torso_step;
  if (d < -w->cfg.max_torso_step) d = -w->cfg.max_torso_step;
  w->beta_c[0] += d;
  if ((rc = speed_char(w)) != WALKER_OK) return rc;
  rec->F_next = w->F;
  rec->torso_next = w->beta_c[0];

  /* re-initialize u for the new gait: S_L(0+) = 0 */
  if ((rc = u_io(w, x_plus, x_plus + 5, x_plus + 10)) != WALKER_OK) return rc;
  w->step += 1;
  w->t_step_start = t_imp;
  return WALKER_OK;
}

int walker_tick(walker* w, walker_record* rec) {
  double t_next = w->t0 + (double)(w->k + 1) * w->cfg.dt;
  double h = t_next - w->t, s, g0 = w->foot[1];
  double x1[RABBIT_NX], foot1[2], hip1[2], grf1[2], xm[RABBIT_NX], footm[2], xp[RABBIT_NX];
  int rc, status = WALKER_OK;
  if ((rc = integrate(w, w->x, h, x1, foot1, hip1, grf1)) != WALKER_OK) return rc;
  if (g0 > 0.0 && foot1[1] <= 0.0 && all_finite(x1, RABBIT_NX)) {
    if ((rc = locate_impact(w, h, g0, foot1[1], &s)) != WALKER_OK) return rc;
    if ((rc = integrate(w, w->x, s, xm, footm, NULL, NULL)) != WALKER_OK) return rc;
    if (footm[0] > 0.0) { /* else: behind the stance foot, not an impact (see check) */
      if ((rc = impact(w, w->t + s, xm, footm[0], rec, xp)) != WALKER_OK) return rc;
      status = WALKER_IMPACT;
      if (h - s > 0.0) {
        rc = integrate(w, xp, h - s, x1, foot1, hip1, grf1);
      } else {
        memcpy(x1, xp, sizeof xp);
        rc = monitor(w, x1, foot1, hip1, grf1);
      }
      if (rc != WALKER_OK) return rc;
    }
  }
  memcpy(w->x, x1, sizeof x1);
  memcpy(w->foot, foot1, sizeof foot1);
  memcpy(w->hip, hip1, sizeof hip1);
  memcpy(w->grf, grf1, sizeof grf1);
  w->t = t_next;
  w->k += 1;
  rc = check(w);
  return rc != WALKER_OK ? rc : status;
}

int walker_walk_step(walker* w, walker_record* rec) {
  int rc;
  do {
    rc = walker_tick(w, rec);
  } while (rc == WALKER_OK);
  return rc;
}

/* ------------------------------------------------------------------ gait files */

/* The next whitespace-separated token, skipping '#' comments; 0 at the end of input. */
static int next_token(FILE* in, char* buf, size_t size) {
  int c;
  size_t n = 0;
  for (;;) {
    c = fgetc(in);
    if (c == EOF) return 0;
    if (c == '#') {
      while (c != EOF && c != '\n') c = fgetc(in);
      continue;
    }
    if (!isspace(c)) break;
  }
  while (c != EOF && !isspace(c) && c != '#') {
    if (n + 1 >= size) return 0;
    buf[n++] = (char)c;
    c = fgetc(in);
  }
  if (c == '#') ungetc(c, in);
  buf[n] = '\0';
  return 1;
}

static int parse_double(const char* s, double* v) {
  char* end;
  *v = strtod(s, &end);
  return end != s && *end == '\0' && isfinite(*v);
}

int walker_read_gait(FILE* in, int* M, double beta[WALKER_N_BETA]) {
  char tok[64];
  double v;
  int i, k;
  if (!next_token(in, tok, sizeof tok) || !parse_double(tok, &v)) return -1;
  if (v != floor(v) || v < 1.0 || v > RABBIT_M_MAX) return -1;
  *M = (int)v;
  for (i = 0; i < 4; ++i) {
    for (k = 0; k <= *M; ++k) {
      if (!next_token(in, tok, sizeof tok) || !parse_double(tok, &v)) return -1;
      beta[4 * k + i] = v;
    }
  }
  if (next_token(in, tok, sizeof tok)) return -1; /* trailing data */
  return 0;
}
