#include "swept/swept_bound.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <string>

#if defined(__AVX512F__)
#include <immintrin.h>
#endif

#include "swept/kinematics.hpp"
#include "cloud_bounds.hpp"

namespace swept {

namespace {

// Squared distance from p to the segment of capsule c (its radius left out).
inline float segmentDistance2(const float* p, const float* c) {
  const float abx = c[4] - c[0], aby = c[5] - c[1], abz = c[6] - c[2];
  const float apx = p[0] - c[0], apy = p[1] - c[1], apz = p[2] - c[2];
  const float len2 = abx * abx + aby * aby + abz * abz;
  float t = len2 > 0 ? (apx * abx + apy * aby + apz * abz) / len2 : 0.0f;
  t = std::clamp(t, 0.0f, 1.0f);
  const float dx = apx - t * abx, dy = apy - t * aby, dz = apz - t * abz;
  return dx * dx + dy * dy + dz * dz;
}

// Distance from p to segment ab minus r, in float: the one primitive of every query (and of the
// shader, shaders/cull_bound.comp, which must compute the same thing: the same operations as
// segmentDistance2, then the square root and the radius).
inline float capsuleDistance(const float* p, const float* c) { return std::sqrt(segmentDistance2(p, c)) - c[3]; }

inline float sphereDistance(const float* p, const float* s) {
  const float dx = p[0] - s[0], dy = p[1] - s[1], dz = p[2] - s[2];
  return std::sqrt(dx * dx + dy * dy + dz * dz) - s[3];
}

// Allowance for a centre whose path between the ends is at most delta long: the semi-minor axis
// of the spheroid with foci at the ends.
inline double allowance(double delta, double chord) { return 0.5 * std::sqrt(std::max(0.0, delta * delta - chord * chord)); }

void putCapsule(float* out, const Eigen::Vector3d& a, const Eigen::Vector3d& b, double r) {
  out[0] = static_cast<float>(a.x());
  out[1] = static_cast<float>(a.y());
  out[2] = static_cast<float>(a.z());
  out[3] = static_cast<float>(r) + SweptBound::kRoundingSlack;
  out[4] = static_cast<float>(b.x());
  out[5] = static_cast<float>(b.y());
  out[6] = static_cast<float>(b.z());
  out[7] = 0;
}

// The float second pass of SweptBound::prepare. Rounding: a placed centre is off by a few float
// ulps of its coordinates (under 1e-6 m within 10 m of the origin), far inside kRoundingSlack, which
// covers the queries' own float rounding as well. The allowance is what needs care: sqrt(delta^2 -
// chord^2) is steep where the chord nearly equals delta, so the chord is taken from the difference
// of the two poses (its error scales with the chord, not with the coordinates) and lowered by a
// bound of that error, delta is rounded up, and the difference of squares is formed as a product
// of the difference and the sum (exact differences, then relative rounding only): every allowance
// is at least the one the exact chord gives.
void placeColumns(const Eigen::Matrix3d& R, const Eigen::Vector3d& t, const std::vector<float> (&in)[4], size_t n,
                  std::vector<float> (&out)[3]) {
  const float* x = in[0].data();
  const float* y = in[1].data();
  const float* z = in[2].data();
  for (int r = 0; r < 3; ++r) {
    out[r].resize(n);
    const float a = static_cast<float>(R(r, 0)), b = static_cast<float>(R(r, 1)), c = static_cast<float>(R(r, 2));
    const float o = static_cast<float>(t[r]);
    float* dst = out[r].data();
    for (size_t i = 0; i < n; ++i) dst[i] = a * x[i] + b * y[i] + c * z[i] + o;
  }
}

void putCapsules(float* block, const std::vector<float> (&a)[3], const std::vector<float> (&b)[3],
                 const std::vector<float> (&local)[4], size_t n, const Eigen::Matrix3d& dR, const Eigen::Vector3d& dt,
                 double reach, double delta) {
  float m[9], o[3];
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) m[3 * r + c] = static_cast<float>(dR(r, c));
    o[r] = static_cast<float>(dt[r]);
  }
  // Float rounding of dR, dt and the products: a few ulps of |dR| |c| + |dt| per component.
  const float chord_error = static_cast<float>(1e-6 * (3 * dR.cwiseAbs().maxCoeff() * reach + dt.cwiseAbs().maxCoeff()) + 1e-9);
  const float d = std::nextafter(static_cast<float>(delta), std::numeric_limits<float>::infinity());
  const float slack = SweptBound::kRoundingSlack;
  const float* __restrict x = local[0].data();
  const float* __restrict y = local[1].data();
  const float* __restrict z = local[2].data();
  const float* __restrict radius = local[3].data();
  // Radii first (a loop over columns that vectorizes), then the capsules written out.
  thread_local std::vector<float> grown;
  grown.resize(n);
  float* __restrict g = grown.data();
  for (size_t i = 0; i < n; ++i) {
    const float cx = m[0] * x[i] + m[1] * y[i] + m[2] * z[i] + o[0];
    const float cy = m[3] * x[i] + m[4] * y[i] + m[5] * z[i] + o[1];
    const float cz = m[6] * x[i] + m[7] * y[i] + m[8] * z[i] + o[2];
    const float chord = std::max(0.0f, std::sqrt(cx * cx + cy * cy + cz * cz) - chord_error);
    g[i] = radius[i] + 0.5f * std::sqrt(std::max(0.0f, (d - chord) * (d + chord))) + slack;
  }
  const float* __restrict a0 = a[0].data();
  const float* __restrict a1 = a[1].data();
  const float* __restrict a2 = a[2].data();
  const float* __restrict b0 = b[0].data();
  const float* __restrict b1 = b[1].data();
  const float* __restrict b2 = b[2].data();
  float* __restrict out = block;
  for (size_t i = 0; i < n; ++i) {
    out[8 * i + 0] = a0[i];
    out[8 * i + 1] = a1[i];
    out[8 * i + 2] = a2[i];
    out[8 * i + 3] = g[i];
    out[8 * i + 4] = b0[i];
    out[8 * i + 5] = b1[i];
    out[8 * i + 6] = b2[i];
    out[8 * i + 7] = 0;
  }
}

