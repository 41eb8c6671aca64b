/* torque_filter_bench: bare C timings of core/rabbit_torque_filter.c, no Python anywhere.
 *
 * Build (bench/torque_filter.py does this into a temporary folder):
 *   gcc -O2 -std=c99 -Igenerated -Icore bench/c/torque_filter_bench.c core/rabbit_torque_filter.c \
 *       generated/rabbit_model.c -lm
 *
 *   torque_filter_bench REPEATS TARGET_SECONDS < input
 *
 * Input (whitespace-separated doubles): limit normal_force_min mu_c w0 w1 w2 w3, one state
 * q[5] dq[5] u[4] tau[4] for the reference (rabbit_forward_dynamics) and for building F0, Fu
 * from the generated model, then NCASES and NCASES cases F0[2] Fu[8] (column-major) u_cmd[4].
 *
 * The cases are grouped by the filter's status; each group is timed as a loop over its own
 * cases (so that branches and data vary as in a run). Every repeat times, in turn: the
 * forward dynamics, F0 and Fu from the model (rabbit_forward_dynamics and
 * rabbit_stance_force, 5 each), and each group: the variants are interleaved.
 *
 * Output: one JSON object: {"fd": [ns per repeat], "fu": [...], "groups": [{"status": s,
 * "count": n, "ns": [...], "iterations": mean, "methods": [fast, dual, enumerate]}, ...]}.
 */
#define _POSIX_C_SOURCE 199309L
#define BENCH_NAME "torque_filter_bench"
#include "bench_util.h"

#include "rabbit_model.h"
#include "rabbit_torque_filter.h"

#define NSTATUS 6 /* -2 .. 3 */

static volatile double sink;

typedef struct {
  const double **arg;
  double **res;
  long long *iw;
  double *w;
} work;

static work make_work(int (*sizes)(long long *, long long *, long long *, long long *)) {
  long long a, r, i, w;
  sizes(&a, &r, &i, &w);
  work k = {xcalloc(a, sizeof(double *)), xcalloc(r, sizeof(double *)),
            xcalloc(i, sizeof(long long)), xcalloc(w, sizeof(double))};
  return k;
}

static work wfd, wsf;

static void fd(const double *q, const double *dq, const double *u, const double *tau,
               double *ddq) {
  wfd.arg[0] = q, wfd.arg[1] = dq, wfd.arg[2] = u, wfd.arg[3] = tau, wfd.res[0] = ddq;
  if (rabbit_forward_dynamics(wfd.arg, wfd.res, wfd.iw, wfd.w, 0)) die("fd failed");
}

/* F0 and Fu at (q, dq) with the joint disturbance tau, from the generated model: both maps
 * (u -> ddq -> F) are affine in u, so F0 = F(u = 0) and Fu e_i = F(u = e_i) - F0 exactly. */
static void contact_map(const double *q, const double *dq, const double *tau, double F0[2],
                        double Fu[8]) {
  double u[4] = {0, 0, 0, 0}, ddq[5], F[2];
  wsf.arg[0] = q, wsf.arg[1] = dq, wsf.arg[2] = ddq;
  fd(q, dq, u, tau, ddq);
  wsf.res[0] = F0;
  if (rabbit_stance_force(wsf.arg, wsf.res, wsf.iw, wsf.w, 0)) die("stance force failed");
  for (int i = 0; i < 4; i++) {
    u[i] = 1.0;
    fd(q, dq, u, tau, ddq);
    u[i] = 0.0;
    wsf.res[0] = F;
    if (rabbit_stance_force(wsf.arg, wsf.res, wsf.iw, wsf.w, 0)) die("stance force failed");
    Fu[2 * i] = F[0] - F0[0];
    Fu[2 * i + 1] = F[1] - F0[1];
  }
}

typedef struct {
  long count;
  double *F0, *Fu, *u;
  long number;
  double *ns;
  double iterations;
  long methods[4];
} group;

static rabbit_torque_filter_params P;
static double state[18];

static double time_fd(long n) {
  double ddq[5];
  double t0 = now();
  for (long k = 0; k < n; k++) {
    fd(state, state + 5, state + 10, state + 14, ddq);
    sink += ddq[0];
  }
  return (now() - t0) / (double)n;
}

static double time_fu(long n) {
  double F0[2], Fu[8];
  double t0 = now();
  for (long k = 0; k < n; k++) {
    contact_map(state, state + 5, state + 14, F0, Fu);
    sink += Fu[3];
  }
  return (now() - t0) / (double)n;
}

static double time_group(const group *g, long n) {
  double out[4], v;
  long c = 0;
  double t0 = now();
  for (long k = 0; k < n; k++) {
    sink += rabbit_torque_filter(&P, g->F0 + 2 * c, g->Fu + 8 * c, g->u + 4 * c, out, &v);
    sink += out[0];
    if (++c == g->count) c = 0;
  }
  return (now() - t0) / (double)n;
}

