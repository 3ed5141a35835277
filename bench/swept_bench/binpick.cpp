// swept-bench binpick: the paper's bin-picking experiment (section VI-D, Table V) on synthetic
// scenes (the paper's are proprietary): into the bin and out of it, Gcc0 against GccNn.
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <memory>

#include "commands.hpp"
#include "experiment.hpp"
#include "generator.hpp"
#include "swept/bin_picking.hpp"

namespace swept::bench {

namespace {

struct BinPickArgs {
  std::string robot = SWEPT_ASSETS_DIR "/robots/kr6r900/kr6r900_gripper.urdf";
  std::vector<std::string> package_path;
  std::string model;
  bool oracle = false;
  int scenes = 22;
  int permutations = 1000;
  double margin = 0.005;
  std::string mode = "discrete";
  bool convex = false;
  uint64_t seed = 1;
  PredictorOptions predictor;
  int single_calls = 10;
  bool cloud_truth = false;
  CullOptions cull = {.allowance = 0.196};
  int end_to_end = 20;
};

void runBinPick(const BinPickArgs& a) {
  using Clock = std::chrono::steady_clock;
  const RobotModel robot = gen::loadRobot(a.robot, a.package_path);
  const CheckMode mode = parseCheckMode(a.mode);
  Predictor predictor = makePredictor(a.model, a.oracle, robot, "spline", a.predictor);
  if (predictor.evaluator == nullptr && mode == CheckMode::Decision)
    throw std::invalid_argument("--oracle needs a mode that gives a clearance (discrete or certified), got decision");
  ExactCheckerOptions checker_options;
  checker_options.robot_geometry = a.convex ? CollisionVariant::Convex : CollisionVariant::Detailed;
  CullOptions cull = a.cull;
  resolveCullOptions(cull, predictor);
  const std::unique_ptr<SweptBound> bound = makeBound(robot, cull, &predictor);
  const float cap = static_cast<float>(a.margin + cull.allowance);
  const CollisionWitness witness = CollisionWitness::build(robot);
  std::printf("%s\n", witness.summary().c_str());
  // --cloud-truth prunes its ground-truth search with a bound: the culling one, or a default one.
  std::unique_ptr<SweptBound> own_bound;
  if (a.cloud_truth && !bound) own_bound = std::make_unique<SweptBound>(robot, SphereModel::build(robot, {}));
  const SweptBound* truth_bound = bound ? bound.get() : own_bound.get();

  std::vector<SceneRecord> into, out;
  // End to end (GccNn::run and Gcc0::run themselves), per direction, with an evaluator that settles.
  const bool run_e2e = a.end_to_end > 0 && predictor.evaluator && predictor.evaluator->settles() && bound;
  const EndToEndOptions e2e_options{a.margin, mode, cull.first_loop_slack, cull.allowance, a.end_to_end};
  EndToEnd e2e[2];
  std::string checker_description;
  long motions = 0, parts = 0, failures = 0;
  std::string first_failure;
  double exact_total = 0;
  const auto start = Clock::now();
  for (int s = 0; s < a.scenes; ++s) {
    const BinPicking bp = makeBinPicking(robot, a.seed + s);
    ExactChecker checker(robot, bp.scene, checker_options);
    checker_description = checker.describe();
    parts += bp.parts;
    for (int direction = 0; direction < 2; ++direction) {
      std::vector<Motion> set;
      for (const auto& g : bp.grasps) set.push_back(direction == 0 ? g.into_bin : g.out_of_bin);
      SceneRecord rec;
      rec.motions.resize(set.size());
      for (size_t m = 0; m < set.size(); ++m) {
        const ExactResult r = checker.check(set[m], mode, a.margin);
        rec.motions[m].free = r.free;
        rec.motions[m].clearance = r.clearance.value_or(std::numeric_limits<double>::quiet_NaN());
        rec.motions[m].exact_seconds = r.seconds;
        rec.motions[m].rows = 2;
        exact_total += r.seconds;
        failures += r.fcl_failures;
        if (r.fcl_failures > 0 && first_failure.empty()) first_failure = r.failure;
        const ExactResult dr = mode == CheckMode::Decision ? r : checker.check(set[m], CheckMode::Decision, a.margin);
        rec.motions[m].decision_free = dr.free;
        rec.motions[m].decision_seconds = dr.seconds;
        ++motions;
      }
      witnessScene(witness, bp.scene.points, set, a.margin, rec);
      predictSceneCulled(predictor, bound.get(), cap, bp.scene.points, set, rec, a.single_calls, a.margin,
                       cull.first_loop_slack);
      if (a.cloud_truth) cloudTruth(robot, *truth_bound, bp.scene.points, set, rec, a.predictor.threads);
      if (run_e2e)
        endToEnd(e2e_options, checker, predictor, bound.get(), witness, set, bp.scene.points,
                 a.seed * 104729 + 2 * static_cast<uint64_t>(s) + static_cast<uint64_t>(direction), e2e[direction]);
      (direction == 0 ? into : out).push_back(std::move(rec));
    }
    progress("binpick scenes", s + 1, a.scenes, std::chrono::duration<double>(Clock::now() - start).count());
  }

  std::printf("\nBin picking (paper section VI-D), synthetic: %d scenes, %.1f parts and %.1f grasps per scene on average, "
              "margin %.1f mm, seeds %llu..%llu\n", a.scenes, static_cast<double>(parts) / a.scenes,
              static_cast<double>(motions) / 2 / a.scenes, a.margin * 1e3, static_cast<unsigned long long>(a.seed),
              static_cast<unsigned long long>(a.seed + a.scenes - 1));
  std::printf("exact checker: %s mode, %s\n", toString(mode), checker_description.c_str());
  std::printf("  mean exact check %.2f ms per motion (paper: 28 +- 4 ms); %ld FCL queries threw and counted as contacts\n",
              exact_total / motions * 1e3, failures);
  if (!first_failure.empty()) std::fprintf(stderr, "first FCL failure, in full:\n%s\n", first_failure.c_str());
  std::printf("predictions: %s\n  %s\n", predictor.evaluator ? "network" : "oracle",
              predictor.description.c_str());
  const Classification ci = classify(into, a.margin), co = classify(out, a.margin);
  std::printf("colliding motions: into the bin %.0f %% (paper 82 %%), out of the bin %.0f %% (paper 81 %%)\n",
              100.0 * (ci.motions - ci.free) / std::max<long>(1, ci.motions),
              100.0 * (co.motions - co.free) / std::max<long>(1, co.motions));
  std::printf("network classification at the margin: into %.1f %% accurate (%.1f %% FN), out %.1f %% accurate (%.1f %% FN)\n",
              100.0 * (ci.true_pos + ci.true_neg) / std::max<long>(1, ci.motions), 100.0 * ci.false_neg / std::max<long>(1, ci.motions),
              100.0 * (co.true_pos + co.true_neg) / std::max<long>(1, co.motions), 100.0 * co.false_neg / std::max<long>(1, co.motions));

  if (a.cloud_truth) {
    std::printf("\ninto the bin:");
    printCloudTruth(into, a.margin, toString(mode));
    std::printf("\nout of the bin:");
    printCloudTruth(out, a.margin, toString(mode));
  }
  std::printf("\ninto the bin: ");
  printWitnessSummary(into, a.margin);
  std::printf("out of the bin: ");
  printWitnessSummary(out, a.margin);

  const ReplayStats si = replay(into, a.permutations, a.margin, a.seed * 104729 + 1);
  const ReplayStats so = replay(out, a.permutations, a.margin, a.seed * 104729 + 2);
  std::printf("\nTable V over %d permutations per scene (GCC-NN with one batch call per scene, as the paper predicts "
              "all motions in advance; per-motion calls in brackets)\n", a.permutations);
  std::printf("| | into: GCC0 | into: GCC-NN | out: GCC0 | out: GCC-NN |\n| --- | --- | --- | --- | --- |\n");
  std::printf("| total time (ms) | %s | %s [%s] | %s | %s [%s] |\n", summarize(si.gcc0_ms).format(1).c_str(),
              summarize(si.nn_batch_ms).format(1).c_str(), summarize(si.nn_per_motion_ms).format(1).c_str(),
              summarize(so.gcc0_ms).format(1).c_str(), summarize(so.nn_batch_ms).format(1).c_str(),
              summarize(so.nn_per_motion_ms).format(1).c_str());
  std::printf("| # exact checks | %s | %s | %s | %s |\n", summarize(si.gcc0_exact).format(2).c_str(),
              summarize(si.nn_exact).format(2).c_str(), summarize(so.gcc0_exact).format(2).c_str(),
              summarize(so.nn_exact).format(2).c_str());
  std::printf("| # NN checks (splines) | | %.1f [%s] | | %.1f [%s] |\n", 2.0 * ci.motions / std::max<size_t>(1, into.size()),
              summarize(si.nn_network_rows).format(1).c_str(), 2.0 * co.motions / std::max<size_t>(1, out.size()),
              summarize(so.nn_network_rows).format(1).c_str());
  std::printf("| speed-up of mean total time | | %.2fx | | %.2fx |\n",
              summarize(si.gcc0_ms).mean / std::max(1e-12, summarize(si.nn_batch_ms).mean),
              summarize(so.gcc0_ms).mean / std::max(1e-12, summarize(so.nn_batch_ms).mean));
  std::printf("| paper: total time (ms) | 190 +- 215 | 143 +- 188 | 194 +- 223 | 135 +- 185 |\n");
  std::printf("| paper: # exact checks | 6.90 +- 8.30 | 3.38 +- 7.32 | 7.2 +- 8.7 | 3.25 +- 7.3 |\n");
  std::printf("| paper: # NN checks | | 70.5 +- 13.0 | | 70.5 +- 13.0 |\n");
  std::printf("Times are composed per permutation from each motion's measured exact-check time and the measured "
              "network time of the scene, through the same Algorithm 1 code GccNn runs. The exact checker uses the "
              "detailed geometry unless --convex: the arm's convex variant hulls the open gripper fingers into one "
              "block that swallows the grasped part, so every grasp would collide; the detailed elements are all "
              "convex solids already (primitives and the convex palm).\n");

  for (int direction = 0; direction < 2; ++direction) {
    const auto& scenes = direction == 0 ? into : out;
    std::printf("\nTable V by method (issue 11), %s the bin, the same %d permutations per scene for every row; "
                "speed-up over GCC0 with the same exact-checker mode\n", direction == 0 ? "into" : "out of", a.permutations);
    printMethodTable(scenes, a.permutations, a.margin, a.seed * 104729 + 1 + direction, bound != nullptr, true);
    if (bound) printCullingSummary(scenes, a.margin, cap);
    if (run_e2e) {
      std::printf("\n%s the bin:", direction == 0 ? "Into" : "Out of");
      printEndToEnd(e2e[direction], e2e_options, predictor.evaluator->name());
    }
  }
}

}  // namespace

void addBinPickCommand(CLI::App& app) {
  auto args = std::make_shared<BinPickArgs>();
  CLI::App* cmd = app.add_subcommand("binpick", "the paper's bin-picking experiment (synthetic scenes): Table V");
  cmd->add_option("--robot", args->robot, "URDF of the arm with gripper (needs a tcp link)")->capture_default_str();
  cmd->add_option("--package-path", args->package_path, "folder searched for package:// meshes, before ROS_PACKAGE_PATH (repeatable)");
  cmd->add_option("--model", args->model, "trained network (.safetensors) for the arm with gripper, spline motions");
  cmd->add_flag("--oracle", args->oracle, "use the exact clearance as the prediction (the best case) instead of a network");
  cmd->add_option("--scenes", args->scenes, "scenes (the paper: 22)")->capture_default_str()->check(CLI::PositiveNumber);
  cmd->add_option("--permutations", args->permutations, "motion orders per scene (the paper: 1000)")->capture_default_str()->check(CLI::PositiveNumber);
  cmd->add_option("--margin", args->margin, "safety margin e (m)")->capture_default_str()->check(CLI::NonNegativeNumber);
  cmd->add_option("--mode", args->mode, "exact checker mode: discrete (the paper's), decision or certified")->capture_default_str();
  cmd->add_flag("--convex", args->convex, "check the robot's convex variant (one hull per link)");
  cmd->add_option("--seed", args->seed, "seed of the first scene; scene i uses seed + i")->capture_default_str();
  cmd->add_flag("--cloud-truth", args->cloud_truth,
                "also classify by the ground truth on the cloud (min over its points of the exact swept distance): "
                "what a perfect network of the camera's cloud would decide");
  addPredictorOptions(*cmd, args->predictor);
  addCullOptions(*cmd, args->cull, "195.5 mm, the p99 error of the first SPLINE model (assets/models/kr6r900_gripper_spline.md)");
  cmd->add_option("--end-to-end", args->end_to_end,
                  "random orders per scene and direction run through GccNn::run and Gcc0::run themselves (wall "
                  "clock, 0: none); needs a culled network on an evaluator that settles")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  cmd->callback([args] { runBinPick(*args); });
}

}  // namespace swept::bench
