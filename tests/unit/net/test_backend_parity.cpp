// Every backend of the registry (swept/backends.hpp) against the double-precision oracle
// evaluateReference, in each precision it has here, on one small random network: what a new
// backend must pass before anything else. The allowed error per (backend, precision) is the table
// below, as data; a backend or precision without a row fails, naming the row to add. The deeper
// per-backend characterizations stay with each backend (test_cpu_evaluator.cpp, gpu/test_vk_engine.cpp).
//
// Inputs: width 48 (not a power of two), 2 blocks, 300 points x 3 motions: rows that divide no tile,
// small enough for lavapipe (Vulkan on the CPU in CI) to take well under a second.
#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "swept/backends.hpp"
#include "swept/network.hpp"
#include "swept/random_inputs.hpp"

namespace swept {
namespace {

constexpr int kDof = 6;

// |d - ref| <= max(relative * max(|ref|, rms of the batch's ref), absolute).
struct Allowed {
  const char* backend;
  bool reduced;
  double relative, absolute_m;
  const char* why;
};
const Allowed kAllowed[] = {
    {"cpu", false, 1e-4, 0, "fp32 arithmetic, float accumulation (as test_cpu_evaluator.cpp)"},
    {"cpu", true, 0, 1e-3, "bf16 GEMM inputs, 8-bit mantissas: 0.26 mm worst measured here (test_cpu_evaluator.cpp checks the rounding)"},
    {"vulkan", false, 1e-4, 0, "fp32 arithmetic (as gpu/test_vk_engine.cpp)"},
    {"vulkan", true, 0, 0.5e-3, "fp16 arithmetic, outputs in mm inside the network (as gpu/test_vk_engine.cpp)"},
};

const Allowed* allowedFor(const std::string& backend, bool reduced) {
  for (const Allowed& a : kAllowed) {
    if (backend == a.backend && reduced == a.reduced) return &a;
  }
  return nullptr;
}

std::vector<std::string> backendNamesOfThisBuild() {
  std::vector<std::string> names;
  for (const Backend& b : backends()) names.push_back(b.name);
  return names;
}

class BackendParity : public ::testing::TestWithParam<std::string> {};

TEST_P(BackendParity, MatchesTheDoublePrecisionOracleInEachPrecision) {
  const Backend& backend = findBackend(GetParam());
  const Network net = Network::random(kDof, 48, 2, 1097);
  const PointCloud points = randomCloud(300, 7);
  const MotionBatch motions = randomMotions(3, kDof, 11);
  std::vector<double> ref(static_cast<size_t>(points.rows() * motions.rows()));
  double rms = 0;
  for (Eigen::Index k = 0; k < motions.rows(); ++k) {
    const Eigen::VectorXd q0 = motions.row(k).head(kDof).transpose().cast<double>();
    const Eigen::VectorXd q1 = motions.row(k).tail(kDof).transpose().cast<double>();
    for (Eigen::Index i = 0; i < points.rows(); ++i) {
      const double r = evaluateReference(net, points.row(i).transpose().cast<double>(), q0, q1);
      ref[static_cast<size_t>(k * points.rows() + i)] = r;
      rms += r * r;
    }
  }
  rms = std::sqrt(rms / static_cast<double>(ref.size()));

  std::vector<bool> precisions = {false};
  if (backend.has_reduced_precision()) precisions.push_back(true);
  for (const bool reduced : precisions) {
    const Allowed* allowed = allowedFor(backend.name, reduced);
    ASSERT_NE(allowed, nullptr) << "no allowed error for backend '" << backend.name << "' in "
                                << (reduced ? "reduced" : "full") << " precision: add its row to kAllowed";
    SCOPED_TRACE(backend.name + (reduced ? " reduced precision" : " full precision") + ": " + allowed->why);
    BackendOptions options;
    options.reduced_precision = reduced;
    options.threads = 2;
    const auto evaluator = backend.make(net, options);
    const EvaluateResult res = evaluator->evaluate(points, motions, {.all_distances = true});
    ASSERT_EQ(res.all.size(), ref.size());
    ASSERT_EQ(res.motions.size(), static_cast<size_t>(motions.rows()));
    auto tolerance = [&](double r) { return std::max(allowed->relative * std::max(std::abs(r), rms), allowed->absolute_m); };
    double worst = 0;
    for (size_t e = 0; e < ref.size(); ++e) {
      const double err = std::abs(res.all[e] - ref[e]);
      worst = std::max(worst, err / tolerance(ref[e]));
      ASSERT_LE(err, tolerance(ref[e])) << evaluator->name() << ": motion " << e / points.rows() << " point "
                                        << e % points.rows() << ": " << res.all[e] << " m, reference " << ref[e] << " m";
    }
    const size_t n = static_cast<size_t>(points.rows());
    for (size_t k = 0; k < res.motions.size(); ++k) {
      const auto first = ref.begin() + static_cast<std::ptrdiff_t>(k * n);
      const double ref_min = *std::min_element(first, first + static_cast<std::ptrdiff_t>(n));
      EXPECT_NEAR(res.motions[k].distance, ref_min, tolerance(ref_min)) << "motion " << k;
      ASSERT_GE(res.motions[k].point, 0);
      ASSERT_LT(static_cast<size_t>(res.motions[k].point), n);
      // The argmin is the reference's or ties its minimum within twice the tolerance.
      EXPECT_LE(ref[k * n + static_cast<size_t>(res.motions[k].point)] - ref_min, 2 * tolerance(ref_min)) << "motion " << k;
    }
    std::printf("  %s: worst error %.3f of the allowed\n", evaluator->name().c_str(), worst);
  }
}

INSTANTIATE_TEST_SUITE_P(Registry, BackendParity, ::testing::ValuesIn(backendNamesOfThisBuild()),
                         [](const ::testing::TestParamInfo<std::string>& info) { return info.param; });

TEST(BackendRegistry, NamesAreUniqueAndTheReferenceComesFirst) {
  const std::vector<std::string> names = backendNamesOfThisBuild();
  ASSERT_FALSE(names.empty());
  EXPECT_TRUE(backends().front().reference);
  EXPECT_EQ(std::count_if(backends().begin(), backends().end(), [](const Backend& b) { return b.reference; }), 1);
  for (const std::string& n : names) EXPECT_EQ(std::count(names.begin(), names.end(), n), 1) << n;
  EXPECT_EQ(findBackend("cpu").name, "cpu");
  try {
    findBackend("cuda");
    ADD_FAILURE() << "found a backend 'cuda'";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("expected one of " + backendNames()), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace swept
