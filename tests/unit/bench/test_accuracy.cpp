// swept-bench accuracy's numbers on hand-made inputs whose answers are worked out by hand below.
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "accuracy_metrics.hpp"
#include "dataset.hpp"
#include "npy.hpp"
#include "swept/network.hpp"
#include "swept/swept_bound.hpp"

TEST(Accuracy, HandMadeMotionsGiveTheirMaeAndCounts) {
  swept::bench::AccuracyAccumulator acc(0.005);
  // Motion A (m): errors 2, 6, 2 mm. Points: free/free (TN), predicted 2 mm vs labelled 8 mm (FP),
  // inside/inside (TP). Its minima -1 / -3 mm: TP.
  const std::vector<float> pred_a{0.010f, 0.002f, -0.001f}, label_a{0.012f, 0.008f, -0.003f};
  // Motion B: errors 16, 23 mm. Points: predicted free vs labelled 4 mm (FN), free/free (TN).
  // Minima 7 mm (free) vs 4 mm (collision): FN.
  const std::vector<float> pred_b{0.020f, 0.007f}, label_b{0.004f, 0.030f};
  acc.addMotion(pred_a.data(), label_a.data(), 3);
  acc.addMotion(pred_b.data(), label_b.data(), 2);
  const auto e = acc.errors();
  EXPECT_EQ(e.count, 5);
  EXPECT_NEAR(e.mean, 0.0098, 1e-7);                 // (2 + 6 + 2 + 16 + 23) / 5 mm
  EXPECT_NEAR(e.std, std::sqrt(69.76e-6), 1e-7);     // population std: sum of squared deviations 348.8 mm^2 / 5
  EXPECT_NEAR(e.p99, 0.023, 1e-7);                   // nearest rank ceil(4.95) = 5: the largest
  const auto& p = acc.perPoint();
  EXPECT_EQ(p.total, 5);
  EXPECT_EQ(p.true_pos, 1);
  EXPECT_EQ(p.true_neg, 2);
  EXPECT_EQ(p.false_pos, 1);
  EXPECT_EQ(p.false_neg, 1);
  EXPECT_EQ(p.labelledFree(), 3);  // labels 12, 8, 30 mm
  EXPECT_DOUBLE_EQ(p.accuracy(), 0.6);
  EXPECT_DOUBLE_EQ(p.falsePositiveRate(), 0.2);
  EXPECT_DOUBLE_EQ(p.falseNegativeRate(), 0.2);
  const auto& m = acc.perMotion();
  EXPECT_EQ(m.total, 2);
  EXPECT_EQ(m.true_pos, 1);
  EXPECT_EQ(m.false_neg, 1);
  EXPECT_EQ(m.false_pos + m.true_neg, 0);
}

TEST(Accuracy, DistanceAtTheMarginIsACollision) {
  swept::bench::MarginCounts c;
  c.add(0.005, 0.0051, 0.005);  // predicted exactly at the margin: collision; labelled just above: free
  EXPECT_EQ(c.false_pos, 1);
  EXPECT_EQ(c.labelledFree(), 1);
}

TEST(Accuracy, RejectsBadInput) {
  EXPECT_THROW(swept::bench::AccuracyAccumulator(-0.001), std::invalid_argument);
  swept::bench::AccuracyAccumulator acc(0.005);
  const std::vector<float> pred{0.01f, NAN}, label{0.01f, 0.02f};
  EXPECT_THROW(acc.addMotion(pred.data(), label.data(), 2), std::invalid_argument);
  EXPECT_THROW(acc.addMotion(pred.data(), label.data(), 0), std::invalid_argument);
  EXPECT_EQ(acc.errors().count, 0);  // the rejected motion left nothing behind
  EXPECT_EQ(acc.perPoint().total, 0);
}

