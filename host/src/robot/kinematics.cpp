#include <cmath>

#include <Eigen/LU>
#include <Eigen/SVD>

#include "swept/error.hpp"
#include "swept/kinematics.hpp"

namespace swept {

FkWorkspace::FkWorkspace(const RobotModel& model)
    : X_WL(model.links().size(), Pose::Identity()), jacobian(6, model.dof()) {}

void forwardKinematics(const RobotModel& model, FkWorkspace& ws, const Eigen::Ref<const Eigen::VectorXd>& q) {
  SWEPT_ASSERT(q.size() == model.dof());
  SWEPT_ASSERT(ws.X_WL.size() == model.links().size());
  const auto& links = model.links();
  const auto& joints = model.joints();
  const auto& order = model.linkOrder();
  ws.X_WL[order[0]].setIdentity();
  for (size_t k = 1; k < order.size(); ++k) {
    const int li = order[k];
    const Joint& j = joints[links[li].parent_joint];
    Pose X_PC = j.X_PJ;
    switch (j.type) {
      case JointType::Revolute:
      case JointType::Continuous:
        X_PC.linear() = X_PC.linear() * Eigen::AngleAxisd(q[j.q_index], j.axis).toRotationMatrix();
        break;
      case JointType::Prismatic:
        X_PC.translation() += X_PC.linear() * (j.axis * q[j.q_index]);
        break;
      case JointType::Fixed:
        break;
    }
    ws.X_WL[li] = ws.X_WL[j.parent] * X_PC;
  }
}

void linkJacobian(const RobotModel& model, FkWorkspace& ws, int link) {
  ws.jacobian.setZero();
  const Eigen::Vector3d p_WE = ws.X_WL[link].translation();
  for (int li = link; model.links()[li].parent_joint >= 0;) {
    const Joint& j = model.joints()[model.links()[li].parent_joint];
    if (j.q_index >= 0) {
      // The child frame coincides with the joint frame J, so the axis is fixed in it.
      const Eigen::Vector3d a_W = ws.X_WL[li].linear() * j.axis;
      if (j.type == JointType::Prismatic) {
        ws.jacobian.col(j.q_index).head<3>() = a_W;
      } else {
        ws.jacobian.col(j.q_index).head<3>() = a_W.cross(p_WE - ws.X_WL[li].translation());
        ws.jacobian.col(j.q_index).tail<3>() = a_W;
      }
    }
    li = j.parent;
  }
}

namespace {

Eigen::Matrix<double, 6, 1> poseError(const Pose& X_WT, const Pose& X_WE) {
  Eigen::Matrix<double, 6, 1> e;
  e.head<3>() = X_WT.translation() - X_WE.translation();
  const Eigen::AngleAxisd aa(X_WT.linear() * X_WE.linear().transpose());
  e.tail<3>() = aa.axis() * aa.angle();
  return e;
}

}  // namespace

IkResult inverseKinematics(const RobotModel& model, FkWorkspace& ws, int link, const Pose& X_WT,
                           const Eigen::Ref<const Eigen::VectorXd>& seed, const IkOptions& options) {
  IkResult result;
  result.q = seed;
  const Eigen::VectorXd lower = model.lowerLimits(), upper = model.upperLimits();
  Eigen::Matrix<double, 6, 6> JJt;
  for (int it = 0; it <= options.max_iterations; ++it) {
    forwardKinematics(model, ws, result.q);
    const Eigen::Matrix<double, 6, 1> e = poseError(X_WT, ws.X_WL[link]);
    result.position_error = e.head<3>().norm();
    result.orientation_error = e.tail<3>().norm();
    result.iterations = it;
    if (result.position_error <= options.position_tolerance && result.orientation_error <= options.orientation_tolerance) {
      result.converged = true;
      return result;
    }
    if (it == options.max_iterations) break;
    linkJacobian(model, ws, link);
    const auto& J = ws.jacobian;
    // Damping shrinks with the error, so the last iterations are plain Gauss-Newton steps.
    const double lambda = options.damping * e.norm();
    JJt.noalias() = J * J.transpose();
    JJt.diagonal().array() += lambda * lambda;
    Eigen::VectorXd dq = J.transpose() * JJt.ldlt().solve(e);
    const double largest = dq.cwiseAbs().maxCoeff();
    if (largest > options.max_step) dq *= options.max_step / largest;
    const Eigen::VectorXd next = (result.q + dq).cwiseMax(lower).cwiseMin(upper);
    if ((next - result.q).cwiseAbs().maxCoeff() < 1e-15) {
      result.failure = (next.array() <= lower.array()).any() || (next.array() >= upper.array()).any()
                           ? "joint limit"
                           : "no progress (singular)";
      return result;
    }
    result.q = next;
  }
  result.failure = "did not converge in " + std::to_string(options.max_iterations) + " iterations";
  return result;
}

}  // namespace swept
