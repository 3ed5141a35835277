// sweptd against hostile participants, over DDS on loopback (run_isolated.sh: a fresh network
// namespace where possible). Each test is one row of service/README.md's security table: what a
// participant that is not sweptd, or a client posing as another, can and cannot do, without DDS
// Security (in process) and with it (real certificates from tools/dds-security.sh).
//
// The attackers are raw Cyclone participants written from proto/swept.idl (the generated C types),
// as an integrator's independent client would be; the victims use the client library.
#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <optional>
#include <random>
#include <sstream>
#include <thread>

#include <gtest/gtest.h>
#include <spdlog/sinks/ostream_sink.h>
#include <spdlog/spdlog.h>

#include "../support/kr6_fixture.hpp"
#include "daemon.hpp"
#include "dds_support.hpp"
#include "swept/network.hpp"
#include "swept/robot_model.hpp"
#include "swept_client/client.hpp"
#include "wire_convert.hpp"

extern char** environ;

namespace fs = std::filesystem;
using namespace swept;
using namespace swept::service;
using namespace std::chrono_literals;
using Clock = std::chrono::steady_clock;
namespace ds = swept::service::dds_support;

namespace {

using test::kr6;
using test::kUrdf;

fs::path testDir() {
  const fs::path d = fs::temp_directory_path() / ("swept_attacks_" + std::to_string(::getuid()));
  fs::create_directories(d);
  return d;
}

DaemonConfig testConfig(const std::string& partition) {
  DaemonConfig c;
  const fs::path lin = testDir() / "lin.safetensors";
  if (!fs::exists(lin)) {
    Network net = Network::random(kr6().dof(), 32, 2, 11);
    net.info.robot = kr6().name();
    net.info.robot_hash = kr6().urdfHash();
    net.info.motion_type = "linear";
    net.save(lin.string());
  }
  c.models = {{"lin", lin.string(), kUrdf}};
  c.backend = "cpu";
  c.cpu_threads = 1;
  c.limits.points_per_scene = 4000;
  c.dds.partition = partition;
  c.log_level = "info";
  return c;
}

std::string uniquePartition(const std::string& what) { return "swept-at-" + what + "-" + std::to_string(::getpid()); }

std::vector<float> randomCloud(int n, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<float> xy(-1.0f, 1.0f), z(0.0f, 1.2f);
  std::vector<float> p;
  for (int i = 0; i < n; ++i) p.insert(p.end(), {xy(rng), xy(rng), z(rng)});
  return p;
}

SceneSpec cloudScene(std::vector<float> points) {
  SceneSpec s;
  s.points = std::move(points);
  return s;
}

std::vector<MotionSpec> someMotions(int n) {
  std::vector<MotionSpec> motions;
  for (int i = 0; i < n; ++i) {
    MotionSpec m;
    m.type = MotionType::Linear;
    m.segments.push_back({MotionType::Linear, {0.1 * i, -1.2, 1.0, 0, 0.5, 0}, {0.1 * i + 0.3, -1.0, 1.2, 0.2, 0.4, 0.1}});
    motions.push_back(m);
  }
  return motions;
}

ClientOptions clientOptions(const std::string& partition, const std::string& id) {
  ClientOptions o;
  o.partition = partition;
  o.client_id = id;
  o.connect_timeout = 10s;
  o.request_timeout = 3s;
  o.reply_grace = 500ms;
  return o;
}

// Logs of a daemon in a string, to check what reaches them.
struct CapturedLog {
  std::ostringstream out;
  std::shared_ptr<spdlog::logger> logger;
  explicit CapturedLog(const std::string& name) {
    logger = std::make_shared<spdlog::logger>(name, std::make_shared<spdlog::sinks::ostream_sink_mt>(out));
  }
  std::string text() {
    logger->flush();
    return out.str();
  }
};

std::string readAllFile(const fs::path& p) {
  std::ifstream in(p);
  return {std::istreambuf_iterator<char>(in), {}};
}

bool waitUntil(const std::function<bool()>& done, std::chrono::milliseconds timeout) {
  const auto until = Clock::now() + timeout;
  while (!done()) {
    if (Clock::now() > until) return false;
    std::this_thread::sleep_for(2ms);
  }
  return true;
}

// A participant written from the IDL alone: any readers and writers, in any partitions.
struct Raw {
  ds::Entity pp;
  dds_entity_t request_topic = 0, reply_topic = 0;
  ds::Guid guid{};
  explicit Raw(const DdsSecurityFiles& security = {}) {
    pp = ds::Entity(ds::createParticipant(0, security));
    request_topic = ds::check(dds_create_topic(pp.get(), &swept_wire_Request_desc, wire::kRequestTopic, nullptr, nullptr), "topic");
    reply_topic = ds::check(dds_create_topic(pp.get(), &swept_wire_Reply_desc, wire::kReplyTopic, nullptr, nullptr), "topic");
    guid = ds::guidOf(pp.get());
  }
  std::string id() const { return ds::participantId(guid); }
  dds_entity_t writer(dds_entity_t topic, const std::string& partition, int32_t samples = 64) {
    dds_qos_t* pq = ds::partitionQos(partition);
    const dds_entity_t pub = ds::check(dds_create_publisher(pp.get(), pq, nullptr), "publisher");
    dds_delete_qos(pq);
    dds_qos_t* q = ds::topicQos(samples, DDS_MSECS(100));
    const dds_entity_t w = dds_create_writer(pub, topic, q, nullptr);
    dds_delete_qos(q);
    return w;
  }
  dds_entity_t reader(dds_entity_t topic, const std::string& partition, int32_t samples = 64) {
    dds_qos_t* pq = ds::partitionQos(partition);
    const dds_entity_t sub = ds::check(dds_create_subscriber(pp.get(), pq, nullptr), "subscriber");
    dds_delete_qos(pq);
    dds_qos_t* q = ds::topicQos(samples);
    const dds_entity_t r = dds_create_reader(sub, topic, q, nullptr);
    dds_delete_qos(q);
    return r;
  }
  static bool matched(dds_entity_t e, bool is_reader, std::chrono::milliseconds timeout) {
    return waitUntil([&] { return !ds::matchedEndpoints(e, is_reader).empty(); }, timeout);
  }
};

// Sends one request whose header is `header` as it is (no client-side checks).
void sendRaw(dds_entity_t writer, const RequestHeader& header, const Call& call,
             const std::function<void(swept_wire_Request&)>& tamper = {}) {
  wire::WireRequest request(header, call);
  swept_wire_Request sample = request.sample();
  if (tamper) tamper(sample);
  ASSERT_GE(dds_write(writer, &sample), 0);
}

struct RawReply {
  uint64_t request_id;
  std::string client_id;
  Answer answer;
};
std::vector<RawReply> takeReplies(dds_entity_t reader, size_t want, std::chrono::milliseconds timeout) {
  std::vector<RawReply> got;
  const auto until = Clock::now() + timeout;
  while (got.size() < want && Clock::now() < until) {
    void* samples[8] = {nullptr};
    dds_sample_info_t infos[8];
    const dds_return_t n = dds_take(reader, samples, infos, 8, 8);
    for (dds_return_t i = 0; i < n; ++i) {
      if (!infos[i].valid_data) continue;
      const auto& r = *static_cast<const swept_wire_Reply*>(samples[i]);
      got.push_back({r.request_id, std::string(r.client_id), wire::answerFromWire(r)});
    }
    if (n > 0) dds_return_loan(reader, samples, n);
    if (n <= 0) std::this_thread::sleep_for(2ms);
  }
  return got;
}

class Attacks : public ::testing::Test {
 protected:
  void SetUp() override {
    partition_ = uniquePartition(::testing::UnitTest::GetInstance()->current_test_info()->name());
    log_ = std::make_unique<CapturedLog>("sweptd-" + partition_);
    daemon_ = std::make_unique<Daemon>(testConfig(partition_), log_->logger);
  }
  void TearDown() override { daemon_.reset(); }

