#include "skinlod/joint_reduction.hh"

#include "skinlod/mesh_build.hh"
#include "skinlod/simplify.hh"
#include "skinlod/vertex_fit.hh"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <numeric>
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

double quadratic(const BoneMatrix& H, const BoneVector& a) { return a.dot(H * a); }

// argmin a^T H a + strength x mean(diag H) |a - target|^2 on the simplex, with at most `cap`
// non-zero weights by the collapses' rule (solve, keep the cap largest, solve again on those).
BoneVector capped_solve(const BoneMatrix& H, const BoneVector& target, double strength, int cap) {
  const int n = static_cast<int>(target.size());
  auto solve = [strength](const BoneMatrix& h, const BoneVector& t, BoneVector& a) {
    const double mean_diag = h.trace() / static_cast<double>(h.rows());
    solve_simplex_qp(h, t, mean_diag > 0.0 ? strength * mean_diag : 1.0, a);
  };
  BoneVector a = target;
  if (n < 2) return a;
  solve(H, target, a);
  int nonzero = 0;
  for (int k = 0; k < n; ++k) nonzero += a[k] > 1e-12;
  if (nonzero <= cap) return a;
  int order[kMaxBones];
  std::iota(order, order + n, 0);
  std::partial_sort(order, order + cap, order + n, [&](int x, int y) { return a[x] > a[y]; });
  std::sort(order, order + cap);
  BoneMatrix h(cap, cap);
  BoneVector t(cap), b(cap);
  for (int i = 0; i < cap; ++i) {
    t[i] = target[order[i]];
    for (int j = 0; j < cap; ++j) h(i, j) = H(order[i], order[j]);
  }
  if (t.sum() > 0.0) {
    t /= t.sum();
  } else {
    for (int i = 0; i < cap; ++i) t[i] = a[order[i]];
    t /= t.sum();
  }
  b = t;
  solve(h, t, b);
  a.setZero();
  for (int i = 0; i < cap; ++i) a[order[i]] = b[i];
  return a;
}

}  // namespace

JointReducer::JointReducer(const JointReductionParams& params, const BonePoses& poses, int max_influences)
    : params_(params), poses_(poses), max_influences_(max_influences) {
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
  if (params_.probes.n_poses > 0 && params_.probes.n_bones != B)
    throw InputError("joint probe poses must have one matrix per bone of the poses (" + std::to_string(B) + ")");
  for (const double s : params_.strengths)
    if (!(s > 0.0) || !std::isfinite(s)) throw InputError("joint regularisation strengths must be positive");
  folds_ = std::min(params_.folds, poses.n_poses);
  if (params_.removal != JointRemoval::Solve || folds_ < 2) {
    params_.strengths.clear();  // reparenting only
    folds_ = 1;
  }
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
  if (bones != o.bones || removed != o.removed || baseline.size() != o.baseline.size()) return false;
  for (std::size_t i = 0; i < baseline.size(); ++i)
    if (baseline[i].bone != o.baseline[i].bone || baseline[i].weight != o.baseline[i].weight) return false;
  return true;
}

void JointReducer::support(const Influences& w, const std::vector<char>& allowed, const std::vector<int>& ancestor,
                           const std::vector<int>& extra, Support& out, bool solve) const {
  out.baseline = reparented(w, allowed, ancestor);
  out.bones.clear();
  out.removed.clear();
  for (const Influence& inf : w)
    if (!allowed[inf.bone]) out.removed.push_back(inf.bone);
  if (params_.strengths.empty() || !solve) return;
  // The reparented bones, then the allowed extra ones (up to the solver's size with the removed).
  for (const Influence& inf : out.baseline) out.bones.push_back(inf.bone);
  for (const int b : extra) {
    if (static_cast<int>(out.bones.size() + out.removed.size()) == kMaxBones) break;
    if (allowed[b] && std::find(out.bones.begin(), out.bones.end(), b) == out.bones.end()) out.bones.push_back(b);
  }
  std::sort(out.bones.begin(), out.bones.end());
}

