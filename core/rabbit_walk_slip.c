/* rabbit_walk_slip.c -- the stance contact of the rigid plant with cfg.contact = SLIP.
 *
 * The stance foot sticks while its reaction is inside the Coulomb cone, and slides under
 * kinetic friction F_t = -mu F_n sign(dx_f) when it is not, with its horizontal position x_f
 * a coordinate of the plant (the generated rabbit_sliding_dynamics; the controller keeps its
 * own stuck model and does not know the foot slides).
 *
 * The stick rule, at dx_f = 0 (stuck, or a slide that has just stopped), on the stuck
 * reaction F: stick if F_y > 0 and |F_x| <= mu F_y; else slide against the friction the foot
 * lacks, s = -sign(F_x). Two cases do not slide: F_y <= 0 (lift-off, which the fall checks
 * judge by the normal force), and a slide with no consistent solution, where the foot jams:
 * it stays stuck and the tick is counted (jam_ticks). That is Painleve's case, where the
 * foot's effective inverse inertia kn = G_nn - mu_s G_nt <= 0, and its neighbourhood where
 * kn is small and positive and the sliding normal force F_n comes out negative (seen on the
 * family's orbit for backward slides: kn ~ 0.004 against 0.17 forward, F_n -2700 N while the
 * stuck F_n is +150 N). The onset of a slide inside a tick is the zero
 * of mu F_y - |F_x| on the stuck motion, its end the zero of s dx_f on the sliding motion
 * (Brent's method on the same integrators). A step ends on a new stance foot at rest; an
 * impact while sliding uses rabbit_sliding_impact_map. The path length int |dx_f| dt of one
 * stance over cfg.max_slip is a fall "slip".
 *
 * Lift-off (rabbit_walk_flight.c): where the stuck reaction has F_y <= 0 and the free robot
 * accelerates the foot upward (else it jams, and the fall check judges F_y), at a zero of
 * F_n on the sliding motion, or at a landing into a slide whose F_n would be <= 0. A slide
 * whose F_n comes out <= 0 at its onset, with the stuck F_y > 0, is Painleve's neighbourhood
 * (kn small): the foot jams there, as before the flight phase. In
 * the air until y_f returns to 0 (a zero of y_f on the flight's motion), then the landing
 * impact and the stick rule. The mode machine:
 *
 *   stuck --(cone margin 0: stick rule)--> sliding --(dx_f 0: stick rule)--> stuck
 *   stuck --(F_y <= 0: lift-off)--> flight <--(F_n 0)-- sliding
 *   flight --(y_f 0: landing impact)--> stuck (then the stick rule) or sliding */
#include "rabbit_walk_internal.h"

#define SLIP_EVENTS_MAX 8 /* contact events in one tick; beyond: the foot jams till its end */

int rabbit_wi_slip_mode(const rabbit_walk* w) {
  const rabbit_walk_model* m = &w->model;
  return m->cfg.contact == RABBIT_WALK_CONTACT_SLIP && m->cfg.friction > 0.0 &&
         m->fn[RABBIT_WALK_FN_SLIDING_DYNAMICS] != NULL;
}

/* The sliding plant at x with mu_s = (slide sign) mu: ddq, ddx_f, F = (F_x, F_n) and kn
 * (outputs may be NULL). */
static int sliding(rabbit_walk* w, const double* x, double mu_s, double* ddq, double* ddx_f,
                   double* F, double* kn) {
  const double** arg = w->work.arg;
  double** res = w->work.res;
  double u[RABBIT_NU];
  rabbit_wi_plant_torque(w, x + 10, u);
  arg[RABBIT_PLANT_SLIDING_DYNAMICS_ARG_Q] = x;
  arg[RABBIT_PLANT_SLIDING_DYNAMICS_ARG_DQ] = x + 5;
  arg[RABBIT_PLANT_SLIDING_DYNAMICS_ARG_U] = u;
  arg[RABBIT_PLANT_SLIDING_DYNAMICS_ARG_TAU_DIST] = w->data.tau;
  arg[RABBIT_PLANT_SLIDING_DYNAMICS_ARG_MU_S] = &mu_s;
  arg[RABBIT_PLANT_SLIDING_DYNAMICS_ARG_PARAMS] = w->model.plant_params; /* else unused */
  rabbit_wi_clear_res(w, RABBIT_PLANT_SLIDING_DYNAMICS_N_OUT);
  res[RABBIT_PLANT_SLIDING_DYNAMICS_RES_DDQ] = ddq;
  res[RABBIT_PLANT_SLIDING_DYNAMICS_RES_DDX_F] = ddx_f;
  res[RABBIT_PLANT_SLIDING_DYNAMICS_RES_F] = F;
  res[RABBIT_PLANT_SLIDING_DYNAMICS_RES_KN] = kn;
  return rabbit_wi_call(w, RABBIT_WALK_FN_SLIDING_DYNAMICS);
}

