#include "swept_client/client.hpp"

#include <unistd.h>

#include <atomic>
#include <condition_variable>
#include <map>
#include <mutex>
#include <optional>
#include <random>
#include <set>
#include <thread>

#include "dds_support.hpp"
#include "wire_convert.hpp"

namespace swept::service {

using dds_support::check;
using dds_support::Entity;
using Clock = std::chrono::steady_clock;

namespace {
std::string defaultClientId() {
  char host[65] = {0};
  gethostname(host, sizeof host - 1);
  std::random_device rd;
  const std::string id = std::string(host).substr(0, 40) + "/" + std::to_string(getpid()) + "/" +
                         std::to_string(rd() % 1000000);
  return id;
}
}  // namespace

struct Client::Impl {
  ClientOptions options;
  Entity participant;
  dds_support::Guid participant_guid{};
  std::string reply_partition;
  dds_entity_t request_writer = 0, reply_reader = 0;
  dds_entity_t waitset = 0, stop_guard = 0;
  dds_support::Guid reply_guid{};
  std::thread receiver;
  std::atomic<uint64_t> next_request_id{1};

  std::mutex mutex;
  std::condition_variable arrived;
  std::map<uint64_t, std::optional<Answer>> pending;  // only ids of calls still waiting

  // Whether a reply from `writer` may be acted on: "" when yes, else why not. The daemon is the
  // participant that reads our requests and writes our replies. With DDS Security every matched
  // participant was authenticated and its permissions allowed it; without, anyone can publish in
  // our reply partition (even with a wildcard), so a reply counts only while exactly one
  // participant publishes replies to us and it reads our requests.
  std::string trust(dds_instance_handle_t writer) {
    dds_support::MatchedEndpoint w;
    if (!dds_support::matchedEndpoint(reply_reader, writer, true, w)) return "a reply from a writer no longer matched";
    std::set<dds_support::Guid> repliers, servers;
    for (const auto& e : dds_support::matchedEndpoints(reply_reader, true)) repliers.insert(e.participant);
    for (const auto& e : dds_support::matchedEndpoints(request_writer, false)) servers.insert(e.participant);
    const std::string who = dds_support::participantId(w.participant);
    if (!options.security.enabled() && repliers.size() > 1) {
      std::string list;
      for (const auto& g : repliers) list += (list.empty() ? "" : " and ") + dds_support::participantId(g);
      return "refusing every reply: " + std::to_string(repliers.size()) + " participants publish swept_Reply in this "
             "client's reply partition '" + reply_partition + "' (" + list + ") and DDS Security is off, so none is "
             "authenticated as sweptd";
    }
    if (!servers.count(w.participant)) {
      return "refusing a reply from participant " + who + ": it does not read this client's requests, so it is not the "
             "sweptd this client talks to";
    }
    return "";
  }

  // Why a call got no reply, as far as this side can tell: nobody reads our requests (sweptd down,
  // another domain, partition or cell), or somebody does and did not answer. The second is most
  // often a request Cyclone drops on receipt before sweptd sees it, which sweptd therefore cannot
  // answer (service/README.md, Interface): one over sweptd's dds.max_message_mb, or one that does
  // not deserialise (a string field without its terminator or over its bound: this library never
  // writes one, an independent client may).
  std::string noReply(std::chrono::milliseconds waited) {
    std::set<dds_support::Guid> servers;
    for (const auto& e : dds_support::matchedEndpoints(request_writer, false)) servers.insert(e.participant);
    const std::string head = "no reply from sweptd within " + std::to_string(waited.count()) + " ms: ";
    if (servers.empty()) {
      return head + "no participant reads this client's requests (is sweptd running, in domain " +
             std::to_string(options.domain) + " and partition '" + options.partition + "'" +
             (options.security.enabled() ? ", with certificates of the same cell" : "") + "?)";
    }
    std::string list;
    for (const auto& g : servers) list += (list.empty() ? "" : ", ") + dds_support::participantId(g);
    return head + "participant " + list + " reads this client's requests but did not answer this one. sweptd answers "
           "every request it receives; Cyclone drops unread, before sweptd sees it, a request over sweptd's "
           "dds.max_message_mb or one that does not deserialise (a string without its terminator or over its bound, "
           "which this library never writes). Otherwise sweptd was busy past this call's timeout, or withheld the reply "
           "(its log says which)";
  }

