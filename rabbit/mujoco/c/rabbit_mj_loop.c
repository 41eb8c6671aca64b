/* rabbit_mj_loop.c -- the MuJoCo plant's closed loop in C (rabbit_mj_loop.h). Every
 * function mirrors a piece of rabbit/mujoco/plant.py and rabbit/mujoco/state.py, named in
 * its comment; the arithmetic is theirs, operation by operation. */
#include "rabbit_mj_loop.h"

#include <math.h>
#include <string.h>

#define RABBIT_MJ_PI_2 1.57079632679489661923 /* math.pi / 2 */
#define RABBIT_MJ_EVENTS_PER_TICK 4           /* room the loop needs before a tick */

/* state.rabbit_state: a = pi/2 + cumsum(theta), da = cumsum(dtheta), reversed for leg b. */
void rabbit_mj_state_of(const mjModel* m, const double* qpos, const double* qvel, int stance,
                        double* x) {
  const double* th = qpos + (m->nq - 5);
  const double* dth = qvel + (m->nv - 5);
  double a[5], da[5], sa = 0.0, sd = 0.0;
  for (int i = 0; i < 5; i++) {
    sa = i ? sa + th[i] : th[i];
    sd = i ? sd + dth[i] : dth[i];
    a[i] = RABBIT_MJ_PI_2 + sa;
    da[i] = sd;
  }
  for (int i = 0; i < 5; i++) {
    x[i] = stance ? a[4 - i] : a[i];
    x[5 + i] = stance ? da[4 - i] : da[i];
  }
}

/* state.world_feet: stance foot position and velocity, swing foot position and velocity
 * (world x, z) from the floating model's joint state. */
static void world_feet(const rabbit_mj_config* c, const mjModel* m, const double* qpos,
                       const double* qvel, int stance, double* ps, double* vs, double* pw,
                       double* vw) {
  double x[10], pos[2] = {0.0, 0.0}, vel[2] = {0.0, 0.0}, pa[2], va[2], pb[2], vb[2];
  const double coeff[5] = {c->tibia, c->femur, 0.0, -c->femur, -c->tibia};
  rabbit_mj_state_of(m, qpos, qvel, 0, x);
  for (int i = 0; i < 5; i++) { /* sum(c * _e(q[i])), sum(c * _de(q[i], dq[i])) */
    double co = cos(x[i]), si = sin(x[i]);
    pos[0] = pos[0] + coeff[i] * -co;
    pos[1] = pos[1] + coeff[i] * si;
    vel[0] = vel[0] + coeff[i] * (si * x[5 + i]);
    vel[1] = vel[1] + coeff[i] * (co * x[5 + i]);
  }
  for (int k = 0; k < 2; k++) {
    pa[k] = qpos[k];
    va[k] = qvel[k];
    pb[k] = pa[k] + pos[k];
    vb[k] = va[k] + vel[k];
    ps[k] = stance ? pb[k] : pa[k];
    vs[k] = stance ? vb[k] : va[k];
    pw[k] = stance ? pa[k] : pb[k];
    vw[k] = stance ? va[k] : vb[k];
  }
}

/* state.floor_contact: MuJoCo's contact force on the stance foot in the last step. */
static void floor_contact(const rabbit_mj_config* c, const mjModel* m, const mjData* d,
                          int stance, double* fn, double* ft, double* ratio) {
  int foot = c->geom[stance];
  mjtNum f[6];
  *fn = 0.0;
  *ft = 0.0;
  *ratio = 0.0;
  for (int i = 0; i < d->ncon; i++) {
    const mjContact* con = d->contact + i;
    if ((con->geom[0] != foot && con->geom[1] != foot) ||
        (con->geom[0] != c->floor && con->geom[1] != c->floor))
      continue;
    mj_contactForce(m, d, i, f);
    if (f[0] > 0) {
      double tangential = sqrt(f[1] * f[1] + f[2] * f[2]);
      *fn += f[0];
      *ft += tangential;
      if (tangential / f[0] > *ratio) *ratio = tangential / f[0];
    }
  }
}

static int finite_state(const mjModel* m, const mjData* d) {
  for (int i = 0; i < m->nq; i++)
    if (!isfinite(d->qpos[i])) return 0;
  for (int i = 0; i < m->nv; i++)
    if (!isfinite(d->qvel[i])) return 0;
  return 1;
}

static int bad_warning(const rabbit_mj_config* c, const mjData* d) {
  for (int k = 0; k < 4; k++)
    if (d->warning[c->bad[k]].number) return 1;
  return 0;
}

static void event(rabbit_mj_state* s, rabbit_mj_buffers* io, int kind, double t, double a,
                  double b) {
  if (io->n_events >= io->events_cap) return; /* not reached: a tick needs room first */
  rabbit_mj_event* e = io->events + io->n_events++;
  e->kind = kind;
  e->step = s->step;
  e->t = t;
  e->a = a;
  e->b = b;
}