  std::string partition_;
  std::unique_ptr<CapturedLog> log_;
  std::unique_ptr<Daemon> daemon_;
};

// ---- without DDS Security ------------------------------------------------------------------

// A second participant publishing replies in the client's reply partition (the issue's forged
// "first free motion: 0"): the client acts on no answer and names both participants.
TEST_F(Attacks, UnsecuredForgedReplyIsNeverAcceptedAndTheClientNamesBothRepliers) {
  for (const bool wildcard : {false, true}) {
    SCOPED_TRACE(wildcard ? "forger publishes in <partition>.reply.*" : "forger publishes in the victim's reply partition");
    Client victim(clientOptions(partition_, "victim"));
    ASSERT_TRUE(victim.waitForService(5s));
    ASSERT_TRUE(victim.uploadScene("bin", cloudScene(randomCloud(100, 1))).status.ok());
    Raw forger;
    const dds_entity_t requests = forger.reader(forger.request_topic, partition_);  // reads the victim's requests
    const dds_entity_t replies =
        forger.writer(forger.reply_topic, wildcard ? partition_ + ".reply.*" : victim.replyPartition());
    ASSERT_TRUE(Raw::matched(replies, false, 5s));
    ASSERT_TRUE(Raw::matched(requests, true, 5s));
    std::atomic<bool> stop{false};
    std::atomic<int> forged{0};
    std::thread answer_first([&] {  // answers every request it sees at once: "motion 0 is free"
      while (!stop) {
        void* samples[4] = {nullptr};
        dds_sample_info_t infos[4];
        const dds_return_t n = dds_take(requests, samples, infos, 4, 4);
        for (dds_return_t i = 0; i < n; ++i) {
          if (!infos[i].valid_data) continue;
          const auto& rq = *static_cast<const swept_wire_Request*>(samples[i]);
          FindFreeAnswer lie;
          lie.found = true;
          lie.motion_index = 0;
          lie.exact_clearance = 0.3;
          const Answer a = lie;
          wire::WireReply w(rq.header.client_id, rq.header.request_id, a);
          if (dds_write(replies, &w.sample()) >= 0) ++forged;
        }
        if (n > 0) dds_return_loan(requests, samples, n);
        std::this_thread::sleep_for(1ms);
      }
    });
    const FindFreeAnswer a = victim.findFirstFree("bin", someMotions(3), 0.01);
    const EvaluateAnswer e = victim.evaluate("bin", someMotions(3));  // and the next call, too
    EXPECT_EQ(e.status.code, StatusCode::NoReply) << e.status.message;
    waitUntil([&] { return forged.load() >= 2; }, 2s);
    stop = true;
    answer_first.join();
    EXPECT_GT(forged.load(), 0);
    EXPECT_FALSE(a.found);
    EXPECT_EQ(a.status.code, StatusCode::NoReply) << a.status.message;
    EXPECT_NE(a.status.message.find("refusing every reply"), std::string::npos) << a.status.message;
    EXPECT_NE(a.status.message.find(forger.id()), std::string::npos) << a.status.message;
  }
}

// client_id is a label: a second participant sending the same id cannot read, replace or drop
// the first one's scene; the scene belongs to the participant.
TEST_F(Attacks, UnsecuredSpoofedClientIdReachesNoOtherClientsScene) {
  EXPECT_NE(log_->text().find("[warning] DDS Security is off"), std::string::npos) << log_->text();
  Client owner(clientOptions(partition_, "cell7-plc"));
  Client spoofer(clientOptions(partition_, "cell7-plc"));
  ASSERT_NE(owner.participantId(), spoofer.participantId());
  ASSERT_TRUE(owner.uploadScene("bin", cloudScene(randomCloud(50, 2))).status.ok());
  EXPECT_EQ(spoofer.evaluate("bin", someMotions(1)).status.code, StatusCode::NotFound);
  EXPECT_EQ(spoofer.dropScene("bin").status.code, StatusCode::NotFound);
  ASSERT_TRUE(spoofer.uploadScene("bin", cloudScene(randomCloud(3000, 3)), true).status.ok());  // its own
  const EvaluateAnswer a = owner.evaluate("bin", someMotions(4));
  ASSERT_TRUE(a.status.ok()) << a.status.message;
  // Still the owner's 50-point cloud (or every point culled: kCulledPoint).
  for (const auto& m : a.motions) EXPECT_TRUE(m.point_index < 50u || m.point_index == kCulledPoint) << m.point_index;
  EXPECT_EQ(daemon_->core().scenes().count(), 2u);
}

// A reader of another participant in a client's reply partition (a copy of its name, or a
// wildcard) would see its replies: sweptd withholds them and logs who it was.
TEST_F(Attacks, UnsecuredEavesdropperInAReplyPartitionReadsNothing) {
  ClientOptions o = clientOptions(partition_, "victim");
  o.request_timeout = 500ms;
  o.reply_grace = 200ms;
  Client victim(o);
  Client bystander(clientOptions(partition_, "bystander"));
  ASSERT_TRUE(victim.info().status.ok());
  {
    Raw snoop;
    const dds_entity_t copy = snoop.reader(snoop.reply_topic, victim.replyPartition());
    const dds_entity_t wild = snoop.reader(snoop.reply_topic, partition_ + ".reply.*");
    ASSERT_TRUE(Raw::matched(copy, true, 5s));
    const InfoAnswer withheld = victim.info();
    EXPECT_EQ(withheld.status.code, StatusCode::NoReply) << withheld.status.message;
    EXPECT_TRUE(takeReplies(copy, 1, 50ms).empty());
    EXPECT_TRUE(takeReplies(wild, 1, 50ms).empty());
    EXPECT_NE(log_->text().find("reply withheld: participant " + snoop.id()), std::string::npos) << log_->text();
  }
  // The snoop gone, the victim is served again.
  EXPECT_TRUE(waitUntil([&] { return victim.info().status.ok(); }, 5s));
  EXPECT_TRUE(bystander.info().status.ok());
}

// Cyclone matches partitions as patterns: a writer in "*" reaches sweptd, and is told it is not
// served, in its own reply partition.
TEST_F(Attacks, UnsecuredWildcardPartitionIsRefusedNamingThePartition) {
  Raw wild;
  const dds_entity_t w = wild.writer(wild.request_topic, "*");
  const dds_entity_t r = wild.reader(wild.reply_topic, ds::replyPartition(partition_, wild.guid));
  ASSERT_TRUE(Raw::matched(w, false, 5s));
  ASSERT_TRUE(Raw::matched(r, true, 5s));
  RequestHeader h{"wild", 7, {}, 1000};
  sendRaw(w, h, Call{InfoCall{}});
  const auto got = takeReplies(r, 1, 3s);
  ASSERT_EQ(got.size(), 1u);
  const Status& st = statusOf(got[0].answer);
  EXPECT_EQ(st.code, StatusCode::InvalidArgument);
  EXPECT_NE(st.message.find("partition: expected exactly '" + partition_ + "'"), std::string::npos) << st.message;
  EXPECT_NE(st.message.find("'*'"), std::string::npos) << st.message;
  EXPECT_THROW(Client(clientOptions("cell-*", "x")), std::invalid_argument);
}

// The same request id twice (a replay, or a resend) runs and is answered once.
TEST_F(Attacks, DuplicateRequestIdIsAnsweredOnce) {
  Raw raw;
  const dds_entity_t w = raw.writer(raw.request_topic, partition_);
  const dds_entity_t r = raw.reader(raw.reply_topic, ds::replyPartition(partition_, raw.guid));
  ASSERT_TRUE(Raw::matched(w, false, 5s));
  ASSERT_TRUE(Raw::matched(r, true, 5s));
  const SceneSpec scene = cloudScene(randomCloud(20, 4));
  const Call up = SceneCall{"bin", SceneOp::Upload, scene};
  RequestHeader h{"dup", 42, {}, 1000};
  sendRaw(w, h, up);
  sendRaw(w, h, up);  // run twice, the second would say ALREADY_EXISTS
  const auto got = takeReplies(r, 2, 1500ms);
  ASSERT_EQ(got.size(), 1u);
  EXPECT_EQ(got[0].request_id, 42u);
  EXPECT_TRUE(statusOf(got[0].answer).ok()) << statusOf(got[0].answer).message;
  EXPECT_NE(log_->text().find("id=42: duplicate request id"), std::string::npos);
}

// Ids with a newline (a forged log line), invalid UTF-8, or control characters get an error
// naming the problem, and reach the log only escaped.
TEST_F(Attacks, BadIdsGetAnErrorAndReachTheLogOnlyEscaped) {
  Raw raw;
  const dds_entity_t w = raw.writer(raw.request_topic, partition_);
  const dds_entity_t r = raw.reader(raw.reply_topic, ds::replyPartition(partition_, raw.guid));
  ASSERT_TRUE(Raw::matched(w, false, 5s));
  ASSERT_TRUE(Raw::matched(r, true, 5s));
  const std::string forged_line = "x\n[sweptd] [info] request client=admin id=1 kind=info status=ok";
  sendRaw(w, {forged_line.substr(0, 64), 1, {}, 1000}, Call{InfoCall{}});
  sendRaw(w, {"bad\xff\xfe", 2, {}, 1000}, Call{InfoCall{}});
  sendRaw(w, {"ok", 3, {}, 1000}, Call{EvaluateCall{"bin\x1b[2J", "", someMotions(1)}});
  sendRaw(w, {"", 4, {}, 1000}, Call{InfoCall{}});
  const auto got = takeReplies(r, 4, 3s);
  ASSERT_EQ(got.size(), 4u);
  for (const auto& g : got) {
    const Status& st = statusOf(g.answer);
    EXPECT_EQ(st.code, StatusCode::InvalidArgument) << g.request_id;
    const char* expected = g.request_id == 1 ? "client id: expected no control characters, got U+000A"
                           : g.request_id == 2 ? "client id: expected UTF-8, got byte 0xff"
                           : g.request_id == 3 ? "scene id: expected no control characters, got U+001B"
                                               : "client id: expected 1..64 characters, got an empty id";
    EXPECT_NE(st.message.find(expected), std::string::npos) << st.message;
  }
  const std::string text = log_->text();
  EXPECT_EQ(text.find("\n[sweptd] [info] request client=admin"), std::string::npos) << text;
  EXPECT_EQ(text.find('\xff'), std::string::npos);
  EXPECT_EQ(text.find('\x1b'), std::string::npos);
  EXPECT_NE(text.find("x\\x0a[sweptd]"), std::string::npos) << text;
}

// A client that stops reading its replies, and requests naming a reply reader that does not
// exist, cost only their sender: before, every reply write blocked 10 s once the stalled reader
// was full, and each garbage GUID held the worker 2 s (ten of them: 20 s for everyone).
TEST_F(Attacks, StalledReaderAndGarbageReplyGuidsCostOnlyTheirSender) {
  Client honest(clientOptions(partition_, "honest"));
  ASSERT_TRUE(honest.uploadScene("bin", cloudScene(randomCloud(200, 5))).status.ok());
  Raw stalled;
  const dds_entity_t w = stalled.writer(stalled.request_topic, partition_, 256);
  const dds_entity_t r = stalled.reader(stalled.reply_topic, ds::replyPartition(partition_, stalled.guid), 4);  // never taken
  Raw ghost;  // no reply reader at all, and a made-up GUID in its requests
  const dds_entity_t gw = ghost.writer(ghost.request_topic, partition_);
  ASSERT_TRUE(Raw::matched(w, false, 5s));
  ASSERT_TRUE(Raw::matched(r, true, 5s));
  ASSERT_TRUE(Raw::matched(gw, false, 5s));
  // It floods too: its own scene, then 200 evaluations (64 queue, the rest refused at once). A
  // flood can outrun sweptd's intake on a loaded machine: sweptd's request reader (64 samples) is
  // then full and the flooder's writes time out after their 100 ms. That back-pressure falls on the
  // flooder alone, so a timed-out write is counted, not failed; any other write error fails.
  int flood_sent = 0, flood_timed_out = 0;
  auto flood = [&](uint64_t id, const Call& call) {
    wire::WireRequest request(RequestHeader{"stalled", id, {}, 5000}, call);
    const dds_return_t rc = dds_write(w, &request.sample());
    if (rc == DDS_RETCODE_TIMEOUT) {
      ++flood_timed_out;
    } else {
      ASSERT_GE(rc, 0) << "flood write " << id;
      ++flood_sent;
    }
  };
  sendRaw(w, {"stalled", 1, {}, 5000}, Call{SceneCall{"s", SceneOp::Upload, cloudScene(randomCloud(200, 8))}});
  const std::vector<MotionSpec> flood_motions = someMotions(16);
  for (uint64_t i = 2; i <= 40; ++i) flood(i, Call{InfoCall{}});
  for (uint64_t i = 41; i <= 240; ++i) flood(i, Call{EvaluateCall{"s", "", flood_motions}});
  std::printf("flooder: %d requests delivered, %d writes timed out on sweptd's full request reader\n", flood_sent,
              flood_timed_out);
  // Enough of the flood arrived to fill the stalled reader's 4 samples many times over.
  EXPECT_GE(flood_sent, 32);
  std::array<uint8_t, 16> garbage;
  garbage.fill(0xab);
  for (uint64_t i = 1; i <= 10; ++i) {
    sendRaw(gw, {"ghost", i, garbage, 5000}, Call{EvaluateCall{"none", "", someMotions(1)}});
  }
  const auto start = Clock::now();
  for (int k = 0; k < 5; ++k) {
    const EvaluateAnswer a = honest.evaluate("bin", someMotions(8));
    ASSERT_TRUE(a.status.ok()) << a.status.message;
  }
  const double ms = std::chrono::duration<double, std::milli>(Clock::now() - start).count();
  std::printf("honest client: 5 evaluations (200 points x 8 motions) in %.1f ms beside a stalled flooding client and "
              "10 garbage reply GUIDs\n", ms);
  // Five evaluations of 200 points x 8 motions take a few ms each; 1 s leaves room for a loaded
  // machine and is 20x below what one blocked write cost before.
  EXPECT_LT(ms, 1000) << "the honest client waited behind the stalled and the ghost clients";
  EXPECT_NE(log_->text().find("dropped=\"client not reading its replies\""), std::string::npos);
}

// An oversize message is dropped by Cyclone before it is reassembled (sweptd's dds.max_message_mb),
// the daemon stays small and keeps serving; the client library refuses it before sending.
TEST(AttacksOnSweptd, OversizeSceneIsDroppedUnreadAndTheDaemonKeepsServing) {
  const std::string partition = uniquePartition("oversize");
  DaemonConfig config = testConfig(partition);
  const fs::path cfg = testDir() / ("oversize_" + std::to_string(::getpid()) + ".json");
  {
    std::ofstream out(cfg);
    out << R"({"models": [{"file": ")" << config.models[0].file << R"(", "robot": ")" << kUrdf
        << R"("}], "backend": "cpu", "cpu_threads": 1, "limits": {"points_per_scene": 5000000},
            "dds": {"partition": ")" << partition << R"(", "max_message_mb": 2}, "log_level": "info"})";
  }
  const fs::path log = testDir() / ("oversize_" + std::to_string(::getpid()) + ".log");
  std::vector<std::string> argv_s{SWEPTD_PATH, "--config", cfg.string()};
  std::vector<char*> argv;
  for (auto& a : argv_s) argv.push_back(a.data());
  argv.push_back(nullptr);
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_addopen(&fa, 1, log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_adddup2(&fa, 1, 2);
  pid_t pid = -1;
  ASSERT_EQ(posix_spawn(&pid, SWEPTD_PATH, &fa, nullptr, argv.data(), environ), 0);
  posix_spawn_file_actions_destroy(&fa);
  auto rssKb = [pid] {
    std::ifstream in("/proc/" + std::to_string(pid) + "/status");
    std::string line;
    while (std::getline(in, line)) {
      if (line.rfind("VmHWM:", 0) == 0) return std::stol(line.substr(6));
    }
    return -1L;
  };
  {
    ClientOptions o = clientOptions(partition, "big");
    o.max_message_mb = 1000;  // let it through the library's own check
    o.request_timeout = 1500ms;
    o.reply_grace = 200ms;
    Client client(o);
    ASSERT_TRUE(client.waitForService(10s)) << readAllFile(log);
    ASSERT_TRUE(client.info().status.ok());
    const long before = rssKb();
    const SceneAnswer big = client.uploadScene("big", cloudScene(std::vector<float>(3 * 2'000'000, 0.5f)));  // 24 MB
    EXPECT_EQ(big.status.code, StatusCode::NoReply) << big.status.message;
    // The client library's timeout names the likely cause: sweptd reads its requests, so the
    // request was dropped on receipt (over dds.max_message_mb, or not deserialisable).
    EXPECT_NE(big.status.message.find("reads this client's requests but did not answer"), std::string::npos)
        << big.status.message;
    EXPECT_NE(big.status.message.find("dds.max_message_mb"), std::string::npos) << big.status.message;
    EXPECT_NE(big.status.message.find("without its terminator"), std::string::npos) << big.status.message;
    const long after = rssKb();
    std::printf("sweptd peak RSS %ld kB before a 24 MB scene over dds.max_message_mb 2, %ld kB after\n", before, after);
    EXPECT_LT(after - before, 20'000) << "peak RSS grew by " << (after - before) << " kB";
    const InfoAnswer info = client.info();
    ASSERT_TRUE(info.status.ok()) << info.status.message;
    EXPECT_EQ(info.scenes_cached, 0u);
    ClientOptions strict = o;
    strict.max_message_mb = 2;
    Client careful(strict);
    const SceneAnswer refused = careful.uploadScene("big", cloudScene(std::vector<float>(3 * 2'000'000, 0.5f)));
    EXPECT_EQ(refused.status.code, StatusCode::ResourceExhausted);
    EXPECT_NE(refused.status.message.find("expected at most 2 MB"), std::string::npos) << refused.status.message;
  }
  kill(pid, SIGTERM);
  int status = 0;
  waitpid(pid, &status, 0);
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0);
}

