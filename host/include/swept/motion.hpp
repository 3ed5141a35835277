#pragma once
// Motions and paths. A Motion is a motion type plus its parameters; a Path is a motion made
// evaluable as q(s), s in [0, 1]. Conventions: swept/conventions.hpp.
//
//  - LinearMotion: q(s) = q0 + s (q1 - q0), linear in joint space.
//  - SplineMotion: the flange moves in task space from FK(q0) to FK(q1): position along the straight
//    line, orientation by slerp, both with the same parameter, so the flange advances equally in the
//    combined metric sqrt(|dp|^2 + (r dtheta)^2) (r = PathOptions::spline_rotation_radius). Joint
//    configurations come from IK seeded by the previous step at equidistant flange steps; q(s)
//    between steps interpolates those configurations linearly. The last step must land on q1 itself
//    (not another IK branch reaching the same pose), else the motion is infeasible.
//  - CompositeMotion: segments (linear or spline) through via points; each segment starts where the
//    previous one ended. The composite's s is split between segments by their step counts.
#include <optional>
#include <string>
#include <variant>
#include <vector>

#include <Eigen/Core>

#include "swept/kinematics.hpp"
#include "swept/robot_model.hpp"

namespace swept {

struct LinearMotion {
  Eigen::VectorXd q0, q1;
};

struct SplineMotion {
  Eigen::VectorXd q0, q1;
};

using Segment = std::variant<LinearMotion, SplineMotion>;

struct CompositeMotion {
  std::vector<Segment> segments;
};

using Motion = std::variant<LinearMotion, SplineMotion, CompositeMotion>;

enum class MotionType { Linear, Spline, Composite };
MotionType typeOf(const Motion& motion);
const char* toString(MotionType type);
/// Parses "linear" or "spline" (as in network files and CLI flags); throws std::invalid_argument.
MotionType parseMotionType(const std::string& text);

const Eigen::VectorXd& startOf(const Motion& motion);
const Eigen::VectorXd& goalOf(const Motion& motion);

struct PathOptions {
  int linear_steps = 200;               ///< the paper's discretization of a linear motion
  double spline_step = 0.005;           ///< flange step in the combined metric (m): ~200 steps/metre
  double spline_rotation_radius = 0.1;  ///< r in the combined metric (m per rad)
  int spline_min_steps = 10;
  /// Largest change of any joint between neighbouring spline steps before it counts as a jump
  /// between IK branches (rad or m).
  double spline_max_joint_step = 0.15;
  /// Below this smallest singular value of the flange Jacobian the spline is called singular.
  double spline_min_singular_value = 1e-3;
  IkOptions ik;
};

class Path {
 public:
  /// Validates every configuration (count, finite, within limits; via points must chain) and
  /// builds the path. Throws std::invalid_argument for bad input and InfeasibleMotion when a spline
  /// cannot be followed (for a composite, its reason names the segment and its s is that segment's).
  static Path make(const RobotModel& model, const Motion& motion, const PathOptions& options = {});
  /// As make, but returns nullopt (and the reason, if `why` is given) for an infeasible motion.
  /// Bad input still throws.
  static std::optional<Path> tryMake(const RobotModel& model, const Motion& motion,
                                     const PathOptions& options = {}, std::string* why = nullptr,
                                     double* s_fail = nullptr);

  int dof() const { return static_cast<int>(knots_.rows()); }
  MotionType type() const { return type_; }
  /// q(s) for s in [0, 1] (clamped). Piecewise linear between the path's knots.
  Eigen::VectorXd at(double s) const;
  void at(double s, Eigen::Ref<Eigen::VectorXd> q) const;
  /// n + 1 configurations at s = k / n (n steps). For a linear path n = 200 is the paper's.
  std::vector<Eigen::VectorXd> discretize(int n) const;
  /// The path's own steps: 200 for linear, the equidistant flange steps for a spline, the
  /// concatenation for a composite. Columns are configurations, at s = knotS()[k].
  const Eigen::MatrixXd& knots() const { return knots_; }
  const std::vector<double>& knotS() const { return knot_s_; }
  int steps() const { return static_cast<int>(knot_s_.size()) - 1; }

 private:
  Path() = default;
  MotionType type_ = MotionType::Linear;
  Eigen::MatrixXd knots_;      // dof x (steps + 1)
  std::vector<double> knot_s_;  // increasing, 0 .. 1
};

}  // namespace swept
