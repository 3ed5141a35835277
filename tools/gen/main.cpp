// swept-gen: the ground-truth dataset of section V-D of the paper. See tools/gen/README.md.
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <sstream>
#include <tuple>

#include <CLI/CLI.hpp>

#include "generator.hpp"

namespace {

Eigen::AlignedBox3d parseBox(const std::string& text) {
  std::stringstream in(text);
  double v[6];
  char comma;
  for (int i = 0; i < 6; ++i) {
    if (!(in >> v[i]) || (i < 5 && !(in >> comma && comma == ','))) {
      throw std::invalid_argument("--box: expected xmin,ymin,zmin,xmax,ymax,zmax in metres, got '" + text + "'");
    }
  }
  in >> std::ws;
  if (!in.eof()) throw std::invalid_argument("--box: expected six comma-separated numbers, got '" + text + "'");
  const char* axes = "xyz";
  for (int a = 0; a < 3; ++a) {
    if (!(v[a] < v[a + 3]) || !std::isfinite(v[a]) || !std::isfinite(v[a + 3])) {
      throw std::invalid_argument(std::string("--box: expected ") + axes[a] + "min < " + axes[a] + "max (finite), got " +
                                  std::to_string(v[a]) + " and " + std::to_string(v[a + 3]) + " in '" + text + "'");
    }
  }
  return Eigen::AlignedBox3d(Eigen::Vector3d(v[0], v[1], v[2]), Eigen::Vector3d(v[3], v[4], v[5]));
}

std::array<double, 3> parseSplits(const std::string& text) {
  std::stringstream in(text);
  std::array<double, 3> v{};
  char comma;
  for (int i = 0; i < 3; ++i) {
    if (!(in >> v[i]) || (i < 2 && !(in >> comma && comma == ','))) {
      throw std::invalid_argument("--splits: expected train,val,test shares (for example 0.6,0.25,0.15), got '" + text + "'");
    }
  }
  if (in >> comma) throw std::invalid_argument("--splits: expected three shares, got '" + text + "'");
  return v;
}

std::pair<int, int> parseShards(const std::string& text) {
  std::stringstream in(text);
  long first = -1, end = -1;
  char colon;
  if (!(in >> first >> colon) || colon != ':' || !(in >> end) || (in >> colon) || first < 0 || end <= first ||
      end > 1000000000) {
    throw std::invalid_argument("--shards: expected FIRST:END with 0 <= FIRST < END (shards FIRST..END-1), got '" + text + "'");
  }
  return {static_cast<int>(first), static_cast<int>(end)};
}

// A seed is 0 .. 2^64 - 1; CLI11 would wrap a negative one into that range silently.
uint64_t parseSeed(const std::string& text) {
  size_t used = 0;
  unsigned long long v = 0;
  const bool digits = !text.empty() && text.find_first_not_of("0123456789") == std::string::npos;
  try {
    if (digits) v = std::stoull(text, &used);
  } catch (const std::out_of_range&) {
    used = 0;
  }
  if (!digits || used != text.size()) {
    throw std::invalid_argument("--seed: expected an integer 0 .. 18446744073709551615, got '" + text + "'");
  }
  return v;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"swept-gen: swept-volume signed distance datasets (paper section V-D)"};
  swept::gen::GenOptions o;
  std::string motion = "linear", box, seed, splits, shards;
  int64_t preview = -1;
  double preview_cell = 0.01, slice_z = NAN;
  app.add_option("--robot", o.robot, "URDF of the robot")->required();
  app.add_option("--package-path", o.package_path,
                 "folder searched for package:// meshes, before ROS_PACKAGE_PATH (repeatable)");
  app.add_option("--motion", motion, "linear | spline")->check(CLI::IsMember({"linear", "spline"}));
  app.add_option("--motions", o.motions, "number of motions N")->required();
  app.add_option("--seed", seed, "random seed >= 0: motion i is drawn from (seed, i)")->required();
  app.add_option("--out", o.out, "output folder (created; an interrupted run there is resumed)")->required();
  app.add_option("--shard-motions", o.shard_motions, "motions per shard")->capture_default_str();
  app.add_option("--threads", o.threads, "worker threads, 0 = every core")->capture_default_str();
  app.add_option("--box-density", o.sampling.box_density, "uniform points per dm^3 in the fixed box")->capture_default_str();
  app.add_option("--surface-density", o.sampling.surface_density, "surface points per cm^2")->capture_default_str();
  app.add_option("--gaussian-per-surface", o.sampling.gaussian_per_surface, "Gaussian points per surface point")
      ->capture_default_str();
  app.add_option("--sigma", o.sampling.gaussian_sigma, "Gaussian sigma (m)")->capture_default_str();
  app.add_option("--segment-per-surface", o.sampling.segment_per_surface,
                 "points on the segment to another surface point, per surface point")
      ->capture_default_str();
  app.add_option("--surface-cell", o.sampling.surface_cell, "surface mesh grid spacing (m)")->capture_default_str();
  app.add_option("--surface-tolerance", o.sampling.surface_tolerance, "SDF tolerance on that grid (m)")
      ->capture_default_str();
  app.add_option("--tolerance", o.sampling.sdf_tolerance, "label tolerance outside the volume (m)")->capture_default_str();
  app.add_option("--max-redraws", o.sampling.max_redraws, "give up after this many infeasible splines in a row")
      ->capture_default_str();
  app.add_option("--spline-goal-span", o.sampling.spline_goal_span,
                 "spline goals: flange pose of a configuration within this many rad of q0 per joint; 0 = anywhere")
      ->capture_default_str();
  app.add_option("--box", box, "fixed box xmin,ymin,zmin,xmax,ymax,zmax (m); default: from the robot's reach");
  app.add_option("--preview", preview, "also write motion K's swept mesh (PLY) and an SDF slice (PNG) into --out");
  app.add_option("--preview-cell", preview_cell, "grid spacing of the preview mesh (m)")->capture_default_str();
  app.add_option("--slice-z", slice_z, "height of the preview slice (m); default: the middle of the sweep");
  app.add_flag("--quiet", o.quiet, "no progress line");
  app.add_option("--splits", splits, "train,val,test shares of the motions (default 0.6,0.25,0.15; 0,0,1: a test-only set)");
  app.add_option("--shards", shards,
                 "FIRST:END: make only shards FIRST..END-1 (one job of many; a last run over the folder with every "
                 "shard writes the manifest)");
  CLI11_PARSE(app, argc, argv);
  try {
    o.motion = swept::parseMotionType(motion);
    o.seed = parseSeed(seed);
    if (!box.empty()) o.sampling.box = parseBox(box);
    if (!splits.empty()) o.splits = parseSplits(splits);
    if (!shards.empty()) std::tie(o.shard_first, o.shard_end) = parseShards(shards);
    if (app.count("--preview") > 0 && o.motions == 0) {
      throw std::invalid_argument("--preview: the dataset has no motions (--motions 0), so there is none to preview");
    }
    if (app.count("--preview") > 0 && (preview < 0 || preview >= o.motions)) {
      throw std::invalid_argument("--preview: expected a motion of the dataset, 0 to " + std::to_string(o.motions - 1) +
                                  ", got " + std::to_string(preview));
    }
    if (preview >= 0) {
      if (!(preview_cell >= 1e-3) || !std::isfinite(preview_cell)) {
        throw std::invalid_argument("--preview-cell: expected a finite grid spacing >= 0.001 m, got " + std::to_string(preview_cell));
      }
      std::filesystem::create_directories(o.out);
      const std::string stem = o.out + "/preview-" + std::to_string(preview);
      swept::gen::writePreview(o, preview, preview_cell, slice_z, stem + ".ply", stem + ".png");
      std::printf("swept-gen: preview of motion %lld: %s.ply, %s.png\n", static_cast<long long>(preview), stem.c_str(),
                  stem.c_str());
    }
    const auto s = swept::gen::runGenerator(o);
    const double t = s.seconds > 0 ? s.seconds : 1e-9;
    const double draws = static_cast<double>(s.motions + s.infeasible_redraws);
    std::printf("swept-gen: %lld motions, %lld points (%lld motions and %lld points made now, the rest resumed), "
                "%lld infeasible draws (%.1f%% of all draws); %.1f s on %d threads: %s motions/s, %s labels/s\n",
                static_cast<long long>(s.motions), static_cast<long long>(s.points),
                static_cast<long long>(s.motions_done_now), static_cast<long long>(s.points_done_now),
                static_cast<long long>(s.infeasible_redraws), draws > 0 ? 100.0 * s.infeasible_redraws / draws : 0.0,
                s.seconds, s.threads, swept::gen::formatRate(s.motions_done_now / t).c_str(),
                swept::gen::formatRate(s.points_done_now / t).c_str());
    if (!s.manifest_written) {
      std::printf("swept-gen: %d of %d shards are in %s; no manifest yet: run again over the folder with every shard "
                  "(same parameters) to write it\n",
                  s.shards_present, s.shards, o.out.c_str());
    }
    return 0;
  } catch (const std::invalid_argument& e) {
    std::fprintf(stderr, "swept-gen: error: %s\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "swept-gen: error: %s\n", e.what());
    return 1;
  }
}
