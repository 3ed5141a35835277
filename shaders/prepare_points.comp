#version 450
// The point part of the input layer, once per point: x_n = (x - offset) .* scale and
// point_part[i][j] = W_in[j, 0:3] . x_n. Grid-stride over N x width.
//   aux_a: input point columns [width][3]
#extension GL_GOOGLE_include_directive : require
#include "engine_layout.glsl"

layout(local_size_x = 256) in;
layout(std430, binding = BINDING_AUX) readonly buffer Aux { float aux[]; };
layout(std430, binding = BINDING_POINTS) readonly buffer Points { float points[]; };
layout(std430, binding = BINDING_POINT_NORMALIZED) writeonly buffer PointNormalized { vec4 point_normalized[]; };
layout(std430, binding = BINDING_POINT_PART) writeonly buffer PointPart { float point_part[]; };

void main() {
  const uint n = pc.width;
  const uint total = pc.total_points * n;
  const uint in_dim = pc.point_inputs + 2 * pc.dof;  // input_scale follows input_offset[in_dim]
  for (uint e = gl_GlobalInvocationID.x; e < total; e += gl_NumWorkGroups.x * gl_WorkGroupSize.x) {
    const uint i = e / n, j = e % n;
    vec3 x = vec3(points[3 * i], points[3 * i + 1], points[3 * i + 2]);
    x = (x - vec3(aux[0], aux[1], aux[2])) * vec3(aux[in_dim], aux[in_dim + 1], aux[in_dim + 2]);
    const uint w = pc.aux_a + 3 * j;
    point_part[e] = dot(x, vec3(aux[w], aux[w + 1], aux[w + 2]));
    if (j == 0) point_normalized[i] = vec4(x, 0.0);
  }
}
