#pragma once
// ServiceCore: what sweptd does with a request, without DDS: the loaded models and their
// evaluators, the scene cache, validation of everything a client sends, and the answers. The
// daemon (daemon.hpp) feeds it from the DDS queue; tests call it directly as well.
//
// Validation happens here, once, at the edge: every bad input becomes an error answer whose message
// names the field (motion 3 segment 1 q0[2] ...), what was expected and what came; nothing a client
// sends can throw out of handle() or change another client's state.
#include <chrono>
#include <memory>
#include <string>
#include <vector>

#include "config.hpp"
#include "scene_cache.hpp"
#include "swept/evaluator.hpp"
#include "swept/motion.hpp"
#include "swept/network.hpp"
#include "swept/robot_model.hpp"
#include "swept_client/messages.hpp"

namespace swept::service {

struct LoadedModel {
  ModelConfig config;
  std::shared_ptr<const RobotModel> robot;
  MotionType type = MotionType::Linear;
  NetworkInfo info;
  int dof = 0;
  std::unique_ptr<ClearanceEvaluator> evaluator;
  ModelInfoAnswer description;
};

class ServiceCore {
 public:
  /// Loads every model of the config (robot, network file, evaluator on the configured backend).
  /// Throws std::invalid_argument naming the file that cannot be used.
  explicit ServiceCore(DaemonConfig config);
  ~ServiceCore();

  /// Serves one call for `client`. Never throws: errors become the answer's status. Not
  /// reentrant (the daemon calls it from its one worker thread); info() may run beside it.
  Answer handle(const std::string& client, const Call& call);
  /// Models, device and scene cache; the daemon adds its queue figures.
  InfoAnswer info() const;

  const DaemonConfig& config() const { return config_; }
  const std::vector<LoadedModel>& models() const { return models_; }
  const SceneCache& scenes() const { return scenes_; }

 private:
  SceneAnswer scene(const std::string& client, const SceneCall& call);
  EvaluateAnswer evaluate(const std::string& client, const EvaluateCall& call);
  FindFreeAnswer findFirstFree(const std::string& client, const FindFreeCall& call);

  /// For each segment of each motion, the model that evaluates it (index into models_); throws
  /// std::invalid_argument / ModelNotFound for malformed motions or unknown models.
  std::vector<std::vector<int>> resolveMotions(const std::vector<MotionSpec>& motions, const std::string& model) const;

  DaemonConfig config_;
  std::vector<LoadedModel> models_;
  SceneCache scenes_;
  std::chrono::steady_clock::time_point started_;
};

/// The measured mean absolute error (m) recorded in a network file's training JSON, or -1.
double measuredMae(const std::string& training_json);

}  // namespace swept::service