// Above this cap a full query first looks for a close sphere capsule (seedBest): with a cap of
// decimetres nothing prunes the search of a point far from the robot (every node is nearer than the
// cap), which then tests nearly every sphere capsule of the motion (labelling points up to a 1 m
// clamp on one thread, machine shared: 4.47 M points in 668 s of wall time without the seed; with
// it 2.18 M of them in 26 s of CPU time).
constexpr float kSeedAbove = 0.15f;

// An upper value of the bound below `cap`: the sphere capsules of the nearest group capsule (the
// group level of every link and sub-step, then one group's spheres). Any sphere capsule's distance
// is >= LB, so the search started from it still returns the minimum of the sphere capsules it does
// not prune, a lower bound as before. Its value can differ from the unseeded search's where a coarser
// capsule (which bounds the swept spheres, not the finer capsules) prunes a finer one by a hair:
// measured on 2.18 M dataset points, 72 differ, all inside the capsules (LB < 0), by <= 2.2 mm.
inline float seedBest(const SweptBoundMotion& m, const float* p, float cap) {
  constexpr int G = SweptBound::kGroup;
  float nearest = std::numeric_limits<float>::infinity();
  int best_link = -1;
  size_t best_index = 0;
  for (int l = 0; l < m.links; ++l) {
    const int groups = m.group_count[l];
    for (int k = 0; k < m.substeps; ++k) {
      const float* block = m.groupCapsules(l, k);
      if (!block) continue;  // not refined: no group capsules
      // Only link sub-steps within cap: those are refined for a cloud point whether the motion was
      // prepared eagerly or on demand (its own cell marks them), so both seed alike.
      if (capsuleDistance(p, &m.link_capsules[(static_cast<size_t>(l) * m.substeps + k) * 8]) >= cap) continue;
      for (int j = 0; j < groups; ++j) {
        const float d = capsuleDistance(p, block + 8 * j);
        if (d < nearest) {
          nearest = d;
          best_link = l * m.substeps + k;
          best_index = static_cast<size_t>(j);
        }
      }
    }
  }
  if (best_link < 0) return cap;
  // Group capsule j of a link sub-step covers its sphere capsules j * G .. j * G + G - 1.
  const float* spheres = m.sphereCapsules(best_link / m.substeps, best_link % m.substeps) + best_index * G * 8;
  float best = cap;
  for (int i = 0; i < G; ++i) best = std::min(best, capsuleDistance(p, spheres + 8 * i));
  return best;
}

// The query every public function shares; with `first` it returns as soon as a value below cap is
// found (then the value is below cap but not necessarily the minimum). With `capsules` (ascending
// link capsule numbers l * substeps + k) only those link capsules are visited and no node: the
// caller guarantees that every other one would be pruned at `cap` (a cell's candidates, see
// cellCapsules). That leaves the result bit for bit the full query's: a node holds its link
// capsules (so a node the full query prunes prunes each of them too), a pruned capsule changes
// nothing, and the visited ones come in the same order.
inline float query(const SweptBoundMotion& m, const float* p, float cap, bool first, const std::vector<int>* capsules = nullptr) {
  float best = cap > kSeedAbove && !first ? seedBest(m, p, cap) : cap;
  const int S = m.substeps, C = m.chunks;
  constexpr int G = SweptBound::kGroup;
  // Link l's capsule at sub-step k and what it holds: false when `first` found a value below cap.
  const auto visit = [&](int l, int k) {
    const float* link_cap = &m.link_capsules[(static_cast<size_t>(l) * S + k) * 8];
    const float dl = capsuleDistance(p, link_cap);
    if (dl >= best) return true;
    if (link_cap[7] != 0) {  // not refined (prepared near a cloud): the capsule is the bound
      best = dl;
      return !first;
    }
    const int groups = m.group_count[l];
    const float* gk = m.groupCapsules(l, k);
    const float* sk = m.sphereCapsules(l, k);
    for (int g = 0; g < groups; ++g) {
      if (capsuleDistance(p, gk + 8 * g) >= best) continue;
      for (int i = g * G; i < (g + 1) * G; ++i) {
        const float d = capsuleDistance(p, sk + 8 * i);
        if (d < best) {
          best = d;
          if (first) return false;
        }
      }
    }
    return true;
  };
  if (capsules) {
    for (int n : *capsules)
      if (!visit(n / S, n % S)) return best;
    return best;
  }
  for (int l = 0; l < m.links; ++l)
    for (int c = 0; c < C; ++c) {
      if (sphereDistance(p, &m.nodes[(static_cast<size_t>(l) * C + c) * 4]) >= best) continue;
      const int k1 = std::min(S, (c + 1) * m.chunk);
      for (int k = c * m.chunk; k < k1; ++k)
        if (!visit(l, k)) return best;
    }
  return best;
}

#if defined(__AVX512F__)
// The query of 16 points at once, bit for bit the scalar query of each (with a capsule list, no
// seed, `first` off): the same operations in the same order per lane (IEEE single precision, no
// contraction: this file is compiled with -ffp-contract=off so that the scalar ones are not fused
// either), and per lane the same pruning against its own running minimum, so every lane visits what
// the scalar query of its point visits, in the same order. A capsule is computed for all 16 points
// when any of them needs it. Why: culling a cell's points was most of a settled single-motion call
// in bin picking (320,000 capsule distances for 7,000 points, 1 ms a motion; issue 11).
constexpr int kLanes = 16;

struct Lanes {
  __m512 x, y, z;
};

