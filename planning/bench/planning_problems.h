// Planning problems in a small line-based text format (planning/bench/problems.txt is the
// committed set; `shelly plan --problems FILE --problem NAME` and `shelly bench planning
// --problems FILE` read others). Metres and radians, frame base_link (x forward, y left, z up).
//
//   # comment (also after a line's fields); blank lines are ignored
//   scene NAME                            begins a scene (names: letters, digits, _ - .)
//   table HEIGHT X Y [SX SY]              a table centred at (X, Y): top (SX x SY, default
//                                         0.6 x 0.8, 3 cm thick) at HEIGHT and four legs
//   box NAME SX SY SZ X Y Z               an axis-aligned box (full sizes, centre)
//   cylinder NAME RADIUS LENGTH X Y Z     a vertical cylinder (centre)
//   octree RESOLUTION                     the scene's voxel_box lines form one OctoMap
//   voxel_box SX SY SZ X Y Z              a box voxelised (cell centres inside) into the OctoMap;
//                                         a scene's voxel_box lines may make at most
//                                         kMaxVoxelCells cells (counted before any is built)
//   problem NAME SCENE                    begins a problem in a scene defined above
//   start home                            the URDF's home configuration
//   start q Q1 ... Qn                     a configuration (the chain's joint order)
//   start pose X Y Z ROLL PITCH YAW       an earlier grasp: the first free IK solution of the
//                                         tip pose from home (deterministic: seed 1, no clock)
//   goal q Q1 ... Qn
//   goal pose X Y Z ROLL PITCH YAW        a tip pose (POSE6D; URDF roll-pitch-yaw)
//   goal yaw AX AY X Y Z ROLL PITCH YAW [YAW_MIN YAW_MAX]
//                                         the pose at yaw 0, turned by any yaw (in [YAW_MIN,
//                                         YAW_MAX], default [-pi, pi]) about the vertical axis
//                                         through (AX, AY): a side grasp
//
// A problem needs one start and one goal. Every error names file:line and the field.
#pragma once

#include <Eigen/Geometry>
#include <stdexcept>
#include <string>
#include <vector>

#include "shelly/collision/collision_checker.h"
#include "shelly/collision/world.h"
#include "shelly/planning/planner.h"

namespace shelly::planning::bench {

/// A malformed problem file: "FILE:LINE: message" (exit 3 in the CLI).
class ProblemError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct BoxSpec {
  std::string name;
  Eigen::Vector3d size = Eigen::Vector3d::Zero();
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
};
struct CylinderSpec {
  std::string name;
  double radius = 0.0, length = 0.0;
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
};

struct SceneSpec {
  std::string name;
  int line = 0;
  std::vector<BoxSpec> boxes;  ///< tables are expanded into boxes
  std::vector<CylinderSpec> cylinders;
  double octree_resolution = 0.0;       ///< 0: no OctoMap
  std::vector<BoxSpec> voxel_boxes;
  double voxel_cells = 0.0;             ///< sum of VoxelBoxCells over voxel_boxes
};

/// The most cells a scene's voxel_box lines may make: a line that takes the scene's total above
/// it is refused naming file:line (2 m boxes at 1 mm would be 8e9 cells and take minutes).
constexpr double kMaxVoxelCells = 1e6;
/// The cells BuildWorld's voxelisation makes of `box` (cell centres strictly inside it).
double VoxelBoxCells(const BoxSpec& box, double resolution);

struct StateSpec {
  enum class Kind { kNone, kHome, kConfiguration, kPose } kind = Kind::kNone;
  Eigen::VectorXd q;
  Eigen::Isometry3d X_RT = Eigen::Isometry3d::Identity();
  int line = 0;
};

struct ProblemSpec {
  std::string name, scene;
  int line = 0;
  StateSpec start;
  Goal goal;
  int goal_line = 0;
};

struct ProblemSet {
  std::string source;
  std::vector<SceneSpec> scenes;
  std::vector<ProblemSpec> problems;
  const SceneSpec& scene(const std::string& name) const;  ///< @throws ProblemError
};

/// @throws ProblemError naming source:line and the field. `num_joints` is the chain's size.
ProblemSet ParseProblemSet(const std::string& text, const std::string& source, int num_joints);
/// @throws ProblemError if the file cannot be read, is not a regular file, or is malformed.
ProblemSet ReadProblemSet(const std::string& path, int num_joints);

/// Adds the scene's objects to `world` (boxes "NAME", cylinders, one OctoMap "octree").
void BuildWorld(const SceneSpec& scene, collision::World* world);

/// The start configuration of a problem (see "start pose" above).
/// A start in collision is returned as is (the planner reports it).
/// @throws ProblemError naming the line if it is outside the limits or its pose has no free IK
///         solution in 100 seeded tries.
Eigen::VectorXd ResolveStart(const ProblemSet& set, const ProblemSpec& problem,
                             const collision::CollisionChecker& checker);

}  // namespace shelly::planning::bench
