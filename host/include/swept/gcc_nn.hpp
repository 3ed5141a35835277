#pragma once
// GCC-NN, the paper's Algorithm 1, and GCC0, the baseline: find the first motion of a set whose
// exact clearance exceeds the margin e. Gcc0 exact-checks the motions in the given order. GccNn
// first asks the network for every motion's predicted clearance, exact-checks in the given order
// only those predicted > e (the first loop), then the remaining ones by descending prediction (the
// second loop). Only the exact checker can call a motion free: the network only orders the work.
//
// The network sees a motion as rows (q0, q1): one row for a linear or spline motion, one per
// segment for a composite (the paper calls its model once per spline); a motion's prediction is the
// minimum over its rows. Conventions: swept/conventions.hpp.
#include <functional>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "swept/collision_witness.hpp"
#include "swept/evaluator.hpp"
#include "swept/exact_checker.hpp"
#include "swept/motion.hpp"
#include "swept/swept_bound.hpp"

namespace swept {

enum class NetworkCallMode {
  Batch,     ///< one evaluator call on every motion of the set, before the first loop
  PerMotion  ///< the paper's: one call per motion, as the first loop reaches it
};
const char* toString(NetworkCallMode mode);

struct GccOptions {
  double margin = 0.005;  ///< e (m): free means exact clearance > e
  CheckMode mode = CheckMode::Discrete;
  NetworkCallMode network = NetworkCallMode::Batch;
  /// Culling (issue 11): with a bound, the network skips every (point, motion) pair whose
  /// certified lower bound is >= cap = margin + cull_allowance (such a point is truly farther than
  /// the cap, so it cannot make a motion collide at the margin), and a motion's prediction is
  /// min(cap, the network over the rest). Null: the paper's behaviour, every point evaluated. The
  /// bound must be of the robot the checker and the network know and outlive the GccNn.
  const SweptBound* bound = nullptr;
  /// cap - margin (m), > 0. The default is the shipped LINEAR model's measured p99 error
  /// (assets/models/kr6r900_linear.md): a culled point is then one the network would have put
  /// beyond the margin anyway unless it erred by more than its p99.
  double cull_allowance = 0.084;
  /// The bound of a network that takes it as an input (Network::bound_input, SweptBound::forNetwork;
  /// issue 12): every call's rows get their bounds from it, culled or not (cap +infinity without
  /// `bound`). With `bound` set too, both must be the same object: one bound serves both. It must
  /// outlive the GccNn.
  const SweptBound* input_bound = nullptr;
  /// With culling, NetworkCallMode::PerMotion and an evaluator that settles (CpuEvaluator): the
  /// first loop's calls settle at its threshold, margin - first_loop_slack
  /// (EvaluateOptions::settle_below), since it only asks whether a prediction is above it; if the
  /// second loop is reached, it predicts again in full,
  /// one motion per call, the motions it needs for its order (algorithm1Settled). The same exact
  /// checks in the same order as without it (up to float rounding of a prediction within a few
  /// ulps of the threshold: the settled and full paths tile the GEMM differently), for less network
  /// and bound work.
  bool settle = true;
  /// With settling: each of the first loop's calls predicts the motion Algorithm 1 asks for and
  /// the next lookahead - 1 motions of the order with it (those not predicted yet): CpuEvaluator
  /// runs a settled call's motions in parallel, one per thread. The predictions, the exact checks
  /// and their order are those of one motion per call (a motion's settled prediction does not
  /// depend on the others of its call); the motions after the one that ends the loop are predicted
  /// for nothing, and GccOutcome::network_checks counts them. 1: one motion per call (the paper's).
  /// >= 1. The default is 1: with collision witnesses and the first-loop slack the first loop ends
  /// after a few motions, and predicting ahead cost more than it saved (README "First-loop slack":
  /// 4 motions per call was the slowest in every box-world run with witnesses). Without a witness 2
  /// was faster than 1 there.
  int lookahead = 1;
  /// Witnesses of collision (swept/collision_witness.hpp): a motion's prediction is
  /// min(network, the witness value the search finds at or below the margin), which can only move it
  /// toward its true clearance to the cloud. With settling, a motion with a witness needs no network
  /// call in the first loop (its prediction is at or below the margin whatever the network says); the
  /// second loop checks the witnessed motions after all the others (the cloud proves them within the
  /// margin of a point), and if it needs one's full prediction, takes the network's lowered to the
  /// witness. Nothing is called free on a witness, and every motion is still exact-checked before
  /// the second loop gives up. Where the cloud samples the checker's obstacles a witnessed motion
  /// collides, and then the first loop returns the motion it returns without witnesses and the second
  /// loop the first free motion of the same order, for fewer exact checks and network calls; a
  /// witnessed motion the checker finds free (a collision between its discrete steps, a cloud that
  /// shows more than the checker's geometry) is only checked later. A cloud too spread out for the
  /// witness's grid cell runs without witnesses. Null: predictions are the network's alone. The
  /// witness must be of the robot the bound knows (GccNn checks the URDF hash) and outlive the GccNn.
  const CollisionWitness* witness = nullptr;
  /// The first loop exact-checks a motion without a collision witness when its prediction is above
  /// margin - first_loop_slack (the paper's Algorithm 1: 0, above the margin); settled calls settle
  /// there. A witnessed motion is never checked in the first loop, whatever its value. Why: in the box
  /// world about half the motions without a witness that the network puts just below the margin, in
  /// (0, 5 mm], are free (README "First-loop slack"), and a scene whose free motions all fall there
  /// sends the first loop through every motion before the second finds one; an exact check of a
  /// motion in collision costs little beside that. Only which motion is checked when changes: the
  /// exact checker still decides every answer. >= 0, finite.
  double first_loop_slack = 0.005;
};

struct GccOutcome {
  std::optional<int> motion;     ///< index of the first verified free motion; empty: none free
  std::optional<double> clearance;  ///< its exact clearance (Certified: the proven lower bound;
                                    ///< Decision gives none)
  int exact_checks = 0;
  int network_checks = 0;        ///< network rows evaluated (segments for composites)
  int network_calls = 0;         ///< evaluator calls
  bool second_loop = false;      ///< GccNn reached its second loop
  int full_predictions = 0;      ///< settling: motions the second loop predicted again in full
  int witnessed = 0;             ///< motions a collision witness settled with no network call
  double exact_seconds = 0;
  double network_seconds = 0;    ///< evaluator calls, culling on the device or CPU included
  double bound_seconds = 0;      ///< preparing the motions' bounds on the host (culling or a bound input);
                                 ///< a settled call's refinement on demand counts as network time
  double witness_seconds = 0;    ///< the cloud's witness grid and the witness searches (GccOptions::witness)
  int64_t network_pairs = 0;     ///< (point, row) pairs the network evaluated
  int64_t offered_pairs = 0;     ///< (point, row) pairs it was offered (before culling)
  std::vector<int> checked;      ///< motions exact-checked, in order
  double totalSeconds() const { return exact_seconds + network_seconds + bound_seconds + witness_seconds; }
};

/// Algorithm 1 on given predictions, the exact side behind `exact_free(i)` (true: motion i was
/// exact-checked and is free). `order` is the motion order; `predicted[i]` belongs to motion i.
/// Returns the outcome without timings. network_checks counts, per motion, how many predictions
/// the paper's one-motion-per-call loop would have needed (rows are not known here: 1 per motion).
/// Throws std::invalid_argument when `order` is not a permutation of the indices of `predicted`.
GccOutcome algorithm1(std::span<const int> order, std::span<const float> predicted, double margin,
                      const std::function<bool(int)>& exact_free);

/// Algorithm 1 as GccNn runs it with GccOptions::settle: `settled[i]` is motion i's first-loop
/// prediction (settled at the first loop's threshold, so at or above its full one), `full_prediction(i)` its full
/// prediction, which the second loop asks for lazily (best first; full_predictions counts the
/// calls). The same exact checks in the same order as algorithm1 on the full predictions. With
/// `witnessed` (true: motion i has a collision witness at the margin, GccOptions::witness), the second
/// loop takes the witnessed motions after all the others, and the first loop checks none of them.
/// With `first_loop_slack` (GccOptions::first_loop_slack) the first loop checks a motion whose
/// prediction is above margin - first_loop_slack (`settled` then settled there). Throws as algorithm1,
/// and std::invalid_argument for a slack that is negative or not finite.
GccOutcome algorithm1Settled(std::span<const int> order, std::span<const float> settled, double margin,
                             const std::function<float(int)>& full_prediction, const std::function<bool(int)>& exact_free,
                             const std::function<bool(int)>& witnessed = {}, double first_loop_slack = 0);

/// Algorithm 1 with the predictions asked for as the loops reach them: `predict(i)` once per motion
/// in the first loop's order (which stops at the first verified free motion, so the motions after it
/// are never predicted), and, when given, `full_prediction(i)` as algorithm1Settled asks for it
/// (`predict` then settles at the margin). What sweptd's FindFirstFree runs on an evaluator that
/// settles. `motions` is the number of motions `order` permutes. `witnessed` and `first_loop_slack`
/// as algorithm1Settled. Throws as algorithm1Settled.
GccOutcome algorithm1Lazy(std::span<const int> order, size_t motions, const std::function<float(int)>& predict,
                          double margin, const std::function<bool(int)>& exact_free,
                          const std::function<float(int)>& full_prediction = {},
                          const std::function<bool(int)>& witnessed = {}, double first_loop_slack = 0);

/// Baseline on the same footing: exact-check in `order` until one is free.
GccOutcome baselineInOrder(std::span<const int> order, const std::function<bool(int)>& exact_free);

/// The rows the network sees for `motions` (dof * 2 floats each) and which motion each row
/// belongs to. Throws std::invalid_argument for an empty set.
MotionBatch networkRows(const std::vector<Motion>& motions, std::vector<int>& row_motion);

class GccNn {
 public:
  /// `exact` and `network` must outlive this object.
  GccNn(ExactChecker& exact, ClearanceEvaluator& network, const GccOptions& options = {});
  /// Runs Algorithm 1 over `motions` in their given order, the network given `cloud` (points
  /// p_WQ). An infeasible motion (a spline the arm cannot follow) counts as an exact check that is
  /// not free. Throws std::invalid_argument for
  /// an empty set or a bad motion, std::runtime_error when the evaluator answers with the wrong
  /// number of motions.
  GccOutcome run(const std::vector<Motion>& motions, const PointCloud& cloud);
  /// The predictions of the last run, one per motion (the minimum over its rows), metres; +infinity
  /// for a motion the run never predicted. With GccOptions::settle, a motion settled in the first
  /// loop and not predicted again holds a value <= the margin that may be above its full prediction.
  const std::vector<float>& predictions() const { return predicted_; }

 private:
  ExactChecker& exact_;
  ClearanceEvaluator& network_;
  GccOptions options_;
  std::vector<float> predicted_;
  std::optional<CollisionWitness::Query> witness_query_;
  std::optional<CollisionWitness::Workspace> witness_ws_;
};

class Gcc0 {
 public:
  explicit Gcc0(ExactChecker& exact, const GccOptions& options = {});
  /// Exact-checks `motions` in order until one is free. Throws as GccNn::run.
  GccOutcome run(const std::vector<Motion>& motions);

 private:
  ExactChecker& exact_;
  GccOptions options_;
};

}  // namespace swept
