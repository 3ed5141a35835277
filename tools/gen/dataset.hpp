#pragma once
// Reading a swept-gen dataset back (the format of tools/gen/README.md): the manifest and one
// shard's columns. For the C++ consumers of a dataset (swept-mesh, swept-bench accuracy); the
// PyTorch loader reads the same files.
#include <cstdint>
#include <string>
#include <vector>

#include "swept/motion.hpp"
#include "swept/robot_model.hpp"

namespace swept::gen {

struct ShardEntry {
  std::string name, split;
  int64_t motions = 0, points = 0;
};

struct DatasetManifest {
  std::string dir;
  std::string robot, robot_hash, motion_type;
  int dof = 0;
  int64_t motions = 0, points = 0;
  std::vector<ShardEntry> shards;  ///< in file order (motion index order)
};

/// Reads DIR/manifest.json. Throws std::invalid_argument naming the file when it is missing, not
/// JSON, or not a "swept-dataset" version 1 manifest.
DatasetManifest readManifest(const std::string& dir);

/// One shard's columns, as stored.
struct ShardData {
  std::vector<float> points;    ///< 3 per point, metres
  std::vector<float> distance;  ///< one per point, metres
  std::vector<int32_t> motion;  ///< one per point: row in `motions`
  std::vector<float> motions;   ///< 2 * dof per motion: q0 then q1
  int64_t pointCount() const { return static_cast<int64_t>(distance.size()); }
  int64_t motionCount(int dof) const { return static_cast<int64_t>(motions.size()) / (2 * dof); }
};

/// Reads one shard. Throws std::invalid_argument naming the file when a column is missing, has
/// the wrong dtype or shape, is truncated, or a point names a motion the shard does not have.
ShardData readShard(const DatasetManifest& manifest, const ShardEntry& shard);

/// Motion `k` of a shard (its row of q0 then q1) as the dataset's motion type.
Motion shardMotion(const DatasetManifest& manifest, const ShardData& shard, int64_t k);

/// For the tools that add columns to a dataset (swept-label-bound, swept-label-features): throws
/// std::invalid_argument naming --robot `robot_path` and the dataset folder `data` when `model` is
/// not the robot the dataset was made for (URDF hash, joint count).
void requireDatasetRobot(const RobotModel& model, const std::string& robot_path, const DatasetManifest& manifest,
                         const std::string& data);

/// The motions (q0 then q1 rows) of every shard of one split, in order.
std::vector<std::vector<float>> splitMotions(const DatasetManifest& manifest, const std::string& split);

}  // namespace swept::gen
