// The report of `shelly bench grasp`: the goals it is judged by, the text and the JSON.
// To report a new field of GraspBenchReport: print it in PrintReport, add it to ReportJson,
// and if it has a goal add one line to EvaluateGoals.
#pragma once

#include <nlohmann/json.hpp>
#include <ostream>
#include <vector>

#include "bench_goals.h"
#include "grasp_bench.h"

namespace shelly::executor::bench {

/// One goal (see bench_goals.h).
using GraspBenchGoal = shelly::bench::BenchGoal;

/// The goals, in this order: success_rate >= 0.995, collisions <= 0,
/// mean_servo_error_mm <= 1, mean_servo_error_rad <= 0.01, mean_grasp_error_mm <= 3,
/// mean_compute_s <= 1. A mean over no task is NaN and misses its goal.
std::vector<GraspBenchGoal> EvaluateGoals(const GraspBenchReport& report);

/// The options, the figures, the outcome table (count and TaskOutcome, most tasks first), one
/// line per task that did not succeed (its status, message and collisions), one line per goal
/// ("goal success_rate >= 0.995: met (1)") and a final line naming the missed goals.
void PrintReport(std::ostream& out, const GraspBenchOptions& options,
                 const GraspBenchReport& report);

/// {"tasks", "graspable", "refused", "wrong_refusals" (task indices: refused although the
/// runner's search on the truth finds a grasp; failures), "dense_contradicted_refusals" (task
/// indices: only the dense search finds one), "refusals_unchecked", "success_rate", "collisions", "mean_servo_error_mm",
/// "max_servo_error_mm", "mean_servo_error_rad", "mean_grasp_error_mm", "mean_corrections",
/// "mean_compute_s" (CPU s), "mean_sim_s" (the fields), then "mean_compute_wall_s",
/// "mean_setup_compute_s", "succeeded", "servoed", "grasped",
/// "tasks_with_collisions", "wall_s", "seed", "sigma_t_m", "sigma_r_rad", "world_urdf",
/// "region", "outcomes": [{outcome, count, tasks: [indices]}] (as the text's table),
/// "per_task": [{index, task_seed, world_seed, mug_center_m, mug_radius_m, mug_height_m,
/// handle_direction_rad, handle_grasp_point_m, backlash_scale, status, message, failed_step,
/// outcome, graspable, refused, wrong_refusal, success, moved, fingers_closed_on_handle, lifted, servo_error_mm,
/// servo_error_rad, grasp_error_mm, corrections, compute_s, compute_wall_s, setup_compute_s, sim_s, audited_states,
/// colliding_states, first_collision_s, collision_bodies, runner_colliding_states, audit_s}],
/// "goals", "goals_met"}. Non-finite numbers are null.
nlohmann::json ReportJson(const GraspBenchOptions& options, const GraspBenchReport& report);

}  // namespace shelly::executor::bench
