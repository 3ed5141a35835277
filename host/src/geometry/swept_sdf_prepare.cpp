// SweptSdf::prepare: a motion made ready for queries (poses tabulated at sub-steps, motion bounds,
// the per-link sphere trees). The queries are in swept_sdf.cpp.
#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "swept_sdf_impl.hpp"

namespace swept {

namespace {

// The motion bound of link `gl` over a step in which joint j moves by dq(j) (>= 0), with lever
// arms measured at the pose in `ws`: the capsule's (ends a, b in W) distance from each joint's
// axis, largest at an end (distance to a line is convex), grown by the capsule radius and by
// `global`, the link's pose-free bound over the step, which covers how far that distance can
// change within it. The caller takes the smaller of this and `global`.
template <typename JointStep>
double leverBound(const GeoLink& gl, const FkWorkspace& ws, const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                  double global, JointStep dq) {
  double tight = 0;
  for (const auto& ax : gl.axes) {
    const double step = dq(ax.q_index);
    if (ax.prismatic) {
      tight += step;
      continue;
    }
    const Pose& X_WJ = ws.X_WL[ax.frame];
    const Eigen::Vector3d o = X_WJ.translation(), u = X_WJ.linear() * ax.axis;
    auto lineDistance = [&](const Eigen::Vector3d& x) { return (x - o - (x - o).dot(u) * u).norm(); };
    tight += step * (std::max(lineDistance(a), lineDistance(b)) + gl.rho + global);
  }
  return tight;
}

}  // namespace

SweptSdf::Sweep SweptSdf::prepare(const Path& path) const {
  Sweep sweep;
  prepare(path, sweep);
  return sweep;
}

void SweptSdf::prepare(const Path& path, Sweep& sweep) const {
  const RobotModel& model = *impl_->model;
  if (path.dof() != model.dof()) {
    throw std::invalid_argument("SweptSdf::prepare: expected a path with " + std::to_string(model.dof()) +
                                " joints, got " + std::to_string(path.dof()));
  }
  if (!sweep.impl_) sweep.impl_ = std::make_unique<Sweep::Impl>();
  Sweep::Impl& w = *sweep.impl_;
  w.sdf = impl_.get();
  w.knots = path.knots();
  w.knot_s = path.knotS();
  const int K = path.steps();
  w.E = static_cast<int>(impl_->elements.size());
  w.L = static_cast<int>(impl_->links.size());
  const int L = w.L;
  const double tol = impl_->tolerance;

  // Sub-steps per knot interval, so that no point moves more than 2 tol in one: the bisection
  // then ends within tol. delta[l][k]: the bound for link l over knot interval k.
  std::vector<double> delta(static_cast<size_t>(L) * K);
  std::vector<int> substeps(K), first(K + 1, 0);
  if (!w.ws) w.ws.emplace(model);
  for (int k = 0; k < K; ++k) {
    const Eigen::VectorXd dq = w.knots.col(k + 1) - w.knots.col(k);
    forwardKinematics(model, *w.ws, w.knots.col(k));
    double worst = 0;
    for (int l = 0; l < L; ++l) {
      const GeoLink& gl = impl_->links[l];
      double global = 0;
      for (const auto& [qi, lever] : gl.levers) global += std::abs(dq[qi]) * lever;
      // Tightened with the lever arms at the knot's pose: an arm can grow by at most the link's
      // own motion bound over the interval (relative motion below the joint is part of it).
      const Eigen::Vector3d a = w.ws->X_WL[gl.link] * gl.a_L, b = w.ws->X_WL[gl.link] * gl.b_L;
      const double tight = leverBound(gl, *w.ws, a, b, global, [&](int qi) { return std::abs(dq[qi]); });
      const double d = std::min(global, tight);
      delta[static_cast<size_t>(l) * K + k] = d;
      worst = std::max(worst, d);
    }
    substeps[k] = std::max(1, static_cast<int>(std::ceil(worst / (2 * tol))));
    first[k + 1] = first[k] + substeps[k];
  }
  const int S1 = first[K] + 1;
  w.S1 = S1;
  w.sample_s.resize(S1);
  w.X_LW.resize(static_cast<size_t>(S1) * L);
  w.reach.assign(static_cast<size_t>(L) * S1, 0.0);
  w.dof = model.dof();
  w.travel.assign(static_cast<size_t>(S1) * w.dof, 0.0);
  w.axis_blocks = (w.dof + Sweep::Impl::kAxes - 1) / Sweep::Impl::kAxes;
  w.axes_W.assign(static_cast<size_t>(S1) * w.axis_blocks, Sweep::Impl::AxesW{});
  std::vector<Eigen::Vector3d> ends_a(static_cast<size_t>(L) * S1), ends_b(static_cast<size_t>(L) * S1);
  Eigen::VectorXd q(model.dof());
  for (int k = 0; k <= K; ++k) {
    const int n = k < K ? substeps[k] : 1;
    for (int i = 0; i < n; ++i) {
      const int sample = first[k] + i;
      const double t = static_cast<double>(i) / n;
      if (k < K) {
        q = w.knots.col(k) + t * (w.knots.col(k + 1) - w.knots.col(k));
        w.sample_s[sample] = w.knot_s[k] + t * (w.knot_s[k + 1] - w.knot_s[k]);
      } else {
        q = w.knots.col(K);
        w.sample_s[sample] = w.knot_s[K];
      }
      forwardKinematics(model, *w.ws, q);
      for (const Joint& j : model.joints()) {
        if (j.q_index < 0) continue;
        Sweep::Impl::AxesW& ax = w.axes_W[static_cast<size_t>(sample) * w.axis_blocks + j.q_index / Sweep::Impl::kAxes];
        const int lane = j.q_index % Sweep::Impl::kAxes;
        const Pose& X_WJ = w.ws->X_WL[j.child];
        const Eigen::Vector3d o = X_WJ.translation(), u = X_WJ.linear() * j.axis;
        ax.ox[lane] = static_cast<float>(o.x());
        ax.oy[lane] = static_cast<float>(o.y());
        ax.oz[lane] = static_cast<float>(o.z());
        ax.ux[lane] = static_cast<float>(u.x());
        ax.uy[lane] = static_cast<float>(u.y());
        ax.uz[lane] = static_cast<float>(u.z());
      }
      if (k < K) {
        const double* from = &w.travel[static_cast<size_t>(sample) * w.dof];
        double* to = &w.travel[static_cast<size_t>(sample + 1) * w.dof];
        for (int j = 0; j < w.dof; ++j) to[j] = from[j] + std::abs(w.knots(j, k + 1) - w.knots(j, k)) / n;
      }
      for (int l = 0; l < L; ++l) {
        const Transform34 M = inverseOf(w.ws->X_WL[impl_->links[l].link]);
        LinkPoseF& X = w.X_LW[static_cast<size_t>(l) * S1 + sample];
        for (int r = 0; r < 3; ++r) {
          for (int c = 0; c < 3; ++c) X.r[3 * r + c] = static_cast<float>(M(r, c));
          X.t[r] = static_cast<float>(M(r, 3));
        }
      }
      for (int l = 0; l < L; ++l) {
        const GeoLink& gl = impl_->links[l];
        const size_t at = static_cast<size_t>(l) * S1 + sample;
        ends_a[at] = w.ws->X_WL[gl.link] * gl.a_L;
        ends_b[at] = w.ws->X_WL[gl.link] * gl.b_L;
        if (k < K) {
          // The motion bound of the coming sub-step, lever arms measured at this pose; never above
          // the pose-free bound.
          const double global = delta[static_cast<size_t>(l) * K + k] / n;
          const double tight = leverBound(gl, *w.ws, ends_a[at], ends_b[at], global, [&](int qi) {
            return std::abs(w.knots(qi, k + 1) - w.knots(qi, k)) / n;
          });
          w.reach[at + 1] = w.reach[at] + std::min(tight, global);
        }
      }
    }
  }
  // A link that does not move: every sub-step's motion bound 0 (the bound is a sum of the chain's
  // joint steps times lever arms, so 0 means no joint of its chain moves, and every sample's pose
  // is computed from the same joint values, to the bit).
  w.still.assign(static_cast<size_t>(L), 0);
  for (int l = 0; l < L; ++l) w.still[static_cast<size_t>(l)] = w.reach[static_cast<size_t>(l) * S1 + S1 - 1] == 0.0;
  // Culling trees: a leaf holds link l over a chunk of sub-steps [a, b]. A capsule end e(s) stays
  // within m(a, s) of e(a) and m(s, b) of e(b), where m is the motion bound, hence within
  // m(a, b) / 2 of their midpoint, and so does every point of the segment: the leaf is the capsule
  // between the midpoints with radius rho + m(a, b) / 2, and its sphere holds that capsule.
  w.chunks = std::max(1, (S1 - 1 + Sweep::Impl::kChunk - 1) / Sweep::Impl::kChunk);
  const int C = w.chunks;
  w.P = 1;
  while (w.P < C) w.P *= 2;
  const int P = w.P;
  w.spheres.assign(static_cast<size_t>(L) * 2 * P, Eigen::Vector4d(0, 0, 0, -1));
  w.cap_a.resize(static_cast<size_t>(L) * C);
  w.cap_b.resize(static_cast<size_t>(L) * C);
  w.cap_r.resize(static_cast<size_t>(L) * C);
  w.bounds.setEmpty();
  for (int l = 0; l < L; ++l) {
    Eigen::Vector4d* tree = &w.spheres[static_cast<size_t>(l) * 2 * P];
    for (int c = 0; c < C; ++c) {
      const int i0 = c * Sweep::Impl::kChunk, i1 = std::min(i0 + Sweep::Impl::kChunk, S1 - 1);
      const size_t a0 = static_cast<size_t>(l) * S1 + i0, a1 = static_cast<size_t>(l) * S1 + i1;
      const size_t leaf = static_cast<size_t>(l) * C + c;
      const Eigen::Vector3d a = (ends_a[a0] + ends_a[a1]) / 2, b = (ends_b[a0] + ends_b[a1]) / 2;
      const double r = impl_->links[l].rho + (w.reach[a1] - w.reach[a0]) / 2;
      w.cap_a[leaf] = a;
      w.cap_b[leaf] = b;
      w.cap_r[leaf] = r;
      tree[P + c].head<3>() = (a + b) / 2;
      tree[P + c].w() = (b - a).norm() / 2 + r;
    }
    for (int node = P - 1; node >= 1; --node) tree[node] = enclose(tree[2 * node], tree[2 * node + 1]);
    // Bounds from the capsule at every sample: between samples nothing moves more than 2 tol.
    const double r = impl_->links[l].rho + tol;
    for (int i = 0; i < S1; ++i) {
      for (const Eigen::Vector3d& e : {ends_a[static_cast<size_t>(l) * S1 + i], ends_b[static_cast<size_t>(l) * S1 + i]}) {
        w.bounds.extend(Eigen::Vector3d(e.array() - r));
        w.bounds.extend(Eigen::Vector3d(e.array() + r));
      }
    }
  }
}

}  // namespace swept
