/* rabbit_walk_flight.c -- the stance foot in the air (cfg.contact = SLIP): the free robot's
 * dynamics, its integration, the monitor in flight, the lift-off test and the landing.
 *
 * Where the stuck or sliding foot's reaction would pull (F_y < 0), the foot cannot stay on
 * the ground: with the free robot's foot acceleration upward it lifts, and both feet fly,
 * the stance foot at (x_f, y_f) with velocity (dx_f, dy_f) (data.foot) and the robot's
 * angles under rabbit_flight_dynamics. The controller does not know: it keeps its stuck
 * model, on the measured angles. The stance foot lands when y_f returns to 0, by a rigid
 * (plastic) impact on the foot alone: P = -G^-1 v_f- stops it (G the foot's inverse inertia,
 * rabbit_foot_inverse_inertia), inside the friction cone; outside it the foot slides on,
 * with P = P_y (-mu s, 1), s = sign(dx_f-), P_y = -dy_f- / (G_yy - mu s G_yx), as long as
 * that slide keeps its direction through the impact (else the sticking impulse is applied
 * and the tick counted as a jam). The monitor in flight has no reaction (grf = 0), and its
 * swing foot's height and vertical velocity and the hip's height are above the ground
 * (y_f, dy_f added; horizontally it stays relative to the stance foot, as in a slide). */
#include "rabbit_walk_internal.h"

int rabbit_wi_can_fly(const rabbit_walk* w) {
  return w->model.fn[RABBIT_WALK_FN_FLIGHT_DYNAMICS] != NULL &&
         w->model.fn[RABBIT_WALK_FN_FOOT_INERTIA] != NULL;
}

/* The free robot at x: ddq and the stance foot's acceleration dd_f (either may be NULL). */
static int flight(rabbit_walk* w, const double* x, double* ddq, double* dd_f) {
  const double** arg = w->work.arg;
  double** res = w->work.res;
  double u[RABBIT_NU];
  rabbit_wi_plant_torque(w, x + 10, u);
  arg[RABBIT_PLANT_FLIGHT_DYNAMICS_ARG_Q] = x;
  arg[RABBIT_PLANT_FLIGHT_DYNAMICS_ARG_DQ] = x + 5;
  arg[RABBIT_PLANT_FLIGHT_DYNAMICS_ARG_U] = u;
  arg[RABBIT_PLANT_FLIGHT_DYNAMICS_ARG_TAU_DIST] = w->data.tau;
  arg[RABBIT_PLANT_FLIGHT_DYNAMICS_ARG_PARAMS] = w->model.plant_params; /* else unused */
  rabbit_wi_clear_res(w, RABBIT_PLANT_FLIGHT_DYNAMICS_N_OUT);
  res[RABBIT_PLANT_FLIGHT_DYNAMICS_RES_DDQ] = ddq;
  res[RABBIT_PLANT_FLIGHT_DYNAMICS_RES_DD_F] = dd_f;
  return rabbit_wi_call(w, RABBIT_WALK_FN_FLIGHT_DYNAMICS);
}

int rabbit_wi_lift_acceleration(rabbit_walk* w, const double* x, double* ddy_f) {
  double dd_f[2];
  const int rc = flight(w, x, NULL, dd_f);
  *ddy_f = dd_f[1];
  return rc;
}

/* d/dt of X = (x, x_f, dx_f, y_f, dy_f) in flight. */
static int flight_dx(rabbit_walk* w, const double* X, const double* beta, const double* dbeta,
                     double* dX) {
  double dd_f[2];
  int rc;
  if ((rc = flight(w, X, dX + 5, dd_f)) != 0) return rc;
  if ((rc = rabbit_wi_du(w, X, beta, dbeta, dX + 10)) != 0) return rc;
  memcpy(dX, X + 5, 5 * sizeof(double));
  dX[RABBIT_NX] = X[RABBIT_NX + 1];
  dX[RABBIT_NX + 1] = dd_f[0];
  dX[RABBIT_NX + 2] = X[RABBIT_NX + 3];
  dX[RABBIT_NX + 3] = dd_f[1];
  return 0;
}

