// A decimater of OpenMesh's framework (modules, CollapseInfo, topology checks, observer) for
// collapses that MOVE the surviving vertex. OpenMesh's DecimaterT assumes a halfedge collapse that
// leaves v1 in place: after a collapse it re-ranks only the one-ring of the removed vertex and it
// checks the binary (legality) modules only when an entry is ranked, so with a moving v1 entries
// of v1's other neighbours keep stale legality and can flip triangles. This one
//   - keeps one heap entry per edge (the optimal-placement cost is symmetric) in an indexed heap
//     whose keys change in place (pushing a new copy per change, and passing over the outdated
//     ones when they surface, popped three entries for every one used),
//   - checks legality when an edge is popped (lazily), and parks an illegal edge until a
//     collapse touches its neighbourhood,
//   - after each collapse marks every edge of the merged vertex stale and un-parks the edges of
//     its new one-ring. A stale edge keeps its last cost as its key and is re-solved only when it
//     reaches the top of the heap (its cost rarely falls: the merged quadrics only grow, so the old
//     cost is close to a lower bound). Edges re-dirtied by several collapses before they come up
//     are solved once instead of once per collapse.
//   - optionally ranks ahead: the cheapest few entries that must be ranked again (the one the loop
//     is about to rank left out) are handed to RankAhead, which ranks them in the background
//     (skinlod solves them on its worker threads) while this loop ranks and checks the top one;
//     the work is waited for before the loop reaches one of them. Before the next collapse the
//     edges not begun are dropped (ranked when they come up, or by a later batch); the ones under
//     way are waited for only if the collapse touches them (an endpoint on the collapsing edge or
//     next to it), else they go on alongside the collapse, which writes nothing they read.
#pragma once

#include <OpenMesh/Tools/Decimater/BaseDecimaterT.hh>

#include <algorithm>
#include <vector>

namespace skinlod {

template <class MeshT>
class EdgeDecimaterT : public OpenMesh::Decimater::BaseDecimaterT<MeshT> {
 public:
  using Base = OpenMesh::Decimater::BaseDecimaterT<MeshT>;
  using Module = OpenMesh::Decimater::ModBaseT<MeshT>;
  using CollapseInfo = OpenMesh::Decimater::CollapseInfoT<MeshT>;
  using EdgeHandle = typename MeshT::EdgeHandle;

  explicit EdgeDecimaterT(MeshT& mesh) : Base(mesh) {}

  // Ranks edges ahead of their turn. A cost must depend on the edge's own state only (what the
  // priority module checks again when it ranks the edge), so ranking ahead changes when the work
  // is done, not the result. Between begin() and end() this loop only reads the mesh, ranks other
  // edges and asks the legality modules, and end() comes before any use of those edges, with one
  // exception: after stop(), a collapse may run before end() when none of the edges under way has
  // an endpoint in the closed one-rings of the collapsing edge's vertices. So the work for an edge
  // (a, b) may read only the state of a and b and of the faces around them (see
  // SimplifyContext::solve), which such a collapse leaves alone.
  struct RankAhead {
    virtual ~RankAhead() = default;
    virtual bool needs_rank(EdgeHandle e) = 0;              // ranking e now would (likely) do work
    virtual void begin(const std::vector<int>& edges) = 0;  // starts that work for these (distinct) edges
    virtual void end() = 0;                                 // waits for it
    // Drops the work not begun (those edges stay unranked) and returns at once how many of the
    // edges, from the first, are ranked or under way; end() then waits for those.
    virtual int stop() = 0;
  };
  // `batch`: the most edges per call (the cheapest first); null turns ranking ahead off.
  void set_rank_ahead(RankAhead* ahead, std::size_t batch) {
    ahead_ = ahead;
    batch_size_ = batch;
  }

  // Keys (per edge index; negative: illegal, parked) that the first run puts the edges in the heap
  // with instead of ranking them: guesses at their costs, cheaper than ranking every edge. An edge is
  // ranked when it comes up (its key is then corrected, and the loop goes on with the next top), or
  // re-queued unranked as any other edge when a collapse changes it first; later runs (levels) keep
  // the key of an edge still on its guess. Read by the first decimate_to_faces() that collapses; the
  // vector must live until then.
  void set_first_keys(const std::vector<float>* keys) { first_keys_ = keys; }

  // Registers a module (OpenMesh's add) and remembers it, to split priority from legality.
  template <class M>
  bool add(OpenMesh::Decimater::ModHandleT<M>& handle) {
    if (!Base::add(handle)) return false;
    modules_.push_back(&Base::module(handle));
    return true;
  }

  // Current number of faces (kept up to date across calls).
  std::size_t n_faces() const { return n_faces_; }
  std::size_t n_collapses() const { return n_collapses_; }