inline __m512 capsuleDistance16(const Lanes& p, const float* c) {
  // As segmentDistance2: the segment's own terms in scalar (the same for every lane), the rest per lane.
  const float abx = c[4] - c[0], aby = c[5] - c[1], abz = c[6] - c[2];
  const float len2 = abx * abx + aby * aby + abz * abz;
  const __m512 ax = _mm512_set1_ps(abx), ay = _mm512_set1_ps(aby), az = _mm512_set1_ps(abz);
  const __m512 apx = _mm512_sub_ps(p.x, _mm512_set1_ps(c[0]));
  const __m512 apy = _mm512_sub_ps(p.y, _mm512_set1_ps(c[1]));
  const __m512 apz = _mm512_sub_ps(p.z, _mm512_set1_ps(c[2]));
  __m512 t = _mm512_setzero_ps();
  if (len2 > 0) {
    const __m512 dot = _mm512_add_ps(_mm512_add_ps(_mm512_mul_ps(apx, ax), _mm512_mul_ps(apy, ay)), _mm512_mul_ps(apz, az));
    t = _mm512_div_ps(dot, _mm512_set1_ps(len2));
  }
  // std::clamp(t, 0, 1), up to the sign of a zero t, which only enters squared below. (A NaN t would
  // differ, but the inputs are finite: CloudIndex refuses non-finite points, and robot coordinates
  // are metres, far from overflowing a product.)
  t = _mm512_min_ps(_mm512_max_ps(t, _mm512_setzero_ps()), _mm512_set1_ps(1.0f));
  const __m512 dx = _mm512_sub_ps(apx, _mm512_mul_ps(t, ax));
  const __m512 dy = _mm512_sub_ps(apy, _mm512_mul_ps(t, ay));
  const __m512 dz = _mm512_sub_ps(apz, _mm512_mul_ps(t, az));
  const __m512 d2 = _mm512_add_ps(_mm512_add_ps(_mm512_mul_ps(dx, dx), _mm512_mul_ps(dy, dy)), _mm512_mul_ps(dz, dz));
  return _mm512_sub_ps(_mm512_sqrt_ps(d2), _mm512_set1_ps(c[3]));
}

// query(m, p_i, cap, false, &capsules) for the 16 points of `p` (for cap <= kSeedAbove: above it the
// scalar query seeds, this one does not), into `out`. With `any_below`, stops once every lane has a
// value below cap (then a lane's value is below cap but not necessarily its minimum: what `first`
// gives, which never seeds).
inline void query16(const SweptBoundMotion& m, const Lanes& p, float cap, const std::vector<int>& capsules, bool any_below,
                    float* out) {
  constexpr int G = SweptBound::kGroup;
  const int S = m.substeps;
  const __m512 cap16 = _mm512_set1_ps(cap);
  __m512 best = cap16;
  for (int n : capsules) {
    const int l = n / S, k = n % S;
    const float* link_cap = &m.link_capsules[static_cast<size_t>(n) * 8];
    const __m512 dl = capsuleDistance16(p, link_cap);
    const __mmask16 ml = _mm512_cmp_ps_mask(dl, best, _CMP_LT_OQ);
    if (!ml) continue;
    if (link_cap[7] != 0) {  // not refined: the capsule is the bound
      best = _mm512_mask_mov_ps(best, ml, dl);
    } else {
      const int groups = m.group_count[l];
      const float* gk = m.groupCapsules(l, k);
      const float* sk = m.sphereCapsules(l, k);
      for (int g = 0; g < groups; ++g) {
        const __mmask16 mg = ml & _mm512_cmp_ps_mask(capsuleDistance16(p, gk + 8 * g), best, _CMP_LT_OQ);
        if (!mg) continue;
        for (int i = g * G; i < (g + 1) * G; ++i) {
          const __m512 d = capsuleDistance16(p, sk + 8 * i);
          best = _mm512_mask_mov_ps(best, mg & _mm512_cmp_ps_mask(d, best, _CMP_LT_OQ), d);
        }
      }
    }
    if (any_below && _mm512_cmp_ps_mask(best, cap16, _CMP_LT_OQ) == 0xFFFF) break;
  }
  _mm512_storeu_ps(out, best);
}
#endif

// The link capsules a query of any point of the ball (centre, radius) can visit at `cap`: those
// (in nodes) nearer to the centre than cap + radius, + 1e-5 m against float rounding (more
// candidates change nothing).
inline void cellCapsules(const SweptBoundMotion& m, const float* ball, float cap, std::vector<int>& out) {
  out.clear();
  const float within = cap + ball[3] + 1e-5f;
  const int S = m.substeps, C = m.chunks;
  for (int l = 0; l < m.links; ++l)
    for (int c = 0; c < C; ++c) {
      if (sphereDistance(ball, &m.nodes[(static_cast<size_t>(l) * C + c) * 4]) >= within) continue;
      const int k1 = std::min(S, (c + 1) * m.chunk);
      for (int k = c * m.chunk; k < k1; ++k)
        if (capsuleDistance(ball, &m.link_capsules[(static_cast<size_t>(l) * S + k) * 8]) < within) out.push_back(l * S + k);
    }
}

}  // namespace

