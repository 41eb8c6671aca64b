/* rabbit_torque_filter.c: contact-constrained torques. The math is in rabbit_torque_filter.h. */
#include "rabbit_torque_filter.h"

#include <math.h>
#include <stddef.h>

#define NU RABBIT_TF_NU
#define NG 3                 /* contact constraints g1, g2, g3 */
#define NC (NG + 2 * NU)     /* with the bounds: 0..2 contact, 3..6 upper, 7..10 lower */
#define MAX_ITER 64          /* active-set changes in one dual solve (typically 1-4) */
#define KKT_RTOL 1e-9        /* certificate: relative tolerance */

/* The problem in u: minimize 1/2 sum w (u - c)^2, a_j.u <= b_j + shift, |u_i| <= L. */
typedef struct {
  double a[NG][NU], b[NG];
  int on[NG];    /* the constraint exists (mu_c <= 0 removes g2, g3) */
  double w[NU], s[NU], c[NU];
  double L;      /* > 0: bounds on; else none */
} tf_problem;

/* The scaled problem for the dual method: x = s (u - c), minimize |x|^2 / 2, n_k.x >= e_k. */
typedef struct {
  int m;
  int id[NC];          /* 0..2 contact j, 3 + i upper bound i, 3 + NU + i lower bound i */
  double n[NC][NU], e[NC];
  double norm[NC];     /* |a_j / s| of a contact row (its normal was divided by it) */
  int impossible;      /* a contact row with a zero normal is violated: infeasible */
} tf_scaled;

static int finite(double v) { return v == v && v - v == 0.0; }

static double clampd(double v, double lo, double hi) { return v < lo ? lo : (v > hi ? hi : v); }

static double dot4(const double *x, const double *y) {
  return x[0] * y[0] + x[1] * y[1] + x[2] * y[2] + x[3] * y[3];
}

static double g_of(const tf_problem *P, int j, const double *u) { return dot4(P->a[j], u) - P->b[j]; }

static double max_violation(const tf_problem *P, const double *u) {
  double v = -INFINITY;
  for (int j = 0; j < NG; j++)
    if (P->on[j]) {
      double g = g_of(P, j, u);
      if (g > v) v = g;
    }
  return v;
}

/* Scale of the terms of g_j at u (for relative tolerances). */
static double g_scale(const tf_problem *P, int j, const double *u) {
  double s = fabs(P->b[j]);
  for (int i = 0; i < NU; i++) s += fabs(P->a[j][i] * u[i]);
  return s + 1.0;
}

static void setup(tf_problem *P, const rabbit_torque_filter_params *p, const double F0[2],
                  const double Fu[8], const double c[NU]) {
  double mu = p->mu_c > 0.0 ? p->mu_c : 0.0;
  for (int i = 0; i < NU; i++) {
    double ft = Fu[2 * i], fn = Fu[2 * i + 1];
    P->a[0][i] = -fn;
    P->a[1][i] = ft - mu * fn;
    P->a[2][i] = -ft - mu * fn;
    P->w[i] = p->weight[i];
    P->s[i] = sqrt(p->weight[i]);
    P->c[i] = c[i];
  }
  P->b[0] = F0[1] - p->normal_force_min;
  P->b[1] = mu * F0[1] - F0[0];
  P->b[2] = F0[0] + mu * F0[1];
  P->on[0] = 1;
  P->on[1] = P->on[2] = p->mu_c > 0.0;
  P->L = p->limit > 0.0 ? p->limit : 0.0;
}

static void scale_problem(const tf_problem *P, double shift, tf_scaled *S) {
  int m = 0;
  S->impossible = 0;
  for (int j = 0; j < NG; j++) {
    if (!P->on[j]) continue;
    double nn = 0.0, v[NU];
    for (int i = 0; i < NU; i++) {
      v[i] = P->a[j][i] / P->s[i];
      nn += v[i] * v[i];
    }
    nn = sqrt(nn);
    double rhs = P->b[j] + shift - dot4(P->a[j], P->c); /* n.x <= rhs before normalising */
    if (!(nn > 0.0)) {
      if (rhs < 0.0) S->impossible = 1;
      continue;
    }
    S->id[m] = j;
    S->norm[m] = nn;
    for (int i = 0; i < NU; i++) S->n[m][i] = -v[i] / nn;
    S->e[m] = -rhs / nn;
    m++;
  }
  if (P->L > 0.0) {
    for (int i = 0; i < NU; i++) {
      for (int k = 0; k < NU; k++) S->n[m][k] = k == i ? -1.0 : 0.0;
      S->id[m] = NG + i;
      S->norm[m] = 1.0;
      S->e[m] = -P->s[i] * (P->L - P->c[i]);
      m++;
      for (int k = 0; k < NU; k++) S->n[m][k] = k == i ? 1.0 : 0.0;
      S->id[m] = NG + NU + i;
      S->norm[m] = 1.0;
      S->e[m] = P->s[i] * (-P->L - P->c[i]);
      m++;
    }
  }
  S->m = m;
}

