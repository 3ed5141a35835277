// swept-mesh: the swept volume of one motion as a network sees it, next to the ground truth (the
// paper's Fig. 4/5). Marching tetrahedra over the network's SDF on a grid (1 cm by default),
// both meshes as PLY, their distance both ways, and a side-by-side PNG (truth grey, network red).
#include <chrono>
#include <cmath>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "dataset.hpp"
#include "mesh_compare.hpp"
#include "network_grid.hpp"
#include "render.hpp"
#include "generator.hpp"
#include "swept/mesh_io.hpp"
#include "swept/shape_sdf.hpp"
#include "swept/swept_sdf.hpp"

namespace {

struct Args {
  std::string model, robot = SWEPT_ASSETS_DIR "/robots/kr6r900/kr6r900.urdf";
  std::string q0_text, q1_text, dataset, out = "swept-mesh";
  std::vector<std::string> package_path;
  int64_t test_motion = -1;
  double cell = 0.01, pad = 0.05, truth_cell = -1;
  int64_t samples = 20000;
  int threads = 0, image_size = 800;
  bool bf16 = false;
};

Eigen::VectorXd parseJoints(const std::string& flag, const std::string& text, int dof) {
  std::vector<double> v;
  std::stringstream in(text);
  std::string item;
  while (std::getline(in, item, ',')) {
    try {
      size_t used = 0;
      v.push_back(std::stod(item, &used));
      if (used != item.size()) throw std::invalid_argument(item);
    } catch (const std::exception&) {
      throw std::invalid_argument(flag + ": expected comma-separated numbers (radians), got '" + text + "'");
    }
  }
  if (static_cast<int>(v.size()) != dof) {
    throw std::invalid_argument(flag + ": expected " + std::to_string(dof) + " joint values, got " +
                                std::to_string(v.size()) + " ('" + text + "')");
  }
  return Eigen::Map<Eigen::VectorXd>(v.data(), dof);
}

void run(const Args& a) {
  using Clock = std::chrono::steady_clock;
  // Bounds that keep a typo from running for hours or failing to allocate only after the work:
  // the grid has (extent / cell)^3 nodes, the picture image_size^2 pixels per panel.
  if (!(a.cell >= 1e-3) || !std::isfinite(a.cell)) {
    throw std::invalid_argument("--cell: expected a finite grid spacing >= 0.001 m, got " + std::to_string(a.cell));
  }
  // -1: not given (the --cell spacing); anything else is a spacing of its own.
  if (a.truth_cell != -1 && (!(a.truth_cell >= 1e-3) || !std::isfinite(a.truth_cell))) {
    throw std::invalid_argument("--truth-cell: expected a finite grid spacing >= 0.001 m, got " + std::to_string(a.truth_cell));
  }
  if (!(a.pad >= 0) || !(a.pad <= 10)) throw std::invalid_argument("--pad: expected 0 to 10 m, got " + std::to_string(a.pad));
  if (a.samples < 1) throw std::invalid_argument("--samples: expected >= 1, got " + std::to_string(a.samples));
  if (a.image_size < 8 || a.image_size > 8192) {
    throw std::invalid_argument("--image-size: expected 8 to 8192 pixels, got " + std::to_string(a.image_size));
  }
  if (a.threads < 0) throw std::invalid_argument("--threads: expected >= 0 (0 = every core), got " + std::to_string(a.threads));
  // The output folder first: a typo should not cost the whole grid evaluation.
  const std::filesystem::path out_dir = std::filesystem::path(a.out).parent_path();
  if (!out_dir.empty()) std::filesystem::create_directories(out_dir);
  const swept::RobotModel robot = swept::gen::loadRobot(a.robot, a.package_path);
  swept::Network net = swept::Network::load(a.model);
  const int dof = robot.dof();

  // The motion: given, or the K-th of a dataset's test split (whose robot must be this one).
  Eigen::VectorXd q0, q1;
  std::string motion_type = net.info.motion_type;
  if (!a.dataset.empty()) {
    if (!a.q0_text.empty() || !a.q1_text.empty()) throw std::invalid_argument("give either --dataset or --q0/--q1, not both");
    if (a.test_motion < 0) throw std::invalid_argument("--dataset needs --test-motion K (K >= 0)");
    const auto manifest = swept::gen::readManifest(a.dataset);
    if (manifest.robot_hash != robot.urdfHash()) {
      throw std::invalid_argument("--dataset " + a.dataset + " was made for robot '" + manifest.robot + "' (urdf hash " +
                                  manifest.robot_hash + "), not --robot " + a.robot + " (urdf hash " + robot.urdfHash() + ")");
    }
    const auto test = swept::gen::splitMotions(manifest, "test");
    if (test.empty()) {
      throw std::invalid_argument("--dataset " + a.dataset + ": expected a test split with motions, got none (made with --splits "
                                  "that leave the test share 0?); use --q0/--q1 instead");
    }
    if (a.test_motion >= static_cast<int64_t>(test.size())) {
      throw std::invalid_argument("--test-motion: expected an index below " + std::to_string(test.size()) +
                                  " (the test split's motions), got " + std::to_string(a.test_motion));
    }
    const auto& row = test[static_cast<size_t>(a.test_motion)];
    q0 = Eigen::Map<const Eigen::VectorXf>(row.data(), dof).cast<double>();
    q1 = Eigen::Map<const Eigen::VectorXf>(row.data() + dof, dof).cast<double>();
    motion_type = manifest.motion_type;
  } else {
    if (a.q0_text.empty() || a.q1_text.empty()) throw std::invalid_argument("expected --q0 and --q1, or --dataset and --test-motion");
    q0 = parseJoints("--q0", a.q0_text, dof);
    q1 = parseJoints("--q1", a.q1_text, dof);
  }
  try {
    net.requireCompatible(robot.urdfHash(), motion_type);
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument("--model " + a.model + " refused: " + e.what());
  }
  const swept::MotionType type = swept::parseMotionType(motion_type);
  const swept::Motion motion = swept::toMotion(swept::makeSegment(type, q0, q1));
  const swept::Path path = swept::Path::make(robot, motion);

  // Ground truth.
  auto t0 = Clock::now();
  const swept::SweptSdf sdf(robot);
  const swept::SweptSdf::Sweep sweep = sdf.prepare(path);
  const double truth_cell = a.truth_cell > 0 ? a.truth_cell : a.cell;
  const swept::TriangleMesh truth = swept::sweptSurface(sweep, {.cell = truth_cell, .tolerance = 1e-3});
  std::fprintf(stderr, "ground truth: %zu triangles (cell %.3f m) in %.1f s\n", truth.triangles.size(), truth_cell,
               std::chrono::duration<double>(Clock::now() - t0).count());

  // The network's field over the truth's box grown by --pad: a prediction farther out is not seen.
  Eigen::AlignedBox3d box = sweep.bounds();
  box.min().array() -= a.pad;
  box.max().array() += a.pad;
  // The network's grid is dense: (box / cell)^3 points, each one evaluation.
  const double grid_points = ((box.sizes() / a.cell).array() + 2).prod();
  if (grid_points > 2e8) {
    throw std::invalid_argument("--cell " + std::to_string(a.cell) + " m over the " + std::to_string(box.sizes().x()) + " x " +
                                std::to_string(box.sizes().y()) + " x " + std::to_string(box.sizes().z()) +
                                " m box: " + std::to_string(static_cast<long long>(grid_points)) +
                                " network evaluations, expected at most 2e8 (a coarser --cell or a smaller --pad)");
  }
  std::optional<swept::SweptBoundMotion> bound;
  if (net.bound_input) bound = swept::SweptBound::forNetwork(robot, *net.bound_input).prepare(path);
  swept::CpuEvaluator evaluator(std::move(net),
                                a.bf16 ? swept::CpuEvaluator::Precision::Bf16 : swept::CpuEvaluator::Precision::Fp32, a.threads);
  t0 = Clock::now();
  swept::SdfGrid grid = swept::mesh::networkGrid(evaluator, q0, q1, box, a.cell, 65536, [&](int64_t done, int64_t total) {
    const double elapsed = std::chrono::duration<double>(Clock::now() - t0).count();
    std::fprintf(stderr, "\rnetwork grid %lld/%lld points, %.0f s elapsed, ETA %.0f s   ", static_cast<long long>(done),
                 static_cast<long long>(total), elapsed, elapsed / static_cast<double>(done) * static_cast<double>(total - done));
  }, bound ? &*bound : nullptr);
  const double grid_seconds = std::chrono::duration<double>(Clock::now() - t0).count();
  std::fprintf(stderr, "\n");
  const int64_t cut = grid.closeAtBoundary();  // a volume reaching past the box is capped there
  const swept::TriangleMesh predicted = swept::isoSurface(grid);

  swept::writePly(truth, a.out + "-truth.ply");
  swept::writePly(predicted, a.out + "-network.ply");

  std::printf("swept-mesh: %s, %s motion\n  q0 = [", evaluator.name().c_str(), motion_type.c_str());
  for (int j = 0; j < dof; ++j) std::printf("%s%.17g", j ? ", " : "", q0[j]);
  std::printf("]\n  q1 = [");
  for (int j = 0; j < dof; ++j) std::printf("%s%.17g", j ? ", " : "", q1[j]);
  std::printf("]\n");
  std::printf("network grid: %d x %d x %d = %lld points (cell %.3f m) in %.1f s; %zu triangles\n", grid.corners[0],
              grid.corners[1], grid.corners[2], static_cast<long long>(grid.size()), a.cell, grid_seconds,
              predicted.triangles.size());
  if (cut > 0) {
    std::printf("note: %lld grid-boundary points are inside per the network: its volume reaches past the box "
                "(truth bounds + %.3f m) and is capped there\n", static_cast<long long>(cut), a.pad);
  }

  // Distances, both ways. network -> truth: the exact SweptSdf at the sampled points (within its
  // 0.5 mm tolerance). truth -> network: point-to-triangle distance to the network's mesh.
  if (predicted.triangles.empty()) {
    std::printf("distance: the network's mesh is empty (no zero crossing in the box): no distances\n");
  } else {
    const auto to_truth = swept::mesh::surfaceDistance(
        predicted, [&](const Eigen::Vector3d& p) { return sweep.distance(p); }, a.samples, 1);
    const swept::MeshSdf predicted_sdf(std::make_shared<const swept::TriangleMesh>(predicted));
    const auto to_network = swept::mesh::surfaceDistance(
        truth, [&](const Eigen::Vector3d& p) { return predicted_sdf.distance(p); }, a.samples, 2);
    std::printf("distance network mesh -> truth (exact SweptSdf, %lld samples): mean %.2f mm, max %.2f mm\n",
                static_cast<long long>(to_truth.samples), to_truth.mean * 1e3, to_truth.max * 1e3);
    std::printf("distance truth mesh -> network mesh (point-to-triangle, %lld samples): mean %.2f mm, max %.2f mm\n",
                static_cast<long long>(to_network.samples), to_network.mean * 1e3, to_network.max * 1e3);
  }

  const auto image = swept::mesh::renderSideBySide({{&truth, swept::mesh::kTruthGrey}, {&predicted, swept::mesh::kNetworkRed}},
                                                   a.image_size, a.image_size, truth);
  swept::mesh::writePng(image, a.out + ".png");
  std::printf("wrote %s-truth.ply, %s-network.ply, %s.png (truth grey left, network red right)\n", a.out.c_str(),
              a.out.c_str(), a.out.c_str());
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"swept-mesh: a network's swept volume for one motion, meshed, measured against the ground truth and drawn"};
  Args a;
  app.add_option("--model", a.model, "network file (.safetensors)")->required();
  app.add_option("--robot", a.robot, "robot URDF")->capture_default_str();
  app.add_option("--package-path", a.package_path,
                 "folder searched for package:// meshes, before ROS_PACKAGE_PATH (repeatable)");
  app.add_option("--q0", a.q0_text, "start configuration, comma-separated radians");
  app.add_option("--q1", a.q1_text, "goal configuration, comma-separated radians");
  app.add_option("--dataset", a.dataset, "swept-gen dataset folder: take the motion from its test split");
  app.add_option("--test-motion", a.test_motion, "index K of the motion in the dataset's test split");
  app.add_option("--cell", a.cell, "grid spacing for the network's mesh (m)")->capture_default_str();
  app.add_option("--truth-cell", a.truth_cell, "grid spacing for the ground-truth mesh (m); default --cell");
  app.add_option("--pad", a.pad, "grid box: the truth's bounds grown by this (m)")->capture_default_str();
  app.add_option("--samples", a.samples, "surface samples per distance direction")->capture_default_str();
  app.add_option("--threads", a.threads, "evaluator threads (0 = every core)")->capture_default_str();
  app.add_option("--image-size", a.image_size, "pixels per side of each panel")->capture_default_str();
  app.add_flag("--bf16", a.bf16, "evaluate in bf16 (CPUs with AVX512_BF16)");
  app.add_option("--out", a.out, "output prefix: PREFIX-truth.ply, PREFIX-network.ply, PREFIX.png")->capture_default_str();
  try {
    app.parse(argc, argv);
    run(a);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "swept-mesh: %s\n", e.what());
    return 1;
  }
  return 0;
}
