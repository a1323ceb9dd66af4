// Small shared types of the skinlod core: the mesh, sparse skin weights, bone matrices, quadrics.
#pragma once

#include <OpenMesh/Core/Mesh/TriMesh_ArrayKernelT.hh>

#include <array>
#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

namespace skinlod {

struct MeshTraits : public OpenMesh::DefaultTraits {
  // Double precision: per-pose quadrics of a 400k-triangle character lose too much in float.
  typedef OpenMesh::Vec3d Point;
  typedef OpenMesh::Vec3d Normal;
  VertexAttributes(OpenMesh::Attributes::Status);
  EdgeAttributes(OpenMesh::Attributes::Status);
  FaceAttributes(OpenMesh::Attributes::Status);
  HalfedgeAttributes(OpenMesh::Attributes::PrevHalfedge);
};
using Mesh = OpenMesh::TriMesh_ArrayKernelT<MeshTraits>;
using Vec3 = OpenMesh::Vec3d;

// Thrown for malformed input; the bindings turn it into ValueError.
struct InputError : std::invalid_argument {
  using std::invalid_argument::invalid_argument;
};

struct Influence {
  int bone;
  double weight;
};
// Sparse skin weights of one vertex: sorted by bone, weights > 0, summing to one.
using Influences = std::vector<Influence>;

// P example poses x B bones, each an affine 3x4 matrix (row-major): M_k^j of method.md.
struct BonePoses {
  int n_poses = 0;
  int n_bones = 0;
  std::vector<double> data;  // (P, B, 3, 4)

  const double* matrix(int pose, int bone) const {
    return &data[(static_cast<std::size_t>(pose) * n_bones + bone) * 12];
  }
};

// Symmetric 4x4 quadric stored as its upper triangle: q00 q01 q02 q03 q11 q12 q13 q22 q23 q33.
using Quadric = std::array<double, 10>;

inline void add_to(double* acc, const double* q) {
  for (int i = 0; i < 10; ++i) acc[i] += q[i];
}

// x = sum_k w_k M_k [p; 1] for one pose: linear blend skinning of one point.
inline Vec3 skin_point(const BonePoses& poses, int pose, const Influences& w, const Vec3& p) {
  Vec3 x(0, 0, 0);
  for (const Influence& inf : w) {
    const double* m = poses.matrix(pose, inf.bone);
    x[0] += inf.weight * (m[0] * p[0] + m[1] * p[1] + m[2] * p[2] + m[3]);
    x[1] += inf.weight * (m[4] * p[0] + m[5] * p[1] + m[6] * p[2] + m[7]);
    x[2] += inf.weight * (m[8] * p[0] + m[9] * p[1] + m[10] * p[2] + m[11]);
  }
  return x;
}

}  // namespace skinlod
