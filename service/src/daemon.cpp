#include "daemon.hpp"

#include <algorithm>
#include <atomic>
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
};

double msBetween(Clock::time_point a, Clock::time_point b) { return std::chrono::duration<double, std::milli>(b - a).count(); }

// What a log line says about a request's size.
std::string sizes(const Call& call) {
  if (const auto* s = std::get_if<SceneCall>(&call)) {
    return fmt::format("scene={} op={} points={} boxes={} meshes={}", s->scene_id,
                       s->op == SceneOp::Upload ? "upload" : s->op == SceneOp::Replace ? "replace" : "drop",
                       s->scene.points.size() / 3, s->scene.boxes.size(), s->scene.meshes.size());
  }
  auto motionSizes = [](const std::string& scene, const std::vector<MotionSpec>& motions) {
    size_t segments = 0;
    for (const auto& m : motions) segments += m.segments.size();
    return fmt::format("scene={} motions={} segments={}", scene, motions.size(), segments);
  };
  if (const auto* e = std::get_if<EvaluateCall>(&call)) return motionSizes(e->scene_id, e->motions);
  if (const auto* f = std::get_if<FindFreeCall>(&call)) return motionSizes(f->scene_id, f->motions) + fmt::format(" margin={}", f->margin);
  return "";
}

void setTimings(Answer& answer, double queue_ms, double compute_ms) {
  if (auto* e = std::get_if<EvaluateAnswer>(&answer)) e->timings = {queue_ms, compute_ms};
  if (auto* f = std::get_if<FindFreeAnswer>(&answer)) f->timings = {queue_ms, compute_ms};
}

}  // namespace

struct Daemon::Impl {
  std::shared_ptr<spdlog::logger> log;
  ServiceCore core;
  FairQueue<Queued> queue;
  Entity participant;
  dds_entity_t request_reader = 0, reply_writer = 0, waitset = 0, stop_guard = 0;
  std::thread receiver;
  std::vector<std::thread> workers;  // core.workers() of them
  std::atomic<bool> stopping{false};
  std::atomic<uint64_t> served{0};
  std::once_flag stopped;

  std::mutex matched_mutex;
  std::set<dds_support::Guid> matched_readers;  // reply readers our writer is known to have matched

  Impl(DaemonConfig config, std::shared_ptr<spdlog::logger> logger)
      : log(std::move(logger)),
        core(std::move(config)),
        queue(core.config().limits.queue_depth, core.config().limits.queue_per_client) {}

