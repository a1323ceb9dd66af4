// Legality: a collapse may not flip (or collapse to zero area) any surviving triangle around the
// merged vertex, in the rest pose or in ANY example pose, with the merged vertex at its new rest
// position and new weights. In a pose, faces that the pose itself crushes are exempt (see below).
#pragma once

#include "skinlod/posed_flips.hh"
#include "skinlod/simplify_context.hh"

#include <OpenMesh/Tools/Decimater/ModBaseT.hh>

namespace skinlod {

template <class MeshT>
class ModPoseFlipT : public OpenMesh::Decimater::ModBaseT<MeshT> {
 public:
  DECIMATING_MODULE(ModPoseFlipT, MeshT, PoseFlip);

  explicit ModPoseFlipT(MeshT& mesh) : Base(mesh, true) {}

  // A face is flipped when cos(angle between old and new normal) <= min_cos.
  void set_min_cos(double c) { min_cos_ = c; }
  // In an example pose, faces posed to less than this fraction of their rest area are exempt.
  void set_crushed_area_ratio(double r) { crushed_area_ratio_ = r; }
  // In an example pose, faces folded over by the pose (see folded()) are exempt.
  void set_skip_folded(bool b) { skip_folded_ = b; }

  void initialize() override {
    context_ = &SimplifyContext::of(Base::mesh());
    const double scale2 = context_->length_scale * context_->length_scale;
    posed_area_scale2_ = scale2 * scale2;
    // A pose whose bone matrices are all the identity is the rest pose again: checked once.
    const BonePoses& poses = context_->poses;
    checked_poses_.clear();
    for (int j = 0; j < poses.n_poses; ++j) {
      bool identity = true;
      for (int b = 0; b < poses.n_bones && identity; ++b) {
        const double* m = poses.matrix(j, b);
        for (int r = 0; r < 3 && identity; ++r)
          for (int c = 0; c < 4; ++c)
            if (m[4 * r + c] != (r == c ? 1.0 : 0.0)) {
              identity = false;
              break;
            }
      }
      if (!identity) checked_poses_.push_back(j);
    }
  }

  float collapse_priority(const CollapseInfo& ci) override {
    SimplifyContext& c = *context_;
    MeshT& mesh = Base::mesh();
    const CollapseCandidate& cand = c.candidate(mesh.edge_handle(ci.v0v1));
    // The merged vertex in every checked pose, as runs over those poses (posed_flips' layout).
    const int n = static_cast<int>(checked_poses_.size());
    to_.resize(3 * static_cast<std::size_t>(n));
    flags_.resize(n);
    for (int k = 0; k < n; ++k) {
      const Vec3 x = skin_point(c.poses, checked_poses_[k], cand.fit.weights, cand.fit.position);
      for (int i = 0; i < 3; ++i) to_[i * n + k] = x[i];
    }
    gathered_.clear();
    // The local frame of the merged vertex: its heaviest bone.
    int frame_bone = cand.fit.weights.empty() ? 0 : cand.fit.weights[0].bone;
    double heaviest = -1.0;
    for (const Influence& inf : cand.fit.weights)
      if (inf.weight > heaviest) {
        heaviest = inf.weight;
        frame_bone = inf.bone;
      }

    const int v0 = ci.v0.idx(), v1 = ci.v1.idx();
    for (const auto end : {ci.v0, ci.v1}) {
      for (const auto fh : mesh.vf_range(end)) {
        int idx[3];
        int k = 0, moved = -1, others = 0;
        for (const auto vh : mesh.fv_range(fh)) {
          idx[k] = vh.idx();
          if (idx[k] == v0 || idx[k] == v1) {
            moved = k;
            ++others;
          }
          ++k;
        }
        if (others != 1) continue;  // the faces on the collapsing edge disappear
        // Rest pose.
        Vec3 x[3];
        for (int i = 0; i < 3; ++i) x[i] = mesh.point(typename MeshT::VertexHandle(idx[i]));
        if (rest_flips(x, moved, cand.fit.position)) return float(Base::ILLEGAL_COLLAPSE);
        // A face that a pose crushes (linear blend skinning folds it at a sharp bend) has no
        // reliable orientation there; only faces keeping a fair share of their rest area count.
        const Vec3 rest_normal = (x[1] - x[0]) % (x[2] - x[0]);
        // The rest area in posed units (x length_scale^2): the posed and rest lengths of a file in
        // centimetres under a 0.01 node scale differ by 100 (without it every face looked crushed).
        const double rest_area2 = rest_normal.sqrnorm() * posed_area_scale2_;
        const double min_area2 = crushed_area_ratio_ * crushed_area_ratio_ * rest_area2;
        // The face in every checked pose, then the test over all of them at once.
        std::size_t slot[3];
        for (int i = 0; i < 3; ++i) slot[i] = gather(idx[i]);
        const double* corner[9];
        const double* after[9];
        for (int i = 0; i < 3; ++i)
          for (int r = 0; r < 3; ++r) {
            corner[3 * i + r] = &runs_[(3 * slot[i] + r) * static_cast<std::size_t>(n)];
            after[3 * i + r] = i == moved ? &to_[r * static_cast<std::size_t>(n)] : corner[3 * i + r];
          }
        posed_flips(corner, after, min_area2, min_cos_, n, flags_.data());
        for (int k = 0; k < n; ++k) {
          if (!flags_[k]) continue;
          // Likewise a face that the pose folds over: its posed normal is turned away from where
          // the bone carries its rest normal. Its orientation in this pose says nothing. (Asked
          // only of a face that would flip: most do not.)
          const int j = checked_poses_[k];
          for (int i = 0; i < 3; ++i) x[i] = c.state.posed_point(idx[i], j);
          if (!(skip_folded_ && folded(x, rest_normal, c.poses.matrix(j, frame_bone))))
            return float(Base::ILLEGAL_COLLAPSE);
        }
      }
    }
    return float(Base::LEGAL_COLLAPSE);
  }

