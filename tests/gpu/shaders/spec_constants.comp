#version 450
// Specialization constants as block.comp uses them: a workgroup size (local_size_x_id), a shared
// array sized by one, and a plain value. Each workgroup sums VALUE over its invocations through
// shared memory: out[group] = VALUE * WORKGROUP_SIZE, out_size[group] = gl_WorkGroupSize.x.
layout(local_size_x_id = 0) in;
layout(constant_id = 1) const uint VALUE = 1;
layout(constant_id = 2) const uint SHARED_SIZE = 32;
layout(std430, binding = 0) writeonly buffer Out { uint sums[]; };
layout(std430, binding = 1) writeonly buffer Size { uint sizes[]; };
shared uint scratch[SHARED_SIZE];
void main() {
  const uint tid = gl_LocalInvocationID.x;
  if (tid < SHARED_SIZE) scratch[tid] = 0;
  barrier();
  atomicAdd(scratch[tid % SHARED_SIZE], VALUE);
  barrier();
  if (tid == 0) {
    uint s = 0;
    for (uint i = 0; i < SHARED_SIZE; ++i) s += scratch[i];
    sums[gl_WorkGroupID.x] = s;
    sizes[gl_WorkGroupID.x] = gl_WorkGroupSize.x;
  }
}
