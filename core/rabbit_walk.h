/* rabbit_walk.h -- the closed loop of RABBIT in C: one walker = one robot + its controller.
 *
 * Hand-written C core beside the generated kernels (as acados keeps a C core beside its
 * generated model functions): a source of its own (core/ of the repository), not generated
 * and not hashed into the kernels' manifest, built with the kernels into one librabbit. Its
 * units, one concern each, are listed in rabbit_walk_internal.h. Strict C99, no globals: all
 * state of a walker lives in one rabbit_walk struct, so any number of walkers run side by
 * side (interleaved or one per thread). Python (rabbit.walk) drives this same code.
 *
 * What one walker does per control tick dt (default 1 ms):
 *   low level   rabbit_control_m<M>_step: the FLBS closed loop x = (q, dq, u), fixed-step
 *               RK4, with the gait beta(t) = beta + dbeta (t - t_tick) over the tick;
 *   impacts     when the swing-foot height goes from > 0 to <= 0 with x > 0, its time is
 *               found by Brent's method on the same RK4 map over s, then
 *               (q+, dq+) = rabbit_impact_map(q-, dq-) and u+ = u_io(q+, dq+) (S_L = 0);
 *   the plant   torques saturate at +-torque_limit; a joint disturbance pulse may act;
 *   checks      falls (hip low, dtheta/dt <= 0, normal force, no impact, scuff, diverged)
 *               and the Coulomb friction cone of the stance reaction and of each impact
 *               impulse (strict: a violation is a fall "slip"; report: counted);
 *   high level  every update_period: the demand v_d(s) is clamped to the reachable range,
 *               shaped (two critically damped filters), led by the zero dynamics' lag,
 *               held in a tube around the last step's walked speed and rate limited; then
 *               the adaptive deforming law of the paper advances the knobs k:
 *                   e = F(beta(k)) - v_r,  S_H = e + alpha1 int e dt,
 *                   dk/dt = (dF/dk)^+ (dv_r/dt - alpha1 e - alpha2 S_H)     (eq. 28-30)
 *               in the scaled pseudo-inverse over the active knobs, kept inside the valid
 *               region (a step that would leave it is cut to the border by bisection; at
 *               the border, pushing the same way costs one check), in time scaled by an
 *               impact window so that the knobs rest through every impact; a C^1 follower
 *               hands the low level beta(k_f(t)) and its rate every tick;
 *   critic      every tick, on e_psi = ||(y, dy)||:                          (eq. 31-32)
 *                   u_psi = 1 if (de_psi/dt > rate_band and e_psi > error_floor) or
 *                           e_psi > E_max,
 *                   dpsi/dt = -(1 - u_psi) psi / delta_l + delta_m u_psi (1 - psi);
 *               psi > 0.6: alpha = 0.01; 0.35 < psi < 0.55 and dpsi/dt > 0: alpha decays
 *               at rate `decrease`, floored at min(alpha, alpha_min) (never raised);
 *               psi < 0.2: alpha grows at rate `increase` up to its nominal value.
 *
 * Equation numbers are those of the paper "Online regulation of walking gait speed for a
 * five-link bipedal robot via adaptive deforming of virtual holonomic constraints"
 * (restated, with this project's corrections, in docs/control.md of the repository).
 *
 * Knob maps (cfg.knob_map):
 *   RABBIT_WALK_KNOBS_GAIT    k = (torso angle at impact [rad], step length [m]) on the
 *                             characterization map around cfg.beta_nom;
 *   RABBIT_WALK_KNOBS_FAMILY  k = (pace [m/s], torso offset [rad], step offset [m]) on a
 *                             gait family: the chart c(pace) is a cubic spline through the
 *                             members (cfg.family_*), beta = rabbit_gait_m<M>_family(c,
 *                             dc/dpace, offsets, knees).
 *
 * Use:
 *   rabbit_walk_config cfg;  rabbit_walk_default_config(&cfg);  ... set fields ...
 *   static rabbit_walk w;    (120 KB: static or on the heap, not on a small stack)
 *   rabbit_walk_init(&w, &cfg, NULL);          start on the orbit of the start knobs
 *   while ((rc = rabbit_walk_run(&w, n_steps, INFINITY, &out)) == RABBIT_WALK_FULL ||
 *          rc == RABBIT_WALK_STEP) { read out.samples / out.steps; reset out.n_* }
 * The configuration (rabbit_walk_config, validated once by rabbit_walk_init and never
 * written while walking) is apart from the state (rabbit_walk_data), as MuJoCo keeps
 * mjModel apart from mjData. Its flags, counts and enums are ints; the speed demand is not
 * part of it but an input, rabbit_walk_set_demand, valid between any two ticks (a scenario's
 * schedule: rabbit_walk_scenario.h). rabbit_walk_fields() names the fields of the API's
 * structs with their offsets, lengths and types, so a caller in another language can view
 * them (rabbit.walk builds numpy dtypes from it).
 */
