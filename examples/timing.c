/* timing.c -- wall time of the generated functions on this machine (POSIX clock_gettime).
 *
 *   ./build/timing GAIT_FILE [STEPS [TARGET]]
 *
 * 1. Walks STEPS steps (default 20) with walker.c and times every control tick: the
 *    ordinary ticks (one rabbit_control_m<M>_step call) and the impact ticks (the tick,
 *    Brent's method, impact map, speed update with rabbit_gait_m<M>_speed_char, u_io and
 *    the rest of the tick).
 * 2. Times single calls in a loop: rabbit_control_m<M>_step (dt = 1 ms, 1 substep),
 *    rabbit_gait_m<M>_speed_char (F and dF/dbeta_c), rabbit_gait_m<M>_speed (F and
 *    dF/dbeta), rabbit_gait_m<M>_hzd, rabbit_impact_map, rabbit_control_m<M>_u_io.
 * Prints median, 99th percentile and maximum in microseconds.
 */
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "walker.h"

#define MAX_SAMPLES 200000

static walker robot;
static double plain[MAX_SAMPLES], impacts[MAX_SAMPLES], calls[MAX_SAMPLES];

static double now_us(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return 1e6 * (double)ts.tv_sec + 1e-3 * (double)ts.tv_nsec;
}

static int by_value(const void* a, const void* b) {
  double x = *(const double*)a, y = *(const double*)b;
  return (x > y) - (x < y);
}

static void report(const char* what, double* t, long n) {
  if (n <= 0) {
    printf("%-44s (no samples)\n", what);
    return;
  }
  qsort(t, (size_t)n, sizeof *t, by_value);
  printf("%-44s n = %6ld  median %8.2f us  p99 %8.2f us  max %8.2f us\n", what, n, t[n / 2],
         t[(long)(0.99 * (double)(n - 1))], t[n - 1]);
}

/* Time `reps` calls of f with the walker's work arrays (arg/res already set). */
static long time_calls(walker_fn f, walker* w, long reps) {
  long i;
  double t0;
  for (i = 0; i < 100; ++i) f(w->arg, w->res, w->iw, w->w, 0); /* warm up */
  for (i = 0; i < reps && i < MAX_SAMPLES; ++i) {
    t0 = now_us();
    f(w->arg, w->res, w->iw, w->w, 0);
    calls[i] = now_us() - t0;
  }
  return i;
}

int main(int argc, char** argv) {
  walker_config cfg;
  walker_record rec;
  double beta[WALKER_N_BETA], t0, dt, n_sub = 1.0, x_next[RABBIT_NX], out[64];
  double beta_out[WALKER_N_BETA], jac[WALKER_N_BETA], qp[5], dqp[5], u[4];
  long n_plain = 0, n_impact = 0, steps = 20, n;
  int M, rc, done = 0, i;
  FILE* in;
  char name[96];

  if (argc < 2 || argc > 4) {
    fprintf(stderr, "usage: %s GAIT_FILE [STEPS [TARGET]]\n", argv[0]);
    return 2;
  }
  in = fopen(argv[1], "r");
  if (in == NULL || walker_read_gait(in, &M, beta) != 0) {
    fprintf(stderr, "%s: not a gait file\n", argv[1]);
    return 2;
  }
  fclose(in);
  if (argc >= 3) steps = atol(argv[2]);
  walker_default_config(&cfg, argc >= 4 ? atof(argv[3]) : 0.0);
  if ((rc = walker_init(&robot, &cfg, M, beta)) != WALKER_OK) {
    fprintf(stderr, "cannot start: %s\n", walker_strerror(rc));
    return 1;
  }
  printf("# M = %d, %ld steps, target %.4f m/s, dt = %g s\n", M, steps, robot.cfg.target,
         robot.cfg.dt);

  /* 1. ticks of a walk */
  while (done < steps && n_plain < MAX_SAMPLES && n_impact < MAX_SAMPLES) {
    t0 = now_us();
    rc = walker_tick(&robot, &rec);
    dt = now_us() - t0;
    if (rc < 0) {
      fprintf(stderr, "fall: %s\n", walker_strerror(rc));
      return 1;
    }
    if (rc == WALKER_IMPACT) {
      impacts[n_impact++] = dt;
      ++done;
    } else {
      plain[n_plain++] = dt;
    }
  }
  report("control tick without impact", plain, n_plain);
  report("control tick with impact and speed update", impacts, n_impact);

  /* 2. single functions, at the state where the walk ended */
  memset(robot.res, 0, sizeof robot.res);
  dt = 1e-3;
  robot.arg[0] = robot.x;
  robot.arg[1] = robot.beta;
  robot.arg[2] = robot.dbeta;
  robot.arg[3] = robot.cfg.gains;
  robot.arg[4] = robot.tau;
  robot.arg[5] = robot.opts;
  robot.arg[6] = &dt;
  robot.arg[7] = &n_sub;
  robot.res[0] = x_next;
  for (i = 3; i < 11; ++i) robot.res[i] = out + 4 * i;
  n = time_calls(robot.api.step, &robot, 100000);
  sprintf(name, "rabbit_control_m%d_step (1 ms, 1 substep)", M);
  report(name, calls, n);

  memset(robot.res, 0, sizeof robot.res);
  robot.arg[0] = robot.beta_c;
  robot.arg[1] = robot.beta_nom;
  robot.res[0] = out;
  robot.res[1] = out + 1;
  robot.res[2] = beta_out;
  n = time_calls(robot.api.speed_char, &robot, 20000);
  sprintf(name, "rabbit_gait_m%d_speed_char (F, dF/dbeta_c)", M);
  report(name, calls, n);

  memset(robot.res, 0, sizeof robot.res);
  robot.arg[0] = robot.beta;
  robot.res[0] = out;
  robot.res[1] = jac;
  n = time_calls(robot.api.speed, &robot, 20000);
  sprintf(name, "rabbit_gait_m%d_speed (F, dF/dbeta)", M);
  report(name, calls, n);

  memset(robot.res, 0, sizeof robot.res);
  robot.arg[0] = robot.beta;
  for (i = 0; i < 6; ++i) robot.res[i] = out + i;
  n = time_calls(robot.api.hzd, &robot, 20000);
  sprintf(name, "rabbit_gait_m%d_hzd", M);
  report(name, calls, n);

  memset(robot.res, 0, sizeof robot.res);
  robot.arg[0] = robot.x;
  robot.arg[1] = robot.x + 5;
  robot.res[0] = qp;
  robot.res[1] = dqp;
  n = time_calls(rabbit_impact_map, &robot, 100000);
  report("rabbit_impact_map", calls, n);

  memset(robot.res, 0, sizeof robot.res);
  robot.arg[0] = robot.x;
  robot.arg[1] = robot.x + 5;
  robot.arg[2] = robot.beta;
  robot.arg[3] = robot.dbeta;
  robot.arg[4] = robot.cfg.gains;
  robot.res[0] = u;
  n = time_calls(robot.api.u_io, &robot, 100000);
  sprintf(name, "rabbit_control_m%d_u_io", M);
  report(name, calls, n);
  return 0;
}
