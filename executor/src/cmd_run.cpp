// `shelly run FILE`: a grasp-a-cup task file (executor/tasks/*.task) on the simulated Shelly:
// per-step status, timings, planner figures and errors; the report (JSON), the head camera's
// view, a picture of the executed path, the OctoMap and the trajectories.
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <memory>

#include "commands.h"
#include "run_replay.h"
#include "shelly/executor/grasp_task.h"
#include "shelly/executor/task_file.h"

namespace shelly::cli {
namespace {

struct RunFlags {
  std::string file, report, out = "run_out", urdf;
  std::string html;  ///< the run's replay page (shelly view's); empty: none
  std::string time_limit = "2", corrections = "5";
  bool json = false;
};

nlohmann::json Vec(const Eigen::Vector3d& v) { return {Number(v.x()), Number(v.y()), Number(v.z())}; }
nlohmann::json Err(double v) { return v < 0 ? nlohmann::json(nullptr) : Number(v); }

nlohmann::json StepJson(const executor::StepReport& s) {
  nlohmann::json j;
  j["command"] = executor::ToString(s.type);
  j["line"] = s.line;
  j["status"] = executor::ToString(s.status);
  j["status_code"] = static_cast<int>(s.status);
  j["message"] = s.message;
  j["compute_s"] = Number(s.compute_s);  // CPU (StepReport::compute_s)
  j["compute_wall_s"] = Number(s.compute_wall_s);
  j["sim_s"] = Number(s.sim_s);
  j["compute_parts_s"] = nlohmann::json::object();
  for (const auto& [name, sec] : s.compute_parts_s) j["compute_parts_s"][name] = Number(sec);
  if (s.plans > 0) {
    j["planner"] = {{"plans", s.plans},
                    {"last_status", s.plan_status},
                    {"planning_time_s", Number(s.planning_time_s)},
                    {"joint_path_length_rad", Number(s.joint_path_length_rad)},
                    {"hand_path_length_m", Number(s.hand_path_length_m)},
                    {"goal_samples_tried", s.goal_samples_tried},
                    {"goal_samples_valid", s.goal_samples_valid}};
  }
  j["trajectory_duration_s"] = Number(s.trajectory_duration_s);
  switch (s.type) {
    case executor::TaskCommandType::kLook:
      j["mug_found"] = s.mug_found;
      j["mug_center_m"] = Vec(s.mug_center_W);
      j["handle_direction_rad"] = Number(s.handle_direction_rad);
      j["map_cells"] = s.map_cells;
      j["look_views"] = s.look_views;
      break;
    case executor::TaskCommandType::kGrasp:
      j["candidates_tried"] = s.candidates;
      j["candidates_feasible"] = s.candidates_feasible;
      j["corrections"] = s.corrections;
      j["corrections_pregrasp"] = s.corrections_pregrasp;
      j["servo_moves"] = s.servo_moves;
      j["observed_error_m"] = Err(s.observed_error_m);
      j["observed_error_rad"] = Err(s.observed_error_rad);
      j["sim"] = {{"servo_error_m", Err(s.servo_error_m)},
                  {"servo_error_rad", Err(s.servo_error_rad)},
                  {"grasp_error_m", Err(s.grasp_error_m)},
                  {"fingers_on_handle", s.fingers_on_handle}};
      break;
    case executor::TaskCommandType::kLift: j["sim"] = {{"mug_lift_m", Number(s.mug_lift_m)}}; break;
    case executor::TaskCommandType::kCalibrate:
      j["calibration_status"] = s.calibration_status;
      j["observations"] = s.calibration_observations;
      j["poses"] = s.calibration_poses;
      j["iterations"] = s.calibration_iterations;
      j["residual_rms_before_m"] = Err(s.calibration_rms_before_m);
      j["residual_rms_before_rad"] = Err(s.calibration_rms_before_rad);
      j["residual_rms_after_m"] = Err(s.calibration_rms_after_m);
      j["residual_rms_after_rad"] = Err(s.calibration_rms_after_rad);
      j["sim"] = {{"grasp_in_camera_error_before_m", Err(s.calibration_true_before_m)},
                  {"grasp_in_camera_error_before_rad", Err(s.calibration_true_before_rad)},
                  {"grasp_in_camera_error_after_m", Err(s.calibration_true_after_m)},
                  {"grasp_in_camera_error_after_rad", Err(s.calibration_true_after_rad)}};
      break;
    default: break;
  }
  return j;
}

int RunTaskFile(const RunFlags& f) {
  executor::TaskSpec spec;
  try {
    spec = executor::ParseTaskFile(f.file);
  } catch (const executor::TaskFileError& e) {
    throw InputError(e.what());
  }
  executor::RunOptions o;
  o.default_urdf = ResolveUrdf(f.urdf);
  // The task's robots before anything runs: bad input names the task file's line.
  auto where = [&](int line, const char* field) {
    return spec.file + ":" + std::to_string(line) + ": " + field + ": ";
  };
  // `model default` is --urdf's robot (or $SHELLY_URDF's, or the shipped one): checked too.
  if (!spec.model_urdf.empty())
    CheckSimulatedRobot(spec.model_urdf, spec.backlash_rad, where(spec.model_line, "model"));
  else
    CheckSimulatedRobot(o.default_urdf, spec.backlash_rad,
                        !f.urdf.empty() ? std::string("--urdf: ")
                        : spec.model_line > 0 ? where(spec.model_line, "model default")
                                              : std::string());
  if (spec.world == executor::WorldSource::kUrdf)
    CheckSimulatedRobot(spec.world_urdf, spec.backlash_rad, where(spec.world_line, "world urdf"));
  if (spec.world == executor::WorldSource::kPerturb &&
      spec.sigma_at == executor::SigmaReading::kEndFrames)
    CheckEndFrameSigma(spec.model_urdf.empty() ? o.default_urdf : spec.model_urdf, spec.sigma_t_m,
                       spec.sigma_r_rad, where(spec.world_line, "sigma_at"));
  o.plan_time_limit_s = ParseDuration(f.time_limit, "--time-limit", 60);
  o.max_corrections = static_cast<int>(ParseInteger(f.corrections, "--corrections", 0, 100));
  if (!f.report.empty()) CheckWritableFile(f.report, "--report");
  if (!f.html.empty()) CheckWritableFile(f.html, "--html");
  if (!f.out.empty()) {
    std::error_code ec;
    std::filesystem::create_directories(f.out, ec);
    if (ec || !std::filesystem::is_directory(f.out))
      throw InputError("--out: cannot create the folder '" + f.out + "'");
    CheckWritableFile(f.out + "/trajectory.csv", "--out");
  }
  o.out_dir = f.out;
  const bool tty = isatty(2) != 0;
  if (tty) o.progress = [](const std::string& line) { std::fprintf(stderr, "%s\n", line.c_str()); };
  const executor::TaskResult r = executor::RunTask(spec, o);
  viewer::HtmlReport page;
  const bool html = !f.html.empty() && !r.record.t_s.empty();  // no motion recorded: no page
  executor::TaskSpec drawn = spec;  // the world robot the run drew (DrawWorldRobot's redraws)
  if (r.world_draws > 0) drawn.world_seed = r.world_seed_used;
  if (html) page = WriteRunHtml(f.html, drawn, r.record, spec.model_urdf.empty() ? o.default_urdf : spec.model_urdf);

  nlohmann::json j;
  j["task"] = f.file;
  j["success"] = r.success;
  j["compute_s"] = Number(r.compute_s);  // CPU
  j["compute_wall_s"] = Number(r.compute_wall_s);
  j["setup_compute_s"] = Number(r.setup_compute_s);
  j["sim_s"] = Number(r.sim_s);
  j["steps"] = nlohmann::json::array();
  for (const auto& s : r.steps) j["steps"].push_back(StepJson(s));
  j["sim"] = {{"world_collisions", r.world_collisions},
              {"world_states_checked", r.world_states_checked},
              {"first_world_collision", r.first_world_collision}};
  j["world"] = {{"source", spec.world == executor::WorldSource::kPerturb ? "perturb"
                           : spec.world == executor::WorldSource::kUrdf  ? "urdf"
                                                                         : "model"},
                {"sigma_t_m", Number(spec.sigma_t_m)},
                {"sigma_r_rad", Number(spec.sigma_r_rad)},
                {"sigma_at", executor::ToString(spec.sigma_at)},
                {"seed", spec.world_seed},
                {"draws", r.world_draws},
                {"seed_used", r.world_seed_used}};
  nlohmann::json events = nlohmann::json::array();
  for (const auto& e : r.record.events)
    events.push_back({{"t_s", Number(e.t_s)}, {"kind", e.kind}, {"detail", e.detail}});
  j["events"] = events;
  j["files"] = {{"camera_png", r.camera_png},
                {"scene_png", r.scene_png},
                {"map_bt", r.map_bt},
                {"trajectory_csv", r.trajectory_csv},
                {"world_trajectory_csv", r.world_trajectory_csv},
                {"html", html ? nlohmann::json(f.html) : nlohmann::json(nullptr)}};
  if (html) j["html"] = {{"bytes", page.bytes}, {"frames", page.frames}, {"octomap_cells", page.octomap_cells}};
  if (!f.report.empty()) WriteTextFile(f.report, j.dump(2) + "\n");
  if (f.json) {
    PrintJson(j);
  } else {
    for (const auto& s : r.steps) {
      std::printf("line %d %-16s %-17s compute %.3f s CPU (%.3f s wall)  sim %.2f s", s.line,
                  executor::ToString(s.type), executor::ToString(s.status), s.compute_s,
                  s.compute_wall_s, s.sim_s);
      if (s.type == executor::TaskCommandType::kGrasp && s.servo_error_m >= 0)
        std::printf("  corrections %d (pre-grasp %d, servo moves %d)  servo error %.2f mm / %.4f rad  grasp error %.2f mm%s",
                    s.corrections, s.corrections_pregrasp, s.servo_moves, 1e3 * s.servo_error_m, s.servo_error_rad,
                    1e3 * s.grasp_error_m, s.fingers_on_handle ? "  fingers on the handle" : "");
      if (s.type == executor::TaskCommandType::kLift && s.status == executor::StepStatus::kOk)
        std::printf("  mug lifted %.1f mm", 1e3 * s.mug_lift_m);
      if (s.type == executor::TaskCommandType::kCalibrate && s.calibration_rms_after_m >= 0)
        std::printf("  %d observations of %d poses  residual RMS %.2f -> %.3f mm  grasp frame in camera (truth) %.2f -> %.3f mm / %.4f -> %.4f rad",
                    s.calibration_observations, s.calibration_poses, 1e3 * s.calibration_rms_before_m,
                    1e3 * s.calibration_rms_after_m, 1e3 * s.calibration_true_before_m,
                    1e3 * s.calibration_true_after_m, s.calibration_true_before_rad,
                    s.calibration_true_after_rad);
      std::printf("\n");
      if (!s.message.empty()) std::printf("    %s\n", s.message.c_str());
    }
    std::printf("%s: compute %.3f s CPU (%.3f s wall; setup %.3f s CPU before it), simulated %.2f s; world states checked %d, colliding %d%s%s\n",
                r.success ? "success" : "FAILED", r.compute_s, r.compute_wall_s, r.setup_compute_s, r.sim_s, r.world_states_checked,
                r.world_collisions, r.first_world_collision.empty() ? "" : " first: ",
                r.first_world_collision.c_str());
    if (!f.out.empty()) {
      // The look's pictures and points too (the look saves them when there is an output folder).
      int views = 0;
      for (const auto& s : r.steps) views += s.look_views;
      std::printf("wrote %s/{camera.png, scene.png, map.bt, trajectory.csv, world_trajectory.csv}%s\n",
                  f.out.c_str(),
                  views > 0 ? " and the look's views look_view_K.png and points look_points*.xyz" : "");
    }
    if (html) {
      std::printf("replay: %s (%.2f MB, %d frames at 30 Hz, %d OctoMap cells)\n", f.html.c_str(),
                  static_cast<double>(page.bytes) / 1e6, page.frames, page.octomap_cells);
    } else if (!f.html.empty()) {
      std::printf("replay: not written (the run recorded no motion)\n");
    }
  }
  return r.success ? kExitOk : kExitFailure;
}

}  // namespace

void AddRunCommands(CLI::App* app, Commands* commands) {
  auto f = std::make_shared<RunFlags>();
  CLI::App* c = app->add_subcommand(
      "run", "run a grasp-a-cup task file on the simulated Shelly (executor/tasks/*.task)");
  c->add_option("FILE", f->file, "the task file (format: executor/include/shelly/executor/task_file.h)")
      ->required();
  c->add_option("--report", f->report, "write the report (JSON) to this file");
  c->add_option("--out", f->out,
                "folder for camera.png, scene.png, map.bt, trajectory.csv, world_trajectory.csv "
                "and the look's look_view_K.png, look_points*.xyz (default run_out; '' writes none)");
  c->add_option("--time-limit", f->time_limit, "planning time limit per plan, s (0, 60]");
  c->add_option("--corrections", f->corrections, "visual-servo corrections at most (0..100)");
  c->add_option("--html", f->html,
                "a self-contained replay page of the run: the world robot solid at its true q, the "
                "controller's model as a ghost, the scene, the map, events (shelly view's)")
      ->type_name("FILE");
  AddUrdfFlag(c, &f->urdf);
  c->add_flag("--json", f->json, "print the report as one JSON object");
  commands->push_back({c, [f] { return RunTaskFile(*f); }});
}

}  // namespace shelly::cli
