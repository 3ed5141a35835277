#pragma once
// ExactChecker: FCL-based clearance of a robot motion against a Scene, the ground truth that
// GccNn trusts. FCL objects for the robot's links and for the scene are built once, in the
// constructor; each check only moves the robot. FCL stays behind this header (pImpl).
//
// Three modes, each named in results and tables:
//  - Discrete:  the paper's check. Signed distance of the robot to the scene at each of the
//               `steps` + 1 configurations of Path::discretize(steps); the motion's clearance is
//               the minimum over them.
//  - Decision:  "is the clearance at those same configurations > margin?", answered as fast as
//               FCL allows: a broadphase collide pass over every configuration (stops at the first
//               contact), then a distance pass bounded by the margin (pairs whose bounding boxes
//               are farther apart than the margin are never measured; stops at the first
//               violation). Gives the same verdict as Discrete, but no clearance.
//  - Certified: continuous time. Between neighbouring samples no point of a collision element can
//               move farther than sum_j |dq_j| * R_j, where R_j bounds the element's distance from
//               joint j's origin over all configurations (the swept-volume bound of Schwarzer,
//               Saha and Latombe). An interval is proven clear when the element distances at its
//               ends exceed that bound plus the margin; otherwise it is bisected, down to a budget.
//               The verdict holds for every s in [0, 1], not only at samples.
//
// FCL's libccd solver occasionally throws on convex pairs in shallow contact; such a query counts
// as a contact (conservative) and is reported in ExactResult::fcl_failures with FCL's message.
//
// Conventions: swept/conventions.hpp. Signed distance is positive when apart; where FCL gives no
// penetration depth (pairs involving a non-convex mesh or an octree) a contact reads as 0, which
// the convention already calls a collision. Solid boxes, primitives and closed convex meshes
// (fcl::Convex) are solids: a body wholly inside one is in collision. Non-convex meshes are
// surfaces (FCL's BVH models): a body wholly inside one is not seen.
//
// Not thread-safe: one ExactChecker per thread (the robot's FCL objects are moved per query).
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "swept/motion.hpp"
#include "swept/robot_model.hpp"
#include "swept/scene.hpp"

