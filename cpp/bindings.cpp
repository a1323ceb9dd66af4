// pybind11 bindings of the skinlod core: the only file that knows about Python.
// The Python wrapper (skinlod.api) validates and documents; these functions check shapes, release
// the GIL while C++ works, and turn C++ exceptions into Python ones (InputError -> ValueError).
#include "skinlod/closest_point.hh"
#include "skinlod/joint_reduction.hh"
#include "skinlod/simplify.hh"
#include "skinlod/stock_decimate.hh"
#include "skinlod/weight_solver.hh"

#include <pybind11/functional.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cmath>
#include <initializer_list>
#include <memory>
#include <optional>
#include <utility>

namespace py = pybind11;
using namespace skinlod;

namespace {

template <class T>
using CArray = py::array_t<T, py::array::c_style | py::array::forcecast>;

void require_shape(const py::array& a, const char* name, std::initializer_list<py::ssize_t> shape) {
  bool ok = a.ndim() == static_cast<py::ssize_t>(shape.size());
  int i = 0;
  for (py::ssize_t s : shape) {
    if (ok && s >= 0 && a.shape(i) != s) ok = false;
    ++i;
  }
  if (!ok) {
    std::string want = "(";
    i = 0;
    for (py::ssize_t s : shape) want += (i++ ? ", " : "") + (s < 0 ? std::string("*") : std::to_string(s));
    throw InputError(std::string(name) + " must have shape " + want + ")");
  }
}

template <class T>
py::array_t<T> to_numpy(const std::vector<T>& v, std::vector<py::ssize_t> shape) {
  py::array_t<T> out(shape);
  std::copy(v.begin(), v.end(), out.mutable_data());
  return out;
}

py::dict level_to_dict(const Level& l) {
  const py::ssize_t n = static_cast<py::ssize_t>(l.source_vertex.size());
  const py::ssize_t m = static_cast<py::ssize_t>(l.source_face.size());
  py::dict d;
  d["target_faces"] = l.target_faces;
  d["vertices"] = to_numpy(l.vertices, {n, 3});
  d["faces"] = to_numpy(l.faces, {m, 3});
  d["joints"] = to_numpy(l.joints, {n, l.width});
  d["weights"] = to_numpy(l.weights, {n, l.width});
  d["source_vertex"] = to_numpy(l.source_vertex, {n});
  d["source_face"] = to_numpy(l.source_face, {m});
  d["vertex_map"] = to_numpy(l.vertex_map, {static_cast<py::ssize_t>(l.vertex_map.size())});
  if (l.corner_source.empty())
    d["corner_source"] = py::none();
  else
    d["corner_source"] = to_numpy(l.corner_source, {m, 3});
  if (l.corner_attributes.empty() || m == 0)
    d["corner_attributes"] = py::none();
  else
    d["corner_attributes"] = to_numpy(l.corner_attributes,
                                      {m, 3, static_cast<py::ssize_t>(l.corner_attributes.size()) / (3 * m)});
  d["max_collapse_error"] = l.max_collapse_error;
  d["collapses"] = l.collapses;
  if (l.kept_joints.empty())
    d["kept_joints"] = py::none();
  else
    d["kept_joints"] = to_numpy(l.kept_joints, {static_cast<py::ssize_t>(l.kept_joints.size())});
  py::dict refit;
  refit["applied"] = l.refit.applied;
  refit["error_before"] = l.refit.error_before;
  refit["error_after"] = l.refit.error_after;
  refit["rounds"] = l.refit.rounds;
  refit["samples"] = l.refit.samples;
  refit["backed_off"] = l.refit.backed_off;
  refit["held"] = l.refit.held;
  refit["seconds"] = l.refit.seconds;
  d["refit"] = refit;
  return d;
}

std::vector<char> bone_flags(const CArray<std::uint8_t>& a, py::ssize_t n_bones, const char* name) {
  require_shape(a, name, {n_bones});
  return std::vector<char>(a.data(), a.data() + n_bones);
}

// The value of option `what` named `name`, from (name, value) pairs; else InputError listing the names
// ("host must be 'edge' or 'openmesh', not 'x'").
template <class T>
T choice(const char* what, const std::string& name, std::initializer_list<std::pair<const char*, T>> options) {
  std::string names;
  std::size_t i = 0;
  for (const auto& [option, value] : options) {
    if (name == option) return value;
    names += std::string(i == 0 ? "" : i + 1 == options.size() ? " or " : ", ") + "'" + option + "'";
    ++i;
  }
  throw InputError(std::string(what) + " must be " + names + ", not '" + name + "'");
}

BonePoses read_poses(const CArray<double>& poses) {
  require_shape(poses, "poses", {-1, -1, 3, 4});
  BonePoses out;
  out.n_poses = static_cast<int>(poses.shape(0));
  out.n_bones = static_cast<int>(poses.shape(1));
  out.data.assign(poses.data(), poses.data() + poses.size());
  return out;
}

// The joint reduction's parameters: parents (B,), removable (B,) flags, per level a budget and
// (L, B) flags of the bones to be gone by then.
JointReductionParams joint_params(const std::optional<CArray<std::int64_t>>& parents,
                                  const std::optional<CArray<std::uint8_t>>& removable,
                                  const std::vector<int>& max_joints,
                                  const std::optional<CArray<std::uint8_t>>& removed, const std::string& removal,
                                  double point_weight, int n_bones, const std::string& target = "original",
                                  const py::dict& options = py::dict(),
                                  const std::optional<CArray<double>>& probes = std::nullopt) {
  JointReductionParams p;
  if (probes) {
    p.probes = read_poses(*probes);
    if (p.probes.n_bones != n_bones)
      throw InputError("joint_probe_poses must have " + std::to_string(n_bones) + " bones, like the poses");
  }
  // The cross-validated re-solve's settings (joint_reduction.hh), defaults there.
  for (const auto& [key, value] : options) {
    const std::string name = py::cast<std::string>(key);
    if (name == "folds")
      p.folds = py::cast<int>(value);
    else if (name == "strengths")
      p.strengths = py::cast<std::vector<double>>(value);
    else if (name == "chain_links")
      p.chain_links = py::cast<bool>(value);
    else if (name == "neighbour_bones")
      p.neighbour_bones = py::cast<bool>(value);
    else if (name == "order")
      p.order_by_reparent = choice<bool>("joint_options['order']", py::cast<std::string>(value),
                                         {{"reparent", true}, {"chosen", false}});
    else
      throw InputError("joint_options: unknown key '" + name +
                       "' (folds, strengths, chain_links, neighbour_bones, order)");
  }
  p.retarget = choice<bool>("joint_target", target, {{"original", false}, {"reduced", true}});
  p.removal = choice<JointRemoval>("joint_removal", removal,
                                   {{"solve", JointRemoval::Solve}, {"reparent", JointRemoval::Reparent}});
  p.point_weight = point_weight;
  if (!parents) return p;
  require_shape(*parents, "joint_parents", {n_bones});
  p.parent.assign(parents->data(), parents->data() + n_bones);
  if (removable) p.removable = bone_flags(*removable, n_bones, "joint_removable");
  const std::size_t levels = std::max<std::size_t>(max_joints.size(), removed ? removed->shape(0) : 0);
  if (removed) require_shape(*removed, "level_removed_joints", {static_cast<py::ssize_t>(levels), n_bones});
  p.levels.resize(levels);
  for (std::size_t l = 0; l < levels; ++l) {
    if (l < max_joints.size()) p.levels[l].max_joints = max_joints[l];
    if (removed) p.levels[l].forced.assign(removed->data() + l * n_bones, removed->data() + (l + 1) * n_bones);
  }
  return p;
}

// RefitParams from `enabled` and expert options by name (refit.hh); an unknown name is an InputError.
RefitParams refit_params(bool enabled, const py::dict& options) {
  RefitParams p;
  p.enabled = enabled;
  for (const auto& [key, value] : options) {
    const std::string name = py::str(key);
    if (name == "max_rounds") p.max_rounds = value.cast<int>();
    else if (name == "min_gain") p.min_gain = value.cast<double>();
    else if (name == "min_gain_of_diagonal") p.min_gain_of_diagonal = value.cast<double>();
    else if (name == "far_weight_scale") p.far_weight_scale = value.cast<double>();
    else if (name == "far_weight_cap") p.far_weight_cap = value.cast<double>();
    else if (name == "samples_per_face") p.samples_per_face = value.cast<double>();
    else if (name == "min_samples") p.min_samples = value.cast<std::size_t>();
    else if (name == "max_samples") p.max_samples = value.cast<std::size_t>();
    else if (name == "position_regularization") p.position_regularization = value.cast<double>();
    else if (name == "weight_regularization") p.weight_regularization = value.cast<double>();
    else if (name == "max_support") p.max_support = value.cast<int>();
    else if (name == "check_flips") p.check_flips = value.cast<bool>();
    else if (name == "weights") p.fit_weights = value.cast<bool>();
    else if (name == "positions") p.fit_positions = value.cast<bool>();
    else if (name == "slide_curves") p.slide_curves = value.cast<bool>();
    else if (name == "max_active") p.max_active = value.cast<std::size_t>();
    else if (name == "plane_terms") p.plane_terms = value.cast<bool>();
    else if (name == "point_weight") p.point_weight = value.cast<double>();
    else if (name == "cg_iterations") p.cg_iterations = value.cast<int>();
    else if (name == "cg_tolerance") p.cg_tolerance = value.cast<double>();
    else throw InputError("unknown refit option '" + name + "'");
  }
  if (!std::isfinite(p.min_gain_of_diagonal) || p.min_gain_of_diagonal < 0.0)
    throw InputError("refit option min_gain_of_diagonal must be a finite number >= 0");
  if (!std::isfinite(p.far_weight_scale) || p.far_weight_scale < 0.0)
    throw InputError("refit option far_weight_scale must be a finite number >= 0");
  if (!std::isfinite(p.far_weight_cap) || p.far_weight_cap < 1.0)
    throw InputError("refit option far_weight_cap must be a finite number >= 1");
  return p;
}

Placement placement_from(const std::string& s) {
  return choice<Placement>("placement", s, {{"optimal", Placement::Optimal}, {"endpoint", Placement::Endpoint}});
}

WeightMode weight_mode_from(const std::string& s) {
  return choice<WeightMode>("weight_mode", s,
                            {{"solve", WeightMode::Solve},
                             {"endpoint", WeightMode::Endpoint},
                             {"interpolate", WeightMode::Interpolate}});
}

// The mesh, skin and poses every core entry takes, after checking the arrays' shapes against each other.
SkinnedMeshInput skinned_mesh_input(const CArray<double>& vertices, const CArray<std::int64_t>& faces,
                                    const CArray<std::int64_t>& joints, const CArray<double>& weights,
                                    const CArray<double>& poses) {
  require_shape(vertices, "vertices", {-1, 3});
  require_shape(faces, "faces", {-1, 3});
  require_shape(joints, "joints", {vertices.shape(0), -1});
  require_shape(weights, "weights", {vertices.shape(0), joints.shape(1)});
  SkinnedMeshInput in;
  in.vertices = vertices.data();
  in.n_vertices = static_cast<std::size_t>(vertices.shape(0));
  in.faces = faces.data();
  in.n_faces = static_cast<std::size_t>(faces.shape(0));
  in.joints = joints.data();
  in.weights = weights.data();
  in.influences = static_cast<int>(joints.shape(1));
  in.poses = read_poses(poses);
  return in;
}

py::tuple simplify_py(const CArray<double>& vertices, const CArray<std::int64_t>& faces,
                      const CArray<std::int64_t>& joints, const CArray<double>& weights,
                      const CArray<double>& poses, std::vector<std::size_t> face_targets,
                      int max_influences, const std::string& placement, const std::string& weight_mode,
                      int max_rounds, double weight_regularization, double boundary_weight,
                      double max_error, bool check_flips, double flip_min_cos, double flip_crushed_ratio,
                      bool flip_skip_folded, bool guard_slivers,
                      double min_quality, int max_valence, std::optional<py::function> progress,
                      int progress_interval, const std::string& host,
                      std::optional<CArray<std::int64_t>> corner_groups, bool keep_borders, double seam_weight,
                      bool relax_seams, std::optional<CArray<double>> vertex_importance,
                      std::optional<CArray<std::uint8_t>> locked, std::optional<CArray<std::uint8_t>> refit_held,
                      std::optional<CArray<double>> corner_attributes, bool attributes_move_position,
                      std::optional<CArray<std::int64_t>> wall_groups,
                      std::optional<CArray<std::int64_t>> joint_parents,
                      std::optional<CArray<std::uint8_t>> joint_removable, std::vector<int> level_max_joints,
                      std::optional<CArray<std::uint8_t>> level_removed_joints, const std::string& joint_removal,
                      double joint_point_weight, const std::string& joint_target, const py::dict& joint_options,
                      std::optional<CArray<double>> joint_probe_poses, bool refit,
                      const py::dict& refit_options) {
  SkinnedMeshInput in = skinned_mesh_input(vertices, faces, joints, weights, poses);
  if (corner_groups) {
    require_shape(*corner_groups, "corner_groups", {faces.shape(0), 3});
    in.corner_groups = corner_groups->data();
  }
  if (wall_groups) {
    require_shape(*wall_groups, "wall_groups", {faces.shape(0), 3});
    if (!corner_groups) throw InputError("wall_groups need corner_groups (the seams they leave to the cost)");
    in.wall_groups = wall_groups->data();
  }
  if (vertex_importance) {
    require_shape(*vertex_importance, "vertex_importance", {vertices.shape(0)});
    in.vertex_importance = vertex_importance->data();
  }
  if (locked) {
    require_shape(*locked, "locked", {vertices.shape(0)});
    in.locked = locked->data();
  }
  if (refit_held) {
    require_shape(*refit_held, "refit_held", {vertices.shape(0)});
    in.refit_held = refit_held->data();
  }
  if (corner_attributes) {
    require_shape(*corner_attributes, "corner_attributes", {faces.shape(0), 3, -1});
    if (!corner_groups) throw InputError("corner_attributes need corner_groups (the wedges the values belong to)");
    if (corner_attributes->shape(2) > 0) {
      in.corner_attributes = corner_attributes->data();
      in.n_attributes = static_cast<int>(corner_attributes->shape(2));
    }
  }

  SimplifyParams params;
  params.fit.max_influences = max_influences;
  params.fit.placement = placement_from(placement);
  params.fit.weights = weight_mode_from(weight_mode);
  params.fit.max_rounds = max_rounds;
  params.fit.weight_regularization = weight_regularization;
  params.fit.attributes_move_position = attributes_move_position;
  params.quadrics.boundary_weight = boundary_weight;
  params.quadrics.seam_weight = seam_weight;
  params.keep_borders = keep_borders;
  params.relax_seams = relax_seams;
  params.max_error = max_error;
  params.check_flips = check_flips;
  params.flip_min_cos = flip_min_cos;
  params.flip_crushed_ratio = flip_crushed_ratio;
  params.flip_skip_folded = flip_skip_folded;
  params.guard_slivers = guard_slivers;
  params.min_quality = min_quality;
  params.max_valence = max_valence;
  params.progress_interval = progress_interval;
  params.joints = joint_params(joint_parents, joint_removable, level_max_joints, level_removed_joints, joint_removal,
                               joint_point_weight, in.poses.n_bones, joint_target, joint_options,
                               joint_probe_poses);
  params.refit = refit_params(refit, refit_options);
  params.host =
      choice<DecimaterHost>("host", host, {{"edge", DecimaterHost::Edge}, {"openmesh", DecimaterHost::OpenMesh}});

  // Progress runs with the GIL re-acquired; a Python exception in it (KeyboardInterrupt from
  // Ctrl-C included) cancels the run and is re-raised once the GIL is back.
  std::optional<py::error_already_set> pending;
  ProgressCallback callback = [&](std::size_t done, std::size_t expected) {
    py::gil_scoped_acquire gil;
    try {
      if (PyErr_CheckSignals() != 0) throw py::error_already_set();
      if (progress) (*progress)(done, expected);
      return true;
    } catch (py::error_already_set& e) {
      pending.emplace(std::move(e));
      return false;
    }
  };

  std::vector<Level> levels;
  SimplifyReport report;
  {
    py::gil_scoped_release release;
    levels = simplify(in, face_targets, params, callback, &report);
  }
  if (pending) throw std::move(*pending);

  py::list out_levels;
  for (const Level& l : levels) out_levels.append(level_to_dict(l));
  py::dict r;
  r["split_vertices"] = report.build.split_vertices;
  r["degenerate_faces"] = report.build.degenerate_faces;
  r["duplicate_faces"] = report.build.duplicate_faces;
  r["unreferenced_vertices"] = report.build.unreferenced_vertices;
  r["capped_input_vertices"] = report.capped_input_vertices;
  r["seam_edges"] = report.seam_edges;
  r["border_edges"] = report.border_edges;
  r["seam_corners"] = report.seam_corners;
  r["wall_edges"] = report.wall_edges;
  r["attribute_wedges"] = report.attribute_wedges;
  r["corners_released_at"] = report.corners_released_at;
  r["locked_vertices"] = report.locked_vertices;
  r["seams_released_at"] = report.seams_released_at;
  r["collapses"] = report.collapses;
  r["solves"] = report.solves;
  r["rounds"] = report.rounds;
  r["seconds_setup"] = report.seconds_setup;
  r["seconds_decimate"] = report.seconds_decimate;
  r["seconds_joints"] = report.seconds_joints;
  r["seconds_refit"] = report.seconds_refit;
  py::list joint_levels;
  for (const JointLevelReport& j : report.joint_levels) {
    py::dict d;
    d["kept"] = j.kept;
    d["changed_vertices"] = j.changed_vertices;
    d["error_increase"] = j.error_increase;
    d["budget_reached"] = j.budget_reached;
    d["seconds"] = j.seconds;
    d["removed"] = j.removed;
    d["removed_cost"] = j.removed_cost;
    d["removed_reparent_cost"] = j.removed_reparent_cost;
    d["removed_strength"] = j.removed_strength;
    joint_levels.append(d);
  }
  r["joint_levels"] = joint_levels;
  return py::make_tuple(out_levels, r);
}

// Re-solved weights of every vertex that uses a bone outside `allowed`; returns (joints (n, w),
// weights (n, w), cost (n,)), w the widest row.
py::tuple resolve_weights_py(const CArray<double>& vertices, const CArray<std::int64_t>& faces,
                             const CArray<std::int64_t>& joints, const CArray<double>& weights,
                             const CArray<double>& poses, const CArray<std::int64_t>& joint_parents,
                             const CArray<std::uint8_t>& allowed, int max_influences, const std::string& removal,
                             double point_weight, const py::dict& options,
                             const std::optional<CArray<double>>& probe_poses) {
  SkinnedMeshInput in = skinned_mesh_input(vertices, faces, joints, weights, poses);
  const int B = in.poses.n_bones;
  const JointReductionParams params =
      joint_params(joint_parents, std::nullopt, {}, std::nullopt, removal, point_weight, B, "original", options,
                   probe_poses);
  const std::vector<char> mask = bone_flags(allowed, B, "allowed");
  ResolvedWeights r;
  {
    py::gil_scoped_release release;
    r = resolve_weights(in, mask, params, max_influences, PoseQuadricParams());
  }
  std::size_t width = 1;
  for (const Influences& w : r.weights) width = std::max(width, w.size());
  const py::ssize_t n = static_cast<py::ssize_t>(r.weights.size());
  py::array_t<std::int64_t> out_j({n, static_cast<py::ssize_t>(width)});
  py::array_t<double> out_w({n, static_cast<py::ssize_t>(width)});
  std::fill(out_j.mutable_data(), out_j.mutable_data() + out_j.size(), 0);
  std::fill(out_w.mutable_data(), out_w.mutable_data() + out_w.size(), 0.0);
  for (py::ssize_t i = 0; i < n; ++i)
    for (std::size_t k = 0; k < r.weights[i].size(); ++k) {
      out_j.mutable_data()[i * width + k] = r.weights[i][k].bone;
      out_w.mutable_data()[i * width + k] = r.weights[i][k].weight;
    }
  py::dict info;
  info["cost"] = to_numpy(r.cost, {n});
  info["fitted_cost"] = to_numpy(r.fitted_cost, {n});
  info["strength"] = r.strength < 0 ? py::object(py::none()) : py::object(py::float_(params.strengths[r.strength]));
  return py::make_tuple(out_j, out_w, info);
}

py::tuple solve_simplex_qp_py(const CArray<double>& H, const CArray<double>& a0, double lambda,
                              std::optional<CArray<double>> start) {
  const py::ssize_t n = a0.size();
  require_shape(H, "H", {n, n});
  if (n < 1 || n > kMaxBones) throw InputError("problem size must be 1.." + std::to_string(kMaxBones));
  if (!(lambda > 0.0)) throw InputError("lambda must be positive");
  BoneMatrix h(n, n);
  BoneVector target(n), a(n);
  for (py::ssize_t r = 0; r < n; ++r) {
    target[r] = a0.data()[r];
    for (py::ssize_t c = 0; c < n; ++c) h(r, c) = H.data()[r * n + c];
  }
  const CArray<double>& s = start ? *start : a0;
  if (s.size() != n) throw InputError("start must have the size of a0");
  for (py::ssize_t r = 0; r < n; ++r) a[r] = s.data()[r];
  if ((a.array() < 0.0).any() || std::abs(a.sum() - 1.0) > 1e-9)
    throw InputError("the starting point must be non-negative and sum to one");
  const WeightSolveStats stats = solve_simplex_qp(h, target, lambda, a);
  py::array_t<double> out(n);
  std::copy(a.data(), a.data() + n, out.mutable_data());
  return py::make_tuple(out, stats.iterations, stats.converged);
}

py::dict stock_decimate_py(const CArray<double>& vertices, const CArray<std::int64_t>& faces,
                           std::size_t target_faces) {
  require_shape(vertices, "vertices", {-1, 3});
  require_shape(faces, "faces", {-1, 3});
  StockResult r;
  {
    py::gil_scoped_release release;
    r = stock_decimate(vertices.data(), vertices.shape(0), faces.data(), faces.shape(0), target_faces);
  }
  py::dict d;
  d["vertices"] = to_numpy(r.vertices, {static_cast<py::ssize_t>(r.vertices.size() / 3), 3});
  d["faces"] = to_numpy(r.faces, {static_cast<py::ssize_t>(r.faces.size() / 3), 3});
  d["collapses"] = r.collapses;
  d["seconds_decimate"] = r.seconds_decimate;
  return d;
}

// ---- closest points on a triangle mesh (skinlod.evaluate, skinlod.baselines) ----

py::tuple tree_closest(const TriangleTree& tree, const CArray<double>& queries) {
  require_shape(queries, "queries", {-1, 3});
  const py::ssize_t nq = queries.shape(0);
  const double* q = queries.data();
  for (py::ssize_t i = 0; i < 3 * nq; ++i)
    if (!std::isfinite(q[i])) throw InputError("queries[" + std::to_string(i / 3) + "] is NaN or infinite");
  py::array_t<double> sq_dist(nq);
  py::array_t<std::int64_t> face(nq);
  py::array_t<double> bary({nq, py::ssize_t{3}});
  double* sq_out = sq_dist.mutable_data();
  std::int64_t* face_out = face.mutable_data();
  double* bary_out = bary.mutable_data();
  {
    py::gil_scoped_release release;
    tree.closest(q, static_cast<std::size_t>(nq), sq_out, face_out, bary_out);
  }
  return py::make_tuple(sq_dist, face, bary);
}

// The tree built at `built_at`, moved to `vertices` (TriangleTree::move_vertices), then queried: the
// moved tree's answers, to compare with a fresh one's.
py::tuple closest_points_moved_py(const CArray<double>& built_at, const CArray<double>& vertices,
                                  const CArray<std::int64_t>& faces, const CArray<double>& queries) {
  require_shape(built_at, "built_at", {-1, 3});
  require_shape(vertices, "vertices", {built_at.shape(0), 3});
  require_shape(faces, "faces", {-1, 3});
  require_shape(queries, "queries", {-1, 3});
  std::unique_ptr<TriangleTree> tree;
  {
    py::gil_scoped_release release;
    const std::size_t nv = static_cast<std::size_t>(built_at.shape(0)), nf = static_cast<std::size_t>(faces.shape(0));
    tree = std::make_unique<TriangleTree>(built_at.data(), nv, faces.data(), nf);
    tree->move_vertices(vertices.data(), nv, faces.data());
  }
  return tree_closest(*tree, queries);
}

py::tuple closest_points_py(const CArray<double>& vertices, const CArray<std::int64_t>& faces,
                            const CArray<double>& queries) {
  require_shape(vertices, "vertices", {-1, 3});
  require_shape(faces, "faces", {-1, 3});
  require_shape(queries, "queries", {-1, 3});
  std::unique_ptr<TriangleTree> tree;
  {
    py::gil_scoped_release release;
    tree = std::make_unique<TriangleTree>(vertices.data(), static_cast<std::size_t>(vertices.shape(0)), faces.data(),
                                          static_cast<std::size_t>(faces.shape(0)));
  }
  return tree_closest(*tree, queries);
}

}  // namespace

