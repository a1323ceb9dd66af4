// The merged vertex of an edge collapse: its rest position AND its skin weights, found by
// alternating the two quadratic minimisations of method.md over the example poses.
#pragma once

#include "skinlod/types.hh"
#include "skinlod/weight_solver.hh"

namespace skinlod {

enum class Placement {
  Optimal,   // the method: solve for the rest position
  Endpoint,  // baselines (static QEM, Mohr & Gleicher): the better of the two endpoints
};

enum class WeightMode {
  Solve,     // the method: active-set QP over the union of the endpoints' bones
  Endpoint,  // baselines: the weights of the endpoint the vertex lands on
  Interpolate,  // baseline (DeCoro & Rusinkiewicz style): endpoints' weights interpolated along the edge
};

struct FitParams {
  Placement placement = Placement::Optimal;
  WeightMode weights = WeightMode::Solve;
  int max_influences = 4;              // n: at most n bones per vertex (1..32)
  int max_rounds = 4;                  // alternations of position and weight steps (more change little: bench)
  double tolerance = 1e-4;             // stop when E decreases by less than this fraction
  double weight_regularization = 1e-4; // lambda relative to mean diagonal of H (method.md)
  double placement_rank_tolerance = 1e-3;  // eigenvalues below this x largest are dropped
  // With an attribute quadric (attribute_quadrics.hh): true adds it to the position step, so the
  // merged vertex goes where geometry AND attributes are best kept (Hoppe 1999); false leaves the
  // position to the geometry and only adds the attribute error to the cost.
  bool attributes_move_position = true;
};

struct VertexFit {
  Vec3 position;
  Influences weights;
  double error = 0.0;  // E(v, alpha): sum over poses of the merged quadric at the posed vertex
                       // (+ the attribute error, when an attribute quadric was given)
  double attribute_error = 0.0;  // the attribute part of `error` (0 without an attribute quadric)
  int rounds = 0;
};

// Holds the poses and scratch space; one per thread.
class VertexFitter {
 public:
  VertexFitter(const BonePoses& poses, const FitParams& params);

  // Q: the merged per-pose quadrics (P x 10). pa/wa, pb/wb: the endpoints' rest positions and weights.
  // fixed: -1 solves the rest position; 0 (1) keeps the merged vertex at pa (pb) and solves only
  // its weights there (seam corners and seam vertices that absorb an interior one, see seams.hh).
  // attribute: null, or the merged vertex's reduced attribute quadric (10 numbers, a quadric of the
  // rest position, see attribute_quadrics.hh): its value is added to E everywhere (the cost, the
  // endpoint fallbacks) and, with attributes_move_position, to the position step. Weights do not
  // change it. Null gives exactly the geometric fit.
  VertexFit fit(const double* Q, const Vec3& pa, const Influences& wa, const Vec3& pb,
                const Influences& wb, int fixed = -1, const double* attribute = nullptr);

  // Weights of a single vertex held at `p`, reduced to at most n bones by the method's rule
  // (minimise, keep the n largest, minimise again) against its own quadrics. Used on input
  // vertices that carry more influences than the cap.
  Influences cap_weights(const double* Q, const Vec3& p, const Influences& w);

  // Weights of a vertex held at `p`, solved over `bones` (ascending, 1..kMaxBones) by the same QP
  // and influence cap as fit(), regularised towards `target` (per bone, non-negative, summing to
  // one; also the start). Used when bones are taken away from a vertex (joint_reduction.hh).
  Influences solve_weights(const double* Q, const Vec3& p, const int* bones, const double* target, int count);

  // A quick guess at fit()'s error, for an edge's first place in the decimater's heap: the error
  // with the endpoints' weights averaged, at the rest position best for those weights (one position
  // step; fixed as in fit()). Neither a bound nor fit()'s answer: the decimater solves the edge
  // properly when it comes up, and most edges change before they do (bench/speed.py).
  double first_guess(const double* Q, const Vec3& pa, const Influences& wa, const Vec3& pb, const Influences& wb,
                     int fixed = -1, const double* attribute = nullptr);

