// swept-bench boxworld: the paper's box-world experiment (section VI-C, Table IV), measured here.
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <memory>

#include "commands.hpp"
#include "experiment.hpp"
#include "generator.hpp"
#include "swept/box_world.hpp"

namespace swept::bench {

namespace {

struct BoxWorldArgs {
  std::string robot = SWEPT_ASSETS_DIR "/robots/kr6r900/kr6r900.urdf";
  std::vector<std::string> package_path;
  std::string model;
  bool oracle = false;
  int scenes = 100;
  int goals = 100;
  int permutations = 1000;
  double margin = 0.005;
  std::string mode = "discrete";
  bool convex = false;
  bool boxes_as_meshes = false;
  uint64_t seed = 1;
  PredictorOptions predictor;
  int single_calls = 10;
  std::string disagreements;
  int compare_modes = 0;
  bool cloud_truth = false;
  CullOptions cull;
  int end_to_end = 20;
};

// The three exact-checker modes on the same motions: cost, and whether they agree. A motion the
// discrete check calls free but the certified check does not collides (or comes within the margin)
// between the paper's 200 steps.
void compareModes(const BoxWorldArgs& a, const RobotModel& robot, const ExactCheckerOptions& options,
                  const BoxWorldOptions& world, std::ofstream& log) {
  struct Totals {
    double seconds = 0;
    long queries = 0, configurations = 0, free = 0;
  } t[3];
  long compared = 0, decision_disagrees = 0, between_steps = 0, undecided = 0;
  for (int s = 0; compared < a.compare_modes && s < a.scenes; ++s) {
    const BoxWorld w = makeBoxWorld(robot, a.seed + s, world);
    ExactChecker checker(robot, w.scene, options);
    for (size_t m = 0; m < w.motions.size() && compared < a.compare_modes; ++m, ++compared) {
      ExactResult r[3];
      for (int k = 0; k < 3; ++k) {
        r[k] = checker.check(w.motions[m], static_cast<CheckMode>(k), a.margin);
        t[k].seconds += r[k].seconds;
        t[k].queries += r[k].fcl_queries;
        t[k].configurations += r[k].configurations;
        t[k].free += r[k].free;
      }
      const std::string where = w.scene.description + ", motion " + std::to_string(m);
      if (r[1].free != r[0].free) {
        ++decision_disagrees;
        if (log.is_open()) log << checker.reproduction(w.motions[m], r[0].critical_s, where + ": decision disagrees with discrete") << "\n";
      }
      if (!r[2].decided) ++undecided;
      if (r[0].free && !r[2].free && r[2].decided) {
        ++between_steps;
        if (log.is_open()) log << checker.reproduction(w.motions[m], r[2].critical_s, where + ": violation between the discrete steps") << "\n";
      }
    }
  }
  std::printf("\nExact-checker modes on the first %ld motions (same checker, margin %.1f mm)\n", compared, a.margin * 1e3);
  std::printf("| mode | ms per motion | FCL queries per motion | configurations per motion | free |\n| --- | --- | --- | --- | --- |\n");
  for (int k = 0; k < 3; ++k)
    std::printf("| %s | %.2f | %.0f | %.1f | %ld |\n", toString(static_cast<CheckMode>(k)), t[k].seconds / compared * 1e3,
                static_cast<double>(t[k].queries) / compared, static_cast<double>(t[k].configurations) / compared, t[k].free);
  std::printf("decision disagrees with discrete: %ld; free at the discrete steps but not in continuous time: %ld; "
              "certified undecided (budget): %ld\n", decision_disagrees, between_steps, undecided);
}

void runBoxWorld(const BoxWorldArgs& a) {
  using Clock = std::chrono::steady_clock;
  const RobotModel robot = gen::loadRobot(a.robot, a.package_path);
  const CheckMode mode = parseCheckMode(a.mode);
  Predictor predictor = makePredictor(a.model, a.oracle, robot, "linear", a.predictor);
  if (predictor.evaluator == nullptr && mode == CheckMode::Decision)
    throw std::invalid_argument("--oracle needs a mode that gives a clearance (discrete or certified), got decision");
  BoxWorldOptions world;
  world.goals = a.goals;
  ExactCheckerOptions checker_options;
  checker_options.robot_geometry = a.convex ? CollisionVariant::Convex : CollisionVariant::Detailed;
  checker_options.boxes_as_meshes = a.boxes_as_meshes;
  std::ofstream log;
  if (!a.disagreements.empty()) log.open(a.disagreements);

  if (a.compare_modes > 0) compareModes(a, robot, checker_options, world, log);

  // Issue 11: the sphere cover and the swept bound in front of the network, unless --no-cull.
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

  std::vector<SceneRecord> scenes;
  EndToEnd e2e;
  // (Only with an evaluator that settles: GccNn's look-ahead applies to settled calls alone.)
  const bool run_e2e = a.end_to_end > 0 && predictor.evaluator && predictor.evaluator->settles() && bound;
  const EndToEndOptions e2e_options{a.margin, mode, cull.first_loop_slack, cull.allowance, a.end_to_end};
  std::string checker_description;
  long queries = 0, false_negatives_logged = 0, failures = 0;
  std::string first_failure;
  const auto start = Clock::now();
  for (int s = 0; s < a.scenes; ++s) {
    const BoxWorld w = makeBoxWorld(robot, a.seed + s, world);
    ExactChecker checker(robot, w.scene, checker_options);
    checker_description = checker.describe();
    SceneRecord rec;
    rec.motions.resize(w.motions.size());
    for (size_t m = 0; m < w.motions.size(); ++m) {
      const ExactResult r = checker.check(w.motions[m], mode, a.margin);
      auto& mr = rec.motions[m];
      mr.free = r.free;
      mr.clearance = r.clearance.value_or(std::numeric_limits<double>::quiet_NaN());
      mr.exact_seconds = r.seconds;
      queries += r.fcl_queries;
      failures += r.fcl_failures;
      if (r.fcl_failures > 0 && first_failure.empty()) first_failure = r.failure;
      const ExactResult dr = mode == CheckMode::Decision ? r : checker.check(w.motions[m], CheckMode::Decision, a.margin);
      mr.decision_free = dr.free;
      mr.decision_seconds = dr.seconds;
    }
    witnessScene(witness, w.scene.points, w.motions, a.margin, rec);
    predictSceneCulled(predictor, bound.get(), cap, w.scene.points, w.motions, rec, a.single_calls, a.margin,
                       cull.first_loop_slack);
    if (a.cloud_truth) cloudTruth(robot, *truth_bound, w.scene.points, w.motions, rec, a.predictor.threads);
    if (run_e2e) endToEnd(e2e_options, checker, predictor, bound.get(), witness, w.motions, w.scene.points, a.seed * 104729 + s, e2e);
    // A false negative (predicted free, not free) is the network's dangerous error: log it in full.
    for (size_t m = 0; m < w.motions.size(); ++m)
      if (rec.motions[m].predicted > a.margin && !rec.motions[m].free && log.is_open()) {
        const ExactResult r = checker.check(w.motions[m], CheckMode::Discrete, a.margin);
        log << checker.reproduction(w.motions[m], r.critical_s,
                                    w.scene.description + ", motion " + std::to_string(m) + ": predicted " +
                                        std::to_string(rec.motions[m].predicted) + " m, exact " +
                                        std::to_string(*r.clearance) + " m")
            << "\n";
        ++false_negatives_logged;
      }
    scenes.push_back(std::move(rec));
    progress("boxworld scenes", s + 1, a.scenes, std::chrono::duration<double>(Clock::now() - start).count());
  }

  const Classification c = classify(scenes, a.margin);
  const ReplayStats st = replay(scenes, a.permutations, a.margin, a.seed * 7919 + 1);
  double exact_total = 0, exact_free = 0, decision_total = 0, decision_free = 0;
  long free_motions = 0;
  for (const auto& s : scenes)
    for (const auto& m : s.motions) {
      exact_total += m.exact_seconds;
      decision_total += m.decision_seconds;
      if (m.free) exact_free += m.exact_seconds, decision_free += m.decision_seconds, ++free_motions;
    }
  const double pct = 100.0 / std::max<long>(1, c.motions);
  std::printf("\nBox world (paper section VI-C): %d scenes x %d motions, margin %.1f mm, seeds %llu..%llu\n", a.scenes,
              a.goals, a.margin * 1e3, static_cast<unsigned long long>(a.seed),
              static_cast<unsigned long long>(a.seed + a.scenes - 1));
  std::printf("exact checker: %s mode, %s\n", toString(mode), checker_description.c_str());
  std::printf("  mean exact check %.2f ms per motion, %.0f FCL queries per motion, %ld threw and counted as contacts\n",
              exact_total / c.motions * 1e3, static_cast<double>(queries) / c.motions, failures);
  // Every method exact-checks the motion it returns, so GCC0's cost over the check of a free motion
  // is the most any prediction can save (the speed-up it can reach).
  const long colliding = c.motions - free_motions;
  std::printf("  per motion, free / colliding: %.2f / %.2f ms in this mode, %.2f / %.2f ms in decision mode\n",
              exact_free / std::max(1L, free_motions) * 1e3, (exact_total - exact_free) / std::max(1L, colliding) * 1e3,
              decision_free / std::max(1L, free_motions) * 1e3,
              (decision_total - decision_free) / std::max(1L, colliding) * 1e3);
  if (!first_failure.empty()) std::fprintf(stderr, "first FCL failure, in full:\n%s\n", first_failure.c_str());
  std::printf("predictions: %s\n", predictor.evaluator ? "network" : "oracle");
  std::printf("  %s\n", predictor.description.c_str());
  if (predictor.evaluator) {
    double batch = 0, single = 0;
    for (const auto& s : scenes) {
      batch += s.network_batch_seconds;
      single += s.network_per_motion_seconds;
    }
    std::printf("  network: %.2f ms per scene (one call, %d motions), %.3f ms per single-motion call\n",
                batch / scenes.size() * 1e3, a.goals, single / scenes.size() * 1e3);
  }
  std::printf("\n| classification at %.0f mm (positive = predicted collision) | ours | paper |\n| --- | --- | --- |\n",
              a.margin * 1e3);
  std::printf("| collision-free motions | %.1f %% | 25.2 %% |\n", c.free * pct);
  std::printf("| accuracy | %.1f %% | 93.1 %% |\n", (c.true_pos + c.true_neg) * pct);
  std::printf("| false positives (predicted collision, free) | %.1f %% | 6.3 %% |\n", c.false_pos * pct);
  std::printf("| false negatives (predicted free, collides) | %.1f %% | 0.6 %% |\n", c.false_neg * pct);
  if (!a.disagreements.empty())
    std::printf("(%ld false negatives written in full to %s)\n", false_negatives_logged, a.disagreements.c_str());

  if (a.cloud_truth) printCloudTruth(scenes, a.margin, toString(mode));
  std::printf("\n");
  printWitnessSummary(scenes, a.margin);

  const Summary g0 = summarize(st.gcc0_ms), nb = summarize(st.nn_batch_ms), np = summarize(st.nn_per_motion_ms);
  std::printf("\nTable IV over %d permutations of the motion order per scene (%zu samples, %d in scenes with no free "
              "motion)\n", a.permutations, st.gcc0_ms.size(), st.none_free_samples);
  std::printf("| | GCC0 | GCC-NN, network per motion (paper's) | GCC-NN, one batch call | paper GCC0 | paper GCC-NN |\n");
  std::printf("| --- | --- | --- | --- | --- | --- |\n");
  std::printf("| total time (ms) | %s | %s | %s | 269 +- 286 | 136 +- 68 |\n", g0.format(1).c_str(), np.format(1).c_str(),
              nb.format(1).c_str());
  std::printf("| # exact checks | %s | %s | %s | 6.69 +- 11.98 | 2.00 +- 9.85 |\n", summarize(st.gcc0_exact).format(2).c_str(),
              summarize(st.nn_exact).format(2).c_str(), summarize(st.nn_exact).format(2).c_str());
  std::printf("| # NN checks | | %s | %d (1 call) | | 14.05 +- 24.20 |\n", summarize(st.nn_network_checks).format(2).c_str(),
              a.goals);
  std::printf("| speed-up of mean total time | | %.2fx | %.2fx | | 1.98x |\n", g0.mean / std::max(1e-12, np.mean),
              g0.mean / std::max(1e-12, nb.mean));
  std::printf("Times are composed per permutation from each motion's measured exact-check time and the measured "
              "network time of the scene (batch call, or the mean single-motion call times the motions predicted), "
              "through the same Algorithm 1 code GccNn runs.\n");

  std::printf("\nTable IV by method (issue 11), the same %d permutations per scene for every row; speed-up over GCC0 "
              "with the same exact-checker mode%s\n", a.permutations, bound ? "" : " (--no-cull: no culled or bound-only rows)");
  printMethodTable(scenes, a.permutations, a.margin, a.seed * 7919 + 1, bound != nullptr, true);
  if (bound) printCullingSummary(scenes, a.margin, cap);
  if (run_e2e) printEndToEnd(e2e, e2e_options, predictor.evaluator->name());
}

}  // namespace

void addBoxWorldCommand(CLI::App& app) {
  auto args = std::make_shared<BoxWorldArgs>();
  CLI::App* cmd = app.add_subcommand("boxworld", "the paper's box-world experiment: classification and Table IV");
  cmd->add_option("--robot", args->robot, "URDF of the arm")->capture_default_str();
  cmd->add_option("--package-path", args->package_path, "folder searched for package:// meshes, before ROS_PACKAGE_PATH (repeatable)");
  cmd->add_option("--model", args->model, "trained network (.safetensors) for the arm, linear motions");
  cmd->add_flag("--oracle", args->oracle, "use the exact clearance as the prediction (the best case) instead of a network");
  cmd->add_option("--scenes", args->scenes, "scenes (the paper: 100); fewer for a quick run")->capture_default_str()->check(CLI::PositiveNumber);
  cmd->add_option("--goals", args->goals, "goal configurations per scene (the paper: 100)")->capture_default_str()->check(CLI::PositiveNumber);
  cmd->add_option("--permutations", args->permutations, "motion orders per scene (the paper: 1000)")->capture_default_str()->check(CLI::PositiveNumber);
  cmd->add_option("--margin", args->margin, "safety margin e (m)")->capture_default_str()->check(CLI::NonNegativeNumber);
  cmd->add_option("--mode", args->mode, "exact checker mode: discrete (the paper's), decision or certified")->capture_default_str();
  cmd->add_flag("--convex", args->convex, "check the robot's convex variant instead of its detailed geometry");
  cmd->add_flag("--box-meshes", args->boxes_as_meshes, "boxes as triangle meshes as in the paper (surfaces) instead of solids");
  cmd->add_option("--seed", args->seed, "seed of the first scene; scene i uses seed + i")->capture_default_str();
  addPredictorOptions(*cmd, args->predictor);
  addCullOptions(*cmd, args->cull, "83.7 mm, the p99 error of the paper-architecture LINEAR model (assets/models/kr6r900_linear.md)");
  cmd->add_option("--disagreements", args->disagreements,
                  "write every false negative and every disagreement between modes as a paste-able reproduction");
  cmd->add_flag("--cloud-truth", args->cloud_truth,
                "also classify by the ground truth on the cloud (min over its points of the exact swept distance): "
                "the false negatives no network of this cloud can avoid");
  cmd->add_option("--end-to-end", args->end_to_end,
                  "random orders per scene on which GccNn::run and Gcc0::run are also timed end to end (0: none)")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--compare-modes", args->compare_modes,
                  "also run all three exact-checker modes on this many motions and compare them")->capture_default_str();
  cmd->callback([args] { runBoxWorld(*args); });
}

}  // namespace swept::bench
