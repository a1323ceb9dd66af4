#include "skinlod/stock_decimate.hh"

#include "skinlod/mesh_build.hh"

#include <OpenMesh/Tools/Decimater/DecimaterT.hh>
#include <OpenMesh/Tools/Decimater/ModQuadricT.hh>

#include <chrono>

namespace skinlod {

StockResult stock_decimate(const double* vertices, std::size_t nv, const std::int64_t* faces,
                           std::size_t nf, std::size_t target_faces) {
  BuiltMesh built = build_mesh(vertices, nv, faces, nf);
  Mesh& mesh = built.mesh;
  OpenMesh::Decimater::DecimaterT<Mesh> decimater(mesh);
  OpenMesh::Decimater::ModQuadricT<Mesh>::Handle quadric;
  decimater.add(quadric);
  decimater.module(quadric).unset_max_err();
  decimater.initialize();
  StockResult out;
  const auto t0 = std::chrono::steady_clock::now();
  out.collapses = decimater.decimate_to_faces(0, target_faces);
  out.seconds_decimate = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  mesh.garbage_collection();
  out.vertices.reserve(mesh.n_vertices() * 3);
  for (const auto vh : mesh.vertices())
    for (int k = 0; k < 3; ++k) out.vertices.push_back(mesh.point(vh)[k]);
  out.faces.reserve(mesh.n_faces() * 3);
  for (const auto fh : mesh.faces())
    for (const auto vh : mesh.fv_range(fh)) out.faces.push_back(vh.idx());
  return out;
}

}  // namespace skinlod
