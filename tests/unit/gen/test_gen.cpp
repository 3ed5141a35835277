// swept-gen: sampling densities on a known shape (a sphere that does not move: volume, area and
// signed distance known in closed form), bytes independent of the thread count, resume producing
// the same bytes, the .npy files readable by numpy, and clear errors for bad flags and outputs.
#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <sstream>

#include <map>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "generator.hpp"
#include "dataset.hpp"
#include "npy.hpp"
#include "swept/motion_features.hpp"

namespace fs = std::filesystem;

namespace {

const char* kBallUrdf = R"(<?xml version="1.0"?>
<robot name="ball">
  <link name="base"><collision><origin xyz="0.1 0 0.3"/><geometry><sphere radius="0.2"/></geometry></collision></link>
  <joint name="j" type="revolute"><parent link="base"/><child link="arm"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="0" velocity="1"/></joint>
  <link name="arm"/>
</robot>)";

fs::path scratch(const std::string& name) {
  const fs::path p = fs::temp_directory_path() / ("swept_test_gen_" + name);
  fs::remove_all(p);
  return p;
}

std::string readAll(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// Every file of a dataset folder (names and bytes), the resume bookkeeping included.
std::map<std::string, std::string> snapshot(const fs::path& dir) {
  std::map<std::string, std::string> files;
  for (const auto& e : fs::recursive_directory_iterator(dir)) {
    if (e.is_regular_file()) files[fs::relative(e.path(), dir).string()] = readAll(e.path());
  }
  return files;
}

// Small but real KR6 runs: densities cut so that a motion takes a fraction of a second.
swept::gen::GenOptions smallKr6Run(const fs::path& out, int threads) {
  swept::gen::GenOptions o;
  o.robot = SWEPT_ASSETS_DIR "/robots/kr6r900/kr6r900.urdf";
  o.motions = 5;
  o.seed = 42;
  o.out = out.string();
  o.shard_motions = 2;
  o.threads = threads;
  o.quiet = true;
  o.sampling.box_density = 0.02;
  o.sampling.surface_density = 0.01;
  o.sampling.surface_cell = 0.04;
  o.sampling.surface_tolerance = 0.004;
  return o;
}

struct Run {
  int status;
  std::string output;
};

Run runBinary(const std::string& args) {
  const std::string cmd = std::string(SWEPT_GEN_BIN) + " " + args + " 2>&1";
  FILE* pipe = popen(cmd.c_str(), "r");
  std::string out;
  std::array<char, 512> buf;
  while (fgets(buf.data(), buf.size(), pipe)) out += buf.data();
  const int status = pclose(pipe);
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, out};
}

}  // namespace

TEST(SweptGen, DensitiesOnASphere) {
  const fs::path dir = scratch("ball");
  fs::create_directories(dir);
  const std::string urdf = (dir / "ball.urdf").string();
  std::ofstream(urdf) << kBallUrdf;
  const auto model = swept::RobotModel::fromUrdfFile(urdf);
  const swept::SweptSdf sdf(model);
  swept::gen::SamplingOptions s;  // the paper's densities
  s.box = Eigen::AlignedBox3d(Eigen::Vector3d(-0.5, -0.5, -0.2), Eigen::Vector3d(0.5, 0.5, 0.8));  // 1000 dm^3
  swept::SweptSdf::Sweep sweep;
  const auto m = swept::gen::generateMotion(sdf, swept::MotionType::Linear, s, 3, 0, sweep);
  EXPECT_EQ(m.uniform, 250);  // 0.25 per dm^3
  const double area_cm2 = 4 * std::numbers::pi * 20.0 * 20.0;
  EXPECT_NEAR(m.surface / (0.2 * area_cm2), 1.0, 0.10) << m.surface << " surface points";
  EXPECT_EQ(m.gaussian, 2 * m.surface);
  EXPECT_EQ(m.segment, m.surface);
  ASSERT_EQ(static_cast<int64_t>(m.distance.size()), m.uniform + m.surface + m.gaussian + m.segment);
  const Eigen::Vector3d centre(0.1, 0, 0.3);
  auto point = [&](int64_t i) { return Eigen::Vector3d(m.points[3 * i], m.points[3 * i + 1], m.points[3 * i + 2]); };
  // Labels: the sphere's signed distance, to float precision, for every point.
  for (int64_t i = 0; i < static_cast<int64_t>(m.distance.size()); ++i) {
    ASSERT_NEAR(m.distance[i], (point(i) - centre).norm() - 0.2, 2e-6) << i;
  }
  // Uniform points fill the box; surface points sit on the mesh (within the grid's error);
  // Gaussian points spread with sigma per axis; segment points lie inside the (convex) sphere.
  double spread = 0;
  for (int64_t i = 0; i < m.surface; ++i) {
    const int64_t si = m.uniform + i;
    EXPECT_LT(std::abs(m.distance[si]), 0.002);
    for (int g = 0; g < 2; ++g) spread += (point(m.uniform + m.surface + 2 * i + g) - point(si)).squaredNorm();
    EXPECT_LT(m.distance[m.uniform + m.surface + m.gaussian + i], 0.002);
  }
  EXPECT_NEAR(std::sqrt(spread / (3.0 * m.gaussian)), 0.003, 0.0003);
  fs::remove_all(dir);
}

