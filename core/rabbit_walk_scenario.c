/* rabbit_walk_scenario.c -- the scenario driver (see rabbit_walk_scenario.h): a demand
 * schedule and disturbance pulses through the walker's live inputs. Uses the public API
 * only. */
#include "rabbit_walk_scenario.h"

#include <math.h>
#include <stddef.h>
#include <string.h>

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

void rabbit_walk_scenario_default(rabbit_walk_scenario* sc) {
  int i;
  memset(sc, 0, sizeof *sc);
  sc->demand_kind = RABBIT_WALK_DEMAND_STEPS;
  sc->demand_initial = 1.0;
  sc->demand_period = 30.0;
  for (i = 0; i < RABBIT_NU; ++i) sc->dist_joints[i] = 1.0;
  sc->dist_share = 0.2;
}

const char* rabbit_walk_scenario_check(const rabbit_walk_scenario* sc) {
  if (sc->demand_kind != RABBIT_WALK_DEMAND_STEPS && sc->demand_kind != RABBIT_WALK_DEMAND_SINE)
    return "demand_kind must be 0 (steps) or 1 (sine)";
  if (sc->demand_n_changes < 0 || sc->demand_n_changes > RABBIT_WALK_CHANGES_MAX)
    return "demand_n_changes must be in 0..RABBIT_WALK_CHANGES_MAX";
  if (sc->demand_kind == RABBIT_WALK_DEMAND_SINE && !(sc->demand_period > 0.0))
    return "demand_period must be > 0";
  return NULL;
}

double rabbit_walk_scenario_demand(const rabbit_walk_scenario* sc, double s) {
  double v;
  int i;
  if (sc->demand_kind == RABBIT_WALK_DEMAND_SINE)
    return sc->demand_mean + sc->demand_amplitude * sin(2.0 * M_PI * s / sc->demand_period);
  v = sc->demand_initial;
  for (i = 0; i < sc->demand_n_changes; ++i)
    if (s >= sc->demand_changes[2 * i]) v = sc->demand_changes[2 * i + 1];
  return v;
}

double rabbit_walk_scenario_demand_rate(const rabbit_walk_scenario* sc, double s) {
  if (sc->demand_kind == RABBIT_WALK_DEMAND_SINE) {
    const double wn = 2.0 * M_PI / sc->demand_period;
    return sc->demand_amplitude * wn * cos(wn * s);
  }
  return 0.0;
}

/* The demand a step's record reports: v_d at the step's start (steps) or middle (sine). */
static double demand_of_step(const rabbit_walk_scenario* sc, int i) {
  return sc->demand_kind == RABBIT_WALK_DEMAND_SINE ? rabbit_walk_scenario_demand(sc, i + 0.5)
                                                    : rabbit_walk_scenario_demand(sc, (double)i);
}

/* Is the pulse on at progress p? */
static int pulse_on(const rabbit_walk_scenario* sc, const rabbit_walk_progress* p) {
  const double since = p->t - p->t_step_start;
  return sc->dist_amplitude != 0.0 && sc->dist_first_step <= p->step &&
         p->step < sc->dist_first_step + sc->dist_n_steps &&
         since >= sc->dist_phase * p->step_time &&
         since < (sc->dist_phase + sc->dist_share) * p->step_time;
}

void rabbit_walk_scenario_input(rabbit_walk* w, void* ctx) {
  const rabbit_walk_scenario* sc = (const rabbit_walk_scenario*)ctx;
  rabbit_walk_progress p;
  double s, tau[RABBIT_NU];
  int i;
  rabbit_walk_get_progress(w, &p);
  s = p.step + p.sigma;
  rabbit_walk_set_demand(w, rabbit_walk_scenario_demand(sc, s),
                         rabbit_walk_scenario_demand_rate(sc, s) * p.dsigma);
  rabbit_walk_set_step_demand(w, demand_of_step(sc, p.step));
  if (!pulse_on(sc, &p)) {
    rabbit_walk_set_disturbance(w, NULL);
    return;
  }
  for (i = 0; i < RABBIT_NU; ++i) tau[i] = sc->dist_amplitude * sc->dist_joints[i];
  rabbit_walk_set_disturbance(w, tau);
}