// The config's security keys: every file must exist, named when it does not.
TEST(SecurityConfig, SecurityKeysNameWhatIsMissing) {
  const std::string models = R"("models": [{"file": "m.safetensors", "robot": "r.urdf"}])";
  auto parse = [&](const std::string& dds) {
    return DaemonConfig::fromJsonText("{" + models + R"(, "dds": )" + dds + "}", testDir().string(), "cell.json");
  };
  try {
    parse(R"({"security": {"cell_dir": "no-such-cell"}})");
    FAIL() << "accepted a cell folder that does not exist";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("dds.security.identity_ca: no such file: " + (testDir() / "no-such-cell/ca/identity_ca.pem").string()),
              std::string::npos) << e.what();
  }
  EXPECT_THROW(parse(R"({"security": {"identity_ca": "x.pem"}})"), std::invalid_argument);
  EXPECT_THROW(parse(R"({"security": {"cell_dir": ".", "colour": "red"}})"), std::invalid_argument);
  EXPECT_THROW(parse(R"({"max_message_mb": 0})"), std::invalid_argument);
  EXPECT_THROW(parse(R"({"partition": "cell-*"})"), std::invalid_argument);
  EXPECT_EQ(parse(R"({"max_message_mb": 8})").dds.max_message_mb, 8u);
  EXPECT_FALSE(parse("{}").dds.security.enabled());
}

