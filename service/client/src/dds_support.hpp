#pragma once
// Small helpers over Cyclone's C API shared by the client library and sweptd: RAII for entities,
// the QoS both sides must agree on (written down in proto/swept.idl), GUID handling.
#include <array>
#include <cstdint>
#include <cstdio>
#include <stdexcept>
#include <string>
#include <vector>

#include <dds/dds.h>

#include "swept_client/security.hpp"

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

/// RELIABLE, KEEP_ALL bounded to `max_samples`, VOLATILE: both topics, both sides. A writer
/// blocks at most `max_blocking` when a reader's history is full (sweptd's reply writers use
/// kReplyMaxBlocking, so that a client that stops reading costs only itself).
inline dds_qos_t* topicQos(int32_t max_samples, dds_duration_t max_blocking = DDS_SECS(10)) {
  dds_qos_t* qos = dds_create_qos();
  dds_qset_reliability(qos, DDS_RELIABILITY_RELIABLE, max_blocking);
  dds_qset_history(qos, DDS_HISTORY_KEEP_ALL, 0);
  dds_qset_resource_limits(qos, max_samples, DDS_LENGTH_UNLIMITED, DDS_LENGTH_UNLIMITED);
  dds_qset_durability(qos, DDS_DURABILITY_VOLATILE);
  return qos;
}
inline constexpr int32_t kRequestSamples = 64;
inline constexpr int32_t kReplySamples = 64;
inline constexpr dds_duration_t kReplyMaxBlocking = DDS_MSECS(50);

inline dds_qos_t* partitionQos(const std::string& partition) {
  dds_qos_t* qos = dds_create_qos();
  dds_qset_partition1(qos, partition.c_str());
  return qos;
}

// The endpoints of the client and sweptd are set up alike: a publisher or subscriber of its own in
// one partition, the topic QoS above, and a waitset woken by data or by a stop guard.

/// A reader of `topic` with topicQos(max_samples), in a subscriber of its own in `partition`.
inline dds_entity_t createReader(dds_entity_t participant, dds_entity_t topic, const std::string& partition,
                                 int32_t max_samples) {
  dds_qos_t* pqos = partitionQos(partition);
  const dds_entity_t subscriber = dds_create_subscriber(participant, pqos, nullptr);
  dds_delete_qos(pqos);
  check(subscriber, "dds_create_subscriber");
  dds_qos_t* rqos = topicQos(max_samples);
  const dds_entity_t reader = dds_create_reader(subscriber, topic, rqos, nullptr);
  dds_delete_qos(rqos);
  return check(reader, "dds_create_reader");
}

/// A writer of `topic` with topicQos(max_samples), in a publisher of its own in `partition`.
inline dds_entity_t createWriter(dds_entity_t participant, dds_entity_t topic, const std::string& partition,
                                 int32_t max_samples) {
  dds_qos_t* pqos = partitionQos(partition);
  const dds_entity_t publisher = dds_create_publisher(participant, pqos, nullptr);
  dds_delete_qos(pqos);
  check(publisher, "dds_create_publisher");
  dds_qos_t* wqos = topicQos(max_samples);
  const dds_entity_t writer = dds_create_writer(publisher, topic, wqos, nullptr);
  dds_delete_qos(wqos);
  return check(writer, "dds_create_writer");
}

/// A waitset on `reader`'s data (attached with argument 0) and a guard condition to stop it
/// (argument 1); set the guard to wake the waiting thread for good.
struct ReaderWaitset {
  dds_entity_t waitset = 0;
  dds_entity_t stop_guard = 0;
};
inline ReaderWaitset createReaderWaitset(dds_entity_t participant, dds_entity_t reader) {
  ReaderWaitset w;
  w.waitset = check(dds_create_waitset(participant), "dds_create_waitset");
  const dds_entity_t readcond = check(dds_create_readcondition(reader, DDS_ANY_STATE), "dds_create_readcondition");
  w.stop_guard = check(dds_create_guardcondition(participant), "dds_create_guardcondition");
  check(dds_waitset_attach(w.waitset, readcond, 0), "dds_waitset_attach");
  check(dds_waitset_attach(w.waitset, w.stop_guard, 1), "dds_waitset_attach");
  return w;
}

using Guid = std::array<uint8_t, 16>;
inline Guid guidOf(dds_entity_t entity) {
  dds_guid_t g;
  check(dds_get_guid(entity, &g), "dds_get_guid");
  Guid out;
  for (int i = 0; i < 16; ++i) out[i] = g.v[i];
  return out;
}

inline std::string hex(const uint8_t* bytes, size_t n) {
  static const char digits[] = "0123456789abcdef";
  std::string s;
  for (size_t i = 0; i < n; ++i) {
    s += digits[bytes[i] >> 4];
    s += digits[bytes[i] & 15];
  }
  return s;
}
/// A participant's identity as sweptd and the client library name it: its GUID prefix (12 bytes,
/// 24 hex digits; the last 4 bytes of a participant GUID are always 00 00 01 c1). With DDS
/// Security the prefix is bound to the participant's certificate at authentication.
inline std::string participantId(const Guid& participant) { return hex(participant.data(), 12); }

/// The partition sweptd's replies to one client travel in: "<partition>.reply.<participant id>".
/// Only that client's reader subscribes to it; DDS Security permissions can restrict it further.
inline std::string replyPartition(const std::string& partition, const Guid& participant) {
  return partition + ".reply." + participantId(participant);
}

