/* walker.c -- the closed loop of a scenario in C alone: the same controller as Python.
 *
 *   python -m rabbit.simulate --scenario paper-step --out out/step --export-c step.run
 *   ./build/walker step.run
 *
 * Reads the run (run_file.h), walks it in the C core (rabbit_walk.h: FLBS low level,
 * impacts, the adaptive deforming high level and the critic), its demand and disturbance fed
 * by the scenario driver (rabbit_walk_scenario.h), and prints, after the file's
 * '#' comment lines, one line per step:
 *
 *   step t_impact v_actual v_desired v_recommended pace torso step_length_c saturated
 *
 * with 17 significant digits: the same numbers as steps.csv of the Python run. A fall is
 * reported as a '#' line and exit status 1; bad input: status 2.
 */
#include <stdio.h>
#include <stdlib.h>

#include "run_file.h"

#define SAMPLES 4096
#define STEPS 64

static rabbit_walk walker; /* 120 KB: static, not on the stack */
static rabbit_walk_sample samples[SAMPLES];
static rabbit_walk_step steps[STEPS];
static rabbit_walk_config cfg;
static rabbit_walk_scenario scenario; /* the demand schedule and pulses */
static char comments[4096];

static void print_step(const rabbit_walk_step* r) {
  printf("%d %.17g %.17g %.17g %.17g %.17g %.17g %.17g %d\n", (int)r->index, r->t_impact,
         r->average_speed, r->v_desired, r->v_recommended, r->pace, r->torso, r->step_length_c,
         (int)r->saturated);
}

int main(int argc, char** argv) {
  rabbit_walk_output out;
  char err[512];
  const char* detail;
  long n_steps, i;
  double t_fall;
  int rc, step, cause;
  if (argc != 2) {
    fprintf(stderr, "usage: %s RUN_FILE   (python -m rabbit.simulate ... --export-c RUN_FILE)\n",
            argv[0]);
    return 2;
  }
  if (run_file_read(argv[1], &cfg, &scenario, &n_steps, comments, sizeof comments, err,
                    sizeof err) != 0) {
    fprintf(stderr, "walker: %s\n", err);
    return 2;
  }
  cfg.record = 0; /* the steps are all this program prints */
  rc = rabbit_walk_init(&walker, &cfg, NULL);
  if (rc != 0) {
    rabbit_walk_fall(&walker, NULL, NULL, &detail);
    fprintf(stderr, "walker: %s: %s\n", rabbit_walk_strerror(rc), detail);
    return 2;
  }
  rabbit_walk_set_input(&walker, rabbit_walk_scenario_input, &scenario);
  fputs(comments, stdout);
  printf("# step t_impact v_actual v_desired v_recommended pace torso step_length_c saturated\n");
  out.samples = samples;
  out.samples_cap = SAMPLES;
  out.steps = steps;
  out.steps_cap = STEPS;
  out.stop_each_step = 0;
  out.stop_each_tick = 0;
  do {
    out.n_samples = 0;
    out.n_steps = 0;
    rc = rabbit_walk_run(&walker, n_steps, 1e300, &out);
    for (i = 0; i < out.n_steps; ++i) print_step(&steps[i]);
  } while (rc == RABBIT_WALK_FULL || rc == RABBIT_WALK_STEP);
  if (rc < 0) {
    fprintf(stderr, "walker: %s\n", rabbit_walk_strerror(rc));
    return 2;
  }
  cause = rabbit_walk_fall(&walker, &t_fall, &step, &detail);
  if (cause != RABBIT_WALK_FALL_NONE) {
    printf("# fell at t = %.17g s in step %d: %s (%s)\n", t_fall, step,
           rabbit_walk_fall_name(cause), detail);
    return 1;
  }
  return 0;
}
