/* rabbit_walk_plant.c -- the plant: the torque clip, RK4 on a plant other than the model,
 * one integration of the closed loop, the monitor, impact location (Brent's method) and the
 * impact map. */
#include "rabbit_walk_internal.h"

void rabbit_wi_applied_torque(const rabbit_walk_model* m, const double* u, double* applied) {
  const double lim = m->cfg.torque_limit;
  int i;
  for (i = 0; i < RABBIT_NU; ++i)
    applied[i] = lim > 0.0 ? (u[i] > lim ? lim : (u[i] < -lim ? -lim : u[i])) : u[i];
}

void rabbit_wi_plant_torque(const rabbit_walk* w, const double* u, double* applied) {
  int i;
  rabbit_wi_applied_torque(&w->model, u, applied);
  if (!w->data.holding) return;
  for (i = 0; i < RABBIT_NU; ++i) applied[i] += w->data.u_hold[i];
  rabbit_wi_applied_torque(&w->model, applied, applied);
}

/* The inputs (x, beta, dbeta, gains, tau, opts) of step, step1 and monitor. */
static void set_ctl_args(rabbit_walk* w, const double* x, const double* beta,
                         const double* dbeta) {
  const double** arg = w->work.arg;
  arg[RABBIT_WI_CTL(STEP_ARG_X)] = x;
  arg[RABBIT_WI_CTL(STEP_ARG_BETA)] = beta;
  arg[RABBIT_WI_CTL(STEP_ARG_DBETA)] = dbeta;
  arg[RABBIT_WI_CTL(STEP_ARG_GAINS)] = w->model.gains;
  arg[RABBIT_WI_CTL(STEP_ARG_TAU_DIST)] = w->data.tau;
  arg[RABBIT_WI_CTL(STEP_ARG_OPTS)] = w->model.opts;
}

int rabbit_wi_du(rabbit_walk* w, const double* x, const double* beta, const double* dbeta,
                 double* du) {
  const double** arg = w->work.arg;
  arg[RABBIT_WI_CTL(DU_ARG_X)] = x;
  arg[RABBIT_WI_CTL(DU_ARG_BETA)] = beta;
  arg[RABBIT_WI_CTL(DU_ARG_DBETA)] = dbeta;
  arg[RABBIT_WI_CTL(DU_ARG_GAINS)] = w->model.gains;
  arg[RABBIT_WI_CTL(DU_ARG_OPTS)] = w->model.opts;
  rabbit_wi_clear_res(w, RABBIT_WI_CTL(DU_N_OUT));
  w->work.res[RABBIT_WI_CTL(DU_RES_DU)] = du;
  return rabbit_wi_call(w, RABBIT_WALK_FN_DU);
}

/* dx/dt = (dq, plant ddq at the applied torque + tau, the controller's du/dt) at x, beta
 * (also the controller's own model while a correction is held: rabbit_wi_plant_torque). */
static int plant_dx(rabbit_walk* w, const double* x, const double* beta, const double* dbeta,
                    double* dx) {
  const double** arg = w->work.arg;
  double u[RABBIT_NU];
  int rc;
  rabbit_wi_plant_torque(w, x + 10, u);
  arg[RABBIT_PLANT_FORWARD_DYNAMICS_ARG_Q] = x;
  arg[RABBIT_PLANT_FORWARD_DYNAMICS_ARG_DQ] = x + 5;
  arg[RABBIT_PLANT_FORWARD_DYNAMICS_ARG_U] = u;
  arg[RABBIT_PLANT_FORWARD_DYNAMICS_ARG_TAU_DIST] = w->data.tau;
  arg[RABBIT_PLANT_FORWARD_DYNAMICS_ARG_PARAMS] = w->model.plant_params; /* else unused */
  rabbit_wi_clear_res(w, RABBIT_PLANT_FORWARD_DYNAMICS_N_OUT);
  w->work.res[RABBIT_PLANT_FORWARD_DYNAMICS_RES_DDQ] = dx + 5;
  if ((rc = rabbit_wi_call(w, RABBIT_WALK_FN_FORWARD_DYNAMICS)) != 0) return rc;
  if ((rc = rabbit_wi_du(w, x, beta, dbeta, dx + 10)) != 0) return rc;
  memcpy(dx, x + 5, 5 * sizeof(double));
  return 0;
}

