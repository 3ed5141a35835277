#include "daemon.hpp"

#include <algorithm>
#include <atomic>
#include <condition_variable>
#include <cstdlib>
#include <deque>
#include <map>
#include <mutex>
#include <set>
#include <thread>

#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include "dds_support.hpp"
#include "fair_queue.hpp"
#include "wire_convert.hpp"

namespace swept::service {

using dds_support::check;
using dds_support::Entity;
using Clock = std::chrono::steady_clock;

namespace {

struct Queued {
  RequestHeader header;
  Call call;
  Clock::time_point received, deadline;
  /// Who wrote the request: the participant behind the sample's publication handle (the
  /// transport's identity, authenticated at discovery under DDS Security), never the payload.
  dds_support::Guid participant{};
  /// participantId(participant): the key of this client's scenes and queue quota.
  std::string client;
  /// The daemon's own housekeeping (dropping a departed client's scenes): served, never answered.
  bool internal = false;
};

// ---- what a client sends that reaches the log ----------------------------------------------
// Hand-written rather than a library: a UTF-8 check is a dozen lines and nothing we link has one.
std::string idProblem(const std::string& id) {
  if (id.empty()) return "expected 1..64 characters, got an empty id";
  if (id.size() > 64) return "expected at most 64 bytes, got " + std::to_string(id.size());
  for (size_t i = 0; i < id.size();) {
    const auto c = static_cast<unsigned char>(id[i]);
    uint32_t cp = 0;
    size_t len = 0;
    if (c < 0x80) cp = c, len = 1;
    else if ((c & 0xE0) == 0xC0) cp = c & 0x1F, len = 2;
    else if ((c & 0xF0) == 0xE0) cp = c & 0x0F, len = 3;
    else if ((c & 0xF8) == 0xF0) cp = c & 0x07, len = 4;
    else return fmt::format("expected UTF-8, got byte 0x{:02x} at offset {}", c, i);
    if (i + len > id.size()) return fmt::format("expected UTF-8, got a truncated sequence at offset {}", i);
    for (size_t k = 1; k < len; ++k) {
      const auto cc = static_cast<unsigned char>(id[i + k]);
      if ((cc & 0xC0) != 0x80) return fmt::format("expected UTF-8, got byte 0x{:02x} at offset {}", cc, i + k);
      cp = (cp << 6) | (cc & 0x3F);
    }
    if ((len == 2 && cp < 0x80) || (len == 3 && cp < 0x800) || (len == 4 && cp < 0x10000) || cp > 0x10FFFF ||
        (cp >= 0xD800 && cp <= 0xDFFF)) {
      return fmt::format("expected UTF-8, got an invalid sequence at offset {}", i);
    }
    if (cp < 0x20 || cp == 0x7F || (cp >= 0x80 && cp < 0xA0)) {
      return fmt::format("expected no control characters, got U+{:04X} at offset {}", cp, i);
    }
    i += len;
  }
  return "";
}
// For the log: every byte outside printable ASCII as \xNN (used on what failed idProblem).
std::string escapedBytes(const std::string& s) {
  std::string out;
  for (const char ch : s.substr(0, 80)) {
    const auto c = static_cast<unsigned char>(ch);
    if (c < 0x20 || c >= 0x7F || c == '"' || c == '\\') out += fmt::format("\\x{:02x}", c);
    else out += ch;
  }
  return out;
}
// For the log: control characters, quotes and backslashes escaped (messages may quote client text).
std::string escapedControls(const std::string& s) {
  std::string out;
  for (const char ch : s) {
    const auto c = static_cast<unsigned char>(ch);
    if (c < 0x20 || c == 0x7F || c == '"' || c == '\\') out += fmt::format("\\x{:02x}", c);
    else out += ch;
  }
  return out;
}

// The first id of a call that cannot reach the log as it is, as "field: problem".
std::string callIdProblem(const Call& call) {
  auto check = [](const char* field, const std::string& id, bool may_be_empty) -> std::string {
    if (id.empty() && may_be_empty) return "";
    const std::string p = idProblem(id);
    return p.empty() ? "" : std::string(field) + ": " + p + " (\"" + escapedBytes(id) + "\")";
  };
  auto sceneAndModel = [&](const std::string& scene_id, const std::string& model) {
    std::string p = check("scene id", scene_id, false);
    return p.empty() ? check("model", model, true) : p;
  };
  // One lambda per request kind: a new kind must say which of its ids reach the log.
  return std::visit(Overloaded{[&](const SceneCall& s) { return check("scene id", s.scene_id, false); },
                               [&](const EvaluateCall& e) { return sceneAndModel(e.scene_id, e.model); },
                               [&](const FindFreeCall& f) { return sceneAndModel(f.scene_id, f.model); },
                               [&](const InfoCall&) { return std::string(); }},
                    call);
}

double msBetween(Clock::time_point a, Clock::time_point b) { return std::chrono::duration<double, std::milli>(b - a).count(); }

// What a log line says about a request's size (its ids passed callIdProblem).
std::string sizes(const Call& call) {
  auto motionSizes = [](const std::string& scene, const std::vector<MotionSpec>& motions) {
    size_t segments = 0;
    for (const auto& m : motions) segments += m.segments.size();
    return fmt::format("scene={} motions={} segments={}", scene, motions.size(), segments);
  };
  return std::visit(
      Overloaded{[](const SceneCall& s) {
                   return fmt::format("scene={} op={} points={} boxes={} meshes={}", s.scene_id,
                                      s.op == SceneOp::Upload ? "upload" : s.op == SceneOp::Replace ? "replace" : "drop",
                                      s.scene.points.size() / 3, s.scene.boxes.size(), s.scene.meshes.size());
                 },
                 [&](const EvaluateCall& e) { return motionSizes(e.scene_id, e.motions); },
                 [&](const FindFreeCall& f) { return motionSizes(f.scene_id, f.motions) + fmt::format(" margin={}", f.margin); },
                 [](const InfoCall&) { return std::string(); }},
      call);
}

void setTimings(Answer& answer, double queue_ms, double compute_ms) {
  std::visit(Overloaded{[](SceneAnswer&) {}, [&](EvaluateAnswer& e) { e.timings = {queue_ms, compute_ms}; },
                        [&](FindFreeAnswer& f) { f.timings = {queue_ms, compute_ms}; }, [](InfoAnswer&) {}},
             answer);
}

}  // namespace

struct Daemon::Impl {
  // One client as the transport knows it: a participant with a request writer in our partition.
  // Its replies travel in its own partition (replyPartition) on a writer of its own, so that
  // nothing another client does (stop reading, vanish, flood) can block or see them.
  struct Peer {
    dds_support::Guid participant{};
    std::string id;         // participantId
    std::string partition;  // its reply partition
    dds_entity_t publisher = 0, writer = 0;
    std::deque<uint64_t> recent;  // request ids seen, newest last (duplicates are answered once)
    std::set<uint64_t> recent_set;
    std::set<std::string> scenes;  // what it has cached, dropped when it leaves
    Clock::time_point stalled_until{};
    size_t deferred = 0;
  };
  // A reply waiting for the client's reader to be matched (the lost-first-reply pitfall).
  struct Outgoing {
    dds_support::Guid participant{};
    std::string client, label, kind, sizes;
    uint64_t request_id = 0;
    Answer answer;
    Clock::time_point received, give_up;
    double queue_ms = 0, compute_ms = 0;
  };
  static constexpr size_t kMaxPeers = 1024;
  static constexpr size_t kRecentIds = 1024;
  static constexpr size_t kMaxDeferredPerPeer = 64;
  static constexpr auto kMatchWait = std::chrono::seconds(2);
  static constexpr auto kStall = std::chrono::seconds(1);

