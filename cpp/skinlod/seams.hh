// Seams: where a welded vertex carries several attribute sets (wedges: glTF vertices split at UV or
// normal seams and at material borders), and open borders. The state the seam rules need, kept up
// to date through the collapses:
//   - every face corner carries a LABEL, the wedge it uses (internal ids: one per input vertex and
//     user label, so labels of different vertices never compare equal);
//   - an edge is a SEAM edge when its two faces disagree on the label of either endpoint, or when it
//     has one face (an open border) and borders are kept;
//   - a vertex is INTERIOR (no seam edge), on a SEAM (exactly two seam edges, one label per sector
//     between them, at most two labels), or a seam CORNER (seams meet or end there, or its wedges
//     do not follow the sectors);
//   - the rule of an edge: interior + interior is free; interior + seam or corner keeps the merged
//     vertex where the seam / corner vertex is; seam + seam is legal only along a seam edge (free,
//     held on the seam line by the seam quadrics); seam + corner only along a seam edge, at the
//     corner; corner + corner never. A collapse whose labels cannot be merged one to one (it would
//     have to split a wedge), or that removes a chart's last triangle (all three edges seams), is
//     illegal too.
// The legality module (mod_seam_guard.hh) applies the rules and relabels the corners after each
// collapse; the vertex fit (simplify_context.hh) honours the placement; the snapshot of a level
// reads, per output corner, the input corner whose wedge it carries.
#pragma once

#include "skinlod/mesh_build.hh"
#include "skinlod/types.hh"

#include <algorithm>
#include <array>
#include <cstdint>
#include <functional>
#include <limits>
#include <unordered_map>
#include <vector>

namespace skinlod {

enum class SeamKind : std::uint8_t { Interior, Seam, Corner };

// How one edge may collapse.
struct SeamRule {
  bool legal = true;
  int fixed = -1;  // the vertex whose position the merged vertex keeps; -1: position solved freely
  bool operator==(const SeamRule& o) const { return legal == o.legal && fixed == o.fixed; }
  bool operator!=(const SeamRule& o) const { return !(*this == o); }
};

class SeamState {
 public:
  // The labels of one collapse: the removed vertex's corners move to the survivor, and the labels
  // of one endpoint (the "loser") become those of the other (the "keeper") across the two faces of
  // the collapsing edge.
  struct Merge {
    int removed = -1, survivor = -1;
    int n_pairs = 0;
    std::array<std::pair<int, int>, 2> pairs;  // (loser label, keeper label)
    // With the rules relaxed: a collapse the full rules (strictness 2) would not have made, or not
    // there (a seam corner moved, a seam crossed). The merged vertex's wedges may then join attribute
    // sets across a discontinuity or sit off their own chart (attribute_quadrics.hh: "mixed").
    bool mixes = false;
  };

