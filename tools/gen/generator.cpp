#include "generator.hpp"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <mutex>
#include <numbers>
#include <optional>
#include <stdexcept>

#include <nlohmann/json.hpp>
#include <tbb/global_control.h>
#include <tbb/info.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#define STB_IMAGE_WRITE_IMPLEMENTATION
#define STB_IMAGE_WRITE_STATIC
#include <stb/stb_image_write.h>

#include "npy.hpp"
#include "swept/error.hpp"
#include "swept/kinematics.hpp"
#include "swept/mesh_io.hpp"
#include "swept/shape_sdf.hpp"
#include "swept/swept_surface.hpp"

// A switch over MotionType below that misses a value is an error, not a warning: a new motion type
// must be decided here (CONTRIBUTING.md).
#pragma GCC diagnostic error "-Wswitch"

namespace fs = std::filesystem;
using json = nlohmann::json;

namespace swept::gen {

namespace {

// Uniform double in [0, 1) from the top 53 bits: the same on every platform (the standard's
// distributions are not specified bit for bit).
inline double uniform01(std::mt19937_64& rng) { return static_cast<double>(rng() >> 11) * 0x1.0p-53; }

// Standard normal by Box-Muller, for the same reason.
inline double normal01(std::mt19937_64& rng) {
  const double u1 = 1.0 - uniform01(rng), u2 = uniform01(rng);
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(2 * std::numbers::pi * u2);
}

uint64_t splitmix64(uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

Eigen::VectorXd drawQ(const RobotModel& model, std::mt19937_64& rng) {
  const Eigen::VectorXd lo = model.samplingLower(), hi = model.samplingUpper();
  Eigen::VectorXd q(model.dof());
  for (int i = 0; i < model.dof(); ++i) q[i] = lo[i] + (hi[i] - lo[i]) * uniform01(rng);
  return q;
}

struct ShardPlan {
  int index = 0;
  std::string name, split;
  int64_t first = 0, count = 0;  // global motion indices [first, first + count)
};

std::vector<ShardPlan> planShards(int64_t motions, int shard_motions, const std::array<double, 3>& splits) {
  const int64_t train = std::llround(splits[0] * motions), val = std::llround(splits[1] * motions);
  const int64_t sizes[3] = {train, val, motions - train - val};
  const char* names[3] = {"train", "val", "test"};
  std::vector<ShardPlan> plan;
  int64_t at = 0;
  for (int s = 0; s < 3; ++s) {
    for (int64_t done = 0; done < sizes[s]; done += shard_motions) {
      ShardPlan p;
      p.index = static_cast<int>(plan.size());
      char name[32];
      std::snprintf(name, sizeof name, "shard-%05d", p.index);
      p.name = name;
      p.split = names[s];
      p.first = at + done;
      p.count = std::min<int64_t>(shard_motions, sizes[s] - done);
      plan.push_back(p);
    }
    at += sizes[s];
  }
  return plan;
}

json samplingJson(const SamplingOptions& s, const Eigen::AlignedBox3d& box) {
  return {{"box_density_per_dm3", s.box_density},
          {"surface_density_per_cm2", s.surface_density},
          {"gaussian_per_surface_point", s.gaussian_per_surface},
          {"gaussian_sigma_m", s.gaussian_sigma},
          {"segment_per_surface_point", s.segment_per_surface},
          {"box_min_m", {box.min().x(), box.min().y(), box.min().z()}},
          {"box_max_m", {box.max().x(), box.max().y(), box.max().z()}},
          {"surface_mesh", "marching tetrahedra"},
          {"surface_cell_m", s.surface_cell},
          {"surface_tolerance_m", s.surface_tolerance},
          {"label_tolerance_m", s.sdf_tolerance},
          {"spline_goal_span_rad", s.spline_goal_span},
          {"collision_variant", "detailed"},
          {"point_order", "uniform, surface, gaussian, segment (per motion)"}};
}

void validate(const GenOptions& o) {
  auto bad = [](const std::string& what) { throw std::invalid_argument(what); };
  if (o.robot.empty()) bad("--robot: expected a URDF path, got nothing");
  if (o.out.empty()) bad("--out: expected an output folder, got nothing");
  if (o.motions < 0) bad("--motions: expected a count >= 0, got " + std::to_string(o.motions));
  if (o.shard_motions < 1) bad("--shard-motions: expected >= 1, got " + std::to_string(o.shard_motions));
  requireThreads(o.threads);
  if (o.shard_motions >= 1 && o.motions / o.shard_motions + 3 > kMaxShards) {
    bad("--motions " + std::to_string(o.motions) + " in shards of --shard-motions " + std::to_string(o.shard_motions) +
        ": expected at most " + std::to_string(kMaxShards) + " shards");
  }
  if (!isSegmentType(o.motion)) bad("--motion: expected " + motionTypeList(true) + ", got " + toString(o.motion));
  const auto& s = o.sampling;
  auto positive = [&](double v, const char* flag) {
    if (!(v > 0) || !std::isfinite(v)) bad(std::string(flag) + ": expected a value > 0, got " + std::to_string(v));
  };
  auto nonnegative = [&](double v, const char* flag) {
    if (!(v >= 0) || !std::isfinite(v)) bad(std::string(flag) + ": expected a value >= 0, got " + std::to_string(v));
  };
  nonnegative(s.box_density, "--box-density");
  nonnegative(s.surface_density, "--surface-density");
  positive(s.gaussian_sigma, "--sigma");
  if (s.gaussian_per_surface < 0) bad("--gaussian-per-surface: expected >= 0, got " + std::to_string(s.gaussian_per_surface));
  if (s.segment_per_surface < 0) bad("--segment-per-surface: expected >= 0, got " + std::to_string(s.segment_per_surface));
  positive(s.surface_cell, "--surface-cell");
  if (s.surface_cell < kMinSurfaceCell) {
    bad("--surface-cell: expected at least " + numberText(kMinSurfaceCell) + " m (a finer grid takes hours per motion), got " +
        numberText(s.surface_cell));
  }
  positive(s.surface_tolerance, "--surface-tolerance");
  positive(s.sdf_tolerance, "--tolerance");
  if (s.max_redraws < 1) bad("--max-redraws: expected >= 1, got " + std::to_string(s.max_redraws));
  nonnegative(s.spline_goal_span, "--spline-goal-span");
  if (!s.box.isEmpty() && (s.box.sizes().array() <= 0).any()) bad("--box: expected min < max on every axis");
  if (!s.box.isEmpty() && s.box.volume() * 1000.0 * s.box_density > kMaxPointsPerMotion) {
    bad("--box and --box-density: " + numberText(s.box.volume() * 1000.0 * s.box_density) +
        " uniform points per motion, expected at most " + numberText(kMaxPointsPerMotion));
  }
  double sum = 0;
  for (double f : o.splits) {
    if (!(f >= 0) || !std::isfinite(f)) bad("--splits: expected three shares >= 0 (train,val,test), got " + std::to_string(f));
    sum += f;
  }
  if (std::abs(sum - 1) > 1e-9) bad("--splits: expected train,val,test shares that sum to 1, got a sum of " + std::to_string(sum));
  if (o.shard_first < 0) bad("--shards: expected a first shard >= 0, got " + std::to_string(o.shard_first));
  if (o.shard_end >= 0 && o.shard_end <= o.shard_first) {
    bad("--shards: expected FIRST:END with END > FIRST, got " + std::to_string(o.shard_first) + ":" + std::to_string(o.shard_end));
  }
}

std::string formatSeconds(double s) {
  char buf[32];
  if (!std::isfinite(s)) return "?";
  if (s < 60) std::snprintf(buf, sizeof buf, "%.0fs", s);
  else if (s < 3600) std::snprintf(buf, sizeof buf, "%dm%02ds", int(s) / 60, int(s) % 60);
  else std::snprintf(buf, sizeof buf, "%dh%02dm", int(s) / 3600, (int(s) % 3600) / 60);
  return buf;
}

void writeShard(const fs::path& dir, const ShardPlan& plan, const std::vector<MotionSample>& samples, int dof) {
  const fs::path tmp = dir / (".tmp-" + plan.name);
  fs::remove_all(tmp);
  fs::create_directories(tmp);
  std::vector<float> points, distance, motions;
  std::vector<int32_t> motion;
  std::vector<int64_t> ids;
  int64_t redraws = 0;
  for (size_t m = 0; m < samples.size(); ++m) {
    const auto& s = samples[m];
    points.insert(points.end(), s.points.begin(), s.points.end());
    distance.insert(distance.end(), s.distance.begin(), s.distance.end());
    motion.insert(motion.end(), s.distance.size(), static_cast<int32_t>(m));
    for (int i = 0; i < dof; ++i) motions.push_back(static_cast<float>(s.q0[i]));
    for (int i = 0; i < dof; ++i) motions.push_back(static_cast<float>(s.q1[i]));
    ids.push_back(plan.first + static_cast<int64_t>(m));
    redraws += s.redraws;
  }
  const int64_t P = static_cast<int64_t>(distance.size()), M = static_cast<int64_t>(samples.size());
  writeNpy((tmp / "points.npy").string(), "<f4", {P, 3}, points.data(), points.size() * sizeof(float));
  writeNpy((tmp / "distance.npy").string(), "<f4", {P}, distance.data(), distance.size() * sizeof(float));
  writeNpy((tmp / "motion.npy").string(), "<i4", {P}, motion.data(), motion.size() * sizeof(int32_t));
  writeNpy((tmp / "motions.npy").string(), "<f4", {M, 2 * dof}, motions.data(), motions.size() * sizeof(float));
  writeNpy((tmp / "motion_id.npy").string(), "<i8", {M}, ids.data(), ids.size() * sizeof(int64_t));
  {
    std::ofstream info(tmp / "info.json");
    info << json{{"motions", M}, {"points", P}, {"infeasible_redraws", redraws}, {"split", plan.split}}.dump() << "\n";
    if (!info) throw std::runtime_error("cannot write '" + (tmp / "info.json").string() + "'");
  }
  // The rename is what makes a shard exist: an interrupted run leaves only a .tmp- folder.
  fs::remove_all(dir / plan.name);
  fs::rename(tmp, dir / plan.name);
}

}  // namespace

void requireThreads(int threads) {
  if (threads < 0 || threads > kMaxThreads) {
    throw std::invalid_argument("--threads: expected 0 (every core) to " + std::to_string(kMaxThreads) + ", got " +
                                std::to_string(threads));
  }
}

std::string formatRate(double rate) {
  char buf[32];
  if (!std::isfinite(rate)) return "?";
  if (rate >= 100) std::snprintf(buf, sizeof buf, "%.0f", rate);
  else if (rate >= 10) std::snprintf(buf, sizeof buf, "%.1f", rate);
  else std::snprintf(buf, sizeof buf, "%.3g", rate);
  return buf;
}

RobotModel loadRobot(const std::string& robot, const std::vector<std::string>& package_path) {
  LoadOptions options;
  options.package_path = package_path;
  try {
    return RobotModel::fromUrdfFile(robot, options);
  } catch (const RobotDescriptionError& e) {
    throw std::invalid_argument("--robot '" + robot + "': " + e.what());
  }
}

Eigen::AlignedBox3d robotBox(const RobotModel& model) {
  std::mt19937_64 rng(0x5eed);
  FkWorkspace ws(model);
  struct Bound {
    int link;
    Eigen::Vector3d center_L;
    double radius;
  };
  std::vector<Bound> bounds;
  for (int li = 0; li < static_cast<int>(model.links().size()); ++li) {
    for (const auto& ce : model.collision(li, CollisionVariant::Detailed)) {
      const BoundingSphere s = boundingSphere(ce.shape);
      bounds.push_back({li, ce.X_LG * s.center, s.radius});
    }
  }
  Eigen::AlignedBox3d box;
  for (int n = 0; n < 20000; ++n) {
    forwardKinematics(model, ws, drawQ(model, rng));
    for (const auto& b : bounds) {
      const Eigen::Vector3d c = ws.X_WL[b.link] * b.center_L;
      box.extend(Eigen::Vector3d(c.array() - b.radius));
      box.extend(Eigen::Vector3d(c.array() + b.radius));
    }
  }
  box.min().array() -= 0.05;
  box.max().array() += 0.05;
  return box;
}

std::mt19937_64 motionRng(uint64_t seed, int64_t index) {
  std::seed_seq seq{static_cast<uint32_t>(splitmix64(seed) & 0xffffffffu), static_cast<uint32_t>(splitmix64(seed) >> 32),
                    static_cast<uint32_t>(splitmix64(static_cast<uint64_t>(index) ^ 0xA5A5A5A5ull) & 0xffffffffu),
                    static_cast<uint32_t>(static_cast<uint64_t>(index) >> 32)};
  return std::mt19937_64(seq);
}

namespace {

// The configuration in which the flange, led along the spline's straight line (and slerp) from
// FK(q0) to the pose X_W1 by IK seeded from the previous step, arrives; the same steps as
// Path's spline construction. False when IK fails on the way. Following the line is what finds a
// q1 that a spline from q0 can land on: a q1 drawn in joint space is one of up to eight IK
// branches of its pose, and the spline lands on the one its continuation reaches.
bool followLine(const RobotModel& model, FkWorkspace& ws, const Eigen::VectorXd& q0, const Pose& X_W1,
                const PathOptions& options, Eigen::VectorXd& q1) {
  const int tip = model.flangeLink();
  forwardKinematics(model, ws, q0);
  const Pose X_W0 = ws.X_WL[tip];
  const Eigen::Quaterniond r0(X_W0.linear()), r1(X_W1.linear());
  const double length = std::hypot((X_W1.translation() - X_W0.translation()).norm(),
                                   options.spline_rotation_radius * r0.angularDistance(r1));
  const int steps = std::max(options.spline_min_steps, static_cast<int>(std::ceil(length / options.spline_step)));
  q1 = q0;
  for (int k = 1; k <= steps; ++k) {
    const double s = static_cast<double>(k) / steps;
    Pose X = Pose::Identity();
    X.translation() = X_W0.translation() + s * (X_W1.translation() - X_W0.translation());
    X.linear() = r0.slerp(s, r1).toRotationMatrix();
    const IkResult ik = inverseKinematics(model, ws, tip, X, q1, options.ik);
    if (!ik.converged || (ik.q - q1).cwiseAbs().maxCoeff() > options.spline_max_joint_step) return false;
    q1 = ik.q;
  }
  return true;
}

Path drawLinear(const RobotModel& model, std::mt19937_64& rng, Eigen::VectorXd& q0, Eigen::VectorXd& q1) {
  q0 = drawQ(model, rng);
  q1 = drawQ(model, rng);
  return Path::make(model, LinearMotion{q0, q1});
}

Path drawSpline(const RobotModel& model, std::mt19937_64& rng, int max_redraws, Eigen::VectorXd& q0,
                Eigen::VectorXd& q1, int& redraws, double goal_span) {
  // Spline: q0 uniform in the limits; the goal a task-space pose the arm can reach, the flange
  // pose of a second configuration (uniform in the limits, or within goal_span of q0 per joint);
  // q1 where following the line from q0 arrives. Path
  // then checks the whole motion (IK, branch jumps, singularities, landing on q1) as for any
  // spline, and a failure is an infeasible draw, counted and drawn again.
  // This draw's own workspace (the model-plus-workspace rule; no per-thread state keyed by the
  // model's address): one allocation per motion, against dozens of IK solves.
  FkWorkspace ws(model);
  const PathOptions options;
  for (;;) {
    q0 = drawQ(model, rng);
    Eigen::VectorXd target = drawQ(model, rng);
    if (goal_span > 0) {
      // The same uniform draw mapped to q0 +- goal_span per joint, clamped to the limits.
      const Eigen::VectorXd lo = model.samplingLower(), hi = model.samplingUpper();
      const Eigen::VectorXd unit = (2 * target - lo - hi).cwiseQuotient(hi - lo);  // in [-1, 1]
      target = (q0 + goal_span * unit).cwiseMax(lo).cwiseMin(hi);
    }
    forwardKinematics(model, ws, target);
    const Pose X_W1 = ws.X_WL[model.flangeLink()];
    if (followLine(model, ws, q0, X_W1, options, q1)) {
      // IK keeps iterates within the limits; a last check guards the contract of SplineMotion.
      bool within = true;
      try {
        model.checkConfiguration(q1, "q1");
      } catch (const std::invalid_argument&) {
        within = false;
      }
      if (within) {
        if (auto path = Path::tryMake(model, SplineMotion{q0, q1}, options)) return std::move(*path);
      }
    }
    if (++redraws >= max_redraws) {
      throw std::runtime_error("no feasible spline motion in " + std::to_string(max_redraws) + " draws");
    }
  }
}

}  // namespace

Path drawMotion(const RobotModel& model, MotionType type, std::mt19937_64& rng, int max_redraws, Eigen::VectorXd& q0,
                Eigen::VectorXd& q1, int& redraws, double goal_span) {
  redraws = 0;
  switch (type) {
    case MotionType::Linear: return drawLinear(model, rng, q0, q1);
    case MotionType::Spline: return drawSpline(model, rng, max_redraws, q0, q1, redraws, goal_span);
    case MotionType::Composite: break;
  }
  throw std::invalid_argument(std::string("drawMotion: expected a segment type (") + motionTypeList(true) + "), got " +
                              toString(type));
}

MotionSample generateMotion(const SweptSdf& sdf, MotionType type, const SamplingOptions& s, uint64_t seed,
                            int64_t index, SweptSdf::Sweep& sweep) {
  const RobotModel& model = sdf.model();
  std::mt19937_64 rng = motionRng(seed, index);
  MotionSample out;
  const Path path = drawMotion(model, type, rng, s.max_redraws, out.q0, out.q1, out.redraws, s.spline_goal_span);
  sdf.prepare(path, sweep);
  const Eigen::AlignedBox3d box = s.box;
  // Uniform points in the fixed box: the same count for every motion.
  if (box.volume() * 1000.0 * s.box_density > kMaxPointsPerMotion) {
    throw std::invalid_argument("--box-density: " + numberText(box.volume() * 1000.0 * s.box_density) +
                                " uniform points per motion in the box, expected at most " + numberText(kMaxPointsPerMotion));
  }
  out.uniform = std::llround(box.volume() * 1000.0 * s.box_density);
  std::vector<Eigen::Vector3d> points;
  points.reserve(static_cast<size_t>(out.uniform));
  for (int64_t i = 0; i < out.uniform; ++i) {
    const double x = uniform01(rng), y = uniform01(rng), z = uniform01(rng);
    points.push_back(box.min() + box.sizes().cwiseProduct(Eigen::Vector3d(x, y, z)));
  }
  if (s.surface_density > 0) {
    const TriangleMesh mesh = sweptSurface(sweep, {.cell = s.surface_cell, .tolerance = s.surface_tolerance});
    out.surface_area = surfaceArea(mesh);
    const double per_surface = 1.0 + s.gaussian_per_surface + s.segment_per_surface;
    if (out.surface_area * 1e4 * s.surface_density * per_surface > kMaxPointsPerMotion) {
      throw std::invalid_argument("--surface-density: " + numberText(out.surface_area * 1e4 * s.surface_density * per_surface) +
                                  " surface, Gaussian and segment points for motion " + std::to_string(index) + " (" +
                                  numberText(out.surface_area) + " m^2 of swept surface), expected at most " +
                                  numberText(kMaxPointsPerMotion));
    }
    out.surface = std::llround(out.surface_area * 1e4 * s.surface_density);
    const auto surface = sampleSurface(mesh, out.surface, [&] { return uniform01(rng); });
    points.insert(points.end(), surface.begin(), surface.end());
    for (const auto& p : surface) {
      for (int g = 0; g < s.gaussian_per_surface; ++g) {
        const double a = normal01(rng), b = normal01(rng), c = normal01(rng);
        points.push_back(p + s.gaussian_sigma * Eigen::Vector3d(a, b, c));
      }
    }
    out.gaussian = out.surface * s.gaussian_per_surface;
    for (const auto& p : surface) {
      for (int g = 0; g < s.segment_per_surface; ++g) {
        const auto& other = surface[static_cast<size_t>(rng() % static_cast<uint64_t>(surface.size()))];
        points.push_back(p + uniform01(rng) * (other - p));
      }
    }
    out.segment = out.surface * s.segment_per_surface;
  }
  out.points.resize(points.size() * 3);
  out.distance.resize(points.size());
  for (size_t i = 0; i < points.size(); ++i) {
    for (int a = 0; a < 3; ++a) out.points[3 * i + a] = static_cast<float>(points[i][a]);
  }
  // Label in Morton order of 2 cm cells: neighbouring points read the same rows of the sweep's
  // pose table, which then stay in cache, and each search starts where the previous point had its
  // minimum (SweptSdf::Sweep::WarmStart), which nearly halves the KR6's labelling time. A label then
  // depends on the points before it, within the tolerance; the order is a function of the
  // motion's points alone, so a motion's bytes are the same on any thread count or resume.
  std::vector<std::pair<uint64_t, uint32_t>> order(points.size());
  for (size_t i = 0; i < points.size(); ++i) {
    uint64_t code = 0;
    for (int a = 0; a < 3; ++a) {
      const auto cell = static_cast<uint64_t>(std::clamp((points[i][a] + 10.0) / 0.02, 0.0, 2097151.0));
      for (int bit = 0; bit < 21; ++bit) code |= ((cell >> bit) & 1u) << (3 * bit + a);
    }
    order[i] = {code, static_cast<uint32_t>(i)};
  }
  std::sort(order.begin(), order.end());
  SweptSdf::Sweep::WarmStart warm;
  for (const auto& [code, i] : order) {
    // Label the point as stored (float), so that label and point agree exactly.
    const Eigen::Vector3d stored(out.points[3 * i], out.points[3 * i + 1], out.points[3 * i + 2]);
    out.distance[i] = static_cast<float>(sweep.distance(stored, warm));
  }
  return out;
}

RunSummary runGenerator(const GenOptions& options_in) {
  GenOptions o = options_in;
  validate(o);
  const auto start = std::chrono::steady_clock::now();
  const RobotModel model = loadRobot(o.robot, o.package_path);
  if (o.sampling.box.isEmpty()) o.sampling.box = robotBox(model);
  const SweptSdf sdf(model, CollisionVariant::Detailed, o.sampling.sdf_tolerance);
  const fs::path dir(o.out);
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec || !fs::is_directory(dir)) {
    throw std::runtime_error("cannot create the output folder '" + o.out + "': " +
                             (ec ? ec.message() : std::string("not a folder")));
  }
  // The parameters of the run: a resumed run must have the same, or it would mix datasets.
  json params = {{"robot_hash", model.urdfHash()}, {"motion_type", toString(o.motion)}, {"motions", o.motions},
                 {"seed", o.seed}, {"shard_motions", o.shard_motions}, {"sampling", samplingJson(o.sampling, o.sampling.box)},
                 {"splits", o.splits},
                 {"generator", std::string("swept-gen ") + kVersion}};
  const fs::path params_path = dir / ".swept-gen-run.json";
  if (fs::exists(params_path)) {
    std::ifstream in(params_path);
    json previous;
    try {
      in >> previous;
    } catch (const std::exception&) {
      previous = nullptr;
    }
    if (previous != params) {
      throw std::invalid_argument("--out: '" + o.out + "' holds a run with other parameters (" + params_path.string() +
                                  "); expected the same robot, motion type, count, seed and sampling to resume, "
                                  "or use an empty folder");
    }
  } else {
    std::ofstream out(params_path);
    out << params.dump(2) << "\n";
    if (!out) throw std::runtime_error("cannot write to the output folder '" + o.out + "'");
  }
  for (const auto& entry : fs::directory_iterator(dir)) {
    if (entry.path().filename().string().rfind(".tmp-", 0) == 0) fs::remove_all(entry.path());
  }

