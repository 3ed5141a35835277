// The part of a residual block after its big product, for one (row, output) element:
//   a = product + W[j, point columns] . x_n + motion_part[k][layer][j]
//   h_out = h_in + s_j * ReLU(a)
// The 3 point columns are added here, 3 multiply-adds beside the width of the product, rather
// than stored per point and block (N x blocks x width floats of memory traffic would cost more).
// A bound-input network adds its fourth point column, b_n * W[j, b] (bound_input.glsl).
//   aux_a: this block's point columns [width][3];  aux_b: this block's scale [width]
// Needs block_buffers.glsl (h_in, h_out, aux, point_normalized, motion_part, pair_bound) before inclusion.
void storeBlockOutput(uint row, uint col, float product) {
  const uint n = pc.width;
  const vec3 x = point_normalized[rowPoint(row)].xyz;
  const uint w = pc.aux_a + 3 * col;
  float a = product + dot(x, vec3(aux[w], aux[w + 1], aux[w + 2])) +
            motion_part[(rowMotion(row) * pc.layers + pc.layer) * n + col];
  if (hasBoundInput()) a += rowBoundNormalized(row) * boundWeight(pc.layer, col);
  const uint e = row * n + col;
  h_out[e] = store_t(float(h_in[e]) + aux[pc.aux_b + col] * max(a, 0.0));
}
