#version 450
// One residual block over a chunk of rows, the portable path (every Vulkan 1.2 device): a tiled
// matrix product h_in [rows x n] * W_h^T [n x n] through shared memory, then the block epilogue.
// Each workgroup computes TILE_M rows x TILE_N outputs, each invocation THREAD_M x THREAD_N of them
// (strided, so neighbouring invocations touch neighbouring shared-memory words). Tile sizes are
// specialization constants chosen by the host per device; the workgroup size must be
// (TILE_M / THREAD_M) * (TILE_N / THREAD_N). Rows and widths need not divide the tiles.
#extension GL_GOOGLE_include_directive : require
#include "precision.glsl"
#include "engine_layout.glsl"
#include "block_buffers.glsl"
#include "block_epilogue.glsl"

layout(constant_id = 0) const uint TILE_M = 64;
layout(constant_id = 1) const uint TILE_N = 64;
layout(constant_id = 2) const uint TILE_K = 16;
layout(constant_id = 3) const uint THREAD_M = 4;
layout(constant_id = 4) const uint THREAD_N = 4;
layout(local_size_x_id = 5) in;

shared acc_t a_tile[TILE_K * TILE_M];  // [k][row]
shared acc_t b_tile[TILE_K * TILE_N];  // [k][output]

void main() {
  const uint n = pc.width;
  const uint threads = gl_WorkGroupSize.x;
  const uint threads_n = TILE_N / THREAD_N;
  const uint threads_m = TILE_M / THREAD_M;
  const uint tid = gl_LocalInvocationID.x;
  const uint tx = tid % threads_n;
  const uint ty = tid / threads_n;
  const uint row0 = gl_WorkGroupID.x * TILE_M;
  const uint col0 = gl_WorkGroupID.y * TILE_N;

  // fp32 accumulators across k-tiles; with ARITH_F16 the TILE_K products of one tile are summed
  // in fp16 first (packed fp16 multiply-adds), which bounds fp16 rounding growth to TILE_K terms:
  // one fp16 sum over a 512-wide row exceeded 0.5 mm on random 5x512 weights.
  float acc[THREAD_M * THREAD_N];
  for (uint i = 0; i < THREAD_M * THREAD_N; ++i) acc[i] = 0.0;

  for (uint k0 = 0; k0 < n; k0 += TILE_K) {
    // Consecutive invocations load consecutive k of one row: contiguous global reads.
    for (uint e = tid; e < TILE_M * TILE_K; e += threads) {
      const uint r = e / TILE_K, kk = e % TILE_K;
      const uint row = row0 + r, k = k0 + kk;
      a_tile[kk * TILE_M + r] = (row < pc.rows && k < n) ? acc_t(h_in[row * n + k]) : acc_t(0);
    }
    for (uint e = tid; e < TILE_N * TILE_K; e += threads) {
      const uint c = e / TILE_K, kk = e % TILE_K;
      const uint col = col0 + c, k = k0 + kk;
      b_tile[kk * TILE_N + c] = (col < n && k < n) ? acc_t(weights[pc.weight_offset + col * n + k]) : acc_t(0);
    }
    barrier();
    acc_t tile_sum[THREAD_M * THREAD_N];
    for (uint i = 0; i < THREAD_M * THREAD_N; ++i) tile_sum[i] = acc_t(0);
    for (uint kk = 0; kk < TILE_K; ++kk) {
      acc_t a[THREAD_M];
      acc_t b[THREAD_N];
      for (uint i = 0; i < THREAD_M; ++i) a[i] = a_tile[kk * TILE_M + ty + i * threads_m];
      for (uint j = 0; j < THREAD_N; ++j) b[j] = b_tile[kk * TILE_N + tx + j * threads_n];
      for (uint i = 0; i < THREAD_M; ++i) {
        for (uint j = 0; j < THREAD_N; ++j) tile_sum[i * THREAD_N + j] += a[i] * b[j];
      }
    }
    for (uint i = 0; i < THREAD_M * THREAD_N; ++i) acc[i] += float(tile_sum[i]);
    barrier();
  }

  for (uint i = 0; i < THREAD_M; ++i) {
    const uint row = row0 + ty + i * threads_m;
    if (row >= pc.rows) continue;
    for (uint j = 0; j < THREAD_N; ++j) {
      const uint col = col0 + tx + j * threads_n;
      if (col < n) storeBlockOutput(row, col, acc[i * THREAD_N + j]);
    }
  }
}
