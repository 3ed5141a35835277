// Forward kinematics against an independent, hand-derived model of the KR6, the Jacobian against
// finite differences, and IK round trips.
#include <cmath>
#include <numbers>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "swept/kinematics.hpp"

namespace {

const swept::RobotModel& kr6() {
  static const auto m = swept::RobotModel::fromUrdfFile(SWEPT_ASSETS_DIR "/robots/kr6r900/kr6r900.urdf");
  return m;
}

Eigen::Matrix3d Rx(double a) { return Eigen::AngleAxisd(a, Eigen::Vector3d::UnitX()).toRotationMatrix(); }
Eigen::Matrix3d Ry(double a) { return Eigen::AngleAxisd(a, Eigen::Vector3d::UnitY()).toRotationMatrix(); }
Eigen::Matrix3d Rz(double a) { return Eigen::AngleAxisd(a, Eigen::Vector3d::UnitZ()).toRotationMatrix(); }

// The wrist centre (A5 axis crossing) from the published dimensions by planar trigonometry: in the
// arm's vertical plane the upper arm leaves A2 at angle -q2 from the horizontal, the forearm at
// -(q2 + q3), with the 35 mm A3-A4 offset perpendicular to it.
Eigen::Vector3d wristCentre(const Eigen::VectorXd& q) {
  const double phi = q[1] + q[2];
  const double r = 0.025 + 0.455 * std::cos(q[1]) + 0.420 * std::cos(phi) + 0.035 * std::sin(phi);
  const double z = 0.400 - 0.455 * std::sin(q[1]) - 0.420 * std::sin(phi) + 0.035 * std::cos(phi);
  return {r * std::cos(-q[0]), r * std::sin(-q[0]), z};
}

// The flange orientation from elementary rotations in the axis directions the KR6 uses.
Eigen::Matrix3d flangeRotation(const Eigen::VectorXd& q) {
  return Rz(-q[0]) * Ry(q[1] + q[2]) * Rx(-q[3]) * Ry(q[4]) * Rx(-q[5]) * Ry(std::numbers::pi / 2);
}

Eigen::VectorXd randomQ(std::mt19937_64& rng) {
  Eigen::VectorXd q(6);
  for (int i = 0; i < 6; ++i) {
    q[i] = std::uniform_real_distribution<double>(kr6().samplingLower()[i], kr6().samplingUpper()[i])(rng);
  }
  return q;
}

}  // namespace

TEST(Kinematics, ZeroPoseIsTheStretchedArm) {
  swept::FkWorkspace ws(kr6());
  swept::forwardKinematics(kr6(), ws, Eigen::VectorXd::Zero(6));
  // 25 + 455 + 420 + 80 mm forward, 400 + 35 mm up.
  EXPECT_TRUE(ws.X_WL[kr6().flangeLink()].translation().isApprox(Eigen::Vector3d(0.980, 0, 0.435), 1e-12));
}

TEST(Kinematics, MatchesHandDerivedModelTo1e9) {
  // Random configurations over the whole joint range, plus the limits' corners.
  std::mt19937_64 rng(42);
  swept::FkWorkspace ws(kr6());
  const int wrist = kr6().linkIndex("link_5"), flange = kr6().flangeLink();
  for (int trial = 0; trial < 200; ++trial) {
    Eigen::VectorXd q = trial < 2 ? (trial == 0 ? kr6().lowerLimits() : kr6().upperLimits()) : randomQ(rng);
    swept::forwardKinematics(kr6(), ws, q);
    EXPECT_LT((ws.X_WL[wrist].translation() - wristCentre(q)).norm(), 1e-9) << q.transpose();
    const Eigen::Matrix3d R = flangeRotation(q);
    EXPECT_LT((ws.X_WL[flange].linear() - R).norm(), 1e-9) << q.transpose();
    const Eigen::Vector3d p = wristCentre(q) + 0.080 * R.col(2);
    EXPECT_LT((ws.X_WL[flange].translation() - p).norm(), 1e-9) << q.transpose();
  }
}