TEST(SweptGen, SameBytesWhateverTheThreadCountAndOnResume) {
  const fs::path one = scratch("t1"), two = scratch("t2");
  const auto s1 = swept::gen::runGenerator(smallKr6Run(one, 1));
  const auto s2 = swept::gen::runGenerator(smallKr6Run(two, 2));
  EXPECT_EQ(s1.points, s2.points);
  const auto a = snapshot(one), b = snapshot(two);
  // 5 motions split 3/1/1; shards of 2: train [0,1] [2], val [3], test [4]; 6 files each.
  EXPECT_EQ(a.size(), 2 + 4 * 6u) << "manifest, run record and 4 shards";
  EXPECT_TRUE(a == b) << "thread count changed the bytes";

  // Interrupt: drop a shard and the manifest, leave a half-written temporary shard behind.
  fs::remove_all(two / "shard-00001");
  fs::remove(two / "manifest.json");
  fs::create_directories(two / ".tmp-shard-00001");
  std::ofstream(two / ".tmp-shard-00001" / "points.npy") << "partial";
  const auto resumed = swept::gen::runGenerator(smallKr6Run(two, 2));
  EXPECT_EQ(resumed.motions_done_now, 1);  // only the missing shard's motion
  EXPECT_TRUE(snapshot(two) == a) << "resume changed the bytes";

  // Another seed in the same folder is refused instead of mixing datasets.
  auto other = smallKr6Run(two, 2);
  other.seed = 43;
  EXPECT_THROW(swept::gen::runGenerator(other), std::invalid_argument);

  // The manifest and the columns agree, in the fixed format.
  std::ifstream in(one / "manifest.json");
  const auto manifest = nlohmann::json::parse(in);
  EXPECT_EQ(manifest["format"], "swept-dataset");
  EXPECT_EQ(manifest["version"], 1);
  EXPECT_EQ(manifest["motions"], 5);
  int64_t points = 0;
  for (const auto& shard : manifest["shards"]) {
    const std::string name = shard["name"];
    const auto h = swept::gen::readNpyHeader((one / name / "points.npy").string());
    EXPECT_EQ(h.descr, "<f4");
    ASSERT_EQ(h.shape.size(), 2u);
    EXPECT_EQ(h.shape[0], shard["points"].get<int64_t>());
    EXPECT_EQ(h.shape[1], 3);
    EXPECT_EQ(swept::gen::readNpyHeader((one / name / "motions.npy").string()).shape,
              (std::vector<int64_t>{shard["motions"].get<int64_t>(), 12}));
    EXPECT_EQ(swept::gen::readNpyHeader((one / name / "motion_id.npy").string()).descr, "<i8");
    points += shard["points"].get<int64_t>();
  }
  EXPECT_EQ(manifest["points"], points);
  EXPECT_EQ(manifest["shards"][0]["split"], "train");
  EXPECT_EQ(manifest["shards"][2]["split"], "val");
  EXPECT_EQ(manifest["shards"][3]["split"], "test");

  // numpy reads the columns as they are meant (when the training Python is on this machine).
  if (fs::exists("/usr/bin/python3")) {
    const std::string script = "import numpy as n; d='" + (one / "shard-00000").string() +
                               "'; p=n.load(d+'/points.npy'); s=n.load(d+'/distance.npy'); m=n.load(d+'/motion.npy'); "
                               "q=n.load(d+'/motions.npy'); i=n.load(d+'/motion_id.npy'); "
                               "assert p.dtype==n.float32 and p.shape==(len(s),3) and s.dtype==n.float32; "
                               "assert m.dtype==n.int32 and m.max()==len(q)-1 and q.shape[1]==12; "
                               "assert i.dtype==n.int64 and list(i)==[0,1]";
    EXPECT_EQ(std::system(("/usr/bin/python3 -c \"" + script + "\"").c_str()), 0);
  }
  fs::remove_all(one);
  fs::remove_all(two);
}

