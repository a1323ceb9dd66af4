#include "skinlod/posed_flips.hh"

#include "skinlod/pose_kernel.hh"

#include <cmath>

namespace skinlod {

namespace {

// Restrict-qualified runs, so that the loop over poses vectorises.
SKINLOD_POSE_KERNEL void flips_kernel(const double* __restrict ax, const double* __restrict ay,
                                      const double* __restrict az, const double* __restrict bx,
                                      const double* __restrict by, const double* __restrict bz,
                                      const double* __restrict cx, const double* __restrict cy,
                                      const double* __restrict cz, const double* __restrict px,
                                      const double* __restrict py, const double* __restrict pz,
                                      const double* __restrict qx, const double* __restrict qy,
                                      const double* __restrict qz, const double* __restrict rx,
                                      const double* __restrict ry, const double* __restrict rz, double min_area2,
                                      double min_cos, int n, unsigned char* __restrict flags) {
  for (int j = 0; j < n; ++j) {
    // Before: (b - a) x (c - a); after: (q - p) x (r - p) (OpenMesh's cross product and norms).
    const double u0 = bx[j] - ax[j], u1 = by[j] - ay[j], u2 = bz[j] - az[j];
    const double v0 = cx[j] - ax[j], v1 = cy[j] - ay[j], v2 = cz[j] - az[j];
    const double n0 = u1 * v2 - u2 * v1, n1 = u2 * v0 - u0 * v2, n2 = u0 * v1 - u1 * v0;
    const double s0 = qx[j] - px[j], s1 = qy[j] - py[j], s2 = qz[j] - pz[j];
    const double t0 = rx[j] - px[j], t1 = ry[j] - py[j], t2 = rz[j] - pz[j];
    const double m0 = s1 * t2 - s2 * t1, m1 = s2 * t0 - s0 * t2, m2 = s0 * t1 - s1 * t0;
    const double before = n0 * n0 + n1 * n1 + n2 * n2;
    const double after = m0 * m0 + m1 * m1 + m2 * m2;
    const double d = n0 * m0 + n1 * m1 + n2 * m2;
    const bool tested = (before > min_area2) & (before > 0.0);
    const bool crushed = !(after > 1e-24 * before);
    const bool turned = d <= min_cos * std::sqrt(before * after);
    flags[j] = static_cast<unsigned char>(tested & (crushed | turned));
  }
}

}  // namespace

void posed_flips(const double* const corner[9], const double* const moved[9], double min_area2, double min_cos,
                 int n, unsigned char* flags) {
  flips_kernel(corner[0], corner[1], corner[2], corner[3], corner[4], corner[5], corner[6], corner[7], corner[8],
               moved[0], moved[1], moved[2], moved[3], moved[4], moved[5], moved[6], moved[7], moved[8], min_area2,
               min_cos, n, flags);
}

}  // namespace skinlod