  // Collapses the cheapest legal edge until at most `target_faces` faces remain or no legal
  // collapse is left. Returns the number of collapses done by this call.
  std::size_t decimate_to_faces(std::size_t target_faces) {
    MeshT& mesh = Base::mesh();
    if (!started_ && !(started_ = start())) return 0;
    // Nothing to collapse (a level that is the input itself): the heap, and the first keys, wait
    // for a run that collapses; ranking every edge here would only be repeated by that run.
    if (n_faces_ <= target_faces) return 0;
    rebuild_heap();
    // Work ranked ahead must end before the state it reads goes away, also when a module throws.
    struct EndAhead {
      EdgeDecimaterT& d;
      ~EndAhead() {
        try {
          d.end_ahead(/*drop_unbegun=*/true);  // whatever the loop was about to change
        } catch (...) {  // the exception already propagating is the one to report
        }
      }
    } end_ahead_on_exit{*this};
    const std::size_t before = n_collapses_;
    while (n_faces_ > target_faces && !heap_.empty()) {
      const int top = heap_.front().edge;
      const float key = heap_.front().key;
      pop();
      const EdgeHandle e(top);
      if (mesh.status(e).deleted()) continue;
      if (ranking_ahead_ && std::find(batch_.begin(), batch_.end(), top) != batch_.end()) end_ahead();
      if (ahead_ != nullptr && !ranking_ahead_) rank_ahead(top);
      // A change next to the edge that did not re-push it (a wedge leaving the fan of a vertex
      // opposite a collapsed edge) leaves its entry stale: re-ranked here (a cache hit otherwise).
      const float now = priority_->collapse_priority(CollapseInfo(mesh, mesh.halfedge_handle(e, 0)));
      last_priority_[top] = now;
      guessed_[top] = 0;
      if (now != key) {
        // Still the cheapest (the same order as if it had been re-pushed): no heap round trip.
        const bool still_first = now >= 0.0f && (heap_.empty() || !precedes(heap_.front(), {now, top}));
        if (!still_first) {
          if (now >= 0.0f)
            set_key(top, now);
          else
            parked_[top] = 1;
          continue;
        }
      }
      const auto heh = legal_direction(e);
      if (!heh.is_valid()) {
        parked_[top] = 1;
        continue;
      }
      stop_ahead_unless_touched(heh);
      CollapseInfo ci(mesh, heh);
      const std::size_t removed = (ci.fl.is_valid() ? 1 : 0) + (ci.fr.is_valid() ? 1 : 0);
      Base::preprocess_collapse(ci);
      mesh.collapse(ci.v0v1);
      Base::postprocess_collapse(ci);
      n_faces_ -= removed;
      ++n_collapses_;
      requeue_around(ci.v1, key);
      end_ahead();  // the ranking left under way through the collapse, if any
      // The next top is left to the loop, the rest is ranked while it pops and checks that one.
      if (ahead_ != nullptr && !heap_.empty() && n_faces_ > target_faces) rank_ahead(heap_.front().edge);
      if (!Base::notify_observer(n_collapses_)) break;
    }
    end_ahead();
    return n_collapses_ - before;
  }

 private:
  bool start() {
    if (!Base::initialize()) return false;
    priority_ = nullptr;
    legality_.clear();
    for (Module* m : modules_) {
      if (m->is_binary())
        legality_.push_back(m);
      else
        priority_ = m;
    }
    if (priority_ == nullptr) return false;
    MeshT& mesh = Base::mesh();
    n_faces_ = 0;
    for (const auto fh : mesh.faces()) n_faces_ += !mesh.status(fh).deleted();
    heap_position_.assign(mesh.n_edges(), -1);
    parked_.assign(mesh.n_edges(), 0);
    last_priority_.assign(mesh.n_edges(), -1.0f);
    guessed_.assign(mesh.n_edges(), 0);
    return true;
  }

