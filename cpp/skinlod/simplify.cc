#include "skinlod/simplify.hh"

#include "skinlod/edge_decimater.hh"
#include "skinlod/mod_collapse_record.hh"
#include "skinlod/mod_pose_flip.hh"
#include "skinlod/mod_seam_guard.hh"
#include "skinlod/mod_skinned_quadric.hh"
#include "skinlod/mod_sliver_guard.hh"
#include "skinlod/simplify_context.hh"

#include <OpenMesh/Tools/Decimater/DecimaterT.hh>
#include <OpenMesh/Tools/Decimater/Observer.hh>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <optional>
#include <thread>

namespace skinlod {

namespace {

using Clock = std::chrono::steady_clock;

std::atomic<int> g_default_threads{0};  // set_default_threads(); 0: every hardware thread

double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

}  // namespace

// Row `row` of the (n, k) joint/weight arrays as sorted sparse influences summing to one.
Influences read_influences(const SkinnedMeshInput& in, std::size_t row, int n_bones) {
  Influences w;
  for (int c = 0; c < in.influences; ++c) {
    const double x = in.weights[row * in.influences + c];
    const std::int64_t bone = in.joints[row * in.influences + c];
    if (!(x >= 0.0) || !std::isfinite(x))
      throw InputError("weights[" + std::to_string(row) + "] has a negative or non-finite value");
    if (x == 0.0) continue;
    if (bone < 0 || bone >= n_bones)
      throw InputError("joints[" + std::to_string(row) + "] refers to bone " + std::to_string(bone) +
                       " but the poses have " + std::to_string(n_bones) + " bones");
    auto it = std::find_if(w.begin(), w.end(), [&](const Influence& i) { return i.bone == bone; });
    if (it != w.end())
      it->weight += x;
    else
      w.push_back({static_cast<int>(bone), x});
  }
  double sum = 0.0;
  for (const Influence& i : w) sum += i.weight;
  if (!(sum > 0.0)) throw InputError("weights[" + std::to_string(row) + "] are all zero");
  for (Influence& i : w) i.weight /= sum;
  std::sort(w.begin(), w.end(), [](const Influence& a, const Influence& b) { return a.bone < b.bone; });
  return w;
}

namespace {

class ProgressObserver : public OpenMesh::Decimater::Observer {
 public:
  ProgressObserver(std::size_t interval, std::size_t expected, const ProgressCallback& cb)
      : Observer(interval), expected_(expected), callback_(cb) {}
  void notify(size_t step) override {
    if (callback_ && !callback_(step, expected_)) abort_ = true;
  }
  bool abort() const override { return abort_; }
  bool aborted() const { return abort_; }

