// A cross-check of the bench's refusals. A refused task counts as a success only if no
// collision-free grasp can reach its handle, but the controller decides that from what it
// perceived (the look's mug, the map) with its own 78 candidates and the tag rule. Here a
// refused task's handle is searched again on the TRUTH, with the controller's MODEL robot (the
// controller's search space; the world robot is off by its miscalibration):
// - "runner's search": GraspCandidateFinder with the runner's options (78 candidates, the tag
//   rule) on the true mug (its body and handle boxes placed by the task, AddMugToWorld) and the
//   true table (collision::bench::TableBoxes), at the model's home;
// - "dense search": the same with approach offsets every 5 deg (not 15), tilts 0-45 deg every
//   7.5 deg (not 0/15/30): 518 candidates (not 78), 8 IK seeds (not 4) and no tag rule: any
//   collision-free grasp with a collision-free pre-grasp and tool-axis approach.
// A refusal the runner's search overturns was perception's doing (the controller's own rules
// grasp the true mug): the bench's success rule counts it a failure (TaskWronglyRefused). One
// only the dense search overturns is the candidate set's (or the tag rule's: a servo that never
// sees the tag cannot close its loop, a limit of the controller, not a property of the mug):
// reported beside the success rate, not in it (the README says why).
#pragma once

#include <memory>
#include <string>

#include "grasp_bench.h"
#include "shelly/collision/allowed_collision_matrix.h"
#include "shelly/collision/robot_geometry.h"
#include "shelly/ik/robot_model.h"

namespace shelly::executor::bench {

struct RefusalCheck {
  int runner_tried = 0, runner_feasible = 0;  ///< the runner's search on the truth
  int dense_tried = 0, dense_feasible = 0;    ///< the dense search on the truth
  std::string runner_reason, dense_reason;    ///< the finder's reason when none survived
};

/// The controller's model (URDF, meshes, ACM) loaded once, for many refused tasks (a bench run
/// checks every refusal: loading the meshes per task was most of the check's cost). Check()
/// builds its world and checker per call; the bench calls it from one thread (no claim is
/// made, or tested, for concurrent calls).
class RefusalChecker {
 public:
  /// `urdf_path` / `acm_path`: the controller's model.
  /// @throws ik::ModelError, collision::CollisionError for files that cannot be read.
  RefusalChecker(const std::string& urdf_path, const std::string& acm_path);
  /// Both searches for `spec` (see the top).
  RefusalCheck Check(const GraspTaskSpec& spec) const;

 private:
  ik::RobotModel model_;
  std::shared_ptr<const collision::RobotGeometry> geometry_;
  collision::AllowedCollisionMatrix acm_;
};

/// One check with a model loaded for it: RefusalChecker(urdf_path, acm_path).Check(spec).
RefusalCheck CheckRefusal(const GraspTaskSpec& spec, const std::string& urdf_path,
                          const std::string& acm_path);

}  // namespace shelly::executor::bench
