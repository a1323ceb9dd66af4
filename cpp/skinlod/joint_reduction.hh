// Bone LOD: fewer joints at coarser levels. A level's plan takes bones out of the skeleton (the
// ones a pattern names, then the cheapest removable ones until the level's joint budget is met),
// and every vertex that loses an influence gets new weights over the bones that remain.
//
// The engines' rule (the removed bone's weight to its nearest kept ancestor, as Unreal's bone
// reduction does) is both the baseline and the prior of the re-solve: the weights are solved by
// the collapses' QP against the vertex's pose quadrics, regularised toward the reparented weights
// with a strength chosen by cross-validation over the example poses (interleaved folds: each fold
// held back in turn, the weights fitted to the others). Per removed joint the strength with the
// least held-back error wins, reparenting itself (infinite strength) included, so a removal never
// keeps re-solved weights that predict unseen example poses worse than the ancestor rule. That
// held-back error increase is also the removal's cost, which orders the budget's removals.
#pragma once

#include "skinlod/pose_quadrics.hh"
#include "skinlod/types.hh"
#include "skinlod/weight_solver.hh"

#include <functional>
#include <vector>

namespace skinlod {

enum class JointRemoval {
  Solve,     // weights re-solved over the remaining bones, cross-validated against reparenting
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
  // to the plane quadrics: the planes alone let a vertex slide along the surface in the example
  // poses, which unseen poses then show (bench/bone_lod.py).
  double point_weight = 0.1;
  // Cross-validation: pose j is held back in fold j % folds (interleaved: with clip frames the
  // held-back frames lie between the fitted ones). Fewer than 2 poses: reparenting only.
  int folds = 4;
  // The regularisation strengths tried, relative to the mean diagonal of the weight Hessian (as
  // FitParams::weight_regularization); reparenting is always tried as well.
  std::vector<double> strengths = {1e-3, 1e-2, 1e-1, 1.0};
  // Probe poses (none: n_poses 0): motion the examples may lack (random joint rotations from the
  // caller), never fitted, only held back: each removal's held-back error also counts every
  // vertex's displacement in them from where its weights before the removal put it, as plane error
  // probe_weight x area x |dx|^2 per pose (a third: the normal share of a displacement in a random
  // direction), the set weighted like the example set. Without them a joint the examples never
  // move would cost nothing to remove, however much of the mesh it carries.
  BonePoses probes;
  double probe_weight = 1.0 / 3.0;
  // With probe poses, budgets may also remove a joint between two kept ones (exactly one kept
  // joint has it as nearest kept ancestor, and it has a kept ancestor: twist and helper bones,
  // chain segments); its vertices may then use that child too, whose motion contains the removed
  // joint's. (Without probes its cost over examples that never bend it would be no guide.)
  bool chain_links = true;
  // The solve may also spread a removed weight over the bones of the vertex's mesh neighbours (off:
  // what the example poses move together, random motion does not; bench/bone_lod.py).
  bool neighbour_bones = false;
  // The budget's order: true, cheapest first by the held-back cost of reparenting (what the joint
  // carries that its ancestors cannot: the same joints go with either removal, the re-solve only
  // lowers what each removal costs); false, by the held-back cost of the weights chosen. Removals
  // made cheap by a blend onto a joint that the next level removes as well cost more there than
  // they saved (Male_Adult_08, 40 then 20 joints: bench/bone_lod.py --order chosen).
  bool order_by_reparent = true;
  // The collapses keep the reduced skeleton's deformation instead of the original's: after the
  // FIRST level's reduction (before any collapse) the posed state is made again from the new
  // weights; at coarser levels every vertex whose weights change carries its planes along
  // (SimplifyContext::carry_posed), so that a collapse pays what it adds, not what the removal cost.
  bool retarget = false;
  bool active() const { return !parent.empty(); }
};

struct JointLevelReport {
  std::vector<int> kept;              // bones kept at this level, ascending
  std::size_t changed_vertices = 0;   // vertices that got new weights at this level
  double error_increase = 0.0;        // the held-back costs of this level's removals, summed
  bool budget_reached = true;         // false: only protected or unremovable bones were left
  double seconds = 0.0;
  // Per removal, in order (a level's named removals first, as one entry of bone -1): the bone,
  // its held-back cost, that of reparenting, and the strength chosen (an index into
  // JointReductionParams::strengths; -1: reparented).
  std::vector<int> removed;
  std::vector<double> removed_cost;
  std::vector<double> removed_reparent_cost;
  std::vector<int> removed_strength;
};

// One vertex losing bones: what the cross-validation measured for every candidate strength
// (index k < strengths.size()) and for reparenting (the last index).
struct WeightTrial {
  std::vector<Influences> weights;  // fitted to every example pose
  std::vector<double> held_back;    // summed over the folds, each fold's error with the weights of the others
  std::vector<double> probe;        // error of `weights` in the probe poses (0 without)
  std::vector<double> fitted;       // error of `weights` over every example pose
  double before = 0.0;              // error of the vertex's weights before the removal
};

class JointReducer {
 public:
  // Throws InputError for a parent array that is not a forest over the poses' bones.
  JointReducer(const JointReductionParams& params, const BonePoses& poses, int max_influences);