// The whole bench on a hand-written dataset: a network whose output is exactly z (m) and a test
// split holding the two motions above with z set to the predictions, so the printed table must
// show the numbers worked out there. A train shard with wild labels must be ignored.
namespace {

namespace fs = std::filesystem;

void writeShard(const fs::path& dir, const std::vector<float>& z, const std::vector<float>& label,
                const std::vector<int32_t>& motion, int motions) {
  fs::create_directories(dir);
  std::vector<float> points;
  for (float v : z) points.insert(points.end(), {0.1f, -0.2f, v});
  const auto n = static_cast<int64_t>(z.size());
  swept::gen::writeNpy((dir / "points.npy").string(), "<f4", {n, 3}, points.data(), points.size() * 4);
  swept::gen::writeNpy((dir / "distance.npy").string(), "<f4", {n}, label.data(), label.size() * 4);
  swept::gen::writeNpy((dir / "motion.npy").string(), "<i4", {n}, motion.data(), motion.size() * 4);
  std::vector<float> q(static_cast<size_t>(motions) * 12, 0.25f);
  swept::gen::writeNpy((dir / "motions.npy").string(), "<f4", {motions, 12}, q.data(), q.size() * 4);
}

fs::path writeDataset(const std::string& name, const std::string& robot_hash) {
  const fs::path dir = fs::temp_directory_path() / ("swept-accuracy-test-" + name);
  fs::remove_all(dir);
  writeShard(dir / "shard-00000", {0.5f, -0.5f}, {-0.5f, 0.5f}, {0, 0}, 1);
  writeShard(dir / "shard-00001", {0.010f, 0.002f, -0.001f, 0.020f, 0.007f}, {0.012f, 0.008f, -0.003f, 0.004f, 0.030f},
             {0, 0, 0, 1, 1}, 2);
  const nlohmann::json manifest = {
      {"format", "swept-dataset"}, {"version", 1}, {"robot", "test"}, {"robot_hash", robot_hash}, {"motion_type", "linear"},
      {"dof", 6}, {"motions", 3}, {"points", 7},
      {"shards", {{{"name", "shard-00000"}, {"split", "train"}, {"motions", 1}, {"points", 2}},
                  {{"name", "shard-00001"}, {"split", "test"}, {"motions", 2}, {"points", 5}}}}};
  std::ofstream(dir / "manifest.json") << manifest.dump(2);
  return dir;
}

// distance = z: the first hidden unit carries z (undoing the input normalization), blocks add 0.
std::string writeZNetwork(const std::string& robot_hash) {
  swept::Network net = swept::Network::random(6, 4, 1, 5);
  net.info.robot = "test";
  net.info.robot_hash = robot_hash;
  net.info.motion_type = "linear";
  net.input.weight.setZero();
  net.input.bias.setZero();
  net.input.weight(0, 2) = 1.0f / net.input_scale[2];
  net.input.bias[0] = net.input_offset[2];
  net.block[0].weight.setZero();
  net.block[0].bias.setZero();
  net.output.weight.setZero();
  net.output.weight(0, 0) = 1.0f / net.output_scale;
  net.output.bias.setZero();
  const std::string path = (fs::temp_directory_path() / "swept-accuracy-z.safetensors").string();
  net.save(path);
  return path;
}

std::string run(const std::string& args, int& status) {
  FILE* pipe = popen((std::string(SWEPT_BENCH_BIN) + " accuracy " + args + " 2>&1").c_str(), "r");
  std::string out;
  char buffer[4096];
  while (size_t n = fread(buffer, 1, sizeof buffer, pipe)) out.append(buffer, n);
  status = pclose(pipe);
  return out;
}

}  // namespace

TEST(AccuracyBench, PrintsTheHandWorkedNumbersForAKnownNetwork) {
  const std::string model = writeZNetwork("hash-a");
  const fs::path data = writeDataset("match", "hash-a");
  int status = 0;
  const std::string out = run("--model " + model + " --linear-data " + data.string() + " --threads 1", status);
  ASSERT_EQ(status, 0) << out;
  EXPECT_NE(out.find("| 9.80 +- 8.35 | 23.00 | - | - | 5 |"), std::string::npos) << out;
  EXPECT_NE(out.find("| point | 5 | 3 (60.0 %) | 60.0 % | 20.0 % | 20.0 % |"), std::string::npos) << out;
  EXPECT_NE(out.find("| motion | 2 | 0 (0.0 %) | 50.0 % | 0.0 % | 50.0 % |"), std::string::npos) << out;
  EXPECT_NE(out.find("ETA"), std::string::npos) << out;
}

TEST(AccuracyBench, RefusesAModelForAnotherRobot) {
  const std::string model = writeZNetwork("hash-a");
  const fs::path data = writeDataset("mismatch", "hash-b");
  int status = 0;
  const std::string out = run("--model " + model + " --linear-data " + data.string(), status);
  EXPECT_NE(status, 0);
  EXPECT_NE(out.find("refused"), std::string::npos) << out;
  EXPECT_NE(out.find("hash-b"), std::string::npos) << out;
}

TEST(AccuracyBench, DatasetColumnsOfTheWrongTypeAreRefused) {
  const fs::path data = writeDataset("dtype", "hash-a");
  const std::vector<float> wrong(5, 0.0f);
  swept::gen::writeNpy((data / "shard-00001" / "motion.npy").string(), "<f4", {5}, wrong.data(), 20);
  const auto manifest = swept::gen::readManifest(data.string());
  ASSERT_EQ(manifest.shards.size(), 2u);
  try {
    swept::gen::readShard(manifest, manifest.shards[1]);
    FAIL() << "a float motion column was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("expected <i4 (5), got <f4 (5)"), std::string::npos) << e.what();
  }
  EXPECT_THROW(swept::gen::readManifest((data / "nothing-here").string()), std::invalid_argument);
}

