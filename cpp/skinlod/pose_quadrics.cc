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
                               const BonePoses& poses, const PoseQuadricParams& params,
                               const std::vector<char>* seam_edges) {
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
      add_plane(state.quadric(a) + 10 * j, n, -(n | pa), w);
      add_plane(state.quadric(b) + 10 * j, n, -(n | pa), w);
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
  }
  return state;
}

}  // namespace skinlod