  // corner_groups: (n_input_faces, 3) labels, or nullptr (then only open borders, if kept, are
  // seams). input_faces: the (n_input_faces, 3) vertex indices the mesh was built from.
  void init(const Mesh& mesh, const BuiltMesh& built, const std::int64_t* input_faces,
            const std::int64_t* corner_groups, bool keep_borders) {
    keep_borders_ = keep_borders;
    tracks_ = corner_groups != nullptr;
    if (tracks_) {
      const std::size_t nf = mesh.n_faces();
      corner_vertex_.assign(3 * nf, -1);
      corner_label_.assign(3 * nf, -1);
      std::unordered_map<std::pair<int, std::int64_t>, int, KeyHash> ids;
      ids.reserve(3 * nf);
      for (const auto fh : mesh.faces()) {
        const int src = built.source_face[fh.idx()];
        int k = 0;
        for (const auto vh : mesh.fv_range(fh)) {
          const std::int64_t in_vertex = built.source_vertex[vh.idx()];
          int corner = 0;
          while (corner < 2 && input_faces[3 * src + corner] != in_vertex) ++corner;
          const auto inserted = ids.emplace(std::make_pair(vh.idx(), corner_groups[3 * src + corner]),
                                            static_cast<int>(group_corner_.size()));
          const int id = inserted.first->second;
          if (inserted.second) {
            group_corner_.push_back(3 * src + corner);
            group_position_.push_back(mesh.point(vh));
          }
          corner_vertex_[3 * fh.idx() + k] = vh.idx();
          corner_label_[3 * fh.idx() + k] = id;
          ++k;
        }
      }
      parent_.resize(group_corner_.size());
      for (std::size_t g = 0; g < parent_.size(); ++g) parent_[g] = static_cast<int>(g);
    }
    // Open borders are the input's: an edge used by one input face. Where the mesh builder split a
    // non-manifold vertex, the copies have border edges that the input does not (two sheets sewn
    // together); those are not held as borders.
    open_border_.assign(mesh.n_edges(), 0);
    bool any_border = false;
    for (const auto e : mesh.edges())
      if (mesh.is_boundary(e)) {
        any_border = true;
        break;
      }
    std::unordered_map<std::pair<int, std::int64_t>, int, KeyHash> uses;
    auto input_edge = [&](Mesh::HalfedgeHandle h) {
      const int a = built.source_vertex[mesh.from_vertex_handle(h).idx()];
      const int b = built.source_vertex[mesh.to_vertex_handle(h).idx()];
      return std::make_pair(std::min(a, b), static_cast<std::int64_t>(std::max(a, b)));
    };
    if (any_border)
      for (const auto fh : mesh.faces())
        for (const auto h : mesh.fh_range(fh)) ++uses[input_edge(h)];
    for (const auto e : mesh.edges()) {
      if (!any_border) break;
      if (!mesh.is_boundary(e)) continue;
      auto h = mesh.halfedge_handle(e, 0);
      if (mesh.is_boundary(h)) h = mesh.opposite_halfedge_handle(h);
      open_border_[e.idx()] = uses[input_edge(h)] == 1;
    }
    active_ = false;
    for (const auto e : mesh.edges())
      if (is_seam_edge(mesh, e)) {
        active_ = true;
        break;
      }
  }

  // Any seam, kept border or locked vertex at the start: without one the rules allow everything.
  bool active() const { return active_ || !locked_.empty(); }
  // Any seam or kept border (what relaxing can release; locks are never released).
  bool has_seams() const { return active_; }

  // Strictness: 2 the rules above; 1 seam corners may move and merge along seam edges (seams stay
  // seams, their ends move); 0 no rule (attribute-blind collapses; labels still merged, where a
  // collapse would split a wedge one side keeps the other's). The decimater steps down when the
  // rules leave no legal collapse above a target (SimplifyParams::relax_seams).
  int strictness() const { return strictness_; }
  void relax() {
    if (strictness_ > 0) --strictness_;
  }
  // A PRICED seam state starts at strictness 0: its seams are no walls, a collapse may cross or move
  // them and pays for it in the cost (the attribute quadrics of the wedges it merges, the seam planes
  // of pose_quadrics); its labels, and so the levels' corner attributes, are tracked all the same. The
  // walls (material borders, attributes outside the cost, open borders) are a second, strict state.
  void set_priced() { strictness_ = 0; }

  // Both rules at once: illegal if either is, and the merged vertex where either one fixes it (two
  // different fixed vertices: illegal).
  static SeamRule combine(const SeamRule& a, const SeamRule& b) {
    if (!a.legal || !b.legal) return illegal();
    if (a.fixed >= 0 && b.fixed >= 0 && a.fixed != b.fixed) return illegal();
    SeamRule r;
    r.fixed = a.fixed >= 0 ? a.fixed : b.fixed;
    return r;
  }
  // Corner labels were given (the levels can say which input corner each output corner carries).
  bool tracks_corners() const { return tracks_; }
  // Labels made at the start (ids 0..n_labels()-1; merged ones stay allocated).
  std::size_t n_labels() const { return group_corner_.size(); }
  bool keeps_borders() const { return keep_borders_; }