/* Classical RK4 over h on a plant other than the model (the same scheme as the generated
 * step: beta(t) = beta + dbeta t inside the step). */
static int plant_step(rabbit_walk* w, const double* x, const double* beta, const double* dbeta,
                      double h, double* x_next, double* beta_next, rabbit_walk_monitor* m) {
  double k[4][RABBIT_NX], xs[RABBIT_NX], bs[RABBIT_WALK_NB_MAX], bn[RABBIT_WALK_NB_MAX];
  const double c[4] = {0.0, 0.5, 0.5, 1.0};
  const int nb = w->model.nb;
  int s, i, rc;
  for (s = 0; s < 4; ++s) {
    for (i = 0; i < RABBIT_NX; ++i) xs[i] = s == 0 ? x[i] : x[i] + c[s] * h * k[s - 1][i];
    for (i = 0; i < nb; ++i) bs[i] = beta[i] + dbeta[i] * (c[s] * h);
    if ((rc = plant_dx(w, xs, bs, dbeta, k[s])) != 0) return rc;
  }
  for (i = 0; i < RABBIT_NX; ++i)
    xs[i] = x[i] + h / 6.0 * (k[0][i] + 2.0 * k[1][i] + 2.0 * k[2][i] + k[3][i]);
  for (i = 0; i < nb; ++i) bn[i] = beta[i] + dbeta[i] * h;
  if (x_next) memcpy(x_next, xs, sizeof xs);
  if (beta_next) memcpy(beta_next, bn, (size_t)nb * sizeof(double));
  return m ? rabbit_wi_observe(w, xs, bn, dbeta, m) : 0;
}

/* The monitor's outputs, from port index `first` (foot_p) on, into m. */
static void set_monitor_res(rabbit_walk* w, int first, rabbit_walk_monitor* m) {
  double** res = w->work.res;
  const int o = first - RABBIT_WI_CTL(MONITOR_RES_FOOT_P); /* the same order in all three */
  res[o + RABBIT_WI_CTL(MONITOR_RES_FOOT_P)] = m->foot_p;
  res[o + RABBIT_WI_CTL(MONITOR_RES_FOOT_V)] = m->foot_v;
  res[o + RABBIT_WI_CTL(MONITOR_RES_GRF)] = m->grf;
  res[o + RABBIT_WI_CTL(MONITOR_RES_HIP)] = m->hip;
  res[o + RABBIT_WI_CTL(MONITOR_RES_Y)] = m->y;
  res[o + RABBIT_WI_CTL(MONITOR_RES_DY)] = m->dy;
  res[o + RABBIT_WI_CTL(MONITOR_RES_S_L)] = m->S_L;
  res[o + RABBIT_WI_CTL(MONITOR_RES_V_L)] = &m->V_L;
}

int rabbit_wi_integrate(rabbit_walk* w, const double* x, const double* beta,
                        const double* dbeta, double h, double* x_next, double* beta_next,
                        rabbit_walk_monitor* m) {
  static const double no_hold[RABBIT_NU] = {0.0, 0.0, 0.0, 0.0}; /* read-only */
  const double n = (double)w->model.cfg.substeps; /* the step's n input is a double */
  const int one = w->model.cfg.substeps == 1; /* step1: no n input nor n_used output */
  const double* hold = w->data.holding ? w->data.u_hold : no_hold;
  if (w->model.has_plant) return plant_step(w, x, beta, dbeta, h, x_next, beta_next, m);
  set_ctl_args(w, x, beta, dbeta);
  w->work.arg[RABBIT_WI_CTL(STEP_ARG_DT)] = &h;
  w->work.arg[RABBIT_WI_CTL(STEP_ARG_N)] = &n;
  w->work.arg[one ? RABBIT_WI_CTL(STEP1_ARG_U_HOLD) : RABBIT_WI_CTL(STEP_ARG_U_HOLD)] = hold;
  rabbit_wi_clear_res(w, RABBIT_WI_CTL(STEP_N_OUT));
  w->work.res[RABBIT_WI_CTL(STEP_RES_X_NEXT)] = x_next;
  w->work.res[RABBIT_WI_CTL(STEP_RES_BETA_NEXT)] = beta_next;
  if (m)
    set_monitor_res(w, one ? RABBIT_WI_CTL(STEP1_RES_FOOT_P) : RABBIT_WI_CTL(STEP_RES_FOOT_P),
                    m);
  return rabbit_wi_call(w, one ? RABBIT_WALK_FN_STEP1 : RABBIT_WALK_FN_STEP);
}

