#include "network_grid.hpp"

#include <algorithm>
#include <stdexcept>
#include <string>

namespace swept::mesh {

SdfGrid networkGrid(CpuEvaluator& evaluator, const Eigen::VectorXd& q0, const Eigen::VectorXd& q1,
                    const Eigen::AlignedBox3d& box, double cell, int64_t batch, const GridProgress& progress,
                    const SweptBoundMotion* bound) {
  const int dof = evaluator.network().dof;
  if (q0.size() != dof || q1.size() != dof) {
    throw std::invalid_argument("networkGrid: expected q0 and q1 of " + std::to_string(dof) + " joints, got " +
                                std::to_string(q0.size()) + " and " + std::to_string(q1.size()));
  }
  if (batch < 1) throw std::invalid_argument("networkGrid: expected a batch >= 1, got " + std::to_string(batch));
  SdfGrid grid = SdfGrid::covering(box, cell);
  const int64_t total = grid.size();
  grid.values.resize(static_cast<size_t>(total));
  MotionBatch motion(1, 2 * dof);
  for (int a = 0; a < dof; ++a) {
    motion(0, a) = static_cast<float>(q0[a]);
    motion(0, dof + a) = static_cast<float>(q1[a]);
  }
  EvaluateOptions all{.all_distances = true};
  const std::vector<SweptBoundMotion> bounds = bound ? std::vector<SweptBoundMotion>{*bound} : std::vector<SweptBoundMotion>{};
  if (bound) all.bounds = &bounds;
  PointCloud points(std::min(batch, total), 3);
  for (int64_t start = 0; start < total; start += batch) {
    const int64_t n = std::min(batch, total - start);
    if (points.rows() != n) points.resize(n, 3);  // only the last batch is shorter
    for (int64_t r = 0; r < n; ++r) {
      const int64_t index = start + r;
      const int i = static_cast<int>(index % grid.corners[0]);
      const int j = static_cast<int>((index / grid.corners[0]) % grid.corners[1]);
      const int k = static_cast<int>(index / (static_cast<int64_t>(grid.corners[0]) * grid.corners[1]));
      points.row(r) = grid.point(i, j, k).cast<float>().transpose();
    }
    const EvaluateResult result = evaluator.evaluate(points, motion, all);
    std::copy(result.all.begin(), result.all.end(), grid.values.begin() + start);
    if (progress) progress(start + n, total);
  }
  return grid;
}

}  // namespace swept::mesh
