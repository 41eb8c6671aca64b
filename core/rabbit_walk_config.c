/* rabbit_walk_config.c -- configuration: the defaults, the validation, the names of codes,
 * and the field tables that make the API's structs self-describing. */
#include <stddef.h>

#include "rabbit_walk_internal.h"
#include "rabbit_walk_scenario.h"

/* ---- defaults and validation */

/* The low level, the plant's limits and the knob domain. */
static void default_low_level(rabbit_walk_config* cfg) {
  static const double paper_gains[RABBIT_N_GAINS] = RABBIT_PAPER_GAINS;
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
  cfg->contact = RABBIT_WALK_CONTACT_SLIP;
  cfg->max_slip = 0.02;
  cfg->max_flight = 0.028; /* 2 sqrt(2 max_lift / g): a ballistic hop max_lift high */
  cfg->max_lift = 1e-3;
  cfg->torque_filter = 1;
  cfg->filter_normal_min = 20.0;
  cfg->friction_margin = 0.9;
  cfg->observer_gain = 1000.0; /* 1 / dt: the one-tick observer (docs/control.md) */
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
}

/* The high level (eq. 28-30) and the critic (eq. 31-32). */
static void default_high_level(rabbit_walk_config* cfg) {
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
  cfg->feedback = RABBIT_WALK_FEEDBACK_MODEL;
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
}

void rabbit_walk_default_config(rabbit_walk_config* cfg) {
  memset(cfg, 0, sizeof *cfg);
  default_low_level(cfg);
  default_high_level(cfg);
}

#define FAIL(what) return rabbit_wi_config_error(w, what)

/* The family's spline (knob_map = family). */
static int check_family(rabbit_walk* w) {
  const rabbit_walk_config* g = &w->model.cfg;
  const int S = g->family_n_segments;
  int i;
  if (!w->model.fn[RABBIT_WALK_FN_FAMILY]) FAIL("no generated family functions for this M");
  if (S < 1 || S > RABBIT_WALK_SEGMENTS_MAX)
    FAIL("family_n_segments must be in 1..RABBIT_WALK_SEGMENTS_MAX");
  if (g->family_n_chart != 4 * (w->model.M - 1)) FAIL("family_n_chart must be 4 (M - 1)");
  for (i = 0; i < S; ++i)
    if (!(g->family_breaks[i] < g->family_breaks[i + 1]))
      FAIL("family_breaks must increase strictly");
  return 0;
}

int rabbit_wi_check_config(rabbit_walk* w) {
  const rabbit_walk_config* g = &w->model.cfg;
  if (!(g->dt >= 1e-6 && g->dt <= 0.1)) FAIL("dt must be in [1e-6, 0.1] s");
  if (!(g->substeps >= 1 && g->substeps <= RABBIT_N_SUBSTEPS_MAX))
    FAIL("substeps must be an integer in 1..RABBIT_N_SUBSTEPS_MAX");
  if (!(g->event_tol > 0.0)) FAIL("event_tol must be > 0");
  if (g->knob_map != RABBIT_WALK_KNOBS_GAIT && g->knob_map != RABBIT_WALK_KNOBS_FAMILY)
    FAIL("knob_map must be 0 (gait) or 1 (family)");
  if (g->knob_map == RABBIT_WALK_KNOBS_FAMILY && check_family(w) != 0)
    return RABBIT_WALK_ERR_CONFIG;
  if (g->high_level != RABBIT_WALK_HL_INTERNAL && g->high_level != RABBIT_WALK_HL_EXTERNAL)
    FAIL("high_level must be 0 (internal) or 1 (external)");
  if (g->feedback != RABBIT_WALK_FEEDBACK_MODEL && g->feedback != RABBIT_WALK_FEEDBACK_MEASURED)
    FAIL("feedback must be 0 (model) or 1 (measured)");
  if (!(g->update_period > 0.0)) FAIL("update_period must be > 0");
  if (g->torque_filter != 0 && g->torque_filter != 1) FAIL("torque_filter must be 0 or 1");
  if (!(g->filter_normal_min >= 0.0 && isfinite(g->filter_normal_min)))
    FAIL("filter_normal_min must be >= 0");
  if (!(g->friction_margin > 0.0 && g->friction_margin <= 1.0))
    FAIL("friction_margin must be in (0, 1]");
  if (!(g->observer_gain >= 0.0 && g->observer_gain * g->dt <= 1.0))
    FAIL("observer_gain must be >= 0 with observer_gain * dt <= 1");
  if (g->contact < RABBIT_WALK_CONTACT_REPORT || g->contact > RABBIT_WALK_CONTACT_SLIP)
    FAIL("contact must be 0 (report), 1 (strict) or 2 (slip)");
  if (!(g->max_slip > 0.0 && isfinite(g->max_slip))) FAIL("max_slip must be > 0");
  if (!(g->max_flight >= 0.0 && isfinite(g->max_flight))) FAIL("max_flight must be >= 0");
  if (!(g->max_lift >= 0.0 && isfinite(g->max_lift))) FAIL("max_lift must be >= 0");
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
    case RABBIT_WALK_TICK: return "a tick ended";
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
  int type;      /* rabbit_walk_type */
} walk_field;

#define F_(T, f, type) {#f, offsetof(T, f), sizeof(((T*)0)->f), type}
#define D_(T, f) F_(T, f, RABBIT_WALK_DOUBLE)
#define I_(T, f) F_(T, f, RABBIT_WALK_INT)
#define CD(f) D_(rabbit_walk_config, f)
#define CI(f) I_(rabbit_walk_config, f)

