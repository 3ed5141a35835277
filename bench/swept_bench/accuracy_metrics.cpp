#include "accuracy_metrics.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace swept::bench {

void MarginCounts::add(double predicted, double labelled, double margin) {
  const bool predicted_collision = predicted <= margin, labelled_collision = labelled <= margin;
  ++total;
  if (predicted_collision && labelled_collision) ++true_pos;
  else if (!predicted_collision && !labelled_collision) ++true_neg;
  else if (predicted_collision) ++false_pos;
  else ++false_neg;
}

AccuracyAccumulator::AccuracyAccumulator(double margin) : margin_(margin) {
  if (!(margin >= 0) || !std::isfinite(margin)) {
    throw std::invalid_argument("accuracy: expected a margin >= 0 m, got " + std::to_string(margin));
  }
}

void AccuracyAccumulator::addMotion(const float* predicted, const float* labelled, int64_t count) {
  if (count < 1) throw std::invalid_argument("accuracy: expected a motion with >= 1 point, got " + std::to_string(count));
  // Checked before anything is added, so a rejected motion leaves the totals as they were.
  for (int64_t i = 0; i < count; ++i) {
    if (!std::isfinite(predicted[i]) || !std::isfinite(labelled[i])) {
      throw std::invalid_argument("accuracy: expected finite distances, got predicted " + std::to_string(predicted[i]) +
                                  ", labelled " + std::to_string(labelled[i]) + " at point " + std::to_string(i));
    }
  }
  double min_predicted = INFINITY, min_labelled = INFINITY;
  for (int64_t i = 0; i < count; ++i) {
    const double e = std::abs(static_cast<double>(predicted[i]) - labelled[i]);
    abs_errors_.push_back(static_cast<float>(e));
    sum_ += e;
    sum_sq_ += e * e;
    per_point_.add(predicted[i], labelled[i], margin_);
    min_predicted = std::min<double>(min_predicted, predicted[i]);
    min_labelled = std::min<double>(min_labelled, labelled[i]);
  }
  per_motion_.add(min_predicted, min_labelled, margin_);
}

ErrorStats AccuracyAccumulator::errors() const {
  ErrorStats s;
  s.count = static_cast<int64_t>(abs_errors_.size());
  if (s.count == 0) return s;
  s.mean = sum_ / s.count;
  s.std = std::sqrt(std::max(0.0, sum_sq_ / s.count - s.mean * s.mean));
  std::vector<float> sorted = abs_errors_;
  const auto rank = static_cast<size_t>(std::ceil(0.99 * static_cast<double>(s.count))) - 1;
  std::nth_element(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(rank), sorted.end());
  s.p99 = sorted[rank];
  return s;
}

}  // namespace swept::bench