/* Goldfarb-Idnani on the scaled problem (H = I, so J is orthogonal: N_A = J R).
 * Returns 0 (optimal), 1 (infeasible), 2 (iteration cap). x and mult[k] (per row of S). */
static int dual_active_set(const tf_scaled *S, double x[NU], double mult[NC], int *iters) {
  double J[NU][NU], R[NU][NU], u[NU + 1], up[NU + 1], d[NU], z[NU], r[NU];
  int act[NU], q = 0, it = 0, inact[NC];
  double emax = 0.0;
  for (int k = 0; k < S->m; k++) {
    inact[k] = 0;
    mult[k] = 0.0;
    if (fabs(S->e[k]) > emax) emax = fabs(S->e[k]);
  }
  const double tol = 1e-12 * (1.0 + emax);
  for (int i = 0; i < NU; i++) {
    x[i] = 0.0;
    for (int k = 0; k < NU; k++) J[i][k] = i == k ? 1.0 : 0.0, R[i][k] = 0.0;
  }
  if (S->impossible) return 1;
  /* warm start: every violated bound at once. With H = I and orthogonal unit normals the
   * minimiser on those bounds is the clipped point, their multipliers are the clipped
   * distances (>= 0), N_A = J1 with R = I, and J is a signed permutation: a GI state. */
  {
    int used[NU] = {0, 0, 0, 0};
    for (int k = 0; k < S->m; k++) {
      if (S->id[k] < NG) continue;
      int i = (S->id[k] - NG) % NU;
      if (used[i] || S->e[k] <= tol) continue; /* slack at x = 0 is -e_k */
      used[i] = 1;
      act[q] = k;
      inact[k] = 1;
      u[q] = S->e[k];
      x[i] = S->n[k][i] * S->e[k];
      q++;
    }
    int col = 0;
    for (int j = 0; j < q; j++, col++)
      for (int r0 = 0; r0 < NU; r0++) J[r0][col] = S->n[act[j]][r0];
    for (int i = 0; i < NU; i++) {
      if (used[i]) continue;
      for (int r0 = 0; r0 < NU; r0++) J[r0][col] = r0 == i ? 1.0 : 0.0;
      col++;
    }
    for (int j = 0; j < q; j++) R[j][j] = 1.0;
  }
  for (;;) {
    /* step 1: the most violated constraint */
    int p = -1;
    double sp = -tol;
    for (int k = 0; k < S->m; k++) {
      if (inact[k]) continue;
      double sk = dot4(S->n[k], x) - S->e[k];
      if (sk < sp) sp = sk, p = k;
    }
    if (p < 0) break;
    for (int j = 0; j < q; j++) up[j] = u[j];
    up[q] = 0.0;
    for (;;) {
      if (++it > MAX_ITER) {
        *iters = it;
        return 2;
      }
      /* step 2a: primal direction z = J2 J2' n_p, dual direction r = R^-1 J1' n_p */
      for (int i = 0; i < NU; i++) {
        d[i] = 0.0;
        for (int k = 0; k < NU; k++) d[i] += J[k][i] * S->n[p][k];
      }
      double zn = 0.0;
      for (int k = 0; k < NU; k++) {
        z[k] = 0.0;
        for (int i = q; i < NU; i++) z[k] += J[k][i] * d[i];
      }
      for (int i = q; i < NU; i++) zn += d[i] * d[i];
      for (int j = q - 1; j >= 0; j--) {
        double v = d[j];
        for (int k = j + 1; k < q; k++) v -= R[j][k] * r[k];
        r[j] = v / R[j][j];
      }
      /* step 2b: partial (t1) and full (t2) step lengths */
      double t1 = INFINITY, t2 = INFINITY;
      int l = -1;
      for (int j = 0; j < q; j++) {
        if (r[j] > 0.0) {
          double tj = up[j] / r[j];
          if (tj < t1) t1 = tj, l = j;
        }
      }
      if (zn > 1e-24) t2 = sp < 0.0 ? -sp / zn : 0.0;
      if (t1 == INFINITY && t2 == INFINITY) {
        *iters = it;
        return 1; /* the constraints are inconsistent */
      }
      double t = t1 < t2 ? t1 : t2;
      if (t2 < INFINITY)
        for (int k = 0; k < NU; k++) x[k] += t * z[k];
      for (int j = 0; j < q; j++) up[j] -= t * r[j];
      up[q] += t;
      if (t2 <= t1) {
        /* full step: add p (Givens rotations make J' n_p = (d1, delta, 0, ...)) */
        for (int i = NU - 1; i > q; i--) {
          double a = d[i - 1], b = d[i];
          if (b == 0.0) continue;
          double h = sqrt(a * a + b * b), cs = a / h, sn = b / h; /* |a|, |b| <= 1 */
          d[i - 1] = h, d[i] = 0.0;
          for (int k = 0; k < NU; k++) {
            double j0 = J[k][i - 1], j1 = J[k][i];
            J[k][i - 1] = cs * j0 + sn * j1;
            J[k][i] = -sn * j0 + cs * j1;
          }
        }
        for (int j = 0; j <= q; j++) R[j][q] = d[j];
        act[q] = p;
        inact[p] = 1;
        for (int j = 0; j <= q; j++) u[j] = up[j];
        q++;
        break;
      }
      /* partial step: drop the l-th active constraint, restore R upper triangular */
      inact[act[l]] = 0;
      for (int k = l; k < q - 1; k++) {
        act[k] = act[k + 1];
        up[k] = up[k + 1];
        for (int j = 0; j <= k + 1; j++) R[j][k] = R[j][k + 1];
      }
      up[q - 1] = up[q];
      for (int k = l; k < q - 1; k++) {
        double a = R[k][k], b = R[k + 1][k];
        if (b != 0.0) {
          double h = sqrt(a * a + b * b), cs = a / h, sn = b / h; /* |a|, |b| <= 1 */
          for (int j = k; j < q - 1; j++) {
            double r0 = R[k][j], r1 = R[k + 1][j];
            R[k][j] = cs * r0 + sn * r1;
            R[k + 1][j] = -sn * r0 + cs * r1;
          }
          for (int m = 0; m < NU; m++) {
            double j0 = J[m][k], j1 = J[m][k + 1];
            J[m][k] = cs * j0 + sn * j1;
            J[m][k + 1] = -sn * j0 + cs * j1;
          }
        }
        R[k + 1][k] = 0.0;
      }
      for (int j = 0; j < NU; j++) R[j][q - 1] = 0.0;
      q--;
      sp = dot4(S->n[p], x) - S->e[p];
    }
  }
  for (int j = 0; j < q; j++) mult[act[j]] = u[j];
  *iters = it;
  return 0;
}

