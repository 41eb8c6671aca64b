/* rabbit_walk_dispatch.c -- the generated functions a walker calls: binding the degree M,
 * one call on the walker's work arrays, call counting (rabbit_walk_calls). */
#include "rabbit_walk_internal.h"

/* ---- the degrees that exist: rabbit.h says which (RABBIT_HAS_M<M>, _FAMILY_M<M>) */

#if !defined(RABBIT_HAS_M3) && !defined(RABBIT_HAS_M5)
#error "the closed-loop core needs rabbit_control_m3_* or rabbit_control_m5_* (rabbit.h)"
#endif

#define WALK_BIND(m, M, FAMILY, FAMILY_BETA)                              \
  do {                                                                    \
    (m)->fn[RABBIT_WALK_FN_STEP] = rabbit_control_m##M##_step;             \
    (m)->fn[RABBIT_WALK_FN_STEP1] = rabbit_control_m##M##_step1;           \
    (m)->fn[RABBIT_WALK_FN_DU] = rabbit_control_m##M##_du;                 \
    (m)->fn[RABBIT_WALK_FN_U_IO] = rabbit_control_m##M##_u_io;             \
    (m)->fn[RABBIT_WALK_FN_MONITOR] = rabbit_control_m##M##_monitor;       \
    (m)->fn[RABBIT_WALK_FN_HZD] = rabbit_gait_m##M##_hzd;                  \
    (m)->fn[RABBIT_WALK_FN_SPEED] = rabbit_gait_m##M##_speed;              \
    (m)->fn[RABBIT_WALK_FN_MARGINS] = rabbit_gait_m##M##_margins;          \
    (m)->fn[RABBIT_WALK_FN_SPEED_CHAR] = rabbit_gait_m##M##_speed_char;    \
    (m)->fn[RABBIT_WALK_FN_CHARACTERIZE] = rabbit_gait_m##M##_characterize; \
    (m)->fn[RABBIT_WALK_FN_FAMILY] = FAMILY;                               \
    (m)->fn[RABBIT_WALK_FN_FAMILY_BETA] = FAMILY_BETA;                     \
  } while (0)

/* Compile-time check that degree M has the ports the core reads (RABBIT_WI_CTL/GAIT name
 * those of RABBIT_M_MAX). A negative array size stops the build. */
#define WALK_SAME_PORT(M, MOD, P) \
  typedef char walk_port_##MOD##_##M##_##P[RABBIT_##MOD##_M##M##_##P == RABBIT_WI_##MOD(P) ? 1 : -1]
#define RABBIT_WI_CONTROL RABBIT_WI_CTL
#define WALK_SAME_PORTS(M)                                                                \
  WALK_SAME_PORT(M, CONTROL, STEP_RES_X_NEXT);                                          \
  WALK_SAME_PORT(M, CONTROL, STEP_RES_BETA_NEXT);                                       \
  WALK_SAME_PORT(M, CONTROL, STEP_RES_FOOT_P);                                          \
  WALK_SAME_PORT(M, CONTROL, STEP1_RES_FOOT_P);                                         \
  WALK_SAME_PORT(M, CONTROL, STEP_ARG_N);                                               \
  WALK_SAME_PORT(M, CONTROL, STEP_ARG_U_HOLD);                                          \
  WALK_SAME_PORT(M, CONTROL, STEP1_ARG_U_HOLD);                                         \
  WALK_SAME_PORT(M, CONTROL, MONITOR_RES_FOOT_P);                                       \
  WALK_SAME_PORT(M, CONTROL, MONITOR_RES_V_L);                                          \
  WALK_SAME_PORT(M, CONTROL, DU_ARG_OPTS);                                              \
  WALK_SAME_PORT(M, CONTROL, U_IO_ARG_GAINS);                                           \
  WALK_SAME_PORT(M, CONTROL, U_IO_RES_LGLFY);                                           \
  WALK_SAME_PORT(M, GAIT, HZD_RES_STEP_TIME);                                           \
  WALK_SAME_PORT(M, GAIT, HZD_RES_DELTA2);                                              \
  WALK_SAME_PORT(M, GAIT, HZD_RES_ZETA_MINUS);                                          \
  WALK_SAME_PORT(M, GAIT, SPEED_RES_JAC);                                               \
  WALK_SAME_PORT(M, GAIT, MARGINS_RES_VIOLATIONS);                                      \
  WALK_SAME_PORT(M, GAIT, SPEED_CHAR_RES_BETA);                                         \
  WALK_SAME_PORT(M, GAIT, CHARACTERIZE_RES_BETA)

#ifdef RABBIT_HAS_M3
WALK_SAME_PORTS(3);
#endif
#ifdef RABBIT_HAS_M5
WALK_SAME_PORTS(5);
#endif