  // E(v, w) summed over the poses (+ the attribute error of the current fit, inside fit()).
  double error(const double* Q, const Vec3& v, const Influences& w) const;

 private:
  // The pose kernels work on structure-of-arrays over the poses (each of the support's 12 matrix
  // entries and each of the merged quadric's 10 entries is a contiguous run of P numbers, padded to
  // a multiple of 4 with zeros), so that their inner loops run over poses and vectorise.
  // The candidate's bones (their matrices in every pose are runs of pose_runs_).
  void set_support(const int* bones, int count);
  // The merged per-pose quadrics Q (P x 10) into pose-major runs.
  void load_quadric(const double* Q);
  const double* support_entry(int k, int r) const { return support_m_[k] + static_cast<std::size_t>(r) * padded_; }
  const double* quadric_entry(int r) const { return &quadric_soa_[static_cast<std::size_t>(r) * padded_]; }
  Vec3 position_step(const BoneVector& alpha, const Vec3& ref) const;
  void weight_hessian(const Vec3& v, BoneMatrix& H) const;
  BoneVector edge_interpolation(const Vec3& v, const Vec3& pa, const Influences& wa, const Vec3& pb,
                                const Influences& wb) const;
  // E(v, alpha) on the loaded quadric and support.
  double support_error(const Vec3& v, const BoneVector& alpha) const;
  // Influences w as a vector over the current support; false if a bone of w is not in it.
  bool on_support(const Influences& w, BoneVector& alpha) const;
  // Alternating minimisation on the current support; returns E and updates v, alpha.
  // With hold_position, v stays where it is and only the weights are solved.
  double alternate(const Vec3& pa, const Influences& wa, const Vec3& pb,
                   const Influences& wb, Vec3& v, BoneVector& alpha, int& rounds,
                   bool hold_position = false) const;
  Influences support_influences(const BoneVector& alpha) const;
  // Restrict the support to the n largest weights of alpha (renormalised).
  void keep_largest(BoneVector& alpha, int n);
  // Zero all but the n largest weights of alpha and renormalise, keeping the support.
  static void zero_all_but_largest(BoneVector& alpha, int n);

  // The support (the union of wa's and wb's bones, the heaviest kMaxBones above that) set, and the
  // endpoints' averaged weights on it returned.
  BoneVector set_union_support(const Influences& wa, const Influences& wb);

  VertexFit fit_geometry_and_attributes(const double* Q, const Vec3& pa, const Influences& wa, const Vec3& pb,
                                        const Influences& wb, int fixed);
  // [v;1]^T attribute_ [v;1], added to a raw (uncleaned) E; attribute_ is set only inside fit().
  double with_attribute(double e, const Vec3& v) const;

  const BonePoses& poses_;
  FitParams params_;
  const double* attribute_ = nullptr;
  int n_poses_;
  int padded_;  // n_poses_ rounded up to a multiple of 4
  int support_size_ = 0;
  int support_bones_[kMaxBones];
  // Every bone's matrices as runs over the poses, (n_bones, 12, padded_), made once: gathering the
  // support's from the pose-major BonePoses on every solve was 5 % of the decimation.
  std::vector<double> pose_runs_;
  const double* support_m_[kMaxBones];  // per support bone: its 12 runs in pose_runs_
  std::vector<double> quadric_soa_;  // (10, padded_)
  // Scratch of the kernels, allocated once: per bone of the support its posed point (3 runs) and
  // the quadric times it (4 runs); per pose the 9 accumulators of the position step.
  mutable std::vector<double> posed_scratch_, product_scratch_, sums_scratch_;
};

// The non-zero entries of `alpha` (alpha[k] is bone bones[k]'s weight, k < n) as influences summing to
// one, in the order of `bones`.
Influences influences_of(const BoneVector& alpha, const int* bones, int n);

}  // namespace skinlod
