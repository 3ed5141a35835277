#version 450
// h_0 of every (motion, point) row of a chunk: point part + motion part of the input layer; no
// multiply-adds are left for N x K. Grid-stride over rows x width. A bound-input network adds
// b_n * W_in[j, b] (bound_input.glsl), b_n per row.
#extension GL_GOOGLE_include_directive : require
#include "precision.glsl"
#include "engine_layout.glsl"

layout(local_size_x = 256) in;
layout(std430, binding = BINDING_POINT_PART) readonly buffer PointPart { float point_part[]; };
layout(std430, binding = BINDING_MOTION_PART) readonly buffer MotionPart { float motion_part[]; };
layout(std430, binding = BINDING_H_OUT) writeonly buffer HOut { store_t h_out[]; };
layout(std430, binding = BINDING_AUX) readonly buffer Aux { float aux[]; };
#include "bound_input.glsl"

void main() {
  const uint n = pc.width;
  const uint total = pc.rows * n;
  for (uint e = gl_GlobalInvocationID.x; e < total; e += gl_NumWorkGroups.x * gl_WorkGroupSize.x) {
    const uint row = e / n, j = e % n;
    float h = point_part[rowPoint(row) * n + j] + motion_part[rowMotion(row) * pc.layers * n + j];
    if (hasBoundInput()) h += rowBoundNormalized(row) * boundWeight(0u, j);
    h_out[e] = store_t(h);
  }
}
