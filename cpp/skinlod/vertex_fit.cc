#include "skinlod/vertex_fit.hh"

#include "skinlod/pose_kernel.hh"

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

namespace skinlod {

namespace {

using Mat3 = Eigen::Matrix3d;
using V3 = Eigen::Vector3d;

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

// A position step's answer far beyond the edge (reach: three edge lengths from its midpoint) or not
// finite means a nearly singular system; the midpoint is safer.
Vec3 within_reach(const Vec3& v, const Vec3& pa, const Vec3& pb) {
  const Vec3 mid = 0.5 * (pa + pb);
  return !std::isfinite(v[0] + v[1] + v[2]) || (v - mid).norm() > 3.0 * (pb - pa).norm() ? mid : v;
}

double weight_of(const Influences& w, int bone) {
  for (const Influence& inf : w)
    if (inf.bone == bone) return inf.weight;
  return 0.0;
}

// The pose kernels below: see pose_kernel.hh.

// y += a x over n numbers.
SKINLOD_POSE_KERNEL void add_scaled(double a, const double* __restrict x, double* __restrict y, int n) {
  for (int i = 0; i < n; ++i) y[i] += a * x[i];
}

// Per pose j, the 9 numbers the position step sums: the upper triangle of R_j^T Aq_j R_j and
// R_j^T (Aq_j t_j + bq_j), with Mbar_j = [R_j t_j] in `mb` (12 runs of P) and the quadric in `qs`
// (10 runs). Restrict-qualified so that the loop over poses vectorises.
SKINLOD_POSE_KERNEL void position_terms(const double* __restrict mb, const double* __restrict qs, double* __restrict acc, int P) {
  for (int j = 0; j < P; ++j) {
    const double r00 = mb[0 * P + j], r01 = mb[1 * P + j], r02 = mb[2 * P + j], t0 = mb[3 * P + j];
    const double r10 = mb[4 * P + j], r11 = mb[5 * P + j], r12 = mb[6 * P + j], t1 = mb[7 * P + j];
    const double r20 = mb[8 * P + j], r21 = mb[9 * P + j], r22 = mb[10 * P + j], t2 = mb[11 * P + j];
    const double a00 = qs[0 * P + j], a01 = qs[1 * P + j], a02 = qs[2 * P + j], a11 = qs[4 * P + j],
                 a12 = qs[5 * P + j], a22 = qs[7 * P + j];
    const double s00 = a00 * r00 + a01 * r10 + a02 * r20, s01 = a00 * r01 + a01 * r11 + a02 * r21,
                 s02 = a00 * r02 + a01 * r12 + a02 * r22;
    const double s10 = a01 * r00 + a11 * r10 + a12 * r20, s11 = a01 * r01 + a11 * r11 + a12 * r21,
                 s12 = a01 * r02 + a11 * r12 + a12 * r22;
    const double s20 = a02 * r00 + a12 * r10 + a22 * r20, s21 = a02 * r01 + a12 * r11 + a22 * r21,
                 s22 = a02 * r02 + a12 * r12 + a22 * r22;
    acc[0 * P + j] = r00 * s00 + r10 * s10 + r20 * s20;
    acc[1 * P + j] = r00 * s01 + r10 * s11 + r20 * s21;
    acc[2 * P + j] = r00 * s02 + r10 * s12 + r20 * s22;
    acc[3 * P + j] = r01 * s01 + r11 * s11 + r21 * s21;
    acc[4 * P + j] = r01 * s02 + r11 * s12 + r21 * s22;
    acc[5 * P + j] = r02 * s02 + r12 * s12 + r22 * s22;
    const double u0 = a00 * t0 + a01 * t1 + a02 * t2 + qs[3 * P + j];
    const double u1 = a01 * t0 + a11 * t1 + a12 * t2 + qs[6 * P + j];
    const double u2 = a02 * t0 + a12 * t1 + a22 * t2 + qs[8 * P + j];
    acc[6 * P + j] = r00 * u0 + r10 * u1 + r20 * u2;
    acc[7 * P + j] = r01 * u0 + r11 * u1 + r21 * u2;
    acc[8 * P + j] = r02 * u0 + r12 * u1 + r22 * u2;
  }
}

// For one bone: its posed point c_j = M^j [v;1] (3 runs into `c`) and Q_j [c_j; 1] (4 runs into `d`),
// from its matrices `m` (12 runs) and the quadric `qs` (10 runs).
SKINLOD_POSE_KERNEL void bone_terms(const double* __restrict m, const double* __restrict qs, const double v0, const double v1,
                const double v2, double* __restrict c, double* __restrict d, int P) {
  for (int j = 0; j < P; ++j) {
    const double cx = m[0 * P + j] * v0 + m[1 * P + j] * v1 + m[2 * P + j] * v2 + m[3 * P + j];
    const double cy = m[4 * P + j] * v0 + m[5 * P + j] * v1 + m[6 * P + j] * v2 + m[7 * P + j];
    const double cz = m[8 * P + j] * v0 + m[9 * P + j] * v1 + m[10 * P + j] * v2 + m[11 * P + j];
    c[j] = cx;
    c[P + j] = cy;
    c[2 * P + j] = cz;
    d[j] = qs[0 * P + j] * cx + qs[1 * P + j] * cy + qs[2 * P + j] * cz + qs[3 * P + j];
    d[P + j] = qs[1 * P + j] * cx + qs[4 * P + j] * cy + qs[5 * P + j] * cz + qs[6 * P + j];
    d[2 * P + j] = qs[2 * P + j] * cx + qs[5 * P + j] * cy + qs[7 * P + j] * cz + qs[8 * P + j];
    d[3 * P + j] = qs[3 * P + j] * cx + qs[6 * P + j] * cy + qs[8 * P + j] * cz + qs[9 * P + j];
  }
}

// sum_j c_j . d_j (3 runs) + d_j (the 4th run): one entry of the weight Hessian.
SKINLOD_POSE_KERNEL double pair_term(const double* __restrict c, const double* __restrict d, int P) {
  double lanes[4] = {0.0, 0.0, 0.0, 0.0};  // P is a multiple of 4: fixed-order partial sums
  for (int j = 0; j < P; j += 4)
    for (int i = 0; i < 4; ++i)
      lanes[i] += c[j + i] * d[j + i] + c[P + j + i] * d[P + j + i] + c[2 * P + j + i] * d[2 * P + j + i] + d[3 * P + j + i];
  return (lanes[0] + lanes[1]) + (lanes[2] + lanes[3]);
}

}  // namespace

VertexFitter::VertexFitter(const BonePoses& poses, const FitParams& params)
    : poses_(poses), params_(params), n_poses_(poses.n_poses), padded_((poses.n_poses + 3) / 4 * 4) {
  if (params_.max_influences < 1 || params_.max_influences > kMaxBones / 2)
    throw InputError("max_influences must be between 1 and " + std::to_string(kMaxBones / 2));
  pose_runs_.assign(static_cast<std::size_t>(poses.n_bones) * 12 * padded_, 0.0);
  for (int b = 0; b < poses.n_bones; ++b)
    for (int j = 0; j < n_poses_; ++j) {
      const double* m = poses_.matrix(j, b);
      for (int r = 0; r < 12; ++r) pose_runs_[(static_cast<std::size_t>(b) * 12 + r) * padded_ + j] = m[r];
    }
  quadric_soa_.assign(static_cast<std::size_t>(10) * padded_, 0.0);
  posed_scratch_.assign(static_cast<std::size_t>(kMaxBones) * 3 * padded_, 0.0);
  product_scratch_.assign(static_cast<std::size_t>(kMaxBones) * 4 * padded_, 0.0);
  sums_scratch_.assign(static_cast<std::size_t>(9) * padded_, 0.0);
}

void VertexFitter::set_support(const int* bones, int count) {
  support_size_ = count;
  for (int k = 0; k < count; ++k) {
    support_bones_[k] = bones[k];
    support_m_[k] = &pose_runs_[static_cast<std::size_t>(bones[k]) * 12 * padded_];
  }
}

void VertexFitter::load_quadric(const double* Q) {
  for (int j = 0; j < n_poses_; ++j)
    for (int r = 0; r < 10; ++r) quadric_soa_[r * padded_ + j] = Q[10 * j + r];
}

bool VertexFitter::on_support(const Influences& w, BoneVector& alpha) const {
  alpha.setZero(support_size_);
  int k = 0;
  for (const Influence& inf : w) {  // both sorted by bone
    while (k < support_size_ && support_bones_[k] < inf.bone) ++k;
    if (k == support_size_ || support_bones_[k] != inf.bone) return false;
    alpha[k] = inf.weight;
  }
  return true;
}

double VertexFitter::with_attribute(double e, const Vec3& v) const {
  return attribute_ == nullptr ? e : e + quadric_value(attribute_, v);
}

double VertexFitter::error(const double* Q, const Vec3& v, const Influences& w) const {
  double e = 0.0;
  for (int j = 0; j < n_poses_; ++j) e += quadric_value(Q + 10 * j, skin_point(poses_, j, w, v));
  return clean_error(with_attribute(e, v));
}

double VertexFitter::support_error(const Vec3& v, const BoneVector& alpha) const {
  const int P = padded_;
  double* x = posed_scratch_.data();
  double* y = x + P;
  double* z = y + P;
  std::fill(x, x + 3 * P, 0.0);
  for (int k = 0; k < support_size_; ++k) {
    const double a = alpha[k];
    if (a == 0.0) continue;
    const double* m[12];
    for (int r = 0; r < 12; ++r) m[r] = support_entry(k, r);
    for (int j = 0; j < P; ++j) {
      x[j] += a * (m[0][j] * v[0] + m[1][j] * v[1] + m[2][j] * v[2] + m[3][j]);
      y[j] += a * (m[4][j] * v[0] + m[5][j] * v[1] + m[6][j] * v[2] + m[7][j]);
      z[j] += a * (m[8][j] * v[0] + m[9][j] * v[1] + m[10][j] * v[2] + m[11][j]);
    }
  }
  const double* q[10];
  for (int r = 0; r < 10; ++r) q[r] = quadric_entry(r);
  double* per_pose = product_scratch_.data();
  for (int j = 0; j < P; ++j)
    per_pose[j] = q[0][j] * x[j] * x[j] + q[4][j] * y[j] * y[j] + q[7][j] * z[j] * z[j] +
                  2.0 * (q[1][j] * x[j] * y[j] + q[2][j] * x[j] * z[j] + q[5][j] * y[j] * z[j]) +
                  2.0 * (q[3][j] * x[j] + q[6][j] * y[j] + q[8][j] * z[j]) + q[9][j];
  double e = 0.0;
  for (int j = 0; j < P; ++j) e += per_pose[j];
  return clean_error(with_attribute(e, v));
}

// Weights fixed: E is an ordinary quadric of the rest position, sum_j Mbar_j^T Q_j Mbar_j.
Vec3 VertexFitter::position_step(const BoneVector& alpha, const Vec3& ref) const {
  const int P = padded_;
  // Mbar_j = sum_k alpha_k M_k^j, entry by entry over the poses.
  double* mb = product_scratch_.data();  // 12 runs
  std::fill(mb, mb + 12 * P, 0.0);
  for (int k = 0; k < support_size_; ++k) {
    const double a = alpha[k];
    if (a == 0.0) continue;
    add_scaled(a, support_entry(k, 0), mb, 12 * P);
  }
  position_terms(mb, quadric_soa_.data(), sums_scratch_.data(), P);
  const double* acc = sums_scratch_.data();
  double sum[9];
  for (int i = 0; i < 9; ++i) {
    double s = 0.0;
    for (int j = 0; j < P; ++j) s += acc[i * P + j];
    sum[i] = s;
  }
  Mat3 A;
  A << sum[0], sum[1], sum[2], sum[1], sum[3], sum[4], sum[2], sum[4], sum[5];
  V3 b(sum[6], sum[7], sum[8]);
  if (attribute_ != nullptr && params_.attributes_move_position) {
    // The reduced attribute quadric is a quadric of the rest position itself.
    const double* qa = attribute_;
    Mat3 Aq;
    Aq << qa[0], qa[1], qa[2], qa[1], qa[4], qa[5], qa[2], qa[5], qa[7];
    A += Aq;
    b += V3(qa[3], qa[6], qa[8]);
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

// Position fixed: E = alpha^T H alpha, H_kl = sum_j c_kj^T Q_j c_lj with c_kj = [M_k^j [v;1]; 1].
void VertexFitter::weight_hessian(const Vec3& v, BoneMatrix& H) const {
  const int s = support_size_;
  const int P = padded_;
  for (int k = 0; k < s; ++k)
    bone_terms(support_entry(k, 0), quadric_soa_.data(), v[0], v[1], v[2],
               &posed_scratch_[static_cast<std::size_t>(k) * 3 * P], &product_scratch_[static_cast<std::size_t>(k) * 4 * P], P);
  H.resize(s, s);
  for (int k = 0; k < s; ++k) {
    const double* c = &posed_scratch_[static_cast<std::size_t>(k) * 3 * P];
    for (int l = k; l < s; ++l) {
      const double h = pair_term(c, &product_scratch_[static_cast<std::size_t>(l) * 4 * P], P);
      H(k, l) = h;
      H(l, k) = h;
    }
  }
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

double VertexFitter::alternate(const Vec3& pa, const Influences& wa, const Vec3& pb,
                               const Influences& wb, Vec3& v, BoneVector& alpha, int& rounds,
                               bool hold_position) const {
  const bool solve_weights = params_.weights == WeightMode::Solve && support_size_ > 1;
  Vec3 best_v = v;
  BoneVector best_alpha = alpha;
  double best = std::numeric_limits<double>::infinity();
  BoneMatrix H;
  for (int r = 0; r < params_.max_rounds; ++r) {
    ++rounds;
    Vec3 nv = v;
    if (!hold_position) {
      nv = within_reach(position_step(alpha, v), pa, pb);
    }
    BoneVector na = alpha;
    double e;
    if (solve_weights) {
      weight_hessian(nv, H);
      const double mean_diag = H.trace() / support_size_;
      const double lambda = mean_diag > 0.0 ? params_.weight_regularization * mean_diag : 1.0;
      solve_simplex_qp(H, edge_interpolation(nv, pa, wa, pb, wb), lambda, na);
      e = clean_error(with_attribute(na.dot(H * na), nv));  // E(nv, na) exactly: H was built at nv
    } else if (params_.weights == WeightMode::Interpolate) {
      na = edge_interpolation(nv, pa, wa, pb, wb);
      zero_all_but_largest(na, params_.max_influences);
      e = support_error(nv, na);
    } else {
      e = support_error(nv, na);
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
    if (params_.weights == WeightMode::Solve && !solve_weights) break;  // one bone: likewise
    if (hold_position) break;                           // position fixed: one weight step is exact
    if (r > 0 && !(previous - e > params_.tolerance * previous)) break;
  }
  v = best_v;
  alpha = best_alpha;
  return best;
}

Influences influences_of(const BoneVector& alpha, const int* bones, int n) {
  Influences out;
  double sum = 0.0;
  for (int k = 0; k < n; ++k)
    if (alpha[k] > 1e-12) sum += alpha[k];
  for (int k = 0; k < n; ++k)
    if (alpha[k] > 1e-12) out.push_back({bones[k], alpha[k] / sum});
  return out;
}

Influences VertexFitter::support_influences(const BoneVector& alpha) const {
  return influences_of(alpha, support_bones_, support_size_);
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

BoneVector VertexFitter::set_union_support(const Influences& wa, const Influences& wb) {
  // The union of the endpoints' bones (sorted). Above kMaxBones keep the heaviest.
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
  return alpha;
}

double VertexFitter::first_guess(const double* Q, const Vec3& pa, const Influences& wa, const Vec3& pb,
                                 const Influences& wb, int fixed, const double* attribute) {
  struct Scope {  // the attribute quadric takes part in this call's errors only
    const double*& slot;
    ~Scope() { slot = nullptr; }
  } scope{attribute_};
  attribute_ = attribute;
  const BoneVector alpha = set_union_support(wa, wb);
  load_quadric(Q);
  if (fixed >= 0) return support_error(fixed == 0 ? pa : pb, alpha);
  return support_error(within_reach(position_step(alpha, 0.5 * (pa + pb)), pa, pb), alpha);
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

  BoneVector alpha = set_union_support(wa, wb);
  load_quadric(Q);
  const int count = support_size_;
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
  // The endpoints with their own weights, the fallback candidates (see the end), while the support
  // still holds all their bones.
  const double infinity = std::numeric_limits<double>::infinity();
  auto endpoint_error = [&](const Vec3& p, const Influences& w) {
    BoneVector own;
    return on_support(w, own) ? support_error(p, own) : error(Q, p, w);
  };
  const double ea = fixed == 1 ? infinity : endpoint_error(pa, wa), eb = fixed == 0 ? infinity : endpoint_error(pb, wb);

  const int cap = params_.max_influences;
  if (params_.weights != WeightMode::Solve && count > cap) keep_largest(alpha, cap);
  out.error = alternate(pa, wa, pb, wb, v, alpha, out.rounds, hold);

  // Influence cap: minimise, keep the n largest, minimise again on those.
  int nonzero = 0;
  for (int k = 0; k < support_size_; ++k) nonzero += alpha[k] > 1e-12;
  if (nonzero > cap) {
    keep_largest(alpha, cap);
    out.error = alternate(pa, wa, pb, wb, v, alpha, out.rounds, hold);
  }
  out.position = v;
  out.weights = support_influences(alpha);
  // E is quartic in (v, alpha) jointly, so alternation can stop in a poor local minimum; keeping an
  // endpoint with its own weights is always a candidate, and the merged vertex is never worse.
  // A held position leaves only that endpoint as the candidate.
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
    load_quadric(Q);
    BoneMatrix H;
    weight_hessian(p, H);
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
  load_quadric(Q);  // the kernels read the quadric from the fitter's pose-major copy
  auto solve = [&] {
    if (support_size_ < 2) return;
    BoneMatrix H;
    weight_hessian(p, H);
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
