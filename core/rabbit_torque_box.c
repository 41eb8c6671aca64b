/* rabbit_torque_box.c: the torque inside the limit closest in the outputs' metric. The math is
 * in rabbit_torque_box.h. */
#include "rabbit_torque_box.h"

#include <math.h>
#include <string.h>

#define NU 4
#define N_PATTERNS 81 /* 3^NU: each bound free, at its lower or at its upper value */

/* K z = r for n <= NU unknowns in place (Gaussian elimination with partial pivoting);
 * 1 when K is singular. */
static int solve(int n, double K[NU][NU], double r[NU]) {
  int i, j, k;
  for (k = 0; k < n; ++k) {
    int piv = k;
    for (i = k + 1; i < n; ++i)
      if (fabs(K[i][k]) > fabs(K[piv][k])) piv = i;
    if (!(fabs(K[piv][k]) > 0.0)) return 1;
    if (piv != k) {
      double t = r[k];
      r[k] = r[piv];
      r[piv] = t;
      for (j = 0; j < n; ++j) {
        t = K[k][j];
        K[k][j] = K[piv][j];
        K[piv][j] = t;
      }
    }
    for (i = k + 1; i < n; ++i) {
      double f = K[i][k] / K[k][k];
      for (j = k; j < n; ++j) K[i][j] -= f * K[k][j];
      r[i] -= f * r[k];
    }
  }
  for (k = n - 1; k >= 0; --k) {
    for (j = k + 1; j < n; ++j) r[k] -= K[k][j] * r[j];
    r[k] /= K[k][k];
  }
  return 0;
}

/* 1 when M (NU x NU, symmetric positive semidefinite) is singular to working precision: a
 * pivot of its elimination below 1e-12 of the largest entry. */
static int singular(const double M[NU][NU], double scale) {
  double K[NU][NU];
  int i, j, k;
  memcpy(K, M, sizeof K);
  for (k = 0; k < NU; ++k) {
    int piv = k;
    for (i = k + 1; i < NU; ++i)
      if (fabs(K[i][k]) > fabs(K[piv][k])) piv = i;
    if (!(fabs(K[piv][k]) > 1e-12 * scale)) return 1;
    for (j = 0; j < NU; ++j) {
      double t = K[k][j];
      K[k][j] = K[piv][j];
      K[piv][j] = t;
    }
    for (i = k + 1; i < NU; ++i) {
      double f = K[i][k] / K[k][k];
      for (j = k; j < NU; ++j) K[i][j] -= f * K[k][j];
    }
  }
  return 0;
}

/* The pattern's point in v (st[i]: 0 free, 1 upper, 2 lower); 1 when it is not the optimum. */
static int try_pattern(const double M[NU][NU], const double* c, double L, double tol,
                       const int* st, double* v) {
  double K[NU][NU], r[NU], g;
  int F[NU], nf = 0, i, j;
  for (i = 0; i < NU; ++i) {
    v[i] = st[i] == 1 ? L : st[i] == 2 ? -L : c[i];
    if (st[i] == 0) F[nf++] = i;
  }
  for (i = 0; i < nf; ++i) { /* M_FF u_F = M_FF c_F + M_FB (c_B - u_B) */
    r[i] = 0.0;
    for (j = 0; j < NU; ++j) r[i] += M[F[i]][j] * (c[j] - v[j]);
    for (j = 0; j < nf; ++j) {
      K[i][j] = M[F[i]][F[j]];
      r[i] += M[F[i]][F[j]] * c[F[j]];
    }
  }
  if (nf > 0 && solve(nf, K, r)) return 1;
  for (i = 0; i < nf; ++i) {
    if (!(fabs(r[i]) <= L)) return 1;
    v[F[i]] = r[i];
  }
  for (i = 0; i < NU; ++i) {
    if (st[i] == 0) continue;
    for (g = 0.0, j = 0; j < NU; ++j) g += M[i][j] * (v[j] - c[j]);
    if ((st[i] == 1 && g > tol) || (st[i] == 2 && g < -tol)) return 1;
  }
  return 0;
}

int rabbit_torque_box_lsq(const double A[16], const double c[4], double L, double u[4]) {
  double M[NU][NU], cc[NU], v[NU], scale = 0.0, cmax = 0.0;
  int i, j, k, first[NU], finite = isfinite(L);
  for (i = 0; i < NU; ++i) finite = finite && isfinite(c[i]);
  for (i = 0; i < 16; ++i) finite = finite && isfinite(A[i]);
  memcpy(cc, c, sizeof cc);
  if (!(L > 0.0)) {
    memcpy(u, cc, sizeof cc);
    return finite ? RABBIT_TB_INSIDE : RABBIT_TB_FALLBACK;
  }
  for (i = 0; i < NU; ++i) {
    first[i] = cc[i] > L ? 1 : cc[i] < -L ? 2 : 0;
    u[i] = first[i] == 1 ? L : first[i] == 2 ? -L : cc[i];
    cmax = fmax(cmax, fabs(cc[i]));
  }
  if (!finite) return RABBIT_TB_FALLBACK;
  if (!first[0] && !first[1] && !first[2] && !first[3]) return RABBIT_TB_INSIDE;
  for (i = 0; i < NU; ++i)
    for (j = 0; j < NU; ++j) {
      for (M[i][j] = 0.0, k = 0; k < NU; ++k) M[i][j] += A[4 * i + k] * A[4 * j + k];
      scale = fmax(scale, fabs(M[i][j]));
    }
  if (singular((const double(*)[NU])M, scale)) return RABBIT_TB_FALLBACK;
  const double tol = 1e-9 * scale * (cmax + L);
  int pattern = first[0] + 3 * (first[1] + 3 * (first[2] + 3 * first[3]));
  for (k = 0; k < N_PATTERNS; ++k) {
    int st[NU], p = (pattern + k) % N_PATTERNS;
    for (i = 0; i < NU; ++i, p /= 3) st[i] = p % 3;
    if (try_pattern((const double(*)[NU])M, cc, L, tol, st, v) == 0) {
      memcpy(u, v, sizeof v);
      return RABBIT_TB_SOLVED;
    }
  }
  return RABBIT_TB_FALLBACK;
}
