#pragma once
// The network side of a clearance query, as every backend (CpuEvaluator, VkEngine) answers it:
// N points x K motions in one call, the minimum predicted signed distance per motion and the point
// that attains it, optionally every distance. Conventions: swept/conventions.hpp (metres, radians,
// negative inside).
#include <cstdint>
#include <exception>
#include <limits>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace swept {

/// Points p_WQ of an environment cloud, one per row, metres.
using PointCloud = Eigen::Matrix<float, Eigen::Dynamic, 3, Eigen::RowMajor>;
/// Motions, one per row: (q0[dof], q1[dof]), radians (or metres for prismatic joints).
using MotionBatch = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

struct SweptBoundMotion;  // swept/swept_bound.hpp
class CloudIndex;         // swept/swept_bound.hpp

struct MotionClearance {
  float distance = 0;  ///< predicted minimum signed distance over the cloud (m)
  int32_t point = -1;  ///< index of the point attaining it
};

struct EvaluateOptions {
  /// When set, also fill `all` with every distance, motion-major (all[k * N + i], metres).
  bool all_distances = false;
  /// Culling (issue 11, swept/swept_bound.hpp). With `bounds` set (one prepared bound per motion
  /// row, in the batch's order, computed on the host once per motion), a (point, motion) pair
  /// whose certified lower bound LB(x) is >= `cap` is not given to the network: its true distance
  /// is >= cap. A motion's clearance is then min(cap, the network's minimum over its other points)
  /// and its point -1 when that is the cap (every point culled: no network work at all for it); culled entries
  /// of `all` hold cap. A bound without links (SweptBoundMotion::empty()) culls nothing. Throws
  /// std::invalid_argument for a bound count that is not the motion count or a cap that is not a
  /// finite value > 0.
  const std::vector<SweptBoundMotion>* bounds = nullptr;
  float cap = std::numeric_limits<float>::infinity();
  /// Optional, with culling: the points' CloudIndex, so that whole cells far from a motion are
  /// culled at once (CpuEvaluator; VkEngine culls on the device and does not need it). It must be
  /// built from exactly these points: std::invalid_argument otherwise.
  const CloudIndex* cloud_index = nullptr;
  /// Optional, with culling and `cloud_index`, without `all_distances`: a motion may be settled as
  /// soon as the network predicts some point at or below this value (m). Its answer is then that
  /// point's prediction: <= settle_below and >= the full minimum, not necessarily the minimum. A
  /// motion whose full minimum is above it is answered in full, as without it. For a caller that
  /// only compares the prediction with a margin (GCC-NN's first loop): CpuEvaluator visits the
  /// cells nearest to the motion first and stops there, each motion's rows on one thread (a
  /// single-motion call then uses one core whatever its thread count); an evaluator may ignore it
  /// (VkEngine does; settles() says which), since the full answer keeps this contract too. A
  /// settled answer and a full one can differ by float rounding (other GEMM tile sizes).
  /// -infinity: off.
  float settle_below = -std::numeric_limits<float>::infinity();
};

struct EvaluateResult {
  std::vector<MotionClearance> motions;  ///< one per motion
  std::vector<float> all;                ///< K x N when asked for, else empty
  int64_t network_pairs = 0;             ///< (point, motion) pairs the network evaluated
  double cull_seconds = 0;               ///< time spent on the bound and the compaction
};

/// One (cloud, motions, options) query of evaluateGroups(): the pointers must stay valid for the call.
struct EvaluateGroup {
  const PointCloud* points = nullptr;
  const MotionBatch* motions = nullptr;
  EvaluateOptions options;
};

/// A group's answer: its result, or the exception evaluate() would have thrown for it alone.
struct GroupOutcome {
  EvaluateResult result;
  std::exception_ptr error;
};

class ClearanceEvaluator {
 public:
  virtual ~ClearanceEvaluator() = default;
  /// Throws std::invalid_argument for an empty cloud or batch, a motion row of the wrong width,
  /// or non-finite values (naming the row); the evaluator stays usable afterwards.
  virtual EvaluateResult evaluate(const PointCloud& points, const MotionBatch& motions,
                                  const EvaluateOptions& options = {}) = 0;
  /// Several independent queries at once (the service batches requests of several clients this
  /// way, issue 13). Each group's outcome is exactly what evaluate() gives it alone: its result, or
  /// in `error` what evaluate() would have thrown (one group's bad input never touches another's).
  /// A backend may run the groups together (VkEngine: one submission for all); this default runs
  /// them one after another. Throws only for a failure of the whole call (a device lost mid-way).
  virtual std::vector<GroupOutcome> evaluateGroups(const std::vector<EvaluateGroup>& groups) {
    std::vector<GroupOutcome> out(groups.size());
    for (size_t g = 0; g < groups.size(); ++g) {
      try {
        out[g].result = evaluate(*groups[g].points, *groups[g].motions, groups[g].options);
      } catch (...) {
        out[g].error = std::current_exception();
      }
    }
    return out;
  }
  /// "cpu fp32 (2 threads)", "vulkan fp16 on NVIDIA H100 80GB HBM3", ...
  virtual std::string name() const = 0;
  /// Whether this evaluator acts on EvaluateOptions::settle_below (stops early) rather than
  /// ignoring it; GccNn settles only with one that does, since settled answers cost a second loop
  /// full predictions again.
  virtual bool settles() const { return false; }
};

}  // namespace swept
