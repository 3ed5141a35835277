#include "experiment.hpp"

#include "swept/backends.hpp"
#include "swept/network.hpp"
#include "swept/swept_sdf.hpp"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numeric>
#include <optional>
#include <random>
#include <stdexcept>

#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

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

namespace {
float predictionOf(const MotionRecord& m, Predictions p) {
  switch (p) {
    case Predictions::Network: return m.predicted;
    case Predictions::Culled: return m.predicted_culled;
    case Predictions::BoundOnly: return m.bound_only;
    case Predictions::CloudTruth: return m.cloud_truth;
  }
  return m.predicted;
}
}  // namespace

ReplayStats replay(const std::vector<SceneRecord>& scenes, int permutations, double margin, uint64_t seed,
                   Predictions predictions, ExactTimes exact) {
  ReplayStats st;
  std::mt19937_64 rng(seed);
  const bool decision = exact == ExactTimes::Decision;
  for (const auto& scene : scenes) {
    const int n = static_cast<int>(scene.motions.size());
    if (n == 0) continue;
    std::vector<int> order(n);
    std::vector<float> predicted(n);
    for (int i = 0; i < n; ++i) predicted[i] = predictionOf(scene.motions[i], predictions);
    std::vector<float> settled(n);
    for (int i = 0; i < n; ++i) settled[i] = scene.motions[i].settled_prediction;
    const auto free = [&](int i) { return decision ? scene.motions[i].decision_free : scene.motions[i].free; };
    const auto seconds = [&](int i) { return decision ? scene.motions[i].decision_seconds : scene.motions[i].exact_seconds; };
    double batch_seconds = scene.network_batch_seconds, per_motion_seconds = scene.network_per_motion_seconds;
    if (predictions == Predictions::Culled) {
      batch_seconds = scene.culled_batch_seconds;
      per_motion_seconds = scene.culled_per_motion_seconds;
    } else if (predictions == Predictions::BoundOnly) {
      batch_seconds = scene.bound_only_seconds;
      per_motion_seconds = scene.bound_only_seconds / n;
    }
    // The cloud's index is built once per run (GccNn::run), whatever the number of calls.
    const double run_seconds = predictions == Predictions::Network ? 0.0 : scene.index_seconds;
    batch_seconds += run_seconds;
    bool any_free = false;
    for (int i = 0; i < n; ++i) any_free |= free(i);
    for (int p = 0; p < permutations; ++p) {
      std::iota(order.begin(), order.end(), 0);
      std::shuffle(order.begin(), order.end(), rng);
      const GccOutcome base = baselineInOrder(order, free);
      const GccOutcome nn = algorithm1(order, predicted, margin, free);
      double base_s = 0, nn_s = 0;
      for (int i : base.checked) base_s += seconds(i);
      for (int i : nn.checked) nn_s += seconds(i);
      int rows = 0;
      for (int k = 0; k < nn.network_checks; ++k) rows += scene.motions[order[k]].rows;
      st.gcc0_ms.push_back(base_s * 1e3);
      st.gcc0_exact.push_back(base.exact_checks);
      st.nn_batch_ms.push_back((nn_s + batch_seconds) * 1e3);
      double per_motion = nn.network_checks * per_motion_seconds;
      if (predictions == Predictions::Culled) {  // every motion's own culled call
        per_motion = 0;
        for (int k = 0; k < nn.network_checks; ++k) per_motion += scene.motions[order[k]].culled_seconds;
      }
      st.nn_per_motion_ms.push_back((nn_s + run_seconds + per_motion) * 1e3);
      if (predictions == Predictions::Culled && !scene.settles) {  // GccNn does not settle with it
        st.nn_settled_ms.push_back(st.nn_per_motion_ms.back());
        st.nn_full_predictions.push_back(0);
      } else if (predictions == Predictions::Culled) {
        double t = 0;
        const GccOutcome sn = algorithm1Settled(
            order, settled, margin,
            [&](int i) {  // a full prediction of the second loop: that motion's own culled call, on
              // the paths its first-loop call made
              t += scene.motions[i].culled_seconds - scene.motions[i].path_seconds;
              return predicted[i];
            },
            free);
        if (sn.checked != nn.checked) throw std::logic_error("replay: settling changed the exact checks");
        for (int k = 0; k < sn.network_checks; ++k) t += scene.motions[order[k]].settled_seconds;
        st.nn_settled_ms.push_back((nn_s + run_seconds + t) * 1e3);
        st.nn_full_predictions.push_back(sn.full_predictions);
        if (scene.witnessed) {
          const auto witnessed = [&](int i) { return scene.motions[i].witness <= margin; };
          std::vector<float> settled_w(n);
          for (int i = 0; i < n; ++i)
            settled_w[i] = witnessed(i) ? scene.motions[i].witness : scene.motions[i].slack_settled_prediction;
          double tw = scene.witness_grid_seconds;
          const GccOutcome wn = algorithm1Settled(
              order, settled_w, margin,
              [&](int i) {
                // The paths were made by the first loop: its call's, or for a witnessed motion its search's.
                const auto& m = scene.motions[i];
                tw += m.culled_seconds - (witnessed(i) ? m.witness_path_seconds : m.path_seconds);
                return std::min(predicted[i], scene.motions[i].witness);
              },
              free, witnessed, scene.first_loop_slack);
          int found = 0;
          for (int k = 0; k < wn.network_checks; ++k) {
            const auto& m = scene.motions[order[k]];
            tw += m.witness_seconds + (witnessed(order[k]) ? m.witness_path_seconds : m.slack_settled_seconds);
            found += witnessed(order[k]);
          }
          double exact_s = 0;
          for (int i : wn.checked) exact_s += seconds(i);
          st.nn_witness_ms.push_back((exact_s + run_seconds + tw) * 1e3);
          st.nn_witness_exact.push_back(wn.exact_checks);
          st.nn_witness_visited.push_back(wn.network_checks);
          st.nn_witness_witnessed.push_back(found);
          st.nn_witness_full.push_back(wn.full_predictions);
        }
      }
      st.nn_exact.push_back(nn.exact_checks);
      st.nn_network_checks.push_back(nn.network_checks);
      st.nn_network_rows.push_back(rows);
      if (!any_free) ++st.none_free_samples;
    }
  }
  return st;
}