 private:
  // The slot of vertex v's posed positions in the checked poses (3 runs in runs_), gathered on
  // first use in this check: a vertex is a corner of two to all of the faces tested.
  std::size_t gather(int v) {
    for (std::size_t s = 0; s < gathered_.size(); ++s)
      if (gathered_[s] == v) return s;
    const std::size_t s = gathered_.size();
    gathered_.push_back(v);
    const std::size_t n = checked_poses_.size();
    runs_.resize(3 * n * gathered_.size());
    const PosedState& state = context_->state;
    const double* posed = &state.posed[static_cast<std::size_t>(v) * state.n_poses * 3];
    double* out = &runs_[3 * n * s];
    for (std::size_t k = 0; k < n; ++k) {
      const double* p = posed + 3 * checked_poses_[k];
      out[k] = p[0];
      out[n + k] = p[1];
      out[2 * n + k] = p[2];
    }
    return s;
  }

  static bool folded(const Vec3 x[3], const Vec3& rest_normal, const double* m) {
    const Vec3 posed = (x[1] - x[0]) % (x[2] - x[0]);
    const Vec3 carried(m[0] * rest_normal[0] + m[1] * rest_normal[1] + m[2] * rest_normal[2],
                       m[4] * rest_normal[0] + m[5] * rest_normal[1] + m[6] * rest_normal[2],
                       m[8] * rest_normal[0] + m[9] * rest_normal[1] + m[10] * rest_normal[2]);
    return (posed | carried) <= 0.0;
  }

  // Does moving corner `moved` of rest triangle x to `to` flip it (posed_flips on the one pose)?
  bool rest_flips(const Vec3 x[3], int moved, const Vec3& to) const {
    const double* corner[9];
    const double* after[9];
    for (int i = 0; i < 3; ++i)
      for (int r = 0; r < 3; ++r) {
        corner[3 * i + r] = &x[i][r];
        after[3 * i + r] = i == moved ? &to[r] : corner[3 * i + r];
      }
    unsigned char flag = 0;
    posed_flips(corner, after, 0.0, min_cos_, 1, &flag);
    return flag != 0;
  }

  SimplifyContext* context_ = nullptr;
  std::vector<double> to_;        // the merged vertex in the checked poses (3 runs)
  std::vector<int> gathered_;     // the vertices gathered in this check, by slot
  std::vector<double> runs_;      // their posed positions in the checked poses (3 runs per slot)
  std::vector<unsigned char> flags_;
  std::vector<int> checked_poses_;  // example poses that are not the rest pose
  double min_cos_ = 0.0;
  double crushed_area_ratio_ = 0.5;
  double posed_area_scale2_ = 1.0;  // (rest area -> posed area factor)^2, from the context's length_scale
  bool skip_folded_ = true;
};

}  // namespace skinlod
