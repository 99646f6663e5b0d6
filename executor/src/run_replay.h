// `shelly run --html`: the run's record (executor::RunRecord: encoder and true configurations,
// events, the map) and its task (scene objects, the world robot) as the viewer's RunReplay.
#pragma once

#include <string>

#include "shelly/executor/grasp_task.h"
#include "shelly/executor/task_file.h"
#include "shelly/ik/robot_model.h"
#include "shelly/viewer/viewer.h"

namespace shelly::cli {

/// The task's world robot: the model itself (no `world` line), the task's world URDF, or the
/// model's URDF perturbed as the task says (PerturbUrdf: sigma_t, sigma_r, seed, the default
/// joints; meshes from the model's folder). @throws ModelError / BackendError naming the file.
ik::RobotModel WorldRobotOf(const executor::TaskSpec& spec, const std::string& model_urdf);

/// The replay of a run: the model (ghost) at the encoder configurations and the world robot
/// (solid) at the true ones, over the record's clock; the task's table, mugs (body and
/// handle), boxes and shelves; the record's map when it names one; the head camera (the
/// task's true intrinsics) on the world robot; every record event as a mark, the n-th
/// `servo_correction` named "servo n". The grasped mug (the task's first `grasp`) rides with
/// the world robot's grasp_frame from the first `lift` event to the `place` event after it
/// (or the end), at the pose it had relative to grasp_frame when the lift began.
/// @throws viewer::ViewerError naming the record's joint or sample when it does not fit the
///         models.
viewer::RunReplay RunReplayOf(const executor::TaskSpec& spec, const executor::RunRecord& record,
                              const ik::RobotModel& model, const ik::RobotModel& world);

/// `shelly run --html FILE` (run_replay_cli.cpp): the task's model (`model_urdf`) and world
/// robot, the record's replay written to `path`. @throws InputError "--html: ..." for a record
/// that does not fit the models or a page that cannot be written.
viewer::HtmlReport WriteRunHtml(const std::string& path, const executor::TaskSpec& spec,
                                const executor::RunRecord& record, const std::string& model_urdf);

}  // namespace shelly::cli