static double mu_s(const rabbit_walk* w) {
  return (double)w->data.slide_dir * w->model.cfg.friction;
}

/* d/dt of X = (x, x_f, dx_f) while sliding: (dq, ddq, du/dt, dx_f, ddx_f). */
static int slide_dx(rabbit_walk* w, const double* X, const double* beta, const double* dbeta,
                    double* dX) {
  double F[2], kn;
  int rc;
  if ((rc = sliding(w, X, mu_s(w), dX + 5, dX + RABBIT_NX + 1, F, &kn)) != 0) return rc;
  if ((rc = rabbit_wi_du(w, X, beta, dbeta, dX + 10)) != 0) return rc;
  memcpy(dX, X + 5, 5 * sizeof(double));
  dX[RABBIT_NX] = X[RABBIT_NX + 1];
  return 0;
}

/* The monitor at x while sliding: the controller's, with the sliding reaction. */
static int observe_sliding(rabbit_walk* w, const double* x, const double* beta,
                           const double* dbeta, rabbit_walk_monitor* m) {
  double kn;
  int rc;
  if ((rc = rabbit_wi_observe(w, x, beta, dbeta, m)) != 0) return rc; /* foot, hip: q only */
  return sliding(w, x, mu_s(w), NULL, NULL, m->grf, &kn);
}

int rabbit_wi_rk4_foot(rabbit_walk* w, rabbit_wi_deriv_fn dx, const double* x,
                       const double* foot, int nf, double h, double* x1, double* foot1,
                       double* beta1) {
  enum { N = RABBIT_NX + RABBIT_WI_FOOT };
  const rabbit_walk_data* d = &w->data;
  const double c[4] = {0.0, 0.5, 0.5, 1.0};
  double k[4][N], X[N], Xs[N], bs[RABBIT_WALK_NB_MAX];
  const int nb = w->model.nb, n = RABBIT_NX + nf;
  int s, i, rc;
  memcpy(X, x, RABBIT_NX * sizeof(double));
  memcpy(X + RABBIT_NX, foot, (size_t)nf * sizeof(double));
  for (s = 0; s < 4; ++s) {
    for (i = 0; i < n; ++i) Xs[i] = s == 0 ? X[i] : X[i] + c[s] * h * k[s - 1][i];
    for (i = 0; i < nb; ++i) bs[i] = d->beta[i] + d->dbeta[i] * (c[s] * h);
    if ((rc = dx(w, Xs, bs, d->dbeta, k[s])) != 0) return rc;
  }
  for (i = 0; i < n; ++i) Xs[i] = X[i] + h / 6.0 * (k[0][i] + 2.0 * k[1][i] + 2.0 * k[2][i] + k[3][i]);
  for (i = 0; i < nb; ++i) beta1[i] = d->beta[i] + d->dbeta[i] * h;
  memcpy(x1, Xs, RABBIT_NX * sizeof(double));
  memcpy(foot1, Xs + RABBIT_NX, (size_t)nf * sizeof(double));
  return 0;
}

/* RK4 over h of the sliding plant: X = (x, x_f, dx_f). */
static int slide_step(rabbit_walk* w, const double* x, const double* foot, double h,
                      double* x1, double* foot1, double* beta1, rabbit_walk_monitor* m1) {
  double bn[RABBIT_WALK_NB_MAX];
  const int rc = rabbit_wi_rk4_foot(w, slide_dx, x, foot, 2, h, x1, foot1, bn);
  if (rc != 0) return rc;
  if (beta1) memcpy(beta1, bn, (size_t)w->model.nb * sizeof(double));
  return m1 ? observe_sliding(w, x1, bn, w->data.dbeta, m1) : 0;
}