  const auto plan = planShards(o.motions, o.shard_motions, o.splits);
  const int plan_end = static_cast<int>(plan.size());
  if (o.shard_first > 0 && o.shard_first >= plan_end) {
    throw std::invalid_argument("--shards: the dataset has shards 0:" + std::to_string(plan_end) + ", got a first shard of " +
                                std::to_string(o.shard_first));
  }
  const int shard_end = o.shard_end < 0 ? plan_end : std::min(o.shard_end, plan_end);
  struct ShardState {
    std::vector<MotionSample> samples;
    std::atomic<int64_t> remaining{0};
    int64_t points = 0, redraws = 0;
    bool done = false;
  };
  std::vector<std::unique_ptr<ShardState>> state;
  std::vector<std::pair<int, int64_t>> todo;  // (shard, motion within shard)
  RunSummary summary;
  for (const auto& p : plan) {
    auto st = std::make_unique<ShardState>();
    const fs::path info_path = dir / p.name / "info.json";
    if (fs::exists(info_path)) {
      std::ifstream in(info_path);
      json info;
      in >> info;
      if (info.value("motions", int64_t(-1)) == p.count) {
        st->done = true;
        st->points = info.at("points").get<int64_t>();
        st->redraws = info.at("infeasible_redraws").get<int64_t>();
      }
    }
    if (!st->done && p.index >= o.shard_first && p.index < shard_end) {
      st->samples.resize(static_cast<size_t>(p.count));
      st->remaining = p.count;
      for (int64_t m = 0; m < p.count; ++m) todo.emplace_back(p.index, m);
    }
    state.push_back(std::move(st));
  }

