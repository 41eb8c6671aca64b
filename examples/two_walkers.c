/* two_walkers.c -- two independent controllers in one process give the results of each
 * run alone, bit for bit (the generated code keeps no state between calls).
 *
 *   ./build/two_walkers GAIT_A TARGET_A GAIT_B TARGET_B [STEPS]
 *
 * Runs walker A alone, walker B alone, then A and B interleaved tick by tick (A, B, A,
 * B, ...), each until STEPS (default 8) steps are done, and compares every step record
 * and the final states with memcmp. Prints the interleaved records
 * ("A|B step t_impact step_length speed F") and "identical" or the first difference;
 * exit status 0 when identical, 1 when not (or on a fall), 2 on bad input.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "walker.h"

#define MAX_STEPS 64

typedef struct {
  int M;
  double beta[WALKER_N_BETA];
  double target;
} setup;

typedef struct {
  walker_record rec[MAX_STEPS];
  double x_final[RABBIT_NX];
  double beta_final[WALKER_N_BETA];
  long ticks;
} outcome;

static walker solo, wa, wb; /* static: ~84 KB each */
static outcome solo_a, solo_b, both_a, both_b;

static int load(const char* path, const char* target, setup* s) {
  FILE* in = fopen(path, "r");
  char* end;
  int rc;
  if (in == NULL) {
    perror(path);
    return 2;
  }
  rc = walker_read_gait(in, &s->M, s->beta);
  fclose(in);
  s->target = strtod(target, &end);
  if (rc != 0 || end == target || *end != '\0') {
    fprintf(stderr, "bad gait file %s or target %s\n", path, target);
    return 2;
  }
  return 0;
}

static int start(walker* w, const setup* s) {
  walker_config cfg;
  int rc;
  walker_default_config(&cfg, s->target);
  rc = walker_init(w, &cfg, s->M, s->beta);
  if (rc != WALKER_OK) fprintf(stderr, "cannot start: %s\n", walker_strerror(rc));
  return rc;
}

static void finish(const walker* w, outcome* o) {
  memcpy(o->x_final, w->x, sizeof o->x_final);
  memcpy(o->beta_final, w->beta, sizeof o->beta_final);
  o->ticks = w->k;
}

/* One tick of w unless it has done n steps; *done counts its steps. <0 on a fall. */
static int advance(walker* w, outcome* o, int* done, int n) {
  int rc;
  if (*done >= n) return 0;
  rc = walker_tick(w, &o->rec[*done]);
  if (rc < 0) {
    fprintf(stderr, "fall at t = %.6f s: %s\n", w->t, walker_strerror(rc));
    return rc;
  }
  if (rc == WALKER_IMPACT && ++*done == n) finish(w, o);
  return 0;
}

static int run_alone(const setup* s, outcome* o, int n) {
  int done = 0;
  if (start(&solo, s) != WALKER_OK) return -1;
  while (done < n)
    if (advance(&solo, o, &done, n) < 0) return -1;
  return 0;
}

/* The fields of a record as doubles (no padding bytes in the comparison). */
static void fields(const walker_record* r, double* f) {
  f[0] = r->index;
  f[1] = r->t_start;
  f[2] = r->t_impact;
  f[3] = r->step_length;
  f[4] = r->step_time;
  f[5] = r->speed;
  f[6] = r->F;
  f[7] = r->torso;
  f[8] = r->F_next;
  f[9] = r->torso_next;
}

static int same(const char* who, const outcome* a, const outcome* b, int n) {
  double fa[10], fb[10];
  int i;
  for (i = 0; i < n; ++i) {
    fields(&a->rec[i], fa);
    fields(&b->rec[i], fb);
    if (memcmp(fa, fb, sizeof fa) != 0) {
      printf("%s: step %d differs: interleaved speed %.17g, alone %.17g\n", who, i,
             a->rec[i].speed, b->rec[i].speed);
      return 0;
    }
  }
  if (memcmp(a->x_final, b->x_final, sizeof a->x_final) != 0 ||
      memcmp(a->beta_final, b->beta_final, sizeof a->beta_final) != 0 ||
      a->ticks != b->ticks) {
    printf("%s: the final states differ\n", who);
    return 0;
  }
  return 1;
}

int main(int argc, char** argv) {
  setup a, b;
  int n = 8, done_a = 0, done_b = 0, i, ok;
  if (argc < 5 || argc > 6) {
    fprintf(stderr, "usage: %s GAIT_A TARGET_A GAIT_B TARGET_B [STEPS]\n", argv[0]);
    return 2;
  }
  if (load(argv[1], argv[2], &a) || load(argv[3], argv[4], &b)) return 2;
  if (argc == 6) n = atoi(argv[5]);
  if (n < 1 || n > MAX_STEPS) {
    fprintf(stderr, "STEPS must be in 1..%d\n", MAX_STEPS);
    return 2;
  }
  memset(&solo_a, 0, sizeof solo_a);
  memset(&solo_b, 0, sizeof solo_b);
  memset(&both_a, 0, sizeof both_a);
  memset(&both_b, 0, sizeof both_b);
  if (run_alone(&a, &solo_a, n) || run_alone(&b, &solo_b, n)) return 1;
  if (start(&wa, &a) != WALKER_OK || start(&wb, &b) != WALKER_OK) return 1;
  while (done_a < n || done_b < n) {
    if (advance(&wa, &both_a, &done_a, n) < 0) return 1;
    if (advance(&wb, &both_b, &done_b, n) < 0) return 1;
  }
  for (i = 0; i < n; ++i) {
    printf("A %d %.17g %.17g %.17g %.17g\n", both_a.rec[i].index, both_a.rec[i].t_impact,
           both_a.rec[i].step_length, both_a.rec[i].speed, both_a.rec[i].F);
    printf("B %d %.17g %.17g %.17g %.17g\n", both_b.rec[i].index, both_b.rec[i].t_impact,
           both_b.rec[i].step_length, both_b.rec[i].speed, both_b.rec[i].F);
  }
  ok = same("A", &both_a, &solo_a, n) && same("B", &both_b, &solo_b, n);
  printf("%s\n", ok ? "identical" : "DIFFERENT");
  return ok ? 0 : 1;
}