/* KKT certificate in u-space for the problem with b + shift. Writes lambda, nu, residual.
 * Returns 1 when it holds. */
static int certify(const tf_problem *P, double shift, const double *u, double *lambda, double *nu,
                   double *residual) {
  int ok = 1;
  for (int j = 0; j < NG; j++) {
    if (!P->on[j]) {
      if (lambda[j] != 0.0) ok = 0;
      continue;
    }
    if (!(lambda[j] >= 0.0)) ok = 0;
    double g = g_of(P, j, u) - shift, tol = KKT_RTOL * (g_scale(P, j, u) + fabs(shift));
    if (g > tol) ok = 0;                                /* primal */
    if (lambda[j] > 0.0 && g < -tol * 1e3) ok = 0;      /* complementarity (loose) */
  }
  double res = 0.0;
  for (int i = 0; i < NU; i++) {
    double v = P->w[i] * (u[i] - P->c[i]) + nu[i], mag = fabs(P->w[i] * (u[i] - P->c[i])) + fabs(nu[i]);
    for (int j = 0; j < NG; j++) {
      v += lambda[j] * P->a[j][i];
      mag += fabs(lambda[j] * P->a[j][i]);
    }
    double rel = fabs(v) / (mag + 1e-300);
    if (mag == 0.0) rel = 0.0;
    if (rel > res) res = rel;
    if (P->L > 0.0) {
      if (fabs(u[i]) > P->L) ok = 0;
      if (nu[i] > 0.0 && u[i] < P->L) ok = 0;
      if (nu[i] < 0.0 && u[i] > -P->L) ok = 0;
    } else if (nu[i] != 0.0) {
      ok = 0;
    }
  }
  *residual = res;
  if (!(res <= KKT_RTOL)) ok = 0;
  return ok;
}