#ifndef RABBIT_WALK_H
#define RABBIT_WALK_H

#include <stddef.h>

#include "rabbit.h"

#define RABBIT_WALK_NB_MAX RABBIT_N_BETA(RABBIT_M_MAX) /* doubles in beta, largest M */
#define RABBIT_WALK_NK 3            /* knob vector size (2 for a single gait) */
#define RABBIT_WALK_CHART_MAX 32    /* family chart size n = 4 (M - 1) */
#define RABBIT_WALK_SEGMENTS_MAX 48 /* family spline segments (members - 1) */
#define RABBIT_WALK_DETAIL 256      /* bytes of a fall's explanation */

/* cfg.knob_map */
typedef enum {
  RABBIT_WALK_KNOBS_GAIT = 0,  /* a single gait's characterization (torso, step length) */
  RABBIT_WALK_KNOBS_FAMILY = 1 /* a gait family (pace, torso offset, step offset) */
} rabbit_walk_knob_map;
/* cfg.high_level */
typedef enum {
  RABBIT_WALK_HL_INTERNAL = 0, /* eq. 28-32 in the core */
  RABBIT_WALK_HL_EXTERNAL = 1  /* the caller commands beta, dbeta, tau_dist every period */
} rabbit_walk_high_level;
/* cfg.feedback: what the reference of eq. 30 tracks (see the field) */
typedef enum {
  RABBIT_WALK_FEEDBACK_MODEL = 0,   /* the shaped demand (the paper) */
  RABBIT_WALK_FEEDBACK_MEASURED = 1 /* corrected by the walked speed */
} rabbit_walk_feedback;

/* rabbit_walk_run results (>= 0) and errors (< 0). */
#define RABBIT_WALK_DONE 0   /* n_steps impacts, or t_end, reached */
#define RABBIT_WALK_FULL 1   /* an output buffer is full: read it, reset its count, go on */
#define RABBIT_WALK_STEP 2   /* a step ended (only with out->stop_each_step) */
#define RABBIT_WALK_UPDATE 3 /* external high level: rabbit_walk_command, then go on */
#define RABBIT_WALK_FELL 4   /* the robot fell: rabbit_walk_fall */
#define RABBIT_WALK_TICK 5   /* a tick ended (only with out->stop_each_tick): set inputs, go on */
#define RABBIT_WALK_ERR_CALL -1    /* a generated function returned an error */
#define RABBIT_WALK_ERR_DEGREE -2  /* no generated functions for this M (or no family) */
#define RABBIT_WALK_ERR_CONFIG -3  /* a configuration value is out of range: w->fall_detail */
#define RABBIT_WALK_ERR_GAIT -4    /* the start gait has no periodic orbit */

/* Fall causes (w->fall_cause; 0: none). */
#define RABBIT_WALK_FALL_NONE 0
#define RABBIT_WALK_FALL_HIP_LOW 1
#define RABBIT_WALK_FALL_THETA_DOT 2
#define RABBIT_WALK_FALL_NORMAL_FORCE 3
#define RABBIT_WALK_FALL_NO_IMPACT 4
#define RABBIT_WALK_FALL_SCUFF 5
#define RABBIT_WALK_FALL_DIVERGED 6
#define RABBIT_WALK_FALL_SLIP 7

/* cfg.contact: how the rigid plant's stance contact is judged. */
#define RABBIT_WALK_CONTACT_REPORT 0
#define RABBIT_WALK_CONTACT_STRICT 1
#define RABBIT_WALK_CONTACT_SLIP 2

