// Convex hulls through qhull (the field's standard implementation, libqhull_r), returned as a
// closed, outward-oriented triangle mesh.
#include <cstdio>
#include <stdexcept>
#include <unordered_map>

extern "C" {
#include <libqhull_r/qhull_ra.h>
}

#include "swept/geometry.hpp"

namespace swept {

TriangleMesh convexHull(const std::vector<Eigen::Vector3d>& points, const std::string& source) {
  if (points.size() < 4) {
    throw std::invalid_argument("convexHull(" + source + "): expected at least 4 points, got " +
                                std::to_string(points.size()));
  }
  std::vector<coordT> coords;
  coords.reserve(points.size() * 3);
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (const auto& p : points) {
    coords.insert(coords.end(), {p.x(), p.y(), p.z()});
    centroid += p;
  }
  centroid /= static_cast<double>(points.size());

  qhT qh_storage;
  qhT* qh = &qh_storage;
  QHULL_LIB_CHECK
  qh_zero(qh, stderr);
  // Qt: triangulated output; no output to files.
  char flags[] = "qhull Qt";
  FILE* sink = std::fopen("/dev/null", "w");
  const int status = qh_new_qhull(qh, 3, static_cast<int>(points.size()), coords.data(), False, flags, nullptr, sink);
  TriangleMesh mesh;
  mesh.source = source;
  if (status == 0) {
    std::unordered_map<int, int> remap;
    auto vertexIndex = [&](vertexT* v) {
      const int id = qh_pointid(qh, v->point);
      auto [it, inserted] = remap.emplace(id, static_cast<int>(mesh.vertices.size()));
      if (inserted) mesh.vertices.push_back(points[id]);
      return it->second;
    };
    facetT* facet;
    FORALLfacets {
      if (facet->upperdelaunay) continue;
      vertexT** vp = reinterpret_cast<vertexT**>(facet->vertices->e);
      Eigen::Vector3i tri(vertexIndex(vp[0]), vertexIndex(vp[1]), vertexIndex(vp[2]));
      const Eigen::Vector3d& a = mesh.vertices[tri[0]];
      const Eigen::Vector3d& b = mesh.vertices[tri[1]];
      const Eigen::Vector3d& c = mesh.vertices[tri[2]];
      // Orient counter-clockwise seen from outside: the normal points away from the centroid.
      if ((b - a).cross(c - a).dot(a - centroid) < 0) std::swap(tri[1], tri[2]);
      mesh.triangles.push_back(tri);
    }
  }
  qh_freeqhull(qh, !qh_ALL);
  int curlong = 0, totlong = 0;
  qh_memfreeshort(qh, &curlong, &totlong);
  std::fclose(sink);
  if (status != 0) {
    throw std::invalid_argument("convexHull(" + source + "): qhull failed (status " + std::to_string(status) +
                                "); the points must span three dimensions");
  }
  return mesh;
}

}  // namespace swept
