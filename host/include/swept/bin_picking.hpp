#pragma once
// A synthetic bin-picking scene after the paper's section VI-D (its scenes are proprietary): an
// open bin on the floor in front of the robot holding gearbox-housing-sized parts (a block with a
// round boss on top, the boss being what the parallel gripper grasps), the point cloud a depth
// camera above the bin sees (ray-cast: visible surfaces only), and grasp candidates whose motions
// have the paper's four-spline structure: into the bin q_start -> q_inVia -> q_grasp, out of it
// q_grasp -> q_outVia -> q_end. Conventions: swept/conventions.hpp.
#include <cstdint>
#include <vector>

#include "swept/motion.hpp"
#include "swept/robot_model.hpp"
#include "swept/scene.hpp"

namespace swept {

struct BinPickingOptions {
  int min_parts = 15, max_parts = 40;         ///< part count uniform in [min, max]
  int grasps = 35;                            ///< grasp candidates wanted (fewer if too few parts are reachable)
  Eigen::Vector3d bin_centre{0.48, 0.0, 0.0}; ///< centre of the bin's floor, on the ground (m)
  Eigen::Vector3d bin_inner{0.50, 0.40, 0.25};///< inner length, width, wall height (m)
  double wall = 0.01;                         ///< wall and floor thickness (m)
  Eigen::Vector3d part_body{0.10, 0.07, 0.05};///< the housing block (m)
  double boss_radius = 0.02, boss_height = 0.025;
  double camera_height = 1.3;                 ///< pinhole camera above the bin centre, looking down (m)
  int camera_width = 128, camera_height_px = 96;
  double camera_fov_x = 0.5;                  ///< horizontal field of view (rad)
  double via_height = 0.12;                   ///< q_inVia: the tcp this far above the grasp (m)
  double out_via_height = 0.15;               ///< q_outVia: this far above, nudged toward the bin centre
  double above_bin = 0.55;                    ///< q_start and q_end: tcp height above the floor (m)
};

struct GraspCandidate {
  int part = -1;          ///< index of the grasped part
  Pose X_WT;              ///< the tcp pose at the grasp
  Motion into_bin;        ///< CompositeMotion{Spline{q_start, q_inVia}, Spline{q_inVia, q_grasp}}
  Motion out_of_bin;      ///< CompositeMotion{Spline{q_grasp, q_outVia}, Spline{q_outVia, q_end}}
};

struct BinPicking {
  Scene scene;            ///< bin walls and part blocks as solid boxes, bosses as convex meshes, the camera's cloud
  std::vector<GraspCandidate> grasps;
  Eigen::VectorXd q_start, q_end;
  int parts = 0;
  uint64_t seed = 0;
};

/// Deterministic in `seed`. `robot` must have links "tcp" (the grasp frame, z the approach
/// direction) and be able to reach into the bin; grasps whose IK or splines fail are skipped.
/// Throws std::invalid_argument for options out of range or a robot without a "tcp" link, and
/// std::runtime_error when q_start or q_end cannot be reached.
BinPicking makeBinPicking(const RobotModel& robot, uint64_t seed, const BinPickingOptions& options = {});

/// First hit of the ray p + t d (t > 0) on `mesh` placed by X_WM, or a negative value. Exposed for
/// tests. Moller-Trumbore per triangle.
double rayCast(const TriangleMesh& mesh, const Pose& X_WM, const Eigen::Vector3d& p_W, const Eigen::Vector3d& d_W);

}  // namespace swept
