// Exact closest points on a triangle mesh: a static AABB tree (BVH) with branch-and-bound queries.
// Used by the evaluation (Metro-style surface distance over poses) and the weight-transfer baseline.
// Plain C++17, double precision, no Python and no OpenMesh.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

namespace skinlod {

// Closest point on triangle (a, b, c) to p: Ericson's Voronoi-region test (Real-Time Collision
// Detection, 5.1.5); inside the face the distance is taken to the supporting plane. A triangle whose
// area is negligible against its edge lengths (degenerate: |ab x ac| <= 1e-7 * longest edge^2, i.e.
// a height below 1e-7 of its longest edge; repeated corners included) is treated as its three edges,
// where the plane and the face's barycentric coordinates are ill-conditioned. Writes the barycentric
// coordinates (u, v, w) of the closest point x = u a + v b + w c (u, v, w >= 0, sum 1) and returns
// |p - x|^2.
double closest_point_on_triangle(const double p[3], const double a[3], const double b[3], const double c[3],
                                 double bary[3]);

// True when closest_point_on_triangle treats the triangle as its edges (see above).
bool triangle_is_degenerate(const double a[3], const double b[3], const double c[3]);

class TriangleTree {
 public:
  // V: (nv, 3) vertex positions, F: (nf, 3) vertex indices (row-major). Both are copied.
  // Throws InputError (a std::invalid_argument) for an empty mesh, an index outside 0..nv-1 or a
  // non-finite coordinate.
  TriangleTree(const double* V, std::size_t nv, const std::int64_t* F, std::size_t nf);

  // For each of the nq points q (nq, 3): the squared distance to the mesh, the index of the closest
  // face (into F) and the barycentric coordinates (nq, 3) of the closest point on it (corner order of
  // F's row). Ties between faces go to either. Non-finite queries give NaN distance and face -1
  // (infinite distance and face -1 if every squared distance overflows).
  // threads = 0: std::thread::hardware_concurrency(); small batches run on the calling thread.
  // hints: none, or per query a face (row of F, -1 for none) near its answer, e.g. the answer for the
  // same point before the vertices moved: its distance seeds the search (the answers are the same up to
  // ties between faces).
  void closest(const double* q, std::size_t nq, double* sq_dist, std::int64_t* face, double* bary,
               unsigned threads = 0, const std::int64_t* hints = nullptr) const;

  // The same mesh with its vertices moved: V (nv, 3) the new positions, F the rows given to the
  // constructor. The triangles and every box follow; the splits stay, so queries stay exact and slow
  // down only as far as the moves spoil the splits (a fraction of a rebuild's cost for small moves).
  // Throws InputError as the constructor does.
  void move_vertices(const double* V, std::size_t nv, const std::int64_t* F);

  std::size_t n_faces() const { return tris_.size(); }
  std::size_t n_nodes() const { return nodes_.size(); }
  int depth() const { return depth_; }

 private:
  // 32 bytes; siblings are adjacent (left child at an even index): one 64-byte block holds both.
  // Boxes are float, rounded outward: the box distance stays a lower bound of the exact distance.
  struct alignas(32) Node {
    float lo[3];
    float hi[3];
    std::uint32_t first;  // internal: index of the left child (right = first + 1); leaf: first triangle
    std::uint32_t count;  // 0 for an internal node, else the number of triangles in the leaf
  };
  struct Tri {
    double a[3], b[3], c[3];
    std::int64_t id;  // row of F
    bool degenerate;  // triangle_is_degenerate(a, b, c)
  };

  struct Prim {  // a triangle while building: its float box (rounded outward), centre and row
    float lo[3], hi[3], c[3];
    std::uint32_t id;
  };

  struct Subtree {
    std::vector<Node> nodes;
    int depth = 0;
  };

  void build(std::vector<Prim>& prims);
  static Subtree build_subtree(std::vector<Prim>& prims, std::uint32_t begin, std::uint32_t end, int depth,
                               const float* bounds, int par_levels);
  static void attach(std::vector<Node>& nodes, std::uint32_t slot, const Subtree& sub);
  // One query; hint, other = triangle slots whose distances seed the bound (or UINT32_MAX). Returns the slot.
  std::uint32_t query(const double q[3], std::uint32_t hint, std::uint32_t other, double& best, double bary[3]) const;

  std::vector<Node> nodes_;
  std::vector<Tri> tris_;
  std::vector<std::uint32_t> slot_of_face_;  // row of F -> its slot in tris_
  int depth_ = 0;
};

}  // namespace skinlod
