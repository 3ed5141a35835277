// The convex broad phase (ExactCheckerOptions::convex_broad_phase) changes the work, never the
// answer: on kr6r900_mesh (every element a mesh, 12 of them non-convex BVH surfaces) in box
// worlds, discrete and decision checks with it give the same verdict, critical step and clearance
// as the plain detailed check that measures every element at every step. Scenes and motions come
// from the primitive KR6 (its geometry holds the mesh robot's, so the start is free for both) and
// cover free, touching and colliding motions; a margin makes the decision's second pass count.
#include <cmath>

#include <gtest/gtest.h>

#include "swept/box_world.hpp"
#include "swept/exact_checker.hpp"

namespace {

const swept::RobotModel& robot(bool mesh) {
  static const auto primitive = swept::RobotModel::fromUrdfFile(SWEPT_ASSETS_DIR "/robots/kr6r900/kr6r900.urdf");
  static const auto meshes =
      swept::RobotModel::fromUrdfFile(SWEPT_ASSETS_DIR "/robots/kr6r900_mesh/kr6r900_mesh.urdf");
  return mesh ? meshes : primitive;
}

TEST(ExactBroadPhase, SameAnswersAsTheDetailedCheck) {
  swept::BoxWorldOptions world_options;
  world_options.goals = 10;
  world_options.boxes = 25;  // fewer boxes than the paper: free motions too, not only collisions
  int free = 0, blocked = 0;
  const auto world = swept::makeBoxWorld(robot(false), 5, world_options);
  swept::ExactCheckerOptions plain_options;
  plain_options.convex_broad_phase = false;
  swept::ExactChecker broad(robot(true), world.scene), plain(robot(true), world.scene, plain_options);
  EXPECT_NE(broad.describe().find("boxes as broad phase"), std::string::npos) << broad.describe();
  EXPECT_EQ(plain.describe().find("boxes as broad phase"), std::string::npos) << plain.describe();
  for (const auto& motion : world.motions) {
    // The discrete clearance does not depend on the margin; the verdicts do.
    const auto a = broad.check(motion, swept::CheckMode::Discrete, 0.0);
    const auto b = plain.check(motion, swept::CheckMode::Discrete, 0.0);
    ASSERT_EQ(a.critical_step, b.critical_step);
    ASSERT_TRUE(a.clearance && b.clearance);
    ASSERT_NEAR(*a.clearance, *b.clearance, 1e-12);
    for (const double margin : {0.0, 0.02}) {
      const bool discrete_free = *a.clearance > margin;
      const auto c = broad.check(motion, swept::CheckMode::Decision, margin);
      const auto d = plain.check(motion, swept::CheckMode::Decision, margin);
      ASSERT_EQ(c.free, d.free);
      ASSERT_EQ(c.critical_step, d.critical_step);
      ASSERT_EQ(c.free, discrete_free);  // decision agrees with discrete at the same steps
      (c.free ? free : blocked) += 1;
    }
  }
  // Both verdicts were exercised.
  EXPECT_GT(free, 3);
  EXPECT_GT(blocked, 3);
}

// The discrete check's shortcuts (a first answer from every 8th step capping the other steps'
// hull bounds, hulls skipped where their lever-arm motion from a stride step keeps them beyond
// the cap, per-mesh polytopes in front of FCL's BVH traversal, which starts from the limit): on
// the paper's 50-box scenes, with mostly blocked motions and contacts, the same clearance and
// critical step as the plain detailed check, motion by motion.
TEST(ExactBroadPhase, DiscreteShortcutsKeepTheAnswerInDenseScenes) {
  swept::BoxWorldOptions world_options;
  world_options.goals = 6;
  swept::ExactCheckerOptions plain_options;
  plain_options.convex_broad_phase = false;
  int contacts = 0, apart = 0;
  for (const uint64_t seed : {2, 13}) {
    const auto world = swept::makeBoxWorld(robot(false), seed, world_options);
    swept::ExactChecker broad(robot(true), world.scene), plain(robot(true), world.scene, plain_options);
    for (const auto& motion : world.motions) {
      const auto a = broad.check(motion, swept::CheckMode::Discrete, 0.0);
      const auto b = plain.check(motion, swept::CheckMode::Discrete, 0.0);
      ASSERT_TRUE(a.clearance && b.clearance);
      ASSERT_EQ(a.critical_step, b.critical_step) << "seed " << seed;
      ASSERT_NEAR(*a.clearance, *b.clearance, 1e-12) << "seed " << seed;
      (*a.clearance > 0 ? apart : contacts) += 1;
    }
  }
  EXPECT_GT(apart, 0);
  EXPECT_GT(contacts, 0);
}

TEST(ExactBroadPhase, SingleConfigurationQueriesAgree) {
  const auto world = swept::makeBoxWorld(robot(false), 9, {});
  swept::ExactCheckerOptions plain_options;
  plain_options.convex_broad_phase = false;
  swept::ExactChecker broad(robot(true), world.scene), plain(robot(true), world.scene, plain_options);
  for (const auto& motion : world.motions) {
    const Eigen::VectorXd& q = swept::goalOf(motion);
    ASSERT_EQ(broad.collides(q), plain.collides(q));
    ASSERT_NEAR(broad.distance(q), plain.distance(q), 1e-12);
  }
}

// The closest link is one the motion leaves still (the base, beside a box, while only the wrist
// turns): every step ties at the base's distance, its box cannot dismiss any step, and the plain
// check finds the answer at step 0. The discrete check measures the base once: a measured element's
// distance, less its lever-arm motion, holds at the other steps, and after the critical step a tie
// cannot change the answer. Same clearance and critical step as the plain check, with a few mesh
// queries where the plain check makes one at every step.
TEST(ExactBroadPhase, ALinkTheMotionLeavesStillIsMeasuredOnce) {
  swept::Scene scene;
  // A 10 cm cube, its vertical edge 3 cm diagonally off the base plate's rounded corner edge: the
  // link's box (square-cornered) is closer than the plate's mesh, so the box cannot dismiss the base.
  swept::BoxObstacle box;
  box.size = Eigen::Vector3d::Constant(0.1);
  const double off = 0.03 / std::sqrt(2.0) + 0.05;
  box.X_WB.translation() = Eigen::Vector3d(-0.13 - off, -0.13 - off, 0.04);
  scene.boxes.push_back(box);
  swept::ExactCheckerOptions plain_options;
  plain_options.convex_broad_phase = false;
  swept::ExactChecker broad(robot(true), scene), plain(robot(true), scene, plain_options);
  Eigen::VectorXd q0 = Eigen::VectorXd::Zero(6), q1 = q0;
  q1.tail(3) << 1.5, 1.0, 3.0;  // the wrist alone
  const swept::Motion motion = swept::LinearMotion{q0, q1};
  const auto a = broad.check(motion, swept::CheckMode::Discrete, 0.0);
  const auto b = plain.check(motion, swept::CheckMode::Discrete, 0.0);
  ASSERT_TRUE(a.clearance && b.clearance);
  EXPECT_EQ(b.critical_step, 0);
  EXPECT_EQ(a.critical_step, b.critical_step);
  EXPECT_NEAR(*a.clearance, *b.clearance, 1e-12);
  EXPECT_GT(*a.clearance, 0.03);  // beyond the square corner: the mesh's corner is rounded
  EXPECT_LT(*a.clearance, 0.04);
  EXPECT_GE(b.fcl_mesh_queries, 201);  // the base plate at every step
  EXPECT_LE(a.fcl_mesh_queries, 3) << "against " << b.fcl_mesh_queries;
}

}  // namespace