static void bind_plant(rabbit_walk_model* m) {
  m->fn[RABBIT_WALK_FN_IMPACT_MAP] = rabbit_impact_map;
  m->fn[RABBIT_WALK_FN_FORWARD_DYNAMICS] = rabbit_forward_dynamics;
  m->fn[RABBIT_WALK_FN_STANCE_FORCE] = rabbit_stance_force;
  m->fn[RABBIT_WALK_FN_SWING_FOOT] = rabbit_swing_foot;
  m->fn[RABBIT_WALK_FN_KINEMATICS] = rabbit_kinematics;
  m->fn[RABBIT_WALK_FN_MASS_MATRIX] = rabbit_mass_matrix;
  m->fn[RABBIT_WALK_FN_REACTION_AFFINE] = rabbit_stance_reaction_affine; /* the controller's */
  m->fn[RABBIT_WALK_FN_MOMENTUM_RATE] = rabbit_momentum_rate_free;
  m->fn[RABBIT_WALK_FN_SLIDING_DYNAMICS] = rabbit_sliding_dynamics;
  m->fn[RABBIT_WALK_FN_SLIDING_IMPACT] = rabbit_sliding_impact_map;
  m->fn[RABBIT_WALK_FN_FLIGHT_DYNAMICS] = rabbit_flight_dynamics;
  m->fn[RABBIT_WALK_FN_FOOT_INERTIA] = rabbit_foot_inverse_inertia;
}

int rabbit_wi_bind(rabbit_walk_model* m, int M) {
  bind_plant(m);
  switch (M) {
#ifdef RABBIT_HAS_M3
    case 3:
#ifdef RABBIT_HAS_FAMILY_M3
      WALK_BIND(m, 3, rabbit_gait_m3_family, rabbit_gait_m3_family_beta);
#else
      WALK_BIND(m, 3, NULL, NULL);
#endif
      return 0;
#endif
#ifdef RABBIT_HAS_M5
    case 5:
#ifdef RABBIT_HAS_FAMILY_M5
      WALK_BIND(m, 5, rabbit_gait_m5_family, rabbit_gait_m5_family_beta);
#else
      WALK_BIND(m, 5, NULL, NULL);
#endif
      return 0;
#endif
    default:
      return RABBIT_WALK_ERR_DEGREE;
  }
}

/* ---- calls */

/* The counter (rabbit_walk_call_name) of each slot: O(1) per call. */
static const int counter_of[RABBIT_WALK_N_FN] = {
    0,  /* STEP */
    0,  /* STEP1 */
    0,  /* DU: the plant's RK4 stage of the step */
    1,  /* U_IO */
    2,  /* MONITOR */
    3,  /* HZD */
    4,  /* SPEED */
    5,  /* MARGINS */
    6,  /* SPEED_CHAR */
    7,  /* CHARACTERIZE */
    8,  /* FAMILY */
    9,  /* FAMILY_BETA */
    10, /* IMPACT_MAP */
    11, /* FORWARD_DYNAMICS */
    11, /* STANCE_FORCE */
    11, /* SWING_FOOT */
    11, /* KINEMATICS */
    11, /* MASS_MATRIX */
    12, /* REACTION_AFFINE */
    12, /* MOMENTUM_RATE */
    11, /* SLIDING_DYNAMICS */
    10, /* SLIDING_IMPACT */
    11, /* FLIGHT_DYNAMICS */
    10, /* FOOT_INERTIA: the landing impact */
};

/* Arrays, not pointers: the table stays read-only data (no relocations). */
static const char call_names[RABBIT_WALK_N_CALLS][16] = {
    "step",  "u_io",         "monitor", "hzd",         "speed",      "margins",
    "speed_char", "characterize", "family", "family_beta", "impact_map", "model",      "low_level",
};

int rabbit_wi_call(rabbit_walk* w, int fn) {
  rabbit_walk_work* k = &w->work;
  w->data.calls[counter_of[fn]] += 1;
  return w->model.fn[fn](k->arg, k->res, k->iw, k->w, 0) == 0 ? 0 : RABBIT_WALK_ERR_CALL;
}

void rabbit_wi_clear_res(rabbit_walk* w, int n) {
  int i;
  for (i = 0; i < n; ++i) w->work.res[i] = NULL;
}

const char* rabbit_walk_call_name(int i) {
  return i >= 0 && i < RABBIT_WALK_N_CALLS ? call_names[i] : NULL;
}

int rabbit_walk_calls(const rabbit_walk* w, long long* counts) {
  memcpy(counts, w->data.calls, sizeof w->data.calls);
  return RABBIT_WALK_N_CALLS;
}
