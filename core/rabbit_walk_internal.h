/* rabbit_walk_internal.h -- what the units of the closed-loop core share (not API).
 *
 * The core is split by concern, as MuJoCo splits its engine into engine_*.c:
 *
 *   rabbit_walk_dispatch.c   the generated functions of degree M: binding, calls, counting
 *   rabbit_walk_plant.c      the plant: RK4 on another model, one tick's integration, the
 *                            monitor, impact location (Brent) and the impact map
 *   rabbit_walk_checks.c     contact and fall checks, the step statistics
 *   rabbit_walk_knobs.c      low-level glue: knob maps, validity, u_io, the HZD fixed point
 *   rabbit_walk_reference.c  reference shaping: filters, lead, tube, rate limit, window
 *   rabbit_walk_law.c        eq. 28-30, the critic (eq. 31-32), the high level per tick and
 *                            at a step's close
 *   rabbit_walk_loop.c       the loop: rabbit_walk_run, _control, _touchdown, the step
 *                            record, samples
 *   rabbit_walk_start.c      start and state: init, the orbit start, set_state, getters
 *   rabbit_walk_robust.c     the low level's robustness: the disturbance observer and the
 *                            contact-constrained torques (rabbit_torque_filter.h)
 *   rabbit_walk_slip.c       the stance contact: the stick-slip judge, the sliding plant,
 *                            one tick's integration segment in the contact's mode
 *   rabbit_walk_flight.c     the stance foot in the air: the free robot, its monitor,
 *                            the lift-off test and the landing impact
 *   rabbit_walk_config.c     configuration: defaults, validation, field tables, names
 *   rabbit_walk_scenario.c   the scenario driver (public API only): demand schedule and
 *                            disturbance pulses through the live inputs
 *
 * rabbit_walk.h is the API and rabbit_walk_data.h the walker's layout (model, data, work).
 * Functions shared between units carry the prefix rabbit_wi_ ("walk internal"): exported
 * from the library (C99 has no other linkage between files) but not part of the API.
 * rabbit_walk_model is only read here, except by rabbit_walk_init and _set_plant. */
#ifndef RABBIT_WALK_INTERNAL_H
#define RABBIT_WALK_INTERNAL_H

#include <float.h>
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "rabbit_walk.h"

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

/* Port indices of the degree-generic functions, by name: RABBIT_WI_CTL(STEP_RES_FOOT_P) is
 * RABBIT_CONTROL_M<M_MAX>_STEP_RES_FOOT_P (emitted by codegen). Every generated degree has
 * the same ports (rabbit_walk_dispatch.c checks it at compile time). */
#define RABBIT_WI_CAT_(a, b, c) a##b##c
#define RABBIT_WI_CAT(a, b, c) RABBIT_WI_CAT_(a, b, c)
#define RABBIT_WI_CTL(P) RABBIT_WI_CAT(RABBIT_CONTROL_M, RABBIT_M_MAX, _##P)
#define RABBIT_WI_GAIT(P) RABBIT_WI_CAT(RABBIT_GAIT_M, RABBIT_M_MAX, _##P)

/* ---- rabbit_walk_dispatch.c */
/* Bind the generated functions of degree M (and the model's own plant): 0, or
 * RABBIT_WALK_ERR_DEGREE when none were generated for M. */
int rabbit_wi_bind(rabbit_walk_model* m, int M);
/* Call the function in slot fn on the work arrays (counted); 0 or RABBIT_WALK_ERR_CALL. */
int rabbit_wi_call(rabbit_walk* w, int fn);
/* Null res[0 .. n - 1]: the outputs not asked for. */
void rabbit_wi_clear_res(rabbit_walk* w, int n);

/* ---- rabbit_walk_plant.c */
/* The torque the plant applies for the controller's u: u clipped to +-torque_limit. */
void rabbit_wi_applied_torque(const rabbit_walk_model* m, const double* u, double* applied);
/* The same with the tick's held correction (rabbit_wi_low_level_torque): clip(clip(u) +
 * u_hold), so the applied torque never passes the limit. The generated step takes the
 * correction as its u_hold input (the same torque); the monitor's reaction comes from it. */
