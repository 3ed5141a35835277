// Buffers of a residual block dispatch (see engine_layout.glsl).
layout(std430, binding = BINDING_H_IN) readonly buffer HIn { store_t h_in[]; };
layout(std430, binding = BINDING_H_OUT) writeonly buffer HOut { store_t h_out[]; };
layout(std430, binding = BINDING_WEIGHTS) readonly buffer Weights { store_t weights[]; };
layout(std430, binding = BINDING_AUX) readonly buffer Aux { float aux[]; };
layout(std430, binding = BINDING_POINT_NORMALIZED) readonly buffer PointNormalized { vec4 point_normalized[]; };
layout(std430, binding = BINDING_MOTION_PART) readonly buffer MotionPart { float motion_part[]; };
#include "bound_input.glsl"