typedef struct {
  /* ---- low level and plant */
  int M;                      /* Bezier degree of the gait (3 or 5: RABBIT_DEGREES) */
  double dt;                  /* control tick [s] */
  int substeps;               /* RK4 substeps per tick, 1..RABBIT_N_SUBSTEPS_MAX */
  double eps;                 /* boundary layer of tanh(S_L / eps); <= 0: sign(S_L) */
  double gains[RABBIT_N_GAINS]; /* FLBS gains (k, lambda1, lambda2, lambda3) x 4 channels */
  int reinit_u;               /* 1: u+ = u_io(q+, dq+) at impact; 0: keep u */
  double event_tol;           /* impact time tolerance [s] (Brent xtol = 1e-3 event_tol) */
  double torque_limit;        /* plant torque saturation [N m]; <= 0: none */
  double hip_min;             /* fall: hip height below this [m] */
  double theta_dot_min;       /* fall: dtheta/dt at or below this [rad/s] */
  double normal_force_min;    /* fall: stance normal force below this [N] */
  double max_step_time;       /* fall: no impact within this of the step start [s] */
  double scuff_depth;         /* fall: swing foot this far below the ground [m] */
  double friction;            /* Coulomb mu of the ground; <= 0: the cone is not checked */
  /* The stance contact (RABBIT_WALK_CONTACT_*): SLIP (the default) lets the stance foot slide
   * under Coulomb friction when the reaction leaves the cone and stick again when it stops
   * (rabbit_walk_slip.c), a fall "slip" when it slides more than max_slip in one stance;
   * STRICT: the first cone violation is a fall "slip"; REPORT: violations are counted. */
  int contact;
  double max_slip;            /* SLIP: the longest slide of the stance foot in a stance [m] */
  /* SLIP: where the foot would pull on the ground it lifts and lands again (a hop,
   * rabbit_walk_flight.c); a fall "normal_force" past max_flight [s] or max_lift [m]. */
  double max_flight, max_lift;
  /* Contact-constrained torques (rabbit_torque_filter.h): each tick the low level's torque
   * is replaced by the closest one with |u_i| <= torque_limit, stance F_n >= filter_normal_min
   * and |F_t| <= friction_margin * friction * F_n (the controller's model at the measured
   * state); when it acts, the integrated u restarts from the applied torque (anti-windup). */
  int torque_filter;          /* 1: on (default); 0: off (the plant clips u, the integrator winds up) */
  double filter_normal_min;   /* the filter's normal-force margin [N] (not the fall's) */
  double friction_margin;     /* mu_c = friction_margin * friction (<= 0 or no friction: no cone) */
  /* The generalized-momentum observer (rabbit_walk_robust.c): r = K_O (p - p0 - int (B u +
   * n + r) dt) estimates B tau_dist; its joint torque dhat = B^+ r is taken off the low
   * level's u before the filter (applied = filter(u - dhat)). Reset at each impact. */
  double observer_gain;       /* K_O [1/s]; 0: off; K_O dt <= 1; default 1000 = 1 / dt */
  int record;                 /* 1: one sample per tick into out->samples; 0: steps only */
  /* ---- knobs */
  rabbit_walk_knob_map knob_map;
  int active[RABBIT_WALK_NK];         /* 1 where the high level moves the knob */
  double k0[RABBIT_WALK_NK];          /* start knobs */
  double knob_scales[RABBIT_WALK_NK]; /* scaled pseudo-inverse: dk / knob_scales */
  double torso_bounds[2];     /* knob domain: torso angle at impact [rad] */
  double step_bounds[2];      /* knob domain: step length [m] */
  double limits[4];           /* validity limits of rabbit_gait_m<M>_margins */
  int failure_bits;           /* margins violation bits that make a gait invalid */
  /* A segment of one knob already found valid (the start-up march along that knob from
   * k0, which bisected its ends to the border): knob valid_knob in [lo, hi] with every
   * other knob at its start value k0. On it the verdict is known and the margins are not
   * evaluated again. lo > hi: none. */
  int valid_knob;
  double valid_range[2];
  double beta_nom[RABBIT_WALK_NB_MAX]; /* GAIT: the characterization's centre gait */
  int family_n_chart;         /* FAMILY: chart size n */
  int family_n_segments;      /* FAMILY: spline segments S */
  double family_knees[2];     /* FAMILY: knee bending signs */
  double family_breaks[RABBIT_WALK_SEGMENTS_MAX + 1]; /* member speeds [m/s] */
  /* cubic per segment i and chart entry j: c = ((a3 s + a2) s + a1) s + a0,
   * s = pace - breaks[i]; a_p at family_coeffs[(p_index * S + i) * n + j], p_index 0..3
   * for a3, a2, a1, a0 (scipy's PPoly layout). */
  double family_coeffs[4 * RABBIT_WALK_SEGMENTS_MAX * RABBIT_WALK_CHART_MAX];
  /* ---- high level (eq. 28-30) */
  rabbit_walk_high_level high_level;
  double update_period;       /* [s], a multiple of dt (rounded) */
  double alpha1, alpha2;      /* nominal gains of eq. 28-30 [1/s] */
  int saturation_bisections;  /* bisections to the valid region's border */
  double saturation_tol;      /* relative |e| below which a cut step is not saturation */
  double demand_filter;       /* tau of each of the two shaping filters [s]; 0: clamp only */
  double knob_filter;         /* tau of the C^1 knob follower [s]; 0: linear in a period */
  double speed_tube;          /* F within v / (1 +- tube) of the last walked speed v; 0: off */
  double impact_window;       /* knobs move for sigma < window (< 1), rest through impacts */
  double max_rate;            /* |dv_r/dt| limit of the reference [m/s^2]; 0: none */
  double reference_tau;       /* return time of the limited reference to the target [s] */
  double lead;                /* lead, in lags T / (-ln delta2) of the gait */
  double shaping_delay;       /* lead added per demand_filter (group delay of the shaping) */
  double integral_band;       /* int e dt integrates only while |e| < band [m/s] */
  /* What the reference tracks (feedback): 0 "model", the shaped demand (the paper; the
   * walked speed is never measured); 1 "measured", the shaped demand corrected by the walked
   * speed v of each step, v_t + b - feedback_lag lam / (1 - lam) (v - v_s): b estimates
   * F - v, updated at each step where F and v moved less than feedback_steady [m/s] since
   * the last, b += gain ((F - v) - b); the last term (once b has been updated) corrects the zero
   * dynamics' lag (v_s the shaped demand, lam = delta2 of the gait, the walked speed's
   * contraction per step), so the step-to-step error contracts by about lam (1 - feedback_lag)
   * instead of lam (1: dead-beat; 0: off). With "measured", what the reference moved is handed
   * to eq. 30's feed-forward over what is left of the step's knob window, so the knobs follow
   * a change of b within the step whatever the critic's alpha. e = F(beta) - v_r in both. */
  rabbit_walk_feedback feedback;
  double feedback_gain, feedback_steady, feedback_lag;
  double speed_min, speed_max; /* reachable range of the valid region [m/s] */
  double reach_tol;           /* relative tolerance of "demand inside the range" */
  /* ---- critic (eq. 31-32) */
  int critic_enabled;
  double E_max, rate_band, error_floor, filter_time, delta_l, delta_m;
  double decrease, increase, alpha_min;
} rabbit_walk_config;

