// SweptBound against the ground truth SweptSdf: LB(x) never exceeds the distance to the swept
// volume. What SweptSdf promises (swept_sdf.hpp): outside, its value d satisfies f <= d <= f + tol,
// f the exact distance, up to the float rounding of its pose table (below 1 um). So a correct
// lower bound satisfies LB <= f <= d + 1 um wherever LB > 0 (LB <= 0 claims nothing); the test
// asserts exactly that, with no allowance for SweptSdf's 0.5 mm tolerance, which only ever makes d
// larger. Motions (fixed seeds): random KR6 linear motions including full-range swings, a motion that
// does not move, short splines and a composite on the arm with gripper, linear motions of the
// mesh-only arm. Points: uniform in the sweep's bounds grown by 0.3 m (far) and, like the dataset,
// near the posed geometry (surface samples moved by |N(0, 2 cm)| in a random direction).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>

#include <gtest/gtest.h>

#include "swept/kinematics.hpp"
#include "swept/swept_bound.hpp"
#include "swept/swept_sdf.hpp"

const swept::RobotModel& meshArm();  // test_sphere_model.cpp

namespace {

using Eigen::Vector3d;

const swept::RobotModel& kr6() {
  static const auto m = swept::RobotModel::fromUrdfFile(SWEPT_ASSETS_DIR "/robots/kr6r900/kr6r900.urdf");
  return m;
}
const swept::RobotModel& kr6Gripper() {
  static const auto m = swept::RobotModel::fromUrdfFile(SWEPT_ASSETS_DIR "/robots/kr6r900/kr6r900_gripper.urdf");
  return m;
}

Eigen::VectorXd randomQ(const swept::RobotModel& m, std::mt19937_64& rng) {
  Eigen::VectorXd q(m.dof());
  for (int i = 0; i < m.dof(); ++i)
    q[i] = std::uniform_real_distribution<double>(m.samplingLower()[i], m.samplingUpper()[i])(rng);
  return q;
}

Eigen::VectorXd nearQ(const swept::RobotModel& m, const Eigen::VectorXd& q, double span, std::mt19937_64& rng) {
  Eigen::VectorXd out = q;
  for (int i = 0; i < m.dof(); ++i)
    out[i] = std::clamp(q[i] + std::uniform_real_distribution<double>(-span, span)(rng), m.lowerLimits()[i] + 1e-3,
                        m.upperLimits()[i] - 1e-3);
  return out;
}

struct Tally {
  long points = 0, positive = 0, near = 0;
  double worst_violation = -1e300;  // max of LB - d over points with LB > 0
  std::vector<double> gap;          // d - LB for 0 < d <= 5 cm
};

void checkMotion(const swept::RobotModel& model, const swept::Path& path, const swept::SweptBound& bound,
                 std::mt19937_64& rng, Tally& tally, int points_each) {
  const swept::SweptSdf sdf(model);
  const auto sweep = sdf.prepare(path);
  const swept::SweptBoundMotion m = bound.prepare(path);
  std::vector<Vector3d> points;
  const Eigen::AlignedBox3d box = sweep.bounds();
  std::uniform_real_distribution<double> u(0, 1);
  for (int i = 0; i < points_each; ++i) {
    const Vector3d lo = box.min().array() - 0.3, hi = box.max().array() + 0.3;
    points.push_back(lo + (hi - lo).cwiseProduct(Vector3d(u(rng), u(rng), u(rng))));
  }
  swept::FkWorkspace ws(model);
  std::normal_distribution<double> n(0, 1);
  for (int i = 0; i < points_each; ++i) {
    swept::forwardKinematics(model, ws, path.at(u(rng)));
    std::vector<std::pair<int, const swept::CollisionElement*>> elements;
    for (int l = 0; l < static_cast<int>(model.links().size()); ++l)
      for (const auto& ce : model.collision(l, swept::CollisionVariant::Detailed)) elements.emplace_back(l, &ce);
    const auto& [link, ce] = elements[std::uniform_int_distribution<size_t>(0, elements.size() - 1)(rng)];
    const auto samples = swept::surfaceSamples(ce->shape, 0.01);
    const Vector3d p_G = samples[std::uniform_int_distribution<size_t>(0, samples.size() - 1)(rng)];
    const Vector3d dir = Vector3d(n(rng), n(rng), n(rng)).normalized();
    points.push_back(ws.X_WL[link] * ce->X_LG * p_G + std::abs(0.02 * n(rng)) * dir);
  }
  for (const Vector3d& p : points) {
    const float pf[3] = {static_cast<float>(p.x()), static_cast<float>(p.y()), static_cast<float>(p.z())};
    const float lb = swept::SweptBound::lowerBound(m, pf, HUGE_VALF);
    const double d = sweep.distance(p);
    ++tally.points;
    if (lb > 0) {
      ++tally.positive;
      tally.worst_violation = std::max(tally.worst_violation, lb - d);
      EXPECT_LE(lb, d + 1e-6) << model.name() << ": LB " << lb << " m above the truth " << d << " m at (" << p.transpose()
                              << ")";
    }
    if (d > 0 && d <= 0.05) {
      ++tally.near;
      tally.gap.push_back(d - lb);
    }
    // The culling test agrees with the bound at caps on both sides of it.
    for (const float cap : {0.005f, 0.05f, 0.2f}) {
      EXPECT_EQ(swept::SweptBound::beyond(m, pf, cap), swept::SweptBound::lowerBound(m, pf, cap) >= cap);
      EXPECT_EQ(swept::SweptBound::lowerBound(m, pf, cap), std::min(lb, cap));
    }
  }
}

void report(const char* what, Tally& t) {
  std::sort(t.gap.begin(), t.gap.end());
  const auto at = [&](double q) { return t.gap.empty() ? 0.0 : t.gap[static_cast<size_t>(q * (t.gap.size() - 1))]; };
  double mean = 0;
  for (double g : t.gap) mean += g;
  mean /= std::max<size_t>(1, t.gap.size());
  std::printf("%s: %ld points, %ld with LB > 0, worst LB - d %.3g m; tightness d - LB over %ld points with "
              "0 < d <= 50 mm: mean %.1f mm, median %.1f, p90 %.1f, max %.1f\n",
              what, t.points, t.positive, t.worst_violation, t.near, mean * 1e3, at(0.5) * 1e3, at(0.9) * 1e3,
              at(1.0) * 1e3);
  EXPECT_GT(t.positive, t.points / 4) << "the bound should say something for most points";
}

}  // namespace

