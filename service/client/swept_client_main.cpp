// swept-client: talks to sweptd from a shell, as a cell controller would (service/README.md).
// sweptd caches scenes per client participant (one run of swept-client is one participant), so
// `evaluate`/`find-free` take `--cloud` (and the exact-geometry flags) to upload the scene in the
// same run; `upload` alone checks that a scene is accepted.
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <exception>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "swept/mesh_io.hpp"
#include "swept_client/client.hpp"
#include "swept_client/file_io.hpp"

using namespace swept::service;

namespace {

int report(const Status& status) {
  if (status.ok()) return 0;
  std::fprintf(stderr, "swept-client: %s: %s\n", toString(status.code), status.message.c_str());
  return 2;
}

SceneMeshSpec meshSpec(const std::string& path) {
  const swept::MeshPtr mesh = swept::loadMesh(path);
  SceneMeshSpec spec;
  for (const auto& v : mesh->vertices) {
    for (int i = 0; i < 3; ++i) spec.vertices.push_back(static_cast<float>(v[i]));
  }
  for (const auto& t : mesh->triangles) {
    for (int i = 0; i < 3; ++i) spec.triangles.push_back(static_cast<uint32_t>(t[i]));
  }
  return spec;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"swept-client: upload scenes to sweptd, send motions, print the answers"};
  app.require_subcommand(1);
  ClientOptions options;
  char host[65] = {0};
  gethostname(host, sizeof host - 1);
  options.client_id = "swept-client@" + std::string(host).substr(0, 40);
  int timeout_ms = 10000;
  app.add_option("--domain", options.domain, "DDS domain of the daemon")->capture_default_str();
  app.add_option("--partition", options.partition, "DDS partition of the daemon")->capture_default_str();
  app.add_option("--client-id", options.client_id, "client id (a label in sweptd's log)")->capture_default_str();
  std::string security_dir, identity = "controller";
  app.add_option("--security-dir", security_dir,
                 "DDS Security: the cell folder tools/dds-security.sh made (else security is off)")
      ->check(CLI::ExistingDirectory);
  app.add_option("--identity", identity, "DDS Security: this controller's identity in the cell folder")
      ->capture_default_str();
  app.add_option("--timeout-ms", timeout_ms, "request deadline")->capture_default_str();

  std::string scene_id = "default", cloud_path, boxes_path, motions_path, model;
  std::vector<std::string> mesh_paths;
  bool replace = false;
  // A value that is given is sent as it is (the daemon states its range); one that is not a
  // positive number (nan included) is refused here, where it used to be dropped without a word.
  double exact_cloud = 0, margin = 0;

  auto* info = app.add_subcommand("info", "loaded models, device, queue depth, scene cache");
  auto* upload = app.add_subcommand("upload", "upload a scene: a point cloud (PLY, PCD ascii, XYZ) and exact geometry");
  upload->add_option("--scene", scene_id, "scene id")->capture_default_str();
  upload->add_option("cloud", cloud_path, "point cloud file")->required()->check(CLI::ExistingFile);
  upload->add_flag("--replace", replace, "replace a cached scene of that id");
  upload->add_option("--boxes", boxes_path, "JSON boxes for the exact checker")->check(CLI::ExistingFile);
  upload->add_option("--mesh", mesh_paths, "mesh files (STL, OBJ, DAE) for the exact checker, in W")->check(CLI::ExistingFile);
  upload->add_option("--exact-cloud", exact_cloud, "also give the exact checker the cloud as an octree of this leaf size (m)");
  auto* drop = app.add_subcommand("drop", "drop a cached scene");
  drop->add_option("--scene", scene_id, "scene id")->capture_default_str();
  auto* evaluate = app.add_subcommand("evaluate", "predicted clearance per motion");
  auto* find_free = app.add_subcommand("find-free", "GCC-NN: the first motion verified free for a margin");
  for (auto* sub : {evaluate, find_free}) {
    sub->add_option("--scene", scene_id, "scene id")->capture_default_str();
    sub->add_option("motions", motions_path, "motions file (.csv or .json)")->required()->check(CLI::ExistingFile);
    sub->add_option("--model", model, "model name (default: by motion type)");
    sub->add_option("--cloud", cloud_path, "upload this cloud as the scene first (replacing it)")->check(CLI::ExistingFile);
    sub->add_option("--boxes", boxes_path, "with --cloud: JSON boxes for the exact checker")->check(CLI::ExistingFile);
    sub->add_option("--mesh", mesh_paths, "with --cloud: mesh files for the exact checker, in W")->check(CLI::ExistingFile);
    sub->add_option("--exact-cloud", exact_cloud, "with --cloud: the exact checker's octree leaf size (m)");
  }
  find_free->add_option("--margin", margin, "free means exact clearance > margin (m)")->required();
  CLI11_PARSE(app, argc, argv);
  if (timeout_ms < 1) {
    std::fprintf(stderr, "swept-client: --timeout-ms: expected a deadline >= 1 ms, got %d\n", timeout_ms);
    return 2;
  }
  const bool exact_cloud_given =
      upload->count("--exact-cloud") + evaluate->count("--exact-cloud") + find_free->count("--exact-cloud") > 0;
  if (exact_cloud_given && !(exact_cloud > 0 && std::isfinite(exact_cloud))) {
    std::fprintf(stderr, "swept-client: --exact-cloud: expected an octree leaf size > 0 m, got %g\n", exact_cloud);
    return 2;
  }