  void receive() {
    constexpr int kBatch = 16;
    void* samples[kBatch];
    dds_sample_info_t infos[kBatch];
    dds_attach_t triggered[2];
    for (;;) {
      const dds_return_t n_triggered = dds_waitset_wait(waitset, triggered, 2, DDS_SECS(1));
      bool stop = false;
      if (dds_read_guardcondition(stop_guard, &stop) == DDS_RETCODE_OK && stop) return;
      if (n_triggered < 0) return;
      for (;;) {
        for (auto& s : samples) s = nullptr;
        const dds_return_t n = dds_take(reply_reader, samples, infos, kBatch, kBatch);
        if (n <= 0) break;
        for (dds_return_t i = 0; i < n; ++i) {
          if (!infos[i].valid_data) continue;
          const auto& reply = *static_cast<const swept_wire_Reply*>(samples[i]);
          const std::string distrust = trust(infos[i].publication_handle);
          std::lock_guard lock(mutex);
          if (!distrust.empty()) {
            // Not acted on: every waiting call fails with the reason, not only the one it names.
            for (auto& [id, answer] : pending) {
              if (!answer) answer = refusal(InfoCall{}, {StatusCode::NoReply, distrust});
            }
            arrived.notify_all();
            continue;
          }
          auto it = pending.find(reply.request_id);
          if (it != pending.end() && !it->second) {
            it->second = wire::answerFromWire(reply);
            arrived.notify_all();
          }
        }
        dds_return_loan(reply_reader, samples, n);
      }
    }
  }
};

Client::Client(ClientOptions options) : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  m.options = std::move(options);
  if (m.options.client_id.empty()) m.options.client_id = defaultClientId();
  if (m.options.client_id.size() > wire::kMaxIdLength) {
    throw std::invalid_argument("client id: expected at most 64 characters, got " +
                                std::to_string(m.options.client_id.size()));
  }
  if (!dds_support::isExactPartitionName(m.options.partition)) {
    throw std::invalid_argument("partition: expected a name without wildcards (*?[]\\), got '" + m.options.partition +
                                "' (Cyclone would match it as a pattern; sweptd refuses such clients)");
  }
  m.participant = Entity(dds_support::createParticipant(m.options.domain, m.options.security));
  const dds_entity_t pp = m.participant.get();
  m.participant_guid = dds_support::guidOf(pp);
  m.reply_partition = dds_support::replyPartition(m.options.partition, m.participant_guid);
  const wire::Topics topics = wire::createTopics(pp);
  // Requests in the daemon's partition; replies in our own, which only sweptd writes to.
  m.request_writer = dds_support::createWriter(pp, topics.request, m.options.partition, dds_support::kRequestSamples);
  m.reply_reader = dds_support::createReader(pp, topics.reply, m.reply_partition, dds_support::kReplySamples);
  m.reply_guid = dds_support::guidOf(m.reply_reader);
  const dds_support::ReaderWaitset waitset = dds_support::createReaderWaitset(pp, m.reply_reader);
  m.waitset = waitset.waitset;
  m.stop_guard = waitset.stop_guard;
  // Request ids start at the wall clock in microseconds, so that two runs under the same client id
  // (two swept-client invocations on one host) never reuse an id and take each other's replies.
  m.next_request_id = static_cast<uint64_t>(
      std::chrono::duration_cast<std::chrono::microseconds>(std::chrono::system_clock::now().time_since_epoch()).count());
  m.receiver = std::thread([&m] { m.receive(); });
  waitForService(m.options.connect_timeout);
}

Client::~Client() {
  dds_set_guardcondition(impl_->stop_guard, true);
  if (impl_->receiver.joinable()) impl_->receiver.join();
}

