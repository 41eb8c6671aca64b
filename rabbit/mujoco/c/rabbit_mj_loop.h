/* rabbit_mj_loop.h -- the MuJoCo plant's closed loop in C: the C core's controller
 * (rabbit_walk_control / rabbit_walk_touchdown, core/rabbit_walk.h) and mj_step in one loop.
 *
 * It is the loop of rabbit/mujoco/plant.py (run_mujoco with touchdown_at = "tick"), the
 * reference, written again without Python between the controller and MuJoCo: every control
 * tick the measured state goes to rabbit_walk_control, the tick's MuJoCo steps run with the
 * motors' ctrl ramped from u_now to u_next (each step the value at its midpoint) and the
 * disturbance as qfrc_applied, each step's swing-foot touch sensor is read for a touchdown,
 * and the engine's checks (rabbit/mujoco/plant.py's docstring) judge the stance foot. The
 * same operations run in the same order on the same doubles (rabbit/mujoco/state.py), so
 * the two loops give the same samples and steps, bit for bit.
 *
 * The caller builds the model and data (mjModel, mjData of the exported MJCF, started at the
 * walker's state), fills rabbit_mj_config with the model's ids and the engine's thresholds
 * and zeroes rabbit_mj_state, then calls rabbit_mj_run until it returns DONE-like codes:
 *   RABBIT_MJ_STEP      a touchdown was told to the walker (a step closed): read the walker's
 *                       output and call again (or stop: the caller counts the steps);
 *   RABBIT_MJ_FULL      the walker's output or the event buffer has no room: read them,
 *                       reset their counts and call again (nothing was lost);
 *   RABBIT_MJ_FELL      the engine judged a fall: the last event names it;
 *   RABBIT_MJ_WALKER_FELL  the walker fell (rabbit_walk_fall says why), at a control tick
 *                       or at the touchdown;
 *   RABBIT_MJ_ERR_TIMESTEP  the MuJoCo timestep does not divide the control period;
 *   < 0                 an error of the walker (a RABBIT_WALK_ERR_* code).
 * The walker is passed with the entry points of its library (function pointers: the driver
 * is a library of its own, linked to MuJoCo, not to librabbit). C99, no globals: all of a
 * run's state is in rabbit_mj_state.
 */
#ifndef RABBIT_MJ_LOOP_H
#define RABBIT_MJ_LOOP_H

#include <mujoco/mujoco.h>

#include "rabbit_walk.h"

#define RABBIT_MJ_STEP 1
#define RABBIT_MJ_FULL 2
#define RABBIT_MJ_FELL 3
#define RABBIT_MJ_WALKER_FELL 4
#define RABBIT_MJ_ERR_TIMESTEP -100

/* Event kinds (rabbit_mj_event.kind); a, b: the numbers its text quotes. */
enum {
  RABBIT_MJ_EV_SLIP_SPEED = 1,   /* the stance foot slides: a = speed [m/s] */
  RABBIT_MJ_EV_SLIP_CONE = 2,    /* MuJoCo's stance force outside the cone: a = |F_t| / F_n */
  RABBIT_MJ_EV_HIP_LOW = 3,      /* the hip, a knee or the head at the floor: a = z [m] */
  RABBIT_MJ_EV_LIFT = 4,         /* the stance foot above the floor: a = height [m] */
  RABBIT_MJ_EV_NO_LOAD = 5,      /* no stance load: a = for how long [s], b = the limit (0: strict) */
  RABBIT_MJ_EV_SCUFF = 6,        /* a = distance behind the stance foot [m], b = time into the step [s] */
  RABBIT_MJ_EV_NOT_FINITE = 7,   /* the MuJoCo state is not finite (at a tick's checks) */
  RABBIT_MJ_EV_DIVERGED = 8,     /* non-finite state or a bad warning before the controller */
  RABBIT_MJ_EV_DIVERGED_STEP = 9, /* MuJoCo raised a bad warning in a step */
  RABBIT_MJ_EV_SLIDE = 10        /* contact "slip": the stance foot slid a [m] > max_slip */
};

