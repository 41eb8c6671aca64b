/* rabbit_walk_checks.c -- the plant's checks: the step statistics, the Coulomb friction cone
 * of the stance reaction and of each impact impulse, and the fall criteria. */
#include "rabbit_walk_internal.h"

void rabbit_wi_stats_reset(rabbit_walk_stats* s) {
  s->peak_abs_u = 0.0;
  s->peak_abs_u_cmd = 0.0;
  s->min_normal_force = INFINITY;
  s->max_friction_ratio = 0.0;
  s->min_foot_y = INFINITY;
  s->slip_ticks = 0;
  s->filter_ticks = 0;
  s->jam_ticks = 0;
  s->flights = 0;
  s->slide = 0.0;
  s->flight_time = 0.0;
  s->max_lift = 0.0;
}

void rabbit_wi_stats_add(rabbit_walk* w, const double* u, const rabbit_walk_monitor* m) {
  rabbit_walk_stats* s = &w->data.stats;
  double peak = 0.0, peak_applied = 0.0, applied[RABBIT_NU], ratio;
  const double fx = m->grf[0], fy = m->grf[1];
  int i;
  const rabbit_walk_data* d = &w->data;
  rabbit_wi_plant_torque(w, u, applied);
  for (i = 0; i < RABBIT_NU; ++i) { /* commanded u - dhat; applied clip(clip(u) + the hold) */
    peak = fmax(peak, fabs(u[i] - d->dhat[i]));
    peak_applied = fmax(peak_applied, fabs(applied[i]));
  }
  s->peak_abs_u_cmd = fmax(s->peak_abs_u_cmd, peak);
  s->peak_abs_u = fmax(s->peak_abs_u, peak_applied);
  s->min_foot_y = fmin(s->min_foot_y, m->foot_p[1]);
  s->min_normal_force = fmin(s->min_normal_force, fy);
  if (d->flight) return; /* no reaction in the air: no friction ratio */
  ratio = fy > 0.0 ? fabs(fx) / fy : INFINITY;
  s->max_friction_ratio = fmax(s->max_friction_ratio, ratio);
}

void rabbit_wi_set_fall(rabbit_walk* w, double t, int cause, const char* detail) {
  rabbit_walk_data* d = &w->data;
  d->fall_cause = cause;
  d->fall_time = t;
  d->fall_step = d->step;
  snprintf(d->fall_detail, sizeof d->fall_detail, "%s", detail);
}

int rabbit_wi_config_error(rabbit_walk* w, const char* what) {
  snprintf(w->data.fall_detail, sizeof w->data.fall_detail, "rabbit_walk config: %s", what);
  return RABBIT_WALK_ERR_CONFIG;
}

int rabbit_wi_all_finite(const double* v, int n) {
  int i;
  for (i = 0; i < n; ++i)
    if (!isfinite(v[i])) return 0;
  return 1;
}

/* " (contact = slip: this plant cannot slide)" where SLIP falls back to STRICT, else "". */
static const char* strict_note(const rabbit_walk* w) {
  return w->model.cfg.contact == RABBIT_WALK_CONTACT_SLIP ? " (contact = slip: this plant has no "
                                                           "sliding dynamics)"
                                                         : "";
}

int rabbit_wi_stance_slip(rabbit_walk* w, const rabbit_walk_monitor* m, double t,
                          const char* where) {
  const double mu = w->model.cfg.friction, fx = m->grf[0], fy = m->grf[1];
  char detail[RABBIT_WALK_DETAIL];
  if (!(mu > 0.0)) return 0;
  if (rabbit_wi_slip_mode(w)) { /* the stick-slip judge: sliding or jammed, counted */
    w->data.stats.slip_ticks += w->data.slide_dir != 0 || w->data.jammed;
    return 0;
  }
  if (!(fy > 0.0 && fabs(fx) / fy > mu)) return 0;
  w->data.stats.slip_ticks += 1;
  if (w->model.cfg.contact == RABBIT_WALK_CONTACT_REPORT) return 0;
  snprintf(detail, sizeof detail,
           "stance friction ratio |F_x| / F_y = %.4f > mu = %g at t = %.4f s (stance, %s; "
           "F = (%.1f, %.1f) N)%s",
           fabs(fx) / fy, mu, t, where, fx, fy, strict_note(w));
  rabbit_wi_set_fall(w, t, RABBIT_WALK_FALL_SLIP, detail);
  return 1;
}