void printMethodTable(const std::vector<SceneRecord>& scenes, int permutations, double margin, uint64_t seed,
                      bool culling, bool with_decision) {
  std::printf("| exact checker | method | total time (ms) | # exact checks | # NN checks (motions) | speed-up over GCC0 |\n");
  std::printf("| --- | --- | --- | --- | --- | --- |\n");
  for (const ExactTimes mode : {ExactTimes::Discrete, ExactTimes::Decision}) {
    if (mode == ExactTimes::Decision && !with_decision) continue;
    const char* name = mode == ExactTimes::Discrete ? "discrete" : "decision";
    const ReplayStats net = replay(scenes, permutations, margin, seed, Predictions::Network, mode);
    const Summary g0 = summarize(net.gcc0_ms);
    const auto row = [&](const char* method, const std::vector<double>& ms, const std::vector<double>& exact,
                         const std::string& nn) {
      const Summary t = summarize(ms);
      std::printf("| %s | %s | %s | %s | %s | %.2fx |\n", name, method, t.format(1).c_str(), summarize(exact).format(2).c_str(),
                  nn.c_str(), g0.mean / std::max(1e-12, t.mean));
    };
    const std::string all = std::to_string(scenes.empty() ? 0 : scenes[0].motions.size()) + " (1 call)";
    row("GCC0", net.gcc0_ms, net.gcc0_exact, "");
    row("GCC-NN, network per motion (paper's)", net.nn_per_motion_ms, net.nn_exact, summarize(net.nn_network_checks).format(2));
    row("GCC-NN, one batch call", net.nn_batch_ms, net.nn_exact, all);
    if (!culling) continue;
    const ReplayStats cul = replay(scenes, permutations, margin, seed, Predictions::Culled, mode);
    row("GCC-NN culled, network per motion", cul.nn_per_motion_ms, cul.nn_exact, summarize(cul.nn_network_checks).format(2));
    row("GCC-NN culled, network per motion settled at the margin", cul.nn_settled_ms, cul.nn_exact,
        summarize(cul.nn_network_checks).format(2) + " + " + summarize(cul.nn_full_predictions).format(2) +
            " full again");
    if (!cul.nn_witness_ms.empty()) {
      std::vector<double> network(cul.nn_witness_visited);
      for (size_t k = 0; k < network.size(); ++k) network[k] -= cul.nn_witness_witnessed[k];
      const double slack = scenes.empty() ? 0.0 : scenes[0].first_loop_slack;
      char label[160];
      std::snprintf(label, sizeof label, "GCC-NN culled, settled, with collision witnesses, first-loop slack %.1f mm%s",
                    slack * 1e3, slack == GccOptions{}.first_loop_slack ? " (the default where the model file records none)" : "");
      row(label, cul.nn_witness_ms, cul.nn_witness_exact,
          summarize(network).format(2) + " + " + summarize(cul.nn_witness_full).format(2) + " full again; " +
              summarize(cul.nn_witness_witnessed).format(2) + " witnessed");
    }
    row("GCC-NN culled, one batch call", cul.nn_batch_ms, cul.nn_exact, all);
    const ReplayStats bo = replay(scenes, permutations, margin, seed, Predictions::BoundOnly, mode);
    row("bound only (min LB, no network), per motion", bo.nn_per_motion_ms, bo.nn_exact, summarize(bo.nn_network_checks).format(2));
  }
}

