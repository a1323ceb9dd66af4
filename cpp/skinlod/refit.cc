#include "skinlod/refit.hh"

#include "skinlod/posed_flips.hh"

#include <Eigen/IterativeLinearSolvers>
#include <Eigen/LU>
#include <Eigen/SparseCore>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <chrono>
#include <cmath>
#include <limits>
#include <numeric>

namespace skinlod {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
// Bones of less than this share of a vertex's prior (the original's weights over the surface it stands
// for) are left out of it.
constexpr double kPriorShare = 0.01;
// A vertex slid along its curve goes back onto the original's wall edges only where that is nearer than
// this fraction of its slide (else another curve passes near, and it stays).
constexpr double kCurveSnap = 0.25;
// The weight across the curve of a vertex that slides along one, relative to its data.
constexpr double kStiff = 1e6;
// Halvings of a vertex's step before it is undone, when a face around it would flip.
constexpr int kHalvings = 4;

inline std::uint64_t mix64(std::uint64_t x) {  // splitmix64's finaliser
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}
inline double unit(std::uint64_t h) { return static_cast<double>(h >> 11) * 0x1.0p-53; }

inline Vec3 point(const std::vector<double>& v, std::int64_t i) { return Vec3(v[3 * i], v[3 * i + 1], v[3 * i + 2]); }

// body(thread, begin, end) over [0, n) in chunks of a fixed size on the pool's threads: what a chunk
// computes does not depend on the number of threads.
template <class F>
void parallel_chunks(WorkerPool* pool, std::size_t n, std::size_t chunk, F&& body) {
  const std::size_t chunks = (n + chunk - 1) / chunk;
  if (pool == nullptr || pool->size() == 1 || chunks <= 1) {
    for (std::size_t c = 0; c < chunks; ++c) body(0, c * chunk, std::min(n, (c + 1) * chunk));
    return;
  }
  pool->run(static_cast<int>(chunks), [&](int thread, int c) {
    body(thread, static_cast<std::size_t>(c) * chunk, std::min(n, static_cast<std::size_t>(c + 1) * chunk));
  });
}

// A point of a face: the face and its barycentric coordinates (corner order of the face's row).
struct FacePoint {
  int face;
  double bary[3];
};

// Area-uniform samples of a mesh whose faces have `areas`, `density` per unit area: face f gets
// floor(area_f x density + u_f) of them (u_f uniform in [0, 1): the expected count is exact, and the
// samples of a lower density are mostly those of a higher one). Seeded by `salt`, the same every run.
std::vector<FacePoint> area_samples(const std::vector<double>& areas, double density, std::uint64_t salt) {
  std::vector<FacePoint> out;
  std::size_t total = 0;
  std::vector<std::uint32_t> count(areas.size());
  for (std::size_t f = 0; f < areas.size(); ++f) {
    const double expected = areas[f] * density;
    const double n = std::floor(expected + unit(mix64(salt ^ (0x100000001B3ull * (f + 1)))));
    count[f] = expected > 0.0 && std::isfinite(n) ? static_cast<std::uint32_t>(std::min(n, 1e6)) : 0u;
    total += count[f];
  }
  out.reserve(total);
  for (std::size_t f = 0; f < areas.size(); ++f)
    for (std::uint32_t k = 0; k < count[f]; ++k) {
      const std::uint64_t h = mix64(salt + 0x9E3779B97F4A7C15ull * (f + 1) + k);
      const double r = std::sqrt(unit(h)), s = unit(mix64(h));
      out.push_back({static_cast<int>(f), {1.0 - r, r * (1.0 - s), r * s}});
    }
  return out;
}

// Eigen's preconditioner interface over the inverses of the 3 x 3 diagonal blocks (set after compute()).
struct BlockJacobi {
  using StorageIndex = int;
  enum { ColsAtCompileTime = Eigen::Dynamic, MaxColsAtCompileTime = Eigen::Dynamic };
  BlockJacobi() = default;
  template <class M>
  explicit BlockJacobi(const M&) {}
  template <class M>
  BlockJacobi& analyzePattern(const M&) { return *this; }
  template <class M>
  BlockJacobi& factorize(const M&) { return *this; }
  template <class M>
  BlockJacobi& compute(const M&) { return *this; }
  Eigen::VectorXd solve(const Eigen::VectorXd& b) const {
    Eigen::VectorXd x(b.size());
    const std::vector<double>& inv = *inverse;
    for (Eigen::Index r = 0; r < b.size() / 3; ++r)
      for (int a = 0; a < 3; ++a)
        x[3 * r + a] = inv[9 * r + 3 * a] * b[3 * r] + inv[9 * r + 3 * a + 1] * b[3 * r + 1] + inv[9 * r + 3 * a + 2] * b[3 * r + 2];
    return x;
  }
  Eigen::ComputationInfo info() const { return Eigen::Success; }
  const std::vector<double>* inverse = nullptr;
};

}  // namespace

RefitOriginal::RefitOriginal(const double* vertices, std::size_t n_vertices, std::vector<std::int64_t> faces_in,
                             const std::vector<Influences>& weights, const BonePoses& poses_in,
                             const double* importance, const std::vector<std::int64_t>& wall_edges,
                             double length_scale_in, WorkerPool* pool)
    : poses(poses_in), rest(vertices, vertices + 3 * n_vertices), faces(std::move(faces_in)), weights(weights),
      length_scale(length_scale_in) {
  const int P = poses.n_poses;
  const std::size_t m = n_faces();
  posed.assign(n_vertices * P * 3, 0.0);
  parallel_chunks(pool, n_vertices, 1024, [&](int, std::size_t b, std::size_t e) {
    for (std::size_t i = b; i < e; ++i)
      for (int j = 0; j < P; ++j) {
        const Vec3 x = weights[i].empty() ? point(rest, i) : skin_point(poses, j, weights[i], point(rest, i));
        std::copy(x.data(), x.data() + 3, &posed[(i * P + j) * 3]);
      }
  });
  face_area.resize(m);
  face_normal.resize(3 * m);
  face_weight.assign(m, 1.0);
  for (std::size_t f = 0; f < m; ++f) {
    const Vec3 a = point(rest, faces[3 * f]), b = point(rest, faces[3 * f + 1]), c = point(rest, faces[3 * f + 2]);
    const Vec3 n = (b - a) % (c - a);
    const double len = n.norm();
    face_area[f] = 0.5 * len;
    area += face_area[f];
    for (int k = 0; k < 3; ++k) face_normal[3 * f + k] = len > 0.0 ? n[k] / len : 0.0;
    if (importance != nullptr)
      face_weight[f] = (importance[faces[3 * f]] + importance[faces[3 * f + 1]] + importance[faces[3 * f + 2]]) / 3.0;
  }
  std::vector<char> used(n_vertices, 0);
  for (const std::int64_t i : faces) used[i] = 1;
  for (int j = 0; j < P; ++j) {
    double lo[3] = {HUGE_VAL, HUGE_VAL, HUGE_VAL}, hi[3] = {-HUGE_VAL, -HUGE_VAL, -HUGE_VAL};
    for (std::size_t i = 0; i < n_vertices; ++i) {
      if (!used[i]) continue;
      for (int k = 0; k < 3; ++k) {
        lo[k] = std::min(lo[k], posed[(i * P + j) * 3 + k]);
        hi[k] = std::max(hi[k], posed[(i * P + j) * 3 + k]);
      }
    }
    diagonal += std::sqrt((hi[0] - lo[0]) * (hi[0] - lo[0]) + (hi[1] - lo[1]) * (hi[1] - lo[1]) +
                          (hi[2] - lo[2]) * (hi[2] - lo[2]));
  }
  diagonal /= std::max(P, 1);
  if (m > 0) tree = std::make_unique<TriangleTree>(rest.data(), n_vertices, faces.data(), m);
  if (!wall_edges.empty()) {
    for (std::size_t k = 0; k + 1 < wall_edges.size(); k += 2)
      wall_segments.insert(wall_segments.end(), {wall_edges[k], wall_edges[k + 1], wall_edges[k + 1]});
    walls = std::make_unique<TriangleTree>(rest.data(), n_vertices, wall_segments.data(), wall_segments.size() / 3);
  }
}

