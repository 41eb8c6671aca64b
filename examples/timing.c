/* timing.c -- wall time of the C core per control tick and per simulated second.
 *
 *   ./build/timing RUN_FILE [REPEATS]
 *
 * Walks the run REPEATS times (default 3, samples recorded as Python records them) and
 * prints the best: ticks, simulated seconds, microseconds per tick, real-time factor.
 */
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "run_file.h"

#define SAMPLES 8192
#define STEPS 64

static rabbit_walk walker;
static rabbit_walk_sample samples[SAMPLES];
static rabbit_walk_step steps[STEPS];
static rabbit_walk_config cfg;
static rabbit_walk_scenario scenario;
static char comments[4096];

static double now(void) { return (double)clock() / CLOCKS_PER_SEC; }

int main(int argc, char** argv) {
  char err[512];
  long n_steps, ticks = 0;
  double best = 1e300, sim = 0.0, t0;
  int r, repeats = argc > 2 ? atoi(argv[2]) : 3, rc;
  if (argc < 2 || repeats < 1) {
    fprintf(stderr, "usage: %s RUN_FILE [REPEATS]\n", argv[0]);
    return 2;
  }
  if (run_file_read(argv[1], &cfg, &scenario, &n_steps, comments, sizeof comments, err,
                    sizeof err)) {
    fprintf(stderr, "timing: %s\n", err);
    return 2;
  }
  for (r = 0; r < repeats; ++r) {
    rabbit_walk_output out;
    double t_end = 0.0;
    out.samples = samples;
    out.samples_cap = SAMPLES;
    out.steps = steps;
    out.steps_cap = STEPS;
    out.stop_each_step = 0;
    out.stop_each_tick = 0;
    if ((rc = rabbit_walk_init(&walker, &cfg, NULL)) != 0) {
      fprintf(stderr, "timing: %s\n", rabbit_walk_strerror(rc));
      return 2;
    }
    rabbit_walk_set_input(&walker, rabbit_walk_scenario_input, &scenario);
    t0 = now();
    do {
      out.n_samples = out.n_steps = 0;
      rc = rabbit_walk_run(&walker, n_steps, 1e300, &out);
    } while (rc == RABBIT_WALK_FULL);
    t0 = now() - t0;
    rabbit_walk_get_state(&walker, &t_end, NULL, NULL, NULL, NULL, NULL, NULL, NULL, &ticks);
    sim = t_end;
    if (t0 < best) best = t0;
  }
  printf("ticks %ld  simulated %.3f s  wall %.4f s  %.2f us/tick  real-time factor %.0f\n",
         ticks, sim, best, 1e6 * best / (double)ticks, sim / best);
  return 0;
}
