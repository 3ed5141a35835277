#pragma once
// Small helpers over Cyclone's C API shared by the client library and sweptd: RAII for entities,
// the QoS both sides must agree on (written down in proto/swept.idl), GUID handling.
#include <array>
#include <cstdint>
#include <stdexcept>
#include <string>

#include <dds/dds.h>

namespace swept::service::dds_support {

/// Throws std::runtime_error naming the call when a Cyclone call returned an error.
inline dds_entity_t check(dds_entity_t result, const char* what) {
  if (result < 0) throw std::runtime_error(std::string(what) + " failed: " + dds_strretcode(result));
  return result;
}

/// Owns one DDS entity (and so its children); deleting a participant deletes everything in it.
class Entity {
 public:
  Entity() = default;
  explicit Entity(dds_entity_t e) : e_(e) {}
  Entity(const Entity&) = delete;
  Entity& operator=(const Entity&) = delete;
  Entity(Entity&& o) noexcept : e_(o.e_) { o.e_ = 0; }
  Entity& operator=(Entity&& o) noexcept {
    if (this != &o) {
      reset();
      e_ = o.e_;
      o.e_ = 0;
    }
    return *this;
  }
  ~Entity() { reset(); }
  void reset() {
    if (e_ > 0) dds_delete(e_);
    e_ = 0;
  }
  dds_entity_t get() const { return e_; }

 private:
  dds_entity_t e_ = 0;
};

/// RELIABLE, KEEP_ALL bounded to `max_samples`, VOLATILE: both topics, both sides.
inline dds_qos_t* topicQos(int32_t max_samples) {
  dds_qos_t* qos = dds_create_qos();
  dds_qset_reliability(qos, DDS_RELIABILITY_RELIABLE, DDS_SECS(10));
  dds_qset_history(qos, DDS_HISTORY_KEEP_ALL, 0);
  dds_qset_resource_limits(qos, max_samples, DDS_LENGTH_UNLIMITED, DDS_LENGTH_UNLIMITED);
  dds_qset_durability(qos, DDS_DURABILITY_VOLATILE);
  return qos;
}
inline constexpr int32_t kRequestSamples = 64;
inline constexpr int32_t kReplySamples = 64;

inline dds_qos_t* partitionQos(const std::string& partition) {
  dds_qos_t* qos = dds_create_qos();
  dds_qset_partition1(qos, partition.c_str());
  return qos;
}

using Guid = std::array<uint8_t, 16>;
inline Guid guidOf(dds_entity_t entity) {
  dds_guid_t g;
  check(dds_get_guid(entity, &g), "dds_get_guid");
  Guid out;
  for (int i = 0; i < 16; ++i) out[i] = g.v[i];
  return out;
}

}  // namespace swept::service::dds_support