int rabbit_wi_observe_foot_hip(rabbit_walk* w, const double* x, rabbit_walk_monitor* m) {
  const double** arg = w->work.arg;
  const double* params = w->model.plant_params; /* NULL for the own model: unused */
  double points[10];
  int rc;
  arg[RABBIT_PLANT_SWING_FOOT_ARG_Q] = x;
  arg[RABBIT_PLANT_SWING_FOOT_ARG_DQ] = x + 5;
  arg[RABBIT_PLANT_SWING_FOOT_ARG_PARAMS] = params;
  rabbit_wi_clear_res(w, RABBIT_PLANT_SWING_FOOT_N_OUT);
  w->work.res[RABBIT_PLANT_SWING_FOOT_RES_P] = m->foot_p;
  w->work.res[RABBIT_PLANT_SWING_FOOT_RES_V] = m->foot_v;
  if ((rc = rabbit_wi_call(w, RABBIT_WALK_FN_SWING_FOOT)) != 0) return rc;
  arg[RABBIT_PLANT_KINEMATICS_ARG_Q] = x;
  arg[RABBIT_PLANT_KINEMATICS_ARG_PARAMS] = params;
  rabbit_wi_clear_res(w, RABBIT_PLANT_KINEMATICS_N_OUT);
  w->work.res[RABBIT_PLANT_KINEMATICS_RES_POINTS] = points;
  if ((rc = rabbit_wi_call(w, RABBIT_WALK_FN_KINEMATICS)) != 0) return rc;
  m->hip[0] = points[2]; /* points (2 x 5, column-major): knee_st, hip, head, ... */
  m->hip[1] = points[3];
  return 0;
}

/* The plant's foot, reaction and hip at x, when the plant is another model. */
static int observe_plant(rabbit_walk* w, const double* x, rabbit_walk_monitor* m) {
  const double** arg = w->work.arg;
  const double* params = w->model.plant_params; /* non-NULL: the last input of each */
  double ddq[5], u[RABBIT_NU];
  int rc;
  if ((rc = rabbit_wi_observe_foot_hip(w, x, m)) != 0) return rc;
  rabbit_wi_plant_torque(w, x + 10, u);
  arg[RABBIT_PLANT_FORWARD_DYNAMICS_ARG_Q] = x;
  arg[RABBIT_PLANT_FORWARD_DYNAMICS_ARG_DQ] = x + 5;
  arg[RABBIT_PLANT_FORWARD_DYNAMICS_ARG_U] = u;
  arg[RABBIT_PLANT_FORWARD_DYNAMICS_ARG_TAU_DIST] = w->data.tau;
  arg[RABBIT_PLANT_FORWARD_DYNAMICS_ARG_PARAMS] = params;
  rabbit_wi_clear_res(w, RABBIT_PLANT_FORWARD_DYNAMICS_N_OUT);
  w->work.res[RABBIT_PLANT_FORWARD_DYNAMICS_RES_DDQ] = ddq;
  if ((rc = rabbit_wi_call(w, RABBIT_WALK_FN_FORWARD_DYNAMICS)) != 0) return rc;
  arg[RABBIT_PLANT_STANCE_FORCE_ARG_Q] = x;
  arg[RABBIT_PLANT_STANCE_FORCE_ARG_DQ] = x + 5;
  arg[RABBIT_PLANT_STANCE_FORCE_ARG_DDQ] = ddq;
  arg[RABBIT_PLANT_STANCE_FORCE_ARG_PARAMS] = params;
  rabbit_wi_clear_res(w, RABBIT_PLANT_STANCE_FORCE_N_OUT);
  w->work.res[RABBIT_PLANT_STANCE_FORCE_RES_F] = m->grf;
  return rabbit_wi_call(w, RABBIT_WALK_FN_STANCE_FORCE);
}

int rabbit_wi_observe(rabbit_walk* w, const double* x, const double* beta, const double* dbeta,
                      rabbit_walk_monitor* m) {
  int rc;
  set_ctl_args(w, x, beta, dbeta);
  rabbit_wi_clear_res(w, RABBIT_WI_CTL(MONITOR_N_OUT));
  set_monitor_res(w, RABBIT_WI_CTL(MONITOR_RES_FOOT_P), m);
  rc = rabbit_wi_call(w, RABBIT_WALK_FN_MONITOR);
  if (rc != 0 || !(w->model.has_plant || w->data.holding)) return rc;
  return observe_plant(w, x, m);
}

