#include "mesh_compare.hpp"

#include <algorithm>
#include <cmath>
#include <random>
#include <stdexcept>
#include <string>

#include "swept/swept_surface.hpp"

namespace swept::mesh {

SurfaceDistance surfaceDistance(const TriangleMesh& from,
                                const std::function<double(const Eigen::Vector3d&)>& unsigned_distance, int64_t samples,
                                uint64_t seed) {
  if (samples <= 0) throw std::invalid_argument("surfaceDistance: expected samples > 0, got " + std::to_string(samples));
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  const auto points = sampleSurface(from, samples, [&] { return uniform(rng); });
  SurfaceDistance d;
  d.samples = samples;
  for (const auto& p : points) {
    const double distance = std::abs(unsigned_distance(p));
    d.mean += distance;
    d.max = std::max(d.max, distance);
  }
  d.mean /= static_cast<double>(samples);
  return d;
}

}  // namespace swept::mesh