/* Step 2 plus its certificate: returns 1 (certified), 0 (infeasible per the dual method),
 * -1 (not certified). */
static int solve_dual(const tf_problem *P, double shift, double *u, double *lambda, double *nu,
                      double *residual, int *iters) {
  tf_scaled S;
  double x[NU], mult[NC];
  scale_problem(P, shift, &S);
  int st = dual_active_set(&S, x, mult, iters);
  if (st == 1) return 0;
  if (st != 0) return -1;
  for (int j = 0; j < NG; j++) lambda[j] = 0.0;
  for (int i = 0; i < NU; i++) {
    nu[i] = 0.0;
    u[i] = P->c[i] + x[i] / P->s[i];
    if (P->L > 0.0) u[i] = clampd(u[i], -P->L, P->L);
  }
  for (int k = 0; k < S.m; k++) {
    int id = S.id[k];
    if (mult[k] == 0.0) continue;
    if (id < NG) {
      lambda[id] = mult[k] / S.norm[k];
    } else if (id < NG + NU) {
      int i = id - NG;
      nu[i] = mult[k] * P->s[i];
      u[i] = P->L; /* active: exactly at the bound */
    } else {
      int i = id - NG - NU;
      nu[i] = -mult[k] * P->s[i];
      u[i] = -P->L;
    }
  }
  return certify(P, shift, u, lambda, nu, residual) ? 1 : -1;
}

/* Fallback: every active set (contact set S, |S| <= 2, times free/lower/upper per bound),
 * each a linear system of size |S|; keeps the KKT point of least cost. Returns 1 if found. */