  std::shared_ptr<spdlog::logger> log;
  ServiceCore core;
  FairQueue<Queued> queue;
  dds_entity_t domain = 0;  // ours when we created it (to set MaxSampleSize)
  Entity participant;
  dds_entity_t request_reader = 0, reply_topic = 0, waitset = 0, stop_guard = 0;
  std::thread receiver, replier;
  std::vector<std::thread> workers;  // core.workers() of them
  std::atomic<bool> stopping{false};
  std::atomic<uint64_t> served{0};
  std::once_flag stopped;

  std::mutex peers_mutex;
  std::map<dds_support::Guid, Peer> peers;
  std::deque<Outgoing> deferred;
  std::condition_variable deferred_cv;
  bool replier_stop = false;

  Impl(DaemonConfig config, std::shared_ptr<spdlog::logger> logger)
      : log(std::move(logger)),
        core(std::move(config)),
        queue(core.config().limits.queue_depth, core.config().limits.queue_per_client) {}

  const std::string& partition() const { return core.config().dds.partition; }

  // Creates the peer and its reply writer when new. Caller holds peers_mutex.
  Peer* peerLocked(const dds_support::Guid& participant) {
    auto it = peers.find(participant);
    if (it != peers.end()) return &it->second;
    if (peers.size() >= kMaxPeers) return nullptr;
    Peer p;
    p.participant = participant;
    p.id = dds_support::participantId(participant);
    p.partition = dds_support::replyPartition(partition(), participant);
    dds_qos_t* pqos = dds_support::partitionQos(p.partition);
    p.publisher = dds_create_publisher(participant_entity(), pqos, nullptr);
    dds_delete_qos(pqos);
    if (p.publisher < 0) return nullptr;
    dds_qos_t* wqos = dds_support::topicQos(dds_support::kReplySamples, dds_support::kReplyMaxBlocking);
    p.writer = dds_create_writer(p.publisher, reply_topic, wqos, nullptr);
    dds_delete_qos(wqos);
    if (p.writer < 0) {
      dds_delete(p.publisher);
      return nullptr;
    }
    log->debug("client participant={} joined: replies in partition {}", p.id, p.partition);
    return &peers.emplace(participant, std::move(p)).first->second;
  }
  dds_entity_t participant_entity() const { return participant.get(); }

