// The oriented bounding box of a convex hull (OrientedBox, geometry.hpp).
#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include <Eigen/Eigenvalues>

#include "swept/geometry.hpp"

namespace swept {

// A tight oriented box around a convex hull's vertices: a box bounds a link as the hull does, but
// FCL's box support is a sign test where a polytope's is a scan of all its vertices, so GJK on it
// is several times cheaper. The box is the smallest of a few candidate frames: the mesh's own axes
// (CAD parts are modelled along them), the principal axes of the vertices, and, for each of the
// largest hull facets, its normal with the principal axes of the vertices projected onto its
// plane or with one of its edges. FCL's fit (principal axes only) degenerates on a cube; CGAL's optimal box would take GMP
// and a heavy build for this one use. Conservative by construction: every vertex's projection lies
// within the extents, grown by a relative 1e-9 so that rounding cuts nothing off.
OrientedBox orientedBoundingBox(const TriangleMesh& hull) {
  if (hull.vertices.empty()) throw std::invalid_argument("orientedBoundingBox: " + hull.source + " has no vertices");
  constexpr double kInf = std::numeric_limits<double>::infinity();
  const auto& v = hull.vertices;
  auto fit = [&](const Eigen::Matrix3d& R) {  // columns: unit axes
    Eigen::Vector3d lo = Eigen::Vector3d::Constant(kInf), hi = -lo;
    for (const auto& p : v) {
      const Eigen::Vector3d c = R.transpose() * p;
      lo = lo.cwiseMin(c);
      hi = hi.cwiseMax(c);
    }
    OrientedBox b;
    const Eigen::Vector3d grow = (hi - lo).cwiseAbs() * 1e-9 + Eigen::Vector3d::Constant(1e-12);
    b.size = hi - lo + 2 * grow;
    b.X_MB.linear() = R;
    b.X_MB.translation() = R * (0.5 * (lo + hi));
    return b;
  };
  auto frame = [](const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
    Eigen::Matrix3d R;
    R.col(0) = a.normalized();
    R.col(1) = (b - R.col(0).dot(b) * R.col(0)).normalized();
    R.col(2) = R.col(0).cross(R.col(1));
    return R;
  };
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& p : v) mean += p;
  mean /= static_cast<double>(v.size());
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (const auto& p : v) cov += (p - mean) * (p - mean).transpose();
  std::vector<Eigen::Matrix3d> candidates{Eigen::Matrix3d::Identity()};
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> pca(cov);
  candidates.push_back(frame(pca.eigenvectors().col(2), pca.eigenvectors().col(1)));
  std::vector<std::pair<double, int>> facets;  // (area, triangle)
  for (size_t t = 0; t < hull.triangles.size(); ++t) {
    const auto& f = hull.triangles[t];
    facets.emplace_back((v[f[1]] - v[f[0]]).cross(v[f[2]] - v[f[0]]).norm(), static_cast<int>(t));
  }
  std::sort(facets.begin(), facets.end(), [](const auto& a, const auto& b) { return a.first > b.first; });
  for (size_t k = 0; k < std::min<size_t>(facets.size(), 16); ++k) {
    if (!(facets[k].first > 0)) break;
    const auto& f = hull.triangles[facets[k].second];
    const Eigen::Vector3d n = (v[f[1]] - v[f[0]]).cross(v[f[2]] - v[f[0]]).normalized();
    const Eigen::Matrix3d P = Eigen::Matrix3d::Identity() - n * n.transpose();
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> plane(P * cov * P);
    candidates.push_back(frame(n, plane.eigenvectors().col(2)));
    // The facet's edges: a box face's triangles have two edges along its sides, which principal
    // axes cannot find when the vertices spread evenly (a cube, a square plate).
    for (int e = 0; e < 3; ++e) candidates.push_back(frame(n, v[f[(e + 1) % 3]] - v[f[e]]));
  }
  OrientedBox best;
  double volume = kInf;
  for (const auto& R : candidates) {
    if (!R.allFinite() || std::abs(R.determinant() - 1) > 1e-6) continue;
    const OrientedBox b = fit(R);
    if (b.size.prod() < volume) {
      volume = b.size.prod();
      best = b;
    }
  }
  return best;
}

}  // namespace swept