TEST(SweptBound, NeverAboveTruthKr6Linear) {
  const swept::SweptBound bound(kr6(), swept::SphereModel::build(kr6()));
  std::mt19937_64 rng(2024);
  Tally t;
  for (int k = 0; k < 6; ++k) {
    const swept::LinearMotion lm{randomQ(kr6(), rng), randomQ(kr6(), rng)};
    checkMotion(kr6(), swept::Path::make(kr6(), lm), bound, rng, t, 60);
  }
  const Eigen::VectorXd q = randomQ(kr6(), rng);
  checkMotion(kr6(), swept::Path::make(kr6(), swept::LinearMotion{q, q}), bound, rng, t, 40);  // does not move
  // Full-range swings: the largest lever arms and sub-step counts.
  checkMotion(kr6(), swept::Path::make(kr6(), swept::LinearMotion{kr6().lowerLimits() * 0.95, kr6().upperLimits() * 0.95}),
              bound, rng, t, 60);
  report("KR6 linear", t);
}

TEST(SweptBound, NeverAboveTruthGripperSplineAndComposite) {
  const auto& model = kr6Gripper();
  const swept::SweptBound bound(model, swept::SphereModel::build(model));
  std::mt19937_64 rng(77);
  Tally t;
  int splines = 0;
  for (int draw = 0; draw < 200 && splines < 3; ++draw) {
    const Eigen::VectorXd q0 = randomQ(model, rng), q1 = nearQ(model, q0, 0.4, rng);
    if (auto path = swept::Path::tryMake(model, swept::SplineMotion{q0, q1})) {
      checkMotion(model, *path, bound, rng, t, 50);
      ++splines;
      const Eigen::VectorXd q2 = randomQ(model, rng);
      const swept::CompositeMotion comp{{swept::SplineMotion{q0, q1}, swept::LinearMotion{q1, q2}}};
      checkMotion(model, swept::Path::make(model, comp), bound, rng, t, 50);
    }
  }
  EXPECT_EQ(splines, 3);
  report("KR6 gripper spline + composite", t);
}

TEST(SweptBound, NeverAboveTruthMeshArm) {
  const auto& model = meshArm();
  swept::SweptBoundOptions o;
  o.max_step = 0.05;
  o.chunk = 3;
  const swept::SweptBound bound(model, swept::SphereModel::build(model), o);
  std::mt19937_64 rng(5);
  Tally t;
  for (int k = 0; k < 4; ++k) {
    const swept::LinearMotion lm{randomQ(model, rng), randomQ(model, rng)};
    checkMotion(model, swept::Path::make(model, lm), bound, rng, t, 60);
  }
  report("mesh arm linear", t);
}

TEST(SweptBound, RejectsMismatch) {
  EXPECT_THROW(swept::SweptBound(kr6Gripper(), swept::SphereModel::build(kr6())), std::invalid_argument);
  swept::SweptBoundOptions o;
  o.max_step = -1;
  EXPECT_THROW(swept::SweptBound(kr6(), swept::SphereModel::build(kr6()), o), std::invalid_argument);
  o.max_step = 0.03;
  o.chunk = 0;
  EXPECT_THROW(swept::SweptBound(kr6(), swept::SphereModel::build(kr6()), o), std::invalid_argument);
  const swept::SweptBound bound(kr6(), swept::SphereModel::build(kr6()));
  const swept::Path other = swept::Path::make(meshArm(), swept::LinearMotion{Eigen::VectorXd::Zero(2), Eigen::VectorXd::Ones(2)});
  EXPECT_THROW(bound.prepare(other), std::invalid_argument);
}