/// Cyclone matches partition names as patterns: a name with * ? [ ] or \ is one.
inline bool isExactPartitionName(const std::string& name) {
  return !name.empty() && name.find_first_of("*?[]\\") == std::string::npos;
}

/// The partitions of a QoS (a matched endpoint's), in order.
inline std::vector<std::string> partitionsOf(const dds_qos_t* qos) {
  std::vector<std::string> out;
  uint32_t n = 0;
  char** ps = nullptr;
  if (qos && dds_qget_partition(qos, &n, &ps)) {
    for (uint32_t i = 0; i < n; ++i) {
      out.emplace_back(ps[i] ? ps[i] : "");
      dds_free(ps[i]);
    }
    dds_free(ps);
  }
  return out;
}

/// The participant and partitions behind an endpoint matched by `entity` (a reader's matched
/// writer, or a writer's matched reader), or false when it is no longer matched.
struct MatchedEndpoint {
  Guid endpoint{}, participant{};
  std::vector<std::string> partitions;
};
inline bool matchedEndpoint(dds_entity_t entity, dds_instance_handle_t handle, bool entity_is_reader, MatchedEndpoint& out) {
  dds_builtintopic_endpoint_t* ep = entity_is_reader ? dds_get_matched_publication_data(entity, handle)
                                                     : dds_get_matched_subscription_data(entity, handle);
  if (!ep) return false;
  for (int i = 0; i < 16; ++i) {
    out.endpoint[i] = ep->key.v[i];
    out.participant[i] = ep->participant_key.v[i];
  }
  out.partitions = partitionsOf(ep->qos);
  dds_builtintopic_free_endpoint(ep);
  return true;
}
/// Every endpoint matched by `entity` now.
inline std::vector<MatchedEndpoint> matchedEndpoints(dds_entity_t entity, bool entity_is_reader) {
  std::vector<dds_instance_handle_t> handles(16);
  for (;;) {
    const dds_return_t n = entity_is_reader ? dds_get_matched_publications(entity, handles.data(), handles.size())
                                            : dds_get_matched_subscriptions(entity, handles.data(), handles.size());
    if (n < 0) return {};
    if (static_cast<size_t>(n) > handles.size()) {
      handles.resize(static_cast<size_t>(n) * 2);
      continue;
    }
    std::vector<MatchedEndpoint> out;
    for (dds_return_t i = 0; i < n; ++i) {
      MatchedEndpoint m;
      if (matchedEndpoint(entity, handles[i], entity_is_reader, m)) out.push_back(std::move(m));
    }
    return out;
  }
}

/// Participant QoS that turns DDS Security on with Cyclone's builtin plugins (Debian ships them as
/// libdds_security_{auth,ac,crypto}.so, found by name). Returns null when `files` is not enabled.
inline dds_qos_t* securityQos(const DdsSecurityFiles& files) {
  if (!files.enabled()) return nullptr;
  dds_qos_t* qos = dds_create_qos();
  auto file = [](const std::string& path) { return "file:" + path; };
  dds_qset_prop(qos, "dds.sec.auth.library.path", "dds_security_auth");
  dds_qset_prop(qos, "dds.sec.auth.library.init", "init_authentication");
  dds_qset_prop(qos, "dds.sec.auth.library.finalize", "finalize_authentication");
  dds_qset_prop(qos, "dds.sec.auth.identity_ca", file(files.identity_ca).c_str());
  dds_qset_prop(qos, "dds.sec.auth.identity_certificate", file(files.identity_certificate).c_str());
  dds_qset_prop(qos, "dds.sec.auth.private_key", file(files.private_key).c_str());
  dds_qset_prop(qos, "dds.sec.access.library.path", "dds_security_ac");
  dds_qset_prop(qos, "dds.sec.access.library.init", "init_access_control");
  dds_qset_prop(qos, "dds.sec.access.library.finalize", "finalize_access_control");
  dds_qset_prop(qos, "dds.sec.access.permissions_ca", file(files.permissions_ca).c_str());
  dds_qset_prop(qos, "dds.sec.access.governance", file(files.governance).c_str());
  dds_qset_prop(qos, "dds.sec.access.permissions", file(files.permissions).c_str());
  dds_qset_prop(qos, "dds.sec.crypto.library.path", "dds_security_crypto");
  dds_qset_prop(qos, "dds.sec.crypto.library.init", "init_crypto");
  dds_qset_prop(qos, "dds.sec.crypto.library.finalize", "finalize_crypto");
  return qos;
}

/// Creates a participant, secured when `files` is enabled (every file must exist: Cyclone's own
/// error would not say which is missing).
inline dds_entity_t createParticipant(uint32_t domain, const DdsSecurityFiles& files) {
  if (files.enabled()) {
    for (const std::string* f : {&files.identity_ca, &files.identity_certificate, &files.private_key,
                                 &files.permissions_ca, &files.governance, &files.permissions}) {
      if (FILE* fp = std::fopen(f->c_str(), "rb")) {
        std::fclose(fp);
      } else {
        throw std::runtime_error("DDS Security: cannot read " + *f);
      }
    }
  }
  dds_qos_t* qos = securityQos(files);
  const dds_entity_t pp = dds_create_participant(domain, qos, nullptr);
  if (qos) dds_delete_qos(qos);
  if (pp < 0 && files.enabled()) {
    throw std::runtime_error(std::string("dds_create_participant with DDS Security failed: ") + dds_strretcode(pp) +
                             " (certificate not signed by the identity CA, expired, or governance/permissions not "
                             "signed by the permissions CA? Cyclone's log says which)");
  }
  return check(pp, "dds_create_participant");
}

}  // namespace swept::service::dds_support
