#pragma once
// What the service tests share: the shipped KR6 (parsed once per process) and a scratch folder per
// test program and process. Header-only: each test program includes it by relative path.
#include <filesystem>
#include <map>
#include <mutex>
#include <string>

#include <unistd.h>

#include "swept/robot_model.hpp"

namespace swept::test {

inline const std::string kUrdf = std::string(SWEPT_ASSETS_DIR) + "/robots/kr6r900/kr6r900.urdf";

inline const RobotModel& kr6() {
  static const RobotModel robot = RobotModel::fromUrdfFile(kUrdf);
  return robot;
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
