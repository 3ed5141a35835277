// Parity with PyTorch: a model exported by tools/train (BatchNorm folded, safetensors) evaluated by
// CpuEvaluator against golden distances that PyTorch computed from the unfolded eval-mode model in
// float64. This checks the fold, the file layout, the loader and the evaluator in one chain.
//
// The directory defaults to the committed set in tests/data/net (a 2x16 model trained for a few
// steps on a synthetic dataset, see tests/data/net/README.md); SWEPT_GOLDEN_DIR points it at a
// fresh export (ctest's net_golden_fresh runs it on what the Python test just trained).
#include <cstdlib>
#include <fstream>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "swept/cpu_evaluator.hpp"

namespace swept {
namespace {

struct Golden {
  PointCloud points;
  MotionBatch motions;
  std::vector<std::vector<double>> distance;  // [motion][point], metres
  std::vector<std::vector<double>> bound;     // [motion][point], metres: b of a bound-input model
  std::string dir;
};

Golden loadGolden() {
  Golden g;
  const char* env = std::getenv("SWEPT_GOLDEN_DIR");
  g.dir = env && *env ? env : std::string(SWEPT_TEST_DATA_DIR) + "/net";
  std::ifstream in(g.dir + "/golden.json");
  if (!in) throw std::runtime_error("cannot open " + g.dir + "/golden.json");
  const nlohmann::json j = nlohmann::json::parse(in);
  const auto& p = j.at("points");
  const auto& m = j.at("motions");
  g.points.resize(static_cast<Eigen::Index>(p.size()), 3);
  for (size_t i = 0; i < p.size(); ++i)
    for (int c = 0; c < 3; ++c) g.points(static_cast<Eigen::Index>(i), c) = p[i][c].get<float>();
  g.motions.resize(static_cast<Eigen::Index>(m.size()), static_cast<Eigen::Index>(m[0].size()));
  for (size_t k = 0; k < m.size(); ++k)
    for (size_t c = 0; c < m[k].size(); ++c)
      g.motions(static_cast<Eigen::Index>(k), static_cast<Eigen::Index>(c)) = m[k][c].get<float>();
  g.distance = j.at("distance").get<std::vector<std::vector<double>>>();
  if (j.contains("bound")) g.bound = j.at("bound").get<std::vector<std::vector<double>>>();
  return g;
}

// Every distance of the grid. CpuEvaluator computes a bound-input model's b itself from the robot
// (test_bound's BoundInputEvaluator checks that against evaluateReference); on the golden grid's
// given b, this model is checked through evaluateReference with float32 weights, so the file,
// the fold and the base are checked all the same.
std::vector<float> gridDistances(const Network& net, const Golden& g) {
  if (!net.bound_input) {
    CpuEvaluator evaluator(net, CpuEvaluator::Precision::Fp32, 2);
    return evaluator.evaluate(g.points, g.motions, {.all_distances = true}).all;
  }
  EXPECT_EQ(g.bound.size(), static_cast<size_t>(g.motions.rows())) << "a bound-input model's golden file holds b";
  std::vector<float> all;
  for (Eigen::Index k = 0; k < g.motions.rows(); ++k) {
    const Eigen::VectorXd q0 = g.motions.row(k).head(net.dof).transpose().cast<double>();
    const Eigen::VectorXd q1 = g.motions.row(k).tail(net.dof).transpose().cast<double>();
    for (Eigen::Index i = 0; i < g.points.rows(); ++i) {
      const float b = static_cast<float>(g.bound.at(k).at(i));
      all.push_back(static_cast<float>(evaluateReference(net, g.points.row(i).transpose().cast<double>(), b, q0, q1)));
    }
  }
  return all;
}

// Largest |error| over the grid, relative to the largest |distance| of the same motion (single
// distances can sit at zero, where a pure relative error means nothing).
double worstRelativeError(const Golden& g, const std::vector<float>& all) {
  double worst = 0;
  const size_t n = static_cast<size_t>(g.points.rows());
  for (size_t k = 0; k < g.distance.size(); ++k) {
    double scale = 0;
    for (double d : g.distance[k]) scale = std::max(scale, std::abs(d));
    for (size_t i = 0; i < n; ++i) worst = std::max(worst, std::abs(all[k * n + i] - g.distance[k][i]) / scale);
  }
  return worst;
}

TEST(NetGolden, Fp32ExportMatchesPyTorchToOneIn1e4) {
  const Golden g = loadGolden();
  const Network net = Network::load(g.dir + "/model.safetensors");
  ASSERT_EQ(g.motions.cols(), 2 * net.dof);
  ASSERT_EQ(g.distance.size(), static_cast<size_t>(g.motions.rows()));
  const std::vector<float> all = gridDistances(net, g);
  const double worst = worstRelativeError(g, all);
  RecordProperty("worst_relative_error", std::to_string(worst));
  EXPECT_LT(worst, 1e-4) << "model " << g.dir;
  if (net.bound_input) return;
  CpuEvaluator evaluator(net, CpuEvaluator::Precision::Fp32, 2);
  const EvaluateResult r = evaluator.evaluate(g.points, g.motions);
  // The minimum per motion is the golden grid's minimum (within the same tolerance).
  for (size_t k = 0; k < g.distance.size(); ++k) {
    const double ref = *std::min_element(g.distance[k].begin(), g.distance[k].end());
    double scale = 0;
    for (double d : g.distance[k]) scale = std::max(scale, std::abs(d));
    EXPECT_NEAR(r.motions[k].distance, ref, 1e-4 * scale) << "motion " << k;
  }
}

TEST(NetGolden, DoubleReferenceMatchesPyTorch) {
  // evaluateReference only adds the float32 rounding of the stored weights to PyTorch's float64.
  const Golden g = loadGolden();
  const Network net = Network::load(g.dir + "/model.safetensors");
  for (Eigen::Index k = 0; k < g.motions.rows(); ++k) {
    const Eigen::VectorXd q0 = g.motions.row(k).head(net.dof).transpose().cast<double>();
    const Eigen::VectorXd q1 = g.motions.row(k).tail(net.dof).transpose().cast<double>();
    for (Eigen::Index i = 0; i < g.points.rows(); ++i) {
      const Eigen::Vector3d p = g.points.row(i).transpose().cast<double>();
      const double d = net.bound_input ? evaluateReference(net, p, static_cast<float>(g.bound.at(k).at(i)), q0, q1)
                                       : evaluateReference(net, p, q0, q1);
      ASSERT_NEAR(d, g.distance[k][i], 1e-5 * std::max(1.0, std::abs(g.distance[k][i])) + 1e-6)
          << "motion " << k << " point " << i;
    }
  }
}

TEST(NetGolden, Fp16VariantStaysWithinHalfPrecision) {
  // A 16-bit variant rounds every weight to 11 significant bits; for a small network that shifts
  // outputs by well under 1 % of the distance range (measured: see the report / model card).
  const Golden g = loadGolden();
  const Network net = Network::load(g.dir + "/model-fp16.safetensors");
  EXPECT_TRUE(net.info.fp16_weights);
  const double worst = worstRelativeError(g, gridDistances(net, g));
  RecordProperty("worst_relative_error", std::to_string(worst));
  EXPECT_LT(worst, 1e-2);
  EXPECT_GT(worst, 0.0) << "the F16 file holds exactly the F32 weights: was it really rounded?";
}

}  // namespace
}  // namespace swept
