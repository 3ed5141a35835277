// The service's parts that need no DDS: the fair queue, config parsing, scene validation, the file
// readers of swept-client, and the wire conversion (C++ -> generated C types -> C++ must be
// lossless, since the integration tests compare answers bit for bit through it).
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>

#include <gtest/gtest.h>

#include "config.hpp"
#include "fair_queue.hpp"
#include "service_core.hpp"
#include "swept_client/file_io.hpp"
#include "wire_convert.hpp"

namespace fs = std::filesystem;
using namespace swept::service;

namespace {

fs::path tempFile(const std::string& name, const std::string& content, std::ios::openmode mode = std::ios::out) {
  const fs::path dir = fs::temp_directory_path() / ("swept_service_parts_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const fs::path p = dir / name;
  std::ofstream(p, mode) << content;
  return p;
}

template <typename F>
std::string errorOf(F&& f) {
  try {
    f();
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "(no error)";
}

}  // namespace

TEST(FairQueue, TakesClientsRoundRobinAndKeepsEachClientsOrder) {
  FairQueue<int> q(100, 100);
  // Client a floods first; b and c send later. Round-robin must interleave them.
  for (int i = 0; i < 5; ++i) ASSERT_EQ(q.push("a", 100 + i), FairQueue<int>::PushResult::Queued);
  ASSERT_EQ(q.push("b", 200), FairQueue<int>::PushResult::Queued);
  ASSERT_EQ(q.push("b", 201), FairQueue<int>::PushResult::Queued);
  ASSERT_EQ(q.push("c", 300), FairQueue<int>::PushResult::Queued);
  std::vector<int> order;
  while (q.size() > 0) order.push_back(*q.pop());
  EXPECT_EQ(order, (std::vector<int>{100, 200, 300, 101, 201, 102, 103, 104}));
}

TEST(FairQueue, RefusesPastItsLimitsAndHandsBackWhatIsLeftOnClose) {
  FairQueue<int> q(3, 2);
  int v = 1;
  EXPECT_EQ(q.push("a", std::move(v)), FairQueue<int>::PushResult::Queued);
  EXPECT_EQ(q.push("a", 2), FairQueue<int>::PushResult::Queued);
  int refused = 3;
  EXPECT_EQ(q.push("a", std::move(refused)), FairQueue<int>::PushResult::ClientFull);
  EXPECT_EQ(refused, 3);  // still the caller's, to answer
  EXPECT_EQ(q.push("b", 4), FairQueue<int>::PushResult::Queued);
  EXPECT_EQ(q.push("c", 5), FairQueue<int>::PushResult::QueueFull);
  EXPECT_EQ(q.close(), (std::vector<int>{1, 4, 2}));
  EXPECT_EQ(q.push("a", 6), FairQueue<int>::PushResult::Closed);
  EXPECT_FALSE(q.pop().has_value());
}

TEST(FairQueue, TakeKeepsAClientOutOfTurnUntilDoneSoItsRequestsNeverOverlap) {
  // Several workers: a's second request must wait for a's first to be done, b and c go meanwhile.
  FairQueue<int> q(100, 100);
  for (int i : {100, 101}) ASSERT_EQ(q.push("a", std::move(i)), FairQueue<int>::PushResult::Queued);
  ASSERT_EQ(q.push("b", 200), FairQueue<int>::PushResult::Queued);
  ASSERT_EQ(q.push("c", 300), FairQueue<int>::PushResult::Queued);
  std::string who1, who2, who3, who4;
  EXPECT_EQ(*q.take(who1), 100);
  EXPECT_EQ(who1, "a");
  EXPECT_EQ(*q.take(who2), 200);
  EXPECT_EQ(*q.take(who3), 300);
  ASSERT_EQ(q.push("a", 102), FairQueue<int>::PushResult::Queued);  // a is busy: no turn yet
  EXPECT_EQ(q.size(), 2u);
  q.done("b");
  q.done("a");
  EXPECT_EQ(*q.take(who4), 101);
  EXPECT_EQ(who4, "a");
  // close() hands back what is left, busy clients' requests included.
  EXPECT_EQ(q.close(), (std::vector<int>{102}));
  std::string none;
  EXPECT_FALSE(q.take(none).has_value());
}

TEST(DaemonConfig, ParsesEveryKeyAndResolvesPathsAgainstTheFile) {
  const auto c = DaemonConfig::fromJsonText(R"({
    "models": [{"name": "lin", "file": "m/lin.safetensors", "robot": "/abs/r.urdf"}],
    "backend": "cpu", "cpu_threads": 2, "log_level": "warn",
    "limits": {"points_per_scene": 1000, "motions_per_request": 10, "segments_per_motion": 3, "scenes": 2,
               "scene_memory_mb": 5, "queue_depth": 7, "queue_per_client": 3, "default_timeout_ms": 100,
               "max_timeout_ms": 1000},
    "dds": {"domain": 12, "partition": "cell-7"}})",
                                            "/etc/swept", "test.json");
  ASSERT_EQ(c.models.size(), 1u);
  EXPECT_EQ(c.models[0].file, "/etc/swept/m/lin.safetensors");
  EXPECT_EQ(c.models[0].robot_urdf, "/abs/r.urdf");
  EXPECT_EQ(c.limits.scene_memory_bytes, 5u << 20);
  EXPECT_EQ(c.limits.queue_per_client, 3u);
  EXPECT_EQ(c.dds.domain, 12u);
  EXPECT_EQ(c.dds.partition, "cell-7");
  EXPECT_EQ(c.cpu_threads, 2);
}

