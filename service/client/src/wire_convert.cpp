#include "wire_convert.hpp"

#include "dds_support.hpp"

#include <cstring>
#include <limits>
#include <stdexcept>
#include <string>

// A switch over MotionType below that misses a value is an error, not a warning: a new motion type
// must be decided here (CONTRIBUTING.md).
#pragma GCC diagnostic error "-Wswitch"

namespace swept::service {

// toString(StatusCode), MotionSpec::from, statusOf, refusal, kindName: messages.cpp (no DDS).

namespace wire {
namespace {

void copyId(char (&out)[65], const std::string& id, const char* what) {
  if (id.size() > kMaxIdLength) {
    throw std::invalid_argument(std::string(what) + ": expected at most " + std::to_string(kMaxIdLength) +
                                " characters, got " + std::to_string(id.size()) + " ('" + id.substr(0, 80) + "...')");
  }
  std::memset(out, 0, sizeof out);
  std::memcpy(out, id.data(), id.size());
}

uint32_t length32(size_t n, const char* what) {
  if (n > std::numeric_limits<uint32_t>::max()) {
    throw std::invalid_argument(std::string(what) + ": expected at most 2^32-1 elements, got " + std::to_string(n));
  }
  return static_cast<uint32_t>(n);
}

// Sequences built for writing borrow the buffer; _release = false tells Cyclone not to free it.
template <typename Seq, typename T>
void borrow(Seq& seq, const std::vector<T>& v, const char* what) {
  seq._length = seq._maximum = length32(v.size(), what);
  seq._buffer = v.empty() ? nullptr : const_cast<T*>(v.data());
  seq._release = false;
}

template <typename Seq, typename T>
void borrowAs(Seq& seq, std::vector<T>& v, const char* what) {
  seq._length = seq._maximum = length32(v.size(), what);
  seq._buffer = v.empty() ? nullptr : v.data();
  seq._release = false;
}

template <typename T, typename Seq>
std::vector<T> copyOut(const Seq& seq) {
  if (seq._length == 0 || seq._buffer == nullptr) return {};
  return std::vector<T>(seq._buffer, seq._buffer + seq._length);
}

char* borrowString(const std::string& s) { return const_cast<char*>(s.c_str()); }
std::string stringOut(const char* s) { return s ? std::string(s) : std::string(); }
std::string boundedOut(const char (&s)[65]) { return std::string(s, strnlen(s, sizeof s)); }

swept_wire_Pose poseToWire(const WirePose& p) {
  swept_wire_Pose w{};
  for (int i = 0; i < 3; ++i) w.position[i] = p.position[i];
  for (int i = 0; i < 4; ++i) w.orientation[i] = p.orientation[i];
  return w;
}
WirePose poseFromWire(const swept_wire_Pose& w) {
  WirePose p;
  for (int i = 0; i < 3; ++i) p.position[i] = w.position[i];
  for (int i = 0; i < 4; ++i) p.orientation[i] = w.orientation[i];
  return p;
}

// By name, not by cast: a MotionType without its wire value is a compile error here (-Werror=switch).
// A value outside the enumeration (a client may send anything) passes through unchanged, and the
// daemon's validation refuses it with a message.
swept_wire_MotionType motionTypeToWire(MotionType t) {
  switch (t) {
    case MotionType::Linear: return swept_wire_MOTION_LINEAR;
    case MotionType::Spline: return swept_wire_MOTION_SPLINE;
    case MotionType::Composite: return swept_wire_MOTION_COMPOSITE;
  }
  return static_cast<swept_wire_MotionType>(static_cast<int>(t));
}
MotionType motionTypeFromWire(swept_wire_MotionType t) {
  switch (t) {
    case swept_wire_MOTION_LINEAR: return MotionType::Linear;
    case swept_wire_MOTION_SPLINE: return MotionType::Spline;
    case swept_wire_MOTION_COMPOSITE: return MotionType::Composite;
  }
  return static_cast<MotionType>(static_cast<int>(t));
}

StatusCode statusFromWire(swept_wire_StatusCode c) {
  switch (c) {
    case swept_wire_STATUS_OK: return StatusCode::Ok;
    case swept_wire_STATUS_INVALID_ARGUMENT: return StatusCode::InvalidArgument;
    case swept_wire_STATUS_NOT_FOUND: return StatusCode::NotFound;
    case swept_wire_STATUS_ALREADY_EXISTS: return StatusCode::AlreadyExists;
    case swept_wire_STATUS_RESOURCE_EXHAUSTED: return StatusCode::ResourceExhausted;
    case swept_wire_STATUS_DEADLINE_EXCEEDED: return StatusCode::DeadlineExceeded;
    case swept_wire_STATUS_SHUTTING_DOWN: return StatusCode::ShuttingDown;
    case swept_wire_STATUS_INFEASIBLE: return StatusCode::Infeasible;
    case swept_wire_STATUS_INTERNAL: return StatusCode::Internal;
  }
  return StatusCode::Internal;
}

swept_wire_StatusCode statusToWire(StatusCode c) {
  switch (c) {
    case StatusCode::Ok: return swept_wire_STATUS_OK;
    case StatusCode::InvalidArgument: return swept_wire_STATUS_INVALID_ARGUMENT;
    case StatusCode::NotFound: return swept_wire_STATUS_NOT_FOUND;
    case StatusCode::AlreadyExists: return swept_wire_STATUS_ALREADY_EXISTS;
    case StatusCode::ResourceExhausted: return swept_wire_STATUS_RESOURCE_EXHAUSTED;
    case StatusCode::DeadlineExceeded: return swept_wire_STATUS_DEADLINE_EXCEEDED;
    case StatusCode::ShuttingDown: return swept_wire_STATUS_SHUTTING_DOWN;
    case StatusCode::Infeasible: return swept_wire_STATUS_INFEASIBLE;
    case StatusCode::Internal:
    case StatusCode::NoReply: return swept_wire_STATUS_INTERNAL;
  }
  return swept_wire_STATUS_INTERNAL;
}

swept_wire_Timings timingsToWire(const Timings& t) { return {t.queue_ms, t.compute_ms}; }
Timings timingsFromWire(const swept_wire_Timings& t) { return {t.queue_ms, t.compute_ms}; }

}  // namespace

Topics createTopics(dds_entity_t participant) {
  using dds_support::check;
  Topics t;
  t.request = check(dds_create_topic(participant, &swept_wire_Request_desc, kRequestTopic, nullptr, nullptr), "dds_create_topic");
  t.reply = check(dds_create_topic(participant, &swept_wire_Reply_desc, kReplyTopic, nullptr, nullptr), "dds_create_topic");
  return t;
}

WireRequest::WireRequest(const RequestHeader& header, const Call& call) {
  copyId(sample_.header.client_id, header.client_id, "client id");
  sample_.header.request_id = header.request_id;
  std::memcpy(sample_.header.reply_reader_guid, header.reply_reader_guid.data(), 16);
  sample_.header.timeout_ms = header.timeout_ms;

  auto motionsToWire = [this](const std::vector<MotionSpec>& motions, dds_sequence_swept_wire_Motion& out) {
    motions_.resize(motions.size());
    segments_.resize(motions.size());
    for (size_t m = 0; m < motions.size(); ++m) {
      auto& segs = segments_[m];
      segs.resize(motions[m].segments.size());
      for (size_t s = 0; s < segs.size(); ++s) {
        const SegmentSpec& spec = motions[m].segments[s];
        segs[s].type = motionTypeToWire(spec.type);
        borrow(segs[s].q0, spec.q0, "segment q0");
        borrow(segs[s].q1, spec.q1, "segment q1");
      }
      motions_[m].type = motionTypeToWire(motions[m].type);
      borrowAs(motions_[m].segments, segs, "segments");
    }
    borrowAs(out, motions_, "motions");
  };

  std::visit(Overloaded{[&](const SceneCall& c) {
    sample_.body._d = swept_wire_KIND_SCENE;
    auto& w = sample_.body._u.scene;
    copyId(w.scene_id, c.scene_id, "scene id");
    w.op = c.op == SceneOp::Upload ? swept_wire_SCENE_UPLOAD
           : c.op == SceneOp::Replace ? swept_wire_SCENE_REPLACE
                                       : swept_wire_SCENE_DROP;
    borrow(w.points, c.scene.points, "points");
    boxes_.reserve(c.scene.boxes.size());
    for (const auto& b : c.scene.boxes) {
      swept_wire_SceneBox wb{};
      wb.X_WG = poseToWire(b.X_WG);
      for (int i = 0; i < 3; ++i) wb.size[i] = b.size[i];
      boxes_.push_back(wb);
    }
    borrowAs(w.boxes, boxes_, "boxes");
    meshes_.reserve(c.scene.meshes.size());
    for (const auto& m : c.scene.meshes) {
      swept_wire_SceneMesh wm{};
      wm.X_WG = poseToWire(m.X_WG);
      borrow(wm.vertices, m.vertices, "mesh vertices");
      borrow(wm.triangles, m.triangles, "mesh triangles");
      meshes_.push_back(wm);
    }
    borrowAs(w.meshes, meshes_, "meshes");
    w.cloud_for_exact = c.scene.cloud_for_exact;
    w.cloud_resolution = c.scene.cloud_resolution;
  }, [&](const EvaluateCall& e) {
    sample_.body._d = swept_wire_KIND_EVALUATE;
    auto& w = sample_.body._u.evaluate;
    copyId(w.scene_id, e.scene_id, "scene id");
    copyId(w.model, e.model, "model name");
    motionsToWire(e.motions, w.motions);
  }, [&](const FindFreeCall& f) {
    sample_.body._d = swept_wire_KIND_FIND_FIRST_FREE;
    auto& w = sample_.body._u.find_first_free;
    copyId(w.scene_id, f.scene_id, "scene id");
    copyId(w.model, f.model, "model name");
    motionsToWire(f.motions, w.motions);
    w.margin = f.margin;
  }, [&](const InfoCall&) {
    sample_.body._d = swept_wire_KIND_INFO;
    sample_.body._u.info.unused = false;
  }}, call);
}

WireReply::WireReply(const std::string& client_id, uint64_t request_id, const Answer& answer) {
  copyId(sample_.client_id, client_id, "client id");
  sample_.request_id = request_id;
  const Status& status = statusOf(answer);
  sample_.status.code = statusToWire(status.code);
  sample_.status.message = borrowString(status.message);
  // An error reply carries an empty body of the request's kind.
  std::visit(Overloaded{[&](const SceneAnswer& s) {
    sample_.body._d = swept_wire_KIND_SCENE;
    auto& w = sample_.body._u.scene;
    w.points = s.points;
    w.bytes = s.bytes;
    w.scenes_cached = s.scenes_cached;
  }, [&](const EvaluateAnswer& e) {
    sample_.body._d = swept_wire_KIND_EVALUATE;
    auto& w = sample_.body._u.evaluate;
    clearances_.resize(e.motions.size());
    for (size_t k = 0; k < e.motions.size(); ++k) {
      const auto& m = e.motions[k];
      clearances_[k] = {m.clearance, m.point_index, {m.point[0], m.point[1], m.point[2]}, m.segment_index};
    }
    borrowAs(w.motions, clearances_, "motions");
    w.timings = timingsToWire(e.timings);
  }, [&](const FindFreeAnswer& f) {
    sample_.body._d = swept_wire_KIND_FIND_FIRST_FREE;
    auto& w = sample_.body._u.find_first_free;
    w.found = f.found;
    w.motion_index = f.motion_index;
    w.exact_clearance = f.exact_clearance;
    w.predicted_clearance = f.predicted_clearance;
    w.exact_checks = f.exact_checks;
    w.motions_evaluated = f.motions_evaluated;
    w.network_ms = f.network_ms;
    w.exact_ms = f.exact_ms;
    w.timings = timingsToWire(f.timings);
  }, [&](const InfoAnswer& i) {
    sample_.body._d = swept_wire_KIND_INFO;
    auto& w = sample_.body._u.info;
    models_.resize(i.models.size());
    for (size_t k = 0; k < i.models.size(); ++k) {
      const auto& m = i.models[k];
      models_[k] = {borrowString(m.name), borrowString(m.robot), borrowString(m.robot_hash),
                    borrowString(m.motion_type), borrowString(m.architecture), m.dof, m.measured_mae_m,
                    borrowString(m.training)};
    }
    borrowAs(w.models, models_, "models");
    w.device = borrowString(i.device);
    w.exact_checker = borrowString(i.exact_checker);
    w.queue_depth = i.queue_depth;
    w.queue_limit = i.queue_limit;
    w.scenes_cached = i.scenes_cached;
    w.scene_bytes = i.scene_bytes;
    w.scene_bytes_limit = i.scene_bytes_limit;
    w.points_per_scene_limit = i.points_per_scene_limit;
    w.motions_per_request_limit = i.motions_per_request_limit;
    w.uptime_s = i.uptime_s;
    w.requests_served = i.requests_served;
  }}, answer);
}

RequestHeader headerFromWire(const swept_wire_RequestHeader& w) {
  RequestHeader h;
  h.client_id = boundedOut(w.client_id);
  h.request_id = w.request_id;
  std::memcpy(h.reply_reader_guid.data(), w.reply_reader_guid, 16);
  h.timeout_ms = w.timeout_ms;
  return h;
}

namespace {
std::vector<MotionSpec> motionsFromWire(const dds_sequence_swept_wire_Motion& seq) {
  std::vector<MotionSpec> motions(seq._length);
  for (uint32_t m = 0; m < seq._length; ++m) {
    const auto& wm = seq._buffer[m];
    motions[m].type = motionTypeFromWire(wm.type);
    motions[m].segments.resize(wm.segments._length);
    for (uint32_t s = 0; s < wm.segments._length; ++s) {
      const auto& ws = wm.segments._buffer[s];
      auto& spec = motions[m].segments[s];
      spec.type = motionTypeFromWire(ws.type);
      spec.q0 = copyOut<double>(ws.q0);
      spec.q1 = copyOut<double>(ws.q1);
    }
  }
  return motions;
}
}  // namespace

Call callFromWire(const swept_wire_Request& sample) {
  switch (sample.body._d) {
    case swept_wire_KIND_SCENE: {
      const auto& w = sample.body._u.scene;
      SceneCall c;
      c.scene_id = boundedOut(w.scene_id);
      switch (w.op) {
        case swept_wire_SCENE_UPLOAD: c.op = SceneOp::Upload; break;
        case swept_wire_SCENE_REPLACE: c.op = SceneOp::Replace; break;
        case swept_wire_SCENE_DROP: c.op = SceneOp::Drop; break;
        default: throw std::invalid_argument("scene op: expected UPLOAD, REPLACE or DROP, got " + std::to_string(w.op));
      }
      c.scene.points = copyOut<float>(w.points);
      for (uint32_t k = 0; k < w.boxes._length; ++k) {
        SceneBoxSpec b;
        b.X_WG = poseFromWire(w.boxes._buffer[k].X_WG);
        for (int i = 0; i < 3; ++i) b.size[i] = w.boxes._buffer[k].size[i];
        c.scene.boxes.push_back(b);
      }
      for (uint32_t k = 0; k < w.meshes._length; ++k) {
        SceneMeshSpec m;
        m.X_WG = poseFromWire(w.meshes._buffer[k].X_WG);
        m.vertices = copyOut<float>(w.meshes._buffer[k].vertices);
        m.triangles = copyOut<uint32_t>(w.meshes._buffer[k].triangles);
        c.scene.meshes.push_back(std::move(m));
      }
      c.scene.cloud_for_exact = w.cloud_for_exact;
      c.scene.cloud_resolution = w.cloud_resolution;
      return c;
    }
    case swept_wire_KIND_EVALUATE: {
      const auto& w = sample.body._u.evaluate;
      EvaluateCall c;
      c.scene_id = boundedOut(w.scene_id);
      c.model = boundedOut(w.model);
      c.motions = motionsFromWire(w.motions);
      return c;
    }
    case swept_wire_KIND_FIND_FIRST_FREE: {
      const auto& w = sample.body._u.find_first_free;
      FindFreeCall c;
      c.scene_id = boundedOut(w.scene_id);
      c.model = boundedOut(w.model);
      c.motions = motionsFromWire(w.motions);
      c.margin = w.margin;
      return c;
    }
    case swept_wire_KIND_INFO: return InfoCall{};
  }
  throw std::invalid_argument("request kind: expected SCENE, EVALUATE, FIND_FIRST_FREE or INFO, got " +
                              std::to_string(sample.body._d));
}

Answer answerFromWire(const swept_wire_Reply& sample) {
  Status status{statusFromWire(sample.status.code), stringOut(sample.status.message)};
  switch (sample.body._d) {
    case swept_wire_KIND_SCENE: {
      const auto& w = sample.body._u.scene;
      SceneAnswer a = withStatus<SceneAnswer>(status);
      a.points = w.points;
      a.bytes = w.bytes;
      a.scenes_cached = w.scenes_cached;
      return a;
    }
    case swept_wire_KIND_EVALUATE: {
      const auto& w = sample.body._u.evaluate;
      auto a = withStatus<EvaluateAnswer>(status);
      a.motions.resize(w.motions._length);
      for (uint32_t k = 0; k < w.motions._length; ++k) {
        const auto& m = w.motions._buffer[k];
        a.motions[k] = {m.clearance, m.point_index, {m.point[0], m.point[1], m.point[2]}, m.segment_index};
      }
      a.timings = timingsFromWire(w.timings);
      return a;
    }
    case swept_wire_KIND_FIND_FIRST_FREE: {
      const auto& w = sample.body._u.find_first_free;
      auto a = withStatus<FindFreeAnswer>(status);
      a.found = w.found;
      a.motion_index = w.motion_index;
      a.exact_clearance = w.exact_clearance;
      a.predicted_clearance = w.predicted_clearance;
      a.exact_checks = w.exact_checks;
      a.motions_evaluated = w.motions_evaluated;
      a.network_ms = w.network_ms;
      a.exact_ms = w.exact_ms;
      a.timings = timingsFromWire(w.timings);
      return a;
    }
    case swept_wire_KIND_INFO: {
      const auto& w = sample.body._u.info;
      auto a = withStatus<InfoAnswer>(status);
      for (uint32_t k = 0; k < w.models._length; ++k) {
        const auto& m = w.models._buffer[k];
        a.models.push_back({stringOut(m.name), stringOut(m.robot), stringOut(m.robot_hash), stringOut(m.motion_type),
                            stringOut(m.architecture), m.dof, m.measured_mae_m, stringOut(m.training)});
      }
      a.device = stringOut(w.device);
      a.exact_checker = stringOut(w.exact_checker);
      a.queue_depth = w.queue_depth;
      a.queue_limit = w.queue_limit;
      a.scenes_cached = w.scenes_cached;
      a.scene_bytes = w.scene_bytes;
      a.scene_bytes_limit = w.scene_bytes_limit;
      a.points_per_scene_limit = w.points_per_scene_limit;
      a.motions_per_request_limit = w.motions_per_request_limit;
      a.uptime_s = w.uptime_s;
      a.requests_served = w.requests_served;
      return a;
    }
  }
  return withStatus<InfoAnswer>({StatusCode::Internal, "reply of unknown kind " + std::to_string(sample.body._d)});
}

}  // namespace wire
}  // namespace swept::service
