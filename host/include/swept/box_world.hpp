#pragma once
// The paper's box-world experiment (section VI-C), generated from a seed: boxes of random
// orientation and size around the robot, points sampled on their surfaces for the network, one
// start and many goal configurations drawn uniformly within the joint limits, linear motions
// start -> goal. Conventions: swept/conventions.hpp.
#include <cstdint>
#include <vector>

#include "swept/motion.hpp"
#include "swept/robot_model.hpp"
#include "swept/scene.hpp"

namespace swept {

struct BoxWorldOptions {
  int boxes = 50;
  Eigen::Vector3d centre_min{-1, -1, 0};   ///< box centres uniform in [centre_min, centre_max] (m)
  Eigen::Vector3d centre_max{1, 1, 1.5};
  double side_min = 0.01, side_max = 0.10;  ///< each side uniform in [side_min, side_max] (m)
  int goals = 100;                          ///< goal configurations, one linear motion each
  double point_density = 1000;              ///< points per m^2 of box surface (0.1 per cm^2)
  /// Redraw the start until the robot there is farther than `start_margin` from every box (the
  /// detailed geometry, solid boxes). The paper does not say so, but its statistics imply it: a
  /// uniform start collides in about half of our scenes, and a scene whose start collides has no
  /// free motion, yet its 6.69 +- 11.98 exact checks per scene leave room for about one such scene
  /// in a hundred. A scene where 1,000 draws find no such start (a box on the robot's base) is
  /// drawn again. Goals are drawn without condition.
  bool collision_free_start = true;
  double start_margin = 0.005;
};

struct BoxWorld {
  Scene scene;                  ///< boxes + the surface points
  Eigen::VectorXd start;
  std::vector<Motion> motions;  ///< LinearMotion{start, goal_k}
  uint64_t seed = 0;
};

/// Deterministic in `seed` (the same seed gives the same scene bit for bit). Orientations are
/// uniform on SO(3); every face gets floor(area * density + u) points, u uniform in [0, 1), uniform
/// on the face. Throws std::invalid_argument for options out of range, std::runtime_error when 100
/// scenes in a row have no collision-free start.
BoxWorld makeBoxWorld(const RobotModel& robot, uint64_t seed, const BoxWorldOptions& options = {});

}  // namespace swept
