#pragma once
// What the box-world and bin-picking benches share: per-motion measurements, the replay of
// Gcc0 and GccNn over random permutations of the motion order (the paper's 1,000 per scene), and
// the tables.
//
// Timing per permutation is composed, not re-measured: each motion's exact check is timed once,
// the network once per scene (one batch call, and single-motion calls for the paper's mode), and a
// permutation's time is the sum over the checks Algorithm 1 makes in that order (swept::algorithm1
// and swept::baselineInOrder, the code GccNn and Gcc0 run). The tables say so.
#include <cstdint>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "swept/collision_witness.hpp"
#include "swept/evaluator.hpp"
#include "swept/exact_checker.hpp"
#include "swept/gcc_nn.hpp"
#include "swept/swept_bound.hpp"

namespace swept::bench {

struct MotionRecord {
  bool free = false;          ///< exact verdict for the margin
  double clearance = 0;       ///< exact clearance (Discrete), NaN where the mode gives none
  double exact_seconds = 0;   ///< measured time of its exact check
  float predicted = 0;        ///< the network's (or the oracle's) predicted clearance, every point
  int rows = 1;               ///< network rows (splines) of the motion
  // Issue 11: the same motion under the other predictions and the decision-mode exact check.
  float predicted_culled = 0;  ///< the network with culling at the cap (= predicted without a bound)
  float bound_only = 0;        ///< min over the cloud of the certified lower bound, no network
  bool decision_free = false;  ///< exact verdict in decision mode (equals `free` up to FCL's rounding)
  double decision_seconds = 0; ///< measured time of its decision-mode exact check
  /// min over the cloud of the ground-truth distance to the swept volume (SweptSdf), NaN unless
  /// asked for: the best any network of the cloud can predict, so what it misses of `clearance` is
  /// the cloud's own sampling error, not the network's.
  float cloud_truth = std::numeric_limits<float>::quiet_NaN();
  /// Its single-motion culling call settled at the margin (GccOptions::settle, GCC-NN's first
  /// loop): bound preparation included; 0 without a bound.
  double settled_seconds = 0;
  /// Its single-motion culling call in full (bound preparation included); 0 without a bound.
  double culled_seconds = 0;
  /// Making its rows' paths, which every call above includes. GccNn makes them once per run, so a
  /// full prediction of the second loop, after the first loop's call, costs culled - path_seconds.
  double path_seconds = 0;
  float settled_prediction = 0;  ///< what that call predicted (<= margin: only "at most")
  /// The same call settled at margin - GccOptions::first_loop_slack (GccNn's default first loop),
  /// its prediction and time.
  float slack_settled_prediction = 0;
  double slack_settled_seconds = 0;
  /// Its collision witness at the margin (swept/collision_witness.hpp): <= margin when found, else
  /// +infinity; and the search's time.
  float witness = std::numeric_limits<float>::infinity();
  double witness_seconds = 0;
  /// Making the spline paths of the segments searched (none for a linear one). GccNn makes a path
  /// once for the witness and the bound, so the replay charges it to the bound's call
  /// (slack_settled_seconds holds it) and, for a motion settled by its witness, whose bound is never
  /// prepared, here.
  double witness_path_seconds = 0;
};

struct SceneRecord {
  std::vector<MotionRecord> motions;
  double network_batch_seconds = 0;       ///< one call on every motion of the scene
  double network_per_motion_seconds = 0;  ///< mean single-motion call
  // Culling (zero without a bound): host bound preparation included in the culled times.
  double culled_batch_seconds = 0, culled_per_motion_seconds = 0;
  double bound_prepare_seconds = 0;      ///< preparing every motion's bound (part of the culled times)
  double cull_seconds = 0;               ///< the evaluator's bound tests and compaction, batch call
  double bound_only_seconds = 0;         ///< preparing the bounds and min LB over the cloud, all motions
  double index_seconds = 0;              ///< building the cloud's CloudIndex (once per run of GCC-NN)
  int64_t link_substeps = 0, refined_substeps = 0;  ///< of the culled batch's bounds: all and refined
  int64_t pairs_offered = 0, pairs_evaluated = 0;  ///< batch call with culling
  /// The evaluator settles (ClearanceEvaluator::settles()); else GccNn does not settle with it and
  /// the settled row is the culled per-motion one.
  bool settles = false;
  /// Collision witnesses were searched (witnessScene): MotionRecord::witness is set.
  bool witnessed = false;
  double witness_grid_seconds = 0;  ///< building the cloud's witness grid (once per run of GCC-NN)
  /// GccOptions::first_loop_slack the witness row replays with (slack_settled_* were settled there).
  double first_loop_slack = 0;
};

/// Which prediction and which exact-check times a replay uses.
enum class Predictions { Network, Culled, BoundOnly, CloudTruth };
enum class ExactTimes { Discrete, Decision };

/// Mean and standard deviation over samples.
struct Summary {
  double mean = 0, std = 0;
  std::string format(int decimals, double scale = 1) const;
};
Summary summarize(const std::vector<double>& samples);

struct ReplayStats {
  // Samples over scenes x permutations.
  std::vector<double> gcc0_ms, gcc0_exact;
  std::vector<double> nn_batch_ms, nn_per_motion_ms, nn_exact, nn_network_checks, nn_network_rows;
  /// Predictions::Culled only: GccNn with settling (algorithm1Settled): each first-loop call settled
  /// at the margin (its own measured time), then each full prediction the second loop asks for (that
  /// motion's own measured culled call). The culled per-motion row sums the motions' own culled
  /// calls too.
  std::vector<double> nn_settled_ms;
  std::vector<double> nn_full_predictions;  ///< the settled run's second-loop full predictions
  /// Predictions::Culled on scenes with witnesses, settling: GccNn with GccOptions::witness and its
  /// default GccOptions::first_loop_slack (the first loop settled there). A motion the first loop reaches costs its witness search, and its settled call unless
  /// it has a witness; a full prediction of the second loop its culled call; the grid once per run.
  std::vector<double> nn_witness_ms, nn_witness_exact, nn_witness_visited, nn_witness_witnessed, nn_witness_full;
  int none_free_samples = 0;  ///< permutations of scenes with no free motion at all
};

/// Replays `permutations` random orders (seeded) of every scene through Gcc0 and GccNn.
ReplayStats replay(const std::vector<SceneRecord>& scenes, int permutations, double margin, uint64_t seed,
                   Predictions predictions = Predictions::Network, ExactTimes exact = ExactTimes::Discrete);

/// Issue 11's comparison as one markdown table: GCC0 and GCC-NN (network per motion and in one
/// batch, culled and not, and the bound alone) with the exact checker in discrete and decision mode,
/// the same permutations for every row. `culling` false leaves out the culled and bound-only rows.
void printMethodTable(const std::vector<SceneRecord>& scenes, int permutations, double margin, uint64_t seed,
                      bool culling, bool with_decision);
/// Classification at the margin for the three predictions, and the share of pairs culled.
void printCullingSummary(const std::vector<SceneRecord>& scenes, double margin, double cap);

/// Where predictions come from: the network behind a ClearanceEvaluator, or the oracle (the exact
/// clearance itself, taking no time: the best any network could do).
struct Predictor {
  std::unique_ptr<ClearanceEvaluator> evaluator;  ///< null: the oracle
  std::string description;
  /// The bound a network with a bound input takes (issue 12; null for other networks): its rows'
  /// bounds are prepared for every call, culled or not, and culling uses this bound too.
  std::unique_ptr<SweptBound> input_bound;
  /// The p99 error (m) the network file's training record gives, -1 when none (or the oracle).
  double recorded_p99 = -1;
  double recorded_slack = -1;  ///< recordedFirstLoopSlack of the file, -1: none
};

/// How the benches evaluate a network: the CPU (CpuEvaluator, fp32 or bf16) or Vulkan (VkEngine
/// on a GPU or lavapipe, fp32 or fp16). The tables name the evaluator and its device.
struct PredictorOptions {
  std::string evaluator = "cpu";  ///< "cpu" | "vulkan"
  int threads = 0;                ///< CPU threads (0: all cores)
  bool bf16 = false;              ///< CPU only: bf16 (oneDNN, AVX512_BF16)
  bool fp16 = false;              ///< Vulkan only: fp16 arithmetic (the paper's "16 bit")
  std::string vk_device;          ///< Vulkan only: "gpu", "cpu", "auto" or an index; empty: SWEPT_VK_DEVICE
};

/// Adds --evaluator, --threads, --bf16, --fp16 and --vk-device to a bench command.
void addPredictorOptions(CLI::App& cmd, PredictorOptions& options);

/// `--model FILE` (a trained network on the chosen evaluator) or `--oracle`; exactly one must be
/// given. Throws std::invalid_argument otherwise, for a precision flag the evaluator does not have,
/// for "vulkan" in a build without it, or when the model does not fit the robot and motion type.
Predictor makePredictor(const std::string& model, bool oracle, const RobotModel& robot, const std::string& motion_type,
                        const PredictorOptions& options);

/// Measures the network on one scene: predictions per motion (minimum over its rows), one batch
/// call and `single_calls` single-motion calls for the timings. For the oracle, predictions are
/// the exact clearances and times are zero.
void predictScene(Predictor& predictor, const PointCloud& cloud, const std::vector<Motion>& motions,
                  SceneRecord& record, int single_calls);
/// With a bound: the same with culling at `cap` (predicted_culled, culled times, pairs), and the
/// bound-only prediction (bound_only, its time). Without one, predicted_culled = predicted.
/// Times every motion's single-motion culled call, in full (culled_seconds) and settled at `margin`
/// (settled_seconds) and at margin - first_loop_slack (slack_settled_*), and throws std::runtime_error if
/// a settled prediction and the full one fall on different sides of its threshold.
void predictSceneCulled(Predictor& predictor, const SweptBound* bound, float cap, const PointCloud& cloud,
                        const std::vector<Motion>& motions, SceneRecord& record, int single_calls, double margin,
                        double first_loop_slack);

/// Searches every motion's collision witness at the margin (MotionRecord::witness, its time) and
/// times the cloud's witness grid; sets record.witnessed.
void witnessScene(const CollisionWitness& witness, const PointCloud& cloud, const std::vector<Motion>& motions,
                  double margin, SceneRecord& record);
/// One line on the witnesses of `scenes`: how many motions in collision have one, how many free
/// motions (none, but for collisions between the exact checker's steps), of the network's false
/// negatives and, with cloud truth, of the motions the cloud shows within the margin; time per search.
/// And one on the motions without a witness that the network (culled) puts within 10 mm below the
/// margin, free and in collision per 2.5 mm band: what GccOptions::first_loop_slack trades.
void printWitnessSummary(const std::vector<SceneRecord>& scenes, double margin);

/// Adds --no-cull, --cull-allowance, --sphere-cell, --bound-step and --first-loop-slack to a bench
/// command.
struct CullOptions {
  bool no_cull = false;
  /// GccOptions::first_loop_slack of the witness row and the end-to-end runs (m). Unless
  /// --first-loop-slack is given: the one the model file records (as sweptd takes it), else this.
  double first_loop_slack = GccOptions{}.first_loop_slack;
  bool first_loop_slack_given = false;  ///< --first-loop-slack was given: the file's slack does not apply
  /// cap - margin (m). Unless --cull-allowance is given: the model file's recorded p99 error (as
  /// sweptd takes it), else this per-bench fallback (the old shipped model card's p99).
  double allowance = 0.084;
  bool allowance_given = false;
  double sphere_cell = 0.07;
  double bound_step = 0.1;
};
void addCullOptions(CLI::App& cmd, CullOptions& options, const std::string& allowance_why);
/// Settles options.allowance from the predictor's recorded p99 unless --cull-allowance was given,
/// and options.first_loop_slack from its recorded slack unless --first-loop-slack was given, and
/// prints where each came from.
void resolveCullOptions(CullOptions& options, const Predictor& predictor);
/// The bound the options ask for (null with --no-cull); prints its sphere cover. A network with a
/// bound input culls with its own bound (the one it was trained with), whatever --sphere-cell and
/// --bound-step say; the line printed says so.
std::unique_ptr<SweptBound> makeBound(const RobotModel& robot, const CullOptions& options,
                                      const Predictor* predictor = nullptr);

/// Classification at the margin: positive = predicted collision (predicted clearance <= margin).
struct Classification {
  long motions = 0, free = 0, true_pos = 0, true_neg = 0, false_pos = 0, false_neg = 0;
};
Classification classify(const std::vector<SceneRecord>& scenes, double margin,
                        Predictions predictions = Predictions::Network);

/// Sets every motion's cloud_truth: min over `cloud` of the ground-truth swept distance (SweptSdf of
/// the robot's detailed geometry, 0.5 mm tolerance), the points visited in ascending order of the
/// certified lower bound of `bound` and the search stopped where that bound reaches the minimum
/// found (LB <= d, so no point left can be nearer). Inside the swept volume LB certifies nothing
/// (SweptSdf's depth there is that of one element), so a negative value is some inside value, not
/// necessarily the deepest: a classification at a margin >= 0 is exact, a mean over negative values
/// is not. Always the robot's detailed geometry. Motions in parallel on `threads` (0: all cores).
void cloudTruth(const RobotModel& robot, const SweptBound& bound, const PointCloud& cloud,
                const std::vector<Motion>& motions, SceneRecord& record, int threads);
/// The classification of cloudTruth() at the margin (a perfect network of the cloud: the false
/// negatives the cloud's sampling itself causes) and its mean gap to the exact clearance.
void printCloudTruth(const std::vector<SceneRecord>& scenes, double margin, const std::string& exact_mode);
/// Prints a progress line to stderr with an ETA.
void progress(const std::string& what, int done, int total, double elapsed_seconds);

/// End to end: GccNn::run and Gcc0::run themselves on random orders of a scene's motions, the real
/// exact checker and evaluator, wall clock (the replay's tables compose measured pieces instead).
/// GCC-NN culled and settled as by default, with 1, 2 and 4 motions per settled call, without and
/// with collision witnesses.
constexpr int kEndToEndLookaheads[] = {1, 2, 4};
constexpr int kEndToEndVariants = 6;  // look-ahead kEndToEndLookaheads[k % 3], witnesses for k >= 3
struct EndToEnd {
  std::vector<double> gcc0_ms, nn_ms[kEndToEndVariants], nn_checks[kEndToEndVariants], exact[kEndToEndVariants],
      witnessed[kEndToEndVariants];
  long runs = 0, other_motion = 0;  // runs where the witnesses changed the motion returned
};
struct EndToEndOptions {
  double margin = 0.005;
  CheckMode mode = CheckMode::Discrete;
  double first_loop_slack = 0.005;
  double allowance = 0;  ///< GccOptions::cull_allowance
  int runs = 20;         ///< random orders per scene
};
/// `runs` random orders of `motions` (seeded), each through Gcc0 and the six GCC-NN variants on
/// `cloud`, appended to `out`. Throws std::logic_error if a look-ahead changes the exact checks.
void endToEnd(const EndToEndOptions& options, ExactChecker& checker, Predictor& predictor, const SweptBound* bound,
              const CollisionWitness& witness, const std::vector<Motion>& motions, const PointCloud& cloud,
              uint64_t seed, EndToEnd& out);
void printEndToEnd(const EndToEnd& e2e, const EndToEndOptions& options, const std::string& evaluator);

}  // namespace swept::bench
