#include <cmath>
#include <stdexcept>
#include <string>

#include "swept/scene.hpp"

namespace swept {

namespace {

bool finitePose(const Pose& X) { return X.matrix().allFinite(); }

}  // namespace

void Scene::validate() const {
  for (size_t i = 0; i < boxes.size(); ++i) {
    const auto& b = boxes[i];
    if (!b.size.allFinite() || (b.size.array() <= 0).any())
      throw std::invalid_argument("Scene: box " + std::to_string(i) +
                                  " needs three finite sides > 0 m, got " + std::to_string(b.size.x()) + " x " +
                                  std::to_string(b.size.y()) + " x " + std::to_string(b.size.z()));
    if (!finitePose(b.X_WB)) throw std::invalid_argument("Scene: box " + std::to_string(i) + " has a non-finite pose");
  }
  for (size_t i = 0; i < meshes.size(); ++i) {
    const auto& m = meshes[i];
    const std::string which = "Scene: mesh " + std::to_string(i) + (m.name.empty() ? "" : " (" + m.name + ")");
    if (!m.mesh) throw std::invalid_argument(which + " is null, expected a mesh");
    if (m.mesh->triangles.empty()) throw std::invalid_argument(which + " has no triangles");
    const int n = static_cast<int>(m.mesh->vertices.size());
    for (const auto& t : m.mesh->triangles)
      if ((t.array() < 0).any() || (t.array() >= n).any())
        throw std::invalid_argument(which + ": a triangle indexes a vertex outside [0, " + std::to_string(n) + ")");
    for (const auto& v : m.mesh->vertices)
      if (!v.allFinite()) throw std::invalid_argument(which + " has a non-finite vertex");
    if (!finitePose(m.X_WM)) throw std::invalid_argument(which + " has a non-finite pose");
  }
  for (Eigen::Index r = 0; r < points.rows(); ++r)
    if (!points.row(r).allFinite())
      throw std::invalid_argument("Scene: point " + std::to_string(r) + " is not finite");
}

bool isConvexSolid(const TriangleMesh& mesh, double tolerance) {
  if (mesh.triangles.size() < 4 || !mesh.isClosed()) return false;
  for (const auto& t : mesh.triangles) {
    const Eigen::Vector3d& a = mesh.vertices[t[0]];
    const Eigen::Vector3d n = (mesh.vertices[t[1]] - a).cross(mesh.vertices[t[2]] - a);
    const double len = n.norm();
    if (len == 0) continue;  // a degenerate triangle bounds nothing
    const Eigen::Vector3d unit = n / len;
    for (const auto& v : mesh.vertices)
      if (unit.dot(v - a) > tolerance) return false;
  }
  return true;
}

}  // namespace swept
