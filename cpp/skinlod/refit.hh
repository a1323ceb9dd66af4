// The refit of a finished level (issue 28): with its connectivity fixed, the level's rest positions and
// skin weights are fitted so that, over all example poses, its surface lies close to the original's.
//
// The greedy collapses place each merged vertex once, from the quadrics at that moment; later
// collapses around it change what it should be (Hoppe's mesh optimisation, 1993, and the skinning fits
// of Kavan et al. 2010 and Le & Deng 2012 recover much of it with a global least-squares fit). Here:
//   - correspondences both ways, re-found every round: area samples of the ORIGINAL rest surface to
//     their closest points on the level, and area samples of the LEVEL to their closest points on the
//     original (so that the fit does not shrink), in the rest pose, pairs whose faces point opposite
//     ways left out. Each pair is a TERM: a point of a level face (barycentric) and a point of an
//     original face, and in every example pose j the level's point, skinned with the level's weights,
//     should land on the original's, skinned with the original's: the squared distance summed over
//     the poses, weighted by the area the sample stands for;
//   - positions: with the weights fixed the error is quadratic in the rest positions: one sparse
//     linear least-squares solve (Eigen, conjugate gradients) for the displacement of every free
//     vertex, with a small Tikhonov term (relative to the data of the vertex itself: scale-free) that
//     keeps it well posed where few samples fall;
//   - weights: with the positions fixed, every vertex in turn (Gauss-Seidel over a colouring, so that
//     vertices sharing a face never run together) through the decimation's own weight solve
//     (VertexFitter::solve_weights: the active-set QP, non-negative, summing to one, at most the
//     influence cap) over its bones and its neighbours' bones, against its terms as a quadric per pose;
//   - a few rounds, stopping when the error (fresh correspondences) stops falling; a round that
//     raises it is undone.
// What holds for a level holds after: vertices the seam rules hold (open borders, walls, material
// borders, their corners) keep their rest position, locked vertices keep position and weights, a step
// that would flip a face in the rest pose or any example pose is backed off (posed_flips, with the
// decimation's exemptions for faces a pose crushes or folds), every vertex keeps the cap. The level's
// solved corner attributes are re-evaluated at the new positions from the wedges' attribute models
// saved when the level was made (RefitConstraints). Every weight and tolerance is relative to the
// mesh's own scale, and the result is the same on any number of threads.
#pragma once

#include "skinlod/closest_point.hh"
#include "skinlod/types.hh"
#include "skinlod/vertex_fit.hh"
#include "skinlod/worker_pool.hh"

#include <cstdint>
#include <memory>
#include <vector>