namespace swept {

enum class CheckMode { Discrete, Decision, Certified };
const char* toString(CheckMode mode);
/// Parses "discrete", "decision" or "certified"; throws std::invalid_argument otherwise.
CheckMode parseCheckMode(const std::string& text);

/// Which part of the Scene FCL sees.
enum class SceneGeometry {
  Obstacles,  ///< Scene::boxes and Scene::meshes
  PointCloud  ///< Scene::points as an octree (octomap) whose occupied leaves contain the points:
              ///< conservative, a clearance reads at most one leaf diagonal too small
};

/// What the exact checker can represent faithfully; beyond it a scene is refused
/// (std::invalid_argument naming the limit), never silently represented as less than it holds.
struct ExactLimits {
  /// octomap keys are 16 bits: a tree addresses floor(c / leaf) in [-32768, 32767] per axis, so a
  /// leaf covers [-32768 leaf, 32768 leaf). octomap drops a point outside without an error.
  static constexpr int kOctreeHalfLeaves = 32768;
  static constexpr double kMinOctreeLeaf = 1e-6;  ///< m; finer makes 1 / leaf lose meaning
  static constexpr double kMaxOctreeLeaf = 1.0;   ///< m; coarser is no obstacle model at all
  /// Largest |coordinate| (m) of a cloud point, a box corner or a mesh vertex in W. Beyond it
  /// GJK's squared lengths lose every digit of a robot-sized distance (and overflow near 1e154).
  static constexpr double kMaxCoordinate = 1e4;
  static constexpr double kMinBoxSide = 1e-6;  ///< m; below GJK's tolerance a box is a point
  static constexpr double kMaxBoxSide = 1e4;   ///< m
};

/// Index of the first point that an octree of leaf `leaf` cannot address (octomap's own key
/// arithmetic), or -1 when it addresses every point. Precondition: finite points, leaf > 0.
Eigen::Index octreeUnaddressablePoint(const Eigen::Ref<const Eigen::Matrix<float, Eigen::Dynamic, 3, Eigen::RowMajor>>& points,
                                      double leaf);
/// The smallest leaf (m, rounded up to 3 significant digits) whose octree addresses every point.
double smallestOctreeLeaf(const Eigen::Ref<const Eigen::Matrix<float, Eigen::Dynamic, 3, Eigen::RowMajor>>& points);
/// Empty when an octree of leaf `leaf` represents every point, else why not: the limit, the first
/// point outside it, and the leaf that would fit. `field` names the leaf in the message.
std::string octreeLeafProblem(const Eigen::Ref<const Eigen::Matrix<float, Eigen::Dynamic, 3, Eigen::RowMajor>>& points,
                              double leaf, const std::string& field);

struct ExactCheckerOptions {
  CollisionVariant robot_geometry = CollisionVariant::Detailed;
  SceneGeometry scene_geometry = SceneGeometry::Obstacles;
  /// The paper represents the box world's boxes as triangle meshes; that is a surface, so a robot
  /// part wholly inside a box is missed. false (the default) gives solid fcl::Box objects.
  bool boxes_as_meshes = false;
  double octree_resolution = 0.01;  ///< leaf edge (m) for SceneGeometry::PointCloud
  /// Detailed variant, discrete and decision modes: a link with mesh elements is first checked as
  /// an oriented box around its convex hull (the convex variant), and its meshes only where the box
  /// cannot decide; the discrete mode also skips what earlier steps proved cannot matter (an
  /// element far at a measured step, less its motion since; a mesh, whose depth FCL cannot measure,
  /// once a deeper contact is known). The answers are the detailed check's; false checks every
  /// element directly at every step (the plain reference the tests compare against).
  bool convex_broad_phase = true;
  int steps = 200;                  ///< the paper's discretization
  /// Certified: most bisections of one interval, and most distance evaluations of one motion,
  /// before the answer is "undecided" (reported not free).
  int certified_max_depth = 24;
  int certified_max_samples = 20000;
  PathOptions path;
};

struct CertifiedInterval {
  double s0 = 0, s1 = 0;
  double lower_bound = 0;  ///< proven lower bound of the clearance on [s0, s1] (m)
};

struct Certificate {
  std::vector<CertifiedInterval> intervals;  ///< cover [0, 1] in order when the motion is free
  double min_lower_bound = 0;                ///< the motion's proven continuous clearance (m)
  int bisections = 0;
};

struct ExactResult {
  CheckMode mode = CheckMode::Discrete;
  double margin = 0;
  bool free = false;     ///< clearance > margin, as this mode proves it
  bool decided = true;   ///< Certified only: false when the budget ran out (then free is false)
  /// Discrete: the minimum signed distance over the steps. Certified: the minimum over the samples
  /// it measured (when free, certificate.min_lower_bound is the continuous bound). Decision: none.
  std::optional<double> clearance;
  int critical_step = -1;    ///< Discrete: step of the minimum; others: a violating step, else -1
  double critical_s = -1;    ///< the path parameter of that configuration
  int configurations = 0;    ///< configurations placed and queried
  long fcl_queries = 0;      ///< narrow-phase fcl::distance / fcl::collide calls on object pairs
  long fcl_mesh_queries = 0; ///< those of them on a BVH mesh (a triangle-tree traversal, the costly kind)
  double seconds = 0;        ///< wall time of the check, path construction included
  /// FCL queries that threw (libccd on degenerate convex pairs; no signed-distance EPA is ever run). Each is answered
  /// conservatively as a contact, so a failure can only turn free into not free, never the reverse.
  long fcl_failures = 0;
  /// The first failure: FCL's message (shapes and poses at full precision) and, for check(Motion),
  /// a paste-able reproduction of the motion at the critical configuration.
  std::string failure;
  Certificate certificate;   ///< Certified only
};

class ExactChecker {
 public:
  /// Builds the FCL objects for every collision element of the robot (in the chosen variant) and
  /// for the scene. Throws std::invalid_argument for an invalid scene (Scene::validate), a robot
  /// without collision geometry, a PointCloud scene without points, geometry beyond ExactLimits
  /// (an octree leaf that cannot address every point, boxes or vertices out of range), or options
  /// out of range. Lifetimes: the checker keeps a pointer to `robot`, which must outlive it; the
  /// scene is copied into FCL objects and may go as soon as the constructor returns.
  ExactChecker(const RobotModel& robot, const Scene& scene, const ExactCheckerOptions& options = {});
  ~ExactChecker();
  ExactChecker(ExactChecker&&) noexcept;
  ExactChecker& operator=(ExactChecker&&) noexcept;

  /// Checks a motion. Throws std::invalid_argument for a bad motion or a margin < 0 or not
  /// finite, InfeasibleMotion when a spline cannot be followed.
  ExactResult check(const Motion& motion, CheckMode mode, double margin);
  ExactResult check(const Path& path, CheckMode mode, double margin);

  /// Signed distance of the robot at configuration q to the scene (m). Throws for a bad q.
  double distance(const Eigen::VectorXd& q);
  /// True when the robot at q touches or penetrates the scene.
  bool collides(const Eigen::VectorXd& q);

  /// Everything needed to reproduce a check of `motion` at path parameter `s`, as a GoogleTest case
  /// that compiles where pasted (after FCL's failed_at_this_configuration): it loads the robot,
  /// checks its URDF hash, and asserts q(s) and every collision element's pose at full precision
  /// (tests/unit/exact/ compiles and runs such cases). The scene is not in it.
  std::string reproduction(const Motion& motion, double s, const std::string& what);

  /// "FCL 0.7, robot convex (8 elements) vs 50 solid boxes + 0 meshes (discrete steps 200)".
  std::string describe() const;
  const ExactCheckerOptions& options() const;
  /// Memory of the scene's octree (octomap's own count, bytes); 0 for SceneGeometry::Obstacles.
  size_t octreeBytes() const;
  /// Number of robot collision elements (FCL objects moved per configuration).
  int robotElements() const;
  /// R_j bound of element `element` for active joint j (m, or 1 for prismatic), 0 when j does not
  /// move the element. Exposed for tests of the Certified bound.
  double leverArm(int element, int joint) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace swept