TEST(DaemonConfig, RefusesTyposWrongTypesAndRanges) {
  const std::string model = R"("models": [{"file": "a.safetensors", "robot": "r.urdf"}])";
  auto parse = [](const std::string& text) { return errorOf([&] { DaemonConfig::fromJsonText(text, "/", "c.json"); }); };
  EXPECT_NE(parse("{" + model + R"(, "limits": {"point_per_scene": 5}})").find("limits.point_per_scene: unknown key"), std::string::npos);
  EXPECT_NE(parse("{" + model + R"(, "backend": "gpu"})").find("backend: expected"), std::string::npos);
  EXPECT_NE(parse("{" + model + R"(, "dds": {"domain": 300}})").find("dds.domain: expected 0..232, got 300"), std::string::npos);
  EXPECT_NE(parse("{" + model + R"(, "limits": {"scenes": -1}})").find("limits.scenes: expected >= 1"), std::string::npos);
  EXPECT_NE(parse("{" + model + R"(, "dds": {"partition": "cell*"}})").find("without wildcards"), std::string::npos);
  EXPECT_NE(parse(R"({"models": []})").find("models: expected a non-empty array"), std::string::npos);
  EXPECT_NE(parse("{" + model + R"(, "limits": {"default_timeout_ms": 50000, "max_timeout_ms": 100}})")
                .find("limits.default_timeout_ms: expected at most limits.max_timeout_ms (100), got 50000"),
            std::string::npos);
  // Without a default of its own, a lower maximum lowers the default (10 s) with it.
  EXPECT_EQ(DaemonConfig::fromJsonText("{" + model + R"(, "limits": {"max_timeout_ms": 5000}})", "/", "c.json").limits.default_timeout_ms,
            5000u);
  EXPECT_NE(parse("{ nope").find("expected JSON"), std::string::npos);
  // The shipped LINEAR default is the quantile-tuned bound network (assets/models/kr6r900_linear_bound_q20.md).
  const DaemonConfig shipped = DaemonConfig::shippedDefaults(SWEPT_ASSETS_DIR);
  ASSERT_FALSE(shipped.models.empty());
  EXPECT_EQ(shipped.models[0].name, "kr6r900_linear");
  EXPECT_EQ(fs::path(shipped.models[0].file).filename(), "kr6r900_linear_bound_q20.safetensors");
  // The shipped defaults say which model file is missing rather than inventing one.
  EXPECT_NE(errorOf([] { DaemonConfig::shippedDefaults("/nonexistent/assets"); })
                .find("/nonexistent/assets/models/kr6r900_linear.safetensors"),
            std::string::npos);
}

