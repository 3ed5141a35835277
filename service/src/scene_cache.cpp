#include "scene_cache.hpp"

namespace swept::service {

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
