// swept-bench cpu: CpuEvaluator's speed (fp32 and bf16) next to PyTorch doing the same work on the
// same thread count, as GFLOP/s and as a fraction of this CPU's measured peak, plus the accuracy
// cost of bf16 in mm. See bench/README.md for why it exists.
//
// GFLOP/s counts the network's nominal work, Network::flopsPerEvaluation() per point and motion,
// for both sides; CpuEvaluator does slightly less (the motion columns are done once per motion),
// which is part of what it gains. Peak is measured, not looked up: a register-only FMA loop (fp32)
// and a vdpbf16ps loop (bf16) on every thread.
#include <immintrin.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <memory>
#include <random>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "commands.hpp"
#include "swept/cpu_evaluator.hpp"

namespace swept::bench {
namespace {

using Clock = std::chrono::steady_clock;

// 12 independent accumulator chains cover 2 FMA pipes x 4-6 cycles of latency.
__attribute__((target("avx512f"))) float fp32Kernel(long iterations) {
  __m512 acc[12];
  for (int i = 0; i < 12; ++i) acc[i] = _mm512_set1_ps(static_cast<float>(i));
  const __m512 a = _mm512_set1_ps(0.999999f), b = _mm512_set1_ps(1e-7f);
  for (long it = 0; it < iterations; ++it) {
    for (int i = 0; i < 12; ++i) acc[i] = _mm512_fmadd_ps(acc[i], a, b);
  }
  alignas(64) float lanes[16];
  __m512 sum = acc[0];
  for (int i = 1; i < 12; ++i) sum = _mm512_add_ps(sum, acc[i]);
  _mm512_store_ps(lanes, sum);
  return lanes[0] + lanes[15];
}

__attribute__((target("avx512f,avx512bf16"))) float bf16Kernel(long iterations) {
  __m512 acc[12];
  for (int i = 0; i < 12; ++i) acc[i] = _mm512_set1_ps(static_cast<float>(i));
  const __m512bh a = _mm512_cvtne2ps_pbh(_mm512_set1_ps(1e-3f), _mm512_set1_ps(1e-3f));
  const __m512bh b = _mm512_cvtne2ps_pbh(_mm512_set1_ps(1e-3f), _mm512_set1_ps(1e-3f));
  for (long it = 0; it < iterations; ++it) {
    for (int i = 0; i < 12; ++i) acc[i] = _mm512_dpbf16_ps(acc[i], a, b);
  }
  alignas(64) float lanes[16];
  __m512 sum = acc[0];
  for (int i = 1; i < 12; ++i) sum = _mm512_add_ps(sum, acc[i]);
  _mm512_store_ps(lanes, sum);
  return lanes[0] + lanes[15];
}

// GFLOP/s of `kernel` run on `threads` threads at once; flops per iteration per thread given.
template <class Kernel>
double measurePeak(Kernel kernel, double flops_per_iteration, int threads) {
  const long iterations = 20'000'000;
  std::vector<double> seconds(threads);
  std::vector<std::thread> pool;
  volatile float sink = 0;
  for (int t = 0; t < threads; ++t) {
    pool.emplace_back([&, t] {
      kernel(iterations / 10);  // warm up the clocks
      const auto start = Clock::now();
      const float r = kernel(iterations);
      seconds[t] = std::chrono::duration<double>(Clock::now() - start).count();
      sink = sink + r;
    });
  }
  for (auto& th : pool) th.join();
  double total = 0;
  for (double s : seconds) total += flops_per_iteration * iterations / s;
  return total / 1e9;
}

double processCpuSeconds() {
  timespec t;
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
}

struct Row {
  std::string impl;
  int points;
  double seconds;      ///< median wall time per call
  double cpu_seconds;  ///< mean CPU time of the whole process per call (all threads, spinning included)
};

template <class Fn>
Row measure(const std::string& impl, int points, Fn fn, double min_seconds) {
  fn();
  fn();
  std::vector<double> times;
  const auto begin = Clock::now();
  const double cpu0 = processCpuSeconds();
  while (times.size() < 5 || std::chrono::duration<double>(Clock::now() - begin).count() < min_seconds) {
    const auto t0 = Clock::now();
    fn();
    times.push_back(std::chrono::duration<double>(Clock::now() - t0).count());
  }
  const double cpu = (processCpuSeconds() - cpu0) / static_cast<double>(times.size());
  std::sort(times.begin(), times.end());
  std::fprintf(stderr, "  measured %s, %d points (%zu runs)\n", impl.c_str(), points, times.size());
  return {impl, points, times[times.size() / 2], cpu};
}

std::vector<Row> runTorch(const std::string& script, const std::string& points, int threads, const Network& net,
                          double seconds) {
  std::ostringstream cmd;
  // OpenBLAS (pthread build) sizes its own pool from the cores unless told; torch.set_num_threads
  // alone does not bound it, so "the same thread count" needs OPENBLAS_NUM_THREADS too.
  cmd << "MALLOC_MMAP_THRESHOLD_=2000000000 OPENBLAS_NUM_THREADS=" << threads << " OMP_NUM_THREADS=" << threads
      << " /usr/bin/python3 " << script << " --points " << points << " --threads "
      << threads << " --blocks " << net.blocks << " --width " << net.width << " --dof " << net.dof << " --seconds "
      << seconds;
  std::vector<Row> rows;
  std::unique_ptr<FILE, int (*)(FILE*)> pipe(popen(cmd.str().c_str(), "r"), pclose);
  if (!pipe) {
    std::fprintf(stderr, "swept-bench cpu: cannot run %s\n", cmd.str().c_str());
    return rows;
  }
  char line[4096];
  while (std::fgets(line, sizeof line, pipe.get())) {
    try {
      const auto j = nlohmann::json::parse(line);
      rows.push_back({j.at("impl").get<std::string>(), j.at("points").get<int>(), j.at("seconds").get<double>(),
                      j.at("cpu_seconds").get<double>()});
    } catch (const std::exception&) {
      std::fprintf(stderr, "  (torch) %s", line);
    }
  }
  return rows;
}

struct Options {
  std::string points = "3000,20000";
  int threads = 0;
  int blocks = 5, width = 512;
  std::string model;
  double seconds = 1.0;
  bool torch = true;
  std::string torch_script = SWEPT_BENCH_DIR "/cpu_torch.py";
};

void run(const Options& o) {
  const int threads = o.threads > 0 ? o.threads : static_cast<int>(std::thread::hardware_concurrency());
  const Network net = o.model.empty() ? Network::random(6, o.width, o.blocks, 1) : Network::load(o.model);
  const bool bf16 = CpuEvaluator::bf16Supported();
  const double peak32 = __builtin_cpu_supports("avx512f") ? measurePeak(fp32Kernel, 12 * 16 * 2, threads) : 0;
  const double peak16 = bf16 ? measurePeak(bf16Kernel, 12 * 32 * 2, threads) : 0;
  std::printf("swept-bench cpu: %dx%d network (%s), %d threads, 1 motion per call, median of >= %.1f s\n",
              net.blocks, net.width, o.model.empty() ? "random weights" : o.model.c_str(), threads, o.seconds);
  std::printf("measured peak: fp32 FMA %.0f GFLOP/s, bf16 dot %.0f GFLOP/s%s\n", peak32, peak16,
              bf16 ? "" : " (no AVX512_BF16)");

  std::vector<int> sizes;
  {
    std::stringstream ss(o.points);
    std::string item;
    while (std::getline(ss, item, ',')) sizes.push_back(std::stoi(item));
  }
  std::vector<Row> rows;
  std::vector<std::string> accuracy;
  std::mt19937_64 rng(42);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  for (int n : sizes) {
    PointCloud points(n, 3);
    for (int i = 0; i < n; ++i) points.row(i) << u(rng), u(rng), 0.4f + u(rng);
    MotionBatch motion(1, 2 * net.dof);
    for (int j = 0; j < motion.cols(); ++j) motion(0, j) = 3.0f * u(rng);
    CpuEvaluator fp32(net, CpuEvaluator::Precision::Fp32, threads);
    rows.push_back(measure("swept fp32", n, [&] { fp32.evaluate(points, motion); }, o.seconds));
    if (bf16) {
      CpuEvaluator b16(net, CpuEvaluator::Precision::Bf16, threads);
      rows.push_back(measure("swept bf16", n, [&] { b16.evaluate(points, motion); }, o.seconds));
      const auto a = fp32.evaluate(points, motion, {.all_distances = true});
      const auto b = b16.evaluate(points, motion, {.all_distances = true});
      double mean = 0, worst = 0;
      for (int i = 0; i < n; ++i) {
        const double d = std::abs(a.all[i] - b.all[i]) * 1e3;
        mean += d / n;
        worst = std::max(worst, d);
      }
      char text[256];
      std::snprintf(text, sizeof text, "  %6d points: bf16 - fp32 |diff| mean %.3f mm, max %.3f mm; minimum %.3f vs %.3f mm",
                    n, mean, worst, b.motions[0].distance * 1e3, a.motions[0].distance * 1e3);
      accuracy.push_back(text);
    }
  }
  if (o.torch) {
    std::fprintf(stderr, "  running PyTorch (%s)...\n", o.torch_script.c_str());
    auto t = runTorch(o.torch_script, o.points, threads, net, o.seconds);
    rows.insert(rows.end(), t.begin(), t.end());
  }

  std::printf("\n%-12s %7s %10s %9s %7s %10s %12s\n", "impl", "points", "ms", "GFLOP/s", "% peak", "vs torch",
              "GFLOP/cpu-s");
  for (const Row& r : rows) {
    const double gflops = net.flopsPerEvaluation() * r.points / r.seconds / 1e9;
    const bool is16 = r.impl.find("bf16") != std::string::npos;
    const double peak = is16 ? peak16 : peak32;
    std::string ratio = "";
    if (r.impl.rfind("swept", 0) == 0) {
      const std::string peer = is16 ? "torch bf16" : "torch fp32";
      for (const Row& p : rows) {
        if (p.impl == peer && p.points == r.points) {
          char buf[32];
          std::snprintf(buf, sizeof buf, "%.2fx", p.seconds / r.seconds);
          ratio = buf;
        }
      }
    }
    std::printf("%-12s %7d %10.3f %9.1f %6.1f%% %10s %12.1f\n", r.impl.c_str(), r.points, r.seconds * 1e3, gflops,
                peak > 0 ? 100.0 * gflops / peak : 0.0, ratio.c_str(),
                net.flopsPerEvaluation() * r.points / r.cpu_seconds / 1e9);
  }
  std::printf("(GFLOP/cpu-s: work per CPU-second of the whole process, spin-waits included; less\n"
              " sensitive than wall time to other load on the machine)\n");
  if (!accuracy.empty()) {
    std::printf("\nbf16 accuracy cost (same points and motion, all distances):\n");
    for (const auto& line : accuracy) std::printf("%s\n", line.c_str());
  }
}

}  // namespace

void addCpuCommand(CLI::App& app) {
  auto options = std::make_shared<Options>();
  CLI::App* cmd = app.add_subcommand("cpu", "CpuEvaluator fp32/bf16 vs PyTorch fp32/bf16 autocast, GFLOP/s and % of peak");
  cmd->add_option("--points", options->points, "comma-separated cloud sizes")->capture_default_str();
  cmd->add_option("--threads", options->threads, "threads for both sides (0: every core)")->capture_default_str();
  cmd->add_option("--blocks", options->blocks, "n_b of the random network")->capture_default_str();
  cmd->add_option("--width", options->width, "n_dim of the random network")->capture_default_str();
  cmd->add_option("--model", options->model, "a .safetensors model instead of random weights");
  cmd->add_option("--seconds", options->seconds, "minimum measuring time per row")->capture_default_str();
  cmd->add_flag("!--no-torch", options->torch, "skip the PyTorch rows");
  cmd->add_option("--torch-script", options->torch_script, "the PyTorch side")->capture_default_str();
  cmd->callback([options] { run(*options); });
}

}  // namespace swept::bench
