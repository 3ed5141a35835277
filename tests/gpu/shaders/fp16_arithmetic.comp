#version 450
// fp16 arithmetic (shaderFloat16): out = a * b + c with float16_t operands, as block.comp's fp16
// variant multiplies.
#extension GL_EXT_shader_16bit_storage : require
#extension GL_EXT_shader_explicit_arithmetic_types_float16 : require
layout(local_size_x = 64) in;
layout(std430, binding = 0) readonly buffer In { float16_t values_in[]; };
layout(std430, binding = 1) writeonly buffer Out { float16_t values_out[]; };
layout(push_constant) uniform Push { uint count; } pc;
void main() {
  const uint i = gl_GlobalInvocationID.x;
  if (i < pc.count) {
    const float16_t a = values_in[i];
    values_out[i] = a * a + float16_t(0.5);
  }
}
