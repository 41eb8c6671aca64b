/* rabbit_walk_reference.c -- reference shaping of the high level (docs/control.md): the
 * demand clamped to the reachable range and shaped by two critically damped filters, led by
 * the zero dynamics' lag, held in a tube around the last step's walked speed and rate
 * limited; the phase window in which the knobs move. */
#include "rabbit_walk_internal.h"

double rabbit_wi_clamp(double v, double lo, double hi) { return v < lo ? lo : (v > hi ? hi : v); }

void rabbit_wi_critically_damped(double* v, double* dv, double target, double wn, double dt) {
  const double e0 = *v - target, c2 = *dv + wn * e0, decay = exp(-wn * dt);
  *v = target + (e0 + c2 * dt) * decay;
  *dv = (c2 - wn * (e0 + c2 * dt)) * decay;
}

void rabbit_walk_follow(double* v, double* dv, double target, double tau, double dt) {
  rabbit_wi_critically_damped(v, dv, target, 1.0 / tau, dt);
}

void rabbit_wi_shaper_update(rabbit_walk* w, double v_des, double dv_des, double dt) {
  const rabbit_walk_config* g = &w->model.cfg;
  rabbit_walk_data* d = &w->data;
  const double lo = g->speed_min, hi = g->speed_max, v_c = rabbit_wi_clamp(v_des, lo, hi);
  double v1_old;
  if (g->demand_filter <= 0.0) {
    d->sh_v = v_c;
    d->sh_dv = (lo < v_des && v_des < hi) ? dv_des : 0.0;
    return;
  }
  v1_old = d->sh_v1;
  rabbit_wi_critically_damped(&d->sh_v1, &d->sh_dv1, v_c, 1.0 / g->demand_filter, dt);
  rabbit_wi_critically_damped(&d->sh_v, &d->sh_dv, 0.5 * (v1_old + d->sh_v1),
                              1.0 / g->demand_filter, dt);
}

void rabbit_wi_shaper_led(const rabbit_walk* w, double lead, double* v, double* dv) {
  const rabbit_walk_config* g = &w->model.cfg;
  const rabbit_walk_data* d = &w->data;
  const double tau = g->demand_filter;
  double ddv, vv;
  if (lead <= 0.0 || tau <= 0.0) {
    *v = d->sh_v;
    *dv = d->sh_dv;
    return;
  }
  ddv = (d->sh_v1 - d->sh_v) / (tau * tau) - 2.0 * d->sh_dv / tau;
  vv = d->sh_v + lead * d->sh_dv;
  if (!(g->speed_min <= vv && vv <= g->speed_max)) {
    *v = rabbit_wi_clamp(vv, g->speed_min, g->speed_max);
    *dv = 0.0;
    return;
  }
  *v = vv;
  *dv = d->sh_dv + lead * ddv;
}

void rabbit_wi_reference_update(rabbit_walk* w, double target, double dtarget, double lo,
                                double hi, double dt) {
  const rabbit_walk_config* g = &w->model.cfg;
  rabbit_walk_data* d = &w->data;
  const double v_t = rabbit_wi_clamp(target, lo, hi);
  const double dv_t = (lo < target && target < hi) ? dtarget : 0.0;
  double dv = dv_t + (v_t - d->ref_v) / fmax(g->reference_tau, dt);
  if (g->max_rate > 0.0 && fabs(dv) > g->max_rate) dv = copysign(g->max_rate, dv);
  d->ref_v += dv * dt;
  d->ref_dv = dv;
}

void rabbit_wi_tube(const rabbit_walk* w, double* lo, double* hi) {
  const rabbit_walk_config* g = &w->model.cfg;
  const double t = g->speed_tube, v = w->data.v_walked;
  *lo = g->speed_min;
  *hi = g->speed_max;
  if (t <= 0.0 || !w->data.has_walked) return;
  *lo = fmin(fmax(v / (1.0 + t), g->speed_min), g->speed_max);
  *hi = fmax(fmin(v / fmax(1.0 - t, 1e-6), g->speed_max), g->speed_min);
}

/* Phase window of the knob rate: (2 / e) sin^2(pi sigma / e) on [0, e], 0 after. */
double rabbit_wi_window(const rabbit_walk* w, double sigma) {
  const double e = w->model.cfg.impact_window;
  double s;
  if (e >= 1.0) return 1.0;
  if (!(sigma < e)) return 0.0;
  s = sin(M_PI * sigma / e);
  return 2.0 / e * s * s;
}

/* The window's integral over the rest of the step, int_sigma^1 window ds. */
double rabbit_wi_window_left(const rabbit_walk* w, double sigma) {
  const double e = w->model.cfg.impact_window;
  if (e >= 1.0) return 1.0 - sigma;
  if (!(sigma < e)) return 0.0;
  return (e - sigma) / e + sin(2.0 * M_PI * sigma / e) / (2.0 * M_PI);
}
