#pragma once
// SceneCache: the scenes clients uploaded, keyed by (client id, scene id) so that one client can
// neither see, replace nor drop another's. Bounded in count and bytes over all clients; a scene
// that does not fit is refused (RESOURCE_EXHAUSTED) rather than evicting another client's scene,
// which would break that client's next request. Thread-safe; scenes are immutable and shared, so a
// request in progress keeps its scene even when the client replaces or drops it meanwhile.
#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <mutex>
#include <string>
#include <utility>
#include <vector>

#include "swept/evaluator.hpp"
#include "swept/collision_witness.hpp"
#include "swept/swept_bound.hpp"
#include "config.hpp"
#include "swept_client/messages.hpp"

namespace swept::service {

struct SceneCheckers;  // exact_service.hpp

struct ServiceScene {
  PointCloud cloud;  ///< the network's view, p_WQ (m)
  /// The cloud's CloudIndex, built once per upload: culling refines each motion's bound only near
  /// the cloud and culls whole cells at once (swept_bound.hpp).
  CloudIndex index;
  /// The cloud's points bucketed for collision witnesses (CollisionWitness::Grid at the default
  /// cell), built once per upload; empty when the cloud is spread so far that the grid would be
  /// coarser (FindFirstFree then searches no witness).
  std::optional<CollisionWitness::Grid> witness_grid;
  /// The exact checker's view as uploaded (points left empty: they are `cloud`).
  std::vector<SceneBoxSpec> boxes;
  std::vector<SceneMeshSpec> meshes;
  bool cloud_for_exact = false;
  double cloud_resolution = 0;
  /// FCL checkers for FindFirstFree, one per robot; null when the scene has no exact geometry.
  std::shared_ptr<SceneCheckers> exact;
  uint64_t bytes = 0;  ///< what it costs the cache (the checkers' FCL objects estimated)
};

/// Builds the cached form of an uploaded scene; throws std::invalid_argument for empty or
/// oversize clouds, non-finite values, a point count that is not a multiple of 3, bad boxes or
/// meshes (naming the element).
/// With `witness_cell` > 0 the cloud's witness grid is built at that cell too (at most 2^24 cells, a
/// block directory of at most 1 MiB; a cloud spread farther gets none).
std::shared_ptr<ServiceScene> buildScene(const SceneSpec& spec, const Limits& limits, double witness_cell = 0);


class SceneCache {
 public:
  SceneCache(uint32_t max_scenes, uint64_t max_bytes) : max_scenes_(max_scenes), max_bytes_(max_bytes) {}

  /// Stores the scene. Upload refuses an id that is cached (AlreadyExists); Replace swaps it.
  /// Refuses with ResourceExhausted when the count or byte limit would be passed.
  Status put(const std::string& client, const std::string& id, std::shared_ptr<const ServiceScene> scene, bool replace);
  Status drop(const std::string& client, const std::string& id);
  std::shared_ptr<const ServiceScene> find(const std::string& client, const std::string& id) const;
  /// "a, b, c" (or "none") for error messages.
  std::string idsOf(const std::string& client) const;
  uint32_t countOf(const std::string& client) const;
  uint32_t count() const;
  uint64_t bytes() const;
  uint64_t byteLimit() const { return max_bytes_; }

 private:
  using Key = std::pair<std::string, std::string>;
  const uint32_t max_scenes_;
  const uint64_t max_bytes_;
  mutable std::mutex mutex_;
  std::map<Key, std::shared_ptr<const ServiceScene>> scenes_;
  uint64_t bytes_ = 0;
};

}  // namespace swept::service
