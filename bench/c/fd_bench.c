/* fd_bench: bare C timings of the generated functions, no Python anywhere.
 *
 * Build (bench/run.py does this into a temporary folder):
 *   gcc -O2 -std=c99 -Igenerated bench/c/fd_bench.c generated/rabbit_model.c -lm -ldl
 *
 * Modes (inputs are whitespace-separated doubles on stdin, in the order and column-major
 * layout of the function's inputs; every result is one JSON object on stdout):
 *
 *   fd_bench fd REPEATS N
 *       rabbit_forward_dynamics (linked statically from generated/rabbit_model.c) on one
 *       state (q[5] dq[5] u[4] tau_dist[4]), N calls per repeat.
 *   fd_bench fd-batch REPEATS NSTATES
 *       the same function over NSTATES different states (NSTATES x 18 doubles, one state
 *       after the other), one pass over all of them per repeat.
 *   fd_bench lib PATH NAME REPEATS N
 *       any generated function NAME of the shared library PATH (e.g. the runtime's cached
 *       librabbit.so, built with the project's CFLAGS), opened with dlopen; input sizes
 *       come from the CasADi API the generated code exports (NAME_n_in, NAME_sparsity_in,
 *       NAME_work).
 *
 * Output: {"ns_per_call": [one value per repeat], "outputs": [[first output], ...]}.
 * Timing uses clock_gettime(CLOCK_MONOTONIC); a volatile sink keeps the calls alive.
 */
#define _POSIX_C_SOURCE 199309L
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "rabbit_model.h"

typedef long long int cint;
typedef int (*fun_t)(const double **arg, double **res, cint *iw, double *w, int mem);
typedef int (*work_t)(cint *sz_arg, cint *sz_res, cint *sz_iw, cint *sz_w);
typedef cint (*count_t)(void);
typedef const cint *(*sparsity_t)(cint i);

static volatile double sink;

