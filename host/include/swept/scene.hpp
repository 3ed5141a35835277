#pragma once
// Scene: the environment a motion is checked against, as plain data. The exact checker reads the
// obstacles (solid boxes and triangle meshes) or, on request, the point cloud; the network reads
// the point cloud. Conventions: swept/conventions.hpp (metres, poses X_WB, points p_WQ).
#include <string>
#include <vector>

#include "swept/conventions.hpp"
#include "swept/evaluator.hpp"
#include "swept/geometry.hpp"

namespace swept {

/// A solid box of full side lengths `size`, its centre and axes given by X_WB.
struct BoxObstacle {
  Pose X_WB = Pose::Identity();
  Eigen::Vector3d size = Eigen::Vector3d::Zero();
};

/// A triangle mesh placed by X_WM. A closed convex mesh is treated as the solid it bounds; any
/// other mesh is a surface only (FCL's BVH semantics: a body wholly inside it is not in contact).
struct MeshObstacle {
  MeshPtr mesh;
  Pose X_WM = Pose::Identity();
  std::string name;
};

struct Scene {
  std::vector<BoxObstacle> boxes;
  std::vector<MeshObstacle> meshes;
  PointCloud points;        ///< p_WQ, what a sensor sees and what the network is given
  std::string description;  ///< how the scene was made (generator, seed), for logs and tables

  /// Throws std::invalid_argument naming the first bad element: a box with a side <= 0 or not
  /// finite, a null or empty mesh, a mesh index out of range, a non-finite point or pose.
  void validate() const;
};

/// True when `mesh` is closed and every vertex lies on the inner side (within `tolerance`, metres)
/// of every triangle's plane: the mesh bounds a convex solid.
bool isConvexSolid(const TriangleMesh& mesh, double tolerance = 1e-9);

}  // namespace swept
