// Bone LOD: fewer joints at coarser levels. A level's plan takes bones out of the skeleton (the
// ones a pattern names, then the cheapest leaves until the level's joint budget is met), and every
// vertex that loses an influence gets new weights over the bones that remain, solved by the
// collapses' own QP against its pose quadrics (vertex_fit.hh). The engines' rule (the removed
// bone's weight to its nearest kept ancestor, as Unreal's bone reduction does) is the baseline.
#pragma once

#include "skinlod/pose_quadrics.hh"
#include "skinlod/types.hh"
#include "skinlod/vertex_fit.hh"

#include <functional>
#include <vector>

namespace skinlod {

enum class JointRemoval {
  Solve,     // weights re-solved over the remaining bones (the vertex's own and its neighbours')
  Reparent,  // baseline: the removed bone's weight goes to its nearest kept ancestor
};

struct JointLevelPlan {
  int max_joints = -1;       // at most this many bones kept (-1: no budget)
  std::vector<char> forced;  // per bone (empty: none): must be gone by this level
};

struct JointReductionParams {
  std::vector<int> parent;               // per bone: its parent bone, -1 for a root; empty: inactive
  std::vector<char> removable;           // per bone (empty: every bone): a budget may remove it
  std::vector<JointLevelPlan> levels;    // per level, in decreasing face count
  JointRemoval removal = JointRemoval::Solve;
  // Weight of a point term per pose, |x_j - x_j(weights before)|^2 x the vertex's plane area, added
  // to the plane quadrics in the solve: the planes alone let a vertex slide along the surface in the
  // example poses, which unseen poses then show (bench/bone_lod.py).
  double point_weight = 0.1;
  // After the FIRST level's reduction (before any collapse) the collapses keep the reduced
  // skeleton's deformation of the input instead of the original's (simplify.cc).
  bool retarget = false;
  bool active() const { return !parent.empty(); }
};

struct JointLevelReport {
  std::vector<int> kept;              // bones kept at this level, ascending
  std::size_t changed_vertices = 0;   // vertices that got new weights at this level
  double error_increase = 0.0;        // the measured costs of this level's removals, summed
  bool budget_reached = true;         // false: only protected or unremovable bones were left
  double seconds = 0.0;
};

class JointReducer {
 public:
  // Throws InputError for a parent array that is not a forest over the poses' bones.
  JointReducer(const JointReductionParams& params, const BonePoses& poses, const FitParams& fit);

  // Applies level `level`'s plan to every live vertex of `mesh` (weights in the property
  // `weights`, pose quadrics in `state`); on_change(v) runs after a vertex's weights changed.
  JointLevelReport reduce(int level, Mesh& mesh, OpenMesh::VPropHandleT<Influences> weights,
                          const PosedState& state, const std::function<void(Mesh::VertexHandle)>& on_change);

  // The entry point for one vertex: its weights `w` (at rest position p, pose quadrics Q) without
  // the bones outside `allowed`. `ancestor[b]`: the nearest allowed ancestor of bone b (-1: none).
  // `extra`: further allowed bones the solve may use (the neighbours'). Returns the new weights and
  // sets *cost to E(new) - E(w) (point term included). Throws InputError when a bone to remove
  // has no allowed ancestor.
  Influences without(const double* Q, const Vec3& p, const Influences& w, const std::vector<char>& allowed,
                     const std::vector<int>& ancestor, const std::vector<int>& extra, double* cost);

  // Nearest ancestor of every bone inside `allowed` (-1: none).
  std::vector<int> allowed_ancestors(const std::vector<char>& allowed) const;

  const std::vector<char>& kept() const { return kept_; }

  // What without() solves over: the baseline (the removed bones' weight on their allowed
  // ancestors) and, when solving, the support (its bones, then the allowed extra ones, ascending).
  // Two equal supports of an unchanged vertex give the same weights and cost (budget loop cache).
  struct Support {
    Influences baseline;
    std::vector<int> bones;
    bool operator==(const Support& o) const;
  };
  void support(const Influences& w, const std::vector<char>& allowed, const std::vector<int>& ancestor,
               const std::vector<int>& extra, Support& out) const;
  // without() on a support made by support().
  Influences solve_on(const double* Q, const Vec3& p, const Influences& w, const Support& s, double* cost);

 private:
  JointReductionParams params_;
  const BonePoses& poses_;
  VertexFitter fitter_;
  int max_influences_;
  std::vector<char> kept_;
  std::vector<double> q_total_;  // scratch: plane + point quadrics, P x 10
};

struct SkinnedMeshInput;

struct ResolvedWeights {
  std::vector<Influences> weights;  // per input vertex (unchanged where every bone was allowed)
  std::vector<double> cost;         // per input vertex: E(new) - E(old) over the example poses
};

// The entry point on a whole (unsimplified) mesh: every vertex with a bone outside `allowed`
// (per bone) gets its weights re-solved without it (or reparented, params.removal), against the
// pose quadrics of the mesh deformed with its own weights. Only params.parent/removal/point_weight
// are used.
ResolvedWeights resolve_weights(const SkinnedMeshInput& input, const std::vector<char>& allowed,
                                const JointReductionParams& params, const FitParams& fit,
                                const PoseQuadricParams& quadrics);

}  // namespace skinlod