  // The set of participants with a request writer matched to us, against the peers we know: a
  // new one gets its reply writer before its first request arrives; one that left (lease expired
  // or deleted) has its writer deleted and its scenes dropped, since no one can reach them again.
  void syncPeers() {
    std::set<dds_support::Guid> present;
    for (const auto& m : dds_support::matchedEndpoints(request_reader, true)) present.insert(m.participant);
    std::vector<Peer> gone;
    {
      std::lock_guard lock(peers_mutex);
      for (const auto& g : present) peerLocked(g);
      for (auto it = peers.begin(); it != peers.end();) {
        if (present.count(it->first) || it->second.deferred > 0) {
          ++it;
          continue;
        }
        gone.push_back(std::move(it->second));
        it = peers.erase(it);
      }
    }
    for (Peer& p : gone) {
      dds_delete(p.publisher);
      for (const auto& scene : p.scenes) dropScene(p.participant, p.id, scene);
      log->info("client participant={} left: {} cached scene(s) dropped", p.id, p.scenes.size());
    }
  }

  void dropScene(const dds_support::Guid& participant, const std::string& client, const std::string& scene) {
    Queued q;
    q.received = Clock::now();
    q.deadline = q.received + std::chrono::hours(1);
    q.participant = participant;
    q.client = client;
    q.internal = true;
    q.header.client_id = "sweptd";
    q.call = SceneCall{scene, SceneOp::Drop, {}};
    if (queue.push(client, std::move(q)) != FairQueue<Queued>::PushResult::Queued) {
      log->warn("client participant={} left; its scene {} stays cached (queue full or closed)", client, scene);
    }
  }

  enum class Delivery { Written, NotYet, Dropped };

