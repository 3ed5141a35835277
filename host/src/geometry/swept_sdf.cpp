// SweptSdf: its construction from a robot, and the queries of a prepared Sweep. A Sweep's own
// construction (SweptSdf::prepare) is in swept_sdf_prepare.cpp.
#include "swept_sdf_impl.hpp"

#include <cstring>

#ifdef __AVX__
#include <immintrin.h>
#endif

namespace swept {

#ifdef SWEPT_SDF_STATS
long g_link_evals = 0, g_leaves = 0, g_s_evals = 0, g_nodes = 0, g_decide_queries = 0, g_decide_evals = 0, g_value_queries = 0;
#endif

namespace {


inline double segmentDistance(const Eigen::Vector3d& p, const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  const Eigen::Vector3d ab = b - a;
  const double len_sq = ab.squaredNorm();
  const double t = len_sq > 0 ? std::clamp((p - a).dot(ab) / len_sq, 0.0, 1.0) : 0.0;
  return (p - a - t * ab).norm();
}

}  // namespace

double SweptSdf::Sweep::Impl::leafBound(int slot, int c, const Eigen::Vector3d& p) const {
  const size_t i = static_cast<size_t>(slot) * chunks + c;
  return segmentDistance(p, cap_a[i], cap_b[i]) - cap_r[i];
}

void SweptSdf::Sweep::Impl::axisDistances(int sample, int block, const Eigen::Vector3d& p, float* out) const {
  // Every joint's distance |(p - o) x u| at once, in float. Rounding: p and o rounded to float
  // (2^-24 relative each), u within 1e-7 of unit length, and a few roundings of terms below
  // |r|_1: under 1e-6 (|r|_1 + |o|_1), which the margin doubles.
  using V = float __attribute__((vector_size(4 * kAxes)));
  auto load = [](const float* x) {
    V v;
    std::memcpy(&v, x, sizeof v);
    return v;
  };
  const float px = static_cast<float>(p.x()), py = static_cast<float>(p.y()), pz = static_cast<float>(p.z());
  const AxesW& ax = axes_W[static_cast<size_t>(sample) * axis_blocks + block];
  const V ox = load(ax.ox), oy = load(ax.oy), oz = load(ax.oz), ux = load(ax.ux), uy = load(ax.uy), uz = load(ax.uz);
  const V rx = px - ox, ry = py - oy, rz = pz - oz;
  const V cx = ry * uz - rz * uy, cy = rz * ux - rx * uz, cz = rx * uy - ry * ux;
  V d = cx * cx + cy * cy + cz * cz;
#if defined(__AVX__)
  static_assert(kAxes == 8, "the root below takes 8 floats");
  d = reinterpret_cast<V>(_mm256_sqrt_ps(reinterpret_cast<__m256>(d)));
#else
  for (int l = 0; l < kAxes; ++l) d[l] = std::sqrt(d[l]);
#endif
  auto abs = [](V v) { return v < 0 ? -v : v; };
  d += 2e-6f * (abs(rx) + abs(ry) + abs(rz) + abs(ox) + abs(oy) + abs(oz)) + 1e-9f;
  std::memcpy(out, &d, sizeof d);
}

double SweptSdf::Sweep::Impl::pointMotion(int slot, int leaf_a, int leaf_b, int a, int b, const Eigen::Vector3d& p,
                                          PointLevers& levers) const {
  const GeoLink& gl = sdf->links[slot];
  const int n = static_cast<int>(gl.axes.size());
  if (n > PointLevers::kMaxAxes) return HUGE_VAL;
  constexpr int kPart = PointLevers::kPart;
  // The part the span fits in: one of kPart sub-steps, else the leaf.
  int part = PointLevers::kParts, s0 = leaf_a, s1 = leaf_b;
  if (b - a <= kPart) {
    const int at = (a - leaf_a) / kPart;
    const int q0 = leaf_a + at * kPart, q1 = std::min(q0 + kPart, leaf_b);
    if (b <= q1) {
      part = at;
      s0 = q0;
      s1 = q1;
    }
  }
  double* lever = levers.lever[part];
  if (!(levers.made >> part & 1u)) {
    levers.made |= 1u << part;
    double D0[PointLevers::kMaxAxes], D1[PointLevers::kMaxAxes];
    alignas(32) float d0[kAxes], d1[kAxes];
    for (int block = 0; block < axis_blocks; ++block) {
      axisDistances(s0, block, p, d0);
      axisDistances(s1, block, p, d1);
      for (int k = 0; k < n; ++k) {
        const int q = gl.axes[k].q_index;
        if (q / kAxes != block) continue;
        D0[k] = d0[q % kAxes];
        D1[k] = d1[q % kAxes];
      }
    }
    const double* t0 = &travel[static_cast<size_t>(s0) * dof];
    const double* t1 = &travel[static_cast<size_t>(s1) * dof];
    double A0 = 0, A1 = 0, B = 0;
    for (int k = 0; k < n; ++k) {
      const double T = t1[gl.axes[k].q_index] - t0[gl.axes[k].q_index];
      if (gl.axes[k].prismatic) {
        A0 += T;
        A1 += T;
      } else {
        A0 += T * D0[k];
        A1 += T * D1[k];
        B += T;
      }
    }
    if (!(B < 0.5)) levers.none |= 1u << part;  // half a radian of travel within one part
    const double M = std::min(A0, A1) / (1 - B);
    for (int k = 0; k < n; ++k) lever[k] = gl.axes[k].prismatic ? 1.0 : 0.5 * (D0[k] + D1[k] + M);
  }
  if (levers.none >> part & 1u) return HUGE_VAL;
  const double* ta = &travel[static_cast<size_t>(a) * dof];
  const double* tb = &travel[static_cast<size_t>(b) * dof];
  double m = 0;
  for (int k = 0; k < n; ++k) m += (tb[gl.axes[k].q_index] - ta[gl.axes[k].q_index]) * lever[k];
  // Rounding: each product and sum above is off by a relative 1e-16 or so (the travel's prefix
  // sums by up to a sub-step count more); the margin covers that many times over.
  return m * (1 + 1e-9) + 1e-12;
}

double SweptSdf::Sweep::Impl::query(const Eigen::Vector3d& p, double tol, bool refine_sign, double decide_at,
                                    WarmStart* warm, double beyond) const {
  double best = std::numeric_limits<double>::infinity();
  const bool deciding = decide_at < HUGE_VAL;
#ifdef SWEPT_SDF_STATS
  // Counts the query by kind (decision or value) and a decision's link evaluations on any return.
  struct Tally {
    long evals_before;
    bool deciding;
    ~Tally() {
      if (!deciding) {
        ++g_value_queries;
        return;
      }
      ++g_decide_queries;
      g_decide_evals += g_link_evals - evals_before;
    }
  } tally{g_link_evals, deciding};
#endif
  // Below the threshold a sample must be measured. Values down to b - t keep the answer within t;
  // with the sign asked for, a small positive best also needs every sample proven positive (a
  // bound >= b / 2), else a mesh's tight bound inside (minus its seed triangle's distance) could
  // stand for a sample that is in fact inside, and the answer would say "outside".
  // With `beyond` set, values beyond it are not refined: a sample at or above it is never
  // measured, and a value below -beyond ends the search (see Sweep::distance).
  auto threshold = [&](double b, double t) {
    if (deciding) return decide_at;
    return std::min(refine_sign && b > 0 ? std::max(b - t, 0.5 * b) : b - t, beyond);
  };
  auto settledBelow = [&] { return deciding ? best <= decide_at : best < -beyond; };
  int best_slot = -1, best_sample = -1;
  // Per mesh element, the triangle its last search found nearest: the next search of it in this
  // query (a nearby sample, the point moved a few millimetres in the link's frame) starts there.
  // Beyond a mesh's grid box, the box node's triangle was p's nearest in 16 % of the searches, and
  // a search measured 7.3 leaves against 3.2 inside it (kr6r900_mesh, 8 motions).
  // After them, at kHintStride, the hull vertex where each mesh's last far-field support bound
  // ended: the next one, for the point at a nearby sample, starts there. At 2 kHintStride, the
  // triangle each mesh's last seed bound found (linkAtIn).
  int hint_store[3 * kHintStride];
  int* const hints = sdf->has_meshes && E <= kHintStride ? hint_store : nullptr;
  if (hints) {
    for (int part = 0; part < 3; ++part) std::fill(hints + part * kHintStride, hints + part * kHintStride + E, -1);
  }
  // Samples are shared by neighbouring spans and asked for again (a bound, later its value): a
  // small direct-mapped cache avoids evaluating them twice.
  // A value may be a lower bound only (not measured, >= the threshold when it was computed): the
  // threshold never rises during a query, so a cached bound stays above it, and only measured
  // values become `best` (d stays a distance attained at some s).
  // Keyed by a multiplicative (Fibonacci) hash of (link, sample): the bisection's samples are
  // multiples of powers of two, and with the key's low bits alone every chunk end of a link met
  // in one entry. 8 motions, swept-gen: 64 entries by the low bits, 5.80-5.85 s for kr6r900_mesh
  // and 2.18-2.20 s for the KR6; 256 by the low bits 5.45 / 2.02 s; 1,024 by the low bits 5.40 /
  // 2.02 s; 64 hashed 5.43 / 2.04 s; 256 hashed 5.34-5.36 / 2.00 s.
  constexpr int kCacheBits = 8, kCache = 1 << kCacheBits;
  int64_t cache_key[kCache];
  double cache_value[kCache];
  bool cache_exact[kCache];
  for (int64_t& key : cache_key) key = -1;
  const int64_t samples = S1;
  // `force`: the value itself, never a bound (cutoff +inf).
  auto eval = [&](int slot, int sample, bool* exact_out = nullptr, bool force = false) {
    const int64_t key = slot * samples + sample;
    const int at = static_cast<int>((static_cast<uint64_t>(key) * 0x9E3779B97F4A7C15ull) >> (64 - kCacheBits));
    double f;
    bool exact;
    if (cache_key[at] == key && (cache_exact[at] || !force)) {
      f = cache_value[at];
      exact = cache_exact[at];
    } else {
      f = linkAt(slot, sample, p, force ? HUGE_VAL : threshold(best, tol), &exact, hints);
      cache_key[at] = key;
      cache_value[at] = f;
      cache_exact[at] = exact;
    }
    if (exact && f < best) {
      best = f;
      best_slot = slot;
      best_sample = sample;
    }
    if (exact_out) *exact_out = exact;
    return f;
  };

  struct NodeEntry {
    int slot, node;
    double lb;
  };
  constexpr int kNodeStack = 512;
  NodeEntry nodes[kNodeStack];
  int top = 0;
  auto bound = [&](int slot, int node) {
    const Eigen::Vector4d& s = spheres[static_cast<size_t>(slot) * 2 * P + node];
    if (s.w() < 0) return HUGE_VAL;
    return node >= P ? leafBound(slot, node - P, p) : (p - s.head<3>()).norm() - s.w();
  };
  // Roots, nearest last so that it is explored first; a link that does not move has no tree to
  // search (below).
  for (int slot = 0; slot < L; ++slot) {
    if (still[static_cast<size_t>(slot)]) continue;
    NodeEntry entry{slot, 1, bound(slot, 1)};
    int at = top++;
    SWEPT_ASSERT(top < kNodeStack);
    while (at > 0 && nodes[at - 1].lb < entry.lb) {
      nodes[at] = nodes[at - 1];
      --at;
    }
    nodes[at] = entry;
  }
  // A warm start: the value where a nearby point had its minimum, measured first (a value, never
  // a bound), so that the search below prunes against it from the start.
  // (A link that does not move is measured at sample 0 only, where it records its minimum.)
  if (warm && warm->link >= 0 && warm->link < L && warm->sample >= 0 && warm->sample < S1) {
    eval(warm->link, still[static_cast<size_t>(warm->link)] ? 0 : warm->sample, nullptr, true);
  }
  // With meshes, a first upper bound before the search: the seed-triangle bounds of each link
  // at the chunk its capsules put nearest. Without it the first links searched (often not the
  // nearest) would be measured exactly down to the bisection's end at any distance. `best` may
  // then be a bound rather than a measured value: it is still a signed distance >= the one at
  // that sample, and the search below still ends only when nothing can be tol lower.
  // A warm start's value does the same job, better: then this is skipped. So is a decision's:
  // it prunes at decide_at whatever the best, so a bound helps it only where it is itself at or
  // below decide_at, and the surface's decisions are mostly about cubes away from the surface,
  // where the pass spent its three seed bounds per link for nothing (kr6r900_mesh's swept-gen, 8
  // motions, three interleaved runs: 37.7-39.8k -> 39.7-41.9k labels/s).
  if (sdf->has_meshes && best == HUGE_VAL && !deciding) {
    for (int slot = 0; slot < L; ++slot) {
      if (still[static_cast<size_t>(slot)]) continue;  // measured below, against this pass's bound
      int nearest = 0;
      double nearest_lb = HUGE_VAL;
      for (int c = 0; c < chunks; ++c) {
        const double lb = leafBound(slot, c, p);
        if (lb < nearest_lb) {
          nearest_lb = lb;
          nearest = c;
        }
      }
      if (!(nearest_lb < best)) continue;
      const int i0 = nearest * kChunk, i1 = std::min(i0 + kChunk, S1 - 1);
      for (const int sample : {i0, (i0 + i1) / 2, i1}) {
        const double u = linkUpper(slot, sample, p);
        // Only a bound beyond tol may stand in for a value: were it the answer, the point would be
        // proven outside (every value is >= it - tol). One within tol (a mesh's seed triangle gives
        // |d|, positive even inside) could leave the sign wrong; such a point is measured.
        if (u < best && u > tol) {
          best = u;
          best_slot = slot;
          best_sample = sample;
        }
      }
    }
    // (No early return here: a value query's pass leaves best > tol > 0, never below -beyond.)
  }
  // A link that does not move: its value at sample 0 is its value at every s, so one sample,
  // measured or bounded against the threshold as any other, settles it (the threshold only falls,
  // so a bound above it stays above it).
  for (int slot = 0; slot < L; ++slot) {
    if (!still[static_cast<size_t>(slot)]) continue;
    eval(slot, 0);
    if (settledBelow()) return best;
  }
  struct Span {
    int a, b;
    double fa, fb;
    bool ea, eb;  // whether fa, fb are values (else lower bounds)
  };
  constexpr int kSpanStack = 128;
  Span spans[kSpanStack];

  while (top > 0) {
    const NodeEntry entry = nodes[--top];
    if (entry.lb >= threshold(best, tol)) continue;
    STAT(g_nodes);
    if (entry.node < P) {
      const int l = 2 * entry.node, r = l + 1;
      const double lbl = bound(entry.slot, l), lbr = bound(entry.slot, r);
      SWEPT_ASSERT(top + 2 < kNodeStack);
      if (lbl < lbr) {
        nodes[top++] = {entry.slot, r, lbr};
        nodes[top++] = {entry.slot, l, lbl};
      } else {
        nodes[top++] = {entry.slot, l, lbl};
        nodes[top++] = {entry.slot, r, lbr};
      }
      continue;
    }
    // A leaf: a chunk of sub-steps of this link. Lipschitz bisection over them: a span whose
    // ends have values fa, fb and whose points move at most m in between cannot go below
    // (fa + fb - m) / 2.
    const int c = entry.node - P;
    STAT(g_leaves);
    const int slot = entry.slot;
    const double* R = &reach[static_cast<size_t>(slot) * S1];
    const int i0 = c * kChunk, i1 = std::min(i0 + kChunk, S1 - 1);
    bool e0, e1;
    const double f0 = eval(slot, i0, &e0), f1 = eval(slot, i1, &e1);
    if (settledBelow()) return best;
    int stop = 0;
    spans[stop++] = {i0, i1, f0, f1, e0, e1};
    PointLevers levers;
    const bool has_mesh = sdf->links[slot].has_mesh;
    while (stop > 0) {
      Span sp = spans[--stop];
      double lb = 0.5 * (sp.fa + sp.fb - (R[sp.b] - R[sp.a]));
      // What the span's bound must reach to need nothing more. A span of one sub-step moves <= 2
      // tol: with values at both ends (each >= best) nothing inside is more than tol below best.
      const bool one_step = sp.b - sp.a < 2;
      const double settled =
          one_step ? (deciding ? decide_at - tol : std::min(best - tol, beyond)) : threshold(best, tol);
      // Where the link's own bound does not settle a span of a quarter leaf or less, the point's
      // (pointMotion) may: measured only then, only where some motion bound could settle it, and
      // only for links with meshes, whose samples near a minimum need exact searches. For
      // primitives it costs about what the samples it saves do (swept-gen, 8 motions, three runs
      // each: the KR6 2 % slower with it for such spans, 4 % for every span; kr6r900_mesh 6 %
      // faster either way).
      if (has_mesh && lb < settled && sp.b - sp.a <= PointLevers::kPart && 0.5 * (sp.fa + sp.fb) >= settled &&
          !(one_step && sp.ea && sp.eb)) {
        lb = std::max(lb, 0.5 * (sp.fa + sp.fb - pointMotion(slot, i0, i1, sp.a, sp.b, p, levers)));
      }
      if (one_step) {
        // An end that is only a bound (>= the cut-off when it was taken) settles it only if the
        // span's own bound says so; else it is measured.
        if ((sp.ea && sp.eb) || lb >= settled) continue;
        if (!sp.ea) sp.fa = eval(slot, sp.a, &sp.ea, true);
        if (!sp.eb) sp.fb = eval(slot, sp.b, &sp.eb, true);
        if (settledBelow()) return best;
        continue;  // both ends are values now
      }
      if (lb >= settled) continue;
      const int m = (sp.a + sp.b) / 2;
      bool em;
      const double fm = eval(slot, m, &em);
      if (settledBelow()) return best;
      SWEPT_ASSERT(stop + 2 < kSpanStack);
      // The half with the lower end value goes on top: explored first, it lowers `best` soonest.
      if (std::min(sp.fa, fm) < std::min(fm, sp.fb)) {
        spans[stop++] = {m, sp.b, fm, sp.fb, em, sp.eb};
        spans[stop++] = {sp.a, m, sp.fa, fm, sp.ea, em};
      } else {
        spans[stop++] = {sp.a, m, sp.fa, fm, sp.ea, em};
        spans[stop++] = {m, sp.b, fm, sp.fb, em, sp.eb};
      }
    }
  }
  // Within tol outside the surface the sign is still open: minimize the best link over the
  // continuous s around its best sample (golden section, forward kinematics on the spot).
  // (Not for a link that does not move: its value is the same at every s.)
  if (refine_sign && best > 0 && best <= tol && best_slot >= 0 && !still[static_cast<size_t>(best_slot)]) {
    const double s_lo = sample_s[std::max(best_sample - 1, 0)];
    const double s_hi = sample_s[std::min(best_sample + 1, S1 - 1)];
    const double g = 0.5 * (std::sqrt(5.0) - 1);
    // This query's own scratch: made only here, where the sign is open (rare), and reused by the
    // search's ~26 evaluations.
    FkWorkspace ws(*sdf->model);
    Eigen::VectorXd q(sdf->model->dof());
    auto atS = [&](double s) { return linkAtS(best_slot, s, p, ws, q, hints); };
    double a = s_lo, b = s_hi;
    double c = b - g * (b - a), d = a + g * (b - a);
    double fc = atS(c), fd = atS(d);
    for (int it = 0; it < 24 && std::min(fc, fd) > 0; ++it) {
      if (fc < fd) {
        b = d;
        d = c;
        fd = fc;
        c = b - g * (b - a);
        fc = atS(c);
      } else {
        a = c;
        c = d;
        fc = fd;
        d = a + g * (b - a);
        fd = atS(d);
      }
    }
    best = std::min({best, fc, fd});
  }
  if (warm && best_slot >= 0) *warm = {best_slot, best_sample};
  return best;
}

SweptSdf::SweptSdf(const RobotModel& model, CollisionVariant variant, double tolerance)
    : impl_(std::make_unique<Impl>()) {
  if (!(tolerance > 0) || !std::isfinite(tolerance)) {
    throw std::invalid_argument("SweptSdf: expected a tolerance > 0 m, got " + std::to_string(tolerance));
  }
  impl_->model = &model;
  impl_->tolerance = tolerance;
  const auto& links = model.links();
  for (int li = 0; li < static_cast<int>(links.size()); ++li) {
    const auto& elements = model.collision(li, variant);
    if (elements.empty()) continue;
    GeoLink gl;
    gl.link = li;
    gl.first_element = static_cast<int>(impl_->elements.size());
    gl.element_count = static_cast<int>(elements.size());
    std::vector<Eigen::Vector4d> bounds;
    for (const auto& ce : elements) {
      Element e;
      e.link = li;
      e.X_LG = ce.X_LG;
      e.X_GL = inverseOf(ce.X_LG);
      if (const auto* box = std::get_if<Box>(&ce.shape)) {
        e.kind = Kind::Box;
        e.param = box->size / 2;
      } else if (const auto* cyl = std::get_if<Cylinder>(&ce.shape)) {
        e.kind = Kind::Cylinder;
        e.param = {cyl->radius, cyl->length / 2, 0};
      } else if (const auto* sphere = std::get_if<Sphere>(&ce.shape)) {
        e.kind = Kind::Sphere;
        e.param = {sphere->radius, 0, 0};
      } else {
        e.kind = Kind::Mesh;
        impl_->has_meshes = true;
        try {
          const MeshPtr& mesh = std::get<MeshPtr>(ce.shape);
          // A mesh turned by quarter turns in its link (what URDFs' rpy in multiples of pi/2 give,
          // nearly always) is stored in the link frame, its box as tight as in its own: each link
          // sample then skips one transform per mesh.
          const Eigen::Matrix3d R = ce.X_LG.linear();
          if ((R.cwiseAbs().array() - R.cwiseAbs().array().round()).abs().maxCoeff() < 1e-6) {
            auto moved = std::make_shared<TriangleMesh>(*mesh);
            for (auto& v : moved->vertices) v = ce.X_LG * v;
            e.mesh = std::make_shared<MeshSdf>(std::move(moved));
            e.X_LG = Pose::Identity();
            e.X_GL = inverseOf(e.X_LG);
            e.in_link_frame = true;
          } else {
            e.mesh = std::make_shared<MeshSdf>(mesh);
          }
        } catch (const std::invalid_argument& error) {
          throw std::invalid_argument("SweptSdf: link '" + links[li].name + "' element '" + ce.name + "': " +
                                      error.what());
        }
      }
      const BoundingSphere bound = boundingSphere(ce.shape);
      Eigen::Vector4d s;
      s.head<3>() = ce.X_LG * bound.center;
      s.w() = bound.radius;
      bounds.push_back(s);
      impl_->elements.push_back(std::move(e));
    }
    gl.has_mesh = std::any_of(impl_->elements.begin() + gl.first_element, impl_->elements.end(),
                              [](const Element& e) { return e.kind == Kind::Mesh; });
    gl.meshes_in_link_frame = std::all_of(impl_->elements.begin() + gl.first_element, impl_->elements.end(),
                                          [](const Element& e) { return e.kind == Kind::Mesh && e.in_link_frame; });
    if (gl.meshes_in_link_frame && gl.element_count <= MeshSdfGroup::kMax) {
      std::vector<const MeshSdf*> meshes;
      for (auto it = impl_->elements.begin() + gl.first_element; it != impl_->elements.end(); ++it)
        meshes.push_back(it->mesh.get());
      gl.meshes = MeshSdfGroup(meshes);
    }
    Eigen::Vector4d all(0, 0, 0, -1);
    for (const auto& s : bounds) all = enclose(all, s);
    gl.center_L = all.head<3>();
    gl.radius = all.w();
    {
      // Capsule along the principal axis of points whose convex hull holds the geometry
      // (circumscribed samples of curved surfaces, box corners, mesh vertices).
      std::vector<Eigen::Vector3d> points;
      for (const auto& ce : elements) {
        for (const auto& v : surfaceSamples(ce.shape, 0.01, true)) points.push_back(ce.X_LG * v);
      }
      Eigen::Vector3d mean = Eigen::Vector3d::Zero();
      for (const auto& v : points) mean += v;
      mean /= static_cast<double>(points.size());
      Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
      for (const auto& v : points) cov += (v - mean) * (v - mean).transpose();
      const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(cov);
      const Eigen::Vector3d axis = eig.eigenvectors().col(2).normalized();
      double t_lo = 1e300, t_hi = -1e300, rho = 0;
      for (const auto& v : points) {
        const double t = (v - mean).dot(axis);
        t_lo = std::min(t_lo, t);
        t_hi = std::max(t_hi, t);
        rho = std::max(rho, (v - mean - t * axis).norm());
      }
      // The capsule's caps reach rho beyond the segment ends, so the segment can be shortened by
      // up to rho at each end while still holding every point; keep it simple and do not.
      gl.a_L = mean + t_lo * axis;
      gl.b_L = mean + t_hi * axis;
      gl.rho = rho;
    }
    // Lever arms: walking up the chain, `reach` bounds the distance of the link's geometry from
    // the origin of the current frame, which lies on the axis of the joint that moves it.
    double reach = gl.center_L.norm() + gl.radius;
    for (int cur = li; links[cur].parent_joint >= 0;) {
      const Joint& j = model.joints()[links[cur].parent_joint];
      if (j.q_index >= 0) {
        gl.levers.emplace_back(j.q_index, j.type == JointType::Prismatic ? 1.0 : reach);
        gl.axes.push_back({j.q_index, cur, j.axis, j.type == JointType::Prismatic});
      }
      reach += j.X_PJ.translation().norm();
      if (j.type == JointType::Prismatic) reach += std::max(std::abs(j.lower), std::abs(j.upper));
      cur = j.parent;
    }
    impl_->links.push_back(std::move(gl));
  }
  if (impl_->links.empty()) {
    throw std::invalid_argument("SweptSdf: expected a robot with collision geometry, got none in '" + model.name() +
                                "' for the " + (variant == CollisionVariant::Detailed ? "detailed" : "convex") +
                                " variant");
  }
}

SweptSdf::~SweptSdf() = default;
SweptSdf::SweptSdf(SweptSdf&&) noexcept = default;
SweptSdf& SweptSdf::operator=(SweptSdf&&) noexcept = default;
const RobotModel& SweptSdf::model() const { return *impl_->model; }
double SweptSdf::tolerance() const { return impl_->tolerance; }

SweptSdf::Sweep::Sweep() = default;
SweptSdf::Sweep::~Sweep() = default;
SweptSdf::Sweep::Sweep(Sweep&&) noexcept = default;
SweptSdf::Sweep& SweptSdf::Sweep::operator=(Sweep&&) noexcept = default;

bool SweptSdf::Sweep::empty() const { return !impl_; }

double SweptSdf::Sweep::sampleS(int sample) const {
  if (!impl_) throw std::invalid_argument("SweptSdf::Sweep::sampleS: expected a prepared sweep, got an empty one");
  if (sample < 0 || sample >= impl_->S1) {
    throw std::invalid_argument("SweptSdf::Sweep::sampleS: expected a sub-step in 0.." + std::to_string(impl_->S1 - 1) +
                                ", got " + std::to_string(sample));
  }
  return impl_->sample_s[sample];
}

double SweptSdf::Sweep::pointTravelBound(int link, int a, int b, const Eigen::Vector3d& p_WQ) const {
  if (!impl_) throw std::invalid_argument("SweptSdf::Sweep::pointTravelBound: expected a prepared sweep, got an empty one");
  const Impl& w = *impl_;
  if (link < 0 || link >= w.L) {
    throw std::invalid_argument("SweptSdf::Sweep::pointTravelBound: expected a geometry link in 0.." +
                                std::to_string(w.L - 1) + ", got " + std::to_string(link));
  }
  const int leaf = a / Impl::kChunk;
  const int leaf_a = leaf * Impl::kChunk, leaf_b = std::min(leaf_a + Impl::kChunk, w.S1 - 1);
  if (a < 0 || b <= a || b > leaf_b) {
    throw std::invalid_argument("SweptSdf::Sweep::pointTravelBound: expected sub-steps a < b in one run of " +
                                std::to_string(Impl::kChunk) + " (below " + std::to_string(w.S1) + "), got " +
                                std::to_string(a) + " and " + std::to_string(b));
  }
  Impl::PointLevers levers;
  return w.pointMotion(link, leaf_a, leaf_b, a, b, p_WQ, levers);
}
int SweptSdf::Sweep::substeps() const { return impl_ ? impl_->S1 - 1 : 0; }
const Eigen::AlignedBox3d& SweptSdf::Sweep::bounds() const {
  if (!impl_) throw std::invalid_argument("SweptSdf::Sweep::bounds: expected a prepared sweep, got an empty one");
  return impl_->bounds;
}

double SweptSdf::Sweep::distance(const Eigen::Vector3d& p_WQ) const { return distance(p_WQ, 0.0); }

int SweptSdf::Sweep::classify(const Eigen::Vector3d& p_WQ, double radius) const {
  if (!impl_) throw std::invalid_argument("SweptSdf::Sweep::classify: expected a prepared sweep, got an empty one");
  const double f = impl_->query(p_WQ, impl_->sdf->tolerance, false, radius);
  if (f > radius) return 1;
  return f < -radius ? -1 : 0;
}

double SweptSdf::Sweep::distance(const Eigen::Vector3d& p_WQ, double tolerance) const {
  if (!impl_) throw std::invalid_argument("SweptSdf::Sweep::distance: expected a prepared sweep, got an empty one");
  return impl_->query(p_WQ, std::max(tolerance, impl_->sdf->tolerance), tolerance <= impl_->sdf->tolerance);
}

double SweptSdf::Sweep::distance(const Eigen::Vector3d& p_WQ, WarmStart& warm) const {
  return distance(p_WQ, 0.0, warm);
}

double SweptSdf::Sweep::distance(const Eigen::Vector3d& p_WQ, double tolerance, WarmStart& warm) const {
  return distance(p_WQ, tolerance, warm, HUGE_VAL);
}

double SweptSdf::Sweep::distance(const Eigen::Vector3d& p_WQ, double tolerance, WarmStart& warm, double beyond) const {
  if (!impl_) throw std::invalid_argument("SweptSdf::Sweep::distance: expected a prepared sweep, got an empty one");
  const double tol = std::max(tolerance, impl_->sdf->tolerance);
  if (!(beyond > tol)) {
    throw std::invalid_argument("SweptSdf::Sweep::distance: expected beyond above the tolerance (" + std::to_string(tol) +
                                " m), got " + std::to_string(beyond));
  }
  return impl_->query(p_WQ, tol, tolerance <= impl_->sdf->tolerance, HUGE_VAL, &warm, beyond);
}

}  // namespace swept
