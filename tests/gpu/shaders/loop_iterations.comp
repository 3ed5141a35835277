#version 450
// Two loops in a row, `first` then `second` iterations, each adding ones read from a buffer (so
// that no compiler folds them): out = (iterations done by the first, by the second). A conformant
// device does them all; llvmpipe stops all loops of an invocation after 65535 together
// (LP_MAX_TGSI_LOOP_ITERATIONS), which is why vk_engine.cpp slices the culling flag pass.
layout(local_size_x = 1) in;
layout(std430, binding = 0) readonly buffer Ones { uint ones[4]; };
layout(std430, binding = 1) writeonly buffer Out { uint done[2]; };
layout(push_constant) uniform Push { uint first; uint second; } pc;
void main() {
  uint a = 0u, b = 0u;
  for (uint i = 0u; i < pc.first; ++i) a += ones[i & 3u];
  for (uint i = 0u; i < pc.second; ++i) b += ones[i & 3u];
  done[0] = a;
  done[1] = b;
}