  // Writes `out` to its client now, or says why not. Never waits longer than kReplyMaxBlocking.
  Delivery tryDeliver(Outgoing& out, std::string& outcome) {
    dds_entity_t writer = 0;
    {
      std::lock_guard lock(peers_mutex);
      auto it = peers.find(out.participant);
      if (it == peers.end()) {
        outcome = " dropped=\"client left\"";
        return Delivery::Dropped;
      }
      if (Clock::now() < it->second.stalled_until) {
        outcome = " dropped=\"client not reading its replies\"";
        return Delivery::Dropped;
      }
      writer = it->second.writer;
    }
    // Only the client's own readers may be matched: a reader of any other participant in its reply
    // partition (a wildcard partition, or a copy of its name) would see the reply, so it is withheld.
    const auto readers = dds_support::matchedEndpoints(writer, false);
    if (readers.empty()) {
      if (Clock::now() < out.give_up) return Delivery::NotYet;
      outcome = " dropped=\"no reply reader of the client matched within 2 s\"";
      return Delivery::Dropped;
    }
    for (const auto& r : readers) {
      if (r.participant != out.participant) {
        std::string parts;
        for (const auto& p : r.partitions) parts += (parts.empty() ? "" : ",") + escapedBytes(p);
        outcome = fmt::format(" withheld=\"reader of another participant {} (partitions {}) matches this client's reply "
                              "partition\"",
                              dds_support::participantId(r.participant), parts);
        log->error("client participant={} id={}: reply withheld: participant {} reads its reply partition (partitions "
                   "'{}'); without DDS Security any participant can; with it, permissions should forbid this",
                   out.client, out.request_id, dds_support::participantId(r.participant), parts);
        return Delivery::Dropped;
      }
    }
    dds_return_t rc = DDS_RETCODE_OK;
    try {
      wire::WireReply w(out.label, out.request_id, out.answer);
      rc = dds_write(writer, &w.sample());
    } catch (const std::exception& e) {
      rc = DDS_RETCODE_ERROR;
      log->error("client participant={} id={}: reply could not be encoded: {}", out.client, out.request_id,
                 escapedControls(e.what()));
    }
    if (rc == DDS_RETCODE_TIMEOUT) {
      std::lock_guard lock(peers_mutex);
      auto it = peers.find(out.participant);
      if (it != peers.end()) it->second.stalled_until = Clock::now() + kStall;
    }
    if (rc < 0) outcome = std::string(" write_error=") + dds_strretcode(rc);
    return Delivery::Written;
  }

  void finish(const Outgoing& out, const std::string& outcome) {
    ++served;
    const Status& st = statusOf(out.answer);
    log->info("request client={} participant={} id={} kind={}{}{} queue_ms={:.3f} compute_ms={:.3f} total_ms={:.3f} "
              "status={}{}{}",
              idProblem(out.label).empty() ? out.label : "\"" + escapedBytes(out.label) + "\"", out.client, out.request_id, out.kind, out.sizes.empty() ? "" : " ", out.sizes, out.queue_ms,
              out.compute_ms, msBetween(out.received, Clock::now()), toString(st.code),
              st.message.empty() ? "" : " message=\"" + escapedControls(st.message) + "\"", outcome);
  }

  // Hands the answer to its client: at once when its reader is matched, else to the replier
  // thread, which retries until the reader is matched or 2 s passed. The caller never waits.
  void reply(const Queued& q, Answer& answer, double queue_ms, double compute_ms) {
    if (q.internal) {
      log->debug("client participant={}: {} ({})", q.client, sizes(q.call), toString(statusOf(answer).code));
      return;
    }
    if (const auto* sc = std::get_if<SceneCall>(&q.call); sc && statusOf(answer).ok()) {
      std::lock_guard lock(peers_mutex);
      auto it = peers.find(q.participant);
      if (it == peers.end()) {
        if (sc->op != SceneOp::Drop) dropScene(q.participant, q.client, sc->scene_id);  // it left meanwhile
      } else if (sc->op == SceneOp::Drop) {
        it->second.scenes.erase(sc->scene_id);
      } else {
        it->second.scenes.insert(sc->scene_id);
      }
    }
    Outgoing out;
    out.participant = q.participant;
    out.client = q.client;
    out.label = q.header.client_id;
    out.kind = kindName(q.call);
    out.sizes = sizes(q.call);
    out.request_id = q.header.request_id;
    out.answer = std::move(answer);
    out.received = q.received;
    out.give_up = Clock::now() + kMatchWait;
    out.queue_ms = queue_ms;
    out.compute_ms = compute_ms;
    {
      std::lock_guard lock(peers_mutex);
      auto it = peers.find(q.participant);
      if (it != peers.end() && it->second.deferred > 0) {  // keep this client's replies in order
        if (it->second.deferred >= kMaxDeferredPerPeer) {
          finish(out, " dropped=\"too many replies waiting for the client's reader\"");
          return;
        }
        ++it->second.deferred;
        deferred.push_back(std::move(out));
        deferred_cv.notify_one();
        return;
      }
    }
    std::string outcome;
    if (tryDeliver(out, outcome) != Delivery::NotYet) {
      finish(out, outcome);
      return;
    }
    std::lock_guard lock(peers_mutex);
    auto it = peers.find(q.participant);
    if (it == peers.end()) {
      finish(out, " dropped=\"client left\"");
      return;
    }
    ++it->second.deferred;
    deferred.push_back(std::move(out));
    deferred_cv.notify_one();
  }

