#include "skinlod/pose_quadrics.hh"

#include <algorithm>
#include <cmath>

namespace skinlod {

namespace {

// Quadric entries q00 q01 q02 q03 q11 q12 q13 q22 q23 q33: A (3x3), b = (q03, q13, q23), c = q33,
// E(x) = x^T A x + 2 b^T x + c. Around origin o (x = o + y): b' = A o + b, c' = E(o).
// into_frame rewrites q (10, absolute) about o; add_absolute_quadric does the inverse.
void into_frame(double* q, const double* o) {
  const double ao0 = q[0] * o[0] + q[1] * o[1] + q[2] * o[2];
  const double ao1 = q[1] * o[0] + q[4] * o[1] + q[5] * o[2];
  const double ao2 = q[2] * o[0] + q[5] * o[1] + q[7] * o[2];
  q[9] += (ao0 * o[0] + ao1 * o[1] + ao2 * o[2]) + 2.0 * (q[3] * o[0] + q[6] * o[1] + q[8] * o[2]);
  q[3] += ao0;
  q[6] += ao1;
  q[8] += ao2;
}

}  // namespace

void PosedState::absolute_quadric(int v, double* out) const {
  std::fill(out, out + 10 * n_poses, 0.0);
  add_absolute_quadric(v, out);
}

void PosedState::add_absolute_quadric(int v, double* acc) const {
  // b = b' - A o, c = c' - 2 b'^T o + o^T A o, per pose (the hot path: two endpoints per solve).
  const std::size_t base = static_cast<std::size_t>(v) * n_poses;
  const float* r = &quadrics[base * 10];
  const double* o = &posed[base * 3];
  for (int j = 0; j < n_poses; ++j, r += 10, o += 3, acc += 10) {
    const double a00 = r[0], a01 = r[1], a02 = r[2], b0 = r[3], a11 = r[4], a12 = r[5], b1 = r[6], a22 = r[7],
                 b2 = r[8], c = r[9];
    const double ao0 = a00 * o[0] + a01 * o[1] + a02 * o[2];
    const double ao1 = a01 * o[0] + a11 * o[1] + a12 * o[2];
    const double ao2 = a02 * o[0] + a12 * o[1] + a22 * o[2];
    acc[0] += a00;
    acc[1] += a01;
    acc[2] += a02;
    acc[3] += b0 - ao0;
    acc[4] += a11;
    acc[5] += a12;
    acc[6] += b1 - ao1;
    acc[7] += a22;
    acc[8] += b2 - ao2;
    acc[9] += c + (ao0 * o[0] + ao1 * o[1] + ao2 * o[2]) - 2.0 * (b0 * o[0] + b1 * o[1] + b2 * o[2]);
  }
}

void PosedState::store_quadric(int v, const double* q) {
  const std::size_t base = static_cast<std::size_t>(v) * n_poses;
  double t[10];
  for (int j = 0; j < n_poses; ++j) {
    std::copy(q + 10 * j, q + 10 * j + 10, t);
    into_frame(t, &posed[(base + j) * 3]);
    float* r = &quadrics[(base + j) * 10];
    for (int i = 0; i < 10; ++i) r[i] = static_cast<float>(t[i]);
  }
}

void PosedState::add_plane(int v, int pose, const Vec3& n, double d, double w) {
  const std::size_t at = static_cast<std::size_t>(v) * n_poses + pose;
  const double* o = &posed[at * 3];
  // The same plane through the frame at o: offset d + n.o (a distance from the vertex).
  const double p[4] = {n[0], n[1], n[2], d + n[0] * o[0] + n[1] * o[1] + n[2] * o[2]};
  float* q = &quadrics[at * 10];
  int idx = 0;
  for (int r = 0; r < 4; ++r)
    for (int c = r; c < 4; ++c) q[idx++] += static_cast<float>(w * p[r] * p[c]);
}

void PosedState::scale_quadric(int v, double w) {
  float* q = &quadrics[static_cast<std::size_t>(v) * n_poses * 10];
  for (int i = 0; i < 10 * n_poses; ++i) q[i] = static_cast<float>(q[i] * w);
}

double pose_length_scale(const BonePoses& poses, const std::vector<Influences>& weights) {
  std::vector<double> use(static_cast<std::size_t>(poses.n_bones), 0.0);
  for (const Influences& w : weights)
    for (const Influence& inf : w)
      if (inf.bone >= 0 && inf.bone < poses.n_bones) use[inf.bone] += inf.weight;
  double log_sum = 0.0, total = 0.0;
  for (int j = 0; j < poses.n_poses; ++j)
    for (int b = 0; b < poses.n_bones; ++b) {
      if (!(use[b] > 0.0)) continue;
      const double* m = poses.matrix(j, b);
      const double det = std::abs(m[0] * (m[5] * m[10] - m[6] * m[9]) - m[1] * (m[4] * m[10] - m[6] * m[8]) +
                                  m[2] * (m[4] * m[9] - m[5] * m[8]));
      if (!(det > 0.0) || !std::isfinite(det)) continue;
      log_sum += use[b] * std::log(det) / 3.0;
      total += use[b];
    }
  return total > 0.0 ? std::exp(log_sum / total) : 1.0;
}

PosedState compute_posed_state(const Mesh& mesh, const std::vector<Influences>& weights,
                               const BonePoses& poses, const PoseQuadricParams& params,
                               const std::vector<char>* seam_edges, WorkerPool* pool) {
  PosedState state;
  const int P = poses.n_poses;
  const std::size_t nv = mesh.n_vertices();
  state.n_poses = P;
  state.quadrics.assign(nv * P * 10, 0.0f);
  state.posed.assign(nv * P * 3, 0.0);

  // Vertices in blocks, then the planes pose by pose: a pose's sums are its own (float sums in the
  // same face order on any thread count).
  constexpr int kBlock = 4096;
  const int blocks = static_cast<int>((nv + kBlock - 1) / kBlock);
  auto pose_vertices = [&](int, int block) {
    const std::size_t end = std::min(nv, static_cast<std::size_t>(block + 1) * kBlock);
    for (std::size_t v = static_cast<std::size_t>(block) * kBlock; v < end; ++v) {
      const Vec3& p = mesh.point(Mesh::VertexHandle(static_cast<int>(v)));
      for (int j = 0; j < P; ++j) state.set_posed_point(static_cast<int>(v), j, skin_point(poses, j, weights[v], p));
    }
  };
  auto add_pose_planes = [&](int j) {
    for (const auto fh : mesh.faces()) {
      int idx[3];
      int c = 0;
      for (const auto vh : mesh.fv_range(fh)) idx[c++] = vh.idx();
      const Vec3 x0 = state.posed_point(idx[0], j);
      const Vec3 n = (state.posed_point(idx[1], j) - x0) % (state.posed_point(idx[2], j) - x0);
      const double len = n.norm();
      if (!(len > 0.0)) continue;
      const Vec3 unit = n / len;
      const double area = 0.5 * len;
      for (int k = 0; k < 3; ++k) state.add_plane(idx[k], j, unit, -(unit | x0), area);
    }
    // A plane through the edge from `along`'s start to its end, perpendicular to `inner`'s face.
    auto add_edge_plane = [&](Mesh::HalfedgeHandle along, Mesh::HalfedgeHandle inner, double weight) {
      const auto fh = mesh.face_handle(inner);
      if (!fh.is_valid()) return;
      int idx[3];
      int c = 0;
      for (const auto vh : mesh.fv_range(fh)) idx[c++] = vh.idx();
      const Vec3 x0 = state.posed_point(idx[0], j);
      Vec3 fn = (state.posed_point(idx[1], j) - x0) % (state.posed_point(idx[2], j) - x0);
      const int a = mesh.from_vertex_handle(along).idx();
      const int b = mesh.to_vertex_handle(along).idx();
      const Vec3 pa = state.posed_point(a, j);
      const Vec3 e = state.posed_point(b, j) - pa;
      Vec3 n = e % fn;
      const double len = n.norm();
      if (!(len > 0.0)) return;
      n /= len;
      const double w = weight * e.sqrnorm();
      state.add_plane(a, j, n, -(n | pa), w);
      state.add_plane(b, j, n, -(n | pa), w);
    };
    // Open borders: a plane through the border edge, perpendicular to its face.
    if (params.boundary_weight > 0.0)
      for (const auto heh : mesh.halfedges())
        if (mesh.is_boundary(heh)) add_edge_plane(heh, mesh.opposite_halfedge_handle(heh), params.boundary_weight);
    // Seams: the same plane for each of the two faces, so that merged seam vertices stay on the line.
    if (seam_edges != nullptr && params.seam_weight > 0.0)
      for (const auto eh : mesh.edges()) {
        if (!(*seam_edges)[eh.idx()] || mesh.is_boundary(eh)) continue;
        const auto h0 = mesh.halfedge_handle(eh, 0);
        add_edge_plane(h0, h0, params.seam_weight);
        add_edge_plane(h0, mesh.halfedge_handle(eh, 1), params.seam_weight);
      }
  };
  WorkerPool caller_only(1);  // no pool given: the same loops on this thread
  WorkerPool& threads = pool != nullptr ? *pool : caller_only;
  threads.run(blocks, pose_vertices);
  // Each thread a run of consecutive poses: a vertex's P quadrics are adjacent in memory, and
  // threads on neighbouring poses would write the same cache lines face after face.
  const int runs = std::min(P, threads.size());
  threads.run(runs, [&](int, int r) {
    for (int j = r * P / runs; j < (r + 1) * P / runs; ++j) add_pose_planes(j);
  });
  return state;
}

}  // namespace skinlod