void printCullingSummary(const std::vector<SceneRecord>& scenes, double margin, double cap) {
  int64_t offered = 0, evaluated = 0;
  double batch = 0, culled_batch = 0, single = 0, culled_single = 0, prepare = 0, cull = 0, bound_only = 0, index = 0;
  int64_t substeps = 0, refined = 0;
  long motions = 0, settled_collide = 0, settled_free = 0;
  double settled_collide_s = 0, settled_free_s = 0;
  bool settles = false;
  for (const auto& s : scenes) {
    settles |= s.settles;
    for (const auto& m : s.motions) {
      if (m.predicted_culled <= margin) ++settled_collide, settled_collide_s += m.settled_seconds;
      else ++settled_free, settled_free_s += m.settled_seconds;
    }
    offered += s.pairs_offered;
    evaluated += s.pairs_evaluated;
    batch += s.network_batch_seconds;
    culled_batch += s.culled_batch_seconds;
    single += s.network_per_motion_seconds;
    culled_single += s.culled_per_motion_seconds;
    prepare += s.bound_prepare_seconds;
    cull += s.cull_seconds;
    bound_only += s.bound_only_seconds;
    index += s.index_seconds;
    substeps += s.link_substeps;
    refined += s.refined_substeps;
    motions += static_cast<long>(s.motions.size());
  }
  const double n = std::max<size_t>(1, scenes.size());
  std::printf("\nCulling at cap %.1f mm (margin %.1f mm + allowance): %.1f %% of the (point, motion) pairs culled "
              "(%lld of %lld evaluated by the network)\n",
              cap * 1e3, margin * 1e3, offered ? 100.0 * (offered - evaluated) / offered : 0.0,
              static_cast<long long>(evaluated), static_cast<long long>(offered));
  std::printf("| network time per motion | not culled | culled (bound included) |\n| --- | --- | --- |\n");
  std::printf("| one batch call per scene, per motion (ms) | %.3f | %.3f |\n", batch / motions * 1e3, culled_batch / motions * 1e3);
  std::printf("| single-motion call (ms) | %.3f | %.3f |\n", single / n * 1e3, culled_single / n * 1e3);
  if (!settles) {
    std::printf("| single-motion call settled at the margin (GCC-NN's first loop) | | this evaluator does not settle |\n");
  } else {
    std::printf("| single-motion call settled at the margin (GCC-NN's first loop), mean over every motion (ms) | | %.3f |\n",
                (settled_collide_s + settled_free_s) / std::max(1L, motions) * 1e3);
    std::printf("| the same, motions predicted at or below the margin / above it (ms) | | %.3f / %.3f |\n",
                settled_collide_s / std::max(1L, settled_collide) * 1e3, settled_free_s / std::max(1L, settled_free) * 1e3);
  }
  std::printf("bound cost, batch: preparing the motions' bounds %.3f ms per motion on the host (one thread), bound "
              "tests and compaction in the evaluator %.3f ms per motion; bound-only prediction %.3f ms per motion\n",
              prepare / motions * 1e3, cull / motions * 1e3, bound_only / motions * 1e3);
  std::printf("cloud index (once per scene or GCC-NN run): %.3f ms per scene; link sub-steps refined near the cloud: "
              "%.1f %% (%lld of %lld)\n",
              index / n * 1e3, substeps ? 100.0 * refined / substeps : 0.0, static_cast<long long>(refined),
              static_cast<long long>(substeps));
  std::printf("\n| classification at %.0f mm (positive = predicted collision) | network | network, culled | bound only |\n"
              "| --- | --- | --- | --- |\n", margin * 1e3);
  Classification c[3];
  for (int k = 0; k < 3; ++k) c[k] = classify(scenes, margin, static_cast<Predictions>(k));
  const double pct = 100.0 / std::max<long>(1, c[0].motions);
  std::printf("| accuracy | %.1f %% | %.1f %% | %.1f %% |\n", (c[0].true_pos + c[0].true_neg) * pct,
              (c[1].true_pos + c[1].true_neg) * pct, (c[2].true_pos + c[2].true_neg) * pct);
  std::printf("| false positives (predicted collision, free) | %.1f %% (%ld) | %.1f %% (%ld) | %.1f %% (%ld) |\n",
              c[0].false_pos * pct, c[0].false_pos, c[1].false_pos * pct, c[1].false_pos, c[2].false_pos * pct, c[2].false_pos);
  std::printf("| false negatives (predicted free, collides) | %.1f %% (%ld) | %.1f %% (%ld) | %.1f %% (%ld) |\n",
              c[0].false_neg * pct, c[0].false_neg, c[1].false_neg * pct, c[1].false_neg, c[2].false_neg * pct, c[2].false_neg);
}

