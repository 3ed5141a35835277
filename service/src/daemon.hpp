#pragma once
// Daemon: sweptd's DDS side. One participant in the configured domain (secured when the config
// has dds.security), the request reader of proto/swept.idl in the configured partition, and one
// reply writer per client in that client's own partition (<partition>.reply.<participant id>).
// A client is the participant that wrote the request (from the sample's publication handle), not
// the client_id it sends. A receiver thread takes requests off DDS into a FairQueue keyed by that
// participant (answering Info at once, and refusing at once what cannot be queued: bad ids,
// wildcard partitions, full queues; ignoring duplicate request ids); `workers` threads (config)
// serve the queue through ServiceCore, one request of a client at a time; a replier thread holds
// the replies whose reader is not matched yet (up to 2 s), so that no client's reader can make a
// worker wait. Every request gets at most one reply and exactly one log line.
#include <cstdint>
#include <memory>

#include "config.hpp"
#include "service_core.hpp"

namespace spdlog {
class logger;
}

namespace swept::service {

class Daemon {
 public:
  /// Loads everything (ServiceCore), joins the DDS domain and starts serving. Throws
  /// std::invalid_argument for an unusable config or model, std::runtime_error when DDS fails.
  explicit Daemon(DaemonConfig config, std::shared_ptr<spdlog::logger> log = nullptr);
  /// stop(), then leaves the domain.
  ~Daemon();
  Daemon(const Daemon&) = delete;
  Daemon& operator=(const Daemon&) = delete;

  /// Graceful stop: refuses new and still-queued requests with SHUTTING_DOWN, lets the request in
  /// progress finish and reply, waits (up to 2 s) for the replies to be acknowledged. Idempotent.
  void stop();

  const ServiceCore& core() const;
  uint64_t requestsServed() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace swept::service
