#pragma once
// The exact checker's failure reproduction (ExactChecker::reproduction) as a GoogleTest case that
// compiles where pasted: after FCL's failed_at_this_configuration, everything needed to pin the
// failing configuration down, as code. Private to swept_exact; no FCL type here.
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "swept/conventions.hpp"
#include "swept/exact_checker.hpp"
#include "swept/motion.hpp"
#include "swept/robot_model.hpp"

namespace swept::exact {

struct ReproductionInput {
  const RobotModel& robot;
  const ExactCheckerOptions& options;
  std::string checker;  ///< ExactChecker::describe()
  const Motion& motion;
  double s = 0;
  std::string what;
  /// q(s), or nullopt when the motion is infeasible (then `infeasible` says why).
  std::optional<Eigen::VectorXd> q;
  std::string infeasible;
  /// Every robot collision element's name and pose X_WG at q, in the checker's order (links in
  /// order, each link's elements of options.robot_geometry in order).
  std::vector<std::pair<std::string, Pose>> X_WG;
};

/// The case: a comment naming what failed and where, then one TEST(ExactCheckerReproduction,
/// Case_<hash of its body>) that loads the robot, checks its URDF hash, rebuilds the path, and
/// checks q(s) and every element's pose; the scene is not in it (a comment says where it goes).
/// Numbers are printed with 17 significant digits. The test needs gtest/gtest.h,
/// swept/exact_checker.hpp and swept/kinematics.hpp.
std::string printReproduction(const ReproductionInput& in);

}  // namespace swept::exact
