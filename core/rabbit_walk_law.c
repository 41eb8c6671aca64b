/* rabbit_walk_law.c -- the high level: the critic (eq. 31-32), the adaptive deforming law
 * (eq. 28-30) in the scaled pseudo-inverse cut to the valid region, the knob follower, and
 * the high level's part of a step's close (walked speed, measured feedback, record). */
#include "rabbit_walk_internal.h"

/* ---- critic (eq. 31-32) */

static void critic_update(rabbit_walk* w, double e, double dt) {
  const rabbit_walk_config* g = &w->model.cfg;
  rabbit_walk_data* d = &w->data;
  int i;
  if (d->has_prev) {
    const double raw = (e - d->e_prev) / dt, a = dt / (g->filter_time + dt);
    d->rate += a * (raw - d->rate);
  }
  d->e_prev = e;
  d->has_prev = 1;
  if (!g->critic_enabled) return;
  d->u_psi = ((d->rate > g->rate_band && e > g->error_floor) || e > g->E_max) ? 1 : 0;
  d->dpsi = -(1.0 / g->delta_l) * (1 - d->u_psi) * d->psi + g->delta_m * d->u_psi * (1 - d->psi);
  d->psi = rabbit_wi_clamp(d->psi + dt * d->dpsi, 0.0, 1.0);
  if (d->psi > 0.6) {
    d->alpha[0] = d->alpha[1] = 0.01;
  } else if (0.35 < d->psi && d->psi < 0.55) {
    if (d->dpsi > 0) /* decay, floored at alpha_min, but never raised to it */
      for (i = 0; i < 2; ++i)
        d->alpha[i] = fmax(d->alpha[i] * (1 - g->decrease * dt), fmin(d->alpha[i], g->alpha_min));
  } else if (d->psi < 0.2) {
    for (i = 0; i < 2; ++i)
      d->alpha[i] = fmin(d->alpha[i] + g->increase * dt, w->model.alpha_nom[i]);
  }
}

void rabbit_walk_critic(rabbit_walk* w, double e_psi, double dt, double* psi, double* alpha) {
  critic_update(w, e_psi, dt);
  if (psi) *psi = w->data.psi;
  if (alpha) {
    alpha[0] = w->data.alpha[0];
    alpha[1] = w->data.alpha[1];
  }
}

/* ---- eq. 28-30 */

