/* rabbit_walk_data.h -- the layout of one walker (included by rabbit_walk.h): its model
 * (what is fixed once rabbit_walk_init has validated the configuration, as MuJoCo's
 * mjModel), its data (what the loop changes, as mjData) and its work arrays. A caller
 * allocates a rabbit_walk (static or on the heap: rabbit_walk_sizeof()) and reads it only
 * through the functions of rabbit_walk.h. */
#ifndef RABBIT_WALK_DATA_H
#define RABBIT_WALK_DATA_H

#ifndef RABBIT_WALK_H
#error "include rabbit_walk.h, not rabbit_walk_data.h"
#endif

typedef struct {
  double foot_p[2], foot_v[2], grf[2], hip[2], y[RABBIT_NU], dy[RABBIT_NU], S_L[RABBIT_NU];
  double V_L;
} rabbit_walk_monitor;

typedef struct {
  double peak_abs_u, peak_abs_u_cmd, min_normal_force, max_friction_ratio, min_foot_y;
  long slip_ticks, filter_ticks, jam_ticks, flights;
  double slide;                /* path length of the stance foot's slide [m] */
  double flight_time, max_lift; /* the stance foot in the air: time [s], height [m] */
} rabbit_walk_stats;

/* What a walker knows before it moves (as MuJoCo's mjModel): the validated configuration
 * and what follows from it. Written by rabbit_walk_init (and the plant slots by
 * rabbit_walk_set_plant, between runs), never while walking. */
typedef struct {
  rabbit_walk_config cfg;      /* the configuration, as validated by rabbit_walk_init */
  rabbit_walk_fn fn[RABBIT_WALK_N_FN]; /* the generated functions of degree M and the plant */
  const double* plant_params;  /* parametric plant: its link parameters (else NULL) */
  int has_plant;               /* the plant is another model (rabbit_walk_set_plant) */
  int M, nb, nk, n_chart;      /* degree, doubles in beta, knobs, family chart size */
  int every;                   /* ticks per high-level update */
  double period;               /* every * dt [s] */
  double gains[RABBIT_N_GAINS], opts[RABBIT_N_OPTS]; /* the low level's gains, (eps, u_max) */
  double alpha_nom[2];         /* nominal alpha1, alpha2 of eq. 28-30 */
  rabbit_walk_input_fn input;  /* the caller's input function (NULL: none) and its context */
  void* input_ctx;
} rabbit_walk_model;

/* What the loop changes (as MuJoCo's mjData): the robot, the low and high level, the
 * critic, the current step and the fall. */
typedef struct {
  /* ---- plant and low level */
  double t0;                   /* origin of the tick grid t0 + k dt */
  long k;                      /* ticks since t0 */
  double t;
  double x[RABBIT_NX];
  rabbit_walk_monitor mon;
  double beta[RABBIT_WALK_NB_MAX], dbeta[RABBIT_WALK_NB_MAX], tau[RABBIT_NU]; /* command */
  int step, complete, impacted, done;
  double t_step_start;
  long n_records;              /* steps closed since init */
  rabbit_walk_stats stats;
  int sample_due;              /* the sample at t is not written yet */
  int awaiting;                /* external: RABBIT_WALK_UPDATE returned, not yet resumed */
  long ticks;                  /* control ticks run (counting partial ones) */
  long long calls[RABBIT_WALK_N_CALLS]; /* generated calls by function (a tick profile) */
  int fall_cause;
  double fall_time;
  int fall_step;
  char fall_detail[RABBIT_WALK_DETAIL];
  /* ---- high level */
  double kc[RABBIT_WALK_NK];   /* the law's knobs (beta_c of the paper) */
  double integral, speed, jac[RABBIT_WALK_NK];
  int saturated, pinned;
  double alpha[2];
  double psi, e_prev, rate, dpsi; /* critic */
  int has_prev, u_psi;
  double sh_v1, sh_dv1, sh_v, sh_dv;   /* shaped demand */
  double ref_v, ref_dv;                /* limited reference */
  double kf[RABBIT_WALK_NK], dkf[RABBIT_WALK_NK]; /* knob follower */
  double k_cmd[RABBIT_WALK_NK], k_from[RABBIT_WALK_NK];
  double beta_now[RABBIT_WALK_NB_MAX];
  double v_walked, v_prev;     /* walked speed of the last step and of the one before */
  int has_walked, has_prev_walked, has_last;
  double last_t, last_x, last_vx, last_t_start; /* swing foot at the last high-level tick */
  long hl_k;                   /* ticks of the high level */
  double t_pred, lag;          /* the gait's step time and zero-dynamics lag */
  int step_saturated, step_disturbed, step_out_of_range;
  /* measured feedback: estimate of F - v_walked, F at the last step's close, pending
   * feed-forward; bias_known: the bias has been updated once (the lag correction waits) */
  double bias, F_closed, ff_pending;
  int has_F_closed, bias_known;
  /* ---- inputs between ticks */
  double v_demand, dv_demand;  /* the live speed demand and its rate [m/s], [m/s^2] */
  double step_demand;          /* the demand the step's record reports [m/s] */
  int disturbed;               /* tau is a disturbance (rabbit_walk_set_disturbance) */
  double log_psi, log_alpha[2], log_v_des, log_y_norm; /* this tick's controller values */
  /* ---- robustness (rabbit_walk_robust.c): the observer, the applied torque */
  double dhat[RABBIT_NU];      /* the observer's estimate of tau_dist [N m] (0: off) */
  double obs_r[5], obs_I[5], obs_p0[5], obs_n[5], obs_Bu[5], obs_t;
  int obs_ready;               /* 0: the observer (re)starts at the next tick */
  double u_applied[RABBIT_NU]; /* the applied torque at the tick start [N m] */
  double u_hold[RABBIT_NU];    /* applied - clip(u) at the tick start, held over the tick */
  int holding;                 /* u_hold != 0 this tick */
  /* ---- the stance contact (rabbit_walk_slip.c) */
  int slide_dir;               /* 0: stuck; +-1: the stance foot slides forward / backward */
  int flight;                  /* 1: the stance foot is in the air (slide_dir 0) */
  int contact_event;           /* the event rabbit_wi_contact_event found (RABBIT_WI_EV_*) */
  double airborne;             /* time since the stance foot last lifted off [s] */
  int jammed;                  /* the cone is violated and the foot stays (till the tick ends) */
  int slip_events;             /* contact events in this tick */
  double foot[4];              /* (x_f, dx_f, y_f, dy_f): the stance foot's position since the
                                * step began [m] and velocity [m/s] (y_f > 0 only in flight) */
  double tau_seen[RABBIT_NU];  /* the disturbance of the monitor's reaction */
} rabbit_walk_data;

/* One set of work arrays for every generated call (the calls are sequential). */
typedef struct {
  const double* arg[RABBIT_SZ_ARG_MAX];
  double* res[RABBIT_SZ_RES_MAX];
  long long int iw[RABBIT_SZ_IW_MAX + 1];
  double w[RABBIT_SZ_W_MAX];
} rabbit_walk_work;

/* One walker: its model (fixed), its data (mutable) and its work arrays. */
typedef struct rabbit_walk_s {
  rabbit_walk_model model;
  rabbit_walk_data data;
  rabbit_walk_work work;
} rabbit_walk;

#endif /* RABBIT_WALK_DATA_H */
