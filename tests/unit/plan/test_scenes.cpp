// The experiments' scene generators: determinism in the seed, the paper's box-world parameters,
// surface points that really lie on the boxes at the stated density, a camera cloud that holds
// only visible surface points, and grasp motions with the paper's four-spline structure.
#include <algorithm>
#include <cmath>

#include <gtest/gtest.h>

#include "swept/bin_picking.hpp"
#include "swept/box_world.hpp"
#include "swept/exact_checker.hpp"
#include "swept/kinematics.hpp"

using namespace swept;

namespace {

const RobotModel& kr6() {
  static const auto m = RobotModel::fromUrdfFile(SWEPT_ASSETS_DIR "/robots/kr6r900/kr6r900.urdf");
  return m;
}
const RobotModel& kr6Gripper() {
  static const auto m = RobotModel::fromUrdfFile(SWEPT_ASSETS_DIR "/robots/kr6r900/kr6r900_gripper.urdf");
  return m;
}

// Signed distance from p to a solid box, by hand (exact outside, the face distance inside).
double boxDistance(const BoxObstacle& b, const Eigen::Vector3d& p_W) {
  const Eigen::Vector3d p = b.X_WB.inverse() * p_W;
  const Eigen::Vector3d q = p.cwiseAbs() - b.size / 2;
  return q.cwiseMax(0.0).norm() + std::min(q.maxCoeff(), 0.0);
}

// For a convex mesh: the largest signed distance to its face planes (0 on the surface, < 0 inside).
double convexPlaneDistance(const TriangleMesh& m, const Pose& X_WM, const Eigen::Vector3d& p_W) {
  const Eigen::Vector3d p = X_WM.inverse() * p_W;
  double worst = -1e9;
  for (const auto& t : m.triangles) {
    const Eigen::Vector3d n = (m.vertices[t[1]] - m.vertices[t[0]]).cross(m.vertices[t[2]] - m.vertices[t[0]]);
    if (n.norm() < 1e-15) continue;
    worst = std::max(worst, n.normalized().dot(p - m.vertices[t[0]]));
  }
  return worst;
}

double sceneDistance(const Scene& s, const Eigen::Vector3d& p) {
  double d = 1e9;
  for (const auto& b : s.boxes) d = std::min(d, boxDistance(b, p));
  for (const auto& m : s.meshes) d = std::min(d, convexPlaneDistance(*m.mesh, m.X_WM, p));
  return d;
}

}  // namespace

TEST(BoxWorld, FollowsThePapersParametersAndIsDeterministic) {
  const BoxWorld a = makeBoxWorld(kr6(), 5), b = makeBoxWorld(kr6(), 5), c = makeBoxWorld(kr6(), 6);
  EXPECT_EQ(a.scene.points, b.scene.points);
  EXPECT_EQ(a.start, b.start);
  EXPECT_NE(a.start, c.start);
  ASSERT_EQ(a.scene.boxes.size(), 50u);
  ASSERT_EQ(a.motions.size(), 100u);
  double area = 0;
  for (const auto& box : a.scene.boxes) {
    EXPECT_GE(box.size.minCoeff(), 0.01);
    EXPECT_LE(box.size.maxCoeff(), 0.10);
    const Eigen::Vector3d t = box.X_WB.translation();
    EXPECT_TRUE(t.x() >= -1 && t.x() <= 1 && t.y() >= -1 && t.y() <= 1 && t.z() >= 0 && t.z() <= 1.5);
    EXPECT_NEAR(box.X_WB.linear().determinant(), 1.0, 1e-12);
    area += 2 * (box.size.x() * box.size.y() + box.size.y() * box.size.z() + box.size.x() * box.size.z());
  }
  // 0.1 points per cm^2 with each face's count rounded up or down: off by less than one per face.
  EXPECT_LT(std::abs(a.scene.points.rows() - area * 1000), 6 * 50);
  for (Eigen::Index r = 0; r < a.scene.points.rows(); ++r) {
    const Eigen::Vector3d p = a.scene.points.row(r).cast<double>().transpose();
    double d = 1e9;
    for (const auto& box : a.scene.boxes) d = std::min(d, std::abs(boxDistance(box, p)));
    ASSERT_LT(d, 1e-6) << "point " << r << " is not on a box surface";
  }
  for (const auto& m : a.motions) {
    EXPECT_EQ(startOf(m), a.start);
    EXPECT_NO_THROW(kr6().checkConfiguration(goalOf(m)));
  }
  EXPECT_THROW(makeBoxWorld(kr6(), 1, BoxWorldOptions{.boxes = -1}), std::invalid_argument);
}

TEST(BoxWorld, StartIsCollisionFreeUnlessAskedOtherwise) {
  // Seeds 1..8: with a uniform start several of these scenes start in collision (measured: about
  // half of all seeds do; seed 4 has a box on the base), so the condition is exercised.
  int redrawn = 0;
  for (uint64_t seed = 1; seed <= 8; ++seed) {
    const BoxWorld w = makeBoxWorld(kr6(), seed);
    ExactChecker checker(kr6(), w.scene);
    EXPECT_GT(checker.distance(w.start), 0.005) << seed;
    BoxWorldOptions uniform;
    uniform.collision_free_start = false;
    const BoxWorld u = makeBoxWorld(kr6(), seed, uniform);
    redrawn += u.start != w.start;
  }
  EXPECT_GT(redrawn, 0);
}

