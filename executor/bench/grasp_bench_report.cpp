#include "grasp_bench_report.h"

#include <cmath>

namespace shelly::executor::bench {
namespace {

using shelly::bench::Goal;
using shelly::bench::Num;
using shelly::bench::Printf;

nlohmann::json Vec(const Eigen::Vector3d& v) { return {Num(v.x()), Num(v.y()), Num(v.z())}; }

// ": tasks 3, 18" (empty for none).
std::string TaskList(const std::vector<int>& tasks) {
  std::string s;
  for (size_t i = 0; i < tasks.size(); ++i) {
    s += (i == 0 ? (tasks.size() == 1 ? ": task " : ": tasks ") : ", ") + std::to_string(tasks[i]);
  }
  return s;
}

}  // namespace

std::vector<GraspBenchGoal> EvaluateGoals(const GraspBenchReport& r) {
  return {Goal("success_rate", r.success_rate, ">=", 0.995),
          Goal("collisions", static_cast<double>(r.collisions), "<=", 0.0),
          Goal("mean_servo_error_mm", r.mean_servo_error_mm, "<=", 1.0),
          Goal("mean_servo_error_rad", r.mean_servo_error_rad, "<=", 0.01),
          Goal("mean_grasp_error_mm", r.mean_grasp_error_mm, "<=", 3.0),
          Goal("mean_compute_s", r.mean_compute_s, "<=", 1.0)};
}

void PrintReport(std::ostream& out, const GraspBenchOptions& o, const GraspBenchReport& r) {
  if (o.world_urdf_path.empty()) {
    Printf(out,
           "grasp benchmark: %d randomized tasks (seed %llu), world robot perturbed with "
           "sigma %.4g m / %.4g rad per task\n",
           r.tasks, static_cast<unsigned long long>(o.seed), o.sigma_t_m, o.sigma_r_rad);
    if (o.sigma_at == SigmaReading::kEndFrames)
      Printf(out,
             "  sigma at the end frames: the RMS error at home of the grasp frame and of the "
             "camera (each chain's per-transform sigma scaled; shelly world --sigma-at "
             "end-frames --json gives the scales)\n");
  } else {
    Printf(out, "grasp benchmark: %d randomized tasks (seed %llu), world robot %s\n", r.tasks,
           static_cast<unsigned long long>(o.seed), o.world_urdf_path.c_str());
  }
  Printf(out,
         "  mug centre x %.2f-%.2f m, y %.2f-%.2f m on a %.2f m table, handle over 360 "
         "deg, backlash x %.2f-%.2f of the default\n",
         o.region.x_min_m, o.region.x_max_m, o.region.y_min_m, o.region.y_max_m,
         o.region.table_top_m, o.backlash_scale_min, o.backlash_scale_max);
  std::string wrong;  // the refusals the truth contradicts, when the truth was asked
  if (r.refusals_checked > 0) {
    wrong = " (" + std::to_string(r.wrong_refusals.size()) +
            (r.wrong_refusals.size() == 1 ? " wrong refusal" : " wrong refusals") +
            TaskList(r.wrong_refusals) + ")";
  }
  Printf(out,
         "  %d graspable, %d refused before any motion%s, %d succeeded: success rate %.2f %%\n",
         r.graspable, r.refused, wrong.c_str(), r.succeeded, 100.0 * r.success_rate);
  if (r.refusals_checked > 0) {
    Printf(out,
           "  refusals searched again on the truth: %d of %d have a grasp by the runner's own "
           "search (wrong refusals: failures), %d by the dense search without the tag rule (%d "
           "only by it%s: counted as successes)\n",
           r.refused_graspable_runner, r.refusals_checked, r.refused_graspable_dense,
           static_cast<int>(r.dense_contradicted_refusals.size()),
           TaskList(r.dense_contradicted_refusals).c_str());
  }
  if (r.refusals_unchecked > 0) {
    Printf(out,
           "  %d refusals not searched on the truth (--no-refusal-check): counted as successes "
           "on the controller's word\n",
           r.refusals_unchecked);
  }
  if (r.failures_checked > 0) {
    Printf(out,
           "  failures searched on the truth: %d of %d have a grasp by the runner's own search, "
           "%d by the dense search (the rest should have been refused)\n",
           r.failed_graspable_runner, r.failures_checked, r.failed_graspable_dense);
  }
  if (o.world_urdf_path.empty()) {
    Printf(out,
           "  world robots: %lld draws for %d tasks (%d tasks redrawn: the first draw's home "
           "touched its own body or the table)\n",
           r.world_draws, r.tasks, r.redrawn_tasks);
  }
  Printf(out,
         "  colliding executed states %lld (in %d tasks; dense audit, 1 mm, exhaustive "
         "FCL)\n",
         r.collisions, r.tasks_with_collisions);
  Printf(out,
         "  servo error (true grasp frame vs aim, %d tasks) mean %.3f mm / %.4f rad, max "
         "%.3f mm; corrections mean %.2f at the grasp (%.2f at the pre-grasp; servo moves %.2f)\n",
         r.servoed, r.mean_servo_error_mm, r.mean_servo_error_rad, r.max_servo_error_mm,
         r.mean_corrections, r.mean_corrections_pregrasp, r.mean_servo_moves);
  Printf(out, "  grasp error (true grasp frame vs true handle, %d tasks) mean %.3f mm\n", r.grasped,
         r.mean_grasp_error_mm);
  Printf(out,
         "  compute %.3f s CPU / task (planning, IK, perception; %.3f s wall; setup %.3f s CPU "
         "before it), simulator %.3f s / task, wall %.1f s\n",
         r.mean_compute_s, r.mean_compute_wall_s, r.mean_setup_compute_s, r.mean_sim_s, r.wall_s);
  out << "  outcomes (tasks):\n";
  for (const GraspOutcomeCount& c : r.outcomes) {
    Printf(out, "    %5zu  %s\n", c.tasks.size(), c.outcome.c_str());
  }
  for (size_t i = 0; i < r.results.size(); ++i) {
    const GraspTaskResult& t = r.results[i];
    if (TaskSucceeded(t)) continue;
    out << "  task " << r.specs[i].index << " failed: " << ToString(t.status)
        << (t.message.empty() ? "" : ": ") << t.message;
    if (t.colliding_states > 0) {
      out << " (" << t.colliding_states << " colliding states from t = " << t.first_collision_s
          << " s: " << t.collision_bodies << ")";
    }
    out << "\n";
  }
  shelly::bench::PrintGoals(out, EvaluateGoals(r));
}

nlohmann::json ReportJson(const GraspBenchOptions& o, const GraspBenchReport& r) {
  nlohmann::json j;
  j["tasks"] = r.tasks;
  j["graspable"] = r.graspable;
  j["refused"] = r.refused;
  j["refusals_checked"] = r.refusals_checked;
  j["refused_graspable_runner"] = r.refused_graspable_runner;
  j["refused_graspable_dense"] = r.refused_graspable_dense;
  j["wrong_refusals"] = r.wrong_refusals;
  j["dense_contradicted_refusals"] = r.dense_contradicted_refusals;
  j["refusals_unchecked"] = r.refusals_unchecked;
  j["failures_checked"] = r.failures_checked;
  j["failed_graspable_runner"] = r.failed_graspable_runner;
  j["failed_graspable_dense"] = r.failed_graspable_dense;
  j["success_rate"] = Num(r.success_rate);
  j["collisions"] = r.collisions;
  j["mean_servo_error_mm"] = Num(r.mean_servo_error_mm);
  j["max_servo_error_mm"] = Num(r.max_servo_error_mm);
  j["mean_servo_error_rad"] = Num(r.mean_servo_error_rad);
  j["mean_grasp_error_mm"] = Num(r.mean_grasp_error_mm);
  j["mean_corrections"] = Num(r.mean_corrections);
  j["mean_corrections_pregrasp"] = Num(r.mean_corrections_pregrasp);
  j["mean_servo_moves"] = Num(r.mean_servo_moves);
  j["mean_compute_s"] = Num(r.mean_compute_s);  // CPU (TaskResult::compute_s)
  j["mean_compute_wall_s"] = Num(r.mean_compute_wall_s);
  j["mean_setup_compute_s"] = Num(r.mean_setup_compute_s);
  j["mean_sim_s"] = Num(r.mean_sim_s);
  j["succeeded"] = r.succeeded;
  j["servoed"] = r.servoed;
  j["grasped"] = r.grasped;
  j["tasks_with_collisions"] = r.tasks_with_collisions;
  j["wall_s"] = Num(r.wall_s);
  j["world_draws"] = r.world_draws;
  j["redrawn_tasks"] = r.redrawn_tasks;
  j["seed"] = o.seed;
  j["sigma_t_m"] = o.world_urdf_path.empty() ? Num(o.sigma_t_m) : nlohmann::json();
  j["sigma_r_rad"] = o.world_urdf_path.empty() ? Num(o.sigma_r_rad) : nlohmann::json();
  j["sigma_at"] = o.world_urdf_path.empty() ? nlohmann::json(ToString(o.sigma_at)) : nlohmann::json();
  j["world_urdf"] =
      o.world_urdf_path.empty() ? nlohmann::json() : nlohmann::json(o.world_urdf_path);
  j["region"] = {{"x_m", {Num(o.region.x_min_m), Num(o.region.x_max_m)}},
                 {"y_m", {Num(o.region.y_min_m), Num(o.region.y_max_m)}},
                 {"table_top_m", Num(o.region.table_top_m)},
                 {"backlash_scale", {Num(o.backlash_scale_min), Num(o.backlash_scale_max)}}};
  nlohmann::json outcomes = nlohmann::json::array();
  for (const GraspOutcomeCount& c : r.outcomes) {
    outcomes.push_back({{"outcome", c.outcome}, {"count", c.tasks.size()}, {"tasks", c.tasks}});
  }
  j["outcomes"] = outcomes;
  nlohmann::json tasks = nlohmann::json::array();
  for (size_t i = 0; i < r.results.size(); ++i) {
    const GraspTaskSpec& s = r.specs[i];
    const GraspTaskResult& t = r.results[i];
    tasks.push_back({{"index", s.index},
                     {"task_seed", s.task_seed},
                     {"world_seed", s.world_seed},
                     {"mug_center_m", Vec(s.mug_center_W)},
                     {"mug_radius_m", Num(s.mug_radius_m)},
                     {"mug_height_m", Num(s.mug_height_m)},
                     {"handle_direction_rad", Num(s.handle_direction_rad)},
                     {"handle_grasp_point_m", Vec(s.handle_grasp_point_W)},
                     {"backlash_scale", Num(s.backlash_scale)},
                     {"status", ToString(t.status)},
                     {"message", t.message},
                     {"failed_step", t.failed_step},
                     {"outcome", TaskOutcome(t)},
                     {"graspable", t.graspable},
                     {"refused", TaskRefused(t)},
                     {"wrong_refusal", TaskWronglyRefused(t)},
                     {"success", TaskSucceeded(t)},
                     {"moved", t.moved},
                     {"fingers_closed_on_handle", t.fingers_closed_on_handle},
                     {"lifted", t.lifted},
                     {"servo_error_mm", Num(1e3 * t.servo_error_m)},
                     {"servo_error_rad", Num(t.servo_error_rad)},
                     {"grasp_error_mm", Num(1e3 * t.grasp_error_m)},
                     {"corrections", t.corrections},
                     {"corrections_pregrasp", t.corrections_pregrasp},
                     {"servo_moves", t.servo_moves},
                     {"compute_s", Num(t.compute_s)},
                     {"compute_wall_s", Num(t.compute_wall_s)},
                     {"setup_compute_s", Num(t.setup_compute_s)},
                     {"sim_s", Num(t.sim_s)},
                     {"audited_states", t.audited_states},
                     {"colliding_states", t.colliding_states},
                     {"first_collision_s",
                      t.first_collision_s >= 0 ? Num(t.first_collision_s) : nlohmann::json()},
                     {"collision_bodies", t.collision_bodies},
                     {"runner_colliding_states", t.runner_colliding_states >= 0
                                                     ? nlohmann::json(t.runner_colliding_states)
                                                     : nlohmann::json()},
                     {"audit_s", Num(t.audit_s)},
                     {"refusal_runner_feasible", t.refusal_runner_feasible >= 0
                                                     ? nlohmann::json(t.refusal_runner_feasible)
                                                     : nlohmann::json()},
                     {"refusal_dense_feasible", t.refusal_dense_feasible >= 0
                                                    ? nlohmann::json(t.refusal_dense_feasible)
                                                    : nlohmann::json()},
                     {"world_draws", t.world_draws},
                     {"world_seed_used", t.world_seed_used}});
  }
  j["per_task"] = tasks;
  shelly::bench::AddGoalsJson(EvaluateGoals(r), &j);
  return j;
}

}  // namespace shelly::executor::bench
