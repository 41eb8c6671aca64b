/* rabbit_walk_loop.c -- the loop: one tick (integration, impact, the rest of the tick),
 * rabbit_walk_run, the external plant's rabbit_walk_control and _touchdown, the step record
 * (one bookkeeping for both) and the samples. */
#include "rabbit_walk_internal.h"

/* ---- samples */

void rabbit_wi_fill_sample(const rabbit_walk* w, rabbit_walk_sample* s) {
  const rabbit_walk_data* d = &w->data;
  const rabbit_walk_monitor* m = &d->mon;
  const int internal = w->model.cfg.high_level == RABBIT_WALK_HL_INTERNAL;
  double phys[3] = {NAN, NAN, NAN};
  int i;
  s->t = d->t;
  memcpy(s->x, d->x, sizeof s->x);
  s->step = d->step;
  s->t_step_start = d->t_step_start;
  s->impact = d->impacted;
  memcpy(s->y, m->y, sizeof s->y);
  memcpy(s->dy, m->dy, sizeof s->dy);
  memcpy(s->S_L, m->S_L, sizeof s->S_L);
  s->V_L = m->V_L;
  memcpy(s->foot_p, m->foot_p, sizeof s->foot_p);
  memcpy(s->foot_v, m->foot_v, sizeof s->foot_v);
  memcpy(s->grf, m->grf, sizeof s->grf);
  memcpy(s->hip, m->hip, sizeof s->hip);
  for (i = 0; i < RABBIT_WALK_NK; ++i)
    s->knobs[i] = internal && i < w->model.nk ? d->kf[i] : NAN;
  if (internal) rabbit_wi_knob_physical(w, d->kf, phys);
  s->pace = phys[0];
  s->torso = phys[1];
  s->step_length = phys[2];
  s->psi = internal ? d->log_psi : NAN;
  s->alpha[0] = internal ? d->log_alpha[0] : NAN;
  s->alpha[1] = internal ? d->log_alpha[1] : NAN;
  s->v_desired = internal ? d->log_v_des : NAN;
  s->v_reference = internal ? d->ref_v : NAN;
  s->bias = internal ? d->bias : NAN;
  s->integral = internal ? d->integral : NAN;
  memcpy(s->tau, d->tau, sizeof s->tau);
  s->y_norm = internal ? d->log_y_norm : NAN;
  memcpy(s->dhat, d->dhat, sizeof s->dhat);
  memcpy(s->stance_foot, d->foot, sizeof s->stance_foot);
}

static int emit_sample(rabbit_walk* w, rabbit_walk_output* out) {
  rabbit_walk_data* d = &w->data;
  if (!w->model.cfg.record || !d->sample_due) {
    d->sample_due = 0;
    return 0;
  }
  if (!out || !out->samples || out->n_samples >= out->samples_cap) return 1;
  rabbit_wi_fill_sample(w, &out->samples[out->n_samples++]);
  d->sample_due = 0;
  return 0;
}

static int sample_room(const rabbit_walk* w, const rabbit_walk_output* out) {
  if (!w->model.cfg.record || !w->data.sample_due) return 1;
  return out && out->samples && out->n_samples < out->samples_cap;
}

/* ---- the step record: one bookkeeping for an impact of the plant and a touchdown */

/* The plant part of the record of the step that ends at t_imp with step length `length`
 * (the impact's impulse and slip are the caller's). */
static void plant_record(const rabbit_walk* w, double t_imp, double length,
                         rabbit_walk_step* r) {
  const rabbit_walk_data* d = &w->data;
  r->index = d->step;
  r->t_start = d->t_step_start;
  r->t_impact = t_imp;
  r->step_length = length;
  r->step_time = t_imp - d->t_step_start;
  r->average_speed = r->step_time > 0 ? (length + d->foot[0]) / r->step_time : NAN;
  r->peak_abs_u = d->stats.peak_abs_u;
  r->peak_abs_u_cmd = d->stats.peak_abs_u_cmd;
  r->min_normal_force = d->stats.min_normal_force;
  r->max_friction_ratio = d->stats.max_friction_ratio;
  r->min_foot_y = d->stats.min_foot_y;
  r->complete = d->complete;
  r->slip_ticks = (double)d->stats.slip_ticks;
  r->filter_ticks = (double)d->stats.filter_ticks;
  r->slide = d->stats.slide;
  r->slide_net = d->foot[0];
  r->jam_ticks = (double)d->stats.jam_ticks;
  r->flights = (double)d->stats.flights;
  r->flight_time = d->stats.flight_time;
  r->max_lift = d->stats.max_lift;
}