namespace skinlod {

struct RefitParams {
  bool enabled = true;
  int max_rounds = 3;         // alternations of the position and weight steps
  bool fit_positions = true;  // the position step (false: weights only)
  bool fit_weights = true;    // the weight step (false: positions only)
  bool slide_curves = true;   // kRefitCurve vertices slide along their curve (false: they stay)
  // Stop when a round lowers the error by less than this fraction (a reweighted round: the rounds
  // after it are plain instead, see far_weight_scale).
  double min_gain = 0.015;
  // Stop too when a round lowers the error by less than this fraction of the rest diagonal: on the fine
  // levels of large meshes the first round gains about 0.002 % of it and a second about a sixth of
  // that (MakeHuman subdiv2), below the held-out scorer's noise floor (0.0003 %), for a third of the
  // refit's time. Not after a reweighted round that gained less than min_gain: its RMS gain says
  // little of what the plain round after it gains (the procedural creature at 5 %: 0.0002 then 0.009 %).
  double min_gain_of_diagonal = 2.5e-5;
  // Far samples of the original weigh more in the steps (not in the error that decides whether a round
  // stays): each by 1 + (its mean squared distance over the poses) / (far_weight_scale x the level's
  // RMS)^2, at most far_weight_cap, re-weighed every round from the last one's distances. A reweighted
  // least squares that leans toward the parts the level cuts short (tips, folds), so that the worst
  // pose's Hausdorff distance falls with the RMS (bench/defaults.py, docs/quality.md). A reweighted round
  // that is undone (its RMS did not fall, or its worst point passed the bound) is run again plain; once
  // a reweighted round gains less than min_gain, the rounds after it are plain; and from either on, every
  // round is. 0 (the default): plain least squares throughout. Measured at 2 and not the default: the
  // worst-pose Hausdorff falls on most shared files but the rounds' path gets fragile (the same file in
  // three units: 2.7 % apart held out, docs/quality.md). far_weight_cap: at least 1.
  double far_weight_scale = 0.0;
  double far_weight_cap = 16.0;
  // A round is undone when it moves the largest sample distance in the rest pose out by more than this
  // fraction of the greedy level's, or by more than the level's RMS if that is more: the fit lowers the
  // RMS without trading the farthest point for it.
  double max_worst_growth = 0.05;
  // Area samples per direction: this many per level face, within [min_samples, max_samples].
  double samples_per_face = 16.0;
  std::size_t min_samples = 2000;
  std::size_t max_samples = 40000;
  // The distance of a term: with plane_terms, point_weight x its square plus the square of its part
  // along the original's posed normal (point-to-plane, which leaves the level free to slide along the
  // surface as the surface distance does); without, its square.
  bool plane_terms = true;
  double point_weight = 0.1;
  // Tikhonov weight of a vertex's displacement, relative to its own data (P x its share of the area).
  double position_regularization = 0.02;
  // The weight step's pull towards the original's weights at the vertex's closest point of the original
  // surface (pose-independent: it holds what the example poses do not see), relative to the mean
  // diagonal of the vertex's weight Hessian (as FitParams::weight_regularization).
  double weight_regularization = 1e-2;
  // Vertices a round changes at most: on a level of more, the ones that carry the largest share of the
  // error (their terms' weighted squared distances) are refitted and the others stay. It bounds the cost
  // of the fine levels of large meshes, where the greedy run is already close.
  std::size_t max_active = 8000;
  int max_support = 16;       // bones a vertex's weight solve may use (its own and the heaviest of its neighbours')
  bool check_flips = true;
  double flip_min_cos = 0.0;
  double flip_crushed_ratio = 0.5;
  bool flip_skip_folded = true;
  int cg_iterations = 200;
  double cg_tolerance = 1e-4;
};

// Per level vertex: what the refit may change.
enum RefitFreedom : std::uint8_t {
  kRefitFree = 0,          // rest position and weights
  kRefitCurve = 1,         // weights, and its place along the wall curve it is on (open border, material
                           // border, crease: RefitConstraints::curve), projected back onto the original's
  kRefitWeightsOnly = 2,   // weights only (where wall curves meet or end, and copies of a split vertex)
  kRefitNone = 3,          // nothing (locked)
};

// What the refit needs of a level beyond its arrays, saved when the level is made (the decimation's
// state moves on): what each vertex may change, and the attribute model of each corner's wedge.
struct RefitConstraints {
  std::vector<std::uint8_t> freedom;  // (n',) RefitFreedom
  std::vector<std::int32_t> curve;    // (n', 2): a kRefitCurve vertex's two neighbours along its curve (else -1)
  int channels = 0;                   // attribute channels (0: the level has no solved attributes)
  std::vector<std::int32_t> corner_wedge;  // (m', 3): index into wedge_models, -1 for none
  // (w, channels, 5): per wedge and channel G0 G1 G2 D W of attribute_quadrics.hh, value (G.v + D) / W
  // (W <= 0 or a mixed wedge: NaN).
  std::vector<double> wedge_models;
  // (m',): the row of RefitOriginal's faces each level face is (it keeps facing the way that face
  // does, in every example pose where the level as given did), or empty.
  std::vector<std::int64_t> original_face;
};

struct RefitReport {
  bool applied = false;       // false: nothing to fit (no faces, no poses) or disabled
  double error_before = 0.0;  // example-pose RMS distance (both ways), % of the original's rest diagonal
  double error_after = 0.0;
  int rounds = 0;             // rounds kept
  std::size_t samples = 0;    // terms of the last round (both directions)
  std::size_t backed_off = 0; // vertex steps shortened or undone to keep every face unflipped
  std::size_t held = 0;       // vertices whose rest position the constraints hold (kRefitWeightsOnly, kRefitNone)
  std::size_t on_curves = 0;  // vertices that may only slide along a wall curve (kRefitCurve)
  double seconds = 0.0;
};

// The original surface every level is fitted to: its rest and posed positions, faces and a
// closest-point tree, made once per simplification and shared by its levels.
struct RefitOriginal {
  // vertices (n, 3); faces (m, 3) into them (the faces the decimation took); weights per vertex (an
  // empty row for a vertex no face uses); importance (n,) or null: a factor on the area it stands for.
  // wall_edges: (k, 2) vertex pairs, the edges of the wall curves (open borders, material borders,
  // creases: what the seam rules keep), which kRefitCurve vertices are projected back onto.
  // length_scale: posed length per rest length (SimplifyContext::length_scale).
  RefitOriginal(const double* vertices, std::size_t n_vertices, std::vector<std::int64_t> faces,
                const std::vector<Influences>& weights, const BonePoses& poses, const double* importance,
                const std::vector<std::int64_t>& wall_edges, double length_scale, WorkerPool* pool);