int rabbit_wi_segment(rabbit_walk* w, const double* x, const double* foot, double h,
                      double* x1, double* foot1, double* beta1, rabbit_walk_monitor* m1) {
  const rabbit_walk_data* d = &w->data;
  if (d->flight) return rabbit_wi_flight_step(w, x, foot, h, x1, foot1, beta1, m1);
  if (d->slide_dir != 0) {
    foot1[2] = foot1[3] = 0.0;
    return slide_step(w, x, foot, h, x1, foot1, beta1, m1);
  }
  memcpy(foot1, foot, RABBIT_WI_FOOT * sizeof(double));
  return rabbit_wi_integrate(w, x, d->beta, d->dbeta, h, x1, beta1, m1);
}

/* The monitor at the walker's state in the contact's mode. */
static int observe_mode(rabbit_walk* w) {
  rabbit_walk_data* d = &w->data;
  if (d->flight) return rabbit_wi_observe_flight(w, d->x, d->foot, d->beta, d->dbeta, &d->mon);
  if (d->slide_dir != 0) return observe_sliding(w, d->x, d->beta, d->dbeta, &d->mon);
  return rabbit_wi_observe(w, d->x, d->beta, d->dbeta, &d->mon);
}

static void jam(rabbit_walk* w, int count) {
  if (count && !w->data.jammed) w->data.stats.jam_ticks += 1;
  w->data.jammed = 1;
}

/* The foot leaves the ground at the walker's state if the free robot accelerates it upward
 * (forced: at a zero of the slide's F_n, where the free and the sliding foot accelerate
 * alike and F_n goes negative): *lifted = 1, the flight begins (dx_f kept: 0 when stuck,
 * the slide's speed). */
static int take_off(rabbit_walk* w, int forced, int* lifted) {
  rabbit_walk_data* d = &w->data;
  double ddy = 1.0;
  int rc;
  *lifted = 0;
  if (!rabbit_wi_can_fly(w)) return 0;
  if (!forced && (rc = rabbit_wi_lift_acceleration(w, d->x, &ddy)) != 0) return rc;
  if (!(ddy > 0.0)) return 0;
  *lifted = 1;
  d->flight = 1;
  d->slide_dir = 0;
  d->foot[2] = d->foot[3] = 0.0;
  d->airborne = 0.0;
  d->stats.flights += 1;
  return observe_mode(w);
}

/* The stick rule at the stuck state data.(x, mon); forced: at a located onset, where the
 * reaction is on the cone's border, slide whichever side of it the root fell. */
static int stick_rule(rabbit_walk* w, int forced) {
  rabbit_walk_data* d = &w->data;
  const double mu = w->model.cfg.friction, fx = d->mon.grf[0], fy = d->mon.grf[1];
  double F[2], kn;
  int dir, lifted, rc;
  if (fy > 0.0 && !forced && fabs(fx) <= mu * fy) return 0;
  if (++d->slip_events > SLIP_EVENTS_MAX) {
    jam(w, 1);
    return 0;
  }
  if (!(fy > 0.0) && ((rc = take_off(w, 0, &lifted)) != 0 || lifted)) return rc; /* it pulls */
  dir = fx > 0.0 ? -1 : 1;
  if ((rc = sliding(w, d->x, dir * mu, NULL, NULL, F, &kn)) != 0) return rc;
  if (kn > 0.0 && F[1] > 0.0) {
    d->slide_dir = dir;
    d->mon.grf[0] = F[0];
    d->mon.grf[1] = F[1];
    return 0;
  }
  /* Painleve or its neighbourhood (no slide that keeps the foot on the ground: kn <= 0, or
   * kn small and the sliding F_n < 0 though the stuck F_y > 0): the foot jams, as a
   * compliant contact has it (MuJoCo walks these), and it is counted; or a stuck foot that
   * pulls and can neither lift nor slide: the normal force's fall check judges it. */
  jam(w, fy > 0.0);
  return 0;
}

