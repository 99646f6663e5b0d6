// The bench's tasks through the task runner (grasp_task.h): a GraspTaskSpec becomes a task
// (`look`, `grasp cup`, `lift 0.10` on its table, mug, world robot and backlash), the
// runner's TaskResult becomes a GraspTaskResult (statuses and the truth it reports).
#pragma once

#include "grasp_bench.h"
#include "grasp_bench_audit.h"
#include "shelly/executor/grasp_task.h"
#include "shelly/executor/task_file.h"

namespace shelly::executor::bench {

/// How far each task lifts the mug, m; a task has lifted it when the true mug rose by at least
/// kLiftedFraction of this.
constexpr double kBenchLiftM = 0.10;
constexpr double kLiftedFraction = 0.9;

/// The task file the spec stands for (model: options.urdf_path, or the shipped robot if
/// empty): world perturb (sigma, world seed) or world urdf, the spec's backlash, seed =
/// task_seed, the table, the mug "cup" (its bottom's centre, the handle's direction), then
/// look, grasp cup, lift kBenchLiftM.
TaskSpec ToTaskSpec(const GraspTaskSpec& spec, const GraspBenchOptions& options);

/// The runner's result judged as the bench does: kGrasped when every step is ok; kNotGraspable
/// when the grasp step says so; kFailed otherwise (the message names the first failed step,
/// its line, status and message; failed_step is "STEP: STATUS" of that step). moved: a world arm or
/// finger joint (DefaultMotorJoints; not the head) left its first recorded value by more than 1e-9
/// rad at any time. Servo / grasp errors from the grasp step (NaN when it did not measure them),
/// lifted from the lift step's true rise; the runner's own audit as runner_colliding_states (the
/// bench's audit is AuditRecord's).
GraspTaskResult FromTaskResult(const TaskResult& result);

/// A runner over RunTask with `run_options` (no files written unless out_dir is set): each
/// task's result from FromTaskResult, its collisions from the bench's own audit of the record
/// (AuditRecord, grasp_bench_audit.h, with options.urdf_path and options.acm_path).
/// `on_result`, if given, sees each task's spec and the runner's whole result (its events).
GraspTaskRunner MakeTaskRunner(
    const GraspBenchOptions& options, RunOptions run_options = {},
    std::function<void(const GraspTaskSpec&, const TaskResult&)> on_result = {});

}  // namespace shelly::executor::bench
