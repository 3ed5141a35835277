#pragma once
// The exact side of sweptd: FCL checkers built once per uploaded scene (one per robot the loaded
// models are for). ServiceCore::findFirstFree runs the paper's Algorithm 1 with them.
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "config.hpp"
#include "swept/evaluator.hpp"
#include "swept/exact_checker.hpp"
#include "swept/robot_model.hpp"
#include "swept_client/messages.hpp"

namespace swept::service {

struct ServiceScene;

/// An uploaded scene's exact checkers. ExactChecker is not thread-safe: a worker locks a checker's
/// mutex while it uses it (requests on other scenes run beside it), so a const ServiceScene may
/// hold them.
struct SceneCheckers {
  struct Checker {
    const RobotModel* robot = nullptr;
    std::unique_ptr<ExactChecker> checker;
    mutable std::mutex mutex;
  };
  std::vector<std::unique_ptr<Checker>> checkers;
  uint64_t bytes_estimate = 0;
  const Checker* forRobot(const RobotModel* robot) const;
};

/// Builds checkers for `robots` when the scene has exact geometry (boxes/meshes, or the cloud
/// with cloud_for_exact), else returns null. Throws std::invalid_argument for geometry FCL cannot
/// use, or both boxes/meshes and cloud_for_exact at once.
std::shared_ptr<SceneCheckers> buildCheckers(const ServiceScene& scene, const std::vector<const RobotModel*>& robots,
                                             const ExactConfig& config);

ExactCheckerOptions checkerOptions(const ExactConfig& config);
/// "fcl 0.7, discrete 200 steps, detailed robot": what Info reports.
std::string describeExact(const ExactConfig& config);

}  // namespace swept::service
