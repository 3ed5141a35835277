// CpuEvaluator against the double-precision oracle evaluateReference.
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <tuple>

#include <gtest/gtest.h>

#include "swept/cpu_evaluator.hpp"
#include "swept/random_inputs.hpp"

namespace swept {
namespace {

// Points in the ~2 m box of a KR6 workspace, joints in +-3 rad (randomMotions' default), fixed
// seeds: the shared generator of swept/random_inputs.hpp.
PointCloud randomCloud(int n, uint64_t seed) {
  return swept::randomCloud(n, seed, Eigen::Vector3f(-1.0f, -1.0f, -0.6f), Eigen::Vector3f(1.0f, 1.0f, 1.4f));
}

struct Case {
  int dof, width, blocks, points, motions, threads;
};

void PrintTo(const Case& c, std::ostream* os) {
  *os << "dof" << c.dof << "_" << c.blocks << "x" << c.width << "_" << c.points << "pts_" << c.motions << "motions_"
      << c.threads << "threads";
}

class CpuEvaluatorParity : public ::testing::TestWithParam<Case> {};

// Every distance within 1e-4 relative of the oracle (relative to the largest |distance| of the
// motion, since single values can sit near zero), and the minimum and argmin equal to the oracle's
// unless two points are within that tolerance of each other.
TEST_P(CpuEvaluatorParity, MatchesDoublePrecisionReference) {
  const Case c = GetParam();
  const Network net = Network::random(c.dof, c.width, c.blocks, 100 + c.width + c.blocks);
  const PointCloud points = randomCloud(c.points, 7);
  const MotionBatch motions = randomMotions(c.motions, c.dof, 8);
  // Both fp32 GEMMs: oneDNN's (the default) and Eigen's (SWEPT_CPU_GEMM=eigen, read at construction).
  for (const char* gemm : {"onednn", "eigen"}) {
  SCOPED_TRACE(gemm);
  setenv("SWEPT_CPU_GEMM", gemm, 1);
  CpuEvaluator evaluator(net, CpuEvaluator::Precision::Fp32, c.threads);
  unsetenv("SWEPT_CPU_GEMM");
  const EvaluateResult result = evaluator.evaluate(points, motions, {.all_distances = true});
  ASSERT_EQ(result.motions.size(), static_cast<size_t>(c.motions));
  ASSERT_EQ(result.all.size(), static_cast<size_t>(c.motions) * c.points);

  for (int k = 0; k < c.motions; ++k) {
    const Eigen::VectorXd q0 = motions.row(k).head(c.dof).transpose().cast<double>();
    const Eigen::VectorXd q1 = motions.row(k).tail(c.dof).transpose().cast<double>();
    std::vector<double> ref(c.points);
    double scale = 0;
    for (int i = 0; i < c.points; ++i) {
      ref[i] = evaluateReference(net, points.row(i).transpose().cast<double>(), q0, q1);
      scale = std::max(scale, std::abs(ref[i]));
    }
    const double tolerance = 1e-4 * scale;
    int ref_argmin = 0;
    for (int i = 0; i < c.points; ++i) {
      ASSERT_NEAR(result.all[static_cast<size_t>(k) * c.points + i], ref[i], tolerance) << "motion " << k << " point " << i;
      if (ref[i] < ref[ref_argmin]) ref_argmin = i;
    }
    const MotionClearance& got = result.motions[k];
    EXPECT_NEAR(got.distance, ref[ref_argmin], tolerance) << "motion " << k;
    ASSERT_GE(got.point, 0);
    ASSERT_LT(got.point, c.points);
    // The reported point attains the reported distance, and is the oracle's argmin up to ties.
    EXPECT_EQ(got.distance, result.all[static_cast<size_t>(k) * c.points + got.point]);
    EXPECT_LE(ref[got.point] - ref[ref_argmin], 2 * tolerance) << "motion " << k;
  }
  }
}

// Widths: powers of two, 24 and 100 (not multiples of the 16-float vector), 1 (degenerate). Point
// and motion counts do not divide the tile (which is a multiple of 16), so partial tiles and tiles
// spanning two motions are exercised; 1 point x many motions packs many motions into one tile.
INSTANTIATE_TEST_SUITE_P(Architectures, CpuEvaluatorParity,
                         ::testing::Values(Case{6, 64, 5, 333, 3, 2}, Case{6, 100, 3, 517, 2, 2},
                                           Case{6, 24, 11, 97, 7, 1}, Case{6, 512, 2, 130, 2, 2},
                                           Case{6, 1, 1, 20, 3, 2}, Case{6, 32, 0, 50, 2, 2},
                                           Case{2, 48, 4, 1, 41, 2}, Case{7, 40, 2, 1000, 1, 2}));

TEST(CpuEvaluator, ResultsDoNotDependOnThreadCountOrOptions) {
  const Network net = Network::random(6, 96, 3, 21);
  const PointCloud points = randomCloud(1500, 3);
  const MotionBatch motions = randomMotions(5, 6, 4);
  CpuEvaluator one(net, CpuEvaluator::Precision::Fp32, 1), two(net, CpuEvaluator::Precision::Fp32, 2);
  const auto a = one.evaluate(points, motions);
  const auto b = two.evaluate(points, motions, {.all_distances = true});
  EXPECT_TRUE(a.all.empty());
  for (size_t k = 0; k < a.motions.size(); ++k) {
    EXPECT_EQ(a.motions[k].distance, b.motions[k].distance);
    EXPECT_EQ(a.motions[k].point, b.motions[k].point);
  }
}

TEST(CpuEvaluator, TiesGoToTheSmallestPointIndex) {
  const Network net = Network::random(6, 32, 2, 9);
  PointCloud points = randomCloud(700, 5);
  const MotionBatch motions = randomMotions(2, 6, 6);
  CpuEvaluator evaluator(net, CpuEvaluator::Precision::Fp32, 2);
  const auto first = evaluator.evaluate(points, motions);
  // A copy of each motion's argmin point far down the cloud (in another tile) must not win.
  const int argmin = first.motions[0].point;
  points.row(650) = points.row(argmin);
  const auto second = evaluator.evaluate(points, motions.topRows(1));
  EXPECT_EQ(second.motions[0].point, std::min(argmin, 650));
}

TEST(CpuEvaluator, RefusesBadInputsAndStaysUsable) {
  const Network net = Network::random(6, 16, 1, 1);
  CpuEvaluator evaluator(net, CpuEvaluator::Precision::Fp32, 2);
  const PointCloud points = randomCloud(10, 1);
  const MotionBatch motions = randomMotions(3, 6, 2);
  auto expectMessage = [&](const PointCloud& p, const MotionBatch& m, const std::string& expected) {
    try {
      evaluator.evaluate(p, m);
      FAIL() << "accepted; expected '" << expected << "'";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(expected), std::string::npos) << e.what();
    }
  };
  expectMessage(PointCloud(0, 3), motions, "empty cloud");
  expectMessage(points, MotionBatch(0, 12), "empty batch");
  expectMessage(points, randomMotions(3, 5, 2), "expected motion rows of 12 values");
  PointCloud bad_points = points;
  bad_points(7, 1) = std::nanf("");
  expectMessage(bad_points, motions, "point row 7");
  MotionBatch bad_motions = motions;
  bad_motions(2, 11) = INFINITY;
  expectMessage(points, bad_motions, "motion row 2");
  EXPECT_EQ(evaluator.evaluate(points, motions).motions.size(), 3u);
}

TEST(CpuEvaluator, RefusesInvalidNetwork) {
  Network net = Network::random(6, 16, 2, 1);
  net.block[1].weight.resize(16, 3);
  EXPECT_THROW(CpuEvaluator{net}, std::invalid_argument);
}

TEST(CpuEvaluator, NameSaysPrecisionAndThreads) {
  CpuEvaluator evaluator(Network::random(6, 16, 1, 1), CpuEvaluator::Precision::Fp32, 2);
  EXPECT_EQ(evaluator.name(), "cpu fp32 (2 threads)");
}

}  // namespace
}  // namespace swept

