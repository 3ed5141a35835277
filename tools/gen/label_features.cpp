// swept-label-features: adds the per-motion input features of swept/motion_features.hpp (world
// positions of link key points at a few path parameters) to a swept-gen dataset, as
// `features.npy` (M x F float32, one row per row of the shard's motions.npy) beside each shard's
// columns and DIR/features.json (the MotionFeatures spec), for training a network that takes them
// (tools/train/train.py --motion-features). The features are computed by the same code the
// evaluators run at inference.
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>
#include <tbb/global_control.h>
#include <tbb/parallel_for.h>

#include "dataset.hpp"
#include "generator.hpp"
#include "npy.hpp"
#include "swept/motion_features.hpp"

using namespace swept;

int main(int argc, char** argv) {
  CLI::App app{"swept-label-features: per-motion input features of a swept-gen dataset (features.npy per shard)"};
  std::string robot_path, data;
  std::vector<std::string> package_path;
  std::vector<double> s{0.0, 0.5, 1.0};
  int threads = 0;
  bool quiet = false;
  app.add_option("--robot", robot_path, "URDF of the dataset's robot")->required();
  app.add_option("--package-path", package_path, "folder searched for package:// meshes, before ROS_PACKAGE_PATH (repeatable)");
  app.add_option("--data", data, "dataset folder (swept-gen's manifest.json and shards)")->required();
  app.add_option("--s", s, "path parameters of the key points, increasing in [0, 1]")->capture_default_str()->expected(1, 64);
  app.add_option("--threads", threads, "worker threads, 0 = every core")->capture_default_str()->check(CLI::NonNegativeNumber);
  app.add_flag("--quiet", quiet, "no progress line");
  CLI11_PARSE(app, argc, argv);
  try {
    gen::requireThreads(threads);
    std::optional<tbb::global_control> limit;
    if (threads > 0) limit.emplace(tbb::global_control::max_allowed_parallelism, threads);
    const RobotModel model = gen::loadRobot(robot_path, package_path);
    const gen::DatasetManifest manifest = gen::readManifest(data);
    gen::requireDatasetRobot(model, robot_path, manifest, data);
    MotionFeatures spec;
    try {
      spec = MotionFeatures::forRobot(model, s);
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument(std::string("--s: ") + e.what());
    }
    const int nf = spec.count();
    const auto t0 = std::chrono::steady_clock::now();
    int64_t done = 0;
    for (size_t sh = 0; sh < manifest.shards.size(); ++sh) {
      const gen::ShardEntry& entry = manifest.shards[sh];
      const gen::ShardData shard = gen::readShard(manifest, entry);
      const int64_t motions = shard.motionCount(manifest.dof);
      std::vector<float> f(static_cast<size_t>(motions * nf));
      tbb::parallel_for(int64_t{0}, motions, [&](int64_t k) {
        const Motion motion = gen::shardMotion(manifest, shard, k);
        std::string why;
        auto path = Path::tryMake(model, motion, {}, &why);
        if (!path) {
          throw std::invalid_argument(data + "/" + entry.name + ": motion " + std::to_string(k) +
                                      " cannot be made into a path (" + why + "); was the dataset made for this robot?");
        }
        spec.compute(model, *path, &f[static_cast<size_t>(k * nf)]);
      });
      const std::string out = data + "/" + entry.name + "/features.npy";
      gen::writeNpy(out + ".tmp", "<f4", {motions, nf}, f.data(), f.size() * 4);
      std::filesystem::rename(out + ".tmp", out);
      done += motions;
      if (!quiet) {
        const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        std::fprintf(stderr, "\rswept-label-features: shard %zu/%zu, %lld motions, %.1f motions/s, ETA %.0f s   ", sh + 1,
                     manifest.shards.size(), static_cast<long long>(done), done / elapsed,
                     elapsed / done * (manifest.motions - done));
      }
    }
    // Written last: a reader takes features.npy only where features.json names this spec.
    nlohmann::ordered_json j;
    j["format"] = "swept-motion-features";
    j["version"] = 1;
    j["robot_hash"] = model.urdfHash();
    j["count"] = nf;
    j["spec"] = nlohmann::ordered_json::parse(spec.json());
    j["motions"] = done;
    j["generator"] = "swept-label-features 0.1";
    std::ofstream(data + "/features.json") << j.dump(1) << "\n";
    if (!quiet) std::fprintf(stderr, "\n");
    std::printf("swept-label-features: %lld motions, %d features each (%zu key points at %zu path parameters)\n",
                static_cast<long long>(done), nf, spec.points.size(), spec.s.size());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "swept-label-features: %s\n", e.what());
    return 2;
  }
  return 0;
}
