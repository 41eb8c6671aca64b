/* rabbit_walk_scenario.h -- a scenario driver for the closed-loop core: the speed demand
 * schedule and the joint disturbance pulses of rabbit.scenario, fed to a walker through its
 * live inputs (rabbit_walk_set_demand, _set_step_demand, _set_disturbance), the same path a
 * joystick or a planner takes. The controller knows neither the schedule nor the pulses.
 *
 *   rabbit_walk_scenario sc;  rabbit_walk_scenario_default(&sc);  ... set fields ...
 *   rabbit_walk_init(&w, &cfg, NULL);
 *   rabbit_walk_set_input(&w, rabbit_walk_scenario_input, &sc);   (sc outlives the run)
 *
 * Demand v_d(s) of the progress s = step + sigma (sigma: the step's phase):
 *   RABBIT_WALK_DEMAND_STEPS  demand_initial, then demand_changes[2 i + 1] from
 *                             s >= demand_changes[2 i] (after_step, speed) on;
 *   RABBIT_WALK_DEMAND_SINE   demand_mean + demand_amplitude sin(2 pi s / demand_period);
 * with rate dv_d/ds ds/dt; the step's record reports v_d(i) (steps) or v_d(i + 1/2) (sine).
 * Pulses: dist_amplitude dist_joints[j] on joint j in steps dist_first_step ..
 * dist_first_step + dist_n_steps - 1, from dist_phase to dist_phase + dist_share of the
 * step's predicted duration after its start. */
#ifndef RABBIT_WALK_SCENARIO_H
#define RABBIT_WALK_SCENARIO_H

#include "rabbit_walk.h"

#define RABBIT_WALK_CHANGES_MAX 64 /* demand changes of a step demand */

typedef enum {
  RABBIT_WALK_DEMAND_STEPS = 0, /* initial, then changes (after_step, speed) */
  RABBIT_WALK_DEMAND_SINE = 1   /* mean + amplitude sin(2 pi s / period), s = step + sigma */
} rabbit_walk_demand_kind;

typedef struct {
  /* ---- demand v_d(s), s = step index + phase sigma */
  rabbit_walk_demand_kind demand_kind;
  double demand_initial;      /* [m/s] */
  int demand_n_changes;
  double demand_changes[2 * RABBIT_WALK_CHANGES_MAX]; /* (after_step, speed) pairs */
  double demand_mean, demand_amplitude, demand_period; /* sine: [m/s], [m/s], [steps] */
  /* ---- joint disturbance pulses (unknown to the controller) */
  double dist_amplitude;      /* [N m]; 0: none */
  double dist_joints[RABBIT_NU]; /* weights per joint */
  double dist_share;          /* of each disturbed step's predicted duration */
  double dist_phase;          /* start of the pulse, as a share of that duration */
  int dist_first_step, dist_n_steps;
} rabbit_walk_scenario;

/* Demand 1 m/s (steps, no change), sine period 30 steps, no pulses (share 0.2, all joints). */
void rabbit_walk_scenario_default(rabbit_walk_scenario* sc);

/* NULL when sc is valid, else what is wrong. */
const char* rabbit_walk_scenario_check(const rabbit_walk_scenario* sc);

/* v_d(s) and dv_d/ds. */
double rabbit_walk_scenario_demand(const rabbit_walk_scenario* sc, double s);
double rabbit_walk_scenario_demand_rate(const rabbit_walk_scenario* sc, double s);

/* The input function (rabbit_walk_set_input) of a scenario: ctx is a rabbit_walk_scenario. */
void rabbit_walk_scenario_input(rabbit_walk* w, void* ctx);

#endif /* RABBIT_WALK_SCENARIO_H */