/* One control-rate sample: the state at t and what the controller did over [t, t + dt). */
typedef struct {
  double t;                    /* [s] */
  double x[RABBIT_NX];         /* (q [rad], dq [rad/s], u [N m]) */
  double step;                 /* step index */
  double t_step_start;         /* [s] */
  double impact;               /* 1: an impact happened in the tick before t */
  double y[RABBIT_NU], dy[RABBIT_NU], S_L[RABBIT_NU], V_L; /* low-level errors */
  double foot_p[2], foot_v[2]; /* swing foot [m], [m/s] */
  double grf[2];               /* stance reaction (F_x, F_y) [N] */
  double hip[2];               /* [m] */
  double knobs[RABBIT_WALK_NK]; /* knob follower k_f at t + dt */
  double pace, torso, step_length; /* its physical values (pace NaN for a single gait) */
  double psi, alpha[2];        /* critic */
  double v_reference;          /* the reference eq. 30 tracks (shaped, led, limited) [m/s] */
  double bias;                 /* measured feedback's estimate of F - v_walked [m/s] */
  double integral;             /* int e dt of eq. 28 [m] */
  double v_desired;            /* the live demand (rabbit_walk_set_demand) [m/s] */
  double tau[RABBIT_NU];       /* disturbance over the tick [N m] */
  double y_norm;               /* e_psi = ||(y, dy)|| */
  double dhat[RABBIT_NU];      /* the observer's estimate of tau over [t, t + dt) [N m] */
  double stance_foot[2];       /* the stance foot's slide since the step began, its velocity
                                * (x_f [m], dx_f [m/s]; 0 while stuck) */
} rabbit_walk_sample;