/* Largest fraction f in [0, 1] (bisection) with kc + f step valid; quick: 1 or 0. */
static int valid_fraction(rabbit_walk* w, const double* step, int quick, double* f) {
  const int nk = w->model.nk;
  double k[RABBIT_WALK_NK], lo = 0.0, hi = 1.0, mid;
  int i, j, v;
  for (j = 0; j < nk; ++j) k[j] = w->data.kc[j] + step[j];
  if ((v = rabbit_walk_valid(w, k)) < 0) return v;
  if (v) {
    *f = 1.0;
    return 0;
  }
  if (quick) {
    *f = 0.0;
    return 0;
  }
  for (i = 0; i < w->model.cfg.saturation_bisections; ++i) {
    mid = 0.5 * (lo + hi);
    for (j = 0; j < nk; ++j) k[j] = w->data.kc[j] + mid * step[j];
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

/* The knob step over dt of knob set `set` (0: all active knobs; s > 0: the s-th active knob
 * alone) along the scaled minimum-norm direction; 0 when the set does not move F. */
static int knob_step(const rabbit_walk* w, int set, double demand, double dt, double* step) {
  const rabbit_walk_config* g = &w->model.cfg;
  const int nk = w->model.nk;
  double norm = 0.0;
  int j, chosen = -1, count = 0;
  if (set > 0)
    for (j = 0; j < nk; ++j)
      if (g->active[j] && ++count == set) chosen = j;
  for (j = 0; j < nk; ++j) {
    const int on = set == 0 ? g->active[j] != 0 : j == chosen;
    const double Js = on ? w->data.jac[j] * g->knob_scales[j] : 0.0;
    norm += Js * Js;
  }
  if (norm == 0.0) return 0;
  for (j = 0; j < nk; ++j) {
    const int on = set == 0 ? g->active[j] != 0 : j == chosen;
    const double sc = g->knob_scales[j];
    step[j] = on ? dt * (sc * (w->data.jac[j] * sc / norm) * demand) : 0.0;
  }
  return 1;
}

/* eq. 28-30 over dt: the knobs' step along the scaled minimum-norm direction over the active
 * knobs, then (two or more active) each active knob alone; cut to the valid region. */
static int law_update(rabbit_walk* w, double v_des, double dv_des, double dt) {
  const rabbit_walk_config* g = &w->model.cfg;
  rabbit_walk_data* d = &w->data;
  const int nk = w->model.nk;
  const double e = d->speed - v_des;
  const double s_h = e + d->alpha[0] * d->integral;
  const double demand = dv_des - d->alpha[0] * e - d->alpha[1] * s_h;
  const int pinned = d->pinned != 0 && (double)d->pinned == sign(demand);
  double fraction = 0.0, best[RABBIT_WALK_NK] = {0.0, 0.0, 0.0}, step[RABBIT_WALK_NK], f;
  double beta[RABBIT_WALK_NB_MAX];
  int sets, set, j, rc, n_active = 0;
  for (j = 0; j < nk; ++j) n_active += g->active[j] != 0;
  sets = n_active > 1 ? 1 + n_active : 1;
  for (set = 0; set < sets; ++set) {
    if (!knob_step(w, set, demand, dt, step)) continue;
    if ((rc = valid_fraction(w, step, pinned, &f)) != 0) return rc;
    if (f > fraction) {
      fraction = f;
      memcpy(best, step, sizeof best);
    }
    if (f == 1.0) break;
  }
  for (j = 0; j < nk; ++j) d->kc[j] += fraction * best[j];
  d->pinned = fraction == 0.0 ? (int)sign(demand) : 0;
  d->saturated = fraction < 1.0 && fabs(e) > g->saturation_tol * fabs(v_des);
  if (!d->saturated && fabs(e) < g->integral_band) d->integral += e * dt;
  return rabbit_walk_knobs(w, d->kc, beta, &d->speed, d->jac);
}

int rabbit_wi_set_prediction(rabbit_walk* w) {
  double T = NAN, d2 = NAN;
  int rc = rabbit_walk_hzd(w, w->data.beta_now, &T, &d2);
  if (rc != 0) return rc;
  d2 = rabbit_wi_clamp(d2, 1e-6, 1.0 - 1e-6);
  w->data.t_pred = T;
  w->data.lag = T / -log(d2);
  return 0;
}

/* ---- the high level per tick */

/* Where the robot is in its step: sigma in [0, 1] and dsigma/dt from theta = q1. */
static void step_phase(const rabbit_walk* w, double* sigma, double* dsigma) {
  const rabbit_walk_data* d = &w->data;
  const int M = w->model.M;
  const double th_p = d->beta[4 * M + 3], th_m = d->beta[3];
  *sigma = rabbit_wi_clamp((d->x[0] - th_p) / (th_m - th_p), 0.0, 1.0);
  *dsigma = d->x[5] / (th_m - th_p);
}

/* The reference eq. 30 tracks, from the demand (v_des, dv_des) over the update period. */
static void update_reference(rabbit_walk* w, double v_des, double dv_des) {
  const rabbit_walk_config* g = &w->model.cfg;
  rabbit_walk_data* d = &w->data;
  const double trust = d->alpha[0] / w->model.alpha_nom[0];
  const double lead = (g->lead * d->lag + g->shaping_delay * g->demand_filter) * trust;
  const int measured = g->feedback == RABBIT_WALK_FEEDBACK_MEASURED;
  double target, dtarget, lo, hi;
  rabbit_wi_shaper_update(w, v_des, dv_des, w->model.period);
  rabbit_wi_shaper_led(w, lead, &target, &dtarget);
  if (measured) target += d->bias;
  if (measured && d->bias_known && d->has_walked) {
    const double lam = exp(-d->t_pred / d->lag);
    target -= g->feedback_lag * lam / (1.0 - lam) * (d->v_walked - d->sh_v);
  }
  rabbit_wi_tube(w, &lo, &hi);
  rabbit_wi_reference_update(w, target, dtarget, lo, hi, w->model.period);
}

/* One update period of the high level at phase sigma: reference, then eq. 28-30 inside the
 * impact window; the step's saturation and range flags. */
static int update_period(rabbit_walk* w, double v_des, double dv_des, double sigma,
                         double dsigma) {
  const rabbit_walk_config* g = &w->model.cfg;
  rabbit_walk_data* d = &w->data;
  const double period = w->model.period, win = rabbit_wi_window(w, sigma);
  const int measured = g->feedback == RABBIT_WALK_FEEDBACK_MEASURED;
  int rc, out_of_range;
  update_reference(w, v_des, dv_des);
  memcpy(d->k_from, d->k_cmd, sizeof d->k_cmd);
  if (measured) d->ff_pending += d->ref_dv * period;
  if (win > 0.0) {
    const double dtw = win * period;
    double dv_ff = d->ref_dv;
    if (measured) { /* what the reference moved, released over the window left */
      const double left = rabbit_wi_window_left(w, sigma);
      const double share = left > 0.0 ? fmin(1.0, win * dsigma * period / left) : 1.0;
      dv_ff = share * d->ff_pending / dtw;
      d->ff_pending -= share * d->ff_pending;
    }
    if ((rc = law_update(w, d->ref_v, dv_ff, dtw)) != 0) return rc;
    memcpy(d->k_cmd, d->kc, sizeof d->kc);
  }
  out_of_range = !(g->speed_min * (1 - g->reach_tol) <= v_des &&
                   v_des <= g->speed_max * (1 + g->reach_tol));
  d->step_saturated |= d->saturated || out_of_range;
  d->step_out_of_range |= out_of_range;
  return 0;
}

/* The knob follower over the next tick, and the low level's beta, dbeta from it. */
static int follow_knobs(rabbit_walk* w) {
  const rabbit_walk_config* g = &w->model.cfg;
  rabbit_walk_data* d = &w->data;
  const int nk = w->model.nk, every = w->model.every;
  double k_next[RABBIT_WALK_NK], beta_next[RABBIT_WALK_NB_MAX];
  int i, rc;
  if (g->knob_filter > 0.0) {
    for (i = 0; i < nk; ++i)
      rabbit_wi_critically_damped(&d->kf[i], &d->dkf[i], d->k_cmd[i], 1.0 / g->knob_filter,
                                  g->dt);
  } else {
    const double phase = (double)((d->hl_k - 1) % every + 1) / every;
    for (i = 0; i < nk; ++i) d->kf[i] = d->k_from[i] + phase * (d->k_cmd[i] - d->k_from[i]);
  }
  memcpy(k_next, d->kf, sizeof k_next);
  if ((rc = rabbit_wi_knob_beta(w, k_next, beta_next)) != 0) return rc;
  for (i = 0; i < w->model.nb; ++i) { /* beta over the tick: beta(k_f(t)) to beta(k_f(t + dt)) */
    d->beta[i] = d->beta_now[i];
    d->dbeta[i] = (beta_next[i] - d->beta_now[i]) / g->dt;
    d->beta_now[i] = beta_next[i];
  }
  return 0;
}

/* ---- live inputs */

void rabbit_walk_set_demand(rabbit_walk* w, double v, double dv) {
  w->data.v_demand = v;
  w->data.dv_demand = dv;
  w->data.step_demand = v;
}

void rabbit_walk_set_step_demand(rabbit_walk* w, double v) { w->data.step_demand = v; }

void rabbit_walk_set_disturbance(rabbit_walk* w, const double* tau) {
  int i;
  for (i = 0; i < RABBIT_NU; ++i) w->data.tau[i] = tau ? tau[i] : 0.0;
  w->data.disturbed = tau != NULL;
}

void rabbit_walk_set_input(rabbit_walk* w, rabbit_walk_input_fn fn, void* ctx) {
  w->model.input = fn;
  w->model.input_ctx = ctx;
}

void rabbit_walk_get_progress(const rabbit_walk* w, rabbit_walk_progress* p) {
  const rabbit_walk_data* d = &w->data;
  p->t = d->t;
  p->t_step_start = d->t_step_start;
  step_phase(w, &p->sigma, &p->dsigma);
  p->step_time = d->t_pred;
  p->step = d->step;
}

int rabbit_wi_supervise(rabbit_walk* w) {
  const rabbit_walk_config* g = &w->model.cfg;
  rabbit_walk_data* d = &w->data;
  const rabbit_walk_monitor* m = &d->mon;
  double e_psi = 0.0, sigma, dsigma;
  int i, rc;
  if (w->model.input) w->model.input(w, w->model.input_ctx); /* this tick's inputs */
  d->step_disturbed |= d->disturbed;
  d->has_last = 1;
  d->last_t = d->t;
  d->last_x = m->foot_p[0] + d->foot[0]; /* from where the stance foot was at the step start */
  d->last_vx = m->foot_v[0] + d->foot[1];
  d->last_t_start = d->t_step_start;
  for (i = 0; i < RABBIT_NU; ++i) e_psi += m->y[i] * m->y[i] + m->dy[i] * m->dy[i];
  e_psi = sqrt(e_psi);
  critic_update(w, e_psi, g->dt);
  step_phase(w, &sigma, &dsigma);
  if (d->hl_k % w->model.every == 0) {
    rc = update_period(w, d->v_demand, d->dv_demand, sigma, dsigma);
    if (rc != 0) return rc;
  }
  d->hl_k += 1;
  if ((rc = follow_knobs(w)) != 0) return rc;
  d->log_psi = d->psi;
  d->log_alpha[0] = d->alpha[0];
  d->log_alpha[1] = d->alpha[1];
  d->log_v_des = d->v_demand;
  d->log_y_norm = e_psi;
  return 0;
}

/* ---- a step's close */

/* The walked speed of the step that ended at t_imp, and the measured feedback's bias. */
static void walked_speed(rabbit_walk* w, double t_imp) {
  const rabbit_walk_config* g = &w->model.cfg;
  rabbit_walk_data* d = &w->data;
  if (d->has_last) {
    const double duration = t_imp - d->last_t_start;
    if (duration > 0) {
      d->v_prev = d->v_walked;
      d->has_prev_walked = d->has_walked;
      d->v_walked = (d->last_x + d->last_vx * (t_imp - d->last_t)) / duration;
      d->has_walked = 1;
    }
  }
  /* measured feedback: the walked speed of a steady step corrects the model's F. Steady:
   * both F and the walked speed moved less than feedback_steady since the last step, so
   * the walked speed is no longer converging to the orbit (the zero dynamics' lag) */
  if (g->feedback == RABBIT_WALK_FEEDBACK_MEASURED && d->has_walked && d->has_F_closed &&
      d->has_prev_walked &&
      fabs(d->speed - d->F_closed) < g->feedback_steady &&
      fabs(d->v_walked - d->v_prev) < g->feedback_steady) {
    d->bias += g->feedback_gain * ((d->speed - d->v_walked) - d->bias);
    d->bias_known = 1;
  }
  d->F_closed = d->speed;
  d->has_F_closed = 1;
}

int rabbit_wi_close_step(rabbit_walk* w, double t_imp, rabbit_walk_step* r) {
  const rabbit_walk_config* g = &w->model.cfg;
  rabbit_walk_data* d = &w->data;
  double phys[3];
  if (g->high_level != RABBIT_WALK_HL_INTERNAL) {
    r->v_desired = r->v_recommended = r->pace = r->torso = r->step_length_c = NAN;
    r->psi = r->alpha1 = r->alpha2 = r->saturated = r->out_of_range = r->disturbed = NAN;
    return 0;
  }
  walked_speed(w, t_imp);
  rabbit_wi_knob_physical(w, d->kc, phys);
  r->v_desired = d->step_demand;
  r->v_recommended = d->speed;
  r->pace = phys[0];
  r->torso = phys[1];
  r->step_length_c = phys[2];
  r->psi = d->psi;
  r->alpha1 = d->alpha[0];
  r->alpha2 = d->alpha[1];
  r->saturated = d->step_saturated;
  r->out_of_range = d->step_out_of_range;
  r->disturbed = d->step_disturbed;
  d->step_saturated = d->saturated;
  d->step_out_of_range = 0;
  d->step_disturbed = 0;
  return rabbit_wi_set_prediction(w);
}
