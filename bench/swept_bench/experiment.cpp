#include "experiment.hpp"

#include "swept/cpu_evaluator.hpp"
#include "swept/network.hpp"
#ifdef SWEPT_BENCH_HAVE_VULKAN
#include "swept/vk_engine.hpp"
#endif

#include <chrono>
#include <cmath>
#include <cstdio>
#include <numeric>
#include <random>
#include <stdexcept>

namespace swept::bench {

namespace {
using Clock = std::chrono::steady_clock;
double since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }
}  // namespace

std::string Summary::format(int decimals, double scale) const {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f +- %.*f", decimals, mean * scale, decimals, std * scale);
  return buf;
}

Summary summarize(const std::vector<double>& samples) {
  Summary s;
  if (samples.empty()) return s;
  s.mean = std::accumulate(samples.begin(), samples.end(), 0.0) / samples.size();
  double var = 0;
  for (double x : samples) var += (x - s.mean) * (x - s.mean);
  s.std = samples.size() > 1 ? std::sqrt(var / (samples.size() - 1)) : 0;
  return s;
}

ReplayStats replay(const std::vector<SceneRecord>& scenes, int permutations, double margin, uint64_t seed) {
  ReplayStats st;
  std::mt19937_64 rng(seed);
  for (const auto& scene : scenes) {
    const int n = static_cast<int>(scene.motions.size());
    if (n == 0) continue;
    std::vector<int> order(n);
    std::vector<float> predicted(n);
    for (int i = 0; i < n; ++i) predicted[i] = scene.motions[i].predicted;
    const auto free = [&](int i) { return scene.motions[i].free; };
    bool any_free = false;
    for (const auto& m : scene.motions) any_free |= m.free;
    for (int p = 0; p < permutations; ++p) {
      std::iota(order.begin(), order.end(), 0);
      std::shuffle(order.begin(), order.end(), rng);
      const GccOutcome base = baselineInOrder(order, free);
      const GccOutcome nn = algorithm1(order, predicted, margin, free);
      double base_s = 0, nn_s = 0;
      for (int i : base.checked) base_s += scene.motions[i].exact_seconds;
      for (int i : nn.checked) nn_s += scene.motions[i].exact_seconds;
      int rows = 0;
      for (int k = 0; k < nn.network_checks; ++k) rows += scene.motions[order[k]].rows;
      st.gcc0_ms.push_back(base_s * 1e3);
      st.gcc0_exact.push_back(base.exact_checks);
      st.nn_batch_ms.push_back((nn_s + scene.network_batch_seconds) * 1e3);
      st.nn_per_motion_ms.push_back((nn_s + nn.network_checks * scene.network_per_motion_seconds) * 1e3);
      st.nn_exact.push_back(nn.exact_checks);
      st.nn_network_checks.push_back(nn.network_checks);
      st.nn_network_rows.push_back(rows);
      if (!any_free) ++st.none_free_samples;
    }
  }
  return st;
}

void addPredictorOptions(CLI::App& cmd, PredictorOptions& o) {
  cmd.add_option("--evaluator", o.evaluator, "where the network runs: cpu (CpuEvaluator) or vulkan (VkEngine)")
      ->capture_default_str()
      ->check(CLI::IsMember({"cpu", "vulkan"}));
  cmd.add_option("--threads", o.threads, "CPU evaluator threads (0: all cores)")->capture_default_str();
  cmd.add_flag("--bf16", o.bf16, "CPU evaluator in bf16 (oneDNN, CPUs with AVX512_BF16)");
  cmd.add_flag("--fp16", o.fp16, "Vulkan engine in fp16 arithmetic (the paper's 16 bit)");
  cmd.add_option("--vk-device", o.vk_device, "Vulkan device: gpu, cpu (lavapipe), auto or an index; default SWEPT_VK_DEVICE");
}

