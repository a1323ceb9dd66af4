#include "skinlod/vertex_fit.hh"

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

namespace skinlod {

namespace {

using Mat3 = Eigen::Matrix3d;
using V3 = Eigen::Vector3d;
using Mat4 = Eigen::Matrix4d;

Mat4 quadric_matrix(const double* q) {
  Mat4 m;
  m << q[0], q[1], q[2], q[3],
       q[1], q[4], q[5], q[6],
       q[2], q[5], q[7], q[8],
       q[3], q[6], q[8], q[9];
  return m;
}

// [x;1]^T Q [x;1]
double quadric_value(const double* q, const Vec3& x) {
  return q[0] * x[0] * x[0] + q[4] * x[1] * x[1] + q[7] * x[2] * x[2] +
         2.0 * (q[1] * x[0] * x[1] + q[2] * x[0] * x[2] + q[5] * x[1] * x[2]) +
         2.0 * (q[3] * x[0] + q[6] * x[1] + q[8] * x[2]) + q[9];
}

// E is a sum of weighted squared distances, >= 0 in exact arithmetic. Round-off makes it slightly
// negative on flat regions (a negative priority reads as an illegal collapse in the decimater, which
// parked most edges of a tilted plane), and overflow (huge coordinates) makes it NaN, which must not
// read as a free collapse: negative -> 0, NaN -> infinity.
inline double clean_error(double e) {
  return e >= 0.0 ? e : (e < 0.0 ? 0.0 : std::numeric_limits<double>::infinity());
}

double weight_of(const Influences& w, int bone) {
  for (const Influence& inf : w)
    if (inf.bone == bone) return inf.weight;
  return 0.0;
}

}  // namespace

VertexFitter::VertexFitter(const BonePoses& poses, const FitParams& params)
    : poses_(poses), params_(params), n_poses_(poses.n_poses) {
  if (params_.max_influences < 1 || params_.max_influences > kMaxBones / 2)
    throw InputError("max_influences must be between 1 and " + std::to_string(kMaxBones / 2));
  support_m_.resize(static_cast<std::size_t>(kMaxBones) * n_poses_ * 12);
  stacked_c_.resize(4 * n_poses_, kMaxBones);
  stacked_qc_.resize(4 * n_poses_, kMaxBones);
}

void VertexFitter::set_support(const int* bones, int count) {
  support_size_ = count;
  for (int k = 0; k < count; ++k) {
    support_bones_[k] = bones[k];
    for (int j = 0; j < n_poses_; ++j)
      std::copy_n(poses_.matrix(j, bones[k]), 12, &support_m_[(k * n_poses_ + j) * 12]);
  }
}

double VertexFitter::with_attribute(double e, const Vec3& v) const {
  return attribute_ == nullptr ? e : e + quadric_value(attribute_, v);
}

double VertexFitter::error(const double* Q, const Vec3& v, const Influences& w) const {
  double e = 0.0;
  for (int j = 0; j < n_poses_; ++j) e += quadric_value(Q + 10 * j, skin_point(poses_, j, w, v));
  return clean_error(with_attribute(e, v));
}

double VertexFitter::support_error(const double* Q, const Vec3& v, const BoneVector& alpha) const {
  double e = 0.0;
  for (int j = 0; j < n_poses_; ++j) {
    Vec3 x(0, 0, 0);
    for (int k = 0; k < support_size_; ++k) {
      if (alpha[k] == 0.0) continue;
      const double* m = support_matrix(k, j);
      x[0] += alpha[k] * (m[0] * v[0] + m[1] * v[1] + m[2] * v[2] + m[3]);
      x[1] += alpha[k] * (m[4] * v[0] + m[5] * v[1] + m[6] * v[2] + m[7]);
      x[2] += alpha[k] * (m[8] * v[0] + m[9] * v[1] + m[10] * v[2] + m[11]);
    }
    e += quadric_value(Q + 10 * j, x);
  }
  return clean_error(with_attribute(e, v));
}

// Weights fixed: E is an ordinary quadric of the rest position, sum_j Mbar_j^T Q_j Mbar_j.
Vec3 VertexFitter::position_step(const double* Q, const BoneVector& alpha, const Vec3& ref) const {
  Mat3 A = Mat3::Zero();
  V3 b = V3::Zero();
  for (int j = 0; j < n_poses_; ++j) {
    Eigen::Matrix<double, 3, 4, Eigen::RowMajor> M = Eigen::Matrix<double, 3, 4, Eigen::RowMajor>::Zero();
    for (int k = 0; k < support_size_; ++k)
      if (alpha[k] != 0.0)
        M += alpha[k] * Eigen::Map<const Eigen::Matrix<double, 3, 4, Eigen::RowMajor>>(support_matrix(k, j));
    const double* q = Q + 10 * j;
    Mat3 Aq;
    Aq << q[0], q[1], q[2], q[1], q[4], q[5], q[2], q[5], q[7];
    const V3 bq(q[3], q[6], q[8]);
    const Mat3 R = M.leftCols<3>();
    const V3 t = M.col(3);
    const Mat3 AqR = Aq * R;
    A.noalias() += R.transpose() * AqR;
    b.noalias() += R.transpose() * (Aq * t + bq);
  }
  if (attribute_ != nullptr && params_.attributes_move_position) {
    // The reduced attribute quadric is a quadric of the rest position itself.
    const double* q = attribute_;
    Mat3 Aq;
    Aq << q[0], q[1], q[2], q[1], q[4], q[5], q[2], q[5], q[7];
    A += Aq;
    b += V3(q[3], q[6], q[8]);
  }
  // Rank-revealing solve about the reference point: flat or cylindrical regions leave directions
  // unconstrained, and there the vertex stays where the reference puts it.
  const V3 r(ref[0], ref[1], ref[2]);
  const V3 rhs = -(A * r + b);
  Eigen::SelfAdjointEigenSolver<Mat3> eig;
  eig.computeDirect(A);
  const V3& lam = eig.eigenvalues();
  const double lmax = lam.cwiseAbs().maxCoeff();
  V3 delta = V3::Zero();
  if (lmax > 0.0 && std::isfinite(lmax)) {
    for (int i = 0; i < 3; ++i) {
      if (lam[i] > params_.placement_rank_tolerance * lmax) {
        const V3 u = eig.eigenvectors().col(i);
        delta += u * (u.dot(rhs) / lam[i]);
      }
    }
  }
  const V3 v = r + delta;
  return Vec3(v[0], v[1], v[2]);
}

// Position fixed: E = alpha^T H alpha, H = sum_j A_j^T Q_j A_j, A_j = [M_k^j [v;1] ; 1]_k.
// The poses are stacked so that H is one matrix product (4P x s)^T (4P x s).
void VertexFitter::weight_hessian(const double* Q, const Vec3& v, BoneMatrix& H) const {
  const int s = support_size_;
  const int rows = 4 * n_poses_;
  auto C = stacked_c_.topLeftCorner(rows, s);
  auto D = stacked_qc_.topLeftCorner(rows, s);
  for (int j = 0; j < n_poses_; ++j) {
    for (int k = 0; k < s; ++k) {
      const double* m = support_matrix(k, j);
      C(4 * j, k) = m[0] * v[0] + m[1] * v[1] + m[2] * v[2] + m[3];
      C(4 * j + 1, k) = m[4] * v[0] + m[5] * v[1] + m[6] * v[2] + m[7];
      C(4 * j + 2, k) = m[8] * v[0] + m[9] * v[1] + m[10] * v[2] + m[11];
      C(4 * j + 3, k) = 1.0;
    }
    D.middleRows<4>(4 * j).noalias() = quadric_matrix(Q + 10 * j) * C.middleRows<4>(4 * j);
  }
  H.resize(s, s);
  H.noalias() = C.transpose() * D;
}

// Regularisation target: the endpoints' weights interpolated at v's place along the edge.
BoneVector VertexFitter::edge_interpolation(const Vec3& v, const Vec3& pa, const Influences& wa,
                                            const Vec3& pb, const Influences& wb) const {
  const Vec3 e = pb - pa;
  const double len2 = e.sqrnorm();
  double t = len2 > 0.0 ? ((v - pa) | e) / len2 : 0.5;
  t = std::clamp(t, 0.0, 1.0);
  BoneVector target(support_size_);
  for (int k = 0; k < support_size_; ++k)
    target[k] = (1.0 - t) * weight_of(wa, support_bones_[k]) + t * weight_of(wb, support_bones_[k]);
  const double sum = target.sum();
  if (sum > 0.0)
    target /= sum;
  else
    target.setConstant(1.0 / support_size_);
  return target;
}

double VertexFitter::alternate(const double* Q, const Vec3& pa, const Influences& wa, const Vec3& pb,
                               const Influences& wb, Vec3& v, BoneVector& alpha, int& rounds,
                               bool hold_position) const {
  const Vec3 mid = 0.5 * (pa + pb);
  const double reach = 3.0 * (pb - pa).norm();
  const bool solve_weights = params_.weights == WeightMode::Solve && support_size_ > 1;
  Vec3 best_v = v;
  BoneVector best_alpha = alpha;
  double best = std::numeric_limits<double>::infinity();
  BoneMatrix H;
  for (int r = 0; r < params_.max_rounds; ++r) {
    ++rounds;
    Vec3 nv = v;
    if (!hold_position) {
      nv = position_step(Q, alpha, v);
      // A position far beyond the edge means a nearly singular system; the midpoint is safer.
      if (!std::isfinite(nv[0] + nv[1] + nv[2]) || (nv - mid).norm() > reach) nv = mid;
    }
    BoneVector na = alpha;
    double e;
    if (solve_weights) {
      weight_hessian(Q, nv, H);
      const double mean_diag = H.trace() / support_size_;
      const double lambda = mean_diag > 0.0 ? params_.weight_regularization * mean_diag : 1.0;
      solve_simplex_qp(H, edge_interpolation(nv, pa, wa, pb, wb), lambda, na);
      e = clean_error(with_attribute(na.dot(H * na), nv));  // E(nv, na) exactly: H was built at nv
    } else if (params_.weights == WeightMode::Interpolate) {
      na = edge_interpolation(nv, pa, wa, pb, wb);
      zero_all_but_largest(na, params_.max_influences);
      e = support_error(Q, nv, na);
    } else {
      e = support_error(Q, nv, na);
    }
    v = nv;
    alpha = na;
    const double previous = best;
    if (e < best) {
      best = e;
      best_v = nv;
      best_alpha = na;
    }
    if (params_.weights == WeightMode::Endpoint) break;  // weights fixed: one position step is exact
    if (hold_position) break;                           // position fixed: one weight step is exact
    if (r > 0 && !(previous - e > params_.tolerance * previous)) break;
  }
  v = best_v;
  alpha = best_alpha;
  return best;
}

Influences VertexFitter::support_influences(const BoneVector& alpha) const {
  Influences out;
  double sum = 0.0;
  for (int k = 0; k < support_size_; ++k)
    if (alpha[k] > 1e-12) sum += alpha[k];
  for (int k = 0; k < support_size_; ++k)
    if (alpha[k] > 1e-12) out.push_back({support_bones_[k], alpha[k] / sum});
  return out;
}

void VertexFitter::zero_all_but_largest(BoneVector& alpha, int n) {
  const int size = static_cast<int>(alpha.size());
  if (size <= n) return;
  int order[kMaxBones];
  std::iota(order, order + size, 0);
  std::partial_sort(order, order + n, order + size, [&](int x, int y) { return alpha[x] > alpha[y]; });
  for (int i = n; i < size; ++i) alpha[order[i]] = 0.0;
  alpha /= alpha.sum();
}

void VertexFitter::keep_largest(BoneVector& alpha, int n) {
  int order[kMaxBones];
  std::iota(order, order + support_size_, 0);
  std::partial_sort(order, order + n, order + support_size_,
                    [&](int x, int y) { return alpha[x] > alpha[y]; });
  std::sort(order, order + n);  // keep bones ascending
  int bones[kMaxBones];
  BoneVector kept(n);
  for (int i = 0; i < n; ++i) {
    bones[i] = support_bones_[order[i]];
    kept[i] = alpha[order[i]];
  }
  const double sum = kept.sum();
  if (sum > 0.0)
    kept /= sum;
  else
    kept.setConstant(1.0 / n);
  set_support(bones, n);
  alpha = kept;
}

VertexFit VertexFitter::fit(const double* Q, const Vec3& pa, const Influences& wa, const Vec3& pb,
                            const Influences& wb, int fixed, const double* attribute) {
  // The attribute quadric takes part in every error of this call (a scope guard clears it again).
  struct Scope {
    const double*& slot;
    ~Scope() { slot = nullptr; }
  } scope{attribute_};
  attribute_ = attribute;
  VertexFit out = fit_geometry_and_attributes(Q, pa, wa, pb, wb, fixed);
  if (attribute_ != nullptr) out.attribute_error = std::max(0.0, quadric_value(attribute_, out.position));
  return out;
}

VertexFit VertexFitter::fit_geometry_and_attributes(const double* Q, const Vec3& pa, const Influences& wa,
                                                    const Vec3& pb, const Influences& wb, int fixed) {
  VertexFit out;
  if (fixed >= 0 && params_.placement == Placement::Endpoint) {
    // Halfedge collapse onto the one endpoint allowed to stay.
    out.position = fixed == 0 ? pa : pb;
    out.weights = fixed == 0 ? wa : wb;
    out.error = error(Q, out.position, out.weights);
    return out;
  }
  if (params_.placement == Placement::Endpoint) {
    // Halfedge collapse onto the better endpoint (with its weights, or solved weights there).
    const double ea = error(Q, pa, wa);
    const double eb = error(Q, pb, wb);
    out.position = ea <= eb ? pa : pb;
    out.weights = ea <= eb ? wa : wb;
    out.error = std::min(ea, eb);
    return out;
  }

  // Support: the union of the endpoints' bones (sorted). Above kMaxBones keep the heaviest.
  int bones[2 * kMaxBones];
  int count = 0;
  for (const Influence& inf : wa) bones[count++] = inf.bone;
  for (const Influence& inf : wb) bones[count++] = inf.bone;
  std::sort(bones, bones + count);
  count = static_cast<int>(std::unique(bones, bones + count) - bones);
  if (count > kMaxBones) {
    std::sort(bones, bones + count, [&](int x, int y) {
      return weight_of(wa, x) + weight_of(wb, x) > weight_of(wa, y) + weight_of(wb, y);
    });
    count = kMaxBones;
    std::sort(bones, bones + count);
  }
  set_support(bones, count);

  BoneVector alpha(count);
  for (int k = 0; k < count; ++k) alpha[k] = 0.5 * (weight_of(wa, bones[k]) + weight_of(wb, bones[k]));
  alpha /= alpha.sum();
  const bool hold = fixed >= 0;
  Vec3 v = hold ? (fixed == 0 ? pa : pb) : 0.5 * (pa + pb);
  if (hold && params_.weights != WeightMode::Solve) {
    // Interpolated weights at an endpoint are that endpoint's own.
    const Influences& w = fixed == 0 ? wa : wb;
    out.position = v;
    out.weights = w;
    out.error = error(Q, v, w);
    return out;
  }

  const int cap = params_.max_influences;
  if (params_.weights != WeightMode::Solve && count > cap) keep_largest(alpha, cap);
  out.error = alternate(Q, pa, wa, pb, wb, v, alpha, out.rounds, hold);

  // Influence cap: minimise, keep the n largest, minimise again on those.
  int nonzero = 0;
  for (int k = 0; k < support_size_; ++k) nonzero += alpha[k] > 1e-12;
  if (nonzero > cap) {
    keep_largest(alpha, cap);
    out.error = alternate(Q, pa, wa, pb, wb, v, alpha, out.rounds, hold);
  }
  out.position = v;
  out.weights = support_influences(alpha);
  // E is quartic in (v, alpha) jointly, so alternation can stop in a poor local minimum; keeping an
  // endpoint with its own weights is always a candidate, and the merged vertex is never worse.
  // A held position leaves only that endpoint as the candidate.
  const double inf = std::numeric_limits<double>::infinity();
  const double ea = fixed == 1 ? inf : error(Q, pa, wa), eb = fixed == 0 ? inf : error(Q, pb, wb);
  if (std::min(ea, eb) < out.error) {
    out.position = ea <= eb ? pa : pb;
    out.weights = ea <= eb ? wa : wb;
    out.error = std::min(ea, eb);
  }
  return out;
}

Influences VertexFitter::cap_weights(const double* Q, const Vec3& p, const Influences& w) {
  const int cap = params_.max_influences;
  if (static_cast<int>(w.size()) <= cap) return w;
  // Above the solver's size the heaviest kMaxBones take part (w is sorted by bone, not by weight).
  Influences heaviest;
  const Influences* from = &w;
  if (static_cast<int>(w.size()) > kMaxBones) {
    heaviest = w;
    std::partial_sort(heaviest.begin(), heaviest.begin() + kMaxBones, heaviest.end(),
                      [](const Influence& x, const Influence& y) { return x.weight > y.weight; });
    heaviest.resize(kMaxBones);
    std::sort(heaviest.begin(), heaviest.end(), [](const Influence& x, const Influence& y) { return x.bone < y.bone; });
    from = &heaviest;
  }
  int bones[kMaxBones];
  const int count = static_cast<int>(from->size());
  BoneVector alpha(count);
  for (int k = 0; k < count; ++k) {
    bones[k] = (*from)[k].bone;
    alpha[k] = (*from)[k].weight;
  }
  set_support(bones, count);
  keep_largest(alpha, cap);
  if (params_.weights == WeightMode::Solve) {
    BoneMatrix H;
    weight_hessian(Q, p, H);
    const double mean_diag = H.trace() / support_size_;
    const double lambda = mean_diag > 0.0 ? params_.weight_regularization * mean_diag : 1.0;
    // Pruned weights are the regularisation target: the solve only moves them where it pays.
    const BoneVector target = alpha;
    solve_simplex_qp(H, target, lambda, alpha);
  }
  return support_influences(alpha);
}

Influences VertexFitter::solve_weights(const double* Q, const Vec3& p, const int* bones, const double* target,
                                       int count) {
  set_support(bones, count);
  BoneVector alpha(count), goal(count);
  for (int k = 0; k < count; ++k) alpha[k] = goal[k] = target[k];
  auto solve = [&] {
    if (support_size_ < 2) return;
    BoneMatrix H;
    weight_hessian(Q, p, H);
    const double mean_diag = H.trace() / support_size_;
    const double lambda = mean_diag > 0.0 ? params_.weight_regularization * mean_diag : 1.0;
    solve_simplex_qp(H, goal, lambda, alpha);
  };
  solve();
  int nonzero = 0;
  for (int k = 0; k < support_size_; ++k) nonzero += alpha[k] > 1e-12;
  if (nonzero > params_.max_influences) {
    // The cap as in fit(): keep the n largest, minimise again on those (target restricted alike).
    keep_largest(alpha, params_.max_influences);
    goal.resize(support_size_);
    double sum = 0.0;
    for (int k = 0; k < support_size_; ++k) {
      int i = 0;
      while (bones[i] != support_bones_[k]) ++i;
      goal[k] = target[i];
      sum += goal[k];
    }
    if (sum > 0.0)
      goal /= sum;
    else
      goal = alpha;
    solve();
  }
  return support_influences(alpha);
}

}  // namespace skinlod