/* plant.StepStats of step `index`. */
static void stats_begin(rabbit_mj_stats* st, int index) {
  st->step = index;
  st->max_speed = 0.0;
  st->travel = 0.0;
  st->cone = 0.0;
  st->min_force = INFINITY;
  st->strike_steps = 0.0;
  st->slip_ticks = 0.0;
  st->unloaded_ticks = 0.0;
  st->unloaded_max = 0.0;
}

/* The hip, knees and head above the floor (contact_check's first test); 0 or a fall. */
static int points_check(const rabbit_mj_config* c, const mjData* d, rabbit_mj_state* s,
                        rabbit_mj_buffers* io) {
  double low = d->xpos[3 * c->points[0] + 2];
  for (int k = 1; k < 3; k++) { /* min(...) over the three points, first minimum kept */
    double z = d->xpos[3 * c->points[k] + 2];
    if (z < low) low = z;
  }
  const double* hip = d->xpos + 3 * c->points[1];
  double q3 = RABBIT_MJ_PI_2 + ((d->qpos[2] + d->qpos[3]) + d->qpos[4]); /* np.sum, in order */
  double head_z = hip[2] + c->torso * sin(q3);
  double lowest = head_z < low ? head_z : low;
  if (lowest <= 0.0) {
    event(s, io, RABBIT_MJ_EV_HIP_LOW, s->t, lowest, 0.0);
    return RABBIT_MJ_FELL;
  }
  return 0;
}

/* The stance foot held: its speed, MuJoCo's cone, the slide (contact_check after the strike
 * window). */
static int hold_check(const rabbit_mj_config* c, rabbit_mj_state* s, rabbit_mj_buffers* io,
                      const double* ps, const double* vs, double ratio) {
  double speed = fabs(vs[0]);
  if (speed > s->stats.max_speed) s->stats.max_speed = speed;
  if (!s->hold_set) {
    s->foot_hold = ps[0];
    s->hold_set = 1;
  }
  double moved = fabs(ps[0] - s->foot_hold);
  if (moved > s->stats.travel) s->stats.travel = moved;
  int kind = 0;
  double value = 0.0;
  if (speed > c->slip_speed) {
    kind = RABBIT_MJ_EV_SLIP_SPEED;
    value = speed;
  } else if (ratio > c->friction * (1.0 + c->cone_tolerance)) {
    kind = RABBIT_MJ_EV_SLIP_CONE;
    value = ratio;
  }
  if (kind) {
    s->stats.slip_ticks += 1.0;
    event(s, io, kind, s->t, value, 0.0);
    if (c->contact == 1) return RABBIT_MJ_FELL;
  }
  if (c->contact == 2 && s->stats.travel > c->max_slip) {
    event(s, io, RABBIT_MJ_EV_SLIDE, s->t, s->stats.travel, 0.0);
    return RABBIT_MJ_FELL;
  }
  return 0;
}

/* A settled tick without stance load: strict, a fall; report and slip, a fall once the run of
 * such ticks lasts longer than max_unloaded (a hop the contact lands from is not a fall). */
static int unloaded_check(const rabbit_mj_config* c, rabbit_mj_state* s, rabbit_mj_buffers* io) {
  if (s->load_seen != 0.0) {
    s->unloaded = 0;
    return 0;
  }
  s->unloaded += 1;
  double run = s->unloaded * s->dt;
  s->stats.unloaded_ticks += 1.0;
  if (run > s->stats.unloaded_max) s->stats.unloaded_max = run;
  if (c->contact == 1) {
    event(s, io, RABBIT_MJ_EV_NO_LOAD, s->t, s->dt, 0.0);
    return 1;
  }
  if (run > c->max_unloaded * (1.0 + 1e-9)) {
    event(s, io, RABBIT_MJ_EV_NO_LOAD, s->t, run, c->max_unloaded);
    return 1;
  }
  return 0;
}

/* plant.contact_check: the engine's checks on the state at a control tick. */
static int contact_check(const rabbit_mj_config* c, const mjModel* m, const mjData* d,
                         rabbit_mj_state* s, rabbit_mj_buffers* io) {
  double ps[2], vs[2], pw[2], vw[2], ratio;
  if (!finite_state(m, d)) {
    event(s, io, RABBIT_MJ_EV_NOT_FINITE, s->t, 0.0, 0.0);
    return RABBIT_MJ_FELL;
  }
  world_feet(c, m, d->qpos, d->qvel, s->stance, ps, vs, pw, vw);
  if (points_check(c, d, s, io)) return RABBIT_MJ_FELL;
  int settled = s->t - s->t_step_start >= c->strike_window;
  if (ps[1] > c->lift_height) {
    event(s, io, RABBIT_MJ_EV_LIFT, s->t, ps[1], 0.0);
    return RABBIT_MJ_FELL;
  }
  floor_contact(c, m, d, s->stance, &s->fn, &s->ft, &ratio);
  if (ratio > s->stats.cone) s->stats.cone = ratio;
  if (!settled) {
    s->unloaded = 0;
    return 0;
  }
  if (s->fn < s->stats.min_force) s->stats.min_force = s->fn;
  if (unloaded_check(c, s, io)) return RABBIT_MJ_FELL;
  return hold_check(c, s, io, ps, vs, ratio);
}