bool Client::waitForService(std::chrono::milliseconds timeout) {
  const auto until = Clock::now() + timeout;
  for (;;) {
    dds_publication_matched_status_t pub{};
    dds_subscription_matched_status_t sub{};
    dds_get_publication_matched_status(impl_->request_writer, &pub);
    dds_get_subscription_matched_status(impl_->reply_reader, &sub);
    if (pub.current_count > 0 && sub.current_count > 0) return true;
    if (Clock::now() >= until) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
}

const std::string& Client::clientId() const { return impl_->options.client_id; }
std::string Client::participantId() const { return dds_support::participantId(impl_->participant_guid); }
std::string Client::replyPartition() const { return impl_->reply_partition; }

namespace {
// What a request costs on the wire, roughly (the big parts: points, meshes, motions).
uint64_t approximateBytes(const Call& call) {
  uint64_t bytes = 256;
  auto motions = [&](const std::vector<MotionSpec>& ms) {
    for (const auto& m : ms) {
      bytes += 16;
      for (const auto& s : m.segments) bytes += 16 + 8 * (s.q0.size() + s.q1.size());
    }
  };
  if (const auto* s = std::get_if<SceneCall>(&call)) {
    bytes += 4 * s->scene.points.size() + 80 * s->scene.boxes.size();
    for (const auto& m : s->scene.meshes) bytes += 64 + 4 * (m.vertices.size() + m.triangles.size());
  } else if (const auto* e = std::get_if<EvaluateCall>(&call)) {
    motions(e->motions);
  } else if (const auto* f = std::get_if<FindFreeCall>(&call)) {
    motions(f->motions);
  }
  return bytes;
}
}  // namespace

Answer Client::call(const Call& call, std::chrono::milliseconds timeout) {
  Impl& m = *impl_;
  if (timeout.count() <= 0) timeout = m.options.request_timeout;
  RequestHeader header;
  header.client_id = m.options.client_id;
  header.request_id = m.next_request_id++;
  header.reply_reader_guid = m.reply_guid;
  header.timeout_ms = static_cast<uint32_t>(timeout.count());
  if (const uint64_t bytes = approximateBytes(call); bytes > (static_cast<uint64_t>(m.options.max_message_mb) << 20)) {
    return refusal(call, {StatusCode::ResourceExhausted,
                          "request: expected at most " + std::to_string(m.options.max_message_mb) + " MB on the wire "
                          "(sweptd drops larger messages unread: its dds.max_message_mb), got about " +
                              std::to_string(bytes >> 20) + " MB"});
  }
  std::optional<wire::WireRequest> request;
  try {
    request.emplace(header, call);
  } catch (const std::invalid_argument& e) {
    return refusal(call, {StatusCode::InvalidArgument, e.what()});
  }
  {
    std::lock_guard lock(m.mutex);
    m.pending[header.request_id];
  }
  const dds_return_t rc = dds_write(m.request_writer, &request->sample());
  std::unique_lock lock(m.mutex);
  auto it = m.pending.find(header.request_id);
  if (rc < 0) {
    m.pending.erase(it);
    return refusal(call, {StatusCode::NoReply, std::string("writing the request failed: ") + dds_strretcode(rc)});
  }
  const bool got = m.arrived.wait_until(lock, Clock::now() + timeout + m.options.reply_grace,
                                        [&] { return it->second.has_value(); });
  if (!got) {
    m.pending.erase(it);
    lock.unlock();
    return refusal(call, {StatusCode::NoReply, m.noReply(timeout + m.options.reply_grace)});
  }
  Answer answer = std::move(*it->second);
  m.pending.erase(it);
  if (!answers(answer, call) && statusOf(answer).ok()) {
    return refusal(call, {StatusCode::Internal, "reply of another kind than the request"});
  }
  if (!answers(answer, call)) return refusal(call, statusOf(answer));
  return answer;
}

SceneAnswer Client::uploadScene(const std::string& scene_id, const SceneSpec& scene, bool replace) {
  return std::get<SceneAnswer>(call(SceneCall{scene_id, replace ? SceneOp::Replace : SceneOp::Upload, scene}));
}

SceneAnswer Client::dropScene(const std::string& scene_id) {
  return std::get<SceneAnswer>(call(SceneCall{scene_id, SceneOp::Drop, {}}));
}

EvaluateAnswer Client::evaluate(const std::string& scene_id, const std::vector<MotionSpec>& motions,
                                const std::string& model) {
  return std::get<EvaluateAnswer>(call(EvaluateCall{scene_id, model, motions}));
}

EvaluateAnswer Client::evaluate(const std::string& scene_id, const std::vector<Motion>& motions,
                                const std::string& model) {
  std::vector<MotionSpec> specs;
  specs.reserve(motions.size());
  for (const auto& m : motions) specs.push_back(MotionSpec::from(m));
  return evaluate(scene_id, specs, model);
}

FindFreeAnswer Client::findFirstFree(const std::string& scene_id, const std::vector<MotionSpec>& motions,
                                     double margin, const std::string& model) {
  return std::get<FindFreeAnswer>(call(FindFreeCall{scene_id, model, motions, margin}));
}

FindFreeAnswer Client::findFirstFree(const std::string& scene_id, const std::vector<Motion>& motions,
                                     double margin, const std::string& model) {
  std::vector<MotionSpec> specs;
  specs.reserve(motions.size());
  for (const auto& m : motions) specs.push_back(MotionSpec::from(m));
  return findFirstFree(scene_id, specs, margin, model);
}

InfoAnswer Client::info() { return std::get<InfoAnswer>(call(InfoCall{})); }

std::vector<float> flattenPoints(const PointCloud& cloud) {
  return std::vector<float>(cloud.data(), cloud.data() + cloud.size());
}

}  // namespace swept::service