void addCullOptions(CLI::App& cmd, CullOptions& o, const std::string& allowance_why) {
  cmd.add_flag("--no-cull", o.no_cull, "evaluate every point with the network (the paper's behaviour): no bound, no culled rows");
  cmd.add_option("--cull-allowance", o.allowance,
                 "cap = margin + this (m); default: the model file's recorded p99 error (as sweptd), else " + allowance_why)
      ->capture_default_str()
      ->check(CLI::PositiveNumber)
      ->each([&o](const std::string&) { o.allowance_given = true; });
  cmd.add_option("--sphere-cell", o.sphere_cell, "SphereModel cell (m): smaller gives more, tighter spheres")
      ->capture_default_str()->check(CLI::PositiveNumber);
  cmd.add_option("--bound-step", o.bound_step, "SweptBound sub-step (m of sphere-centre motion)")
      ->capture_default_str()->check(CLI::PositiveNumber);
  cmd.add_option("--first-loop-slack", o.first_loop_slack,
                 "GccOptions::first_loop_slack (m) of the witness row and the end-to-end runs: the first loop checks "
                 "a motion without a witness predicted above margin - this (0: the paper's); default: the model "
                 "file's recorded slack (as sweptd), else this")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 1.0))
      ->each([&o](const std::string&) { o.first_loop_slack_given = true; });
}

void resolveCullOptions(CullOptions& o, const Predictor& predictor) {
  if (o.first_loop_slack_given) {
    std::printf("first-loop slack %.1f mm (--first-loop-slack)\n", o.first_loop_slack * 1e3);
  } else if (predictor.recorded_slack >= 0) {
    o.first_loop_slack = predictor.recorded_slack;
    std::printf("first-loop slack %.1f mm (the model file's recorded slack)\n", o.first_loop_slack * 1e3);
  } else {
    std::printf("first-loop slack %.1f mm (the default: the model file records none)\n", o.first_loop_slack * 1e3);
  }
  if (o.no_cull) return;
  if (o.allowance_given) {
    std::printf("cull allowance %.1f mm (--cull-allowance)\n", o.allowance * 1e3);
  } else if (predictor.recorded_p99 > 0) {
    o.allowance = predictor.recorded_p99;
    std::printf("cull allowance %.1f mm (the model file's recorded p99 error)\n", o.allowance * 1e3);
  } else {
    std::printf("cull allowance %.1f mm (the bench's fallback: the model file records no p99)\n", o.allowance * 1e3);
  }
}

std::unique_ptr<SweptBound> makeBound(const RobotModel& robot, const CullOptions& o, const Predictor* predictor) {
  if (o.no_cull) return nullptr;
  if (predictor && predictor->input_bound) {
    const SweptBound& nb = *predictor->input_bound;
    std::printf("culling with the network's own bound (sphere cell %.3g m, sub-step %.3g m; --sphere-cell and "
                "--bound-step do not apply)\n%s",
                nb.spheres().options().cell, nb.options().max_step, nb.spheres().summary(robot).c_str());
    return std::make_unique<SweptBound>(nb);
  }
  SphereModelOptions so;
  so.cell = o.sphere_cell;
  SweptBoundOptions bo;
  bo.max_step = o.bound_step;
  auto bound = std::make_unique<SweptBound>(robot, SphereModel::build(robot, so), bo);
  std::printf("%s", bound->spheres().summary(robot).c_str());
  return bound;
}

void addPredictorOptions(CLI::App& cmd, PredictorOptions& o) {
  std::vector<std::string> names;
  for (const Backend& b : backends()) names.push_back(b.name);
  cmd.add_option("--evaluator", o.evaluator, "where the network runs: one of " + backendNames() + " (swept/backends.hpp)")
      ->capture_default_str()
      ->check(CLI::IsMember(names));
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
  findBackend(o.evaluator);  // throws naming the backends this build has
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
                           (net.info.fp16_weights ? ", 16-bit file" : ", 32-bit file") + ", " + net.info.motion_type +
                           (net.bound_input ? ", corrects the bound " + net.bound_input->json() : std::string()) + ")";
  if (net.bound_input) p.input_bound = std::make_unique<SweptBound>(SweptBound::forNetwork(robot, *net.bound_input));
  p.recorded_p99 = measuredP99(net.info.training);
  p.recorded_slack = recordedFirstLoopSlack(net.info.training);
  BackendOptions b;
  b.reduced_precision = o.bf16 || o.fp16;  // each checked above to be the chosen backend's own
  b.threads = o.threads;
  b.device = o.vk_device;
  p.evaluator = findBackend(o.evaluator).make(std::move(net), b);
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
  // A bound-input network's rows need their bounds even unculled (cap +infinity): their
  // preparation is part of this network's time.
  const auto inputOptions = [&](const std::vector<Motion>& of, std::vector<SweptBoundMotion>& bounds) {
    EvaluateOptions o;
    if (predictor.input_bound) {
      bounds = predictor.input_bound->prepareRows(of);
      o.bounds = &bounds;
    }
    return o;
  };
  auto t = Clock::now();
  std::vector<SweptBoundMotion> input_bounds;
  const EvaluateOptions batch_options = inputOptions(motions, input_bounds);
  const EvaluateResult all = predictor.evaluator->evaluate(cloud, rows, batch_options);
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
    std::vector<SweptBoundMotion> one_bounds;
    predictor.evaluator->evaluate(cloud, one, inputOptions({motions[k]}, one_bounds));
    total += since(t);
    begin += count;
  }
  record.network_per_motion_seconds = calls ? total / calls : 0;
}

