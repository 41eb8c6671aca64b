/* rabbit_torque_filter: contact-constrained joint torques (a safety filter), one pure function.
 *
 * At a given state (q, dq) the stance-foot reaction is affine in the applied torque u (R^4):
 *
 *     F = F0 + Fu u,   F = (F_t, F_n) = (tangential, normal) [N],
 *
 * F0 in R^2, Fu in R^{2x4} (column-major: Fu[2*i] = dF_t/du_i, Fu[2*i+1] = dF_n/du_i). The caller
 * supplies F0 and Fu (see "Getting F0 and Fu" below). Every tick the filter returns the torque
 * closest to the low level's command c = u_cmd in the weighted norm:
 *
 *     minimize    1/2 sum_i w_i (u_i - c_i)^2
 *     subject to  |u_i| <= L                       (torque limit; L <= 0: no limit)
 *                 g1 = F_min - F_n          <= 0   (normal force at least F_min)
 *                 g2 =  F_t - mu_c F_n      <= 0   (friction cone, forward face)
 *                 g3 = -F_t - mu_c F_n      <= 0   (friction cone, backward face)
 *
 * a strictly convex QP in 4 variables, 8 bounds and 3 general constraints g_j = a_j.u - b_j
 * (a_j in the 2-dimensional row space of Fu: at most two of them are linearly independent;
 * with F_min > 0 the two cone faces can be active together only at F = 0, which F_min
 * excludes, so the optimum has at most two active contact constraints).
 *
 * Algorithm (deterministic, no iteration count depends on anything but the data):
 *  1. Fast path: p = clip(c, -L, L). If g_j(p) <= 0 for j = 1..3, return p (status INACTIVE
 *     when p == c, CLIPPED when only the limit acted). Cost: 12 multiply-adds.
 *  2. Goldfarb-Idnani dual active-set method (Math. Programming 27, 1983) on the scaled
 *     problem x = sqrt(W) (u - c): minimize |x|^2/2 subject to the (up to 11) constraints
 *     n_k.x >= e_k (the general ones with unit normals). It starts at the unconstrained
 *     minimum x = 0 (u = c) with every violated bound already added (with H = I and
 *     orthogonal unit normals that is the clipped point, an exact GI state), then adds the
 *     most violated constraint, keeping the active normals in a QR factorisation N_A = J R
 *     (J orthogonal 4x4, R upper triangular, Givens updates); a constraint whose multiplier
 *     would turn negative is dropped (partial step). Every iterate is dual feasible
 *     (multipliers >= 0) and the method ends, after finitely many steps, at the first primal
 *     feasible point: the exact optimum. On model states 2.3 active-set changes on average.
 *  3. KKT certificate: with the multipliers lambda_j >= 0 (contact) and nu_i (box) the code
 *     checks primal feasibility (box exactly: the result is clamped; g_j <= tol), dual
 *     feasibility (lambda >= 0, nu of the right sign), complementarity and stationarity
 *         W (u - c) + sum_j lambda_j a_j + nu = 0
 *     to a relative 1e-9. If the certificate fails (rounding in a degenerate case, an
 *     iteration cap), a general fallback runs: the exhaustive enumeration of the active sets
 *     (contact set S, |S| <= 2, times a free/lower/upper pattern of the 4 bounds; each an
 *     at most 2x2 linear system), keeping the KKT point of least cost. It is exact and slow
 *     (567 candidates, about 100 times step 2); rabbit_torque_filter_info.method says which
 *     path answered. In the tests (10,000 random cases) step 2 was always certified.
 *
 * Infeasible case (no u in the box satisfies g <= 0; GI detects it): a lexicographic rule.
 *     t* = min over the box of max_j g_j(u)          (the smallest worst violation, in N)
 *     u  = argmin 1/2 |u - c|_W^2 over the box subject to g_j(u) <= t*, j = 1..3
 * i.e. first the reaction comes as close to the admissible set as the torques can bring it
 * (the largest violation of the three, in newtons, is minimal), then the torque is the one
 * closest to the command among those. t* is a 2-D linear program over the reachable set of
 * reactions Z = F0 + Fu [-L, L]^4 (a zonotope); its minimum lies at a vertex of Z or where an
 * edge of Z crosses a line g_i = g_j, so the code evaluates max_j g_j at the images of the
 * 16 box vertices and at the crossings of the 32 box edges with the 3 lines g_i = g_j (no
 * limit: Z is the line or point F0 + range(Fu), handled alike). The second stage is step 2
 * with b_j + t*. The returned violation is max_j g_j(u_out) (about t*), status INFEASIBLE.
 *
 * Inputs and errors: every input must be finite; weight[i] > 0 (zero or negative weights are
 * rejected: the QP would not be strictly convex); mu_c <= 0 disables the two cone faces
 * (only F_n >= F_min remains), any finite normal_force_min is accepted. On bad input
 * (NaN/inf anywhere, a weight <= 0) the status is RABBIT_TF_ERROR, u_out is the command
 * clipped to the limit with every non-finite entry replaced by 0, and *violation is NaN.
 * RABBIT_TF_FAILED (never seen in the tests) means that neither path produced a KKT point;
 * u_out is then the clipped command.
 *
 * Cost (bench/torque_filter.py, bare C, -O2, as multiples of one rabbit_forward_dynamics call
 * measured in the same run, about 0.23 us on the development machine): inactive or clipped
 * 0.1x (~25 ns), active 1.6-1.8x (~0.4 us), infeasible 5.4x (~1.3 us).
 *
 * Thread safety: no globals, no heap, no mutable static state; C99; all work on the stack
 * (~1.5 KiB).
 *
 * Getting F0 and Fu: the stance reaction is F = M (p_com'' + (0, g)) with
 * ddq = D^-1 (B u - H) affine in u, so with the generated rabbit_stance_force and
 * rabbit_forward_dynamics: F0 = F(q, dq, ddq(q, dq, 0)) and column i of Fu =
 * F(q, dq, ddq(q, dq, e_i)) - F0 (exact: both maps are affine in u; 5 evaluations), in the
 * frame (F_t, F_n) = (F_x, F_y) of the flat ground. Add any known joint disturbance to the
 * u = 0 evaluation (F0) so that the filter sees the torque that will really act.
 */