/* One single-support phase, closed at its impact. The peaks and minima are taken over the
 * control-rate samples of the step and the states just after and before its impacts. */
typedef struct {
  double index, t_start, t_impact;
  double step_length;          /* swing-foot x at impact [m] */
  double step_time, average_speed; /* [s], [m/s]: step_length (+ slide_net) / step_time */
  double peak_abs_u;           /* the torque the plant applied: u clipped to +-torque_limit,
                                * or the torque filter's output [N m] */
  double peak_abs_u_cmd;       /* the low level's u before the limit and the filter [N m] */
  double min_normal_force;     /* [N] */
  double max_friction_ratio;   /* |F_x / F_y| */
  double min_foot_y;           /* lowest swing-foot height [m]: ~0 from the end points,
                                * < 0 where the foot went into the ground */
  double impulse[2];           /* (x, y) on the new stance foot [N s] */
  double impulse_friction_ratio;
  double liftoff_vy;           /* old stance foot after the impact [m/s]; >= 0 to lift off */
  double complete;             /* 1: the step began at an impact (or a start declared one) */
  double slip_ticks;           /* samples whose stance reaction left the friction cone (0
                                * unchecked; STRICT ends the run at the first one: 0);
                                * with contact SLIP those where the foot slid or jammed */
  double impact_slip;          /* 1: the impulse ending the step left the cone (P_y <= 0 or
                                * |P_x| / P_y > mu); under STRICT the run's last record */
  double filter_ticks;         /* ticks where a contact constraint of the filter acted */
  double slide, slide_net;     /* the stance foot's slide in the step: path length int |dx_f| dt
                                * and net displacement x_f [m] (contact SLIP; else 0) */
  double jam_ticks;            /* ticks with the cone violated and no slide (Painleve) */
  double flights;              /* SLIP: times the stance foot lifted off in the step */
  double flight_time;          /* SLIP: time the stance foot was in the air in the step [s] */
  double max_lift;             /* SLIP: the stance foot's highest point in the step [m] */
  /* the high level when the step closed (NaN with an external high level) */
  double v_desired, v_recommended, pace, torso, step_length_c, psi, alpha1, alpha2;
  double saturated, out_of_range, disturbed;
} rabbit_walk_step;

/* Output buffers of rabbit_walk_run; the counts say how many entries are filled. */
typedef struct {
  rabbit_walk_sample* samples;
  long samples_cap, n_samples;
  rabbit_walk_step* steps;
  long steps_cap, n_steps;
  int stop_each_step;          /* return RABBIT_WALK_STEP after each closed step */
  int stop_each_tick;          /* return RABBIT_WALK_TICK after each tick (live inputs) */
} rabbit_walk_output;

struct rabbit_walk_s;
/* An input function: called at the start of every tick of the internal high level, before
 * the controller acts, to set the tick's inputs (rabbit_walk_set_demand, _set_step_demand,
 * _set_disturbance) from the walker's progress; ctx is the caller's. */
typedef void (*rabbit_walk_input_fn)(struct rabbit_walk_s* w, void* ctx);

typedef int (*rabbit_walk_fn)(const double** arg, double** res, long long int* iw, double* w,
                              int mem);

/* A plant whose dynamics differ from the controller's model (model mismatch): the model
 * functions of another generated library of the same codegen (the same signatures and work
 * sizes), e.g. the robot with a heavier torso. NULL members: the controller's own.
 * params non-NULL: the members are parametric plant functions (rabbit_plant_*: the plain
 * signature with the RABBIT_PLANT_N_PARAMS link parameters as the last input; NULL
 * members: this library's rabbit_plant_*), called with params, which the caller keeps
 * alive and unchanged while the walker uses the plant. */
typedef struct {
  rabbit_walk_fn forward_dynamics, stance_force, swing_foot, kinematics, impact_map;
  const double* params;
  /* The stance foot sliding (contact SLIP): rabbit_sliding_dynamics and
   * rabbit_sliding_impact_map of the plant's library (with params: rabbit_plant_*). NULL
   * with params, or with no other member: this library's. NULL for another library's
   * plant: it cannot slide, and SLIP judges its contact as STRICT. */
  rabbit_walk_fn sliding_dynamics, sliding_impact_map;
  /* The stance foot in the air: rabbit_flight_dynamics and rabbit_foot_inverse_inertia,
   * NULL as for the sliding pair (a plant without them cannot lift its foot). */
  rabbit_walk_fn flight_dynamics, foot_inverse_inertia;
} rabbit_walk_plant;