namespace {

// One term of the fit: a point of a level face and a point of an original face that should coincide
// in every example pose, weighted by the area its sample stands for (x importance).
struct Term {
  int level_face;
  int original_face;
  double beta[3];   // on the level face
  double gamma[3];  // on the original face
  double weight;
  double fit = 0.0;     // the steps' weight: `weight`, x the far-term factor (LevelFit::weigh_terms)
  bool forward = false;  // a sample of the original (its closest point on the level), not of the level
};

// The refit of one level: its state and the steps of refit_level.
class LevelFit {
 public:
  LevelFit(const RefitOriginal& original, const std::vector<std::int64_t>& faces, const RefitConstraints& constraints,
           const RefitParams& params, const FitParams& fit, std::vector<double>& vertices,
           std::vector<Influences>& weights, WorkerPool* pool)
      : o_(original), faces_(faces), freedom_(constraints.freedom), curve_(constraints.curve), original_face_(constraints.original_face), params_(params), vertices_(vertices),
        weights_(weights), pool_(pool), P_(original.poses.n_poses), n_(vertices.size() / 3), m_(faces.size() / 3) {
    FitParams weight_fit = fit;
    weight_fit.weights = WeightMode::Solve;
    weight_fit.weight_regularization = params.weight_regularization;
    const int threads = pool ? pool->size() : 1;
    for (int t = 0; t < threads; ++t) fitters_.emplace_back(original.poses, weight_fit);
    build_adjacency();
    // Samples: as many per direction, over the original's area.
    const double wanted = std::clamp(params.samples_per_face * static_cast<double>(m_),
                                     static_cast<double>(params.min_samples), static_cast<double>(params.max_samples));
    density_ = o_.area > 0.0 ? wanted / o_.area : 0.0;
    forward_ = area_samples(o_.face_area, density_, 0x5eed0001ull);
    forward_points_.resize(3 * forward_.size());
    for (std::size_t s = 0; s < forward_.size(); ++s) {
      const FacePoint& p = forward_[s];
      Vec3 y(0, 0, 0);
      for (int k = 0; k < 3; ++k) y += p.bary[k] * point(o_.rest, o_.faces[3 * p.face + k]);
      std::copy(y.data(), y.data() + 3, &forward_points_[3 * s]);
    }
    posed_.assign(n_ * P_ * 3, 0.0);
    plane_ = params.plane_terms;
    point_ = plane_ ? params.point_weight : 1.0;
  }

  bool usable() const { return m_ > 0 && n_ > 0 && density_ > 0.0 && std::isfinite(density_) && o_.diagonal > 0.0; }
  std::size_t backed_off() const { return backed_off_; }
  void set_backed_off(std::size_t n) { backed_off_ = n; }  // an undone attempt's back-offs are not reported
  std::size_t n_terms() const { return terms_.size(); }

  // Posed positions of the vertices `which` from their rest positions and weights.
  void pose_some(const std::vector<int>& which) {
    ++state_;
    parallel_chunks(pool_, which.size(), 512, [&](int, std::size_t b, std::size_t e) {
      for (std::size_t k = b; k < e; ++k) pose_vertex(which[k], posed_.data());
    });
  }

  // Posed positions of every vertex from its rest position and weights.
  void pose_all() {
    ++state_;
    parallel_chunks(pool_, n_, 512, [&](int, std::size_t b, std::size_t e) {
      for (std::size_t i = b; i < e; ++i) pose_vertex(i, posed_.data());
    });
  }

  // The terms of the current level: correspondences both ways, grouped by level face.
  void find_terms();

  // RMS distance over the terms and poses, in % of the original's diagonal.
  double rms() const;
  // The largest sample distance in the rest pose (% of the diagonal), as of the last rms().
  double worst() const { return worst_; }
  // The level faces of the terms farther than `bound` (% of the diagonal) in the rest pose.
  std::vector<int> far_faces(double bound) const {
    const double limit = bound * o_.diagonal / (100.0 * o_.length_scale);
    std::vector<int> out;
    for (const Term& t : terms_)
      if (rest_distance2(t) > limit * limit) out.push_back(t.level_face);
    std::sort(out.begin(), out.end());
    out.erase(std::unique(out.begin(), out.end()), out.end());
    return out;
  }

  // The faces among `test` turned over (rest pose or an example pose) against the level as given
  // (keep_reference).
  std::vector<int> flipped_now(const std::vector<int>& test) {
    std::vector<int> out;
    if (!params_.check_flips) return out;
    std::vector<char> flipped;
    if (flipped_faces(test, true, flipped) > 0)
      for (std::size_t k = 0; k < test.size(); ++k)
        if (flipped[k]) out.push_back(test[k]);
    return out;
  }

  // The round's bound on the worst rest-pose distance (% of the diagonal): the position step keeps
  // each vertex within it of the original rest surface (or where it was, if farther). 0: none.
  void set_rest_bound(double percent) { rest_bound_ = percent * o_.diagonal / (100.0 * o_.length_scale); }

  // The steps' weight of every forward term (a sample of the original): its own, times 1 + its mean
  // squared distance over the poses over (RefitParams::far_weight_scale x the level's RMS) squared, at
  // most far_weight_cap. Only those: an original point far from the level is a tip or a fold the level
  // cut short; pulling far level points harder instead drags the texture (bench/defaults.py --part
  // texture, Kenney 25 %: 35.9 -> 37.1 % over 4 texels with every term; 35.7 % with these alone).
  void weigh_terms();

  // The vertices this round changes: every one the constraints let change, or the RefitParams::max_active
  // of them whose terms' share of the error is the largest.
  void choose_active();

  // The position step with the weights fixed (one sparse solve), then backed off where a face flips.
  void position_step();

  // The weight step with the positions fixed, vertex by vertex, undone where a face flips.
  void weight_step();

 private:
  void build_adjacency();
  void pose_vertex(std::size_t i, double* out) const {
    const Vec3 v = point(vertices_, i);
    for (int j = 0; j < P_; ++j) {
      const Vec3 x = skin_point(o_.poses, j, weights_[i], v);
      std::copy(x.data(), x.data() + 3, &out[(i * P_ + j) * 3]);
    }
  }
  // Term t's target in pose j (the original's point) and the level's point from `posed`.
  Vec3 target(const Term& t, int j) const {
    Vec3 x(0, 0, 0);
    for (int k = 0; k < 3; ++k) {
      const double* p = &o_.posed[(static_cast<std::size_t>(o_.faces[3 * t.original_face + k]) * P_ + j) * 3];
      x += t.gamma[k] * Vec3(p[0], p[1], p[2]);
    }
    return x;
  }
  // The original face's unit normal in pose j (zero where the pose crushes it to nothing).
  Vec3 target_normal(const Term& t, int j) const {
    Vec3 p[3];
    for (int k = 0; k < 3; ++k) {
      const double* q = &o_.posed[(static_cast<std::size_t>(o_.faces[3 * t.original_face + k]) * P_ + j) * 3];
      p[k] = Vec3(q[0], q[1], q[2]);
    }
    const Vec3 n = (p[1] - p[0]) % (p[2] - p[0]);
    const double len = n.norm();
    return len > 0.0 ? n / len : Vec3(0, 0, 0);
  }
  // The squared distance of each vertex `which[k]`, at its place in `positions` (n, 3), to the
  // original rest surface.
  std::vector<double> distance2_to_original(const std::vector<int>& which, const std::vector<double>& positions) const {
    std::vector<double> q(3 * which.size()), sq(which.size()), bary(3 * which.size());
    std::vector<std::int64_t> face(which.size());
    for (std::size_t k = 0; k < which.size(); ++k)
      std::copy(&positions[3 * which[k]], &positions[3 * which[k]] + 3, &q[3 * k]);
    if (!which.empty())
      o_.tree->closest(q.data(), which.size(), sq.data(), face.data(), bary.data(), pool_ ? pool_->size() : 1u);
    return sq;
  }
  // The term's squared distance in the rest pose, level point to original point.
  double rest_distance2(const Term& t) const {
    Vec3 x(0, 0, 0), y(0, 0, 0);
    for (int k = 0; k < 3; ++k) {
      x += t.beta[k] * point(vertices_, faces_[3 * t.level_face + k]);
      y += t.gamma[k] * point(o_.rest, o_.faces[3 * t.original_face + k]);
    }
    return (x - y).sqrnorm();
  }
  // The term's squared distance in pose j, weighted as the fit weighs it: point_weight |r|^2 + (n . r)^2.
  double residual2(const Term& t, int j, const Vec3& r) const {
    const double along = plane_ ? (target_normal(t, j) | r) : 0.0;
    return point_ * r.sqrnorm() + along * along;
  }
  Vec3 posed_corner(std::int64_t v, int j, const double* posed) const {
    const double* p = &posed[(static_cast<std::size_t>(v) * P_ + j) * 3];
    return Vec3(p[0], p[1], p[2]);
  }
  // The faces among `test` that are turned over (or crushed to nothing) now against the level as the
  // greedy run gave it (rest0_, posed0_, weights0_), in the rest pose (check_rest) and in any example
  // pose, with ModPoseFlipT's exemptions; flipped[k] for test[k]. Against the given level, not the
  // last step: steps of less than a half turn each cannot add up to one.
  std::size_t flipped_faces(const std::vector<int>& test, bool check_rest, std::vector<char>& flipped);
 public:
  // The level as given: the reference of every flip test (posed positions in float: a direction test).
  void keep_reference() {
    rest0_ = vertices_;
    weights0_ = weights_;
    posed0_.assign(posed_.begin(), posed_.end());
  }
 private:
  // (R, T) of vertex i's blended bone matrices in pose j: A = sum_k w_k R_k, b = sum_k w_k T_k.
  void blended(std::size_t i, int j, double* A) const {
    std::fill(A, A + 12, 0.0);
    for (const Influence& inf : weights_[i]) {
      const double* m = o_.poses.matrix(j, inf.bone);
      for (int r = 0; r < 12; ++r) A[r] += inf.weight * m[r];
    }
  }

