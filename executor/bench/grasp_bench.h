// `shelly bench grasp`: N randomized grasp-a-mug tasks, each run through a task runner (the
// controller on the simulated Shelly), judged on the world's truth, and aggregated.
//
// The tasks (MakeGraspTasks), all from one seed: task i depends only on (seed, i), so a run of
// N tasks is the first N tasks of a longer run.
// - The mug: the task file's (radius 40 mm, height 100 mm, perception's handle: bars 12 mm,
//   reaching 30 mm out of the wall), standing on the default task's table (top 0.70 m above
//   the floor, 0.60 x 0.80 m centred at (0.50, -0.15): x 0.20-0.80 m, y -0.55-0.25 m in
//   base_link). Its centre uniform over x 0.25-0.65 m, y -0.45-0.05 m (GraspTaskRegion): the
//   issue's reachability grid, every mug wholly on the table. The handle's direction uniform
//   over [-pi, pi).
// - The world robot: PerturbUrdf of the model with sigma_t_m / sigma_r_rad (default: the
//   default task's miscalibration, 3 mm / 0.01 rad; per transform, or with sigma_at
//   kEndFrames the end frames' RMS error) and the task's own world seed (or, with
//   world_urdf_path, that robot for every task); the runner redraws it from that seed while
//   its home touches its own body or the table, or its head (over a grid of the head's range,
//   arm at home) its arm (DrawWorldRobot), and the report counts draws.
// - Backlash: each motor's dead-band DefaultBacklash() times a factor uniform in
//   [backlash_scale_min, backlash_scale_max] (default 0.5-1.5: about 0.75-2.2 cm of elbow
//   play around the thesis's 1.5 cm).
// Success of a task: a graspable task (the controller found a collision-free grasp) ends with
// the fingers closed on the handle, the mug lifted and no executed state touching anything
// but the handle (the dense audit, collision_audit.h); a task the controller finds not
// graspable succeeds only when it is refused before any motion AND the truth agrees: the
// runner's own candidate search on the true mug and table (grasp_bench_refusal.h) finds no
// grasp either. A refusal that search contradicts is a wrong refusal, a failure. A refusal not
// searched on the truth (the check turned off) counts on the controller's word, and the report
// says how many did.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <functional>
#include <limits>
#include <map>
#include <string>
#include <vector>

#include "shelly/executor/simulated_shelly.h"

