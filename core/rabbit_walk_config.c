/* rabbit_walk_config.c -- configuration: the defaults, the validation, the names of codes,
 * and the field tables that make the API's structs self-describing. */
#include <stddef.h>

#include "rabbit_walk_internal.h"

/* ---- defaults and validation */

void rabbit_walk_default_config(rabbit_walk_config* cfg) {
  static const double paper_gains[RABBIT_N_GAINS] = RABBIT_PAPER_GAINS;
  int i;
  memset(cfg, 0, sizeof *cfg);
  cfg->M = 5;
  cfg->dt = 1e-3;
  cfg->substeps = 1;
  cfg->eps = RABBIT_DEFAULT_EPS;
  memcpy(cfg->gains, paper_gains, sizeof paper_gains);
  cfg->reinit_u = 1;
  cfg->event_tol = 1e-9;
  cfg->torque_limit = 150.0;
  cfg->hip_min = 0.45;
  cfg->theta_dot_min = 0.0;
  cfg->normal_force_min = 0.0;
  cfg->max_step_time = 2.0;
  cfg->scuff_depth = 0.01;
  cfg->friction = 0.7;
  cfg->contact_strict = 1;
  cfg->record = 1;
  cfg->knob_map = RABBIT_WALK_KNOBS_FAMILY;
  cfg->active[0] = 1;
  cfg->knob_scales[0] = 1.0;
  cfg->knob_scales[1] = 0.3;
  cfg->knob_scales[2] = 0.05;
  cfg->torso_bounds[0] = 1.1;
  cfg->torso_bounds[1] = 2.2;
  cfg->step_bounds[0] = 0.3;
  cfg->step_bounds[1] = 0.9;
  cfg->limits[0] = 0.7;
  cfg->limits[1] = 20.0;
  cfg->limits[2] = 0.01;
  cfg->limits[3] = 150.0;
  cfg->failure_bits = RABBIT_MARGIN_FAILURE_BITS;
  cfg->valid_knob = 0;
  cfg->valid_range[0] = 1.0;
  cfg->valid_range[1] = 0.0;
  cfg->high_level = RABBIT_WALK_HL_INTERNAL;
  cfg->update_period = 0.01;
  cfg->alpha1 = cfg->alpha2 = 0.3;
  cfg->saturation_bisections = 6;
  cfg->saturation_tol = 1e-4;
  cfg->demand_filter = 0.2;
  cfg->knob_filter = 0.02;
  cfg->speed_tube = 0.3;
  cfg->impact_window = 0.75;
  cfg->max_rate = 0.5;
  cfg->reference_tau = 0.1;
  cfg->lead = 1.5;
  cfg->shaping_delay = 4.0;
  cfg->integral_band = 0.02;
  cfg->feedback = 0;
  cfg->feedback_gain = 0.5;
  cfg->feedback_steady = 0.01;
  cfg->feedback_lag = 0.5;
  cfg->speed_min = 0.0;
  cfg->speed_max = INFINITY;
  cfg->reach_tol = 1e-4;
  cfg->critic_enabled = 1;
  cfg->E_max = 0.05;
  cfg->rate_band = 0.05;
  cfg->error_floor = 0.005;
  cfg->filter_time = 0.01;
  cfg->delta_l = 0.5;
  cfg->delta_m = 2.0;
  cfg->decrease = 2.0;
  cfg->increase = 0.5;
  cfg->alpha_min = 0.05;
  cfg->demand_kind = RABBIT_WALK_DEMAND_STEPS;
  cfg->demand_initial = 1.0;
  cfg->demand_period = 30.0;
  for (i = 0; i < RABBIT_NU; ++i) cfg->dist_joints[i] = 1.0;
  cfg->dist_share = 0.2;
}

#define FAIL(what) return rabbit_wi_config_error(w, what)