typedef int (*rabbit_mj_control_fn)(rabbit_walk* w, const double* x, double* u_now,
                                    double* u_next, double* tau, rabbit_walk_output* out);
typedef int (*rabbit_mj_touchdown_fn)(rabbit_walk* w, double t_impact, const double* x_pre,
                                      const double* x_post, rabbit_walk_output* out);
typedef void (*rabbit_mj_get_state_fn)(const rabbit_walk* w, double* t, double* x,
                                       double* beta, double* dbeta, double* tau, int* step,
                                       double* t_step_start, int* complete, long* ticks);

typedef struct {
  rabbit_mj_control_fn control;      /* the walker library's rabbit_walk_control */
  rabbit_mj_touchdown_fn touchdown;  /* ... rabbit_walk_touchdown */
  rabbit_mj_get_state_fn get_state;  /* ... rabbit_walk_get_state */
  double tibia, femur, torso;        /* link lengths [m] */
  double friction;                   /* mu of the cone check */
  int contact;                       /* 0 report, 1 strict, 2 slip (fall past max_slip) */
  double max_slip;                   /* [m] contact "slip": the stance foot's allowed slide */
  double slip_speed, strike_window, liftoff_grace, lift_height, cone_tolerance;
  double max_unloaded;                /* [s] report/slip: the longest stance run without load */
  int touch[2];                      /* sensordata address of the touch sensors of feet a, b */
  int geom[2];                       /* geom ids of feet a, b */
  int floor;                         /* geom id of the floor */
  int dofs[4];                       /* dof of each motor's joint */
  double gears[4];                   /* each motor's gear */
  int points[3];                     /* body ids: femur_a (knee a), torso (hip), femur_b */
  int bad[4];                        /* warning indices that mean MuJoCo reset its state */
} rabbit_mj_config;

/* One step's contact statistics (MujocoOutput.contact), all doubles. */
typedef struct {
  double step, max_speed, travel, cone, min_force, strike_steps, slip_ticks;
  double unloaded_ticks, unloaded_max; /* ticks without stance load; the longest run [s] */
} rabbit_mj_stats;

typedef struct {
  double kind, step, t, a, b;
} rabbit_mj_event;

/* Where a run is; zero it before the first call. */
typedef struct {
  int stance;                  /* 0: leg a on the ground, 1: leg b */
  int step;                    /* index of the current step */
  int started;                 /* 1 once t, step and t_step_start are read from the walker */
  int sub;                     /* MuJoCo steps per tick (0: not known yet) */
  double t, dt, h, t_step_start;
  long mj_steps;
  int pending, pending_stance; /* a touchdown not yet told to the walker */
  double t_impact, x_pre[10], v_strike[2];
  int hold_set;
  double foot_hold, load_seen;
  int unloaded;                /* settled ticks in a row without stance load */
  rabbit_mj_stats stats;       /* the current step's */
  double fn, ft;               /* MuJoCo's stance contact at the last tick's checks [N] */
} rabbit_mj_state;

/* Where the run writes: the walker's output, the events and the closed steps' statistics
 * (the caller reads and resets n_events, n_stats after each return). */
typedef struct {
  rabbit_walk_output* out;
  rabbit_mj_event* events;
  long events_cap, n_events;
  rabbit_mj_stats* stats;
  long stats_cap, n_stats;
} rabbit_mj_buffers;

int rabbit_mj_run(const rabbit_mj_config* cfg, const mjModel* m, mjData* d, rabbit_walk* w,
                  rabbit_mj_state* s, rabbit_mj_buffers* io);

/* (q, dq) of the chain's state with leg `stance` (0: a, 1: b) down, as
 * rabbit.mujoco.state.rabbit_state; x: 10 values. */
void rabbit_mj_state_of(const mjModel* m, const double* qpos, const double* qvel, int stance,
                        double* x);

/* The size of the structs, for the caller's check of its layout. */
long rabbit_mj_sizeof(int which);

#endif /* RABBIT_MJ_LOOP_H */
