#include <cmath>
#include <random>
#include <stdexcept>
#include <string>

#include "swept/box_world.hpp"
#include "swept/exact_checker.hpp"

namespace swept {

BoxWorld makeBoxWorld(const RobotModel& robot, uint64_t seed, const BoxWorldOptions& o) {
  if (o.boxes < 0 || o.goals < 1 || !(o.side_min > 0) || !(o.side_max >= o.side_min) || !(o.point_density >= 0) ||
      !((o.centre_max - o.centre_min).array() >= 0).all())
    throw std::invalid_argument("makeBoxWorld: expected boxes >= 0, goals >= 1, 0 < side_min <= side_max, density >= 0 "
                                "and centre_min <= centre_max; got boxes " + std::to_string(o.boxes) + ", goals " +
                                std::to_string(o.goals) + ", sides [" + std::to_string(o.side_min) + ", " +
                                std::to_string(o.side_max) + "]");
  // std::mt19937_64 and our own mapping to [0, 1): the standard distributions are not guaranteed
  // to give the same numbers on every library, and the same seed must give the same bytes.
  std::mt19937_64 rng(seed);
  const auto uniform = [&] { return static_cast<double>(rng() >> 11) * 0x1.0p-53; };
  const auto between = [&](double a, double b) { return a + (b - a) * uniform(); };
  const auto normal = [&] {  // Box-Muller, for uniform rotations
    const double u1 = 1.0 - uniform(), u2 = uniform();
    return std::sqrt(-2 * std::log(u1)) * std::cos(2 * M_PI * u2);
  };

  const Eigen::VectorXd lo = robot.samplingLower(), hi = robot.samplingUpper();
  const auto config = [&] {
    Eigen::VectorXd q(robot.dof());
    for (int j = 0; j < robot.dof(); ++j) q[j] = between(lo[j], hi[j]);
    return q;
  };
  constexpr int kStartDraws = 1000, kSceneDraws = 100;
  BoxWorld w;
  w.seed = seed;
  std::vector<Eigen::Vector3f> points;
  for (int attempt = 0;; ++attempt) {
    w.scene = Scene{};
    points.clear();
    for (int i = 0; i < o.boxes; ++i) {
      BoxObstacle b;
      Eigen::Quaterniond q(normal(), normal(), normal(), normal());
      b.X_WB.linear() = q.normalized().toRotationMatrix();
      for (int k = 0; k < 3; ++k) b.X_WB.translation()[k] = between(o.centre_min[k], o.centre_max[k]);
      for (int k = 0; k < 3; ++k) b.size[k] = between(o.side_min, o.side_max);
      // Surface points, face by face: the face normal to axis k at +-size[k]/2.
      for (int k = 0; k < 3; ++k) {
        const int a = (k + 1) % 3, c = (k + 2) % 3;
        const double area = b.size[a] * b.size[c];
        for (int sign = -1; sign <= 1; sign += 2) {
          const int n = static_cast<int>(std::floor(area * o.point_density + uniform()));
          for (int p = 0; p < n; ++p) {
            Eigen::Vector3d p_B;
            p_B[k] = sign * b.size[k] / 2;
            p_B[a] = between(-b.size[a] / 2, b.size[a] / 2);
            p_B[c] = between(-b.size[c] / 2, b.size[c] / 2);
            points.push_back((b.X_WB * p_B).cast<float>());
          }
        }
      }
      w.scene.boxes.push_back(b);
    }
    w.scene.points.resize(static_cast<Eigen::Index>(points.size()), 3);
    for (size_t i = 0; i < points.size(); ++i) w.scene.points.row(static_cast<Eigen::Index>(i)) = points[i].transpose();

    w.start = config();
    if (!o.collision_free_start) break;
    // A box on the robot's base makes every start collide: such a scene is drawn again.
    ExactChecker checker(robot, w.scene);
    bool found = checker.distance(w.start) > o.start_margin;
    for (int draw = 1; !found && draw < kStartDraws; ++draw) {
      w.start = config();
      found = checker.distance(w.start) > o.start_margin;
    }
    if (found) break;
    if (attempt + 1 == kSceneDraws)
      throw std::runtime_error("makeBoxWorld: no scene with a collision-free start in " + std::to_string(kSceneDraws) +
                               " draws, seed " + std::to_string(seed));
  }
  for (int g = 0; g < o.goals; ++g) w.motions.push_back(LinearMotion{w.start, config()});
  w.scene.description = "box world seed " + std::to_string(seed) + ": " + std::to_string(o.boxes) + " boxes, " +
                        std::to_string(points.size()) + " points, " + std::to_string(o.goals) + " motions";
  return w;
}

}  // namespace swept