Classification classify(const std::vector<SceneRecord>& scenes, double margin, Predictions predictions) {
  Classification c;
  for (const auto& s : scenes)
    for (const auto& m : s.motions) {
      const bool predicted_collision = predictionOf(m, predictions) <= margin;
      ++c.motions;
      c.free += m.free;
      if (predicted_collision && !m.free) ++c.true_pos;
      else if (!predicted_collision && m.free) ++c.true_neg;
      else if (predicted_collision && m.free) ++c.false_pos;
      else ++c.false_neg;
    }
  return c;
}

void predictSceneCulled(Predictor& predictor, const SweptBound* bound, float cap, const PointCloud& cloud,
                        const std::vector<Motion>& motions, SceneRecord& record, int single_calls, double margin,
                        double first_loop_slack) {
  record.first_loop_slack = first_loop_slack;
  predictScene(predictor, cloud, motions, record, single_calls);
  // Without a bound or a network (the oracle) nothing settles: the full prediction, in no time.
  for (auto& m : record.motions) m.predicted_culled = m.settled_prediction = m.slack_settled_prediction = m.predicted;
  if (!bound) return;
  std::vector<int> owner;
  const MotionBatch rows = networkRows(motions, owner);
  // The cloud's index, built once per scene as GccNn builds it once per run: each motion's bound
  // is refined only near the cloud and culling settles whole cells (swept_bound.hpp).
  auto t = Clock::now();
  const CloudIndex index = CloudIndex::build(cloud);
  record.index_seconds = since(t);
  // The bound alone: min LB over the cloud per row, up to the cap (a motion beyond it is predicted
  // free by any prediction above the margin, so the value past the cap orders nothing).
  t = Clock::now();
  {
    const std::vector<SweptBoundMotion> bounds = bound->prepareRows(motions, {}, &index, cap);
    for (auto& m : record.motions) m.bound_only = std::numeric_limits<float>::infinity();
    for (size_t r = 0; r < owner.size(); ++r) {
      auto& m = record.motions[owner[r]];
      m.bound_only = std::min(m.bound_only, SweptBound::minOverCloud(bounds[r], cloud, cap, &index));
    }
  }
  record.bound_only_seconds = since(t);
  if (!predictor.evaluator) return;
  t = Clock::now();
  const std::vector<SweptBoundMotion> bounds = bound->prepareRows(motions, {}, &index, cap);
  record.bound_prepare_seconds = since(t);
  for (const auto& b : bounds) {
    record.link_substeps += static_cast<int64_t>(b.links) * b.substeps;
    record.refined_substeps += b.refined;
  }
  EvaluateOptions o;
  o.bounds = &bounds;
  o.cap = cap;
  o.cloud_index = &index;
  const EvaluateResult culled = predictor.evaluator->evaluate(cloud, rows, o);
  record.culled_batch_seconds = since(t);
  record.cull_seconds = culled.cull_seconds;
  record.pairs_offered = static_cast<int64_t>(rows.rows()) * cloud.rows();
  record.pairs_evaluated = culled.network_pairs;
  for (auto& m : record.motions) m.predicted_culled = std::numeric_limits<float>::infinity();
  for (size_t r = 0; r < owner.size(); ++r) {
    auto& m = record.motions[owner[r]];
    m.predicted_culled = std::min(m.predicted_culled, culled.motions[r].distance);
  }
  // The paper's mode with culling: per motion, its bound prepared on the spot, then one call; every
  // motion timed (the settled row's second loop asks for full predictions of the motions at or
  // below the margin, which cost more than the mean).
  // Motion k's single-motion call with its bound prepared on the spot, as GccNn makes it: its
  // prediction (min over its rows) and, in `seconds`, its time.
  std::vector<Eigen::Index> first_row(motions.size() + 1, 0);
  for (size_t k = 0; k < motions.size(); ++k) first_row[k + 1] = first_row[k] + record.motions[k].rows;
  const auto singleCall = [&](size_t k, float settle_below, double& seconds) {
    const MotionBatch one = rows.middleRows(first_row[k], record.motions[k].rows);
    const auto t0 = Clock::now();
    const bool settle = settle_below > -std::numeric_limits<float>::infinity();  // as GccNn prepares it
    const std::vector<SweptBoundMotion> b = bound->prepareRows(
        {motions[k]}, {}, &index, cap, settle ? SweptBound::Refinement::OnDemand : SweptBound::Refinement::Eager);
    EvaluateOptions ok;
    ok.bounds = &b;
    ok.cap = cap;
    ok.cloud_index = &index;
    ok.settle_below = settle_below;
    const EvaluateResult r = predictor.evaluator->evaluate(cloud, one, ok);
    seconds = since(t0);
    float p = std::numeric_limits<float>::infinity();
    for (const auto& m : r.motions) p = std::min(p, m.distance);
    return p;
  };
  double total = 0;
  for (size_t k = 0; k < motions.size(); ++k) {
    const auto tp = Clock::now();
    for (const Segment& seg : segmentsOf(motions[k]))
      std::visit([&](const auto& g) { (void)Path::tryMake(bound->model(), Motion(g)); }, seg);
    record.motions[k].path_seconds = since(tp);
    singleCall(k, -std::numeric_limits<float>::infinity(), record.motions[k].culled_seconds);
    total += record.motions[k].culled_seconds;
  }
  record.culled_per_motion_seconds = motions.empty() ? 0 : total / static_cast<double>(motions.size());
  // GCC-NN's first loop as it runs (GccOptions::settle): every motion's call settled at the margin.
  record.settles = predictor.evaluator->settles();
  if (!record.settles) return;
  for (size_t k = 0; k < motions.size(); ++k) {
    const float p = singleCall(k, static_cast<float>(margin), record.motions[k].settled_seconds);
    record.motions[k].settled_prediction = p;
    if ((p <= margin) != (record.motions[k].predicted_culled <= margin))
      throw std::runtime_error("motion " + std::to_string(k) + ": settled prediction " + std::to_string(p) +
                               " m and full prediction " + std::to_string(record.motions[k].predicted_culled) +
                               " m fall on different sides of the margin");
  }
  // And settled at the first loop's threshold with the slack.
  const double check_above = margin - first_loop_slack;
  for (size_t k = 0; k < motions.size(); ++k) {
    float at = static_cast<float>(check_above);  // the largest float at or below it, as GccNn settles
    if (static_cast<double>(at) > check_above) at = std::nextafter(at, -std::numeric_limits<float>::infinity());
    const float p = singleCall(k, at, record.motions[k].slack_settled_seconds);
    record.motions[k].slack_settled_prediction = p;
    // The two paths tile the GEMM differently: a prediction within rounding of the threshold (0 m
    // at the defaults, where touching motions sit) may fall either way. Said, not fatal: the replay
    // takes the settled value, as GccNn's first loop would.
    if ((p <= check_above) != (record.motions[k].predicted_culled <= check_above))
      std::printf("note: motion %zu: settled prediction %.9g m and full prediction %.9g m fall on different sides of "
                  "the first loop's threshold (float rounding); the replay takes the settled one\n",
                  k, p, record.motions[k].predicted_culled);
  }
}