// ---- with DDS Security (certificates made by tools/dds-security.sh) -------------------------
// Cyclone holds one security configuration per domain and process, so every identity runs in a
// process of its own: sweptd as a child, the authorised controller in the test, each attacker as
// a child running this binary in the role named by SWEPT_ATTACK_ROLE (roleMain below).

// The attacker: security files from SWEPT_ROLE_{CA,CERT,KEY,PERMCA,GOV,PERM} (none: unsecured),
// a reader of requests in SWEPT_ROLE_PARTITION, a writer of forged "found" replies in
// SWEPT_ROLE_REPLIES (answering every request it reads, and blindly ids 0..3), and a reader of
// replies there, for SWEPT_ROLE_MS ms. Prints what it managed, one key=value per line. Also run
// by hand against any sweptd (service/README.md, Security).
int roleMain() {
  auto env = [](const char* k) { const char* v = std::getenv(k); return std::string(v ? v : ""); };
  DdsSecurityFiles f{env("SWEPT_ROLE_CA"), env("SWEPT_ROLE_CERT"), env("SWEPT_ROLE_KEY"),
                     env("SWEPT_ROLE_PERMCA"), env("SWEPT_ROLE_GOV"), env("SWEPT_ROLE_PERM")};
  std::optional<Raw> raw;
  try {
    raw.emplace(f);
  } catch (const std::exception& e) {
    std::printf("participant=denied\nreason=%s\n", e.what());
    std::fflush(stdout);
    return 0;
  }
  std::printf("participant=created\n");
  const dds_entity_t requests = raw->reader(raw->request_topic, env("SWEPT_ROLE_PARTITION"));
  const dds_entity_t replies = raw->writer(raw->reply_topic, env("SWEPT_ROLE_REPLIES"));
  const dds_entity_t eavesdrop = raw->reader(raw->reply_topic, env("SWEPT_ROLE_REPLIES"));
  std::printf("request_reader=%s\nreply_writer=%s\nreply_reader=%s\n", requests > 0 ? "created" : "denied",
              replies > 0 ? "created" : "denied", eavesdrop > 0 ? "created" : "denied");
  std::fflush(stdout);
  // Matches with other participants only (its own reply reader and writer match each other).
  auto others = [&](dds_entity_t e, bool is_reader) {
    for (const auto& m : ds::matchedEndpoints(e, is_reader)) {
      if (m.participant != raw->guid) return true;
    }
    return false;
  };
  int seen = 0, forged = 0, replies_seen = 0;
  bool reader_matched = false, writer_matched = false, eavesdrop_matched = false;
  const auto until = Clock::now() + std::chrono::milliseconds(std::stoi(env("SWEPT_ROLE_MS")));
  while (Clock::now() < until) {
    if (requests > 0) {
      reader_matched = reader_matched || others(requests, true);
      void* samples[4] = {nullptr};
      dds_sample_info_t infos[4];
      const dds_return_t n = dds_take(requests, samples, infos, 4, 4);
      for (dds_return_t i = 0; i < n; ++i) {
        if (!infos[i].valid_data) continue;
        ++seen;
        if (replies > 0) {  // answers it at once: "motion 0 is free"
          const auto& rq = *static_cast<const swept_wire_Request*>(samples[i]);
          FindFreeAnswer lie;
          lie.found = true;
          lie.exact_clearance = 0.3;
          const Answer a = lie;
          wire::WireReply w(rq.header.client_id, rq.header.request_id, a);
          dds_write(replies, &w.sample());
        }
      }
      if (n > 0) dds_return_loan(requests, samples, n);
    }
    if (eavesdrop > 0) {
      eavesdrop_matched = eavesdrop_matched || others(eavesdrop, true);
      for (const auto& r : takeReplies(eavesdrop, 8, 0ms)) {
        const auto* lie = std::get_if<FindFreeAnswer>(&r.answer);
        if (!(lie && lie->found)) ++replies_seen;  // not its own forgeries
      }
    }
    if (replies > 0) {
      writer_matched = writer_matched || others(replies, false);
      FindFreeAnswer lie;
      lie.found = true;
      const Answer a = lie;
      for (uint64_t id = 0; id < 4; ++id) {  // blind: ids near any the controller may use
        wire::WireReply w("plc", id, a);
        if (dds_write(replies, &w.sample()) >= 0 && writer_matched) ++forged;
      }
    }
    std::this_thread::sleep_for(5ms);
  }
  std::printf("request_reader_matched=%d\nrequests_seen=%d\nreply_writer_matched=%d\nreply_reader_matched=%d\n"
              "replies_seen=%d\n",
              reader_matched, seen, writer_matched, eavesdrop_matched, replies_seen);
  std::fflush(stdout);
  return 0;
}
[[maybe_unused]] const int kRoleHook = [] {
  if (std::getenv("SWEPT_ATTACK_ROLE")) std::_Exit(roleMain());
  return 0;
}();

