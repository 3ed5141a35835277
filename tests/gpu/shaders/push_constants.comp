#version 450
// Push constants of several types in one block: out[i] = scale * i + offset, for i < count.
layout(local_size_x = 64) in;
layout(std430, binding = 0) writeonly buffer Out { float values_out[]; };
layout(push_constant) uniform Push { uint count; float scale; float offset; } pc;
void main() {
  const uint i = gl_GlobalInvocationID.x;
  if (i < pc.count) values_out[i] = pc.scale * float(i) + pc.offset;
}