void cloudTruth(const RobotModel& robot, const SweptBound& bound, const PointCloud& cloud,
                const std::vector<Motion>& motions, SceneRecord& record, int threads) {
  const SweptSdf sdf(robot);
  tbb::task_arena arena(threads > 0 ? threads : tbb::task_arena::automatic);
  arena.execute([&] {
    tbb::parallel_for(size_t{0}, motions.size(), [&](size_t k) {
      MotionRecord& m = record.motions[k];
      const std::optional<Path> path = Path::tryMake(robot, motions[k]);
      if (!path) return;  // infeasible: no swept volume, stays NaN
      const SweptSdf::Sweep sweep = sdf.prepare(*path);
      const SweptBoundMotion b = bound.prepare(*path);
      std::vector<std::pair<float, Eigen::Index>> by_bound(static_cast<size_t>(cloud.rows()));
      for (Eigen::Index i = 0; i < cloud.rows(); ++i)
        by_bound[i] = {SweptBound::lowerBound(b, &cloud(i, 0), std::numeric_limits<float>::infinity()), i};
      std::sort(by_bound.begin(), by_bound.end());
      double best = std::numeric_limits<double>::infinity();
      for (const auto& [lb, i] : by_bound) {
        if (lb >= best) break;
        best = std::min(best, sweep.distance(cloud.row(i).cast<double>().transpose()));
      }
      m.cloud_truth = static_cast<float>(best);
    });
  });
}

void printCloudTruth(const std::vector<SceneRecord>& scenes, double margin, const std::string& exact_mode) {
  // A motion whose every sampled point is farther than the margin although the solid obstacles
  // come within it is a false "free" for a perfect network too.
  const Classification t = classify(scenes, margin, Predictions::CloudTruth);
  long below_exact = 0, with_truth = 0;
  double gap = 0;
  for (const auto& s : scenes)
    for (const auto& m : s.motions)
      if (std::isfinite(m.cloud_truth) && std::isfinite(m.clearance)) {
        ++with_truth;
        gap += m.cloud_truth - m.clearance;
        below_exact += m.cloud_truth < m.clearance - 5e-4;
      }
  const double pct = 100.0 / std::max<long>(1, t.motions);
  std::printf("\n| classification at %.0f mm by the ground truth on the cloud (min over its points of the exact swept "
              "distance: a perfect network) | |\n| --- | --- |\n", margin * 1e3);
  std::printf("| accuracy | %.1f %% |\n| false positives | %.1f %% (%ld) |\n| false negatives | %.1f %% (%ld) |\n",
              (t.true_pos + t.true_neg) * pct, t.false_pos * pct, t.false_pos, t.false_neg * pct, t.false_neg);
  std::printf("mean gap cloud truth (detailed geometry) - exact clearance: %.2f mm over %ld motions (%ld below the exact "
              "clearance by more than the 0.5 mm ground-truth tolerance: the exact checker's %s discretisation, or its "
              "convex variant)\n",
              gap / std::max(1L, with_truth) * 1e3, with_truth, below_exact, exact_mode.c_str());
}

