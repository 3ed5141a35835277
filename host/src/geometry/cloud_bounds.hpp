#pragma once
// The bounding box of a point cloud, every point checked finite: what CloudIndex and
// CollisionWitness::Grid both need before they lay a grid over the cloud. Internal to
// host/src/geometry. Eigen's AlignedBox::extend would do the box, but not the per-point error that
// names the bad point.
#include <limits>
#include <stdexcept>
#include <string>

#include <Eigen/Core>

#include "swept/evaluator.hpp"

namespace swept::detail {

/// Throws std::invalid_argument "<who>: point i is not finite" for the first non-finite point.
inline void finiteCloudBounds(const PointCloud& cloud, const char* who, Eigen::Vector3d& lo, Eigen::Vector3d& hi) {
  lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
  hi = -lo;
  for (Eigen::Index i = 0; i < cloud.rows(); ++i) {
    if (!cloud.row(i).allFinite())
      throw std::invalid_argument(std::string(who) + ": point " + std::to_string(i) + " is not finite");
    const Eigen::Vector3d p = cloud.row(i).cast<double>().transpose();
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
}

}  // namespace swept::detail
