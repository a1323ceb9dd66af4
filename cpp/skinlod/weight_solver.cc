#include "skinlod/weight_solver.hh"

#include <Eigen/Cholesky>

#include <cmath>
#include <limits>

namespace skinlod {

namespace {

// Minimiser of 1/2 x^T G x + g^T x subject to sum(x) = 1 over the free indices, others zero.
// Returns false if the reduced KKT system cannot be solved (it always can when G is SPD).
bool solve_equality_qp(const BoneMatrix& G, const BoneVector& g, const bool* fixed, int n,
                       BoneVector& x, double& mu) {
  int free_idx[kMaxBones];
  int nf = 0;
  for (int i = 0; i < n; ++i)
    if (!fixed[i]) free_idx[nf++] = i;
  if (nf == 0) return false;
  BoneMatrix Gf(nf, nf);
  BoneVector gf(nf);
  for (int r = 0; r < nf; ++r) {
    gf[r] = g[free_idx[r]];
    for (int c = 0; c < nf; ++c) Gf(r, c) = G(free_idx[r], free_idx[c]);
  }
  Eigen::LLT<BoneMatrix> llt(Gf);
  if (llt.info() != Eigen::Success) return false;
  // x_f = G^-1(-g) - mu G^-1 1, with mu fixed by sum(x_f) = 1.
  BoneVector y1 = llt.solve(-gf);
  BoneVector y2 = llt.solve(BoneVector::Ones(nf));
  const double s2 = y2.sum();
  if (!(s2 > 0)) return false;
  mu = (y1.sum() - 1.0) / s2;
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
