// A serial chain of a RobotModel from a root link to a tip link: forward kinematics and the
// analytic geometric Jacobian. The chain is constant; `ChainWorkspace` is the per-call scratch
// space (Pinocchio's Model/Data split): FK and Jacobian allocate nothing once it exists.
#pragma once

#include <Eigen/Geometry>
#include <string>
#include <vector>

#include "shelly/ik/robot_model.h"

namespace shelly::ik {

using Matrix6Xd = Eigen::Matrix<double, 6, Eigen::Dynamic>;
using Vector6d = Eigen::Matrix<double, 6, 1>;

/// Per-call results and scratch of KinematicChain; make it with chain.MakeWorkspace().
/// Not shareable between threads (one per thread).
struct ChainWorkspace {
  std::vector<Eigen::Matrix3d> R_RJ;  ///< orientation of each joint frame J_i in the root
  std::vector<Eigen::Vector3d> p_RJ;  ///< origin of each joint frame J_i in the root, m
  std::vector<Eigen::Vector3d> a_R;   ///< each joint axis expressed in the root (unit)
  Eigen::Isometry3d X_RT = Eigen::Isometry3d::Identity();  ///< tip pose in the root
};

class KinematicChain {
 public:
  /// The chain of `model` from `root_link` to `tip_link` (root must be an ancestor of tip).
  /// Joint order: root to tip, movable joints only. Keeps a copy of what it needs; the model
  /// may be destroyed afterwards.
  /// @throws ModelError naming the link if either is unknown or root is not an ancestor.
  KinematicChain(const RobotModel& model, const std::string& root_link,
                 const std::string& tip_link);

  const std::string& root_link() const { return root_link_; }
  const std::string& tip_link() const { return tip_link_; }
  int num_joints() const { return static_cast<int>(joints_.size()); }
  const std::vector<std::string>& joint_names() const { return joint_names_; }
  /// Index of each chain joint in the model's configuration vector.
  const std::vector<int>& model_q_indices() const { return model_q_indices_; }

  const Eigen::VectorXd& lower_limits() const { return lower_; }        ///< rad or m
  const Eigen::VectorXd& upper_limits() const { return upper_; }        ///< rad or m
  const Eigen::VectorXd& velocity_limits() const { return velocity_; }  ///< rad/s or m/s
  const Eigen::VectorXd& home() const { return home_; }
  /// Midway between the limits (0 for continuous joints): TRAC-IK's "nominal" seed.
  Eigen::VectorXd mid_limits() const;
  /// True for a revolute/continuous joint, false for prismatic.
  bool is_revolute(int i) const { return joints_[i].type != JointType::kPrismatic; }

  /// Origin of the first joint's frame J_1 in the root frame, m. Constant: no joint of the
  /// chain moves it (a joint's own motion leaves its origin in place).
  const Eigen::Vector3d& first_joint_origin_R() const { return p_RJ1_; }
  /// Upper bound on |p_RT(q) - first_joint_origin_R()| over every configuration, m: the sum of
  /// the fixed offsets |p| from each joint origin to the next and from the last joint origin to
  /// the tip (URDF <origin xyz> of the joints in between, composed), plus max(|lower|, |upper|)
  /// of each prismatic joint. Rotations preserve lengths, so by the triangle inequality no
  /// configuration puts the tip farther.
  double reach_bound_m() const { return reach_bound_m_; }

  ChainWorkspace MakeWorkspace() const;

  /// Forward kinematics for `q` (size num_joints(), radians / metres); fills every field of
  /// `ws`. No allocation. Does not check q (the callers that take user input do).
  void ForwardKinematics(const Eigen::Ref<const Eigen::VectorXd>& q, ChainWorkspace* ws) const;

  /// Tip pose in the root frame, X_RT. Convenience (uses a temporary workspace: allocates).
  Eigen::Isometry3d TipPose(const Eigen::Ref<const Eigen::VectorXd>& q) const;

  /// Geometric Jacobian of the tip at the state last computed into `ws`, in the root frame:
  /// rows 0-2 the tip origin's linear velocity (m/s per rad/s or m/s), rows 3-5 the angular
  /// velocity (rad/s per unit joint rate). `J` must already be 6 x num_joints(); no allocation.
  void Jacobian(const ChainWorkspace& ws, Matrix6Xd* J) const;

 private:
  struct ChainJoint {
    JointType type;
    Eigen::Matrix3d R_prev;  ///< fixed rotation from the previous moving frame to J_i
    Eigen::Vector3d p_prev;  ///< fixed translation of J_i in the previous moving frame, m
    Eigen::Vector3d axis_J;  ///< unit axis in J_i
  };
  std::string root_link_;
  std::string tip_link_;
  std::vector<ChainJoint> joints_;
  std::vector<std::string> joint_names_;
  std::vector<int> model_q_indices_;
  Eigen::Isometry3d X_last_tip_ = Eigen::Isometry3d::Identity();  ///< last moving frame -> tip
  Eigen::VectorXd lower_, upper_, velocity_, home_;
  Eigen::Vector3d p_RJ1_ = Eigen::Vector3d::Zero();
  double reach_bound_m_ = 0.0;
};

}  // namespace shelly::ik
