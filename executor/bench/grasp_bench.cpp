#include "grasp_bench.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <stdexcept>

#include "shelly/executor/simulated_shelly.h"
#include "shelly/ik/random.h"
#include "tabletop_sim.h"

namespace shelly::executor::bench {
namespace {

constexpr double kPi = 3.14159265358979323846;

void RequireFinite(double v, double lo, const char* field) {
  if (!std::isfinite(v) || v < lo) {
    throw std::invalid_argument(std::string("grasp bench: field '") + field +
                                "' must be finite and >= " + std::to_string(lo));
  }
}

double Mean(double sum, int n) {
  return n > 0 ? sum / n : std::numeric_limits<double>::quiet_NaN();
}

}  // namespace

const char* ToString(GraspTaskStatus status) {
  switch (status) {
    case GraspTaskStatus::kGrasped:
      return "grasped";
    case GraspTaskStatus::kNotGraspable:
      return "not_graspable";
    case GraspTaskStatus::kFailed:
      return "failed";
  }
  return "?";
}

std::vector<GraspTaskSpec> MakeGraspTasks(const GraspBenchOptions& o) {
  if (o.tasks < 1) throw std::invalid_argument("grasp bench: field 'tasks' must be >= 1");
  RequireFinite(o.sigma_t_m, 0.0, "sigma_t_m");
  RequireFinite(o.sigma_r_rad, 0.0, "sigma_r_rad");
  RequireFinite(o.backlash_scale_min, 0.0, "backlash_scale_min");
  RequireFinite(o.backlash_scale_max, o.backlash_scale_min, "backlash_scale_max");
  RequireFinite(o.mug_radius_m, 1e-3, "mug_radius_m");
  RequireFinite(o.mug_height_m, 1e-3, "mug_height_m");
  if (o.only_task < -1 || o.only_task >= o.tasks) {
    throw std::invalid_argument("grasp bench: field 'only_task' must be in [-1, tasks)");
  }
  const GraspTaskRegion& g = o.region;
  for (double v : {g.x_min_m, g.x_max_m, g.y_min_m, g.y_max_m, g.table_top_m}) {
    RequireFinite(v, -1000.0, "region");
  }
  if (!(g.x_min_m <= g.x_max_m) || !(g.y_min_m <= g.y_max_m)) {
    throw std::invalid_argument("grasp bench: field 'region' is empty (min > max)");
  }
  const std::map<std::string, double> backlash = DefaultBacklash();
  std::vector<GraspTaskSpec> tasks;
  ik::SplitMix64 seeder(o.seed);  // task i's stream: the i-th draw, so it depends on (seed, i)
  for (int i = 0; i < o.tasks; ++i) {
    ik::SplitMix64 rng(seeder.Next());
    GraspTaskSpec t;
    t.index = i;
    t.task_seed = rng.Next();
    t.world_seed = rng.Next();
    t.sigma_t_m = o.sigma_t_m;
    t.sigma_r_rad = o.sigma_r_rad;
    t.sigma_at = o.sigma_at;
    t.world_urdf_path = o.world_urdf_path;
    t.region = g;
    t.mug_radius_m = o.mug_radius_m;
    t.mug_height_m = o.mug_height_m;
    t.mug_center_W =
        Eigen::Vector3d(rng.Uniform(g.x_min_m, g.x_max_m), rng.Uniform(g.y_min_m, g.y_max_m),
                        g.table_top_m + 0.5 * t.mug_height_m);
    t.handle_direction_rad = rng.Uniform(-kPi, kPi);
    // The outer bar's axis (perception's HandleMesh: bars kHandleBarM thick reaching
    // kHandleReachM out of the wall), at the middle of its height.
    using namespace perception::bench;
    const double out = t.mug_radius_m + kHandleReachM - 0.5 * kHandleBarM;
    const double z_mid = 0.5 * (kHandleBottomAboveBaseM - kHandleTopBelowRimM);
    t.handle_grasp_point_W =
        t.mug_center_W + Eigen::Vector3d(out * std::cos(t.handle_direction_rad),
                                         out * std::sin(t.handle_direction_rad), z_mid);
    t.backlash_scale = rng.Uniform(o.backlash_scale_min, o.backlash_scale_max);
    for (const auto& [joint, b] : backlash) t.backlash_rad[joint] = b * t.backlash_scale;
    if (o.only_task < 0 || o.only_task == i) tasks.push_back(std::move(t));
  }
  return tasks;
}

bool TaskRefused(const GraspTaskResult& r) {
  return r.status == GraspTaskStatus::kNotGraspable && !r.moved;
}

bool TaskWronglyRefused(const GraspTaskResult& r) {
  return TaskRefused(r) && r.refusal_runner_feasible > 0;
}

bool TaskSucceeded(const GraspTaskResult& r) {
  if (r.colliding_states > 0) return false;
  if (!r.graspable) return TaskRefused(r) && !TaskWronglyRefused(r);
  return r.status == GraspTaskStatus::kGrasped && r.fingers_closed_on_handle && r.lifted;
}

std::string TaskOutcome(const GraspTaskResult& r) {
  if (TaskSucceeded(r)) {
    return TaskRefused(r) ? "refused before any motion (not_graspable)" : "grasped and lifted";
  }
  std::string outcome;
  if (TaskWronglyRefused(r) && r.colliding_states == 0) {
    outcome = "refused before any motion, but the truth has a grasp (wrong refusal)";
  } else if (!r.failed_step.empty()) {
    outcome = r.failed_step;
    if (r.status == GraspTaskStatus::kNotGraspable && r.moved) outcome += " after motion";
  } else if (r.status == GraspTaskStatus::kGrasped) {
    if (!r.fingers_closed_on_handle) {
      outcome = "grasped, fingers not on the handle";
    } else if (!r.lifted) {
      outcome = "grasped, mug not lifted";
    }
  } else if (r.status == GraspTaskStatus::kNotGraspable) {
    outcome = r.moved ? "not_graspable after motion" : "not_graspable";
  } else if (r.colliding_states == 0) {
    outcome = "failed";  // the runner's verdict with every step ok (its own audit)
  }
  if (r.colliding_states > 0)
    outcome += outcome.empty() ? "colliding states" : " + colliding states";
  return outcome.empty() ? "failed" : outcome;
}

GraspBenchReport Aggregate(const std::vector<GraspTaskSpec>& specs,
                           const std::vector<GraspTaskResult>& results) {
  if (specs.size() != results.size()) {
    throw std::invalid_argument("grasp bench: " + std::to_string(results.size()) + " results for " +
                                std::to_string(specs.size()) + " tasks");
  }
  GraspBenchReport r;
  r.specs = specs;
  r.results = results;
  r.tasks = static_cast<int>(results.size());
  double servo_mm = 0, servo_rad = 0, grasp_mm = 0, corrections = 0, compute = 0, compute_wall = 0, setup = 0, sim = 0;
  double corrections_pregrasp = 0, servo_moves = 0;
  double servo_max = -1;
  for (size_t i = 0; i < results.size(); ++i) {
    const GraspTaskResult& t = results[i];
    if (t.graspable) ++r.graspable;
    if (TaskRefused(t)) ++r.refused;
    if (TaskRefused(t) && t.refusal_runner_feasible < 0) ++r.refusals_unchecked;
    if (t.refusal_runner_feasible >= 0 && TaskRefused(t)) {
      ++r.refusals_checked;
      if (t.refusal_runner_feasible > 0) ++r.refused_graspable_runner;
      if (t.refusal_dense_feasible > 0) ++r.refused_graspable_dense;
      if (TaskWronglyRefused(t)) r.wrong_refusals.push_back(specs[i].index);
      else if (t.refusal_dense_feasible > 0) r.dense_contradicted_refusals.push_back(specs[i].index);
    } else if (t.refusal_runner_feasible >= 0 && !TaskSucceeded(t)) {
      ++r.failures_checked;
      if (t.refusal_runner_feasible > 0) ++r.failed_graspable_runner;
      if (t.refusal_dense_feasible > 0) ++r.failed_graspable_dense;
    }
    if (TaskSucceeded(t)) ++r.succeeded;
    r.collisions += t.colliding_states;
    if (t.colliding_states > 0) ++r.tasks_with_collisions;
    if (std::isfinite(t.servo_error_m)) {
      ++r.servoed;
      servo_mm += 1e3 * t.servo_error_m;
      servo_max = std::max(servo_max, 1e3 * t.servo_error_m);
      servo_rad += t.servo_error_rad;  // NaN here makes the mean NaN: never silently dropped
      corrections += t.corrections;
      corrections_pregrasp += t.corrections_pregrasp;
      servo_moves += t.servo_moves;
    }
    if (std::isfinite(t.grasp_error_m)) {
      ++r.grasped;
      grasp_mm += 1e3 * t.grasp_error_m;
    }
    compute += t.compute_s;
    compute_wall += t.compute_wall_s;
    setup += t.setup_compute_s;
    sim += t.sim_s;
    r.world_draws += t.world_draws;
    if (t.world_draws > 1) ++r.redrawn_tasks;
  }
  std::map<std::string, std::vector<int>> by_outcome;
  for (size_t i = 0; i < results.size(); ++i) {
    by_outcome[TaskOutcome(results[i])].push_back(specs[i].index);
  }
  for (auto& [outcome, tasks] : by_outcome) r.outcomes.push_back({outcome, std::move(tasks)});
  std::stable_sort(r.outcomes.begin(), r.outcomes.end(),
                   [](const GraspOutcomeCount& a, const GraspOutcomeCount& b) {
                     return a.tasks.size() > b.tasks.size();
                   });
  r.success_rate = r.tasks > 0 ? static_cast<double>(r.succeeded) / r.tasks : r.success_rate;
  r.mean_servo_error_mm = Mean(servo_mm, r.servoed);
  r.max_servo_error_mm = r.servoed > 0 ? servo_max : r.max_servo_error_mm;
  r.mean_servo_error_rad = Mean(servo_rad, r.servoed);
  r.mean_corrections = Mean(corrections, r.servoed);
  r.mean_corrections_pregrasp = Mean(corrections_pregrasp, r.servoed);
  r.mean_servo_moves = Mean(servo_moves, r.servoed);
  r.mean_grasp_error_mm = Mean(grasp_mm, r.grasped);
  r.mean_compute_s = Mean(compute, r.tasks);
  r.mean_compute_wall_s = Mean(compute_wall, r.tasks);
  r.mean_setup_compute_s = Mean(setup, r.tasks);
  r.mean_sim_s = Mean(sim, r.tasks);
  return r;
}

GraspBenchReport RunGraspBenchmark(const GraspBenchOptions& options, const GraspTaskRunner& runner,
                                   const std::function<void(int, int, int)>& progress) {
  const auto start = std::chrono::steady_clock::now();
  const std::vector<GraspTaskSpec> specs = MakeGraspTasks(options);
  std::vector<GraspTaskResult> results;
  int successes = 0;
  for (const auto& spec : specs) {
    results.push_back(runner(spec));
    if (TaskSucceeded(results.back())) ++successes;
    if (progress) {
      progress(static_cast<int>(results.size()), static_cast<int>(specs.size()), successes);
    }
  }
  GraspBenchReport report = Aggregate(specs, results);
  report.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return report;
}

}  // namespace shelly::executor::bench