  // The replier thread: deferred replies, in order per client, until delivered or given up.
  void replyLater() {
    std::unique_lock lock(peers_mutex);
    for (;;) {
      if (deferred.empty()) {
        if (replier_stop) return;
        deferred_cv.wait(lock, [&] { return replier_stop || !deferred.empty(); });
        continue;
      }
      std::deque<Outgoing> batch;
      batch.swap(deferred);
      lock.unlock();
      std::set<dds_support::Guid> blocked;  // a client whose earlier reply is still waiting
      std::deque<Outgoing> again;
      for (Outgoing& out : batch) {
        std::string outcome;
        const Delivery d = blocked.count(out.participant) ? Delivery::NotYet : tryDeliver(out, outcome);
        if (d == Delivery::NotYet) {
          blocked.insert(out.participant);
          again.push_back(std::move(out));
          continue;
        }
        finish(out, outcome);
        std::lock_guard l(peers_mutex);
        auto it = peers.find(out.participant);
        if (it != peers.end() && it->second.deferred > 0) --it->second.deferred;
      }
      lock.lock();
      for (auto it = again.rbegin(); it != again.rend(); ++it) deferred.push_front(std::move(*it));
      if (!again.empty()) {
        lock.unlock();
        std::this_thread::sleep_for(std::chrono::milliseconds(1));
        lock.lock();
      }
    }
  }

  void refuse(const Queued& q, StatusCode code, const std::string& message) {
    Answer a = refusal(q.call, {code, message});
    reply(q, a, msBetween(q.received, Clock::now()), 0);
  }

  InfoAnswer info() {
    InfoAnswer a = core.info();
    a.queue_depth = static_cast<uint32_t>(queue.size());
    a.queue_limit = static_cast<uint32_t>(queue.totalLimit());
    a.requests_served = served.load();
    return a;
  }

  void accept(const swept_wire_Request& sample, const dds_sample_info_t& sample_info) {
    Queued q;
    q.received = Clock::now();
    q.header = wire::headerFromWire(sample.header);
    // The client is whoever wrote the sample: the participant behind its publication handle.
    dds_support::MatchedEndpoint writer;
    if (!dds_support::matchedEndpoint(request_reader, sample_info.publication_handle, true, writer)) {
      log->warn("request id={} from a writer no longer matched: not answered", q.header.request_id);
      return;
    }
    q.participant = writer.participant;
    q.client = dds_support::participantId(writer.participant);
    {
      std::lock_guard lock(peers_mutex);
      Peer* peer = peerLocked(writer.participant);
      if (!peer) {
        log->warn("client participant={} id={}: not answered: {} clients already known (or its reply writer could not "
                  "be created)", q.client, q.header.request_id, kMaxPeers);
        return;
      }
      // Duplicates (a resent or replayed request id) are answered once: the first time.
      if (!peer->recent_set.insert(q.header.request_id).second) {
        log->warn("client participant={} id={}: duplicate request id, already answered or in progress; ignored",
                  q.client, q.header.request_id);
        return;
      }
      peer->recent.push_back(q.header.request_id);
      if (peer->recent.size() > kRecentIds) {
        peer->recent_set.erase(peer->recent.front());
        peer->recent.pop_front();
      }
    }
    const Limits& limits = core.config().limits;
    const uint32_t timeout_ms = q.header.timeout_ms == 0 ? limits.default_timeout_ms
                                                         : std::min(q.header.timeout_ms, limits.max_timeout_ms);
    q.deadline = q.received + std::chrono::milliseconds(timeout_ms);
    // Checked before anything of it reaches the log or the queue.
    if (const std::string p = idProblem(q.header.client_id); !p.empty()) {
      q.call = InfoCall{};
      refuse(q, StatusCode::InvalidArgument, "client id: " + p);  // echoes the id as sent; logs it escaped
      return;
    }
    // Cyclone matches partitions as patterns: a writer in "*" or "cell-?" reaches us, but only
    // the exact name is served.
    if (writer.partitions.size() != 1 || writer.partitions[0] != partition()) {
      std::string got;
      for (const auto& p : writer.partitions) got += (got.empty() ? "'" : ", '") + escapedBytes(p) + "'";
      q.call = InfoCall{};
      refuse(q, StatusCode::InvalidArgument,
             "partition: expected exactly '" + partition() + "' (no wildcards, no other partitions), got " +
                 (got.empty() ? std::string("none") : got));
      return;
    }
    try {
      q.call = wire::callFromWire(sample);
    } catch (const std::invalid_argument& e) {
      q.call = InfoCall{};
      refuse(q, StatusCode::InvalidArgument, e.what());
      return;
    } catch (const std::bad_alloc&) {
      q.call = InfoCall{};
      refuse(q, StatusCode::ResourceExhausted, "out of memory copying the request");
      return;
    }
    if (const std::string p = callIdProblem(q.call); !p.empty()) {
      q.call = InfoCall{};
      refuse(q, StatusCode::InvalidArgument, p);
      return;
    }
    if (std::holds_alternative<InfoCall>(q.call)) {  // health: never waits behind work
      Answer a = info();
      reply(q, a, 0, msBetween(q.received, Clock::now()));
      return;
    }
    const std::string client = q.client;  // quotas per participant, whatever client_id it sends
    switch (queue.push(client, std::move(q))) {
      case FairQueue<Queued>::PushResult::Queued: return;
      case FairQueue<Queued>::PushResult::QueueFull:
        refuse(q, StatusCode::ResourceExhausted,
               "queue full: " + std::to_string(queue.totalLimit()) + " requests waiting (limits.queue_depth)");
        return;
      case FairQueue<Queued>::PushResult::ClientFull:
        refuse(q, StatusCode::ResourceExhausted, "this client already has " + std::to_string(queue.perClientLimit()) +
                                                     " requests waiting (limits.queue_per_client)");
        return;
      case FairQueue<Queued>::PushResult::Closed:
        refuse(q, StatusCode::ShuttingDown, "sweptd is shutting down; the request was not executed");
        return;
    }
  }

