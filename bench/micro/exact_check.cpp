// Exact-check time per motion in the paper's box world. Why it exists: mesh robots must be
// checked at primitive speed (issue 15: 350 ms per discrete motion against the KR6's 17 ms).
// Arguments: robot (0 the primitive KR6, 1 kr6r900_mesh, the same arm as 36,000 triangles, 2 the
// mesh robot without the convex broad phase: every element measured at every step) and
// mode (0 discrete, 1 decision). Both robots check the same scenes and motions (drawn for the
// primitive KR6, whose geometry holds the mesh robot's, so the start is free for both).
#include <algorithm>

#include <benchmark/benchmark.h>

#include "swept/box_world.hpp"
#include "swept/exact_checker.hpp"

namespace {

const swept::RobotModel& robot(int which) {
  static const swept::RobotModel primitive =
      swept::RobotModel::fromUrdfFile(SWEPT_ASSETS_DIR "/robots/kr6r900/kr6r900.urdf");
  static const swept::RobotModel mesh =
      swept::RobotModel::fromUrdfFile(SWEPT_ASSETS_DIR "/robots/kr6r900_mesh/kr6r900_mesh.urdf");
  return which == 0 ? primitive : mesh;
}

const std::vector<swept::BoxWorld>& worlds() {
  static const std::vector<swept::BoxWorld> w = [] {
    std::vector<swept::BoxWorld> out;
    swept::BoxWorldOptions options;
    options.goals = 20;
    for (uint64_t seed = 1; seed <= 3; ++seed) out.push_back(swept::makeBoxWorld(robot(0), seed, options));
    return out;
  }();
  return w;
}

void BM_ExactCheck(benchmark::State& state) {
  const int which = static_cast<int>(state.range(0));
  const auto mode = state.range(1) == 0 ? swept::CheckMode::Discrete : swept::CheckMode::Decision;
  std::vector<swept::ExactChecker> checkers;
  swept::ExactCheckerOptions options;
  options.convex_broad_phase = which != 2;
  for (const auto& w : worlds()) checkers.emplace_back(robot(std::min(which, 1)), w.scene, options);
  size_t world = 0, motion = 0;
  int64_t free = 0;
  for (auto _ : state) {
    const auto r = checkers[world].check(worlds()[world].motions[motion], mode, 0.0);
    free += r.free;
    if (++motion == worlds()[world].motions.size()) {
      motion = 0;
      world = (world + 1) % worlds().size();
    }
  }
  state.counters["free_share"] = static_cast<double>(free) / static_cast<double>(state.iterations());
}
BENCHMARK(BM_ExactCheck)->ArgsProduct({{0, 1, 2}, {0, 1}})->ArgNames({"robot", "mode"})->Unit(benchmark::kMillisecond);

}  // namespace