void progress(const std::string& what, int done, int total, double elapsed) {
  const double eta = done > 0 ? elapsed / done * (total - done) : 0;
  std::fprintf(stderr, "\r%s %d/%d, %.0f s elapsed, ETA %.0f s   %s", what.c_str(), done, total, elapsed, eta,
               done == total ? "\n" : "");
  std::fflush(stderr);
}

}  // namespace swept::bench

namespace swept::bench {

void witnessScene(const CollisionWitness& witness, const PointCloud& cloud, const std::vector<Motion>& motions,
                  double margin, SceneRecord& record) {
  using Clock = std::chrono::steady_clock;
  const auto since = [](Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); };
  const CollisionWitness::Query query = witness.query(margin);
  auto t = Clock::now();
  const CollisionWitness::Grid grid = witness.index(cloud);
  record.witness_grid_seconds = since(t);
  CollisionWitness::Workspace ws(witness.model());
  for (size_t m = 0; m < motions.size(); ++m) {
    // GccNn searches a spline on the path it makes for the bound too: timed apart
    // (witness_path_seconds), and only for the segments searched, as GccNn makes them.
    float w = std::numeric_limits<float>::infinity();
    const std::vector<Segment> segments = segmentsOf(motions[m]);
    double path_seconds = 0, search_seconds = 0;
    for (size_t k = 0; k < segments.size() && !(w <= query.threshold); ++k) {
      t = Clock::now();
      std::optional<Path> path;
      if (!std::holds_alternative<LinearMotion>(segments[k]))
        path = std::visit([&](const auto& g) { return Path::tryMake(witness.model(), Motion(g)); }, segments[k]);
      path_seconds += since(t);
      t = Clock::now();
      w = std::min(w, witness.find(segments[k], path ? &*path : nullptr, grid, query, ws));
      search_seconds += since(t);
    }
    record.motions[m].witness = w;
    record.motions[m].witness_seconds = search_seconds;
    record.motions[m].witness_path_seconds = path_seconds;
  }
  record.witnessed = true;
}

void printWitnessSummary(const std::vector<SceneRecord>& scenes, double margin) {
  long motions = 0, found = 0, found_free = 0, colliding = 0, cloud_shows = 0, found_of_cloud = 0, network_wrong = 0,
       fixed = 0;
  double seconds = 0, grid = 0, path_seconds = 0;
  long witnessed_splines = 0;
  bool truth = false;
  for (const auto& s : scenes) {
    grid += s.witness_grid_seconds;
    for (const auto& m : s.motions) {
      const bool w = m.witness <= margin;
      ++motions;
      found += w;
      found_free += w && m.free;
      colliding += !m.free;
      seconds += m.witness_seconds;
      if (w && m.witness_path_seconds > 0) ++witnessed_splines, path_seconds += m.witness_path_seconds;
      if (!std::isnan(m.cloud_truth)) truth = true;
      if (m.cloud_truth <= margin) ++cloud_shows, found_of_cloud += w;
      if (!m.free && m.predicted_culled > margin) ++network_wrong, fixed += w;
    }
  }
  std::printf("collision witnesses at %.1f mm: %ld of %ld motions in collision (%.1f %%), %ld free (none but for a "
              "collision between the exact checker's steps); of the network's %ld false negatives %ld have one",
              margin * 1e3, found, colliding, 100.0 * found / std::max(1L, colliding), found_free, network_wrong, fixed);
  if (truth) std::printf("; %ld of the %ld motions the cloud shows within the margin", found_of_cloud, cloud_shows);
  std::printf("; %.1f us per search, %.1f us per grid", seconds / std::max(1L, motions) * 1e6,
              grid / std::max<size_t>(1, scenes.size()) * 1e6);
  if (witnessed_splines > 0)  // a witnessed motion's paths are made for its search alone: charged to it
    std::printf("; %.1f us making the spline paths of a witnessed motion's search", path_seconds / witnessed_splines * 1e6);
  std::printf("\n");
  // What the first-loop slack trades: free and colliding motions without a witness just below the margin.
  long free_in[4] = {0, 0, 0, 0}, colliding_in[4] = {0, 0, 0, 0};
  for (const auto& s : scenes)
    for (const auto& m : s.motions) {
      if (m.witness <= margin) continue;
      const double below = margin - m.predicted_culled;  // >= 0 for a prediction at or below the margin
      if (!(below >= 0) || below >= 0.01) continue;
      const int band = std::min(3, static_cast<int>(below / 0.0025));
      (m.free ? free_in : colliding_in)[3 - band]++;
    }
  std::printf("motions without a witness predicted at most 10 mm below the margin, free / in collision per 2.5 mm band "
              "(margin - 10 mm .. margin): %ld / %ld, %ld / %ld, %ld / %ld, %ld / %ld\n",
              free_in[0], colliding_in[0], free_in[1], colliding_in[1], free_in[2], colliding_in[2], free_in[3], colliding_in[3]);
}