/* plant.land: tell the walker of the pending touchdown (x_post: the state now). */
static int land(const rabbit_mj_config* c, const mjModel* m, const mjData* d, rabbit_walk* w,
                rabbit_mj_state* s, rabbit_mj_buffers* io) {
  double post[10];
  rabbit_mj_state_of(m, d->qpos, d->qvel, s->pending_stance, post);
  if (io->n_stats >= io->stats_cap) return RABBIT_MJ_FULL;
  int rc = c->touchdown(w, s->t_impact, s->x_pre, post, io->out);
  if (rc == RABBIT_WALK_FULL || rc < 0) return rc == RABBIT_WALK_FULL ? RABBIT_MJ_FULL : rc;
  io->stats[io->n_stats++] = s->stats;
  s->pending = 0;
  if (rc == RABBIT_WALK_FELL) return RABBIT_MJ_WALKER_FELL;
  s->stance = s->pending_stance;
  s->step += 1;
  s->t_step_start = s->t_impact;
  stats_begin(&s->stats, s->step);
  double ps[2], vs[2], pw[2], vw[2];
  world_feet(c, m, d->qpos, d->qvel, s->stance, ps, vs, pw, vw);
  double v_now = sqrt(vs[0] * vs[0] + vs[1] * vs[1]); /* plant_output.strike_steps */
  double v0 = sqrt(s->v_strike[0] * s->v_strike[0] + s->v_strike[1] * s->v_strike[1]);
  s->stats.strike_steps = v_now < 0.01 * (v0 > 1e-12 ? v0 : 1e-12) ? 0.0 : 1.0;
  s->hold_set = 0;
  return RABBIT_MJ_STEP;
}

/* The swing foot after MuJoCo step i of the tick (from prev, the state it started at): 0, a
 * fall (a scuff), or 1 with the touchdown made pending. */
static int swing_check(const rabbit_mj_config* c, const mjModel* m, const double* prev_qpos,
                       const double* prev_qvel, rabbit_mj_state* s, rabbit_mj_buffers* io,
                       double tk) {
  double ps[2], vs[2], pw[2], vw[2], x[10];
  world_feet(c, m, prev_qpos, prev_qvel, s->stance, ps, vs, pw, vw);
  if (pw[0] - ps[0] <= 0.0) {
    if (tk - s->t_step_start > c->liftoff_grace) {
      event(s, io, RABBIT_MJ_EV_SCUFF, tk, ps[0] - pw[0], tk - s->t_step_start);
      return RABBIT_MJ_FELL;
    }
    return 0;
  }
  rabbit_mj_state_of(m, prev_qpos, prev_qvel, s->stance, x);
  double z = pw[1], back = 0.0;
  if (vw[1] < 0) { /* min(max(z / vw, 0), h) */
    back = z / vw[1];
    if (0.0 > back) back = 0.0;
    if (s->h < back) back = s->h;
  }
  s->t_impact = tk - back;
  for (int i = 0; i < 5; i++) {
    s->x_pre[i] = x[i] - back * x[5 + i];
    s->x_pre[5 + i] = x[5 + i];
  }
  s->pending = 1;
  s->pending_stance = 1 - s->stance;
  s->v_strike[0] = vw[0];
  s->v_strike[1] = vw[1];
  return 1;
}

static void set_ctrl(mjData* d, const double* u0, const double* u1, int i, int sub,
                     int stance) {
  double wgt = (i + 0.5) / sub, u[4];
  for (int k = 0; k < 4; k++) u[k] = u0[k] + (u1[k] - u0[k]) * wgt;
  for (int k = 0; k < 4; k++) d->ctrl[k] = stance ? u[3 - k] : u[k];
}

