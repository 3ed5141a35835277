#pragma once
// Daemon: sweptd's DDS side. One participant in the configured domain, one publisher and one
// subscriber in the configured partition, the request reader and reply writer of proto/swept.idl.
// A receiver thread takes requests off DDS into a FairQueue (answering Info at once, and refusing
// at once what cannot be queued); `workers` threads (config) serve the queue through ServiceCore, one
// request of a client at a time, and write
// the replies. Every request gets exactly one reply and one log line.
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
