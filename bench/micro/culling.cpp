// What culling costs per motion in the box world (issue 11): the path, the bound's preparation
// (every link sub-step refined, or only those near the scene's cloud), the cloud's index, and the
// bound tests of a single-motion culling call. Why it exists: with a small network the bound, not
// the network, sets GCC-NN's time per motion on a CPU. The shipped bound-input network's bound
// (cell 70 mm, 100 mm sub-steps) at its culling cap (margin 5 mm + its p99, 37 mm).
#include <random>

#include <benchmark/benchmark.h>

#include "swept/bin_picking.hpp"
#include "swept/box_world.hpp"
#include "swept/collision_witness.hpp"
#include "swept/cpu_evaluator.hpp"
#include "swept/gcc_nn.hpp"
#include "swept/motion.hpp"
#include "swept/network.hpp"
#include "swept/swept_bound.hpp"

namespace {

constexpr float kCap = 0.042f;

const swept::RobotModel& kr6() {
  static const swept::RobotModel m = swept::RobotModel::fromUrdfFile(SWEPT_ASSETS_DIR "/robots/kr6r900/kr6r900.urdf");
  return m;
}

const swept::SweptBound& bound() {
  static const swept::SweptBound b(kr6(), swept::SphereModel::build(kr6(), {}), {});
  return b;
}

const swept::BoxWorld& world() {
  static const swept::BoxWorld w = swept::makeBoxWorld(kr6(), 1);
  return w;
}

const swept::CloudIndex& index() {
  static const swept::CloudIndex i = swept::CloudIndex::build(world().scene.points);
  return i;
}

// Cycles through the scene's motions so that every motion length is in the mean.
template <typename F>
void eachMotion(benchmark::State& state, F&& f) {
  size_t k = 0;
  for (auto _ : state) {
    f(world().motions[k]);
    k = (k + 1) % world().motions.size();
  }
}

void BM_BoundPath(benchmark::State& state) {
  eachMotion(state, [](const swept::Motion& m) { benchmark::DoNotOptimize(swept::Path::tryMake(kr6(), m)); });
}
BENCHMARK(BM_BoundPath)->Unit(benchmark::kMicrosecond);

void BM_BoundPrepare(benchmark::State& state) {
  const bool near = state.range(0) != 0;
  int64_t refined = 0, all = 0;
  eachMotion(state, [&](const swept::Motion& m) {
    const auto b = bound().prepareRows({m}, {}, near ? &index() : nullptr, kCap);
    refined += b[0].refined;
    all += static_cast<int64_t>(b[0].links) * b[0].substeps;
  });
  state.counters["refined_share"] = all ? static_cast<double>(refined) / all : 0;
  state.SetLabel(near ? "near the cloud" : "every link sub-step");
}
BENCHMARK(BM_BoundPrepare)->Arg(0)->Arg(1)->Unit(benchmark::kMicrosecond);

// The part of a preparation that refines nothing (a cloud out of reach): the path, forward
// kinematics, link capsules and nodes, what every bound costs before any sphere is placed.
void BM_BoundPrepareNothingRefined(benchmark::State& state) {
  swept::PointCloud far(1, 3);
  far << 10.0f, 10.0f, 10.0f;
  const swept::CloudIndex far_index = swept::CloudIndex::build(far);
  eachMotion(state, [&](const swept::Motion& m) { benchmark::DoNotOptimize(bound().prepareRows({m}, {}, &far_index, kCap)); });
}
BENCHMARK(BM_BoundPrepareNothingRefined)->Unit(benchmark::kMicrosecond);

void BM_CloudIndex(benchmark::State& state) {
  for (auto _ : state) benchmark::DoNotOptimize(swept::CloudIndex::build(world().scene.points));
  state.counters["cells"] = index().cells();
  state.counters["points"] = static_cast<double>(index().points());
}
BENCHMARK(BM_CloudIndex)->Unit(benchmark::kMicrosecond);

// The culling test of one motion: every point (0) or far cells first (1), one thread.
void BM_BoundTests(benchmark::State& state) {
  const bool cells = state.range(0) != 0;
  std::vector<swept::SweptBoundMotion> bounds;
  for (const auto& m : world().motions) bounds.push_back(bound().prepareRows({m}, {}, &index(), kCap)[0]);
  const swept::PointCloud& cloud = world().scene.points;
  std::vector<int32_t> out;
  size_t k = 0;
  int64_t kept = 0;
  for (auto _ : state) {
    const auto& b = bounds[k];
    k = (k + 1) % bounds.size();
    if (cells) {
      out.clear();
      swept::SweptBound::cullCells(b, cloud, index(), 0, index().cells(), kCap, out);
      kept += static_cast<int64_t>(out.size());
      continue;
    }
    for (Eigen::Index i = 0; i < cloud.rows(); ++i) kept += !swept::SweptBound::beyond(b, &cloud(i, 0), kCap);
  }
  benchmark::DoNotOptimize(kept);
  state.SetLabel(cells ? "cell by cell (cullCells)" : "every point (beyond)");
}
BENCHMARK(BM_BoundTests)->Arg(0)->Arg(1)->Unit(benchmark::kMicrosecond);

// The whole single-motion culling call of GCC-NN's first loop (GccNn with NetworkCallMode::PerMotion):
// the shipped bound-input model, its own bound prepared near the cloud, then one evaluator call on
// the motion's row, CPU bf16 where the CPU has it. Args: evaluator threads, cloud index cell (mm; 0:
// the default), settling: 0 none, 1 at the 5 mm margin (EvaluateOptions::settle_below), 2 the
// settling path at a value no prediction reaches (a full answer: what the path costs without the
// early stop; 2026-12-19 it was as fast as 0, so the gain of 1 is the stop itself). GCC-NN beats GCC0
// in the box world only when this stays well under an exact check of a colliding motion.
void BM_CulledSingleMotionCall(benchmark::State& state) {
  static swept::Network net = swept::Network::load(SWEPT_ASSETS_DIR "/models/kr6r900_linear_bound.safetensors");
  static const swept::SweptBound net_bound = swept::SweptBound::forNetwork(kr6(), *net.bound_input);
  const auto precision =
      swept::CpuEvaluator::bf16Supported() ? swept::CpuEvaluator::Precision::Bf16 : swept::CpuEvaluator::Precision::Fp32;
  swept::CpuEvaluator evaluator(net, precision, static_cast<int>(state.range(0)));
  const swept::PointCloud& cloud = world().scene.points;
  std::vector<std::vector<swept::Motion>> one;
  std::vector<swept::MotionBatch> rows;
  for (const auto& m : world().motions) {
    one.push_back({m});
    std::vector<int> owner;
    rows.push_back(swept::networkRows(one.back(), owner));
  }
  const double cell = state.range(1) ? state.range(1) * 1e-3 : swept::CloudIndex::kDefaultCell;
  const swept::CloudIndex idx = swept::CloudIndex::build(cloud, cell);
  size_t k = 0;
  int64_t pairs = 0;
  for (auto _ : state) {
    // As GccNn: a settled call's bound is refined on demand, cell by cell.
    const auto b = net_bound.prepareRows(one[k], {}, &idx, kCap,
                                         state.range(2) ? swept::SweptBound::Refinement::OnDemand
                                                        : swept::SweptBound::Refinement::Eager);
    swept::EvaluateOptions o;
    o.bounds = &b;
    o.cap = kCap;
    o.cloud_index = &idx;
    if (state.range(2) == 1) o.settle_below = 0.005f;  // GCC-NN's first loop: only "<= margin?" matters
    if (state.range(2) == 2) o.settle_below = -1e30f;  // the settling path, never settled: a full answer
    pairs += evaluator.evaluate(cloud, rows[k], o).network_pairs;
    k = (k + 1) % one.size();
  }
  state.counters["pairs"] = benchmark::Counter(static_cast<double>(pairs), benchmark::Counter::kAvgIterations);
}
BENCHMARK(BM_CulledSingleMotionCall)->Args({1, 0, 0})->Args({2, 0, 0})->Args({1, 0, 1})->Args({2, 0, 1})->Args({1, 0, 2})->Unit(benchmark::kMicrosecond);

}  // namespace

