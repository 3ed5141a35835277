#include "exact_service.hpp"

#include <algorithm>
#include <stdexcept>

#include "scene_cache.hpp"
#include "swept/scene.hpp"

namespace swept::service {

const SceneCheckers::Checker* SceneCheckers::forRobot(const RobotModel* robot) const {
  for (const auto& c : checkers) {
    if (c->robot == robot) return c.get();
  }
  return nullptr;
}

ExactCheckerOptions checkerOptions(const ExactConfig& config) {
  ExactCheckerOptions o;
  o.robot_geometry = config.robot_geometry == "convex" ? CollisionVariant::Convex : CollisionVariant::Detailed;
  o.steps = config.steps;
  return o;
}

std::string describeExact(const ExactConfig& config) {
  return "fcl " + config.mode + " (" + std::to_string(config.steps) + " steps), " + config.robot_geometry + " robot";
}

namespace {
Pose poseOf(const WirePose& p) {
  Pose X = Pose::Identity();
  X.translation() = Eigen::Vector3d(p.position[0], p.position[1], p.position[2]);
  // Normalized: buildScene accepted quaternions within 1e-3 of unit length.
  X.linear() = Eigen::Quaterniond(p.orientation[3], p.orientation[0], p.orientation[1], p.orientation[2])
                   .normalized()
                   .toRotationMatrix();
  return X;
}
}  // namespace

std::shared_ptr<SceneCheckers> buildCheckers(const ServiceScene& scene, const std::vector<const RobotModel*>& robots,
                                             const ExactConfig& config) {
  const bool obstacles = !scene.boxes.empty() || !scene.meshes.empty();
  if (!obstacles && !scene.cloud_for_exact) return nullptr;
  if (obstacles && scene.cloud_for_exact) {
    throw std::invalid_argument("scene: expected boxes/meshes or cloud_for_exact for the exact checker, got both");
  }
  Scene exact_scene;
  uint64_t bytes = 0;
  for (const auto& b : scene.boxes) exact_scene.boxes.push_back({poseOf(b.X_WG), {b.size[0], b.size[1], b.size[2]}});
  for (size_t k = 0; k < scene.meshes.size(); ++k) {
    const auto& m = scene.meshes[k];
    auto mesh = std::make_shared<TriangleMesh>();
    for (size_t i = 0; i + 2 < m.vertices.size(); i += 3) mesh->vertices.emplace_back(m.vertices[i], m.vertices[i + 1], m.vertices[i + 2]);
    for (size_t i = 0; i + 2 < m.triangles.size(); i += 3) {
      mesh->triangles.emplace_back(static_cast<int>(m.triangles[i]), static_cast<int>(m.triangles[i + 1]),
                                   static_cast<int>(m.triangles[i + 2]));
    }
    mesh->source = "uploaded mesh " + std::to_string(k);
    // FCL's BVH keeps vertices, triangles and about two bounding volumes per triangle.
    bytes += mesh->vertices.size() * 24 + mesh->triangles.size() * (12 + 2 * 64);
    exact_scene.meshes.push_back({mesh, poseOf(m.X_WG), mesh->source});
  }
  exact_scene.points = scene.cloud;
  exact_scene.description = "uploaded";
  ExactCheckerOptions options = checkerOptions(config);
  if (scene.cloud_for_exact) {
    options.scene_geometry = SceneGeometry::PointCloud;
    options.octree_resolution = scene.cloud_resolution;
  }
  auto checkers = std::make_shared<SceneCheckers>();
  for (const RobotModel* robot : robots) {
    if (checkers->forRobot(robot)) continue;
    auto c = std::make_unique<SceneCheckers::Checker>();
    c->robot = robot;
    c->checker = std::make_unique<ExactChecker>(*robot, exact_scene, options);
    // The octree's own count: a fine leaf costs up to 16 nodes per point, not a fixed share.
    checkers->bytes_estimate += bytes + c->checker->octreeBytes();
    checkers->checkers.push_back(std::move(c));
  }
  return checkers;
}

}  // namespace swept::service
