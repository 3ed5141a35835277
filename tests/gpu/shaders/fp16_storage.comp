#version 450
// Round trip of fp16 in storage buffers (storageBuffer16BitAccess): out = 2 * in + 1 computed in
// fp32 and stored back as fp16.
#extension GL_EXT_shader_16bit_storage : require
#extension GL_EXT_shader_explicit_arithmetic_types_float16 : require
layout(local_size_x = 64) in;
layout(std430, binding = 0) readonly buffer In { float16_t values_in[]; };
layout(std430, binding = 1) writeonly buffer Out { float16_t values_out[]; };
layout(push_constant) uniform Push { uint count; } pc;
void main() {
  const uint i = gl_GlobalInvocationID.x;
  if (i < pc.count) values_out[i] = float16_t(2.0 * float(values_in[i]) + 1.0);
}