SweptBound::SweptBound(const RobotModel& model, SphereModel spheres, const SweptBoundOptions& options)
    : model_(&model), spheres_(std::move(spheres)), options_(options) {
  if (spheres_.robotHash() != model.urdfHash())
    throw std::invalid_argument("SweptBound: expected a SphereModel of robot '" + model.name() + "' (URDF hash " +
                                model.urdfHash() + "), got one of hash " + spheres_.robotHash());
  if (!(options.max_step > 0) || !std::isfinite(options.max_step))
    throw std::invalid_argument("SweptBound: expected max_step > 0 m, got " + std::to_string(options.max_step));
  if (options.chunk < 1) throw std::invalid_argument("SweptBound: expected chunk >= 1, got " + std::to_string(options.chunk));
  const auto& links = model.links();
  for (const auto& ls : spheres_.links()) {
    LinkInfo info;
    info.link = ls.link;
    Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e300), hi = -lo;
    for (const auto& s : ls.spheres) {
      lo = lo.cwiseMin(s.head<3>());
      hi = hi.cwiseMax(s.head<3>());
    }
    info.centre_L = (lo + hi) / 2;
    for (const auto& s : ls.spheres) {
      const double d = (s.head<3>() - info.centre_L).norm();
      info.rho = std::max(info.rho, d);
      info.outer = std::max(info.outer, d + s.w());
    }
    // Groups of nearby spheres: split along the longest side of the centres' box at a multiple of
    // kGroup near the middle, recursively; deterministic (stable sorts on fixed input).
    std::vector<int> order(ls.spheres.size());
    for (size_t i = 0; i < order.size(); ++i) order[i] = static_cast<int>(i);
    std::vector<std::pair<int, int>> ranges;
    std::vector<std::pair<int, int>> todo{{0, static_cast<int>(order.size())}};
    while (!todo.empty()) {
      const auto [b, e] = todo.back();
      todo.pop_back();
      if (e - b <= kGroup) {
        ranges.emplace_back(b, e);
        continue;
      }
      Eigen::Vector3d glo = Eigen::Vector3d::Constant(1e300), ghi = -glo;
      for (int i = b; i < e; ++i) {
        glo = glo.cwiseMin(ls.spheres[order[i]].head<3>());
        ghi = ghi.cwiseMax(ls.spheres[order[i]].head<3>());
      }
      int axis;
      (ghi - glo).maxCoeff(&axis);
      std::stable_sort(order.begin() + b, order.begin() + e,
                       [&](int x, int y) { return ls.spheres[x][axis] < ls.spheres[y][axis]; });
      const int mid = b + std::max(1, (e - b) / 2 / kGroup) * kGroup;
      todo.emplace_back(mid, e);
      todo.emplace_back(b, mid);
    }
    std::sort(ranges.begin(), ranges.end());
    for (const auto& [b, e] : ranges) {
      Eigen::Vector3d mean = Eigen::Vector3d::Zero();
      for (int i = b; i < e; ++i) mean += ls.spheres[order[i]].head<3>();
      mean /= (e - b);
      double outer = 0;
      for (int i = 0; i < kGroup; ++i) {
        const Eigen::Vector4d& s = ls.spheres[order[std::min(b + i, e - 1)]];
        info.spheres.push_back(s);
        outer = std::max(outer, (s.head<3>() - mean).norm() + s.w());
      }
      info.group_centre_L.push_back(mean);
      info.group_outer.push_back(outer);
    }
    for (const auto& sp : info.spheres) {
      for (int c = 0; c < 4; ++c) info.soa_spheres[c].push_back(static_cast<float>(sp[c]));
      info.sphere_reach = std::max(info.sphere_reach, sp.head<3>().norm());
    }
    for (size_t g = 0; g < info.group_centre_L.size(); ++g) {
      for (int c = 0; c < 3; ++c) info.soa_groups[c].push_back(static_cast<float>(info.group_centre_L[g][c]));
      info.soa_groups[3].push_back(static_cast<float>(info.group_outer[g]));
      info.group_reach = std::max(info.group_reach, info.group_centre_L[g].norm());
    }
    // Pose-free lever arms, as SweptSdf: walking up the chain, `reach` bounds the distance of the
    // ball B from the origin of the current joint frame, which lies on that joint's axis.
    double reach = info.centre_L.norm() + info.rho;
    for (int cur = ls.link; links[cur].parent_joint >= 0;) {
      const Joint& j = model.joints()[links[cur].parent_joint];
      if (j.q_index >= 0) {
        info.levers.emplace_back(j.q_index, j.type == JointType::Prismatic ? 1.0 : reach);
        info.axes.push_back({j.q_index, cur, j.axis, j.type == JointType::Prismatic});
      }
      reach += j.X_PJ.translation().norm();
      if (j.type == JointType::Prismatic) reach += std::max(std::abs(j.lower), std::abs(j.upper));
      cur = j.parent;
    }
    links_.push_back(std::move(info));
  }
}

