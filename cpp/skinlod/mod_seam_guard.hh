// Legality: seams stay seams (see seams.hh for the rules); with priced seams only the walls do, and
// the other seams are in the cost (simplify.hh SkinnedMeshInput::wall_groups). A vertex on a UV / normal / material seam
// or an open border collapses only along a seam edge into a vertex of the same seam, seam corners
// do not move, and interior vertices merge into seam vertices only where those are. After each
// collapse the face corners' labels (which wedge each corner uses) are merged, so that the rules
// and the levels' corner attributes stay right, and so are the merged wedges' attribute quadrics.
#pragma once

#include "skinlod/seams.hh"
#include "skinlod/simplify_context.hh"

#include <OpenMesh/Tools/Decimater/ModBaseT.hh>

namespace skinlod {

template <class MeshT>
class ModSeamGuardT : public OpenMesh::Decimater::ModBaseT<MeshT> {
 public:
  DECIMATING_MODULE(ModSeamGuardT, MeshT, SeamGuard);

  explicit ModSeamGuardT(MeshT& mesh) : Base(mesh, true) {}

  void initialize() override {
    context_ = &SimplifyContext::of(Base::mesh());
    seams_ = &context_->seams;
  }

  float collapse_priority(const CollapseInfo& ci) override {
    MeshT& mesh = Base::mesh();
    const SeamRule rule = context_->rule_of(ci.v0v1);
    if (!rule.legal) return float(Base::ILLEGAL_COLLAPSE);
    if (rule.fixed >= 0) {
      // The solved placement must be the one the rule asks for (the candidate cache re-solves when
      // the rule changed; this is the guarantee).
      const CollapseCandidate& c = context_->candidate(mesh.edge_handle(ci.v0v1));
      if (c.fit.position != mesh.point(typename MeshT::VertexHandle(rule.fixed))) return float(Base::ILLEGAL_COLLAPSE);
    }
    return float(Base::LEGAL_COLLAPSE);
  }

  void preprocess_collapse(const CollapseInfo& ci) override {
    MeshT& mesh = Base::mesh();
    const SeamRule rule = context_->rule_of(ci.v0v1);
    const Vec3 merged = context_->candidate(mesh.edge_handle(ci.v0v1)).fit.position;
    pending_ = seams_->plan(mesh, ci.v0v1, merged, rule);
    if (context_->priced) pending_walls_ = context_->walls.plan(mesh, ci.v0v1, merged, rule);
  }

  void postprocess_collapse(const CollapseInfo& ci) override {
    seams_->apply(Base::mesh(), pending_);
    if (context_->priced) context_->walls.apply(Base::mesh(), pending_walls_);
    // The attribute quadrics of merged wedges are summed (the keeper label holds them).
    AttributeQuadrics& attributes = context_->attributes;
    if (!attributes.active()) return;
    for (int p = 0; p < pending_.n_pairs; ++p) attributes.merge(pending_.pairs[p].second, pending_.pairs[p].first);
    if (pending_.mixes) {
      MeshT& mesh = Base::mesh();
      for (const auto f : mesh.vf_range(ci.v1)) {
        const int wedge = seams_->label(f, ci.v1);
        if (wedge >= 0) attributes.mark_mixed(wedge);
      }
    }
  }

 private:
  SimplifyContext* context_ = nullptr;
  SeamState* seams_ = nullptr;
  SeamState::Merge pending_, pending_walls_;
};

}  // namespace skinlod