  const int threads = o.threads > 0 ? o.threads : tbb::info::default_concurrency();
  summary.threads = threads;
  std::atomic<size_t> next{0};
  std::atomic<int64_t> done_motions{0}, done_points{0};
  std::mutex report_mutex;
  auto last_report = std::chrono::steady_clock::now();
  std::exception_ptr failure;
  std::mutex failure_mutex;
  const int dof = model.dof();
  tbb::task_arena arena(threads);
  arena.execute([&] {
    tbb::parallel_for(0, threads, [&](int) {
      SweptSdf::Sweep sweep;
      for (;;) {
        const size_t job = next.fetch_add(1);
        if (job >= todo.size()) return;
        {
          std::lock_guard lock(failure_mutex);
          if (failure) return;
        }
        const auto [shard, m] = todo[job];
        try {
          auto& st = *state[shard];
          st.samples[static_cast<size_t>(m)] =
              generateMotion(sdf, o.motion, o.sampling, o.seed, plan[shard].first + m, sweep);
          const int64_t pts = static_cast<int64_t>(st.samples[static_cast<size_t>(m)].distance.size());
          if (st.remaining.fetch_sub(1) == 1) {
            writeShard(dir, plan[shard], st.samples, dof);
            for (const auto& s : st.samples) {
              st.points += static_cast<int64_t>(s.distance.size());
              st.redraws += s.redraws;
            }
            st.samples = {};
            st.done = true;
          }
          const int64_t dm = ++done_motions;
          const int64_t dp = done_points += pts;
          if (!o.quiet) {
            std::lock_guard lock(report_mutex);
            const auto now = std::chrono::steady_clock::now();
            if (now - last_report > std::chrono::seconds(1) || dm == static_cast<int64_t>(todo.size())) {
              last_report = now;
              const double t = std::chrono::duration<double>(now - start).count();
              const double rate = dm / t;
              std::fprintf(stderr, "\rswept-gen: %lld/%zu motions (%.1f%%), %s motions/s, %s labels/s, ETA %s   ",
                           static_cast<long long>(dm), todo.size(), 100.0 * dm / todo.size(), formatRate(rate).c_str(),
                           formatRate(dp / t).c_str(), formatSeconds((todo.size() - dm) / rate).c_str());
              std::fflush(stderr);
            }
          }
        } catch (...) {
          std::lock_guard lock(failure_mutex);
          if (!failure) failure = std::current_exception();
          return;
        }
      }
    });
  });
  if (!o.quiet && !todo.empty()) std::fprintf(stderr, "\n");
  if (failure) std::rethrow_exception(failure);

