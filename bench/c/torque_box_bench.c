/* torque_box_bench: bare C timings of core/rabbit_torque_box.c, no Python anywhere.
 *
 * Build (bench/torque_filter.py does this into a temporary folder):
 *   gcc -O2 -std=c99 -Igenerated -Icore bench/c/torque_box_bench.c core/rabbit_torque_box.c \
 *       generated/rabbit_model.c -lm
 *
 *   torque_box_bench REPEATS TARGET_SECONDS < input
 *
 * Input (whitespace-separated doubles): limit, one state q[5] dq[5] u[4] tau[4] for the
 * reference (rabbit_forward_dynamics), then NCASES and NCASES cases A[16] (column-major, the
 * decoupling matrix LgLfy) c[4] (the command). Every repeat times, in turn, the forward
 * dynamics and the box over all cases (a loop over them, so that data and branches vary).
 *
 * Output: one JSON object: {"fd": [ns per repeat], "fd_number": n, "box": [...],
 * "box_number": n, "inside": count, "solved": count, "fallback": count}.
 */
#define _POSIX_C_SOURCE 199309L
#define BENCH_NAME "torque_box_bench"
#include "bench_util.h"

#include "rabbit_model.h"
#include "rabbit_torque_box.h"

static volatile double sink;

static const double **fd_arg;
static double **fd_res, *fd_w, state[18], limit;
static long long *fd_iw;
static double *A, *c;
static long n_cases;

static double time_fd(long n) {
  double ddq[5];
  fd_arg[0] = state, fd_arg[1] = state + 5, fd_arg[2] = state + 10, fd_arg[3] = state + 14;
  fd_res[0] = ddq;
  double t0 = now();
  for (long k = 0; k < n; k++) {
    if (rabbit_forward_dynamics(fd_arg, fd_res, fd_iw, fd_w, 0)) die("fd failed");
    sink += ddq[0];
  }
  return (now() - t0) / (double)n;
}

static double time_box(long n) {
  double u[4];
  long k = 0;
  double t0 = now();
  for (long i = 0; i < n; i++) {
    sink += rabbit_torque_box_lsq(A + 16 * k, c + 4 * k, limit, u);
    sink += u[0];
    if (++k == n_cases) k = 0;
  }
  return (now() - t0) / (double)n;
}

int main(int argc, char **argv) {
  if (argc < 3) die("usage: torque_box_bench REPEATS TARGET_SECONDS < input");
  int repeats = atoi(argv[1]);
  double target = atof(argv[2]), nd;
  if (repeats < 1 || !(target > 0)) die("REPEATS >= 1 and TARGET_SECONDS > 0");
  read_doubles(&limit, 1);
  read_doubles(state, 18);
  read_doubles(&nd, 1);
  n_cases = (long)nd;
  if (n_cases < 1) die("no cases");
  A = xcalloc(16 * n_cases, sizeof(double));
  c = xcalloc(4 * n_cases, sizeof(double));
  long count[3] = {0, 0, 0};
  for (long k = 0; k < n_cases; k++) {
    double u[4];
    read_doubles(A + 16 * k, 16);
    read_doubles(c + 4 * k, 4);
    int st = rabbit_torque_box_lsq(A + 16 * k, c + 4 * k, limit, u);
    if (st >= 0 && st <= 2) count[st]++;
  }
  long long a, r, i, w;
  rabbit_forward_dynamics_work(&a, &r, &i, &w);
  fd_arg = xcalloc(a, sizeof(double *)), fd_res = xcalloc(r, sizeof(double *));
  fd_iw = xcalloc(i, sizeof(long long)), fd_w = xcalloc(w, sizeof(double));
  time_fd(1000);
  time_box(1000);
  long n_fd = number_for(time_fd(10000), target), n_box = number_for(time_box(2000), target);
  double *ns_fd = xcalloc(repeats, sizeof(double)), *ns_box = xcalloc(repeats, sizeof(double));
  for (int k = 0; k < repeats; k++) {
    ns_fd[k] = 1e9 * time_fd(n_fd);
    ns_box[k] = 1e9 * time_box(n_box);
  }
  printf("{\"fd\": [");
  for (int k = 0; k < repeats; k++) printf("%s%.6g", k ? ", " : "", ns_fd[k]);
  printf("], \"fd_number\": %ld, \"box\": [", n_fd);
  for (int k = 0; k < repeats; k++) printf("%s%.6g", k ? ", " : "", ns_box[k]);
  printf("], \"box_number\": %ld, \"inside\": %ld, \"solved\": %ld, \"fallback\": %ld}\n", n_box,
         count[0], count[1], count[2]);
  return 0;
}
