/* bench_util.h: the bare-C timing harnesses' shared helpers (header-only). Define BENCH_NAME
 * (the harness's name, for its error messages) before including it. */
#ifndef BENCH_UTIL_H
#define BENCH_UTIL_H

#include <stdio.h>
#include <stdlib.h>
#include <time.h>

static double now(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static void die(const char *msg) {
  fprintf(stderr, BENCH_NAME ": %s\n", msg);
  exit(2);
}

static void read_doubles(double *dst, long n) {
  for (long i = 0; i < n; i++)
    if (scanf("%lf", &dst[i]) != 1) die("not enough input values on stdin");
}

static void *xcalloc(long n, size_t size) {
  void *p = calloc((size_t)(n > 0 ? n : 1), size);
  if (!p) die("out of memory");
  return p;
}

/* Calls per repeat so that one repeat takes about `target` seconds (at least 1). */
static long number_for(double per_call, double target) {
  long n = (long)(target / (per_call > 1e-10 ? per_call : 1e-10));
  return n > 0 ? n : 1;
}

#endif /* BENCH_UTIL_H */
