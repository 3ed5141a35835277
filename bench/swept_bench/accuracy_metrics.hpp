#pragma once
// The numbers of swept-bench accuracy, computed from predicted and labelled signed distances (m):
// absolute-error statistics (the paper's Table II: MAE mean and std, plus the 99th percentile) and
// collision classification at a margin, per point and per motion.
#include <cstdint>
#include <vector>

namespace swept::bench {

/// Positive = collision: a distance <= margin (a motion is free for margin e when its clearance is
/// > e). Rates are fractions of `total`, so accuracy + FP + FN = 1, as the paper reports them.
struct MarginCounts {
  int64_t total = 0, true_pos = 0, true_neg = 0, false_pos = 0, false_neg = 0;
  int64_t labelledFree() const { return true_neg + false_pos; }
  double accuracy() const { return total ? static_cast<double>(true_pos + true_neg) / total : 0; }
  double falsePositiveRate() const { return total ? static_cast<double>(false_pos) / total : 0; }
  double falseNegativeRate() const { return total ? static_cast<double>(false_neg) / total : 0; }
  void add(double predicted, double labelled, double margin);
};

struct ErrorStats {
  int64_t count = 0;
  double mean = 0, std = 0, p99 = 0;  ///< of |predicted - labelled|, m; std is the population std
};

/// Collects one motion at a time.
class AccuracyAccumulator {
 public:
  /// Throws std::invalid_argument for a margin < 0 or not finite.
  explicit AccuracyAccumulator(double margin);
  /// `count` points of one motion. Throws std::invalid_argument for count < 1 or a non-finite
  /// value (naming the point).
  void addMotion(const float* predicted, const float* labelled, int64_t count);
  /// p99: the nearest-rank 99th percentile (the ceil(0.99 n)-th smallest error).
  ErrorStats errors() const;
  const MarginCounts& perPoint() const { return per_point_; }
  /// Per motion: the minimum predicted distance over its points against the minimum label.
  const MarginCounts& perMotion() const { return per_motion_; }
  int64_t motions() const { return per_motion_.total; }

 private:
  double margin_;
  std::vector<float> abs_errors_;
  double sum_ = 0, sum_sq_ = 0;
  MarginCounts per_point_, per_motion_;
};

}  // namespace swept::bench
