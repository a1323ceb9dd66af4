// State shared by the decimater modules of one simplification: the example poses, the per-pose
// quadrics and posed positions, the skin weights (a mesh property), the attribute quadrics of the
// wedges (per corner label) and the per-edge cache of solved collapses. The modules find it through the mesh property "skinlod:context".
#pragma once

#include "skinlod/attribute_quadrics.hh"
#include "skinlod/pose_quadrics.hh"
#include "skinlod/seams.hh"
#include "skinlod/types.hh"
#include "skinlod/vertex_fit.hh"
#include "skinlod/worker_pool.hh"

#include <cstdint>
#include <limits>
#include <memory>
#include <string>
#include <vector>

namespace skinlod {

struct CollapseCandidate {
  VertexFit fit;
  std::uint32_t solved_at = 0;  // context step when solved; 0 = never
  int a = -1, b = -1;           // the endpoints it was solved for
  SeamRule rule;                // the seam rule it was solved under (placement; illegal: not solved)
};

struct SimplifyContext {
  static constexpr const char* kPropertyName = "skinlod:context";

  SimplifyContext(Mesh& mesh, const BonePoses& poses, const FitParams& fit)
      : mesh(mesh), poses(poses), fit_params(fit), fitter(poses, fit) {}

  Mesh& mesh;
  const BonePoses& poses;
  FitParams fit_params;
  PosedState state;
  double length_scale = 1.0;   // pose_length_scale of the input: rest lengths x this = posed lengths
  double rest_diagonal = 0.0;  // bounding-box diagonal of the input's rest positions
  OpenMesh::VPropHandleT<Influences> weights;  // current skin weights of every vertex
  VertexFitter fitter;
  std::vector<CollapseCandidate> candidates;   // per edge index
  // Per vertex: the step at which its position, weights or quadrics last changed. A cached
  // candidate is valid while neither endpoint changed after it was solved. A change takes a new
  // step (++step) before anything is solved again, so a candidate solved at the step of the change
  // already saw it (changed_at == solved_at is valid: re-solving it, as a strict < did, only
  // repeated the same solve in every legality module).
  std::vector<std::uint32_t> changed_at;
  std::uint32_t step = 1;
  std::size_t solves = 0;
  std::size_t rounds = 0;  // alternations of position and weight steps, over all solves
  std::vector<double> merged_quadric;  // scratch, P x 10
  SeamState seams;                     // corner labels and seam rules (inactive without seams)
  // With priced seams (SkinnedMeshInput::wall_groups): `seams` is priced (seams.hh set_priced) and
  // `walls` holds the seams that stay strict; else `walls` is unused and `seams` is strict.
  SeamState walls;
  bool priced = false;
  AttributeQuadrics attributes;        // per corner label (wedge); inactive without corner attributes

  // The solved collapse of edge e, from the cache when its endpoints are unchanged.
  const CollapseCandidate& candidate(Mesh::EdgeHandle e) {
    CollapseCandidate& c = candidates[e.idx()];
    const auto h = mesh.halfedge_handle(e, 0);
    // The seam rule depends on the neighbourhood, so it is checked on every use.
    const SeamRule rule = rule_of(h);
    if (is_current(e) && c.rule == rule) return c;
    solve(c, h, rule, fitter, merged_quadric, step);
    ++solves;
    rounds += c.fit.rounds;
    return c;
  }

  // Whether edge e's cached candidate was solved for its endpoints as they are (candidate() would
  // not solve it unless its seam rule changed, which is rare and costs more to check).
  bool is_current(Mesh::EdgeHandle e) const {
    const CollapseCandidate& c = candidates[e.idx()];
    const auto h = mesh.halfedge_handle(e, 0);
    const int a = mesh.from_vertex_handle(h).idx();
    const int b = mesh.to_vertex_handle(h).idx();
    const bool same = (c.a == a && c.b == b) || (c.a == b && c.b == a);
    return c.solved_at != 0 && same && changed_at[a] <= c.solved_at && changed_at[b] <= c.solved_at;
  }