  // The lost-first-reply pitfall (PLATFORM.md): write only once the writer has matched the reader.
  bool awaitReader(const dds_support::Guid& guid, Clock::time_point until) {
    if (std::all_of(guid.begin(), guid.end(), [](uint8_t b) { return b == 0; })) return true;  // client sent none
    {
      std::lock_guard lock(matched_mutex);
      if (matched_readers.count(guid)) return true;
    }
    std::vector<dds_instance_handle_t> handles(64);
    for (;;) {
      const dds_return_t n = dds_get_matched_subscriptions(reply_writer, handles.data(), handles.size());
      if (n > static_cast<dds_return_t>(handles.size())) {
        handles.resize(n * 2);
        continue;
      }
      bool found = false;
      for (dds_return_t i = 0; i < n; ++i) {
        dds_builtintopic_endpoint_t* ep = dds_get_matched_subscription_data(reply_writer, handles[i]);
        if (!ep) continue;
        dds_support::Guid g;
        std::copy(std::begin(ep->key.v), std::end(ep->key.v), g.begin());
        dds_builtintopic_free_endpoint(ep);
        std::lock_guard lock(matched_mutex);
        // Bounded: a long-running daemon sees many short-lived clients.
        if (matched_readers.size() > 4096) matched_readers.clear();
        matched_readers.insert(g);
        found = found || g == guid;
      }
      if (found) return true;
      if (Clock::now() >= until) return false;
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
  }

  void reply(const RequestHeader& header, const Call& call, Answer& answer, Clock::time_point received,
             double queue_ms, double compute_ms) {
    if (!awaitReader(header.reply_reader_guid, Clock::now() + std::chrono::seconds(2))) {
      log->warn("client={} id={}: its reply reader is not matched after 2 s; writing anyway", header.client_id,
                header.request_id);
    }
    dds_return_t rc = DDS_RETCODE_OK;
    try {
      wire::WireReply w(header.client_id, header.request_id, answer);
      rc = dds_write(reply_writer, &w.sample());
    } catch (const std::exception& e) {
      rc = DDS_RETCODE_ERROR;
      log->error("client={} id={}: reply could not be encoded: {}", header.client_id, header.request_id, e.what());
    }
    ++served;
    const Status& st = statusOf(answer);
    const std::string size_fields = sizes(call);
    log->info("request client={} id={} kind={}{}{} queue_ms={:.3f} compute_ms={:.3f} total_ms={:.3f} status={}{}{}",
              header.client_id, header.request_id, kindName(call), size_fields.empty() ? "" : " ", size_fields, queue_ms, compute_ms,
              msBetween(received, Clock::now()), toString(st.code),
              st.message.empty() ? "" : " message=\"" + st.message + "\"",
              rc < 0 ? std::string(" write_error=") + dds_strretcode(rc) : "");
  }

  void refuse(const Queued& q, StatusCode code, const std::string& message) {
    Answer a = refusal(q.call, {code, message});
    reply(q.header, q.call, a, q.received, msBetween(q.received, Clock::now()), 0);
  }

  InfoAnswer info() {
    InfoAnswer a = core.info();
    a.queue_depth = static_cast<uint32_t>(queue.size());
    a.queue_limit = static_cast<uint32_t>(queue.totalLimit());
    a.requests_served = served.load();
    return a;
  }

  void accept(const swept_wire_Request& sample) {
    Queued q;
    q.received = Clock::now();
    q.header = wire::headerFromWire(sample.header);
    const Limits& limits = core.config().limits;
    const uint32_t timeout_ms = q.header.timeout_ms == 0 ? limits.default_timeout_ms
                                                         : std::min(q.header.timeout_ms, limits.max_timeout_ms);
    q.deadline = q.received + std::chrono::milliseconds(timeout_ms);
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
    if (q.header.client_id.empty()) {
      refuse(q, StatusCode::InvalidArgument, "client id: expected 1..64 characters, got an empty id");
      return;
    }
    if (std::holds_alternative<InfoCall>(q.call)) {  // health: never waits behind work
      Answer a = info();
      reply(q.header, q.call, a, q.received, 0, msBetween(q.received, Clock::now()));
      return;
    }
    const std::string client = q.header.client_id;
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
    for (;;) {
      dds_attach_t triggered[2];
      dds_waitset_wait(waitset, triggered, 2, DDS_SECS(1));
      bool stop = false;
      dds_read_guardcondition(stop_guard, &stop);
      if (stop) return;
      for (;;) {
        for (auto& s : samples) s = nullptr;
        const dds_return_t n = dds_take(request_reader, samples, infos, kBatch, kBatch);
        if (n <= 0) break;
        for (dds_return_t i = 0; i < n; ++i) {
          if (infos[i].valid_data) accept(*static_cast<const swept_wire_Request*>(samples[i]));
        }
        dds_return_loan(request_reader, samples, n);
      }
    }
  }

  void work() {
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
      Answer answer = core.handle(q.header.client_id, q.call);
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
      reply(q.header, q.call, answer, q.received, queue_ms, compute_ms);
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
  m.participant = Entity(check(dds_create_participant(dds.domain, nullptr, nullptr), "dds_create_participant"));
  const dds_entity_t pp = m.participant.get();
  const dds_entity_t request_topic =
      check(dds_create_topic(pp, &swept_wire_Request_desc, wire::kRequestTopic, nullptr, nullptr), "dds_create_topic");
  const dds_entity_t reply_topic =
      check(dds_create_topic(pp, &swept_wire_Reply_desc, wire::kReplyTopic, nullptr, nullptr), "dds_create_topic");
  dds_qos_t* pqos = dds_support::partitionQos(dds.partition);
  const dds_entity_t subscriber = check(dds_create_subscriber(pp, pqos, nullptr), "dds_create_subscriber");
  const dds_entity_t publisher = check(dds_create_publisher(pp, pqos, nullptr), "dds_create_publisher");
  dds_delete_qos(pqos);
  dds_qos_t* rqos = dds_support::topicQos(dds_support::kRequestSamples);
  m.request_reader = check(dds_create_reader(subscriber, request_topic, rqos, nullptr), "dds_create_reader");
  dds_delete_qos(rqos);
  dds_qos_t* wqos = dds_support::topicQos(dds_support::kReplySamples);
  m.reply_writer = check(dds_create_writer(publisher, reply_topic, wqos, nullptr), "dds_create_writer");
  dds_delete_qos(wqos);
  m.waitset = check(dds_create_waitset(pp), "dds_create_waitset");
  const dds_entity_t readcond = check(dds_create_readcondition(m.request_reader, DDS_ANY_STATE), "dds_create_readcondition");
  m.stop_guard = check(dds_create_guardcondition(pp), "dds_create_guardcondition");
  check(dds_waitset_attach(m.waitset, readcond, 0), "dds_waitset_attach");
  check(dds_waitset_attach(m.waitset, m.stop_guard, 1), "dds_waitset_attach");
  for (int w = 0; w < m.core.workers(); ++w) m.workers.emplace_back([&m] { m.work(); });
  m.receiver = std::thread([&m] { m.receive(); });
  const InfoAnswer info = m.info();
  for (const auto& model : info.models) {
    log->info("model name={} robot={} motion_type={} architecture=\"{}\" measured_mae_m={}", model.name, model.robot,
              model.motion_type, model.architecture, model.measured_mae_m);
  }
  log->info("serving domain={} partition={} device=\"{}\" topics={},{}", dds.domain, dds.partition, info.device,
            wire::kRequestTopic, wire::kReplyTopic);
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
    dds_wait_for_acks(m.reply_writer, DDS_SECS(2));
    m.log->info("stopped: {} requests answered, {} refused at shutdown", m.served.load(), left.size());
    m.participant.reset();
  });
}

const ServiceCore& Daemon::core() const { return impl_->core; }
uint64_t Daemon::requestsServed() const { return impl_->served.load(); }

}  // namespace swept::service