 private:
  std::size_t expected_;
  const ProgressCallback& callback_;
  bool abort_ = false;
};

// The attribute quadric of every wedge (corner label) from the input's corner values, in the rest
// pose; each face weighs P x its area (attribute_quadrics.hh).
void build_attribute_quadrics(const SkinnedMeshInput& input, const BuiltMesh& built, SimplifyContext& context) {
  const Mesh& mesh = built.mesh;
  const int c = input.n_attributes;
  context.attributes.reset(c, context.seams.n_labels());
  const double weight = static_cast<double>(input.poses.n_poses);
  for (const auto fh : mesh.faces()) {
    const std::size_t src = static_cast<std::size_t>(built.source_face[fh.idx()]);
    Vec3 p[3];
    const double* s[3];
    int wedge[3];
    int k = 0;
    for (const auto vh : mesh.fv_range(fh)) {
      const std::int64_t in_vertex = built.source_vertex[vh.idx()];
      std::size_t corner = 0;
      while (corner < 2 && input.faces[3 * src + corner] != in_vertex) ++corner;
      p[k] = mesh.point(vh);
      s[k] = input.corner_attributes + (3 * src + corner) * static_cast<std::size_t>(c);
      wedge[k] = context.seams.label(fh, vh);
      ++k;
    }
    context.attributes.add_face(p, s, weight, wedge);
  }
}

}  // namespace

void SimplifyContext::start_pool(int threads) {
  pool = std::make_unique<WorkerPool>(threads);
  worker_fitters.clear();
  worker_fitters.reserve(pool->size() - 1);
  for (int t = 1; t < pool->size(); ++t) worker_fitters.emplace_back(poses, fit_params);
  worker_scratch.assign(pool->size() - 1, {});
}

void SimplifyContext::solve_on(int thread, int e, std::uint32_t stamp) {
  const auto h = mesh.halfedge_handle(Mesh::EdgeHandle(e), 0);
  solve(candidates[e], h, rule_of(h), fitter_on(thread), scratch_on(thread), stamp);
}

void SimplifyContext::begin_solve_ahead(std::vector<int> edges) {
  if (!solving_ahead.empty()) end_solve_ahead();  // the last batch's workers still read it
  solving_ahead = std::move(edges);
  ahead_step = step;
  pool->start(static_cast<int>(solving_ahead.size()),
              [this](int t, int i) { solve_on(t, solving_ahead[i], ahead_step); });
}

int SimplifyContext::stop_solve_ahead() { return pool->stop_claims(); }

void SimplifyContext::end_solve_ahead() {
  struct Clear {  // also when a solve threw: the batch is over either way
    std::vector<int>& edges;
    ~Clear() { edges.clear(); }
  } clear_on_exit{solving_ahead};
  const int ran = pool->finish();
  solves += static_cast<std::size_t>(ran);
  for (int i = 0; i < ran; ++i) rounds += candidates[solving_ahead[i]].fit.rounds;
}

std::vector<float> SimplifyContext::first_keys() {
  std::vector<float> keys(mesh.n_edges());
  pool->run(static_cast<int>(keys.size()), [this, &keys](int t, int e) {
    keys[e] = first_key(mesh.halfedge_handle(Mesh::EdgeHandle(e), 0), fitter_on(t), scratch_on(t));
  });
  return keys;
}

void SimplifyContext::prefill_candidates() {
  const int n = static_cast<int>(mesh.n_edges());
  const std::uint32_t stamp = step;
  pool->run(n, [this, stamp](int t, int e) { solve_on(t, e, stamp); });
  solves += n;
  for (const CollapseCandidate& c : candidates) rounds += c.fit.rounds;
}

namespace {

// Level `level`'s joint plan on the live mesh: vertices that lose a bone get new weights, their
// posed positions follow, and the collapses around them are solved again.
void reduce_joints(JointReducer& joints, std::size_t level, SimplifyContext& context, SimplifyReport& report,
                   bool carry) {
  const std::uint32_t step = ++context.step;
  report.joint_levels.push_back(joints.reduce(static_cast<int>(level), context.mesh, context.weights, context.state,
                                              [&](Mesh::VertexHandle v) {
                                                if (carry)
                                                  context.carry_posed(v);
                                                else
                                                  context.update_posed(v);
                                                context.changed_at[v.idx()] = step;
                                              }));
  report.seconds_joints += report.joint_levels.back().seconds;
}

// EdgeDecimaterT's ranking ahead by the context's solves on its threads.
struct SolveAhead : EdgeDecimaterT<Mesh>::RankAhead {
  explicit SolveAhead(SimplifyContext& context) : context(context) {}
  bool needs_rank(Mesh::EdgeHandle e) override { return !context.is_current(e); }
  void begin(const std::vector<int>& edges) override { context.begin_solve_ahead(edges); }
  int stop() override { return context.stop_solve_ahead(); }
  void end() override { context.end_solve_ahead(); }
  SimplifyContext& context;
};

// The two hosts differ only in how a run to a face count is asked for.
struct EdgeHost {
  EdgeHost(Mesh& mesh, SimplifyContext& context) : decimater(mesh), ahead(context) {
    // A few solves per thread and call: enough to share, few enough that a collapse rarely
    // changes an edge solved ahead before it comes up (bench/speed.py).
    if (context.pool_size() > 1) decimater.set_rank_ahead(&ahead, kSolvesPerThread * context.pool_size());
    // Large meshes start from guessed keys: four edges in five change before they come up, so
    // solving them all first was a third of the run (MakeHuman subdiv2). Small ones are solved: the
    // solves cost little there, and on a few hundred faces, where nearly every edge comes up, the
    // order of the guesses showed (Fox at 5 %: +18 % held-out error; bench/quality.py).
    if (mesh.n_edges() > kSolvedFirstRankingEdges) {
      first_keys = context.first_keys();
      decimater.set_first_keys(&first_keys);
    } else {
      context.prefill_candidates();
    }
  }
  std::size_t run_to(std::size_t target) { return decimater.decimate_to_faces(target); }
  std::size_t faces() const { return decimater.n_faces(); }
  static constexpr std::size_t kSolvesPerThread = 4;
  static constexpr std::size_t kSolvedFirstRankingEdges = 20000;  // about 13k triangles
  EdgeDecimaterT<Mesh> decimater;
  SolveAhead ahead;
  std::vector<float> first_keys;
};

// OpenMesh's own DecimaterT: the halfedge-collapse host. Kept selectable to show why skinlod does
// not use it for moving collapses (see edge_decimater.hh): its entries go stale around the survivor.
struct OpenMeshHost {
  OpenMeshHost(Mesh& mesh, SimplifyContext& context) : mesh(mesh), decimater(mesh) { context.prefill_candidates(); }
  std::size_t run_to(std::size_t target) {
    // DecimaterT counts deleted faces too (it expects a garbage collection between runs, which
    // would renumber the handles the levels are read through): ask for the target plus those.
    std::size_t deleted = 0;
    for (const auto fh : mesh.all_faces()) deleted += mesh.status(fh).deleted();
    return decimater.decimate_to_faces(0, target + deleted);
  }
  std::size_t faces() const {
    std::size_t n = 0;
    for (const auto fh : mesh.faces()) n += !mesh.status(fh).deleted();
    return n;
  }
  Mesh& mesh;
  OpenMesh::Decimater::DecimaterT<Mesh> decimater;
};

// What the refit may change at each of a level's vertices and the attribute model of each corner's
// wedge, read from the decimation's state when the level is made (refit.hh).
RefitConstraints refit_constraints(const Mesh& mesh, SimplifyContext& context, const std::vector<std::int64_t>& out_index,
                                   std::int64_t n_out, const std::vector<int>& source_vertex, const std::uint8_t* held_input) {
  RefitConstraints c;
  c.freedom.assign(n_out, kRefitFree);
  c.curve.assign(2 * n_out, -1);
  const SeamState& strict = context.strict_seams();  // the walls (priced seams stay free)
  for (const auto vh : mesh.vertices()) {
    const std::int64_t o = out_index[vh.idx()];
    if (o < 0) continue;
    if (context.seams.is_locked(vh)) {
      c.freedom[o] = kRefitNone;
      continue;
    }
    const SeamKind kind = strict.kind(mesh, vh);
    bool held = kind == SeamKind::Corner;
    // A border the mesh builder made by splitting a non-manifold vertex: its copies stay together.
    int along = 0;
    for (const auto h : mesh.voh_range(vh)) {
      const auto e = mesh.edge_handle(h);
      held |= mesh.is_boundary(e) && !context.seams.is_open_border(e);
      if (kind == SeamKind::Seam && strict.is_seam_edge(mesh, e) && along < 2)
        c.curve[2 * o + along++] = static_cast<std::int32_t>(out_index[mesh.to_vertex_handle(h).idx()]);
    }
    // A vertex on a texture seam (SkinnedMeshInput::refit_held, its survivor's flag) or next to one on
    // this level keeps its rest position: moving it drags the texture of the charts that meet there
    // (bench/defaults.py --part texture, CesiumMan 10 %: 5.4 % of the surface over 4 texels when every
    // vertex moves, 2.6 % with the seam vertices held, 2.4 % with their neighbours too, as without the
    // refit; the Fox at 25 %: 24.9 / 21.2 / 20.5 %). Creases are no texture seams: their vertices move.
    if (held_input != nullptr) {
      held |= held_input[source_vertex[vh.idx()]] != 0;
      for (const auto nb : mesh.vv_range(vh)) held |= held_input[source_vertex[nb.idx()]] != 0;
    }
    if (held || (kind == SeamKind::Seam && along != 2))
      c.freedom[o] = kRefitWeightsOnly;
    else if (kind == SeamKind::Seam)
      c.freedom[o] = kRefitCurve;
  }
  const AttributeQuadrics& attributes = context.attributes;
  if (!attributes.active()) return c;
  c.channels = attributes.channels();
  std::vector<std::int32_t> id(context.seams.n_labels(), -1);
  for (const auto fh : mesh.faces()) {
    if (mesh.status(fh).deleted()) continue;
    for (const auto vh : mesh.fv_range(fh)) {
      const int wedge = context.seams.label(fh, vh);
      if (wedge < 0) {
        c.corner_wedge.push_back(-1);
        continue;
      }
      if (id[wedge] < 0) {
        id[wedge] = static_cast<std::int32_t>(c.wedge_models.size() / (5 * c.channels));
        const double* q = attributes.of(wedge);
        for (int j = 0; j < c.channels; ++j) {
          const double* m = q + 10 + 5 * j;
          c.wedge_models.insert(c.wedge_models.end(), m, m + 5);
          if (attributes.mixed(wedge)) c.wedge_models.back() = 0.0;  // no value (optimal_values' NaN)
        }
      }
      c.corner_wedge.push_back(id[wedge]);
    }
  }
  return c;
}

// The refit of every level made by collapses, against the input surface with its own weights.
void refit_levels(const SkinnedMeshInput& input, const BuiltMesh& built, const SimplifyParams& params,
                  double length_scale, WorkerPool* pool,
                  const std::vector<std::int64_t>& wall_edges, const std::vector<RefitConstraints>& constraints,
                  std::vector<Level>& levels) {
  std::vector<std::int64_t> faces;
  faces.reserve(3 * built.source_face.size());
  std::vector<char> used(input.n_vertices, 0);
  for (const int f : built.source_face)
    for (int k = 0; k < 3; ++k) {
      faces.push_back(input.faces[3 * static_cast<std::size_t>(f) + k]);
      used[faces.back()] = 1;
    }
  std::vector<Influences> target(input.n_vertices);
  for (std::size_t i = 0; i < input.n_vertices; ++i)
    if (used[i]) target[i] = read_influences(input, i, input.poses.n_bones);
  std::vector<std::int64_t> row_of_input_face(input.n_faces, -1);  // input face -> row of `faces`
  for (std::size_t r = 0; r < built.source_face.size(); ++r) row_of_input_face[built.source_face[r]] = static_cast<std::int64_t>(r);
  std::unique_ptr<RefitOriginal> original;
  for (std::size_t l = 0; l < levels.size(); ++l) {
    Level& level = levels[l];
    if (level.collapses == 0 || level.faces.empty()) continue;  // the input itself
    if (!original)
      original = std::make_unique<RefitOriginal>(input.vertices, input.n_vertices, faces, target, input.poses,
                                                 input.vertex_importance, wall_edges, length_scale, pool);
    const std::size_t n = level.source_vertex.size();
    std::vector<Influences> weights(n);
    for (std::size_t i = 0; i < n; ++i)
      for (int k = 0; k < level.width; ++k)
        if (level.weights[i * level.width + k] > 0.0)
          weights[i].push_back({static_cast<int>(level.joints[i * level.width + k]), level.weights[i * level.width + k]});
    RefitConstraints level_constraints = constraints[l];
    level_constraints.original_face.resize(level.source_face.size());
    for (std::size_t f = 0; f < level.source_face.size(); ++f)
      level_constraints.original_face[f] = row_of_input_face[level.source_face[f]];
    level.refit = refit_level(*original, level.faces, level_constraints, params.refit, params.fit, level.vertices,
                              weights, pool);
    if (!level.refit.applied || level.refit.rounds == 0) continue;
    level.width = 0;
    for (const Influences& w : weights) level.width = std::max(level.width, static_cast<int>(w.size()));
    level.joints.assign(n * level.width, 0);
    level.weights.assign(n * level.width, 0.0);
    for (std::size_t i = 0; i < n; ++i)
      for (std::size_t k = 0; k < weights[i].size(); ++k) {
        level.joints[i * level.width + k] = weights[i][k].bone;
        level.weights[i * level.width + k] = weights[i][k].weight;
      }
    if (!level.corner_attributes.empty())
      refit_corner_attributes(constraints[l], level.faces, level.vertices, level.corner_attributes);
  }
}

template <class Host>
std::vector<Level> decimate_levels(Host& host, Mesh& mesh, const BuiltMesh& built, SimplifyContext& context,
                                   std::size_t n_input_vertices, std::vector<std::size_t> face_targets,
                                   const SimplifyParams& params, const ProgressCallback& progress,
                                   SimplifyReport& report, JointReducer* joints,
                                   std::vector<RefitConstraints>* refit, const std::uint8_t* refit_held) {
  auto& decimater = host.decimater;
  ModSkinnedQuadricT<Mesh>::Handle quadric;
  ModCollapseRecordT<Mesh>::Handle record;
  ModPoseFlipT<Mesh>::Handle flip;
  ModSliverGuardT<Mesh>::Handle sliver;
  ModSeamGuardT<Mesh>::Handle seam;
  decimater.add(quadric);
  decimater.module(quadric).set_max_error(params.max_error);
  decimater.add(record);
  if (params.check_flips) {
    decimater.add(flip);
    decimater.module(flip).set_min_cos(params.flip_min_cos);
    decimater.module(flip).set_crushed_area_ratio(params.flip_crushed_ratio);
    decimater.module(flip).set_skip_folded(params.flip_skip_folded);
  }
  if (params.guard_slivers) {
    decimater.add(sliver);
    decimater.module(sliver).set_min_quality(params.min_quality);
    decimater.module(sliver).set_max_valence(params.max_valence);
  }
  if (context.seams.active() || context.seams.tracks_corners()) decimater.add(seam);

  std::sort(face_targets.begin(), face_targets.end(), std::greater<>());
  const std::size_t start_faces = mesh.n_faces();
  const std::size_t lowest = face_targets.empty() ? start_faces : face_targets.back();
  ProgressObserver observer(std::max(1, params.progress_interval),
                            start_faces > lowest ? (start_faces - lowest) / 2 : 0, progress);
  decimater.set_observer(&observer);
  std::size_t collapses = 0;
  auto snapshot = [&](std::size_t target) {
    Level level;
    level.target_faces = target;
    std::vector<std::int64_t> out_index(mesh.n_vertices(), -1);
    std::int64_t n_out = 0;
    for (const auto fh : mesh.faces()) {
      if (mesh.status(fh).deleted()) continue;
      for (const auto vh : mesh.fv_range(fh)) {
        if (out_index[vh.idx()] < 0) out_index[vh.idx()] = n_out++;
      }
    }
    level.vertices.resize(3 * n_out);
    level.source_vertex.resize(n_out);
    std::vector<const Influences*> influences(n_out);
    for (const auto vh : mesh.vertices()) {
      const std::int64_t o = out_index[vh.idx()];
      if (o < 0) continue;
      const Vec3& p = mesh.point(vh);
      std::copy(p.data(), p.data() + 3, &level.vertices[3 * o]);
      level.source_vertex[o] = built.source_vertex[vh.idx()];
      influences[o] = &mesh.property(context.weights, vh);
      level.width = std::max(level.width, static_cast<int>(influences[o]->size()));
    }
    level.joints.assign(static_cast<std::size_t>(n_out) * level.width, 0);
    level.weights.assign(static_cast<std::size_t>(n_out) * level.width, 0.0);
    for (std::int64_t o = 0; o < n_out; ++o) {
      int slot = 0;
      for (const Influence& inf : *influences[o]) {
        level.joints[o * level.width + slot] = inf.bone;
        level.weights[o * level.width + slot] = inf.weight;
        ++slot;
      }
    }
    std::vector<std::int64_t> corner_of_label;
    if (context.seams.tracks_corners()) corner_of_label = context.seams.source_corners(mesh);
    const AttributeQuadrics& attributes = context.attributes;
    std::vector<double> values(attributes.channels());
    for (const auto fh : mesh.faces()) {
      if (mesh.status(fh).deleted()) continue;
      for (const auto vh : mesh.fv_range(fh)) {
        level.faces.push_back(out_index[vh.idx()]);
        if (!corner_of_label.empty()) level.corner_source.push_back(corner_of_label[context.seams.label(fh, vh)]);
        if (attributes.active()) {
          const int wedge = context.seams.label(fh, vh);
          if (wedge >= 0)
            attributes.optimal_values(wedge, mesh.point(vh), values.data());
          else
            std::fill(values.begin(), values.end(), std::nan(""));
          level.corner_attributes.insert(level.corner_attributes.end(), values.begin(), values.end());
        }
      }
      level.source_face.push_back(built.source_face[fh.idx()]);
    }
    level.vertex_map.assign(n_input_vertices, -1);
    auto& rec = decimater.module(record);
    for (std::size_t i = 0; i < n_input_vertices; ++i) {
      const int p = built.primary_vertex[i];
      if (p >= 0) level.vertex_map[i] = out_index[rec.survivor(p)];
    }
    level.max_collapse_error = decimater.module(quadric).max_cost_done();
    level.collapses = collapses;
    if (refit != nullptr)
      refit->push_back(refit_constraints(mesh, context, out_index, n_out, built.source_vertex, refit_held));
    return level;
  };

  std::vector<Level> levels;
  decimater.initialize();
  for (const std::size_t target : face_targets) {
    // The first level's joints went before any collapse (simplify, below); each coarser level's
    // go before its collapses.
    // With the reduced target, the vertices whose weights change carry their planes along.
    if (joints != nullptr && !levels.empty() && !observer.aborted())
      reduce_joints(*joints, levels.size(), context, report, params.joints.retarget);
    if (!observer.aborted()) collapses += host.run_to(target);
    // Stalled above the target under the seam rules: relax them one step at a time.
    SeamState& strict = context.strict_seams();
    while (!observer.aborted() && params.relax_seams && strict.has_seams() && strict.strictness() > 0 &&
           host.faces() > target) {
      (strict.strictness() == 2 ? report.corners_released_at : report.seams_released_at) = host.faces();
      strict.relax();
      collapses += host.run_to(target);
    }
    if (observer.aborted()) break;
    levels.push_back(snapshot(target));
    if (joints != nullptr) levels.back().kept_joints.assign(report.joint_levels.back().kept.begin(),
                                                            report.joint_levels.back().kept.end());
  }
  report.collapses = collapses;
  return levels;
}

}  // namespace

void set_default_threads(int n) {
  if (n < 0) throw InputError("threads must be 0 (every hardware thread) or more");
  g_default_threads.store(n);
}

int default_threads() {
  const int n = g_default_threads.load();
  return n > 0 ? n : std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
}

std::vector<Level> simplify(const SkinnedMeshInput& input, std::vector<std::size_t> face_targets,
                            const SimplifyParams& params, const ProgressCallback& progress,
                            SimplifyReport* report_out) {
  const auto t0 = Clock::now();
  const BonePoses& poses = input.poses;
  if (poses.n_poses < 1 || poses.n_bones < 1 ||
      poses.data.size() != static_cast<std::size_t>(poses.n_poses) * poses.n_bones * 12)
    throw InputError("poses must hold at least one pose of at least one bone");
  if (input.n_vertices == 0 || input.n_faces == 0) throw InputError("the mesh is empty");

  SimplifyReport report;
  BuiltMesh built = build_mesh(input.vertices, input.n_vertices, input.faces, input.n_faces);
  report.build = built.report;
  Mesh& mesh = built.mesh;
  if (mesh.n_faces() == 0) throw InputError("the mesh has no usable (non-degenerate) face");

  SimplifyContext context(mesh, poses, params.fit);
  const int threads = params.threads > 0 ? params.threads : default_threads();
  // Small meshes stay on one thread: their solves take less than starting one.
  context.start_pool(std::max(1, std::min(threads, static_cast<int>(mesh.n_edges() / 1000) + 1)));
  context.seams.init(mesh, built, input.faces, input.corner_groups, params.keep_borders);
  context.seams.set_locked(mesh, built, input.locked);
  if (input.wall_groups != nullptr && input.corner_groups != nullptr) {
    context.priced = true;
    context.seams.set_priced();
    context.walls.init(mesh, built, input.faces, input.wall_groups, params.keep_borders);
  }
  for (const auto vh : mesh.vertices()) report.locked_vertices += context.seams.is_locked(vh);
  std::vector<char> seam_edges;
  for (const auto eh : mesh.edges()) report.border_edges += mesh.is_boundary(eh) && context.seams.is_open_border(eh);
  if (context.seams.active()) {
    seam_edges = context.seams.seam_edges(mesh);
    for (const auto eh : mesh.edges()) report.seam_edges += seam_edges[eh.idx()] && !mesh.is_boundary(eh);
    for (const auto vh : mesh.vertices()) report.seam_corners += context.seams.kind(mesh, vh) == SeamKind::Corner;
  }
  if (context.priced)
    for (const auto eh : mesh.edges()) report.wall_edges += context.walls.is_seam_edge(mesh, eh) && !mesh.is_boundary(eh);
  std::vector<Influences> weights(mesh.n_vertices());
  for (const auto vh : mesh.vertices())
    weights[vh.idx()] = read_influences(input, built.source_vertex[vh.idx()], poses.n_bones);
  context.length_scale = pose_length_scale(poses, weights);
  {
    Vec3 lo = mesh.point(*mesh.vertices_begin()), hi = lo;
    for (const auto vh : mesh.vertices()) {
      lo.minimize(mesh.point(vh));
      hi.maximize(mesh.point(vh));
    }
    context.rest_diagonal = (hi - lo).norm();
  }
  context.state = compute_posed_state(mesh, weights, poses, params.quadrics,
                                      context.seams.tracks_corners() && context.seams.active() ? &seam_edges : nullptr,
                                      context.pool.get());
  if (input.corner_attributes != nullptr && input.n_attributes > 0) {
    if (!context.seams.tracks_corners())
      throw InputError("corner_attributes need corner_groups (the wedges the values belong to)");
    build_attribute_quadrics(input, built, context);
    report.attribute_wedges = context.seams.n_labels();
  }
  auto scale_quadrics_by_importance = [&] {
    for (const auto vh : mesh.vertices()) {
      const double w = input.vertex_importance[built.source_vertex[vh.idx()]];
      if (!(w >= 0.0) || !std::isfinite(w))
        throw InputError("vertex_importance[" + std::to_string(built.source_vertex[vh.idx()]) +
                         "] must be a finite number >= 0");
      context.state.scale_quadric(vh.idx(), w);
    }
  };
  if (input.vertex_importance != nullptr) {
    scale_quadrics_by_importance();
    if (context.attributes.active()) {
      // Every wedge belongs to one mesh vertex: its attribute quadric takes that vertex's factor.
      std::vector<int> vertex_of(context.seams.n_labels(), -1);
      for (const auto fh : mesh.faces())
        for (const auto vh : mesh.fv_range(fh)) vertex_of[context.seams.label(fh, vh)] = vh.idx();
      for (std::size_t l = 0; l < vertex_of.size(); ++l)
        if (vertex_of[l] >= 0)
          context.attributes.scale(static_cast<int>(l),
                                   input.vertex_importance[built.source_vertex[vertex_of[l]]]);
    }
  }
  // Every level obeys the cap, the first one (the input itself) included.
  // The reduced weights should reproduce the vertex's own deformation, so they are fitted to a
  // point quadric per pose, |x_j - x_j(original weights)|^2, rather than to its face planes
  // (which leave sliding along the surface free).
  std::vector<double> point_quadrics(static_cast<std::size_t>(poses.n_poses) * 10);
  for (const auto vh : mesh.vertices()) {
    Influences& w = weights[vh.idx()];
    if (static_cast<int>(w.size()) <= params.fit.max_influences) continue;
    for (int j = 0; j < poses.n_poses; ++j) {
      const Vec3 x = context.state.posed_point(vh.idx(), j);
      double* q = &point_quadrics[10 * j];
      const double qx[10] = {1, 0, 0, -x[0], 1, 0, -x[1], 1, -x[2], x.sqrnorm()};
      std::copy(qx, qx + 10, q);
    }
    w = context.fitter.cap_weights(point_quadrics.data(), mesh.point(vh), w);
    ++report.capped_input_vertices;
  }
  mesh.add_property(context.weights, "skinlod:weights");
  for (const auto vh : mesh.vertices()) {
    mesh.property(context.weights, vh) = std::move(weights[vh.idx()]);
    context.update_posed(vh);
  }
  context.candidates.resize(mesh.n_edges());
  context.changed_at.assign(mesh.n_vertices(), 0);
  std::optional<JointReducer> joints;
  if (params.joints.active()) {
    joints.emplace(params.joints, poses, params.fit.max_influences);
    if (!face_targets.empty()) reduce_joints(*joints, 0, context, report, false);
    if (!face_targets.empty() && params.joints.retarget) {
      // The collapses then keep the surface as the reduced skeleton deforms it (the new weights'),
      // not the original's: with random example poses the removed joints' motion is noise that the
      // remaining bones can only overfit (bench/bone_lod.py). Coarser levels keep the original.
      std::vector<Influences> reduced(mesh.n_vertices());
      for (const auto vh : mesh.vertices()) reduced[vh.idx()] = mesh.property(context.weights, vh);
      context.state = compute_posed_state(mesh, reduced, poses, params.quadrics,
                                          context.seams.tracks_corners() && context.seams.active() ? &seam_edges
                                                                                                    : nullptr,
                                          context.pool.get());
      if (input.vertex_importance != nullptr) scale_quadrics_by_importance();
    }
  }
  OpenMesh::MPropHandleT<SimplifyContext*> context_handle;
  mesh.add_property(context_handle, SimplifyContext::kPropertyName);
  mesh.property(context_handle) = &context;

  // The hosts' first ranking of every edge (first keys, or solves) is set-up too.
  std::vector<Level> levels;
  const bool refit_on = params.refit.enabled && params.refit.max_rounds > 0;
  std::vector<RefitConstraints> refit;  // per level, saved by its snapshot
  // The input's wall curves (the seam rules' edges: open borders, material borders, creases), as input
  // vertex pairs: vertices that slide along one in the refit go back onto them.
  std::vector<std::int64_t> wall_edges;
  if (refit_on)
    for (const auto eh : mesh.edges())
      if (context.strict_seams().is_seam_edge(mesh, eh)) {
        const auto h = mesh.halfedge_handle(eh, 0);
        wall_edges.push_back(built.source_vertex[mesh.from_vertex_handle(h).idx()]);
        wall_edges.push_back(built.source_vertex[mesh.to_vertex_handle(h).idx()]);
      }
  auto t1 = Clock::now();
  auto setup_done = [&] {
    t1 = Clock::now();
    report.seconds_setup = std::chrono::duration<double>(t1 - t0).count();
  };
  if (params.host == DecimaterHost::OpenMesh) {
    OpenMeshHost host(mesh, context);
    setup_done();
    levels = decimate_levels(host, mesh, built, context, input.n_vertices, face_targets, params, progress, report,
                             joints ? &*joints : nullptr, refit_on ? &refit : nullptr, input.refit_held);
  } else {
    EdgeHost host(mesh, context);
    setup_done();
    levels = decimate_levels(host, mesh, built, context, input.n_vertices, face_targets, params, progress, report,
                             joints ? &*joints : nullptr, refit_on ? &refit : nullptr, input.refit_held);
  }
  report.seconds_decimate = seconds_since(t1);
  // The refit, once the run is over (it changes copies: the run's later levels never see it), after
  // the decimation's largest arrays are gone. A cancelled run (fewer levels) is returned as it is.
  if (refit_on && levels.size() == face_targets.size()) {
    const auto t2 = Clock::now();
    context.state = PosedState();
    std::vector<CollapseCandidate>().swap(context.candidates);
    refit_levels(input, built, params, context.length_scale, context.pool.get(), wall_edges, refit, levels);
    report.seconds_refit = seconds_since(t2);
  }
  report.solves = context.solves;
  report.rounds = context.rounds;
  mesh.remove_property(context_handle);
  mesh.remove_property(context.weights);
  if (report_out) *report_out = report;
  return levels;
}

}  // namespace skinlod
