/* live_demand.c -- a speed demand that changes between ticks from outside the controller.
 *
 *   python -m rabbit.simulate --scenario paper-step --out out/step --export-c step.run
 *   printf '0 1.0 0\n3.0 1.3 0\n6.5 0.9 0\n' | ./build/live_demand step.run
 *
 * Reads the run's configuration (run_file.h; its demand schedule and pulses are not used)
 * and a demand table on stdin, one row `t v dv` per line ([s], [m/s], [m/s^2], t
 * increasing): from time t on, the demand is v with rate dv. The walker runs one tick at a
 * time (out.stop_each_tick); between two ticks this program looks up the row in force at the
 * walker's time and hands it to rabbit_walk_set_demand, as a joystick or a planner would.
 * It prints, after the file's '#' lines, one line per step with 17 significant digits:
 *
 *   step t_impact v_actual v_desired v_recommended pace torso step_length_c saturated
 *
 * (v_desired: the live demand when the step closed). A fall is a '#' line and exit status
 * 1; bad input: status 2.
 */
#include <stdio.h>
#include <stdlib.h>

#include "run_file.h"

#define ROWS 4096
#define STEPS 64

static rabbit_walk walker; /* static, not on the stack */
static rabbit_walk_step steps[STEPS];
static rabbit_walk_config cfg;
static rabbit_walk_scenario unused; /* the run file's schedule: the demand comes from stdin */
static char comments[4096];
static double table[ROWS][3];

static long read_table(FILE* in) {
  long n = 0;
  while (n < ROWS && fscanf(in, "%lf %lf %lf", &table[n][0], &table[n][1], &table[n][2]) == 3) {
    if (n > 0 && !(table[n][0] > table[n - 1][0])) return -1;
    ++n;
  }
  return n > 0 && table[0][0] <= 0.0 ? n : -1;
}

/* The demand in force at time t: the last row with row t <= t. */
static void set_demand_at(rabbit_walk* w, long n, long* row) {
  double t;
  rabbit_walk_get_state(w, &t, NULL, NULL, NULL, NULL, NULL, NULL, NULL, NULL);
  while (*row + 1 < n && table[*row + 1][0] <= t) ++*row;
  rabbit_walk_set_demand(w, table[*row][1], table[*row][2]);
}

static void print_step(const rabbit_walk_step* r) {
  printf("%d %.17g %.17g %.17g %.17g %.17g %.17g %.17g %d\n", (int)r->index, r->t_impact,
         r->average_speed, r->v_desired, r->v_recommended, r->pace, r->torso, r->step_length_c,
         (int)r->saturated);
}

/* Walk n_steps steps, the demand looked up between every two ticks. */
static int walk(long n_steps, long n_rows) {
  rabbit_walk_output out = {NULL, 0, 0, steps, STEPS, 0, 0, 1};
  long row = 0, i;
  int rc;
  set_demand_at(&walker, n_rows, &row);
  do {
    out.n_steps = 0;
    rc = rabbit_walk_run(&walker, n_steps, 1e300, &out);
    for (i = 0; i < out.n_steps; ++i) print_step(&steps[i]);
    if (rc == RABBIT_WALK_TICK) set_demand_at(&walker, n_rows, &row);
  } while (rc == RABBIT_WALK_TICK || rc == RABBIT_WALK_FULL);
  return rc;
}

int main(int argc, char** argv) {
  char err[512];
  const char* detail;
  long n_steps, n_rows;
  double t_fall;
  int rc, step, cause;
  if (argc != 2) {
    fprintf(stderr, "usage: %s RUN_FILE < DEMAND_TABLE   (rows: t v dv)\n", argv[0]);
    return 2;
  }
  if (run_file_read(argv[1], &cfg, &unused, &n_steps, comments, sizeof comments, err,
                    sizeof err) != 0) {
    fprintf(stderr, "live_demand: %s\n", err);
    return 2;
  }
  if ((n_rows = read_table(stdin)) < 0) {
    fprintf(stderr, "live_demand: the table needs rows `t v dv`, t increasing from <= 0\n");
    return 2;
  }
  cfg.record = 0; /* the steps are all this program prints */
  if ((rc = rabbit_walk_init(&walker, &cfg, NULL)) != 0) {
    rabbit_walk_fall(&walker, NULL, NULL, &detail);
    fprintf(stderr, "live_demand: %s: %s\n", rabbit_walk_strerror(rc), detail);
    return 2;
  }
  fputs(comments, stdout);
  printf("# step t_impact v_actual v_desired v_recommended pace torso step_length_c saturated\n");
  if ((rc = walk(n_steps, n_rows)) < 0) {
    fprintf(stderr, "live_demand: %s\n", rabbit_walk_strerror(rc));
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
