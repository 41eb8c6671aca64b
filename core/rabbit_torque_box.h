/* rabbit_torque_box: the joint torque inside the torque limit that changes the outputs'
 * accelerations least, one pure function.
 *
 * With the outputs' accelerations affine in the torque, ddy = Lf2y + A u (A = LgLfy, the
 * decoupling matrix of the input-output linearization, 4 x 4), a command c outside the box
 * |u_i| <= L is replaced by
 *
 *     u* = argmin  |A (u - c)|^2   subject to  -L <= u_i <= L,   i = 1..4
 *
 * the bounded least-squares problem whose answer keeps ddy as close to what the low level
 * asked for as the limit allows. Clipping each joint on its own (u = clip(c)) is the answer
 * for A = I only: with the joints coupled through A it sends the clipped joint's shortfall to
 * every output, and a saturated controller can then diverge where this one recovers
 * (docs/control.md, "Saturation in the outputs' metric").
 *
 * Algorithm: exact active-set enumeration. Every bound is free, at its lower or at its upper
 * value (3^4 = 81 patterns, the clipped pattern of c first); for each pattern the free
 * torques solve the normal equations M_FF u_F = M_FF c_F + M_FB (c_B - u_B), M = A^T A, and
 * the first pattern whose point is inside the box and satisfies the KKT sign conditions
 * (g = M (u - c): g_i <= 0 at an upper bound, g_i >= 0 at a lower one, to a relative 1e-9)
 * is the optimum, unique when A is invertible. Cost: a few microseconds at worst.
 *
 * Returns RABBIT_TB_INSIDE (c is in the box: u = c), RABBIT_TB_SOLVED, or RABBIT_TB_FALLBACK
 * (non-finite input, or A singular to working precision: no unique optimum) with u = clip(c);
 * L <= 0 means no limit: u = c, RABBIT_TB_INSIDE.
 * u may alias c. Thread safety: no globals, no heap; C99.
 */
#ifndef RABBIT_TORQUE_BOX_H
#define RABBIT_TORQUE_BOX_H

#ifdef __cplusplus
extern "C" {
#endif

#define RABBIT_TB_INSIDE 0
#define RABBIT_TB_SOLVED 1
#define RABBIT_TB_FALLBACK 2

/* A[16] column-major (A[4 * j + i] = d ddy_i / d u_j), c[4] the command, L the limit [N m]. */
int rabbit_torque_box_lsq(const double A[16], const double c[4], double L, double u[4]);

#ifdef __cplusplus
}
#endif

#endif /* RABBIT_TORQUE_BOX_H */
