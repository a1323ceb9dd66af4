// Legality: flat and cylindrical regions make many collapses cost (nearly) zero; without a shape
// guard the greedy order builds fans of slivers there. A collapse is refused when it would leave a
// triangle (rest pose) of quality below the threshold that is also worse than the worst before, or
// raise the merged vertex's valence above the limit.
#pragma once

#include "skinlod/simplify_context.hh"

#include <OpenMesh/Tools/Decimater/ModBaseT.hh>

#include <algorithm>
#include <cmath>

namespace skinlod {

// 1 for an equilateral triangle, 0 for a degenerate one: 4 sqrt(3) area / sum of squared edges.
inline double triangle_quality(const Vec3& a, const Vec3& b, const Vec3& c) {
  const double l2 = (b - a).sqrnorm() + (c - b).sqrnorm() + (a - c).sqrnorm();
  if (!(l2 > 0.0)) return 0.0;
  return 2.0 * std::sqrt(3.0) * ((b - a) % (c - a)).norm() / l2;
}

template <class MeshT>
class ModSliverGuardT : public OpenMesh::Decimater::ModBaseT<MeshT> {
 public:
  DECIMATING_MODULE(ModSliverGuardT, MeshT, SliverGuard);

  explicit ModSliverGuardT(MeshT& mesh) : Base(mesh, true) {}

  void set_min_quality(double q) { min_quality_ = q; }
  void set_max_valence(int v) { max_valence_ = v; }

  void initialize() override { context_ = &SimplifyContext::of(Base::mesh()); }

  float collapse_priority(const CollapseInfo& ci) override {
    MeshT& mesh = Base::mesh();
    const Vec3 to = context_->candidate(mesh.edge_handle(ci.v0v1)).fit.position;
    double worst_before = 1.0, worst_after = 1.0;
    for (const auto end : {ci.v0, ci.v1}) {
      for (const auto fh : mesh.vf_range(end)) {
        Vec3 x[3];
        int k = 0, moved = -1, on_edge = 0;
        for (const auto vh : mesh.fv_range(fh)) {
          x[k] = mesh.point(vh);
          if (vh == ci.v0 || vh == ci.v1) {
            moved = k;
            ++on_edge;
          }
          ++k;
        }
        const double q = triangle_quality(x[0], x[1], x[2]);
        worst_before = std::min(worst_before, q);
        if (on_edge != 1) continue;
        x[moved] = to;
        worst_after = std::min(worst_after, triangle_quality(x[0], x[1], x[2]));
      }
    }
    if (worst_after < min_quality_ && worst_after < worst_before) return float(Base::ILLEGAL_COLLAPSE);

    const int valence_after = static_cast<int>(mesh.valence(ci.v0) + mesh.valence(ci.v1)) - 2 -
                              (ci.vl.is_valid() ? 1 : 0) - (ci.vr.is_valid() ? 1 : 0);
    const int valence_before = static_cast<int>(std::max(mesh.valence(ci.v0), mesh.valence(ci.v1)));
    if (valence_after > max_valence_ && valence_after > valence_before) return float(Base::ILLEGAL_COLLAPSE);
    return float(Base::LEGAL_COLLAPSE);
  }

 private:
  SimplifyContext* context_ = nullptr;
  double min_quality_ = 0.1;
  int max_valence_ = 12;
};

}  // namespace skinlod
