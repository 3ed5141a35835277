#pragma once
// Random evaluator inputs, the one generator that the parity tests and the benches share (the bench
// used to copy the tests' by hand). The same arguments give the same bytes (std::mt19937_64 and
// std::uniform_real_distribution<float> over libstdc++, drawn in row order).
#include <cstdint>

#include <Eigen/Core>

#include "swept/evaluator.hpp"

namespace swept {

/// n points p_WQ uniform in the box [lo, hi] (m), drawn x, y, z per point. The default box is the
/// box world's volume: x, y in +-1 m, z in 0..1.5 m.
PointCloud randomCloud(int n, uint64_t seed, const Eigen::Vector3f& lo = Eigen::Vector3f(-1.0f, -1.0f, 0.0f),
                       const Eigen::Vector3f& hi = Eigen::Vector3f(1.0f, 1.0f, 1.5f));

/// k motion rows (q0[dof], q1[dof]), every value uniform in +-range (rad; 3 rad is about the KR6's
/// joint ranges). Not checked against any robot's limits: for evaluators, not for paths.
MotionBatch randomMotions(int k, int dof, uint64_t seed, float range = 3.0f);

}  // namespace swept
