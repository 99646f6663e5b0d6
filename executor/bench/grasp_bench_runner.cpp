#include "grasp_bench_runner.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>

#include "grasp_bench_refusal.h"
#include "shelly/executor/simulated_shelly.h"

namespace shelly::executor::bench {
namespace {

double OrNaN(double v) { return v >= 0 ? v : std::numeric_limits<double>::quiet_NaN(); }

}  // namespace

TaskSpec ToTaskSpec(const GraspTaskSpec& s, const GraspBenchOptions& o) {
  TaskSpec t;
  t.file = "bench grasp task " + std::to_string(s.index);
  t.model_urdf = o.urdf_path;
  if (s.world_urdf_path.empty()) {
    t.world = WorldSource::kPerturb;
    t.sigma_t_m = s.sigma_t_m;
    t.sigma_r_rad = s.sigma_r_rad;
    t.sigma_at = s.sigma_at;
    t.world_seed = s.world_seed;
  } else {
    t.world = WorldSource::kUrdf;
    t.world_urdf = s.world_urdf_path;
  }
  t.backlash_rad = s.backlash_rad;
  t.seed = s.task_seed;
  TaskTable table;
  table.cx_m = s.region.table_center_xy.x();
  table.cy_m = s.region.table_center_xy.y();
  table.sx_m = s.region.table_size_xy.x();
  table.sy_m = s.region.table_size_xy.y();
  table.top_z_m = s.region.table_top_m;
  t.table = table;
  TaskObject mug;
  mug.kind = TaskObjectKind::kMug;
  mug.name = "cup";
  mug.p_W = s.mug_center_W - Eigen::Vector3d(0, 0, 0.5 * s.mug_height_m);
  mug.yaw_rad = s.handle_direction_rad;
  t.objects.push_back(mug);
  TaskCommand look, grasp, lift;
  look.type = TaskCommandType::kLook;
  look.line = 1;
  grasp.type = TaskCommandType::kGrasp;
  grasp.object = "cup";
  grasp.line = 2;
  lift.type = TaskCommandType::kLift;
  lift.distance_m = kBenchLiftM;
  lift.line = 3;
  t.commands = {look, grasp, lift};
  if (o.calibrate) {
    TaskCommand calibrate;
    calibrate.type = TaskCommandType::kCalibrate;
    calibrate.line = 0;
    t.commands.insert(t.commands.begin(), calibrate);
  }
  return t;
}

GraspTaskResult FromTaskResult(const TaskResult& r) {
  GraspTaskResult g;
  g.compute_s = r.compute_s;
  g.compute_wall_s = r.compute_wall_s;
  g.setup_compute_s = r.setup_compute_s;
  g.sim_s = r.sim_s;
  g.runner_colliding_states = r.world_collisions;
  g.world_draws = r.world_draws;
  g.world_seed_used = r.world_seed_used;
  const StepReport* grasp = nullptr;
  const StepReport* lift = nullptr;
  const StepReport* failed = nullptr;
  double calibrate_end_s = -1;  // a `calibrate` first: motion until its end is not the grasp's
  if (!r.steps.empty() && r.steps[0].type == TaskCommandType::kCalibrate) calibrate_end_s = r.steps[0].sim_s;
  for (const auto& s : r.steps) {
    if (s.type == TaskCommandType::kGrasp && grasp == nullptr) grasp = &s;
    if (s.type == TaskCommandType::kLift && lift == nullptr) lift = &s;
    if (s.status != StepStatus::kOk && failed == nullptr) failed = &s;
  }
  if (grasp != nullptr) {
    g.graspable = grasp->candidates_feasible > 0;
    g.corrections = grasp->corrections;
    g.corrections_pregrasp = grasp->corrections_pregrasp;
    g.servo_moves = grasp->servo_moves;
    g.servo_error_m = OrNaN(grasp->servo_error_m);
    g.servo_error_rad = OrNaN(grasp->servo_error_rad);
    g.grasp_error_m = OrNaN(grasp->grasp_error_m);
    g.fingers_closed_on_handle = grasp->fingers_on_handle;
  }
  if (lift != nullptr) g.mug_lift_m = lift->mug_lift_m;
  g.lifted = lift != nullptr && lift->status == StepStatus::kOk &&
             lift->mug_lift_m >= kLiftedFraction * kBenchLiftM;
  // Motion of the arm and fingers (the head's look is no motion of the arm).
  const std::vector<std::string> arm = DefaultMotorJoints();
  const auto& q = r.record.q_world;
  size_t k0 = 0;  // the first record after a leading `calibrate`
  while (calibrate_end_s >= 0 && k0 + 1 < q.size() && r.record.t_s[k0] < calibrate_end_s) ++k0;
  for (size_t j = 0; j < r.record.joint_names.size() && !g.moved; ++j) {
    if (std::find(arm.begin(), arm.end(), r.record.joint_names[j]) == arm.end()) continue;
    for (size_t k = k0 + 1; k < q.size() && !g.moved; ++k) {
      g.moved = std::abs(q[k][j] - q[k0][j]) > 1e-9;
    }
  }
  if (failed != nullptr) {
    g.failed_step = std::string(ToString(failed->type)) + ": " + ToString(failed->status);
  }
  if (failed == nullptr && r.success) {
    g.status = GraspTaskStatus::kGrasped;
  } else if (failed != nullptr && failed->status == StepStatus::kNotGraspable &&
             (failed == grasp || failed->type == TaskCommandType::kLook)) {
    // The grasp's candidates, or the look's search over the directions of a handle no view saw.
    g.status = GraspTaskStatus::kNotGraspable;
    g.message = failed->message;
  } else {
    g.status = GraspTaskStatus::kFailed;
    if (failed != nullptr) {
      g.message = std::string(ToString(failed->type)) + " (line " + std::to_string(failed->line) +
                  "): " + ToString(failed->status) +
                  (failed->message.empty() ? "" : ": " + failed->message);
    } else {
      g.message = "the runner reported failure with every step ok";
    }
  }
  return g;
}

GraspTaskRunner MakeTaskRunner(
    const GraspBenchOptions& options, RunOptions run_options,
    std::function<void(const GraspTaskSpec&, const TaskResult&)> on_result) {
  // The refusal check's model is loaded once for the whole run, only when it is asked for.
  std::shared_ptr<const RefusalChecker> refusals;
  if (options.check_refusals) {
    refusals = std::make_shared<const RefusalChecker>(options.urdf_path, options.acm_path);
  }
  return [options, run_options, refusals, on_result](const GraspTaskSpec& spec) {
    const TaskResult result = RunTask(ToTaskSpec(spec, options), run_options);
    if (on_result) on_result(spec, result);
    GraspTaskResult g = FromTaskResult(result);
    const auto start = std::chrono::steady_clock::now();
    GraspTaskSpec drawn = spec;  // the world robot the runner drew (its redraws)
    if (g.world_draws > 0) drawn.world_seed = g.world_seed_used;
    const CollisionAuditReport audit =
        AuditRecord(drawn, options.urdf_path, options.acm_path, result.record);
    g.audit_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    g.audited_states = audit.states;
    g.colliding_states = audit.colliding;
    g.first_collision_s = audit.first_time_s;
    for (const auto& b : audit.bodies) {
      g.collision_bodies += (g.collision_bodies.empty() ? "" : "; ") + b;
    }
    if (refusals != nullptr && (TaskRefused(g) || !TaskSucceeded(g))) {
      const RefusalCheck check = refusals->Check(spec);
      g.refusal_runner_feasible = check.runner_feasible;
      g.refusal_dense_feasible = check.dense_feasible;
    }
    return g;
  };
}

}  // namespace shelly::executor::bench
