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
//
// Adding a motion type: CONTRIBUTING.md lists the files. Code that depends on the type visits the
// variant with one lambda per alternative (swept/visit.hpp) or reads MotionTraits, so the
// compiler names every place that must decide.
#include <cstddef>
#include <optional>
#include <string>
#include <type_traits>
#include <variant>
#include <vector>

#include <Eigen/Core>

#include "swept/kinematics.hpp"
#include "swept/robot_model.hpp"
#include "swept/visit.hpp"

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

/// The motion types as a plain value (files, messages, the wire). Values are the wire's
/// (proto/swept.idl MotionType), converted by name in wire_convert.cpp, never by cast.
enum class MotionType { Linear, Spline, Composite };

/// One entry per alternative of Motion, and the only place that names a type's enumerator and
/// text. There is deliberately no primary definition: an alternative without its entry fails to
/// compile in typeOf, toString, parseMotionType and makeSegment.
template <typename M>
struct MotionTraits;
template <>
struct MotionTraits<LinearMotion> {
  static constexpr MotionType type = MotionType::Linear;
  static constexpr const char* name = "linear";
  static constexpr const char* cpp_name = "swept::LinearMotion";
};
template <>
struct MotionTraits<SplineMotion> {
  static constexpr MotionType type = MotionType::Spline;
  static constexpr const char* name = "spline";
  static constexpr const char* cpp_name = "swept::SplineMotion";
};
template <>
struct MotionTraits<CompositeMotion> {
  static constexpr MotionType type = MotionType::Composite;
  static constexpr const char* name = "composite";
  static constexpr const char* cpp_name = "swept::CompositeMotion";
};

template <typename M, typename Variant>
struct IsAlternativeOf : std::false_type {};
template <typename M, typename... S>
struct IsAlternativeOf<M, std::variant<S...>> : std::bool_constant<(std::is_same_v<M, S> || ...)> {};
/// True for the motion types that can be a Segment (each has a network file of its own).
template <typename M>
inline constexpr bool kIsSegment = IsAlternativeOf<M, Segment>::value;

inline MotionType typeOf(const Motion& motion) {
  return std::visit([](const auto& m) { return MotionTraits<std::decay_t<decltype(m)>>::type; }, motion);
}
inline MotionType typeOf(const Segment& segment) {
  return std::visit([](const auto& m) { return MotionTraits<std::decay_t<decltype(m)>>::type; }, segment);
}
/// "linear", "spline", "composite"; "?" for a value outside the enumeration (e.g. off the wire).
const char* toString(MotionType type);
/// Parses "linear", "spline" or "composite" (as in network files and CLI flags); throws
/// std::invalid_argument naming the types it knows.
MotionType parseMotionType(const std::string& text);
/// Every motion type, or with segments_only those that can be a segment, in variant order.
std::vector<MotionType> motionTypes(bool segments_only = false);
/// "linear, spline or composite", or with segments_only "linear or spline": for messages.
std::string motionTypeList(bool segments_only = false);
/// Whether `type` is one of the enumeration's values (a value off the wire may not be).
bool isMotionType(MotionType type);
/// Whether `type` can be a segment (and so has a network file of its own).
bool isSegmentType(MotionType type);
/// The segment of type `type` from q0 to q1; throws std::invalid_argument for a type that is not
/// a segment type.
Segment makeSegment(MotionType type, Eigen::VectorXd q0, Eigen::VectorXd q1);
/// A one-segment motion as the Motion alternative of the same type.
Motion toMotion(Segment segment);
/// The motion's segments: its own for a composite, itself for the others.
std::vector<Segment> segmentsOf(const Motion& motion);
/// The number of network rows of a motion: its segments (0 for an empty composite).
std::size_t segmentCount(const Motion& motion);
/// Calls f(segment) with each segment of the motion as its concrete type (LinearMotion,
/// SplineMotion ...), in order, without copying.
template <typename F>
void forEachSegment(const Motion& motion, F&& f) {
  std::visit(Overloaded{[&](const CompositeMotion& c) {
                          for (const auto& s : c.segments) std::visit(f, s);
                        },
                        [&](const auto& single) {
                          static_assert(kIsSegment<std::decay_t<decltype(single)>>,
                                        "a motion type is either a segment or a composite of them");
                          f(single);
                        }},
             motion);
}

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
