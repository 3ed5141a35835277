// The swept bound of host/src/geometry/swept_bound.cpp on the device: the same arrays, the same
// float operations in the same order, so that CPU and device cull the same pairs (up to the last
// bit of sqrt and fused multiply-adds, which tests keep away from by leaving out pairs within
// 1e-4 m of the cap). Needs engine_layout.glsl.
//   cull_index, per motion 8 uints: links, substeps, chunks, chunk, first float of its nodes, of
//   its link capsules, of its sphere capsules, first uint of its meta: the first float of its group
//   capsules, then per link (sphere offset, group offset, group count) in capsules.
// keepPair answers the culling test; pairBound computes the bound's value itself (the network
// input of a bound-input network, issue 12).
#define CULL_GROUP 8u  // SweptBound::kGroup (keepPair writes its 8 spheres out)
layout(std430, binding = BINDING_CULL_DATA) readonly buffer CullData { float cull_data[]; };
layout(std430, binding = BINDING_CULL_INDEX) readonly buffer CullIndex { uint cull_index[]; };
layout(std430, binding = BINDING_POINTS) readonly buffer Points { float points[]; };

float capsuleDistance(vec3 p, uint c) {
  const vec3 a = vec3(cull_data[c], cull_data[c + 1], cull_data[c + 2]);
  const vec3 b = vec3(cull_data[c + 4], cull_data[c + 5], cull_data[c + 6]);
  const vec3 ab = b - a, ap = p - a;
  const float len2 = ab.x * ab.x + ab.y * ab.y + ab.z * ab.z;
  float t = len2 > 0.0 ? (ap.x * ab.x + ap.y * ab.y + ap.z * ab.z) / len2 : 0.0;
  t = clamp(t, 0.0, 1.0);
  const vec3 d = ap - t * ab;
  return sqrt(d.x * d.x + d.y * d.y + d.z * d.z) - cull_data[c + 3];
}

float sphereDistance(vec3 p, uint s) {
  const vec3 d = p - vec3(cull_data[s], cull_data[s + 1], cull_data[s + 2]);
  return sqrt(d.x * d.x + d.y * d.y + d.z * d.z) - cull_data[s + 3];
}

// True when the pair must go to the network: its bound over the chunks [c0, c1) of sub-steps is
// below the cap (or the motion has none). The flag pass calls it once per slice of chunks: every
// loop iteration counts against llvmpipe's 65535 per invocation (LP_MAX_TGSI_LOOP_ITERATIONS, all
// loops together; past it every loop exits early and pairs were lost), so the host cuts the chunks
// into slices whose worst case stays under that (cullSlices in vk_engine.cpp, which counts these
// loops: keep the two in step).
bool keepPair(uint motion, uint point, uint c0, uint c1) {
  const uint h = 8u * motion;
  const uint L = cull_index[h], S = cull_index[h + 1], C = cull_index[h + 2], chunk = cull_index[h + 3];
  if (L == 0u) return true;
  const uint nodes = cull_index[h + 4], link_caps = cull_index[h + 5], sphere_caps = cull_index[h + 6];
  const uint meta = cull_index[h + 7];
  const uint group_caps = cull_index[meta];
  const vec3 p = vec3(points[3 * point], points[3 * point + 1], points[3 * point + 2]);
  const float cap = pc.cap;
  // No return from inside the loops: the flag ends them (lavapipe's JIT lost pairs otherwise).
  bool keep = false;
  for (uint l = 0u; l < L && !keep; ++l) {
    const uint first = cull_index[meta + 1u + 3u * l];
    const uint group_first = cull_index[meta + 2u + 3u * l];
    const uint groups = cull_index[meta + 3u + 3u * l];
    for (uint c = c0; c < min(C, c1) && !keep; ++c) {
      if (sphereDistance(p, nodes + 4u * (l * C + c)) >= cap) continue;
      const uint k1 = min(S, (c + 1u) * chunk);
      for (uint k = c * chunk; k < k1 && !keep; ++k) {
        const uint lc = link_caps + 8u * (l * S + k);
        if (capsuleDistance(p, lc) >= cap) continue;
        // Not refined (prepared near a cloud, SweptBound::prepare): the capsule is the bound.
        if (cull_data[lc + 7u] != 0.0) {
          keep = true;
          continue;
        }
        const uint gk = group_caps + 8u * (group_first + k * groups);
        const uint sk = sphere_caps + 8u * (first + k * groups * CULL_GROUP);
        for (uint g = 0u; g < groups && !keep; ++g) {
          if (capsuleDistance(p, gk + 8u * g) >= cap) continue;
          // The group's CULL_GROUP = 8 spheres written out, not looped: no loop iterations spent
          // (see above). Some distance below the cap is the same test as their minimum below it.
          const uint s0 = sk + 8u * CULL_GROUP * g;
          float d = capsuleDistance(p, s0);
          d = min(d, capsuleDistance(p, s0 + 8u));
          d = min(d, capsuleDistance(p, s0 + 16u));
          d = min(d, capsuleDistance(p, s0 + 24u));
          d = min(d, capsuleDistance(p, s0 + 32u));
          d = min(d, capsuleDistance(p, s0 + 40u));
          d = min(d, capsuleDistance(p, s0 + 48u));
          d = min(d, capsuleDistance(p, s0 + 56u));
          keep = d < cap;
        }
      }
    }
  }
  return keep;
}