/* The tick's MuJoCo steps with u ramped from u0 to u1 (the substep loop of run_mujoco). */
static int substeps(const rabbit_mj_config* c, const mjModel* m, mjData* d,
                    rabbit_mj_state* s, rabbit_mj_buffers* io, const double* u0,
                    const double* u1) {
  double prev_qpos[16], prev_qvel[16];
  int old = s->stance, i, rc = 0;
  for (i = 0; i < s->sub; i++) {
    set_ctrl(d, u0, u1, i, s->sub, s->stance);
    memcpy(prev_qpos, d->qpos, sizeof(double) * m->nq);
    memcpy(prev_qvel, d->qvel, sizeof(double) * m->nv);
    mj_step(m, d);
    s->mj_steps++;
    double tk = s->t + i * s->h;
    if (bad_warning(c, d)) {
      event(s, io, RABBIT_MJ_EV_DIVERGED_STEP, tk, 0.0, 0.0);
      return RABBIT_MJ_FELL;
    }
    double load = d->sensordata[c->touch[s->stance]];
    if (load > s->load_seen) s->load_seen = load;
    if (d->sensordata[c->touch[1 - s->stance]] <= 0.0) continue;
    rc = swing_check(c, m, prev_qpos, prev_qvel, s, io, tk);
    if (rc) break;
  }
  if (rc == RABBIT_MJ_FELL) return rc;
  if (s->pending) /* the tick's last steps run on; the walker hears of it at t + dt */
    for (i = i + 1; i < s->sub; i++) {
      set_ctrl(d, u0, u1, i, s->sub, old);
      mj_step(m, d);
      s->mj_steps++;
    }
  return 0;
}

/* The first tick: the control period from the walker's clock, in whole MuJoCo steps. */
static int tick_grid(const rabbit_mj_config* c, const mjModel* m, rabbit_walk* w,
                     rabbit_mj_state* s) {
  double t_now;
  c->get_state(w, &t_now, NULL, NULL, NULL, NULL, NULL, NULL, NULL, NULL);
  s->dt = t_now - s->t;
  s->h = m->opt.timestep;
  s->sub = (int)lround(s->dt / s->h);
  if (s->sub < 1 || fabs(s->sub * s->h - s->dt) > 1e-9 * s->dt) return RABBIT_MJ_ERR_TIMESTEP;
  return 0;
}

static void begin(const rabbit_mj_config* c, rabbit_walk* w, rabbit_mj_state* s) {
  int step = 0;
  c->get_state(w, &s->t, NULL, NULL, NULL, NULL, &step, &s->t_step_start, NULL, NULL);
  s->step = step;
  stats_begin(&s->stats, step);
  s->started = 1;
}

/* One control tick, from its top (re-entered there after RABBIT_MJ_FULL or _STEP). */
static int tick(const rabbit_mj_config* c, const mjModel* m, mjData* d, rabbit_walk* w,
                rabbit_mj_state* s, rabbit_mj_buffers* io) {
  double x[10], u0[4], u1[4], tau[4];
  if (io->events_cap - io->n_events < RABBIT_MJ_EVENTS_PER_TICK) return RABBIT_MJ_FULL;
  if (s->pending) return land(c, m, d, w, s, io);
  if (!finite_state(m, d) || bad_warning(c, d)) {
    event(s, io, RABBIT_MJ_EV_DIVERGED, s->t, 0.0, 0.0);
    return RABBIT_MJ_FELL;
  }
  rabbit_mj_state_of(m, d->qpos, d->qvel, s->stance, x);
  int rc = c->control(w, x, u0, u1, tau, io->out);
  if (rc == RABBIT_WALK_FULL) return RABBIT_MJ_FULL;
  if (rc == RABBIT_WALK_FELL) return RABBIT_MJ_WALKER_FELL;
  if (rc < 0) return rc;
  if (!s->sub && (rc = tick_grid(c, m, w, s)) != 0) return rc;
  if (s->mj_steps > 0 && contact_check(c, m, d, s, io)) return RABBIT_MJ_FELL;
  for (int k = 0; k < 4; k++)
    d->qfrc_applied[c->dofs[k]] = c->gears[k] * (s->stance ? tau[3 - k] : tau[k]);
  s->load_seen = 0.0;
  if ((rc = substeps(c, m, d, s, io, u0, u1)) != 0) return rc;
  s->t = s->t + s->dt;
  return 0;
}

int rabbit_mj_run(const rabbit_mj_config* c, const mjModel* m, mjData* d, rabbit_walk* w,
                  rabbit_mj_state* s, rabbit_mj_buffers* io) {
  if (m->nq > 16 || m->nv > 16 || m->nq < 5 || m->nv < 5) return RABBIT_WALK_ERR_CONFIG;
  if (!s->started) begin(c, w, s);
  for (;;) {
    int rc = tick(c, m, d, w, s, io);
    if (rc) return rc;
  }
}

long rabbit_mj_sizeof(int which) {
  switch (which) {
    case 0: return (long)sizeof(rabbit_mj_config);
    case 1: return (long)sizeof(rabbit_mj_state);
    case 2: return (long)sizeof(rabbit_mj_stats);
    case 3: return (long)sizeof(rabbit_mj_event);
    case 4: return (long)sizeof(rabbit_mj_buffers);
    default: return -1;
  }
}