// Many jobs, one dataset (issue 12): each job makes a shard range into one folder; only the run
// that finds every shard writes the manifest, and the bytes are those of a single run.
TEST(SweptGen, ShardRangesFromSeveralJobsGiveTheBytesOfOneRun) {
  const fs::path whole = scratch("whole"), parts = scratch("parts");
  swept::gen::runGenerator(smallKr6Run(whole, 2));
  auto job = smallKr6Run(parts, 1);
  job.shard_first = 0;
  job.shard_end = 2;
  const auto first = swept::gen::runGenerator(job);
  EXPECT_EQ(first.shards, 4);
  EXPECT_EQ(first.shards_present, 2);
  EXPECT_FALSE(first.manifest_written);
  EXPECT_FALSE(fs::exists(parts / "manifest.json")) << "a partial dataset must not look whole";
  EXPECT_EQ(first.motions_done_now, 3);  // shards 0 and 1 hold motions 0, 1 and 2
  job.shard_first = 2;
  job.shard_end = -1;
  const auto last = swept::gen::runGenerator(job);
  EXPECT_TRUE(last.manifest_written);
  EXPECT_EQ(last.motions_done_now, 2);
  EXPECT_TRUE(snapshot(parts) == snapshot(whole)) << "shard ranges changed the bytes";

  // A shard range past the plan is refused with the plan's size.
  job.shard_first = 7;
  job.shard_end = 9;
  try {
    swept::gen::runGenerator(job);
    ADD_FAILURE() << "expected --shards 7:9 of 4 shards to be refused";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("the dataset has shards 0:4"), std::string::npos) << e.what();
  }
  fs::remove_all(whole);
  fs::remove_all(parts);
}

// A test-only set (--splits 0,0,1): every shard is in the test split, and its motions are those a
// default run with the same seed draws (motion i depends only on the seed and i).
TEST(SweptGen, TestOnlySplitKeepsTheMotionsOfTheSeed) {
  const fs::path dir = scratch("testonly"), ref = scratch("testonly_ref");
  auto o = smallKr6Run(dir, 2);
  o.splits = {0, 0, 1};
  swept::gen::runGenerator(o);
  std::ifstream in(dir / "manifest.json");
  const auto manifest = nlohmann::json::parse(in);
  ASSERT_EQ(manifest["shards"].size(), 3u);  // 5 test motions in shards of 2
  for (const auto& shard : manifest["shards"]) EXPECT_EQ(shard["split"], "test");
  EXPECT_EQ(manifest["split"]["test"], 1.0);
  swept::gen::runGenerator(smallKr6Run(ref, 2));
  // Default plan: shard-00000 holds motions 0 and 1 in both runs.
  EXPECT_EQ(readAll(dir / "shard-00000" / "motions.npy"), readAll(ref / "shard-00000" / "motions.npy"));
  EXPECT_EQ(readAll(dir / "shard-00000" / "distance.npy"), readAll(ref / "shard-00000" / "distance.npy"));
  fs::remove_all(dir);
  fs::remove_all(ref);
}

