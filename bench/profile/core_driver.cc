// The C++ core on an input dumped by dump_input.py: core_driver INPUT TARGET [TARGET...]
// (a target > 1 is a face count, else a ratio; THREADS=n sets the threads of the first solves).
// Prints the time, the solve and round counts and an FNV-1a digest of every level's arrays, which
// must not change with THREADS or between runs.
#include "skinlod/simplify.hh"
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <vector>
using namespace skinlod;
template <class T>
std::vector<T> rd(std::ifstream& f, std::size_t n) {
  std::vector<T> v(n);
  f.read(reinterpret_cast<char*>(v.data()), static_cast<std::streamsize>(n * sizeof(T)));
  return v;
}
int main(int argc, char** argv) {
  if (argc < 3) {
    fprintf(stderr, "usage: core_driver INPUT TARGET [TARGET...]\n");
    return 2;
  }
  std::ifstream f(argv[1], std::ios::binary);
  if (!f) {
    fprintf(stderr, "core_driver: cannot read %s\n", argv[1]);
    return 1;
  }
  auto h = rd<std::int64_t>(f, 5);
  auto V = rd<double>(f, h[0] * 3);
  auto F = rd<std::int64_t>(f, h[1] * 3);
  auto J = rd<std::int64_t>(f, h[0] * h[2]);
  auto W = rd<double>(f, h[0] * h[2]);
  SkinnedMeshInput in;
  in.vertices = V.data();
  in.n_vertices = h[0];
  in.faces = F.data();
  in.n_faces = h[1];
  in.joints = J.data();
  in.weights = W.data();
  in.influences = h[2];
  in.poses.n_poses = h[3];
  in.poses.n_bones = h[4];
  in.poses.data = rd<double>(f, h[3] * h[4] * 12);
  std::vector<std::size_t> targets;
  for (int i = 2; i < argc; ++i) {
    const double t = atof(argv[i]);
    targets.push_back(t > 1 ? static_cast<std::size_t>(t) : static_cast<std::size_t>(t * h[1] + 0.5));
  }
  SimplifyParams p;
  p.threads = getenv("THREADS") ? atoi(getenv("THREADS")) : 0;
  SimplifyReport rep;
  auto t0 = std::chrono::steady_clock::now();
  auto levels = simplify(in, targets, p, {}, &rep);
  double dt = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  unsigned long long digest = 1469598103934665603ull;
  auto mix = [&](const void* d, std::size_t n) {
    auto* c = static_cast<const unsigned char*>(d);
    for (std::size_t i = 0; i < n; ++i) {
      digest ^= c[i];
      digest *= 1099511628211ull;
    }
  };
  for (auto& l : levels) {
    mix(l.vertices.data(), l.vertices.size() * 8);
    mix(l.faces.data(), l.faces.size() * 8);
    mix(l.joints.data(), l.joints.size() * 8);
    mix(l.weights.data(), l.weights.size() * 8);
  }
  printf("seconds %.3f setup %.3f decimate %.3f solves %zu rounds %zu collapses %zu faces %zu digest %016llx\n", dt,
         rep.seconds_setup, rep.seconds_decimate, rep.solves, rep.rounds, rep.collapses,
         levels.empty() ? std::size_t(0) : levels.back().faces.size() / 3, digest);
  return 0;
}
