#pragma once
// What tests share: the shipped KR6 and KR6 with gripper (parsed once per process), random
// configurations in a robot's sampling range, and a scratch folder per test program and process.
// Header-only: each test program includes it by relative path.
#include <filesystem>
#include <map>
#include <mutex>
#include <random>
#include <string>

#include <unistd.h>

#include "swept/robot_model.hpp"

namespace swept::test {

inline const std::string kUrdf = std::string(SWEPT_ASSETS_DIR) + "/robots/kr6r900/kr6r900.urdf";

inline const RobotModel& kr6() {
  static const RobotModel robot = RobotModel::fromUrdfFile(kUrdf);
  return robot;
}

inline const RobotModel& kr6Gripper() {
  static const RobotModel robot = RobotModel::fromUrdfFile(std::string(SWEPT_ASSETS_DIR) + "/robots/kr6r900/kr6r900_gripper.urdf");
  return robot;
}

/// A configuration drawn uniformly from the robot's sampling range.
inline Eigen::VectorXd randomQ(const RobotModel& model, std::mt19937_64& rng) {
  Eigen::VectorXd q(model.dof());
  for (int i = 0; i < model.dof(); ++i)
    q[i] = std::uniform_real_distribution<double>(model.samplingLower()[i], model.samplingUpper()[i])(rng);
  return q;
}

/// temp/<prefix>_<pid>, created on first use.
inline std::filesystem::path scratchDir(const std::string& prefix) {
  static std::mutex mutex;
  static std::map<std::string, std::filesystem::path> dirs;
  const std::lock_guard lock(mutex);
  auto& dir = dirs[prefix];
  if (dir.empty()) {
    dir = std::filesystem::temp_directory_path() / (prefix + "_" + std::to_string(::getpid()));
    std::filesystem::create_directories(dir);
  }
  return dir;
}

}  // namespace swept::test
