#pragma once
// Exact signed distance from a point to one collision shape, expressed in the shape's frame G
// (p_GQ). Positive outside, negative inside, metres (swept/conventions.hpp).
//  - Box, Cylinder, Sphere: closed forms, exact to rounding.
//  - TriangleMesh: MeshSdf, exact point-to-triangle distance found through an AABB tree; the sign
//    comes from the angle-weighted pseudonormal of the closest feature (Baerentzen & Aanaes 2005),
//    which is exact for closed, consistently oriented meshes. The tree's leaves hold 16
//    triangles each, measured at once in float SIMD, and the few that may be nearest again in
//    double, so the value is the double search's. Up to 1,024 leaves (16,384 triangles, a robot
//    link's CAD mesh), all leaf boxes are tested at once instead of descending the tree. A coarse
//    grid of exact signed distances at its nodes, with each node's tightest convex-hull facet
//    (built once), gives a certified lower bound in a few nanoseconds, so callers that only need
//    "not below c" (SweptSdf's culling) skip the search, and the search itself starts from the
//    grid's upper bound instead of from infinity.
#include <cmath>
#include <memory>
#include <vector>

#include <Eigen/Core>

#include "swept/geometry.hpp"

namespace swept {

double signedDistance(const Box& box, const Eigen::Vector3d& p_GQ);
double signedDistance(const Cylinder& cylinder, const Eigen::Vector3d& p_GQ);
double signedDistance(const Sphere& sphere, const Eigen::Vector3d& p_GQ);

/// Closest point on triangle (a, b, c) to p (Ericson, Real-Time Collision Detection 5.1.5).
/// `feature` tells where it lies: 0..2 vertex a, b, c; 3..5 edge ab, bc, ca; 6 the interior.
Eigen::Vector3d closestPointOnTriangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                                       const Eigen::Vector3d& c, int* feature = nullptr);

/// Signed distance to a closed triangle mesh. Immutable after construction; safe to share between
/// threads. Hand-written rather than taken from a library: FCL reports no depth for meshes
/// (PLATFORM.md) and libigl is not packaged in Debian 12.
class MeshSdf {
 public:
  /// Throws std::invalid_argument when the mesh is not closed (every edge shared by exactly two
  /// oppositely oriented triangles): the sign would be meaningless.
  explicit MeshSdf(MeshPtr mesh);
  ~MeshSdf();
  MeshSdf(MeshSdf&&) noexcept;
  MeshSdf& operator=(MeshSdf&&) noexcept;

  double signedDistance(const Eigen::Vector3d& p_GQ) const;
  /// The signed distance when it may be below `cutoff`; otherwise, with *exact set to false, a
  /// certified lower bound of it that is >= cutoff (no tree search). *exact is true when the value
  /// returned is the signed distance itself.
  double signedDistance(const Eigen::Vector3d& p_GQ, double cutoff, bool* exact) const;
  /// A certified lower bound of signedDistance(p_GQ), the largest of: from the grid,
  /// sd(p) >= g(n) - |p - n| at the nearest node n (the signed distance is 1-Lipschitz), and
  /// beyond the grid's box |p - c|, c the box point nearest to p (the mesh lies inside); the plane
  /// of the convex-hull facet recorded at n as farthest below it (the mesh lies below each); and
  /// beyond the box, the far field: |p - c|^2 + g(c)^2 <= sd(p)^2, a 128-plane polytope around the
  /// mesh; beyond 20 cm of the box, the distance to a hull vertex proven p's nearest hull point
  /// (the support bound, where one is); then a few hull facets picked by p's direction from the
  /// centre. Never more than about 1.8 grid spacings (gridSpacing()) below the truth near the
  /// mesh; within a hair of it where the nearest point is on a flat face of the hull, or far off
  /// at a hull vertex. The far field is only taken while the bound is below `enough` (a
  /// centimetre above it, for its first two stages): a caller that only asks whether the
  /// distance reaches `enough` pays for no more.
  double lowerBound(const Eigen::Vector3d& p_GQ, double enough = HUGE_VAL) const;
  /// The node spacing of the lower-bound grid (m).
  double gridSpacing() const;
  /// The distance from p to the nearest triangle of the tree leaves that hold the nearest
  /// triangles of p's grid cell's corners (1 to 3 leaves of 16, at once). Every triangle bounds
  /// the unsigned distance from above, so -u <= signedDistance(p) <= u; near the mesh that
  /// triangle is nearly always p's own nearest, and then -u is exact inside.
  double seedBound(const Eigen::Vector3d& p_GQ) const;
  /// As seedBound, also giving the triangle that attains it (an opaque index for
  /// signedDistanceFrom).
  double seedBound(const Eigen::Vector3d& p_GQ, int* triangle) const;
  /// signedDistance(p_GQ), the search started from `triangle` (from seedBound at the same point;
  /// -1 or any index out of range: the grid node's, as signedDistance): the tree then only has to
  /// confirm a triangle that is nearly always the nearest.
  double signedDistanceFrom(const Eigen::Vector3d& p_GQ, int triangle) const;
  /// As above, the search also started from *hint where that triangle is nearer (the one found
  /// for a nearby point: beyond the grid's box, where the box node's triangle is seldom p's
  /// nearest, that is what keeps the search short); *hint is then set to the triangle found
  /// nearest (an opaque index, -1 for none). The value is the same from any start.
  double signedDistanceFrom(const Eigen::Vector3d& p_GQ, int triangle, int* hint) const;
  /// The distance from p to one triangle, by the opaque index of the calls above: like seedBound,
  /// an upper bound of |signedDistance(p)| (SweptSdf tries the last seed triangle alone first).
  double triangleDistance(const Eigen::Vector3d& p_GQ, int triangle) const;
  /// Unsigned distance, stopping early: returns a value >= `upper` as soon as the distance is
  /// known to be at least `upper` (for callers that only need to know "farther than").
  double distance(const Eigen::Vector3d& p_GQ, double upper = 1e300) const;
  const TriangleMesh& mesh() const;

