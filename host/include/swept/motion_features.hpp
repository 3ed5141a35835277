#pragma once
// Per-motion input features (issue 12, "per-motion input features"): where the robot's links are
// during a motion, given to the network once per motion instead of making it infer them from the
// joint angles. A feature vector is the world position (metres) of link-fixed key points at a few
// path parameters s:
//     f = ( p_W(key point j, s_i) for i in s, for j in points )     3 * |s| * |points| floats,
// in that order (s outer, key point inner, x y z innermost). The key points are two per moving
// link: the ends of the long axis of the oriented box of the link's convex hull, so that a pair
// gives a link's position and its direction. Links that no joint moves give constants and are left
// out.
//
// The features are a function of the motion only, so they enter the network where q0 and q1 do:
// the per-motion columns of the input layer and of every jump connection (swept/network.hpp,
// "Motion features"). Their cost per point is zero; per motion it is |s| forward kinematics.
#include <string>
#include <vector>

#include <Eigen/Core>

#include "swept/motion.hpp"
#include "swept/robot_model.hpp"

namespace swept {

struct MotionFeatures {
  struct KeyPoint {
    std::string link;       ///< link name (RobotModel::linkIndex)
    Eigen::Vector3d p_L;    ///< in the link frame, metres
    bool operator==(const KeyPoint&) const = default;
  };
  std::vector<double> s;          ///< path parameters in [0, 1], increasing
  std::vector<KeyPoint> points;

  /// 3 |s| |points|.
  int count() const { return static_cast<int>(3 * s.size() * points.size()); }
  bool operator==(const MotionFeatures&) const = default;

  /// The default key points of `model` (two per moving link with collision geometry) at `s`.
  /// Throws std::invalid_argument for an empty or unordered `s`, a value outside [0, 1], or a
  /// robot without a moving link that has collision geometry.
  static MotionFeatures forRobot(const RobotModel& model, std::vector<double> s = {0.0, 0.5, 1.0});

  /// The metadata text: {"kind": "link_key_points", "s": [...], "points": [{"link", "p_L"}...]}.
  std::string json() const;
  /// Parses json(). Throws std::invalid_argument naming what is missing or malformed.
  static MotionFeatures fromJson(const std::string& text);

  /// Throws std::invalid_argument naming the first key point whose link `model` lacks.
  void checkRobot(const RobotModel& model) const;
  /// Writes count() floats for `path` to `out` (layout in the file comment). Preconditions:
  /// checkRobot(model) passed and `path` belongs to `model`.
  void compute(const RobotModel& model, const Path& path, float* out) const;
};

}  // namespace swept