  // The heap: a binary min-heap of (key, edge) in a vector, ordered by key then edge index (the
  // tie rule that keeps the order the same on every run), with each edge's place in it, so that a
  // key is changed in place and rank_ahead can read the entries below the top without popping them.
  struct Node {
    float key;
    int edge;
  };
  static bool precedes(const Node& a, const Node& b) {
    return a.key < b.key || (a.key == b.key && a.edge < b.edge);
  }
  void place(std::size_t at, const Node& node) {
    heap_[at] = node;
    heap_position_[node.edge] = static_cast<int>(at);
  }
  void sift_up(std::size_t at) {
    const Node node = heap_[at];
    while (at > 0) {
      const std::size_t parent = (at - 1) / 2;
      if (!precedes(node, heap_[parent])) break;
      place(at, heap_[parent]);
      at = parent;
    }
    place(at, node);
  }
  void sift_down(std::size_t at) {
    const Node node = heap_[at];
    const std::size_t n = heap_.size();
    for (;;) {
      std::size_t child = 2 * at + 1;
      if (child >= n) break;
      if (child + 1 < n && precedes(heap_[child + 1], heap_[child])) ++child;
      if (!precedes(heap_[child], node)) break;
      place(at, heap_[child]);
      at = child;
    }
    place(at, node);
  }
  // Puts the edge in the heap with this key, or moves it there if it is in already.
  void set_key(int edge, float key) {
    const int at = heap_position_[edge];
    if (at < 0) {
      heap_.push_back({key, edge});
      sift_up(heap_.size() - 1);
      return;
    }
    const float old = heap_[at].key;
    heap_[at].key = key;
    if (key < old)
      sift_up(static_cast<std::size_t>(at));
    else
      sift_down(static_cast<std::size_t>(at));
  }
  void pop() {
    heap_position_[heap_.front().edge] = -1;
    const Node last = heap_.back();
    heap_.pop_back();
    if (heap_.empty()) return;
    place(0, last);
    sift_down(0);
  }

  // Starts ranking the cheapest entries of the heap that need ranking (`first` left to the loop),
  // up to batch_size_ edges, reading at most 2 x batch_size_ entries (best first, down the heap's
  // tree; deleted edges are passed over, as the loop would skip them). The heap is not changed.
  void rank_ahead(int first) {
    MeshT& mesh = Base::mesh();
    batch_.clear();
    frontier_.clear();
    if (!heap_.empty()) frontier_.push_back(0);
    for (std::size_t read = 0; batch_.size() < batch_size_ && read < 2 * batch_size_ && !frontier_.empty(); ++read) {
      // The cheapest entry on the frontier; its children join it (they cost at least as much).
      std::size_t best = 0;
      for (std::size_t k = 1; k < frontier_.size(); ++k)
        if (precedes(heap_[frontier_[k]], heap_[frontier_[best]])) best = k;
      const std::size_t at = frontier_[best];
      frontier_[best] = frontier_.back();
      frontier_.pop_back();
      for (const std::size_t child : {2 * at + 1, 2 * at + 2})
        if (child < heap_.size()) frontier_.push_back(child);
      const int edge = heap_[at].edge;
      const EdgeHandle e(edge);
      if (mesh.status(e).deleted()) continue;
      if (edge != first && ahead_->needs_rank(e)) batch_.push_back(edge);
    }
    if (batch_.empty()) return;
    ahead_->begin(batch_);
    ranking_ahead_ = true;
  }
  void end_ahead(bool drop_unbegun = false) {
    if (!ranking_ahead_) return;
    ranking_ahead_ = false;
    if (drop_unbegun) ahead_->stop();
    ahead_->end();
  }
  // Before the collapse of halfedge heh: drops the ranking not begun, and waits for the ranking
  // under way if the collapse touches one of those edges (an endpoint in the closed one-rings of
  // heh's vertices, the faces the collapse rewrites and the vertex it moves). Otherwise the ranking
  // stays open (stopped: the rest under way, or none), to be ended after the collapse.
  void stop_ahead_unless_touched(typename MeshT::HalfedgeHandle heh) {
    if (!ranking_ahead_) return;
    const int under_way = ahead_->stop();
    MeshT& mesh = Base::mesh();
    touched_.clear();
    for (const auto v : {mesh.from_vertex_handle(heh), mesh.to_vertex_handle(heh)}) {
      touched_.push_back(v.idx());
      for (const auto r : mesh.vv_range(v)) touched_.push_back(r.idx());
    }
    auto is_touched = [&](typename MeshT::VertexHandle v) {
      return std::find(touched_.begin(), touched_.end(), v.idx()) != touched_.end();
    };
    for (int i = 0; i < under_way; ++i) {
      const auto h = mesh.halfedge_handle(EdgeHandle(batch_[i]), 0);
      if (is_touched(mesh.from_vertex_handle(h)) || is_touched(mesh.to_vertex_handle(h))) {
        end_ahead();
        return;
      }
    }
    // With nothing under way nothing can be claimed any more either, so that end (a worker may
    // still be waking up to find the batch gone) is left for after the collapse too.
  }

