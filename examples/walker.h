/* walker.h -- a closed-loop RABBIT walker in plain C99 on the generated library.
 *
 * One `walker` is one robot and one controller: its state, its gait and its own work
 * arrays for the generated functions. Nothing is global, so any number of walkers can
 * run side by side (interleaved in one thread, or one per thread).
 *
 * Per control tick (walker_tick) it does what rabbit/hybrid.py does:
 *   - one call of rabbit_control_m<M>_step (FLBS closed loop, RK4, 1 substep);
 *   - when the swing-foot height changes sign from > 0 to <= 0 in the tick, the impact
 *     time s is located by Brent's method (the algorithm of scipy.optimize.brentq, with
 *     the tolerances rabbit.hybrid uses: xtol = 1e-3 event_tol, rtol = 4 eps) on
 *     foot_y(step(x, s)), re-integrating from the start of the tick;
 *   - rabbit_impact_map at x(s), then once per step the speed update below, then
 *     u+ = rabbit_control_m<M>_u_io(q+, dq+, beta_new) and the rest of the tick with
 *     the new gait.
 *
 * Speed update (one damped Newton step per step on the torso angle of the
 * characterization beta_c = (torso angle at impact, step length), SPEC section 5):
 *
 *   (F, dF/dbeta_c, beta) = rabbit_gait_m<M>_speed_char(beta_c, beta_nom)
 *   dtorso = clip(damping (target - F) / (dF/dbeta_c)[0], +-max_torso_step)
 *   beta_c[0] += dtorso;  beta = speed_char(beta_c, beta_nom).beta  (dbeta = 0)
 *
 * F is the speed of the periodic orbit of the gait (the speed map), not the measured
 * speed; the walked speed converges to it by a factor delta^2 per step.
 * rabbit/embedded_reference.py is the same loop in Python.
 */
#ifndef RABBIT_WALKER_H
#define RABBIT_WALKER_H

#include <stdio.h>

#include "rabbit.h"

#define WALKER_N_BETA RABBIT_N_BETA(RABBIT_M_MAX)

/* walker_tick and walker_init return codes. */
#define WALKER_OK 0         /* a tick without impact */
#define WALKER_IMPACT 1     /* a step ended in this tick: the record is filled */
#define WALKER_ERR_CALL -1  /* a generated function returned an error */
#define WALKER_ERR_DEGREE -2 /* no generated functions for this M */
#define WALKER_ERR_DIVERGED -3 /* the state is not finite */
#define WALKER_ERR_HIP -4   /* hip below hip_min */
#define WALKER_ERR_THETA -5 /* dtheta/dt <= 0: the robot falls back */
#define WALKER_ERR_FORCE -6 /* stance normal force < 0 */
#define WALKER_ERR_SCUFF -7 /* swing foot > 1 cm below the ground (behind the stance foot) */
#define WALKER_ERR_NO_IMPACT -8 /* no impact within max_step_time */
#define WALKER_ERR_GAIT -9  /* the gait has no valid periodic orbit (zeta- or delta2 <= 0) */

typedef int (*walker_fn)(const double** arg, double** res, long long int* iw, double* w,
                         int mem);

/* The generated functions of one Bezier degree M (speed: F and dF/dbeta, unused here). */
typedef struct {
  int M;
  walker_fn step, u_io, monitor, hzd, speed, speed_char, characterize;
} walker_api;

typedef struct {
  double target;         /* target speed of the update [m/s] */
  double damping;        /* Newton damping in [0, 1]; 0 keeps the gait */
  double max_torso_step; /* clip of the torso change per step [rad] */
  double dt;             /* control tick [s] */
  double eps;            /* boundary layer of tanh(S_L / eps) */
  double u_max;          /* plant torque saturation [N m], <= 0 for none */
  double event_tol;      /* impact time [s] (Brent xtol = 1e-3 event_tol) */
  double gains[RABBIT_N_GAINS]; /* FLBS gains (k, lambda1, lambda2, lambda3) */
  double hip_min;        /* fall thresholds, as rabbit.hybrid.HybridOptions [m] */
  double max_step_time;  /* [s] */
  double scuff_depth;    /* [m] */
} walker_config;

/* One completed step (single-support phase). */
typedef struct {
  int index;          /* 0, 1, ... */
  double t_start;     /* [s] */
  double t_impact;    /* [s] */
  double step_length; /* swing-foot x at impact [m] */
  double step_time;   /* [s] */
  double speed;       /* step_length / step_time [m/s] */
  double F;           /* speed map F of the gait walked in this step [m/s] */
  double torso;       /* beta_c[0] of that gait [rad] */
  double F_next;      /* F of the gait chosen at this impact for the next step [m/s] */
  double torso_next;  /* its beta_c[0] [rad] */
} walker_record;

typedef struct {
  walker_config cfg;
  walker_api api;
  int nb;                         /* 4 (M + 1) */
  double beta_nom[WALKER_N_BETA]; /* nominal gait (characterization centre) */
  double beta[WALKER_N_BETA];     /* gait now */
  double dbeta[WALKER_N_BETA];    /* zero */
  double beta_c[2];               /* its characterization */
  double F, dF[2];                /* speed map and dF/dbeta_c at beta_c */
  double opts[RABBIT_N_OPTS];
  double tau[RABBIT_NU];          /* disturbance (zero) */
  double t0, t;                   /* start time, time now [s] (t = t0 + k dt) */
  long k;                         /* ticks done */
  int step;                       /* index of the step in progress */
  double t_step_start;
  double x[RABBIT_NX];            /* (q, dq, u) now */
  double foot[2], hip[2], grf[2]; /* monitor at x */
  /* One set of work arrays, big enough for every generated function (the calls are
   * sequential). About 84 KB: keep walkers static or on the heap on small stacks. */
  const double* arg[RABBIT_SZ_ARG_MAX];
  double* res[RABBIT_SZ_RES_MAX];
  long long int iw[RABBIT_SZ_IW_MAX + 1];
  double w[RABBIT_SZ_W_MAX];
} walker;

/* Paper Table 1 gains, eps = 0.1, dt = 1 ms, damping 0.5, clip 0.02 rad, event_tol 1e-9 s;
 * target: the speed to regulate to (NaN or <= 0: keep the nominal gait's speed). */
void walker_default_config(walker_config* cfg, double target);

/* The generated functions of degree M; returns WALKER_ERR_DEGREE if there are none. */
int walker_find_api(int M, walker_api* api);

/* Start on the periodic orbit of the characterized nominal gait (post-impact state). */
int walker_init(walker* w, const walker_config* cfg, int M, const double* beta_nom);

/* One control tick; WALKER_IMPACT when a step ended in it (rec filled), else WALKER_OK,
 * or a negative WALKER_ERR_* (the walker is then left at the failing state). */
int walker_tick(walker* w, walker_record* rec);

/* Tick until the current step ends: WALKER_IMPACT (rec filled) or WALKER_ERR_*. */
int walker_walk_step(walker* w, walker_record* rec);

const char* walker_strerror(int code);

/* Read a gait: the degree M, then the 4 x (M+1) coefficients row by row (rows q2..q5);
 * '#' starts a comment. beta gets column-major layout. 0 on success. */
int walker_read_gait(FILE* in, int* M, double beta[WALKER_N_BETA]);

#endif /* RABBIT_WALKER_H */