void endToEnd(const EndToEndOptions& options, ExactChecker& checker, Predictor& predictor, const SweptBound* bound,
              const CollisionWitness& witness, const std::vector<Motion>& motions, const PointCloud& cloud,
              uint64_t seed, EndToEnd& out) {
  GccOptions o;
  o.margin = options.margin;
  o.mode = options.mode;
  o.network = NetworkCallMode::PerMotion;
  o.bound = predictor.input_bound ? predictor.input_bound.get() : bound;
  o.input_bound = predictor.input_bound.get();
  o.cull_allowance = options.allowance;
  o.first_loop_slack = options.first_loop_slack;
  const size_t n = motions.size();
  std::vector<int> order(n);
  std::vector<Motion> ordered(n);
  std::mt19937_64 rng(seed);
  for (int r = 0; r < options.runs; ++r) {
    std::iota(order.begin(), order.end(), 0);
    std::shuffle(order.begin(), order.end(), rng);
    for (size_t i = 0; i < n; ++i) ordered[i] = motions[order[i]];
    auto t = std::chrono::steady_clock::now();
    Gcc0(checker, o).run(ordered);
    out.gcc0_ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t).count());
    std::vector<int> checked;
    std::optional<int> plain;  // what GCC-NN without witnesses returned
    for (int k = 0; k < kEndToEndVariants; ++k) {
      const int lookahead = kEndToEndLookaheads[k % 3];
      o.lookahead = lookahead;
      o.witness = k >= 3 ? &witness : nullptr;
      GccNn gcc(checker, *predictor.evaluator, o);
      t = std::chrono::steady_clock::now();
      const GccOutcome g = gcc.run(ordered, cloud);
      out.nn_ms[k].push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t).count());
      out.nn_checks[k].push_back(g.network_checks);
      out.exact[k].push_back(g.exact_checks);
      out.witnessed[k].push_back(g.witnessed);
      if (lookahead == 1) checked = g.checked;
      else if (g.checked != checked)
        throw std::logic_error("end to end: a look-ahead changed GCC-NN's exact checks (it must not)");
      if (k == 0) plain = g.motion;
      if (k == 3) ++out.runs, out.other_motion += g.motion != plain;
    }
  }
}

void printEndToEnd(const EndToEnd& e2e, const EndToEndOptions& options, const std::string& evaluator) {
  const Summary g0 = summarize(e2e.gcc0_ms);
  std::printf("\nEnd to end (GccNn::run and Gcc0::run themselves, wall clock; %s exact checks; %d random orders per "
              "scene, %zu runs each; GCC-NN culled, settled at the first loop's threshold, first-loop slack %.1f mm; %s)\n",
              toString(options.mode), options.runs, e2e.gcc0_ms.size(), options.first_loop_slack * 1e3, evaluator.c_str());
  std::printf("| method | total time (ms) | # exact checks | # NN checks (rows) | # witnessed (no network) | speed-up over GCC0 |\n| --- | --- | --- | --- | --- | --- |\n");
  std::printf("| GCC0 | %s | | | | 1.00x |\n", g0.format(1).c_str());
  for (int k = 0; k < kEndToEndVariants; ++k) {
    const Summary t = summarize(e2e.nn_ms[k]);
    const int la = kEndToEndLookaheads[k % 3];
    std::printf("| GCC-NN%s, %d motion%s per settled call (GccOptions::lookahead %d%s) | %s | %s | %s | %s | %.2fx |\n",
                k >= 3 ? " with collision witnesses" : "", la, la == 1 ? "" : "s", la,
                la == GccOptions{}.lookahead ? ", the default" : "", t.format(1).c_str(),
                summarize(e2e.exact[k]).format(2).c_str(), summarize(e2e.nn_checks[k]).format(2).c_str(),
                summarize(e2e.witnessed[k]).format(2).c_str(), g0.mean / std::max(1e-12, t.mean));
  }
  std::printf("With collision witnesses GCC-NN returned another motion than without them in %ld of %ld runs (a "
              "witnessed motion collides, so only one free at the exact checker's steps and in collision between "
              "them could be returned without them and not with them).\n", e2e.other_motion, e2e.runs);
}

}  // namespace swept::bench