/* Close the step at t_imp (the high level's part of r) and begin the next one. */
static int next_step(rabbit_walk* w, double t_imp, rabbit_walk_step* r) {
  rabbit_walk_data* d = &w->data;
  int rc;
  if ((rc = rabbit_wi_close_step(w, t_imp, r)) != 0) return rc;
  d->n_records += 1;
  d->step += 1;
  d->t_step_start = t_imp;
  d->complete = 1;
  rabbit_wi_stats_reset(&d->stats);
  return 0;
}

/* The plant's impact at xm (time t_imp, step length = swing-foot x): the impact map, the
 * step's record into r, the next step; x_plus out, *slip on a strict impact slip. */
static int impact(rabbit_walk* w, double t_imp, const double* xm, const double* beta_m,
                  double length, rabbit_walk_step* r, double* x_plus, int* slip) {
  double impulse[2], liftoff[2];
  int rc;
  rc = rabbit_wi_impact_map(w, xm, beta_m, w->data.dbeta, x_plus, impulse, liftoff);
  if (rc != 0) return rc;
  plant_record(w, t_imp, length, r);
  r->impulse[0] = impulse[0];
  r->impulse[1] = impulse[1];
  r->impulse_friction_ratio = impulse[1] > 0 ? fabs(impulse[0]) / impulse[1] : INFINITY;
  r->liftoff_vy = liftoff[1];
  if ((rc = next_step(w, t_imp, r)) != 0) return rc;
  r->impact_slip = rabbit_wi_impact_slip(w, t_imp, impulse, slip);
  return 0;
}

/* ---- one tick */

/* End the run at the state (t, x, mon, beta) of an impact. */
static void stop_at(rabbit_walk* w, double t, const double* x, const rabbit_walk_monitor* m,
                    const double* beta) {
  rabbit_walk_data* d = &w->data;
  d->t = t;
  memcpy(d->x, x, sizeof d->x);
  d->mon = *m;
  memcpy(d->beta, beta, sizeof d->beta);
}

/* The walker's state becomes (x, mon, beta, foot): the end of a segment. */
static void advance(rabbit_walk* w, const double* x, const rabbit_walk_monitor* m,
                    const double* beta, const double* foot, double h) {
  rabbit_walk_data* d = &w->data;
  rabbit_wi_contact_advance(w, foot, h);
  memcpy(d->x, x, sizeof d->x);
  d->mon = *m;
  memcpy(d->beta, beta, sizeof d->beta);
}

/* The impact at t_imp, s into the segment from the walker's state: the impact, and the
 * walker's state after it (the contact's stick rule on the new stance foot). *hit = 0: no
 * impact (the swing foot behind the stance foot: a scuff). *stop: the run ends here. */
static int tick_impact(rabbit_walk* w, double t_imp, double s, long n_steps, int* stop,
                       int* closed, int* hit, rabbit_walk_step* r) {
  rabbit_walk_data* d = &w->data;
  double xm[RABBIT_NX], beta_m[RABBIT_WALK_NB_MAX], xp[RABBIT_NX], foot_m[RABBIT_WI_FOOT];
  rabbit_walk_monitor mm, mp;
  int rc, slip;
  *hit = 0;
  if ((rc = rabbit_wi_segment(w, d->x, d->foot, s, xm, foot_m, beta_m, &mm)) != 0) return rc;
  if (!(mm.foot_p[0] > 0.0)) return 0; /* behind the stance foot: not an impact (a scuff) */
  *hit = 1;
  rabbit_wi_contact_advance(w, foot_m, s);
  rabbit_wi_stats_add(w, xm + 10, &mm);
  if (rabbit_wi_stance_slip(w, &mm, t_imp, "just before the impact") ||
      rabbit_wi_slid_too_far(w, t_imp)) {
    stop_at(w, t_imp, xm, &mm, beta_m);
    *stop = 1;
    return 0;
  }
  if ((rc = impact(w, t_imp, xm, beta_m, mm.foot_p[0], r, xp, &slip)) != 0) return rc;
  *closed = 1;
  rabbit_wi_low_level_impact(w);
  if ((rc = rabbit_wi_low_level_after_impact(w, xp)) != 0) return rc;
  rabbit_wi_contact_new_step(w);
  if ((rc = rabbit_wi_observe(w, xp, beta_m, d->dbeta, &mp)) != 0) return rc;
  rabbit_wi_stats_add(w, xp + 10, &mp);
  d->impacted = 1;
  if (!slip) slip = rabbit_wi_stance_slip(w, &mp, t_imp, "just after the impact");
  if (slip || (n_steps >= 0 && d->n_records >= n_steps)) {
    stop_at(w, t_imp, xp, &mp, beta_m);
    *stop = 1;
    return 0;
  }
  advance(w, xp, &mp, beta_m, d->foot, 0.0);
  return rabbit_wi_contact_stick(w);
}