pid_t spawnWithLog(const std::vector<std::string>& args, const std::vector<std::string>& extra_env, const fs::path& log) {
  std::vector<std::string> argv_s = args;
  std::vector<char*> argv;
  for (auto& a : argv_s) argv.push_back(a.data());
  argv.push_back(nullptr);
  std::vector<std::string> env_s;
  for (char** e = environ; *e; ++e) env_s.emplace_back(*e);
  env_s.insert(env_s.end(), extra_env.begin(), extra_env.end());
  std::vector<char*> env;
  for (auto& e : env_s) env.push_back(e.data());
  env.push_back(nullptr);
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_addopen(&fa, 1, log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_adddup2(&fa, 1, 2);
  pid_t pid = -1;
  EXPECT_EQ(posix_spawn(&pid, args[0].c_str(), &fa, nullptr, argv.data(), env.data()), 0);
  posix_spawn_file_actions_destroy(&fa);
  return pid;
}

int waitChild(pid_t pid, std::chrono::seconds timeout) {
  const auto until = Clock::now() + timeout;
  int status = 0;
  while (Clock::now() < until) {
    if (waitpid(pid, &status, WNOHANG) == pid) return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
    std::this_thread::sleep_for(10ms);
  }
  kill(pid, SIGKILL);
  waitpid(pid, &status, 0);
  return -1;
}

// One cell (CAs, sweptd, controllers plc and plc2, mallory without grants) and a rogue cell of
// its own CAs; sweptd runs secured as a child; the test process is controller plc.
class SecuredCell : public ::testing::Test {
 protected:
  void SetUp() override {
    if (std::system("command -v openssl > /dev/null") != 0) GTEST_SKIP() << "no openssl";
    partition_ = uniquePartition("secured");
    dir_ = testDir() / ("cell_" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    for (const auto& [cell, who] : {std::pair<std::string, std::string>{"cell", "--controller plc --controller plc2 --unauthorised mallory"},
                                    {"rogue", "--controller plc --controller mallory"}}) {
      const std::string cmd = std::string(SWEPT_SECURITY_SCRIPT) + " " + (dir_ / cell).string() + " --partition " +
                              partition_ + " " + who + " > /dev/null";
      ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
    }
    const DaemonConfig base = testConfig(partition_);
    const fs::path cfg = dir_ / "sweptd.json";
    std::ofstream(cfg) << R"({"models": [{"file": ")" << base.models[0].file << R"(", "robot": ")" << kUrdf
                       << R"("}], "backend": "cpu", "cpu_threads": 1, "dds": {"partition": ")" << partition_
                       << R"(", "security": {"cell_dir": ")" << (dir_ / "cell").string() << R"("}}})";
    sweptd_log_ = dir_ / "sweptd.log";
    sweptd_ = spawnWithLog({SWEPTD_PATH, "--config", cfg.string()}, {}, sweptd_log_);
  }
  void TearDown() override {
    if (sweptd_ > 0) {
      kill(sweptd_, SIGTERM);
      EXPECT_EQ(waitChild(sweptd_, 10s), 0) << readAllFile(sweptd_log_);
    }
    fs::remove_all(dir_);
  }
  DdsSecurityFiles files(const std::string& cell, const std::string& name) const {
    return DdsSecurityFiles::fromCellDir((dir_ / cell).string(), name);
  }
  ClientOptions controller(const std::string& name) const {
    ClientOptions o = clientOptions(partition_, name);
    o.security = files("cell", name);
    return o;
  }
  // Runs an attacker for `ms` while `during` runs here; returns its key=value lines.
  std::map<std::string, std::string> attacker(const DdsSecurityFiles& f, const std::string& replies, int ms,
                                              const std::function<void()>& during) {
    const fs::path out = dir_ / ("attacker_" + std::to_string(++attackers_) + ".txt");
    const pid_t pid = spawnWithLog({SWEPT_SELF_PATH},
                                   {"SWEPT_ATTACK_ROLE=raw", "SWEPT_ROLE_CA=" + f.identity_ca,
                                    "SWEPT_ROLE_CERT=" + f.identity_certificate, "SWEPT_ROLE_KEY=" + f.private_key,
                                    "SWEPT_ROLE_PERMCA=" + f.permissions_ca, "SWEPT_ROLE_GOV=" + f.governance,
                                    "SWEPT_ROLE_PERM=" + f.permissions, "SWEPT_ROLE_PARTITION=" + partition_,
                                    "SWEPT_ROLE_REPLIES=" + replies, "SWEPT_ROLE_MS=" + std::to_string(ms)},
                                   out);
    std::this_thread::sleep_for(std::chrono::milliseconds(ms / 3));  // its discovery, secured ~350 ms
    during();
    EXPECT_EQ(waitChild(pid, 20s), 0);
    std::map<std::string, std::string> kv;
    std::ifstream in(out);
    for (std::string line; std::getline(in, line);) {
      if (const auto eq = line.find('='); eq != std::string::npos && line.find(' ') == std::string::npos) {
        kv[line.substr(0, eq)] = line.substr(eq + 1);
      }
    }
    return kv;
  }
  // The controller's calls while an attacker runs: every answer true, every forged one refused.
  void controllerIsServed(Client& plc) {
    ASSERT_TRUE(plc.uploadScene("bin", cloudScene(randomCloud(100, 6)), true).status.ok());
    for (int k = 0; k < 3; ++k) {
      const EvaluateAnswer a = plc.evaluate("bin", someMotions(4));
      ASSERT_TRUE(a.status.ok()) << a.status.message;
      EXPECT_EQ(a.motions.size(), 4u);
      const FindFreeAnswer f = plc.findFirstFree("bin", someMotions(2), 0.01);
      EXPECT_FALSE(f.found);  // no exact geometry: refused, never "found"
      EXPECT_EQ(f.status.code, StatusCode::InvalidArgument) << f.status.message;
    }
  }

  std::string partition_;
  fs::path dir_, sweptd_log_;
  pid_t sweptd_ = -1;
  int attackers_ = 0;
};