  void receive() {
    constexpr int kBatch = 16;
    void* samples[kBatch];
    dds_sample_info_t infos[kBatch];
    auto last_sync = Clock::now();
    for (;;) {
      dds_attach_t triggered[3];
      const dds_return_t n_triggered = dds_waitset_wait(waitset, triggered, 3, DDS_MSECS(500));
      bool stop = false;
      dds_read_guardcondition(stop_guard, &stop);
      if (stop) return;
      bool matched_changed = false;
      for (dds_return_t t = 0; t < n_triggered; ++t) matched_changed = matched_changed || triggered[t] == 2;
      if (matched_changed || Clock::now() - last_sync > std::chrono::seconds(1)) {
        dds_subscription_matched_status_t st;
        dds_get_subscription_matched_status(request_reader, &st);  // resets the trigger
        syncPeers();
        last_sync = Clock::now();
      }
      for (;;) {
        for (auto& s : samples) s = nullptr;
        const dds_return_t n = dds_take(request_reader, samples, infos, kBatch, kBatch);
        if (n <= 0) break;
        for (dds_return_t i = 0; i < n; ++i) {
          if (infos[i].valid_data) accept(*static_cast<const swept_wire_Request*>(samples[i]), infos[i]);
        }
        dds_return_loan(request_reader, samples, n);
      }
    }
  }

