// The bench's own dense audit of a task's executed motion (collision_audit.h), independent of
// the runner's: the task's WORLD robot (rebuilt from the spec exactly as the runner builds it:
// PerturbUrdf of the model with the task's sigma and world seed, or the world URDF; the bench
// passes the seed the runner's DrawWorldRobot accepted, TaskResult::world_seed_used) through
// every recorded true state (RunRecord: arm, finger and head motor outputs; the other joints
// at the world's home), against the true scene rebuilt from the spec (the table as
// collision::bench::TableBoxes: a 3 cm top on four 4 cm legs; the mug's body and handle as
// perception's meshes), 1 mm steps, the exhaustive check.
// Allowed: the handle against the fingers from the runner's "handle_allowed" event (the start
// of the approach: a candidate given up after its move to the pre-grasp is followed by another
// transit, which may not touch the handle), and, once the mug is held (the record's "grasp"
// event: it is attached to grasp_frame where it then is, touching the fingers and
// rightWrist2_link), the mug's body resting on the table top.
#pragma once

#include <string>

#include "grasp_bench.h"
#include "shelly/executor/collision_audit.h"
#include "shelly/executor/grasp_task.h"

namespace shelly::executor::bench {

/// Names of the rebuilt scene's objects.
constexpr const char* kAuditMugBody = "cup_body";
constexpr const char* kAuditMugHandle = "cup_handle";
constexpr const char* kAuditTableTop = "table_top";

/// The world robot's URDF text for the spec (the model's at `model_urdf_path` perturbed, or
/// the spec's world URDF) and the folder its meshes are relative to.
/// @throws ik::ModelError / BackendError for a file that cannot be read or perturbed.
std::pair<std::string, std::string> WorldUrdfOf(const GraspTaskSpec& spec,
                                                const std::string& model_urdf_path);

/// The spec's table: "table_top", "table_leg0".."table_leg3" (collision::bench::TableBoxes).
void AddTableOf(const GraspTaskSpec& spec, collision::World* world);

/// The true scene of the spec: "table_top", "table_leg0".."table_leg3", "cup_body",
/// "cup_handle".
collision::World SceneOf(const GraspTaskSpec& spec);

/// Audits `record` (see the top of the file). `acm_path`: the world robot's allowed collision
/// matrix (the model's). @throws std::invalid_argument for a record whose joint is not a
/// movable joint of the world robot, or whose rows have the wrong size.
CollisionAuditReport AuditRecord(const GraspTaskSpec& spec, const std::string& model_urdf_path,
                                 const std::string& acm_path, const RunRecord& record);

}  // namespace shelly::executor::bench
