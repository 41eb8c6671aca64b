/* two_walkers.c -- two walkers in one process give the results of each alone, bit for bit
 * (the C core keeps all of a walker's state in its struct; nothing is global).
 *
 *   ./build/two_walkers RUN_A RUN_B
 *
 * Runs A alone, B alone, then A and B interleaved step by step, and compares every step
 * record with memcmp. Prints "identical" (exit 0) or the first difference (exit 1); bad
 * input: exit 2. RUN files: python -m rabbit.simulate ... --export-c FILE.
 */
#include <stdio.h>
#include <string.h>

#include "run_file.h"

#define MAX_STEPS 256

typedef struct {
  rabbit_walk_config cfg;
  rabbit_walk_scenario scenario;
  long n_steps;
  rabbit_walk_step rec[MAX_STEPS];
  long n;
} run;

static rabbit_walk wa, wb; /* static: 120 KB each */
static run alone_a, alone_b, both_a, both_b;
static char comments[4096];

static int load(const char* path, run* r) {
  char err[512];
  if (run_file_read(path, &r->cfg, &r->scenario, &r->n_steps, comments, sizeof comments, err,
                    sizeof err)) {
    fprintf(stderr, "two_walkers: %s\n", err);
    return -1;
  }
  r->cfg.record = 0;
  if (r->n_steps > MAX_STEPS) r->n_steps = MAX_STEPS;
  r->n = 0;
  return 0;
}

/* One step of w (or to the end); returns 1 while the walk goes on. */
static int advance(rabbit_walk* w, run* r) {
  rabbit_walk_output out;
  int rc;
  out.samples = NULL;
  out.samples_cap = out.n_samples = 0;
  out.steps = r->rec + r->n;
  out.steps_cap = MAX_STEPS - r->n;
  out.n_steps = 0;
  out.stop_each_step = 1;
  out.stop_each_tick = 0;
  rc = rabbit_walk_run(w, r->n_steps, 1e300, &out);
  r->n += out.n_steps;
  return rc == RABBIT_WALK_STEP || rc == RABBIT_WALK_FULL;
}

static int start(rabbit_walk* w, run* r) {
  int rc = rabbit_walk_init(w, &r->cfg, NULL);
  if (rc != 0) fprintf(stderr, "two_walkers: %s\n", rabbit_walk_strerror(rc));
  rabbit_walk_set_input(w, rabbit_walk_scenario_input, &r->scenario);
  return rc;
}

static int same(const run* a, const run* b, const char* name) {
  long i;
  if (a->n != b->n) {
    printf("%s: %ld steps alone, %ld interleaved\n", name, a->n, b->n);
    return 0;
  }
  for (i = 0; i < a->n; ++i)
    if (memcmp(&a->rec[i], &b->rec[i], sizeof a->rec[i]) != 0) {
      printf("%s: step %ld differs\n", name, i);
      return 0;
    }
  return 1;
}

int main(int argc, char** argv) {
  int go_a = 1, go_b = 1;
  if (argc != 3) {
    fprintf(stderr, "usage: %s RUN_A RUN_B\n", argv[0]);
    return 2;
  }
  if (load(argv[1], &alone_a) || load(argv[2], &alone_b)) return 2;
  both_a = alone_a;
  both_b = alone_b;
  if (start(&wa, &alone_a)) return 2;
  while (advance(&wa, &alone_a)) {
  }
  if (start(&wa, &alone_b)) return 2;
  while (advance(&wa, &alone_b)) {
  }
  if (start(&wa, &both_a) || start(&wb, &both_b)) return 2;
  while (go_a || go_b) {
    if (go_a) go_a = advance(&wa, &both_a);
    if (go_b) go_b = advance(&wb, &both_b);
  }
  printf("A: %ld steps, B: %ld steps\n", both_a.n, both_b.n);
  if (same(&alone_a, &both_a, "A") && same(&alone_b, &both_b, "B")) {
    printf("identical\n");
    return 0;
  }
  return 1;
}
