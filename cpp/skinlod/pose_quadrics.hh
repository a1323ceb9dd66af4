// Per-pose vertex quadrics (Garland-Heckbert, once per example pose) of the ORIGINAL mesh deformed
// into each pose with its own weights, and the posed positions used by the legality checks.
#pragma once

#include "skinlod/types.hh"

#include <vector>

namespace skinlod {

struct PoseQuadricParams {
  // Weight of the planes that hold open borders in place (x squared edge length), relative to the
  // area weight of the face planes. 0 lets borders erode.
  double boundary_weight = 1.0;
  // Weight of the planes that hold seam edges (UV / normal / material seams) on their line: one
  // through the edge perpendicular to each of its two faces, x squared edge length. 0: none.
  double seam_weight = 1.0;
};

// Flat per-vertex storage indexed by vertex handle index: P quadrics (10 numbers) per vertex,
// and P posed positions (3 numbers) per vertex.
struct PosedState {
  int n_poses = 0;
  std::vector<double> quadrics;  // (n_vertices, P, 10)
  std::vector<double> posed;     // (n_vertices, P, 3)

  double* quadric(int v) { return &quadrics[static_cast<std::size_t>(v) * n_poses * 10]; }
  const double* quadric(int v) const { return &quadrics[static_cast<std::size_t>(v) * n_poses * 10]; }
  Vec3 posed_point(int v, int pose) const {
    const double* p = &posed[(static_cast<std::size_t>(v) * n_poses + pose) * 3];
    return Vec3(p[0], p[1], p[2]);
  }
  void set_posed_point(int v, int pose, const Vec3& x) {
    double* p = &posed[(static_cast<std::size_t>(v) * n_poses + pose) * 3];
    p[0] = x[0];
    p[1] = x[1];
    p[2] = x[2];
  }
};

// `weights` is indexed by vertex index of `mesh`. `seam_edges` (per edge index, may be null): the
// inner edges that get seam planes (open borders always get border planes).
PosedState compute_posed_state(const Mesh& mesh, const std::vector<Influences>& weights,
                               const BonePoses& poses, const PoseQuadricParams& params,
                               const std::vector<char>* seam_edges = nullptr);

}  // namespace skinlod