  const RefitOriginal& o_;
  const std::vector<std::int64_t>& faces_;
  const std::vector<std::uint8_t>& freedom_;
  const std::vector<std::int32_t>& curve_;
  const std::vector<std::int64_t>& original_face_;
  const RefitParams& params_;
  std::vector<double>& vertices_;
  std::vector<Influences>& weights_;
  WorkerPool* pool_;
  const int P_;
  const std::size_t n_, m_;
  std::vector<VertexFitter> fitters_;  // per thread
  // Adjacency: faces of each vertex (CSR), neighbours of each vertex incl. itself (CSR, ascending),
  // and a colouring in which vertices sharing a face differ.
  std::vector<std::size_t> vf_start_, nb_start_;
  std::vector<int> vf_, nb_;
  std::vector<int> colour_;
  int colours_ = 0;
  double density_ = 0.0;
  std::vector<FacePoint> forward_;
  std::vector<double> forward_points_;
  std::vector<Term> terms_;
  std::unique_ptr<TriangleTree> level_tree_;  // of the level's faces at its current positions (find_terms)
  std::vector<std::int64_t> forward_face_;    // per forward sample, its level face at the last find_terms
  std::uint64_t state_ = 0;                    // one more at every change of positions, weights or terms
  mutable std::uint64_t errors_state_ = ~std::uint64_t{0};
  mutable std::vector<double> term_error_;    // per term, weight x its error over the poses (rms(), at errors_state_)
  std::vector<std::size_t> face_terms_;  // (m + 1): terms_ of face f are [face_terms_[f], face_terms_[f + 1])
  std::vector<double> posed_;            // (n, P, 3)
  std::vector<char> active_;             // (n,) changed by this round (choose_active)
  std::vector<double> rest0_;            // the level as given (keep_reference)
  std::vector<Influences> weights0_;
  std::vector<float> posed0_;
  std::size_t backed_off_ = 0;
  double rest_bound_ = 0.0;                // set_rest_bound, in the mesh's units
  mutable double worst_ = 0.0;
  double point_ = 1.0;   // weight of the squared distance (RefitParams::point_weight)
  bool plane_ = false;   // the distance along the original's posed normal (RefitParams::plane_terms)
};

void LevelFit::build_adjacency() {
  vf_start_.assign(n_ + 1, 0);
  for (const std::int64_t v : faces_) ++vf_start_[v + 1];
  for (std::size_t i = 0; i < n_; ++i) vf_start_[i + 1] += vf_start_[i];
  vf_.resize(faces_.size());
  std::vector<std::size_t> fill(vf_start_.begin(), vf_start_.end() - 1);
  for (std::size_t f = 0; f < m_; ++f)
    for (int k = 0; k < 3; ++k) vf_[fill[faces_[3 * f + k]]++] = static_cast<int>(f);
  nb_start_.assign(n_ + 1, 0);
  std::vector<int> ring;
  for (std::size_t i = 0; i < n_; ++i) {
    ring.clear();
    ring.push_back(static_cast<int>(i));
    for (std::size_t k = vf_start_[i]; k < vf_start_[i + 1]; ++k)
      for (int c = 0; c < 3; ++c) ring.push_back(static_cast<int>(faces_[3 * vf_[k] + c]));
    std::sort(ring.begin(), ring.end());
    ring.erase(std::unique(ring.begin(), ring.end()), ring.end());
    nb_.insert(nb_.end(), ring.begin(), ring.end());
    nb_start_[i + 1] = nb_.size();
  }
  // Greedy colouring in vertex order.
  colour_.assign(n_, -1);
  std::vector<char> taken;
  for (std::size_t i = 0; i < n_; ++i) {
    taken.assign(taken.size(), 0);
    for (std::size_t k = nb_start_[i]; k < nb_start_[i + 1]; ++k) {
      const int c = colour_[nb_[k]];
      if (c >= 0) {
        if (static_cast<std::size_t>(c) >= taken.size()) taken.resize(c + 1, 0);
        taken[c] = 1;
      }
    }
    int c = 0;
    while (static_cast<std::size_t>(c) < taken.size() && taken[c]) ++c;
    colour_[i] = c;
    colours_ = std::max(colours_, c + 1);
  }
}

void LevelFit::find_terms() {
  ++state_;
  const unsigned threads = pool_ ? static_cast<unsigned>(pool_->size()) : 1u;
  std::vector<double> level_area(m_), level_normal(3 * m_);
  for (std::size_t f = 0; f < m_; ++f) {
    const Vec3 a = point(vertices_, faces_[3 * f]), b = point(vertices_, faces_[3 * f + 1]),
               c = point(vertices_, faces_[3 * f + 2]);
    const Vec3 n = (b - a) % (c - a);
    const double len = n.norm();
    level_area[f] = 0.5 * len;
    for (int k = 0; k < 3; ++k) level_normal[3 * f + k] = len > 0.0 ? n[k] / len : 0.0;
  }
  auto facing = [&](std::size_t level_face, std::size_t original_face) {
    double d = 0.0;
    for (int k = 0; k < 3; ++k) d += level_normal[3 * level_face + k] * o_.face_normal[3 * original_face + k];
    return d > 0.0;
  };
  std::vector<Term> terms;
  // The original's samples to the level.
  {
    // Built once: later rounds move the vertices, not the connectivity (a rebuild cost most of the
    // refit on large levels).
    if (level_tree_)
      level_tree_->move_vertices(vertices_.data(), n_, faces_.data());
    else
      level_tree_ = std::make_unique<TriangleTree>(vertices_.data(), n_, faces_.data(), m_);
    const std::size_t N = forward_.size();
    std::vector<double> sq(N), bary(3 * N);
    std::vector<std::int64_t> face(N);
    // Each sample's face of the last call seeds its search (the vertices moved little since).
    forward_face_.resize(N, -1);
    level_tree_->closest(forward_points_.data(), N, sq.data(), face.data(), bary.data(), threads, forward_face_.data());
    forward_face_ = face;
    for (std::size_t s = 0; s < N; ++s) {
      const FacePoint& p = forward_[s];
      if (face[s] < 0 || !facing(face[s], p.face)) continue;
      Term t;
      t.level_face = static_cast<int>(face[s]);
      t.original_face = p.face;
      std::copy(&bary[3 * s], &bary[3 * s] + 3, t.beta);
      std::copy(p.bary, p.bary + 3, t.gamma);
      t.weight = o_.face_weight[p.face] / density_;
      t.fit = t.weight;
      t.forward = true;
      terms.push_back(t);
    }
  }
  // The level's samples to the original.
  {
    const std::vector<FacePoint> backward = area_samples(level_area, density_, 0x5eed0002ull);
    const std::size_t N = backward.size();
    std::vector<double> q(3 * N), sq(N), bary(3 * N);
    std::vector<std::int64_t> face(N);
    for (std::size_t s = 0; s < N; ++s) {
      Vec3 y(0, 0, 0);
      for (int k = 0; k < 3; ++k) y += backward[s].bary[k] * point(vertices_, faces_[3 * backward[s].face + k]);
      std::copy(y.data(), y.data() + 3, &q[3 * s]);
    }
    o_.tree->closest(q.data(), N, sq.data(), face.data(), bary.data(), threads);
    for (std::size_t s = 0; s < N; ++s) {
      const FacePoint& p = backward[s];
      if (face[s] < 0 || !facing(p.face, face[s])) continue;
      Term t;
      t.level_face = p.face;
      t.original_face = static_cast<int>(face[s]);
      std::copy(p.bary, p.bary + 3, t.beta);
      std::copy(&bary[3 * s], &bary[3 * s] + 3, t.gamma);
      t.weight = o_.face_weight[face[s]] / density_;
      t.fit = t.weight;
      terms.push_back(t);
    }
  }
  // Grouped by level face, each face's in the order found (stable counting sort).
  face_terms_.assign(m_ + 1, 0);
  for (const Term& t : terms) ++face_terms_[t.level_face + 1];
  for (std::size_t f = 0; f < m_; ++f) face_terms_[f + 1] += face_terms_[f];
  terms_.resize(terms.size());
  std::vector<std::size_t> fill(face_terms_.begin(), face_terms_.end() - 1);
  for (const Term& t : terms) terms_[fill[t.level_face]++] = t;
}

void LevelFit::weigh_terms() {
  const double scale = params_.far_weight_scale;
  if (errors_state_ != state_ || term_error_.size() != terms_.size()) rms();
  double e = 0.0, w = 0.0;
  for (std::size_t i = 0; i < terms_.size(); ++i) e += term_error_[i], w += terms_[i].weight;
  if (!(e > 0.0) || !(w > 0.0)) return;
  const double mean = e / w;  // per unit of term weight, as term_error_ / weight
  for (std::size_t i = 0; i < terms_.size(); ++i) {
    Term& t = terms_[i];
    if (!t.forward) continue;
    const double ratio = t.weight > 0.0 ? term_error_[i] / (t.weight * mean) : 0.0;
    t.fit = t.weight * std::min(params_.far_weight_cap, 1.0 + ratio / (scale * scale));
  }
}

void LevelFit::choose_active() {
  active_.assign(n_, 0);
  std::vector<int> candidates;
  for (std::size_t i = 0; i < n_; ++i)
    if (freedom_[i] != kRefitNone) candidates.push_back(static_cast<int>(i));
  if (candidates.size() <= params_.max_active) {
    for (const int i : candidates) active_[i] = 1;
    return;
  }
  // Each term's error (as rms() left it, when nothing changed since), then every vertex's share: sum
  // over the terms of its faces of beta_i x that.
  if (errors_state_ != state_ || term_error_.size() != terms_.size()) rms();
  const std::vector<double>& term_error = term_error_;
  std::vector<double> share(n_, 0.0);
  for (std::size_t f = 0; f < m_; ++f)
    for (std::size_t ti = face_terms_[f]; ti < face_terms_[f + 1]; ++ti)
      for (int k = 0; k < 3; ++k) share[faces_[3 * f + k]] += terms_[ti].beta[k] * term_error[ti];
  std::nth_element(candidates.begin(), candidates.begin() + params_.max_active, candidates.end(), [&](int a, int b) {
    return share[a] > share[b] || (share[a] == share[b] && a < b);
  });
  for (std::size_t k = 0; k < params_.max_active; ++k) active_[candidates[k]] = 1;
}

double LevelFit::rms() const {
  constexpr std::size_t kChunk = 2048;
  const std::size_t chunks = (terms_.size() + kChunk - 1) / kChunk;
  std::vector<double> error(chunks, 0.0), weight(chunks, 0.0), worst(chunks, 0.0);
  term_error_.resize(terms_.size());
  parallel_chunks(pool_, terms_.size(), kChunk, [&](int, std::size_t b, std::size_t e) {
    double sum = 0.0, w = 0.0, far2 = 0.0;
    for (std::size_t i = b; i < e; ++i) {
      const Term& t = terms_[i];
      double s = 0.0;
      for (int j = 0; j < P_; ++j) {
        Vec3 x(0, 0, 0);
        for (int k = 0; k < 3; ++k) x += t.beta[k] * posed_corner(faces_[3 * t.level_face + k], j, posed_.data());
        s += residual2(t, j, x - target(t, j));
      }
      // The rest pose's distance: there the correspondences are true closest points, so their largest
      // is the two-sided Hausdorff distance (posed, a rest-pose pairing can straddle a joint).
      far2 = std::max(far2, rest_distance2(t));
      term_error_[i] = t.weight * s;
      sum += t.weight * s;
      w += t.weight;
    }
    error[b / kChunk] = sum;
    weight[b / kChunk] = w;
    worst[b / kChunk] = far2;
  });
  double e = 0.0, w = 0.0, far2 = 0.0;
  for (std::size_t c = 0; c < chunks; ++c) e += error[c], w += weight[c], far2 = std::max(far2, worst[c]);
  worst_ = 100.0 * o_.length_scale * std::sqrt(far2) / o_.diagonal;
  errors_state_ = state_;
  if (!(w > 0.0)) return 0.0;
  return 100.0 * std::sqrt(e / ((point_ + (plane_ ? 1.0 : 0.0)) * w * P_)) / o_.diagonal;
}

std::size_t LevelFit::flipped_faces(const std::vector<int>& test, bool check_rest, std::vector<char>& flipped) {
  flipped.assign(test.size(), 0);
  const double crushed2 = params_.flip_crushed_ratio * params_.flip_crushed_ratio;
  struct Scratch {
    std::vector<double> before, after;
    std::vector<unsigned char> flags;
  };
  std::vector<Scratch> scratch(pool_ ? pool_->size() : 1);
  parallel_chunks(pool_, test.size(), 128, [&](int thread, std::size_t b, std::size_t e) {
    Scratch& s = scratch[thread];
    s.before.resize(9 * static_cast<std::size_t>(P_));
    s.after.resize(9 * static_cast<std::size_t>(P_));
    s.flags.resize(P_);
    const double* before[9];
    const double* after[9];
    for (std::size_t item = b; item < e; ++item) {
      const std::size_t f = test[item];
      const std::int64_t* c = &faces_[3 * f];
      Vec3 x[3], y[3];
      for (int k = 0; k < 3; ++k) x[k] = point(rest0_, c[k]), y[k] = point(vertices_, c[k]);
      const Vec3 rest_normal = (x[1] - x[0]) % (x[2] - x[0]);
      if (check_rest) {
        for (int k = 0; k < 3; ++k)
          for (int r = 0; r < 3; ++r) before[3 * k + r] = &x[k][r], after[3 * k + r] = &y[k][r];
        unsigned char flag = 0;
        posed_flips(before, after, 0.0, params_.flip_min_cos, 1, &flag);
        if (flag) {
          flipped[item] = 1;
          continue;
        }
      }
      if (f < original_face_.size() && original_face_[f] >= 0) {
        // Turned against the original face it is, in a pose where the level as given was not.
        const std::int64_t* oc = &o_.faces[3 * original_face_[f]];
        for (int j = 0; j < P_ && !flipped[item]; ++j) {
          Vec3 o[3], r[3], a[3];
          for (int k = 0; k < 3; ++k) {
            const double* q = &o_.posed[(static_cast<std::size_t>(oc[k]) * P_ + j) * 3];
            const float* q0 = &posed0_[(static_cast<std::size_t>(c[k]) * P_ + j) * 3];
            const double* q1 = &posed_[(static_cast<std::size_t>(c[k]) * P_ + j) * 3];
            o[k] = Vec3(q[0], q[1], q[2]), r[k] = Vec3(q0[0], q0[1], q0[2]), a[k] = Vec3(q1[0], q1[1], q1[2]);
          }
          const Vec3 n_original = (o[1] - o[0]) % (o[2] - o[0]);
          if (((a[1] - a[0]) % (a[2] - a[0]) | n_original) <= 0.0 && ((r[1] - r[0]) % (r[2] - r[0]) | n_original) > 0.0)
            flipped[item] = 1;
        }
        if (flipped[item]) continue;
      }
      for (int k = 0; k < 3; ++k)
        for (int r = 0; r < 3; ++r) {
          double* pb = &s.before[(3 * k + r) * static_cast<std::size_t>(P_)];
          double* pa = &s.after[(3 * k + r) * static_cast<std::size_t>(P_)];
          for (int j = 0; j < P_; ++j) {
            pb[j] = posed0_[(static_cast<std::size_t>(c[k]) * P_ + j) * 3 + r];
            pa[j] = posed_[(static_cast<std::size_t>(c[k]) * P_ + j) * 3 + r];
          }
          before[3 * k + r] = pb;
          after[3 * k + r] = pa;
        }
      posed_flips(before, after, crushed2 * rest_normal.sqrnorm(), params_.flip_min_cos, P_, s.flags.data());
      // The frame of the face's folded test: the heaviest bone of its first corner (as it was).
      const Influences& w0 = weights0_[c[0]];
      int frame = w0.empty() ? 0 : w0[0].bone;
      double heaviest = -1.0;
      for (const Influence& inf : w0)
        if (inf.weight > heaviest) heaviest = inf.weight, frame = inf.bone;
      for (int j = 0; j < P_; ++j) {
        if (!s.flags[j]) continue;
        if (params_.flip_skip_folded) {
          // A face the pose folds over (its posed normal turned away from where the bone carries its
          // rest normal) has no orientation worth keeping there (ModPoseFlipT's exemption).
          Vec3 p[3];
          for (int k = 0; k < 3; ++k) {
            const float* q = &posed0_[(static_cast<std::size_t>(c[k]) * P_ + j) * 3];
            p[k] = Vec3(q[0], q[1], q[2]);
          }
          const Vec3 posed_normal = (p[1] - p[0]) % (p[2] - p[0]);
          const double* mtx = o_.poses.matrix(j, frame);
          const Vec3 carried(mtx[0] * rest_normal[0] + mtx[1] * rest_normal[1] + mtx[2] * rest_normal[2],
                             mtx[4] * rest_normal[0] + mtx[5] * rest_normal[1] + mtx[6] * rest_normal[2],
                             mtx[8] * rest_normal[0] + mtx[9] * rest_normal[1] + mtx[10] * rest_normal[2]);
          if ((posed_normal | carried) <= 0.0) continue;
        }
        flipped[item] = 1;
        break;
      }
    }
  });
  return static_cast<std::size_t>(std::count(flipped.begin(), flipped.end(), 1));
}

void LevelFit::position_step() {
  ++state_;
  // Unknowns: the displacement of every free vertex and of every vertex on a curve (along it: a
  // stiff term across the curve's direction there, the level's chord through its two neighbours).
  std::vector<int> unknown(n_, -1);
  std::vector<Vec3> along(n_, Vec3(0, 0, 0));
  int n_free = 0;
  for (std::size_t i = 0; i < n_; ++i) {
    if (!active_[i]) continue;
    if (freedom_[i] == kRefitCurve) {
      const int a = curve_[2 * i], b = curve_[2 * i + 1];
      if (a < 0 || b < 0 || !o_.walls || !params_.slide_curves) continue;
      const Vec3 d = point(vertices_, b) - point(vertices_, a);
      if (!(d.norm() > 0.0)) continue;
      along[i] = d / d.norm();
    } else if (freedom_[i] != kRefitFree) {
      continue;
    }
    unknown[i] = n_free++;
  }
  if (n_free == 0) return;
  const auto ta0 = std::chrono::steady_clock::now();
  // The upper triangle of the 3 x 3 block matrix: per free vertex, its free neighbours of higher or
  // equal index (its own block first).
  std::vector<std::size_t> block_start(n_free + 1, 0);
  std::vector<int> columns;  // per block, the free vertex (unknown index) of its column
  for (std::size_t i = 0; i < n_; ++i) {
    if (unknown[i] < 0) continue;
    for (std::size_t k = nb_start_[i]; k < nb_start_[i + 1]; ++k)
      if (unknown[nb_[k]] >= static_cast<int>(unknown[i])) columns.push_back(unknown[nb_[k]]);
    block_start[unknown[i] + 1] = columns.size();
  }
  const std::size_t n_blocks = columns.size();
  std::vector<double> blocks(9 * n_blocks, 0.0);
  Eigen::VectorXd g = Eigen::VectorXd::Zero(3 * n_free);
  auto block_of = [&](int row, int col) {  // row <= col, both unknown indices
    const int* begin = &columns[block_start[row]];
    const int* end = begin + (block_start[row + 1] - block_start[row]);
    return static_cast<std::size_t>(std::lower_bound(begin, end, col) - columns.data());
  };

  // Face by face, in batches: each face's 6 blocks (corner pairs p <= q) and 3 gradients, then added
  // in face order (the same sums on any number of threads).
  //   point part: w beta_p beta_q A_p^T A_q and -w beta_p A_p^T r (x point_);
  //   plane part: w beta_p beta_q u_p u_q^T and -w beta_p u_p (n . r), u = A^T n.
  constexpr std::size_t kBatch = 4096, kPerFace = 6 * 9 + 9;
  constexpr int kPair[6][2] = {{0, 0}, {0, 1}, {0, 2}, {1, 1}, {1, 2}, {2, 2}};
  std::vector<double> batch(kBatch * kPerFace);
  struct Scratch {
    std::vector<double> A, e;
  };
  std::vector<Scratch> scratch(pool_ ? pool_->size() : 1);
  for (std::size_t first = 0; first < m_; first += kBatch) {
    const std::size_t count = std::min(kBatch, m_ - first);
    std::fill(batch.begin(), batch.begin() + count * kPerFace, 0.0);
    parallel_chunks(pool_, count, 64, [&](int thread, std::size_t b, std::size_t e_) {
      Scratch& sc = scratch[thread];
      sc.A.resize(3 * 12 * static_cast<std::size_t>(P_));
      sc.e.resize(3 * 3 * static_cast<std::size_t>(P_));
      for (std::size_t local = b; local < e_; ++local) {
        const std::size_t f = first + local;
        const std::int64_t* corners = &faces_[3 * f];
        if (face_terms_[f] == face_terms_[f + 1]) continue;
        if (unknown[corners[0]] < 0 && unknown[corners[1]] < 0 && unknown[corners[2]] < 0) continue;
        double* out = &batch[local * kPerFace];
        for (int q = 0; q < 3; ++q)
          for (int j = 0; j < P_; ++j) blended(corners[q], j, &sc.A[(q * P_ + j) * 12]);
        std::fill(sc.e.begin(), sc.e.end(), 0.0);
        double s[3][3] = {{0, 0, 0}, {0, 0, 0}, {0, 0, 0}};
        for (std::size_t ti = face_terms_[f]; ti < face_terms_[f + 1]; ++ti) {
          const Term& t = terms_[ti];
          for (int p = 0; p < 3; ++p)
            for (int q = 0; q < 3; ++q) s[p][q] += t.fit * t.beta[p] * t.beta[q];
          for (int j = 0; j < P_; ++j) {
            Vec3 x(0, 0, 0);
            for (int q = 0; q < 3; ++q) x += t.beta[q] * posed_corner(corners[q], j, posed_.data());
            const Vec3 res = x - target(t, j);
            for (int p = 0; p < 3; ++p)
              for (int k = 0; k < 3; ++k) sc.e[(p * P_ + j) * 3 + k] += t.fit * t.beta[p] * res[k];
            if (!plane_) continue;
            const Vec3 n = target_normal(t, j);
            Vec3 u[3];
            for (int q = 0; q < 3; ++q) {
              const double* A = &sc.A[(q * P_ + j) * 12];
              u[q] = Vec3(A[0] * n[0] + A[4] * n[1] + A[8] * n[2], A[1] * n[0] + A[5] * n[1] + A[9] * n[2],
                          A[2] * n[0] + A[6] * n[1] + A[10] * n[2]);
            }
            const double along = t.fit * (n | res);
            for (int p = 0; p < 3; ++p)
              for (int k = 0; k < 3; ++k) out[54 + 3 * p + k] -= along * t.beta[p] * u[p][k];
            for (int pair = 0; pair < 6; ++pair) {
              const int p = kPair[pair][0], q = kPair[pair][1];
              const double scale = t.fit * t.beta[p] * t.beta[q];
              double* B = out + 9 * pair;
              for (int x3 = 0; x3 < 3; ++x3)
                for (int y = 0; y < 3; ++y) B[3 * x3 + y] += scale * u[p][x3] * u[q][y];
            }
          }
        }
        if (point_ <= 0.0) continue;
        for (int pair = 0; pair < 6; ++pair) {
          const int p = kPair[pair][0], q = kPair[pair][1];
          double G[9] = {0, 0, 0, 0, 0, 0, 0, 0, 0};
          for (int j = 0; j < P_; ++j) {
            const double* Ap = &sc.A[(p * P_ + j) * 12];
            const double* Aq = &sc.A[(q * P_ + j) * 12];
            for (int x3 = 0; x3 < 3; ++x3)
              for (int y = 0; y < 3; ++y)
                G[3 * x3 + y] += Ap[x3] * Aq[y] + Ap[4 + x3] * Aq[4 + y] + Ap[8 + x3] * Aq[8 + y];
          }
          const double scale = point_ * s[p][q];
          for (int k = 0; k < 9; ++k) out[9 * pair + k] += scale * G[k];
        }
        for (int p = 0; p < 3; ++p)
          for (int j = 0; j < P_; ++j) {
            const double* A = &sc.A[(p * P_ + j) * 12];
            const double* ej = &sc.e[(p * P_ + j) * 3];
            for (int col = 0; col < 3; ++col)
              out[54 + 3 * p + col] -= point_ * (A[col] * ej[0] + A[4 + col] * ej[1] + A[8 + col] * ej[2]);
          }
      }
    });
    for (std::size_t local = 0; local < count; ++local) {
      const std::size_t f = first + local;
      const std::int64_t* corners = &faces_[3 * f];
      const double* in = &batch[local * kPerFace];
      for (int p = 0; p < 3; ++p)
        if (unknown[corners[p]] >= 0)
          for (int k = 0; k < 3; ++k) g[3 * unknown[corners[p]] + k] += in[54 + 3 * p + k];
      for (int pair = 0; pair < 6; ++pair) {
        int p = kPair[pair][0], q = kPair[pair][1];
        int up = unknown[corners[p]], uq = unknown[corners[q]];
        if (up < 0 || uq < 0) continue;
        const double* B = in + 9 * pair;
        // Stored as the block of (lower index, higher index); the pair's transpose where swapped.
        const bool swap = up > uq;
        if (swap) std::swap(up, uq);
        double* to = &blocks[9 * block_of(up, uq)];
        for (int x3 = 0; x3 < 3; ++x3)
          for (int y = 0; y < 3; ++y) to[3 * x3 + y] += swap ? B[3 * y + x3] : B[3 * x3 + y];
      }
    }
  }
  const auto ta1 = std::chrono::steady_clock::now();
  // Tikhonov on every diagonal block, relative to the vertex's own data; a vertex without data stays.
  // A vertex on a curve: kStiff x that across the curve.
  std::vector<double> inverse(9 * static_cast<std::size_t>(n_free));  // of each diagonal block: block Jacobi
  std::vector<int> vertex_of(n_free);
  for (std::size_t i = 0; i < n_; ++i)
    if (unknown[i] >= 0) vertex_of[unknown[i]] = static_cast<int>(i);
  for (int r = 0; r < n_free; ++r) {
    double* D = &blocks[9 * block_start[r]];  // its own block comes first
    const double data = (D[0] + D[4] + D[8]) / 3.0;
    const double lambda = data > 0.0 ? params_.position_regularization * data : 1.0;
    D[0] += lambda, D[4] += lambda, D[8] += lambda;
    const Vec3& d = along[vertex_of[r]];
    if (d.sqrnorm() > 0.0) {
      const double stiff = kStiff * (data > 0.0 ? data : 1.0);
      for (int x3 = 0; x3 < 3; ++x3)
        for (int y = 0; y < 3; ++y) D[3 * x3 + y] += stiff * ((x3 == y ? 1.0 : 0.0) - d[x3] * d[y]);
    }
    Eigen::Matrix3d block;
    for (int x3 = 0; x3 < 3; ++x3)
      for (int y = 0; y < 3; ++y) block(x3, y) = D[3 * std::min(x3, y) + std::max(x3, y)];
    const Eigen::Matrix3d inv = block.inverse();
    for (int k = 0; k < 9; ++k) inverse[9 * r + k] = std::isfinite(inv(k / 3, k % 3)) ? inv(k / 3, k % 3) : 0.0;
  }
  using SpMat = Eigen::SparseMatrix<double, Eigen::RowMajor, int>;
  SpMat H(3 * n_free, 3 * n_free);
  H.resizeNonZeros(static_cast<Eigen::Index>(9 * n_blocks - 3 * n_free));  // diagonal blocks: upper 6 of 9
  {
    int* outer = H.outerIndexPtr();
    int* inner = H.innerIndexPtr();
    double* value = H.valuePtr();
    std::size_t at = 0;
    for (int r = 0; r < n_free; ++r)
      for (int a = 0; a < 3; ++a) {
        outer[3 * r + a] = static_cast<int>(at);
        for (std::size_t k = block_start[r]; k < block_start[r + 1]; ++k)
          for (int y = (k == block_start[r] ? a : 0); y < 3; ++y) {
            inner[at] = 3 * columns[k] + y;
            value[at] = blocks[9 * k + 3 * a + y];
            ++at;
          }
      }
    outer[3 * n_free] = static_cast<int>(at);
  }
  std::vector<double>().swap(blocks);

  const auto tc0 = std::chrono::steady_clock::now();
  Eigen::ConjugateGradient<SpMat, Eigen::Upper, BlockJacobi> cg;
  cg.setMaxIterations(params_.cg_iterations);
  cg.setTolerance(params_.cg_tolerance);
  cg.compute(H);
  cg.preconditioner().inverse = &inverse;
  Eigen::VectorXd delta = cg.solve(g);
  if (!delta.allFinite()) return;
  // A vertex on a curve: the step along it, at most half way to either neighbour.
  for (std::size_t i = 0; i < n_; ++i) {
    const Vec3& d = along[i];
    if (unknown[i] < 0 || !(d.sqrnorm() > 0.0)) continue;
    double step = d[0] * delta[3 * unknown[i]] + d[1] * delta[3 * unknown[i] + 1] + d[2] * delta[3 * unknown[i] + 2];
    const Vec3 v = point(vertices_, i);
    const double room = 0.5 * std::min((point(vertices_, curve_[2 * i]) - v).norm(), (point(vertices_, curve_[2 * i + 1]) - v).norm());
    step = std::clamp(step, -room, room);
    for (int a = 0; a < 3; ++a) delta[3 * unknown[i] + a] = step * d[a];
  }

  const auto tm0 = std::chrono::steady_clock::now();
  // Move, then back off the steps of vertices around faces that would flip (rest or any pose).
  const std::vector<double> rest_before = vertices_;
  std::vector<double> t(n_, 0.0);
  std::vector<int> halvings(n_, 0);
  for (std::size_t i = 0; i < n_; ++i)
    if (unknown[i] >= 0) t[i] = 1.0;
  std::vector<int> around;  // the faces with a corner that moves
  for (std::size_t f = 0; f < m_; ++f)
    if (unknown[faces_[3 * f]] >= 0 || unknown[faces_[3 * f + 1]] >= 0 || unknown[faces_[3 * f + 2]] >= 0)
      around.push_back(static_cast<int>(f));
  std::vector<int> test;
  std::vector<char> flipped;
  std::vector<char> backed(n_, 0);
  std::vector<int> on_curve;
  for (std::size_t i = 0; i < n_; ++i)
    if (unknown[i] >= 0 && along[i].sqrnorm() > 0.0) on_curve.push_back(static_cast<int>(i));
  std::vector<double> query(3 * on_curve.size()), sq(on_curve.size()), bary(3 * on_curve.size());
  std::vector<std::int64_t> segment(on_curve.size());
  std::vector<double> start_distance2;  // (n,) each moving vertex's squared distance to the original before
  if (rest_bound_ > 0.0) {
    std::vector<int> free_vertices;
    for (std::size_t i = 0; i < n_; ++i)
      if (unknown[i] >= 0) free_vertices.push_back(static_cast<int>(i));
    const std::vector<double> sq = distance2_to_original(free_vertices, rest_before);
    start_distance2.assign(n_, 0.0);
    for (std::size_t k = 0; k < free_vertices.size(); ++k) start_distance2[free_vertices[k]] = sq[k];
  }
  // Each pass moves (and tests the faces around) only the vertices whose step changed since the last.
  std::vector<char> redo(n_, 0);
  std::vector<int> moving;
  for (std::size_t i = 0; i < n_; ++i)
    if (unknown[i] >= 0) redo[i] = 1;
  for (int pass = 0;; ++pass) {
    moving.clear();
    for (std::size_t i = 0; i < n_; ++i)
      if (redo[i]) moving.push_back(static_cast<int>(i));
    for (const int i : moving)
      for (int a = 0; a < 3; ++a) vertices_[3 * i + a] = rest_before[3 * i + a] + t[i] * delta[3 * unknown[i] + a];
    // Vertices on a curve go back onto the original's wall edges: to the nearest point of them, unless
    // that is farther than kCurveSnap x the slide (another curve passing near: the vertex then stays).
    std::size_t n_query = 0;
    for (std::size_t k = 0; k < on_curve.size(); ++k)
      if (redo[on_curve[k]] && t[on_curve[k]] > 0.0)
        std::copy(&vertices_[3 * on_curve[k]], &vertices_[3 * on_curve[k]] + 3, &query[3 * n_query++]);
    if (n_query > 0)
      o_.walls->closest(query.data(), n_query, sq.data(), segment.data(), bary.data(), pool_ ? pool_->size() : 1u);
    for (std::size_t k = 0, q = 0; k < on_curve.size(); ++k) {
      const int i = on_curve[k];
      if (!redo[i] || t[i] <= 0.0) continue;
      const std::size_t at = q++;
      const double slid = t[i] * std::abs(along[i] | Vec3(delta[3 * unknown[i]], delta[3 * unknown[i] + 1], delta[3 * unknown[i] + 2]));
      if (segment[at] < 0 || !(std::sqrt(sq[at]) <= kCurveSnap * slid)) {
        t[i] = 0.0;
        std::copy(&rest_before[3 * i], &rest_before[3 * i] + 3, &vertices_[3 * i]);
        continue;
      }
      const std::int64_t* e = &o_.wall_segments[3 * segment[at]];
      Vec3 p(0, 0, 0);
      for (int c = 0; c < 3; ++c) p += bary[3 * at + c] * point(o_.rest, e[c]);
      std::copy(p.data(), p.data() + 3, &vertices_[3 * i]);
    }
    parallel_chunks(pool_, moving.size(), 256, [&](int, std::size_t b, std::size_t e) {
      for (std::size_t k = b; k < e; ++k) pose_vertex(moving[k], posed_.data());
    });
    // A vertex that the step takes farther from the original rest surface than the round's bound
    // (and than it was) backs off as a flip does: the bound would otherwise take back its faces after
    // the round, and with them what the round gained around them.
    std::vector<int> too_far;
    if (rest_bound_ > 0.0) {
      std::vector<int> probe;
      for (const int i : moving)
        if (t[i] > 0.0) probe.push_back(i);
      const std::vector<double> sq = distance2_to_original(probe, vertices_);
      for (std::size_t k = 0; k < probe.size(); ++k)
        if (sq[k] > rest_bound_ * rest_bound_ && sq[k] > start_distance2[probe[k]]) too_far.push_back(probe[k]);
    }
    test.clear();
    if (params_.check_flips)
      for (const int f : around) {
        const std::int64_t* c = &faces_[3 * f];
        if (redo[c[0]] || redo[c[1]] || redo[c[2]]) test.push_back(f);
      }
    std::fill(redo.begin(), redo.end(), 0);
    const bool last = pass >= 4 * (kHalvings + 1);
    for (const int v : too_far) {
      backed[v] = 1;
      redo[v] = 1;
      t[v] = (last || ++halvings[v] > kHalvings) ? 0.0 : 0.5 * t[v];
    }
    if (test.empty() || flipped_faces(test, true, flipped) == 0) {
      if (too_far.empty()) break;
      continue;
    }
    // A face the test sees turned over with none of its corners moving is not this step's doing (one
    // that a pose crushes to a sliver, whose normal the reference's float positions do not fix): it
    // neither backs a step off nor, left over, undoes the whole step.
    std::size_t caused = 0;
    for (std::size_t item = 0; item < test.size(); ++item) {
      const std::int64_t* c = &faces_[3 * test[item]];
      if (flipped[item] && !(t[c[0]] > 0.0 || t[c[1]] > 0.0 || t[c[2]] > 0.0)) flipped[item] = 0;
      caused += flipped[item];
    }
    if (caused == 0 && too_far.empty()) break;
    for (std::size_t item = 0; item < test.size(); ++item) {
      if (!flipped[item]) continue;
      const int f = test[item];
      for (int k = 0; k < 3; ++k) {
        const std::int64_t v = faces_[3 * f + k];
        if (t[v] <= 0.0 || redo[v]) continue;  // (redo: backed off this pass already)
        backed[v] = 1;
        redo[v] = 1;
        t[v] = (last || ++halvings[v] > kHalvings) ? 0.0 : 0.5 * t[v];
      }
    }
    if (last) {  // every step around a flipping face undone; any left flipping: undo all
      std::fill(t.begin(), t.end(), 0.0);
      vertices_ = rest_before;
      parallel_chunks(pool_, n_, 512, [&](int, std::size_t b, std::size_t e) {
        for (std::size_t i = b; i < e; ++i)
          if (unknown[i] >= 0) pose_vertex(i, posed_.data());
      });
      break;
    }
  }
  backed_off_ += static_cast<std::size_t>(std::count(backed.begin(), backed.end(), 1));
}

void LevelFit::weight_step() {
  ++state_;
  const std::vector<Influences> weights_before = weights_;
  std::vector<char> changed(n_, 0);
  struct Scratch {
    std::vector<double> Q;
    std::vector<std::pair<int, double>> bones;
    Influences prior;
  };
  std::vector<Scratch> scratch(pool_ ? pool_->size() : 1);
  std::vector<std::vector<int>> by_colour(colours_);
  for (std::size_t i = 0; i < n_; ++i)
    if (freedom_[i] != kRefitNone && active_[i]) by_colour[colour_[i]].push_back(static_cast<int>(i));
  for (const std::vector<int>& group : by_colour) {
    parallel_chunks(pool_, group.size(), 16, [&](int thread, std::size_t b, std::size_t e) {
      Scratch& sc = scratch[thread];
      VertexFitter& fitter = fitters_[thread];
      for (std::size_t gi = b; gi < e; ++gi) {
        const int i = group[gi];
        // The vertex's terms as a quadric of its posed position per pose: sum w |beta_i x + c|^2.
        sc.Q.assign(10 * static_cast<std::size_t>(P_), 0.0);
        double aa = 0.0;
        // Its prior: the original's weights over the surface it stands for (its terms' original points,
        // weighted as the fit weighs them).
        Influences& prior = sc.prior;
        prior.clear();
        for (std::size_t k = vf_start_[i]; k < vf_start_[i + 1]; ++k) {
          const int f = vf_[k];
          const std::int64_t* corners = &faces_[3 * f];
          const int a = corners[0] == i ? 0 : corners[1] == i ? 1 : 2;
          for (std::size_t ti = face_terms_[f]; ti < face_terms_[f + 1]; ++ti) {
            const Term& t = terms_[ti];
            const double wb = t.fit * t.beta[a];
            aa += wb * t.beta[a];
            for (int k = 0; k < 3; ++k)
              for (const Influence& inf : o_.weights[o_.faces[3 * t.original_face + k]]) {
                const double share = wb * t.beta[a] * t.gamma[k] * inf.weight;
                auto it = std::find_if(prior.begin(), prior.end(), [&](const Influence& x) { return x.bone == inf.bone; });
                if (it == prior.end())
                  prior.push_back({inf.bone, share});
                else
                  it->weight += share;
              }
            for (int j = 0; j < P_; ++j) {
              Vec3 cvec = -target(t, j);
              for (int q = 0; q < 3; ++q)
                if (q != a) cvec += t.beta[q] * posed_corner(corners[q], j, posed_.data());
              // w |beta x + c|^2_W with W = point I + n n^T, as a quadric of x.
              double* Qj = &sc.Q[10 * j];
              Vec3 Wc = point_ * cvec;
              if (plane_) {
                const Vec3 n = target_normal(t, j);
                const double nc = n | cvec;
                Wc += nc * n;
                const double wbb = wb * t.beta[a];
                Qj[0] += wbb * n[0] * n[0], Qj[1] += wbb * n[0] * n[1], Qj[2] += wbb * n[0] * n[2];
                Qj[4] += wbb * n[1] * n[1], Qj[5] += wbb * n[1] * n[2], Qj[7] += wbb * n[2] * n[2];
              }
              Qj[3] += wb * Wc[0];
              Qj[6] += wb * Wc[1];
              Qj[8] += wb * Wc[2];
              Qj[9] += t.fit * (cvec | Wc);
            }
          }
        }
        if (!(aa > 0.0)) continue;
        for (int j = 0; j < P_; ++j) {
          sc.Q[10 * j] += point_ * aa;
          sc.Q[10 * j + 4] += point_ * aa;
          sc.Q[10 * j + 7] += point_ * aa;
        }
        // Its prior, normalised, without the bones of less than kPriorShare of it.
        double total = 0.0;
        for (const Influence& x : prior) total += x.weight;
        if (!(total > 0.0)) continue;
        for (Influence& x : prior) x.weight /= total;
        prior.erase(std::remove_if(prior.begin(), prior.end(), [](const Influence& x) { return x.weight < kPriorShare; }),
                    prior.end());
        // Support: its own bones, and its neighbours' bones that its prior has (the heaviest in the prior
        // first): a neighbour across a long edge of a coarse level moves with bones that never reach here.
        const Influences& own = weights_[i];
        auto weight_in = [](const Influences& w, int bone) {
          for (const Influence& x : w)
            if (x.bone == bone) return x.weight;
          return 0.0;
        };
        sc.bones.clear();
        for (const Influence& inf : own) sc.bones.push_back({inf.bone, 2.0});  // always kept
        for (std::size_t k = nb_start_[i]; k < nb_start_[i + 1]; ++k) {
          const int d = nb_[k];
          if (d == i) continue;
          for (const Influence& inf : weights_[d]) {
            const double in_prior = weight_in(prior, inf.bone);
            if (in_prior > 0.0 && std::none_of(sc.bones.begin(), sc.bones.end(), [&](const auto& p) { return p.first == inf.bone; }))
              sc.bones.push_back({inf.bone, in_prior});
          }
        }
        std::sort(sc.bones.begin(), sc.bones.end(), [](const auto& x, const auto& y) {
          return x.second > y.second || (x.second == y.second && x.first < y.first);
        });
        const std::size_t room = static_cast<std::size_t>(std::max<int>(
            static_cast<int>(own.size()), std::min(params_.max_support, kMaxBones)));
        if (sc.bones.size() > room) sc.bones.resize(room);
        std::sort(sc.bones.begin(), sc.bones.end());
        int bones[kMaxBones];
        double target[kMaxBones];
        const int count = static_cast<int>(sc.bones.size());
        // The pull: towards the prior on the support (the vertex's own weights where the prior has none there).
        double kept = 0.0;
        for (int k = 0; k < count; ++k) bones[k] = sc.bones[k].first, kept += (target[k] = weight_in(prior, bones[k]));
        if (!(kept > 0.0))
          for (int k = 0; k < count; ++k) target[k] = weight_in(own, bones[k]), kept = 1.0;
        for (int k = 0; k < count; ++k) target[k] /= kept;
        const Vec3 v = point(vertices_, i);
        Influences w = fitter.solve_weights(sc.Q.data(), v, bones, target, count);
        // Kept where it lowers the regularised error (the solve's objective: the example poses' error
        // plus the pull towards the prior).
        double mean_diag = 0.0;
        for (int k = 0; k < count; ++k) mean_diag += fitter.error(sc.Q.data(), v, Influences{{bones[k], 1.0}});
        const double lambda = params_.weight_regularization * mean_diag / count;
        auto objective = [&](const Influences& x) {
          double pull = 0.0;
          for (int k = 0; k < count; ++k) {
            const double dx = weight_in(x, bones[k]) - target[k];
            pull += dx * dx;
          }
          for (const Influence& inf : x)  // bones of x outside the support (none for the solve's answer)
            if (std::none_of(bones, bones + count, [&](int b) { return b == inf.bone; })) pull += inf.weight * inf.weight;
          return fitter.error(sc.Q.data(), v, x) + lambda * pull;
        };
        if (w.empty() || !(objective(w) < objective(own))) continue;
        weights_[i] = std::move(w);
        changed[i] = 1;
        pose_vertex(i, posed_.data());
      }
    });
  }
  if (!params_.check_flips) return;
  // Weights that turn a face over in some pose go back (all of that face's changed corners).
  std::vector<int> test;
  std::vector<char> flipped;
  for (;;) {
    test.clear();
    for (std::size_t f = 0; f < m_; ++f)
      if (changed[faces_[3 * f]] || changed[faces_[3 * f + 1]] || changed[faces_[3 * f + 2]]) test.push_back(static_cast<int>(f));
    if (flipped_faces(test, false, flipped) == 0) break;
    for (std::size_t item = 0; item < test.size(); ++item) {
      if (!flipped[item]) continue;
      const int f = test[item];
      for (int k = 0; k < 3; ++k) {
        const std::int64_t v = faces_[3 * f + k];
        if (!changed[v]) continue;
        changed[v] = 0;
        weights_[v] = weights_before[v];
        pose_vertex(v, posed_.data());
        ++backed_off_;
      }
    }
  }
}

}  // namespace

