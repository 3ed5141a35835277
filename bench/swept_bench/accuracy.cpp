// swept-bench accuracy: the paper's Table II (MAE of the predicted signed distance on the test
// split, per model and motion type) for whatever models are given, plus collision classification
// at a margin on the same points, measured here with the CpuEvaluator.
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <map>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "accuracy_metrics.hpp"
#include "commands.hpp"
#include "dataset.hpp"
#include "experiment.hpp"
#include "generator.hpp"
#include "swept/cpu_evaluator.hpp"
#include "swept/swept_bound.hpp"

namespace swept::bench {

namespace {

struct AccuracyArgs {
  std::vector<std::string> models;
  std::string linear_data, spline_data;
  double margin = 0.005;
  bool bf16 = false;
  int threads = 0;
  int64_t max_motions = 0;
  std::vector<std::string> robots;  ///< URDFs for bound-input models, matched by urdf hash
  std::vector<std::string> package_path;
};

struct ModelResult {
  std::string name, motion_type;
  ErrorStats errors;
  MarginCounts per_point, per_motion;
};

ModelResult evaluateModel(const AccuracyArgs& a, const std::string& file) {
  Network net = Network::load(file);
  // A copy: `net` is moved into the evaluator below, and a bound-input SPLINE model needs its type after that.
  const std::string type = net.info.motion_type;
  const std::string& dir = type == "linear" ? a.linear_data : type == "spline" ? a.spline_data : std::string();
  if (dir.empty()) {
    throw std::invalid_argument("--model " + file + " was trained on " + type + " motions: give --" + type +
                                "-data DIR (its test split is evaluated)");
  }
  const gen::DatasetManifest manifest = gen::readManifest(dir);
  if (manifest.motion_type != type) {
    throw std::invalid_argument("--" + type + "-data " + dir + " holds " + manifest.motion_type + " motions, expected " + type);
  }
  try {
    net.requireCompatible(manifest.robot_hash, manifest.motion_type);
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument("--model " + file + " refused for dataset " + dir + " (robot '" + manifest.robot + "'): " + e.what());
  }
  if (net.dof != manifest.dof) {
    throw std::invalid_argument("--model " + file + ": expected dof " + std::to_string(manifest.dof) + " as the dataset, got " +
                                std::to_string(net.dof));
  }
  ModelResult r;
  r.motion_type = type;
  r.name = std::filesystem::path(file).stem().string() + " (" + std::to_string(net.blocks) + "x" + std::to_string(net.width) +
           (net.info.fp16_weights ? ", fp16 weights" : "") + (a.bf16 ? ", bf16" : "") + ")";
  const int dof = net.dof;
  // A bound-input network needs its robot: each test motion's bound is prepared as the evaluators
  // prepare it (SweptBound::forNetwork on the motion's path).
  std::unique_ptr<RobotModel> robot;
  std::unique_ptr<SweptBound> bound;
  if (net.bound_input) {
    for (const std::string& urdf : a.robots) {
      auto m = std::make_unique<RobotModel>(gen::loadRobot(urdf, a.package_path));
      if (m->urdfHash() == manifest.robot_hash) {
        robot = std::move(m);
        break;
      }
    }
    if (!robot) {
      throw std::invalid_argument("--model " + file + " takes the swept-sphere bound as an input: give --robot URDF of " +
                                  manifest.robot + " (urdf hash " + manifest.robot_hash + ")");
    }
    bound = std::make_unique<SweptBound>(SweptBound::forNetwork(*robot, *net.bound_input));
  }
  CpuEvaluator evaluator(std::move(net), a.bf16 ? CpuEvaluator::Precision::Bf16 : CpuEvaluator::Precision::Fp32, a.threads);

  int64_t total = 0;
  for (const auto& s : manifest.shards)
    if (s.split == "test") total += s.motions;
  if (a.max_motions > 0) total = std::min(total, a.max_motions);
  if (total == 0) throw std::invalid_argument(dir + ": the dataset has no test split");

  AccuracyAccumulator acc(a.margin);
  const auto start = std::chrono::steady_clock::now();
  EvaluateOptions all{.all_distances = true};
  std::vector<SweptBoundMotion> motion_bound;
  PointCloud points;
  MotionBatch motion(1, 2 * dof);
  std::vector<float> labels;
  for (const auto& s : manifest.shards) {
    if (s.split != "test" || acc.motions() >= total) continue;
    const gen::ShardData shard = gen::readShard(manifest, s);
    // The points of each motion (stored grouped, but not assumed to be).
    std::vector<std::vector<int64_t>> of_motion(static_cast<size_t>(s.motions));
    for (int64_t i = 0; i < shard.pointCount(); ++i) of_motion[shard.motion[i]].push_back(i);
    for (int64_t m = 0; m < s.motions && acc.motions() < total; ++m) {
      const auto& rows = of_motion[static_cast<size_t>(m)];
      if (rows.empty()) continue;
      points.resize(static_cast<Eigen::Index>(rows.size()), 3);
      labels.resize(rows.size());
      for (size_t r = 0; r < rows.size(); ++r) {
        for (int c = 0; c < 3; ++c) points(static_cast<Eigen::Index>(r), c) = shard.points[rows[r] * 3 + c];
        labels[r] = shard.distance[rows[r]];
      }
      for (int c = 0; c < 2 * dof; ++c) motion(0, c) = shard.motions[m * 2 * dof + c];
      if (bound) {
        const Eigen::VectorXd q0 = motion.row(0).head(dof).transpose().cast<double>();
        const Eigen::VectorXd q1 = motion.row(0).tail(dof).transpose().cast<double>();
        motion_bound = bound->prepareRows({type == "spline" ? Motion(SplineMotion{q0, q1}) : Motion(LinearMotion{q0, q1})});
        all.bounds = &motion_bound;
      }
      const EvaluateResult result = evaluator.evaluate(points, motion, all);
      acc.addMotion(result.all.data(), labels.data(), static_cast<int64_t>(rows.size()));
      progress("accuracy " + r.name + " test motions", static_cast<int>(acc.motions()), static_cast<int>(total),
               std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
    }
  }
  std::fprintf(stderr, "\n");
  r.errors = acc.errors();
  r.per_point = acc.perPoint();
  r.per_motion = acc.perMotion();
  return r;
}

std::string maeCell(const ModelResult* r) {
  if (!r) return "- | -";
  char text[96];
  std::snprintf(text, sizeof text, "%.2f +- %.2f | %.2f", r->errors.mean * 1e3, r->errors.std * 1e3, r->errors.p99 * 1e3);
  return text;
}

void runAccuracy(const AccuracyArgs& a) {
  if (a.models.empty()) throw std::invalid_argument("expected at least one --model FILE");
  std::vector<ModelResult> results;
  for (const auto& file : a.models) results.push_back(evaluateModel(a, file));

  std::printf("\nTable II: mean absolute error of the predicted signed distance on the test split (mm)\n");
  std::printf("| model | LINEAR MAE mean +- std | LINEAR p99 | SPLINE MAE mean +- std | SPLINE p99 | test points |\n");
  std::printf("| --- | --- | --- | --- | --- | --- |\n");
  for (const auto& r : results) {
    const bool linear = r.motion_type == "linear";
    std::printf("| %s | %s | %s | %lld |\n", r.name.c_str(), maeCell(linear ? &r : nullptr).c_str(),
                maeCell(linear ? nullptr : &r).c_str(), static_cast<long long>(r.errors.count));
  }
  // The paper's Table II (its own dataset of 20,000 motions, ~4,500 points each; no p99 given).
  std::printf("| paper 5x512 | 4.38 +- 5.67 | - | 4.32 +- 5.55 | - | |\n");
  std::printf("| paper 11x512 | 3.45 +- 4.71 | - | 3.32 +- 4.49 | - | |\n");
  std::printf("| paper 11x1024 | 3.08 +- 4.27 | - | 3.11 +- 4.28 | - | |\n");

  std::printf("\nClassification at a %.1f mm margin on the test split (positive = collision, distance <= margin; "
              "rates are fractions of all, so accuracy + FP + FN = 100 %%)\n", a.margin * 1e3);
  std::printf("| model | per | count | labelled free | accuracy | false positives | false negatives |\n");
  std::printf("| --- | --- | --- | --- | --- | --- | --- |\n");
  for (const auto& r : results) {
    for (int k = 0; k < 2; ++k) {
      const MarginCounts& c = k == 0 ? r.per_motion : r.per_point;
      std::printf("| %s | %s | %lld | %lld (%.1f %%) | %.1f %% | %.1f %% | %.1f %% |\n", r.name.c_str(),
                  k == 0 ? "motion" : "point", static_cast<long long>(c.total), static_cast<long long>(c.labelledFree()),
                  c.total ? 100.0 * c.labelledFree() / c.total : 0.0, 100 * c.accuracy(),
                  100 * c.falsePositiveRate(), 100 * c.falseNegativeRate());
    }
  }
  std::printf("| paper 5x512 16 bit (box world, 10,000 motions, not a test split) | motion | 10000 | 2520 (25.2 %%) | 93.1 %% | 6.3 %% | 0.6 %% |\n");
  std::printf("\nper motion: the minimum predicted distance over the motion's test points against the minimum label. "
              "The dataset samples points inside every swept volume (surface Gaussians), so every motion is labelled "
              "a collision and only false negatives can occur per motion; the per-point rows are the informative ones. "
              "Box-world classification (free motions among obstacles) is swept-bench boxworld.\n");
}

}  // namespace

void addAccuracyCommand(CLI::App& app) {
  auto args = std::make_shared<AccuracyArgs>();
  CLI::App* cmd = app.add_subcommand("accuracy", "the paper's Table II (test-split MAE) and classification at a margin");
  cmd->add_option("--model", args->models, "network file (.safetensors); repeat for several")->required();
  cmd->add_option("--linear-data", args->linear_data, "swept-gen dataset of linear motions (for the linear models)");
  cmd->add_option("--spline-data", args->spline_data, "swept-gen dataset of spline motions (for the spline models)");
  cmd->add_option("--margin", args->margin, "classification margin (m)")->capture_default_str()->check(CLI::NonNegativeNumber);
  cmd->add_flag("--bf16", args->bf16, "evaluate in bf16 (oneDNN, CPUs with AVX512_BF16)");
  cmd->add_option("--threads", args->threads, "evaluator threads (0: all cores)")->capture_default_str();
  cmd->add_option("--max-motions", args->max_motions, "evaluate only the first N test motions (0: all)")->capture_default_str();
  cmd->add_option("--robot", args->robots,
                  "URDF of a dataset's robot, for models that take the swept-sphere bound as an input (repeatable; "
                  "matched by urdf hash)");
  cmd->add_option("--package-path", args->package_path, "folder searched for package:// meshes (repeatable)");
  cmd->callback([args] { runAccuracy(*args); });
}

}  // namespace swept::bench
