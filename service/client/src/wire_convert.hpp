#pragma once
// Conversion between the generated DDS types (swept.h from proto/swept.idl) and the plain C++
// messages of swept_client/messages.hpp. Private to the client library and sweptd.
//
// Writing: a Wire* object holds the generated struct plus whatever arrays it points into; the
// sequences borrow the C++ vectors' buffers (no copy of points or joint values), so the C++ call
// or answer must outlive the Wire object. Reading copies everything out of the (loaned) sample.
#include <memory>
#include <vector>

#include <dds/dds.h>

#include "swept.h"
#include "swept_client/messages.hpp"

namespace swept::service::wire {

inline constexpr const char* kRequestTopic = "swept_Request";
inline constexpr const char* kReplyTopic = "swept_Reply";
/// Longest id the wire carries (string<64> in the IDL).
inline constexpr size_t kMaxIdLength = 64;

/// The request and reply topics in `participant`, as the client and sweptd both create them.
/// Throws std::runtime_error when Cyclone refuses.
struct Topics {
  dds_entity_t request = 0;
  dds_entity_t reply = 0;
};
Topics createTopics(dds_entity_t participant);

class WireRequest {
 public:
  /// Throws std::invalid_argument for what the wire cannot carry: ids over 64 characters,
  /// sequences over 2^32 elements.
  WireRequest(const RequestHeader& header, const Call& call);
  /// A temporary call would leave the sample pointing into freed memory.
  WireRequest(const RequestHeader& header, Call&& call) = delete;
  const swept_wire_Request& sample() const { return sample_; }

 private:
  swept_wire_Request sample_{};
  std::vector<swept_wire_SceneBox> boxes_;
  std::vector<swept_wire_SceneMesh> meshes_;
  std::vector<swept_wire_Motion> motions_;
  std::vector<std::vector<swept_wire_Segment>> segments_;
};

class WireReply {
 public:
  WireReply(const std::string& client_id, uint64_t request_id, const Answer& answer);
  WireReply(const std::string& client_id, uint64_t request_id, Answer&& answer) = delete;
  const swept_wire_Reply& sample() const { return sample_; }

 private:
  swept_wire_Reply sample_{};
  std::vector<swept_wire_MotionClearance> clearances_;
  std::vector<swept_wire_ModelInfo> models_;
};

/// Copies a received request. A field the C++ side cannot represent (an enum value outside the
/// IDL's, a union discriminator of another version) throws std::invalid_argument naming it.
Call callFromWire(const swept_wire_Request& sample);
RequestHeader headerFromWire(const swept_wire_RequestHeader& header);
Answer answerFromWire(const swept_wire_Reply& sample);

}  // namespace swept::service::wire
