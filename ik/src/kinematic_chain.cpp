#include "shelly/ik/kinematic_chain.h"

#include <algorithm>
#include <cmath>

namespace shelly::ik {
namespace {

// Rotation by angle q about unit axis a (Rodrigues), with the common axis-aligned cases exact.
inline Eigen::Matrix3d AxisRotation(const Eigen::Vector3d& a, double q) {
  const double c = std::cos(q);
  const double s = std::sin(q);
  const double t = 1.0 - c;
  Eigen::Matrix3d R;
  R << t * a.x() * a.x() + c, t * a.x() * a.y() - s * a.z(), t * a.x() * a.z() + s * a.y(),
      t * a.x() * a.y() + s * a.z(), t * a.y() * a.y() + c, t * a.y() * a.z() - s * a.x(),
      t * a.x() * a.z() - s * a.y(), t * a.y() * a.z() + s * a.x(), t * a.z() * a.z() + c;
  return R;
}

}  // namespace

KinematicChain::KinematicChain(const RobotModel& model, const std::string& root_link,
                               const std::string& tip_link)
    : root_link_(root_link), tip_link_(tip_link) {
  const int root = model.link_index(root_link);
  const int tip = model.link_index(tip_link);
  // Walk up from the tip to the root, collecting joints.
  std::vector<int> path_joints;
  int l = tip;
  while (l != root) {
    const int pj = model.link(l).parent_joint;
    if (pj < 0) {
      throw ModelError("chain '" + root_link + "' -> '" + tip_link + "' in " + model.source() +
                       ": root link '" + root_link + "' is not an ancestor of tip link '" +
                       tip_link + "'");
    }
    path_joints.push_back(pj);
    l = model.joint(pj).parent_link;
  }
  std::reverse(path_joints.begin(), path_joints.end());

  Eigen::Isometry3d X_acc = Eigen::Isometry3d::Identity();  // previous moving frame -> here
  for (const int ji : path_joints) {
    const Joint& j = model.joint(ji);
    X_acc = X_acc * j.X_PJ;
    if (j.type == JointType::kFixed) continue;
    ChainJoint cj;
    cj.type = j.type;
    cj.R_prev = X_acc.linear();
    cj.p_prev = X_acc.translation();
    cj.axis_J = j.axis_J;
    joints_.push_back(cj);
    joint_names_.push_back(j.name);
    model_q_indices_.push_back(j.q_index);
    X_acc = Eigen::Isometry3d::Identity();
  }
  X_last_tip_ = X_acc;

  const int n = num_joints();
  lower_.resize(n);
  upper_.resize(n);
  velocity_.resize(n);
  home_.resize(n);
  for (int i = 0; i < n; ++i) {
    const Joint& j = model.movable_joint(model_q_indices_[i]);
    lower_[i] = j.lower;
    upper_[i] = j.upper;
    velocity_[i] = j.velocity;
    home_[i] = j.home;
  }

  // Reach bound: joint origin to joint origin, then the last joint origin to the tip.
  if (n > 0) p_RJ1_ = joints_[0].p_prev;
  reach_bound_m_ = X_last_tip_.translation().norm();
  for (int i = 0; i < n; ++i) {
    if (i > 0) reach_bound_m_ += joints_[i].p_prev.norm();
    if (joints_[i].type == JointType::kPrismatic) {
      reach_bound_m_ += std::max(std::abs(lower_[i]), std::abs(upper_[i]));
    }
  }
}

Eigen::VectorXd KinematicChain::mid_limits() const {
  Eigen::VectorXd q(num_joints());
  for (int i = 0; i < num_joints(); ++i) {
    q[i] =
        std::isfinite(lower_[i]) && std::isfinite(upper_[i]) ? 0.5 * (lower_[i] + upper_[i]) : 0.0;
  }
  return q;
}

ChainWorkspace KinematicChain::MakeWorkspace() const {
  ChainWorkspace ws;
  ws.R_RJ.assign(joints_.size(), Eigen::Matrix3d::Identity());
  ws.p_RJ.assign(joints_.size(), Eigen::Vector3d::Zero());
  ws.a_R.assign(joints_.size(), Eigen::Vector3d::UnitZ());
  return ws;
}

void KinematicChain::ForwardKinematics(const Eigen::Ref<const Eigen::VectorXd>& q,
                                       ChainWorkspace* ws) const {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();  // current moving frame in root
  Eigen::Vector3d p = Eigen::Vector3d::Zero();
  const int n = num_joints();
  for (int i = 0; i < n; ++i) {
    const ChainJoint& cj = joints_[i];
    p.noalias() += R * cj.p_prev;
    const Eigen::Matrix3d R_J = R * cj.R_prev;
    ws->R_RJ[i] = R_J;
    ws->p_RJ[i] = p;
    ws->a_R[i].noalias() = R_J * cj.axis_J;
    if (cj.type == JointType::kPrismatic) {
      R = R_J;
      p.noalias() += q[i] * ws->a_R[i];
    } else {
      R.noalias() = R_J * AxisRotation(cj.axis_J, q[i]);
    }
  }
  ws->X_RT.linear().noalias() = R * X_last_tip_.linear();
  ws->X_RT.translation() = p + R * X_last_tip_.translation();
}

Eigen::Isometry3d KinematicChain::TipPose(const Eigen::Ref<const Eigen::VectorXd>& q) const {
  ChainWorkspace ws = MakeWorkspace();
  ForwardKinematics(q, &ws);
  return ws.X_RT;
}

void KinematicChain::Jacobian(const ChainWorkspace& ws, Matrix6Xd* J) const {
  const Eigen::Vector3d p_tip = ws.X_RT.translation();
  for (int i = 0; i < num_joints(); ++i) {
    const Eigen::Vector3d& a = ws.a_R[i];
    if (joints_[i].type == JointType::kPrismatic) {
      J->col(i).head<3>() = a;
      J->col(i).tail<3>().setZero();
    } else {
      J->col(i).head<3>() = a.cross(p_tip - ws.p_RJ[i]);
      J->col(i).tail<3>() = a;
    }
  }
}

}  // namespace shelly::ik