TEST(BuildScene, RefusesEmptyOversizeAndNonFiniteInput) {
  Limits limits;
  limits.points_per_scene = 4;
  SceneSpec s;
  EXPECT_NE(errorOf([&] { buildScene(s, limits); }).find("empty cloud"), std::string::npos);
  s.points = {0, 0, 0, 1, 1};
  EXPECT_NE(errorOf([&] { buildScene(s, limits); }).find("multiple of 3"), std::string::npos);
  s.points.assign(15, 0.5f);
  EXPECT_NE(errorOf([&] { buildScene(s, limits); }).find("at most 4 points"), std::string::npos);
  s.points.assign(6, 0.5f);
  s.points[4] = std::numeric_limits<float>::quiet_NaN();
  EXPECT_NE(errorOf([&] { buildScene(s, limits); }).find("scene point 1 coordinate 1: expected a finite value"), std::string::npos);
  s.points[4] = 0.25f;
  s.boxes.push_back({});
  s.boxes[0].size = {0.1, -0.2, 0.3};
  EXPECT_NE(errorOf([&] { buildScene(s, limits); }).find("scene box 0 size[1]: expected a finite length of 1e-06 .. 10000 m, got -0.20000000000000001"), std::string::npos);
  s.boxes[0].size = {0.1, 0.2, 0.3};
  s.boxes[0].X_WG.orientation = {0, 0, 0, 2};
  EXPECT_NE(errorOf([&] { buildScene(s, limits); }).find("unit quaternion"), std::string::npos);
  s.boxes[0].X_WG.orientation = {0, 0, 0, 1};
  s.meshes.push_back({{}, {0, 0, 0, 1, 0, 0, 0, 1, 0}, {0, 1, 3}});
  EXPECT_NE(errorOf([&] { buildScene(s, limits); }).find("scene mesh 0 triangle 0: expected vertex indices < 3, got 3"), std::string::npos);
  s.meshes[0].triangles = {0, 1, 2};
  const auto scene = buildScene(s, limits);
  EXPECT_EQ(scene->cloud.rows(), 2);
  EXPECT_EQ(scene->cloud(1, 1), 0.25f);
  // The cloud, its index (per point a sorted copy, a cell and an order entry; per cell a ball and
  // a start), the box and the mesh.
  EXPECT_EQ(scene->index.points(), 2);
  EXPECT_EQ(scene->bytes, 6 * 4 + 2 * (12 + 8) + scene->index.cells() * (16 + 4) + sizeof(SceneBoxSpec) + 12 * 4);
}

TEST(SceneCache, KeepsClientsApartAndRefusesRatherThanEvicts) {
  SceneCache cache(2, 1000);
  auto scene = [](uint64_t bytes) {
    auto s = std::make_shared<ServiceScene>();
    s->bytes = bytes;
    return s;
  };
  EXPECT_TRUE(cache.put("a", "bin", scene(100), false).ok());
  EXPECT_TRUE(cache.put("b", "bin", scene(100), false).ok());  // same id, another client
  EXPECT_EQ(cache.put("a", "bin", scene(100), false).code, StatusCode::AlreadyExists);
  EXPECT_EQ(cache.put("a", "other", scene(10), false).code, StatusCode::ResourceExhausted);  // 3 scenes
  EXPECT_TRUE(cache.put("a", "bin", scene(900), true).ok());                                 // replace: 900 + 100
  EXPECT_EQ(cache.put("b", "bin", scene(101), true).code, StatusCode::ResourceExhausted);    // 1001 bytes
  EXPECT_EQ(cache.drop("a", "nope").code, StatusCode::NotFound);
  EXPECT_EQ(cache.find("b", "bin")->bytes, 100u);
  EXPECT_TRUE(cache.drop("a", "bin").ok());
  EXPECT_EQ(cache.bytes(), 100u);
  EXPECT_EQ(cache.find("a", "bin"), nullptr);
  EXPECT_NE(cache.find("b", "bin"), nullptr);
}

