// Per-motion input features (swept/motion_features.hpp): key points that span each moving link,
// positions that follow the robot as rigid motions do, the metadata round trip and its errors.
#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "swept/geometry.hpp"
#include "swept/motion_features.hpp"

namespace {

const swept::RobotModel& kr6() {
  static const auto m = swept::RobotModel::fromUrdfFile(SWEPT_ASSETS_DIR "/robots/kr6r900/kr6r900.urdf");
  return m;
}

Eigen::VectorXd Q(double a1, double a2, double a3, double a4, double a5, double a6) {
  Eigen::VectorXd q(6);
  q << a1, a2, a3, a4, a5, a6;
  return q;
}

template <typename F>
std::string errorOf(F&& f) {
  try {
    f();
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST(MotionFeatures, TwoKeyPointsSpanEveryMovingLink) {
  const auto f = swept::MotionFeatures::forRobot(kr6());
  ASSERT_EQ(f.points.size() % 2, 0u);
  EXPECT_EQ(f.count(), 3 * 3 * static_cast<int>(f.points.size()));
  int moving_links_with_hull = 0;
  for (const auto& l : kr6().links()) moving_links_with_hull += l.convex && l.parent_joint >= 0 ? 1 : 0;
  EXPECT_EQ(static_cast<int>(f.points.size()), 2 * moving_links_with_hull);
  for (size_t i = 0; i < f.points.size(); i += 2) {
    ASSERT_EQ(f.points[i].link, f.points[i + 1].link);
    const auto& hull = *kr6().links()[kr6().linkIndex(f.points[i].link)].convex;
    EXPECT_NE(f.points[i].link, kr6().links()[kr6().rootLink()].name) << "the base never moves";
    // The pair's segment spans the hull along its own direction: the hull's extent projected on it
    // is the segment's length, and both ends lie within the hull's projection (1e-9 m).
    const Eigen::Vector3d a = f.points[i].p_L, b = f.points[i + 1].p_L;
    const double length = (b - a).norm();
    ASSERT_GT(length, 0.01) << f.points[i].link;
    const Eigen::Vector3d u = (b - a) / length;
    double lo = INFINITY, hi = -INFINITY;
    for (const auto& v : hull.vertices) {
      lo = std::min(lo, (v - a).dot(u));
      hi = std::max(hi, (v - a).dot(u));
    }
    EXPECT_NEAR(lo, 0.0, 1e-9) << f.points[i].link;
    EXPECT_NEAR(hi, length, 1e-9) << f.points[i].link;
  }
}

TEST(MotionFeatures, KeyPointsTurnWithTheFirstJoint) {
  // Only the vertical first axis turns, by 1.2 rad: every key point at s turns by 1.2 s about A1's
  // axis (the KR6's A1 is vertical through the base origin, its frame unrotated, its axis -z as
  // KUKA's): a rigid rotation, checked without forward kinematics.
  const auto f = swept::MotionFeatures::forRobot(kr6(), {0.0, 0.25, 1.0});
  const Eigen::VectorXd q0 = Q(-0.6, -1.2, 1.6, 0.3, 0.9, -0.4), q1 = Q(0.6, -1.2, 1.6, 0.3, 0.9, -0.4);
  const auto path = swept::Path::make(kr6(), swept::LinearMotion{q0, q1});
  std::vector<float> out(f.count(), NAN);
  f.compute(kr6(), path, out.data());
  const int n = static_cast<int>(f.points.size());
  for (int si = 1; si < 3; ++si) {
    const Eigen::Vector3d axis = kr6().activeJoint(0).axis;
    ASSERT_LT((axis.cwiseAbs() - Eigen::Vector3d::UnitZ()).norm(), 1e-12);
    const Eigen::Matrix3d R = Eigen::AngleAxisd(1.2 * f.s[si], axis).toRotationMatrix();
    for (int j = 0; j < n; ++j) {
      const Eigen::Vector3d p0(out[3 * j], out[3 * j + 1], out[3 * j + 2]);
      const Eigen::Vector3d ps(out[3 * (si * n + j)], out[3 * (si * n + j) + 1], out[3 * (si * n + j) + 2]);
      EXPECT_LT((ps - R * p0).norm(), 1e-6) << "s " << f.s[si] << ", key point " << j;
    }
  }
}

TEST(MotionFeatures, SplineAndLineAgreeAtTheirCommonEnds) {
  const auto f = swept::MotionFeatures::forRobot(kr6(), {0.0, 1.0});
  const Eigen::VectorXd q0 = Q(0.0, -1.2, 1.6, 0.0, 0.9, 0.0), q1 = Q(0.4, -1.0, 1.3, 0.2, 0.8, 0.3);
  std::vector<float> line(f.count()), spline(f.count());
  f.compute(kr6(), swept::Path::make(kr6(), swept::LinearMotion{q0, q1}), line.data());
  f.compute(kr6(), swept::Path::make(kr6(), swept::SplineMotion{q0, q1}), spline.data());
  for (int i = 0; i < f.count(); ++i) EXPECT_NEAR(line[i], spline[i], 1e-6) << i;
}

TEST(MotionFeatures, MetadataRoundTripsAndBadTextIsNamed) {
  const auto f = swept::MotionFeatures::forRobot(kr6());
  EXPECT_EQ(swept::MotionFeatures::fromJson(f.json()), f);
  EXPECT_NE(errorOf([] { swept::MotionFeatures::fromJson("{"); }).find("not JSON"), std::string::npos);
  EXPECT_NE(errorOf([] { swept::MotionFeatures::fromJson(R"({"kind": "frames"})"); }).find("link_key_points"),
            std::string::npos);
  EXPECT_NE(errorOf([] {
              swept::MotionFeatures::fromJson(R"({"kind": "link_key_points", "s": [0, 1], "points": [{"link": "a"}]})");
            }).find("points[0]: expected \"p_L\""),
            std::string::npos);
  EXPECT_NE(errorOf([] {
              swept::MotionFeatures::fromJson(
                  R"({"kind": "link_key_points", "s": [0.5, 0.5], "points": [{"link": "a", "p_L": [0, 0, 0]}]})");
            }).find("increasing"),
            std::string::npos);
  EXPECT_NE(errorOf([] { swept::MotionFeatures::forRobot(kr6(), {0.0, 1.5}); }).find("in [0, 1]"), std::string::npos);
  auto other = f;
  other.points[0].link = "gripper_finger";
  EXPECT_NE(errorOf([&] { other.checkRobot(kr6()); }).find("'gripper_finger'"), std::string::npos);
}