SweptBoundMotion SweptBound::prepare(const Path& path, const CloudIndex* near, float reach, Refinement refinement) const {
  const RobotModel& model = *model_;
  if (path.dof() != model.dof())
    throw std::invalid_argument("SweptBound::prepare: expected a path with " + std::to_string(model.dof()) +
                                " joints, got " + std::to_string(path.dof()));
  if (!(reach > 0))
    throw std::invalid_argument("SweptBound::prepare: expected a reach > 0 m, got " + std::to_string(reach));
  const int L = static_cast<int>(links_.size());
  const int dof = model.dof();
  const Eigen::MatrixXd& knots = path.knots();
  const double step = options_.max_step;
  // The pose-free lever arms as one flat table: per link, its (q index, lever) pairs.
  thread_local std::vector<int> lever_q, lever_end;
  thread_local std::vector<double> lever_arm;
  lever_q.clear(), lever_end.clear(), lever_arm.clear();
  for (const auto& li : links_) {
    for (const auto& [qi, lever] : li.levers) lever_q.push_back(qi), lever_arm.push_back(lever);
    lever_end.push_back(static_cast<int>(lever_q.size()));
  }
  const auto poseFree = [&](const double* tv) {
    double worst = 0;
    for (int l = 0, i = 0; l < L; ++l) {
      double g = 0;
      for (; i < lever_end[l]; ++i) g += tv[lever_q[i]] * lever_arm[i];
      worst = std::max(worst, g);
    }
    return worst;
  };
  // Fine parts: every knot interval split so that each part alone stays within max_step; then
  // consecutive parts merged greedily while the sub-step's pose-free bound stays within it.
  // (Flat arrays, reused: this loop runs once per knot interval, some two hundred times per motion.)
  thread_local std::vector<double> sample_q, variation_q, scratch;
  sample_q.assign(knots.col(0).data(), knots.col(0).data() + dof);
  variation_q.clear();
  scratch.assign(5 * static_cast<size_t>(dof), 0.0);
  double* tv = scratch.data();
  double* last = tv + dof;
  double* part = last + dof;
  double* trial = part + dof;
  double* q = trial + dof;
  std::copy(knots.col(0).data(), knots.col(0).data() + dof, last);
  bool open = false;
  for (int k = 0; k + 1 < knots.cols(); ++k) {
    const double* k0 = knots.col(k).data();
    const double* k1 = knots.col(k + 1).data();
    for (int i = 0; i < dof; ++i) part[i] = std::abs(k1[i] - k0[i]);
    const int parts = std::max(1, static_cast<int>(std::ceil(poseFree(part) / step)));
    for (int p = 1; p <= parts; ++p) {
      const double f = static_cast<double>(p) / parts;
      for (int i = 0; i < dof; ++i) {
        q[i] = k0[i] + (k1[i] - k0[i]) * f;
        part[i] = std::abs(q[i] - last[i]);
        trial[i] = tv[i] + part[i];
      }
      if (open && poseFree(trial) > step) {
        sample_q.insert(sample_q.end(), last, last + dof);
        variation_q.insert(variation_q.end(), tv, tv + dof);
        std::fill(tv, tv + dof, 0.0);
      }
      for (int i = 0; i < dof; ++i) tv[i] += part[i];
      std::copy(q, q + dof, last);
      open = true;
    }
  }
  sample_q.insert(sample_q.end(), last, last + dof);
  variation_q.insert(variation_q.end(), tv, tv + dof);
  const int S = static_cast<int>(variation_q.size() / dof);
  const auto sampleAt = [&](int j) { return Eigen::Map<const Eigen::VectorXd>(sample_q.data() + static_cast<size_t>(j) * dof, dof); };
  const auto variationAt = [&](int j) { return variation_q.data() + static_cast<size_t>(j) * dof; };

  SweptBoundMotion m;
  m.links = L;
  m.substeps = S;
  m.chunk = options_.chunk;
  m.chunks = (S + m.chunk - 1) / m.chunk;
  m.group_count.resize(L);
  for (int l = 0; l < L; ++l) m.group_count[l] = static_cast<int>(links_[l].group_centre_L.size());
  m.sphere_block.assign(static_cast<size_t>(L) * S, -1);
  m.group_block.assign(static_cast<size_t>(L) * S, -1);
  m.sphere_capsules.clear();
  m.group_capsules.clear();
  m.link_capsules.assign(static_cast<size_t>(L) * S * 8, 0.0f);
  m.nodes.assign(static_cast<size_t>(L) * m.chunks * 4, 0.0f);

  // First pass, every sub-step: the poses of the covered links at both ends, the motion bound delta
  // per link (lever arms measured at the sub-step's first pose) and the link capsules.
  FkWorkspace ws(model);
  std::vector<Pose> pose(static_cast<size_t>(S + 1) * L);            // X_WL per sample and link
  std::vector<Eigen::Vector3d> centre(static_cast<size_t>(S + 1) * L);  // link ball centres
  std::vector<double> delta(static_cast<size_t>(S) * L);
  for (int j = 0; j <= S; ++j) {
    forwardKinematics(model, ws, sampleAt(j));
    for (int l = 0; l < L; ++l) {
      pose[static_cast<size_t>(j) * L + l] = ws.X_WL[links_[l].link];
      centre[static_cast<size_t>(j) * L + l] = ws.X_WL[links_[l].link] * links_[l].centre_L;
    }
    if (j == S) break;
    const double* v = variationAt(j);
    for (int l = 0; l < L; ++l) {
      const LinkInfo& li = links_[l];
      double global = 0;
      for (const auto& [qi, lever] : li.levers) global += v[qi] * lever;
      double tight = 0;
      for (const auto& ax : li.axes) {
        if (ax.prismatic) {
          tight += v[ax.q_index];
          continue;
        }
        const Pose& X_WJ = ws.X_WL[ax.frame];
        const Eigen::Vector3d o = X_WJ.translation(), u = X_WJ.linear() * ax.axis;
        const Eigen::Vector3d x = centre[static_cast<size_t>(j) * L + l] - o;
        tight += v[ax.q_index] * ((x - x.dot(u) * u).norm() + li.rho + global);
      }
      delta[static_cast<size_t>(j) * L + l] = std::min(global, tight);
    }
  }
  for (int l = 0; l < L; ++l)
    for (int k = 0; k < S; ++k) {
      const Eigen::Vector3d& a = centre[static_cast<size_t>(k) * L + l];
      const Eigen::Vector3d& b = centre[static_cast<size_t>(k + 1) * L + l];
      putCapsule(&m.link_capsules[(static_cast<size_t>(l) * S + k) * 8], a, b,
                 links_[l].outer + allowance(delta[static_cast<size_t>(k) * L + l], (b - a).norm()));
    }
  // Nodes: per link and chunk, a sphere around the chunk's link capsules (each inside the sphere
  // on its segment's midpoint with radius half its length plus its radius).
  for (int l = 0; l < L; ++l)
    for (int c = 0; c < m.chunks; ++c) {
      Eigen::Vector4d all(0, 0, 0, -1);
      for (int k = c * m.chunk; k < std::min(S, (c + 1) * m.chunk); ++k) {
        const float* cap = &m.link_capsules[(static_cast<size_t>(l) * S + k) * 8];
        const Eigen::Vector3d a(cap[0], cap[1], cap[2]), b(cap[4], cap[5], cap[6]);
        Eigen::Vector4d s;
        s.head<3>() = (a + b) / 2;
        s.w() = (b - a).norm() / 2 + cap[3];
        if (all.w() < 0) {
          all = s;
          continue;
        }
        const Eigen::Vector3d d = s.head<3>() - all.head<3>();
        const double dist = d.norm();
        if (dist + s.w() <= all.w()) continue;
        if (dist + all.w() <= s.w()) {
          all = s;
          continue;
        }
        const double r = (dist + all.w() + s.w()) / 2;
        all.head<3>() += d * ((r - all.w()) / dist);
        all.w() = r;
      }
      float* node = &m.nodes[(static_cast<size_t>(l) * m.chunks + c) * 4];
      for (int i = 0; i < 3; ++i) node[i] = static_cast<float>(all[i]);
      node[3] = static_cast<float>(all.w()) + kRoundingSlack;
    }
  // Which link sub-steps to refine: all, or (with a cloud) those that some point of it lies within
  // `reach` of (markNear), now or as the evaluator visits the cloud's cells (Refinement::OnDemand).
  SweptBoundMotion::Deferred d;
  d.owner = this;
  d.reach = reach;
  d.pose = std::move(pose);
  d.delta = std::move(delta);
  d.done.assign(static_cast<size_t>(L) * S, 0);
  for (int i = 0; i < L * S; ++i) m.link_capsules[static_cast<size_t>(i) * 8 + 7] = 1;  // stands for its spheres
  if (!near || !std::isfinite(reach)) {
    std::vector<int> all(static_cast<size_t>(L) * S);
    for (int i = 0; i < L * S; ++i) all[i] = i;
    refineMarked(m, d, all);
    return m;
  }
  if (refinement == Refinement::OnDemand) {
    m.deferred = std::move(d);
    return m;
  }
  std::vector<int> marked;
  markNear(m, d, *near, 0, near->cells(), marked);
  refineMarked(m, d, marked);
  return m;
}