/* The parametric plant's params: (torso, femur, tibia) x (length, mass, inertia, com). */
#define RABBIT_PLANT_N_PARAMS 12

/* Generated functions whose calls a walker counts (rabbit_walk_calls; names:
 * rabbit_walk_call_name): step, u_io, monitor, hzd, speed, margins, speed_char,
 * characterize, family, family_beta, impact_map, model (the other model functions:
 * the plant's dynamics, contact force, swing foot and hip, the start's mass matrix),
 * low_level (the torque filter's stance reaction, the disturbance observer's momentum). */
#define RABBIT_WALK_N_CALLS 13

/* The generated functions a walker calls, one slot each (rabbit_walk_model.fn). */
enum {
  RABBIT_WALK_FN_STEP,             /* rabbit_control_m<M>_step */
  RABBIT_WALK_FN_STEP1,            /* rabbit_control_m<M>_step1 (one substep) */
  RABBIT_WALK_FN_DU,               /* rabbit_control_m<M>_du */
  RABBIT_WALK_FN_U_IO,             /* rabbit_control_m<M>_u_io */
  RABBIT_WALK_FN_MONITOR,          /* rabbit_control_m<M>_monitor */
  RABBIT_WALK_FN_HZD,              /* rabbit_gait_m<M>_hzd */
  RABBIT_WALK_FN_SPEED,            /* rabbit_gait_m<M>_speed */
  RABBIT_WALK_FN_MARGINS,          /* rabbit_gait_m<M>_margins */
  RABBIT_WALK_FN_SPEED_CHAR,       /* rabbit_gait_m<M>_speed_char */
  RABBIT_WALK_FN_CHARACTERIZE,     /* rabbit_gait_m<M>_characterize */
  RABBIT_WALK_FN_FAMILY,           /* rabbit_gait_m<M>_family (NULL: none for this M) */
  RABBIT_WALK_FN_FAMILY_BETA,      /* rabbit_gait_m<M>_family_beta */
  RABBIT_WALK_FN_IMPACT_MAP,       /* the plant's impact map */
  RABBIT_WALK_FN_FORWARD_DYNAMICS, /* the plant's forward dynamics */
  RABBIT_WALK_FN_STANCE_FORCE,     /* the plant's stance reaction */
  RABBIT_WALK_FN_SWING_FOOT,       /* the plant's swing foot */
  RABBIT_WALK_FN_KINEMATICS,       /* the plant's points (hip) */
  RABBIT_WALK_FN_MASS_MATRIX,      /* rabbit_mass_matrix (the start on the orbit) */
  RABBIT_WALK_FN_REACTION_AFFINE,  /* rabbit_stance_reaction_affine (the torque filter) */
  RABBIT_WALK_FN_MOMENTUM_RATE,    /* rabbit_momentum_rate_free (the observer) */
  RABBIT_WALK_FN_SLIDING_DYNAMICS, /* the plant's sliding stance foot (NULL: cannot slide) */
  RABBIT_WALK_FN_SLIDING_IMPACT,   /* the plant's impact map with the stance foot sliding */
  RABBIT_WALK_FN_FLIGHT_DYNAMICS,  /* the plant with the stance foot in the air */
  RABBIT_WALK_FN_FOOT_INERTIA,     /* the plant's stance-foot impulse response (landing) */
  RABBIT_WALK_N_FN
};

#include "rabbit_walk_data.h" /* the walker struct: its model, data and work arrays */

/* The defaults of rabbit.scenario (paper gains, eps 0.1, dt 1 ms, the high-level and
 * critic defaults); knob map, start knobs and reachable range are the caller's. */
void rabbit_walk_default_config(rabbit_walk_config* cfg);

/* Check cfg, bind the generated functions of degree cfg->M, and start: at x0 (14 values)
 * if given, else on the periodic orbit of the start gait beta(k0) (post-impact state,
 * u = u_io so that S_L = 0). With an external high level the start command is
 * beta = cfg->beta_nom, dbeta = 0, and without x0 the start is on beta_nom's periodic
 * orbit. Returns 0 or a RABBIT_WALK_ERR_*
 * (explained by rabbit_walk_fall's detail). */