int rabbit_wi_observe_flight(rabbit_walk* w, const double* x, const double* foot,
                             const double* beta, const double* dbeta, rabbit_walk_monitor* m) {
  const int rc = rabbit_wi_observe(w, x, beta, dbeta, m);
  if (rc != 0) return rc;
  m->grf[0] = m->grf[1] = 0.0;
  m->foot_p[1] += foot[2];
  m->foot_v[1] += foot[3];
  m->hip[1] += foot[2];
  return 0;
}

int rabbit_wi_flight_step(rabbit_walk* w, const double* x, const double* foot, double h,
                          double* x1, double* foot1, double* beta1, rabbit_walk_monitor* m1) {
  double bn[RABBIT_WALK_NB_MAX];
  const int rc = rabbit_wi_rk4_foot(w, flight_dx, x, foot, RABBIT_WI_FOOT, h, x1, foot1, bn);
  if (rc != 0) return rc;
  if (beta1) memcpy(beta1, bn, (size_t)w->model.nb * sizeof(double));
  return m1 ? rabbit_wi_observe_flight(w, x1, foot1, bn, w->data.dbeta, m1) : 0;
}

/* Y (5x2) and G (2x2), column-major, of rabbit_foot_inverse_inertia at q. */
static int foot_inertia(rabbit_walk* w, const double* q, double* Y, double* G) {
  const double** arg = w->work.arg;
  double** res = w->work.res;
  arg[RABBIT_PLANT_FOOT_INVERSE_INERTIA_ARG_Q] = q;
  arg[RABBIT_PLANT_FOOT_INVERSE_INERTIA_ARG_PARAMS] = w->model.plant_params;
  rabbit_wi_clear_res(w, RABBIT_PLANT_FOOT_INVERSE_INERTIA_N_OUT);
  res[RABBIT_PLANT_FOOT_INVERSE_INERTIA_RES_Y] = Y;
  res[RABBIT_PLANT_FOOT_INVERSE_INERTIA_RES_G] = G;
  return rabbit_wi_call(w, RABBIT_WALK_FN_FOOT_INERTIA);
}

int rabbit_wi_landing(rabbit_walk* w, double* x, double* foot, int may_slide, int* slide_dir,
                      int* jammed, double* impulse) {
  const double mu = w->model.cfg.friction, vx = foot[1], vy = foot[3];
  double Y[10], G[4], P[2], det, vt;
  int i, s, rc;
  if ((rc = foot_inertia(w, x, Y, G)) != 0) return rc;
  det = G[0] * G[3] - G[1] * G[2];
  P[0] = -(G[3] * vx - G[2] * vy) / det; /* P = -G^-1 v: the foot stops */
  P[1] = -(-G[1] * vx + G[0] * vy) / det;
  *slide_dir = 0;
  *jammed = 0;
  if (may_slide && !(P[1] > 0.0 && fabs(P[0]) <= mu * P[1])) {
    s = vx > 0.0 ? 1 : vx < 0.0 ? -1 : (P[0] > 0.0 ? -1 : 1);
    const double kn = G[3] - mu * s * G[2];
    const double pn = kn > 0.0 ? -vy / kn : NAN;
    vt = vx + (G[0] * (-mu * s) + G[2]) * pn;
    if (pn > 0.0 && s * vt > 0.0) {
      P[0] = -mu * s * pn;
      P[1] = pn;
      *slide_dir = s;
    } else {
      *jammed = 1; /* no slide through the impact: the sticking impulse, counted */
    }
  }
  for (i = 0; i < 5; ++i) x[5 + i] += Y[i] * P[0] + Y[5 + i] * P[1];
  foot[1] = *slide_dir != 0 ? vx + G[0] * P[0] + G[2] * P[1] : 0.0;
  foot[2] = foot[3] = 0.0;
  impulse[0] = P[0];
  impulse[1] = P[1];
  return 0;
}
