#version 450
// The point-independent part of every layer, once per motion and layer:
//   motion_part[k][l][j] = b_l[j] + W_l[j, motion columns] . q_n(k),  q_n = (q - offset) .* scale.
// Grid-stride over K x layers x width.
//   aux_a: motion columns [layers][width][2 dof];  aux_b: biases [layers][width]
#extension GL_GOOGLE_include_directive : require
#include "engine_layout.glsl"

layout(local_size_x = 256) in;
layout(std430, binding = BINDING_AUX) readonly buffer Aux { float aux[]; };
layout(std430, binding = BINDING_MOTIONS) readonly buffer Motions { float motions[]; };
layout(std430, binding = BINDING_MOTION_PART) writeonly buffer MotionPart { float motion_part[]; };

void main() {
  const uint n = pc.width;
  const uint q_dim = 2 * pc.dof;
  const uint in_dim = pc.point_inputs + q_dim;  // q follows x (and b) in the input
  const uint total = pc.total_motions * pc.layers * n;
  for (uint e = gl_GlobalInvocationID.x; e < total; e += gl_NumWorkGroups.x * gl_WorkGroupSize.x) {
    const uint j = e % n;
    const uint l = (e / n) % pc.layers;
    const uint k = e / (n * pc.layers);
    float s = aux[pc.aux_b + l * n + j];
    const uint w = pc.aux_a + (l * n + j) * q_dim;
    for (uint m = 0; m < q_dim; ++m) {
      const float q = (motions[k * q_dim + m] - aux[pc.point_inputs + m]) * aux[in_dim + pc.point_inputs + m];
      s += aux[w + m] * q;
    }
    motion_part[e] = s;
  }
}
