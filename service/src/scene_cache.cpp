#include "scene_cache.hpp"

#include "request_errors.hpp"
#include "swept/error.hpp"
#include "swept/exact_checker.hpp"

#include <cmath>
#include <sstream>
#include <stdexcept>

namespace swept::service {

namespace {
std::string str(double v) {
  std::ostringstream os;
  os.precision(17);
  os << v;
  return os.str();
}

void requireFinite(double v, const std::string& what) {
  if (!std::isfinite(v)) throw std::invalid_argument(what + ": expected a finite value, got " + str(v));
}

// Coordinates the exact checker represents faithfully (ExactLimits::kMaxCoordinate).
void requireInExtent(double v, const std::string& what) {
  requireFinite(v, what);
  if (!(std::abs(v) <= ExactLimits::kMaxCoordinate)) {
    throw std::invalid_argument(what + ": expected a coordinate within +-" + numberText(ExactLimits::kMaxCoordinate) + " m, got " +
                                str(v));
  }
}

void validatePose(const WirePose& p, const std::string& what) {
  for (int i = 0; i < 3; ++i) requireInExtent(p.position[i], what + " position[" + std::to_string(i) + "]");
  double n2 = 0;
  for (int i = 0; i < 4; ++i) {
    requireFinite(p.orientation[i], what + " orientation[" + std::to_string(i) + "]");
    n2 += p.orientation[i] * p.orientation[i];
  }
  // A quaternion typed with 6-digit precision has a norm within ~1e-6 of 1; farther off is a bug.
  if (std::abs(std::sqrt(n2) - 1.0) > 1e-3) {
    throw std::invalid_argument(what + " orientation: expected a unit quaternion (x, y, z, w), got norm " +
                                str(std::sqrt(n2)));
  }
}

}  // namespace

std::shared_ptr<ServiceScene> buildScene(const SceneSpec& spec, const Limits& limits, double witness_cell) {
  auto scene = std::make_shared<ServiceScene>();
  const size_t values = spec.points.size();
  if (values == 0) throw std::invalid_argument("scene points: expected at least 1 point, got an empty cloud");
  if (values % 3 != 0) {
    throw std::invalid_argument("scene points: expected x, y, z per point (a multiple of 3 values), got " +
                                std::to_string(values) + " values");
  }
  const size_t n = values / 3;
  if (n > limits.points_per_scene) {
    throw LimitError("scene points: expected at most " + std::to_string(limits.points_per_scene) +
                     " points (limits.points_per_scene), got " + std::to_string(n));
  }
  for (size_t i = 0; i < values; ++i) {
    requireInExtent(spec.points[i], "scene point " + std::to_string(i / 3) + " coordinate " + std::to_string(i % 3));
  }
  scene->cloud = Eigen::Map<const PointCloud>(spec.points.data(), static_cast<Eigen::Index>(n), 3);
  uint64_t bytes = values * sizeof(float);
  scene->index = CloudIndex::build(scene->cloud);
  // Its sorted copy of the points, a cell and an order entry per point, a ball and a start per cell.
  bytes += n * (3 * sizeof(float) + 2 * sizeof(int32_t)) + static_cast<uint64_t>(scene->index.cells()) * (4 * sizeof(float) + sizeof(int32_t));
  if (witness_cell > 0) {
    auto grid = CollisionWitness::Grid::build(scene->cloud, witness_cell, int64_t{1} << 24);
    if (grid.cell() == witness_cell) {
      bytes += grid.bytes();
      scene->witness_grid = std::move(grid);
    }
  }
  for (size_t b = 0; b < spec.boxes.size(); ++b) {
    const std::string what = "scene box " + std::to_string(b);
    validatePose(spec.boxes[b].X_WG, what);
    for (int i = 0; i < 3; ++i) {
      const double s = spec.boxes[b].size[i];
      if (!std::isfinite(s) || !(s >= ExactLimits::kMinBoxSide && s <= ExactLimits::kMaxBoxSide)) {
        throw std::invalid_argument(what + " size[" + std::to_string(i) + "]: expected a finite length of " +
                                    numberText(ExactLimits::kMinBoxSide) + " .. " + numberText(ExactLimits::kMaxBoxSide) + " m, got " + str(s));
      }
    }
    bytes += sizeof(SceneBoxSpec);
  }
  for (size_t k = 0; k < spec.meshes.size(); ++k) {
    const auto& m = spec.meshes[k];
    const std::string what = "scene mesh " + std::to_string(k);
    validatePose(m.X_WG, what);
    if (m.vertices.empty() || m.vertices.size() % 3 != 0) {
      throw std::invalid_argument(what + " vertices: expected x, y, z per vertex (a non-zero multiple of 3 values), got " +
                                  std::to_string(m.vertices.size()));
    }
    if (m.triangles.empty() || m.triangles.size() % 3 != 0) {
      throw std::invalid_argument(what + " triangles: expected three indices per triangle (a non-zero multiple of 3), got " +
                                  std::to_string(m.triangles.size()));
    }
    for (size_t i = 0; i < m.vertices.size(); ++i) {
      requireInExtent(m.vertices[i], what + " vertex " + std::to_string(i / 3) + " coordinate " + std::to_string(i % 3));
    }
    const size_t nv = m.vertices.size() / 3;
    for (size_t i = 0; i < m.triangles.size(); ++i) {
      if (m.triangles[i] >= nv) {
        throw std::invalid_argument(what + " triangle " + std::to_string(i / 3) + ": expected vertex indices < " +
                                    std::to_string(nv) + ", got " + std::to_string(m.triangles[i]));
      }
    }
    bytes += (m.vertices.size() + m.triangles.size()) * 4;
  }
  if (spec.cloud_for_exact) {
    // The octree must hold every point at this leaf (octomap drops the others silently).
    const std::string problem = octreeLeafProblem(scene->cloud, spec.cloud_resolution, "scene cloud_resolution");
    if (!problem.empty()) throw std::invalid_argument(problem);
  }
  scene->boxes = spec.boxes;
  scene->meshes = spec.meshes;
  scene->cloud_for_exact = spec.cloud_for_exact;
  scene->cloud_resolution = spec.cloud_resolution;
  scene->bytes = bytes;
  return scene;
}


Status SceneCache::put(const std::string& client, const std::string& id, std::shared_ptr<const ServiceScene> scene,
                       bool replace) {
  std::lock_guard lock(mutex_);
  const Key key{client, id};
  auto it = scenes_.find(key);
  if (it != scenes_.end() && !replace) {
    return {StatusCode::AlreadyExists, "scene '" + id + "' is already cached; send REPLACE to replace it"};
  }
  const uint64_t freed = it != scenes_.end() ? it->second->bytes : 0;
  const uint32_t count_after = static_cast<uint32_t>(scenes_.size()) + (it == scenes_.end() ? 1 : 0);
  if (count_after > max_scenes_) {
    return {StatusCode::ResourceExhausted, "scene '" + id + "': the cache holds its limit of " + std::to_string(max_scenes_) +
                                               " scenes (all clients); drop one first"};
  }
  if (bytes_ - freed + scene->bytes > max_bytes_) {
    return {StatusCode::ResourceExhausted, "scene '" + id + "' needs " + std::to_string(scene->bytes) + " bytes; the cache holds " +
                                               std::to_string(bytes_ - freed) + " of its limit of " +
                                               std::to_string(max_bytes_) + " bytes (all clients); drop a scene first"};
  }
  bytes_ = bytes_ - freed + scene->bytes;
  if (it != scenes_.end()) {
    it->second = std::move(scene);
  } else {
    scenes_.emplace(key, std::move(scene));
  }
  return {};
}

Status SceneCache::drop(const std::string& client, const std::string& id) {
  std::lock_guard lock(mutex_);
  auto it = scenes_.find({client, id});
  if (it == scenes_.end()) {
    return {StatusCode::NotFound, "scene '" + id + "' is not cached for this client"};
  }
  bytes_ -= it->second->bytes;
  scenes_.erase(it);
  return {};
}

std::shared_ptr<const ServiceScene> SceneCache::find(const std::string& client, const std::string& id) const {
  std::lock_guard lock(mutex_);
  auto it = scenes_.find({client, id});
  return it == scenes_.end() ? nullptr : it->second;
}

std::string SceneCache::idsOf(const std::string& client) const {
  std::lock_guard lock(mutex_);
  std::string list;
  for (auto it = scenes_.lower_bound({client, ""}); it != scenes_.end() && it->first.first == client; ++it) {
    list += (list.empty() ? "" : ", ") + it->first.second;
  }
  return list.empty() ? "none" : list;
}

uint32_t SceneCache::countOf(const std::string& client) const {
  std::lock_guard lock(mutex_);
  uint32_t n = 0;
  for (auto it = scenes_.lower_bound({client, ""}); it != scenes_.end() && it->first.first == client; ++it) ++n;
  return n;
}

uint32_t SceneCache::count() const {
  std::lock_guard lock(mutex_);
  return static_cast<uint32_t>(scenes_.size());
}

uint64_t SceneCache::bytes() const {
  std::lock_guard lock(mutex_);
  return bytes_;
}

}  // namespace swept::service