int rabbit_walk_init(rabbit_walk* w, const rabbit_walk_config* cfg, const double* x0);

/* Start again at (t, x) with the command beta, dbeta (tau_dist = 0), in step `step` begun
 * at t_step_start (complete: it began at an impact); the tick grid restarts at t. */
int rabbit_walk_set_state(rabbit_walk* w, double t, const double* x, const double* beta,
                          const double* dbeta, int step, double t_step_start, int complete);

/* Walk a plant other than the controller's model (after init, before running; NULL: the
 * controller's own model again). The plant's dynamics, contact force, swing foot, hip and
 * impact map replace the model's; the controller keeps its own model for du/dt and u_io.
 * With plant->params: the parametric plant of those link parameters (see rabbit_walk_plant;
 * the pointer is kept, not the values). */
void rabbit_walk_set_plant(rabbit_walk* w, const rabbit_walk_plant* plant);

/* Run until the walker has closed n_steps steps since init (n_steps < 0: no limit), t_end,
 * a fall, a full buffer, or (stop_each_step) a step's end. Returns RABBIT_WALK_*. */
int rabbit_walk_run(rabbit_walk* w, long n_steps, double t_end, rabbit_walk_output* out);

/* An external plant (a physics engine the caller steps, e.g. MuJoCo): the controller alone.
 * Every control tick, call rabbit_walk_control with the measured (q, dq) (10 values, in
 * this walker's coordinates: the stance leg is the one that touched down last). It checks
 * the kinematic fall criteria on the measured state (hip, dtheta/dt, swing-foot depth, no
 * impact, divergence; the stance reaction and the friction cone are the caller's to judge
 * from its real contact, and the model's prediction of them is only recorded in the step
 * statistics), runs the critic and
 * the high level as rabbit_walk_run does, writes one sample into out, and returns the
 * dynamic controller's torque: u_now at t and u_next, its value at t + dt along the model's
 * closed loop from the measured state. Apply u ramped from u_now to u_next, plus the
 * disturbance tau_dist (4 values, may be NULL) over [t, t + dt]; the walker's time then
 * advances by dt. At a touchdown of the swing foot ahead of the stance foot, call
 * rabbit_walk_touchdown with the measured states just before (old stance coordinates) and
 * just after (new stance coordinates) at its time: the step closes (its record goes to out,
 * step length = the swing foot's x before), the next begins, and u is re-initialized to
 * u_io(x_post). Both return 0, RABBIT_WALK_FELL, RABBIT_WALK_FULL (no room in out: read it
 * and call again with the same arguments) or an error. The configuration must use the
 * internal high level. */
int rabbit_walk_control(rabbit_walk* w, const double* x_measured, double* u_now,
                        double* u_next, double* tau_dist, rabbit_walk_output* out);
int rabbit_walk_touchdown(rabbit_walk* w, double t_impact, const double* x_pre,
                          const double* x_post, rabbit_walk_output* out);

/* External high level: the command over the next period (beta, dbeta: nb doubles; tau:
 * RABBIT_NU doubles; NULL keeps a part). */
void rabbit_walk_command(rabbit_walk* w, const double* beta, const double* dbeta,
                         const double* tau);

/* Where the walker is: time, state, the command over the next tick, step, its start, whether
 * it began at an impact, and the control ticks run (any pointer may be NULL). */
void rabbit_walk_get_state(const rabbit_walk* w, double* t, double* x, double* beta,
                           double* dbeta, double* tau, int* step, double* t_step_start,
                           int* complete, long* ticks);

/* The fall (RABBIT_WALK_FALL_*, 0: none), with its time, step and explanation; after an
 * error of rabbit_walk_init, *detail explains the error. */
int rabbit_walk_fall(const rabbit_walk* w, double* time, int* step, const char** detail);

/* The current state as a sample (controller fields: the last tick's values). */
void rabbit_walk_peek(const rabbit_walk* w, rabbit_walk_sample* s);

/* The knob map: beta(k) (nb doubles), F and dF/dk (nk) at k, and the validity verdict
 * (knob domain and orbit margins): 1 valid, 0 not, < 0 an error. */
int rabbit_walk_knobs(rabbit_walk* w, const double* k, double* beta, double* F, double* dF);
int rabbit_walk_valid(rabbit_walk* w, const double* k);