#ifndef RABBIT_TORQUE_FILTER_H
#define RABBIT_TORQUE_FILTER_H

#ifdef __cplusplus
extern "C" {
#endif

#define RABBIT_TF_NU 4

/* Return status (>= 0: u_out is the filter's answer). */
#define RABBIT_TF_INACTIVE 0   /* u_out == u_cmd: nothing acted */
#define RABBIT_TF_CLIPPED 1    /* only the torque limit acted: u_out = clip(u_cmd) */
#define RABBIT_TF_ACTIVE 2     /* a contact constraint acted: u_out is the QP's optimum */
#define RABBIT_TF_INFEASIBLE 3 /* no u in the box satisfies the contact: lexicographic rule */
#define RABBIT_TF_ERROR (-1)   /* bad input (NaN/inf, weight <= 0): u_out = clipped command */
#define RABBIT_TF_FAILED (-2)  /* no KKT point found (numerical): u_out = clipped command */

/* Which path answered (rabbit_torque_filter_info.method). */
#define RABBIT_TF_METHOD_NONE 0     /* error */
#define RABBIT_TF_METHOD_FAST 1     /* step 1: clip and check */
#define RABBIT_TF_METHOD_DUAL 2     /* step 2: Goldfarb-Idnani, KKT verified */
#define RABBIT_TF_METHOD_ENUMERATE 3 /* fallback: exhaustive active-set enumeration */

typedef struct {
  double limit;            /* L: |u_i| <= L [N m]; <= 0: no limit */
  double normal_force_min; /* F_min [N] (e.g. 20) */
  double mu_c;             /* friction_margin * mu; <= 0: the cone is not enforced */
  double weight[RABBIT_TF_NU]; /* w_i > 0 (1, 1, 1, 1 is the Euclidean distance) */
  int force_fallback;      /* 0; 1: skip step 2 and use the enumeration (tests) */
} rabbit_torque_filter_params;

typedef struct {
  double violation;   /* max(0, max_j g_j(u_out)) [N] */
  double lambda[3];   /* multipliers of g1, g2, g3 (>= 0) of the solved QP (infeasible: of
                         the second stage, with b_j + t*) */
  double nu[RABBIT_TF_NU]; /* bound multipliers: > 0 upper bound active, < 0 lower active:
                              W (u - c) + sum_j lambda_j a_j + nu = 0 */
  double t_star;      /* infeasible case: t*; else 0 */
  double kkt_residual; /* relative stationarity residual of the certificate */
  int method;         /* RABBIT_TF_METHOD_* */
  int iterations;     /* active-set changes in step 2 (candidates tried in the fallback) */
  int active;         /* bit j-1: g_j active (lambda_j > 0); bit 3+i: bound i active */
} rabbit_torque_filter_info;

/* The filter. F0[2] = (F_t, F_n) at u = 0, Fu[8] column-major 2x4, u_cmd[4]; writes u_out[4]
 * and, when violation is not NULL, max(0, max_j g_j(u_out)) [N]. Returns RABBIT_TF_*.
 * u_out may alias u_cmd. */
int rabbit_torque_filter(const rabbit_torque_filter_params *p, const double F0[2],
                         const double Fu[8], const double u_cmd[4], double u_out[4],
                         double *violation);

/* The same, with the multipliers and diagnostics in *info (not NULL). */
int rabbit_torque_filter_ex(const rabbit_torque_filter_params *p, const double F0[2],
                            const double Fu[8], const double u_cmd[4], double u_out[4],
                            rabbit_torque_filter_info *info);

#ifdef __cplusplus
}
#endif

#endif /* RABBIT_TORQUE_FILTER_H */
