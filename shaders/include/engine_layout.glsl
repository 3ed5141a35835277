// Descriptor bindings and push constants shared by every engine shader (host/src/vk/vk_engine.cpp
// binds one descriptor set of this layout; each shader declares only the buffers it touches).
//
// A request is N points x K motions. Rows of the activation buffers are (motion, point) pairs of one
// chunk, motion-major: row = local_motion * chunk_points + local_point. Distances are motion-major
// over the whole request: dist[motion * total_points + point].
//
// aux (fp32) holds the small tensors; offsets are in floats (AuxLayout in host/src/vk/vk_engine.cpp):
//   input_offset[in], input_scale[in], input point columns [width][3],
//   motion columns of every layer [layers][width][2 dof], biases [layers][width],
//   per block: point columns [width][3], scale [width]; output weight [width], output bias, scale;
//   with a bound input (bound_input.glsl) its section at aux_bound. input_offset and input_scale
//   hold point_inputs (3, or 4 with the bound b after x) + 2 dof values.
#define BINDING_H_IN 0
#define BINDING_H_OUT 1
#define BINDING_WEIGHTS 2
#define BINDING_AUX 3
#define BINDING_POINT_NORMALIZED 4
#define BINDING_POINT_PART 5
#define BINDING_MOTION_PART 6
#define BINDING_DIST 7
#define BINDING_RESULT 8
#define BINDING_POINTS 9
#define BINDING_MOTIONS 10
// Culling (issue 11; cull_*.comp): compacted pairs, the motions' bound arrays, their index, and
// the scan's flags and group counts.
#define BINDING_PAIRS 11
#define BINDING_CULL_DATA 12
#define BINDING_CULL_INDEX 13
#define BINDING_SCAN 14
// Bound-input networks (issue 12; bound_input.glsl): per pair e = motion * N + point the bound's
// value from cull_flags.comp's BOUND_VALUE pass.
#define BINDING_PAIR_BOUND 15

layout(push_constant) uniform EnginePush {
  uint rows;           // rows of this chunk: chunk_motions * chunk_points
  uint chunk_points;   // points per motion in this chunk
  uint point_offset;   // first point of the chunk in the request
  uint motion_offset;  // first motion of the chunk in the request
  uint total_points;   // N
  uint total_motions;  // K
  uint width;          // n
  uint layers;         // blocks + 1: layer 0 is the input layer, layer b the b-th block
  uint dof;
  uint layer;          // the layer a block dispatch computes (1..blocks)
  uint weight_offset;  // element offset of this block's width x width matrix in `weights`
  uint aux_a;          // aux offsets; what each means is written in the shader using it
  uint aux_b;
  uint aux_c;
  uint compact;        // 1: rows are the compacted pairs pairs[pair_offset + row] = motion * N + point
  uint pair_offset;
  float cap;           // culling: a pair whose bound is >= cap is culled
  uint scan_groups;    // culling: workgroups of the flag pass (1024 pairs each)
  uint cull_c0;        // culling: this flag dispatch tests the bound's chunks [cull_c0, cull_c1)
  uint cull_c1;        //   (slices keep a shader's loop iterations under llvmpipe's cap; vk_engine.cpp)
  uint point_inputs;   // per-point input columns: 3 (x), or 4 (x, b) for a bound-input network
  uint aux_bound;      // bound-input networks: first float of the bound section of aux
  float query_cap;     // bound-input networks: the bound is computed up to this (cap or clamp)
} pc;

// Written by cull_scatter.comp, read by every shader that maps a row to its pair.
layout(std430, binding = BINDING_PAIRS) buffer Pairs { uint pairs[]; };

// One (motion, point) pair of a chunk row.
uint rowMotion(uint row) {
  return pc.compact != 0u ? pairs[pc.pair_offset + row] / pc.total_points : pc.motion_offset + row / pc.chunk_points;
}
uint rowPoint(uint row) {
  return pc.compact != 0u ? pairs[pc.pair_offset + row] % pc.total_points : pc.point_offset + row % pc.chunk_points;
}
// Its pair number motion * N + point (the index of dist and pair_bound).
uint rowPair(uint row) {
  return pc.compact != 0u ? pairs[pc.pair_offset + row] : rowMotion(row) * pc.total_points + rowPoint(row);
}