static const walk_field config_fields[] = {
    CI(M), CD(dt), CI(substeps), CD(eps), CD(gains), CI(reinit_u), CD(event_tol),
    CD(torque_limit), CD(hip_min), CD(theta_dot_min), CD(normal_force_min),
    CD(max_step_time), CD(scuff_depth), CD(friction), CI(contact), CD(max_slip),
    CD(max_flight), CD(max_lift), CI(torque_filter),
    CD(filter_normal_min), CD(friction_margin), CD(observer_gain), CI(record),
    CI(knob_map), CI(active), CD(k0), CD(knob_scales), CD(torso_bounds), CD(step_bounds),
    CD(limits), CI(failure_bits), CI(valid_knob), CD(valid_range), CD(beta_nom),
    CI(family_n_chart), CI(family_n_segments), CD(family_knees), CD(family_breaks),
    CD(family_coeffs), CI(high_level), CD(update_period), CD(alpha1), CD(alpha2),
    CI(saturation_bisections), CD(saturation_tol), CD(demand_filter), CD(knob_filter),
    CD(speed_tube), CD(impact_window), CD(max_rate), CD(reference_tau), CD(lead),
    CD(shaping_delay), CD(integral_band), CI(feedback), CD(feedback_gain),
    CD(feedback_steady), CD(feedback_lag), CD(speed_min), CD(speed_max), CD(reach_tol),
    CI(critic_enabled), CD(E_max), CD(rate_band), CD(error_floor), CD(filter_time),
    CD(delta_l), CD(delta_m), CD(decrease), CD(increase), CD(alpha_min),
};

#define SD(f) D_(rabbit_walk_sample, f)
static const walk_field sample_fields[] = {
    SD(t), SD(x), SD(step), SD(t_step_start), SD(impact), SD(y), SD(dy), SD(S_L), SD(V_L),
    SD(foot_p), SD(foot_v), SD(grf), SD(hip), SD(knobs), SD(pace), SD(torso),
    SD(step_length), SD(psi), SD(alpha), SD(v_reference), SD(bias), SD(integral),
    SD(v_desired), SD(tau), SD(y_norm), SD(dhat), SD(stance_foot),
};

#define RD(f) D_(rabbit_walk_step, f)
static const walk_field step_fields[] = {
    RD(index), RD(t_start), RD(t_impact), RD(step_length), RD(step_time),
    RD(average_speed), RD(peak_abs_u), RD(peak_abs_u_cmd), RD(min_normal_force),
    RD(max_friction_ratio), RD(min_foot_y), RD(impulse), RD(impulse_friction_ratio),
    RD(liftoff_vy), RD(complete), RD(slip_ticks), RD(impact_slip), RD(filter_ticks),
    RD(slide), RD(slide_net), RD(jam_ticks), RD(flights), RD(flight_time), RD(max_lift),
    RD(v_desired),
    RD(v_recommended), RD(pace), RD(torso), RD(step_length_c), RD(psi), RD(alpha1),
    RD(alpha2), RD(saturated), RD(out_of_range), RD(disturbed),
};

#define ND(f) D_(rabbit_walk_scenario, f)
#define NI(f) I_(rabbit_walk_scenario, f)
static const walk_field scenario_fields[] = {
    NI(demand_kind), ND(demand_initial), NI(demand_n_changes), ND(demand_changes),
    ND(demand_mean), ND(demand_amplitude), ND(demand_period), ND(dist_amplitude),
    ND(dist_joints), ND(dist_share), ND(dist_phase), NI(dist_first_step), NI(dist_n_steps),
};

#define N_OF(a) ((int)(sizeof(a) / sizeof((a)[0])))

static const walk_field* table_of(int which, int* n) {
  switch (which) {
    case RABBIT_WALK_TABLE_CONFIG: *n = N_OF(config_fields); return config_fields;
    case RABBIT_WALK_TABLE_SAMPLE: *n = N_OF(sample_fields); return sample_fields;
    case RABBIT_WALK_TABLE_STEP: *n = N_OF(step_fields); return step_fields;
    case RABBIT_WALK_TABLE_SCENARIO: *n = N_OF(scenario_fields); return scenario_fields;
    default: return NULL;
  }
}

int rabbit_walk_fields(int which, int i, const char** name, long* offset, long* length,
                       int* type) {
  int n = 0;
  const walk_field* table = table_of(which, &n);
  if (!table) return -1;
  if (i < 0 || i >= n) return i == -1 ? n : -1;
  *name = table[i].name;
  *offset = (long)table[i].offset;
  *length = (long)(table[i].size / (table[i].type == RABBIT_WALK_INT ? sizeof(int)
                                                                     : sizeof(double)));
  *type = table[i].type;
  return n;
}

long rabbit_walk_struct_size(int which) {
  switch (which) {
    case RABBIT_WALK_TABLE_CONFIG: return (long)sizeof(rabbit_walk_config);
    case RABBIT_WALK_TABLE_SAMPLE: return (long)sizeof(rabbit_walk_sample);
    case RABBIT_WALK_TABLE_STEP: return (long)sizeof(rabbit_walk_step);
    case RABBIT_WALK_TABLE_SCENARIO: return (long)sizeof(rabbit_walk_scenario);
    default: return -1;
  }
}

size_t rabbit_walk_sizeof(void) { return sizeof(rabbit_walk); }