// The link sub-steps not yet refined that some point of cells [cell_begin, cell_end) lies within
// `reach` of, ascending (l * substeps + k): a node, then its link capsules against the cells near the
// node, then the points of a cell that can be near. kReachSlack keeps these float tests clear of the
// queries' own rounding. The tests compare squares (no square root); a capsule's radius r grows
// the test radius, which is then never negative. Whether a link sub-step is marked depends only on
// the points, not on the cell ranges asked for: cells visited one at a time mark, together, what
// all cells at once mark.
void SweptBound::markNear(const SweptBoundMotion& m, const SweptBoundMotion::Deferred& d, const CloudIndex& near,
                          int cell_begin, int cell_end, std::vector<int>& marked) {
  constexpr float kReachSlack = 1e-3f;
  const float within = d.reach + kReachSlack;
  const int L = m.links, S = m.substeps;
  const auto& order = near.order();
  thread_local std::vector<int> close;
  marked.clear();
  for (int l = 0; l < L; ++l)
    for (int c = 0; c < m.chunks; ++c) {
      const float* node = &m.nodes[(static_cast<size_t>(l) * m.chunks + c) * 4];
      close.clear();
      for (int i = cell_begin; i < cell_end; ++i) {
        const float* b = near.ball(i);
        const float dx = b[0] - node[0], dy = b[1] - node[1], dz = b[2] - node[2], r = within + b[3] + node[3];
        if (dx * dx + dy * dy + dz * dz < r * r) close.push_back(i);
      }
      if (close.empty()) continue;
      for (int k = c * m.chunk; k < std::min(S, (c + 1) * m.chunk); ++k) {
        if (d.done[static_cast<size_t>(l) * S + k]) continue;
        const float* cap = &m.link_capsules[(static_cast<size_t>(l) * S + k) * 8];
        const float r_point = within + cap[3];
        bool hit = false;
        for (int i : close) {
          const float* b = near.ball(i);
          const float r_ball = r_point + b[3];
          if (segmentDistance2(b, cap) >= r_ball * r_ball) continue;
          for (int32_t j = near.cellBegin(i); j < near.cellBegin(i + 1) && !hit; ++j)
            hit = segmentDistance2(near.point(order[j]), cap) < r_point * r_point;
          if (hit) break;
        }
        if (hit) marked.push_back(l * S + k);
      }
    }
}

// Refines the link sub-steps `marked` (ascending l * substeps + k): sphere and group capsules from
// the spheres placed at both ends (each end placed once while consecutive sub-steps are refined),
// and the link capsule's flag cleared. This loop is most of a preparation (thousands of sphere
// capsules per motion), so it runs in float over columns, which the compiler vectorizes; what that
// costs in rounding is accounted for in placeColumns.
void SweptBound::refineMarked(const SweptBoundMotion& m, SweptBoundMotion::Deferred& d, const std::vector<int>& marked) const {
  const int L = m.links, S = m.substeps;
  thread_local std::vector<float> at[2][3], group_at[2][3];
  int tag[2] = {-1, -1};  // the sample (l * (S + 1) + j) each buffer holds
  int cur = 0;
  for (int n : marked) {
    const int l = n / S, k = n % S;
    const LinkInfo& li = links_[l];
    const size_t spheres = li.spheres.size(), groups = li.group_centre_L.size();
    const auto place = [&](int buffer, int j) {
      const Pose& X = d.pose[static_cast<size_t>(j) * L + l];
      placeColumns(X.linear(), X.translation(), li.soa_spheres, spheres, at[buffer]);
      placeColumns(X.linear(), X.translation(), li.soa_groups, groups, group_at[buffer]);
      tag[buffer] = l * (S + 1) + j;
    };
    if (tag[cur] != l * (S + 1) + k) {
      if (tag[1 - cur] == l * (S + 1) + k) cur = 1 - cur;
      else place(cur, k);
    }
    place(1 - cur, k + 1);
    const Pose& X0 = d.pose[static_cast<size_t>(k) * L + l];
    const Pose& X1 = d.pose[static_cast<size_t>(k + 1) * L + l];
    const Eigen::Matrix3d dR = X1.linear() - X0.linear();
    const Eigen::Vector3d dt = X1.translation() - X0.translation();
    const double delta = d.delta[static_cast<size_t>(k) * L + l];
    // Appended: the blocks lie in the order they were refined (sphere_block / group_block say where).
    m.sphere_block[static_cast<size_t>(n)] = static_cast<int>(m.sphere_capsules.size() / 8);
    m.sphere_capsules.resize(m.sphere_capsules.size() + spheres * 8);
    m.group_block[static_cast<size_t>(n)] = static_cast<int>(m.group_capsules.size() / 8);
    m.group_capsules.resize(m.group_capsules.size() + groups * 8);
    float* block = &m.sphere_capsules[static_cast<size_t>(m.sphere_block[static_cast<size_t>(n)]) * 8];
    putCapsules(block, at[cur], at[1 - cur], li.soa_spheres, spheres, dR, dt, li.sphere_reach, delta);
    float* gblock = &m.group_capsules[static_cast<size_t>(m.group_block[static_cast<size_t>(n)]) * 8];
    putCapsules(gblock, group_at[cur], group_at[1 - cur], li.soa_groups, groups, dR, dt, li.group_reach, delta);
    m.link_capsules[static_cast<size_t>(n) * 8 + 7] = 0;
    d.done[static_cast<size_t>(n)] = 1;
    ++m.refined;
    cur = 1 - cur;
  }
}

void SweptBound::refineCells(const SweptBoundMotion& motion, const CloudIndex& near, int cell_begin, int cell_end) {
  if (!motion.deferred) return;
  SweptBoundMotion::Deferred& d = *motion.deferred;
  thread_local std::vector<int> marked;
  markNear(motion, d, near, cell_begin, cell_end, marked);
  if (!marked.empty()) d.owner->refineMarked(motion, d, marked);
}

void SweptBound::complete(const SweptBoundMotion& motion, const CloudIndex* near) {
  if (!motion.deferred) return;
  if (near) {
    refineCells(motion, *near, 0, near->cells());
  } else {
    std::vector<int> rest;
    for (size_t i = 0; i < motion.deferred->done.size(); ++i)
      if (!motion.deferred->done[i]) rest.push_back(static_cast<int>(i));
    motion.deferred->owner->refineMarked(motion, *motion.deferred, rest);
  }
  motion.deferred.reset();
}

float SweptBound::lowerBound(const SweptBoundMotion& motion, const float* p_WQ, float cap) {
  if (motion.empty()) return -std::numeric_limits<float>::infinity();
  return query(motion, p_WQ, cap, false);
}

bool SweptBound::beyond(const SweptBoundMotion& motion, const float* p_WQ, float cap) {
  if (motion.empty()) return false;
  return query(motion, p_WQ, cap, true) >= cap;
}