  // Applies level `level`'s plan to every live vertex of `mesh` (weights in the property
  // `weights`, pose quadrics in `state`); on_change(v) runs after a vertex's weights changed.
  JointLevelReport reduce(int level, Mesh& mesh, OpenMesh::VPropHandleT<Influences> weights,
                          const PosedState& state, const std::function<void(Mesh::VertexHandle)>& on_change);

  // Nearest ancestor of every bone inside `allowed` (-1: none).
  std::vector<int> allowed_ancestors(const std::vector<char>& allowed) const;

  const std::vector<char>& kept() const { return kept_; }
  int choices() const { return static_cast<int>(params_.strengths.size()) + 1; }

  // What a trial solves over: the baseline (the removed bones' weight on their allowed ancestors),
  // the bones it may use (its bones, then the allowed extra ones, ascending; empty when only
  // reparenting is tried: `solve` false or no strengths) and the removed bones of the vertex. Two
  // equal supports of an unchanged vertex give the same trial (the budget loop's cache).
  struct Support {
    Influences baseline;
    std::vector<int> bones;
    std::vector<int> removed;
    bool operator==(const Support& o) const;
  };
  void support(const Influences& w, const std::vector<char>& allowed, const std::vector<int>& ancestor,
               const std::vector<int>& extra, Support& out, bool solve = true) const;
  // The trial of vertex v (rest position p, weights w) on a support made by support().
  WeightTrial trial(const PosedState& state, int v, const Vec3& p, const Influences& w, const Support& s);
  // The choice for a removal's trials: of the strengths no worse than reparenting on the held-back
  // example poses AND on the probe poses (both summed over the trials), the one with the least sum
  // of both; reparenting when there is none. *cost: that sum minus the errors before.
  static int best_choice(const std::vector<const WeightTrial*>& trials, int choices, double* cost,
                         double* reparent_cost = nullptr);

 private:
  JointReductionParams params_;
  const BonePoses& poses_;
  int max_influences_;
  int folds_;
  std::vector<char> kept_;
  std::vector<BoneMatrix> fold_h_;  // scratch: per fold the weight Hessian over the trial's bones
  BoneMatrix probe_h_;              // scratch: the probe poses' (JointReductionParams::probes)
};

struct SkinnedMeshInput;

struct ResolvedWeights {
  std::vector<Influences> weights;  // per input vertex (unchanged where every bone was allowed)
  std::vector<double> cost;         // per input vertex: held-back error increase of the chosen weights
  std::vector<double> fitted_cost;  // per input vertex: the increase over every example pose
  int strength = -1;                // the strength chosen for all of them (-1: reparented)
};

// The entry point on a whole (unsimplified) mesh: every vertex with a bone outside `allowed`
// (per bone) gets its weights re-solved without it (or reparented, params.removal), against the
// pose quadrics of the mesh deformed with its own weights, one strength chosen for all of them. A
// removed link between two allowed bones (one allowed bone below it has its nearest allowed
// ancestor as its own) offers that child to its vertices. params.levels and retarget are unused.
ResolvedWeights resolve_weights(const SkinnedMeshInput& input, const std::vector<char>& allowed,
                                const JointReductionParams& params, int max_influences,
                                const PoseQuadricParams& quadrics);

}  // namespace skinlod