Predictor makePredictor(const std::string& model, bool oracle, const RobotModel& robot, const std::string& motion_type,
                        const PredictorOptions& o) {
  if (oracle == !model.empty())
    throw std::invalid_argument("expected exactly one of --model FILE (a trained network) or --oracle, got " +
                                std::string(oracle ? "both" : "neither"));
  if (o.evaluator != "cpu" && o.evaluator != "vulkan")
    throw std::invalid_argument("--evaluator: expected cpu or vulkan, got '" + o.evaluator + "'");
  if (o.bf16 && o.evaluator != "cpu")
    throw std::invalid_argument("--bf16 is the CPU evaluator's 16-bit format; for --evaluator vulkan use --fp16");
  if (o.fp16 && o.evaluator != "vulkan")
    throw std::invalid_argument("--fp16 is for --evaluator vulkan; the CPU evaluator's 16-bit format is --bf16");
  if (!o.vk_device.empty() && o.evaluator != "vulkan")
    throw std::invalid_argument("--vk-device '" + o.vk_device + "' is for --evaluator vulkan, got --evaluator " + o.evaluator);
  Predictor p;
  if (oracle) {
    p.description = "oracle: the exact clearance as the prediction, no network time (the best any network could do)";
    return p;
  }
  Network net = Network::load(model);
  net.requireCompatible(robot.urdfHash(), motion_type);
  const std::string card = "model " + model + " (" + std::to_string(net.blocks) + "x" + std::to_string(net.width) +
                           (net.info.fp16_weights ? ", 16-bit file" : ", 32-bit file") + ", " + net.info.motion_type + ")";
  if (o.evaluator == "vulkan") {
#ifdef SWEPT_BENCH_HAVE_VULKAN
    VkEngineOptions v;
    v.device = o.vk_device;
    v.precision = o.fp16 ? VkPrecision::Fp16 : VkPrecision::Fp32;
    p.evaluator = std::make_unique<VkEngine>(net, v);
#else
    throw std::invalid_argument("--evaluator vulkan: this swept-bench was built without Vulkan (see CMakeLists.txt)");
#endif
  } else {
    p.evaluator = std::make_unique<CpuEvaluator>(std::move(net), o.bf16 ? CpuEvaluator::Precision::Bf16
                                                                        : CpuEvaluator::Precision::Fp32, o.threads);
  }
  p.description = card + " on " + p.evaluator->name();
  return p;
}

void predictScene(Predictor& predictor, const PointCloud& cloud, const std::vector<Motion>& motions,
                  SceneRecord& record, int single_calls) {
  if (!predictor.evaluator) {
    for (auto& m : record.motions) m.predicted = static_cast<float>(m.clearance);
    record.network_batch_seconds = record.network_per_motion_seconds = 0;
    return;
  }
  std::vector<int> owner;
  const MotionBatch rows = networkRows(motions, owner);
  auto t = Clock::now();
  const EvaluateResult all = predictor.evaluator->evaluate(cloud, rows);
  record.network_batch_seconds = since(t);
  if (all.motions.size() != owner.size())
    throw std::runtime_error("evaluator " + predictor.evaluator->name() + " answered " + std::to_string(all.motions.size()) +
                             " rows for " + std::to_string(owner.size()));
  for (auto& m : record.motions) {
    m.predicted = std::numeric_limits<float>::infinity();
    m.rows = 0;
  }
  for (size_t r = 0; r < owner.size(); ++r) {
    auto& m = record.motions[owner[r]];
    m.predicted = std::min(m.predicted, all.motions[r].distance);
    ++m.rows;
  }
  // The paper's mode: one call per motion (its rows), timed on the first few motions.
  const int calls = std::min<int>(single_calls, static_cast<int>(motions.size()));
  double total = 0;
  Eigen::Index begin = 0;
  for (int k = 0; k < calls; ++k) {
    const Eigen::Index count = record.motions[k].rows;
    const MotionBatch one = rows.middleRows(begin, count);
    t = Clock::now();
    predictor.evaluator->evaluate(cloud, one);
    total += since(t);
    begin += count;
  }
  record.network_per_motion_seconds = calls ? total / calls : 0;
}

Classification classify(const std::vector<SceneRecord>& scenes, double margin) {
  Classification c;
  for (const auto& s : scenes)
    for (const auto& m : s.motions) {
      const bool predicted_collision = m.predicted <= margin;
      ++c.motions;
      c.free += m.free;
      if (predicted_collision && !m.free) ++c.true_pos;
      else if (!predicted_collision && m.free) ++c.true_neg;
      else if (predicted_collision && m.free) ++c.false_pos;
      else ++c.false_neg;
    }
  return c;
}

void progress(const std::string& what, int done, int total, double elapsed) {
  const double eta = done > 0 ? elapsed / done * (total - done) : 0;
  std::fprintf(stderr, "\r%s %d/%d, %.0f s elapsed, ETA %.0f s   %s", what.c_str(), done, total, elapsed, eta,
               done == total ? "\n" : "");
  std::fflush(stderr);
}

}  // namespace swept::bench
