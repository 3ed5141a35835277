#pragma once
// The swept volume's surface as a watertight triangle mesh: the zero level of SweptSdf on a grid,
// extracted by marching tetrahedra (each cube cell split into 6 tetrahedra along its main
// diagonal, the Kuhn subdivision, which neighbouring cells share face by face). Hand-written:
// the Debian packages that carry marching cubes (VTK, PCL) are far too heavy for this one use, and
// tetrahedra need no 256-case table and have no ambiguous faces, so the mesh is closed by
// construction. Only cells that can hold the surface are visited: an octree over the grid drops
// any cube whose centre is farther from the surface than its half diagonal (the field is
// 1-Lipschitz). Conventions: swept/conventions.hpp.
#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "swept/geometry.hpp"
#include "swept/swept_sdf.hpp"

namespace swept {

struct SurfaceOptions {
  double cell = 0.01;        ///< grid spacing (m)
  double tolerance = 1e-3;   ///< SDF tolerance used for the grid values (m)
};

/// Throws std::invalid_argument for a cell or tolerance that is not > 0 or an empty sweep.
/// Single-threaded and deterministic.
TriangleMesh sweptSurface(const SweptSdf::Sweep& sweep, const SurfaceOptions& options = {});

/// Total area of a mesh's triangles (m^2).
double surfaceArea(const TriangleMesh& mesh);

/// Draws `count` points uniformly by area on the mesh. `uniform01` returns doubles in [0, 1);
/// it is called exactly 3 times per point, so a caller's random stream stays reproducible.
/// Throws std::invalid_argument for a mesh without area when count > 0.
template <class Uniform01>
std::vector<Eigen::Vector3d> sampleSurface(const TriangleMesh& mesh, int64_t count, Uniform01&& uniform01);

/// The cumulative triangle areas sampleSurface draws from (exposed for sampleSurface only).
std::vector<double> cumulativeAreas(const TriangleMesh& mesh);
Eigen::Vector3d pointOnMesh(const TriangleMesh& mesh, const std::vector<double>& cumulative, double u_triangle,
                            double u1, double u2);

template <class Uniform01>
std::vector<Eigen::Vector3d> sampleSurface(const TriangleMesh& mesh, int64_t count, Uniform01&& uniform01) {
  std::vector<Eigen::Vector3d> points;
  if (count <= 0) return points;
  const std::vector<double> cumulative = cumulativeAreas(mesh);
  points.reserve(static_cast<size_t>(count));
  for (int64_t i = 0; i < count; ++i) {
    const double a = uniform01(), b = uniform01(), c = uniform01();
    points.push_back(pointOnMesh(mesh, cumulative, a, b, c));
  }
  return points;
}

}  // namespace swept