namespace {

// GCC-NN's first loop with look-ahead: the next `motions` of the order in one settled call (the
// evaluator runs a settled call's motions in parallel, one per thread). Args: motions per call,
// evaluator threads. Time per call; per motion is the time divided by the first argument.
void BM_SettledLookAheadCall(benchmark::State& state) {
  static swept::Network net = swept::Network::load(SWEPT_ASSETS_DIR "/models/kr6r900_linear_bound.safetensors");
  static const swept::SweptBound net_bound = swept::SweptBound::forNetwork(kr6(), *net.bound_input);
  const auto precision =
      swept::CpuEvaluator::bf16Supported() ? swept::CpuEvaluator::Precision::Bf16 : swept::CpuEvaluator::Precision::Fp32;
  swept::CpuEvaluator evaluator(net, precision, static_cast<int>(state.range(1)));
  const swept::PointCloud& cloud = world().scene.points;
  const size_t per_call = static_cast<size_t>(state.range(0));
  std::vector<std::vector<swept::Motion>> calls;
  std::vector<swept::MotionBatch> rows;
  for (size_t k = 0; k + per_call <= world().motions.size(); k += per_call) {
    calls.emplace_back(world().motions.begin() + static_cast<std::ptrdiff_t>(k),
                       world().motions.begin() + static_cast<std::ptrdiff_t>(k + per_call));
    std::vector<int> owner;
    rows.push_back(swept::networkRows(calls.back(), owner));
  }
  size_t k = 0;
  for (auto _ : state) {
    const auto b = net_bound.prepareRows(calls[k], {}, &index(), kCap, swept::SweptBound::Refinement::OnDemand);
    swept::EvaluateOptions o;
    o.bounds = &b;
    o.cap = kCap;
    o.cloud_index = &index();
    o.settle_below = 0.005f;
    benchmark::DoNotOptimize(evaluator.evaluate(cloud, rows[k], o));
    k = (k + 1) % calls.size();
  }
}
BENCHMARK(BM_SettledLookAheadCall)->Args({1, 1})->Args({1, 2})->Args({2, 1})->Args({2, 2})->Args({4, 2})->Unit(benchmark::kMicrosecond);

}  // namespace

