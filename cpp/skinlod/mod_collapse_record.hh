// Records the collapse sequence (removed vertex -> surviving vertex), the multiresolution
// hierarchy from which every level's vertex correspondence is read. Always legal.
#pragma once

#include <OpenMesh/Tools/Decimater/ModBaseT.hh>

#include <numeric>
#include <vector>

namespace skinlod {

template <class MeshT>
class ModCollapseRecordT : public OpenMesh::Decimater::ModBaseT<MeshT> {
 public:
  DECIMATING_MODULE(ModCollapseRecordT, MeshT, CollapseRecord);

  explicit ModCollapseRecordT(MeshT& mesh) : Base(mesh, true) {}

  void initialize() override {
    parent_.resize(Base::mesh().n_vertices());
    std::iota(parent_.begin(), parent_.end(), 0);
  }

  float collapse_priority(const CollapseInfo&) override { return float(Base::LEGAL_COLLAPSE); }

  void postprocess_collapse(const CollapseInfo& ci) override {
    parent_[ci.v0.idx()] = ci.v1.idx();
    sequence_.push_back({ci.v0.idx(), ci.v1.idx()});
  }

  // The vertex that `v` has been merged into so far (itself if it still exists).
  int survivor(int v) {
    int root = v;
    while (parent_[root] != root) root = parent_[root];
    while (parent_[v] != root) {  // path compression
      const int next = parent_[v];
      parent_[v] = root;
      v = next;
    }
    return root;
  }

  const std::vector<std::pair<int, int>>& sequence() const { return sequence_; }

 private:
  std::vector<int> parent_;
  std::vector<std::pair<int, int>> sequence_;
};

}  // namespace skinlod
