// `shelly plan` (one problem: path CSV, PNG) and `shelly bench planning` (the problem set, our
// planner against the OMPL peer, the OMPL benchmark log).
#include <algorithm>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <memory>
#include <sstream>

#include "commands.h"
#include "planning_benchmark.h"
#include "planning_plot.h"
#include "planning_problems.h"
#include "shelly/collision/allowed_collision_matrix.h"
#include "shelly/collision/robot_geometry.h"
#include "shelly/planning/planner.h"
#include "shelly/planning/time_parameterization.h"
#include "shelly/viewer/viewer.h"

namespace shelly::cli {
namespace {

namespace fs = std::filesystem;
using planning::bench::ProblemError;

// The committed problem set next to the binary: <prefix>/share/shelly/planning_problems.txt
// when installed, the source tree's planning/bench/problems.txt from build/executor/.
std::string DefaultProblems() {
  return FindShippedFile("planning_problems.txt", "planning/bench/problems.txt",
                         "planning problem set", "give --problems FILE");
}

planning::bench::ProblemSet ReadProblems(const std::string& path, int num_joints) {
  try {
    return planning::bench::ReadProblemSet(path, num_joints);
  } catch (const ProblemError& e) {
    throw InputError(e.what());
  }
}

planning::PlannerType ParsePlanner(const std::string& name, const std::string& flag) {
  planning::PlannerType t;
  if (!planning::ParsePlannerType(name, &t)) {
    std::string known;
    for (const auto p : planning::AllPlanners()) known += (known.empty() ? "" : ", ") + std::string(planning::ToString(p));
    throw UsageError(flag + ": unknown planner '" + name + "' (known: " + known + ")");
  }
  return t;
}

// Two outputs on one path would overwrite each other: refused naming both flags (UsageError).
void CheckDistinctOutputs(const std::vector<std::pair<std::string, std::string>>& outputs) {
  for (std::size_t i = 0; i < outputs.size(); ++i) {
    for (std::size_t j = i + 1; j < outputs.size(); ++j) {
      if (outputs[i].second.empty() || outputs[j].second.empty()) continue;
      std::error_code ec_i, ec_j;
      const fs::path a = fs::weakly_canonical(fs::absolute(outputs[i].second, ec_i), ec_i);
      const fs::path b = fs::weakly_canonical(fs::absolute(outputs[j].second, ec_j), ec_j);
      if (ec_i || ec_j ? outputs[i].second == outputs[j].second : a == b) {
        throw UsageError(outputs[i].first + " and " + outputs[j].first + " name the same file '" +
                         outputs[j].second + "'");
      }
    }
  }
}

struct PlanFlags {
  std::string urdf, acm, problems, problem, scene;
  std::string start, goal_config;  ///< start empty: home
  std::vector<std::string> xyz, rpy, yaw_axis;
  std::string planner = "RRTConnect", time_limit = "1", seed = "1", max_step = "0.01",
              escape = "0", goal_samples = std::to_string(planning::PlanOptions{}.goal_samples),
              goal_attempts = std::to_string(planning::PlanOptions{}.goal_attempts);
  bool no_simplify = false, lazy_goals = false, json = false;
  std::string csv = "plan_path.csv", trajectory = "plan_trajectory.csv", png = "plan.png";
  std::string html;  ///< empty: no replay page
};

int RunPlan(const PlanFlags& f) {
  planning::PlanOptions po;
  po.planner = ParsePlanner(f.planner, "--planner");
  po.time_limit_s = ParseDuration(f.time_limit, "--time-limit", 3600);
  po.seed = ParseSeed(f.seed, "--seed");
  po.max_step_m = ParseInRange(f.max_step, "--max-step", 1e-4, 1.0, "m");
  po.escape_max_m = ParseInRange(f.escape, "--escape", 0.0, 0.5, "m");
  po.goal_samples = static_cast<int>(ParseInteger(f.goal_samples, "--goal-samples", 1, 1000));
  po.goal_attempts = static_cast<int>(ParseInteger(f.goal_attempts, "--goal-attempts", 1, 100000));
  po.simplify = !f.no_simplify;
  po.goal_sampling = f.lazy_goals ? planning::GoalSampling::kLazy : planning::GoalSampling::kPresampled;
  if (!f.problem.empty()) {  // nothing the problem file gives may also come from a flag
    const std::pair<const char*, bool> given[] = {
        {"--scene", !f.scene.empty()},          {"--start", !f.start.empty()},
        {"--goal-config", !f.goal_config.empty()}, {"--xyz", !f.xyz.empty()},
        {"--rpy", !f.rpy.empty()},              {"--yaw-axis", !f.yaw_axis.empty()}};
    for (const auto& [flag, set] : given) {
      if (set) {
        throw UsageError(std::string(flag) + " cannot be used with --problem NAME (the problem " +
                         "file gives its scene, start and goal)");
      }
    }
  }
  const bool cmdline_goal = !f.goal_config.empty() || !f.xyz.empty();
  if (f.problem.empty() == !cmdline_goal) {
    throw UsageError("give either --problem NAME or a goal (--goal-config, or --xyz with --rpy)");
  }
  if (!f.xyz.empty() && f.rpy.empty()) throw UsageError("--xyz needs --rpy (the tool's orientation)");
  if (!f.rpy.empty() && f.xyz.empty()) throw UsageError("--rpy needs --xyz (the tool's position)");
  if (!f.yaw_axis.empty() && f.xyz.empty()) throw UsageError("--yaw-axis needs --xyz and --rpy");
  if (!f.goal_config.empty() && !f.xyz.empty()) throw UsageError("--goal-config and --xyz exclude each other");
  if (!f.csv.empty()) CheckWritableFile(f.csv, "--csv");
  if (!f.trajectory.empty()) CheckWritableFile(f.trajectory, "--trajectory");
  if (!f.png.empty()) CheckWritablePng(f.png, "--png");
  if (!f.html.empty()) CheckWritableFile(f.html, "--html");
  CheckDistinctOutputs({{"--csv", f.csv}, {"--trajectory", f.trajectory}, {"--png", f.png}, {"--html", f.html}});

  const std::string urdf = ResolveUrdf(f.urdf);
  const ik::RobotModel model = ik::RobotModel::FromUrdfFile(urdf);
  const ik::KinematicChain chain(model, "base_link", "grabPositionHandR");
  const std::string problems_path =
      !f.problems.empty() ? f.problems : (!f.problem.empty() || !f.scene.empty() ? DefaultProblems() : "");
  planning::bench::ProblemSet set;
  if (!problems_path.empty()) set = ReadProblems(problems_path, chain.num_joints());
  const planning::bench::ProblemSpec* problem = nullptr;
  const planning::bench::SceneSpec* scene = nullptr;
  try {
    if (!f.problem.empty()) {
      for (const auto& p : set.problems) {
        if (p.name == f.problem) problem = &p;
      }
      if (problem == nullptr) throw InputError("--problem: no problem '" + f.problem + "' in " + problems_path);
      scene = &set.scene(problem->scene);
    } else if (!f.scene.empty()) {
      scene = &set.scene(f.scene);
    }
  } catch (const ProblemError& e) {
    throw InputError(std::string("--scene: ") + e.what());
  }
  planning::Goal goal;
  if (problem != nullptr) {
    goal = problem->goal;
  } else if (!f.goal_config.empty()) {
    goal = planning::Goal::Configuration(ParseConfiguration(chain, f.goal_config, "--goal-config", true));
  } else {
    Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
    X.translation() = ParsePoint(f.xyz, "--xyz");
    X.linear() = RpyToMatrix(ParsePoint(f.rpy, "--rpy"));
    if (f.yaw_axis.empty()) {
      goal = planning::Goal::Pose(X);
    } else {
      if (f.yaw_axis.size() != 2) throw UsageError("--yaw-axis expects AX AY");
      const double ax = ParseInRange(f.yaw_axis[0], "--yaw-axis", -kMaxCoordinate, kMaxCoordinate, "m");
      const double ay = ParseInRange(f.yaw_axis[1], "--yaw-axis", -kMaxCoordinate, kMaxCoordinate, "m");
      goal = planning::Goal::PoseFreeYaw(X, Eigen::Vector3d(ax, ay, X.translation().z()));
    }
  }

  const auto geometry =
      std::make_shared<const collision::RobotGeometry>(collision::RobotGeometry::Load(model));
  const auto acm =
      collision::AllowedCollisionMatrix::Load(f.acm.empty() ? AcmPathFor(urdf) : f.acm, &model);
  collision::World world;
  if (scene != nullptr) planning::bench::BuildWorld(*scene, &world);
  const collision::CollisionChecker checker(model, geometry, acm, &world);
  Eigen::VectorXd q_start;
  if (problem != nullptr) {
    try {
      q_start = planning::bench::ResolveStart(set, *problem, checker);
    } catch (const ProblemError& e) {
      throw InputError(e.what());
    }
  } else {
    q_start = ParseConfiguration(chain, f.start.empty() ? "home" : f.start, "--start", true);
  }
  planning::Planner planner(checker);
  const planning::PlanResult r = planner.Plan(q_start, goal, po);
  if (r.status == planning::PlanStatus::kInvalidInput) throw UsageError(r.message);
  const bool solved = r.status == planning::PlanStatus::kSolved;

  if (solved && !f.csv.empty()) {
    std::ostringstream csv;
    csv << "index";
    for (const auto& name : chain.joint_names()) csv << "," << name;
    csv << "\n" << std::setprecision(10);
    for (size_t i = 0; i < r.path.size(); ++i) {
      csv << i;
      for (int j = 0; j < r.path[i].size(); ++j) csv << "," << r.path[i][j];
      csv << "\n";
    }
    WriteTextFile(f.csv, csv.str());
  }
  // The timed trajectory (Kunz & Stilman: URDF velocity limits, accelerations per ChainLimits).
  planning::TimingResult timing;
  if (solved) {
    timing = planning::TimeParameterize(r.path, planning::ChainLimits(chain));
    if (timing.status != planning::TimingStatus::kOk) {
      throw std::runtime_error("time parameterization of the planned path failed: " + timing.message);
    }
    if (!f.trajectory.empty()) {
      std::string error;
      if (!planning::WriteTrajectoryCsv(f.trajectory, chain.joint_names(), timing.trajectory, 0.01, &error)) {
        throw InputError("--trajectory: " + error);
      }
    }
  }
  nlohmann::json j;
  j["status"] = planning::ToString(r.status);
  j["message"] = r.message;
  j["planner"] = planning::ToString(po.planner);
  j["seed"] = po.seed;
  j["start"] = Array(q_start);
  j["goal_samples_tried"] = r.goal_samples_tried;
  j["goal_samples_valid"] = r.goal_samples_valid;
  j["goal_time_ms"] = Number(r.goal_time_s * 1e3);
  j["planning_time_ms"] = Number(r.planning_time_s * 1e3);
  j["simplify_time_ms"] = Number(r.simplify_time_s * 1e3);
  j["validate_time_ms"] = Number(r.validate_time_s * 1e3);
  j["total_time_ms"] = Number(r.total_time_s * 1e3);
  j["raw_states"] = r.raw_states;
  j["escape_m"] = Number(r.escape_m);
  j["joint_path_length_rad"] = Number(r.joint_path_length_rad);
  j["hand_path_length_m"] = Number(r.hand_path_length_m);
  nlohmann::json path = nlohmann::json::array();
  for (const auto& q : r.path) path.push_back(Array(q));
  j["path"] = path;
  j["csv"] = solved && !f.csv.empty() ? nlohmann::json(f.csv) : nlohmann::json(nullptr);
  j["trajectory"] = solved && !f.trajectory.empty() ? nlohmann::json(f.trajectory) : nlohmann::json(nullptr);
  j["duration_s"] = solved ? Number(timing.trajectory.duration_s()) : nlohmann::json(nullptr);
  j["png"] = solved && !f.png.empty() ? nlohmann::json(f.png) : nlohmann::json(nullptr);
  j["html"] = solved && !f.html.empty() ? nlohmann::json(f.html) : nlohmann::json(nullptr);
  if (f.json) {
    PrintJson(j);
  } else {
    std::cout << "status: " << j["status"].get<std::string>();
    if (!r.message.empty()) std::cout << " (" << r.message << ")";
    std::cout << "\nplanner " << j["planner"].get<std::string>() << ", seed " << po.seed
              << "; goal samples tried " << r.goal_samples_tried << ", valid " << r.goal_samples_valid
              << "\n";
    std::cout << std::fixed << std::setprecision(3) << "time: planning " << r.planning_time_s * 1e3
              << " ms (goal sampling " << r.goal_time_s * 1e3 << " ms), post-processing "
              << r.simplify_time_s * 1e3 << " ms (1 mm re-validation " << r.validate_time_s * 1e3
              << " ms), total " << r.total_time_s * 1e3 << " ms\n";
    if (solved) {
      std::cout << "path: " << r.path.size() << " states (planner's: " << r.raw_states << "), "
                << r.joint_path_length_rad << " rad in joint space, hand " << r.hand_path_length_m
                << " m";
      if (r.escape_m > 0) std::cout << "; escape from the colliding start: " << r.escape_m << " m";
      std::cout << "\n";
      for (const auto& q : r.path) std::cout << "  " << Join(q, 4) << "\n";
      if (!f.csv.empty()) std::cout << "path CSV: " << f.csv << "\n";
      std::cout << "trajectory: " << timing.trajectory.duration_s() << " s";
      if (!f.trajectory.empty()) std::cout << ", CSV (t, q, qd, qdd every 10 ms): " << f.trajectory;
      std::cout << "\n";
    }
  }
  std::cout.flush();
  if (solved && !f.png.empty()) {
    try {
      planning::bench::PlotPath(model, chain, scene, r.path, f.png);
    } catch (const ProblemError& e) {
      throw InputError(std::string("--png: ") + e.what());
    }
    if (!f.json) std::cout << "picture: " << f.png << "\n";
  }
  if (solved && !f.html.empty()) {
    // The replay: the timed trajectory (every 10 ms; the other joints at home) over the scene.
    viewer::ReplayScene page;
    page.title = "shelly plan" + (f.problem.empty() ? std::string() : " " + f.problem);
    std::vector<std::string> skipped;
    page.objects = viewer::ObjectsFromWorld(world, model, model.home_configuration(),
                                            Eigen::Vector4d(0.55, 0.45, 0.35, 1.0), &skipped);
    page.octomaps = viewer::OctoMapsFromWorld(world);  // the checker's own cells
    viewer::Trajectory world_robot;
    world_robot.name = "planned path";
    world_robot.source = "shelly plan";
    const auto& q_idx = chain.model_q_indices();
    const double duration = timing.trajectory.duration_s();
    const int steps = std::max(1, static_cast<int>(std::ceil(duration / 0.01)));
    Eigen::VectorXd q_chain;
    for (int k = 0; k <= steps; ++k) {
      const double t = std::min(duration, duration * k / steps);
      if (k > 0 && !(t > world_robot.t_s.back())) continue;
      timing.trajectory.Sample(t, &q_chain, nullptr, nullptr);
      Eigen::VectorXd q = model.home_configuration();
      for (int i = 0; i < chain.num_joints(); ++i) q[q_idx[static_cast<size_t>(i)]] = q_chain[i];
      world_robot.t_s.push_back(t);
      world_robot.q.push_back(q);
    }
    page.world = world_robot;
    page.frames = {"base_link", "grabPositionHandR"};
    if (duration > 0) page.events = {{0.0, "start"}, {duration, "goal"}};
    try {
      const viewer::HtmlReport rep = viewer::WriteReplayHtml(f.html, model, page);
      if (!f.json) {
        std::cout << "replay: " << f.html << " (" << rep.bytes / 1000 << " kB, " << rep.frames
                  << " frames)";
        if (rep.octomap_cells > 0) std::cout << ", " << rep.octomap_cells << " OctoMap cells";
        const std::size_t planes = skipped.size() - page.octomaps.size();  // the rest: planes
        if (planes > 0) std::cout << "; not drawn: " << planes << " plane(s)";
        std::cout << "\n";
      }
    } catch (const viewer::ViewerError& e) {
      throw InputError(std::string("--html: ") + e.what());
    }
  }
  return solved ? kExitOk : kExitFailure;
}

struct BenchPlanningFlags {
  std::string urdf, acm, problems, runs = "10", seed = "1", time_limit = "1",
                                   planners = "RRTConnect", max_step = "0.01",
                                   log = "planning_bench.log";
  bool no_peer = false, json = false;
};

int RunBenchPlanning(const BenchPlanningFlags& f) {
  planning::bench::PlanningBenchOptions opt;
  opt.runs = static_cast<int>(ParseInteger(f.runs, "--runs", 1, 100000));
  opt.seed = ParseSeed(f.seed, "--seed");
  opt.time_limit_s = ParseDuration(f.time_limit, "--time-limit", 3600);
  opt.max_step_m = ParseInRange(f.max_step, "--max-step", 1e-4, 1.0, "m");
  opt.planners.clear();
  std::stringstream list(f.planners);
  std::string name;
  while (std::getline(list, name, ',')) {
    const planning::PlannerType t = ParsePlanner(name, "--planners");
    if (std::find(opt.planners.begin(), opt.planners.end(), t) != opt.planners.end()) {
      throw UsageError("--planners: '" + name + "' is named twice (each planner runs once)");
    }
    opt.planners.push_back(t);
  }
  if (opt.planners.empty()) throw UsageError("--planners: no planner named");
  opt.peer = !f.no_peer;
  opt.log_path = f.log;
  if (!f.log.empty()) CheckWritableFile(f.log, "--log");
  opt.urdf_path = ResolveUrdf(f.urdf);
  opt.acm_path = f.acm.empty() ? AcmPathFor(opt.urdf_path) : f.acm;
  opt.problems_path = f.problems.empty() ? DefaultProblems() : f.problems;
  planning::bench::PlanningBenchReport report;
  try {
    report = planning::bench::RunPlanningBenchmark(
        opt, [](const std::string& label, int done, int total) {
          ShowProgress(label.substr(0, 40), done, total);
        });
  } catch (const ProblemError& e) {
    throw InputError(e.what());
  }
  if (f.json) {
    PrintJson(planning::bench::ReportJson(opt, report));
  } else {
    planning::bench::PrintReport(std::cout, opt, report);
  }
  for (const auto& g : planning::bench::EvaluateGoals(opt, report)) {
    if (!g.met) return kExitFailure;
  }
  return kExitOk;
}

}  // namespace

void AddPlanningCommands(CLI::App* app, Commands* commands) {
  {
    auto f = std::make_shared<PlanFlags>();
    CLI::App* c = app->add_subcommand("plan", "plan a collision-free right-arm path to a goal");
    c->footer(
        "The goal: --problem NAME of a problem file (--problems FILE, default the committed set\n"
        "planning/bench/problems.txt: its scene, start and goal), or on the command line: a\n"
        "configuration (--goal-config), a tool pose (--xyz --rpy, base_link, m and rad, the IK's\n"
        "POSE6D), or that pose turned by any yaw about the vertical axis through (AX, AY)\n"
        "(--yaw-axis: a side grasp), in --scene NAME of the problem file (default: the robot\n"
        "alone). Pose goals are sampled by the LM-IK from seeded random seeds; colliding or\n"
        "limit-violating solutions are rejected. Motions are checked so that no point of any\n"
        "link moves more than --max-step between two checks. Writes the path (CSV: index and\n"
        "one column per joint, rad), the time-optimal trajectory along it within the URDF's\n"
        "velocity limits (CSV: t, q, qd, qdd) and a PNG of the arm along it. Exit 1 when no path is found\n"
        "(the status says why: start_in_collision, no_valid_goal, timeout).");
    c->add_option("--problems", f->problems, "problem file (default: the committed set)")->type_name("FILE");
    c->add_option("--problem", f->problem, "a problem of the file")->type_name("NAME");
    c->add_option("--scene", f->scene, "a scene of the problem file (command-line goals)")->type_name("NAME");
    c->add_option("--start", f->start, "home (default), mid or q1,..,q7 (rad)")->type_name("Q");
    c->add_option("--goal-config", f->goal_config, "goal configuration q1,..,q7 (rad)")->type_name("Q");
    c->add_option("--xyz", f->xyz, "goal tool position, m")->expected(3)->type_name("X Y Z");
    c->add_option("--rpy", f->rpy, "goal tool orientation (URDF roll pitch yaw), rad")->expected(3)->type_name("R P Y");
    c->add_option("--yaw-axis", f->yaw_axis, "free yaw about the vertical axis through (AX, AY), m")
        ->expected(2)->type_name("AX AY");
    c->add_option("--planner", f->planner,
                  "RRTConnect (default), RRTstar, BITstar, PRMstar, LazyPRMstar, KPIECE1, BKPIECE1")
        ->type_name("NAME");
    c->add_option("--time-limit", f->time_limit, "planning time limit, s, in (0, 3600] (default 1)")->type_name("S");
    c->add_option("--seed", f->seed, "random seed, 0 .. 2^64-1 (default 1)")->type_name("N");
    c->add_option("--max-step", f->max_step, "motion resolution, m, in [1e-4, 1] (default 0.01)")->type_name("M");
    c->add_option("--escape", f->escape,
                  "a colliding start may escape by a move of at most M metres, in [0, 0.5] (default 0: no)")
        ->type_name("M");
    c->add_option("--goal-samples", f->goal_samples,
                  "valid IK goals kept, 1..1000 (default " + f->goal_samples + ")")->type_name("N");
    c->add_option("--goal-attempts", f->goal_attempts,
                  "IK solves at most, 1..1e5 (default " + f->goal_attempts + ")")->type_name("N");
    c->add_flag("--no-simplify", f->no_simplify, "keep the planner's path (no shortcuts, no smoothing)");
    c->add_flag("--lazy-goals", f->lazy_goals,
                "sample IK goals in a thread while planning (not reproducible)");
    c->add_option("--csv", f->csv, "path CSV (default plan_path.csv; '' for none)")->type_name("FILE");
    c->add_option("--trajectory", f->trajectory,
                  "timed trajectory CSV: t, q, qd, qdd every 10 ms (default plan_trajectory.csv; '' for none)")
        ->type_name("FILE");
    c->add_option("--html", f->html, "a self-contained replay page of the timed trajectory over the scene (shelly view's)")
        ->type_name("FILE");
    c->add_option("--png", f->png, "picture of the arm along the path (default plan.png; '' for none)")
        ->type_name("PNG");
    AddUrdfFlag(c, &f->urdf);
    c->add_option("--acm", f->acm, "allowed collision matrix (default: the URDF's .acm)")->type_name("FILE");
    c->add_flag("--json", f->json, "one JSON object instead of text");
    commands->push_back({c, [f] { return RunPlan(*f); }});
  }
  {
    CLI::App* bench = app->get_subcommand("bench");
    auto f = std::make_shared<BenchPlanningFlags>();
    CLI::App* c = bench->add_subcommand(
        "planning", "the problem set: our planner against OMPL as most users set it up");
    c->footer(
        "Every problem of the set (--problems FILE, default planning/bench/problems.txt) is run\n"
        "--runs times per planner (seeds S, S+1, ...) with the time limit, by this planner and by\n"
        "the peer: SimpleSetup, the planner's defaults, DiscreteMotionValidator at OMPL's default\n"
        "resolution, the exhaustive FCL check, one collision-free IK solution as the goal.\n"
        "Prints per planner: success %, median / mean / p95 time (ms, goal sampling + planning +\n"
        "post-processing; failures at the time spent), mean path length (rad) and hand path\n"
        "length (m); every solved path is re-checked at 1 mm. Writes the runs as an OMPL\n"
        "benchmark log (--log) for 'ompl_benchmark_statistics LOG -d out.db'. Goals (RRTConnect):\n"
        "100 % success, median <= 2 ms, p95 <= 20 ms, >= 10x faster median than the peer, paths\n"
        "no longer than the peer's, no path in collision. Exit 1 if one is missed.");
    c->add_option("--problems", f->problems, "problem file (default: the committed set)")->type_name("FILE");
    c->add_option("--runs", f->runs, "runs per problem and planner, 1..1e5 (default 10)")->type_name("N");
    c->add_option("--seed", f->seed, "first seed, 0 .. 2^64-1 (default 1)")->type_name("S");
    c->add_option("--time-limit", f->time_limit, "per run, s, in (0, 3600] (default 1)")->type_name("S");
    c->add_option("--planners", f->planners, "comma-separated (default RRTConnect)")->type_name("LIST");
    c->add_option("--max-step", f->max_step, "our motion resolution, m (default 0.01)")->type_name("M");
    c->add_flag("--no-peer", f->no_peer, "skip the OMPL peer");
    c->add_option("--log", f->log, "OMPL benchmark log (default planning_bench.log; '' for none)")
        ->type_name("FILE");
    AddUrdfFlag(c, &f->urdf);
    c->add_option("--acm", f->acm, "allowed collision matrix (default: the URDF's .acm)")->type_name("FILE");
    c->add_flag("--json", f->json, "one JSON object instead of text (with the goals)");
    commands->push_back({c, [f] { return RunBenchPlanning(*f); }});
  }
}

}  // namespace shelly::cli