namespace shelly::executor::bench {

/// Where the mug's centre is drawn (base_link, m) and the table it stands on.
struct GraspTaskRegion {
  double x_min_m = 0.25, x_max_m = 0.65;
  double y_min_m = -0.45, y_max_m = 0.05;
  double table_top_m = 0.70;  ///< the table top's height
  Eigen::Vector2d table_center_xy{0.50, -0.15};
  Eigen::Vector2d table_size_xy{0.60, 0.80};
};

struct GraspBenchOptions {
  int tasks = 20;          ///< >= 1
  std::uint64_t seed = 1;  ///< every task's draws
  /// The world robot's perturbation (PerturbUrdf): per axis of each perturbed joint origin,
  /// metres, and per rpy angle, radians (>= 0). Defaults: the default task's miscalibration.
  double sigma_t_m = 0.003, sigma_r_rad = 0.01;
  /// What the two sigmas are the sigma of (simulated_shelly.h): each transform's (default, the
  /// literal reading) or the end frames' RMS error at home (grasp frame, camera).
  SigmaReading sigma_at = SigmaReading::kPerTransform;
  /// Non-empty: the world robot of every task is this URDF (no perturbation drawn).
  std::string world_urdf_path;
  std::string urdf_path;  ///< the controller's model
  std::string acm_path;   ///< its allowed collision matrix (the world robot's too)
  GraspTaskRegion region;
  double backlash_scale_min = 0.5, backlash_scale_max = 1.5;  ///< 0 <= min <= max
  /// Search every refused or failed task's handle again on the truth (grasp_bench_refusal.h).
  bool check_refusals = true;
  /// Every task starts with `calibrate` (self_calibration.h) before its look. Its arm moves are
  /// not the grasp's: a refusal counts as "before any motion" when nothing moved after it.
  bool calibrate = false;
  double mug_radius_m = 0.04, mug_height_m = 0.10;            ///< the task file's mug (> 0)
  /// >= 0: run only the task of this index (it is the same task as in a run of every task:
  /// task i depends only on (seed, i)); must be < tasks. -1: every task.
  int only_task = -1;
};

/// One randomized task: everything the runner needs to build the world, in SI units.
struct GraspTaskSpec {
  int index = 0;
  std::uint64_t task_seed = 0;   ///< the task's other randomness (camera noise, planners)
  std::uint64_t world_seed = 0;  ///< PerturbUrdf's seed
  double sigma_t_m = 0, sigma_r_rad = 0;
  SigmaReading sigma_at = SigmaReading::kPerTransform;
  std::string world_urdf_path;  ///< non-empty: the world robot's file instead of a perturbation
  double mug_radius_m = 0, mug_height_m = 0;
  Eigen::Vector3d mug_center_W = Eigen::Vector3d::Zero();  ///< the body's centre (base_link)
  double handle_direction_rad = 0;  ///< about +z from +x of base_link, in [-pi, pi)
  /// The outer bar's axis at mid-height (where grasp_frame's origin belongs), base_link.
  Eigen::Vector3d handle_grasp_point_W = Eigen::Vector3d::Zero();
  GraspTaskRegion region;                      ///< the table
  std::map<std::string, double> backlash_rad;  ///< per motor joint, the dead-band width
  double backlash_scale = 1;                   ///< the factor drawn (one per task)
};

/// The N tasks of `options` (see the top of the file), or with only_task >= 0 that one.
/// @throws std::invalid_argument naming the field for tasks < 1, only_task out of [-1, tasks), a negative or non-finite
///         sigma or backlash scale, min > max, or an empty region.
std::vector<GraspTaskSpec> MakeGraspTasks(const GraspBenchOptions& options);

/// How a task ended (the runner's verdict; success is judged by TaskSucceeded).
enum class GraspTaskStatus {
  kGrasped = 0,       ///< fingers closed on the handle and the mug lifted
  kNotGraspable = 1,  ///< no collision-free grasp reaches the handle
  kFailed = 2,        ///< anything else (message says what: planning, servo, lost tag, ...)
};
const char* ToString(GraspTaskStatus status);

/// What one task gave: the runner's report and the world's truth. NaN: not measured (the task
/// did not get that far).
struct GraspTaskResult {
  GraspTaskStatus status = GraspTaskStatus::kFailed;
  std::string message;     ///< the runner's words (empty when grasped)
  /// The first step that did not end ok and its status, "STEP: STATUS" ("look:
  /// perception_failed", "grasp: servo_failed"); empty when every step ended ok.
  std::string failed_step;
  bool graspable = false;  ///< the controller found a collision-free grasp
  bool moved = false;      ///< a motor was commanded
  bool fingers_closed_on_handle = false, lifted = false;            ///< truth
  double mug_lift_m = std::numeric_limits<double>::quiet_NaN();  ///< how far the true mug rose at the lift (StepReport)
  double servo_error_m = std::numeric_limits<double>::quiet_NaN();  ///< true grasp frame vs aim
  double servo_error_rad = std::numeric_limits<double>::quiet_NaN();
  double grasp_error_m = std::numeric_limits<double>::quiet_NaN();  ///< vs the true handle
  int corrections = 0;  ///< the servo at the grasp's corrections (StepReport::corrections)
  int corrections_pregrasp = 0;  ///< the servo at the pre-grasp's (StepReport)
  int servo_moves = 0;           ///< every servo arm move (StepReport::servo_moves)
  double compute_s = 0;  ///< the controller's computing (planning, IK, perception), CPU s (TaskResult)
  double compute_wall_s = 0;  ///< the same in wall clock (TaskResult::compute_wall_s)
  double setup_compute_s = 0;  ///< the controller's setup, CPU s (TaskResult::setup_compute_s)
  double sim_s = 0;      ///< the simulator's own time (rendering, simulated motion steps)
  long long audited_states = 0, colliding_states = 0;  ///< the dense audit
  double first_collision_s = -1;
  std::string collision_bodies;            ///< "a / b; c / d" of the colliding pairs
  long long runner_colliding_states = -1;  ///< the runner's own audit (-1: not given)
  double audit_s = 0;                      ///< wall-clock seconds of the bench's audit
  /// A refused or failed task's handle searched again on the truth (grasp_bench_refusal.h):
  /// feasible grasps by the runner's own search and by the dense one; -1: not checked (the
  /// task succeeded by grasping, or the check was turned off).
  int refusal_runner_feasible = -1, refusal_dense_feasible = -1;
  /// The world robot's draws (DrawWorldRobot: redrawn while its home touches its own body or
  /// the table; 1: the spec's world seed stood) and the seed of the world run and audited.
  /// 0 and 0 with a world URDF.
  int world_draws = 0;
  std::uint64_t world_seed_used = 0;
};

/// Graspable: grasped, fingers closed on the handle, lifted, no colliding state. Not
/// graspable: refused (kNotGraspable) before any motion, and not a wrong refusal.
bool TaskSucceeded(const GraspTaskResult& result);
/// Refused before any motion.
bool TaskRefused(const GraspTaskResult& result);
/// Refused before any motion although the runner's own search on the true mug finds a grasp
/// (refusal_runner_feasible > 0): the judge counts it a failure.
bool TaskWronglyRefused(const GraspTaskResult& result);

/// How a task ended, in the words of the summary's table (tasks with the same words are
/// counted together): "grasped and lifted" and "refused before any motion (not_graspable)"
/// for the two successes; "refused before any motion, but the truth has a grasp (wrong
/// refusal)" for a wrong refusal; otherwise the first failed step ("look: perception_failed",
/// "grasp: not_graspable after motion" when the arm had moved), or for a grasp whose every step
/// ended ok what the truth says ("grasped, fingers not on the handle", "grasped, mug not
/// lifted"), with " + colliding states" when the dense audit found any ("colliding states"
/// alone when nothing else failed).
std::string TaskOutcome(const GraspTaskResult& result);

/// One row of the outcome table: the outcome and the tasks (indices) that ended so.
struct GraspOutcomeCount {
  std::string outcome;
  std::vector<int> tasks;
};

struct GraspBenchReport {
  int tasks = 0, graspable = 0, refused = 0, succeeded = 0;
  /// Refusals checked on the truth (grasp_bench_refusal.h), and of those, how many the
  /// runner's own search on the true mug overturns, and how many the dense search does.
  int refusals_checked = 0, refused_graspable_runner = 0, refused_graspable_dense = 0;
  /// The tasks (indices) of the wrong refusals (TaskWronglyRefused: the runner's search on the
  /// truth finds a grasp; failures, not in `succeeded`), and of the refusals only the dense
  /// search contradicts (successes: the runner's search on the truth agrees; see the README for
  /// why that search is the judge).
  std::vector<int> wrong_refusals, dense_contradicted_refusals;
  int refusals_unchecked = 0;  ///< refusals not searched on the truth: success on the controller's word
  /// The same for the failed tasks: a failure whose handle no search reaches on the truth
  /// should have been a refusal; one the runner's search reaches was graspable and missed.
  int failures_checked = 0, failed_graspable_runner = 0, failed_graspable_dense = 0;
  double success_rate = std::numeric_limits<double>::quiet_NaN();  ///< succeeded / tasks
  long long collisions = 0;  ///< colliding executed states, over all tasks
  int tasks_with_collisions = 0;
  int servoed = 0;  ///< tasks with a servo error measured (the means below are over them)
  double mean_servo_error_mm = std::numeric_limits<double>::quiet_NaN();
  double max_servo_error_mm = std::numeric_limits<double>::quiet_NaN();
  double mean_servo_error_rad = std::numeric_limits<double>::quiet_NaN();
  int grasped = 0;  ///< tasks with a grasp error measured (mean_grasp_error_mm is over them)
  double mean_grasp_error_mm = std::numeric_limits<double>::quiet_NaN();
  double mean_corrections = std::numeric_limits<double>::quiet_NaN();  ///< over servoed tasks
  double mean_corrections_pregrasp = std::numeric_limits<double>::quiet_NaN();  ///< the same
  double mean_servo_moves = std::numeric_limits<double>::quiet_NaN();           ///< the same
  double mean_compute_s = std::numeric_limits<double>::quiet_NaN();    ///< CPU, over all tasks
  double mean_compute_wall_s = std::numeric_limits<double>::quiet_NaN();  ///< wall, the same
  double mean_setup_compute_s = std::numeric_limits<double>::quiet_NaN();  ///< CPU, not in compute
  double mean_sim_s = std::numeric_limits<double>::quiet_NaN();        ///< over all tasks
  double wall_s = 0;                                                   ///< the whole run
  /// World robots drawn over all tasks (DrawWorldRobot), and the tasks whose first draw was
  /// refused (its home touched its own body or the table) and so were redrawn.
  long long world_draws = 0;
  int redrawn_tasks = 0;
  /// Every task's TaskOutcome counted: most tasks first, equal counts in the words' order.
  std::vector<GraspOutcomeCount> outcomes;
  std::vector<GraspTaskSpec> specs;
  std::vector<GraspTaskResult> results;
};

/// The figures of `results` (one per spec, same order). Means over no task are NaN.
/// @throws std::invalid_argument if the sizes differ.
GraspBenchReport Aggregate(const std::vector<GraspTaskSpec>& specs,
                           const std::vector<GraspTaskResult>& results);

/// Runs one task (the controller on its simulated world) and returns its result. It must not
/// throw for an expected failure (that is a status); an exception is a bug and ends the run.
using GraspTaskRunner = std::function<GraspTaskResult(const GraspTaskSpec&)>;

/// MakeGraspTasks, each through `runner`, then Aggregate. `progress(done, total, successes)`
/// after each task.
GraspBenchReport RunGraspBenchmark(const GraspBenchOptions& options, const GraspTaskRunner& runner,
                                   const std::function<void(int, int, int)>& progress = {});

}  // namespace shelly::executor::bench
