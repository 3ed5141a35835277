// Ground-truth labelling throughput. Why it exists: swept-gen must label >= 45,000 points/s
// (10 KR6 LINEAR motions/s) on the 2-core machine; these benches say where the time goes.
//  - BM_GenerateMotion: one whole motion as swept-gen makes it (draw, sweep, surface mesh,
//    sampling at the paper's densities, labels); counters labels/s and motions/s; Threads(2) is
//    the generator's setting on this machine.
//  - BM_SweptSdfQuery: one label, for points drawn like the dataset's (uniform in the robot box,
//    on the swept surface, Gaussian around it).
//  - BM_SweptSdfQueryKind: the labels of BM_SweptSdfQuery split by the kind of point.
//  - BM_SweptSurface: the surface mesh alone at the generator's default grid.
//  - BM_MeshSdfQuery: one mesh element's exact distance, grid bound and seed bound alone.
// Configured with -DCMAKE_CXX_FLAGS=-DSWEPT_SDF_STATS (a build folder of its own), the query and
// surface benches also report the search's work per label or per surface: link evaluations,
// mesh grid bounds, exact mesh searches with their tree nodes and triangles, seed bounds.
// Each runs on the primitive KR6 (argument 0) and on kr6r900_mesh, the same arm as 36,000
// triangles (argument 1), side by side: mesh robots must label at primitive speed.
#include <random>

#include <benchmark/benchmark.h>

#include "generator.hpp"
#include "swept/mesh_io.hpp"
#include "swept/shape_sdf.hpp"
#include "swept/swept_surface.hpp"

namespace {

const swept::RobotModel& robot(int which) {
  static const swept::RobotModel primitive =
      swept::RobotModel::fromUrdfFile(SWEPT_ASSETS_DIR "/robots/kr6r900/kr6r900.urdf");
  static const swept::RobotModel mesh =
      swept::RobotModel::fromUrdfFile(SWEPT_ASSETS_DIR "/robots/kr6r900_mesh/kr6r900_mesh.urdf");
  return which == 0 ? primitive : mesh;
}

const swept::SweptSdf& robotSdf(int which) {
  static const swept::SweptSdf primitive(robot(0));
  static const swept::SweptSdf mesh(robot(1));
  return which == 0 ? primitive : mesh;
}

// The same box for both robots (the primitive KR6's), so that both label the same space.
swept::gen::SamplingOptions paperSampling() {
  static const Eigen::AlignedBox3d box = swept::gen::robotBox(robot(0));
  swept::gen::SamplingOptions s;
  s.box = box;
  return s;
}

void BM_GenerateMotion(benchmark::State& state) {
  const int which = static_cast<int>(state.range(0));
  const auto sampling = paperSampling();
  swept::SweptSdf::Sweep sweep;
  int64_t index = 1000 * state.thread_index();
  int64_t labels = 0;
  for (auto _ : state) {
    const auto m = swept::gen::generateMotion(robotSdf(which), swept::MotionType::Linear, sampling, 7, index++, sweep);
    labels += static_cast<int64_t>(m.distance.size());
  }
  state.counters["labels/s"] = benchmark::Counter(static_cast<double>(labels), benchmark::Counter::kIsRate);
  state.counters["motions/s"] = benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
  state.counters["labels/motion"] = static_cast<double>(labels) / static_cast<double>(state.iterations());
}
BENCHMARK(BM_GenerateMotion)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->Threads(1)->Threads(2)->UseRealTime()->MinTime(5.0);

void BM_SweptSdfQuery(benchmark::State& state) {
  // One motion's dataset points (all kinds, in their natural proportions), labelled in a loop.
  const int which = static_cast<int>(state.range(0));
  const auto sampling = paperSampling();
  swept::SweptSdf::Sweep sweep;
  const auto m = swept::gen::generateMotion(robotSdf(which), swept::MotionType::Linear, sampling, 7, 3, sweep);
  size_t i = 0;
  const size_t n = m.distance.size();
  for (auto _ : state) {
    const Eigen::Vector3d p(m.points[3 * i], m.points[3 * i + 1], m.points[3 * i + 2]);
    benchmark::DoNotOptimize(sweep.distance(p));
    i = (i + 1) % n;
  }
  state.counters["labels/s"] = benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_SweptSdfQuery)->Arg(0)->Arg(1)->Unit(benchmark::kMicrosecond);

#ifdef SWEPT_SDF_STATS
}  // namespace
namespace swept {
extern long g_link_evals, g_leaves, g_s_evals, g_nodes, g_decide_queries, g_decide_evals, g_value_queries;
extern long g_mesh_leaves, g_mesh_exact, g_mesh_bounded, g_mesh_tris, g_mesh_nodes, g_mesh_seed, g_mesh_seed_leaves;
}  // namespace swept
namespace {
#endif

// The search's work counters (compiled in with -DSWEPT_SDF_STATS only): one table, so that every
// counter reported is also reset.
#ifdef SWEPT_SDF_STATS
struct StatCounter {
  const char* name;
  long* value;
};
const StatCounter kStats[] = {
    {"link_evals", &swept::g_link_evals},   {"leaves", &swept::g_leaves},
    {"s_evals", &swept::g_s_evals},         {"mesh_exact", &swept::g_mesh_exact},
    {"mesh_bounded", &swept::g_mesh_bounded}, {"mesh_tris", &swept::g_mesh_tris},
    {"mesh_nodes", &swept::g_mesh_nodes},   {"mesh_leaves", &swept::g_mesh_leaves},   {"seed", &swept::g_mesh_seed},
    {"seed_leaves", &swept::g_mesh_seed_leaves}, {"decide", &swept::g_decide_queries},
    {"decide_evals", &swept::g_decide_evals}, {"values", &swept::g_value_queries},
};
#endif
void resetStats() {
#ifdef SWEPT_SDF_STATS
  for (const auto& c : kStats) *c.value = 0;
#endif
}
// Reports each counter per unit of `per` (labels, surfaces).
void reportStats([[maybe_unused]] benchmark::State& state, [[maybe_unused]] double per) {
#ifdef SWEPT_SDF_STATS
  for (const auto& c : kStats) state.counters[c.name] = static_cast<double>(*c.value) / per;
#endif
}

void BM_SweptSdfQueryKind(benchmark::State& state) {
  // The same labels split by the kind of point (0 uniform, 1 surface, 2 Gaussian, 3 segment):
  // which kinds cost what. Built with -DSWEPT_SDF_STATS it also counts the search's work per label.
  const int which = static_cast<int>(state.range(0));
  const int kind = static_cast<int>(state.range(1));
  const auto sampling = paperSampling();
  swept::SweptSdf::Sweep sweep;
  const auto m = swept::gen::generateMotion(robotSdf(which), swept::MotionType::Linear, sampling, 7, 3, sweep);
  const int64_t counts[4] = {m.uniform, m.surface, m.gaussian, m.segment};
  int64_t first = 0;
  for (int k = 0; k < kind; ++k) first += counts[k];
  const int64_t n = counts[kind];
  if (n == 0) {
    state.SkipWithError("no points of this kind");
    return;
  }
  resetStats();
  int64_t i = 0;
  for (auto _ : state) {
    const int64_t at = first + i;
    const Eigen::Vector3d p(m.points[3 * at], m.points[3 * at + 1], m.points[3 * at + 2]);
    benchmark::DoNotOptimize(sweep.distance(p));
    i = (i + 1) % n;
  }
  state.counters["points"] = static_cast<double>(n);
  reportStats(state, static_cast<double>(state.iterations()));
}
BENCHMARK(BM_SweptSdfQueryKind)->ArgsProduct({{0, 1}, {0, 1, 2, 3}})->Unit(benchmark::kMicrosecond);

void BM_SweptSurface(benchmark::State& state) {
  const int which = static_cast<int>(state.range(0));
  Eigen::VectorXd q0(6), q1(6);
  q0 << -0.8, -1.4, 1.8, 0.5, 0.9, -1.0;
  q1 << 0.6, -0.9, 1.2, -0.4, -0.6, 1.5;
  const auto sweep = robotSdf(which).prepare(swept::Path::make(robot(which), swept::LinearMotion{q0, q1}));
  const swept::gen::SamplingOptions s;
  resetStats();
  for (auto _ : state) {
    benchmark::DoNotOptimize(swept::sweptSurface(sweep, {.cell = s.surface_cell, .tolerance = s.surface_tolerance}));
  }
  reportStats(state, static_cast<double>(state.iterations()));
}
BENCHMARK(BM_SweptSurface)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);

