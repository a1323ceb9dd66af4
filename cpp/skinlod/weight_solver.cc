#include "skinlod/weight_solver.hh"

#include <cmath>
#include <limits>

namespace skinlod {

namespace {

// Cholesky factor (lower, row-major n x n in `l`) of the symmetric matrix in `a`; false unless
// positive definite. Written out for the solver's small sizes: Eigen's dynamic-size LLT costs more
// in setup than in arithmetic here.
bool cholesky(const double* a, int n, double* l) {
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j <= i; ++j) {
      double sum = a[i * n + j];
      for (int k = 0; k < j; ++k) sum -= l[i * n + k] * l[j * n + k];
      if (i == j) {
        if (!(sum > 0.0)) return false;
        l[i * n + i] = std::sqrt(sum);
      } else {
        l[i * n + j] = sum / l[j * n + j];
      }
    }
  }
  return true;
}

// Solves L L^T x = b in place.
void cholesky_solve(const double* l, int n, double* x) {
  for (int i = 0; i < n; ++i) {
    double sum = x[i];
    for (int k = 0; k < i; ++k) sum -= l[i * n + k] * x[k];
    x[i] = sum / l[i * n + i];
  }
  for (int i = n - 1; i >= 0; --i) {
    double sum = x[i];
    for (int k = i + 1; k < n; ++k) sum -= l[k * n + i] * x[k];
    x[i] = sum / l[i * n + i];
  }
}

// Minimiser of 1/2 x^T G x + g^T x subject to sum(x) = 1 over the free indices, others zero.
// Returns false if the reduced KKT system cannot be solved (it always can when G is SPD).
bool solve_equality_qp(const BoneMatrix& G, const BoneVector& g, const bool* fixed, int n,
                       BoneVector& x, double& mu) {
  int free_idx[kMaxBones];
  int nf = 0;
  for (int i = 0; i < n; ++i)
    if (!fixed[i]) free_idx[nf++] = i;
  if (nf == 0) return false;
  double gf[kMaxBones * kMaxBones], lf[kMaxBones * kMaxBones];
  for (int r = 0; r < nf; ++r)
    for (int c = 0; c < nf; ++c) gf[r * nf + c] = G(free_idx[r], free_idx[c]);
  if (!cholesky(gf, nf, lf)) return false;
  // x_f = G^-1(-g) - mu G^-1 1, with mu fixed by sum(x_f) = 1.
  double y1[kMaxBones], y2[kMaxBones];
  for (int r = 0; r < nf; ++r) {
    y1[r] = -g[free_idx[r]];
    y2[r] = 1.0;
  }
  cholesky_solve(lf, nf, y1);
  cholesky_solve(lf, nf, y2);
  double s1 = 0.0, s2 = 0.0;
  for (int r = 0; r < nf; ++r) {
    s1 += y1[r];
    s2 += y2[r];
  }
  if (!(s2 > 0)) return false;
  mu = (s1 - 1.0) / s2;
  x.setZero(n);
  for (int r = 0; r < nf; ++r) x[free_idx[r]] = y1[r] - mu * y2[r];
  return true;
}

}  // namespace

WeightSolveStats solve_simplex_qp(const BoneMatrix& H, const BoneVector& a0, double lambda,
                                  BoneVector& a) {
  const int n = static_cast<int>(a.size());
  WeightSolveStats stats;
  if (n == 1) {
    a[0] = 1.0;
    stats.converged = true;
    return stats;
  }
  // Objective scaled by 1/2: 1/2 a^T G a + g^T a with G = H + lambda I, g = -lambda a0.
  BoneMatrix G = H;
  G.diagonal().array() += lambda;
  const BoneVector g = -lambda * a0;

  bool fixed[kMaxBones];
  for (int i = 0; i < n; ++i) fixed[i] = !(a[i] > 0.0);

  const int max_iterations = 4 * n + 20;
  BoneVector target(n);
  double mu = 0.0;
  for (stats.iterations = 1; stats.iterations <= max_iterations; ++stats.iterations) {
    if (!solve_equality_qp(G, g, fixed, n, target, mu)) break;
    BoneVector step = target - a;
    if (step.lpNorm<Eigen::Infinity>() <= 1e-13) {
      // Stationary on the working set: a bound may be released if its multiplier is negative.
      const BoneVector grad = G * a + g;
      int release = -1;
      // Relative to the gradient's scale: H scales with the fourth power of the mesh's size, and an
      // absolute floor stopped tiny-scaled problems at their starting point.
      double most_negative = -1e-12 * grad.lpNorm<Eigen::Infinity>();
      for (int i = 0; i < n; ++i) {
        if (!fixed[i]) continue;
        const double nu = grad[i] + mu;
        if (nu < most_negative) {
          most_negative = nu;
          release = i;
        }
      }
      if (release < 0) {
        stats.converged = true;
        break;
      }
      fixed[release] = false;
      continue;
    }
    // Longest feasible step towards the equality-constrained minimiser.
    double t = 1.0;
    int blocking = -1;
    for (int i = 0; i < n; ++i) {
      if (fixed[i] || step[i] >= 0.0) continue;
      const double ti = -a[i] / step[i];
      if (ti < t) {
        t = ti;
        blocking = i;
      }
    }
    a += t * step;
    if (blocking >= 0) {
      a[blocking] = 0.0;
      fixed[blocking] = true;
    }
  }
  // Clean up round-off: exact zeros on the bounds, exact sum of one.
  for (int i = 0; i < n; ++i)
    if (fixed[i] || a[i] < 0.0) a[i] = 0.0;
  const double sum = a.sum();
  if (sum > 0.0) a /= sum;
  return stats;
}

}  // namespace skinlod
