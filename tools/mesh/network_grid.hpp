#pragma once
// A network's SDF for one motion sampled on a grid: all grid corners as one point cloud against
// the one motion, evaluated in batches by a CpuEvaluator (EvaluateOptions::all_distances).
#include <cstdint>
#include <functional>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "swept/cpu_evaluator.hpp"
#include "swept/swept_bound.hpp"
#include "swept/swept_surface.hpp"

namespace swept::mesh {

/// Called after each batch with the corners done so far and the total.
using GridProgress = std::function<void(int64_t done, int64_t total)>;

/// Fills SdfGrid::covering(box, cell) with the network's distance (m) for the motion (q0, q1).
/// Throws std::invalid_argument for a bad cell or box, a batch < 1, or q0/q1 of the wrong length.
/// A network with a bound input needs `bound`, the motion's prepared bound (SweptBound::forNetwork).
SdfGrid networkGrid(CpuEvaluator& evaluator, const Eigen::VectorXd& q0, const Eigen::VectorXd& q1,
                    const Eigen::AlignedBox3d& box, double cell, int64_t batch = 65536, const GridProgress& progress = {},
                    const SweptBoundMotion* bound = nullptr);

}  // namespace swept::mesh
