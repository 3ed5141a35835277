#pragma once
// swept-gen's engine: motions drawn and labelled as in the paper, section V-D, written as shards of
// .npy columns with a JSON manifest (the format is documented in tools/gen/README.md).
#include <array>
#include <cstdint>
#include <functional>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "swept/motion.hpp"
#include "swept/robot_model.hpp"
#include "swept/swept_sdf.hpp"

namespace swept::gen {

// 0.2.0: spline goals are task-space poses followed from q0 (tools/gen/README.md); linear
// datasets are byte for byte those of 0.1.0.
inline constexpr const char* kVersion = "0.2.0";

/// Limits that turn a mistyped option into an error naming it, instead of an allocation failure or
/// a run of days: points per motion (the paper's densities give about 40,000), shards per dataset,
/// worker threads, and the finest surface grid.
inline constexpr double kMaxPointsPerMotion = 2e7;
inline constexpr int64_t kMaxShards = 1000000;
inline constexpr int kMaxThreads = 1024;
inline constexpr double kMinSurfaceCell = 1e-3;
/// Throws std::invalid_argument naming --threads unless 0 (every core) <= threads <= kMaxThreads.
void requireThreads(int threads);

struct SamplingOptions {
  double box_density = 0.25;       ///< uniform points per dm^3 in the fixed box
  double surface_density = 0.2;    ///< surface points per cm^2 of swept surface
  int gaussian_per_surface = 2;    ///< Gaussian points per surface point
  double gaussian_sigma = 0.003;   ///< m
  int segment_per_surface = 1;     ///< points on the segment to another random surface point
  double surface_cell = 0.02;      ///< marching-tetrahedra grid spacing for the surface mesh (m)
  double surface_tolerance = 0.002;  ///< SDF tolerance for that grid (m)
  double sdf_tolerance = 5e-4;     ///< label tolerance outside (m)
  Eigen::AlignedBox3d box;         ///< the fixed box (m); empty = robotBox()
  int max_redraws = 10000;         ///< per motion, for infeasible splines
  /// Spline goals: the flange pose of a configuration within this many radians of q0 per joint
  /// (clamped to the limits); 0 = anywhere in the limits. Long task-space lines cross the wrist
  /// and shoulder singularities: on the KR6, 0 wastes about 80 % of the draws, 0.8 under half.
  double spline_goal_span = 0.8;
};

struct GenOptions {
  std::string robot;  ///< URDF path
  std::vector<std::string> package_path;  ///< searched for package:// URIs before ROS_PACKAGE_PATH
  MotionType motion = MotionType::Linear;
  int64_t motions = 0;
  uint64_t seed = 0;
  std::string out;
  int shard_motions = 100;
  int threads = 0;  ///< 0 = every core
  bool quiet = false;
  /// Shares of the motions in the train, val and test splits, in that order (each >= 0, sum 1).
  /// {0, 0, 1} makes a test-only dataset: a Table II test set on seeds no training run used.
  std::array<double, 3> splits{0.6, 0.25, 0.15};
  /// Only shards [shard_first, shard_end) of the plan (shard_end < 0: to the last). A job that
  /// makes part of a dataset writes its shards but no manifest while shards are missing; a run
  /// over the folder holding every shard (same parameters) writes the manifest. So many jobs can
  /// make one dataset: motion i depends only on (seed, i), never on the job that drew it.
  int shard_first = 0, shard_end = -1;
  SamplingOptions sampling;
};

/// A box holding every configuration of the robot: the element bounding spheres over 20,000
/// configurations drawn uniformly in the joint limits (fixed seed), grown by 5 cm. Empirical: a
/// pose farther out than the samples plus 5 cm would need joint combinations the draw missed.
Eigen::AlignedBox3d robotBox(const RobotModel& model);

/// One labelled motion.
struct MotionSample {
  Eigen::VectorXd q0, q1;
  int redraws = 0;
  int64_t uniform = 0, surface = 0, gaussian = 0, segment = 0;  ///< counts, in this order in points
  double surface_area = 0;                                      ///< m^2 of the swept mesh
  std::vector<float> points;                                    ///< 3 per point
  std::vector<float> distance;
};

/// The random stream of motion `index` under `seed`: independent of threads and of other motions.
std::mt19937_64 motionRng(uint64_t seed, int64_t index);
/// Draws (q0, q1) for motion `index` and returns its path. Linear: both uniform in the limits.
/// Spline: q0 uniform, the goal the flange pose of another configuration (uniform, or within
/// `goal_span` rad of q0 per joint when > 0), q1 where IK
/// following the line from q0 arrives; infeasible draws are drawn again and counted in `redraws`.
Path drawMotion(const RobotModel& model, MotionType type, std::mt19937_64& rng, int max_redraws, Eigen::VectorXd& q0,
                Eigen::VectorXd& q1, int& redraws, double goal_span = 0.8);
/// A rate for progress lines with enough digits to be read when it is small: "1234", "12.3",
/// "0.0523" (three significant digits below 100).
std::string formatRate(double rate);
/// Loads `robot` for a CLI tool: a RobotDescriptionError becomes std::invalid_argument naming
/// --robot (and --package-path where a package was not found).
RobotModel loadRobot(const std::string& robot, const std::vector<std::string>& package_path);
/// Draws, samples and labels motion `index`. `sweep` is scratch reused between calls.
MotionSample generateMotion(const SweptSdf& sdf, MotionType type, const SamplingOptions& sampling, uint64_t seed,
                            int64_t index, SweptSdf::Sweep& sweep);

struct RunSummary {
  int64_t motions = 0, points = 0, infeasible_redraws = 0;
  int64_t motions_done_now = 0, points_done_now = 0;  ///< this run (resumed shards excluded)
  double seconds = 0;
  int threads = 0;
  int shards = 0, shards_present = 0;  ///< of the plan; the manifest is written when they are equal
  bool manifest_written = false;
};

/// The whole job: validates options (std::invalid_argument), resumes complete shards, writes the
/// rest and the manifest. Throws std::runtime_error for an unwritable output.
RunSummary runGenerator(const GenOptions& options);

/// The preview of one motion: its swept mesh (PLY, grid `cell`) and a PNG of the SDF on the
/// horizontal plane z = slice_z (NaN: the middle of the sweep), zero level drawn in black.
void writePreview(const GenOptions& options, int64_t index, double cell, double slice_z, const std::string& ply,
                  const std::string& png);

}  // namespace swept::gen