  void rebuild_heap() {
    for (const Node& node : heap_) {
      heap_position_[node.edge] = -1;
      // An edge still on its guess keeps the key it had (raised by the collapses around it).
      if (guessed_[node.edge]) last_priority_[node.edge] = node.key;
    }
    heap_.clear();
    MeshT& mesh = Base::mesh();
    const std::vector<float>* first = first_keys_;
    first_keys_ = nullptr;
    if (first == nullptr && ahead_ != nullptr) {
      // The edges that changed since they were last ranked (after an earlier level, most edges
      // near its collapses), ranked ahead all at once: the pushes below then find them ranked, and
      // the loop does not rank them one by one while the other threads wait.
      batch_.clear();
      for (const auto e : mesh.edges())
        if (!mesh.status(e).deleted() && !keeps_guess(e) && ahead_->needs_rank(e)) batch_.push_back(e.idx());
      if (!batch_.empty()) {
        ahead_->begin(batch_);
        ahead_->end();
      }
    }
    for (const auto e : mesh.edges()) {
      if (mesh.status(e).deleted()) continue;
      parked_[e.idx()] = 0;
      if (first == nullptr) {
        // An edge still on its first guess keeps it: ranking it now would rank every edge that no
        // earlier level came to (most of a large mesh after its first level).
        if (keeps_guess(e))
          set_key(e.idx(), last_priority_[e.idx()]);
        else
          push(e);
        continue;
      }
      queue(e, (*first)[e.idx()], /*guess=*/true);
    }
  }
  // Whether edge e's key is still its first guess (never ranked since), a legal one.
  bool keeps_guess(EdgeHandle e) const { return guessed_[e.idx()] && last_priority_[e.idx()] >= 0.0f; }

  // Ranks the edge and queues it.
  void push(EdgeHandle e) {
    MeshT& mesh = Base::mesh();
    queue(e, priority_->collapse_priority(CollapseInfo(mesh, mesh.halfedge_handle(e, 0))), /*guess=*/false);
  }
  // Queues the edge with this cost (a ranking, or a guess), or parks it when negative (illegal).
  void queue(EdgeHandle e, float cost, bool guess) {
    last_priority_[e.idx()] = cost;
    guessed_[e.idx()] = guess;
    if (cost >= 0.0f)
      set_key(e.idx(), cost);
    else
      parked_[e.idx()] = 1;
  }

  // Re-queues an edge whose endpoints changed without solving it: its key is its last cost (or
  // `floor`, the cost just paid, when it had none or was illegal); the pop re-ranks it.
  void push_stale(EdgeHandle e, float floor) {
    parked_[e.idx()] = 0;
    const float last = last_priority_[e.idx()];
    set_key(e.idx(), last >= floor ? last : floor);
  }

  // Picks a direction OpenMesh accepts topologically (the merged vertex is the same either way),
  // then asks every legality module.
  // Returns the halfedge to collapse, or an invalid handle when the edge may not collapse now.
  typename MeshT::HalfedgeHandle legal_direction(EdgeHandle e) {
    MeshT& mesh = Base::mesh();
    for (int side = 0; side < 2; ++side) {
      const auto heh = mesh.halfedge_handle(e, side);
      CollapseInfo ci(mesh, heh);
      if (!Base::is_collapse_legal(ci)) continue;
      for (Module* m : legality_)
        if (m->collapse_priority(ci) < 0.0f) return typename MeshT::HalfedgeHandle();
      return heh;
    }
    return typename MeshT::HalfedgeHandle();
  }

  void requeue_around(typename MeshT::VertexHandle v1, float cost_paid) {
    MeshT& mesh = Base::mesh();
    for (const auto heh : mesh.voh_range(v1)) push_stale(mesh.edge_handle(heh), cost_paid);
    for (const auto r : mesh.vv_range(v1)) {
      for (const auto heh : mesh.voh_range(r)) {
        const auto e = mesh.edge_handle(heh);
        if (parked_[e.idx()] && mesh.to_vertex_handle(heh) != v1) {
          parked_[e.idx()] = 0;
          push(e);
        }
      }
    }
  }

  std::vector<Module*> modules_;
  Module* priority_ = nullptr;
  std::vector<Module*> legality_;
  std::vector<Node> heap_;
  std::vector<int> heap_position_;  // per edge: its place in heap_, -1 when not in it
  std::vector<char> parked_;
  std::vector<float> last_priority_;  // the cost of each edge when last ranked (negative: illegal)
  std::vector<char> guessed_;         // per edge: last_priority_ is its first key, not a ranking
  const std::vector<float>* first_keys_ = nullptr;
  RankAhead* ahead_ = nullptr;
  std::size_t batch_size_ = 0;
  std::vector<int> batch_;  // scratch of rank_ahead
  std::vector<std::size_t> frontier_;
  std::vector<int> touched_;  // scratch of stop_ahead_unless_touched
  bool ranking_ahead_ = false;
  std::size_t n_faces_ = 0;
  std::size_t n_collapses_ = 0;
  bool started_ = false;
};

}  // namespace skinlod
