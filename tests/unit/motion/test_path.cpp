// Paths: linear discretization, task-space splines (equidistant flange steps, exact endpoints,
// continuity, honest infeasibility), composites through via points, and input checks.
#include <algorithm>
#include <cmath>
#include <random>
#include <stdexcept>
#include <variant>
#include <vector>

#include <Eigen/SVD>
#include <gtest/gtest.h>

#include "swept/error.hpp"
#include "swept/motion.hpp"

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

// A pose in front of the robot with the wrist bent (far from singularities), and one nearby.
const Eigen::VectorXd kHome = Q(0.0, -1.2, 1.6, 0.0, 0.9, 0.0);
const Eigen::VectorXd kNear = Q(0.4, -1.0, 1.3, 0.2, 0.8, 0.3);

}  // namespace

TEST(LinearPath, Has200StepsAndExactEndpoints) {
  const auto path = swept::Path::make(kr6(), swept::LinearMotion{kHome, kNear});
  EXPECT_EQ(path.steps(), 200);
  EXPECT_EQ(path.knots().col(0), kHome);
  EXPECT_EQ(path.knots().col(200), kNear);
  EXPECT_TRUE(path.at(0.25).isApprox(kHome + 0.25 * (kNear - kHome), 1e-15));
  const auto d = path.discretize(200);
  ASSERT_EQ(d.size(), 201u);
  EXPECT_TRUE(d[100].isApprox(path.knots().col(100), 1e-15));
}

TEST(SplinePath, FlangeStepsAreEquidistantAndEndpointsExact) {
  const swept::PathOptions options;
  const auto path = swept::Path::make(kr6(), swept::SplineMotion{kHome, kNear}, options);
  EXPECT_EQ(path.knots().col(0), kHome);
  EXPECT_EQ(path.knots().col(path.steps()), kNear);
  swept::FkWorkspace ws(kr6());
  const int flange = kr6().flangeLink();
  std::vector<swept::Pose> poses;
  for (int k = 0; k <= path.steps(); ++k) {
    swept::forwardKinematics(kr6(), ws, path.knots().col(k));
    poses.push_back(ws.X_WL[flange]);
  }
  // Steps in the combined metric sqrt(|dp|^2 + (r dtheta)^2), and the flange stays on the line.
  std::vector<double> steps;
  const Eigen::Vector3d p0 = poses.front().translation(), p1 = poses.back().translation();
  for (size_t k = 1; k < poses.size(); ++k) {
    const double dp = (poses[k].translation() - poses[k - 1].translation()).norm();
    const double dr = Eigen::AngleAxisd(poses[k].linear() * poses[k - 1].linear().transpose()).angle();
    steps.push_back(std::hypot(dp, options.spline_rotation_radius * dr));
    const Eigen::Vector3d p = poses[k].translation();
    EXPECT_LT(((p - p0).cross(p1 - p0)).norm() / (p1 - p0).norm(), 1e-6) << "flange leaves the line at step " << k;
  }
  const double mean = std::accumulate(steps.begin(), steps.end(), 0.0) / steps.size();
  EXPECT_LE(mean, options.spline_step * 1.0001);
  for (double s : steps) EXPECT_NEAR(s, mean, 0.01 * mean);
  // Joint continuity: neighbouring steps differ by far less than a branch switch.
  for (int k = 1; k <= path.steps(); ++k) {
    EXPECT_LT((path.knots().col(k) - path.knots().col(k - 1)).cwiseAbs().maxCoeff(), options.spline_max_joint_step);
  }
}

TEST(SplinePath, RandomDrawsAreFeasibleOrSayWhyAndWhere) {
  std::mt19937_64 rng(11);
  int feasible = 0;
  for (int trial = 0; trial < 40; ++trial) {
    Eigen::VectorXd q0(6), q1(6);
    for (int i = 0; i < 6; ++i) {
      q0[i] = std::uniform_real_distribution<double>(kr6().lowerLimits()[i], kr6().upperLimits()[i])(rng);
      q1[i] = std::uniform_real_distribution<double>(kr6().lowerLimits()[i], kr6().upperLimits()[i])(rng);
    }
    std::string why;
    double s = -1;
    const auto path = swept::Path::tryMake(kr6(), swept::SplineMotion{q0, q1}, {}, &why, &s);
    if (path) {
      ++feasible;
      EXPECT_EQ(path->knots().col(path->steps()), q1);
    } else {
      EXPECT_FALSE(why.empty());
      EXPECT_GE(s, 0.0);
      EXPECT_LE(s, 1.0);
    }
  }
  SUCCEED() << feasible << " of 40 random splines feasible";
}

