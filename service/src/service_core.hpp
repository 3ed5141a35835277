#pragma once
// ServiceCore: what sweptd does with a request, without DDS: the loaded models and their
// evaluators, the scene cache, validation of everything a client sends, and the answers. The
// daemon (daemon.hpp) feeds it from the DDS queue with its worker threads; tests call it directly.
// It links without DDS (CMake target swept_service_core).
//
// One path from the wire to the engine: a request's motions are validated and converted once,
// into the library's Motion (resolve()); the network's rows are those of networkRows (gcc_nn.hpp),
// and planRows() is the one place that groups them by model. Evaluate answers from those
// predictions; FindFirstFree runs algorithm1 (the paper's Algorithm 1, gcc_nn.hpp) over them with
// the scene's exact checker.
//
// Validation happens here, once, at the edge: every bad input becomes an error answer whose message
// names the field (motion 3 segment 1 q0[2] ...), what was expected and what came; nothing a client
// sends can throw out of handle() or change another client's state.
//
// Threads: handle() may be called from several threads at once. Each call borrows one evaluator set
// (one evaluator per model: oneDNN primitives and Vulkan queues are not shared between threads)
// from a pool of `workers` sets (one on the Vulkan backend: one device queue), and locks the scene's
// exact checker while it uses it (ExactChecker is not thread-safe); the scene cache is shared.
//
// Batching (issue 13, the Vulkan backend's one device queue): handleBatch() serves several calls
// (of different clients) at once: each Evaluate and FindFirstFree is prepared (scene looked up,
// motions resolved, bounds prepared) in order, the network work of all of them runs in one
// ClearanceEvaluator::evaluateGroups() call per model (VkEngine: one submission for the batch),
// then each is answered. handle() is the same path with a batch of one, so a request's answer in
// a batch is the answer it gets alone.
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "config.hpp"
#include "scene_cache.hpp"
#include "swept/evaluator.hpp"
#include "swept/motion.hpp"
#include "swept/network.hpp"
#include "swept/collision_witness.hpp"
#include "swept/robot_model.hpp"
#include "swept/swept_bound.hpp"
#include "swept_client/messages.hpp"

namespace swept::service {

struct LoadedModel {
  ModelConfig config;
  std::shared_ptr<const RobotModel> robot;
  MotionType type = MotionType::Linear;
  NetworkInfo info;
  int dof = 0;
  ModelInfoAnswer description;
  /// Culling (config cull): the robot's bound, shared by every model of that robot and every worker
  /// (SweptBound's queries are const and hold no scratch); null when culling is off. For a network
  /// with a bound input (bound_input below) it is the network's own bound, culling or not.
  std::shared_ptr<const SweptBound> bound;
  /// The robot's collision witness (config cull.witness, with settling), shared like the bound.
  std::shared_ptr<const CollisionWitness> witness;
  bool bound_input = false;  ///< the network takes the bound as an input (issue 12)
  /// cap - margin (m): the file's measured p99 error, or cull.allowance_m when it records none.
  double cull_allowance_m = 0;
  std::string allowance_source;  ///< "test_p99_mm of the training record" or "cull.allowance_m"
  /// FindFirstFree's first-loop slack (m): cull.first_loop_slack_m when the config names it, else
  /// the one the file records (recordedFirstLoopSlack), else cull.first_loop_slack_m's default.
  double first_loop_slack_m = 0;
  std::string slack_source;  ///< where first_loop_slack_m came from, for Info's device line
};

/// What culling saved since start, over every Evaluate and FindFirstFree (network rows x points).
struct CullCounters {
  int64_t offered_pairs = 0;  ///< (point, row) pairs the requests asked about
  int64_t network_pairs = 0;  ///< of those, the pairs the network evaluated
  int64_t culled_rows = 0;    ///< rows whose every point was culled (no network work at all)
};

/// What batching did since start (handleBatch): network submissions shared by several requests.
struct BatchCounters {
  int64_t batches = 0;   ///< network runs of handleBatch (each one evaluateGroups per model)
  int64_t requests = 0;  ///< requests whose network work ran in them
  int64_t largest = 0;   ///< most requests in one
};

/// A request's motions after validation: the library's motions and, for each network row
/// (networkRows order: motion by motion, segment by segment), its motion, segment and model.
struct ResolvedMotions {
  std::vector<Motion> motions;
  std::vector<int> row_motion, row_segment, row_model;
  const RobotModel* robot = nullptr;  ///< of every motion (one robot per request)
};

class ServiceCore {
 public:
  /// Loads every model of the config (robot, network file, `workers` evaluators on the configured
  /// backend). Throws std::invalid_argument naming the file that cannot be used.
  explicit ServiceCore(DaemonConfig config);
  ~ServiceCore();