RefitReport refit_level(const RefitOriginal& original, const std::vector<std::int64_t>& faces,
                        const RefitConstraints& constraints, const RefitParams& params, const FitParams& fit,
                        std::vector<double>& vertices, std::vector<Influences>& weights, WorkerPool* pool) {
  const auto t0 = std::chrono::steady_clock::now();
  RefitReport report;
  for (const std::uint8_t f : constraints.freedom) report.held += f == kRefitWeightsOnly || f == kRefitNone;
  if (!params.enabled || params.max_rounds < 1 || original.n_faces() == 0 || faces.empty() ||
      constraints.freedom.size() != vertices.size() / 3)
    return report;
  LevelFit level(original, faces, constraints, params, fit, vertices, weights, pool);
  if (!level.usable()) return report;
  level.pose_all();
  if (params.check_flips) level.keep_reference();
  level.find_terms();
  double best = level.rms();
  // A round must not buy its RMS with a farther worst point (a coarse part's tip pulled in): the
  // greedy level's rest-pose Hausdorff distance, plus a margin, bounds every round.
  // The margin is at least the level's RMS: the worst point is one sample of thousands, and a bound
  // that close fluctuations cross would turn the refit on and off between nearly equal inputs.
  const double worst_bound = level.worst() + std::max(params.max_worst_growth * level.worst(), best);
  level.set_rest_bound(worst_bound);
  report.applied = true;
  report.error_before = report.error_after = best;
  report.samples = level.n_terms();
  std::vector<double> best_vertices = vertices;
  std::vector<Influences> best_weights = weights;
  bool reweigh = params.far_weight_scale > 0.0;
  for (int round = 1; round <= params.max_rounds && best > 0.0; ++round) {
    const std::size_t backed_before = level.backed_off();
    if (reweigh) level.weigh_terms();
    level.choose_active();
    if (params.fit_positions) level.position_step();
    if (params.fit_weights) level.weight_step();
    level.find_terms();
    double error = level.rms();
    if (error < best && level.worst() > worst_bound) {
      // The round moved a far point farther: the vertices of the level faces past the bound go back
      // to where they were (a few passes), the rest of the round stays. Undoing the whole round would
      // make nearly equal inputs (a float32 round trip) differ by the whole refit.
      std::vector<char> restored(vertices.size() / 3, 0);
      auto take_back = [&](const std::vector<int>& back) {
        std::vector<int> now;
        for (const int f : back)
          for (int k = 0; k < 3; ++k) {
            const std::size_t v = static_cast<std::size_t>(faces[3 * static_cast<std::size_t>(f) + k]);
            std::copy(&best_vertices[3 * v], &best_vertices[3 * v] + 3, &vertices[3 * v]);
            weights[v] = best_weights[v];
            restored[v] = 1;
            now.push_back(static_cast<int>(v));
          }
        std::sort(now.begin(), now.end());
        now.erase(std::unique(now.begin(), now.end()), now.end());  // each vertex posed by one thread
        level.pose_some(now);
      };
      // Only a face with a corner taken back can have turned over since the steps' own tests.
      auto around_restored = [&] {
        std::vector<int> out;
        for (std::size_t f = 0; 3 * f < faces.size(); ++f)
          if (restored[faces[3 * f]] || restored[faces[3 * f + 1]] || restored[faces[3 * f + 2]])
            out.push_back(static_cast<int>(f));
        return out;
      };
      for (int pass = 0; pass < 4 && level.worst() > worst_bound; ++pass) {
        take_back(level.far_faces(worst_bound));
        level.find_terms();  // fresh pairs: those of the round's state need not describe the state taken back
        error = level.rms();
      }
      // A mix of two unflipped states can still flip a face: its corners go back too (a few passes;
      // all of them back is the state before the round, which flips none).
      std::vector<int> flipped = level.flipped_now(around_restored());
      if (!flipped.empty()) {
        for (int pass = 0; pass < 4 && !flipped.empty(); ++pass) {
          take_back(flipped);
          flipped = level.flipped_now(around_restored());
        }
        level.find_terms();
        error = flipped.empty() ? level.rms() : best;
      }
    }
    if (!(error < best) || level.worst() > worst_bound) {  // the round did not help: undone
      vertices = best_vertices;
      weights = best_weights;
      if (reweigh) {  // leaning on the far points can cost more RMS than it gains: the round again, plain
        reweigh = false;
        level.set_backed_off(backed_before);
        level.pose_all();
        level.find_terms();
        level.rms();
        --round;
        continue;
      }
      break;
    }
    const double gain = (best - error) / best;
    const double best_before = best;
    best = error;
    report.rounds = round;
    report.samples = level.n_terms();
    // rms() is in % of the diagonal.
    const bool invisible = (best_before - error) < 100.0 * params.min_gain_of_diagonal;
    if (round == params.max_rounds) break;
    if (reweigh && gain < params.min_gain)
      reweigh = false;  // the reweighted rounds have settled: plain ones from there, while they gain
    else if (gain < params.min_gain || invisible)
      break;
    best_vertices = vertices;
    best_weights = weights;
  }
  report.error_after = best;
  report.backed_off = level.backed_off();
  report.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return report;
}

void refit_corner_attributes(const RefitConstraints& constraints, const std::vector<std::int64_t>& faces,
                             const std::vector<double>& vertices, std::vector<double>& corner_attributes) {
  const int c = constraints.channels;
  if (c == 0) return;
  corner_attributes.assign(faces.size() * c, kNaN);
  for (std::size_t k = 0; k < faces.size(); ++k) {
    const int wedge = constraints.corner_wedge[k];
    if (wedge < 0) continue;
    const Vec3 v = point(vertices, faces[k]);
    for (int j = 0; j < c; ++j) {
      const double* q = &constraints.wedge_models[(static_cast<std::size_t>(wedge) * c + j) * 5];
      // The same arithmetic as AttributeQuadrics::optimal_values.
      corner_attributes[k * c + j] = q[4] > 0.0 ? (q[0] * v[0] + q[1] * v[1] + q[2] * v[2] + q[3]) / q[4] : kNaN;
    }
  }
}

}  // namespace skinlod
