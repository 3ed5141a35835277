#pragma once
// Distance from one surface to another, one direction at a time: points drawn uniformly by area on
// the `from` mesh, each measured with a distance function of the other surface (its exact SDF, or
// a mesh's point-to-triangle distance). Run it both ways for the symmetric picture.
#include <cstdint>
#include <functional>

#include <Eigen/Core>

#include "swept/geometry.hpp"

namespace swept::mesh {

struct SurfaceDistance {
  double mean = 0;  ///< m
  double max = 0;   ///< m, over the samples (a lower bound of the one-sided Hausdorff distance)
  int64_t samples = 0;
};

/// `unsigned_distance` returns the distance (>= 0, m) from a point to the other surface; a
/// negative value (a signed SDF) is taken by its magnitude. Deterministic in `seed`. Throws
/// std::invalid_argument for samples <= 0 or a mesh without area.
SurfaceDistance surfaceDistance(const TriangleMesh& from,
                                const std::function<double(const Eigen::Vector3d&)>& unsigned_distance, int64_t samples,
                                uint64_t seed);

}  // namespace swept::mesh