namespace {

// The collision witness of one motion (swept/collision_witness.hpp: inner spheres at sampled times
// against the cloud's points bucketed in a grid, at the 5 mm margin), cycling through the scene's motions; and
// the grid's build, once per cloud. "witnessed" is the share of motions with a witness. Why it
// exists: a witness spares GCC-NN's first loop a network call only while it costs much less than one.
const swept::CollisionWitness& witness() {
  static const swept::CollisionWitness w = swept::CollisionWitness::build(kr6());
  return w;
}

void BM_WitnessFind(benchmark::State& state) {
  const auto grid = witness().index(world().scene.points);
  const auto query = witness().query(0.005);
  swept::CollisionWitness::Workspace ws(kr6());
  int64_t found = 0;
  eachMotion(state, [&](const swept::Motion& m) { found += witness().find(m, grid, query, ws) <= 0.005f; });
  state.counters["witnessed"] = benchmark::Counter(static_cast<double>(found), benchmark::Counter::kAvgIterations);
}
BENCHMARK(BM_WitnessFind)->Unit(benchmark::kMicrosecond);

void BM_WitnessGrid(benchmark::State& state) {
  for (auto _ : state) benchmark::DoNotOptimize(witness().index(world().scene.points));
}
BENCHMARK(BM_WitnessGrid)->Unit(benchmark::kMicrosecond);

}  // namespace

namespace {

// Bin picking's settled single-motion call (GCC-NN's first loop there): the shipped SPLINE
// bound-input model of the arm with gripper, one composite motion (two spline rows) into (0) or out
// of (1) the bin, its bound prepared on demand near the 10,000-point cloud, settled at the first
// loop's threshold (margin 5 mm - slack 5 mm = 0), the evaluator on 2 threads (one per row). Why it
// exists: in bin picking GCC-NN calls the network on 2-4 motions per run against GCC0's 2.4 exact
// checks of 2-3 ms each, so this call must stay well under one. Args 2 and 3 time the bound's
// preparation alone (mostly the spline path: IK at every 5 mm knot).
void BM_BinPickSettledCall(benchmark::State& state) {
  static const swept::RobotModel robot =
      swept::RobotModel::fromUrdfFile(SWEPT_ASSETS_DIR "/robots/kr6r900/kr6r900_gripper.urdf");
  static swept::Network net = swept::Network::load(SWEPT_ASSETS_DIR "/models/kr6r900_gripper_spline_bound.safetensors");
  static const swept::SweptBound net_bound = swept::SweptBound::forNetwork(robot, *net.bound_input);
  static const swept::BinPicking bp = swept::makeBinPicking(robot, 1);
  const int direction = static_cast<int>(state.range(0) % 2);
  const bool prepare_only = state.range(0) >= 2;
  const auto precision =
      swept::CpuEvaluator::bf16Supported() ? swept::CpuEvaluator::Precision::Bf16 : swept::CpuEvaluator::Precision::Fp32;
  swept::CpuEvaluator evaluator(net, precision, 2);
  const swept::PointCloud& cloud = bp.scene.points;
  const swept::CloudIndex idx = swept::CloudIndex::build(cloud);
  std::vector<std::vector<swept::Motion>> one;
  std::vector<swept::MotionBatch> rows;
  for (const auto& g : bp.grasps) {
    one.push_back({direction == 0 ? g.into_bin : g.out_of_bin});
    std::vector<int> owner;
    rows.push_back(swept::networkRows(one.back(), owner));
  }
  const float cap = 0.005f + 0.0476f;  // swept-bench binpick's: margin + the model file's recorded p99
  size_t k = 0;
  for (auto _ : state) {
    const auto b = net_bound.prepareRows(one[k], {}, &idx, cap, swept::SweptBound::Refinement::OnDemand);
    if (!prepare_only) {
      swept::EvaluateOptions o;
      o.bounds = &b;
      o.cap = cap;
      o.cloud_index = &idx;
      o.settle_below = 0.0f;
      benchmark::DoNotOptimize(evaluator.evaluate(cloud, rows[k], o));
    }
    k = (k + 1) % one.size();
  }
  state.SetLabel(std::string(direction == 0 ? "into" : "out of") + (prepare_only ? ", prepare only" : ""));
}
BENCHMARK(BM_BinPickSettledCall)->Arg(0)->Arg(1)->Arg(2)->Arg(3)->Unit(benchmark::kMicrosecond);

}  // namespace
