#version 450
// Culling, pass 3 of 3: every kept pair e gets its place in pairs[] (motion-major order kept):
// the group's offset from pass 2 plus the kept pairs before it in the group (a shared-memory scan
// of the invocations' counts of 4).
#extension GL_GOOGLE_include_directive : require
#include "engine_layout.glsl"

layout(local_size_x = 256) in;
layout(std430, binding = BINDING_SCAN) readonly buffer Scan { uint scan[]; };
shared uint tile[256];

void main() {
  const uint total = pc.total_points * pc.total_motions;
  const uint tid = gl_LocalInvocationID.x;
  const uint first = gl_WorkGroupID.x * 1024u + 4u * tid;
  uint flags[4];
  uint mine = 0u;
  for (uint j = 0u; j < 4u; ++j) {
    const uint e = first + j;
    flags[j] = e < total ? scan[e] : 0u;
    mine += flags[j];
  }
  tile[tid] = mine;
  barrier();
  for (uint offset = 1u; offset < 256u; offset *= 2u) {
    const uint add = tid >= offset ? tile[tid - offset] : 0u;
    barrier();
    tile[tid] += add;
    barrier();
  }
  uint at = scan[total + gl_WorkGroupID.x] + tile[tid] - mine;
  for (uint j = 0u; j < 4u; ++j) {
    if (flags[j] != 0u) pairs[at++] = first + j;
  }
}
