#pragma once
// The bf16 GEMMs of CpuEvaluator (private): one oneDNN matmul per block, bf16 activations x bf16
// weights accumulated in fp32. Kept out of the public headers so that no oneDNN type leaks.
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

class Bf16Blocks {
 public:
  using RowMatrix = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  /// weights_t: per block W_h^T (width x width, row-major: K x N); tile_rows: the M of every GEMM.
  Bf16Blocks(const std::vector<RowMatrix>& weights_t, int tile_rows);
  ~Bf16Blocks();

  /// Per-thread state: the oneDNN stream and memory objects bound to that thread's buffers.
  struct Context;
  /// `src` (tile_rows x width bf16 bits) and `dst` (tile_rows x width fp32) stay fixed per context.
  std::unique_ptr<Context, void (*)(Context*)> makeContext(uint16_t* src, float* dst) const;
  /// dst = src * W_h^T of block `block`, on the calling thread only.
  void multiply(Context& context, int block) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace swept
