#version 450
// The output layer: dist[motion * N + point] = (w_out . h + b_out) * output_scale, metres, fp32;
// a bound-input network with base adds the row's b (bound_input.glsl) after the scale, in fp32.
// With SUBGROUP_ARITHMETIC one subgroup per row (lanes stride the width, subgroupAdd), else one
// invocation per row. ROWS_PER_GROUP rows per workgroup either way.
//   aux_a: output weight [width], then output bias and output_scale
#extension GL_GOOGLE_include_directive : require
#include "precision.glsl"
#include "engine_layout.glsl"
#ifdef SUBGROUP_ARITHMETIC
#extension GL_KHR_shader_subgroup_arithmetic : require
#endif

layout(local_size_x = 64) in;
layout(constant_id = 0) const uint ROWS_PER_GROUP = 16;
layout(std430, binding = BINDING_H_IN) readonly buffer HIn { store_t h_in[]; };
layout(std430, binding = BINDING_AUX) readonly buffer Aux { float aux[]; };
layout(std430, binding = BINDING_DIST) writeonly buffer Dist { float dist[]; };
#include "bound_input.glsl"

float rowDot(uint row, uint first, uint stride) {
  const uint n = pc.width;
  float s = 0.0;
  for (uint k = first; k < n; k += stride) s += float(h_in[row * n + k]) * aux[pc.aux_a + k];
  return s;
}

void storeDistance(uint row, float s) {
  const float out_mm = s + aux[pc.aux_a + pc.width];
  float d = out_mm * aux[pc.aux_a + pc.width + 1];
  if (hasBoundInput() && boundIsBase()) d += rowBound(row);
  dist[rowMotion(row) * pc.total_points + rowPoint(row)] = d;
}

void main() {
  const uint first_row = gl_WorkGroupID.x * ROWS_PER_GROUP;
  const uint end_row = min(first_row + ROWS_PER_GROUP, pc.rows);
#ifdef SUBGROUP_ARITHMETIC
  for (uint row = first_row + gl_SubgroupID; row < end_row; row += gl_NumSubgroups) {
    const float s = subgroupAdd(rowDot(row, gl_SubgroupInvocationID, gl_SubgroupSize));
    if (subgroupElect()) storeDistance(row, s);
  }
#else
  for (uint row = first_row + gl_LocalInvocationID.x; row < end_row; row += gl_WorkGroupSize.x) {
    storeDistance(row, rowDot(row, 0, 1));
  }
#endif
}
