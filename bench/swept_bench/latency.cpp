// swept-bench latency: the paper's Table III (inference time per batch of points), measured here.
//
// Rows are architectures (blocks x width, the paper's 5x512 also in 16 bit), columns the point
// counts of the box world (1,000), bin picking (3,000) and a large cloud (20,000). The paper
// checks one motion per call; we also time 100 motions per call (the box world's motion set in one
// submission). Backends come from the registry (swept/backends.hpp); each cell is warmed up, then timed by
// wall clock around evaluate() (upload, compute, readback of the per-motion minima), and reports
// the median, the p99 and GFLOP/s from Network::flopsPerEvaluation. Random weights: timing does
// not depend on their values.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "commands.hpp"
#include "swept/backends.hpp"
#include "swept/evaluator.hpp"
#include "swept/network.hpp"
#include "swept/random_inputs.hpp"

namespace swept::bench {
namespace {

constexpr int kDof = 6;  // KR6

struct ModelRow {
  std::string label;  // as in the paper
  int blocks, width;
  bool fp16;
  double paper_ms[3];  // Table III, RTX 3090, one motion per call: 1,000 / 3,000 / 20,000 points
};

const std::vector<ModelRow> kRows = {
    {"11x1024", 11, 1024, false, {2.17, 5.55, 33.10}},
    {"11x512", 11, 512, false, {0.91, 2.17, 11.20}},
    {"5x512", 5, 512, false, {0.50, 1.08, 5.42}},
    {"5x512fp16", 5, 512, true, {0.49, 0.70, 2.63}},
};
const std::vector<int> kPaperPoints = {1000, 3000, 20000};

struct LatencyOptions {
  std::vector<std::string> rows = {"11x1024", "11x512", "5x512", "5x512fp16"};
  std::vector<int> points = {1000, 3000, 20000};
  std::vector<int> motions = {1, 100};
  std::vector<std::string> backends;
  int repetitions = 100;
  int warmup = 5;
  double max_seconds_per_cell = 20;
  std::string vk_device;
  bool vk_cooperative_matrix = true;
  int cpu_threads = 0;
};

// A backend's evaluator for a network (swept/backends.hpp); `fp16` asks for its 16-bit variant,
// where the backend has one here (the CPU's is bf16, where the CPU has AVX512_BF16).
std::unique_ptr<ClearanceEvaluator> makeEvaluator(const Backend& backend, const Network& net, bool fp16,
                                                  const LatencyOptions& o) {
  BackendOptions options;
  options.reduced_precision = fp16 && backend.has_reduced_precision();
  options.threads = o.cpu_threads;
  options.device = o.vk_device;
  options.cooperative_matrix = o.vk_cooperative_matrix;
  return backend.make(net, options);
}

struct Cell {
  std::string backend, evaluator, row;
  int points = 0, motions = 0, runs = 0;
  double median_ms = 0, p99_ms = 0, gflops = 0;
  double paper_ms = -1;
};

double percentile(std::vector<double> v, double p) {
  std::sort(v.begin(), v.end());
  const size_t rank = static_cast<size_t>(std::ceil(p * static_cast<double>(v.size())));  // nearest rank
  return v[std::clamp<size_t>(rank, 1, v.size()) - 1];
}

std::string formatMs(double ms) {
  char buf[32];
  std::snprintf(buf, sizeof buf, ms < 10 ? "%.3f" : "%.1f", ms);
  return buf;
}

void runLatency(const LatencyOptions& o) {
  std::vector<const Backend*> backends;
  for (const std::string& b : o.backends) backends.push_back(&findBackend(b));  // throws naming the known ones
  if (o.backends.empty()) {
    for (const Backend& b : swept::backends()) backends.push_back(&b);
  }
  std::vector<const ModelRow*> rows;
  for (const std::string& r : o.rows) {
    auto it = std::find_if(kRows.begin(), kRows.end(), [&](const ModelRow& m) { return m.label == r; });
    if (it == kRows.end()) throw std::invalid_argument("swept-bench latency: unknown row '" + r + "', expected 11x1024, 11x512, 5x512 or 5x512fp16");
    rows.push_back(&*it);
  }
  for (int p : o.points) {
    if (p < 1) throw std::invalid_argument("swept-bench latency: expected point counts >= 1, got " + std::to_string(p));
  }
  for (int k : o.motions) {
    if (k < 1) throw std::invalid_argument("swept-bench latency: expected motion counts >= 1, got " + std::to_string(k));
  }
  if (o.repetitions < 1 || o.warmup < 0) throw std::invalid_argument("swept-bench latency: expected --reps >= 1 and --warmup >= 0");

  const size_t total = backends.size() * rows.size() * o.points.size() * o.motions.size();
  size_t done = 0;
  double seconds_spent = 0;
  std::vector<Cell> cells;
  for (const Backend* backend : backends) {
    for (const ModelRow* row : rows) {
      const Network net = Network::random(kDof, row->width, row->blocks, 42);
      std::unique_ptr<ClearanceEvaluator> evaluator = makeEvaluator(*backend, net, row->fp16, o);
      for (int motions : o.motions) {
        for (int points : o.points) {
          const auto cell_start = std::chrono::steady_clock::now();
          const PointCloud cloud = randomCloud(points, 1);
          const MotionBatch batch = randomMotions(motions, kDof, 2);
          using clock = std::chrono::steady_clock;
          auto timed = [&] {
            const auto t0 = clock::now();
            evaluator->evaluate(cloud, batch);
            return std::chrono::duration<double, std::milli>(clock::now() - t0).count();
          };
          // The first call pays pipeline JIT and buffer growth; it also sizes the repetitions so
          // that a slow device (lavapipe) stays within max_seconds_per_cell.
          const double first_ms = timed();
          const int budget_runs = static_cast<int>(o.max_seconds_per_cell * 1e3 / std::max(first_ms, 1e-3));
          const int warmup = std::min(o.warmup, std::max(0, budget_runs / 4));
          const int runs = std::clamp(budget_runs - warmup, 1, o.repetitions);
          for (int i = 0; i < warmup; ++i) timed();
          std::vector<double> ms(static_cast<size_t>(runs));
          for (double& t : ms) t = timed();
          Cell c;
          c.backend = backend->name;
          c.evaluator = evaluator->name();
          c.row = row->label;
          c.points = points;
          c.motions = motions;
          c.runs = runs;
          c.median_ms = percentile(ms, 0.5);
          c.p99_ms = percentile(ms, 0.99);
          c.gflops = net.flopsPerEvaluation() * points * motions / (c.median_ms * 1e-3) / 1e9;
          auto col = std::find(kPaperPoints.begin(), kPaperPoints.end(), points);
          if (motions == 1 && col != kPaperPoints.end()) c.paper_ms = row->paper_ms[col - kPaperPoints.begin()];
          cells.push_back(c);
          ++done;
          seconds_spent += std::chrono::duration<double>(clock::now() - cell_start).count();
          std::fprintf(stderr, "[%zu/%zu] %s %s %d points x %d motions: median %s ms over %d runs (eta %.0f s)\n", done,
                       total, backend->name.c_str(), row->label.c_str(), points, motions, formatMs(c.median_ms).c_str(), runs,
                       seconds_spent / static_cast<double>(done) * static_cast<double>(total - done));
        }
      }
    }
  }

  std::printf("\n## Latency (the paper's Table III), per evaluate() call: upload, compute, per-motion minima read back\n\n");
  std::printf("| backend | model | motions/call | points | median ms | p99 ms | GFLOP/s | runs | paper ms (RTX 3090) |\n");
  std::printf("| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |\n");
  for (const Cell& c : cells) {
    std::printf("| %s | %s | %d | %d | %s | %s | %.1f | %d | %s |\n", c.evaluator.c_str(), c.row.c_str(), c.motions,
                c.points, formatMs(c.median_ms).c_str(), formatMs(c.p99_ms).c_str(), c.gflops, c.runs,
                c.paper_ms < 0 ? "-" : formatMs(c.paper_ms).c_str());
  }
  std::printf("\nThe paper times one motion per call; '-' where it has no figure. Random weights (%d-dof inputs).\n", kDof);
}

}  // namespace

void addLatencyCommand(CLI::App& app) {
  auto options = std::make_shared<LatencyOptions>();
  CLI::App* cmd = app.add_subcommand("latency", "the paper's Table III: inference time per batch of points");
  cmd->add_option("--rows", options->rows, "models: 11x1024, 11x512, 5x512, 5x512fp16")->delimiter(',');
  cmd->add_option("--points", options->points, "points per call")->delimiter(',');
  cmd->add_option("--motions", options->motions, "motions per call")->delimiter(',');
  cmd->add_option("--backends", options->backends, "backends (default: every one this build has: " + backendNames() + ")")->delimiter(',');
  cmd->add_option("--reps", options->repetitions, "timed calls per cell (fewer when --max-seconds would be exceeded)");
  cmd->add_option("--warmup", options->warmup, "untimed calls per cell after the first");
  cmd->add_option("--max-seconds", options->max_seconds_per_cell, "time budget per cell, seconds");
  cmd->add_option("--vk-device", options->vk_device, "Vulkan device: auto, gpu, cpu or an index (default SWEPT_VK_DEVICE)");
  cmd->add_flag("--coopmat,!--no-coopmat", options->vk_cooperative_matrix,
                "Vulkan: use the cooperative-matrix block shader where the device has it (default on)");
  cmd->add_option("--cpu-threads", options->cpu_threads, "CPU backend threads (0: all cores)");
  cmd->callback([options] { runLatency(*options); });
}

}  // namespace swept::bench
