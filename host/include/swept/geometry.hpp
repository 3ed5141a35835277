#pragma once
// Collision shapes as plain data. Every shape is expressed in its own frame G; where it sits on a
// link is the pose X_LG of the CollisionElement that holds it. Conventions: swept/conventions.hpp.
#include <memory>
#include <string>
#include <variant>
#include <vector>

#include <Eigen/Core>

#include "swept/conventions.hpp"

namespace swept {

/// Axis-aligned box centred at the origin of G; `size` holds the full side lengths (metres).
struct Box {
  Eigen::Vector3d size;
};

/// Cylinder centred at the origin of G, its axis along G's z; `length` is the full length.
struct Cylinder {
  double radius;
  double length;
};

/// Sphere centred at the origin of G.
struct Sphere {
  double radius;
};

/// Triangle mesh in G (scale already applied). Triangles index `vertices`, counter-clockwise seen
/// from outside for a closed mesh.
struct TriangleMesh {
  std::vector<Eigen::Vector3d> vertices;
  std::vector<Eigen::Vector3i> triangles;
  std::string source;  ///< the file it came from, or a description of how it was made

  /// True when every edge is shared by exactly two triangles with opposite orientation.
  bool isClosed() const;
};

/// Meshes are shared between the detailed variant, caches and checkers; they are immutable.
using MeshPtr = std::shared_ptr<const TriangleMesh>;

using Shape = std::variant<Box, Cylinder, Sphere, MeshPtr>;

/// One piece of a link's collision geometry.
struct CollisionElement {
  Shape shape;
  Pose X_LG = Pose::Identity();  ///< the shape's frame G in the link frame L
  std::string name;              ///< URDF collision name, or "<link>/<index>"
};

/// A box as a closed triangle mesh (12 triangles, counter-clockwise seen from outside), centred at
/// the origin like Box.
TriangleMesh boxMesh(const Eigen::Vector3d& size);

/// Human-readable one-line description of a shape ("box 0.1x0.2x0.3", "mesh link1.stl (812 tris)").
std::string describe(const Shape& shape);

/// Points on the surface of a shape, expressed in G, no farther apart than about `spacing`
/// (a mesh gives its vertices). With `circumscribed`, curved surfaces are sampled on a slightly
/// larger radius so that the convex hull of the samples contains the shape: that is how the convex
/// collision variant stays conservative.
std::vector<Eigen::Vector3d> surfaceSamples(const Shape& shape, double spacing, bool circumscribed = false);

/// The convex hull of a point set as a closed triangle mesh (qhull). Throws std::invalid_argument
/// when the points span less than three dimensions.
TriangleMesh convexHull(const std::vector<Eigen::Vector3d>& points, const std::string& source);

/// An oriented box holding a point set: its frame B (centre and axes) in the points' frame M, and
/// its full side lengths, as Box.
struct OrientedBox {
  Pose X_MB = Pose::Identity();
  Eigen::Vector3d size = Eigen::Vector3d::Zero();
};

/// A tight oriented box around the vertices of `hull` (a convex hull, convexHull; any mesh works,
/// the facets only propose axes): every vertex lies inside it. Throws std::invalid_argument for a
/// mesh without vertices.
OrientedBox orientedBoundingBox(const TriangleMesh& hull);

}  // namespace swept