static int solve_enumerate(const tf_problem *P, double shift, double *u, double *lambda, double *nu,
                           double *residual, int *tried) {
  static const int sets[7][2] = {{-1, -1}, {0, -1}, {1, -1}, {2, -1}, {0, 1}, {0, 2}, {1, 2}};
  int npat = P->L > 0.0 ? 81 : 1, found = 0, count = 0;
  double best = INFINITY;
  for (int si = 0; si < 7; si++) {
    int S[2], ns = 0;
    for (int k = 0; k < 2; k++) {
      int j = sets[si][k];
      if (j < 0) continue;
      if (!P->on[j]) ns = -1;
      if (ns >= 0) S[ns++] = j;
    }
    if (ns < 0) continue;
    for (int pat = 0; pat < npat; pat++) {
      int kind[NU], code = pat; /* 0 free, 1 upper, 2 lower */
      double uc[NU], lam[2] = {0.0, 0.0};
      for (int i = 0; i < NU; i++) {
        kind[i] = code % 3;
        code /= 3;
        uc[i] = kind[i] == 1 ? P->L : (kind[i] == 2 ? -P->L : P->c[i]);
      }
      count++;
      if (ns > 0) {
        double M[2][2] = {{0, 0}, {0, 0}}, rhs[2], mscale = 0.0;
        for (int k = 0; k < ns; k++) {
          rhs[k] = g_of(P, S[k], uc) - shift;
          for (int l = 0; l < ns; l++)
            for (int i = 0; i < NU; i++)
              if (kind[i] == 0) M[k][l] += P->a[S[k]][i] * P->a[S[l]][i] / P->w[i];
          mscale += fabs(M[k][k]);
        }
        if (ns == 1) {
          if (!(M[0][0] > 1e-14 * (1.0 + mscale))) continue;
          lam[0] = rhs[0] / M[0][0];
        } else {
          double det = M[0][0] * M[1][1] - M[0][1] * M[1][0];
          if (!(fabs(det) > 1e-12 * mscale * mscale) || mscale == 0.0) continue;
          lam[0] = (M[1][1] * rhs[0] - M[0][1] * rhs[1]) / det;
          lam[1] = (M[0][0] * rhs[1] - M[1][0] * rhs[0]) / det;
        }
      }
      double uu[NU], ll[NG] = {0, 0, 0}, nn[NU], res;
      for (int k = 0; k < ns; k++) ll[S[k]] = lam[k];
      int ok = 1;
      for (int i = 0; i < NU && ok; i++) {
        double at = 0.0;
        for (int k = 0; k < ns; k++) at += lam[k] * P->a[S[k]][i];
        if (kind[i] == 0) {
          uu[i] = P->c[i] - at / P->w[i];
          nn[i] = 0.0;
          if (P->L > 0.0) {
            double tol = KKT_RTOL * (P->L + fabs(uu[i]));
            if (fabs(uu[i]) > P->L + tol) ok = 0;
            uu[i] = clampd(uu[i], -P->L, P->L);
          }
        } else {
          uu[i] = uc[i];
          nn[i] = -(P->w[i] * (uu[i] - P->c[i]) + at);
          double tol = KKT_RTOL * (fabs(P->w[i] * (uu[i] - P->c[i])) + fabs(at) + 1e-300);
          if (kind[i] == 1 && nn[i] < -tol) ok = 0;
          if (kind[i] == 2 && nn[i] > tol) ok = 0;
          if (kind[i] == 1 && nn[i] < 0.0) nn[i] = 0.0;
          if (kind[i] == 2 && nn[i] > 0.0) nn[i] = 0.0;
        }
      }
      if (!ok) continue;
      for (int k = 0; k < ns; k++) {
        if (lam[k] < 0.0) {
          if (lam[k] < -KKT_RTOL * (1.0 + fabs(lam[k]))) ok = 0;
          ll[S[k]] = 0.0;
        }
      }
      for (int j = 0; j < NG && ok; j++)
        if (P->on[j] && g_of(P, j, uu) - shift > KKT_RTOL * (g_scale(P, j, uu) + fabs(shift))) ok = 0;
      if (!ok) continue;
      certify(P, shift, uu, ll, nn, &res);
      double cost = 0.0;
      for (int i = 0; i < NU; i++) cost += 0.5 * P->w[i] * (uu[i] - P->c[i]) * (uu[i] - P->c[i]);
      if (cost < best) {
        best = cost;
        found = 1;
        *residual = res;
        for (int i = 0; i < NU; i++) u[i] = uu[i], nu[i] = nn[i];
        for (int j = 0; j < NG; j++) lambda[j] = ll[j];
      }
    }
  }
  *tried = count;
  return found;
}

/* max_j g_j as a function of the reaction F = (F_t, F_n). */
static double h_of_F(const rabbit_torque_filter_params *p, int cone, double ft, double fn) {
  double h = p->normal_force_min - fn;
  if (cone) {
    double mu = p->mu_c;
    if (ft - mu * fn > h) h = ft - mu * fn;
    if (-ft - mu * fn > h) h = -ft - mu * fn;
  }
  return h;
}

/* The lines g_a = g_b as phi(F) = k0 + kt F_t + kn F_n = 0 (pairs (1,2), (1,3), (2,3)). */
static void bisector(const rabbit_torque_filter_params *p, int which, double *k0, double *kt,
                     double *kn) {
  double mu = p->mu_c;
  if (which == 0) *k0 = p->normal_force_min, *kt = -1.0, *kn = mu - 1.0;      /* g1 - g2 */
  else if (which == 1) *k0 = p->normal_force_min, *kt = 1.0, *kn = mu - 1.0; /* g1 - g3 */
  else *k0 = 0.0, *kt = 2.0, *kn = 0.0;                                      /* g2 - g3 */
}

