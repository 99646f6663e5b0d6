// Robot model loaded from URDF: links, joints, limits, home configuration, link geometry
// references. Constant after loading (Pinocchio's Model); per-call scratch lives in the
// caller's workspace. SI units throughout: metres, radians, seconds.
#pragma once

#include <Eigen/Geometry>
#include <stdexcept>
#include <string>
#include <vector>

namespace shelly::ik {

/// Thrown for a model that cannot be built: unreadable or malformed URDF, unknown link or
/// joint names, a chain whose root is not an ancestor of its tip. The message names the
/// file and the offending element.
class ModelError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

enum class JointType { kFixed, kRevolute, kContinuous, kPrismatic };

/// One URDF joint. `X_PJ` is the joint's origin: the pose of the joint frame J in the parent
/// link frame P at q = 0; the child link frame coincides with J moved by the joint motion.
struct Joint {
  std::string name;
  JointType type = JointType::kFixed;
  int parent_link = -1;
  int child_link = -1;
  Eigen::Isometry3d X_PJ = Eigen::Isometry3d::Identity();
  Eigen::Vector3d axis_J = Eigen::Vector3d::UnitZ();  ///< unit axis in J (revolute/prismatic)
  double lower = 0.0;                                 ///< rad or m; -inf for continuous joints
  double upper = 0.0;                                 ///< rad or m; +inf for continuous joints
  double velocity = 0.0;                              ///< rad/s or m/s (URDF <limit velocity>)
  double effort = 0.0;                                ///< N.m or N (URDF <limit effort>)
  double home = 0.0;  ///< rad or m, from <shelly:home> (0 if absent and inside limits)
  int q_index = -1;   ///< index in the model's configuration vector; -1 for fixed joints
};

/// A mesh referenced by a link's <visual> or <collision> element.
struct MeshRef {
  std::string path;  ///< absolute or relative to the current directory (resolved from URDF dir)
  Eigen::Vector3d scale = Eigen::Vector3d::Ones();
  Eigen::Isometry3d X_LG = Eigen::Isometry3d::Identity();  ///< geometry pose in link frame
};

struct Link {
  std::string name;
  int parent_joint = -1;  ///< -1 for the root link
  std::vector<int> child_joints;
  std::vector<MeshRef> visual_meshes;
  std::vector<MeshRef> collision_meshes;
};

class RobotModel {
 public:
  /// Loads a URDF file. Mesh paths are resolved relative to the file's directory.
  /// @throws ModelError naming the file if it cannot be read or parsed, if a joint type is
  ///         unsupported (floating, planar), or if a limit is not finite and ordered;
  ///         "URDF file 'PATH' is not a regular file" for a directory, a device or a FIFO.
  static RobotModel FromUrdfFile(const std::string& path);

  /// Same, from text; `source_name` is used in error messages and `base_dir` to resolve
  /// relative mesh paths.
  static RobotModel FromUrdfString(const std::string& xml, const std::string& source_name,
                                   const std::string& base_dir = ".");

  const std::string& name() const { return name_; }
  const std::string& source() const { return source_; }

  int num_links() const { return static_cast<int>(links_.size()); }
  int num_joints() const { return static_cast<int>(joints_.size()); }
  /// Number of movable joints: the size of the model's configuration vector.
  int num_positions() const { return static_cast<int>(movable_joints_.size()); }

  const Link& link(int i) const { return links_.at(i); }
  const Joint& joint(int i) const { return joints_.at(i); }
  /// Movable joint whose configuration index is `q_index`.
  const Joint& movable_joint(int q_index) const { return joints_.at(movable_joints_.at(q_index)); }

  /// @throws ModelError "unknown link 'NAME' in MODEL (known: ...)" if absent.
  int link_index(const std::string& name) const;
  /// @throws ModelError if absent.
  int joint_index(const std::string& name) const;
  bool has_link(const std::string& name) const;

  int root_link() const { return root_link_; }
  /// Links in an order where every parent precedes its children.
  const std::vector<int>& topological_links() const { return topo_links_; }

  /// Home configuration (size num_positions()), radians/metres.
  Eigen::VectorXd home_configuration() const;
  Eigen::VectorXd lower_limits() const;
  Eigen::VectorXd upper_limits() const;

  /// Forward kinematics of every link: X_RL[i] = pose of link i in the root link frame.
  /// `q` has size num_positions(); `X_RL` is resized to num_links() (allocates only when its
  /// size changes). @throws std::invalid_argument if q has the wrong size.
  void ForwardKinematicsAllLinks(const Eigen::Ref<const Eigen::VectorXd>& q,
                                 std::vector<Eigen::Isometry3d>* X_RL) const;

 private:
  RobotModel() = default;
  std::string name_;
  std::string source_;
  std::vector<Link> links_;
  std::vector<Joint> joints_;
  std::vector<int> movable_joints_;
  std::vector<int> topo_links_;
  int root_link_ = -1;
};

/// Motion of a joint: the transform from J to the child link frame for position `q`.
Eigen::Isometry3d JointMotion(const Joint& joint, double q);

}  // namespace shelly::ik