/* Fixed point of the HZD of beta: step_time [s] and delta2 (either may be NULL). */
int rabbit_walk_hzd(rabbit_walk* w, const double* beta, double* step_time, double* delta2);

/* Impact time s* in (0, h] from (x, beta, dbeta, tau) with foot_y(x(s*)) = 0, given the
 * foot heights g0 > 0 at s = 0 and g1 <= 0 at s = h (Brent's method, as scipy's brentq). */
int rabbit_walk_locate_impact(rabbit_walk* w, const double* x, double h, double g0, double g1,
                              double* s);

/* The critic alone (eq. 31-32): advance the walker's critic by dt for the error norm
 * e_psi = ||(y, dy)||; psi and alpha[2] out (either may be NULL). */
void rabbit_walk_critic(rabbit_walk* w, double e_psi, double dt, double* psi, double* alpha);

/* The critically damped second-order follower of the high level, one exact step of
 * v'' = (target - v) / tau^2 - 2 v' / tau over dt. */
void rabbit_walk_follow(double* v, double* dv, double target, double tau, double dt);

/* Calls of each generated function since init: counts[RABBIT_WALK_N_CALLS]; returns
 * RABBIT_WALK_N_CALLS. rabbit_walk_call_name(i): the name of entry i (NULL out of range). */
int rabbit_walk_calls(const rabbit_walk* w, long long* counts);
const char* rabbit_walk_call_name(int i);

const char* rabbit_walk_strerror(int code);
const char* rabbit_walk_fall_name(int cause);

/* ---- live inputs (internal high level), valid between any two ticks */

/* The speed demand v [m/s] and its rate dv [m/s^2] from the next tick on (before any
 * call: the speed of the start knobs, 0). Also the demand the current step's record reports,
 * unless rabbit_walk_set_step_demand says otherwise. */
void rabbit_walk_set_demand(rabbit_walk* w, double v, double dv);
/* The demand the record of the current step reports as v_desired [m/s]. */
void rabbit_walk_set_step_demand(rabbit_walk* w, double v);
/* A joint disturbance (4 values [N m], unknown to the controller) over the next tick; the
 * step is marked disturbed. NULL: none. */
void rabbit_walk_set_disturbance(rabbit_walk* w, const double* tau);
/* Call fn(w, ctx) at the start of every tick, before the controller (NULL: none); kept until
 * the next rabbit_walk_init. rabbit_walk_scenario_input is one (rabbit_walk_scenario.h). */
void rabbit_walk_set_input(rabbit_walk* w, rabbit_walk_input_fn fn, void* ctx);

/* Where the walker is in its walk, for an input function. */
typedef struct {
  double t, t_step_start;      /* now and the step's start [s] */
  double sigma, dsigma;        /* phase of the step in [0, 1] and its rate [1/s] */
  double step_time;            /* the predicted duration of the current gait's step [s] */
  int step;                    /* index of the current step */
} rabbit_walk_progress;
void rabbit_walk_get_progress(const rabbit_walk* w, rabbit_walk_progress* p);

/* ---- field tables */

/* Element types of the fields. */
typedef enum { RABBIT_WALK_DOUBLE = 0, RABBIT_WALK_INT = 1 } rabbit_walk_type;
/* Struct tables of rabbit_walk_fields. */
enum {
  RABBIT_WALK_TABLE_CONFIG = 0,   /* rabbit_walk_config */
  RABBIT_WALK_TABLE_SAMPLE = 1,   /* rabbit_walk_sample */
  RABBIT_WALK_TABLE_STEP = 2,     /* rabbit_walk_step */
  RABBIT_WALK_TABLE_SCENARIO = 3  /* rabbit_walk_scenario (rabbit_walk_scenario.h) */
};

/* Entry i (0 .. count - 1) of table `which`: its name, offset [bytes], length (elements) and
 * type (rabbit_walk_type; a RABBIT_WALK_INT element is an int, enums included); returns the
 * number of fields, or -1 when i or which is out of range (i = -1: the count alone).
 * rabbit_walk_struct_size: sizeof the table's struct [bytes]. */
int rabbit_walk_fields(int which, int i, const char** name, long* offset, long* length,
                       int* type);
long rabbit_walk_struct_size(int which);
size_t rabbit_walk_sizeof(void);

#endif /* RABBIT_WALK_H */
