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
// in order (the paper's one-motion-per-call loop); the second loop reuses those predictions.
GccOutcome algorithm1Core(std::span<const int> order, const std::function<float(int)>& predict, double margin,
                          const std::function<bool(int)>& exact_free) {
  GccOutcome out;
  std::vector<float> predicted(order.size());
  std::vector<char> done(order.size(), 0);
  for (int i : order) {  // first loop
    predicted[i] = predict(i);
    ++out.network_checks;
    if (predicted[i] > margin) {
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
  std::vector<int> rest;
  for (int i : order)
    if (!done[i]) rest.push_back(i);
  // Stable: motions with equal predictions keep the given order.
  std::stable_sort(rest.begin(), rest.end(), [&](int a, int b) { return predicted[a] > predicted[b]; });
  for (int i : rest) {  // second loop
    out.checked.push_back(i);
    ++out.exact_checks;
    if (exact_free(i)) {
      out.motion = i;
      return out;
    }
  }
  return out;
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
  if (options.bound && (!(options.cull_allowance > 0) || !std::isfinite(options.cull_allowance)))
    throw std::invalid_argument("GccNn: expected a finite cull allowance > 0 m, got " + std::to_string(options.cull_allowance));
  if (options.bound && options.input_bound && options.bound != options.input_bound)
    throw std::invalid_argument("GccNn: culling and the network's bound input must use one bound (the network's), got two");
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
  const auto evaluateRows = [&](Eigen::Index begin, Eigen::Index count) {
    EvaluateOptions eo;
    if (const SweptBound* bound = options_.bound ? options_.bound : options_.input_bound) {
      // The rows [begin, begin + count) belong to whole motions (networkRows keeps a motion's rows
      // together): prepare exactly those motions' bounds, once.
      const auto tb = Clock::now();
      const std::vector<Motion> part(motions.begin() + row_motion[begin], motions.begin() + row_motion[begin + count - 1] + 1);
      bounds = bound->prepareRows(part, {}, index ? &*index : nullptr, cap);
      timing.bound_seconds += since(tb);
      eo.bounds = &bounds;
      eo.cap = cap;
      eo.cloud_index = index ? &*index : nullptr;
    }
    const auto t = Clock::now();
    const MotionBatch part = rows.middleRows(begin, count);
    const EvaluateResult result = network_.evaluate(cloud, part, eo);
    timing.network_seconds += since(t);
    timing.network_pairs += result.network_pairs;
    timing.offered_pairs += static_cast<int64_t>(count) * cloud.rows();
    ++timing.network_calls;
    timing.network_checks += static_cast<int>(count);
    if (static_cast<Eigen::Index>(result.motions.size()) != count)
      throw std::runtime_error("GccNn: evaluator " + network_.name() + " answered " + std::to_string(result.motions.size()) +
                               " motions for " + std::to_string(count) + " rows");
    for (Eigen::Index r = 0; r < count; ++r) {
      float& p = predicted_[row_motion[begin + r]];
      p = std::min(p, result.motions[r].distance);
    }
  };
  if (options_.network == NetworkCallMode::Batch) evaluateRows(0, rows.rows());
  const auto predict = [&](int i) {
    if (options_.network == NetworkCallMode::PerMotion) evaluateRows(first_row[i], first_row[i + 1] - first_row[i]);
    return predicted_[i];
  };
  ExactSide side{exact_, motions, options_, &timing};
  GccOutcome out = algorithm1Core(order, predict, options_.margin, side);
  out.clearance = out.motion ? timing.clearance : std::nullopt;
  out.exact_seconds = timing.exact_seconds;
  out.network_seconds = timing.network_seconds;
  out.bound_seconds = timing.bound_seconds;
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
