// OpenMesh's stock DecimaterT + ModQuadricT on the rest mesh: the reference the benchmarks time
// the skinned decimater against (same mesh type, same build, same target).
#pragma once

#include <cstdint>
#include <vector>

namespace skinlod {

struct StockResult {
  std::vector<double> vertices;     // (n', 3)
  std::vector<std::int64_t> faces;  // (m', 3)
  std::size_t collapses = 0;
  double seconds_decimate = 0.0;    // DecimaterT::decimate_to_faces alone
};

StockResult stock_decimate(const double* vertices, std::size_t nv, const std::int64_t* faces,
                           std::size_t nf, std::size_t target_faces);

}  // namespace skinlod