TEST(FileIo, ReadsPointCloudsInEveryFormat) {
  const std::vector<float> expected{1, 2, 3, -0.5f, 0.25f, 4};
  EXPECT_EQ(readPointCloud(tempFile("c.xyz", "# two points\n1 2 3\n\n-0.5 0.25 4 255 0 0\n").string()), expected);
  EXPECT_EQ(readPointCloud(tempFile("c.pcd", "# .PCD v0.7\nVERSION 0.7\nFIELDS x y z rgb\nSIZE 4 4 4 4\nTYPE F F F F\n"
                                             "COUNT 1 1 1 1\nWIDTH 2\nHEIGHT 1\nPOINTS 2\nDATA ascii\n1 2 3 0\n-0.5 0.25 4 7\n")
                               .string()),
            expected);
  EXPECT_EQ(readPointCloud(tempFile("a.ply", "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\n"
                                             "property float z\nproperty uchar red\nelement face 1\n"
                                             "property list uchar int vertex_indices\nend_header\n1 2 3 9\n-0.5 0.25 4 9\n3 0 1 1\n")
                               .string()),
            expected);
  // Binary little endian, with a double property and a non-coordinate property in between.
  std::string bin = "ply\nformat binary_little_endian 1.0\nelement vertex 2\nproperty float x\nproperty uchar flag\n"
                    "property double y\nproperty float z\nend_header\n";
  for (int i = 0; i < 2; ++i) {
    const float x = expected[3 * i], z = expected[3 * i + 2];
    const double y = expected[3 * i + 1];
    bin.append(reinterpret_cast<const char*>(&x), 4);
    bin.push_back('\x01');
    bin.append(reinterpret_cast<const char*>(&y), 8);
    bin.append(reinterpret_cast<const char*>(&z), 4);
  }
  EXPECT_EQ(readPointCloud(tempFile("b.ply", bin, std::ios::out | std::ios::binary).string()), expected);
  EXPECT_NE(errorOf([] { readPointCloud(tempFile("bad.xyz", "1 2 3\n1 x 3\n").string()); }).find("bad.xyz:2: coordinate: expected a number, got 'x'"),
            std::string::npos);
  EXPECT_NE(errorOf([] { readPointCloud(tempFile("c.pcd", "FIELDS x y z\nDATA binary\n").string()); }).find("expected DATA ascii"),
            std::string::npos);
  EXPECT_NE(errorOf([] { readPointCloud(tempFile("c.las", "").string()); }).find("expected a .ply, .pcd or .xyz"), std::string::npos);
}

TEST(FileIo, ReadsMotionsFromCsvAndJson) {
  const auto csv = readMotions(tempFile("m.csv", "type,a1,a2,b1,b2\nlinear,0,0.1,0.2,0.3\n# note\nspline, 1,2,3,4\n").string());
  ASSERT_EQ(csv.size(), 2u);
  EXPECT_EQ(csv[0].type, swept::MotionType::Linear);
  EXPECT_EQ(csv[0].segments[0].q1, (std::vector<double>{0.2, 0.3}));
  EXPECT_EQ(csv[1].type, swept::MotionType::Spline);
  EXPECT_EQ(csv[1].segments[0].q0, (std::vector<double>{1, 2}));
  const auto json = readMotions(tempFile("m.json", R"([{"type": "linear", "q0": [0, 1], "q1": [2, 3]},
    {"type": "composite", "segments": [{"type": "spline", "q0": [0, 1], "q1": [2, 3]}, {"q0": [2, 3], "q1": [4, 5]}]}])")
                                    .string());
  ASSERT_EQ(json.size(), 2u);
  ASSERT_EQ(json[1].segments.size(), 2u);
  EXPECT_EQ(json[1].segments[0].type, swept::MotionType::Spline);
  EXPECT_EQ(json[1].segments[1].q1, (std::vector<double>{4, 5}));
  EXPECT_NE(errorOf([] { readMotions(tempFile("o.csv", "linear,0,1,2\n").string()); }).find("o.csv:1: expected type,q0[n],q1[n]"),
            std::string::npos);
  EXPECT_NE(errorOf([] { readMotions(tempFile("t.csv", "linear,0,1\nwiggle,0,1\n").string()); }).find("t.csv:2: motion type"),
            std::string::npos);
}