void rabbit_wi_plant_torque(const rabbit_walk* w, const double* u, double* applied);
/* Integrate over h from x with (beta, dbeta, tau): x_next, beta_next and the monitor at
 * x_next (beta_next, m may be NULL). */
int rabbit_wi_integrate(rabbit_walk* w, const double* x, const double* beta,
                        const double* dbeta, double h, double* x_next, double* beta_next,
                        rabbit_walk_monitor* m);
/* du/dt of the controller (its generated du) at x, beta, dbeta. */
int rabbit_wi_du(rabbit_walk* w, const double* x, const double* beta, const double* dbeta,
                 double* du);
/* The plant's swing foot (foot_p, foot_v) and hip at x, into m. */
int rabbit_wi_observe_foot_hip(rabbit_walk* w, const double* x, rabbit_walk_monitor* m);
/* The monitor at x: the controller's errors; on another plant, its foot, reaction, hip. */
int rabbit_wi_observe(rabbit_walk* w, const double* x, const double* beta, const double* dbeta,
                      rabbit_walk_monitor* m);
/* An event function of rabbit_wi_brent: g at s into the segment from x (rabbit_wi_segment). */
typedef int (*rabbit_wi_event_fn)(rabbit_walk* w, const double* x, double s, double* g);
/* Brent's method in the form of scipy.optimize.brentq (xtol = 1e-3 event_tol, rtol = 4 eps,
 * 200 iterations) on event(s), bracket [0, h] with g0 = event(0), g1 = event(h). */
int rabbit_wi_brent(rabbit_walk* w, rabbit_wi_event_fn event, const double* x, double h,
                    double g0, double g1, double* root);
/* The plant's impact map at xm (with the stance foot sliding at data.foot[1] != 0: the
 * sliding impact map): x_plus (u re-initialized by u_io if cfg.reinit_u, with
 * beta, dbeta), the impulse on the new stance foot and the lift-off velocity. */
int rabbit_wi_impact_map(rabbit_walk* w, const double* xm, const double* beta,
                         const double* dbeta, double* x_plus, double* impulse, double* liftoff);

/* ---- rabbit_walk_checks.c */
void rabbit_wi_stats_reset(rabbit_walk_stats* s);
void rabbit_wi_stats_add(rabbit_walk* w, const double* u, const rabbit_walk_monitor* m);
void rabbit_wi_set_fall(rabbit_walk* w, double t, int cause, const char* detail);
int rabbit_wi_all_finite(const double* v, int n);
/* The stance friction cone at m (counted; strict: a fall "slip", returns 1; slip: the ticks
 * that slide or jam are counted). */
int rabbit_wi_stance_slip(rabbit_walk* w, const rabbit_walk_monitor* m, double t,
                          const char* where);
/* SLIP: the stance foot slid more than max_slip in this stance: a fall "slip" at t (1). */
int rabbit_wi_slid_too_far(rabbit_walk* w, double t);
/* The impact impulse's cone: 1 when it is violated (mu > 0); strict or slip: also a fall
 * "slip" (an impact that slides is not modelled). */
int rabbit_wi_impact_slip(rabbit_walk* w, double t_imp, const double* impulse, int* fell);
/* The fall criteria at the current sample (1 on a fall); contact: also the stance
 * reaction's sign and cone (an external plant judges its real contact itself). */
int rabbit_wi_check_fall(rabbit_walk* w, int contact);
/* A configuration error: its explanation in fall_detail; returns RABBIT_WALK_ERR_CONFIG. */
int rabbit_wi_config_error(rabbit_walk* w, const char* what);

/* ---- rabbit_walk_knobs.c */
int rabbit_wi_knob_beta(rabbit_walk* w, const double* k, double* beta);
/* (pace, torso angle at impact, step length) of k (pace NaN for a single gait). */
void rabbit_wi_knob_physical(const rabbit_walk* w, const double* k, double* phys);
int rabbit_wi_u_io(rabbit_walk* w, const double* q, const double* dq, const double* beta,
                   const double* dbeta, double* u);
/* The decoupling matrix A = LgLfy = d(ddy)/du (16, column-major) at x on the tick's gait. */
int rabbit_wi_decoupling(rabbit_walk* w, const double* x, double* A);