// A bound-input SPLINE network is scored with the bound of the motion's spline path (the task-space
// line), as the evaluators and swept-label-bound compute it, not that of the joint-space line
// between the same ends. The network here outputs b exactly (bound as base, no correction) and the
// labels are b computed from the spline path, so the bench must print an MAE of 0.
TEST(AccuracyBench, ABoundInputSplineModelIsScoredWithItsSplinePathsBound) {
  const swept::RobotModel robot = swept::RobotModel::fromUrdfFile(SWEPT_ASSETS_DIR "/robots/kr6r900/kr6r900.urdf");
  swept::BoundInput input;
  input.clamp = 1.0;
  input.base = true;
  swept::Network net = swept::Network::random(6, 8, 1, 5, input);
  net.info.robot = robot.name();
  net.info.robot_hash = robot.urdfHash();
  net.info.motion_type = "spline";
  net.output.weight.setZero();
  net.output.bias.setZero();
  const std::string model = (fs::temp_directory_path() / "swept-accuracy-spline-b.safetensors").string();
  net.save(model);

  // The spline of tests/unit/motion, its ends as the dataset stores them (float).
  std::vector<float> q = {0.0f, -1.2f, 1.6f, 0.0f, 0.9f, 0.0f, 0.4f, -1.0f, 1.3f, 0.2f, 0.8f, 0.3f};
  Eigen::VectorXd q0(6), q1(6);
  for (int j = 0; j < 6; ++j) {
    q0[j] = q[j];
    q1[j] = q[6 + j];
  }
  const swept::SweptBound bound = swept::SweptBound::forNetwork(robot, input);
  const swept::SweptBoundMotion spline = bound.prepare(swept::Path::make(robot, swept::SplineMotion{q0, q1}));
  const swept::SweptBoundMotion linear = bound.prepare(swept::Path::make(robot, swept::LinearMotion{q0, q1}));
  std::vector<float> points, labels;
  std::vector<int32_t> motion;
  double differ = 0;  // how far the joint-space line's bound is from the spline's, summed (m)
  for (int i = 0; i < 40; ++i) {
    const float p[3] = {-0.6f + 0.03f * i, 0.2f - 0.01f * i, 0.3f + 0.02f * i};
    const float b = std::min(swept::SweptBound::lowerBound(spline, p, 1.0f), 1.0f);
    differ += std::abs(std::min(swept::SweptBound::lowerBound(linear, p, 1.0f), 1.0f) - b);
    points.insert(points.end(), p, p + 3);
    labels.push_back(b);
    motion.push_back(0);
  }
  ASSERT_GT(differ / 40, 0.001) << "the two paths' bounds must differ for the test to tell them apart";
  const fs::path dir = fs::temp_directory_path() / "swept-accuracy-test-spline-b";
  fs::remove_all(dir);
  fs::create_directories(dir / "shard-00000");
  const auto n = static_cast<int64_t>(labels.size());
  swept::gen::writeNpy((dir / "shard-00000" / "points.npy").string(), "<f4", {n, 3}, points.data(), points.size() * 4);
  swept::gen::writeNpy((dir / "shard-00000" / "distance.npy").string(), "<f4", {n}, labels.data(), labels.size() * 4);
  swept::gen::writeNpy((dir / "shard-00000" / "motion.npy").string(), "<i4", {n}, motion.data(), motion.size() * 4);
  swept::gen::writeNpy((dir / "shard-00000" / "motions.npy").string(), "<f4", {1, 12}, q.data(), q.size() * 4);
  const nlohmann::json manifest = {
      {"format", "swept-dataset"}, {"version", 1}, {"robot", robot.name()}, {"robot_hash", robot.urdfHash()},
      {"motion_type", "spline"}, {"dof", 6}, {"motions", 1}, {"points", n},
      {"shards", {{{"name", "shard-00000"}, {"split", "test"}, {"motions", 1}, {"points", n}}}}};
  std::ofstream(dir / "manifest.json") << manifest.dump(2);
  int status = 0;
  const std::string out = run("--model " + model + " --spline-data " + dir.string() + " --robot " SWEPT_ASSETS_DIR
                              "/robots/kr6r900/kr6r900.urdf --threads 1", status);
  ASSERT_EQ(status, 0) << out;
  EXPECT_NE(out.find("| - | - | 0.00 +- 0.00 | 0.00 | 40 |"), std::string::npos) << out;
}