// The singularity check (smallest singular value of the flange Jacobian at every knot, a Cholesky
// test with eigenvalues only on failure) against an SVD of every knot's Jacobian: at a raised
// threshold, a feasible path has no knot below it, and a refusal names the first knot that is
// (the same draw without the check is the same path, knot for knot).
TEST(SplinePath, SingularityCheckAgreesWithAnSvdAtEveryKnot) {
  swept::PathOptions strict;
  strict.spline_min_singular_value = 0.25;
  swept::PathOptions unchecked;
  unchecked.spline_min_singular_value = 0;
  const int flange = kr6().flangeLink();
  swept::FkWorkspace ws(kr6());
  const auto sigmaMin = [&](const Eigen::VectorXd& q) {
    swept::forwardKinematics(kr6(), ws, q);
    swept::linkJacobian(kr6(), ws, flange);
    return Eigen::JacobiSVD<Eigen::MatrixXd>(Eigen::MatrixXd(ws.jacobian)).singularValues().minCoeff();
  };
  std::mt19937_64 rng(5);
  int feasible = 0, singular = 0;
  for (int trial = 0; trial < 60; ++trial) {
    Eigen::VectorXd q0(6), q1(6);
    for (int i = 0; i < 6; ++i) {
      const double lo = kr6().lowerLimits()[i], hi = kr6().upperLimits()[i];
      q0[i] = std::uniform_real_distribution<double>(lo, hi)(rng);
      q1[i] = std::clamp(q0[i] + std::uniform_real_distribution<double>(-0.4, 0.4)(rng), lo, hi);
    }
    const swept::SplineMotion motion{q0, q1};
    const auto reference = swept::Path::tryMake(kr6(), motion, unchecked);
    if (!reference) continue;  // infeasible for another reason than the check
    std::string why;
    double s = -1;
    const auto path = swept::Path::tryMake(kr6(), motion, strict, &why, &s);
    if (path) {
      ++feasible;
      ASSERT_EQ(path->knots(), reference->knots());
      // q0 is the caller's, not checked; every later knot is.
      for (int k = 1; k <= path->steps(); ++k) EXPECT_GE(sigmaMin(path->knots().col(k)), 0.25) << "knot " << k;
      continue;
    }
    ASSERT_NE(why.find("singularity"), std::string::npos) << why;
    ++singular;
    const int first = static_cast<int>(std::lround(s * reference->steps()));
    EXPECT_LT(sigmaMin(reference->knots().col(first)), 0.25) << why;
    EXPECT_NEAR(std::stod(why.substr(why.rfind(' ') + 1)), sigmaMin(reference->knots().col(first)), 1e-6) << why;
    for (int k = 1; k < first; ++k) EXPECT_GE(sigmaMin(reference->knots().col(k)), 0.25) << "knot " << k;
  }
  EXPECT_GT(feasible, 0);
  EXPECT_GT(singular, 0);
}

TEST(SplinePath, UnreachableIntermediatePoseIsInfeasible) {
  // Arm stretched forward to stretched backward: the straight flange line passes through the
  // robot's own base column axis region where the wrist cannot follow with the same branch.
  const Eigen::VectorXd a = Q(0.0, -0.3, 0.2, 0.0, 0.5, 0.0), b = Q(2.9, -0.3, 0.2, 0.0, 0.5, 0.0);
  try {
    swept::Path::make(kr6(), swept::SplineMotion{a, b});
    FAIL() << "expected InfeasibleMotion";
  } catch (const swept::InfeasibleMotion& e) {
    EXPECT_GT(e.s(), 0.0);
    EXPECT_FALSE(e.reason().empty());
  }
}

TEST(CompositePath, ChainsSegmentsThroughViaPoints) {
  const Eigen::VectorXd via = Q(0.2, -1.1, 1.45, 0.1, 0.85, 0.15);
  const swept::CompositeMotion m{{swept::LinearMotion{kHome, via}, swept::SplineMotion{via, kNear}}};
  const auto path = swept::Path::make(kr6(), m);
  EXPECT_EQ(path.type(), swept::MotionType::Composite);
  EXPECT_EQ(path.knots().col(0), kHome);
  EXPECT_EQ(path.knots().col(200), via);
  EXPECT_EQ(path.knots().col(path.steps()), kNear);
  EXPECT_DOUBLE_EQ(path.knotS().back(), 1.0);
  EXPECT_TRUE(path.at(path.knotS()[200]).isApprox(via, 1e-12));

  const swept::CompositeMotion broken{{swept::LinearMotion{kHome, via}, swept::LinearMotion{kHome, kNear}}};
  EXPECT_THROW(swept::Path::make(kr6(), broken), std::invalid_argument);
  EXPECT_THROW(swept::Path::make(kr6(), swept::CompositeMotion{}), std::invalid_argument);
}

