// Exact point-to-triangle distance and the AABB tree answering closest-point queries over a mesh.
#include "skinlod/closest_point.hh"

#include "skinlod/types.hh"  // InputError

#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>
#include <numeric>
#include <string>
#include <future>
#include <thread>

#if defined(__SSE2__) || defined(_M_X64)
#include <emmintrin.h>
#endif

namespace skinlod {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr std::uint32_t kNone = std::numeric_limits<std::uint32_t>::max();
constexpr std::uint32_t kLeafSize = 4;
constexpr int kMaxDepth = 96;  // SAH to depth 40, then medians: < 40 + log2(2^32 / kLeafSize) + 1

inline double dot(const double* a, const double* b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
inline void sub(const double* a, const double* b, double* out) {
  out[0] = a[0] - b[0];
  out[1] = a[1] - b[1];
  out[2] = a[2] - b[2];
}
inline void cross(const double* a, const double* b, double* out) {
  out[0] = a[1] * b[2] - a[2] * b[1];
  out[1] = a[2] * b[0] - a[0] * b[2];
  out[2] = a[0] * b[1] - a[1] * b[0];
}
// |p - (a + t (b - a))|^2
inline double sq_dist_to(const double* p, const double* a, const double* ab, double t) {
  const double x = p[0] - (a[0] + t * ab[0]);
  const double y = p[1] - (a[1] + t * ab[1]);
  const double z = p[2] - (a[2] + t * ab[2]);
  return x * x + y * y + z * z;
}
inline double sq_dist_pts(const double* p, const double* a) {
  const double x = p[0] - a[0], y = p[1] - a[1], z = p[2] - a[2];
  return x * x + y * y + z * z;
}

// Closest point on segment [a, b] (a zero-length one included): returns |p - x|^2, t in [0, 1].
inline double segment(const double* p, const double* a, const double* b, double& t) {
  double ab[3], ap[3];
  sub(b, a, ab);
  sub(p, a, ap);
  const double len2 = dot(ab, ab);
  t = len2 > 0.0 ? std::clamp(dot(ap, ab) / len2, 0.0, 1.0) : 0.0;
  return sq_dist_to(p, a, ab, t);
}

// The three edges of a degenerate triangle.
double closest_on_edges(const double* p, const double* a, const double* b, const double* c, double* bary) {
  double t;
  double best = segment(p, a, b, t);
  bary[0] = 1.0 - t, bary[1] = t, bary[2] = 0.0;
  double d = segment(p, b, c, t);
  if (d < best) best = d, bary[0] = 0.0, bary[1] = 1.0 - t, bary[2] = t;
  d = segment(p, c, a, t);
  if (d < best) best = d, bary[0] = t, bary[1] = 0.0, bary[2] = 1.0 - t;
  return best;
}

// Ericson's region test for a non-degenerate triangle. The scaled barycentric coordinates va, vb, vc
// (|n|^2 times those of p's projection on the plane) are computed as n . (edge x (p - corner)) rather
// than with Ericson's Lagrange-identity products of dot products: equal in exact arithmetic, but the
// error then scales with |n| instead of |ab|^2, which keeps thin triangles and far points exact.
inline double closest_regular(const double* p, const double* a, const double* b, const double* c, double* bary) {
  double ab[3], ac[3], ap[3];
  sub(b, a, ab);
  sub(c, a, ac);
  sub(p, a, ap);
  const double d1 = dot(ab, ap), d2 = dot(ac, ap);
  if (d1 <= 0.0 && d2 <= 0.0) {  // vertex region a
    bary[0] = 1.0, bary[1] = 0.0, bary[2] = 0.0;
    return dot(ap, ap);
  }
  double bp[3];
  sub(p, b, bp);
  const double d3 = dot(ab, bp), d4 = dot(ac, bp);
  if (d3 >= 0.0 && d4 <= d3) {  // vertex region b
    bary[0] = 0.0, bary[1] = 1.0, bary[2] = 0.0;
    return dot(bp, bp);
  }
  double n[3], t[3];
  cross(ab, ac, n);
  cross(ab, ap, t);
  const double vc = dot(n, t);
  if (vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0) {  // edge region ab
    const double v = d1 / (d1 - d3);
    bary[0] = 1.0 - v, bary[1] = v, bary[2] = 0.0;
    return sq_dist_to(p, a, ab, v);
  }
  double cp[3];
  sub(p, c, cp);
  const double d5 = dot(ab, cp), d6 = dot(ac, cp);
  if (d6 >= 0.0 && d5 <= d6) {  // vertex region c
    bary[0] = 0.0, bary[1] = 0.0, bary[2] = 1.0;
    return dot(cp, cp);
  }
  cross(ap, ac, t);
  const double vb = dot(n, t);
  if (vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0) {  // edge region ac
    const double w = d2 / (d2 - d6);
    bary[0] = 1.0 - w, bary[1] = 0.0, bary[2] = w;
    return sq_dist_to(p, a, ac, w);
  }
  double bc[3];
  sub(c, b, bc);
  cross(bc, bp, t);
  const double va = dot(n, t);
  if (va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0) {  // edge region bc
    const double w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
    bary[0] = 0.0, bary[1] = 1.0 - w, bary[2] = w;
    return sq_dist_to(p, b, bc, w);
  }
  // Face region: the distance to the plane, h^2 / |n|^2.
  const double h = dot(ap, n);
  const double u = std::max(va, 0.0), v = std::max(vb, 0.0), w = std::max(vc, 0.0);
  const double s = u + v + w;
  if (s > 0.0) {
    bary[0] = u / s, bary[1] = v / s, bary[2] = w / s;
  } else {  // unreachable for a non-degenerate triangle; keep the output valid anyway
    bary[0] = bary[1] = bary[2] = 1.0 / 3.0;
  }
  return h * h / dot(n, n);
}

inline float round_down(double x) {
  float f = static_cast<float>(x);
  if (static_cast<double>(f) > x) f = std::nextafter(f, -std::numeric_limits<float>::infinity());
  return f;
}
inline float round_up(double x) {
  float f = static_cast<float>(x);
  if (static_cast<double>(f) < x) f = std::nextafter(f, std::numeric_limits<float>::infinity());
  return f;
}

}  // namespace

bool triangle_is_degenerate(const double a[3], const double b[3], const double c[3]) {
  double ab[3], ac[3], bc[3], n[3];
  sub(b, a, ab);
  sub(c, a, ac);
  sub(c, b, bc);
  cross(ab, ac, n);
  const double longest2 = std::max({dot(ab, ab), dot(ac, ac), dot(bc, bc)});
  return !(dot(n, n) > 1e-14 * longest2 * longest2);
}

double closest_point_on_triangle(const double p[3], const double a[3], const double b[3], const double c[3],
                                 double bary[3]) {
  if (triangle_is_degenerate(a, b, c)) return closest_on_edges(p, a, b, c, bary);
  return closest_regular(p, a, b, c, bary);
}

TriangleTree::TriangleTree(const double* V, std::size_t nv, const std::int64_t* F, std::size_t nf) {
  if (nv == 0 || nf == 0) throw InputError("closest points need a non-empty mesh (vertices and faces)");
  if (nf >= static_cast<std::size_t>(kNone) / 2)
    throw InputError("too many faces for the closest-point tree: " + std::to_string(nf));
  for (std::size_t i = 0; i < 3 * nv; ++i)
    if (!std::isfinite(V[i]))
      throw InputError("vertices[" + std::to_string(i / 3) + "] has a NaN or infinite coordinate");
  for (std::size_t i = 0; i < 3 * nf; ++i)
    if (F[i] < 0 || static_cast<std::uint64_t>(F[i]) >= nv)
      throw InputError("faces[" + std::to_string(i / 3) + "] refers to vertex " + std::to_string(F[i]) +
                       ", outside 0.." + std::to_string(nv - 1));

  std::vector<Tri> tris(nf);
  std::vector<Prim> prims(nf);
  for (std::size_t f = 0; f < nf; ++f) {
    Tri& t = tris[f];
    Prim& p = prims[f];
    for (int k = 0; k < 3; ++k) {
      t.a[k] = V[3 * F[3 * f + 0] + k];
      t.b[k] = V[3 * F[3 * f + 1] + k];
      t.c[k] = V[3 * F[3 * f + 2] + k];
      p.lo[k] = round_down(std::min({t.a[k], t.b[k], t.c[k]}));
      p.hi[k] = round_up(std::max({t.a[k], t.b[k], t.c[k]}));
      p.c[k] = 0.5f * (p.lo[k] + p.hi[k]);
    }
    p.id = static_cast<std::uint32_t>(f);
    t.id = static_cast<std::int64_t>(f);
    t.degenerate = triangle_is_degenerate(t.a, t.b, t.c);
  }
  build(prims);
  tris_.resize(nf);
  slot_of_face_.resize(nf);
  for (std::size_t i = 0; i < nf; ++i) {
    tris_[i] = tris[prims[i].id];
    slot_of_face_[prims[i].id] = static_cast<std::uint32_t>(i);
  }
}

void TriangleTree::move_vertices(const double* V, std::size_t nv, const std::int64_t* F) {
  for (std::size_t i = 0; i < 3 * nv; ++i)
    if (!std::isfinite(V[i]))
      throw InputError("vertices[" + std::to_string(i / 3) + "] has a NaN or infinite coordinate");
  for (Tri& t : tris_) {
    const std::int64_t* row = &F[3 * t.id];
    for (int c = 0; c < 3; ++c)
      if (row[c] < 0 || static_cast<std::uint64_t>(row[c]) >= nv)
        throw InputError("faces[" + std::to_string(t.id) + "] refers to vertex " + std::to_string(row[c]) +
                         ", outside 0.." + std::to_string(nv - 1));
    for (int k = 0; k < 3; ++k) {
      t.a[k] = V[3 * row[0] + k];
      t.b[k] = V[3 * row[1] + k];
      t.c[k] = V[3 * row[2] + k];
    }
    t.degenerate = triangle_is_degenerate(t.a, t.b, t.c);
  }
  // Children come after their parent (node 1 is the root's pad): one backward sweep sets every box.
  for (std::size_t i = nodes_.size(); i-- > 0;) {
    if (i == 1) continue;
    Node& node = nodes_[i];
    float lo[3] = {std::numeric_limits<float>::infinity(), std::numeric_limits<float>::infinity(),
                   std::numeric_limits<float>::infinity()};
    float hi[3] = {-lo[0], -lo[1], -lo[2]};
    if (node.count > 0) {
      for (std::uint32_t s = node.first; s < node.first + node.count; ++s) {
        const Tri& t = tris_[s];
        for (int k = 0; k < 3; ++k) {
          lo[k] = std::min(lo[k], round_down(std::min({t.a[k], t.b[k], t.c[k]})));
          hi[k] = std::max(hi[k], round_up(std::max({t.a[k], t.b[k], t.c[k]})));
        }
      }
    } else {
      for (std::uint32_t child = node.first; child < node.first + 2; ++child)
        for (int k = 0; k < 3; ++k) {
          lo[k] = std::min(lo[k], nodes_[child].lo[k]);
          hi[k] = std::max(hi[k], nodes_[child].hi[k]);
        }
    }
    std::copy(lo, lo + 3, node.lo);
    std::copy(hi, hi + 3, node.hi);
  }
}

namespace {
constexpr float kInfF = std::numeric_limits<float>::infinity();

struct Box {
  float lo[3] = {kInfF, kInfF, kInfF};
  float hi[3] = {-kInfF, -kInfF, -kInfF};
  void grow(const float* l, const float* h) {
    for (int k = 0; k < 3; ++k) lo[k] = std::min(lo[k], l[k]), hi[k] = std::max(hi[k], h[k]);
  }
  void grow(const Box& b) { grow(b.lo, b.hi); }
  void grow(const float* p) { grow(p, p); }
  // Half the surface area (only ratios matter); 0 for an empty box.
  double half_area() const {
    if (!(lo[0] <= hi[0])) return 0.0;
    const double x = double(hi[0]) - lo[0], y = double(hi[1]) - lo[1], z = double(hi[2]) - lo[2];
    return x * y + y * z + z * x;
  }
};

constexpr int kMaxBinnedDepth = 40;
constexpr int kBins = 16;
// Nodes of at most this many triangles split at the median (no binning): the bins' fixed cost per node
// made most of the build time near the leaves, for little better queries (subdiv2: build 0.18 -> 0.13 s,
// 200k queries 0.32 -> 0.35 s).
constexpr std::uint32_t kBinnedMin = 64;

// Bin of a centre coordinate; the SSE binning below computes exactly the same float expression.
inline int bin_of(float c, float lo, float scale) {
  return static_cast<int>(std::min(std::max((c - lo) * scale, 0.0f), static_cast<float>(kBins - 1)));
}

// Per bin of each axis: the number of triangles, the bounds of their boxes and of their centres.
struct Bins {
  std::uint32_t n[3][kBins] = {};
  Box box[3][kBins];
  Box centre[3][kBins];
};

template <class P>
void bin_prims(const P* prims, std::uint32_t count, const float* clo, const float* scale, Bins& out) {
#if defined(__SSE2__) || defined(_M_X64)
  // Lane 3 of every load is the next field (ignored). SIMD min/max keeps each bin update short,
  // which matters as neighbouring triangles often update the same bin.
  static_assert(sizeof(P) == 40, "Prim layout: lo[3], hi[3], c[3], id");
  alignas(16) float blo[3][kBins][4], bhi[3][kBins][4], clo4[3][kBins][4], chi4[3][kBins][4];
  for (int k = 0; k < 3; ++k)
    for (int b = 0; b < kBins; ++b) {
      _mm_store_ps(blo[k][b], _mm_set1_ps(kInfF));
      _mm_store_ps(bhi[k][b], _mm_set1_ps(-kInfF));
      _mm_store_ps(clo4[k][b], _mm_set1_ps(kInfF));
      _mm_store_ps(chi4[k][b], _mm_set1_ps(-kInfF));
    }
  const __m128 lo0 = _mm_setr_ps(clo[0], clo[1], clo[2], 0.0f);
  const __m128 sc = _mm_setr_ps(scale[0], scale[1], scale[2], 0.0f);
  const __m128 zero = _mm_setzero_ps(), top = _mm_set1_ps(static_cast<float>(kBins - 1));
  for (std::uint32_t i = 0; i < count; ++i) {
    const P& p = prims[i];
    const __m128 lo = _mm_loadu_ps(p.lo), hi = _mm_loadu_ps(p.hi), c = _mm_loadu_ps(p.c);
    const __m128 f = _mm_min_ps(_mm_max_ps(_mm_mul_ps(_mm_sub_ps(c, lo0), sc), zero), top);
    alignas(16) std::int32_t idx[4];
    _mm_store_si128(reinterpret_cast<__m128i*>(idx), _mm_cvttps_epi32(f));
    for (int k = 0; k < 3; ++k) {
      const int b = idx[k];
      ++out.n[k][b];
      _mm_store_ps(blo[k][b], _mm_min_ps(_mm_load_ps(blo[k][b]), lo));
      _mm_store_ps(bhi[k][b], _mm_max_ps(_mm_load_ps(bhi[k][b]), hi));
      _mm_store_ps(clo4[k][b], _mm_min_ps(_mm_load_ps(clo4[k][b]), c));
      _mm_store_ps(chi4[k][b], _mm_max_ps(_mm_load_ps(chi4[k][b]), c));
    }
  }
  for (int k = 0; k < 3; ++k)
    for (int b = 0; b < kBins; ++b) {
      out.box[k][b].grow(blo[k][b], bhi[k][b]);
      out.centre[k][b].grow(clo4[k][b], chi4[k][b]);
    }
#else
  for (std::uint32_t i = 0; i < count; ++i) {
    const P& p = prims[i];
    for (int k = 0; k < 3; ++k) {
      const int b = bin_of(p.c[k], clo[k], scale[k]);
      ++out.n[k][b];
      out.box[k][b].grow(p.lo, p.hi);
      out.centre[k][b].grow(p.c);
    }
  }
#endif
}

template <class P>
void bounds(const P* prims, std::uint32_t count, Box& box, Box& centre) {
  for (std::uint32_t i = 0; i < count; ++i) {
    box.grow(prims[i].lo, prims[i].hi);
    centre.grow(prims[i].c);
  }
}

constexpr std::uint32_t kParallelMin = 1u << 15;  // subtrees smaller than this are built serially

// Splits prims[begin, end) (more than kLeafSize) in two and returns the split index with the
// children's bounds (left box, left centres, right box, right centres): binned surface-area
// heuristic over the triangles' box centres (one pass bins all three axes); the median along the
// longest centre extent for small nodes (kBinnedMin), when the SAH finds no split or when the tree
// gets deep, which bounds the depth by kMaxBinnedDepth + log2(nf).
template <class P>
std::uint32_t split(std::vector<P>& prims, std::uint32_t begin, std::uint32_t end, int depth, const float* clo,
                    const float* chi, Box (&out)[4]) {
  const std::uint32_t count = end - begin;
  int best_axis = -1, best_bin = 0;
  float scale[3] = {0.0f, 0.0f, 0.0f};
  Bins bins;
  if (depth < kMaxBinnedDepth && count > kBinnedMin) {
    for (int k = 0; k < 3; ++k) {
      const float extent = chi[k] - clo[k];
      scale[k] = extent > 0.0f ? kBins / extent : 0.0f;
    }
    bin_prims(prims.data() + begin, count, clo, scale, bins);
    double best_cost = kInf;
    for (int k = 0; k < 3; ++k) {
      if (scale[k] == 0.0f) continue;
      double right_cost[kBins];  // cost of the bins after split b
      Box right;
      std::uint32_t rn = 0;
      for (int b = kBins - 1; b > 0; --b) {
        rn += bins.n[k][b];
        right.grow(bins.box[k][b]);
        right_cost[b - 1] = rn * right.half_area();
      }
      Box left;
      std::uint32_t ln = 0;
      for (int b = 0; b < kBins - 1; ++b) {
        ln += bins.n[k][b];
        left.grow(bins.box[k][b]);
        if (ln == 0 || ln == count) continue;
        const double cost = ln * left.half_area() + right_cost[b];
        if (cost < best_cost) best_cost = cost, best_axis = k, best_bin = b;
      }
    }
  }
  if (best_axis >= 0) {
    const int k = best_axis;
    const std::uint32_t mid = static_cast<std::uint32_t>(
        std::partition(prims.begin() + begin, prims.begin() + end,
                       [&](const P& p) { return bin_of(p.c[k], clo[k], scale[k]) <= best_bin; }) -
        prims.begin());
    if (mid > begin && mid < end) {
      for (int b = 0; b < kBins; ++b) {
        Box* side = b <= best_bin ? out : out + 2;
        side[0].grow(bins.box[k][b]);
        side[1].grow(bins.centre[k][b]);
      }
      return mid;
    }
  }
  int k = 0;
  for (int j = 1; j < 3; ++j)
    if (chi[j] - clo[j] > chi[k] - clo[k]) k = j;
  const std::uint32_t mid = begin + count / 2;
  std::nth_element(prims.begin() + begin, prims.begin() + mid, prims.begin() + end,
                   [k](const P& x, const P& y) { return x.c[k] < y.c[k]; });
  bounds(prims.data() + begin, mid - begin, out[0], out[1]);
  bounds(prims.data() + mid, end - mid, out[2], out[3]);
  return mid;
}

// float[24] of the four boxes, as the build tasks store bounds: box lo, hi, centres lo, hi per child.
inline void flatten(const Box (&boxes)[4], float* out) {
  for (int i = 0; i < 4; ++i)
    for (int k = 0; k < 3; ++k) out[6 * i + k] = boxes[i].lo[k], out[6 * i + 3 + k] = boxes[i].hi[k];
}
}  // namespace

// The subtree of prims[begin, end) with bounds (box, centres), as a node array of its own: root at
// 0, a pad at 1, sibling pairs from 2 (even indices); leaves refer to prims by global index. Large
// subtrees build their two halves in parallel (par_levels more levels of threads).
TriangleTree::Subtree TriangleTree::build_subtree(std::vector<Prim>& prims, std::uint32_t begin, std::uint32_t end,
                                                  int depth, const float* bounds6x2, int par_levels) {
  Subtree sub;
  const std::uint32_t count = end - begin;
  if (par_levels > 0 && count >= kParallelMin) {
    Box boxes[4];
    const std::uint32_t mid = split(prims, begin, end, depth, bounds6x2 + 6, bounds6x2 + 9, boxes);
    float child[24];
    flatten(boxes, child);
    auto right = std::async(std::launch::async, [&] {
      return build_subtree(prims, mid, end, depth + 1, child + 12, par_levels - 1);
    });
    Subtree left = build_subtree(prims, begin, mid, depth + 1, child, par_levels - 1);
    Subtree r = right.get();
    sub.nodes.resize(4);
    Node& root = sub.nodes[0];
    for (int k = 0; k < 3; ++k) root.lo[k] = bounds6x2[k], root.hi[k] = bounds6x2[3 + k];
    root.first = 2;
    root.count = 0;
    attach(sub.nodes, 2, left);
    attach(sub.nodes, 3, r);
    sub.depth = 1 + std::max(left.depth, r.depth);
    return sub;
  }

  sub.nodes.reserve(2 * (count / kLeafSize + 2) + 2);
  sub.nodes.resize(2);
  struct Task {
    std::uint32_t node, begin, end;
    int depth;
    float bounds[12];  // box lo, hi; centres lo, hi
  };
  std::vector<Task> tasks(1);
  tasks[0] = {0, begin, end, 1, {}};
  std::copy(bounds6x2, bounds6x2 + 12, tasks[0].bounds);
  while (!tasks.empty()) {
    const Task t = tasks.back();
    tasks.pop_back();
    sub.depth = std::max(sub.depth, t.depth);
    if (depth + t.depth > kMaxDepth) throw std::logic_error("closest-point tree deeper than expected");
    Node& node = sub.nodes[t.node];
    for (int k = 0; k < 3; ++k) node.lo[k] = t.bounds[k], node.hi[k] = t.bounds[3 + k];
    const std::uint32_t n = t.end - t.begin;
    if (n <= kLeafSize) {
      node.first = t.begin;
      node.count = n;
      continue;
    }
    const std::uint32_t left = static_cast<std::uint32_t>(sub.nodes.size());
    node.first = left;  // `node` is not used after the resize below
    node.count = 0;
    sub.nodes.resize(sub.nodes.size() + 2);
    Box boxes[4];
    const std::uint32_t mid = split(prims, t.begin, t.end, depth + t.depth - 1, t.bounds + 6, t.bounds + 9, boxes);
    float child[24];
    flatten(boxes, child);
    Task l{left, t.begin, mid, t.depth + 1, {}}, r{left + 1, mid, t.end, t.depth + 1, {}};
    std::copy(child, child + 12, l.bounds);
    std::copy(child + 12, child + 24, r.bounds);
    tasks.push_back(r);
    tasks.push_back(l);
  }
  return sub;
}

// Puts sub's root at nodes[slot] and appends the rest, renumbering internal children.
void TriangleTree::attach(std::vector<Node>& nodes, std::uint32_t slot, const Subtree& sub) {
  const std::uint32_t base = static_cast<std::uint32_t>(nodes.size());  // even: nodes come in pairs
  auto moved = [&](const Node& node) {
    Node n = node;
    if (n.count == 0) n.first = base + n.first - 2;
    return n;
  };
  nodes[slot] = moved(sub.nodes[0]);
  for (std::size_t i = 2; i < sub.nodes.size(); ++i) nodes.push_back(moved(sub.nodes[i]));
}

void TriangleTree::build(std::vector<Prim>& prims) {
  Box box, centre;
  bounds(prims.data(), static_cast<std::uint32_t>(prims.size()), box, centre);
  float b[12];
  for (int k = 0; k < 3; ++k) {
    b[k] = box.lo[k], b[3 + k] = box.hi[k];
    b[6 + k] = centre.lo[k], b[9 + k] = centre.hi[k];
  }
  // Four levels of halves in parallel (up to 16 tasks): SAH splits are often lopsided, so several
  // tasks per core balance the load. The tree is the same whatever the threading.
  const int par_levels = std::thread::hardware_concurrency() > 1 ? 4 : 0;
  Subtree sub = build_subtree(prims, 0, static_cast<std::uint32_t>(prims.size()), 0, b, par_levels);
  nodes_ = std::move(sub.nodes);
  depth_ = sub.depth;
}

namespace {
inline double box_sq_dist(const float* lo, const float* hi, const double* q) {
  double s = 0.0;
  for (int k = 0; k < 3; ++k) {
    const double l = lo[k], h = hi[k];
    const double d = q[k] < l ? l - q[k] : (q[k] > h ? q[k] - h : 0.0);
    s += d * d;
  }
  return s;
}
}  // namespace

std::uint32_t TriangleTree::query(const double q[3], std::uint32_t hint, std::uint32_t other, double& best,
                                  double bary[3]) const {
  std::uint32_t slot = kNone;
  best = kInf;
  double b[3];
  auto visit = [&](std::uint32_t i) {
    const Tri& t = tris_[i];
    const double d = t.degenerate ? closest_on_edges(q, t.a, t.b, t.c, b) : closest_regular(q, t.a, t.b, t.c, b);
    if (d < best) {
      best = d;
      slot = i;
      bary[0] = b[0], bary[1] = b[1], bary[2] = b[2];
    }
  };
  if (hint != kNone) visit(hint);
  if (other != kNone && other != hint) visit(other);

  struct Entry {
    std::uint32_t node;
    double d;
  };
  Entry stack[kMaxDepth + 2];
  int sp = 0;
  std::uint32_t idx = 0;
  if (!(box_sq_dist(nodes_[0].lo, nodes_[0].hi, q) < best)) return slot;
  for (;;) {
    const Node& n = nodes_[idx];
    if (n.count != 0) {
      for (std::uint32_t i = n.first; i < n.first + n.count; ++i) visit(i);
    } else {
      std::uint32_t near = n.first, far = n.first + 1;
      double dn = box_sq_dist(nodes_[near].lo, nodes_[near].hi, q);
      double df = box_sq_dist(nodes_[far].lo, nodes_[far].hi, q);
      if (df < dn) std::swap(near, far), std::swap(dn, df);
      if (dn < best) {
        if (df < best) stack[sp++] = {far, df};
        idx = near;
        continue;
      }
    }
    bool more = false;
    while (sp > 0) {
      const Entry e = stack[--sp];
      if (e.d < best) {
        idx = e.node;
        more = true;
        break;
      }
    }
    if (!more) break;
  }
  return slot;
}

namespace {
// 3 x 21-bit Morton code of p in the box [lo, lo + 1 / inv_extent].
inline std::uint64_t spread21(std::uint64_t x) {
  x &= 0x1fffff;
  x = (x | x << 32) & 0x1f00000000ffffULL;
  x = (x | x << 16) & 0x1f0000ff0000ffULL;
  x = (x | x << 8) & 0x100f00f00f00f00fULL;
  x = (x | x << 4) & 0x10c30c30c30c30c3ULL;
  x = (x | x << 2) & 0x1249249249249249ULL;
  return x;
}
inline std::uint64_t morton(const double* p, const double* lo, const double* scale) {
  std::uint64_t c[3];
  for (int k = 0; k < 3; ++k) {
    const double t = std::clamp((p[k] - lo[k]) * scale[k], 0.0, 2097151.0);
    c[k] = static_cast<std::uint64_t>(t);
  }
  return spread21(c[0]) | spread21(c[1]) << 1 | spread21(c[2]) << 2;
}

template <class F>
void parallel_chunks(std::size_t n, std::size_t chunk, unsigned n_threads, F&& body) {
  if (n_threads <= 1) {
    for (std::size_t b = 0; b < n; b += chunk) body(b, std::min(n, b + chunk));
    return;
  }
  std::atomic<std::size_t> next{0};
  auto worker = [&]() {
    for (;;) {
      const std::size_t b = next.fetch_add(chunk);
      if (b >= n) return;
      body(b, std::min(n, b + chunk));
    }
  };
  std::vector<std::thread> pool;
  pool.reserve(n_threads - 1);
  for (unsigned t = 1; t < n_threads; ++t) pool.emplace_back(worker);
  worker();
  for (std::thread& t : pool) t.join();
}
}  // namespace

void TriangleTree::closest(const double* q, std::size_t nq, double* sq_dist, std::int64_t* face, double* bary,
                           unsigned threads, const std::int64_t* hints) const {
  constexpr std::size_t kChunk = 1024;
  unsigned n_threads = threads ? threads : std::max(1u, std::thread::hardware_concurrency());
  n_threads = static_cast<unsigned>(std::min<std::size_t>(n_threads, (nq + 4 * kChunk - 1) / (4 * kChunk)));

  // Visit the queries in Morton order of their position: neighbours then share the tree's upper
  // levels in cache, and the previous answer seeds a tight bound for the next query.
  std::vector<std::pair<std::uint64_t, std::uint32_t>> order;
  const bool sort = nq >= 256 && nq < kNone;
  if (sort) {
    double lo[3] = {kInf, kInf, kInf}, hi[3] = {-kInf, -kInf, -kInf};
    for (std::size_t i = 0; i < nq; ++i)
      for (int k = 0; k < 3; ++k)
        if (std::isfinite(q[3 * i + k])) lo[k] = std::min(lo[k], q[3 * i + k]), hi[k] = std::max(hi[k], q[3 * i + k]);
    double scale[3];
    for (int k = 0; k < 3; ++k) scale[k] = hi[k] > lo[k] ? 2097151.0 / (hi[k] - lo[k]) : 0.0;
    order.resize(nq);
    parallel_chunks(nq, 1 << 16, n_threads, [&](std::size_t b, std::size_t e) {
      for (std::size_t i = b; i < e; ++i) order[i] = {morton(q + 3 * i, lo, scale), static_cast<std::uint32_t>(i)};
    });
    std::sort(order.begin(), order.end());
  }

  parallel_chunks(nq, kChunk, n_threads, [&](std::size_t begin, std::size_t end) {
    std::uint32_t hint = kNone;
    for (std::size_t j = begin; j < end; ++j) {
      const std::size_t i = sort ? order[j].second : j;
      const double* p = q + 3 * i;
      double* bc = bary + 3 * i;
      if (!(std::isfinite(p[0]) && std::isfinite(p[1]) && std::isfinite(p[2]))) {
        sq_dist[i] = std::numeric_limits<double>::quiet_NaN();
        face[i] = -1;
        bc[0] = bc[1] = bc[2] = std::numeric_limits<double>::quiet_NaN();
        continue;
      }
      double d;
      std::uint32_t own = kNone;
      if (hints != nullptr && hints[i] >= 0 && static_cast<std::size_t>(hints[i]) < slot_of_face_.size())
        own = slot_of_face_[hints[i]];
      const std::uint32_t slot = query(p, own != kNone ? own : hint, own != kNone ? hint : kNone, d, bc);
      if (slot == kNone) {  // every distance overflowed (coordinates near 1e154 or beyond)
        sq_dist[i] = kInf;
        face[i] = -1;
        bc[0] = bc[1] = bc[2] = std::numeric_limits<double>::quiet_NaN();
        continue;
      }
      sq_dist[i] = d;
      face[i] = tris_[slot].id;
      hint = slot;
    }
  });
}

}  // namespace skinlod
