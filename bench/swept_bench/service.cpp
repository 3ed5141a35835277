// swept-bench service: what a cell controller sees of sweptd over DDS on this machine.
//  - round-trip latency (p50, p99) and throughput of Evaluate with 1, 4 and 16 concurrent clients
//    (each its own DDS participant and scene), sweptd as a child process (as in a cell, so that
//    traffic crosses the loopback network stack; --in-process shows Cyclone's local delivery);
//  - a soak of 10,000 requests with the daemon's resident memory before and after, which shows
//    whether anything (scenes, instances, matched-reader records, logs) grows per request.
// The network is the shipped model when --model names one, else random weights (latency does not
// depend on the weights, only on the architecture, which the table states).
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <future>
#include <random>
#include <thread>

#include <spdlog/sinks/null_sink.h>
#include <spdlog/spdlog.h>

#include "commands.hpp"
#include "daemon.hpp"
#include "swept/backends.hpp"
#include "swept/box_world.hpp"
#include "swept/network.hpp"
#include "swept/robot_model.hpp"
#include "swept_client/client.hpp"

extern char** environ;

namespace swept::bench {
namespace {

using namespace swept::service;
using Clock = std::chrono::steady_clock;

struct ServiceOptions {
  std::string model;   // .safetensors; empty: random weights
  std::string robot = SWEPT_ASSETS_DIR "/robots/kr6r900/kr6r900.urdf";
  int width = 64, blocks = 3;
  int points = 1000;
  int motions = 8;
  int requests = 100;  // per client, in the latency runs
  int soak = 10000;
  std::string backend = "cpu";
  int threads = 0;
  std::vector<int> clients{1, 4, 16};
  std::vector<int> workers{1, 2};  // sweptd's config key "workers"; one daemon per value
  std::vector<int> batch{16};      // sweptd's limits.batch_requests (Vulkan backend); one daemon per value
  bool in_process = false;
  bool no_cull = false;  // sweptd's cull.enabled false: every point evaluated
  int find_free = 0;     // > 0: FindFirstFree on this many box-world scenes instead of the Evaluate runs
};

// sweptd beside this executable, as a child with its log in a file; stopped by SIGTERM.
struct ChildDaemon {
  pid_t pid = -1;
  std::string log;
  ChildDaemon(const std::string& config_path, const std::string& log_path) : log(log_path) {
    const std::string exe = (std::filesystem::canonical("/proc/self/exe").parent_path() / "sweptd").string();
    if (!std::filesystem::exists(exe)) throw std::runtime_error("sweptd not found beside swept-bench: expected " + exe);
    std::vector<std::string> args{exe, "--config", config_path};
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_addopen(&fa, 1, log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    posix_spawn_file_actions_adddup2(&fa, 1, 2);
    const int rc = posix_spawn(&pid, exe.c_str(), &fa, nullptr, argv.data(), environ);
    posix_spawn_file_actions_destroy(&fa);
    if (rc != 0) throw std::runtime_error("cannot start " + exe);
  }
  ~ChildDaemon() {
    kill(pid, SIGTERM);
    int status = 0;
    waitpid(pid, &status, 0);
  }
};

double rssMiB(pid_t pid) {
  std::ifstream in(pid > 0 ? "/proc/" + std::to_string(pid) + "/statm" : std::string("/proc/self/statm"));
  long pages_total = 0, pages_resident = 0;
  in >> pages_total >> pages_resident;
  return pages_resident * static_cast<double>(sysconf(_SC_PAGESIZE)) / (1024.0 * 1024.0);
}

double percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  const size_t i = std::min(v.size() - 1, static_cast<size_t>(p * (v.size() - 1) + 0.5));
  return v[i];
}

std::vector<float> cloud(int n, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<float> xy(-1.0f, 1.0f), z(0.0f, 1.2f);
  std::vector<float> p;
  for (int i = 0; i < n; ++i) p.insert(p.end(), {xy(rng), xy(rng), z(rng)});
  return p;
}

std::vector<MotionSpec> motions(const RobotModel& robot, int n, uint64_t seed) {
  std::mt19937_64 rng(seed);
  const Eigen::VectorXd lo = robot.samplingLower(), hi = robot.samplingUpper();
  std::vector<MotionSpec> out;
  for (int i = 0; i < n; ++i) {
    SegmentSpec s{MotionType::Linear, std::vector<double>(robot.dof()), std::vector<double>(robot.dof())};
    for (int j = 0; j < robot.dof(); ++j) {
      s.q0[j] = std::uniform_real_distribution<double>(lo[j], hi[j])(rng);
      s.q1[j] = std::uniform_real_distribution<double>(lo[j], hi[j])(rng);
    }
    out.push_back({MotionType::Linear, {s}});
  }
  return out;
}

struct RunResult {
  std::vector<double> latencies_ms;
  std::vector<double> compute_ms;  // the daemon's own compute time per request
  double wall_s = 0;
  int errors = 0;
  std::string first_error;
};

// `clients` clients, each sending `requests` Evaluate requests back to back.
RunResult run(const std::string& partition, const RobotModel& robot, const ServiceOptions& o, int clients, int requests,
              bool progress) {
  std::vector<std::unique_ptr<Client>> pool;
  for (int c = 0; c < clients; ++c) {
    ClientOptions co;
    co.partition = partition;
    co.client_id = "bench-" + std::to_string(clients) + "-" + std::to_string(c);
    co.connect_timeout = std::chrono::seconds(20);
    co.request_timeout = std::chrono::seconds(60);
    pool.push_back(std::make_unique<Client>(co));
    SceneSpec scene;
    scene.points = cloud(o.points, 1 + c);
    const SceneAnswer up = pool.back()->uploadScene("bench", scene, true);
    if (!up.status.ok()) throw std::runtime_error("scene upload failed: " + up.status.message);
  }
  RunResult result;
  std::mutex mutex;
  std::atomic<int> done{0};
  const auto t0 = Clock::now();
  std::vector<std::future<void>> workers;
  for (int c = 0; c < clients; ++c) {
    workers.push_back(std::async(std::launch::async, [&, c] {
      const auto batch = motions(robot, o.motions, 100 + c);
      std::vector<double> mine, compute;
      mine.reserve(requests);
      compute.reserve(requests);
      for (int r = 0; r < requests; ++r) {
        const auto s = Clock::now();
        const EvaluateAnswer a = pool[c]->evaluate("bench", batch);
        mine.push_back(std::chrono::duration<double, std::milli>(Clock::now() - s).count());
        compute.push_back(a.timings.compute_ms);
        if (!a.status.ok()) {
          std::lock_guard lock(mutex);
          if (result.errors++ == 0) result.first_error = std::string(toString(a.status.code)) + ": " + a.status.message;
        }
        const int n = ++done;
        if (progress && c == 0 && n % 1000 == 0) {
          const double el = std::chrono::duration<double>(Clock::now() - t0).count();
          std::fprintf(stderr, "soak: %d/%d requests, %.0f s elapsed, ETA %.0f s\n", n, requests * clients, el,
                       el / n * (requests * clients - n));
        }
      }
      std::lock_guard lock(mutex);
      result.latencies_ms.insert(result.latencies_ms.end(), mine.begin(), mine.end());
      result.compute_ms.insert(result.compute_ms.end(), compute.begin(), compute.end());
    }));
  }
  for (auto& w : workers) w.get();
  result.wall_s = std::chrono::duration<double>(Clock::now() - t0).count();
  return result;
}

// FindFirstFree as a cell controller sends it: the paper's box world (swept/box_world.hpp: solid
// boxes for the exact checker, their surface points for the network, 100 goals from one start),
// margin 5 mm, `requests` requests per scene from one client, on an in-process daemon with the
// network settled at the first loop's threshold (cull.settle, the CPU default; margin -
// cull.first_loop_slack_m), with and without collision witnesses
// (cull.witness), and with one batch call first.
void runFindFreeBench(const ServiceOptions& o, const std::string& model_file, const std::string& urdf,
                      const RobotModel& robot) {
  std::vector<BoxWorld> worlds;
  for (int k = 0; k < o.find_free; ++k) worlds.push_back(makeBoxWorld(robot, static_cast<uint64_t>(k), {}));
  std::printf("FindFirstFree over loopback DDS, daemon in process, model %s; %d box-world scenes (seeds 0..%d), "
              "margin 5 mm, %d requests per scene\n", model_file.c_str(), o.find_free, o.find_free - 1, o.requests);
  bool header = false;
  const auto printHeader = [&] {
    if (header) return;
    header = true;
    std::printf("| FindFirstFree network path | requests | p50 ms | p99 ms | mean ms | mean daemon network ms | mean exact ms | "
                "mean exact checks | mean motions predicted | found | errors |\n");
    std::printf("| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |\n");
  };
  // The motion found per scene (-1: none) by the first path with witnesses and the first without:
  // paths of the same witness setting make the same exact checks in the same order, the same answer.
  std::vector<int> reference, reference_plain;
  // Settled as by default (cull.lookahead 1, collision witnesses), settled with 4 motions per call,
  // settled without witnesses, one batch call.
  for (const int path : {0, 1, 3, 2}) {
    const bool settle = path != 2;
    DaemonConfig config;
    config.models = {{"bench", model_file, urdf}};
    config.backend = o.backend;
    config.cpu_threads = o.threads;
    config.limits.points_per_scene = 1'000'000;
    config.limits.motions_per_request = 1000;
    config.dds.partition = "swept-bench-ff-" + std::to_string(getpid()) + "-" + std::to_string(path);
    config.log_level = "warn";
    config.workers = 1;
    config.cull.enabled = !o.no_cull;
    config.cull.settle = settle;
    if (path == 1) config.cull.lookahead = 4;
    if (path == 3) config.cull.witness = false;
    auto quiet = std::make_shared<spdlog::logger>("sweptd-bench", std::make_shared<spdlog::sinks::null_sink_mt>());
    Daemon daemon(config, quiet);
    ClientOptions co;
    co.partition = config.dds.partition;
    co.client_id = "bench-ff";
    co.connect_timeout = std::chrono::seconds(30);
    co.request_timeout = std::chrono::seconds(120);
    Client client(co);
    if (path == 0) std::printf("device: %s\n\n", client.info().device.c_str());
    std::vector<double> latency, network, exact;
    double checks = 0, predicted = 0;
    int found = 0, errors = 0;
    std::string first_error;
    for (size_t k = 0; k < worlds.size(); ++k) {
      SceneSpec spec;
      const Scene& scene = worlds[k].scene;
      for (Eigen::Index r = 0; r < scene.points.rows(); ++r)
        spec.points.insert(spec.points.end(), {scene.points(r, 0), scene.points(r, 1), scene.points(r, 2)});
      for (const auto& b : scene.boxes) {
        SceneBoxSpec box;
        const Eigen::Quaterniond q(b.X_WB.linear());
        box.X_WG.position = {b.X_WB.translation().x(), b.X_WB.translation().y(), b.X_WB.translation().z()};
        box.X_WG.orientation = {q.x(), q.y(), q.z(), q.w()};
        box.size = {b.size.x(), b.size.y(), b.size.z()};
        spec.boxes.push_back(box);
      }
      const std::string id = "w" + std::to_string(k);
      const SceneAnswer up = client.uploadScene(id, spec, true);
      if (!up.status.ok()) throw std::runtime_error("scene upload failed: " + up.status.message);
      for (int r = 0; r < o.requests; ++r) {
        const auto t = Clock::now();
        const FindFreeAnswer a = client.findFirstFree(id, worlds[k].motions, 0.005);
        latency.push_back(std::chrono::duration<double, std::milli>(Clock::now() - t).count());
        if (!a.status.ok()) {
          if (errors++ == 0) first_error = std::string(toString(a.status.code)) + ": " + a.status.message;
          if (r == 0 && path == 0) reference.push_back(-2);
          if (r == 0 && path == 3) reference_plain.push_back(-2);
          continue;
        }
        network.push_back(a.network_ms);
        exact.push_back(a.exact_ms);
        checks += a.exact_checks;
        predicted += a.motions_evaluated;
        found += a.found;
        const int motion = a.found ? static_cast<int>(a.motion_index) : -1;
        if (r == 0 && path == 0) reference.push_back(motion);
        if (r == 0 && path == 3) reference_plain.push_back(motion);
        const std::vector<int>& same = path == 1 ? reference : reference_plain;
        if ((path == 1 || path == 2) && k < same.size() && motion != same[k]) {
          if (errors++ == 0) first_error = "scene " + std::to_string(k) + ": path " + std::to_string(path) + " found another motion";
        }
      }
    }
    const auto mean = [](const std::vector<double>& v) {
      double sum = 0;
      for (const double x : v) sum += x;
      return v.empty() ? 0.0 : sum / static_cast<double>(v.size());
    };
    const double n = static_cast<double>(std::max<size_t>(network.size(), 1));
    printHeader();
    std::printf("| %s | %zu | %.2f | %.2f | %.2f | %.2f | %.2f | %.2f | %.1f | %d | %d%s%s |\n",
                path == 0 ? "settled, motion by motion, collision witnesses (the CPU default)"
                : path == 1 ? "settled, 4 motions per call (cull.lookahead 4)"
                : path == 3 ? "settled, motion by motion, no witnesses (cull.witness false)"
                            : "one batch call first (cull.settle false)",
                latency.size(), percentile(latency, 0.5), percentile(latency, 0.99), mean(latency), mean(network), mean(exact),
                checks / n, predicted / n, found, errors, errors ? " " : "", first_error.c_str());
    std::fflush(stdout);
    if (errors > 0) throw std::runtime_error("FindFirstFree bench: " + std::to_string(errors) + " errors; first: " + first_error);
  }
  // Witnesses spare only checks of motions the cloud proves in collision: where the cloud samples the
  // checker's boxes, as here, the first free motion stays the one found.
  int other = 0;
  for (size_t k = 0; k < reference.size() && k < reference_plain.size(); ++k) other += reference[k] != reference_plain[k];
  std::printf("scenes where collision witnesses changed the motion found: %d of %zu\n", other, reference.size());
}

void runServiceBench(const ServiceOptions& o) {
  // Loopback only, unless the caller configured Cyclone already.
  if (!std::getenv("CYCLONEDDS_URI")) {
    setenv("CYCLONEDDS_URI", "file://" SWEPT_SOURCE_DIR "/tests/integration/cyclonedds-loopback.xml", 1);
  }
  const std::string urdf = std::filesystem::absolute(o.robot).string();  // the daemon's config is elsewhere
  const RobotModel robot = RobotModel::fromUrdfFile(urdf);
  std::string model_file = o.model;
  std::string model_note;
  if (model_file.empty()) {
    Network net = Network::random(robot.dof(), o.width, o.blocks, 1);
    net.info.robot = robot.name();
    net.info.robot_hash = robot.urdfHash();
    net.info.motion_type = "linear";
    model_file = (std::filesystem::temp_directory_path() / ("swept_bench_service_" + std::to_string(getpid()) + ".safetensors")).string();
    net.save(model_file);
    model_note = "random weights";
  } else {
    model_note = model_file;
  }
  if (o.find_free > 0) {
    runFindFreeBench(o, model_file, urdf, robot);
    if (o.model.empty()) std::filesystem::remove(model_file);
    return;
  }
  std::vector<std::pair<int, int>> daemons;  // (workers, batch_requests), one daemon each
  for (const int w : o.workers)
    for (const int b : o.batch) daemons.emplace_back(w, b);
  for (size_t wi = 0; wi < daemons.size(); ++wi) {
    const int workers = daemons[wi].first, batch = daemons[wi].second;
    const bool first = wi == 0, last = wi + 1 == daemons.size();
    DaemonConfig config;
    config.models = {{"bench", model_file, urdf}};
    config.backend = o.backend;
    config.cpu_threads = o.threads;
    config.limits.points_per_scene = std::max(o.points, 1);
    config.limits.motions_per_request = std::max(o.motions, 1);
    config.limits.queue_per_client = 8;
    config.limits.batch_requests = static_cast<uint32_t>(batch);
    config.dds.partition = "swept-bench-" + std::to_string(getpid()) + "-w" + std::to_string(workers) + "-b" + std::to_string(batch);
    // One log line per request would dominate a soak's time and disk; warnings still go to the log.
    config.log_level = "warn";
    config.workers = workers;
    config.cull.enabled = !o.no_cull;
    std::unique_ptr<Daemon> in_process;
    std::unique_ptr<ChildDaemon> child;
    const auto tmp = std::filesystem::temp_directory_path();
    const std::string config_path = (tmp / ("swept_bench_service_" + std::to_string(getpid()) + ".json")).string();
    if (o.in_process) {
      auto quiet = std::make_shared<spdlog::logger>("sweptd-bench", std::make_shared<spdlog::sinks::null_sink_mt>());
      in_process = std::make_unique<Daemon>(config, quiet);
    } else {
      std::ofstream(config_path) << "{\"models\": [{\"name\": \"bench\", \"file\": \"" << model_file << "\", \"robot\": \"" << urdf
                                 << "\"}], \"backend\": \"" << o.backend << "\", \"cpu_threads\": " << o.threads << ", \"workers\": " << workers
                                 << ", \"log_level\": \"warn\", \"limits\": {\"points_per_scene\": " << config.limits.points_per_scene
                                 << ", \"motions_per_request\": " << config.limits.motions_per_request
                                 << ", \"queue_per_client\": 8, \"batch_requests\": " << batch
                                 << "}, \"cull\": {\"enabled\": " << (o.no_cull ? "false" : "true")
                                 << "}, \"dds\": {\"partition\": \"" << config.dds.partition << "\"}}";
      child = std::make_unique<ChildDaemon>(config_path, config_path + ".log");
    }
    const pid_t daemon_pid = child ? child->pid : 0;
    const InfoAnswer info = [&] {
      ClientOptions co;
      co.partition = config.dds.partition;
      co.client_id = "bench-info";
      co.connect_timeout = std::chrono::seconds(30);
      Client c(co);
      return c.info();
    }();
    if (!o.model.empty() && info.models.size() == 1) model_note += " (" + info.models[0].architecture + ")";
    if (!info.status.ok()) throw std::runtime_error("sweptd did not answer: " + info.status.message);
    if (first)
      std::printf("sweptd round trips over loopback DDS, daemon %s; device %s\n",
                o.in_process ? "in process (Cyclone delivers locally, no sockets)" : "a child process", info.device.c_str());
    if (first)
      std::printf("model: %s, %s; %d points per scene, %d linear motions per request\n\n", model_note.c_str(),
                info.models.empty() ? "?" : info.models[0].architecture.c_str(), o.points, o.motions);
    if (first) {
      std::printf("| workers | batch | requests per run | clients | requests | p50 ms | p99 ms | p50 daemon compute ms | requests/s | motions/s | errors |\n");
      std::printf("| ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |\n");
    }
    // Requests per network run of the daemon (Info's device line counts them when it batches).
    const auto batchedSoFar = [&]() -> std::pair<long, long> {
      ClientOptions co;
      co.partition = config.dds.partition;
      co.client_id = "bench-info";
      const InfoAnswer now = Client(co).info();
      long requests = 0, runs = 0;
      const size_t at = now.device.find("batching: ");
      if (at != std::string::npos) std::sscanf(now.device.c_str() + at, "batching: %ld requests in %ld", &requests, &runs);
      return {requests, runs};
    };
    for (int clients : o.clients) {
      const auto batched_before = batchedSoFar();
      const RunResult r = run(config.dds.partition, robot, o, clients, o.requests, false);
      const auto batched_after = batchedSoFar();
      const long batched_runs = batched_after.second - batched_before.second;
      const std::string per_run =
          batched_runs > 0 ? fmt::format("{:.2f}", double(batched_after.first - batched_before.first) / batched_runs) : "-";
      const double total = static_cast<double>(r.latencies_ms.size());
      // The batch column is what sweptd does: limits.batch_requests on Vulkan, 1 (no batching) on CPU.
      const bool batches = info.device.find("requests batched") != std::string::npos;
      std::printf("| %d | %d | %s | %d | %.0f | %.3f | %.3f | %.3f | %.1f | %.0f | %d%s%s |\n", workers, batches ? batch : 1,
                  per_run.c_str(), clients, total, percentile(r.latencies_ms, 0.5),
                  percentile(r.latencies_ms, 0.99), percentile(r.compute_ms, 0.5), total / r.wall_s, total * o.motions / r.wall_s, r.errors,
                  r.errors ? " " : "", r.first_error.c_str());
      std::fflush(stdout);
    }
    if (o.soak > 0 && last) {
      // A warm-up of 200 requests first, so that "before" already holds Cyclone's and the
      // allocator's steady-state pools.
      run(config.dds.partition, robot, o, 1, 200, false);
      const double before = rssMiB(daemon_pid);
      const RunResult r = run(config.dds.partition, robot, o, 4, o.soak / 4, true);
      const double after = rssMiB(daemon_pid);
      std::printf("\n| soak | requests | p50 ms | p99 ms | daemon RSS before MiB | RSS after MiB | growth KiB/1000 req | errors |\n");
      std::printf("| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |\n");
      std::printf("| 4 clients | %zu | %.3f | %.3f | %.1f | %.1f | %.1f | %d |\n", r.latencies_ms.size(),
                  percentile(r.latencies_ms, 0.5), percentile(r.latencies_ms, 0.99), before, after,
                  (after - before) * 1024.0 / (r.latencies_ms.size() / 1000.0), r.errors);
    }
    child.reset();
    in_process.reset();
    std::filesystem::remove(config_path);
    std::filesystem::remove(config_path + ".log");
  }
  if (o.model.empty()) std::filesystem::remove(model_file);
}

}  // namespace

void addServiceCommand(CLI::App& app) {
  auto o = std::make_shared<ServiceOptions>();
  CLI::App* cmd = app.add_subcommand("service", "sweptd over loopback DDS: latency p50/p99 and throughput with 1, 4, 16 "
                                                "clients; a 10,000-request soak with memory before and after");
  cmd->add_option("--model", o->model, "network file (default: random weights of --width x --blocks)");
  cmd->add_option("--robot", o->robot, "URDF of the arm (the model's robot)")->capture_default_str();
  cmd->add_option("--width", o->width, "random network width")->capture_default_str();
  cmd->add_option("--blocks", o->blocks, "random network blocks")->capture_default_str();
  cmd->add_option("--points", o->points, "points per scene")->capture_default_str();
  cmd->add_option("--motions", o->motions, "motions per request")->capture_default_str();
  cmd->add_option("--requests", o->requests, "requests per client in each latency run")->capture_default_str();
  cmd->add_option("--soak", o->soak, "requests in the soak (0: none)")->capture_default_str();
  cmd->add_option("--clients", o->clients, "client counts to run")->capture_default_str();
  cmd->add_option("--workers", o->workers, "sweptd worker counts to run (one daemon each)")->capture_default_str();
  cmd->add_option("--batch", o->batch, "sweptd limits.batch_requests values to run (Vulkan: 1 = no batching; one daemon each)")
      ->capture_default_str();
  cmd->add_option("--backend", o->backend, "sweptd's backend: one of " + backendNames() + " (swept/backends.hpp), or auto")->capture_default_str();
  cmd->add_option("--threads", o->threads, "CPU evaluator threads (0: all cores)")->capture_default_str();
  cmd->add_flag("--in-process", o->in_process, "run the daemon inside swept-bench (Cyclone's local delivery)");
  cmd->add_flag("--no-cull", o->no_cull, "sweptd evaluates every point (config cull.enabled false; default: it culls)");
  cmd->add_option("--find-free", o->find_free,
                  "instead of the Evaluate runs: FindFirstFree on this many box-world scenes (margin 5 mm, --requests per scene), "
                  "settled (at margin - cull.first_loop_slack_m) and with one batch call, in process")
      ->check(CLI::NonNegativeNumber);
  cmd->callback([o] { runServiceBench(*o); });
}

}  // namespace swept::bench
