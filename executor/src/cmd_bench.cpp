// `shelly bench ik|collision|perception`: flags in, the module's report out (the report
// files in <module>/bench/ hold the printing, the JSON and the goals).
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <sstream>

#include "collision_benchmark.h"
#include "collision_benchmark_report.h"
#include "commands.h"
#include "grasp_bench.h"
#include "grasp_bench_report.h"
#include "grasp_bench_runner.h"
#include "ik_benchmark.h"
#include "ik_benchmark_report.h"
#include "perception_benchmark.h"
#include "perception_benchmark_report.h"
#include "shelly/executor/simulated_shelly.h"

namespace shelly::cli {
namespace {

template <typename Goals>
int ExitCodeOfGoals(const Goals& goals) {
  for (const auto& g : goals) {
    if (!g.met) return kExitFailure;
  }
  return kExitOk;
}

struct BenchIkFlags {
  std::string urdf, samples = "10000", seed = "1", budget_ms = "5", iterations = "2000",
                    unreachable = "1000", plot = "ik_bench.png";
  bool json = false;
};

int RunBenchIk(const BenchIkFlags& f) {
  ik::bench::IkBenchOptions opt;
  opt.samples = static_cast<int>(ParseInteger(f.samples, "--samples", 1, 10000000));
  opt.seed = ParseSeed(f.seed, "--seed");
  opt.budget_s = ParseInRange(f.budget_ms, "--budget-ms", 1e-3, 1e4, "ms") * 1e-3;
  opt.deterministic_iterations =
      static_cast<int>(ParseInteger(f.iterations, "--iterations", 1, 1000000));
  opt.unreachable_samples =
      static_cast<int>(ParseInteger(f.unreachable, "--unreachable-samples", 0, 10000000));
  CheckWritablePng(f.plot, "--plot");
  opt.urdf_path = ResolveUrdf(f.urdf);
  const auto report = ik::bench::RunIkBenchmark(
      opt, [](const std::string& protocol, const std::string& solver, int done, int total) {
        char label[40];
        std::snprintf(label, sizeof label, "%-16s %-10s", protocol.c_str(), solver.c_str());
        ShowProgress(label, done, total);
      });
  // The results first: a picture that cannot be written must not lose them.
  if (f.json) {
    PrintJson(ik::bench::ReportJson(opt, report));
  } else {
    ik::bench::PrintReport(std::cout, opt, report);
  }
  std::cout.flush();
  try {
    ik::bench::PlotIkBenchmark(report, opt.budget_s, f.plot);
  } catch (const std::exception& e) {
    throw InputError("--plot: " + std::string(e.what()));
  }
  if (!f.json) std::cout << "saved " << f.plot << " (success rate against time budget)\n";
  return ExitCodeOfGoals(ik::bench::EvaluateGoals(opt, report));
}

struct BenchCollisionFlags {
  std::string urdf, acm, samples = "10000", seed = "1";
  bool json = false;
};

int RunBenchCollision(const BenchCollisionFlags& f) {
  collision::bench::CollisionBenchOptions opt;
  opt.samples = static_cast<int>(ParseInteger(f.samples, "--samples", 1, 10000000));
  opt.seed = ParseSeed(f.seed, "--seed");
  opt.urdf_path = ResolveUrdf(f.urdf);
  opt.acm_path = f.acm.empty() ? AcmPathFor(opt.urdf_path) : f.acm;
  if (const char* tmp = std::getenv("TMPDIR"); tmp != nullptr && *tmp != '\0') {
    opt.temp_dir = tmp;
  }
  const auto report = collision::bench::RunCollisionBenchmark(
      opt, [](const std::string& name, int done, int total) {
        char label[16];
        std::snprintf(label, sizeof label, "%-10s", name.c_str());
        ShowProgress(label, done, total);
      });
  if (f.json) {
    PrintJson(collision::bench::ReportJson(opt, report));
  } else {
    collision::bench::PrintReport(std::cout, opt, report);
  }
  return ExitCodeOfGoals(collision::bench::EvaluateGoals(opt, report));
}

struct BenchPerceptionFlags {
  std::string urdf, frames = "10", seed = "1", plot = "perception_bench.png";
  std::string joint_error = "0.03", padding = "0.02";
  std::vector<std::string> camera_error = {"0.01", "0.0087266"};  // m, rad (1 cm, 0.5 deg)
  bool json = false;
};

int RunBenchPerception(const BenchPerceptionFlags& f) {
  perception::bench::PerceptionBenchOptions opt;
  opt.frames = static_cast<int>(ParseInteger(f.frames, "--frames", 1, 100000));
  opt.seed = ParseSeed(f.seed, "--seed");
  opt.joint_perturbation_rad = ParseInRange(f.joint_error, "--joint-error", 0.0, 0.5, "rad");
  opt.padding_m = ParseInRange(f.padding, "--padding", 0.0, 0.2, "m");
  if (f.camera_error.size() != 2) throw UsageError("--camera-error needs 2 values: M RAD");
  opt.camera_offset_m = ParseInRange(f.camera_error[0], "--camera-error[0]", 0.0, 0.5, "m");
  opt.camera_offset_rad = ParseInRange(f.camera_error[1], "--camera-error[1]", 0.0, 0.5, "rad");
  CheckWritablePng(f.plot, "--plot");
  opt.png_path = f.plot;
  opt.urdf_path = ResolveUrdf(f.urdf);
  const auto report = perception::bench::RunPerceptionBenchmark(
      opt, [](int done, int total) { ShowProgress("frame", done, total); });
  if (f.json) {
    PrintJson(perception::bench::ReportJson(opt, report));
  } else {
    perception::bench::PrintReport(std::cout, opt, report);
    std::cout << "saved " << opt.png_path << "\n";
  }
  return ExitCodeOfGoals(perception::bench::EvaluateGoals(opt, report));
}

struct BenchGraspFlags {
  std::string urdf, world_urdf, tasks = "20", seed = "1", sigma_t = "0.003", sigma_r = "0.01";
  std::string sigma_at = "transforms", only_task, out_dir, transit_observe = "0.06";
  bool json = false, no_refusal_check = false, events = false, calibrate = false;
  bool no_table_outline = false;
};

int RunBenchGrasp(const BenchGraspFlags& f, const CLI::App& app) {
  executor::bench::GraspBenchOptions opt;
  opt.tasks = static_cast<int>(ParseInteger(f.tasks, "--tasks", 1, 100000));
  opt.seed = ParseSeed(f.seed, "--seed");
  opt.check_refusals = !f.no_refusal_check;
  if (!f.only_task.empty()) {
    opt.only_task = static_cast<int>(ParseInteger(f.only_task, "--task", 0, opt.tasks - 1));
  }
  opt.calibrate = f.calibrate;
  opt.sigma_t_m = ParseInRange(f.sigma_t, "--sigma-t", 0.0, 0.2, "m");
  opt.sigma_r_rad = ParseInRange(f.sigma_r, "--sigma-r", 0.0, 0.5, "rad");
  if (!executor::ParseSigmaReading(f.sigma_at, &opt.sigma_at))
    throw UsageError("--sigma-at: '" + f.sigma_at + "' is neither 'transforms' nor 'end-frames'");
  if (!f.world_urdf.empty()) {
    if (app.count("--sigma-t") > 0 || app.count("--sigma-r") > 0 || app.count("--sigma-at") > 0) {
      throw UsageError(
          "--world-urdf gives the world robot: --sigma-t / --sigma-r perturb the "
          "model instead; give one or the other");
    }
    opt.world_urdf_path = f.world_urdf;
    // Bad input before any task: an unreadable or invalid URDF, or one the simulator cannot
    // drive (no arm motors: each task would end in an internal error).
    CheckSimulatedRobot(opt.world_urdf_path, executor::DefaultBacklash(), "--world-urdf: ");
  }
  opt.urdf_path = ResolveUrdf(f.urdf);
  opt.acm_path = AcmPathFor(opt.urdf_path);
  // The model (the world too, perturbed from it, without --world-urdf), likewise.
  CheckSimulatedRobot(opt.urdf_path, executor::DefaultBacklash(),
                      f.urdf.empty() ? std::string() : std::string("--urdf: "));
  // A sigma pair the end-frame reading cannot give is bad input, before any task.
  if (opt.world_urdf_path.empty() && opt.sigma_at == executor::SigmaReading::kEndFrames)
    CheckEndFrameSigma(opt.urdf_path, opt.sigma_t_m, opt.sigma_r_rad, "");
  executor::RunOptions run;
  run.default_urdf = opt.urdf_path;
  run.refusal_table_outline = !f.no_table_outline;
  run.transit_observe_backoff_m = ParseInRange(f.transit_observe, "--transit-observe", 0.0, 0.2, "m");
  if (!f.out_dir.empty()) {
    if (f.only_task.empty()) throw UsageError("--out writes one task's pictures: give --task I too");
    if (!std::filesystem::is_directory(f.out_dir))
      throw UsageError("--out: '" + f.out_dir + "' is not a directory");
    run.out_dir = f.out_dir;
  }
  std::function<void(const executor::bench::GraspTaskSpec&, const executor::TaskResult&)> events;
  if (f.events) {
    events = [](const executor::bench::GraspTaskSpec& spec, const executor::TaskResult& r) {
      for (const auto& s : r.steps) {
        std::fprintf(stderr, "task %d step %s: %s, compute %.3f s CPU (%.3f s wall)%s%s\n", spec.index,
                     executor::ToString(s.type), executor::ToString(s.status), s.compute_s, s.compute_wall_s,
                     s.message.empty() ? "" : ": ", s.message.c_str());
        for (const auto& [part, t] : s.compute_parts_s) {
          std::fprintf(stderr, "task %d   %s %.3f s\n", spec.index, part.c_str(), t);
        }
      }
      for (const auto& e : r.record.events) {
        std::fprintf(stderr, "task %d t %.3f s %s: %s\n", spec.index, e.t_s, e.kind.c_str(),
                     e.detail.c_str());
      }
    };
  }
  const auto report = executor::bench::RunGraspBenchmark(
      opt, executor::bench::MakeTaskRunner(opt, run, events), [](int done, int total, int successes) {
        char label[32];
        std::snprintf(label, sizeof label, "task (%d ok)", successes);
        ShowProgress(label, done, total);
      });
  if (f.json) {
    PrintJson(executor::bench::ReportJson(opt, report));
  } else {
    executor::bench::PrintReport(std::cout, opt, report);
  }
  return ExitCodeOfGoals(executor::bench::EvaluateGoals(report));
}

}  // namespace

void AddBenchCommands(CLI::App* app, Commands* commands) {
  CLI::App* bench = app->add_subcommand("bench", "benchmarks: bench ik|collision|perception|grasp");
  bench->require_subcommand(1);
  {
    auto f = std::make_shared<BenchIkFlags>();
    CLI::App* c =
        bench->add_subcommand("ik", "the TRAC-IK protocol against KDL's LMA and NR_JL solvers");
    c->footer(
        "N configurations drawn uniformly within the right arm's limits (seed S) -> FK ->\n"
        "target; protocol 1 solves from the mid-limits seed, protocol 2 from independent random\n"
        "seeds (both with the time budget), protocol 3 from the mid-limits seed with no clock\n"
        "and an iteration budget (deterministic: it does not depend on the machine's load).\n"
        "Success: every component of the 6-D twist error <= 1e-5 (m, rad) and every joint\n"
        "within its limits, judged by KDL's FK of the answer; 'mismatches' counts answers whose\n"
        "reported status disagrees with that check. Mean time counts failures at what they\n"
        "spent. Then provably unreachable targets (1.05-2x the chain's reach from its first\n"
        "joint) are timed. Goals (shelly, protocols 1 and 3): success >= 99.9 %, mean <= 0.1\n"
        "ms, ahead of both KDL solvers in success and mean time, 0 status mismatches;\n"
        "unreachable targets all reported as such in <= 0.05 ms mean. Each goal is printed as\n"
        "met or MISSED; exit 1 if one is missed.");
    c->add_option("--samples", f->samples, "targets per protocol, 1..1e7 (default 10000)")
        ->type_name("N");
    c->add_option("--seed", f->seed, "seed of targets and restarts, 0 .. 2^64-1 (default 1)")
        ->type_name("S");
    c->add_option("--budget-ms", f->budget_ms,
                  "time budget per solve, ms, in [0.001, 1e4] "
                  "(default 5)")
        ->type_name("MS");
    c->add_option("--iterations", f->iterations,
                  "iteration budget of the deterministic protocol, 1..1e6 (default 2000)")
        ->type_name("N");
    c->add_option("--unreachable-samples", f->unreachable,
                  "provably unreachable targets timed, 0..1e7 (default 1000)")
        ->type_name("N");
    c->add_option("--plot", f->plot,
                  "PNG of the success rate against the time budget (default ik_bench.png)")
        ->type_name("PNG");
    AddUrdfFlag(c, &f->urdf);
    c->add_flag("--json", f->json, "one JSON object instead of text (with the goals)");
    commands->push_back({c, [f] { return RunBenchIk(*f); }});
  }
  {
    auto f = std::make_shared<BenchCollisionFlags>();
    CLI::App* c = bench->add_subcommand(
        "collision", "median time of a full right-arm state check (self, scene, OctoMap)");
    c->footer(
        "N seeded random right-arm configurations within limits; median time (us) of one full\n"
        "check (every chain pair not allowed by the ACM, plus every world object) against:\n"
        "self (the robot alone), scene (the robot, chest screen included, and a table with a\n"
        "cup as boxes), octomap (the same tabletop as 1 cm OctoMap cells), scene_mesh (the\n"
        "tabletop as one mesh file). Each result is compared with the exhaustive check, and\n"
        "boxes with the mesh. Goals: scene_median_us <= 10, no case differs from the exhaustive\n"
        "check. Exit 1 if one is missed.");
    c->add_option("--samples", f->samples, "configurations, 1..1e7 (default 10000)")
        ->type_name("N");
    c->add_option("--seed", f->seed, "random seed, 0 .. 2^64-1 (default 1)")->type_name("S");
    AddUrdfFlag(c, &f->urdf);
    c->add_option("--acm", f->acm, "allowed collision matrix (default: the URDF's .acm)")
        ->type_name("FILE");
    c->add_flag("--json", f->json, "one JSON object instead of text (with the goals)");
    commands->push_back({c, [f] { return RunBenchCollision(*f); }});
  }
  {
    auto f = std::make_shared<BenchPerceptionFlags>();
    CLI::App* c = bench->add_subcommand(
        "perception", "self-filter + OctoMap time, leak rate, cup and tag errors");
    c->footer(
        "N seeded noisy renders: median self-filter and OctoMap insert times (ms) of one 640x480\n"
        "frame at 1 cm, leak rate of the arm's pixels, cup centre error (mm), tag pose error\n"
        "(mm, rad) at 0.6 m. The self-filter is given the robot's belief, not the rendered truth:\n"
        "every arm joint off by a seeded uniform error within +-RAD (--joint-error, default\n"
        "0.03) and the camera pose moved by M metres and turned by RAD (--camera-error, default\n"
        "0.01 m, 0.0087 rad = 0.5 deg); the map, cup and tag use the true camera pose. Goals:\n"
        "self_filter_plus_insert_ms <= 30, leak_rate < 0.01 and leak_rate_max < 0.01 (worst\n"
        "frame), every cup found, cup_error_max_mm <= 3, a tag detected, tag_error_max_mm <= 2,\n"
        "tag_error_max_rad <= 0.01; each printed as met or MISSED. Exit 1 if one is missed.");
    c->add_option("--frames", f->frames, "frames, 1..1e5 (default 10)")->type_name("N");
    c->add_option("--joint-error", f->joint_error,
                  "the filter's joint error bound, rad, in [0, 0.5] (default 0.03)")
        ->type_name("RAD");
    c->add_option("--camera-error", f->camera_error,
                  "the filter's camera pose error: offset m and rotation rad, each in [0, 0.5] "
                  "(default 0.01 0.0087266)")
        ->expected(2)
        ->type_name("M RAD");
    c->add_option("--padding", f->padding,
                  "self-filter padding of every link, m, in [0, 0.2] (default 0.02)")
        ->type_name("M");
    c->add_option("--seed", f->seed, "seed of frame 0, 0 .. 2^64-1 (default 1)")->type_name("S");
    c->add_option("--plot", f->plot,
                  "PNG of one frame as seen and as filtered (default perception_bench.png)")
        ->type_name("PNG");
    AddUrdfFlag(c, &f->urdf);
    c->add_flag("--json", f->json, "one JSON object instead of text (with the goals)");
    commands->push_back({c, [f] { return RunBenchPerception(*f); }});
  }
  {
    auto f = std::make_shared<BenchGraspFlags>();
    CLI::App* c = bench->add_subcommand(
        "grasp", "randomized grasp-a-mug tasks on the simulated Shelly (issue 10's goals)");
    c->footer(
        "N seeded tasks, each `look`, `grasp cup`, `lift 0.10` through the task runner: the mug\n"
        "(radius 4 cm, 10 cm tall) with its centre uniform over x 0.25-0.65 m, y -0.45-0.05 m\n"
        "in base_link on a 0.70 m table (top 0.60 x 0.80 m centred at (0.50, -0.15)), its\n"
        "handle uniform over 360 deg; per task a world robot perturbed from the model (sigma\n"
        "per axis / per rpy angle, the task's own seed; or --world-urdf for every task) and\n"
        "the default backlash times a factor uniform in 0.5-1.5. A task succeeds when the\n"
        "fingers close on the handle, the mug is lifted and no executed state touches anything\n"
        "but the handle (the world robot's true states checked densely, 1 mm, exhaustive FCL),\n"
        "or, when no collision-free grasp reaches the handle, when it is refused before any\n"
        "motion and the runner's own candidate search on the true mug finds no grasp either\n"
        "(a refusal it contradicts is a wrong refusal, a failure). Goals: success_rate >= 0.995, collisions <= 0, mean_servo_error_mm <= 1,\n"
        "mean_servo_error_rad <= 0.01, mean_grasp_error_mm <= 3, mean_compute_s <= 1; each\n"
        "printed as met or MISSED. Exit 1 if one is missed.");
    c->add_option("--tasks", f->tasks, "tasks, 1..100000 (default 20)")->type_name("N");
    c->add_option("--seed", f->seed, "seed of every task's draws, 0 .. 2^64-1 (default 1)")
        ->type_name("S");
    c->add_option("--task", f->only_task,
                  "run only task I of the N (0 .. N-1; the same task as in the run of all N)")
        ->type_name("I");
    c->add_option("--out", f->out_dir,
                  "with --task: write that task's report files (the look's views look_view_K.png with the\n"
                  "self-filtered pixels tinted, camera.png, the map, the trajectory) into DIR (it must exist)")
        ->type_name("DIR");
    c->add_flag("--events", f->events,
                "print each task's steps (status, compute) and the runner's events on stderr");
    c->add_option("--sigma-t", f->sigma_t,
                  "world perturbation per axis of each joint origin, m, in [0, 0.2] (default "
                  "0.003)")
        ->type_name("M");
    c->add_option("--sigma-r", f->sigma_r,
                  "world perturbation per rpy angle, rad, in [0, 0.5] (default 0.01)")
        ->type_name("R");
    c->add_option("--sigma-at", f->sigma_at,
                  "what the sigmas are the sigma of: 'transforms' (default: each perturbed\n"
                  "joint origin's, the literal reading) or 'end-frames' (each chain's per-transform\n"
                  "sigma scaled so that the grasp frame's and the camera's RMS error at home are\n"
                  "--sigma-t and --sigma-r; see shelly world --help)")
        ->type_name("WHERE");
    c->add_flag("--calibrate", f->calibrate,
                "start every task with `calibrate` (identify the world robot's kinematics from\n"
                "the hand's tags before the look; see the README's task files)");
    c->add_flag("--no-table-outline", f->no_table_outline,
                "before refusing a mug, do not place the look's frames on the known table's outline\n"
                "and search the grasp candidates again there (RunOptions::refusal_table_outline, on\n"
                "by default)");
    c->add_option("--transit-observe", f->transit_observe,
                  "metres: before the hand has been observed, the transit goes first to an\n"
                  "observation pose this far behind the pre-grasp (raised clear of the table) and\n"
                  "servos there (default 0.06; 0 turns it off; RunOptions::transit_observe_backoff_m)")
        ->type_name("M");
    c->add_option("--world-urdf", f->world_urdf,
                  "the world robot of every task (instead of a perturbation)")
        ->type_name("FILE");
    c->add_flag("--no-refusal-check", f->no_refusal_check,
                "do not search refused and failed tasks' handles again on the truth (by default\n"
                "each is: the runner's 78 candidates on the true mug and table, and a dense search of\n"
                "518 without the tag rule; a refusal the runner's search contradicts is a wrong\n"
                "refusal, a failure; without the check refusals count on the controller's word)");
    AddUrdfFlag(c, &f->urdf);
    c->add_flag("--json", f->json, "one JSON object instead of text (with the goals)");
    commands->push_back({c, [f, c] { return RunBenchGrasp(*f, *c); }});
  }
}

}  // namespace shelly::cli