int rabbit_wi_contact_start(rabbit_walk* w) {
  rabbit_walk_data* d = &w->data;
  int rc;
  d->jammed = 0;
  d->slip_events = 0;
  if (!rabbit_wi_slip_mode(w)) return 0;
  if (d->slide_dir != 0 || d->flight || memcmp(d->tau, d->tau_seen, sizeof d->tau) != 0) {
    memcpy(d->tau_seen, d->tau, sizeof d->tau);
    if ((rc = observe_mode(w)) != 0) return rc;
  }
  return rabbit_wi_contact_stick(w);
}

int rabbit_wi_contact_stick(rabbit_walk* w) {
  const rabbit_walk_data* d = &w->data;
  if (!rabbit_wi_slip_mode(w) || d->slide_dir != 0 || d->flight || d->jammed) return 0;
  return stick_rule(w, 0);
}

/* The event functions of the segment from x (data.foot, data.slide_dir) at s. */
static int cone_margin(rabbit_walk* w, const double* x, double s, double* g) {
  double x1[RABBIT_NX], foot1[RABBIT_WI_FOOT];
  rabbit_walk_monitor m;
  const int rc = rabbit_wi_segment(w, x, w->data.foot, s, x1, foot1, NULL, &m);
  *g = w->model.cfg.friction * m.grf[1] - fabs(m.grf[0]);
  return rc;
}

static int slide_speed(rabbit_walk* w, const double* x, double s, double* g) {
  double x1[RABBIT_NX], foot1[RABBIT_WI_FOOT];
  const int rc = rabbit_wi_segment(w, x, w->data.foot, s, x1, foot1, NULL, NULL);
  *g = (double)w->data.slide_dir * foot1[1];
  return rc;
}

static int normal_force(rabbit_walk* w, const double* x, double s, double* g) {
  double x1[RABBIT_NX], foot1[RABBIT_WI_FOOT];
  rabbit_walk_monitor m;
  const int rc = rabbit_wi_segment(w, x, w->data.foot, s, x1, foot1, NULL, &m);
  *g = m.grf[1];
  return rc;
}

static int lift_height(rabbit_walk* w, const double* x, double s, double* g) {
  double x1[RABBIT_NX], foot1[RABBIT_WI_FOOT];
  const int rc = rabbit_wi_segment(w, x, w->data.foot, s, x1, foot1, NULL, NULL);
  *g = foot1[2];
  return rc;
}

/* The sliding foot's events: the slide stops (dx_f = 0) or lifts (F_n = 0), the earlier. */
static int slide_event(rabbit_walk* w, const double* foot1, const rabbit_walk_monitor* m1,
                       double left, int* found, double* s) {
  rabbit_walk_data* d = &w->data;
  const double g1 = (double)d->slide_dir * foot1[1];
  double s_lift;
  int rc;
  if (g1 <= 0.0) { /* the g0 of the onset is 0: moving since */
    const double g0 = fmax((double)d->slide_dir * d->foot[1], DBL_MIN);
    if ((rc = rabbit_wi_brent(w, slide_speed, d->x, left, g0, g1, s)) != 0) return rc;
    *found = RABBIT_WI_EV_STOP;
  }
  if (rabbit_wi_can_fly(w) && d->mon.grf[1] > 0.0 && !(m1->grf[1] > 0.0)) {
    rc = rabbit_wi_brent(w, normal_force, d->x, left, d->mon.grf[1], m1->grf[1], &s_lift);
    if (rc != 0) return rc;
    if (!*found || s_lift < *s) {
      *s = s_lift;
      *found = RABBIT_WI_EV_LIFT;
    }
  }
  return 0;
}