int main(int argc, char **argv) {
  if (argc < 3) die("usage: torque_filter_bench REPEATS TARGET_SECONDS < input");
  int repeats = atoi(argv[1]);
  double target = atof(argv[2]);
  if (repeats < 1 || !(target > 0)) die("REPEATS >= 1 and TARGET_SECONDS > 0");
  double head[7];
  read_doubles(head, 7);
  P.limit = head[0], P.normal_force_min = head[1], P.mu_c = head[2];
  for (int i = 0; i < 4; i++) P.weight[i] = head[3 + i];
  P.force_fallback = 0;
  read_doubles(state, 18);
  double nd;
  read_doubles(&nd, 1);
  long n = (long)nd;
  if (n < 1) die("no cases");
  double *F0 = xcalloc(2 * n, sizeof(double)), *Fu = xcalloc(8 * n, sizeof(double));
  double *u = xcalloc(4 * n, sizeof(double));
  int *st = xcalloc(n, sizeof(int));
  for (long k = 0; k < n; k++) {
    read_doubles(F0 + 2 * k, 2);
    read_doubles(Fu + 8 * k, 8);
    read_doubles(u + 4 * k, 4);
  }
  wfd = make_work(rabbit_forward_dynamics_work);
  wsf = make_work(rabbit_stance_force_work);

  group groups[NSTATUS];
  for (int s = 0; s < NSTATUS; s++) {
    group *g = &groups[s];
    g->count = 0;
    g->iterations = 0.0;
    for (int m = 0; m < 4; m++) g->methods[m] = 0;
  }
  for (long k = 0; k < n; k++) {
    double out[4];
    rabbit_torque_filter_info info;
    st[k] = rabbit_torque_filter_ex(&P, F0 + 2 * k, Fu + 8 * k, u + 4 * k, out, &info);
    group *g = &groups[st[k] + 2];
    g->count++;
    g->iterations += info.iterations;
    if (info.method >= 0 && info.method < 4) g->methods[info.method]++;
  }
  for (int s = 0; s < NSTATUS; s++) {
    group *g = &groups[s];
    long c = 0;
    g->F0 = xcalloc(2 * g->count, sizeof(double));
    g->Fu = xcalloc(8 * g->count, sizeof(double));
    g->u = xcalloc(4 * g->count, sizeof(double));
    g->ns = xcalloc(repeats, sizeof(double));
    for (long k = 0; k < n; k++) {
      if (st[k] + 2 != s) continue;
      for (int i = 0; i < 2; i++) g->F0[2 * c + i] = F0[2 * k + i];
      for (int i = 0; i < 8; i++) g->Fu[8 * c + i] = Fu[8 * k + i];
      for (int i = 0; i < 4; i++) g->u[4 * c + i] = u[4 * k + i];
      c++;
    }
    if (g->count) {
      g->iterations /= (double)g->count;
      time_group(g, 1000); /* warm up */
      g->number = number_for(time_group(g, 10000), target);
    }
  }
  time_fd(1000);
  long n_fd = number_for(time_fd(10000), target);
  long n_fu = number_for(time_fu(2000), target);
  double *ns_fd = xcalloc(repeats, sizeof(double)), *ns_fu = xcalloc(repeats, sizeof(double));
  for (int r = 0; r < repeats; r++) {
    ns_fd[r] = 1e9 * time_fd(n_fd);
    ns_fu[r] = 1e9 * time_fu(n_fu);
    for (int s = 0; s < NSTATUS; s++)
      if (groups[s].count) groups[s].ns[r] = 1e9 * time_group(&groups[s], groups[s].number);
  }
  printf("{\"fd\": [");
  for (int r = 0; r < repeats; r++) printf("%s%.6g", r ? ", " : "", ns_fd[r]);
  printf("], \"fd_number\": %ld, \"fu\": [", n_fd);
  for (int r = 0; r < repeats; r++) printf("%s%.6g", r ? ", " : "", ns_fu[r]);
  printf("], \"fu_number\": %ld, \"groups\": [", n_fu);
  int first = 1;
  for (int s = 0; s < NSTATUS; s++) {
    group *g = &groups[s];
    if (!g->count) continue;
    printf("%s{\"status\": %d, \"count\": %ld, \"number\": %ld, \"iterations\": %.6g, "
           "\"methods\": [%ld, %ld, %ld], \"ns\": [",
           first ? "" : ", ", s - 2, g->count, g->number, g->iterations, g->methods[1],
           g->methods[2], g->methods[3]);
    for (int r = 0; r < repeats; r++) printf("%s%.6g", r ? ", " : "", g->ns[r]);
    printf("]}");
    first = 0;
  }
  printf("]}\n");
  return 0;
}