void SweptBound::cullCells(const SweptBoundMotion& motion, const PointCloud& cloud, const CloudIndex& index, int cell_begin,
                           int cell_end, float cap, std::vector<int32_t>& kept, std::vector<float>* values, float query_cap) {
  const auto& order = index.order();
  if (motion.empty()) {  // no bound: nothing is culled
    for (int32_t j = index.cellBegin(cell_begin); j < index.cellBegin(cell_end); ++j) {
      kept.push_back(order[j]);
      if (values) values->push_back(-std::numeric_limits<float>::infinity());
    }
    return;
  }
  std::vector<int> nodes;
  for (int c = cell_begin; c < cell_end; ++c) {
    cellCapsules(motion, index.ball(c), values ? std::max(cap, query_cap) : cap, nodes);
    if (nodes.empty()) continue;  // the whole cell is beyond cap
#if defined(__AVX512F__)
    // 16 points at a time, the same values as the scalar loop below (query16). Without values a
    // point is kept when its query at cap finds a value below cap, which query16 at cap finds too:
    // both start at cap and prune alike until that value is found.
    const float at = values ? query_cap : cap;
    if (!values || at <= kSeedAbove) {
      alignas(64) float x[kLanes], y[kLanes], z[kLanes], v[kLanes];
      for (int32_t j0 = index.cellBegin(c); j0 < index.cellBegin(c + 1); j0 += kLanes) {
        const int lanes = std::min<int>(kLanes, index.cellBegin(c + 1) - j0);
        for (int i = 0; i < kLanes; ++i) {  // the last point fills the lanes past the cell's end
          const float* p = &cloud(order[j0 + std::min(i, lanes - 1)], 0);
          x[i] = p[0];
          y[i] = p[1];
          z[i] = p[2];
        }
        query16(motion, Lanes{_mm512_load_ps(x), _mm512_load_ps(y), _mm512_load_ps(z)}, at, nodes, !values, v);
        for (int i = 0; i < lanes; ++i) {
          if (v[i] >= cap) continue;
          kept.push_back(order[j0 + i]);
          if (values) values->push_back(v[i]);
        }
      }
      continue;
    }
#endif
    for (int32_t j = index.cellBegin(c); j < index.cellBegin(c + 1); ++j) {
      const float* p = &cloud(order[j], 0);
      if (!values) {
        if (query(motion, p, cap, true, &nodes) < cap) kept.push_back(order[j]);
        continue;
      }
      const float v = query(motion, p, query_cap, false, &nodes);
      if (v >= cap) continue;
      kept.push_back(order[j]);
      values->push_back(v);
    }
  }
}

void SweptBound::cellsByDistance(const SweptBoundMotion& motion, const CloudIndex& index, float cap,
                                 std::vector<std::pair<float, int>>& out) {
  out.clear();
  if (motion.empty()) {
    for (int c = 0; c < index.cells(); ++c) out.emplace_back(-std::numeric_limits<float>::infinity(), c);
    return;
  }
  const int S = motion.substeps, C = motion.chunks;
  for (int c = 0; c < index.cells(); ++c) {
    const float* ball = index.ball(c);
    // As cellCapsules: a node or link capsule nearer to the centre than cap + radius can hold a
    // point of the cell below cap; the nearest of them bounds LB over the ball from below.
    const float within = cap + ball[3] + 1e-5f;
    float nearest = within;
    for (int l = 0; l < motion.links; ++l)
      for (int n = 0; n < C; ++n) {
        if (sphereDistance(ball, &motion.nodes[(static_cast<size_t>(l) * C + n) * 4]) >= nearest) continue;
        const int k1 = std::min(S, (n + 1) * motion.chunk);
        for (int k = n * motion.chunk; k < k1; ++k)
          nearest = std::min(nearest, capsuleDistance(ball, &motion.link_capsules[(static_cast<size_t>(l) * S + k) * 8]));
      }
    if (nearest < within) out.emplace_back(nearest - ball[3], c);
  }
  std::sort(out.begin(), out.end());
}

float SweptBound::minOverCloud(const SweptBoundMotion& motion, const PointCloud& cloud, float cap, const CloudIndex* index) {
  if (motion.empty()) return -std::numeric_limits<float>::infinity();
  float best = cap;
  if (!index) {
    for (Eigen::Index i = 0; i < cloud.rows(); ++i) best = query(motion, &cloud(i, 0), best, false);
    return best;
  }
  if (!index->describes(cloud))
    throw std::invalid_argument("SweptBound::minOverCloud: the CloudIndex was not built from this cloud (" +
                                std::to_string(index->points()) + " indexed points, " + std::to_string(cloud.rows()) +
                                " given)");
  const auto& order = index->order();
  std::vector<int> nodes;
  for (int c = 0; c < index->cells(); ++c) {
    cellCapsules(motion, index->ball(c), best, nodes);  // candidates at the running minimum
    if (nodes.empty()) continue;
    for (int32_t j = index->cellBegin(c); j < index->cellBegin(c + 1); ++j)
      best = query(motion, &cloud(order[j], 0), best, false, &nodes);
  }
  return best;
}

uint64_t CloudIndex::fingerprint(const PointCloud& cloud) {
  // FNV-1a over the float bits, four lanes so that it runs at memory speed.
  uint64_t h[4] = {0xcbf29ce484222325ull, 0x84222325cbf29ce4ull, 0x9e3779b97f4a7c15ull, 0x7f4a7c159e3779b9ull};
  const float* data = cloud.data();
  const size_t n = static_cast<size_t>(cloud.size());
  for (size_t i = 0; i < n; ++i) {
    uint32_t bits;
    std::memcpy(&bits, data + i, 4);
    uint64_t& lane = h[i & 3];
    lane = (lane ^ bits) * 0x100000001b3ull;
  }
  return h[0] ^ (h[1] * 31) ^ (h[2] * 961) ^ (h[3] * 29791) ^ n;
}

bool CloudIndex::describes(const PointCloud& cloud) const {
  return cloud.rows() == points() && fingerprint(cloud) == fingerprint_;
}