TEST(BinPicking, RayCastMatchesAHandComputedHit) {
  TriangleMesh cube = convexHull({{-0.5, -0.5, -0.5}, {0.5, -0.5, -0.5}, {-0.5, 0.5, -0.5}, {0.5, 0.5, -0.5},
                                  {-0.5, -0.5, 0.5}, {0.5, -0.5, 0.5}, {-0.5, 0.5, 0.5}, {0.5, 0.5, 0.5}},
                                 "unit cube");
  Pose X = Pose::Identity();
  X.translation() = Eigen::Vector3d(0, 0, -2);
  // From the origin straight down: the top face at z = -1.5.
  EXPECT_NEAR(rayCast(cube, X, Eigen::Vector3d(0.1, 0.2, 0), Eigen::Vector3d(0, 0, -1)), 1.5, 1e-12);
  EXPECT_LT(rayCast(cube, X, Eigen::Vector3d(0.1, 0.2, 0), Eigen::Vector3d(0, 0, 1)), 0);  // away from it
  EXPECT_LT(rayCast(cube, X, Eigen::Vector3d(2, 0, 0), Eigen::Vector3d(0, 0, -1)), 0);    // beside it
}

TEST(BinPicking, CloudIsVisibleSurfaceAndGraspsHaveTheFourSplineStructure) {
  BinPickingOptions o;
  const BinPicking a = makeBinPicking(kr6Gripper(), 3, o), b = makeBinPicking(kr6Gripper(), 3, o);
  EXPECT_EQ(a.scene.points, b.scene.points);
  EXPECT_GE(a.parts, 15);
  EXPECT_LE(a.parts, 40);
  EXPECT_EQ(a.scene.boxes.size(), 5u + a.parts);
  EXPECT_EQ(a.scene.meshes.size(), static_cast<size_t>(a.parts));
  ASSERT_GT(a.scene.points.rows(), 1000);
  const Eigen::Vector3d eye(o.bin_centre.x(), o.bin_centre.y(), o.camera_height);
  // Every point is on a surface, and the line of sight to it is free: every 50th point, 100 samples
  // along the ray up to 1 mm before it (kept short for CI).
  for (Eigen::Index r = 0; r < a.scene.points.rows(); r += 50) {
    const Eigen::Vector3d p = a.scene.points.row(r).cast<double>().transpose();
    ASSERT_LT(std::abs(sceneDistance(a.scene, p)), 1e-5) << "point " << r;
    const double len = (p - eye).norm();
    for (int k = 0; k < 100; ++k) {
      const Eigen::Vector3d x = eye + (p - eye) * ((len - 0.001) / len) * (k / 99.0);
      ASSERT_GT(sceneDistance(a.scene, x), 0) << "point " << r << " is hidden behind something";
    }
  }
  ASSERT_GE(a.grasps.size(), 20u);
  ASSERT_LE(a.grasps.size(), 35u);
  FkWorkspace ws(kr6Gripper());
  const int tcp = kr6Gripper().linkIndex("tcp");
  for (const auto& g : a.grasps) {
    const auto& in = std::get<CompositeMotion>(g.into_bin).segments;
    const auto& out = std::get<CompositeMotion>(g.out_of_bin).segments;
    ASSERT_EQ(in.size(), 2u);
    ASSERT_EQ(out.size(), 2u);
    const auto& s0 = std::get<SplineMotion>(in[0]);
    const auto& s1 = std::get<SplineMotion>(in[1]);
    const auto& s2 = std::get<SplineMotion>(out[0]);
    const auto& s3 = std::get<SplineMotion>(out[1]);
    EXPECT_EQ(s0.q0, a.q_start);
    EXPECT_EQ(s1.q0, s0.q1);
    EXPECT_EQ(s2.q0, s1.q1);
    EXPECT_EQ(s3.q0, s2.q1);
    EXPECT_EQ(s3.q1, a.q_end);
    forwardKinematics(kr6Gripper(), ws, s1.q1);
    EXPECT_LT((ws.X_WL[tcp].translation() - g.X_WT.translation()).norm(), 1e-6);
    // The gripper clears its own part at the grasp by more than the 5 mm margin.
    Scene own;
    own.boxes.push_back(a.scene.boxes[5 + g.part]);
    own.meshes.push_back(a.scene.meshes[g.part]);
    ExactChecker checker(kr6Gripper(), own);
    EXPECT_GT(checker.distance(s1.q1), 0.005);
  }
}

// Regression: in this scene (the 21st of `swept-bench binpick`) FCL 0.7's signed-distance EPA
// aborted the process ("Assertion isOutsidePolytopeFace failed"; Debian builds FCL with assertions
// on). ExactChecker no longer makes signed-distance queries; every motion of the scene must now be
// checked without an FCL failure, and the discrete (distance) and decision (collide) modes, which
// reach FCL through different queries, must agree on every verdict.
TEST(BinPicking, ExactCheckerSurvivesTheSceneWhereFclsEpaAborted) {
  const BinPicking bp = makeBinPicking(kr6Gripper(), 21);
  ExactCheckerOptions options;
  options.robot_geometry = CollisionVariant::Detailed;
  ExactChecker checker(kr6Gripper(), bp.scene, options);
  int colliding = 0;
  for (const auto& g : bp.grasps)
    for (const Motion* m : {&g.into_bin, &g.out_of_bin}) {
      const ExactResult discrete = checker.check(*m, CheckMode::Discrete, 0.005);
      const ExactResult decision = checker.check(*m, CheckMode::Decision, 0.005);
      EXPECT_EQ(discrete.fcl_failures, 0) << discrete.failure;
      EXPECT_EQ(decision.fcl_failures, 0) << decision.failure;
      EXPECT_EQ(discrete.free, decision.free) << "grasp of part " << g.part;
      ASSERT_TRUE(discrete.clearance.has_value());
      EXPECT_EQ(discrete.free, *discrete.clearance > 0.005);
      colliding += !discrete.free;
    }
  EXPECT_GT(colliding, 0) << "the scene is meant to have colliding grasps (parts packed in a bin)";
}