int rabbit_wi_check_config(rabbit_walk* w) {
  const rabbit_walk_config* g = &w->model.cfg;
  int i;
  if (!(g->dt > 0.0 && isfinite(g->dt))) FAIL("dt must be > 0");
  if (!(g->substeps >= 1 && g->substeps <= RABBIT_N_SUBSTEPS_MAX &&
        g->substeps == floor(g->substeps)))
    FAIL("substeps must be an integer in 1..RABBIT_N_SUBSTEPS_MAX");
  if (!(g->event_tol > 0.0)) FAIL("event_tol must be > 0");
  if (g->knob_map != RABBIT_WALK_KNOBS_GAIT && g->knob_map != RABBIT_WALK_KNOBS_FAMILY)
    FAIL("knob_map must be 0 (gait) or 1 (family)");
  if (g->knob_map == RABBIT_WALK_KNOBS_FAMILY) {
    const int S = (int)g->family_n_segments, n = (int)g->family_n_chart;
    if (!w->model.fn[RABBIT_WALK_FN_FAMILY]) FAIL("no generated family functions for this M");
    if (S < 1 || S > RABBIT_WALK_SEGMENTS_MAX || S != g->family_n_segments)
      FAIL("family_n_segments must be in 1..RABBIT_WALK_SEGMENTS_MAX");
    if (n != 4 * (w->model.M - 1)) FAIL("family_n_chart must be 4 (M - 1)");
    for (i = 0; i < S; ++i)
      if (!(g->family_breaks[i] < g->family_breaks[i + 1]))
        FAIL("family_breaks must increase strictly");
  }
  if (g->high_level != RABBIT_WALK_HL_INTERNAL && g->high_level != RABBIT_WALK_HL_EXTERNAL)
    FAIL("high_level must be 0 (internal) or 1 (external)");
  if (!(g->update_period > 0.0)) FAIL("update_period must be > 0");
  if (g->demand_n_changes < 0 || g->demand_n_changes > RABBIT_WALK_CHANGES_MAX)
    FAIL("demand_n_changes must be in 0..RABBIT_WALK_CHANGES_MAX");
  if (g->demand_kind == RABBIT_WALK_DEMAND_SINE && !(g->demand_period > 0.0))
    FAIL("demand_period must be > 0");
  if (g->high_level == RABBIT_WALK_HL_INTERNAL && !(g->speed_min <= g->speed_max))
    FAIL("speed_min must be <= speed_max");
  return 0;
}

#undef FAIL

/* ---- names */

const char* rabbit_walk_strerror(int code) {
  switch (code) {
    case RABBIT_WALK_DONE: return "done";
    case RABBIT_WALK_FULL: return "an output buffer is full";
    case RABBIT_WALK_STEP: return "a step ended";
    case RABBIT_WALK_UPDATE: return "the external high level is due";
    case RABBIT_WALK_FELL: return "the robot fell";
    case RABBIT_WALK_ERR_CALL: return "a generated function returned an error";
    case RABBIT_WALK_ERR_DEGREE: return "no generated functions for this Bezier degree";
    case RABBIT_WALK_ERR_CONFIG: return "a configuration value is out of range";
    case RABBIT_WALK_ERR_GAIT: return "the start gait has no periodic orbit";
    default: return "unknown code";
  }
}

const char* rabbit_walk_fall_name(int cause) {
  switch (cause) {
    case RABBIT_WALK_FALL_NONE: return "none";
    case RABBIT_WALK_FALL_HIP_LOW: return "hip_low";
    case RABBIT_WALK_FALL_THETA_DOT: return "theta_dot_reversed";
    case RABBIT_WALK_FALL_NORMAL_FORCE: return "normal_force";
    case RABBIT_WALK_FALL_NO_IMPACT: return "no_impact";
    case RABBIT_WALK_FALL_SCUFF: return "scuff";
    case RABBIT_WALK_FALL_DIVERGED: return "diverged";
    case RABBIT_WALK_FALL_SLIP: return "slip";
    default: return "unknown";
  }
}

/* ---- field tables */