CloudIndex CloudIndex::build(const PointCloud& cloud, double cell) {
  if (cloud.rows() == 0) throw std::invalid_argument("CloudIndex::build: expected at least one point, got an empty cloud");
  if (cloud.rows() > std::numeric_limits<int32_t>::max())
    throw std::invalid_argument("CloudIndex::build: at most 2^31-1 points, got " + std::to_string(cloud.rows()));
  if (!(cell > 0) || !std::isfinite(cell))
    throw std::invalid_argument("CloudIndex::build: expected a cell edge > 0 m, got " + std::to_string(cell));
  Eigen::Vector3d lo, hi;
  detail::finiteCloudBounds(cloud, "CloudIndex::build", lo, hi);
  // A dense grid over the cloud's box (counting sort: no hashing), coarsened if it would be huge.
  constexpr double kMaxCells = 4194304.0;  // 2^22
  const Eigen::Vector3d extent = hi - lo;
  while (((extent / cell).array().floor() + 1).prod() > kMaxCells) cell *= 2;
  const Eigen::Array3i dims = ((extent / cell).array().floor() + 1).cast<int>();
  const auto key = [&](Eigen::Index i) {
    const Eigen::Array3i g =
        ((cloud.row(i).cast<double>().transpose() - lo) / cell).array().floor().cast<int>().min(dims - 1).max(0);
    return (static_cast<int64_t>(g.z()) * dims.y() + g.y()) * dims.x() + g.x();
  };
  std::vector<int32_t> slot(static_cast<size_t>(dims.prod()), -1);
  CloudIndex idx;
  idx.cell_ = cell;
  idx.cell_of_.resize(static_cast<size_t>(cloud.rows()));
  std::vector<int32_t> count;
  for (Eigen::Index i = 0; i < cloud.rows(); ++i) {
    int32_t& s = slot[static_cast<size_t>(key(i))];
    if (s < 0) {
      s = static_cast<int32_t>(count.size());
      count.push_back(0);
    }
    idx.cell_of_[static_cast<size_t>(i)] = s;
    ++count[static_cast<size_t>(s)];
  }
  const size_t cells = count.size();
  idx.begin_.assign(cells + 1, 0);
  for (size_t c = 0; c < cells; ++c) idx.begin_[c + 1] = idx.begin_[c] + count[c];
  idx.order_.resize(static_cast<size_t>(cloud.rows()));
  std::vector<int32_t> fill(idx.begin_.begin(), idx.begin_.end() - 1);
  std::vector<Eigen::Vector3d> clo(cells, Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity()));
  std::vector<Eigen::Vector3d> chi(cells, -clo[0]);
  for (Eigen::Index i = 0; i < cloud.rows(); ++i) {
    const int32_t c = idx.cell_of_[static_cast<size_t>(i)];
    idx.order_[static_cast<size_t>(fill[c]++)] = static_cast<int32_t>(i);
    const Eigen::Vector3d p = cloud.row(i).cast<double>().transpose();
    clo[c] = clo[c].cwiseMin(p);
    chi[c] = chi[c].cwiseMax(p);
  }
  // Each cell's ball: the centre of its points' box, the radius their farthest distance, rounded up
  // past what float arithmetic on the centre can lose.
  idx.balls_.resize(4 * cells);
  std::vector<double> radius(cells, 0);
  for (size_t c = 0; c < cells; ++c) {
    const Eigen::Vector3f centre = ((clo[c] + chi[c]) / 2).cast<float>();
    for (int a = 0; a < 3; ++a) idx.balls_[4 * c + a] = centre[a];
  }
  for (Eigen::Index i = 0; i < cloud.rows(); ++i) {
    const int32_t c = idx.cell_of_[static_cast<size_t>(i)];
    const Eigen::Vector3d centre(idx.balls_[4 * c], idx.balls_[4 * c + 1], idx.balls_[4 * c + 2]);
    radius[c] = std::max(radius[c], (cloud.row(i).cast<double>().transpose() - centre).norm());
  }
  for (size_t c = 0; c < cells; ++c) idx.balls_[4 * c + 3] = static_cast<float>(radius[c] * (1 + 1e-6) + 1e-6);
  idx.points_.assign(cloud.data(), cloud.data() + cloud.size());
  idx.fingerprint_ = fingerprint(cloud);
  return idx;
}

bool SweptBound::checkCulling(const EvaluateOptions& options, int64_t motions, const std::string& who, bool bound_input) {
  if (!options.bounds) {
    if (bound_input)
      throw std::invalid_argument(who + ": the network takes the swept-sphere bound as an input (bound_input in its "
                                  "file); pass EvaluateOptions::bounds, one per motion row, from SweptBound::forNetwork");
    return false;
  }
  if (static_cast<int64_t>(options.bounds->size()) != motions)
    throw std::invalid_argument(who + ": culling expects one bound per motion row (" + std::to_string(motions) +
                                "), got " + std::to_string(options.bounds->size()));
  if (bound_input && options.cap == std::numeric_limits<float>::infinity()) return false;
  if (!(options.cap > 0) || !std::isfinite(options.cap))
    throw std::invalid_argument(who + ": culling expects a finite cap > 0 m" +
                                (bound_input ? std::string(" (or +infinity: no culling)") : std::string()) + ", got " +
                                std::to_string(options.cap));
  return true;
}

SweptBound SweptBound::forNetwork(const RobotModel& model, const BoundInput& input) {
  SphereModelOptions so;
  so.cell = input.sphere_cell;
  SweptBoundOptions bo;
  bo.max_step = input.max_step;
  bo.chunk = input.chunk;
  return SweptBound(model, SphereModel::build(model, so), bo);
}

bool SweptBound::matches(const BoundInput& input) const {
  return spheres_.options().cell == input.sphere_cell && spheres_.options().variant == CollisionVariant::Detailed &&
         options_.max_step == input.max_step && options_.chunk == input.chunk;
}

std::vector<SweptBoundMotion> SweptBound::prepareRows(const std::vector<Motion>& motions, const PathOptions& options,
                                                     const CloudIndex* near, float reach, Refinement refinement) const {
  std::vector<SweptBoundMotion> out;
  const auto add = [&](const auto& segment) {
    if (auto path = Path::tryMake(*model_, Motion(segment), options)) out.push_back(prepare(*path, near, reach, refinement));
    else out.emplace_back();
  };
  for (const Motion& m : motions) {
    std::visit(
        [&](const auto& mo) {
          using T = std::decay_t<decltype(mo)>;
          if constexpr (std::is_same_v<T, CompositeMotion>) {
            for (const auto& seg : mo.segments) std::visit(add, seg);
          } else {
            add(mo);
          }
        },
        m);
  }
  return out;
}

}  // namespace swept
