#include "dataset.hpp"

#include <cmath>
#include <fstream>
#include <stdexcept>

#include <nlohmann/json.hpp>

#include "npy.hpp"

namespace swept::gen {

namespace {

template <class T>
std::vector<T> readColumn(const std::string& path, const std::string& descr, const std::vector<int64_t>& shape) {
  NpyHeader h;
  try {
    h = readNpyHeader(path);
  } catch (const std::runtime_error& e) {
    throw std::invalid_argument(std::string("dataset column: ") + e.what());
  }
  auto shapeText = [](const std::vector<int64_t>& s) {
    std::string t = "(";
    for (size_t i = 0; i < s.size(); ++i) t += (i ? ", " : "") + std::to_string(s[i]);
    return t + ")";
  };
  if (h.descr != descr || h.shape != shape) {
    throw std::invalid_argument("'" + path + "': expected " + descr + " " + shapeText(shape) + ", got " + h.descr + " " +
                                shapeText(h.shape));
  }
  int64_t count = 1;
  for (int64_t d : shape) count *= d;
  std::vector<T> data(static_cast<size_t>(count));
  std::ifstream in(path, std::ios::binary);
  in.seekg(static_cast<std::streamoff>(h.data_offset));
  in.read(reinterpret_cast<char*>(data.data()), static_cast<std::streamsize>(count * sizeof(T)));
  if (!in) throw std::invalid_argument("'" + path + "' is truncated: expected " + std::to_string(count) + " elements");
  return data;
}

}  // namespace

DatasetManifest readManifest(const std::string& dir) {
  const std::string path = dir + "/manifest.json";
  std::ifstream in(path);
  if (!in) throw std::invalid_argument("expected a swept-gen dataset folder with manifest.json, cannot read '" + path + "'");
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(in);
    if (j.at("format") != "swept-dataset" || j.at("version") != 1) {
      throw std::invalid_argument("'" + path + "': expected format \"swept-dataset\" version 1, got " +
                                  j.at("format").dump() + " version " + j.at("version").dump());
    }
    DatasetManifest m;
    m.dir = dir;
    m.robot = j.at("robot");
    m.robot_hash = j.at("robot_hash");
    m.motion_type = j.at("motion_type");
    m.dof = j.at("dof");
    m.motions = j.at("motions");
    m.points = j.at("points");
    for (const auto& s : j.at("shards")) m.shards.push_back({s.at("name"), s.at("split"), s.at("motions"), s.at("points")});
    if (m.dof <= 0) throw std::invalid_argument("'" + path + "': expected dof > 0, got " + std::to_string(m.dof));
    return m;
  } catch (const nlohmann::json::exception& e) {
    throw std::invalid_argument("'" + path + "' is not a swept-gen manifest: " + e.what());
  }
}

ShardData readShard(const DatasetManifest& m, const ShardEntry& shard) {
  const std::string base = m.dir + "/" + shard.name + "/";
  ShardData d;
  d.points = readColumn<float>(base + "points.npy", "<f4", {shard.points, 3});
  d.distance = readColumn<float>(base + "distance.npy", "<f4", {shard.points});
  d.motion = readColumn<int32_t>(base + "motion.npy", "<i4", {shard.points});
  d.motions = readColumn<float>(base + "motions.npy", "<f4", {shard.motions, 2 * m.dof});
  for (size_t i = 0; i < d.points.size(); ++i) {
    if (!std::isfinite(d.points[i])) {
      throw std::invalid_argument("'" + base + "points.npy': expected finite coordinates, got " + std::to_string(d.points[i]) +
                                  " at point " + std::to_string(i / 3));
    }
  }
  for (size_t i = 0; i < d.distance.size(); ++i) {
    if (!std::isfinite(d.distance[i])) {
      throw std::invalid_argument("'" + base + "distance.npy': expected finite labels, got " + std::to_string(d.distance[i]) +
                                  " at point " + std::to_string(i));
    }
  }
  for (int32_t k : d.motion) {
    if (k < 0 || k >= shard.motions) {
      throw std::invalid_argument("'" + base + "motion.npy': expected motion indices in [0, " +
                                  std::to_string(shard.motions) + "), got " + std::to_string(k));
    }
  }
  return d;
}

std::vector<std::vector<float>> splitMotions(const DatasetManifest& m, const std::string& split) {
  std::vector<std::vector<float>> rows;
  for (const auto& s : m.shards) {
    if (s.split != split) continue;
    const auto q = readColumn<float>(m.dir + "/" + s.name + "/motions.npy", "<f4", {s.motions, 2 * m.dof});
    for (int64_t k = 0; k < s.motions; ++k) rows.emplace_back(q.begin() + k * 2 * m.dof, q.begin() + (k + 1) * 2 * m.dof);
  }
  return rows;
}

Motion shardMotion(const DatasetManifest& manifest, const ShardData& shard, int64_t k) {
  const int dof = manifest.dof;
  Eigen::VectorXd q0(dof), q1(dof);
  for (int j = 0; j < dof; ++j) {
    q0[j] = shard.motions[static_cast<size_t>(k * 2 * dof + j)];
    q1[j] = shard.motions[static_cast<size_t>(k * 2 * dof + dof + j)];
  }
  if (manifest.motion_type == "spline") return SplineMotion{q0, q1};
  return LinearMotion{q0, q1};
}

void requireDatasetRobot(const RobotModel& model, const std::string& robot_path, const DatasetManifest& manifest,
                         const std::string& data) {
  if (manifest.robot_hash != model.urdfHash()) {
    throw std::invalid_argument("--robot '" + robot_path + "' has urdf hash " + model.urdfHash() + ", the dataset " +
                                data + " was made for " + manifest.robot + " (" + manifest.robot_hash + ")");
  }
  if (manifest.dof != model.dof())
    throw std::invalid_argument("--data " + data + ": " + std::to_string(manifest.dof) + " joints, the robot of --robot '" +
                                robot_path + "' has " + std::to_string(model.dof()));
}

}  // namespace swept::gen
