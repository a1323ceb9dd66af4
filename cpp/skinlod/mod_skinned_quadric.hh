// The priority module: the cost of collapsing an edge is E(v*, alpha*), the per-pose quadric error
// of the merged vertex after alternating minimisation of its rest position and skin weights. On
// collapse it writes v* and alpha* into the surviving vertex and merges the quadrics.
#pragma once

#include "skinlod/simplify_context.hh"

#include <OpenMesh/Tools/Decimater/ModBaseT.hh>

#include <cfloat>
#include <cmath>
#include <limits>

namespace skinlod {

template <class MeshT>
class ModSkinnedQuadricT : public OpenMesh::Decimater::ModBaseT<MeshT> {
 public:
  DECIMATING_MODULE(ModSkinnedQuadricT, MeshT, SkinnedQuadric);

  explicit ModSkinnedQuadricT(MeshT& mesh) : Base(mesh, false) {}

  // Collapses costing more than this are illegal (the error-bound stop).
  void set_max_error(double e) { max_error_ = e; }
  double max_error() const { return max_error_; }
  // The largest cost among the collapses done so far.
  double max_cost_done() const { return max_cost_done_; }

  void initialize() override { context_ = &SimplifyContext::of(Base::mesh()); }

  float collapse_priority(const CollapseInfo& ci) override {
    const double e = context_->candidate(Base::mesh().edge_handle(ci.v0v1)).fit.error;
    // Infinite: a collapse the seam rules forbid, left unsolved.
    if (!(e <= max_error_) || std::isinf(e)) return float(Base::ILLEGAL_COLLAPSE);
    return static_cast<float>(std::min(e, double(FLT_MAX)));
  }

  void preprocess_collapse(const CollapseInfo& ci) override {
    pending_ = context_->candidate(Base::mesh().edge_handle(ci.v0v1)).fit;
  }

  void postprocess_collapse(const CollapseInfo& ci) override {
    SimplifyContext& c = *context_;
    MeshT& mesh = Base::mesh();
    mesh.set_point(ci.v1, pending_.position);
    mesh.property(c.weights, ci.v1) = pending_.weights;
    c.absorb(ci.v1, ci.v0);
    c.changed_at[ci.v1.idx()] = ++c.step;
    // With the seam rules dropped, a removed face can be the last of its wedge at the vertex opposite
    // the edge: that vertex's wedge sums (its edges' attribute cost) change too.
    if (c.attributes.active() && c.seams.strictness() == 0) {
      if (ci.vl.is_valid()) c.changed_at[ci.vl.idx()] = c.step;
      if (ci.vr.is_valid()) c.changed_at[ci.vr.idx()] = c.step;
    }
    max_cost_done_ = std::max(max_cost_done_, pending_.error);
  }

 private:
  SimplifyContext* context_ = nullptr;
  VertexFit pending_;
  double max_error_ = std::numeric_limits<double>::infinity();
  double max_cost_done_ = 0.0;
};

}  // namespace skinlod