  // Solving the candidates of `edges` (distinct) on the pool's threads: begin hands them to the
  // worker threads and returns; end joins in and waits. stop drops the edges no thread has begun
  // (they stay unsolved) and returns how many of `edges`, from the first, are solved or under way.
  // In between the caller may read the mesh and solve other edges (candidate()), but must not
  // change the mesh or use these edges' candidates; after stop it may also change what none of the
  // solves under way reads (EdgeDecimaterT's collapse far from them): their candidates carry the
  // step at begin, still true of their endpoints. A candidate is a function of its edge's state
  // alone, so solving it before candidate() asks gives the same numbers.
  void begin_solve_ahead(std::vector<int> edges);
  int stop_solve_ahead();
  void end_solve_ahead();
  std::uint32_t ahead_step = 0;  // `step` at begin_solve_ahead: the stamp of those solves
  std::vector<int> solving_ahead;  // the edges between begin and end

  // Threads for the solves (first_keys, prefill_candidates, begin_solve_ahead) and
  // compute_posed_state: the pool, and per worker thread its own fitter and scratch (thread 0, the
  // caller, uses `fitter` and `merged_quadric`).
  void start_pool(int threads);
  int pool_size() const { return pool ? pool->size() : 1; }
  void solve_on(int thread, int e, std::uint32_t stamp);  // edge e's candidate on thread `thread`'s fitter
  VertexFitter& fitter_on(int thread) { return thread == 0 ? fitter : worker_fitters[thread - 1]; }
  std::vector<double>& scratch_on(int thread) { return thread == 0 ? merged_quadric : worker_scratch[thread - 1]; }
  std::unique_ptr<WorkerPool> pool;
  std::vector<VertexFitter> worker_fitters;
  std::vector<std::vector<double>> worker_scratch;

  // The seam rule of the edge of halfedge h: the seams' (locks included), and the walls' when priced.
  SeamRule rule_of(Mesh::HalfedgeHandle h) const {
    const SeamRule r = seams.active() ? seams.rule(mesh, h) : SeamRule();
    if (!priced || !walls.active()) return r;
    return SeamState::combine(r, walls.rule(mesh, h));
  }
  // The state the decimater relaxes when the rules stall: the walls when priced, else the seams.
  SeamState& strict_seams() { return priced ? walls : seams; }

  // Solves every edge's candidate before decimation starts, on the pool's threads (for OpenMesh's
  // DecimaterT host, which ranks every edge itself; skinlod's own takes first_keys()).
  void prefill_candidates();

  // An illegal rule is not solved: the candidate costs infinity (and the seam guard refuses it).
  // h: a halfedge of the edge, from a to b.
  // stamp: the step the solve is of (`step`, as the calling thread last saw it).
  // Reads only the state of a and b (positions, weights, per-pose quadrics) and of the faces around
  // them (seam labels and rules, wedge attribute quadrics): solves ahead rely on it to run during
  // a collapse away from both (EdgeDecimaterT::RankAhead). The stamp is written last, so that a
  // solve that throws leaves the candidate outdated.
  void solve(CollapseCandidate& c, Mesh::HalfedgeHandle h, const SeamRule& rule, VertexFitter& with,
             std::vector<double>& scratch, std::uint32_t stamp) const {
    const int a = mesh.from_vertex_handle(h).idx();
    const int b = mesh.to_vertex_handle(h).idx();
    c.solved_at = 0;
    c.a = a;
    c.b = b;
    c.rule = rule;
    const auto va = Mesh::VertexHandle(a), vb = Mesh::VertexHandle(b);
    if (!rule.legal) {
      c.fit = VertexFit();
      c.fit.position = 0.5 * (mesh.point(va) + mesh.point(vb));
      c.fit.weights = mesh.property(weights, va);
      c.fit.error = std::numeric_limits<double>::infinity();
      c.solved_at = stamp;
      return;
    }
    const double* attribute = merged_quadrics(h, scratch);
    c.fit = with.fit(scratch.data(), mesh.point(va), mesh.property(weights, va), mesh.point(vb),
                     mesh.property(weights, vb), fixed_end(rule, a), attribute);
    if (c.fit.error < rounding_floor(scratch.data(), mesh.point(va), mesh.point(vb))) c.fit.error = 0.0;
    c.solved_at = stamp;
  }