WeightTrial JointReducer::trial(const PosedState& state, int v, const Vec3& p, const Influences& w,
                                const Support& s) {
  const int G = static_cast<int>(params_.strengths.size());
  WeightTrial out;
  out.weights.assign(G + 1, s.baseline);
  out.held_back.assign(G + 1, 0.0);
  out.probe.assign(G + 1, 0.0);
  out.fitted.assign(G + 1, 0.0);
  // The trial's bones: the solve's (or the baseline's), then the removed ones, for the errors of w.
  std::vector<int> bones = s.bones;
  if (bones.empty())
    for (const Influence& inf : s.baseline) bones.push_back(inf.bone);
  const int n = static_cast<int>(bones.size());
  bones.insert(bones.end(), s.removed.begin(), s.removed.end());
  const int u = static_cast<int>(bones.size());
  // Per fold the Hessian of E(a) = sum_j [x_j;1]^T Q_j [x_j;1], x_j = sum_b a_b M_jb p, over the
  // bones: x_j is taken relative to the vertex's posed point c_j (where its quadrics are stored),
  // which keeps the small errors of a fitted vertex clear of the cancellation an absolute frame has.
  fold_h_.resize(folds_);
  for (BoneMatrix& h : fold_h_) h.setZero(u, u);
  const int P = state.n_poses;
  const float* rel = &state.quadrics[static_cast<std::size_t>(v) * P * 10];
  double y[kMaxBones][4];
  for (int j = 0; j < P; ++j, rel += 10) {
    const Vec3 c = state.posed_point(v, j);
    double q[10];
    for (int i = 0; i < 10; ++i) q[i] = rel[i];
    const double k = params_.point_weight * (q[0] + q[4] + q[7]);  // area x |x_j - c_j|^2
    q[0] += k, q[4] += k, q[7] += k;
    double z[kMaxBones][4];
    for (int a = 0; a < u; ++a) {
      const double* m = poses_.matrix(j, bones[a]);
      y[a][0] = m[0] * p[0] + m[1] * p[1] + m[2] * p[2] + m[3] - c[0];
      y[a][1] = m[4] * p[0] + m[5] * p[1] + m[6] * p[2] + m[7] - c[1];
      y[a][2] = m[8] * p[0] + m[9] * p[1] + m[10] * p[2] + m[11] - c[2];
      y[a][3] = 1.0;
      z[a][0] = q[0] * y[a][0] + q[1] * y[a][1] + q[2] * y[a][2] + q[3];
      z[a][1] = q[1] * y[a][0] + q[4] * y[a][1] + q[5] * y[a][2] + q[6];
      z[a][2] = q[2] * y[a][0] + q[5] * y[a][1] + q[7] * y[a][2] + q[8];
      z[a][3] = q[3] * y[a][0] + q[6] * y[a][1] + q[8] * y[a][2] + q[9];
    }
    BoneMatrix& h = fold_h_[j % folds_];
    for (int a = 0; a < u; ++a)
      for (int b = a; b < u; ++b) {
        const double e = y[a][0] * z[b][0] + y[a][1] * z[b][1] + y[a][2] * z[b][2] + y[a][3] * z[b][3];
        h(a, b) += e;
        if (b != a) h(b, a) += e;
      }
  }
  BoneMatrix all = fold_h_[0];
  for (int f = 1; f < folds_; ++f) all += fold_h_[f];
  // The probe poses' displacement Hessian, relative to where the weights before put the vertex,
  // scaled to plane error over as many poses as the examples (JointReductionParams::probes).
  const BonePoses& probes = params_.probes;
  probe_h_.setZero(u, u);
  if (probes.n_poses > 0) {
    double area = 0.0;
    for (int j = 0; j < P; ++j) {
      const float* q = &state.quadrics[(static_cast<std::size_t>(v) * P + j) * 10];
      area += static_cast<double>(q[0]) + q[4] + q[7];
    }
    const double scale = params_.probe_weight * area / probes.n_poses;  // area / P per pose, x P / P'
    for (int j = 0; j < probes.n_poses; ++j) {
      const Vec3 c = skin_point(probes, j, w, p);
      for (int a = 0; a < u; ++a) {
        const double* m = probes.matrix(j, bones[a]);
        y[a][0] = m[0] * p[0] + m[1] * p[1] + m[2] * p[2] + m[3] - c[0];
        y[a][1] = m[4] * p[0] + m[5] * p[1] + m[6] * p[2] + m[7] - c[1];
        y[a][2] = m[8] * p[0] + m[9] * p[1] + m[10] * p[2] + m[11] - c[2];
      }
      for (int a = 0; a < u; ++a)
        for (int b = a; b < u; ++b) {
          const double e = scale * (y[a][0] * y[b][0] + y[a][1] * y[b][1] + y[a][2] * y[b][2]);
          probe_h_(a, b) += e;
          if (b != a) probe_h_(b, a) += e;
        }
    }
  }
  auto vector_of = [&](const Influences& x) {
    BoneVector a = BoneVector::Zero(u);
    for (const Influence& inf : x) a[std::find(bones.begin(), bones.end(), inf.bone) - bones.begin()] = inf.weight;
    return a;
  };
  out.before = quadratic(all, vector_of(w));
  const double baseline = quadratic(all.topLeftCorner(n, n), vector_of(s.baseline).head(n));
  const BoneMatrix h_all = all.topLeftCorner(n, n);
  const BoneMatrix h_probe = probe_h_.topLeftCorner(n, n);
  const BoneVector target = vector_of(s.baseline).head(n);
  // Reparenting fits nothing: every example pose is held back.
  out.fitted[G] = out.held_back[G] = baseline;
  out.probe[G] = quadratic(h_probe, target);
  if (G == 0 || n < 2 || s.bones.empty()) {
    for (int g = 0; g < G; ++g) out.fitted[g] = out.held_back[g] = baseline, out.probe[g] = out.probe[G];
    return out;
  }
  auto influences = [&](const BoneVector& a) {
    Influences x = influences_of(a, bones.data(), n);
    std::sort(x.begin(), x.end(), [](const Influence& l, const Influence& r) { return l.bone < r.bone; });
    return x;
  };
  for (int g = 0; g < G; ++g) {
    const double strength = params_.strengths[g];
    double held = 0.0;
    for (int f = 0; f < folds_; ++f) {
      const BoneMatrix h_fold = fold_h_[f].topLeftCorner(n, n);
      const BoneVector a = capped_solve(h_all - h_fold, target, strength, max_influences_);
      held += quadratic(h_fold, a);
    }
    const BoneVector a = capped_solve(h_all, target, strength, max_influences_);
    const double e = quadratic(h_all, a);
    if (e < baseline) {  // never worse than the baseline on the poses it fits (the cap can be)
      out.weights[g] = influences(a);
      out.fitted[g] = e;
      out.held_back[g] = held;
      out.probe[g] = quadratic(h_probe, a);
    } else {
      out.fitted[g] = out.held_back[g] = baseline;
      out.probe[g] = out.probe[G];
    }
  }
  return out;
}