/* One tick of length h, in segments that end at an event (an impact, once; a contact
 * event of the stick-slip judge); returns 0 and sets *stop when the run must end at the
 * state now (n_steps closed, or a slip at an impact). A closed step goes to *r and
 * *closed = 1. */
static int tick(rabbit_walk* w, double h, long n_steps, int* stop, int* closed,
                rabbit_walk_step* r) {
  rabbit_walk_data* d = &w->data;
  double x1[RABBIT_NX], beta1[RABBIT_WALK_NB_MAX], foot1[RABBIT_WI_FOOT], s, s_c, done = 0.0;
  const double t0 = d->t;
  rabbit_walk_monitor m1;
  int rc, hit = 0, found, impacted = 0;
  *stop = 0;
  *closed = 0;
  d->ticks += 1;
  d->impacted = 0;
  if ((rc = rabbit_wi_contact_start(w)) != 0) return rc;
  while (h - done > 0.0) {
    rc = rabbit_wi_segment(w, d->x, d->foot, h - done, x1, foot1, beta1, &m1);
    if (rc != 0 || (rc = rabbit_wi_contact_event(w, foot1, &m1, h - done, &found, &s_c)) != 0)
      return rc;
    if (!impacted && d->mon.foot_p[1] > 0.0 && m1.foot_p[1] <= 0.0 &&
        rabbit_wi_all_finite(x1, RABBIT_NX)) {
      rc = rabbit_walk_locate_impact(w, d->x, h - done, d->mon.foot_p[1], m1.foot_p[1], &s);
      if (rc == 0 && (!found || s <= s_c))
        rc = tick_impact(w, t0 + done + s, s, n_steps, stop, closed, &hit, r);
      if (rc != 0 || *stop) return rc;
      if ((!found || s <= s_c) && hit) {
        impacted = 1;
        done += s;
        continue;
      }
    }
    if (!found) {
      advance(w, x1, &m1, beta1, foot1, h - done);
      return 0;
    }
    rc = rabbit_wi_segment(w, d->x, d->foot, s_c, x1, foot1, beta1, &m1);
    if (rc != 0) return rc;
    advance(w, x1, &m1, beta1, foot1, s_c); /* to the contact event, then the mode switch */
    done += s_c;
    if ((rc = rabbit_wi_contact_switch(w)) != 0) return rc;
  }
  return 0;
}

/* ---- rabbit_walk_run */

/* The applied torque at the tick start, and the monitor again when it changed: only its
 * reaction when the state did not change and the plant is the controller's model. */
static int filter_now(rabbit_walk* w) {
  rabbit_walk_data* d = &w->data;
  int rc, changed;
  if ((rc = rabbit_wi_low_level_torque(w, d->x, &changed)) != 0 || !changed) return rc;
  if (changed == RABBIT_WI_CHANGED_TORQUE && !w->model.has_plant)
    return rabbit_wi_held_reaction(w, d->x, d->mon.grf);
  return rabbit_wi_observe(w, d->x, d->beta, d->dbeta, &d->mon);
}

/* Before a tick: room in out, and the high level (internal) or the caller's (external).
 * Returns 0 to go on, or what rabbit_walk_run returns. */
static int before_tick(rabbit_walk* w, rabbit_walk_output* out) {
  rabbit_walk_data* d = &w->data;
  if (!sample_room(w, out)) return RABBIT_WALK_FULL;
  if (!out || !out->steps || out->n_steps >= out->steps_cap) return RABBIT_WALK_FULL;
  if (w->model.cfg.high_level == RABBIT_WALK_HL_INTERNAL) return rabbit_wi_supervise(w);
  if (d->hl_k % w->model.every == 0 && !d->awaiting) {
    d->awaiting = 1; /* the caller commands, then calls again */
    return RABBIT_WALK_UPDATE;
  }
  d->awaiting = 0;
  d->hl_k += 1;
  return 0;
}

int rabbit_walk_run(rabbit_walk* w, long n_steps, double t_end, rabbit_walk_output* out) {
  rabbit_walk_data* d = &w->data;
  rabbit_walk_step rec;
  int rc, stop, closed;
  for (;;) {
    double t_next;
    if (d->fall_cause != 0 || d->done || !(d->t < t_end - 1e-12)) {
      if (emit_sample(w, out)) return RABBIT_WALK_FULL;
      return d->fall_cause != 0 ? RABBIT_WALK_FELL : RABBIT_WALK_DONE;
    }
    if ((rc = before_tick(w, out)) != 0) return rc;
    if ((rc = filter_now(w)) != 0) return rc;
    emit_sample(w, out);
    t_next = fmin(d->t0 + (double)(d->k + 1) * w->model.cfg.dt, t_end);
    if ((rc = tick(w, t_next - d->t, n_steps, &stop, &closed, &rec)) != 0) return rc;
    if (closed) out->steps[out->n_steps++] = rec;
    d->sample_due = 1;
    if (stop) {
      d->done = 1;
      continue;
    }
    d->k += 1;
    d->t = t_next;
    rabbit_wi_stats_add(w, d->x + 10, &d->mon);
    rabbit_wi_check_fall(w, 1);
    if (closed && out->stop_each_step && d->fall_cause == 0) return RABBIT_WALK_STEP;
    if (out->stop_each_tick && d->fall_cause == 0) return RABBIT_WALK_TICK;
  }
}