TEST(FileIo, UnknownKeysAreRefused) {
  // A misspelt key was ignored: "orientaton" left the box axis-aligned, another box than the cell's.
  std::string message = errorOf([] {
    readBoxes(tempFile("b.json", R"([{"size": [1, 1, 1], "orientaton": [0, 0, 0.7071, 0.7071]}])").string());
  });
  EXPECT_NE(message.find("box 0: unknown key \"orientaton\", expected \"position\", \"orientation\", \"size\""), std::string::npos)
      << message;
  message = errorOf([] { readMotions(tempFile("e.json", R"([{"type": "linear", "q0": [0], "q1": [1], "extra": 1}])").string()); });
  EXPECT_NE(message.find("motion 0: unknown key \"extra\""), std::string::npos) << message;
  message = errorOf([] {
    readMotions(tempFile("s.json", R"([{"type": "composite", "segments": [{"q0": [0], "q1": [1], "qq": 2}]}])").string());
  });
  EXPECT_NE(message.find("motion 0 segment 0: unknown key \"qq\""), std::string::npos) << message;
  EXPECT_EQ(readBoxes(tempFile("ok.json", R"([{"size": [1, 1, 1], "position": [0, 0, 1]}])").string()).size(), 1u);
}

TEST(FileIo, AMistypedFirstMotionIsRefusedNotTakenForAHeader) {
  // Skipping "Linear,..." as a header made the file's second motion the reply's motion 0: a
  // colliding first motion answered as free. A line with numbers is a motion or an error.
  const std::string message = errorOf([] { readMotions(tempFile("h.csv", "Linear,0,0,1,1\nlinear,1,1,2,2\n").string()); });
  EXPECT_NE(message.find("h.csv:1: motion type: expected linear or spline, got 'Linear'"), std::string::npos) << message;
  EXPECT_NE(errorOf([] { readMotions(tempFile("f.csv", "# cell 7\nfoo,0,0,1,1\n").string()); }).find("f.csv:2: motion type"),
            std::string::npos);
  // Only one header, and only first: a second text line is an error too.
  EXPECT_NE(errorOf([] { readMotions(tempFile("hh.csv", "type,a,b\nq0,a,b\nlinear,0,1\n").string()); }).find("hh.csv:2: motion type"),
            std::string::npos);
  // Spaces around fields, empty fields and a byte-order mark cannot make a motion look like a header.
  EXPECT_NE(errorOf([] { readMotions(tempFile("s.csv", "Linear,0 ,0 ,1 ,1 \nlinear,1,1,2,2\n").string()); }).find("s.csv:1: motion type"),
            std::string::npos);
  EXPECT_NE(errorOf([] { readMotions(tempFile("e.csv", "Linear,,,,\nlinear,1,1,2,2\n").string()); }).find("e.csv:1: motion type"),
            std::string::npos);
  const auto bom = readMotions(tempFile("bom.csv", "\xEF\xBB\xBFlinear,0,1\n").string());
  ASSERT_EQ(bom.size(), 1u);
  EXPECT_EQ(bom[0].segments[0].q1, (std::vector<double>{1}));
  // Comments before the header are fine; hexadecimal floats are not joint values.
  EXPECT_EQ(readMotions(tempFile("c.csv", "# motions\ntype,a,b\nlinear,0,1\n").string()).size(), 1u);
  EXPECT_NE(errorOf([] { readMotions(tempFile("x.csv", "linear,0x1p-1,1\n").string()); }).find("x.csv:1: q0: expected a number, got '0x1p-1'"),
            std::string::npos);
}

