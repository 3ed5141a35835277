// CloudIndex and what culling builds on it (issue 11): a bound prepared near a cloud and the
// cell-by-cell culling test must give, for the cloud's own points, exactly (bit for bit) what the
// fully refined bound gives point by point, and stay a lower bound everywhere else; the CPU
// evaluator must answer the same with the index as without it. References: the plain per-point
// SweptBound::beyond / lowerBound on a bound prepared without a cloud (their own tests hold them
// against SweptSdf). Inputs: box-world scenes of the KR6 (fixed seeds, their linear motions), a
// bin-picking scene of the arm with gripper (composite splines), points uniform in the workspace
// (not in the cloud), caps from 5 mm to 0.3 m.
#include <cmath>
#include <cstdio>
#include <algorithm>
#include <map>
#include <numeric>
#include <random>

#include <gtest/gtest.h>

#include "swept/bin_picking.hpp"
#include "swept/box_world.hpp"
#include "swept/cpu_evaluator.hpp"
#include "swept/swept_bound.hpp"
#include "swept/swept_sdf.hpp"

namespace swept {
namespace {

const RobotModel& kr6() {
  static const auto m = RobotModel::fromUrdfFile(SWEPT_ASSETS_DIR "/robots/kr6r900/kr6r900.urdf");
  return m;
}

const SweptBound& kr6Bound() {
  static const SweptBound b(kr6(), SphereModel::build(kr6()));
  return b;
}

const BoxWorld& world(uint64_t seed) {
  static std::map<uint64_t, BoxWorld> worlds;
  auto it = worlds.find(seed);
  if (it == worlds.end()) {
    BoxWorldOptions o;
    o.goals = 12;
    it = worlds.emplace(seed, makeBoxWorld(kr6(), seed, o)).first;
  }
  return it->second;
}

// The bound input of the shipped LINEAR model (cell 70 mm, 100 mm sub-steps), clamp 0.6 m.
BoundInput shippedLikeBoundInput() {
  BoundInput bi;
  bi.sphere_cell = 0.07;
  bi.max_step = 0.1;
  bi.chunk = 8;
  bi.clamp = 0.6;
  return bi;
}

// A box world's linear motions as network rows (q0, q1).
MotionBatch linearRows(const BoxWorld& w) {
  MotionBatch rows(static_cast<Eigen::Index>(w.motions.size()), 12);
  for (size_t k = 0; k < w.motions.size(); ++k) {
    const auto& m = std::get<LinearMotion>(w.motions[k]);
    rows.row(static_cast<Eigen::Index>(k)) << m.q0.cast<float>().transpose(), m.q1.cast<float>().transpose();
  }
  return rows;
}

PointCloud uniformPoints(int n, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<float> u(-1.3f, 1.3f);
  PointCloud p(n, 3);
  for (int i = 0; i < n; ++i) p.row(i) << u(rng), u(rng), 0.6f + u(rng);
  return p;
}

TEST(CloudIndex, EveryPointLiesInItsCellsBall) {
  for (const double cell : {0.02, CloudIndex::kDefaultCell, 0.3}) {
    const PointCloud cloud = uniformPoints(3000, 1);
    const CloudIndex index = CloudIndex::build(cloud, cell);
    ASSERT_EQ(index.points(), cloud.rows());
    std::vector<int> seen(cloud.rows(), 0);
    for (int c = 0; c < index.cells(); ++c) {
      ASSERT_LT(index.cellBegin(c), index.cellBegin(c + 1)) << "an occupied cell holds a point";
      for (int32_t j = index.cellBegin(c); j < index.cellBegin(c + 1); ++j) {
        const int32_t i = index.order()[j];
        if (j > index.cellBegin(c)) {
          EXPECT_LT(index.order()[j - 1], i) << "ascending within a cell";
        }
        ++seen[i];
        EXPECT_EQ(index.cellOf(i), c);
        const float* b = index.ball(c);
        const Eigen::Vector3f centre(b[0], b[1], b[2]);
        EXPECT_LE((cloud.row(i).transpose() - centre).norm(), b[3]) << "point " << i << " cell " << c;
        EXPECT_LE(b[3], cell * std::sqrt(3.0) / 2 + 1e-5) << "a ball is no larger than its cell";
      }
    }
    for (int i = 0; i < cloud.rows(); ++i) EXPECT_EQ(seen[i], 1) << "point " << i;
    EXPECT_TRUE(index.describes(cloud));
    PointCloud moved = cloud;
    moved(1234, 1) = std::nextafter(moved(1234, 1), 10.0f);
    EXPECT_FALSE(index.describes(moved)) << "one value one ulp off";
    EXPECT_FALSE(index.describes(cloud.topRows(2999)));
  }
}

TEST(CloudIndex, RejectsBadInput) {
  EXPECT_THROW(CloudIndex::build(PointCloud(0, 3)), std::invalid_argument);
  PointCloud bad = uniformPoints(10, 2);
  bad(3, 2) = std::nanf("");
  EXPECT_THROW(CloudIndex::build(bad), std::invalid_argument);
  for (const double cell : {0.0, -1.0, HUGE_VAL, std::nan("")})
    EXPECT_THROW(CloudIndex::build(uniformPoints(10, 3), cell), std::invalid_argument) << cell;
  // A cloud spread over kilometres gets a coarser cell rather than a huge grid.
  PointCloud wide = uniformPoints(100, 4);
  wide(0, 0) = 5000.0f;
  const CloudIndex index = CloudIndex::build(wide);
  EXPECT_GT(index.cell(), CloudIndex::kDefaultCell);
  EXPECT_TRUE(index.describes(wide));
}

TEST(CloudIndex, NearPreparationIsExactOnTheCloudAndALowerBoundElsewhere) {
  const PointCloud elsewhere = uniformPoints(150, 5);
  const SweptSdf sdf(kr6());
  long refined = 0, all = 0;
  for (const uint64_t seed : {1, 2}) {
    const BoxWorld& w = world(seed);
    const CloudIndex index = CloudIndex::build(w.scene.points);
    for (const float cap : {0.005f, 0.042f, 0.3f}) {
      const auto full = kr6Bound().prepareRows(w.motions);
      const auto near = kr6Bound().prepareRows(w.motions, {}, &index, cap);
      for (size_t k = 0; k < w.motions.size(); ++k) {
        refined += near[k].refined;
        all += static_cast<long>(near[k].links) * near[k].substeps;
        EXPECT_EQ(full[k].refined, full[k].links * full[k].substeps);
        for (Eigen::Index i = 0; i < w.scene.points.rows(); ++i) {
          const float* p = &w.scene.points(i, 0);
          for (const float at : {cap, cap / 2}) {
            ASSERT_EQ(SweptBound::lowerBound(near[k], p, at), SweptBound::lowerBound(full[k], p, at))
                << "seed " << seed << " motion " << k << " point " << i << " cap " << at;
            ASSERT_EQ(SweptBound::beyond(near[k], p, at), SweptBound::beyond(full[k], p, at));
          }
        }
        if (k >= 2) continue;
        // Off the cloud: still a lower bound of the truth (SweptSdf, as test_swept_bound.cpp).
        const Path path = Path::make(kr6(), w.motions[k]);
        const auto sweep = sdf.prepare(path);
        for (Eigen::Index i = 0; i < elsewhere.rows(); ++i) {
          const float lb = SweptBound::lowerBound(near[k], &elsewhere(i, 0), HUGE_VALF);
          if (lb > 0) {
            EXPECT_LE(lb, sweep.distance(elsewhere.row(i).cast<double>().transpose()) + 1e-6) << "point " << i;
          }
        }
      }
    }
  }
  std::printf("link sub-steps refined near box-world clouds (caps 5 mm, 42 mm, 0.3 m): %.1f %% of %ld\n",
              100.0 * refined / all, all);
  EXPECT_LT(refined, all) << "the cloud should leave some link sub-steps unrefined";
}

// The same group and sphere capsules at every refined link sub-step (blocks may lie in another order).
void expectSameBlocks(const SweptBoundMotion& a, const SweptBoundMotion& b) {
  ASSERT_EQ(a.links, b.links);
  ASSERT_EQ(a.substeps, b.substeps);
  for (int l = 0; l < a.links; ++l)
    for (int k = 0; k < a.substeps; ++k) {
      const float *ga = a.groupCapsules(l, k), *gb = b.groupCapsules(l, k);
      const float *sa = a.sphereCapsules(l, k), *sb = b.sphereCapsules(l, k);
      ASSERT_EQ(ga == nullptr, gb == nullptr) << "link " << l << " sub-step " << k;
      ASSERT_EQ(sa == nullptr, sb == nullptr) << "link " << l << " sub-step " << k;
      if (!ga) continue;
      const size_t groups = static_cast<size_t>(a.group_count[l]);
      EXPECT_EQ(std::vector<float>(ga, ga + 8 * groups), std::vector<float>(gb, gb + 8 * groups));
      const size_t spheres = groups * SweptBound::kGroup;
      EXPECT_EQ(std::vector<float>(sa, sa + 8 * spheres), std::vector<float>(sb, sb + 8 * spheres));
    }
}

// Refinement on demand (SweptBound::Refinement::OnDemand, what GCC-NN's settled calls use): cells
// refined one at a time in any order give their points exactly the eager values, the motion ends
// up as the eager one (same capsules, bit for bit), an unrefined motion is still a lower bound,
// and complete() without an index refines every link sub-step as a preparation without a cloud.
TEST(CloudIndex, OnDemandRefinementIsTheEagerOneCellByCell) {
  const PointCloud elsewhere = uniformPoints(150, 8);
  const SweptSdf sdf(kr6());
  std::mt19937_64 rng(9);
  for (const uint64_t seed : {1, 2}) {
    const BoxWorld& w = world(seed);
    const CloudIndex index = CloudIndex::build(w.scene.points);
    for (const float cap : {0.005f, 0.042f, 0.3f}) {
      const auto eager = kr6Bound().prepareRows(w.motions, {}, &index, cap);
      const auto lazy = kr6Bound().prepareRows(w.motions, {}, &index, cap, SweptBound::Refinement::OnDemand);
      for (size_t k = 0; k < w.motions.size(); ++k) {
        const SweptBoundMotion& e = eager[k];
        const SweptBoundMotion& d = lazy[k];
        ASSERT_TRUE(d.deferred.has_value());
        EXPECT_FALSE(e.deferred.has_value());
        EXPECT_EQ(d.refined, 0);
        if (k == 0 && cap == 0.042f) {  // nothing refined yet: still a lower bound of the truth
          const auto sweep = sdf.prepare(Path::make(kr6(), w.motions[k]));
          for (Eigen::Index i = 0; i < elsewhere.rows(); ++i) {
            const float lb = SweptBound::lowerBound(d, &elsewhere(i, 0), HUGE_VALF);
            if (lb > 0) {
              EXPECT_LE(lb, sweep.distance(elsewhere.row(i).cast<double>().transpose()) + 1e-6) << "point " << i;
            }
          }
        }
        std::vector<int> cells(static_cast<size_t>(index.cells()));
        std::iota(cells.begin(), cells.end(), 0);
        std::shuffle(cells.begin(), cells.end(), rng);
        for (const int c : cells) {
          SweptBound::refineCells(d, index, c, c + 1);
          for (int32_t j = index.cellBegin(c); j < index.cellBegin(c + 1); ++j) {
            const float* p = &w.scene.points(index.order()[j], 0);
            for (const float at : {cap, cap / 2}) {
              ASSERT_EQ(SweptBound::lowerBound(d, p, at), SweptBound::lowerBound(e, p, at))
                  << "seed " << seed << " motion " << k << " cell " << c << " cap " << at;
              ASSERT_EQ(SweptBound::beyond(d, p, at), SweptBound::beyond(e, p, at));
            }
          }
        }
        EXPECT_EQ(d.refined, e.refined) << "motion " << k;
        EXPECT_EQ(d.link_capsules, e.link_capsules) << "motion " << k;
        expectSameBlocks(d, e);
        SweptBound::complete(d, &index);
        EXPECT_FALSE(d.deferred.has_value());
        expectSameBlocks(d, e);
      }
    }
    // Completed without the index: every link sub-step, as prepared without a cloud.
    const auto full = kr6Bound().prepareRows(w.motions);
    const auto lazy = kr6Bound().prepareRows(w.motions, {}, &index, 0.042f, SweptBound::Refinement::OnDemand);
    for (size_t k = 0; k < w.motions.size(); ++k) {
      SweptBound::complete(lazy[k], nullptr);
      EXPECT_EQ(lazy[k].refined, full[k].refined);
      EXPECT_EQ(lazy[k].link_capsules, full[k].link_capsules) << "motion " << k;
      expectSameBlocks(lazy[k], full[k]);
    }
  }
}

// The evaluator with bounds refined on demand answers as with eager ones: settled (cell by cell)
// and in a batch call (completed first), plain and bound-input networks.
TEST(CloudIndex, CpuEvaluatorAnswersTheSameWithBoundsRefinedOnDemand) {
  const BoundInput bi = shippedLikeBoundInput();
  const SweptBound bound = SweptBound::forNetwork(kr6(), bi);
  const BoxWorld& w = world(4);
  const CloudIndex index = CloudIndex::build(w.scene.points);
  const MotionBatch rows = linearRows(w);
  const float cap = 0.042f;
  for (const bool bound_input : {false, true}) {
    CpuEvaluator evaluator(Network::random(6, 32, 2, 77, bound_input ? std::optional(bi) : std::nullopt),
                           CpuEvaluator::Precision::Fp32, 2);
    for (const float settle : {-std::numeric_limits<float>::infinity(), 0.005f, 0.02f}) {
      const auto eager = bound.prepareRows(w.motions, {}, &index, cap);
      const auto lazy = bound.prepareRows(w.motions, {}, &index, cap, SweptBound::Refinement::OnDemand);
      EvaluateOptions o;
      o.bounds = &eager;
      o.cap = cap;
      o.cloud_index = &index;
      o.settle_below = settle;
      EvaluateOptions od = o;
      od.bounds = &lazy;
      const EvaluateResult a = evaluator.evaluate(w.scene.points, rows, o);
      const EvaluateResult b = evaluator.evaluate(w.scene.points, rows, od);
      EXPECT_EQ(a.network_pairs, b.network_pairs) << "settle " << settle;
      for (size_t k = 0; k < a.motions.size(); ++k) {
        EXPECT_EQ(a.motions[k].distance, b.motions[k].distance) << "motion " << k << " settle " << settle;
        EXPECT_EQ(a.motions[k].point, b.motions[k].point) << "motion " << k << " settle " << settle;
      }
    }
  }
}

TEST(CloudIndex, CellByCellCullingIsPointByPoint) {
  const BoxWorld& w = world(3);
  const PointCloud& cloud = w.scene.points;
  const CloudIndex index = CloudIndex::build(cloud);
  for (const float cap : {0.005f, 0.042f, 0.3f}) {
    const auto near = kr6Bound().prepareRows(w.motions, {}, &index, cap);
    const auto full = kr6Bound().prepareRows(w.motions);
    for (size_t k = 0; k < w.motions.size(); ++k) {
      std::vector<int32_t> kept, kept_v;
      std::vector<float> values;
      // Two halves of the cells, as the evaluator's tasks split them.
      const int half = index.cells() / 2;
      SweptBound::cullCells(near[k], cloud, index, 0, half, cap, kept);
      SweptBound::cullCells(near[k], cloud, index, half, index.cells(), cap, kept);
      SweptBound::cullCells(near[k], cloud, index, 0, index.cells(), cap, kept_v, &values, cap);
      std::sort(kept.begin(), kept.end());
      std::vector<int32_t> expect;
      for (Eigen::Index i = 0; i < cloud.rows(); ++i)
        if (!SweptBound::beyond(full[k], &cloud(i, 0), cap)) expect.push_back(static_cast<int32_t>(i));
      ASSERT_EQ(kept, expect) << "motion " << k << " cap " << cap;
      ASSERT_EQ(kept_v.size(), expect.size());
      for (size_t j = 0; j < kept_v.size(); ++j)
        EXPECT_EQ(values[j], SweptBound::lowerBound(full[k], &cloud(kept_v[j], 0), cap)) << "point " << kept_v[j];
      EXPECT_EQ(SweptBound::minOverCloud(near[k], cloud, cap, &index), SweptBound::minOverCloud(full[k], cloud, cap))
          << "motion " << k;
    }
  }
  // A bound without links keeps every point.
  std::vector<int32_t> kept;
  SweptBound::cullCells(SweptBoundMotion{}, cloud, index, 0, index.cells(), 0.05f, kept);
  EXPECT_EQ(static_cast<Eigen::Index>(kept.size()), cloud.rows());
  EXPECT_THROW(SweptBound::minOverCloud(kr6Bound().prepareRows({w.motions[0]})[0], uniformPoints(10, 6), 0.05f, &index),
               std::invalid_argument);
}

// The same on bin picking, where culling is most of a settled call: the arm with gripper, composite
// spline motions into and out of the bin, a dense cloud of parts close to the swept volume, so that
// cells hold many kept points (the 16-lane query of cullCells in a build for AVX-512, with its
// partial last block of a cell; the scalar loop elsewhere: the test says which it ran). Reference: the per-point queries of the
// fully refined bound.
TEST(CloudIndex, CellByCellCullingIsPointByPointInBinPicking) {
#if defined(__AVX512F__)
  const char* path = "the 16-lane query (AVX-512 build)";
#else
  const char* path = "the scalar loop (a build without AVX-512)";
#endif
  std::printf("cullCells runs %s\n", path);
  RecordProperty("cull_cells_path", path);
  static const RobotModel gripper = RobotModel::fromUrdfFile(SWEPT_ASSETS_DIR "/robots/kr6r900/kr6r900_gripper.urdf");
  const SweptBound bound(gripper, SphereModel::build(gripper));
  BinPickingOptions o;
  o.grasps = 3;
  const BinPicking bp = makeBinPicking(gripper, 2, o);
  const PointCloud& cloud = bp.scene.points;
  const CloudIndex index = CloudIndex::build(cloud);
  std::vector<Motion> motions;
  for (const auto& g : bp.grasps) motions.insert(motions.end(), {g.into_bin, g.out_of_bin});
  int64_t kept_total = 0, partial_blocks = 0;
  for (const float cap : {0.02f, 0.0526f, 0.12f}) {
    const auto near = bound.prepareRows(motions, {}, &index, cap, SweptBound::Refinement::OnDemand);
    const auto full = bound.prepareRows(motions);
    ASSERT_EQ(near.size(), full.size());
    for (size_t r = 0; r < near.size(); ++r) {
      ASSERT_FALSE(full[r].empty());
      SweptBound::refineCells(near[r], index, 0, index.cells());
      std::vector<int32_t> kept, kept_v, expect;
      std::vector<float> values;
      SweptBound::cullCells(near[r], cloud, index, 0, index.cells(), cap, kept);
      SweptBound::cullCells(near[r], cloud, index, 0, index.cells(), cap, kept_v, &values, cap);
      for (int c = 0; c < index.cells(); ++c)
        for (int32_t j = index.cellBegin(c); j < index.cellBegin(c + 1); ++j)
          if (!SweptBound::beyond(full[r], &cloud(index.order()[j], 0), cap)) expect.push_back(index.order()[j]);
      ASSERT_EQ(kept, expect) << "row " << r << " cap " << cap;
      ASSERT_EQ(kept_v, expect) << "row " << r << " cap " << cap;
      for (size_t j = 0; j < kept_v.size(); ++j)
        ASSERT_EQ(values[j], SweptBound::lowerBound(full[r], &cloud(kept_v[j], 0), cap)) << "point " << kept_v[j];
      kept_total += static_cast<int64_t>(kept.size());
    }
  }
  for (int c = 0; c < index.cells(); ++c) partial_blocks += (index.cellBegin(c + 1) - index.cellBegin(c)) % 16 != 0;
  EXPECT_GT(kept_total, 1000);      // many points near the motions, not a vacuous comparison
  EXPECT_GT(partial_blocks, 0);
}

// The evaluator with the index answers exactly as without it: every distance, every minimum and
// its point, the pairs evaluated; for a plain and a bound-input network, one and two threads.
TEST(CloudIndex, CpuEvaluatorAnswersTheSameWithTheIndex) {
  const BoundInput bi = shippedLikeBoundInput();
  const SweptBound bound = SweptBound::forNetwork(kr6(), bi);
  for (const uint64_t seed : {1, 4}) {
    const BoxWorld& w = world(seed);
    const CloudIndex index = CloudIndex::build(w.scene.points);
    const MotionBatch rows = linearRows(w);
    for (const bool bound_input : {false, true}) {
      for (const int threads : {1, 2}) {
        CpuEvaluator evaluator(Network::random(6, 32, 2, 90 + seed, bound_input ? std::optional(bi) : std::nullopt),
                               CpuEvaluator::Precision::Fp32, threads);
        for (const float cap : {0.042f, 0.2f}) {
          const auto full = bound.prepareRows(w.motions);
          const auto near = bound.prepareRows(w.motions, {}, &index, cap);
          EvaluateOptions plain;
          plain.all_distances = true;
          plain.bounds = &full;
          plain.cap = cap;
          EvaluateOptions indexed = plain;
          indexed.bounds = &near;
          indexed.cloud_index = &index;
          const EvaluateResult a = evaluator.evaluate(w.scene.points, rows, plain);
          const EvaluateResult b = evaluator.evaluate(w.scene.points, rows, indexed);
          EXPECT_EQ(a.network_pairs, b.network_pairs);
          ASSERT_EQ(a.all.size(), b.all.size());
          for (size_t j = 0; j < a.all.size(); ++j) ASSERT_EQ(a.all[j], b.all[j]) << "entry " << j;
          for (size_t k = 0; k < a.motions.size(); ++k) {
            EXPECT_EQ(a.motions[k].distance, b.motions[k].distance) << "motion " << k;
            EXPECT_EQ(a.motions[k].point, b.motions[k].point) << "motion " << k;
          }
          // An index of another cloud is refused by name.
          const CloudIndex other = CloudIndex::build(uniformPoints(50, 7));
          indexed.cloud_index = &other;
          try {
            evaluator.evaluate(w.scene.points, rows, indexed);
            ADD_FAILURE() << "expected std::invalid_argument";
          } catch (const std::invalid_argument& e) {
            EXPECT_NE(std::string(e.what()).find("cloud_index"), std::string::npos) << e.what();
          }
        }
      }
    }
  }
}

// Settling (EvaluateOptions::settle_below, GCC-NN's first loop): a motion whose full minimum is at
// or below the value is answered with a prediction in [full minimum, value], every other motion as
// in full (the same point; the value up to the GEMM's tiling), and fewer pairs are evaluated. In
// one call and motion by motion, plain and bound-input networks, one and two threads.
TEST(CloudIndex, SettlingStopsAtAPredictionBelowTheValueAndAnswersTheRestInFull) {
  const BoundInput bi = shippedLikeBoundInput();
  const SweptBound bound = SweptBound::forNetwork(kr6(), bi);
  constexpr float kCap = 0.2f, kTiling = 1e-5f;
  for (const uint64_t seed : {1, 4}) {
    const BoxWorld& w = world(seed);
    const CloudIndex index = CloudIndex::build(w.scene.points);
    const int n = static_cast<int>(w.motions.size());
    MotionBatch rows(n, 12);
    for (int k = 0; k < n; ++k) {
      const auto& m = std::get<LinearMotion>(w.motions[k]);
      rows.row(k) << m.q0.cast<float>().transpose(), m.q1.cast<float>().transpose();
    }
    const auto bounds = bound.prepareRows(w.motions, {}, &index, kCap);
    for (const bool bound_input : {false, true}) {
      for (const int threads : {1, 2}) {
        SCOPED_TRACE("seed " + std::to_string(seed) + (bound_input ? ", bound input" : ", plain") + ", " +
                     std::to_string(threads) + " threads");
        CpuEvaluator evaluator(Network::random(6, 32, 2, 70 + seed, bound_input ? std::optional(bi) : std::nullopt),
                               CpuEvaluator::Precision::Fp32, threads);
        EvaluateOptions full_options;
        full_options.bounds = &bounds;
        full_options.cap = kCap;
        full_options.cloud_index = &index;
        const EvaluateResult full = evaluator.evaluate(w.scene.points, rows, full_options);
        std::vector<float> sorted;
        for (const auto& m : full.motions) sorted.push_back(m.distance);
        std::sort(sorted.begin(), sorted.end());
        // About half the motions settle: a value midway between two full answers near the median
        // that are well apart, so that float rounding of the settled path cannot move one across it.
        size_t j = sorted.size() / 2;
        while (j + 1 < sorted.size() && sorted[j + 1] - sorted[j] <= 4 * kTiling) ++j;
        ASSERT_LT(j + 1, sorted.size()) << "no gap between full answers to settle in";
        EvaluateOptions settle_options = full_options;
        settle_options.settle_below = (sorted[j] + sorted[j + 1]) / 2;
        const float settle = settle_options.settle_below;
        const EvaluateResult settled = evaluator.evaluate(w.scene.points, rows, settle_options);
        int64_t one_by_one_pairs = 0;
        int settled_motions = 0;
        for (int k = 0; k < n; ++k) {
          const std::vector<SweptBoundMotion> one_bound{bounds[k]};
          EvaluateOptions one = settle_options;
          one.bounds = &one_bound;
          const EvaluateResult single = evaluator.evaluate(w.scene.points, rows.middleRows(k, 1), one);
          one_by_one_pairs += single.network_pairs;
          const float f = full.motions[k].distance;
          for (const MotionClearance& got : {settled.motions[k], single.motions[0]}) {
            if (f <= settle) {
              EXPECT_LE(got.distance, settle) << "motion " << k;
              EXPECT_GE(got.distance, f - kTiling) << "motion " << k;
            } else {
              EXPECT_NEAR(got.distance, f, kTiling) << "motion " << k;
            }
          }
          settled_motions += f <= settle;
        }
        ASSERT_GT(settled_motions, 0);
        EXPECT_LT(settled.network_pairs, full.network_pairs);
        EXPECT_EQ(one_by_one_pairs, settled.network_pairs);
        // With every distance asked for there is nothing to settle: the full answer.
        EvaluateOptions all = settle_options;
        all.all_distances = true;
        const EvaluateResult every = evaluator.evaluate(w.scene.points, rows, all);
        EXPECT_EQ(every.network_pairs, full.network_pairs);
        settle_options.settle_below = std::numeric_limits<float>::quiet_NaN();
        EXPECT_THROW(evaluator.evaluate(w.scene.points, rows, settle_options), std::invalid_argument);
      }
    }
  }
}

}  // namespace
}  // namespace swept