/* ---- rabbit_walk_reference.c */
double rabbit_wi_clamp(double v, double lo, double hi);
/* Exact step of v'' = wn^2 (target - v) - 2 wn v' over dt for a constant target. */
void rabbit_wi_critically_damped(double* v, double* dv, double target, double wn, double dt);
/* The shaped demand: two cascaded critically damped stages toward clamp(v_des). */
void rabbit_wi_shaper_update(rabbit_walk* w, double v_des, double dv_des, double dt);
/* The shaped demand led by `lead` seconds, clamped to the reachable range. */
void rabbit_wi_shaper_led(const rabbit_walk* w, double lead, double* v, double* dv);
/* The limited reference toward clip(target, lo, hi) with rate <= max_rate. */
void rabbit_wi_reference_update(rabbit_walk* w, double target, double dtarget, double lo,
                                double hi, double dt);
/* (lo, hi): orbit speeds within speed_tube of the last step's walked speed. */
void rabbit_wi_tube(const rabbit_walk* w, double* lo, double* hi);
/* The knob rate's phase window and its integral over the rest of the step. */
double rabbit_wi_window(const rabbit_walk* w, double sigma);
double rabbit_wi_window_left(const rabbit_walk* w, double sigma);

/* ---- rabbit_walk_law.c */
/* The high level at a tick start: the input function, critic, eq. 28-30 every period, the
 * knob follower. */
int rabbit_wi_supervise(rabbit_walk* w);
/* Step time and lag T / (-ln delta2) of the gait the robot is on. */
int rabbit_wi_set_prediction(rabbit_walk* w);
/* The high level's part of the record of the step that ended at t_imp. */
int rabbit_wi_close_step(rabbit_walk* w, double t_imp, rabbit_walk_step* r);

/* ---- rabbit_walk_loop.c */
void rabbit_wi_fill_sample(const rabbit_walk* w, rabbit_walk_sample* s);

/* ---- rabbit_walk_robust.c */
/* The torque the low level applies from the tick-start state x on (with cfg.torque_filter or
 * cfg.observer_gain; else nothing): the observer's update, the command u - dhat (u =
 * x[10:14], the integrated FLBS torque), the filter (or the limit alone) -> the applied
 * torque. With the filter, x[10:14] restarts from applied + dhat when the filter or the limit
 * acted (anti-windup). The plant gets clip(clip(u(t)) + u_hold) over the tick (u_hold =
 * applied - clip(x[10:14]), a zero-order hold: 0 when neither acted). *changed: 0, or the bits
 * RABBIT_WI_CHANGED_X (x changed: the monitor is stale) and RABBIT_WI_CHANGED_TORQUE (the
 * plant's torque changed: the monitor's reaction is stale). The step's peaks and filter
 * ticks are counted. */
#define RABBIT_WI_CHANGED_X 1
#define RABBIT_WI_CHANGED_TORQUE 2
int rabbit_wi_low_level_torque(rabbit_walk* w, double* x, int* changed);
/* The stance reaction at x under the applied torque data.u_applied and data.tau, from the
 * controller's model (rabbit_stance_reaction_affine: F0 + Fu u, exact). */
int rabbit_wi_held_reaction(rabbit_walk* w, const double* x, double* grf);
/* At an impact: the observer is reset (restarts at the next tick), the hold ends. */
void rabbit_wi_low_level_impact(rabbit_walk* w);
/* Right after an impact (x: the post-impact state with the re-initialized u), with
 * cfg.torque_filter: the filter on u (the observer's estimate is 0 after its reset), the
 * anti-windup and the hold for the rest of the tick, as at a tick start; else nothing. */
int rabbit_wi_low_level_after_impact(rabbit_walk* w, double* x);

/* ---- rabbit_walk_slip.c */
#define RABBIT_WI_FOOT 4 /* the stance foot's state (x_f, dx_f, y_f, dy_f), data.foot */
/* d/dt of X = (x, the stance foot's state) at beta, dbeta (a plant with the foot free). */
typedef int (*rabbit_wi_deriv_fn)(rabbit_walk* w, const double* X, const double* beta,
                                  const double* dbeta, double* dX);