  /// Serves one call for `client`. Never throws: errors become the answer's status. Safe to call
  /// from several threads at once.
  Answer handle(const std::string& client, const Call& call);
  /// One call of a batch: `client` and `call` must outlive handleBatch().
  struct BatchItem {
    const std::string* client;
    const Call* call;
  };
  /// Serves `items` together, answers in their order, each what handle() would answer it called
  /// for the items one after another (a Scene call between two Evaluates is seen by the second
  /// only). The network part of the Evaluates and FindFirstFrees runs together, in groups of at
  /// most limits.batch_pairs (point, row) pairs; one request's error (bad input, a refused batch
  /// size, a device fault) is its own answer and never another's. Never throws.
  std::vector<Answer> handleBatch(const std::vector<BatchItem>& items);
  /// Requests the daemon's worker gives handleBatch at once: limits.batch_requests on the Vulkan
  /// backend (one device queue), 1 on the CPU backend (its workers run requests side by side).
  int batchLimit() const { return batch_limit_; }
  BatchCounters batchCounters() const;
  /// Models, device and scene cache; the daemon adds its queue figures.
  InfoAnswer info() const;

  const DaemonConfig& config() const { return config_; }
  const std::vector<LoadedModel>& models() const { return models_; }
  const SceneCache& scenes() const { return scenes_; }
  bool culling() const { return config_.cull.enabled; }
  /// Whether FindFirstFree settles (CullConfig::settle): culling on, and every model's evaluator
  /// acts on EvaluateOptions::settle_below.
  bool settlesFindFree() const;
  /// Evaluate's cap for model `index`: cull.cap_m + the model's allowance (m).
  float evaluateCap(int index) const;
  CullCounters cullCounters() const;
  /// Evaluator sets, i.e. requests whose network part runs at once (config workers; 1 on Vulkan).
  int workers() const { return static_cast<int>(evaluators_.size()); }

  /// Validates `motions` for a request naming `model` (empty: by segment type) and converts them,
  /// once. Throws std::invalid_argument (NotFoundError, LimitError) naming the motion, segment and
  /// field.
  ResolvedMotions resolve(const std::vector<MotionSpec>& motions, const std::string& model) const;

 private:
  bool witnesses_on_ = false;  ///< some robot has a collision witness (cull.witness, settling)
  using EvaluatorSet = std::vector<std::unique_ptr<ClearanceEvaluator>>;  // one per model
  class EvaluatorLease;
  struct NetworkJob;
  struct Pending;

  SceneAnswer scene(const std::string& client, const SceneCall& call);
  /// An Evaluate or FindFirstFree up to its network work: scene, validation, rows and bounds.
  /// Throws what the request's answer must say.
  void prepare(Pending& p) const;
  /// Its answer from the network's predictions (FindFirstFree: algorithm1 with the exact checker;
  /// settling, algorithm1Lazy with the network called here, motion by motion).
  Answer finish(Pending& p);
  std::shared_ptr<const ServiceScene> sceneOf(const std::string& client, const std::string& id) const;
  /// The network rows of `resolved`, each for its segment's model, and their bounds. With culling
  /// on, row r's prediction is min(cap_of_model(row_model[r]), the network over the points the
  /// bound keeps) and its point -1 when every point was culled. Bounds are refined only near the
  /// scene's cloud (its CloudIndex) when culling: farther than every cap of the bound's models;
  /// with `settle` (a settled call on evaluators that settle) refined on demand, cell by cell
  /// (SweptBound::Refinement::OnDemand). With `row_paths` (one per row of `resolved`, null for a
  /// row whose path is infeasible) the bounds are prepared on those paths instead of new ones: the
  /// paths FindFirstFree made for its collision witnesses, which must be what Path::tryMake makes
  /// for each row's segment with the default PathOptions (as SweptBound::prepareRows does).
  NetworkJob planRows(const ResolvedMotions& resolved, const ServiceScene& scene,
                      const std::function<float(int)>& cap_of_model, bool settle = false,
                      const std::vector<const Path*>* row_paths = nullptr) const;
  /// The predictions of every job, on one evaluator set: per model one evaluateGroups() call for
  /// all jobs (one evaluate() for a single job). A job's failure is stored in it, not thrown.
  void runJobs(const std::vector<NetworkJob*>& jobs);

  DaemonConfig config_;
  std::vector<LoadedModel> models_;
  std::string device_;
  std::vector<EvaluatorSet> evaluators_;
  std::mutex pool_mutex_;
  std::condition_variable pool_cv_;
  std::vector<EvaluatorSet*> idle_;
  SceneCache scenes_;
  std::chrono::steady_clock::time_point started_;
  std::atomic<int64_t> offered_pairs_{0}, network_pairs_{0}, culled_rows_{0};
  int batch_limit_ = 1;
  mutable std::mutex batch_mutex_;
  BatchCounters batch_counters_;
};

}  // namespace swept::service
