// FK per configuration and path construction per motion for the KR6: these sit inside every
// ground-truth label, exact check and spline, so their cost bounds everything above them.
#include <random>

#include <benchmark/benchmark.h>

#include "swept/kinematics.hpp"
#include "swept/motion.hpp"

namespace {

const swept::RobotModel& kr6() {
  static const swept::RobotModel model =
      swept::RobotModel::fromUrdfFile(SWEPT_ASSETS_DIR "/robots/kr6r900/kr6r900.urdf");
  return model;
}

Eigen::VectorXd randomQ(std::mt19937_64& rng) {
  const auto& m = kr6();
  Eigen::VectorXd q(m.dof());
  for (int i = 0; i < m.dof(); ++i) {
    q[i] = std::uniform_real_distribution<double>(m.samplingLower()[i], m.samplingUpper()[i])(rng);
  }
  return q;
}

void BM_ForwardKinematics(benchmark::State& state) {
  std::mt19937_64 rng(1);
  swept::FkWorkspace ws(kr6());
  const Eigen::VectorXd q = randomQ(rng);
  for (auto _ : state) {
    swept::forwardKinematics(kr6(), ws, q);
    benchmark::DoNotOptimize(ws.X_WL.back());
  }
}
BENCHMARK(BM_ForwardKinematics);

void BM_LinearPath200(benchmark::State& state) {
  std::mt19937_64 rng(2);
  const swept::LinearMotion m{randomQ(rng), randomQ(rng)};
  for (auto _ : state) benchmark::DoNotOptimize(swept::Path::make(kr6(), m).discretize(200));
}
BENCHMARK(BM_LinearPath200);

void BM_SplinePath(benchmark::State& state) {
  // A short feasible spline: the arm's home pose to a nearby pose (IK at every 5 mm step).
  Eigen::VectorXd q0(6), q1(6);
  q0 << 0.0, -1.2, 1.6, 0.0, 0.9, 0.0;
  q1 << 0.4, -1.0, 1.3, 0.2, 0.8, 0.3;
  const swept::SplineMotion m{q0, q1};
  int steps = 0;
  for (auto _ : state) {
    const auto path = swept::Path::make(kr6(), m);
    steps = path.steps();
    benchmark::DoNotOptimize(path.knots().data());
  }
  state.counters["steps"] = steps;
}
BENCHMARK(BM_SplinePath)->Unit(benchmark::kMicrosecond);

}  // namespace
