#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <numeric>
#include <stdexcept>
#include <string>

#include "swept/error.hpp"
#include "swept/gcc_nn.hpp"

namespace swept {

const char* toString(NetworkCallMode mode) { return mode == NetworkCallMode::Batch ? "batch" : "per-motion"; }

namespace {

using Clock = std::chrono::steady_clock;

double since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

void requirePermutation(std::span<const int> order, size_t n) {
  if (order.size() != n)
    throw std::invalid_argument("algorithm1: expected an order of " + std::to_string(n) + " motions, got " +
                                std::to_string(order.size()));
  std::vector<char> seen(n, 0);
  for (int i : order) {
    if (i < 0 || static_cast<size_t>(i) >= n || seen[i])
      throw std::invalid_argument("algorithm1: the order is not a permutation of 0.." + std::to_string(n - 1) +
                                  " (index " + std::to_string(i) + ")");
    seen[i] = 1;
  }
}

// Algorithm 1 with the prediction behind `predict(i)`, which the first loop calls once per motion
// in order (the paper's one-motion-per-call loop); the second loop reuses those predictions. With
// `full_prediction`, the first loop's predictions were settled at its threshold (each one is >= the
// motion's full prediction, up to the evaluator's rounding): the second loop then takes the motions
// left in descending order of full_prediction(i), asked for lazily, best first. A settled value is
// an upper bound of the full one, so the motion with the highest value is asked for its full
// prediction until the highest is a full one, which comes next: the order of sorting every full
// prediction (ties in the given order), without asking for those the loop never reaches.
// With `witnessed`, the second loop takes the motions with a collision witness (proven to come within
// the margin of a cloud point) after all the others, each group in that order, and the first loop
// checks none of them. The first loop checks a motion whose prediction is above
// margin - first_loop_slack (GccOptions::first_loop_slack).
GccOutcome algorithm1Core(std::span<const int> order, const std::function<float(int)>& predict, double margin,
                          const std::function<bool(int)>& exact_free,
                          const std::function<float(int)>& full_prediction = {},
                          const std::function<bool(int)>& witnessed = {}, double first_loop_slack = 0) {
  GccOutcome out;
  std::vector<float> predicted(order.size());
  std::vector<char> done(order.size(), 0);
  const double check_above = margin - first_loop_slack;
  for (int i : order) {  // first loop
    predicted[i] = predict(i);
    ++out.network_checks;
    if (predicted[i] > check_above && !(witnessed && witnessed(i))) {
      out.checked.push_back(i);
      done[i] = 1;
      ++out.exact_checks;
      if (exact_free(i)) {
        out.motion = i;
        return out;
      }
    }
  }
  out.second_loop = true;
  std::vector<int> rest, proven;
  for (int i : order)
    if (!done[i]) (witnessed && witnessed(i) ? proven : rest).push_back(i);
  const auto check = [&](int i) {
    out.checked.push_back(i);
    ++out.exact_checks;
    if (!exact_free(i)) return false;
    out.motion = i;
    return true;
  };
  if (full_prediction) {
    // Items (key, full, position in the order): the largest key first; on equal keys a settled one
    // first (its full value may tie), then the earlier position. A settled key is its value plus
    // kRounding, so that evaluator rounding (1e-6 m) cannot put it below its full value.
    constexpr float kRounding = 1e-4f;
    struct Item {
      float key;
      bool full;
      int position, motion;
    };
    const auto after = [](const Item& a, const Item& b) {  // a comes after b
      if (a.key != b.key) return a.key < b.key;
      if (a.full != b.full) return a.full;
      return a.position > b.position;
    };
    for (const auto* group : {&rest, &proven}) {
      std::vector<Item> heap;
      for (size_t j = 0; j < group->size(); ++j)
        heap.push_back({predicted[(*group)[j]] + kRounding, false, static_cast<int>(j), (*group)[j]});
      std::make_heap(heap.begin(), heap.end(), after);
      while (!heap.empty()) {
        std::pop_heap(heap.begin(), heap.end(), after);
        Item top = heap.back();
        heap.pop_back();
        if (!top.full) {
          top.key = predicted[top.motion] = full_prediction(top.motion);
          top.full = true;
          ++out.full_predictions;
          heap.push_back(top);
          std::push_heap(heap.begin(), heap.end(), after);
          continue;
        }
        if (check(top.motion)) return out;
      }
    }
    return out;
  }
  for (auto* group : {&rest, &proven}) {
    // Stable: motions with equal predictions keep the given order.
    std::stable_sort(group->begin(), group->end(), [&](int a, int b) { return predicted[a] > predicted[b]; });
    for (int i : *group)  // second loop
      if (check(i)) return out;
  }
  return out;
}

void checkSlack(double slack) {
  if (!(slack >= 0) || !std::isfinite(slack))
    throw std::invalid_argument("GCC: expected a finite first-loop slack >= 0 m, got " + std::to_string(slack));
}

void appendRow(MotionBatch& rows, Eigen::Index r, const Eigen::VectorXd& q0, const Eigen::VectorXd& q1) {
  const Eigen::Index dof = q0.size();
  rows.row(r).head(dof) = q0.cast<float>().transpose();
  rows.row(r).segment(dof, dof) = q1.cast<float>().transpose();
}

}  // namespace

GccOutcome algorithm1(std::span<const int> order, std::span<const float> predicted, double margin,
                      const std::function<bool(int)>& exact_free) {
  requirePermutation(order, predicted.size());
  return algorithm1Core(order, [&](int i) { return predicted[i]; }, margin, exact_free);
}

GccOutcome algorithm1Settled(std::span<const int> order, std::span<const float> settled, double margin,
                             const std::function<float(int)>& full_prediction, const std::function<bool(int)>& exact_free,
                             const std::function<bool(int)>& witnessed, double first_loop_slack) {
  requirePermutation(order, settled.size());
  checkSlack(first_loop_slack);
  return algorithm1Core(order, [&](int i) { return settled[i]; }, margin, exact_free, full_prediction, witnessed,
                        first_loop_slack);
}

GccOutcome algorithm1Lazy(std::span<const int> order, size_t motions, const std::function<float(int)>& predict,
                          double margin, const std::function<bool(int)>& exact_free,
                          const std::function<float(int)>& full_prediction, const std::function<bool(int)>& witnessed,
                          double first_loop_slack) {
  requirePermutation(order, motions);
  checkSlack(first_loop_slack);
  return algorithm1Core(order, predict, margin, exact_free, full_prediction, witnessed, first_loop_slack);
}

GccOutcome baselineInOrder(std::span<const int> order, const std::function<bool(int)>& exact_free) {
  GccOutcome out;
  for (int i : order) {
    out.checked.push_back(i);
    ++out.exact_checks;
    if (exact_free(i)) {
      out.motion = i;
      break;
    }
  }
  return out;
}

MotionBatch networkRows(const std::vector<Motion>& motions, std::vector<int>& row_motion) {
  if (motions.empty()) throw std::invalid_argument("networkRows: expected at least one motion, got none");
  row_motion.clear();
  for (size_t m = 0; m < motions.size(); ++m) {
    const size_t rows = segmentCount(motions[m]);
    if (rows == 0) throw std::invalid_argument("networkRows: motion " + std::to_string(m) + " is a composite without segments");
    row_motion.insert(row_motion.end(), rows, static_cast<int>(m));
  }
  const Eigen::Index dof = startOf(motions[0]).size();
  MotionBatch batch(static_cast<Eigen::Index>(row_motion.size()), 2 * dof);
  Eigen::Index r = 0;
  for (size_t m = 0; m < motions.size(); ++m) {
    if (startOf(motions[m]).size() != dof)
      throw std::invalid_argument("networkRows: expected motions of " + std::to_string(dof) + " joints, motion " +
                                  std::to_string(m) + " has " + std::to_string(startOf(motions[m]).size()));
    // One row (q0, q1) per segment, whatever its type: the row's model decides how it is read.
    forEachSegment(motions[m], [&](const auto& s) { appendRow(batch, r++, s.q0, s.q1); });
  }
  return batch;
}

namespace {

// The exact side shared by GccNn and Gcc0: checks motion i, records its time and clearance.
struct ExactSide {
  ExactChecker& exact;
  const std::vector<Motion>& motions;
  const GccOptions& options;
  GccOutcome* out = nullptr;

