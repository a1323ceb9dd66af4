#include "skinlod/mesh_build.hh"

#include <OpenMesh/Core/System/omstream.hh>

#include <algorithm>
#include <unordered_set>

namespace skinlod {

namespace {

struct TripleHash {
  std::size_t operator()(const std::array<int, 3>& t) const {
    std::size_t h = static_cast<std::size_t>(t[0]) * 73856093u;
    h ^= static_cast<std::size_t>(t[1]) * 19349663u + (h << 6);
    h ^= static_cast<std::size_t>(t[2]) * 83492791u + (h >> 2);
    return h;
  }
};

// OpenMesh reports refused faces on its error stream; the builder handles them, so mute it.
struct MuteOpenMeshErrors {
  bool was_enabled = ::omerr().is_enabled();
  MuteOpenMeshErrors() { ::omerr().disable(); }
  ~MuteOpenMeshErrors() {
    if (was_enabled) ::omerr().enable();
  }
};

}  // namespace

BuiltMesh build_mesh(const double* V, std::size_t nv, const std::int64_t* F, std::size_t nf) {
  BuiltMesh out;
  Mesh& mesh = out.mesh;
  MuteOpenMeshErrors mute;

  OpenMesh::VPropHandleT<int> source_v;
  OpenMesh::VPropHandleT<bool> is_primary;
  OpenMesh::FPropHandleT<int> source_f;
  mesh.add_property(source_v);
  mesh.add_property(is_primary);
  mesh.add_property(source_f);

  std::vector<Mesh::VertexHandle> primary(nv);
  std::vector<std::vector<Mesh::VertexHandle>> copies(nv);
  std::vector<Mesh::VertexHandle> spare;  // fresh vertices from failed attempts, reused

  auto point = [&](std::int64_t i) { return Vec3(V[3 * i], V[3 * i + 1], V[3 * i + 2]); };
  auto fresh_vertex = [&](int i) {
    Mesh::VertexHandle h;
    if (!spare.empty()) {
      h = spare.back();
      spare.pop_back();
      mesh.set_point(h, point(i));
    } else {
      h = mesh.add_vertex(point(i));
    }
    mesh.property(source_v, h) = i;
    mesh.property(is_primary, h) = false;
    return h;
  };

  std::unordered_set<std::array<int, 3>, TripleHash> seen;
  seen.reserve(nf * 2);
  for (std::size_t f = 0; f < nf; ++f) {
    int c[3];
    for (int k = 0; k < 3; ++k) {
      const std::int64_t idx = F[3 * f + k];
      if (idx < 0 || static_cast<std::size_t>(idx) >= nv)
        throw InputError("faces[" + std::to_string(f) + "] refers to vertex " + std::to_string(idx) +
                         ", outside 0.." + std::to_string(nv - 1));
      c[k] = static_cast<int>(idx);
    }
    if (c[0] == c[1] || c[1] == c[2] || c[0] == c[2] ||
        ((point(c[1]) - point(c[0])) % (point(c[2]) - point(c[0]))).sqrnorm() == 0.0) {
      ++out.report.degenerate_faces;
      continue;
    }
    // Same corners in the same winding: a duplicate. The opposite winding is the back of a
    // double-sided card and is kept.
    const int first = static_cast<int>(std::min_element(c, c + 3) - c);
    const std::array<int, 3> key = {c[first], c[(first + 1) % 3], c[(first + 2) % 3]};
    if (!seen.insert(key).second) {
      ++out.report.duplicate_faces;
      continue;
    }
    for (int k = 0; k < 3; ++k)
      if (!primary[c[k]].is_valid()) {
        primary[c[k]] = fresh_vertex(c[k]);
        mesh.property(is_primary, primary[c[k]]) = true;
      }

    Mesh::FaceHandle fh = mesh.add_face(primary[c[0]], primary[c[1]], primary[c[2]]);
    if (!fh.is_valid()) {
      // Non-manifold edge or vertex: attach the face through existing copies where possible,
      // else through fresh copies, fewest replaced corners first.
      for (int replaced = 1; replaced <= 3 && !fh.is_valid(); ++replaced) {
        for (int mask = 1; mask < 8 && !fh.is_valid(); ++mask) {
          if (__builtin_popcount(mask) != replaced) continue;
          // Each replaced corner tries its existing copies, then a fresh one.
          std::vector<Mesh::VertexHandle> options[3];
          for (int k = 0; k < 3; ++k) {
            if (mask & (1 << k)) {
              options[k] = copies[c[k]];
              options[k].push_back(Mesh::VertexHandle());  // fresh
            } else {
              options[k] = {primary[c[k]]};
            }
          }
          for (const auto& o0 : options[0]) {
            for (const auto& o1 : options[1]) {
              for (const auto& o2 : options[2]) {
                if (fh.is_valid()) break;
                Mesh::VertexHandle h[3] = {o0, o1, o2};
                bool made[3] = {false, false, false};
                for (int k = 0; k < 3; ++k)
                  if (!h[k].is_valid()) {
                    h[k] = fresh_vertex(c[k]);
                    made[k] = true;
                  }
                fh = mesh.add_face(h[0], h[1], h[2]);
                for (int k = 0; k < 3; ++k) {
                  if (!made[k]) continue;
                  if (fh.is_valid()) {
                    copies[c[k]].push_back(h[k]);
                    ++out.report.split_vertices;
                  } else {
                    spare.push_back(h[k]);
                  }
                }
              }
            }
          }
        }
      }
    }
    if (!fh.is_valid())  // three fresh corners always succeed
      throw std::logic_error("mesh_build: could not add face " + std::to_string(f));
    mesh.property(source_f, fh) = static_cast<int>(f);
  }

  for (std::size_t i = 0; i < nv; ++i) out.report.unreferenced_vertices += !primary[i].is_valid();
  if (!spare.empty()) {
    for (const auto& h : spare) mesh.delete_vertex(h, false);
    mesh.garbage_collection();
  }
  out.source_vertex.resize(mesh.n_vertices());
  out.primary_vertex.assign(nv, -1);
  for (const auto vh : mesh.vertices()) {
    const int src = mesh.property(source_v, vh);
    out.source_vertex[vh.idx()] = src;
    if (mesh.property(is_primary, vh)) out.primary_vertex[src] = vh.idx();
  }
  out.source_face.resize(mesh.n_faces());
  for (const auto fh : mesh.faces()) out.source_face[fh.idx()] = mesh.property(source_f, fh);
  mesh.remove_property(source_v);
  mesh.remove_property(is_primary);
  mesh.remove_property(source_f);
  return out;
}

}  // namespace skinlod