  // A border edge of the input (not one made by splitting a non-manifold vertex).
  bool is_open_border(Mesh::EdgeHandle e) const { return open_border_[e.idx()] != 0; }

  int label(Mesh::FaceHandle f, Mesh::VertexHandle v) const {
    if (!tracks_) return v.idx();
    const int base = 3 * f.idx();
    for (int k = 0; k < 3; ++k)
      if (corner_vertex_[base + k] == v.idx()) return corner_label_[base + k];
    return -1;
  }

  bool is_seam_edge(const Mesh& mesh, Mesh::EdgeHandle e) const {
    const auto h0 = mesh.halfedge_handle(e, 0), h1 = mesh.halfedge_handle(e, 1);
    const auto f0 = mesh.face_handle(h0), f1 = mesh.face_handle(h1);
    if (!f0.is_valid() || !f1.is_valid()) return keep_borders_ && open_border_[e.idx()];
    if (!tracks_) return false;
    const auto a = mesh.to_vertex_handle(h0), b = mesh.from_vertex_handle(h0);
    return label(f0, a) != label(f1, a) || label(f0, b) != label(f1, b);
  }

  // Every seam edge at the start, by edge index (the seam quadrics).
  std::vector<char> seam_edges(const Mesh& mesh) const {
    std::vector<char> out(mesh.n_edges(), 0);
    for (const auto e : mesh.edges()) out[e.idx()] = is_seam_edge(mesh, e);
    return out;
  }

  SeamKind kind(const Mesh& mesh, Mesh::VertexHandle v) const {
    int inner_seams = 0, border_edges = 0, kept_borders = 0, distinct = 0;
    int labels[3];
    bool many = false;
    for (const auto h : mesh.voh_range(v)) {
      const auto e = mesh.edge_handle(h);
      if (mesh.is_boundary(e)) {
        ++border_edges;
        kept_borders += is_seam_edge(mesh, e);
      } else if (is_seam_edge(mesh, e)) {
        ++inner_seams;
      }
      const auto f = mesh.face_handle(h);
      if (!f.is_valid()) continue;
      const int l = label(f, v);
      if (std::find(labels, labels + distinct, l) == labels + distinct) {
        if (distinct < 3)
          labels[distinct++] = l;
        else
          many = true;
      }
    }
    const int seams = inner_seams + kept_borders;
    if (seams == 0) return distinct <= 1 ? SeamKind::Interior : SeamKind::Corner;
    const int gaps = border_edges / 2;
    const int sectors = gaps == 0 ? std::max(1, inner_seams) : inner_seams + gaps;
    if (seams == 2 && !many && distinct == sectors && distinct <= 2) return SeamKind::Seam;
    return SeamKind::Corner;
  }

  // Locked vertices (user's choice, per mesh vertex) never move: a collapse onto one keeps its
  // place, two locked vertices never merge, whatever the strictness.
  void set_locked(const Mesh& mesh, const BuiltMesh& built, const std::uint8_t* locked_input) {
    locked_.clear();
    if (locked_input == nullptr) return;
    bool any = false;
    std::vector<char> locked(mesh.n_vertices(), 0);
    for (const auto vh : mesh.vertices())
      any |= (locked[vh.idx()] = locked_input[built.source_vertex[vh.idx()]] != 0);
    if (any) locked_ = std::move(locked);
  }
  bool is_locked(Mesh::VertexHandle v) const { return !locked_.empty() && locked_[v.idx()]; }

  // The rule of the edge of halfedge h (symmetric in its endpoints).
  SeamRule rule(const Mesh& mesh, Mesh::HalfedgeHandle h) const {
    SeamRule r = seam_rule(mesh, h);
    if (locked_.empty()) return r;
    const auto a = mesh.from_vertex_handle(h), b = mesh.to_vertex_handle(h);
    const bool la = locked_[a.idx()] != 0, lb = locked_[b.idx()] != 0;
    if (!la && !lb) return r;
    if ((la && lb) || !r.legal) return illegal();
    const int keep = la ? a.idx() : b.idx();
    if (r.fixed >= 0 && r.fixed != keep) return illegal();
    r.fixed = keep;  // a free rule allowed either endpoint to keep its labels
    return r;
  }