  std::size_t n_faces() const { return faces.size() / 3; }

  const BonePoses& poses;
  std::vector<double> rest;          // (n, 3)
  std::vector<std::int64_t> faces;   // (m, 3)
  std::vector<double> posed;         // (n, P, 3)
  const std::vector<Influences>& weights;  // (n,) the original's skin weights
  std::vector<double> face_area;     // (m,) rest area
  std::vector<double> face_normal;   // (m, 3) rest normal, unit (zero for a degenerate face)
  std::vector<double> face_weight;   // (m,) importance (mean of its corners'; 1 without)
  std::unique_ptr<TriangleTree> tree;  // of the rest surface
  std::vector<std::int64_t> wall_segments;  // (k, 3): each wall edge (a, b) as the triangle (a, b, b)
  std::unique_ptr<TriangleTree> walls;  // of wall_segments (a triangle of no area is its edges); null: none
  double area = 0.0;                 // rest area
  // The length the errors are given in percent of: the posed original's bounding-box diagonal, mean
  // over the example poses (the units the poses produce, which a node scale may set apart from the
  // rest positions').
  double diagonal = 0.0;
  // Posed length per rest length (pose_length_scale: 1 for rigid motion, 0.01 for a mesh in centimetres
  // under a 0.01 node scale). The rest-pose distances (the worst point and its bound) are in % of the
  // posed diagonal through it, as the RMS is: without it a file's units set how tight that bound is.
  double length_scale = 1.0;
};

// Refits one level in place: `vertices` (n', 3) and `weights` (n') change, `faces` (m', 3) do not.
// fit: the decimation's fit parameters (the influence cap). pool: threads (null: the calling thread).
RefitReport refit_level(const RefitOriginal& original, const std::vector<std::int64_t>& faces,
                        const RefitConstraints& constraints, const RefitParams& params, const FitParams& fit,
                        std::vector<double>& vertices, std::vector<Influences>& weights, WorkerPool* pool);

// Every corner's solved attribute values at its vertex (m', 3, channels), from the saved wedge models.
void refit_corner_attributes(const RefitConstraints& constraints, const std::vector<std::int64_t>& faces,
                             const std::vector<double>& vertices, std::vector<double>& corner_attributes);

}  // namespace skinlod
