#pragma once
// RobotModel: an immutable robot built once from a URDF (urdfdom), holding joints, limits, links and
// two collision variants: the detailed geometry as the URDF gives it, and a convex variant (one
// convex hull per link, computed here) for fast exact checking. Conventions: swept/conventions.hpp.
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "swept/conventions.hpp"
#include "swept/geometry.hpp"

namespace swept {

enum class JointType { Revolute, Continuous, Prismatic, Fixed };

const char* toString(JointType type);

/// A joint between link `parent` and link `child` (indices into RobotModel::links()).
struct Joint {
  std::string name;
  JointType type = JointType::Fixed;
  int parent = -1;
  int child = -1;
  Pose X_PJ = Pose::Identity();        ///< joint frame J in the parent link frame at q = 0
  Eigen::Vector3d axis{0, 0, 1};      ///< unit axis in J (and in the child frame, which equals J)
  double lower = 0, upper = 0;         ///< position limits (rad or m); +-inf for continuous joints
  double velocity = 0;                 ///< velocity limit from the URDF (rad/s or m/s), 0 if absent
  int q_index = -1;                    ///< index into a configuration, -1 for a fixed joint
};

struct Link {
  std::string name;
  int parent_joint = -1;               ///< -1 for the root
  std::vector<int> child_joints;
  std::vector<CollisionElement> collision;  ///< detailed variant, in the link frame
  MeshPtr convex;                      ///< convex variant: hull of `collision`, null if it has none
};

enum class CollisionVariant { Detailed, Convex };

struct LoadOptions {
  /// Directories searched for `package://NAME/...` URIs, in order: a directory whose last path
  /// component is NAME is that package, otherwise NAME is looked up inside it (the ROS_PACKAGE_PATH
  /// convention). Then the folders of ROS_PACKAGE_PATH from the environment. Last, the URDF's own
  /// folder and its ancestors are tried, so a description shipped as a package finds its meshes.
  std::vector<std::string> package_path;
  /// Sample spacing on curved surfaces when building convex hulls (metres).
  double hull_spacing = 0.01;
};

class RobotModel {
 public:
  /// Parses a URDF file. Relative mesh paths resolve against the URDF's directory.
  /// Throws RobotDescriptionError naming the file, the element and what was expected: unreadable or
  /// malformed XML, a missing or unreadable mesh, an unsupported joint type (floating, planar),
  /// a joint without usable limits (zero or negative range, negative velocity).
  static RobotModel fromUrdfFile(const std::string& path, const LoadOptions& options = {});
  /// As fromUrdfFile, from a string; `base_dir` resolves relative mesh paths; `origin` names the
  /// source in error messages.
  static RobotModel fromUrdfString(const std::string& xml, const std::string& base_dir,
                                   const std::string& origin, const LoadOptions& options = {});

  const std::string& name() const { return name_; }
  /// Hex FNV-1a 64 hash of the URDF text: a network file records it to refuse another robot.
  const std::string& urdfHash() const { return urdf_hash_; }
  const std::string& sourcePath() const { return source_path_; }

  const std::vector<Link>& links() const { return links_; }
  const std::vector<Joint>& joints() const { return joints_; }
  /// Links in topological order (every parent before its children); links()[order[0]] is the root.
  const std::vector<int>& linkOrder() const { return link_order_; }
  int rootLink() const { return link_order_.front(); }

  int dof() const { return static_cast<int>(active_joints_.size()); }
  /// Joint indices (into joints()) of the active joints, in configuration order.
  const std::vector<int>& activeJoints() const { return active_joints_; }
  const Joint& activeJoint(int i) const { return joints_[active_joints_[i]]; }
  Eigen::VectorXd lowerLimits() const;
  Eigen::VectorXd upperLimits() const;
  /// Range that samplers draw from: the limits, with [-pi, pi] for continuous joints.
  Eigen::VectorXd samplingLower() const;
  Eigen::VectorXd samplingUpper() const;

  /// Index of the link called `name`; throws std::invalid_argument listing the links if unknown.
  int linkIndex(const std::string& name) const;
  /// The tip link of the serial chain: the one leaf link reached by active joints. Throws
  /// RobotDescriptionError when the tree is not a chain (two branches carry active joints).
  int chainTip() const;
  /// The link a task-space (spline) motion moves: the link named "flange" or "tool0" if there is
  /// one, else chainTip().
  int flangeLink() const;

  /// Throws std::invalid_argument unless q has dof() finite values within the limits.
  /// `what` names the configuration in the message ("q0", "segment 2 q1").
  void checkConfiguration(const Eigen::VectorXd& q, const std::string& what = "q") const;

  const std::vector<CollisionElement>& collision(int link, CollisionVariant variant) const;

  /// A multi-line human summary: joints with limits, links with their geometry.
  std::string summary() const;

 private:
  RobotModel() = default;
  friend struct UrdfBuilder;

  std::string name_, urdf_hash_, source_path_;
  std::vector<Link> links_;
  std::vector<Joint> joints_;
  std::vector<int> link_order_;
  std::vector<int> active_joints_;
  std::vector<std::vector<CollisionElement>> convex_elements_;
};

}  // namespace swept