int JointReducer::best_choice(const std::vector<const WeightTrial*>& trials, int choices, double* cost,
                              double* reparent_cost) {
  std::vector<double> held(choices, 0.0), probe(choices, 0.0);
  double before = 0.0;
  for (const WeightTrial* t : trials) {
    for (int g = 0; g < choices; ++g) held[g] += t->held_back[g], probe[g] += t->probe[g];
    before += t->before;
  }
  // Reparenting (the last) unless a strength does strictly better without losing on either kind of
  // unseen pose; among equals the stronger.
  const int reparent = choices - 1;
  int best = reparent;
  for (int g = choices - 2; g >= 0; --g)
    if (held[g] <= held[reparent] && probe[g] <= probe[reparent] && held[g] + probe[g] < held[best] + probe[best])
      best = g;
  if (cost != nullptr) *cost = held[best] + probe[best] - before;
  if (reparent_cost != nullptr) *reparent_cost = held[reparent] + probe[reparent] - before;
  return best;
}

JointLevelReport JointReducer::reduce(int level, Mesh& mesh, OpenMesh::VPropHandleT<Influences> weights,
                                      const PosedState& state,
                                      const std::function<void(Mesh::VertexHandle)>& on_change) {
  const auto t0 = std::chrono::steady_clock::now();
  JointLevelReport report;
  const int B = static_cast<int>(kept_.size());
  const int G = choices();
  const JointLevelPlan plan = level < static_cast<int>(params_.levels.size()) ? params_.levels[level] : JointLevelPlan();
  std::vector<char> changed(mesh.n_vertices(), 0);

  // Further bones a vertex's solve may use: the neighbours' (params.neighbour_bones) and `also`.
  std::vector<int> extra;
  auto extra_bones = [&](Mesh::VertexHandle v, int also) {
    extra.clear();
    if (also >= 0) extra.push_back(also);
    if (!params_.neighbour_bones) return;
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

  // 1. The bones this level must lose (named by the user), all at once, one strength for all.
  if (!plan.forced.empty()) {
    std::vector<char> allowed = kept_;
    bool any = false;
    for (int b = 0; b < B; ++b)
      if (plan.forced[b] && allowed[b]) allowed[b] = 0, any = true;
    for (int b = 0; b < B; ++b) {  // closed below: no kept bone under a bone named here
      if (!allowed[b]) continue;
      for (int p = params_.parent[b]; p >= 0; p = params_.parent[p])
        if (plan.forced[p] && kept_[p])
          throw InputError("joint " + std::to_string(p) + " is removed but its descendant " + std::to_string(b) +
                           " is kept");
    }
    if (any) {
      const std::vector<int> ancestor = allowed_ancestors(allowed);
      std::vector<std::pair<Mesh::VertexHandle, WeightTrial>> trials;
      Support s;
      for (const auto v : mesh.vertices()) {
        const Influences& w = mesh.property(weights, v);
        if (std::all_of(w.begin(), w.end(), [&](const Influence& i) { return allowed[i.bone]; })) continue;
        extra_bones(v, -1);
        support(w, allowed, ancestor, extra, s);
        trials.emplace_back(v, trial(state, v.idx(), mesh.point(v), w, s));
      }
      std::vector<const WeightTrial*> all;
      for (const auto& t : trials) all.push_back(&t.second);
      double cost = 0.0, reparent_cost = 0.0;
      const int g = best_choice(all, G, &cost, &reparent_cost);
      for (auto& [v, t] : trials) apply(v, std::move(t.weights[g]));
      report.error_increase += cost;
      report.removed.push_back(-1);
      report.removed_cost.push_back(cost);
      report.removed_reparent_cost.push_back(reparent_cost);
      report.removed_strength.push_back(g == G - 1 ? -1 : g);
      kept_ = allowed;
    }
  }

  // 2. The budget: the cheapest removable bone of the kept skeleton by held-back cost, one at a
  // time (JointReductionParams::order_by_reparent). A bone is removable when it is a leaf of the
  // kept skeleton or (chain_links) a link between two kept bones: exactly one kept bone below it
  // has it as nearest kept ancestor.
  int n_kept = static_cast<int>(std::count(kept_.begin(), kept_.end(), 1));
  if (plan.max_joints >= 0 && n_kept > plan.max_joints) {
    std::vector<std::vector<int>> users(B);
    auto rebuild_users = [&] {
      for (auto& u : users) u.clear();
      for (const auto v : mesh.vertices())
        for (const Influence& inf : mesh.property(weights, v)) users[inf.bone].push_back(v.idx());
    };
    rebuild_users();
    // Cached cost of removing each candidate, and the weights it would give its vertices.
    std::vector<char> fresh(B, 0);
    std::vector<double> cost(B, 0.0), reparent_cost(B, 0.0);
    std::vector<int> strength(B, -1);
    std::vector<std::vector<std::pair<int, Influences>>> solution(B);
    std::vector<int> ancestor_of_kept = allowed_ancestors(kept_);
    std::vector<int> kept_below(B, 0), child(B, -1);  // kept bones whose nearest kept ancestor it is
    // Each (candidate, vertex) trial with the support it was made on: a re-measured candidate
    // makes again only the trials whose weights or support changed since (the same inputs give the
    // same trial, so the levels are those of making them all again).
    struct Measured {
      std::uint32_t version = 0;
      Support support;
      WeightTrial trial;
      bool valid = false;
    };
    std::unordered_map<std::int64_t, Measured> measured;
    Support scratch;
    std::vector<const WeightTrial*> trials;
    const bool links = params_.chain_links && params_.probes.n_poses > 0;
    // Ordered by reparenting's cost, the candidates need only that; the re-solve's trials are made
    // for the one removed (a fraction of the solves: MakeHuman 163 -> 40 joints, 2.0 -> 0.8 s).
    const bool lazy = params_.order_by_reparent && G > 1;
    // The bones a removal of b changes: everything but b allowed, b's weight to `ancestor`.
    auto removal_of = [&](int b, std::vector<char>& allowed, std::vector<int>& ancestor) {
      allowed = kept_;
      allowed[b] = 0;
      ancestor = ancestor_of_kept;
      for (int c = 0; c < B; ++c)
        if (ancestor[c] == b) ancestor[c] = ancestor_of_kept[b];
      ancestor[b] = ancestor_of_kept[b];
      return kept_below[b] == 1 ? child[b] : -1;  // a link's child, offered to the solve
    };
    std::vector<char> allowed;
    std::vector<int> ancestor;
    while (n_kept > plan.max_joints) {
      std::fill(kept_below.begin(), kept_below.end(), 0);
      for (int c = 0; c < B; ++c)
        if (kept_[c] && ancestor_of_kept[c] >= 0) ++kept_below[ancestor_of_kept[c]], child[ancestor_of_kept[c]] = c;
      int best = -1;
      for (int b = 0; b < B; ++b) {
        if (!kept_[b] || !params_.removable[b]) continue;
        const int parent = ancestor_of_kept[b];
        if (kept_below[b] > 1 || (kept_below[b] == 1 && (!links || parent < 0))) continue;
        // A weighted bone needs a kept ancestor to hand its weight to (a lone root stays).
        if (!users[b].empty() && parent < 0) continue;
        if (!fresh[b]) {
          const int link_child = removal_of(b, allowed, ancestor);
          solution[b].clear();
          trials.clear();
          for (const int vi : users[b]) {
            const Mesh::VertexHandle v(vi);
            const Influences& w = mesh.property(weights, v);
            extra_bones(v, link_child);
            support(w, allowed, ancestor, extra, scratch, !lazy);
            Measured& m = measured[static_cast<std::int64_t>(b) * mesh.n_vertices() + vi];
            if (!m.valid || m.version != version[vi] || !(m.support == scratch)) {
              m.trial = trial(state, vi, mesh.point(v), w, scratch);
              m.support = scratch;
              m.version = version[vi];
              m.valid = true;
            }
            trials.push_back(&m.trial);
          }
          const int g = best_choice(trials, G, &cost[b], &reparent_cost[b]);
          strength[b] = g == G - 1 ? -1 : g;
          for (std::size_t i = 0; i < users[b].size(); ++i) solution[b].emplace_back(users[b][i], trials[i]->weights[g]);
          fresh[b] = 1;
        }
        // Cheapest first; ties (unused bones cost 0) by the higher bone index, deterministically.
        const std::vector<double>& key = params_.order_by_reparent ? reparent_cost : cost;
        if (best < 0 || key[b] < key[best] || (key[b] == key[best] && b > best)) best = b;
      }
      if (best < 0) {
        report.budget_reached = false;
        break;
      }
      if (lazy) {  // the removal's weights: the cross-validated re-solve on its vertices
        const int link_child = removal_of(best, allowed, ancestor);
        std::vector<WeightTrial> made;
        made.reserve(users[best].size());
        for (const int vi : users[best]) {
          const Mesh::VertexHandle v(vi);
          const Influences& w = mesh.property(weights, v);
          extra_bones(v, link_child);
          support(w, allowed, ancestor, extra, scratch);
          made.push_back(trial(state, vi, mesh.point(v), w, scratch));
        }
        trials.clear();
        for (const WeightTrial& t : made) trials.push_back(&t);
        const int g = best_choice(trials, G, &cost[best], &reparent_cost[best]);
        strength[best] = g == G - 1 ? -1 : g;
        solution[best].clear();
        for (std::size_t i = 0; i < users[best].size(); ++i) solution[best].emplace_back(users[best][i], made[i].weights[g]);
      }
      // Candidates that use a changed vertex are re-measured. (Their neighbours' costs also read its
      // bones as extra support when neighbour_bones is on, which changed by one bone at most: left
      // stale, as re-measuring them made the removal on MakeHuman several times slower.)
      for (auto& [vi, w] : solution[best]) {
        const Mesh::VertexHandle v(vi);
        for (const Influence& inf : mesh.property(weights, v)) fresh[inf.bone] = 0;
        for (const Influence& inf : w) fresh[inf.bone] = 0;
        apply(v, std::move(w));
      }
      report.error_increase += cost[best];
      report.removed.push_back(best);
      report.removed_cost.push_back(cost[best]);
      report.removed_reparent_cost.push_back(reparent_cost[best]);
      report.removed_strength.push_back(strength[best]);
      solution[best].clear();
      kept_[best] = 0;
      // A cached solution may have spread its bone's weight onto `best` (a neighbour's bone or a
      // link's child, offered while `best` was kept): applied later it would bring the removed bone
      // back. Those candidates are re-measured; the rest of the cache never names `best`.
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
      for (int c = 0; c < B; ++c)
        if (ancestor_of_kept[c] == best) {
          ancestor_of_kept[c] = parent;
          fresh[c] = 0;  // its weight now goes elsewhere
        }
      if (parent >= 0) fresh[parent] = 0;  // it may have just become a leaf, or a link to a new child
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
                                const JointReductionParams& params, int max_influences,
                                const PoseQuadricParams& quadrics) {
  const BonePoses& poses = input.poses;
  const int B = poses.n_bones;
  if (static_cast<int>(allowed.size()) != B) throw InputError("allowed: one flag per bone of the poses");
  ResolvedWeights out;
  out.weights.resize(input.n_vertices);
  out.cost.assign(input.n_vertices, 0.0);
  out.fitted_cost.assign(input.n_vertices, 0.0);
  for (std::size_t i = 0; i < input.n_vertices; ++i) out.weights[i] = read_influences(input, i, B);
  BuiltMesh built = build_mesh(input.vertices, input.n_vertices, input.faces, input.n_faces);
  Mesh& mesh = built.mesh;
  std::vector<Influences> weights(mesh.n_vertices());
  for (const auto v : mesh.vertices()) weights[v.idx()] = out.weights[built.source_vertex[v.idx()]];
  const PosedState state = compute_posed_state(mesh, weights, poses, quadrics);
  JointReductionParams only = params;
  only.levels.clear();
  JointReducer reducer(only, poses, max_influences);
  const std::vector<int> ancestor = reducer.allowed_ancestors(allowed);
  // A removed bone with exactly one allowed bone below it whose nearest allowed ancestor is the
  // removed bone's (a link between two allowed bones): its vertices may use that child too.
  std::vector<int> link_child(B, -1), below(B, 0);
  for (int c = 0; c < B; ++c) {
    if (!allowed[c]) continue;
    for (int p = params.parent[c]; p >= 0 && !allowed[p]; p = params.parent[p]) ++below[p], link_child[p] = c;
  }
  std::vector<int> extra;
  std::vector<std::pair<int, WeightTrial>> trials;
  JointReducer::Support s;
  for (const auto v : mesh.vertices()) {
    const int src = built.source_vertex[v.idx()];
    if (built.primary_vertex[src] != v.idx()) continue;  // a split copy: its first copy answers
    const Influences& w = weights[v.idx()];
    if (std::all_of(w.begin(), w.end(), [&](const Influence& i) { return allowed[i.bone]; })) continue;
    extra.clear();
    for (const Influence& inf : w)
      if (!allowed[inf.bone] && below[inf.bone] == 1) extra.push_back(link_child[inf.bone]);
    if (params.neighbour_bones)
      for (const auto u : mesh.vv_range(v))
        for (const Influence& inf : weights[u.idx()])
          if (std::find(extra.begin(), extra.end(), inf.bone) == extra.end()) extra.push_back(inf.bone);
    reducer.support(w, allowed, ancestor, extra, s);
    trials.emplace_back(src, reducer.trial(state, v.idx(), mesh.point(v), w, s));
  }
  std::vector<const WeightTrial*> all;
  for (const auto& t : trials) all.push_back(&t.second);
  const int G = reducer.choices();
  const int g = JointReducer::best_choice(all, G, nullptr);
  out.strength = g == G - 1 ? -1 : g;
  for (auto& [src, t] : trials) {
    out.weights[src] = std::move(t.weights[g]);
    out.cost[src] = t.held_back[g] + t.probe[g] - t.before;
    out.fitted_cost[src] = t.fitted[g] - t.before;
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
