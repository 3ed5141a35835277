#version 450
// Per motion, the minimum distance over the request's N points and the lowest point index that
// attains it: one workgroup per motion, so no final pass and no atomics. Each invocation scans a
// strided share in increasing index order keeping strict improvements (lowest index on ties), then
// the workgroup combines with subgroupMin (SUBGROUP_ARITHMETIC) or a shared-memory tree, both
// ordered by (distance, index). NaN distances are never selected; a motion whose every distance is
// NaN reports index 0xffffffff for the host to refuse.
#extension GL_GOOGLE_include_directive : require
#include "engine_layout.glsl"
#ifdef SUBGROUP_ARITHMETIC
#extension GL_KHR_shader_subgroup_arithmetic : require
#endif

layout(local_size_x = 256) in;
layout(std430, binding = BINDING_DIST) readonly buffer Dist { float dist[]; };
struct Clearance { float distance; uint point; };
layout(std430, binding = BINDING_RESULT) writeonly buffer Result { Clearance result[]; };

const uint NONE = 0xffffffffu;
shared float best_distance[256];
shared uint best_point[256];

bool better(float d, uint i, float best_d, uint best_i) {
  return d < best_d || (d == best_d && i < best_i);
}

void main() {
  const uint k = gl_WorkGroupID.x;
  const uint tid = gl_LocalInvocationID.x;
  const uint n = pc.total_points;
  float best = uintBitsToFloat(0x7f800000u);  // +infinity
  uint index = NONE;
  for (uint i = tid; i < n; i += gl_WorkGroupSize.x) {
    const float d = dist[k * n + i];
    if (d < best || (index == NONE && d == best)) { best = d; index = i; }
  }
#ifdef SUBGROUP_ARITHMETIC
  const float group_best = subgroupMin(best);
  const uint group_index = subgroupMin(best == group_best ? index : NONE);
  if (subgroupElect()) {
    best_distance[gl_SubgroupID] = group_best;
    best_point[gl_SubgroupID] = group_index;
  }
  barrier();
  if (tid == 0) {
    for (uint s = 1; s < gl_NumSubgroups; ++s) {
      if (better(best_distance[s], best_point[s], best_distance[0], best_point[0])) {
        best_distance[0] = best_distance[s];
        best_point[0] = best_point[s];
      }
    }
    result[k] = Clearance(best_distance[0], best_point[0]);
  }
#else
  best_distance[tid] = best;
  best_point[tid] = index;
  barrier();
  for (uint half_size = gl_WorkGroupSize.x / 2; half_size > 0; half_size /= 2) {
    if (tid < half_size &&
        better(best_distance[tid + half_size], best_point[tid + half_size], best_distance[tid], best_point[tid])) {
      best_distance[tid] = best_distance[tid + half_size];
      best_point[tid] = best_point[tid + half_size];
    }
    barrier();
  }
  if (tid == 0) result[k] = Clearance(best_distance[0], best_point[0]);
#endif
}