TEST(WireConvert, RequestsAndRepliesSurviveTheGeneratedTypes) {
  RequestHeader h{"client/1", 42, {}, 250};
  h.reply_reader_guid[3] = 7;
  EvaluateCall e{"bin", "lin", {{swept::MotionType::Composite,
                                 {{swept::MotionType::Linear, {0.1, 0.2}, {0.3, 0.4}},
                                  {swept::MotionType::Spline, {0.3, 0.4}, {std::nan(""), 0.6}}}}}};
  const Call call = e;
  wire::WireRequest req(h, call);
  const RequestHeader h2 = wire::headerFromWire(req.sample().header);
  EXPECT_EQ(h2.client_id, "client/1");
  EXPECT_EQ(h2.request_id, 42u);
  EXPECT_EQ(h2.reply_reader_guid, h.reply_reader_guid);
  EXPECT_EQ(h2.timeout_ms, 250u);
  const auto back = std::get<EvaluateCall>(wire::callFromWire(req.sample()));
  EXPECT_EQ(back.scene_id, "bin");
  EXPECT_EQ(back.model, "lin");
  ASSERT_EQ(back.motions.size(), 1u);
  ASSERT_EQ(back.motions[0].segments.size(), 2u);
  EXPECT_EQ(back.motions[0].segments[1].type, swept::MotionType::Spline);
  EXPECT_TRUE(std::isnan(back.motions[0].segments[1].q1[0]));  // passed on for the daemon to refuse

  SceneCall s{"bin", SceneOp::Replace, {{1, 2, 3}, {{{{1, 2, 3}, {0, 0, 0, 1}}, {0.1, 0.2, 0.3}}}, {{{}, {0, 0, 0}, {0, 0, 0}}}, true, 0.05}};
  const Call scall = s;
  const auto sb = std::get<SceneCall>(wire::callFromWire(wire::WireRequest(h, scall).sample()));
  EXPECT_EQ(sb.op, SceneOp::Replace);
  EXPECT_EQ(sb.scene.points, s.scene.points);
  EXPECT_EQ(sb.scene.boxes[0].size, s.scene.boxes[0].size);
  EXPECT_EQ(sb.scene.boxes[0].X_WG.position, s.scene.boxes[0].X_WG.position);
  EXPECT_EQ(sb.scene.meshes[0].triangles, s.scene.meshes[0].triangles);
  EXPECT_TRUE(sb.scene.cloud_for_exact);
  EXPECT_EQ(sb.scene.cloud_resolution, 0.05);

  const Call info = InfoCall{};
  EXPECT_NE(errorOf([&] { wire::WireRequest(RequestHeader{std::string(65, 'x')}, info); }).find("client id: expected at most 64"),
            std::string::npos);

  EvaluateAnswer a;
  a.status = {StatusCode::Ok, ""};
  a.motions = {{-0.25f, 17, {1, 2, 3}, 1}};
  a.timings = {1.5, 2.5};
  const Answer answer = a;
  const auto ab = std::get<EvaluateAnswer>(wire::answerFromWire(wire::WireReply("c", 9, answer).sample()));
  EXPECT_EQ(ab.motions[0].clearance, -0.25f);
  EXPECT_EQ(ab.motions[0].point_index, 17u);
  EXPECT_EQ(ab.motions[0].point, a.motions[0].point);
  EXPECT_EQ(ab.timings.compute_ms, 2.5);
  const Answer late = withStatus<FindFreeAnswer>({StatusCode::DeadlineExceeded, "late"});
  const auto err = wire::answerFromWire(wire::WireReply("c", 9, late).sample());
  EXPECT_EQ(statusOf(err).code, StatusCode::DeadlineExceeded);
  EXPECT_EQ(statusOf(err).message, "late");
}