typedef struct {
  char name[32]; /* an array, not a pointer: the tables stay read-only data */
  size_t offset, size;
} walk_field;

#define WF(T, f) {#f, offsetof(T, f), sizeof(((T*)0)->f)}

static const walk_field config_fields[] = {
    WF(rabbit_walk_config, M), WF(rabbit_walk_config, dt),
    WF(rabbit_walk_config, substeps), WF(rabbit_walk_config, eps),
    WF(rabbit_walk_config, gains), WF(rabbit_walk_config, reinit_u),
    WF(rabbit_walk_config, event_tol), WF(rabbit_walk_config, torque_limit),
    WF(rabbit_walk_config, hip_min), WF(rabbit_walk_config, theta_dot_min),
    WF(rabbit_walk_config, normal_force_min), WF(rabbit_walk_config, max_step_time),
    WF(rabbit_walk_config, scuff_depth), WF(rabbit_walk_config, friction),
    WF(rabbit_walk_config, contact_strict), WF(rabbit_walk_config, record),
    WF(rabbit_walk_config, knob_map), WF(rabbit_walk_config, active),
    WF(rabbit_walk_config, k0), WF(rabbit_walk_config, knob_scales),
    WF(rabbit_walk_config, torso_bounds), WF(rabbit_walk_config, step_bounds),
    WF(rabbit_walk_config, limits), WF(rabbit_walk_config, failure_bits),
    WF(rabbit_walk_config, valid_knob), WF(rabbit_walk_config, valid_range),
    WF(rabbit_walk_config, beta_nom), WF(rabbit_walk_config, family_n_chart),
    WF(rabbit_walk_config, family_n_segments), WF(rabbit_walk_config, family_knees),
    WF(rabbit_walk_config, family_breaks), WF(rabbit_walk_config, family_coeffs),
    WF(rabbit_walk_config, high_level), WF(rabbit_walk_config, update_period),
    WF(rabbit_walk_config, alpha1), WF(rabbit_walk_config, alpha2),
    WF(rabbit_walk_config, saturation_bisections), WF(rabbit_walk_config, saturation_tol),
    WF(rabbit_walk_config, demand_filter), WF(rabbit_walk_config, knob_filter),
    WF(rabbit_walk_config, speed_tube), WF(rabbit_walk_config, impact_window),
    WF(rabbit_walk_config, max_rate), WF(rabbit_walk_config, reference_tau),
    WF(rabbit_walk_config, lead), WF(rabbit_walk_config, shaping_delay),
    WF(rabbit_walk_config, integral_band), WF(rabbit_walk_config, feedback),
    WF(rabbit_walk_config, feedback_gain), WF(rabbit_walk_config, feedback_steady),
    WF(rabbit_walk_config, feedback_lag),
    WF(rabbit_walk_config, speed_min),
    WF(rabbit_walk_config, speed_max), WF(rabbit_walk_config, reach_tol),
    WF(rabbit_walk_config, critic_enabled), WF(rabbit_walk_config, E_max),
    WF(rabbit_walk_config, rate_band), WF(rabbit_walk_config, error_floor),
    WF(rabbit_walk_config, filter_time), WF(rabbit_walk_config, delta_l),
    WF(rabbit_walk_config, delta_m), WF(rabbit_walk_config, decrease),
    WF(rabbit_walk_config, increase), WF(rabbit_walk_config, alpha_min),
    WF(rabbit_walk_config, demand_kind), WF(rabbit_walk_config, demand_initial),
    WF(rabbit_walk_config, demand_n_changes), WF(rabbit_walk_config, demand_changes),
    WF(rabbit_walk_config, demand_mean), WF(rabbit_walk_config, demand_amplitude),
    WF(rabbit_walk_config, demand_period), WF(rabbit_walk_config, dist_amplitude),
    WF(rabbit_walk_config, dist_joints), WF(rabbit_walk_config, dist_share),
    WF(rabbit_walk_config, dist_phase),
    WF(rabbit_walk_config, dist_first_step), WF(rabbit_walk_config, dist_n_steps),
};

