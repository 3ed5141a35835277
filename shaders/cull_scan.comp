#version 450
// Culling, pass 2 of 3: one workgroup turns the per-group counts scan[N K + g] (g < scan_groups)
// into exclusive offsets in place, 256 at a time with a running carry, and writes the number of
// kept pairs to scan[N K + scan_groups] for the host.
#extension GL_GOOGLE_include_directive : require
#include "engine_layout.glsl"

layout(local_size_x = 256) in;
layout(std430, binding = BINDING_SCAN) buffer Scan { uint scan[]; };
shared uint tile[256];

void main() {
  const uint base = pc.total_points * pc.total_motions;
  const uint tid = gl_LocalInvocationID.x;
  uint carry = 0u;
  for (uint g0 = 0u; g0 < pc.scan_groups; g0 += 256u) {
    const uint g = g0 + tid;
    const uint value = g < pc.scan_groups ? scan[base + g] : 0u;
    tile[tid] = value;
    barrier();
    // Hillis-Steele inclusive scan over the tile.
    for (uint offset = 1u; offset < 256u; offset *= 2u) {
      const uint add = tid >= offset ? tile[tid - offset] : 0u;
      barrier();
      tile[tid] += add;
      barrier();
    }
    if (g < pc.scan_groups) scan[base + g] = carry + tile[tid] - value;
    carry += tile[255];
    barrier();
  }
  if (tid == 0u) scan[base + pc.scan_groups] = carry;
}
