// Per-pose vertex quadrics (Garland-Heckbert, once per example pose) of the ORIGINAL mesh deformed
// into each pose with its own weights, and the posed positions used by the legality checks.
#pragma once

#include "skinlod/types.hh"
#include "skinlod/worker_pool.hh"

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
//
// A quadric is stored in float, relative to the vertex's own posed position in that pose (its
// origin): a plane's offset is then the distance from the vertex (about an edge length), not from
// the world origin, so float keeps what double keeps in absolute form (absolute float quadrics lose
// the small costs of fine meshes to cancellation). It halves the largest array of the core: 16
// poses of a 214k-vertex mesh are 137 MB instead of 274 MB. Callers see absolute double quadrics;
// a vertex whose posed positions change is rebased (SimplifyContext::update_posed).
struct PosedState {
  int n_poses = 0;
  std::vector<float> quadrics;  // (n_vertices, P, 10), relative to posed(v, pose)
  std::vector<double> posed;    // (n_vertices, P, 3)

  // out (P x 10) = the absolute quadrics of v; add_ adds them to acc.
  void absolute_quadric(int v, double* out) const;
  void add_absolute_quadric(int v, double* acc) const;
  // Stores the absolute quadrics q (P x 10) of v relative to its current posed positions.
  void store_quadric(int v, const double* q);
  // Adds the plane n.x + d = 0 (absolute, in pose j) with weight w to v's quadric.
  void add_plane(int v, int pose, const Vec3& n, double d, double w);
  // Multiplies v's quadrics by w (exact in relative form).
  void scale_quadric(int v, double w);

  Vec3 posed_point(int v, int pose) const {
    const double* p = &posed[(static_cast<std::size_t>(v) * n_poses + pose) * 3];
    return Vec3(p[0], p[1], p[2]);
  }
  void set_posed_point(int v, int pose, const Vec3& x) {  // then store_quadric again (see above)
    double* p = &posed[(static_cast<std::size_t>(v) * n_poses + pose) * 3];
    p[0] = x[0];
    p[1] = x[1];
    p[2] = x[2];
  }
};

// How much the poses scale rest-space lengths: the geometric mean, over the poses and the weighted
// bones of the vertices, of |det R|^(1/3) of each bone matrix's linear part R (1 for rigid motions;
// 0.01 for a mesh in centimetres under a 0.01 node scale). Rest-space quantities compared with posed
// ones (areas, lengths) go through it, so that the levels do not depend on the file's units.
// Degenerate matrices are left out; 1 when nothing is left. Same formula as skinlod.api.pose_length_scale.
double pose_length_scale(const BonePoses& poses, const std::vector<Influences>& weights);

// `weights` is indexed by vertex index of `mesh`. `seam_edges` (per edge index, may be null): the
// inner edges that get seam planes (open borders always get border planes). `pool` (may be null):
// threads to share the poses among; the result is the same on any number.
PosedState compute_posed_state(const Mesh& mesh, const std::vector<Influences>& weights,
                               const BonePoses& poses, const PoseQuadricParams& params,
                               const std::vector<char>* seam_edges = nullptr, WorkerPool* pool = nullptr);

}  // namespace skinlod