static double now(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static void die(const char *msg, const char *detail) {
    fprintf(stderr, "fd_bench: %s%s%s\n", msg, detail ? ": " : "", detail ? detail : "");
    exit(2);
}

static void read_doubles(double *dst, long n) {
    for (long i = 0; i < n; i++) {
        if (scanf("%lf", &dst[i]) != 1) die("not enough input values on stdin", NULL);
    }
}

static void *xcalloc(long n, size_t size) {
    void *p = calloc((size_t)(n > 0 ? n : 1), size);
    if (!p) die("out of memory", NULL);
    return p;
}

static void print_times(const double *ns, int repeats) {
    printf("{\"ns_per_call\": [");
    for (int r = 0; r < repeats; r++) printf("%s%.6g", r ? ", " : "", ns[r]);
    printf("], \"outputs\": [");
}

static void print_vector(const double *v, long n, int first) {
    printf("%s[", first ? "" : ", ");
    for (long i = 0; i < n; i++) printf("%s%.17g", i ? ", " : "", v[i]);
    printf("]");
}

/* Forward dynamics, statically linked: one state or a batch of states. */
static int run_fd(int repeats, long n, int batch) {
    cint sz_arg, sz_res, sz_iw, sz_w;
    rabbit_forward_dynamics_work(&sz_arg, &sz_res, &sz_iw, &sz_w);
    long nstates = batch ? n : 1;
    double *x = xcalloc(18 * nstates, sizeof(double));
    read_doubles(x, 18 * nstates);
    double *ddq = xcalloc(5 * nstates, sizeof(double));
    const double **arg = xcalloc(sz_arg, sizeof(double *));
    double **res = xcalloc(sz_res, sizeof(double *));
    cint *iw = xcalloc(sz_iw, sizeof(cint));
    double *w = xcalloc(sz_w, sizeof(double));
    double *ns = xcalloc(repeats, sizeof(double));
    for (int r = 0; r < repeats; r++) {
        double t0 = now();
        if (batch) {
            for (long k = 0; k < nstates; k++) {
                const double *s = x + 18 * k;
                arg[0] = s, arg[1] = s + 5, arg[2] = s + 10, arg[3] = s + 14;
                res[0] = ddq + 5 * k;
                if (rabbit_forward_dynamics(arg, res, iw, w, 0)) die("error status", NULL);
            }
        } else {
            arg[0] = x, arg[1] = x + 5, arg[2] = x + 10, arg[3] = x + 14;
            res[0] = ddq;
            for (long k = 0; k < n; k++) {
                if (rabbit_forward_dynamics(arg, res, iw, w, 0)) die("error status", NULL);
                sink += ddq[0];
            }
        }
        ns[r] = (now() - t0) * 1e9 / (double)n;
        sink += ddq[0];
    }
    print_times(ns, repeats);
    print_vector(ddq, 5, 1);
    if (batch) print_vector(ddq + 5 * (nstates - 1), 5, 0);
    printf("]}\n");
    return 0;
}

static cint nnz(const cint *sp) {
    /* CasADi's compressed column storage: nrow, ncol, colind[ncol + 1], row[nnz]; a dense
     * pattern is abbreviated to nrow, ncol, 1 (colind[0] is 0 in the long form) */
    if (sp[2] == 1) return sp[0] * sp[1];
    return sp[2 + sp[1]];
}

static void *sym(void *handle, const char *name, const char *suffix) {
    char buf[512];
    snprintf(buf, sizeof buf, "%s%s", name, suffix);
    void *p = dlsym(handle, buf);
    if (!p) die("symbol not found in the library", buf);
    return p;
}

/* Any generated function of a shared library. */
static int run_lib(const char *path, const char *name, int repeats, long n) {
    void *handle = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!handle) die("dlopen failed", dlerror());
    fun_t f = (fun_t)sym(handle, name, "");
    work_t work = (work_t)sym(handle, name, "_work");
    count_t n_in = (count_t)sym(handle, name, "_n_in");
    count_t n_out = (count_t)sym(handle, name, "_n_out");
    sparsity_t sp_in = (sparsity_t)sym(handle, name, "_sparsity_in");
    sparsity_t sp_out = (sparsity_t)sym(handle, name, "_sparsity_out");
    cint sz_arg, sz_res, sz_iw, sz_w;
    work(&sz_arg, &sz_res, &sz_iw, &sz_w);
    const double **arg = xcalloc(sz_arg, sizeof(double *));
    double **res = xcalloc(sz_res, sizeof(double *));
    cint *iw = xcalloc(sz_iw, sizeof(cint));
    double *w = xcalloc(sz_w, sizeof(double));
    cint ni = n_in(), no = n_out();
    for (cint i = 0; i < ni; i++) {
        cint k = nnz(sp_in(i));
        double *buf = xcalloc(k, sizeof(double));
        read_doubles(buf, k);
        arg[i] = buf;
    }
    cint *out_n = xcalloc(no, sizeof(cint));
    for (cint i = 0; i < no; i++) {
        out_n[i] = nnz(sp_out(i));
        res[i] = xcalloc(out_n[i], sizeof(double));
    }
    double *ns = xcalloc(repeats, sizeof(double));
    for (int r = 0; r < repeats; r++) {
        double t0 = now();
        for (long k = 0; k < n; k++) {
            if (f(arg, res, iw, w, 0)) die("error status", name);
            sink += res[0][0];
        }
        ns[r] = (now() - t0) * 1e9 / (double)n;
    }
    print_times(ns, repeats);
    print_vector(res[0], out_n[0], 1);
    printf("]}\n");
    return 0;
}

int main(int argc, char **argv) {
    if (argc >= 4 && (!strcmp(argv[1], "fd") || !strcmp(argv[1], "fd-batch"))) {
        int repeats = atoi(argv[2]);
        long n = atol(argv[3]);
        if (repeats < 1 || n < 1) die("REPEATS and N must be >= 1", NULL);
        return run_fd(repeats, n, !strcmp(argv[1], "fd-batch"));
    }
    if (argc >= 6 && !strcmp(argv[1], "lib")) {
        int repeats = atoi(argv[4]);
        long n = atol(argv[5]);
        if (repeats < 1 || n < 1) die("REPEATS and N must be >= 1", NULL);
        return run_lib(argv[2], argv[3], repeats, n);
    }
    fprintf(stderr,
            "usage: fd_bench fd REPEATS N < state\n"
            "       fd_bench fd-batch REPEATS NSTATES < states\n"
            "       fd_bench lib PATH NAME REPEATS N < inputs\n");
    return 2;
}