/* t* = min over the box of max_j g_j: a 2-D LP over the reachable reactions (header). */
static double min_max_violation(const rabbit_torque_filter_params *p, const double F0[2],
                                const double Fu[8], double L) {
  int cone = p->mu_c > 0.0, nb = cone ? 3 : 0;
  double best = INFINITY;
  if (L > 0.0) {
    for (int v = 0; v < 16; v++) {
      double ft = F0[0], fn = F0[1];
      for (int i = 0; i < NU; i++) {
        double ui = (v >> i) & 1 ? L : -L;
        ft += Fu[2 * i] * ui;
        fn += Fu[2 * i + 1] * ui;
      }
      double h = h_of_F(p, cone, ft, fn);
      if (h < best) best = h;
      for (int i = 0; i < NU; i++) {
        if ((v >> i) & 1) continue; /* each edge once: from u_i = -L to u_i = +L */
        double dt = 2.0 * L * Fu[2 * i], dn = 2.0 * L * Fu[2 * i + 1];
        for (int k = 0; k < nb; k++) {
          double k0, kt, kn;
          bisector(p, k, &k0, &kt, &kn);
          double den = kt * dt + kn * dn, num = k0 + kt * ft + kn * fn;
          if (den == 0.0) continue;
          double s = -num / den;
          if (!(s >= 0.0 && s <= 1.0)) continue;
          double hs = h_of_F(p, cone, ft + s * dt, fn + s * dn);
          if (hs < best) best = hs;
        }
      }
    }
    return best;
  }
  /* no limit: Z = F0 + range(Fu), a point or a line (rank 2 is always feasible) */
  best = h_of_F(p, cone, F0[0], F0[1]);
  int big = 0;
  double nbig = 0.0;
  for (int i = 0; i < NU; i++) {
    double ni = hypot(Fu[2 * i], Fu[2 * i + 1]);
    if (ni > nbig) nbig = ni, big = i;
  }
  if (nbig == 0.0) return best;
  double dt = Fu[2 * big], dn = Fu[2 * big + 1];
  for (int i = 0; i < NU; i++) {
    double cross = Fu[2 * i] * dn - Fu[2 * i + 1] * dt;
    if (fabs(cross) > 1e-12 * nbig * hypot(Fu[2 * i], Fu[2 * i + 1])) return -INFINITY;
  }
  for (int k = 0; k < nb; k++) {
    double k0, kt, kn;
    bisector(p, k, &k0, &kt, &kn);
    double den = kt * dt + kn * dn, num = k0 + kt * F0[0] + kn * F0[1];
    if (den == 0.0) continue;
    double s = -num / den, hs = h_of_F(p, cone, F0[0] + s * dt, F0[1] + s * dn);
    if (hs < best) best = hs;
  }
  return best;
}

static void clipped_command(const rabbit_torque_filter_params *p, const double *u_cmd,
                            double *u_out) {
  double L = finite(p->limit) && p->limit > 0.0 ? p->limit : 0.0;
  for (int i = 0; i < NU; i++) {
    double v = finite(u_cmd[i]) ? u_cmd[i] : 0.0;
    u_out[i] = L > 0.0 ? clampd(v, -L, L) : v;
  }
}

static int bad_input(const rabbit_torque_filter_params *p, const double F0[2], const double Fu[8],
                     const double u_cmd[4]) {
  if (!finite(p->limit) || !finite(p->normal_force_min) || !finite(p->mu_c)) return 1;
  for (int i = 0; i < NU; i++)
    if (!finite(p->weight[i]) || !(p->weight[i] > 0.0) || !finite(u_cmd[i])) return 1;
  for (int i = 0; i < 8; i++)
    if (!finite(Fu[i])) return 1;
  return !finite(F0[0]) || !finite(F0[1]);
}