  // The Vulkan backend's one worker (core.batchLimit() > 1): it takes one request (waiting for it)
  // and every other client's request that is ready then, up to limits.batch_requests, and serves
  // them with one handleBatch (one engine submission for their network work). Nothing waits to
  // fill a batch: under light load a batch is one request; while the device works, the next
  // requests queue up and the next batch takes them all. A client has at most one request in a
  // batch (take/takeReady keep its requests in order), so fairness is the queue's round-robin.
  void workBatches() {
    const size_t limit = static_cast<size_t>(core.batchLimit());
    std::string first_client;
    while (auto first = queue.take(first_client)) {
      std::vector<Queued> items;
      std::vector<std::string> clients;
      items.push_back(std::move(*first));
      clients.push_back(first_client);
      for (std::string c; items.size() < limit;) {
        auto more = queue.takeReady(c);
        if (!more) break;
        items.push_back(std::move(*more));
        clients.push_back(c);
      }
      struct Done {  // every client's next request waits until this batch has replied
        FairQueue<Queued>& queue;
        const std::vector<std::string>& clients;
        ~Done() {
          for (const auto& c : clients) queue.done(c);
        }
      } done{queue, clients};
      const auto start = Clock::now();
      std::vector<size_t> live;
      std::vector<ServiceCore::BatchItem> batch;
      for (size_t i = 0; i < items.size(); ++i) {
        const Queued& q = items[i];
        if (start > q.deadline) {
          const double queue_ms = msBetween(q.received, start);
          refuse(q, StatusCode::DeadlineExceeded,
                 fmt::format("waited {:.1f} ms in the queue, past the request's deadline of {:.0f} ms", queue_ms,
                             msBetween(q.received, q.deadline)));
          continue;
        }
        live.push_back(i);
        batch.push_back({&q.client, &q.call});  // the transport identity, not the client_id
      }
      if (batch.empty()) continue;
      std::vector<Answer> answers = core.handleBatch(batch);
      const auto end = Clock::now();
      const double compute_ms = msBetween(start, end);
      log->debug("batch requests={} compute_ms={:.3f}", batch.size(), compute_ms);
      for (size_t b = 0; b < live.size(); ++b) {
        const Queued& q = items[live[b]];
        Answer& answer = answers[b];
        const double queue_ms = msBetween(q.received, start);
        if (end > q.deadline && statusOf(answer).ok()) {
          answer = refusal(q.call, {StatusCode::DeadlineExceeded,
                                    fmt::format("finished {:.1f} ms after receipt, past the request's deadline of {:.0f} "
                                                "ms (queue {:.1f} ms, compute {:.1f} ms in a batch of {})",
                                                msBetween(q.received, end), msBetween(q.received, q.deadline), queue_ms,
                                                compute_ms, batch.size())});
        }
        setTimings(answer, queue_ms, compute_ms);
        reply(q, answer, queue_ms, compute_ms);
      }
    }
  }