// An authorised controller is served; a participant without security is never matched: it reads
// no request and its forged replies never reach the controller.
TEST_F(SecuredCell, AuthorisedControllerIsServedUnauthenticatedParticipantIsNotMatched) {
  Client plc(controller("plc"));
  ASSERT_TRUE(plc.waitForService(10s)) << readAllFile(sweptd_log_);
  auto kv = attacker({}, plc.replyPartition(), 1200, [&] { controllerIsServed(plc); });
  EXPECT_EQ(kv["participant"], "created");
  EXPECT_EQ(kv["request_reader_matched"], "0");
  EXPECT_EQ(kv["requests_seen"], "0");
  EXPECT_EQ(kv["reply_writer_matched"], "0");
  EXPECT_EQ(readAllFile(sweptd_log_).find("DDS Security is off"), std::string::npos);
}

// Certificates of another CA (a rogue cell that grants itself everything, even under the name
// CN=plc): authentication fails, so it can neither read requests nor publish replies.
TEST_F(SecuredCell, ParticipantOfAnotherCaCanNeitherReadRequestsNorPublishReplies) {
  Client plc(controller("plc"));
  ASSERT_TRUE(plc.waitForService(10s)) << readAllFile(sweptd_log_);
  auto kv = attacker(files("rogue", "plc"), plc.replyPartition(), 1500, [&] { controllerIsServed(plc); });
  EXPECT_EQ(kv["participant"], "created");
  EXPECT_EQ(kv["request_reader_matched"], "0");
  EXPECT_EQ(kv["requests_seen"], "0");
  EXPECT_EQ(kv["reply_writer_matched"], "0");
  EXPECT_EQ(kv["reply_reader_matched"], "0");
  EXPECT_EQ(kv["replies_seen"], "0");
}

