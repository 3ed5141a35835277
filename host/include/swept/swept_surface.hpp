#pragma once
// The swept volume's surface as a watertight triangle mesh: the zero level of SweptSdf on a grid,
// extracted by marching tetrahedra (each cube cell split into 6 tetrahedra along its main
// diagonal, the Kuhn subdivision, which neighbouring cells share face by face). Hand-written:
// the Debian packages that carry marching cubes (VTK, PCL) are far too heavy for this one use, and
// tetrahedra need no 256-case table and have no ambiguous faces, so the mesh is closed by
// construction. Only cells that can hold the surface are visited: an octree over the grid drops
// any cube whose centre is farther from the surface than its half diagonal (the field is
// 1-Lipschitz). The same extraction runs on any field sampled on a grid (isoSurface: a network's
// SDF, an analytic one), visiting every cell since such a field need not be 1-Lipschitz.
// Conventions: swept/conventions.hpp.
#include <array>
#include <cstdint>
#include <functional>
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

/// A signed distance field sampled at the corners origin + cell * (i, j, k), i fastest.
struct SdfGrid {
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();
  double cell = 0;                 ///< m
  std::array<int, 3> corners{};    ///< corners per axis (cells + 1)
  std::vector<float> values;       ///< corners[0] * corners[1] * corners[2], metres, negative inside

  /// The grid of spacing `cell` whose corners cover `box` (its far corner may overhang by < 1 cell).
  /// `values` is left empty. Throws std::invalid_argument for a bad cell or an empty box.
  static SdfGrid covering(const Eigen::AlignedBox3d& box, double cell);
  int64_t size() const { return static_cast<int64_t>(corners[0]) * corners[1] * corners[2]; }
  int64_t index(int i, int j, int k) const { return (static_cast<int64_t>(k) * corners[1] + j) * corners[0] + i; }
  Eigen::Vector3d point(int i, int j, int k) const { return origin + cell * Eigen::Vector3d(i, j, k); }
  /// Raises negative values on the outermost layer of corners to 0 (outside, by the convention
  /// that 0 is not inside the mesh), so the extracted surface is closed: a volume the grid cuts
  /// is capped at the grid's faces. Returns how many values it raised. Throws
  /// std::invalid_argument when values.size() does not match the corners.
  int64_t closeAtBoundary();
};

/// The zero level of a sampled field by marching tetrahedra, as sweptSurface. Closed when no
/// corner of the outermost layer is < 0 (see SdfGrid::closeAtBoundary). Throws
/// std::invalid_argument when values.size() does not match the corners.
TriangleMesh isoSurface(const SdfGrid& grid);
/// Samples `sdf` on SdfGrid::covering(box, cell), closes it at the boundary and extracts it.
TriangleMesh isoSurface(const std::function<double(const Eigen::Vector3d&)>& sdf, const Eigen::AlignedBox3d& box,
                        double cell);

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