// The bound's value over the chunks [c0, c1): SweptBound::query (swept_bound.cpp) with its running
// minimum `best` carried in and out, so that the flag pass can run it slice after slice (see
// keepPair; the loops are keepPair's, so the host's count of iterations holds for both). The
// order of the links and chunks differs from the CPU's (slices of chunks outside, links inside),
// which leaves the value alone: every test prunes at `best` with a node that bounds its subtree
// from below (kRoundingSlack covers the rounding), so the result is the minimum of the leaf
// capsules below the starting `best`, whatever the order; a leaf's distance is the CPU's float
// expression, equal up to the last bit of sqrt and fused multiply-adds.
float pairBound(uint motion, uint point, uint c0, uint c1, float best) {
  const uint h = 8u * motion;
  const uint L = cull_index[h], S = cull_index[h + 1], C = cull_index[h + 2], chunk = cull_index[h + 3];
  const uint nodes = cull_index[h + 4], link_caps = cull_index[h + 5], sphere_caps = cull_index[h + 6];
  const uint meta = cull_index[h + 7];
  const uint group_caps = L == 0u ? 0u : cull_index[meta];
  const vec3 p = vec3(points[3 * point], points[3 * point + 1], points[3 * point + 2]);
  for (uint l = 0u; l < L; ++l) {
    const uint first = cull_index[meta + 1u + 3u * l];
    const uint group_first = cull_index[meta + 2u + 3u * l];
    const uint groups = cull_index[meta + 3u + 3u * l];
    for (uint c = c0; c < min(C, c1); ++c) {
      if (sphereDistance(p, nodes + 4u * (l * C + c)) >= best) continue;
      const uint k1 = min(S, (c + 1u) * chunk);
      for (uint k = c * chunk; k < k1; ++k) {
        const uint lc = link_caps + 8u * (l * S + k);
        const float dl = capsuleDistance(p, lc);
        if (dl >= best) continue;
        if (cull_data[lc + 7u] != 0.0) {  // not refined: the capsule is the bound (as keepPair)
          best = dl;
          continue;
        }
        const uint gk = group_caps + 8u * (group_first + k * groups);
        const uint sk = sphere_caps + 8u * (first + k * groups * CULL_GROUP);
        for (uint g = 0u; g < groups; ++g) {
          if (capsuleDistance(p, gk + 8u * g) >= best) continue;
          const uint s0 = sk + 8u * CULL_GROUP * g;  // written out as in keepPair
          float d = capsuleDistance(p, s0);
          d = min(d, capsuleDistance(p, s0 + 8u));
          d = min(d, capsuleDistance(p, s0 + 16u));
          d = min(d, capsuleDistance(p, s0 + 24u));
          d = min(d, capsuleDistance(p, s0 + 32u));
          d = min(d, capsuleDistance(p, s0 + 40u));
          d = min(d, capsuleDistance(p, s0 + 48u));
          d = min(d, capsuleDistance(p, s0 + 56u));
          best = min(best, d);
        }
      }
    }
  }
  return best;
}