/* A pair of the plant's contact functions (contact SLIP) into slots a, b: the plant's own,
 * else this library's (own: own_a, own_b; parametric: par_a, par_b); NULL for another
 * library's plant that has none, and both NULL unless both are there. */
static void set_pair(rabbit_walk_model* m, int a, int b, rabbit_walk_fn pa, rabbit_walk_fn pb,
                     int par, int other, rabbit_walk_fn own_a, rabbit_walk_fn own_b,
                     rabbit_walk_fn par_a, rabbit_walk_fn par_b) {
  rabbit_walk_fn fa = par ? par_a : other ? NULL : own_a;
  rabbit_walk_fn fb = par ? par_b : other ? NULL : own_b;
  if (other && pa) fa = pa;
  if (other && pb) fb = pb;
  m->fn[a] = fa && fb ? fa : NULL;
  m->fn[b] = fa && fb ? fb : NULL;
}

/* The plant's sliding and flight functions (contact SLIP). */
static void set_sliding(rabbit_walk_model* m, const rabbit_walk_plant* plant, int par, int other) {
  const int p = plant != NULL;
  set_pair(m, RABBIT_WALK_FN_SLIDING_DYNAMICS, RABBIT_WALK_FN_SLIDING_IMPACT,
           p ? plant->sliding_dynamics : NULL, p ? plant->sliding_impact_map : NULL, par, other,
           rabbit_sliding_dynamics, rabbit_sliding_impact_map, rabbit_plant_sliding_dynamics,
           rabbit_plant_sliding_impact_map);
  set_pair(m, RABBIT_WALK_FN_FLIGHT_DYNAMICS, RABBIT_WALK_FN_FOOT_INERTIA,
           p ? plant->flight_dynamics : NULL, p ? plant->foot_inverse_inertia : NULL, par, other,
           rabbit_flight_dynamics, rabbit_foot_inverse_inertia, rabbit_plant_flight_dynamics,
           rabbit_plant_foot_inverse_inertia);
}

void rabbit_walk_set_plant(rabbit_walk* w, const rabbit_walk_plant* plant) {
  rabbit_walk_model* m = &w->model;
  const int par = plant != NULL && plant->params != NULL;
  const int other = plant != NULL && (plant->forward_dynamics != NULL || par);
  const rabbit_walk_plant own = {rabbit_forward_dynamics, rabbit_stance_force,
                                 rabbit_swing_foot,       rabbit_kinematics,
                                 rabbit_impact_map,       NULL, NULL, NULL, NULL, NULL};
  const rabbit_walk_plant param = {rabbit_plant_forward_dynamics, rabbit_plant_stance_force,
                                   rabbit_plant_swing_foot,       rabbit_plant_kinematics,
                                   rabbit_plant_impact_map,       NULL, NULL, NULL, NULL, NULL};
  const rabbit_walk_plant* dflt = par ? &param : &own; /* for the NULL members */
  const rabbit_walk_plant* p = other ? plant : &own;
  m->has_plant = other;
  m->plant_params = par ? plant->params : NULL;
  m->fn[RABBIT_WALK_FN_FORWARD_DYNAMICS] =
      p->forward_dynamics ? p->forward_dynamics : dflt->forward_dynamics;
  m->fn[RABBIT_WALK_FN_STANCE_FORCE] = p->stance_force ? p->stance_force : dflt->stance_force;
  m->fn[RABBIT_WALK_FN_SWING_FOOT] = p->swing_foot ? p->swing_foot : dflt->swing_foot;
  m->fn[RABBIT_WALK_FN_KINEMATICS] = p->kinematics ? p->kinematics : dflt->kinematics;
  m->fn[RABBIT_WALK_FN_IMPACT_MAP] = p->impact_map ? p->impact_map : dflt->impact_map;
  set_sliding(m, plant, par, other);
  rabbit_wi_observe(w, w->data.x, w->data.beta, w->data.dbeta, &w->data.mon);
}

/* ---- impact */

