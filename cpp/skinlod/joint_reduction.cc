#include "skinlod/joint_reduction.hh"

#include "skinlod/mesh_build.hh"
#include "skinlod/simplify.hh"

#include <algorithm>
#include <chrono>
#include <limits>
#include <string>
#include <unordered_map>
#include <utility>

namespace skinlod {

namespace {

// The engines' rule: each removed bone's weight to its nearest allowed ancestor (sorted by bone).
Influences reparented(const Influences& w, const std::vector<char>& allowed, const std::vector<int>& ancestor) {
  Influences out;
  for (const Influence& inf : w) {
    const int to = allowed[inf.bone] ? inf.bone : ancestor[inf.bone];
    if (to < 0)
      throw InputError("bone " + std::to_string(inf.bone) + " carries weight but has no kept ancestor to take it");
    auto it = std::find_if(out.begin(), out.end(), [&](const Influence& x) { return x.bone == to; });
    if (it != out.end())
      it->weight += inf.weight;
    else
      out.push_back({to, inf.weight});
  }
  std::sort(out.begin(), out.end(), [](const Influence& a, const Influence& b) { return a.bone < b.bone; });
  return out;
}

}  // namespace

JointReducer::JointReducer(const JointReductionParams& params, const BonePoses& poses, const FitParams& fit)
    : params_(params), poses_(poses), fitter_(poses, fit), max_influences_(fit.max_influences) {
  const int B = poses.n_bones;
  if (static_cast<int>(params_.parent.size()) != B)
    throw InputError("joint_parents must have one entry per bone of the poses (" + std::to_string(B) + ")");
  for (int b = 0; b < B; ++b) {
    const int p = params_.parent[b];
    if (p < -1 || p >= B || p == b)
      throw InputError("joint_parents[" + std::to_string(b) + "] = " + std::to_string(p) + " is not a bone or -1");
  }
  for (int b = 0; b < B; ++b) {  // no cycles: every chain reaches a root within B steps
    int p = b, steps = 0;
    while (p >= 0 && steps <= B) p = params_.parent[p], ++steps;
    if (p >= 0) throw InputError("joint_parents has a cycle through bone " + std::to_string(b));
  }
  if (params_.removable.empty()) params_.removable.assign(B, 1);
  if (static_cast<int>(params_.removable.size()) != B) throw InputError("removable joints: one flag per bone");
  for (const JointLevelPlan& plan : params_.levels)
    if (!plan.forced.empty() && static_cast<int>(plan.forced.size()) != B)
      throw InputError("joints to remove: one flag per bone");
  kept_.assign(B, 1);
}

std::vector<int> JointReducer::allowed_ancestors(const std::vector<char>& allowed) const {
  const int B = static_cast<int>(allowed.size());
  std::vector<int> out(B, -1);
  for (int b = 0; b < B; ++b) {
    int p = params_.parent[b];
    while (p >= 0 && !allowed[p]) p = params_.parent[p];
    out[b] = p;
  }
  return out;
}

bool JointReducer::Support::operator==(const Support& o) const {
  if (bones != o.bones || baseline.size() != o.baseline.size()) return false;
  for (std::size_t i = 0; i < baseline.size(); ++i)
    if (baseline[i].bone != o.baseline[i].bone || baseline[i].weight != o.baseline[i].weight) return false;
  return true;
}

void JointReducer::support(const Influences& w, const std::vector<char>& allowed, const std::vector<int>& ancestor,
                           const std::vector<int>& extra, Support& out) const {
  // The baseline, also the solve's start and regularisation target.
  out.baseline = reparented(w, allowed, ancestor);
  out.bones.clear();
  if (params_.removal != JointRemoval::Solve) return;
  // Support: the reparented bones, then the neighbours' allowed bones (up to the solver's size).
  for (const Influence& inf : out.baseline) out.bones.push_back(inf.bone);
  for (const int b : extra) {
    if (static_cast<int>(out.bones.size()) == kMaxBones) break;
    if (allowed[b] && std::find(out.bones.begin(), out.bones.end(), b) == out.bones.end()) out.bones.push_back(b);
  }
  std::sort(out.bones.begin(), out.bones.end());
}

Influences JointReducer::without(const double* Q, const Vec3& p, const Influences& w,
                                 const std::vector<char>& allowed, const std::vector<int>& ancestor,
                                 const std::vector<int>& extra, double* cost) {
  Support s;
  support(w, allowed, ancestor, extra, s);
  return solve_on(Q, p, w, s, cost);
}

Influences JointReducer::solve_on(const double* Q, const Vec3& p, const Influences& w, const Support& s,
                                  double* cost) {
  const Influences& baseline = s.baseline;
  // Plane quadrics plus the point term at the vertex's current posed positions.
  const int P = poses_.n_poses;
  q_total_.assign(Q, Q + 10 * P);
  if (params_.point_weight > 0.0) {
    for (int j = 0; j < P; ++j) {
      double* q = &q_total_[10 * j];
      const double area = Q[10 * j] + Q[10 * j + 4] + Q[10 * j + 7];  // trace of sum(area n n^T)
      const double k = params_.point_weight * area;
      const Vec3 x = skin_point(poses_, j, w, p);
      const double point[10] = {1, 0, 0, -x[0], 1, 0, -x[1], 1, -x[2], x.sqrnorm()};
      for (int i = 0; i < 10; ++i) q[i] += k * point[i];
    }
  }
  const double before = fitter_.error(q_total_.data(), p, w);
  Influences out = baseline;
  double after = fitter_.error(q_total_.data(), p, baseline);
  if (params_.removal == JointRemoval::Solve) {
    const int count = static_cast<int>(s.bones.size());
    double target[kMaxBones];
    for (int k = 0; k < count; ++k) {
      target[k] = 0.0;
      for (const Influence& inf : baseline)
        if (inf.bone == s.bones[k]) target[k] = inf.weight;
    }
    Influences solved = fitter_.solve_weights(q_total_.data(), p, s.bones.data(), target, count);
    const double e = fitter_.error(q_total_.data(), p, solved);
    // Never worse than the baseline it starts from (the cap can cost more than it).
    if (e < after) {
      out = std::move(solved);
      after = e;
    }
  }
  if (cost != nullptr) *cost = after - before;
  return out;
}

JointLevelReport JointReducer::reduce(int level, Mesh& mesh, OpenMesh::VPropHandleT<Influences> weights,
                                      const PosedState& state,
                                      const std::function<void(Mesh::VertexHandle)>& on_change) {
  const auto t0 = std::chrono::steady_clock::now();
  JointLevelReport report;
  const int B = static_cast<int>(kept_.size());
  const JointLevelPlan plan = level < static_cast<int>(params_.levels.size()) ? params_.levels[level] : JointLevelPlan();
  std::vector<char> changed(mesh.n_vertices(), 0);
  std::vector<double> quadric(10 * static_cast<std::size_t>(state.n_poses));
  auto quadric_of = [&](int v) {  // the absolute quadrics of v (P x 10)
    state.absolute_quadric(v, quadric.data());
    return quadric.data();
  };

  // Bones of a vertex's neighbours: more bones the solve may spread the removed weight over.
  std::vector<int> extra;
  auto neighbour_bones = [&](Mesh::VertexHandle v) {
    extra.clear();
    for (const auto u : mesh.vv_range(v))
      for (const Influence& inf : mesh.property(weights, u))
        if (std::find(extra.begin(), extra.end(), inf.bone) == extra.end()) extra.push_back(inf.bone);
  };
  std::vector<std::uint32_t> version(mesh.n_vertices(), 0);  // of each vertex's weights
  auto apply = [&](Mesh::VertexHandle v, Influences w) {
    mesh.property(weights, v) = std::move(w);
    changed[v.idx()] = 1;
    ++version[v.idx()];
    if (on_change) on_change(v);
  };

  // 1. The bones this level must lose (named by the user), all at once.
  if (!plan.forced.empty()) {
    std::vector<char> allowed = kept_;
    bool any = false;
    for (int b = 0; b < B; ++b)
      if (plan.forced[b] && allowed[b]) allowed[b] = 0, any = true;
    for (int b = 0; b < B; ++b)
      if (allowed[b] && params_.parent[b] >= 0 && !allowed[params_.parent[b]])
        throw InputError("joint " + std::to_string(params_.parent[b]) + " is removed but its child " +
                         std::to_string(b) + " is kept");
    if (any) {
      const std::vector<int> ancestor = allowed_ancestors(allowed);
      for (const auto v : mesh.vertices()) {
        const Influences& w = mesh.property(weights, v);
        if (std::all_of(w.begin(), w.end(), [&](const Influence& i) { return allowed[i.bone]; })) continue;
        neighbour_bones(v);
        double cost = 0.0;
        Influences nw = without(quadric_of(v.idx()), mesh.point(v), w, allowed, ancestor, extra, &cost);
        report.error_increase += cost;
        apply(v, std::move(nw));
      }
      kept_ = allowed;
    }
  }

  // 2. The budget: the cheapest removable leaf of the kept skeleton, one at a time.
  int n_kept = static_cast<int>(std::count(kept_.begin(), kept_.end(), 1));
  if (plan.max_joints >= 0 && n_kept > plan.max_joints) {
    std::vector<int> kept_children(B, 0);
    for (int b = 0; b < B; ++b)
      if (kept_[b] && params_.parent[b] >= 0 && kept_[params_.parent[b]]) ++kept_children[params_.parent[b]];
    std::vector<std::vector<int>> users(B);
    auto rebuild_users = [&] {
      for (auto& u : users) u.clear();
      for (const auto v : mesh.vertices())
        for (const Influence& inf : mesh.property(weights, v)) users[inf.bone].push_back(v.idx());
    };
    rebuild_users();
    // Cached cost of removing each candidate, and the weights it would give its vertices.
    std::vector<char> fresh(B, 0);
    std::vector<double> cost(B, 0.0);
    std::vector<std::vector<std::pair<int, Influences>>> solution(B);
    std::vector<int> ancestor_of_kept = allowed_ancestors(kept_);
    // Each (candidate, vertex) measure with the support it was solved on: a re-measured candidate
    // solves again only the vertices whose weights or support changed since (the same inputs give
    // the same weights and cost, so the levels are those of solving them all again).
    struct Measured {
      std::uint32_t version = 0;
      Support support;
      Influences weights;
      double cost = 0.0;
      bool valid = false;
    };
    std::unordered_map<std::int64_t, Measured> measured;
    Support scratch;
    while (n_kept > plan.max_joints) {
      int best = -1;
      for (int b = 0; b < B; ++b) {
        if (!kept_[b] || !params_.removable[b] || kept_children[b] > 0) continue;
        // A weighted bone needs a kept ancestor to hand its weight to (a lone root stays).
        const int parent = ancestor_of_kept[b];
        if (!users[b].empty() && parent < 0) continue;
        if (!fresh[b]) {
          std::vector<char> allowed = kept_;
          allowed[b] = 0;
          std::vector<int> ancestor = ancestor_of_kept;
          for (int c = 0; c < B; ++c)
            if (ancestor[c] == b) ancestor[c] = parent;
          ancestor[b] = parent;
          cost[b] = 0.0;
          solution[b].clear();
          for (const int vi : users[b]) {
            const Mesh::VertexHandle v(vi);
            const Influences& w = mesh.property(weights, v);
            neighbour_bones(v);
            support(w, allowed, ancestor, extra, scratch);
            Measured& m = measured[static_cast<std::int64_t>(b) * mesh.n_vertices() + vi];
            if (!m.valid || m.version != version[vi] || !(m.support == scratch)) {
              m.weights = solve_on(quadric_of(vi), mesh.point(v), w, scratch, &m.cost);
              m.support = scratch;
              m.version = version[vi];
              m.valid = true;
            }
            solution[b].emplace_back(vi, m.weights);
            cost[b] += m.cost;
          }
          fresh[b] = 1;
        }
        // Cheapest first; ties (unused bones cost 0) by the higher bone index, deterministically.
        if (best < 0 || cost[b] < cost[best] || (cost[b] == cost[best] && b > best)) best = b;
      }
      if (best < 0) {
        report.budget_reached = false;
        break;
      }
      // Candidates that use a changed vertex are re-measured. (Their neighbours' costs also read its
      // bones as extra support, which changed by one bone at most: left stale, as re-measuring them
      // made the removal on MakeHuman several times slower.)
      for (auto& [vi, w] : solution[best]) {
        const Mesh::VertexHandle v(vi);
        for (const Influence& inf : mesh.property(weights, v)) fresh[inf.bone] = 0;
        for (const Influence& inf : w) fresh[inf.bone] = 0;
        apply(v, std::move(w));
      }
      report.error_increase += cost[best];
      solution[best].clear();
      kept_[best] = 0;
      // A cached solution may have spread its bone's weight onto `best` (a neighbour's bone, offered
      // as extra support while `best` was kept): applied later it would bring the removed bone back.
      // Those candidates are re-measured; the rest of the cache never names `best`, so stays valid.
      for (int b = 0; b < B; ++b) {
        if (!fresh[b]) continue;
        for (const auto& [vi, w] : solution[b])
          if (std::any_of(w.begin(), w.end(), [&](const Influence& i) { return i.bone == best; })) {
            fresh[b] = 0;
            break;
          }
      }
      --n_kept;
      const int parent = ancestor_of_kept[best];
      if (params_.parent[best] >= 0 && kept_[params_.parent[best]]) --kept_children[params_.parent[best]];
      for (int c = 0; c < B; ++c)
        if (ancestor_of_kept[c] == best) ancestor_of_kept[c] = parent;
      if (parent >= 0) fresh[parent] = 0;  // it may have just become a leaf
      rebuild_users();
    }
  }

  for (int b = 0; b < B; ++b)
    if (kept_[b]) report.kept.push_back(b);
  report.changed_vertices = static_cast<std::size_t>(std::count(changed.begin(), changed.end(), 1));
  report.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return report;
}

ResolvedWeights resolve_weights(const SkinnedMeshInput& input, const std::vector<char>& allowed,
                                const JointReductionParams& params, const FitParams& fit,
                                const PoseQuadricParams& quadrics) {
  const BonePoses& poses = input.poses;
  if (static_cast<int>(allowed.size()) != poses.n_bones) throw InputError("allowed: one flag per bone of the poses");
  ResolvedWeights out;
  out.weights.resize(input.n_vertices);
  out.cost.assign(input.n_vertices, 0.0);
  for (std::size_t i = 0; i < input.n_vertices; ++i) out.weights[i] = read_influences(input, i, poses.n_bones);
  BuiltMesh built = build_mesh(input.vertices, input.n_vertices, input.faces, input.n_faces);
  Mesh& mesh = built.mesh;
  std::vector<Influences> weights(mesh.n_vertices());
  for (const auto v : mesh.vertices()) weights[v.idx()] = out.weights[built.source_vertex[v.idx()]];
  const PosedState state = compute_posed_state(mesh, weights, poses, quadrics);
  std::vector<double> quadric(10 * static_cast<std::size_t>(state.n_poses));
  JointReductionParams only = params;
  only.levels.clear();
  JointReducer reducer(only, poses, fit);
  const std::vector<int> ancestor = reducer.allowed_ancestors(allowed);
  std::vector<int> extra;
  for (const auto v : mesh.vertices()) {
    const int src = built.source_vertex[v.idx()];
    if (built.primary_vertex[src] != v.idx()) continue;  // a split copy: its first copy answers
    const Influences& w = weights[v.idx()];
    if (std::all_of(w.begin(), w.end(), [&](const Influence& i) { return allowed[i.bone]; })) continue;
    extra.clear();
    for (const auto u : mesh.vv_range(v))
      for (const Influence& inf : weights[u.idx()])
        if (std::find(extra.begin(), extra.end(), inf.bone) == extra.end()) extra.push_back(inf.bone);
    state.absolute_quadric(v.idx(), quadric.data());
    out.weights[src] = reducer.without(quadric.data(), mesh.point(v), w, allowed, ancestor, extra, &out.cost[src]);
  }
  // Vertices of no face have no quadric: the baseline rule.
  for (std::size_t i = 0; i < input.n_vertices; ++i) {
    if (built.primary_vertex[i] >= 0) continue;
    Influences& w = out.weights[i];
    w = reparented(w, allowed, ancestor);
  }
  return out;
}

}  // namespace skinlod