  void work() {
    if (core.batchLimit() > 1) return workBatches();
    std::string client;
    while (auto item = queue.take(client)) {
      Queued& q = *item;
      // The client's next request waits until this one has replied (its requests run in order).
      struct Done {
        FairQueue<Queued>& queue;
        const std::string& client;
        ~Done() { queue.done(client); }
      } done{queue, client};
      const auto start = Clock::now();
      const double queue_ms = msBetween(q.received, start);
      if (start > q.deadline) {
        refuse(q, StatusCode::DeadlineExceeded,
               fmt::format("waited {:.1f} ms in the queue, past the request's deadline of {:.0f} ms", queue_ms,
                           msBetween(q.received, q.deadline)));
        continue;
      }
      Answer answer = core.handle(q.client, q.call);  // the transport identity, not the client_id
      const auto end = Clock::now();
      const double compute_ms = msBetween(start, end);
      if (end > q.deadline && statusOf(answer).ok()) {
        answer = refusal(q.call, {StatusCode::DeadlineExceeded,
                                  fmt::format("finished {:.1f} ms after receipt, past the request's deadline of {:.0f} ms "
                                              "(queue {:.1f} ms, compute {:.1f} ms)",
                                              msBetween(q.received, end), msBetween(q.received, q.deadline), queue_ms,
                                              compute_ms)});
      }
      setTimings(answer, queue_ms, compute_ms);
      reply(q, answer, queue_ms, compute_ms);
    }
  }
};

Daemon::Daemon(DaemonConfig config, std::shared_ptr<spdlog::logger> log) {
  if (!log) {
    log = spdlog::get("sweptd");
    if (!log) log = spdlog::stderr_color_mt("sweptd");
  }
  log->set_level(spdlog::level::from_str(config.log_level));
  const DdsConfig dds = config.dds;
  impl_ = std::make_unique<Impl>(std::move(config), log);
  Impl& m = *impl_;
  // Our own domain instance, so that Cyclone drops an oversize sample on receipt, before it is
  // reassembled and deserialised (Internal/MaxSampleSize), added to whatever CYCLONEDDS_URI says.
  // When this process already has the domain (a test with clients in it), it is used as it is.
  {
    std::string uri;
    if (const char* env = std::getenv("CYCLONEDDS_URI")) uri = env;
    const std::string fragment = fmt::format(
        "<CycloneDDS><Domain Id=\"any\"><Internal><MaxSampleSize>{}B</MaxSampleSize></Internal></Domain></CycloneDDS>",
        static_cast<uint64_t>(dds.max_message_mb) << 20);
    const dds_entity_t d = dds_create_domain(dds.domain, (uri.empty() ? "" : uri + ",") .append(fragment).c_str());
    if (d > 0) {
      m.domain = d;
    } else if (d == DDS_RETCODE_PRECONDITION_NOT_MET) {
      log->info("dds: domain {} already exists in this process; dds.max_message_mb not applied to it", dds.domain);
    } else {
      check(d, "dds_create_domain");
    }
  }
  m.participant = Entity(dds_support::createParticipant(dds.domain, dds.security));
  const dds_entity_t pp = m.participant.get();
  const wire::Topics topics = wire::createTopics(pp);
  m.reply_topic = topics.reply;
  m.request_reader = dds_support::createReader(pp, topics.request, dds.partition, dds_support::kRequestSamples);
  check(dds_set_status_mask(m.request_reader, DDS_SUBSCRIPTION_MATCHED_STATUS), "dds_set_status_mask");
  const dds_support::ReaderWaitset waitset = dds_support::createReaderWaitset(pp, m.request_reader);
  m.waitset = waitset.waitset;
  m.stop_guard = waitset.stop_guard;
  check(dds_waitset_attach(m.waitset, m.request_reader, 2), "dds_waitset_attach");
  m.replier = std::thread([&m] { m.replyLater(); });
  for (int w = 0; w < m.core.workers(); ++w) m.workers.emplace_back([&m] { m.work(); });
  m.receiver = std::thread([&m] { m.receive(); });
  const InfoAnswer info = m.info();
  for (const auto& model : info.models) {
    log->info("model name={} robot={} motion_type={} architecture=\"{}\" measured_mae_m={}", model.name, model.robot,
              model.motion_type, model.architecture, model.measured_mae_m);
  }
  log->info("serving domain={} partition={} device=\"{}\" topics={},{} replies_in={}.reply.<participant> security={}",
            dds.domain, dds.partition, info.device, wire::kRequestTopic, wire::kReplyTopic, dds.partition,
            dds.security.enabled() ? "on" : "off");
  if (!dds.security.enabled()) {
    log->warn("DDS Security is off (no dds.security in the config): any participant that reaches domain {} can read "
              "every request, and answer for sweptd to a client that runs without security, and its client identity is "
              "not authenticated. Use this only on an isolated network; for production make the cell's certificates "
              "with tools/dds-security.sh and set dds.security (service/README.md, Security)",
              dds.domain);
  }
}

Daemon::~Daemon() { stop(); }

void Daemon::stop() {
  Impl& m = *impl_;
  std::call_once(m.stopped, [&m] {
    m.stopping = true;
    std::vector<Queued> left = m.queue.close();
    for (const Queued& q : left) m.refuse(q, StatusCode::ShuttingDown, "sweptd is shutting down; the request was not executed");
    for (auto& w : m.workers) w.join();  // the requests in progress finish and reply
    dds_set_guardcondition(m.stop_guard, true);
    if (m.receiver.joinable()) m.receiver.join();
    {
      std::lock_guard lock(m.peers_mutex);
      m.replier_stop = true;  // it still delivers (or gives up on, within 2 s) what is deferred
      m.deferred_cv.notify_all();
    }
    if (m.replier.joinable()) m.replier.join();
    std::vector<dds_entity_t> writers;
    {
      std::lock_guard lock(m.peers_mutex);
      for (const auto& [g, p] : m.peers) writers.push_back(p.writer);
    }
    const auto flush_until = Clock::now() + std::chrono::seconds(2);  // 2 s for all, not per client
    for (const dds_entity_t w : writers) {
      const auto left_ns = std::chrono::duration_cast<std::chrono::nanoseconds>(flush_until - Clock::now()).count();
      if (left_ns <= 0) break;
      dds_wait_for_acks(w, left_ns);
    }
    m.log->info("stopped: {} requests answered, {} refused at shutdown", m.served.load(), left.size());
    m.participant.reset();
    if (m.domain > 0) {
      // Deleting the domain would delete any participant still in it; only when it is empty.
      if (dds_get_children(m.domain, nullptr, 0) == 0) dds_delete(m.domain);
    }
  });
}

const ServiceCore& Daemon::core() const { return impl_->core; }
uint64_t Daemon::requestsServed() const { return impl_->served.load(); }

}  // namespace swept::service
