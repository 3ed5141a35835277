#include <cmath>
#include <numbers>
#include <sstream>

#include "swept/error.hpp"
#include "swept/robot_model.hpp"

namespace swept {

const char* toString(JointType type) {
  switch (type) {
    case JointType::Revolute: return "revolute";
    case JointType::Continuous: return "continuous";
    case JointType::Prismatic: return "prismatic";
    case JointType::Fixed: return "fixed";
  }
  return "?";
}

Eigen::VectorXd RobotModel::lowerLimits() const {
  Eigen::VectorXd v(dof());
  for (int i = 0; i < dof(); ++i) v[i] = activeJoint(i).lower;
  return v;
}

Eigen::VectorXd RobotModel::upperLimits() const {
  Eigen::VectorXd v(dof());
  for (int i = 0; i < dof(); ++i) v[i] = activeJoint(i).upper;
  return v;
}

Eigen::VectorXd RobotModel::samplingLower() const {
  Eigen::VectorXd v = lowerLimits();
  for (int i = 0; i < dof(); ++i)
    if (activeJoint(i).type == JointType::Continuous) v[i] = -std::numbers::pi;
  return v;
}

Eigen::VectorXd RobotModel::samplingUpper() const {
  Eigen::VectorXd v = upperLimits();
  for (int i = 0; i < dof(); ++i)
    if (activeJoint(i).type == JointType::Continuous) v[i] = std::numbers::pi;
  return v;
}

int RobotModel::linkIndex(const std::string& name) const {
  std::string known;
  for (size_t i = 0; i < links_.size(); ++i) {
    if (links_[i].name == name) return static_cast<int>(i);
    known += (known.empty() ? "" : ", ") + links_[i].name;
  }
  throw std::invalid_argument("robot '" + name_ + "': no link named '" + name + "'; expected one of: " + known);
}

int RobotModel::chainTip() const {
  // Walk from the root while the current link has children; at most one child subtree may hold
  // active joints, and then the tip is the deepest link of that subtree.
  auto hasActive = [&](auto&& self, int link) -> bool {
    for (int j : links_[link].child_joints) {
      if (joints_[j].type != JointType::Fixed || self(self, joints_[j].child)) return true;
    }
    return false;
  };
  int link = rootLink();
  while (!links_[link].child_joints.empty()) {
    int next = -1, active_branches = 0;
    for (int j : links_[link].child_joints) {
      const int child = joints_[j].child;
      if (joints_[j].type != JointType::Fixed || hasActive(hasActive, child)) {
        ++active_branches;
        next = child;
      }
    }
    if (active_branches > 1) {
      throw RobotDescriptionError("robot '" + name_ + "': the kinematic tree branches at link '" + links_[link].name +
                                  "' into several branches with active joints; expected a serial chain");
    }
    if (next < 0) {
      // Only fixed subtrees remain: follow a single fixed child (a flange or tool frame).
      if (links_[link].child_joints.size() != 1) break;
      next = joints_[links_[link].child_joints.front()].child;
    }
    link = next;
  }
  return link;
}

int RobotModel::flangeLink() const {
  for (size_t i = 0; i < links_.size(); ++i) {
    if (links_[i].name == "flange" || links_[i].name == "tool0") return static_cast<int>(i);
  }
  return chainTip();
}

void RobotModel::checkConfiguration(const Eigen::VectorXd& q, const std::string& what) const {
  if (q.size() != dof()) {
    throw std::invalid_argument(what + ": expected " + std::to_string(dof()) + " joint values for robot '" + name_ +
                                "', got " + std::to_string(q.size()));
  }
  for (int i = 0; i < dof(); ++i) {
    const Joint& j = activeJoint(i);
    if (!std::isfinite(q[i])) {
      throw std::invalid_argument(what + "[" + std::to_string(i) + "] (" + j.name + "): expected a finite value, got " +
                                  std::to_string(q[i]));
    }
    if (q[i] < j.lower || q[i] > j.upper) {
      std::ostringstream os;
      os.precision(17);
      os << what << "[" << i << "] (" << j.name << ") = " << q[i] << (j.type == JointType::Prismatic ? " m" : " rad")
         << " is outside its limits [" << j.lower << ", " << j.upper << "]";
      throw std::invalid_argument(os.str());
    }
  }
}

const std::vector<CollisionElement>& RobotModel::collision(int link, CollisionVariant variant) const {
  SWEPT_ASSERT(link >= 0 && link < static_cast<int>(links_.size()));
  return variant == CollisionVariant::Detailed ? links_[link].collision : convex_elements_[link];
}

std::string RobotModel::summary() const {
  std::ostringstream os;
  os.precision(4);
  os << "robot '" << name_ << "' (" << dof() << " dof, " << links_.size() << " links, urdf hash " << urdf_hash_ << ")\n";
  for (int i = 0; i < dof(); ++i) {
    const Joint& j = activeJoint(i);
    const double k = j.type == JointType::Prismatic ? 1.0 : 180.0 / std::numbers::pi;
    os << "  q[" << i << "] " << j.name << " (" << toString(j.type) << ") limits [" << j.lower * k << ", " << j.upper * k
       << (j.type == JointType::Prismatic ? "] m\n" : "] deg\n");
  }
  for (int li : link_order_) {
    const Link& l = links_[li];
    os << "  link " << l.name << ": " << l.collision.size() << " collision element(s)";
    if (l.convex) os << ", convex hull " << l.convex->vertices.size() << " vertices";
    os << "\n";
    for (const auto& e : l.collision) os << "    " << describe(e.shape) << "\n";
  }
  return os.str();
}

}  // namespace swept
