// swept-label-bound: adds the swept-sphere bound b = min(LB(x), clamp) of every point of a swept-gen
// dataset as `bound.npy` beside each shard's columns, for training a network that takes the bound
// as an input (swept/network.hpp, "Bound input"). The bound is computed as the evaluators compute
// it at inference (SweptBound::forNetwork, lowerBound on the float point as stored, up to the
// clamp): the same b, except that a culled evaluation searches only up to its cap, which can
// change b by a hair inside the capsules (swept_bound.cpp, seedBest).
#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <mutex>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>
#include <tbb/global_control.h>
#include <tbb/parallel_for.h>

#include "dataset.hpp"
#include "generator.hpp"
#include "npy.hpp"
#include "swept/swept_bound.hpp"

using namespace swept;

int main(int argc, char** argv) {
  CLI::App app{"swept-label-bound: the swept-sphere bound of every point of a swept-gen dataset (bound.npy per shard)"};
  std::string robot_path, data;
  std::vector<std::string> package_path;
  BoundInput input;
  int threads = 0;
  bool quiet = false;
  app.add_option("--robot", robot_path, "URDF of the dataset's robot")->required();
  app.add_option("--package-path", package_path, "folder searched for package:// meshes, before ROS_PACKAGE_PATH (repeatable)");
  app.add_option("--data", data, "dataset folder (swept-gen's manifest.json and shards)")->required();
  app.add_option("--cell", input.sphere_cell, "sphere cover cell (m), SphereModelOptions::cell")->capture_default_str();
  app.add_option("--max-step", input.max_step, "bound sub-step (m of sphere-centre motion)")->capture_default_str();
  app.add_option("--chunk", input.chunk, "sub-steps per coarsest pruning node")->capture_default_str();
  app.add_option("--clamp", input.clamp, "b = min(LB, clamp) (m)")->capture_default_str();
  app.add_option("--threads", threads, "worker threads, 0 = every core")->capture_default_str()->check(CLI::NonNegativeNumber);
  app.add_flag("--quiet", quiet, "no progress line");
  CLI11_PARSE(app, argc, argv);
  if (const std::string problem = input.problem(); !problem.empty()) {
    // CLI11's PositiveNumber lets nan and inf through; the flags' names for BoundInput's fields.
    std::string text = problem;
    for (const auto& [field, flag] : {std::pair{"sphere_cell", "--cell"}, {"max_step", "--max-step"}, {"chunk", "--chunk"}, {"clamp_m", "--clamp"}}) {
      if (text.rfind(field, 0) == 0) text = flag + text.substr(std::string(field).size());
    }
    std::fprintf(stderr, "swept-label-bound: error: %s\n", text.c_str());
    return 2;
  }
  try {
    gen::requireThreads(threads);
    std::optional<tbb::global_control> limit;
    if (threads > 0) limit.emplace(tbb::global_control::max_allowed_parallelism, threads);
    const RobotModel model = gen::loadRobot(robot_path, package_path);
    const gen::DatasetManifest manifest = gen::readManifest(data);
    gen::requireDatasetRobot(model, robot_path, manifest, data);
    const SweptBound bound = SweptBound::forNetwork(model, input);
    const auto t0 = std::chrono::steady_clock::now();
    int64_t done_points = 0;
    for (size_t s = 0; s < manifest.shards.size(); ++s) {
      const gen::ShardEntry& entry = manifest.shards[s];
      const gen::ShardData shard = gen::readShard(manifest, entry);
      const int64_t motions = shard.motionCount(manifest.dof), points = shard.pointCount();
      std::vector<SweptBoundMotion> bounds(static_cast<size_t>(motions));
      tbb::parallel_for(int64_t{0}, motions, [&](int64_t k) {
        const Motion motion = gen::shardMotion(manifest, shard, k);
        std::string why;
        auto path = Path::tryMake(model, motion, {}, &why);
        if (!path) {
          throw std::invalid_argument(data + "/" + entry.name + ": motion " + std::to_string(k) +
                                      " cannot be made into a path (" + why + "); was the dataset made for this robot?");
        }
        bounds[k] = bound.prepare(*path);
      });
      std::vector<float> b(static_cast<size_t>(points));
      tbb::parallel_for(int64_t{0}, points, int64_t{4096}, [&](int64_t i0) {
        for (int64_t i = i0; i < std::min(points, i0 + 4096); ++i)
          b[i] = SweptBound::lowerBound(bounds[shard.motion[i]], &shard.points[3 * i], static_cast<float>(input.clamp));
      });
      const std::string out = data + "/" + entry.name + "/bound.npy";
      gen::writeNpy(out + ".tmp", "<f4", {points}, b.data(), b.size() * 4);
      std::filesystem::rename(out + ".tmp", out);
      done_points += points;
      if (!quiet) {
        const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        const double eta = elapsed / done_points * (manifest.points - done_points);
        std::fprintf(stderr, "\rswept-label-bound: shard %zu/%zu, %lld points, %.0f points/s, ETA %.0f s   ", s + 1,
                     manifest.shards.size(), static_cast<long long>(done_points), done_points / elapsed, eta);
      }
    }
    // Written last: a reader takes bound.npy only where bound.json names these settings.
    nlohmann::ordered_json j = nlohmann::ordered_json::parse(input.json());
    j["format"] = "swept-bound-labels";
    j["version"] = 1;
    j["robot_hash"] = model.urdfHash();
    j["spheres"] = bound.spheres().count();
    j["points"] = done_points;
    j["generator"] = "swept-label-bound 0.1";
    std::ofstream(data + "/bound.json") << j.dump(1) << "\n";
    const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (!quiet) std::fprintf(stderr, "\n");
    std::printf("swept-label-bound: %lld points in %.1f s (%.0f points/s), %d spheres, bound %s\n",
                static_cast<long long>(done_points), elapsed, done_points / elapsed, bound.spheres().count(),
                input.json().c_str());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "swept-label-bound: %s\n", e.what());
    return 2;
  }
  return 0;
}