  // Errors below this are rounding, not geometry: those of a collapse in a flat region, which is 0
  // in exact arithmetic, but whose float quadrics leave a residue of about 1e-7 of (area x squared
  // edge length). Left as they are, that residue ordered the collapses of flat regions, so the same
  // file in other units (other rounding) took other collapses. kRoundingFloor x the merged
  // quadrics' area (their trace, over the poses) x the posed squared edge length: deviations under
  // a thousandth of the edge count as 0, and ties go to the edge index.
  static constexpr double kRoundingFloor = 1e-6;
  double rounding_floor(const double* Q, const Vec3& pa, const Vec3& pb) const {
    double area = 0.0;
    for (int j = 0; j < poses.n_poses; ++j) area += Q[10 * j] + Q[10 * j + 4] + Q[10 * j + 7];
    return kRoundingFloor * area * (pb - pa).sqrnorm() * length_scale * length_scale;
  }

  // The first key of each edge in the decimater's heap (EdgeDecimaterT::set_first_keys), on the
  // pool's threads: VertexFitter::first_guess, negative where the seam rules forbid the collapse.
  // Solving every edge instead (prefill_candidates) was a third of the run, and four edges in five
  // changed before they came up (MakeHuman subdiv2 to 10k faces): their solves were only keys.
  std::vector<float> first_keys();
  // One edge's first key; reads what solve() reads.
  float first_key(Mesh::HalfedgeHandle h, VertexFitter& with, std::vector<double>& scratch) const {
    const SeamRule rule = rule_of(h);
    if (!rule.legal) return -1.0f;
    const auto va = mesh.from_vertex_handle(h), vb = mesh.to_vertex_handle(h);
    const double* attribute = merged_quadrics(h, scratch);
    double guess = with.first_guess(scratch.data(), mesh.point(va), mesh.property(weights, va), mesh.point(vb),
                                    mesh.property(weights, vb), fixed_end(rule, va.idx()), attribute);
    if (guess < rounding_floor(scratch.data(), mesh.point(va), mesh.point(vb))) guess = 0.0;
    return static_cast<float>(std::min(guess, static_cast<double>(std::numeric_limits<float>::max())));
  }

  // The endpoint a rule holds the merged vertex at, as VertexFitter::fit takes it: -1 none, 0 the
  // edge's from-vertex a, 1 its other end.
  static int fixed_end(const SeamRule& rule, int a) { return rule.fixed < 0 ? -1 : (rule.fixed == a ? 0 : 1); }

  // The merged vertex's per-pose quadrics (P x 10) into scratch, followed, with corner attributes,
  // by the merged reduced attribute quadric (10; returned, else null) and room for one merged
  // wedge's full quadric.
  const double* merged_quadrics(Mesh::HalfedgeHandle h, std::vector<double>& scratch) const {
    const int P = state.n_poses;
    scratch.assign(10 * P, 0.0);
    state.add_absolute_quadric(mesh.from_vertex_handle(h).idx(), scratch.data());
    state.add_absolute_quadric(mesh.to_vertex_handle(h).idx(), scratch.data());
    if (!attributes.active()) return nullptr;
    scratch.resize(10 * P + 10 + attributes.stride());
    merged_attribute_quadric(h, &scratch[10 * P], &scratch[10 * P + 10]);
    return &scratch[10 * P];
  }