  try {
    options.request_timeout = std::chrono::milliseconds(timeout_ms);
    if (!security_dir.empty()) options.security = DdsSecurityFiles::fromCellDir(security_dir, identity);
    Client client(options);
    if (info->parsed()) {
      const InfoAnswer a = client.info();
      if (!a.status.ok()) return report(a.status);
      std::printf("device: %s\nexact checker: %s\nqueue: %u of %u\nscenes: %u, %llu of %llu bytes\nuptime: %.1f s, %llu requests\n",
                  a.device.c_str(), a.exact_checker.c_str(), a.queue_depth, a.queue_limit, a.scenes_cached,
                  static_cast<unsigned long long>(a.scene_bytes), static_cast<unsigned long long>(a.scene_bytes_limit),
                  a.uptime_s, static_cast<unsigned long long>(a.requests_served));
      for (const auto& m : a.models) {
        std::printf("model %s: robot %s (%s), %s, %s, measured MAE %s\n", m.name.c_str(), m.robot.c_str(),
                    m.robot_hash.c_str(), m.motion_type.c_str(), m.architecture.c_str(),
                    m.measured_mae_m < 0 ? "not recorded" : (std::to_string(m.measured_mae_m * 1000) + " mm").c_str());
      }
      return 0;
    }
    auto uploadCloud = [&](bool as_replace) {
      SceneSpec scene;
      scene.points = readPointCloud(cloud_path);
      if (!boxes_path.empty()) scene.boxes = readBoxes(boxes_path);
      for (const auto& p : mesh_paths) scene.meshes.push_back(meshSpec(p));
      if (exact_cloud_given) {
        scene.cloud_for_exact = true;
        scene.cloud_resolution = exact_cloud;
      }
      const SceneAnswer a = client.uploadScene(scene_id, scene, as_replace);
      if (a.status.ok()) {
        std::printf("scene %s: %u points, %llu bytes cached; this client has %u scenes\n", scene_id.c_str(), a.points,
                    static_cast<unsigned long long>(a.bytes), a.scenes_cached);
      }
      return report(a.status);
    };
    if (upload->parsed()) return uploadCloud(replace);
    if (drop->parsed()) return report(client.dropScene(scene_id).status);
    if (!cloud_path.empty()) {
      if (const int rc = uploadCloud(true)) return rc;
    }
    const std::vector<MotionSpec> motions = readMotions(motions_path);
    if (evaluate->parsed()) {
      const EvaluateAnswer a = client.evaluate(scene_id, motions, model);
      if (!a.status.ok()) return report(a.status);
      std::printf("%6s %12s %10s %10s %10s %8s %8s\n", "motion", "clearance_m", "x", "y", "z", "point", "segment");
      for (size_t k = 0; k < a.motions.size(); ++k) {
        const auto& m = a.motions[k];
        std::printf("%6zu %12.6f %10.4f %10.4f %10.4f %8u %8u\n", k, m.clearance, m.point[0], m.point[1], m.point[2],
                    m.point_index, m.segment_index);
      }
      std::printf("queue %.3f ms, compute %.3f ms\n", a.timings.queue_ms, a.timings.compute_ms);
      return 0;
    }
    const FindFreeAnswer a = client.findFirstFree(scene_id, motions, margin, model);
    if (!a.status.ok()) return report(a.status);
    if (a.found) {
      std::printf("first free motion: %u, exact clearance %.6f m (predicted %.6f m)\n", a.motion_index, a.exact_clearance,
                  a.predicted_clearance);
    } else {
      std::printf("none free for margin %g m\n", margin);
    }
    std::printf("exact checks %u, motions evaluated %u, network %.3f ms, exact %.3f ms, queue %.3f ms, total %.3f ms\n",
                a.exact_checks, a.motions_evaluated, a.network_ms, a.exact_ms, a.timings.queue_ms, a.timings.compute_ms);
    return a.found ? 0 : 3;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "swept-client: %s\n", e.what());
    return 1;
  }
}
