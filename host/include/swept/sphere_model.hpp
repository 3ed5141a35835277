#pragma once
// SphereModel: a conservative sphere cover of every link's collision geometry, derived
// deterministically from a RobotModel. Conservative means every point of a link's geometry (its
// volume, not only its surface) lies inside at least one of the link's spheres, so that a point
// outside every sphere is outside the geometry and its distance to the union of the spheres is a
// lower bound of its distance to the geometry. SweptBound builds on that.
// Conventions: swept/conventions.hpp (metres; sphere centres p_LC in the link frame L).
//
// How. Each collision element's bounding box (in its own frame G) is a grid of cells no longer
// than `cell` on any side, visited as an octree. The element's exact signed distance at a
// cell's centre decides: farther than the half diagonal, the cell cannot touch the element and is
// dropped; deeper than the half diagonal, its circumsphere lies inside and is kept whole at any
// size (interior spheres add no excess and cost few spheres); else, at leaf size, the sphere around
// the cell clipped to the element (exact for boxes and cylinders, to the mesh's bounding box for
// meshes) is kept. A sphere element is kept as itself. The one knob, `cell`, trades sphere count
// (about surface area / cell^2) against tightness; the measured excess reports the result.
#include <string>
#include <vector>

#include <Eigen/Core>

#include "swept/robot_model.hpp"

namespace swept {

struct SphereModelOptions {
  /// Largest side (m) of a grid cell: smaller gives more spheres and a tighter cover. > 0.
  double cell = 0.07;
  CollisionVariant variant = CollisionVariant::Detailed;
  /// Directions sampled on each sphere to measure its excess (see LinkSpheres).
  int excess_directions = 64;
};

struct LinkSpheres {
  int link = -1;                         ///< index into RobotModel::links()
  std::vector<Eigen::Vector4d> spheres;  ///< (p_LC, radius), link frame, metres
  /// Excess of a sphere: how far it reaches beyond the link's geometry, measured as the largest
  /// signed distance to the geometry over `excess_directions` points on its surface (0 when the
  /// sphere lies inside). Worst and mean over the link's spheres (m).
  double worst_excess = 0, mean_excess = 0;
};

class SphereModel {
 public:
  /// Throws std::invalid_argument for cell <= 0 or not finite, fewer than 6 excess directions, a
  /// robot without collision geometry in that variant, or an open mesh element (no inside to cover).
  static SphereModel build(const RobotModel& model, const SphereModelOptions& options = {});

  /// Only links that carry geometry, in increasing link index.
  const std::vector<LinkSpheres>& links() const { return links_; }
  int count() const;
  const SphereModelOptions& options() const { return options_; }
  const std::string& robotHash() const { return robot_hash_; }

  /// One line per link: sphere count, worst and mean excess (mm); a total line first.
  std::string summary(const RobotModel& model) const;
  /// Writes the spheres posed at configuration q (world frame) as one PLY mesh (each sphere an
  /// icosphere of 80 triangles, coloured per link). Throws std::invalid_argument for a bad q and
  /// std::runtime_error when the file cannot be written.
  void writePly(const RobotModel& model, const Eigen::VectorXd& q, const std::string& path) const;

 private:
  std::vector<LinkSpheres> links_;
  SphereModelOptions options_;
  std::string robot_hash_;
};

}  // namespace swept