  // The reduced attribute quadric (attribute_quadrics.hh) of the vertex that collapsing the edge of
  // h makes: the sum over its wedges of each wedge's minimum over its values. Its wedges are those
  // of both endpoints, where the two faces of the edge merge one endpoint's wedge with the other's
  // (the seam rules make that one to one; relaxed, a wedge meeting two is counted merged with both).
  // out: 10 numbers; group: stride() numbers of scratch.
  void merged_attribute_quadric(Mesh::HalfedgeHandle h, double* out, double* group) const {
    constexpr int kMaxWedges = 256;  // per collapse (a UV-sphere pole has ~2 x valence); more are left out
    int label[kMaxWedges], parent[kMaxWedges];
    int n = 0;
    auto index_of = [&](int l) {
      if (l < 0) return -1;  // a corner without a label (never expected)
      for (int i = 0; i < n; ++i)
        if (label[i] == l) return i;
      if (n == kMaxWedges) return -1;
      label[n] = l;
      parent[n] = n;
      return n++;
    };
    auto root = [&](int i) {
      while (parent[i] != i) i = parent[i];
      return i;
    };
    const auto va = mesh.from_vertex_handle(h), vb = mesh.to_vertex_handle(h);
    for (const auto v : {va, vb})
      for (const auto f : mesh.vf_range(v)) index_of(seams.label(f, v));
    for (const auto side : {h, mesh.opposite_halfedge_handle(h)}) {
      const auto f = mesh.face_handle(side);
      if (!f.is_valid()) continue;
      const int i = index_of(seams.label(f, va)), j = index_of(seams.label(f, vb));
      if (i < 0 || j < 0) continue;
      const int ri = root(i), rj = root(j);
      if (ri != rj) parent[std::max(ri, rj)] = std::min(ri, rj);
    }
    std::fill(out, out + 10, 0.0);
    const int stride = attributes.stride();
    for (int r = 0; r < n; ++r) {
      if (parent[r] != r) continue;
      int members = 0;
      for (int i = r; i < n; ++i) members += root(i) == r;
      if (members == 1) {
        attributes.add_reduced(attributes.of(label[r]), out);
        continue;
      }
      std::fill(group, group + stride, 0.0);
      for (int i = r; i < n; ++i) {
        if (root(i) != r) continue;
        const double* q = attributes.of(label[i]);
        for (int k = 0; k < stride; ++k) group[k] += q[k];
      }
      attributes.add_reduced(group, out);
    }
  }

  // Posed positions of vertex v from its current position and weights (its quadrics rebased).
  void update_posed(Mesh::VertexHandle v) {
    rebase_scratch.resize(10 * static_cast<std::size_t>(state.n_poses));
    state.absolute_quadric(v.idx(), rebase_scratch.data());
    repose(v);
  }

  // After a collapse of `removed` into `keep` (whose position and weights are already the merged
  // vertex's): keep's quadrics become the sum of both, at keep's new posed positions.
  void absorb(Mesh::VertexHandle keep, Mesh::VertexHandle removed) {
    rebase_scratch.assign(10 * static_cast<std::size_t>(state.n_poses), 0.0);
    state.add_absolute_quadric(keep.idx(), rebase_scratch.data());
    state.add_absolute_quadric(removed.idx(), rebase_scratch.data());
    repose(keep);
  }
  // v's posed positions from its (new) weights, its quadrics carried along: in every pose the planes
  // it holds move with it, so its error stays what it was (a joint reduction's weights become the
  // collapses' target around v: joint_reduction.hh, JointReductionParams::retarget).
  void carry_posed(Mesh::VertexHandle v) {
    const Influences& w = mesh.property(weights, v);
    for (int j = 0; j < state.n_poses; ++j) state.set_posed_point(v.idx(), j, skin_point(poses, j, w, mesh.point(v)));
  }

  std::vector<double> rebase_scratch;  // P x 10: the absolute quadrics update_posed and absorb store

  // v's posed positions from its position and weights, then rebase_scratch stored as its quadrics.
  void repose(Mesh::VertexHandle v) {
    const Influences& w = mesh.property(weights, v);
    for (int j = 0; j < state.n_poses; ++j) state.set_posed_point(v.idx(), j, skin_point(poses, j, w, mesh.point(v)));
    state.store_quadric(v.idx(), rebase_scratch.data());
  }

  static SimplifyContext& of(Mesh& mesh) {
    OpenMesh::MPropHandleT<SimplifyContext*> h;
    if (!mesh.get_property_handle(h, kPropertyName) || mesh.property(h) == nullptr)
      throw std::logic_error("skinlod decimater module used without a SimplifyContext on the mesh");
    return *mesh.property(h);
  }
};

}  // namespace skinlod
