// The whole simplification: arrays in, one decimation run, several levels out.
#pragma once

#include "skinlod/joint_reduction.hh"
#include "skinlod/mesh_build.hh"
#include "skinlod/pose_quadrics.hh"
#include "skinlod/refit.hh"
#include "skinlod/types.hh"
#include "skinlod/vertex_fit.hh"

#include <cstdint>
#include <functional>
#include <limits>
#include <vector>

namespace skinlod {

enum class DecimaterHost {
  Edge,      // EdgeDecimaterT: moving collapses done right (the default)
  OpenMesh,  // OpenMesh's DecimaterT, for comparison only (stale legality around the moved vertex)
};

struct SimplifyParams {
  FitParams fit;
  PoseQuadricParams quadrics;
  double max_error = std::numeric_limits<double>::infinity();  // E bound: stop before exceeding it
  bool check_flips = true;    // ModPoseFlip: no triangle flips in any example pose
  double flip_min_cos = 0.0;
  double flip_crushed_ratio = 0.5;   // faces a pose shrinks below this area fraction are exempt there
  bool flip_skip_folded = true;      // faces a pose folds over are exempt there
  bool guard_slivers = true;  // ModSliverGuard
  bool keep_borders = true;   // ModSeamGuard: open borders are seams (collapse only along themselves)
  // When the seam rules leave no legal collapse above a target: release the seam corners, then the
  // seams, to reach it (reported). False: stop there.
  bool relax_seams = true;
  double min_quality = 0.1;
  int max_valence = 12;
  int progress_interval = 2000;  // collapses between progress callbacks
  int threads = 0;               // for the solves and the pose quadrics; 0 = default_threads()
  DecimaterHost host = DecimaterHost::Edge;
  // Bone LOD (inactive by default): each level's joints, applied before the level's collapses so
  // that they see the reduced skeleton; levels aligned with the face targets in decreasing order.
  JointReductionParams joints;
  // The refit of every level reached by collapses (refit.hh), after the run: on by default.
  RefitParams refit;
};

struct SkinnedMeshInput {
  const double* vertices = nullptr;     // (n, 3)
  std::size_t n_vertices = 0;
  const std::int64_t* faces = nullptr;  // (m, 3)
  std::size_t n_faces = 0;
  const std::int64_t* joints = nullptr; // (n, k) bone indices
  const double* weights = nullptr;      // (n, k) non-negative, rows summing to one
  int influences = 0;                   // k
  BonePoses poses;
  // (m, 3) or null: a label per face corner, the attribute set (wedge) it uses. Corners of one
  // vertex with equal labels share their attributes; edges whose faces disagree are seams.
  const std::int64_t* corner_groups = nullptr;
  // (m, 3) or null (needs corner_groups): labels of the seams that stay WALLS under the rules above
  // (e.g. material borders, attributes outside the cost); open borders, if kept, are walls too. Given,
  // the other seams of corner_groups are PRICED: a collapse may cross or move them, paying the
  // attribute error of the wedges it merges (corner_attributes) and the seam planes
  // (PoseQuadricParams::seam_weight) for moving the seam line. Null: every seam is a wall.
  const std::int64_t* wall_groups = nullptr;
  // (n,) or null: per-vertex importance, a factor on the vertex's quadrics (0 makes it free to
  // go, 10 makes collapses around it ten times as costly).
  const double* vertex_importance = nullptr;
  // (n,) or null: non-zero for vertices that never move (collapses onto them keep their place).
  const std::uint8_t* locked = nullptr;
  // (n,) or null: non-zero for the vertices on a texture seam; the refit keeps a level vertex whose
  // survivor, or a neighbour's, is one (moving it drags the texture).
  const std::uint8_t* refit_held = nullptr;
  // (m, 3, c) or null (needs corner_groups): per face corner, c attribute values (UVs, colours...)
  // in LENGTH units, already multiplied by their weights (NaN: no value; that face then adds nothing
  // for that channel). The attribute error of every wedge (attribute_quadrics.hh: area x squared
  // deviation of the faces' linear attribute models, x the number of poses) is added to the
  // collapse cost; a vertex's importance scales it too.
  const double* corner_attributes = nullptr;
  int n_attributes = 0;
};

struct Level {
  std::size_t target_faces = 0;
  std::vector<double> vertices;        // (n', 3)
  std::vector<std::int64_t> faces;     // (m', 3)
  int width = 0;                       // influence slots per vertex (<= max_influences)
  std::vector<std::int64_t> joints;    // (n', width), unused slots 0
  std::vector<double> weights;         // (n', width), unused slots 0, rows sum to one
  std::vector<std::int64_t> source_vertex;  // (n',) the input vertex each output vertex grew from
  std::vector<std::int64_t> source_face;    // (m',) the input face each output face is
  std::vector<std::int64_t> vertex_map;     // (n,) the output vertex each input vertex merged into, -1 if unused
  // (m', 3) when corner_groups were given: the input corner (3 * input face + k) whose attributes
  // each output corner carries, in the same sector of the same merged vertex; else empty.
  std::vector<std::int64_t> corner_source;
  // (m', 3, c) with corner attributes: each output corner's wedge's best values at its vertex (the
  // minimiser of the wedge's attribute quadric, in the input's scaled units; NaN: no value, or a
  // wedge of a vertex a relaxed seam rule let move or merge, see AttributeQuadrics::mixed); else empty.
  std::vector<double> corner_attributes;
  double max_collapse_error = 0.0;     // the largest collapse cost paid to reach this level
  std::size_t collapses = 0;
  std::vector<std::int64_t> kept_joints;  // with a joint reduction: the bones this level keeps; else empty
  RefitReport refit;  // the refit's example-pose error before and after (applied = false: not refitted)
};

struct SimplifyReport {
  MeshBuildReport build;
  int capped_input_vertices = 0;  // input vertices with more influences than the cap, reduced
  std::size_t seam_edges = 0;     // inner edges on a seam (corner labels disagree) at the start
  std::size_t border_edges = 0;   // open border edges of the input (one input face) at the start
  std::size_t seam_corners = 0;   // vertices the seam rules hold in place at the start
  std::size_t wall_edges = 0;     // with priced seams: inner edges on a wall at the start
  std::size_t attribute_wedges = 0;  // wedges carrying an attribute quadric (0: attribute-blind cost)
  std::size_t locked_vertices = 0;  // mesh vertices locked by the user
  std::size_t corners_released_at = 0;  // faces when the seam corners were released (0: never)
  std::size_t seams_released_at = 0;    // faces when the seam rules were dropped (0: never)
  std::size_t collapses = 0;
  std::size_t solves = 0;         // vertex fits computed (cache misses)
  std::size_t rounds = 0;         // alternation rounds over all fits
  double seconds_setup = 0.0;     // mesh build + pose quadrics
  double seconds_decimate = 0.0;
  std::vector<JointLevelReport> joint_levels;  // per level reached, with a joint reduction
  double seconds_joints = 0.0;    // choosing joints and re-solving weights (inside setup + decimate)
  double seconds_refit = 0.0;     // the refit of the levels (after the decimation)
};

// Row `row` of the input's (n, k) joint/weight arrays as sorted sparse influences summing to one
// (InputError for a negative weight, a bone past n_bones or an all-zero row).
Influences read_influences(const SkinnedMeshInput& in, std::size_t row, int n_bones);

// Called every params.progress_interval collapses with (collapses done, collapses expected);
// returning false cancels the run (the levels reached so far are returned).
using ProgressCallback = std::function<bool(std::size_t, std::size_t)>;

// Threads of a simplify() whose params.threads is 0: n >= 1, or 0 for every hardware thread (the
// default). Process-wide, for hosts that run several simplifications side by side (batch workers).
// The levels do not depend on it.
void set_default_threads(int n);
int default_threads();  // the number in effect (0 resolved to the hardware's)

// face_targets: the levels wanted, any order; each is reached (or as close as the legality checks
// allow) by ONE greedy run, and returned in decreasing face count.
std::vector<Level> simplify(const SkinnedMeshInput& input, std::vector<std::size_t> face_targets,
                            const SimplifyParams& params, const ProgressCallback& progress = {},
                            SimplifyReport* report = nullptr);

}  // namespace skinlod