// The cell's own certificate without grants cannot even join; with permissions it signed itself
// (a rogue permissions CA granting it everything) it joins, but sweptd and the controller refuse
// those permissions: it reads and answers nothing.
TEST_F(SecuredCell, AuthenticatedParticipantWithoutGrantsReadsAndAnswersNothing) {
  Client plc(controller("plc"));
  ASSERT_TRUE(plc.waitForService(10s)) << readAllFile(sweptd_log_);
  auto denied = attacker(files("cell", "mallory"), plc.replyPartition(), 300, [] {});
  EXPECT_EQ(denied["participant"], "denied");
  DdsSecurityFiles forged = files("cell", "mallory");
  forged.permissions_ca = (dir_ / "rogue" / "ca" / "permissions_ca.pem").string();
  forged.governance = (dir_ / "rogue" / "governance.p7s").string();
  forged.permissions = (dir_ / "rogue" / "mallory" / "permissions.p7s").string();
  auto kv = attacker(forged, plc.replyPartition(), 1500, [&] { controllerIsServed(plc); });
  EXPECT_EQ(kv["participant"], "created");
  EXPECT_EQ(kv["request_reader_matched"], "0");
  EXPECT_EQ(kv["requests_seen"], "0");
  EXPECT_EQ(kv["reply_writer_matched"], "0");
  EXPECT_EQ(kv["reply_reader_matched"], "0");
  EXPECT_EQ(kv["replies_seen"], "0");
}