PYBIND11_MODULE(_core, m) {
  m.doc() = "skinlod C++ core (OpenMesh + Eigen). Use skinlod.simplify rather than these directly.";
  m.def("simplify", &simplify_py, py::arg("vertices"), py::arg("faces"), py::arg("joints"),
        py::arg("weights"), py::arg("poses"), py::arg("face_targets"), py::kw_only(),
        py::arg("max_influences") = 4, py::arg("placement") = "optimal", py::arg("weight_mode") = "solve",
        py::arg("max_rounds") = 4, py::arg("weight_regularization") = 1e-4,
        py::arg("boundary_weight") = 1.0, py::arg("max_error") = std::numeric_limits<double>::infinity(),
        py::arg("check_flips") = true, py::arg("flip_min_cos") = 0.0, py::arg("flip_crushed_ratio") = 0.5,
        py::arg("flip_skip_folded") = true, py::arg("guard_slivers") = true,
        py::arg("min_quality") = 0.1, py::arg("max_valence") = 12, py::arg("progress") = py::none(),
        py::arg("progress_interval") = 2000, py::arg("host") = "edge", py::arg("corner_groups") = py::none(),
        py::arg("keep_borders") = true, py::arg("seam_weight") = 1.0, py::arg("relax_seams") = true,
        py::arg("vertex_importance") = py::none(), py::arg("locked") = py::none(), py::arg("refit_held") = py::none(),
        py::arg("corner_attributes") = py::none(), py::arg("attributes_move_position") = true, py::arg("wall_groups") = py::none(),
        py::arg("joint_parents") = py::none(), py::arg("joint_removable") = py::none(),
        py::arg("level_max_joints") = std::vector<int>(), py::arg("level_removed_joints") = py::none(),
        py::arg("joint_removal") = "solve", py::arg("joint_point_weight") = 0.1, py::arg("joint_target") = "original",
        py::arg("joint_options") = py::dict(), py::arg("joint_probe_poses") = py::none(),
        py::arg("refit") = true, py::arg("refit_options") = py::dict(),
        "Greedy skinned-quadric decimation to each face target; returns (levels, report).");
  m.def("resolve_weights", &resolve_weights_py, py::arg("vertices"), py::arg("faces"), py::arg("joints"),
        py::arg("weights"), py::arg("poses"), py::arg("joint_parents"), py::arg("allowed"), py::kw_only(),
        py::arg("max_influences") = 4, py::arg("removal") = "solve", py::arg("point_weight") = 0.1,
        py::arg("options") = py::dict(), py::arg("probe_poses") = py::none(),
        "Weights of the vertices that use a bone outside `allowed` (B,) re-solved over the allowed bones, one "
        "cross-validated strength for all (or reparented to the nearest allowed ancestor); returns (joints, "
        "weights, info): info['cost'] (n,) held-back error increase, info['fitted_cost'] (n,) over every "
        "example pose, info['strength'] the strength chosen (None: reparented).");
  m.def("solve_simplex_qp", &solve_simplex_qp_py, py::arg("H"), py::arg("a0"), py::arg("lam"),
        py::arg("start") = py::none(),
        "argmin a^T H a + lam |a - a0|^2 s.t. sum(a) = 1, a >= 0 (active set); returns (a, iterations, converged).");
  m.def("stock_decimate", &stock_decimate_py, py::arg("vertices"), py::arg("faces"), py::arg("target_faces"),
        "OpenMesh DecimaterT + ModQuadricT on the rest mesh (benchmark reference).");
  m.attr("MAX_BONES_PER_SOLVE") = kMaxBones;
  m.def("set_threads", &set_default_threads, py::arg("n"),
        "Threads of every later simplify() in this process (0: every hardware thread, the default).");
  m.def("threads", &default_threads, "Threads a simplify() uses now.");
  m.def("closest_points_moved", &closest_points_moved_py, py::arg("built_at"), py::arg("vertices"), py::arg("faces"),
        py::arg("queries"),
        "closest_points(vertices, faces, queries) from a tree built at `built_at` (the same vertices elsewhere) "
        "and moved to `vertices` (the refit's way of following a level between rounds).");
  m.def("closest_points", &closest_points_py, py::arg("vertices"), py::arg("faces"), py::arg("queries"),
        "Exact closest points on the triangle mesh (AABB tree): returns (sq_dist (q,), face (q,), barycentric (q, 3)).");
}