 private:
  SeamRule seam_rule(const Mesh& mesh, Mesh::HalfedgeHandle h) const { return seam_rule(mesh, h, strictness_); }
  SeamRule seam_rule(const Mesh& mesh, Mesh::HalfedgeHandle h, int strictness) const {
    SeamRule r;
    if (!active_ || strictness == 0) return r;
    const auto a = mesh.from_vertex_handle(h), b = mesh.to_vertex_handle(h);
    const SeamKind ka = kind(mesh, a), kb = kind(mesh, b);
    if (ka == SeamKind::Interior && kb == SeamKind::Interior) return r;
    if (ka == SeamKind::Interior || kb == SeamKind::Interior) {
      r.fixed = ka == SeamKind::Interior ? b.idx() : a.idx();
    } else {
      // seam + seam, seam + corner, corner + corner: only along a seam edge
      if (!is_seam_edge(mesh, mesh.edge_handle(h))) return illegal();
      // and not the last triangle of a chart (a face whose three edges are seams): charts, and so
      // materials, do not vanish
      for (const auto side : {h, mesh.opposite_halfedge_handle(h)}) {
        if (mesh.is_boundary(side)) continue;
        const auto next = mesh.next_halfedge_handle(side);
        if (is_seam_edge(mesh, mesh.edge_handle(next)) &&
            is_seam_edge(mesh, mesh.edge_handle(mesh.next_halfedge_handle(next))))
          return illegal();
      }
      if (strictness >= 2) {
        if (ka == SeamKind::Corner && kb == SeamKind::Corner) return illegal();
        if (ka == SeamKind::Corner) r.fixed = a.idx();
        if (kb == SeamKind::Corner) r.fixed = b.idx();
      }
    }
    // The labels must merge as a function loser -> keeper: a loser label seen in both faces of the
    // edge must meet the same keeper label in both (else the collapse would split a wedge).
    const auto fl = mesh.face_handle(h), fr = mesh.face_handle(mesh.opposite_halfedge_handle(h));
    if (tracks_ && fl.is_valid() && fr.is_valid()) {
      const bool same_a = label(fl, a) == label(fr, a), same_b = label(fl, b) == label(fr, b);
      const bool a_loses_ok = !same_a || same_b, b_loses_ok = !same_b || same_a;
      if (r.fixed == b.idx() && !a_loses_ok) return illegal();
      if (r.fixed == a.idx() && !b_loses_ok) return illegal();
      if (r.fixed < 0 && !(a_loses_ok && b_loses_ok)) return illegal();
    }
    return r;
  }


 public:
  // Before collapsing v0v1 (v0 is removed): which labels become which. The keeper is the fixed
  // vertex, else the endpoint nearer to where the merged vertex goes.
  Merge plan(const Mesh& mesh, Mesh::HalfedgeHandle v0v1, const Vec3& merged, const SeamRule& r) const {
    Merge m;
    const auto v0 = mesh.from_vertex_handle(v0v1), v1 = mesh.to_vertex_handle(v0v1);
    m.removed = v0.idx();
    m.survivor = v1.idx();
    if (!tracks_) return m;
    bool keep_v1;
    if (r.fixed >= 0)
      keep_v1 = r.fixed == v1.idx();
    else
      keep_v1 = (mesh.point(v1) - merged).sqrnorm() <= (mesh.point(v0) - merged).sqrnorm();
    const auto loser = keep_v1 ? v0 : v1, keeper = keep_v1 ? v1 : v0;
    for (const auto h : {v0v1, mesh.opposite_halfedge_handle(v0v1)}) {
      const auto f = mesh.face_handle(h);
      if (!f.is_valid()) continue;
      const int from = label(f, loser), to = label(f, keeper);
      // A loser label meeting two keeper labels (only without the rules): the first one wins.
      if (from == to || (m.n_pairs == 1 && m.pairs[0].first == from)) continue;
      m.pairs[m.n_pairs++] = {from, to};
    }
    if (strictness_ < 2 && active_) {
      const SeamRule full = seam_rule(mesh, v0v1, 2);
      m.mixes = !full.legal || (full.fixed >= 0 && mesh.point(Mesh::VertexHandle(full.fixed)) != merged);
    }
    return m;
  }

