#include <cmath>
#include <cstdio>
#include <numbers>
#include <utility>

#include "swept/geometry.hpp"

#include "mesh_edges.hpp"

namespace swept {

bool TriangleMesh::isClosed() const { return mesh_edges::closed(*this); }

TriangleMesh boxMesh(const Eigen::Vector3d& size) {
  TriangleMesh m;
  const Eigen::Vector3d h = size / 2;
  for (int i = 0; i < 8; ++i) m.vertices.emplace_back(i & 1 ? h.x() : -h.x(), i & 2 ? h.y() : -h.y(), i & 4 ? h.z() : -h.z());
  const int quads[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4}, {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  for (const auto& q : quads) {
    m.triangles.emplace_back(q[0], q[1], q[2]);
    m.triangles.emplace_back(q[0], q[2], q[3]);
  }
  m.source = "box mesh";
  return m;
}

std::string describe(const Shape& shape) {
  char buffer[256];
  if (const auto* box = std::get_if<Box>(&shape)) {
    std::snprintf(buffer, sizeof buffer, "box %.4gx%.4gx%.4g m", box->size.x(), box->size.y(), box->size.z());
  } else if (const auto* cyl = std::get_if<Cylinder>(&shape)) {
    std::snprintf(buffer, sizeof buffer, "cylinder r=%.4g l=%.4g m", cyl->radius, cyl->length);
  } else if (const auto* sphere = std::get_if<Sphere>(&shape)) {
    std::snprintf(buffer, sizeof buffer, "sphere r=%.4g m", sphere->radius);
  } else {
    const auto& mesh = std::get<MeshPtr>(shape);
    std::snprintf(buffer, sizeof buffer, "mesh %s (%zu triangles%s)", mesh->source.c_str(), mesh->triangles.size(),
                  mesh->isClosed() ? ", closed" : ", open");
  }
  return buffer;
}

namespace {

// Number of segments so that a circle of radius r has chords no longer than `spacing`.
int segmentsFor(double radius, double spacing, int minimum) {
  return std::max(minimum, static_cast<int>(std::ceil(2 * std::numbers::pi * radius / spacing)));
}

}  // namespace

std::vector<Eigen::Vector3d> surfaceSamples(const Shape& shape, double spacing, bool circumscribed) {
  std::vector<Eigen::Vector3d> points;
  if (const auto* box = std::get_if<Box>(&shape)) {
    const Eigen::Vector3d h = box->size / 2;
    const Eigen::Vector3i n = (box->size / spacing).array().ceil().cast<int>().cwiseMax(1);
    for (int i = 0; i <= n.x(); ++i)
      for (int j = 0; j <= n.y(); ++j)
        for (int k = 0; k <= n.z(); ++k) {
          const bool on_surface = i == 0 || i == n.x() || j == 0 || j == n.y() || k == 0 || k == n.z();
          if (!on_surface) continue;
          points.emplace_back(-h.x() + box->size.x() * i / n.x(), -h.y() + box->size.y() * j / n.y(),
                              -h.z() + box->size.z() * k / n.z());
        }
  } else if (const auto* cyl = std::get_if<Cylinder>(&shape)) {
    const int segments = segmentsFor(cyl->radius, spacing, 12);
    // A regular polygon with circumradius r / cos(pi / n) contains the circle of radius r.
    const double r = circumscribed ? cyl->radius / std::cos(std::numbers::pi / segments) : cyl->radius;
    const int rings = std::max(1, static_cast<int>(std::ceil(cyl->length / spacing)));
    for (int ring = 0; ring <= rings; ++ring) {
      const double z = -cyl->length / 2 + cyl->length * ring / rings;
      for (int k = 0; k < segments; ++k) {
        const double a = 2 * std::numbers::pi * k / segments;
        points.emplace_back(r * std::cos(a), r * std::sin(a), z);
      }
    }
    for (double z : {-cyl->length / 2, cyl->length / 2}) points.emplace_back(0, 0, z);
  } else if (const auto* sphere = std::get_if<Sphere>(&shape)) {
    const int segments = segmentsFor(sphere->radius, spacing, 12);
    const int stacks = std::max(6, segments / 2);
    // Samples on a latitude/longitude grid with angular step at most d: every face of their hull
    // lies within angle d of its vertices, so scaling the radius by 1 / cos(d) keeps the sphere
    // inside the hull.
    const double d = std::max(2 * std::numbers::pi / segments, std::numbers::pi / stacks);
    const double r = circumscribed ? sphere->radius / std::cos(d) : sphere->radius;
    points.emplace_back(0, 0, r);
    points.emplace_back(0, 0, -r);
    for (int i = 1; i < stacks; ++i) {
      const double polar = std::numbers::pi * i / stacks;
      for (int k = 0; k < segments; ++k) {
        const double a = 2 * std::numbers::pi * k / segments;
        points.emplace_back(r * std::sin(polar) * std::cos(a), r * std::sin(polar) * std::sin(a), r * std::cos(polar));
      }
    }
  } else {
    points = std::get<MeshPtr>(shape)->vertices;
  }
  return points;
}

}  // namespace swept