int rabbit_wi_slid_too_far(rabbit_walk* w, double t) {
  const rabbit_walk_stats* s = &w->data.stats;
  char detail[RABBIT_WALK_DETAIL];
  if (!rabbit_wi_slip_mode(w) || !(s->slide > w->model.cfg.max_slip)) return 0;
  snprintf(detail, sizeof detail,
           "the stance foot slid %.4f m in this stance > max_slip = %g m (at t = %.4f s; it "
           "is %.4f m from where the step began)",
           s->slide, w->model.cfg.max_slip, t, w->data.foot[0]);
  rabbit_wi_set_fall(w, t, RABBIT_WALK_FALL_SLIP, detail);
  return 1;
}

int rabbit_wi_impact_slip(rabbit_walk* w, double t_imp, const double* impulse, int* fell) {
  const double mu = w->model.cfg.friction, fn = impulse[1];
  const double ratio = fn > 0 ? fabs(impulse[0]) / fn : INFINITY;
  char what[96], detail[RABBIT_WALK_DETAIL];
  const int slip = mu > 0.0 && !(ratio <= mu);
  *fell = 0;
  if (!slip || w->model.cfg.contact == RABBIT_WALK_CONTACT_REPORT) return slip;
  if (fn > 0)
    snprintf(what, sizeof what, "impact impulse |P_x| / P_y = %.4f > mu = %g", ratio, mu);
  else
    snprintf(what, sizeof what, "impact impulse P_y = %.4g N s <= 0", fn);
  snprintf(detail, sizeof detail,
           "%s at t = %.4f s (impact; P = (%.3f, %.3f) N s on the new stance foot)%s", what,
           t_imp, impulse[0], fn,
           rabbit_wi_slip_mode(w) ? "; a rigid impact that slides is not modelled"
                                  : strict_note(w));
  rabbit_wi_set_fall(w, t_imp, RABBIT_WALK_FALL_SLIP, detail);
  *fell = 1;
  return slip;
}

/* The first fall criterion that holds at the current sample (0: none), explained in d. */
static int fall_cause(const rabbit_walk* w, int contact, char* d, size_t size) {
  const rabbit_walk_config* g = &w->model.cfg;
  const rabbit_walk_data* s = &w->data;
  const rabbit_walk_monitor* m = &s->mon;
  if (!rabbit_wi_all_finite(s->x, RABBIT_NX)) {
    snprintf(d, size, "the closed-loop state is not finite");
    return RABBIT_WALK_FALL_DIVERGED;
  }
  if (m->hip[1] < g->hip_min) {
    snprintf(d, size, "hip height %.4f m < %g m", m->hip[1], g->hip_min);
    return RABBIT_WALK_FALL_HIP_LOW;
  }
  if (s->x[5] <= g->theta_dot_min) {
    snprintf(d, size, "dtheta/dt = %.4f rad/s <= %g rad/s", s->x[5], g->theta_dot_min);
    return RABBIT_WALK_FALL_THETA_DOT;
  }
  if (contact && s->flight && (s->airborne > g->max_flight || s->foot[2] > g->max_lift)) {
    snprintf(d, size,
             "the stance foot lifted off: in the air for %.1f ms (max_flight %g ms), "
             "%.3f mm up (max_lift %g mm)",
             1e3 * s->airborne, 1e3 * g->max_flight, 1e3 * s->foot[2], 1e3 * g->max_lift);
    return RABBIT_WALK_FALL_NORMAL_FORCE;
  }
  if (contact && !s->flight && m->grf[1] < g->normal_force_min) {
    snprintf(d, size, "stance normal force %.2f N < %g N", m->grf[1], g->normal_force_min);
    return RABBIT_WALK_FALL_NORMAL_FORCE;
  }
  if (m->foot_p[1] < -g->scuff_depth) {
    snprintf(d, size,
             "the swing foot is %.4f m below the ground at x = %.4f m (it reached the ground "
             "behind the stance foot)",
             -m->foot_p[1], m->foot_p[0]);
    return RABBIT_WALK_FALL_SCUFF;
  }
  if (s->t - s->t_step_start > g->max_step_time) {
    snprintf(d, size, "no impact within %g s of the step start", g->max_step_time);
    return RABBIT_WALK_FALL_NO_IMPACT;
  }
  return RABBIT_WALK_FALL_NONE;
}

int rabbit_wi_check_fall(rabbit_walk* w, int contact) {
  char d[RABBIT_WALK_DETAIL];
  const int cause = fall_cause(w, contact, d, sizeof d);
  if (cause == RABBIT_WALK_FALL_NONE && contact && rabbit_wi_slid_too_far(w, w->data.t)) return 1;
  if (cause == RABBIT_WALK_FALL_NONE)
    return contact ? rabbit_wi_stance_slip(w, &w->data.mon, w->data.t, "at a control tick") : 0;
  rabbit_wi_set_fall(w, w->data.t, cause, d);
  return 1;
}
