#pragma once
// The service's requests and answers as plain C++ data: what swept::service::Client takes and
// returns and what sweptd works on internally. They mirror proto/swept.idl field for field (read
// its comments for the meaning of each); conversion to and from the generated DDS types lives in
// the client library's private wire_convert.cpp, so that no DDS header appears here.
// Units: metres, radians; points p_WQ in the robot base frame W (swept/conventions.hpp).
#include <array>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "swept/motion.hpp"

namespace swept::service {

enum class StatusCode {
  Ok,
  InvalidArgument,
  NotFound,
  AlreadyExists,
  ResourceExhausted,
  DeadlineExceeded,
  ShuttingDown,
  Infeasible,
  Internal,
  /// Client side only: no reply arrived within the call's timeout (daemon not running, another
  /// domain or partition, or it is overloaded). Never sent by sweptd.
  NoReply,
};
const char* toString(StatusCode code);

struct Status {
  StatusCode code = StatusCode::Ok;
  std::string message;
  bool ok() const { return code == StatusCode::Ok; }
};

/// X_WG as position (m) and unit quaternion (x, y, z, w).
struct WirePose {
  std::array<double, 3> position{0, 0, 0};
  std::array<double, 4> orientation{0, 0, 0, 1};
};

struct SceneBoxSpec {
  WirePose X_WG;
  std::array<double, 3> size{0, 0, 0};  ///< full side lengths (m)
};

struct SceneMeshSpec {
  WirePose X_WG;
  std::vector<float> vertices;      ///< x, y, z per vertex, in G (m)
  std::vector<uint32_t> triangles;  ///< three indices per triangle
};

/// A scene as uploaded: the cloud for the network, boxes/meshes/the cloud for the exact checker.
struct SceneSpec {
  std::vector<float> points;  ///< x, y, z per point p_WQ (m)
  std::vector<SceneBoxSpec> boxes;
  std::vector<SceneMeshSpec> meshes;
  bool cloud_for_exact = false;
  double cloud_resolution = 0.02;  ///< octree leaf size when cloud_for_exact (m)
};

enum class SceneOp { Upload, Replace, Drop };

/// A segment as sent: no checks here, so that a client can send (and the daemon must refuse)
/// anything the wire can carry.
struct SegmentSpec {
  MotionType type = MotionType::Linear;  ///< Linear or Spline
  std::vector<double> q0, q1;
};

struct MotionSpec {
  MotionType type = MotionType::Linear;
  std::vector<SegmentSpec> segments;

  /// The wire form of a library motion (one segment for linear and spline).
  static MotionSpec from(const Motion& motion);
};

struct Timings {
  double queue_ms = 0;    ///< receipt to start of work, in the daemon
  double compute_ms = 0;  ///< start to end of work, in the daemon
};

struct SceneAnswer {
  Status status;
  uint32_t points = 0;
  uint64_t bytes = 0;
  uint32_t scenes_cached = 0;
};

/// point_index of a motion whose every cloud point sweptd culled (service/README.md, "Culling"):
/// its clearance is then the cap, a lower bound ("at least"), and its point is NaN.
inline constexpr uint32_t kCulledPoint = 0xFFFFFFFFu;

struct MotionClearanceAnswer {
  /// predicted minimum signed distance over the cloud (m); with culling, min(cap, the network)
  float clearance = 0;
  uint32_t point_index = 0;  ///< kCulledPoint: every point was culled, clearance is "at least"
  std::array<float, 3> point{0, 0, 0};  ///< p_WQ of that point (m)
  uint32_t segment_index = 0;
};

struct EvaluateAnswer {
  Status status;
  std::vector<MotionClearanceAnswer> motions;
  Timings timings;
};

struct FindFreeAnswer {
  Status status;
  bool found = false;
  uint32_t motion_index = 0;
  double exact_clearance = 0;
  float predicted_clearance = 0;
  uint32_t exact_checks = 0;
  uint32_t motions_evaluated = 0;
  double network_ms = 0;
  double exact_ms = 0;
  Timings timings;
};

struct ModelInfoAnswer {
  std::string name, robot, robot_hash, motion_type, architecture;
  uint32_t dof = 0;
  double measured_mae_m = -1;  ///< < 0 when the file records none
  std::string training;
};

struct InfoAnswer {
  Status status;
  std::vector<ModelInfoAnswer> models;
  std::string device;
  std::string exact_checker;
  uint32_t queue_depth = 0;
  uint32_t queue_limit = 0;
  uint32_t scenes_cached = 0;
  uint64_t scene_bytes = 0;
  uint64_t scene_bytes_limit = 0;
  uint32_t points_per_scene_limit = 0;
  uint32_t motions_per_request_limit = 0;
  double uptime_s = 0;
  uint64_t requests_served = 0;
};

}  // namespace swept::service

#include <variant>

namespace swept::service {

// One request as a call: the envelope's body in C++ form.
struct SceneCall {
  std::string scene_id;
  SceneOp op = SceneOp::Upload;
  SceneSpec scene;
};
struct EvaluateCall {
  std::string scene_id, model;
  std::vector<MotionSpec> motions;
};
struct FindFreeCall {
  std::string scene_id, model;
  std::vector<MotionSpec> motions;
  double margin = 0;
};
struct InfoCall {};
using Call = std::variant<SceneCall, EvaluateCall, FindFreeCall, InfoCall>;
using Answer = std::variant<SceneAnswer, EvaluateAnswer, FindFreeAnswer, InfoAnswer>;

/// One entry per request kind: the answer it expects and its name in logs. There is no primary
/// definition, so a new alternative of Call without its entry fails to compile in refusal,
/// kindName and answers (adding a kind: CONTRIBUTING.md).
template <typename C>
struct CallTraits;
template <>
struct CallTraits<SceneCall> {
  using Answer = SceneAnswer;
  static constexpr const char* name = "scene";
};
template <>
struct CallTraits<EvaluateCall> {
  using Answer = EvaluateAnswer;
  static constexpr const char* name = "evaluate";
};
template <>
struct CallTraits<FindFreeCall> {
  using Answer = FindFreeAnswer;
  static constexpr const char* name = "find_first_free";
};
template <>
struct CallTraits<InfoCall> {
  using Answer = InfoAnswer;
  static constexpr const char* name = "info";
};

struct RequestHeader {
  std::string client_id;
  uint64_t request_id = 0;
  std::array<uint8_t, 16> reply_reader_guid{};
  uint32_t timeout_ms = 0;  ///< 0: the daemon's default
};

/// An answer of type A carrying only `status`.
template <typename A>
A withStatus(Status status) {
  A a;
  a.status = std::move(status);
  return a;
}

/// The status of any answer.
const Status& statusOf(const Answer& answer);
Status& statusOf(Answer& answer);
/// An answer of the kind `call` expects, carrying only `status` (for refusals).
Answer refusal(const Call& call, Status status);
/// "scene", "evaluate", "find_first_free", "info".
const char* kindName(const Call& call);
/// Whether `answer` is of the kind `call` expects.
bool answers(const Answer& answer, const Call& call);

}  // namespace swept::service
