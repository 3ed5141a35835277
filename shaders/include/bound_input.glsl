// The bound input of a network that takes it (Network::bound_input, issue 12): per row the value
// b = min(LB, clamp) of its pair, from pair_bound (written by cull_flags.comp's BOUND_VALUE pass),
// normalized as CpuEvaluator does, (b - input_offset[3]) * input_scale[3]. b, its normalization
// and its products stay fp32 in every precision variant (precision.glsl: the point parts and the
// output layer are fp32; only the activations are stored in fp16).
//   aux at pc.aux_bound: clamp, input_offset[3], input_scale[3], base (1: the output adds b), then
//   the b column of every layer's weight [layers][width] (layer 0 the input layer).
// Needs engine_layout.glsl and aux declared before inclusion; every function but hasBoundInput
// only for pc.point_inputs == 4.
layout(std430, binding = BINDING_PAIR_BOUND) readonly buffer PairBound { float pair_bound[]; };

bool hasBoundInput() { return pc.point_inputs == 4u; }
float rowBound(uint row) {
  return min(pair_bound[rowPair(row)], aux[pc.aux_bound]);
}
float rowBoundNormalized(uint row) { return (rowBound(row) - aux[pc.aux_bound + 1u]) * aux[pc.aux_bound + 2u]; }
bool boundIsBase() { return aux[pc.aux_bound + 3u] != 0.0; }
float boundWeight(uint layer, uint j) { return aux[pc.aux_bound + 4u + layer * pc.width + j]; }
