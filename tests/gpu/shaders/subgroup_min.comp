#version 450
// subgroupMin / subgroupElect as reduce_min.comp uses them: each subgroup writes its minimum at
// its first invocation's index, and every invocation writes the subgroup size.
#extension GL_KHR_shader_subgroup_arithmetic : require
layout(local_size_x = 64) in;
layout(std430, binding = 0) readonly buffer In { float values_in[]; };
layout(std430, binding = 1) writeonly buffer Out { float minima[]; };
layout(std430, binding = 2) writeonly buffer Size { uint subgroup_size[]; };
void main() {
  const uint i = gl_GlobalInvocationID.x;
  const float m = subgroupMin(values_in[i]);
  if (subgroupElect()) minima[i] = m;
  subgroup_size[i] = gl_SubgroupSize;
}