TEST(SweptGen, BadFlagsAndOutputsGetClearErrors) {
  const std::string robot = std::string("--robot ") + SWEPT_ASSETS_DIR "/robots/kr6r900/kr6r900.urdf";
  const std::string out = scratch("flags").string();
  auto r = runBinary(robot + " --motion circle --motions 1 --seed 1 --out " + out);
  EXPECT_NE(r.status, 0);
  EXPECT_NE(r.output.find("--motion"), std::string::npos) << r.output;
  r = runBinary(robot + " --motions -1 --seed 1 --out " + out);
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.output.find("--motions: expected a count >= 0, got -1"), std::string::npos) << r.output;
  r = runBinary(robot + " --motions 1 --seed 1 --sigma 0 --out " + out);
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.output.find("--sigma: expected a value > 0"), std::string::npos) << r.output;
  r = runBinary(robot + " --motions 1 --seed 1 --box 1,2,3 --out " + out);
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.output.find("--box: expected xmin,ymin,zmin,xmax,ymax,zmax"), std::string::npos) << r.output;
  r = runBinary("--motions 1 --seed 1 --out " + out);
  EXPECT_NE(r.status, 0);
  EXPECT_NE(r.output.find("--robot"), std::string::npos) << r.output;
  r = runBinary(robot + " --motions 1 --seed 1 --out /proc/swept-gen-cannot-write-here");
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.output.find("cannot create the output folder '/proc/swept-gen-cannot-write-here'"), std::string::npos)
      << r.output;
  r = runBinary(robot + " --motions 1 --seed 1 --splits 0.5,0.5,0.5 --out " + out);
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.output.find("--splits: expected train,val,test shares that sum to 1"), std::string::npos) << r.output;
  r = runBinary(robot + " --motions 1 --seed 1 --splits 1,0 --out " + out);
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.output.find("--splits: expected train,val,test shares"), std::string::npos) << r.output;
  r = runBinary(robot + " --motions 1 --seed 1 --shards 3:1 --out " + out);
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.output.find("--shards: expected FIRST:END with 0 <= FIRST < END"), std::string::npos) << r.output;
  r = runBinary("--robot /nonexistent.urdf --motions 1 --seed 1 --out " + out);
  EXPECT_NE(r.status, 0);
  EXPECT_NE(r.output.find("/nonexistent.urdf"), std::string::npos) << r.output;
  // Sizes that would exhaust memory or run for days are refused up front, naming the flag (they
  // ended in a crash inside TBB, std::bad_alloc or a run that never finished).
  for (const auto& [flags, message] : std::vector<std::pair<std::string, std::string>>{
           {"--motions 1 --threads 70000", "--threads: expected 0 (every core) to 1024, got 70000"},
           {"--motions 1 --surface-cell 1e-6", "--surface-cell: expected at least 0.001 m"},
           {"--motions 1 --box -1e9,-1e9,-1e9,1e9,1e9,1e9", "uniform points per motion, expected at most 2e+07"},
           {"--motions 1 --box-density 1e12", "--box-density: 8.3"},
           {"--motions 2000000000 --shard-motions 1", "expected at most 1000000 shards"},
           {"--motions 1 --surface-density 1e9", "--surface-density: 1."},
           {"--motions 1 --preview 5", "--preview: expected a motion of the dataset, 0 to 0, got 5"},
           {"--motions 1 --preview -1", "--preview: expected a motion of the dataset"}}) {
    fs::remove_all(out);
    r = runBinary(robot + " --seed 1 --quiet --out " + out + " " + flags);
    EXPECT_EQ(r.status, 2) << flags << ": " << r.output;
    EXPECT_NE(r.output.find(message), std::string::npos) << flags << ": " << r.output;
  }
  fs::remove_all(out);
}

