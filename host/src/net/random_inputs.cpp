#include "swept/random_inputs.hpp"

#include <random>
#include <stdexcept>
#include <string>

namespace swept {

PointCloud randomCloud(int n, uint64_t seed, const Eigen::Vector3f& lo, const Eigen::Vector3f& hi) {
  if (n < 0) throw std::invalid_argument("randomCloud: expected n >= 0 points, got " + std::to_string(n));
  if (!(lo.array() <= hi.array()).all()) throw std::invalid_argument("randomCloud: expected lo <= hi on every axis");
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<float> x(lo.x(), hi.x()), y(lo.y(), hi.y()), z(lo.z(), hi.z());
  PointCloud p(n, 3);
  for (int i = 0; i < n; ++i) {
    p(i, 0) = x(rng);
    p(i, 1) = y(rng);
    p(i, 2) = z(rng);
  }
  return p;
}

MotionBatch randomMotions(int k, int dof, uint64_t seed, float range) {
  if (k < 0 || dof < 1) {
    throw std::invalid_argument("randomMotions: expected k >= 0 motions of dof >= 1 joints, got k = " + std::to_string(k) +
                                ", dof = " + std::to_string(dof));
  }
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<float> q(-range, range);
  MotionBatch m(k, 2 * dof);
  for (Eigen::Index i = 0; i < m.size(); ++i) m.data()[i] = q(rng);
  return m;
}

}  // namespace swept
