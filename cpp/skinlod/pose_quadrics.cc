#include "skinlod/pose_quadrics.hh"

#include <cmath>

namespace skinlod {

namespace {

// w * [n; d][n; d]^T for the plane n.x + d = 0 (n unit).
void add_plane(double* q, const Vec3& n, double d, double w) {
  const double p[4] = {n[0], n[1], n[2], d};
  int idx = 0;
  for (int r = 0; r < 4; ++r)
    for (int c = r; c < 4; ++c) q[idx++] += w * p[r] * p[c];
}

}  // namespace

PosedState compute_posed_state(const Mesh& mesh, const std::vector<Influences>& weights,
                               const BonePoses& poses, const PoseQuadricParams& params) {
  PosedState state;
  const int P = poses.n_poses;
  const std::size_t nv = mesh.n_vertices();
  state.n_poses = P;
  state.quadrics.assign(nv * P * 10, 0.0);
  state.posed.assign(nv * P * 3, 0.0);

  for (const auto vh : mesh.vertices()) {
    const Vec3& p = mesh.point(vh);
    for (int j = 0; j < P; ++j) state.set_posed_point(vh.idx(), j, skin_point(poses, j, weights[vh.idx()], p));
  }

  for (int j = 0; j < P; ++j) {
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
      for (int k = 0; k < 3; ++k) add_plane(state.quadric(idx[k]) + 10 * j, unit, -(unit | x0), area);
    }
    if (params.boundary_weight <= 0.0) continue;
    // Open borders: a plane through the border edge, perpendicular to its face.
    for (const auto heh : mesh.halfedges()) {
      if (!mesh.is_boundary(heh)) continue;
      const auto inner = mesh.opposite_halfedge_handle(heh);
      const auto fh = mesh.face_handle(inner);
      if (!fh.is_valid()) continue;
      int idx[3];
      int c = 0;
      for (const auto vh : mesh.fv_range(fh)) idx[c++] = vh.idx();
      const Vec3 x0 = state.posed_point(idx[0], j);
      Vec3 fn = (state.posed_point(idx[1], j) - x0) % (state.posed_point(idx[2], j) - x0);
      const int a = mesh.from_vertex_handle(heh).idx();
      const int b = mesh.to_vertex_handle(heh).idx();
      const Vec3 pa = state.posed_point(a, j);
      const Vec3 e = state.posed_point(b, j) - pa;
      Vec3 n = e % fn;
      const double len = n.norm();
      if (!(len > 0.0)) continue;
      n /= len;
      const double w = params.boundary_weight * e.sqrnorm();
      add_plane(state.quadric(a) + 10 * j, n, -(n | pa), w);
      add_plane(state.quadric(b) + 10 * j, n, -(n | pa), w);
    }
  }
  return state;
}

}  // namespace skinlod