 private:
  friend class MeshSdfGroup;
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// The lower bounds of up to kMax meshes given in one frame, at one point, taken side by side (the
/// grid part in vectors, a lane a mesh): what SweptSdf asks of a link made of meshes at every
/// sample. (kr6r900_mesh's swept-gen, 8 motions: 5.32-5.34 s one call a mesh, 5.23-5.27 s so.)
/// Keeps pointers to the meshes, which must outlive it.
class MeshSdfGroup {
 public:
  static constexpr int kMax = 4;
  MeshSdfGroup() = default;
  /// Throws std::invalid_argument for no mesh, more than kMax, or a null pointer.
  explicit MeshSdfGroup(const std::vector<const MeshSdf*>& meshes);
  int size() const { return n_; }
  /// out[i] = the i-th mesh's lowerBound(p_GQ, enough), for i < size(): the same stages and the
  /// same certificate (it may differ from the single call by rounding: a relative 1e-14, below
  /// 1e-12 m within 100 m).
  /// `vertices` (size() of them, or null): per mesh, the hull vertex its far field's support
  /// bound starts from (-1: the nearest group's) and, on return, where it ended; a caller asking
  /// again for a nearby point (SweptSdf's query, at the next sample) passes them back.
  /// `exact` (size() of them, or null): per mesh, set to true where out[i] is that mesh's signed
  /// distance itself, less rounding and the slack of qhull's hull (together under 1 um, never
  /// above the distance): far off, where the support bound proves a hull vertex, a vertex of the
  /// mesh, p's nearest hull point; false elsewhere. out[i] is then that distance rather than the
  /// bound of the single call.
  void lowerBounds(const Eigen::Vector3d& p_GQ, double enough, double* out, int* vertices = nullptr,
                   bool* exact = nullptr) const;

 private:
  int n_ = 0;
  const MeshSdf* meshes_[kMax] = {};
  // Per lane (unused lanes repeat the last mesh): the grid's origin in node units (origin / h),
  // spacing, last node index per axis and node strides.
  alignas(32) double origin_h_[3][kMax] = {};
  alignas(32) double h_[kMax] = {}, inv_h_[kMax] = {};
  alignas(32) double last_[3][kMax] = {};  // dims - 1 per axis
  alignas(32) double stride_y_[kMax] = {}, stride_z_[kMax] = {};
};

/// A sphere (centre in G, radius) holding the whole shape; cheap (no MeshSdf is built).
struct BoundingSphere {
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  double radius = 0;
};
BoundingSphere boundingSphere(const Shape& shape);

/// A shape made ready for repeated distance queries (a mesh gets its MeshSdf built once).
class ShapeSdf {
 public:
  explicit ShapeSdf(const Shape& shape);
  double signedDistance(const Eigen::Vector3d& p_GQ) const;
  /// Centre (in G) and radius of a sphere holding the whole shape.
  const Eigen::Vector3d& boundCenter() const { return bound_center_; }
  double boundRadius() const { return bound_radius_; }

 private:
  Shape shape_;
  std::shared_ptr<const MeshSdf> mesh_;
  Eigen::Vector3d bound_center_ = Eigen::Vector3d::Zero();
  double bound_radius_ = 0;
};

}  // namespace swept