/* Classical RK4 over h of X = (x, foot[0 .. nf - 1]) with dX = dx(X, beta(t), dbeta),
 * beta(t) = beta + dbeta t as the step: x1, foot1 (nf values) and beta1 (nb values). */
int rabbit_wi_rk4_foot(rabbit_walk* w, rabbit_wi_deriv_fn dx, const double* x,
                       const double* foot, int nf, double h, double* x1, double* foot1,
                       double* beta1);
/* The contact events of a segment (data.contact_event). */
enum { RABBIT_WI_EV_CONE = 1, RABBIT_WI_EV_STOP, RABBIT_WI_EV_LIFT, RABBIT_WI_EV_LAND };
/* The stick-slip judge is on: contact SLIP, mu > 0 and a plant that can slide. */
int rabbit_wi_slip_mode(const rabbit_walk* w);
/* Integrate the plant over h from (x, foot = (x_f, dx_f)) in the contact's current mode
 * (stuck: rabbit_wi_integrate; sliding: RK4 of the sliding dynamics with data.slide_dir):
 * x1, foot1, beta1 (may be NULL) and the monitor m1 at the end (its grf the mode's). */
int rabbit_wi_segment(rabbit_walk* w, const double* x, const double* foot, double h,
                      double* x1, double* foot1, double* beta1, rabbit_walk_monitor* m1);
/* At a tick start (SLIP): the monitor again if the disturbance changed, then the stick rule. */
int rabbit_wi_contact_start(rabbit_walk* w);
/* The stick rule at the stuck state now (SLIP; after an impact): the foot may start to slide. */
int rabbit_wi_contact_stick(rabbit_walk* w);
/* The contact's next event in the segment just integrated, from the state data.(x, foot,
 * mon) over `left` to (foot1, m1): *found = 1 and its time *s (Brent), or *found = 0. */
int rabbit_wi_contact_event(rabbit_walk* w, const double* foot1, const rabbit_walk_monitor* m1,
                            double left, int* found, double* s);
/* At the contact event reached (data.x, foot, mon there): the mode switch (a slide stops,
 * or the stuck foot starts to slide), the monitor of the new mode. */
int rabbit_wi_contact_switch(rabbit_walk* w);
/* The segment's end reached, h after its start: the foot's state foot1, the slide's path
 * length (a flight's horizontal travel included) and the time in the air counted. */
void rabbit_wi_contact_advance(rabbit_walk* w, const double* foot1, double h);
/* A step begins on a new stance foot: at rest, stuck. */
void rabbit_wi_contact_new_step(rabbit_walk* w);

/* ---- rabbit_walk_flight.c */
/* The plant can lift its stance foot (its flight functions are bound). */
int rabbit_wi_can_fly(const rabbit_walk* w);
/* The free stance foot's upward acceleration at x (the plant's torque and data.tau). */
int rabbit_wi_lift_acceleration(rabbit_walk* w, const double* x, double* ddy_f);
/* RK4 over h of the robot with the stance foot in the air, from (x, foot): x1, foot1, beta1
 * (may be NULL) and the monitor m1 at the end (may be NULL). */
int rabbit_wi_flight_step(rabbit_walk* w, const double* x, const double* foot, double h,
                          double* x1, double* foot1, double* beta1, rabbit_walk_monitor* m1);
/* The monitor at x in flight: no reaction, heights above the ground. */
int rabbit_wi_observe_flight(rabbit_walk* w, const double* x, const double* foot,
                             const double* beta, const double* dbeta, rabbit_walk_monitor* m);
/* The landing impact at (x, foot), y_f = 0: dq and the foot's velocity after it, in place;
 * *slide_dir the slide it goes on with (0: the foot stops), *jammed 1 where the impulse
 * left the cone and no slide holds through the impact; the impulse (P_x, P_y) [N s].
 * may_slide 0: the sticking impulse whatever the cone. */
int rabbit_wi_landing(rabbit_walk* w, double* x, double* foot, int may_slide, int* slide_dir,
                      int* jammed, double* impulse);

/* ---- rabbit_walk_config.c */
int rabbit_wi_check_config(rabbit_walk* w);

#endif /* RABBIT_WALK_INTERNAL_H */