TEST(MotionInput, BadConfigurationsAreRefusedWithTheirName) {
  auto message = [](const swept::Motion& m) {
    try {
      swept::Path::make(kr6(), m);
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_NE(message(swept::LinearMotion{kHome, Eigen::VectorXd::Zero(7)}).find("q1: expected 6 joint values"), std::string::npos);
  Eigen::VectorXd nan = kHome;
  nan[4] = NAN;
  EXPECT_NE(message(swept::SplineMotion{nan, kNear}).find("q0[4] (joint_a5): expected a finite value"), std::string::npos);
  Eigen::VectorXd outside = kNear;
  outside[1] = 1.0;
  EXPECT_NE(message(swept::CompositeMotion{{swept::LinearMotion{kHome, outside}}}).find("segment 0 q1[1] (joint_a2)"),
            std::string::npos);
}

// The motion types' table (MotionTraits): every type's name parses back to it, the variant's
// alternative reports its own type, and only segment types make segments. A new alternative of
// Motion is covered by these loops without editing them.
TEST(MotionTypes, NamesTypesAndSegmentsAgree) {
  const std::vector<swept::MotionType> all = swept::motionTypes();
  ASSERT_EQ(all.size(), std::variant_size_v<swept::Motion>);
  for (const swept::MotionType t : all) {
    EXPECT_EQ(swept::parseMotionType(swept::toString(t)), t) << swept::toString(t);
    EXPECT_TRUE(swept::isMotionType(t));
  }
  EXPECT_EQ(swept::motionTypeList(), "linear, spline or composite");
  EXPECT_EQ(swept::motionTypeList(true), "linear or spline");
  EXPECT_STREQ(swept::toString(static_cast<swept::MotionType>(7)), "?");
  EXPECT_FALSE(swept::isMotionType(static_cast<swept::MotionType>(7)));
  try {
    swept::parseMotionType("helix");
    ADD_FAILURE() << "parsed 'helix'";
  } catch (const std::invalid_argument& e) {
    EXPECT_STREQ(e.what(), "motion type 'helix': expected linear, spline or composite");
  }

  ASSERT_EQ(swept::motionTypes(true).size(), std::variant_size_v<swept::Segment>);
  for (const swept::MotionType t : swept::motionTypes(true)) {
    EXPECT_TRUE(swept::isSegmentType(t));
    const swept::Segment s = swept::makeSegment(t, kHome, kNear);
    EXPECT_EQ(swept::typeOf(s), t);
    const swept::Motion m = swept::toMotion(s);
    EXPECT_EQ(swept::typeOf(m), t);
    EXPECT_EQ(swept::segmentCount(m), 1u);
    EXPECT_EQ(swept::startOf(m), kHome);
    EXPECT_EQ(swept::goalOf(m), kNear);
  }
  EXPECT_FALSE(swept::isSegmentType(swept::MotionType::Composite));
  EXPECT_THROW(swept::makeSegment(swept::MotionType::Composite, kHome, kNear), std::invalid_argument);

  const swept::Motion composite =
      swept::CompositeMotion{{swept::LinearMotion{kHome, kNear}, swept::SplineMotion{kNear, kHome}}};
  EXPECT_EQ(swept::typeOf(composite), swept::MotionType::Composite);
  EXPECT_EQ(swept::segmentCount(composite), 2u);
  EXPECT_EQ(swept::segmentsOf(composite).size(), 2u);
  std::vector<swept::MotionType> seen;
  swept::forEachSegment(composite, [&](const auto& s) { seen.push_back(swept::MotionTraits<std::decay_t<decltype(s)>>::type); });
  EXPECT_EQ(seen, (std::vector<swept::MotionType>{swept::MotionType::Linear, swept::MotionType::Spline}));
  EXPECT_EQ(swept::segmentCount(swept::CompositeMotion{}), 0u);
  EXPECT_THROW(swept::startOf(swept::CompositeMotion{}), std::invalid_argument);
}
