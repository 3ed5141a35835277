#pragma once
// CpuEvaluator: the network on the CPU, batched over points x motions on all cores. The work that
// does not depend on the point (the (q0, q1) columns of the first layer and of every block) is
// computed once per motion, the point columns once per point. The block GEMMs go through oneDNN,
// fp32 or bf16 (on CPUs with AVX512_BF16); SWEPT_CPU_GEMM=eigen selects Eigen's fp32 GEMM instead
// (oneDNN's was 1.4x faster per core here). It is the reference every other fast backend is
// compared to, and is itself tested against evaluateReference (double precision).
#include <memory>
#include <string>

#include "swept/evaluator.hpp"
#include "swept/network.hpp"

namespace swept {

class CpuEvaluator final : public ClearanceEvaluator {
 public:
  enum class Precision { Fp32, Bf16 };

  /// threads = 0 uses every core. Throws std::invalid_argument for an invalid network, or for
  /// Bf16 on a CPU without AVX512_BF16 (saying so).
  explicit CpuEvaluator(Network net, Precision precision = Precision::Fp32, int threads = 0);
  ~CpuEvaluator() override;

  EvaluateResult evaluate(const PointCloud& points, const MotionBatch& motions,
                          const EvaluateOptions& options = {}) override;
  std::string name() const override;
  bool settles() const override { return true; }

  const Network& network() const;
  static bool bf16Supported();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace swept
