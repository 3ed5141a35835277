#pragma once
// Forward kinematics, Jacobians and numerical inverse kinematics, shaped f(const RobotModel&,
// FkWorkspace&, q) after pinocchio: the model is immutable, the workspace is per-thread scratch
// sized once, so no call allocates. Conventions: swept/conventions.hpp.
#include <string>
#include <vector>

#include <Eigen/Core>

#include "swept/conventions.hpp"
#include "swept/robot_model.hpp"

namespace swept {

struct FkWorkspace {
  explicit FkWorkspace(const RobotModel& model);
  std::vector<Pose> X_WL;  ///< every link frame in the world, indexed like RobotModel::links()
  Eigen::Matrix<double, 6, Eigen::Dynamic> jacobian;  ///< rows: linear (3), angular (3)
};

/// Fills ws.X_WL for configuration q. Precondition: q.size() == model.dof() (checked by assert
/// only; validate user input with RobotModel::checkConfiguration first).
void forwardKinematics(const RobotModel& model, FkWorkspace& ws, const Eigen::Ref<const Eigen::VectorXd>& q);

/// The geometric Jacobian of the origin of `link` in W at the configuration of the last
/// forwardKinematics call: ws.jacobian (6 x dof), linear rows first.
void linkJacobian(const RobotModel& model, FkWorkspace& ws, int link);

struct IkOptions {
  int max_iterations = 100;
  double position_tolerance = 1e-9;     ///< metres
  double orientation_tolerance = 1e-9;  ///< radians
  double damping = 1e-3;                ///< Levenberg-Marquardt damping, scaled by the error
  double max_step = 0.2;                ///< largest joint change per iteration (rad or m)
};

struct IkResult {
  bool converged = false;
  Eigen::VectorXd q;
  double position_error = 0;     ///< metres
  double orientation_error = 0;  ///< radians
  int iterations = 0;
  std::string failure;           ///< why it did not converge (limit, singular, iterations)
};

/// Damped least-squares IK for the pose X_WT of `link`, starting from `seed`. Joint limits are
/// respected: an iterate that would leave them is clamped, and a solution on a limit that does not
/// reach the target reports failure "joint limit". Preconditions as forwardKinematics. On a converged
/// return, ws.X_WL holds the forward kinematics of the result's q (its last iterate), so a caller need
/// not compute them again; ws.jacobian does not (it is an earlier iterate's, if any).
IkResult inverseKinematics(const RobotModel& model, FkWorkspace& ws, int link, const Pose& X_WT,
                           const Eigen::Ref<const Eigen::VectorXd>& seed, const IkOptions& options = {});

}  // namespace swept