int rabbit_torque_filter_ex(const rabbit_torque_filter_params *p, const double F0[2],
                            const double Fu[8], const double u_cmd[4], double u_out[4],
                            rabbit_torque_filter_info *info) {
  tf_problem P;
  double u[NU], lambda[NG] = {0, 0, 0}, nu[NU] = {0, 0, 0, 0}, res = 0.0, shift = 0.0;
  int status, iters = 0;
  info->method = RABBIT_TF_METHOD_NONE;
  info->iterations = 0;
  info->active = 0;
  info->t_star = 0.0;
  info->kkt_residual = 0.0;
  for (int j = 0; j < NG; j++) info->lambda[j] = 0.0;
  for (int i = 0; i < NU; i++) info->nu[i] = 0.0;
  if (bad_input(p, F0, Fu, u_cmd)) {
    clipped_command(p, u_cmd, u_out);
    info->violation = NAN;
    return RABBIT_TF_ERROR;
  }
  /* 1. fast path: clip, evaluate F, check (before any set-up) */
  {
    double L = p->limit, ft = F0[0], fn = F0[1];
    int changed = 0;
    for (int i = 0; i < NU; i++) {
      double v = u_cmd[i];
      if (L > 0.0) v = clampd(v, -L, L);
      changed |= v != u_cmd[i];
      u[i] = v;
      ft += Fu[2 * i] * v;
      fn += Fu[2 * i + 1] * v;
    }
    int ok = p->normal_force_min - fn <= 0.0;
    if (p->mu_c > 0.0) ok = ok && ft - p->mu_c * fn <= 0.0 && -ft - p->mu_c * fn <= 0.0;
    if (ok) {
      for (int i = 0; i < NU; i++) {
        nu[i] = -p->weight[i] * (u[i] - u_cmd[i]);
        info->nu[i] = nu[i];
        if (nu[i] != 0.0) info->active |= 1 << (NG + i);
        u_out[i] = u[i];
      }
      info->violation = 0.0;
      info->method = RABBIT_TF_METHOD_FAST;
      return changed ? RABBIT_TF_CLIPPED : RABBIT_TF_INACTIVE;
    }
  }
  setup(&P, p, F0, Fu, u_cmd);

  /* 2. dual active set, certified; 3. else the enumeration */
  status = RABBIT_TF_ACTIVE;
  int method = RABBIT_TF_METHOD_NONE;
  if (!p->force_fallback) {
    int got = solve_dual(&P, 0.0, u, lambda, nu, &res, &iters);
    if (got == 1) method = RABBIT_TF_METHOD_DUAL;
    if (got < 0) {
      int tried = 0;
      if (solve_enumerate(&P, 0.0, u, lambda, nu, &res, &tried)) method = RABBIT_TF_METHOD_ENUMERATE;
      iters += tried;
    }
  } else if (solve_enumerate(&P, 0.0, u, lambda, nu, &res, &iters)) {
    method = RABBIT_TF_METHOD_ENUMERATE;
  }
  if (method == RABBIT_TF_METHOD_NONE) {
    /* infeasible: the lexicographic rule, second stage with b_j + t* */
    double t = min_max_violation(p, F0, Fu, P.L);
    info->t_star = t > 0.0 ? t : 0.0;
    status = t > 0.0 ? RABBIT_TF_INFEASIBLE : RABBIT_TF_ACTIVE;
    double mag = 1.0 + fabs(F0[0]) + fabs(F0[1]) + fabs(p->normal_force_min);
    for (int i = 0; i < 8; i++) mag += fabs(Fu[i]) * (P.L > 0.0 ? P.L : 1.0);
    /* t* is attained: the second stage is feasible, but only just (often one point); if
     * rounding makes the dual method call it infeasible, relax by 1e-14, 1e-12, 1e-10 of the
     * data's magnitude */
    shift = info->t_star;
    for (int attempt = 0; attempt < 4 && !p->force_fallback; attempt++) {
      int it = 0;
      int got = solve_dual(&P, shift, u, lambda, nu, &res, &it);
      iters += it;
      if (got == 1) {
        method = RABBIT_TF_METHOD_DUAL;
        break;
      }
      shift = info->t_star + mag * 1e-14 * pow(100.0, (double)attempt);
    }
    if (method == RABBIT_TF_METHOD_NONE) {
      int tried = 0;
      shift = info->t_star;
      if (solve_enumerate(&P, shift, u, lambda, nu, &res, &tried)) method = RABBIT_TF_METHOD_ENUMERATE;
      iters += tried;
    }
    if (method == RABBIT_TF_METHOD_NONE) {
      clipped_command(p, u_cmd, u_out);
      double v = max_violation(&P, u_out);
      info->violation = v > 0.0 ? v : 0.0;
      info->iterations = iters;
      return RABBIT_TF_FAILED;
    }
  }
  info->method = method;
  double v = max_violation(&P, u);
  info->violation = v > 0.0 ? v : 0.0;
  info->iterations = iters;
  info->kkt_residual = res;
  for (int j = 0; j < NG; j++) {
    info->lambda[j] = lambda[j];
    if (lambda[j] > 0.0) info->active |= 1 << j;
  }
  for (int i = 0; i < NU; i++) {
    info->nu[i] = nu[i];
    if (nu[i] != 0.0) info->active |= 1 << (NG + i);
    u_out[i] = u[i];
  }
  return status;
}

int rabbit_torque_filter(const rabbit_torque_filter_params *p, const double F0[2],
                         const double Fu[8], const double u_cmd[4], double u_out[4],
                         double *violation) {
  rabbit_torque_filter_info info;
  int status = rabbit_torque_filter_ex(p, F0, Fu, u_cmd, u_out, &info);
  if (violation) *violation = info.violation;
  return status;
}