int rabbit_wi_contact_event(rabbit_walk* w, const double* foot1, const rabbit_walk_monitor* m1,
                            double left, int* found, double* s) {
  rabbit_walk_data* d = &w->data;
  const double mu = w->model.cfg.friction;
  double g0, g1;
  int rc = 0;
  *found = 0;
  if (!rabbit_wi_slip_mode(w) || d->jammed || !rabbit_wi_all_finite(foot1, RABBIT_WI_FOOT))
    return 0;
  if (d->flight) {
    if (foot1[2] > 0.0) return 0;
    *found = RABBIT_WI_EV_LAND; /* y_f is 0 at the lift-off: in the air since */
    rc = rabbit_wi_brent(w, lift_height, d->x, left, fmax(d->foot[2], DBL_MIN), foot1[2], s);
  } else if (d->slide_dir != 0) {
    rc = slide_event(w, foot1, m1, left, found, s);
  } else {
    g0 = mu * d->mon.grf[1] - fabs(d->mon.grf[0]);
    g1 = mu * m1->grf[1] - fabs(m1->grf[0]);
    if (!(g0 >= 0.0 && g1 < 0.0)) return 0;
    *found = RABBIT_WI_EV_CONE;
    rc = rabbit_wi_brent(w, cone_margin, d->x, left, g0, g1, s);
  }
  d->contact_event = *found;
  return rc;
}

/* The stance foot lands (data at y_f = 0): the landing impact, then the new mode's monitor
 * and, stuck, the stick rule. A sliding landing into a slide that would pull on the ground
 * (F_n <= 0, near Painleve's case) lifts again if the free foot rises, else it lands stuck
 * (the sticking impulse) and jams. */
static int land(rabbit_walk* w) {
  rabbit_walk_data* d = &w->data;
  double impulse[2], x0[RABBIT_NX], foot0[RABBIT_WI_FOOT];
  int dir, jammed, lifted, rc;
  memcpy(x0, d->x, sizeof x0);
  memcpy(foot0, d->foot, sizeof foot0);
  if ((rc = rabbit_wi_landing(w, d->x, d->foot, 1, &dir, &jammed, impulse)) != 0) return rc;
  d->flight = 0;
  d->slide_dir = dir;
  if ((rc = observe_mode(w)) != 0) return rc;
  if (dir != 0 && !(d->mon.grf[1] > 0.0)) {
    if ((rc = take_off(w, 0, &lifted)) != 0 || lifted) return rc;
    memcpy(d->x, x0, sizeof x0);
    memcpy(d->foot, foot0, sizeof foot0);
    if ((rc = rabbit_wi_landing(w, d->x, d->foot, 0, &dir, &jammed, impulse)) != 0) return rc;
    d->slide_dir = 0;
    jammed = 1;
    if ((rc = observe_mode(w)) != 0) return rc;
  }
  if (jammed) {
    jam(w, 1);
    return 0;
  }
  return dir == 0 ? stick_rule(w, 0) : 0;
}

int rabbit_wi_contact_switch(rabbit_walk* w) {
  rabbit_walk_data* d = &w->data;
  int rc, lifted;
  switch (d->contact_event) {
    case RABBIT_WI_EV_CONE:
      return stick_rule(w, 1);
    case RABBIT_WI_EV_LAND:
      return land(w);
    case RABBIT_WI_EV_LIFT:
      return take_off(w, 1, &lifted);
    default:
      break;
  }
  d->foot[1] = 0.0; /* the slide stops: the stick rule on the stuck reaction */
  d->slide_dir = 0;
  if ((rc = rabbit_wi_observe(w, d->x, d->beta, d->dbeta, &d->mon)) != 0) return rc;
  return stick_rule(w, 0);
}

void rabbit_wi_contact_advance(rabbit_walk* w, const double* foot1, double h) {
  rabbit_walk_data* d = &w->data;
  if (d->slide_dir != 0) d->stats.slide += (double)d->slide_dir * (foot1[0] - d->foot[0]);
  if (d->flight) {
    d->stats.slide += fabs(foot1[0] - d->foot[0]);
    d->stats.flight_time += h;
    d->stats.max_lift = fmax(d->stats.max_lift, foot1[2]);
    d->airborne += h;
  }
  memcpy(d->foot, foot1, RABBIT_WI_FOOT * sizeof(double));
}

void rabbit_wi_contact_new_step(rabbit_walk* w) {
  rabbit_walk_data* d = &w->data;
  memset(d->foot, 0, sizeof d->foot);
  d->slide_dir = 0;
  d->flight = 0;
}