TEST(SweptGen, ForeignRobotFlagsAndSmallRates) {
  const std::string robot = std::string("--robot ") + SWEPT_ASSETS_DIR "/robots/kr6r900/kr6r900.urdf";
  const std::string out = scratch("foreign").string();
  // A box with min > max is refused, not silently replaced by the default box.
  auto r = runBinary(robot + " --motions 1 --seed 1 --box 1,0,0,0,1,1 --out " + out);
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.output.find("--box: expected xmin < xmax"), std::string::npos) << r.output;
  // A negative seed is refused, not wrapped to 2^64 - 1.
  r = runBinary(robot + " --motions 1 --seed -1 --out " + out);
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.output.find("--seed: expected an integer 0 .. 18446744073709551615, got '-1'"), std::string::npos)
      << r.output;
  // A mesh package that is not found: the error names the flag that fixes it, and the flag does.
  const fs::path urdf = fs::path(out) / "elsewhere" / "arm.urdf";
  fs::create_directories(urdf.parent_path());
  {
    std::ofstream f(urdf);
    f << R"(<?xml version="1.0"?><robot name="arm"><link name="base"><collision><geometry>
<mesh filename="package://kr6r900/meshes/gripper_palm.stl"/></geometry></collision></link>
<joint name="j" type="revolute"><parent link="base"/><child link="tip"/><axis xyz="0 0 1"/>
<limit lower="-1" upper="1" effort="0" velocity="1"/></joint><link name="tip"/></robot>)";
  }
  const std::string args = " --motions 1 --seed 1 --box-density 0.01 --surface-density 0 --quiet --out " + out + "/data";
  r = runBinary("--robot " + urdf.string() + args);
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find("--robot"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("--package-path"), std::string::npos) << r.output;
  r = runBinary("--robot " + urdf.string() + " --package-path /nonexistent --package-path " SWEPT_ASSETS_DIR
                "/robots" + args);
  EXPECT_EQ(r.status, 0) << r.output;
  fs::remove_all(out);
  EXPECT_EQ(swept::gen::formatRate(0.0523), "0.0523");
  EXPECT_EQ(swept::gen::formatRate(3.14159), "3.14");
  EXPECT_EQ(swept::gen::formatRate(42.26), "42.3");
  EXPECT_EQ(swept::gen::formatRate(34012.4), "34012");
}

TEST(SweptGen, SplineGoalsAreReachableSoFewDrawsAreWasted) {
  // Spline motions of the KR6 drawn as the generator draws them: every returned path is feasible
  // (Path::make accepts it again) and lands on its q1, and fewer than half of all draws are
  // infeasible with the default goal span (joint-space goals wasted about 99% of them: a q1 drawn
  // in joint space is one IK branch of its pose, and the spline's continuation reaches another;
  // task-space goals anywhere still lose most draws to singularities on long lines).
  const auto model = swept::RobotModel::fromUrdfFile(SWEPT_ASSETS_DIR "/robots/kr6r900/kr6r900.urdf");
  int64_t redraws_total = 0;
  const int motions = 40;
  for (int i = 0; i < motions; ++i) {
    auto rng = swept::gen::motionRng(11, i);
    Eigen::VectorXd q0, q1;
    int redraws = 0;
    const auto path = swept::gen::drawMotion(model, swept::MotionType::Spline, rng, 1000, q0, q1, redraws,
                                             swept::gen::SamplingOptions{}.spline_goal_span);
    redraws_total += redraws;
    EXPECT_LE((path.knots().col(path.steps()) - q1).cwiseAbs().maxCoeff(), 1e-12);
    EXPECT_NO_THROW(swept::Path::make(model, swept::SplineMotion{q0, q1}));
  }
  const double share = static_cast<double>(redraws_total) / static_cast<double>(redraws_total + motions);
  std::printf("spline: %lld infeasible draws for %d motions (%.1f%% of all draws)\n",
              static_cast<long long>(redraws_total), motions, 100 * share);
  EXPECT_LT(share, 0.5);
}

