// Arrays -> OpenMesh TriMesh. Real character meshes are often non-manifold; every face survives by
// duplicating the vertices OpenMesh refuses, and the repairs are counted.
#pragma once

#include "skinlod/types.hh"

#include <cstdint>
#include <vector>

namespace skinlod {

struct MeshBuildReport {
  int split_vertices = 0;         // extra copies made so that non-manifold faces could be added
  int degenerate_faces = 0;       // repeated corner index or exactly zero area: removed
  int duplicate_faces = 0;        // same three vertices in the same winding as an earlier face: removed
  int unreferenced_vertices = 0;  // used by no face: left out
};

struct BuiltMesh {
  Mesh mesh;
  std::vector<int> source_vertex;  // per mesh vertex: the input vertex it copies
  std::vector<int> source_face;    // per mesh face: the input face
  std::vector<int> primary_vertex; // per input vertex: its first mesh vertex, or -1 if unreferenced
  MeshBuildReport report;
};

// vertices: (nv, 3) row-major; faces: (nf, 3) row-major indices into vertices (checked).
BuiltMesh build_mesh(const double* vertices, std::size_t nv, const std::int64_t* faces, std::size_t nf);

}  // namespace skinlod
