#version 450
// One residual block on tensor cores through GL_NV_cooperative_matrix (chosen at run time where
// the device has VK_NV_cooperative_matrix with 16x16x16 fp16 x fp16 -> fp32 at subgroup scope).
// Same bindings, push constants and epilogue as block.comp, which stays the reference.
// A workgroup computes 64 rows x 64 outputs with 4 subgroups, each 32 x 32 as 2 x 2 fragments;
// fp32 accumulators go through shared memory to the per-element epilogue.
// Preconditions (checked on the host): width % 64 == 0, and the activation buffers hold the
// chunk's rows rounded up to 64 (rows past pc.rows are read but never stored).
// Only compile-checked on our machines (lavapipe has no cooperative matrix).
#extension GL_GOOGLE_include_directive : require
#extension GL_NV_cooperative_matrix : require
#extension GL_KHR_memory_scope_semantics : require
#extension GL_KHR_shader_subgroup_basic : require
#define STORE_F16
#include "precision.glsl"
#include "engine_layout.glsl"
#include "block_buffers.glsl"
#include "block_epilogue.glsl"

layout(local_size_x_id = 0) in;  // 4 subgroups: 4 * subgroup size

const uint TILE = 64;
shared float c_tile[TILE * TILE];

void main() {
  const uint n = pc.width;
  const uint row0 = gl_WorkGroupID.x * TILE;
  const uint col0 = gl_WorkGroupID.y * TILE;
  const uint sub_row = row0 + (gl_SubgroupID / 2) * 32;
  const uint sub_col = col0 + (gl_SubgroupID % 2) * 32;

  fcoopmatNV<32, gl_ScopeSubgroup, 16, 16> acc[2][2];
  for (int i = 0; i < 2; ++i)
    for (int j = 0; j < 2; ++j) acc[i][j] = fcoopmatNV<32, gl_ScopeSubgroup, 16, 16>(0.0);

  for (uint k0 = 0; k0 < n; k0 += 16) {
    fcoopmatNV<16, gl_ScopeSubgroup, 16, 16> a[2];
    fcoopmatNV<16, gl_ScopeSubgroup, 16, 16> b[2];
    for (int i = 0; i < 2; ++i) coopMatLoadNV(a[i], h_in, (sub_row + 16 * i) * n + k0, n, false);
    // W_h is stored [output][input] row-major, which is W_h^T column-major.
    for (int j = 0; j < 2; ++j) coopMatLoadNV(b[j], weights, pc.weight_offset + (sub_col + 16 * j) * n + k0, n, true);
    for (int i = 0; i < 2; ++i)
      for (int j = 0; j < 2; ++j) acc[i][j] = coopMatMulAddNV(a[i], b[j], acc[i][j]);
  }
  for (int i = 0; i < 2; ++i)
    for (int j = 0; j < 2; ++j)
      coopMatStoreNV(acc[i][j], c_tile, (sub_row - row0 + 16 * i) * TILE + (sub_col - col0 + 16 * j), TILE, false);
  // This module uses the Vulkan memory model (the cooperative-matrix extension needs it), where
  // shared-memory writes are made available and visible to the workgroup explicitly.
  controlBarrier(gl_ScopeWorkgroup, gl_ScopeWorkgroup, gl_StorageSemanticsShared,
                 gl_SemanticsAcquireRelease | gl_SemanticsMakeAvailable | gl_SemanticsMakeVisible);

  for (uint e = gl_LocalInvocationID.x; e < TILE * TILE; e += gl_WorkGroupSize.x) {
    const uint row = row0 + e / TILE, col = col0 + e % TILE;
    if (row < pc.rows) storeBlockOutput(row, col, c_tile[e]);
  }
}
