#pragma once
// The exact side of sweptd: FCL checkers built once per uploaded scene (one per robot the loaded
// models are for), and FindFirstFree through GccNn (the paper's Algorithm 1). GccNn sees one
// evaluator; a composite may mix linear and spline segments, which different models evaluate, so
// SegmentRouter sends each row to its segment's model.
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "config.hpp"
#include "swept/evaluator.hpp"
#include "swept/exact_checker.hpp"
#include "swept/robot_model.hpp"
#include "swept_client/messages.hpp"

namespace swept::service {

struct ServiceScene;

/// An uploaded scene's exact checkers. Used by the one worker thread only (ExactChecker is not
/// thread-safe), so a const ServiceScene may hold it.
struct SceneCheckers {
  std::vector<std::pair<const RobotModel*, std::unique_ptr<ExactChecker>>> checkers;
  uint64_t bytes_estimate = 0;
  ExactChecker* forRobot(const RobotModel* robot) const;
};

/// Builds checkers for `robots` when the scene has exact geometry (boxes/meshes, or the cloud
/// with cloud_for_exact), else returns null. Throws std::invalid_argument for geometry FCL cannot
/// use, or both boxes/meshes and cloud_for_exact at once.
std::shared_ptr<SceneCheckers> buildCheckers(const ServiceScene& scene, const std::vector<const RobotModel*>& robots,
                                             const ExactConfig& config);

/// Routes each row of a batch to the evaluator of its segment's model (rows in networkRows order).
class SegmentRouter final : public ClearanceEvaluator {
 public:
  explicit SegmentRouter(std::vector<ClearanceEvaluator*> row_evaluator) : row_evaluator_(std::move(row_evaluator)) {}
  EvaluateResult evaluate(const PointCloud& points, const MotionBatch& motions, const EvaluateOptions& options = {}) override;
  std::string name() const override;

 private:
  std::vector<ClearanceEvaluator*> row_evaluator_;
};

ExactCheckerOptions checkerOptions(const ExactConfig& config);
/// "fcl 0.7, discrete 200 steps, detailed robot": what Info reports.
std::string describeExact(const ExactConfig& config);

}  // namespace swept::service