void BM_MeshSdfQuery(benchmark::State& state) {
  // One mesh element's distance functions alone (kr6r900_mesh's forearm, 2,688 triangles), at
  // points near its surface (a vertex moved up to 2 cm along a random direction: where SweptSdf
  // needs exact values) and at points anywhere in a box 10 cm beyond the mesh's. Argument 0:
  // the exact signed distance; 1: the grid's lower bound; 2: the seed triangle's upper bound.
  const int what = static_cast<int>(state.range(0));
  const bool near = state.range(1) == 0;
  static const swept::MeshSdf mesh(swept::loadMesh(SWEPT_ASSETS_DIR "/robots/kr6r900_mesh/meshes/forearm.stl"));
  Eigen::AlignedBox3d box;
  for (const auto& v : mesh.mesh().vertices) box.extend(v);
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-1, 1), w(0, 1);
  std::vector<Eigen::Vector3d> points(4096);
  for (auto& p : points) {
    if (near) {
      const auto& vs = mesh.mesh().vertices;
      p = vs[rng() % vs.size()] + 0.02 * w(rng) * Eigen::Vector3d(u(rng), u(rng), u(rng)).normalized();
    } else {
      p = box.min() - Eigen::Vector3d::Constant(0.1) +
          (box.sizes() + Eigen::Vector3d::Constant(0.2)).cwiseProduct(Eigen::Vector3d(w(rng), w(rng), w(rng)));
    }
  }
  size_t i = 0;
  resetStats();
  for (auto _ : state) {
    const Eigen::Vector3d& p = points[i++ & 4095];
    benchmark::DoNotOptimize(what == 0 ? mesh.signedDistance(p) : what == 1 ? mesh.lowerBound(p) : mesh.seedBound(p));
  }
  reportStats(state, static_cast<double>(state.iterations()));
}
BENCHMARK(BM_MeshSdfQuery)->ArgsProduct({{0, 1, 2}, {0, 1}})->ArgNames({"fn", "far"})->Unit(benchmark::kNanosecond);

void BM_MeshSdfBuild(benchmark::State& state) {
  // What the grid costs: building every mesh's MeshSdf (tree, pseudonormals, lower-bound grid).
  for (auto _ : state) benchmark::DoNotOptimize(swept::SweptSdf(robot(1)));
}
BENCHMARK(BM_MeshSdfBuild)->Unit(benchmark::kMillisecond);

}  // namespace
