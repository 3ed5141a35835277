// swept-demo: the first half of the README's demo: the robot from its URDF, sampled motions of each
// type and their discretization. tools/swept demo then runs the box world on the shipped model.
#include <cstdio>
#include <iostream>
#include <random>

#include <CLI/CLI.hpp>

#include "swept/kinematics.hpp"
#include "swept/motion.hpp"
#include "swept/sphere_model.hpp"
#include "swept/swept_bound.hpp"

namespace {

Eigen::VectorXd sampleQ(const swept::RobotModel& m, std::mt19937_64& rng) {
  Eigen::VectorXd q(m.dof());
  const Eigen::VectorXd lo = m.samplingLower(), hi = m.samplingUpper();
  for (int i = 0; i < m.dof(); ++i) q[i] = std::uniform_real_distribution<double>(lo[i], hi[i])(rng);
  return q;
}

void printPath(const swept::RobotModel& model, const swept::Path& path, const char* label) {
  swept::FkWorkspace ws(model);
  const int flange = model.flangeLink();
  std::printf("%s: %d steps; every 40th configuration (rad) and flange position (m):\n", label, path.steps());
  for (int k = 0; k <= path.steps(); k += std::max(1, path.steps() / 5)) {
    const Eigen::VectorXd q = path.knots().col(k);
    swept::forwardKinematics(model, ws, q);
    const Eigen::Vector3d p = ws.X_WL[flange].translation();
    std::printf("  s=%.3f q=[", path.knotS()[k]);
    for (int i = 0; i < q.size(); ++i) std::printf("%s%+.3f", i ? " " : "", q[i]);
    std::printf("] flange=(%+.3f %+.3f %+.3f)\n", p.x(), p.y(), p.z());
  }
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"swept demo: the robot, its motions, and (as they are built) the box-world run"};
  std::string assets = "assets";
  uint64_t seed = 7;
  std::string ply = "sphere_cover.ply";
  double cell = 0.07;
  app.add_option("--assets", assets, "the assets folder");
  app.add_option("--ply", ply, "where to write the sphere cover of the arm (PLY, at q = 0); its gripper variant goes "
                               "beside it with _gripper before .ply");
  app.add_option("--sphere-cell", cell, "the sphere cover's cell (m): smaller gives more, tighter spheres");
  app.add_option("--seed", seed, "random seed for the sampled motions");
  CLI11_PARSE(app, argc, argv);

  try {
    const auto model = swept::RobotModel::fromUrdfFile(assets + "/robots/kr6r900/kr6r900.urdf");
    std::cout << model.summary() << "\n";
    // The conservative sphere cover that culling builds on (issue 11), for the arm and the arm with
    // gripper: count and excess per link, and a PLY to look at.
    {
      swept::SphereModelOptions so;
      so.cell = cell;
      const auto cover = swept::SphereModel::build(model, so);
      std::cout << "arm " << cover.summary(model);
      cover.writePly(model, Eigen::VectorXd::Zero(model.dof()), ply);
      const auto gripper = swept::RobotModel::fromUrdfFile(assets + "/robots/kr6r900/kr6r900_gripper.urdf");
      const auto gcover = swept::SphereModel::build(gripper, so);
      std::cout << "arm with gripper " << gcover.summary(gripper);
      std::string gply = ply;
      const auto dot = gply.rfind(".ply");
      gply = dot == std::string::npos ? gply + "_gripper" : gply.substr(0, dot) + "_gripper.ply";
      gcover.writePly(gripper, Eigen::VectorXd::Zero(gripper.dof()), gply);
      std::printf("sphere covers written (at q = 0) to %s and %s\n\n", ply.c_str(), gply.c_str());
    }
    std::mt19937_64 rng(seed);

    const swept::LinearMotion linear{sampleQ(model, rng), sampleQ(model, rng)};
    printPath(model, swept::Path::make(model, linear), "linear motion (joint space)");

    // Random spline draws are often infeasible (the straight flange line leaves the workspace or
    // crosses a singularity); redraw and count, as the dataset generator does.
    int infeasible = 0;
    for (int draw = 0; draw < 1000; ++draw) {
      const swept::SplineMotion spline{sampleQ(model, rng), sampleQ(model, rng)};
      std::string why;
      double s = 0;
      if (auto path = swept::Path::tryMake(model, spline, {}, &why, &s)) {
        std::printf("\nspline motion (task space) after %d infeasible draw(s)", infeasible);
        printPath(model, *path, "");
        break;
      }
      if (infeasible++ < 3) std::printf("  infeasible spline draw: at s=%.3f: %s\n", s, why.c_str());
    }

    std::printf(
        "\nNext (tools/swept demo runs it): the paper's box world on the shipped model, exact checks by FCL.\n");
  } catch (const std::exception& e) {
    std::fprintf(stderr, "swept-demo: %s\n", e.what());
    return 1;
  }
  return 0;
}