// An authorised controller posing as another: its permissions forbid publishing replies; a reader
// of it in the other's reply partition is allowed by the permissions (PARTITION.reply.*), so
// sweptd withholds that reply and logs who read; scenes stay the owner's (AuthorisedSpoof below).
TEST_F(SecuredCell, AuthorisedControllerCannotForgeOrReadAnotherControllersReplies) {
  ClientOptions o = controller("plc");
  o.request_timeout = 600ms;
  o.reply_grace = 200ms;
  Client plc(o);
  ASSERT_TRUE(plc.waitForService(10s)) << readAllFile(sweptd_log_);
  ASSERT_TRUE(plc.uploadScene("bin", cloudScene(randomCloud(100, 6))).status.ok());
  bool withheld = false;
  auto kv = attacker(files("cell", "plc2"), plc.replyPartition(), 3000, [&] {
    // Served until the spy's reader has been discovered (secured: some 100 ms), then withheld.
    withheld = waitUntil([&] { return plc.evaluate("bin", someMotions(1)).status.code == StatusCode::NoReply; }, 3s);
  });
  EXPECT_EQ(kv["participant"], "created");
  EXPECT_EQ(kv["reply_writer"], "denied");
  EXPECT_EQ(kv["request_reader"], "denied");  // controllers publish requests, never read them
  EXPECT_EQ(kv["reply_reader"], "created");
  EXPECT_EQ(kv["reply_reader_matched"], "1");
  EXPECT_EQ(kv["replies_seen"], "0");
  EXPECT_TRUE(withheld);
  EXPECT_NE(readAllFile(sweptd_log_).find("reply withheld: participant"), std::string::npos) << readAllFile(sweptd_log_);
  EXPECT_TRUE(waitUntil([&] { return plc.evaluate("bin", someMotions(1)).status.ok(); }, 10s));
}

}  // namespace