TEST(SweptLabelFeatures, WritesEachShardsFeaturesAsTheLibraryComputesThem) {
  const fs::path dir = scratch("features");
  swept::gen::runGenerator(smallKr6Run(dir, 2));
  const std::string tool = SWEPT_LABEL_FEATURES_BIN;
  const std::string robot = SWEPT_ASSETS_DIR "/robots/kr6r900/kr6r900.urdf";
  auto run = [&](const std::string& args) {
    FILE* pipe = popen((tool + " " + args + " 2>&1").c_str(), "r");
    std::string out;
    std::array<char, 512> buf;
    while (fgets(buf.data(), buf.size(), pipe)) out += buf.data();
    const int status = pclose(pipe);
    return ::Run{WIFEXITED(status) ? WEXITSTATUS(status) : -1, out};
  };
  const ::Run ok = run("--robot " + robot + " --data " + dir.string() + " --quiet --s 0 0.5 1");
  ASSERT_EQ(ok.status, 0) << ok.output;
  const auto model = swept::RobotModel::fromUrdfFile(robot);
  const auto spec = swept::MotionFeatures::forRobot(model, {0.0, 0.5, 1.0});
  const auto manifest = swept::gen::readManifest(dir.string());
  const auto meta = nlohmann::json::parse(readAll(dir / "features.json"));
  EXPECT_EQ(meta["count"], spec.count());
  EXPECT_EQ(swept::MotionFeatures::fromJson(meta["spec"].dump()), spec);
  for (const auto& entry : manifest.shards) {
    const auto shard = swept::gen::readShard(manifest, entry);
    const std::string file = (dir / entry.name / "features.npy").string();
    const auto header = swept::gen::readNpyHeader(file);
    const int64_t motions = shard.motionCount(manifest.dof);
    ASSERT_EQ(header.shape, (std::vector<int64_t>{motions, spec.count()})) << file;
    const std::string bytes = readAll(file);
    for (int64_t k = 0; k < motions; ++k) {
      Eigen::VectorXd q0(6), q1(6);
      for (int j = 0; j < 6; ++j) {
        q0[j] = shard.motions[k * 12 + j];
        q1[j] = shard.motions[k * 12 + 6 + j];
      }
      std::vector<float> want(spec.count());
      spec.compute(model, swept::Path::make(model, swept::LinearMotion{q0, q1}), want.data());
      const float* got = reinterpret_cast<const float*>(bytes.data() + header.data_offset) + k * spec.count();
      for (int i = 0; i < spec.count(); ++i) ASSERT_EQ(got[i], want[i]) << file << " motion " << k << " feature " << i;
    }
  }
  // Bad input: another robot, and path parameters out of order, each named.
  const ::Run other = run("--robot " SWEPT_ASSETS_DIR "/robots/kr6r900_mesh/kr6r900_mesh.urdf --data " + dir.string());
  EXPECT_EQ(other.status, 2);
  EXPECT_NE(other.output.find("urdf hash"), std::string::npos) << other.output;
  const ::Run order = run("--robot " + robot + " --data " + dir.string() + " --s 0.5 0.2");
  EXPECT_EQ(order.status, 2);
  EXPECT_NE(order.output.find("--s: "), std::string::npos) << order.output;
  fs::remove_all(dir);
}

TEST(Npy, AFortranOrderArrayIsRefusedNotReadTransposed) {
  // numpy.save of a Fortran-ordered array writes fortran_order True; read as C order, every
  // point's coordinates would be another point's (the labels came out up to 1 m off).
  const fs::path dir = scratch("npy");
  fs::create_directories(dir);
  const std::vector<float> data = {1, 2, 3, 4, 5, 6};
  const std::string c_order = (dir / "c.npy").string();
  swept::gen::writeNpy(c_order, "<f4", {2, 3}, data.data(), data.size() * sizeof(float));
  EXPECT_EQ(swept::gen::readNpyHeader(c_order).shape, (std::vector<int64_t>{2, 3}));
  std::string bytes = readAll(c_order);
  const size_t at = bytes.find("'fortran_order': False");
  ASSERT_NE(at, std::string::npos);
  bytes.replace(at, 22, "'fortran_order': True ");  // same length: the header stays aligned
  const std::string f_order = (dir / "f.npy").string();
  std::ofstream(f_order, std::ios::binary) << bytes;
  try {
    swept::gen::readNpyHeader(f_order);
    ADD_FAILURE() << "expected a Fortran-order file to be refused";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("expected a C-order array"), std::string::npos) << e.what();
  }
  fs::remove_all(dir);
}