TEST(Kinematics, JacobianMatchesFiniteDifferences) {
  std::mt19937_64 rng(7);
  swept::FkWorkspace ws(kr6()), ws2(kr6());
  const int flange = kr6().flangeLink();
  for (int trial = 0; trial < 20; ++trial) {
    const Eigen::VectorXd q = randomQ(rng);
    swept::forwardKinematics(kr6(), ws, q);
    swept::linkJacobian(kr6(), ws, flange);
    const double h = 1e-6;
    for (int i = 0; i < 6; ++i) {
      Eigen::VectorXd qp = q, qm = q;
      qp[i] += h;
      qm[i] -= h;
      swept::forwardKinematics(kr6(), ws2, qp);
      const swept::Pose Xp = ws2.X_WL[flange];
      swept::forwardKinematics(kr6(), ws2, qm);
      const swept::Pose Xm = ws2.X_WL[flange];
      const Eigen::Vector3d v = (Xp.translation() - Xm.translation()) / (2 * h);
      const Eigen::AngleAxisd w(Xp.linear() * Xm.linear().transpose());
      EXPECT_LT((ws.jacobian.col(i).head<3>() - v).norm(), 1e-6);
      EXPECT_LT((ws.jacobian.col(i).tail<3>() - w.axis() * w.angle() / (2 * h)).norm(), 1e-6);
    }
  }
}

TEST(Kinematics, IkRoundTripReachesThePoseTo1e6) {
  // Targets are FK of random configurations; seeds are nearby configurations, as a spline step
  // seeds from its predecessor.
  std::mt19937_64 rng(3);
  swept::FkWorkspace ws(kr6());
  const int flange = kr6().flangeLink();
  int converged = 0;
  for (int trial = 0; trial < 100; ++trial) {
    const Eigen::VectorXd q = randomQ(rng);
    swept::forwardKinematics(kr6(), ws, q);
    const swept::Pose target = ws.X_WL[flange];
    Eigen::VectorXd seed = q;
    for (int i = 0; i < 6; ++i) seed[i] += std::uniform_real_distribution<double>(-0.05, 0.05)(rng);
    seed = seed.cwiseMax(kr6().lowerLimits()).cwiseMin(kr6().upperLimits());
    const auto ik = swept::inverseKinematics(kr6(), ws, flange, target, seed);
    if (!ik.converged) continue;  // a seed near a singularity may fail; it must say so
    ++converged;
    // The workspace holds ik.q's kinematics on return (splineKnots relies on it), bit for bit.
    const std::vector<swept::Pose> held = ws.X_WL;
    swept::forwardKinematics(kr6(), ws, ik.q);
    for (size_t l = 0; l < held.size(); ++l) ASSERT_TRUE(held[l].matrix() == ws.X_WL[l].matrix()) << "link " << l;
    EXPECT_LT((ws.X_WL[flange].translation() - target.translation()).norm(), 1e-6);
    EXPECT_LT(Eigen::AngleAxisd(ws.X_WL[flange].linear() * target.linear().transpose()).angle(), 1e-6);
    EXPECT_TRUE((ik.q.array() >= kr6().lowerLimits().array()).all());
    EXPECT_TRUE((ik.q.array() <= kr6().upperLimits().array()).all());
  }
  EXPECT_GE(converged, 95);
}

TEST(Kinematics, IkReportsAnUnreachablePose) {
  swept::FkWorkspace ws(kr6());
  swept::Pose far = swept::Pose::Identity();
  far.translation() << 2.0, 0, 0.4;  // beyond the 0.98 m reach
  const auto ik = swept::inverseKinematics(kr6(), ws, kr6().flangeLink(), far, Eigen::VectorXd::Zero(6));
  EXPECT_FALSE(ik.converged);
  EXPECT_FALSE(ik.failure.empty());
  EXPECT_GT(ik.position_error, 0.9);
}
