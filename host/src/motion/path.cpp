#include <algorithm>
#include <array>
#include <cmath>
#include <sstream>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>

#include "swept/error.hpp"
#include "swept/motion.hpp"

namespace swept {

namespace {

// The Motion and Segment alternatives as tables of their traits, in variant order.
template <typename Variant>
struct TypeTable;
template <typename... Ms>
struct TypeTable<std::variant<Ms...>> {
  static constexpr std::array<MotionType, sizeof...(Ms)> types{MotionTraits<Ms>::type...};
  static constexpr std::array<const char*, sizeof...(Ms)> names{MotionTraits<Ms>::name...};
  static bool has(MotionType t) { return std::find(types.begin(), types.end(), t) != types.end(); }
  static std::string list() {
    std::string out;
    for (size_t i = 0; i < names.size(); ++i) out += (i == 0 ? "" : i + 1 == names.size() ? " or " : ", ") + std::string(names[i]);
    return out;
  }
};
using MotionTable = TypeTable<Motion>;
using SegmentTable = TypeTable<Segment>;

template <typename... Ss>
std::optional<Segment> segmentOfType(const std::variant<Ss...>*, MotionType type, Eigen::VectorXd& q0,
                                     Eigen::VectorXd& q1) {
  std::optional<Segment> out;
  ((MotionTraits<Ss>::type == type ? (void)out.emplace(Ss{std::move(q0), std::move(q1)}) : (void)0), ...);
  return out;
}

}  // namespace

const char* toString(MotionType type) {
  for (size_t i = 0; i < MotionTable::types.size(); ++i) {
    if (MotionTable::types[i] == type) return MotionTable::names[i];
  }
  return "?";
}

MotionType parseMotionType(const std::string& text) {
  for (size_t i = 0; i < MotionTable::names.size(); ++i) {
    if (text == MotionTable::names[i]) return MotionTable::types[i];
  }
  throw std::invalid_argument("motion type '" + text + "': expected " + MotionTable::list());
}

std::vector<MotionType> motionTypes(bool segments_only) {
  if (segments_only) return {SegmentTable::types.begin(), SegmentTable::types.end()};
  return {MotionTable::types.begin(), MotionTable::types.end()};
}
std::string motionTypeList(bool segments_only) { return segments_only ? SegmentTable::list() : MotionTable::list(); }
bool isMotionType(MotionType type) { return MotionTable::has(type); }
bool isSegmentType(MotionType type) { return SegmentTable::has(type); }

Segment makeSegment(MotionType type, Eigen::VectorXd q0, Eigen::VectorXd q1) {
  if (auto segment = segmentOfType(static_cast<const Segment*>(nullptr), type, q0, q1)) return std::move(*segment);
  throw std::invalid_argument(std::string("segment type: expected ") + SegmentTable::list() + ", got " + toString(type));
}

Motion toMotion(Segment segment) {
  // Every segment type is a Motion alternative of its own.
  return std::visit([](auto&& s) -> Motion { return std::move(s); }, std::move(segment));
}

std::vector<Segment> segmentsOf(const Motion& motion) {
  return std::visit(Overloaded{[](const CompositeMotion& c) { return c.segments; },
                               [](const auto& single) {
                                 static_assert(kIsSegment<std::decay_t<decltype(single)>>,
                                               "a motion type is either a segment or a composite of them");
                                 return std::vector<Segment>{Segment{single}};
                               }},
                    motion);
}

std::size_t segmentCount(const Motion& motion) {
  return std::visit(Overloaded{[](const CompositeMotion& c) { return c.segments.size(); },
                               [](const auto& single) -> std::size_t {
                                 static_assert(kIsSegment<std::decay_t<decltype(single)>>,
                                               "a motion type is either a segment or a composite of them");
                                 return 1;
                               }},
                    motion);
}

namespace {

const Eigen::VectorXd& segmentStart(const Segment& s) {
  return std::visit([](const auto& m) -> const Eigen::VectorXd& { return m.q0; }, s);
}
const Eigen::VectorXd& segmentGoal(const Segment& s) {
  return std::visit([](const auto& m) -> const Eigen::VectorXd& { return m.q1; }, s);
}

// Knots of one linear or spline segment: dof x (steps + 1).
Eigen::MatrixXd linearKnots(const Eigen::VectorXd& q0, const Eigen::VectorXd& q1, int steps) {
  Eigen::MatrixXd k(q0.size(), steps + 1);
  for (int i = 0; i <= steps; ++i) {
    const double s = static_cast<double>(i) / steps;
    k.col(i) = q0 + s * (q1 - q0);
  }
  k.col(steps) = q1;
  return k;
}

std::string fmt(const Eigen::VectorXd& q) {
  std::ostringstream os;
  os.precision(17);
  os << "[";
  for (int i = 0; i < q.size(); ++i) os << (i ? ", " : "") << q[i];
  os << "]";
  return os.str();
}

// Whether the smallest singular value of a 6 x n Jacobian (n >= 6) is below `tau`, and if so, in
// `sigma_min`, its value. sigma_min >= tau exactly when J J^T - tau^2 I is positive semi-definite,
// which a 6 x 6 Cholesky factorization shows in a few dozen flops; only a failed one (a knot at or
// near a singularity, rare) pays for the eigenvalues of J J^T, which then decide. This replaced a
// dynamic-size SVD per knot, two thirds of a spline path's cost. Squaring costs precision only
// below sqrt(eps) * sigma_max, about 1e-8 here, far under the 1e-3 threshold used.
bool singularValueBelow(const Eigen::Matrix<double, 6, Eigen::Dynamic>& J, double tau, double& sigma_min) {
  const Eigen::Matrix<double, 6, 6> JJt = J * J.transpose();
  const Eigen::LLT<Eigen::Matrix<double, 6, 6>> llt(JJt - tau * tau * Eigen::Matrix<double, 6, 6>::Identity());
  if (llt.info() == Eigen::Success) return false;
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 6, 6>> eig(JJt, Eigen::EigenvaluesOnly);
  sigma_min = std::sqrt(std::max(0.0, eig.eigenvalues()(0)));
  return sigma_min < tau;
}

Eigen::MatrixXd splineKnots(const RobotModel& model, const Eigen::VectorXd& q0, const Eigen::VectorXd& q1,
                            const PathOptions& options) {
  const int tip = model.flangeLink();
  FkWorkspace ws(model);
  forwardKinematics(model, ws, q0);
  const Pose X0 = ws.X_WL[tip];
  forwardKinematics(model, ws, q1);
  const Pose X1 = ws.X_WL[tip];
  const Eigen::Quaterniond r0(X0.linear()), r1(X1.linear());
  const double distance = (X1.translation() - X0.translation()).norm();
  const double angle = r0.angularDistance(r1);
  const double length = std::hypot(distance, options.spline_rotation_radius * angle);
  const int steps = std::max(options.spline_min_steps, static_cast<int>(std::ceil(length / options.spline_step)));

  Eigen::MatrixXd knots(q0.size(), steps + 1);
  knots.col(0) = q0;
  Eigen::VectorXd q = q0;
  for (int k = 1; k <= steps; ++k) {
    const double s = static_cast<double>(k) / steps;
    Pose X = Pose::Identity();
    X.translation() = X0.translation() + s * (X1.translation() - X0.translation());
    X.linear() = r0.slerp(s, r1).toRotationMatrix();
    const IkResult ik = inverseKinematics(model, ws, tip, X, q, options.ik);
    if (!ik.converged) {
      throw InfeasibleMotion("flange pose not reachable by IK from the previous step (" + ik.failure +
                                 ", residual " + std::to_string(ik.position_error) + " m / " +
                                 std::to_string(ik.orientation_error) + " rad); q0=" + fmt(q0) + " q1=" + fmt(q1),
                             s);
    }
    Eigen::Index worst = 0;
    const double jump = (ik.q - q).cwiseAbs().maxCoeff(&worst);
    if (jump > options.spline_max_joint_step) {
      throw InfeasibleMotion("joint " + model.activeJoint(static_cast<int>(worst)).name + " jumps by " +
                                 std::to_string(jump) + " between neighbouring steps (limit " +
                                 std::to_string(options.spline_max_joint_step) + "): a switch of IK branch",
                             s);
    }
    if (model.dof() >= 6) {
      linkJacobian(model, ws, tip);  // ws holds ik.q's kinematics (inverseKinematics says so)
      double sigma_min = 0;
      if (singularValueBelow(ws.jacobian, options.spline_min_singular_value, sigma_min)) {
        throw InfeasibleMotion("singularity: smallest singular value of the flange Jacobian is " +
                                   std::to_string(sigma_min),
                               s);
      }
    }
    q = ik.q;
    knots.col(k) = q;
  }
  if ((q - q1).cwiseAbs().maxCoeff() > 1e-6) {
    throw InfeasibleMotion("the flange reached the goal pose in another configuration than q1 (IK ended at " + fmt(q) +
                               ")",
                           1.0);
  }
  knots.col(steps) = q1;
  return knots;
}

Eigen::MatrixXd segmentKnots(const RobotModel& model, const Segment& segment, const PathOptions& options) {
  return std::visit(
      Overloaded{[&](const LinearMotion& l) { return linearKnots(l.q0, l.q1, options.linear_steps); },
                 [&](const SplineMotion& s) { return splineKnots(model, s.q0, s.q1, options); }},
      segment);
}

const std::vector<Segment>& nonEmpty(const CompositeMotion& c) {
  if (c.segments.empty()) throw std::invalid_argument("composite motion: expected at least one segment, got none");
  return c.segments;
}

}  // namespace

const Eigen::VectorXd& startOf(const Motion& motion) {
  return std::visit(Overloaded{[](const CompositeMotion& c) -> const Eigen::VectorXd& { return segmentStart(nonEmpty(c).front()); },
                               [](const LinearMotion& l) -> const Eigen::VectorXd& { return l.q0; },
                               [](const SplineMotion& s) -> const Eigen::VectorXd& { return s.q0; }},
                    motion);
}

const Eigen::VectorXd& goalOf(const Motion& motion) {
  return std::visit(Overloaded{[](const CompositeMotion& c) -> const Eigen::VectorXd& { return segmentGoal(nonEmpty(c).back()); },
                               [](const LinearMotion& l) -> const Eigen::VectorXd& { return l.q1; },
                               [](const SplineMotion& s) -> const Eigen::VectorXd& { return s.q1; }},
                    motion);
}

Path Path::make(const RobotModel& model, const Motion& motion, const PathOptions& options) {
  if (options.linear_steps < 1) {
    throw std::invalid_argument("PathOptions::linear_steps: expected >= 1, got " + std::to_string(options.linear_steps));
  }
  if (!(options.spline_step > 0)) {
    throw std::invalid_argument("PathOptions::spline_step: expected > 0 m, got " + std::to_string(options.spline_step));
  }
  const std::vector<Segment> segments = segmentsOf(motion);
  if (segments.empty()) throw std::invalid_argument("composite motion: expected at least one segment, got none");
  const bool composite = std::holds_alternative<CompositeMotion>(motion);
  for (size_t i = 0; i < segments.size(); ++i) {
    const std::string prefix = composite ? "segment " + std::to_string(i) + " " : "";
    model.checkConfiguration(segmentStart(segments[i]), prefix + "q0");
    model.checkConfiguration(segmentGoal(segments[i]), prefix + "q1");
    if (i > 0 && (segmentStart(segments[i]) - segmentGoal(segments[i - 1])).cwiseAbs().maxCoeff() > 1e-9) {
      throw std::invalid_argument("composite motion: segment " + std::to_string(i) + " q0 " + fmt(segmentStart(segments[i])) +
                                  " must equal segment " + std::to_string(i - 1) + " q1 " + fmt(segmentGoal(segments[i - 1])));
    }
  }

  std::vector<Eigen::MatrixXd> parts;
  int total = 0;
  for (size_t i = 0; i < segments.size(); ++i) {
    try {
      parts.push_back(segmentKnots(model, segments[i], options));
    } catch (const InfeasibleMotion& e) {
      if (!composite) throw;
      // The composite's s depends on the step counts of segments not yet built, so the failure
      // carries the segment's own s, and the reason names the segment.
      throw InfeasibleMotion("segment " + std::to_string(i) + " (s is that segment's): " + e.reason(), e.s());
    }
    total += static_cast<int>(parts.back().cols()) - 1;
  }
  Path path;
  path.type_ = typeOf(motion);
  path.knots_.resize(model.dof(), total + 1);
  path.knot_s_.resize(total + 1);
  int column = 0;
  for (const auto& part : parts) {
    const int first = column == 0 ? 0 : 1;  // shared via point appears once
    for (int k = first; k < part.cols(); ++k) {
      path.knots_.col(column) = part.col(k);
      path.knot_s_[column] = static_cast<double>(column) / total;
      ++column;
    }
  }
  path.knot_s_.back() = 1.0;
  return path;
}

std::optional<Path> Path::tryMake(const RobotModel& model, const Motion& motion, const PathOptions& options,
                                  std::string* why, double* s_fail) {
  try {
    return make(model, motion, options);
  } catch (const InfeasibleMotion& e) {
    if (why) *why = e.reason();
    if (s_fail) *s_fail = e.s();
    return std::nullopt;
  }
}

void Path::at(double s, Eigen::Ref<Eigen::VectorXd> q) const {
  s = std::clamp(s, 0.0, 1.0);
  const auto it = std::upper_bound(knot_s_.begin(), knot_s_.end(), s);
  const int hi = std::min(static_cast<int>(it - knot_s_.begin()), static_cast<int>(knot_s_.size()) - 1);
  const int lo = std::max(hi - 1, 0);
  const double span = knot_s_[hi] - knot_s_[lo];
  const double t = span > 0 ? (s - knot_s_[lo]) / span : 0.0;
  q = knots_.col(lo) + t * (knots_.col(hi) - knots_.col(lo));
}

Eigen::VectorXd Path::at(double s) const {
  Eigen::VectorXd q(dof());
  at(s, q);
  return q;
}

std::vector<Eigen::VectorXd> Path::discretize(int n) const {
  if (n < 1) throw std::invalid_argument("Path::discretize: expected n >= 1 steps, got " + std::to_string(n));
  std::vector<Eigen::VectorXd> out;
  out.reserve(n + 1);
  for (int k = 0; k <= n; ++k) out.push_back(at(static_cast<double>(k) / n));
  return out;
}

}  // namespace swept
