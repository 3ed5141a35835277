#pragma once
// swept::service::Client: what a cell controller links to talk to sweptd over DDS. One Client is
// one DDS participant in the daemon's domain and partition; it is safe to call from several threads
// at once (replies are matched to calls by request id). No DDS header is included here.
// sweptd knows a client by its DDS participant: scenes uploaded through one Client are that
// Client's, for as long as it exists.
//
//   swept::service::Client client({.partition = "cell-7"});
//   client.uploadScene("bin", scene);                  // once
//   auto answer = client.evaluate("bin", motions);     // many times
//   if (!answer.status.ok()) std::cerr << answer.status.message;
//
// Calls never throw for a refused request: the answer's status says what went wrong (the daemon's
// error, or NoReply when nothing came back within the timeout).
#include <chrono>
#include <memory>
#include <string>
#include <vector>

#include "swept/evaluator.hpp"
#include "swept/motion.hpp"
#include "swept_client/messages.hpp"
#include "swept_client/security.hpp"

namespace swept::service {

struct ClientOptions {
  uint32_t domain = 0;
  std::string partition = "swept";
  /// Unique within the partition; empty: "<host>/<pid>/<random>".
  std::string client_id;
  /// How long the constructor waits to discover a daemon (its request reader and reply writer).
  /// The constructor does not fail when none is found: calls then answer NoReply.
  std::chrono::milliseconds connect_timeout{5000};
  /// Deadline sent with each request; the client waits this long plus `reply_grace` for a reply.
  std::chrono::milliseconds request_timeout{10000};
  std::chrono::milliseconds reply_grace{2000};
  /// DDS Security files of this controller (tools/dds-security.sh makes them); off when empty.
  /// Without it a reply is accepted only while exactly one participant publishes replies in this
  /// client's reply partition and that participant reads its requests (service/README.md, Security).
  DdsSecurityFiles security;
  /// A request larger than this is refused here: sweptd's Cyclone drops it unread (its
  /// dds.max_message_mb, 64 by default), which would otherwise look like a lost reply.
  uint32_t max_message_mb = 64;
};

class Client {
 public:
  /// Throws std::runtime_error when the DDS participant cannot be created (bad CYCLONEDDS_URI,
  /// domain out of range).
  explicit Client(ClientOptions options = {});
  ~Client();
  Client(const Client&) = delete;
  Client& operator=(const Client&) = delete;

  /// True once a daemon's request reader and reply writer are both matched; waits up to timeout.
  bool waitForService(std::chrono::milliseconds timeout);

  SceneAnswer uploadScene(const std::string& scene_id, const SceneSpec& scene, bool replace = false);
  SceneAnswer dropScene(const std::string& scene_id);
  EvaluateAnswer evaluate(const std::string& scene_id, const std::vector<MotionSpec>& motions,
                          const std::string& model = "");
  EvaluateAnswer evaluate(const std::string& scene_id, const std::vector<Motion>& motions,
                          const std::string& model = "");
  FindFreeAnswer findFirstFree(const std::string& scene_id, const std::vector<MotionSpec>& motions,
                               double margin, const std::string& model = "");
  FindFreeAnswer findFirstFree(const std::string& scene_id, const std::vector<Motion>& motions,
                               double margin, const std::string& model = "");
  InfoAnswer info();

  /// Any call; `timeout` 0 uses the options' request_timeout.
  Answer call(const Call& call, std::chrono::milliseconds timeout = std::chrono::milliseconds{0});

  const std::string& clientId() const;
  /// This client's identity as sweptd sees it: its participant's GUID prefix in hex (24 digits).
  /// Scenes belong to it (not to clientId(), which is a label in sweptd's log).
  std::string participantId() const;
  /// The partition sweptd's replies to this client travel in.
  std::string replyPartition() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// Flattens a PointCloud into SceneSpec::points.
std::vector<float> flattenPoints(const PointCloud& cloud);

}  // namespace swept::service
