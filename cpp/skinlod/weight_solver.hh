// Active-set solver for the skin-weight step of the method:
//   min  a^T H a + lambda |a - a0|^2   subject to  sum(a) = 1,  a >= 0.
// H is symmetric positive semi-definite (singular when bones move alike); lambda > 0 makes the
// problem strictly convex, so the answer is unique.
#pragma once

#include <Eigen/Core>

namespace skinlod {

// The union of two vertices' bones stays small (rarely above 16); a fixed upper bound keeps the
// solver free of heap allocations in the decimater's inner loop.
constexpr int kMaxBones = 64;

using BoneVector = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, kMaxBones, 1>;
using BoneMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kMaxBones, kMaxBones>;

struct WeightSolveStats {
  int iterations = 0;
  bool converged = false;
};

// Solves the QP above by a primal active-set method (KKT system on the free set, add the blocking
// bound, drop the most negative multiplier). `a` is the starting point on input (must be feasible:
// non-negative, summing to one) and the minimiser on output. `a0` is the regularisation target.
WeightSolveStats solve_simplex_qp(const BoneMatrix& H, const BoneVector& a0, double lambda,
                                  BoneVector& a);

}  // namespace skinlod