/* ---- an external plant */

int rabbit_walk_control(rabbit_walk* w, const double* x_measured, double* u_now,
                        double* u_next, double* tau_dist, rabbit_walk_output* out) {
  rabbit_walk_data* d = &w->data;
  double x_pred[RABBIT_NX], beta_next[RABBIT_WALK_NB_MAX];
  int rc, changed, i;
  if (w->model.cfg.high_level != RABBIT_WALK_HL_INTERNAL)
    return rabbit_wi_config_error(w, "rabbit_walk_control needs the internal high level");
  if (d->fall_cause != 0) return RABBIT_WALK_FELL;
  if (w->model.cfg.record && (!out || !out->samples || out->n_samples >= out->samples_cap))
    return RABBIT_WALK_FULL;
  memcpy(d->x, x_measured, 10 * sizeof(double));
  if ((rc = rabbit_wi_low_level_torque(w, d->x, &changed)) != 0) return rc;
  if ((rc = rabbit_wi_observe(w, d->x, d->beta, d->dbeta, &d->mon)) != 0) return rc;
  rabbit_wi_stats_add(w, d->x + 10, &d->mon);
  if (rabbit_wi_check_fall(w, 0)) return RABBIT_WALK_FELL;
  if ((rc = rabbit_wi_supervise(w)) != 0) return rc;
  d->sample_due = 1;
  emit_sample(w, out);
  rc = rabbit_wi_integrate(w, d->x, d->beta, d->dbeta, w->model.cfg.dt, x_pred, beta_next, NULL);
  if (rc != 0) return rc;
  for (i = 0; i < RABBIT_NU; ++i) { /* the applied torque, ramped as u (held correction) */
    const double hold = d->holding ? d->u_applied[i] - d->x[10 + i] : 0.0;
    if (u_now) u_now[i] = d->holding ? d->u_applied[i] : d->x[10 + i];
    if (u_next) u_next[i] = x_pred[10 + i] + hold;
  }
  if (tau_dist) memcpy(tau_dist, d->tau, RABBIT_NU * sizeof(double));
  memcpy(d->x + 10, x_pred + 10, RABBIT_NU * sizeof(double));
  memcpy(d->beta, beta_next, (size_t)w->model.nb * sizeof(double));
  d->impacted = 0;
  d->ticks += 1;
  d->k += 1;
  d->t = d->t0 + (double)d->k * w->model.cfg.dt;
  return 0;
}

int rabbit_walk_touchdown(rabbit_walk* w, double t_impact, const double* x_pre,
                          const double* x_post, rabbit_walk_output* out) {
  rabbit_walk_data* d = &w->data;
  rabbit_walk_monitor m;
  rabbit_walk_step* r;
  double x[RABBIT_NX];
  int rc;
  if (d->fall_cause != 0) return RABBIT_WALK_FELL;
  if (!out || !out->steps || out->n_steps >= out->steps_cap) return RABBIT_WALK_FULL;
  memcpy(x, x_pre, 10 * sizeof(double));
  memcpy(x + 10, d->x + 10, RABBIT_NU * sizeof(double));
  if ((rc = rabbit_wi_observe(w, x, d->beta, d->dbeta, &m)) != 0) return rc;
  r = &out->steps[out->n_steps];
  plant_record(w, t_impact, m.foot_p[0], r);
  r->impulse[0] = r->impulse[1] = r->impulse_friction_ratio = r->liftoff_vy = NAN;
  r->impact_slip = 0;
  if ((rc = next_step(w, t_impact, r)) != 0) return rc;
  rabbit_wi_low_level_impact(w);
  out->n_steps += 1;
  d->impacted = 1;
  memcpy(x, x_post, 10 * sizeof(double));
  if (w->model.cfg.reinit_u &&
      (rc = rabbit_wi_u_io(w, x, x + 5, d->beta, d->dbeta, x + 10)) != 0)
    return rc;
  memcpy(d->x, x, sizeof x);
  return rabbit_wi_observe(w, d->x, d->beta, d->dbeta, &d->mon);
}