  // After the collapse: the removed vertex's corners are the survivor's, loser labels keeper labels.
  void apply(const Mesh& mesh, const Merge& m) {
    // A locked vertex removed as a handle lives on as the survivor (which took its place).
    if (!locked_.empty() && locked_[m.removed]) locked_[m.survivor] = 1;
    if (!tracks_) return;
    const Mesh::VertexHandle v1(m.survivor);
    for (const auto f : mesh.vf_range(v1)) {
      const int base = 3 * f.idx();
      for (int k = 0; k < 3; ++k) {
        if (corner_vertex_[base + k] == m.removed) corner_vertex_[base + k] = m.survivor;
        if (corner_vertex_[base + k] != m.survivor) continue;
        for (int p = 0; p < m.n_pairs; ++p)
          if (corner_label_[base + k] == m.pairs[p].first) {
            corner_label_[base + k] = m.pairs[p].second;
            break;
          }
      }
    }
    for (int p = 0; p < m.n_pairs; ++p) parent_[find(m.pairs[p].first)] = find(m.pairs[p].second);
  }

  // Per current label: the input corner whose wedge it carries. Among the input wedges merged into
  // the label (the same sector of the same merged vertex), the one whose input vertex was NEAREST to
  // the merged vertex's current position (a vertex that moved onto where another one was takes
  // that one's attributes). Indexed by label; -1 for labels no longer used.
  std::vector<std::int64_t> source_corners(const Mesh& mesh) {
    std::vector<std::int64_t> out(group_corner_.size(), -1);
    if (!tracks_) return out;
    std::vector<int> holder(group_corner_.size(), -1);
    for (const auto f : mesh.faces())
      for (int k = 0; k < 3; ++k) holder[corner_label_[3 * f.idx() + k]] = corner_vertex_[3 * f.idx() + k];
    std::vector<double> best(group_corner_.size(), std::numeric_limits<double>::infinity());
    for (std::size_t g = 0; g < group_corner_.size(); ++g) {
      const int root = find(static_cast<int>(g));
      if (holder[root] < 0) continue;
      const double d = (group_position_[g] - mesh.point(Mesh::VertexHandle(holder[root]))).sqrnorm();
      if (d < best[root]) {
        best[root] = d;
        out[root] = group_corner_[g];
      }
    }
    return out;
  }

 private:
  struct KeyHash {
    std::size_t operator()(const std::pair<int, std::int64_t>& k) const {
      return std::hash<std::int64_t>()(k.second * 0x9E3779B97F4A7C15ull ^ static_cast<std::uint64_t>(k.first));
    }
  };

  static SeamRule illegal() {
    SeamRule r;
    r.legal = false;
    return r;
  }

  int find(int g) {
    int root = g;
    while (parent_[root] != root) root = parent_[root];
    while (parent_[g] != root) {
      const int next = parent_[g];
      parent_[g] = root;
      g = next;
    }
    return root;
  }

  bool keep_borders_ = true;
  int strictness_ = 2;
  bool tracks_ = false;
  bool active_ = false;
  std::vector<char> locked_;        // per mesh vertex, or empty: no vertex locked
  std::vector<char> open_border_;   // per edge index: a border edge of the input (used by one input face)
  std::vector<int> corner_vertex_;  // per face corner (3 per face index): the mesh vertex
  std::vector<int> corner_label_;   // per face corner: its label
  std::vector<std::int64_t> group_corner_;  // per label: an input corner (3 * input face + k) with it
  std::vector<Vec3> group_position_;        // per label: its vertex's input position
  std::vector<int> parent_;                 // union-find of labels merged into each other
};

}  // namespace skinlod
