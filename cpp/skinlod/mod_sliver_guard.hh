// Legality: flat and cylindrical regions make many collapses cost (nearly) zero; without a shape
// guard the greedy order builds fans of slivers there. A collapse that ties (costs at most what moving
// its faces by 1e-4 of the diagonal would) is refused when it would leave a triangle (rest pose) of
// quality below the threshold that is also worse than the worst before; any collapse is refused when
// it would raise the merged vertex's valence above the limit.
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
    const CollapseCandidate& cand = context_->candidate(mesh.edge_handle(ci.v0v1));
    const Vec3 to = cand.fit.position;
    double worst_before = 1.0, worst_after = 1.0, area = 0.0;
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
        if (on_edge == 1) area += 0.5 * ((x[1] - x[0]) % (x[2] - x[0])).norm();
        const double q = triangle_quality(x[0], x[1], x[2]);
        worst_before = std::min(worst_before, q);
        if (on_edge != 1) continue;
        x[moved] = to;
        worst_after = std::min(worst_after, triangle_quality(x[0], x[1], x[2]));
      }
    }
    // Slivers are refused only where the collapse is all but free (flat or straight regions, where
    // the quadric error ties and would pick needles at random). Where it costs something, the error
    // decides: refusing the sliver there left the collapses that cut thin features short (a claw
    // tip's ring cannot narrow without a sliver, so the tip itself went). "Worse" by more than
    // rounding: a face whose quality the collapse leaves as it was must not decide by its last bit
    // (the same file in other units rounds it otherwise).
    if (worst_after < min_quality_ && worst_after < worst_before * (1.0 - 1e-9) && cand.fit.error <= tie_error(area))
      return float(Base::ILLEGAL_COLLAPSE);

    const int valence_after = static_cast<int>(mesh.valence(ci.v0) + mesh.valence(ci.v1)) - 2 -
                              (ci.vl.is_valid() ? 1 : 0) - (ci.vr.is_valid() ? 1 : 0);
    const int valence_before = static_cast<int>(std::max(mesh.valence(ci.v0), mesh.valence(ci.v1)));
    if (valence_after > max_valence_ && valence_after > valence_before) return float(Base::ILLEGAL_COLLAPSE);
    return float(Base::LEGAL_COLLAPSE);
  }

  // A collapse "ties" when its error is at most that of moving the faces around it (rest `area`) by
  // tie_distance_ x the diagonal in every example pose, in posed units (length_scale).
  void set_tie_distance(double d) { tie_distance_ = d; }

 private:
  double tie_error(double area) const {
    const double s2 = context_->length_scale * context_->length_scale;
    const double reach = tie_distance_ * context_->rest_diagonal;
    return context_->poses.n_poses * area * s2 * reach * reach * s2;
  }

  SimplifyContext* context_ = nullptr;
  double tie_distance_ = 1e-4;
  double min_quality_ = 0.1;
  int max_valence_ = 12;
};

}  // namespace skinlod