  bool operator()(int i) const {
    const auto t = Clock::now();
    bool free = false;
    std::optional<double> clearance;
    try {
      const ExactResult r = exact.check(motions[i], options.mode, options.margin);
      free = r.free;
      clearance = options.mode == CheckMode::Certified && r.free ? std::optional(r.certificate.min_lower_bound) : r.clearance;
    } catch (const InfeasibleMotion&) {
      free = false;  // a motion the arm cannot follow is never the answer
    }
    out->exact_seconds += since(t);
    if (free) out->clearance = clearance;
    return free;
  }
};

void checkMargin(double margin) {
  if (!(margin >= 0) || !std::isfinite(margin))
    throw std::invalid_argument("GCC: expected a finite margin >= 0 m, got " + std::to_string(margin));
}

}  // namespace

GccNn::GccNn(ExactChecker& exact, ClearanceEvaluator& network, const GccOptions& options)
    : exact_(exact), network_(network), options_(options) {
  checkMargin(options.margin);
  checkSlack(options.first_loop_slack);
  if (options.bound && (!(options.cull_allowance > 0) || !std::isfinite(options.cull_allowance)))
    throw std::invalid_argument("GccNn: expected a finite cull allowance > 0 m, got " + std::to_string(options.cull_allowance));
  if (options.lookahead < 1)
    throw std::invalid_argument("GccNn: expected a look-ahead >= 1 motion per settled call, got " + std::to_string(options.lookahead));
  if (options.bound && options.input_bound && options.bound != options.input_bound)
    throw std::invalid_argument("GccNn: culling and the network's bound input must use one bound (the network's), got two");
  if (options.witness) {
    const SweptBound* b = options.bound ? options.bound : options.input_bound;
    if (b && b->spheres().robotHash() != options.witness->robotHash())
      throw std::invalid_argument("GccNn: the collision witness is of another robot than the bound (URDF hash " +
                                  options.witness->robotHash() + ", expected " + b->spheres().robotHash() + ")");
    // Witnesses at or below the largest float at or below the margin (as the settled calls compare).
    float at = static_cast<float>(options.margin);
    if (static_cast<double>(at) > options.margin) at = std::nextafter(at, -std::numeric_limits<float>::infinity());
    witness_query_ = options.witness->query(at);
    witness_ws_.emplace(options.witness->model());
  }
}

GccOutcome GccNn::run(const std::vector<Motion>& motions, const PointCloud& cloud) {
  std::vector<int> row_motion;
  const MotionBatch rows = networkRows(motions, row_motion);
  const int n = static_cast<int>(motions.size());
  std::vector<int> order(n);
  std::iota(order.begin(), order.end(), 0);
  predicted_.assign(n, std::numeric_limits<float>::infinity());
  std::vector<Eigen::Index> first_row(n + 1, 0);
  for (size_t r = 0; r < row_motion.size(); ++r) first_row[row_motion[r] + 1] = static_cast<Eigen::Index>(r + 1);
  for (int m = 1; m <= n; ++m) first_row[m] = std::max(first_row[m], first_row[m - 1]);

  GccOutcome timing;  // collects the seconds and the network counters
  std::vector<SweptBoundMotion> bounds;
  // Each row's path, made once when the bound or the witness first needs it (a spline's is IK at
  // every step); null for an infeasible one, which gets an empty bound and no witness.
  std::vector<Segment> row_segment;
  for (const Motion& m : motions)
    for (auto& seg : segmentsOf(m)) row_segment.push_back(std::move(seg));
  std::vector<std::optional<std::optional<Path>>> paths(row_segment.size());
  const auto pathOf = [&](Eigen::Index r) -> const Path* {
    auto& p = paths[static_cast<size_t>(r)];
    if (!p) {
      const SweptBound* b = options_.bound ? options_.bound : options_.input_bound;
      const RobotModel& robot = b ? b->model() : options_.witness->model();
      p = std::visit([&](const auto& seg) { return Path::tryMake(robot, Motion(seg)); }, row_segment[r]);
    }
    return *p ? &**p : nullptr;
  };
  // Culling: the cloud's index, once per run, so that each motion's bound is refined only near the
  // cloud and whole cells are culled at once (swept_bound.hpp).
  std::optional<CloudIndex> index;
  const float cap = options_.bound ? static_cast<float>(options_.margin + options_.cull_allowance)
                                   : std::numeric_limits<float>::infinity();
  if (options_.bound) {
    const auto ti = Clock::now();
    index = CloudIndex::build(cloud);
    timing.bound_seconds += since(ti);
  }
  // Settling (GccOptions::settle): the first loop's per-motion calls only need to know whether a
  // prediction is above its threshold.
  const bool settling =
      options_.settle && options_.network == NetworkCallMode::PerMotion && options_.bound && network_.settles();
  // The largest float at or below the first loop's threshold (margin - first_loop_slack): a settled
  // value must not exceed the threshold itself.
  const double check_above = options_.margin - options_.first_loop_slack;
  float settle_at = static_cast<float>(check_above);
  if (static_cast<double>(settle_at) > check_above) settle_at = std::nextafter(settle_at, -std::numeric_limits<float>::infinity());
  // The largest float at or below the margin, which the witnesses are searched at.
  float witness_at = static_cast<float>(options_.margin);
  if (static_cast<double>(witness_at) > options_.margin) witness_at = std::nextafter(witness_at, -std::numeric_limits<float>::infinity());
  // The network on the rows of `which` (whole motions, ascending), settled at the threshold or not.
  const auto evaluateMotions = [&](const std::vector<int>& which, bool settle) {
    std::vector<Eigen::Index> picked;
    std::vector<Motion> part;
    for (int i : which) {
      part.push_back(motions[i]);
      for (Eigen::Index r = first_row[i]; r < first_row[i + 1]; ++r) picked.push_back(r);
    }
    const Eigen::Index count = static_cast<Eigen::Index>(picked.size());
    EvaluateOptions eo;
    if (const SweptBound* bound = options_.bound ? options_.bound : options_.input_bound) {
      // Exactly those motions' bounds, once.
      const auto tb = Clock::now();
      // A settled call refines each bound only where the cells it visits reach (a motion in
      // collision settles in its first cells); its answer is the eager one (SweptBound::Refinement).
      bounds.clear();
      for (Eigen::Index r : picked) {
        const Path* path = pathOf(r);
        bounds.push_back(path ? bound->prepare(*path, index ? &*index : nullptr, cap,
                                               settle ? SweptBound::Refinement::OnDemand : SweptBound::Refinement::Eager)
                              : SweptBoundMotion{});
      }
      timing.bound_seconds += since(tb);
      eo.bounds = &bounds;
      eo.cap = cap;
      eo.cloud_index = index ? &*index : nullptr;
      if (settle) eo.settle_below = settle_at;
    }
    const auto t = Clock::now();
    MotionBatch sub(count, rows.cols());
    for (Eigen::Index r = 0; r < count; ++r) sub.row(r) = rows.row(picked[r]);
    const EvaluateResult result = network_.evaluate(cloud, sub, eo);
    timing.network_seconds += since(t);
    timing.network_pairs += result.network_pairs;
    timing.offered_pairs += static_cast<int64_t>(count) * cloud.rows();
    ++timing.network_calls;
    timing.network_checks += static_cast<int>(count);
    if (static_cast<Eigen::Index>(result.motions.size()) != count)
      throw std::runtime_error("GccNn: evaluator " + network_.name() + " answered " + std::to_string(result.motions.size()) +
                               " motions for " + std::to_string(count) + " rows");
    for (int i : which) predicted_[i] = std::numeric_limits<float>::infinity();
    for (Eigen::Index r = 0; r < count; ++r) {
      float& p = predicted_[row_motion[picked[r]]];
      p = std::min(p, result.motions[r].distance);
    }
  };
  // Collision witnesses (GccOptions::witness): each motion's searched once, when first predicted.
  std::optional<CollisionWitness::Grid> grid;
  std::vector<float> witness(n, std::numeric_limits<float>::quiet_NaN());
  int witnessed = 0;
  if (options_.witness) {
    const auto tw = Clock::now();
    grid = options_.witness->index(cloud);
    // A cloud spread so far that the grid had to be coarser: no witnesses for this run.
    if (grid->cell() != options_.witness->options().grid_cell) grid.reset();
    timing.witness_seconds += since(tw);
  }
  const auto witnessOf = [&](int i) {
    if (!grid) return std::numeric_limits<float>::infinity();
    if (std::isnan(witness[i])) {
      const auto tw = Clock::now();
      float w = std::numeric_limits<float>::infinity();
      for (Eigen::Index r = first_row[i]; r < first_row[i + 1] && !(w <= witness_query_->threshold); ++r) {
        // A linear segment is searched without its path; another on the one its bound shares.
        const Path* path = std::holds_alternative<LinearMotion>(row_segment[r]) ? nullptr : pathOf(r);
        w = std::min(w, options_.witness->find(row_segment[r], path, *grid, *witness_query_, *witness_ws_));
      }
      witness[i] = w;
      timing.witness_seconds += since(tw);
    }
    return witness[i];
  };
  // The network's predictions of `which`, lowered to their witnesses.
  const auto evaluateLowered = [&](const std::vector<int>& which, bool settle) {
    evaluateMotions(which, settle);
    for (int i : which) predicted_[i] = std::min(predicted_[i], witnessOf(i));
  };
  if (options_.network == NetworkCallMode::Batch) evaluateLowered(order, false);
  // Look-ahead (GccOptions::lookahead): a settled first-loop call predicts motion i (the loop asks
  // in order) and the next ones with it; a motion so predicted is not asked again.
  std::vector<char> predicted_ahead(n, 0);
  // A motion whose witness is at or below the margin is settled by it, with no network call.
  const auto settledByWitness = [&](int i) {
    if (!settling || !(witnessOf(i) <= witness_at)) return false;
    predicted_[i] = witness[i];
    predicted_ahead[i] = 1;
    ++witnessed;
    return true;
  };
  const auto predict = [&](int i) {
    if (options_.network != NetworkCallMode::PerMotion) return predicted_[i];
    if (settling && predicted_ahead[i]) return predicted_[i];
    if (settledByWitness(i)) return predicted_[i];
    std::vector<int> which{i};
    if (settling)
      for (int j = i + 1; j < n && static_cast<int>(which.size()) < options_.lookahead; ++j)
        if (!predicted_ahead[j] && !settledByWitness(j)) which.push_back(j);
    evaluateLowered(which, settling);
    for (int j : which) predicted_ahead[j] = 1;
    return predicted_[i];
  };
  // A settled prediction is only known to be <= the threshold: the second loop asks for the full ones
  // it needs, one motion per call (algorithm1Core).
  const auto full = [&](int i) {
    evaluateLowered({i}, false);
    return predicted_[i];
  };
  ExactSide side{exact_, motions, options_, &timing};
  // A motion with a witness waits in the second loop until every motion without one is checked.
  std::function<bool(int)> proven;
  if (grid) proven = [&](int i) { return witnessOf(i) <= witness_at; };
  GccOutcome out = settling ? algorithm1Core(order, predict, options_.margin, side, full, proven, options_.first_loop_slack)
                            : algorithm1Core(order, predict, options_.margin, side, {}, proven, options_.first_loop_slack);
  out.clearance = out.motion ? timing.clearance : std::nullopt;
  out.exact_seconds = timing.exact_seconds;
  out.network_seconds = timing.network_seconds;
  out.bound_seconds = timing.bound_seconds;
  out.witness_seconds = timing.witness_seconds;
  out.witnessed = witnessed;
  out.network_pairs = timing.network_pairs;
  out.offered_pairs = timing.offered_pairs;
  out.network_calls = timing.network_calls;
  out.network_checks = timing.network_checks;
  return out;
}

Gcc0::Gcc0(ExactChecker& exact, const GccOptions& options) : exact_(exact), options_(options) {
  checkMargin(options.margin);
}

GccOutcome Gcc0::run(const std::vector<Motion>& motions) {
  if (motions.empty()) throw std::invalid_argument("Gcc0: expected at least one motion, got none");
  std::vector<int> order(motions.size());
  std::iota(order.begin(), order.end(), 0);
  GccOutcome timing;
  ExactSide side{exact_, motions, options_, &timing};
  GccOutcome out = baselineInOrder(order, side);
  out.clearance = out.motion ? timing.clearance : std::nullopt;
  out.exact_seconds = timing.exact_seconds;
  return out;
}

}  // namespace swept
