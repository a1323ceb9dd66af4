// Attribute quadrics (Garland & Heckbert 1998, in the memory-efficient form of Hoppe 1999): the
// texture / colour error of a collapse, added to the per-pose geometric error.
//
// Every input face f carries, for each attribute channel j, the linear function of the rest position
// that reproduces its three corner values: s_fj(p) = g_fj . p + d_fj with the gradient g_fj in the
// face's plane. A WEDGE (a corner label of seams.hh: one attribute set of one vertex) accumulates,
// over the faces whose corners use it, the area-weighted squared deviation of those functions from
// the wedge's own value s_j:
//     Q(v, s) = sum_f w_f sum_j (g_fj . v + d_fj - s_j)^2,      w_f = P x rest area of f
// (P = the number of example poses, so that an attribute error weighs like a geometric error present
// in every pose). Hoppe's memory-efficient form stores it as
//     q  = sum_f w_f sum_j [g_fj; d_fj][g_fj; d_fj]^T   (a 10-number quadric of [v; 1], types.hh layout)
//     G_j = sum_f w_f g_fj,  D_j = sum_f w_f d_fj,  W_j = sum_f w_f      (per channel)
// so Q(v, s) = [v;1]^T q [v;1] - 2 sum_j s_j (G_j . v + D_j) + sum_j W_j s_j^2: 10 + 5c numbers per
// wedge. The geometric part is not repeated here (it is the per-pose quadrics of pose_quadrics.hh).
// For a fixed position the best value of each channel is linear in v, in closed form,
//     s_j*(v) = (G_j . v + D_j) / W_j,
// and the error left is again a quadric of the rest position (the REDUCED quadric)
//     min_s Q(v, s) = [v;1]^T (q - sum_j [G_j; D_j][G_j; D_j]^T / W_j) [v;1],
// which the vertex fit adds to its cost (and, optionally, to its position step). Quadrics of wedges
// that a collapse merges are summed; a channel no face gave a value to (W_j = 0) costs nothing.
#pragma once

#include "skinlod/types.hh"

#include <cmath>
#include <cstdint>
#include <vector>

namespace skinlod {

class AttributeQuadrics {
 public:
  int channels() const { return channels_; }
  bool active() const { return channels_ > 0; }
  int stride() const { return 10 + 5 * channels_; }

  void reset(int channels, std::size_t n_wedges) {
    channels_ = channels;
    data_.assign(n_wedges * static_cast<std::size_t>(stride()), 0.0);
    mixed_.assign(n_wedges, 0);
  }

  double* of(int wedge) { return &data_[static_cast<std::size_t>(wedge) * stride()]; }
  const double* of(int wedge) const { return &data_[static_cast<std::size_t>(wedge) * stride()]; }

  // The face with rest corners p[0..2] and values s[k][0..c-1] (NaN: no value for that channel),
  // weighted by w, into the quadrics of the wedges of its corners. Zero-area faces add nothing.
  void add_face(const Vec3 p[3], const double* const s[3], double w, const int wedge[3]) {
    const Vec3 e1 = p[1] - p[0], e2 = p[2] - p[0];
    const Vec3 n = e1 % e2;
    const double n2 = n.sqrnorm();
    if (!(n2 > 0.0) || !(w > 0.0)) return;
    const double weight = w * 0.5 * std::sqrt(n2);  // x area
    // Dual basis of the face plane: u1 . e1 = 1, u1 . e2 = 0; u2 . e1 = 0, u2 . e2 = 1.
    const Vec3 u1 = (e2 % n) / n2, u2 = (n % e1) / n2;
    for (int j = 0; j < channels_; ++j) {
      const double s0 = s[0][j], s1 = s[1][j], s2 = s[2][j];
      if (!std::isfinite(s0) || !std::isfinite(s1) || !std::isfinite(s2)) continue;
      const Vec3 g = (s1 - s0) * u1 + (s2 - s0) * u2;
      const double d = s0 - (g | p[0]);
      for (int k = 0; k < 3; ++k) {
        double* q = of(wedge[k]);
        add_plane(q, g, d, weight);
        double* c = q + 10 + 5 * j;
        c[0] += weight * g[0];
        c[1] += weight * g[1];
        c[2] += weight * g[2];
        c[3] += weight * d;
        c[4] += weight;
      }
    }
  }

  void scale(int wedge, double factor) {
    double* q = of(wedge);
    for (int i = 0; i < stride(); ++i) q[i] *= factor;
  }

  // into += from (a collapse merged wedge `from` into wedge `into`).
  void merge(int into, int from) {
    if (into == from) return;
    double* a = of(into);
    const double* b = of(from);
    for (int i = 0; i < stride(); ++i) a[i] += b[i];
    mixed_[into] |= mixed_[from];
  }

  // A wedge of a vertex that a collapse the full seam rules would not have made put where it is
  // (once the rules were relaxed, seams.hh Merge::mixes): its faces may span an attribute discontinuity
  // or lie off their chart. It still costs what it costs, but its optimal values are no value of
  // one chart, so optimal_values() says NaN for it.
  void mark_mixed(int wedge) { mixed_[wedge] = 1; }
  bool mixed(int wedge) const { return mixed_[wedge] != 0; }

  // out (10 numbers) += the reduced quadric of the full quadric q (stride() numbers).
  void add_reduced(const double* q, double* out) const {
    for (int i = 0; i < 10; ++i) out[i] += q[i];
    for (int j = 0; j < channels_; ++j) {
      const double* c = q + 10 + 5 * j;
      if (!(c[4] > 0.0)) continue;
      const double inv = 1.0 / c[4];
      int idx = 0;
      for (int r = 0; r < 4; ++r)
        for (int k = r; k < 4; ++k) out[idx++] -= inv * c[r] * c[k];
    }
  }

  // The best value of every channel of `wedge` at rest position v (NaN for a channel without a
  // value, and for a mixed wedge).
  void optimal_values(int wedge, const Vec3& v, double* values) const {
    const double* q = of(wedge);
    for (int j = 0; j < channels_; ++j) {
      if (mixed(wedge)) {
        values[j] = std::nan("");
        continue;
      }
      const double* c = q + 10 + 5 * j;
      values[j] = c[4] > 0.0 ? (c[0] * v[0] + c[1] * v[1] + c[2] * v[2] + c[3]) / c[4]
                             : std::nan("");
    }
  }

 private:
  // w * [g; d][g; d]^T into the upper triangle (types.hh layout).
  static void add_plane(double* q, const Vec3& g, double d, double w) {
    const double p[4] = {g[0], g[1], g[2], d};
    int idx = 0;
    for (int r = 0; r < 4; ++r)
      for (int c = r; c < 4; ++c) q[idx++] += w * p[r] * p[c];
  }

  int channels_ = 0;
  std::vector<double> data_;  // (wedges, stride)
  std::vector<char> mixed_;   // per wedge
};

}  // namespace skinlod
