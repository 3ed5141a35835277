#pragma once
// The block GEMMs of CpuEvaluator (private): one oneDNN matmul shape for every block, fp32 x fp32
// or bf16 x bf16 (accumulated in fp32), fp32 out. Kept out of the public headers so that no
// oneDNN type leaks.
#include <cstdint>
#include <memory>
#include <vector>

#include <Eigen/Core>

namespace swept {

/// Round-to-nearest-even fp32 -> bf16 (bits), the conversion AVX512_BF16's vcvtneps2bf16 does.
inline uint16_t toBf16(float v) {
  uint32_t bits;
  __builtin_memcpy(&bits, &v, 4);
  return static_cast<uint16_t>((bits + 0x7fffu + ((bits >> 16) & 1u)) >> 16);
}

class DnnlBlockGemm {
 public:
  using RowMatrix = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  /// weights_t: per block W_h^T (width x width, row-major: K x N); tile_rows: the M of every GEMM;
  /// bf16: activations and weights in bf16 (else fp32).
  DnnlBlockGemm(const std::vector<RowMatrix>& weights_t, int tile_rows, bool bf16);
  ~DnnlBlockGemm();
  bool bf16() const { return bf16_; }

  /// Per-thread state: the oneDNN stream and memory objects bound to that thread's buffers.
  struct Context;
  /// `src` (tile_rows x width, bf16 bits or fp32, row-major) and `dst` (tile_rows x width fp32)
  /// stay fixed per context.
  std::unique_ptr<Context, void (*)(Context*)> makeContext(void* src, float* dst) const;
  /// dst = src * W_h^T of block `block`, on the calling thread only.
  void multiply(Context& context, int block) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  bool bf16_;
};

}  // namespace swept
