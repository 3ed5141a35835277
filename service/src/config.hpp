#pragma once
// sweptd's configuration: a JSON file (see service/README.md for every key), or the defaults
// that `sweptd` with no flags starts with. Unknown keys are errors, so that a typo never silently
// runs a cell with default limits.
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "swept_client/security.hpp"

namespace swept::service {

struct ModelConfig {
  std::string name;        ///< what requests call it; defaults to the file's stem
  std::string file;        ///< .safetensors
  std::string robot_urdf;  ///< the robot it was trained for
};

struct Limits {
  uint32_t points_per_scene = 200'000;
  uint32_t motions_per_request = 4096;
  uint32_t segments_per_motion = 64;
  uint32_t scenes = 64;                          ///< all clients together
  uint64_t scene_memory_bytes = 512ull << 20;    ///< all clients together
  uint32_t queue_depth = 256;                    ///< requests waiting, all clients
  uint32_t queue_per_client = 64;                ///< requests waiting, one client
  uint32_t default_timeout_ms = 10'000;          ///< deadline of a request that names none
  uint32_t max_timeout_ms = 600'000;
  /// Vulkan backend (one device queue): requests of different clients whose network work runs in
  /// one engine submission, at most this many (1: one at a time, no batching) ...
  uint32_t batch_requests = 16;
  /// ... and at most this many (point, network row) pairs together (a request larger alone runs alone).
  uint64_t batch_pairs = 16ull << 20;
};

struct DdsConfig {
  uint32_t domain = 0;
  std::string partition = "swept";
  /// DDS Security (authentication, access control, encryption); off when empty, and sweptd then
  /// logs a warning at start (service/README.md, "Security").
  DdsSecurityFiles security;
  /// Cyclone drops a received sample larger than this before reassembling it (MaxSampleSize), so
  /// that an oversize scene costs neither memory nor deserialisation.
  uint32_t max_message_mb = 64;
};

/// How FindFirstFree's exact checker works (swept/exact_checker.hpp).
struct ExactConfig {
  std::string mode = "discrete";           ///< "discrete" (clearance at steps), "decision", "certified"
  std::string robot_geometry = "detailed";  ///< "detailed" or "convex"
  int steps = 200;                          ///< the paper's discretization
};

/// Culling (issue 11, swept/swept_bound.hpp): the network skips every (point, motion) pair whose
/// certified lower bound of the distance to the swept volume is >= a cap (service/README.md,
/// "Culling"). Evaluate: cap = cap_m + the model's allowance. FindFirstFree: cap = margin + allowance.
/// The allowance is the model's measured p99 error (test_p99_mm of the network file's training
/// record), allowance_m when the file records none.
struct CullConfig {
  bool enabled = true;
  /// FindFirstFree with culling on an evaluator that settles (the CPU backend): the motions are
  /// predicted one per call as Algorithm 1 reaches them, each settled at the first loop's threshold
  /// (margin - first_loop_slack_m), and the second
  /// loop asks for the full predictions it needs (swept::algorithm1Lazy, as GccNn's settle): the
  /// same exact checks for less network work. false, or the Vulkan backend: one batch call for
  /// every motion first (batched with other requests).
  bool settle = true;
  /// With settle: each settled call predicts the motion Algorithm 1 asks for and the next
  /// lookahead - 1 of the request's order with it (CpuEvaluator runs them in parallel, one per
  /// thread; swept::GccOptions::lookahead). The same exact checks. 1 to 64. 1 by default, as GccNn's:
  /// the daemon measured no gain from more on the 2-core machine (service/README.md, "Culling"), and
  /// with witnesses and the first-loop slack neither did GccNn (README "First-loop slack").
  int lookahead = 1;
  /// With settle: collision witnesses (swept/collision_witness.hpp, GccOptions::witness): a motion
  /// the scene's cloud proves within the margin needs no network call in the first loop and waits at
  /// the end of the second. The same answers' safety (only the exact checker says free).
  bool witness = true;
  /// FindFirstFree's first loop exact-checks a motion without a witness whose prediction is above
  /// margin - slack. 0 to 1 m; 0: the paper's Algorithm 1. When set (the config names it), the
  /// slack of every model; when not, each model's own: the one its file's training record was tuned
  /// for (swept::recordedFirstLoopSlack), else kDefaultFirstLoopSlackM.
  std::optional<double> first_loop_slack_m;
  /// The slack of a model whose file records none (swept::GccOptions::first_loop_slack's default).
  static constexpr double kDefaultFirstLoopSlackM = 0.005;
  double cap_m = 0.1;
  /// The shipped LINEAR model's measured p99 error (assets/models/kr6r900_linear.md), the fallback.
  double allowance_m = 0.084;
};

struct DaemonConfig {
  std::vector<ModelConfig> models;
  std::string backend = "auto";  ///< "cpu", "vulkan" or "auto" (vulkan when a GPU is there)
  std::string device;            ///< vulkan: a substring of the device name; empty: the first GPU
  int cpu_threads = 0;           ///< 0: every core
  /// Requests served at once (evaluator sets, and daemon worker threads); 1..256. Default: half the
  /// hardware threads, 1 to 8. The Vulkan backend runs one (one device queue).
  int workers = defaultWorkers();
  static int defaultWorkers();
  Limits limits;
  ExactConfig exact;
  CullConfig cull;
  DdsConfig dds;
  std::string log_level = "info";

  /// Parses a JSON config file. Relative paths in it resolve against the file's folder. Throws
  /// std::invalid_argument naming the file and key: unreadable, malformed JSON, unknown key, value
  /// of the wrong type or out of range, no models.
  static DaemonConfig fromFile(const std::string& path);
  static DaemonConfig fromJsonText(const std::string& text, const std::string& base_dir, const std::string& origin);
  /// What `sweptd` with no flags runs: the shipped model(s) under `assets_dir`/models for the KR6,
  /// backend auto. Throws std::invalid_argument saying which file is missing when none is shipped.
  static DaemonConfig shippedDefaults(const std::string& assets_dir);
};

}  // namespace swept::service
