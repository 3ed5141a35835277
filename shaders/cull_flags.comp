#version 450
// Culling, pass 1 of 3: per (motion, point) pair e = motion * N + point, flag = keepPair(...) into
// scan[e], and per workgroup of 1024 pairs (4 consecutive per invocation) the number kept into
// scan[N K + group]. Dispatched once per slice of chunks [cull_c0, cull_c1) (cull_bound.glsl): a
// later slice tests only the pairs no earlier one kept, and the last slice's counts stand.
//
// With BOUND_VALUE (a network that takes the bound as input, issue 12) the pass computes the
// bound's value instead, as CpuEvaluator does: pair_bound[e] = SweptBound::lowerBound up to
// query_cap (the cap when culling, else the network's clamp), carried from slice to slice, and the
// pair is kept iff that value is below cap (+infinity without culling) and its motion has a bound.
// A motion without one (SweptBoundMotion::empty()) gets no network rows and the distance
// -infinity (predicted in collision) for every point.
#extension GL_GOOGLE_include_directive : require
#include "engine_layout.glsl"
#include "cull_bound.glsl"

layout(local_size_x = 256) in;
layout(std430, binding = BINDING_SCAN) buffer Scan { uint scan[]; };
#ifdef BOUND_VALUE
layout(std430, binding = BINDING_PAIR_BOUND) buffer PairBound { float pair_bound[]; };
layout(std430, binding = BINDING_DIST) writeonly buffer Dist { float dist[]; };
#endif
shared uint partial[256];

void main() {
  const uint total = pc.total_points * pc.total_motions;
  const uint tid = gl_LocalInvocationID.x;
  const uint first = gl_WorkGroupID.x * 1024u + 4u * tid;
  uint kept = 0u;
  for (uint j = 0u; j < 4u; ++j) {
    const uint e = first + j;
    if (e >= total) break;
#ifdef BOUND_VALUE
    const uint motion = e / pc.total_points;
    const bool has_bound = cull_index[8u * motion] != 0u;
    float value = pc.cull_c0 > 0u ? pair_bound[e] : pc.query_cap;
    if (has_bound) value = pairBound(motion, e % pc.total_points, pc.cull_c0, pc.cull_c1, value);
    else dist[e] = uintBitsToFloat(0xff800000u);  // -infinity
    pair_bound[e] = value;
    const uint flag = has_bound && value < pc.cap ? 1u : 0u;
#else
    const bool before = pc.cull_c0 > 0u && scan[e] != 0u;
    const uint flag = before || keepPair(e / pc.total_points, e % pc.total_points, pc.cull_c0, pc.cull_c1) ? 1u : 0u;
#endif
    scan[e] = flag;
    kept += flag;
  }
  partial[tid] = kept;
  barrier();
  for (uint half_size = 128u; half_size > 0u; half_size /= 2u) {
    if (tid < half_size) partial[tid] += partial[tid + half_size];
    barrier();
  }
  if (tid == 0u) scan[total + gl_WorkGroupID.x] = partial[0];
}