namespace swept {
namespace {

float roundToBf16(float v) {  // round to nearest even, as the evaluator and vcvtneps2bf16 do
  uint32_t bits;
  std::memcpy(&bits, &v, 4);
  bits = (bits + 0x7fffu + ((bits >> 16) & 1u)) & 0xffff0000u;
  float r;
  std::memcpy(&r, &bits, 4);
  return r;
}

// The bf16 path's arithmetic emulated in double: the block GEMM sees h and W_h rounded to bf16;
// the point and motion columns, the skip sums and the output layer stay exact. `net` holds W_h
// already rounded (roundHiddenWeights).
Network roundHiddenWeights(Network net) {
  for (auto& layer : net.block) layer.weight.leftCols(net.width) = layer.weight.leftCols(net.width).unaryExpr(&roundToBf16);
  return net;
}

double evaluateBf16Emulated(const Network& net, const Eigen::Vector3d& p, const Eigen::VectorXd& q0,
                            const Eigen::VectorXd& q1) {
  const int in = net.inputDim(), n = net.width;
  Eigen::VectorXd u(in);  // element-wise: GCC 12 warns falsely about Eigen's packet copy of p here
  for (int c = 0; c < 3; ++c) u[c] = p[c];
  u.segment(3, net.dof) = q0;
  u.tail(net.dof) = q1;
  u = (u - net.input_offset.cast<double>()).cwiseProduct(net.input_scale.cast<double>());
  Eigen::VectorXd h = net.input.weight.cast<double>() * u + net.input.bias.cast<double>();
  for (int b = 0; b < net.blocks; ++b) {
    const Eigen::VectorXd hb = h.cast<float>().unaryExpr(&roundToBf16).cast<double>();
    const Eigen::VectorXd a = net.block[b].weight.leftCols(n).cast<double>() * hb + net.block[b].weight.rightCols(in).cast<double>() * u +
                              net.block[b].bias.cast<double>();
    h += net.block_scale[b].cast<double>().cwiseProduct(a.cwiseMax(0.0));
  }
  return (net.output.weight.cast<double>().row(0).dot(h) + net.output.bias[0]) * net.output_scale;
}

// bf16 against its own arithmetic emulated in double, and against the exact oracle. The emulation
// cannot match to 1e-4: an h that fp32 and double put on opposite sides of a bf16 rounding
// boundary flips one bf16 ulp. So the test asks that the evaluator be several times closer to the
// emulation than to the exact result on average (it rounds like bf16 and does nothing else
// wrong), and that the worst error stay under 1 % of the distance range.
TEST(CpuEvaluatorBf16, MatchesBf16EmulationWhereSupported) {
  const Network net = Network::random(6, 512, 5, 77);
  if (!CpuEvaluator::bf16Supported()) {
    EXPECT_THROW(CpuEvaluator(net, CpuEvaluator::Precision::Bf16), std::invalid_argument);
    GTEST_SKIP() << "no AVX512_BF16 on this CPU: only the refusal was checked";
  }
  // 300 points x 2 motions: a partial tile and a tile spanning both motions.
  const PointCloud points = randomCloud(300, 17);
  const MotionBatch motions = randomMotions(2, 6, 18);
  CpuEvaluator bf16(net, CpuEvaluator::Precision::Bf16, 2);
  EXPECT_EQ(bf16.name(), "cpu bf16 (2 threads)");
  const auto b = bf16.evaluate(points, motions, {.all_distances = true});
  const Network rounded = roundHiddenWeights(net);
  double mean_emulated = 0, mean_exact = 0, worst_exact = 0, scale = 0;
  for (int k = 0; k < 2; ++k) {
    const Eigen::VectorXd q0 = motions.row(k).head(6).transpose().cast<double>();
    const Eigen::VectorXd q1 = motions.row(k).tail(6).transpose().cast<double>();
    for (int i = 0; i < 300; ++i) {
      const Eigen::Vector3d p = points.row(i).transpose().cast<double>();
      const double emulated = evaluateBf16Emulated(rounded, p, q0, q1);
      const double exact = evaluateReference(net, p, q0, q1);
      scale = std::max(scale, std::abs(exact));
      mean_emulated += std::abs(b.all[k * 300 + i] - emulated) / 600;
      mean_exact += std::abs(b.all[k * 300 + i] - exact) / 600;
      worst_exact = std::max(worst_exact, std::abs(b.all[k * 300 + i] - exact));
    }
    EXPECT_EQ(b.motions[k].distance, b.all[k * 300 + b.motions[k].point]);
  }
  RecordProperty("bf16_worst_error_vs_exact_mm", std::to_string(worst_exact * 1e3));
  RecordProperty("bf16_mean_error_vs_emulation_mm", std::to_string(mean_emulated * 1e3));
  RecordProperty("bf16_mean_error_vs_exact_mm", std::to_string(mean_exact * 1e3));
  EXPECT_LT(mean_emulated, 0.25 * mean_exact) << "not the rounding of bf16 alone";
  EXPECT_LT(worst_exact, 0.01 * scale);
}

}  // namespace
}  // namespace swept
