#pragma once
// SphereModel: a conservative sphere cover of every link's collision geometry, derived
// deterministically from a RobotModel. Conservative means every point of a link's geometry (its
// volume, not only its surface) lies inside at least one of the link's spheres, so that a point
// outside every sphere is outside the geometry and its distance to the union of the spheres is a
// lower bound of its distance to the geometry. SweptBound builds on that.
// Conventions: swept/conventions.hpp (metres; sphere centres p_LC in the link frame L).
//
// How. Each collision element's bounding box (in its own frame G) is cut into a grid of cells no
// longer than `cell` on any side; a cell is dropped when the element's exact signed distance at the
// cell centre exceeds the cell's half diagonal (the cell cannot touch the element), else the cell's
// circumsphere is kept. A sphere element is kept as itself. For boxes the grid tiles the element
// exactly; for cylinders and meshes the cells that straddle the surface poke out, which the
// measured excess reports. The one knob, `cell`, trades sphere count (about volume / cell^3)
// against tightness (worst excess about 0.4 to 0.9 cell).
#include <string>
#include <vector>

#include <Eigen/Core>

#include "swept/robot_model.hpp"

namespace swept {

struct SphereModelOptions {
  /// Largest side (m) of a grid cell: smaller gives more spheres and a tighter cover. > 0.
  double cell = 0.04;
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