static const walk_field sample_fields[] = {
    WF(rabbit_walk_sample, t), WF(rabbit_walk_sample, x),
    WF(rabbit_walk_sample, step), WF(rabbit_walk_sample, t_step_start),
    WF(rabbit_walk_sample, impact), WF(rabbit_walk_sample, y),
    WF(rabbit_walk_sample, dy), WF(rabbit_walk_sample, S_L),
    WF(rabbit_walk_sample, V_L), WF(rabbit_walk_sample, foot_p),
    WF(rabbit_walk_sample, foot_v), WF(rabbit_walk_sample, grf),
    WF(rabbit_walk_sample, hip), WF(rabbit_walk_sample, knobs),
    WF(rabbit_walk_sample, pace), WF(rabbit_walk_sample, torso),
    WF(rabbit_walk_sample, step_length), WF(rabbit_walk_sample, psi),
    WF(rabbit_walk_sample, alpha), WF(rabbit_walk_sample, v_reference),
    WF(rabbit_walk_sample, bias), WF(rabbit_walk_sample, integral),
    WF(rabbit_walk_sample, v_desired),
    WF(rabbit_walk_sample, tau), WF(rabbit_walk_sample, y_norm),
};

static const walk_field step_fields[] = {
    WF(rabbit_walk_step, index), WF(rabbit_walk_step, t_start),
    WF(rabbit_walk_step, t_impact), WF(rabbit_walk_step, step_length),
    WF(rabbit_walk_step, step_time), WF(rabbit_walk_step, average_speed),
    WF(rabbit_walk_step, peak_abs_u), WF(rabbit_walk_step, peak_abs_torque),
    WF(rabbit_walk_step, min_normal_force), WF(rabbit_walk_step, max_friction_ratio),
    WF(rabbit_walk_step, min_foot_y), WF(rabbit_walk_step, impulse),
    WF(rabbit_walk_step, impulse_friction_ratio), WF(rabbit_walk_step, liftoff_vy),
    WF(rabbit_walk_step, complete), WF(rabbit_walk_step, slip_ticks),
    WF(rabbit_walk_step, impact_slip), WF(rabbit_walk_step, v_desired),
    WF(rabbit_walk_step, v_recommended), WF(rabbit_walk_step, pace),
    WF(rabbit_walk_step, torso), WF(rabbit_walk_step, step_length_c),
    WF(rabbit_walk_step, psi), WF(rabbit_walk_step, alpha1),
    WF(rabbit_walk_step, alpha2), WF(rabbit_walk_step, saturated),
    WF(rabbit_walk_step, out_of_range), WF(rabbit_walk_step, disturbed),
};

#define N_OF(a) ((int)(sizeof(a) / sizeof((a)[0])))

int rabbit_walk_fields(int which, int i, const char** name, long* offset, long* length) {
  const walk_field* table;
  int n;
  switch (which) {
    case 0: table = config_fields; n = N_OF(config_fields); break;
    case 1: table = sample_fields; n = N_OF(sample_fields); break;
    case 2: table = step_fields; n = N_OF(step_fields); break;
    default: return -1;
  }
  if (i < 0 || i >= n) return i == -1 ? n : -1;
  *name = table[i].name;
  *offset = (long)(table[i].offset / sizeof(double));
  *length = (long)(table[i].size / sizeof(double));
  return n;
}

long rabbit_walk_struct_doubles(int which) {
  switch (which) {
    case 0: return (long)(sizeof(rabbit_walk_config) / sizeof(double));
    case 1: return (long)(sizeof(rabbit_walk_sample) / sizeof(double));
    case 2: return (long)(sizeof(rabbit_walk_step) / sizeof(double));
    default: return -1;
  }
}

size_t rabbit_walk_sizeof(void) { return sizeof(rabbit_walk); }