  json shards = json::array();
  for (const auto& p : plan) {
    const auto& st = *state[p.index];
    shards.push_back({{"name", p.name}, {"split", p.split}, {"motions", p.count}, {"points", st.points}});
    summary.points += st.points;
    summary.infeasible_redraws += st.redraws;
    summary.shards_present += st.done;
  }
  summary.shards = plan_end;
  summary.motions = o.motions;
  summary.motions_done_now = done_motions;
  summary.points_done_now = done_points;
  json manifest = {{"format", "swept-dataset"},
                   {"version", 1},
                   {"robot", model.name()},
                   {"robot_hash", model.urdfHash()},
                   {"urdf", o.robot},
                   {"motion_type", toString(o.motion)},
                   {"dof", dof},
                   {"seed", o.seed},
                   {"sampling", samplingJson(o.sampling, o.sampling.box)},
                   {"split", {{"train", o.splits[0]}, {"val", o.splits[1]}, {"test", o.splits[2]}}},
                   {"motions", o.motions},
                   {"points", summary.points},
                   {"infeasible_redraws", summary.infeasible_redraws},
                   {"shards", shards},
                   {"generator", std::string("swept-gen ") + kVersion}};
  // Part of a dataset (--shards): no manifest until every shard is there, so that no reader takes
  // a partial dataset for a whole one.
  if (summary.shards_present == summary.shards) {
    const fs::path tmp = dir / ".tmp-manifest.json";
    std::ofstream out(tmp);
    out << manifest.dump(2) << "\n";
    out.close();
    if (!out) throw std::runtime_error("cannot write '" + tmp.string() + "'");
    fs::rename(tmp, dir / "manifest.json");
    summary.manifest_written = true;
  }
  summary.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return summary;
}

void writePreview(const GenOptions& options, int64_t index, double cell, double slice_z, const std::string& ply,
                  const std::string& png) {
  GenOptions o = options;
  validate(o);
  const RobotModel model = loadRobot(o.robot, o.package_path);
  if (o.sampling.box.isEmpty()) o.sampling.box = robotBox(model);
  const SweptSdf sdf(model, CollisionVariant::Detailed, o.sampling.sdf_tolerance);
  std::mt19937_64 rng = motionRng(o.seed, index);
  Eigen::VectorXd q0, q1;
  int redraws = 0;
  const Path path = drawMotion(model, o.motion, rng, o.sampling.max_redraws, q0, q1, redraws, o.sampling.spline_goal_span);
  const auto sweep = sdf.prepare(path);
  writePly(sweptSurface(sweep, {.cell = cell, .tolerance = std::min(1e-3, cell / 10)}), ply);

  const Eigen::AlignedBox3d b = sweep.bounds();
  const double z = std::isfinite(slice_z) ? slice_z : b.center().z();
  const double pixel = 0.0025, pad = 0.1;
  const Eigen::Vector2d lo = b.min().head<2>().array() - pad, hi = b.max().head<2>().array() + pad;
  const int w = static_cast<int>(std::ceil((hi.x() - lo.x()) / pixel)), h = static_cast<int>(std::ceil((hi.y() - lo.y()) / pixel));
  std::vector<float> d(static_cast<size_t>(w) * h);
  tbb::parallel_for(0, h, [&](int row) {
    SweptSdf::Sweep::WarmStart warm;  // per row: the picture does not depend on the thread count
    for (int col = 0; col < w; ++col) {
      // Image rows go down, y goes up.
      const Eigen::Vector3d p(lo.x() + (col + 0.5) * pixel, hi.y() - (row + 0.5) * pixel, z);
      d[static_cast<size_t>(row) * w + col] = static_cast<float>(sweep.distance(p, 1e-3, warm));
    }
  });
  std::vector<unsigned char> rgb(static_cast<size_t>(w) * h * 3);
  for (size_t i = 0; i < d.size(); ++i) {
    const double v = d[i];
    unsigned char* c = &rgb[3 * i];
    // Inside blue, outside warm, darker bands every 2 cm, the zero level in black.
    const double band = 0.85 + 0.15 * std::cos(2 * std::numbers::pi * v / 0.02);
    if (v < 0) {
      c[0] = static_cast<unsigned char>(60 * band);
      c[1] = static_cast<unsigned char>(110 * band);
      c[2] = static_cast<unsigned char>(230 * band);
    } else {
      const double fade = std::min(1.0, v / 0.3);
      c[0] = static_cast<unsigned char>((250 - 40 * fade) * band);
      c[1] = static_cast<unsigned char>((190 + 40 * fade) * band);
      c[2] = static_cast<unsigned char>((120 + 110 * fade) * band);
    }
  }
  // The zero level: pixels whose value changes sign towards a neighbour.
  for (int row = 0; row + 1 < h; ++row) {
    for (int col = 0; col + 1 < w; ++col) {
      const size_t i = static_cast<size_t>(row) * w + col;
      if ((d[i] < 0) != (d[i + 1] < 0) || (d[i] < 0) != (d[i + w] < 0)) {
        rgb[3 * i] = rgb[3 * i + 1] = rgb[3 * i + 2] = 0;
      }
    }
  }
  if (!stbi_write_png(png.c_str(), w, h, 3, rgb.data(), w * 3)) {
    throw std::runtime_error("cannot write '" + png + "'");
  }
}

}  // namespace swept::gen