int rabbit_wi_impact_map(rabbit_walk* w, const double* xm, const double* beta,
                         const double* dbeta, double* x_plus, double* impulse, double* liftoff) {
  const double** arg = w->work.arg;
  double** res = w->work.res;
  const double v_f[2] = {w->data.foot[1], w->data.foot[3]}; /* 0 unless it slides or flies */
  const int sliding = (v_f[0] != 0.0 || v_f[1] != 0.0) &&
                      w->model.fn[RABBIT_WALK_FN_SLIDING_IMPACT] != NULL;
  int rc;
  arg[RABBIT_PLANT_IMPACT_MAP_ARG_Q] = xm;
  arg[RABBIT_PLANT_IMPACT_MAP_ARG_DQ] = xm + 5;
  arg[RABBIT_PLANT_IMPACT_MAP_ARG_PARAMS] = w->model.plant_params; /* else unused */
  if (sliding) {
    arg[RABBIT_PLANT_SLIDING_IMPACT_MAP_ARG_V_F] = v_f;
    arg[RABBIT_PLANT_SLIDING_IMPACT_MAP_ARG_PARAMS] = w->model.plant_params;
  }
  rabbit_wi_clear_res(w, RABBIT_PLANT_IMPACT_MAP_N_OUT);
  res[RABBIT_PLANT_IMPACT_MAP_RES_Q_PLUS] = x_plus;
  res[RABBIT_PLANT_IMPACT_MAP_RES_DQ_PLUS] = x_plus + 5;
  res[RABBIT_PLANT_IMPACT_MAP_RES_IMPULSE] = impulse;
  res[RABBIT_PLANT_IMPACT_MAP_RES_LIFTOFF] = liftoff;
  rc = rabbit_wi_call(w, sliding ? RABBIT_WALK_FN_SLIDING_IMPACT : RABBIT_WALK_FN_IMPACT_MAP);
  if (rc != 0) return rc;
  if (w->model.cfg.reinit_u)
    return rabbit_wi_u_io(w, x_plus, x_plus + 5, beta, dbeta, x_plus + 10);
  memcpy(x_plus + 10, xm + 10, RABBIT_NU * sizeof(double));
  return 0;
}

static int foot_height(rabbit_walk* w, const double* x, double s, double* g) {
  double xs[RABBIT_NX], foot[RABBIT_WI_FOOT];
  rabbit_walk_monitor m;
  int rc = rabbit_wi_segment(w, x, w->data.foot, s, xs, foot, NULL, &m);
  *g = m.foot_p[1];
  return rc;
}

/* One step of Brent's method (scipy's brentq): the next step scur from the bracket. */
static void brent_step(double xpre, double xcur, double xblk, double fpre, double fcur,
                       double fblk, double delta, double sbis, double* spre, double* scur) {
  double stry, dpre, dblk;
  if (fabs(*spre) > delta && fabs(fcur) < fabs(fpre)) {
    if (xpre == xblk) {
      stry = -fcur * (xcur - xpre) / (fcur - fpre);
    } else {
      dpre = (fpre - fcur) / (xpre - xcur);
      dblk = (fblk - fcur) / (xblk - xcur);
      stry = -fcur * (fblk * dblk - fpre * dpre) / (dblk * dpre * (fblk - fpre));
    }
    if (2.0 * fabs(stry) < fmin(fabs(*spre), 3.0 * fabs(sbis) - delta)) {
      *spre = *scur;
      *scur = stry;
      return;
    }
  }
  *spre = sbis;
  *scur = sbis;
}

int rabbit_wi_brent(rabbit_walk* w, rabbit_wi_event_fn event, const double* x, double h,
                    double g0, double g1, double* root) {
  const double xtol = 1e-3 * w->model.cfg.event_tol, rtol = 4.0 * DBL_EPSILON;
  double xpre = 0.0, xcur = h, xblk = 0.0, fpre = g0, fcur = g1, fblk = 0.0;
  double spre = 0.0, scur = 0.0, sbis, delta;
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
    brent_step(xpre, xcur, xblk, fpre, fcur, fblk, delta, sbis, &spre, &scur);
    xpre = xcur;
    fpre = fcur;
    if (fabs(scur) > delta)
      xcur += scur;
    else
      xcur += (sbis > 0.0 ? delta : -delta);
    if ((rc = event(w, x, xcur, &fcur)) != 0) return rc;
  }
  *root = xcur;
  return 0;
}

int rabbit_walk_locate_impact(rabbit_walk* w, const double* x, double h, double g0, double g1,
                              double* root) {
  return rabbit_wi_brent(w, foot_height, x, h, g0, g1, root);
}
