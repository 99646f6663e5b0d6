#include "planning_benchmark.h"

#include <ompl/base/spaces/RealVectorStateSpace.h>
#include <ompl/geometric/SimpleSetup.h>
#include <ompl/tools/benchmark/Benchmark.h>
#include <ompl/tools/benchmark/MachineSpecs.h>
#include <ompl/util/Time.h>

#include <time.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <memory>

#include "planner_internal.h"
#include "shelly/collision/allowed_collision_matrix.h"
#include "shelly/collision/robot_geometry.h"
#include "shelly/ik/lm_ik.h"
#include "shelly/ik/random.h"

namespace ob = ompl::base;
namespace og = ompl::geometric;

namespace shelly::planning::bench {
namespace {

using Clock = std::chrono::steady_clock;
using shelly::bench::Num;
using shelly::bench::Printf;

double Seconds(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double>(b - a).count();
}

double ThreadCpuSeconds() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

double Percentile(std::vector<double> v, double p) {
  if (v.empty()) return std::nan("");
  std::sort(v.begin(), v.end());
  // Nearest rank.
  const auto k = static_cast<size_t>(std::ceil(p * static_cast<double>(v.size())));
  return v[std::min(v.size() - 1, k == 0 ? 0 : k - 1)];
}

// The peer: OMPL as most users set it up.
RunRecord RunPeer(const collision::CollisionChecker& checker, const Eigen::VectorXd& q_start,
                  const Goal& goal, PlannerType type, double time_limit_s, std::uint64_t seed,
                  double dense_step_m) {
  RunRecord rec;
  const auto t0 = Clock::now();
  const double cpu0 = ThreadCpuSeconds();
  const ik::KinematicChain& chain = checker.chain();
  const int n = chain.num_joints();
  internal::SeedOmpl(seed);
  auto ctx = std::make_shared<collision::CollisionChecker::Context>(checker.MakeContext());
  og::SimpleSetup ss(internal::MakeJointSpace(chain));
  ss.setStateValidityChecker([&checker, ctx, n](const ob::State* s) {
    return !checker.Check(internal::AsVector(s, n), ctx.get()).in_collision;
  });
  ss.setPlanner(internal::MakePlanner(type, ss.getSpaceInformation()));
  // One IK solution as the goal (the first converged one that is free, as MoveIt's IK with a
  // validity callback returns it; OMPL's IK-free defaults would need a goal state).
  Eigen::VectorXd q_goal;
  if (goal.type == GoalType::kConfiguration) {
    q_goal = goal.q;
  } else {
    ik::IkOptions o;  // the IK's defaults: 5 ms budget
    o.random_seed = seed;
    ik::LmIkSolver solver(chain, o);
    ik::SplitMix64 rng(seed ^ 0x9ee4ULL);
    Eigen::VectorXd s = q_start;
    for (int k = 0; k < 40 && q_goal.size() == 0; ++k) {
      if (k > 0) rng.FillWithin(chain.lower_limits(), chain.upper_limits(), &s);
      Eigen::Isometry3d X = goal.X_RT;
      if (goal.type == GoalType::kPoseFreeYaw) X = FreeYawTarget(goal, rng.Uniform(goal.yaw_min_rad, goal.yaw_max_rad));
      ++rec.goal_samples_tried;
      const ik::IkResult r = solver.Solve(ik::IkTarget::Pose6D(X), s);
      if (r.converged() && !checker.Check(r.q, ctx.get()).in_collision) q_goal = r.q;
    }
  }
  if (q_goal.size() == 0) {
    rec.status = "no_valid_goal";
    rec.time_s = Seconds(t0, Clock::now());
    rec.cpu_s = ThreadCpuSeconds() - cpu0;
    return rec;
  }
  rec.goal_samples_valid = 1;
  ob::ScopedState<> start(ss.getStateSpace()), goal_state(ss.getStateSpace());
  internal::AsVector(start.get(), n) = q_start;
  internal::AsVector(goal_state.get(), n) = q_goal;
  ss.setStartAndGoalStates(start, goal_state);
  const double remaining = time_limit_s - Seconds(t0, Clock::now());
  ob::PlannerStatus status = ob::PlannerStatus::TIMEOUT;
  if (remaining > 0) status = ss.solve(remaining);
  if (status == ob::PlannerStatus::EXACT_SOLUTION) {
    ss.simplifySolution();
    rec.solved = true;
  }
  rec.time_s = Seconds(t0, Clock::now());
  rec.cpu_s = ThreadCpuSeconds() - cpu0;
  rec.status = rec.solved ? "solved" : status.asString();
  if (rec.solved) {
    const og::PathGeometric& path = ss.getSolutionPath();
    std::vector<Eigen::VectorXd> p;
    for (size_t i = 0; i < path.getStateCount(); ++i) p.emplace_back(internal::AsVector(path.getState(i), n));
    rec.states = static_cast<int>(p.size());
    rec.joint_length_rad = JointPathLength(p);
    rec.hand_length_m = HandPathLength(chain, p);
    rec.dense_free = DenseCheck(checker, p, dense_step_m) < 0;
  }
  return rec;
}

// Fills ompl::tools::Benchmark's experiment and lets it write its own log format.
class LogWriter : public ompl::tools::Benchmark {
 public:
  LogWriter(og::SimpleSetup& setup, const std::string& name) : Benchmark(setup, name) {}
  ompl::tools::Benchmark::CompleteExperiment& experiment() { return exp_; }
};

void WriteLog(const PlanningBenchOptions& options, const PlanningBenchReport& report,
              const ik::KinematicChain& chain, ompl::time::point start, double total_s) {
  og::SimpleSetup ss(internal::MakeJointSpace(chain));
  LogWriter writer(ss, "shelly planning: " + options.problems_path);
  auto& exp = writer.experiment();
  exp.name = "shelly_planning";
  exp.maxTime = options.time_limit_s;
  exp.maxMem = 4096;
  exp.runCount = static_cast<unsigned>(options.runs * report.problems);
  exp.startTime = start;
  exp.totalDuration = total_s;
  exp.setupInfo = "problems " + options.problems_path + "; motion resolution " +
                  std::to_string(options.max_step_m) + " m (peer: DiscreteMotionValidator default)";
  exp.seed = static_cast<std::uint_fast32_t>(options.seed & 0xffffffffULL);
  exp.host = ompl::machine::getHostname();
  exp.cpuInfo = ompl::machine::getCPUInfo();
  exp.parameters["problems INTEGER"] = std::to_string(report.problems);
  exp.parameters["runs_per_problem INTEGER"] = std::to_string(options.runs);
  auto add = [&](const std::string& name, const std::vector<RunRecord>& runs) {
    ompl::tools::Benchmark::PlannerExperiment pe;
    pe.name = name;
    pe.common["motion resolution REAL"] = std::to_string(options.max_step_m);
    for (const RunRecord& r : runs) {
      ompl::tools::Benchmark::RunProperties p;
      char buf[64];
      std::snprintf(buf, sizeof buf, "%.9g", r.time_s);
      p["time REAL"] = buf;
      std::snprintf(buf, sizeof buf, "%.9g", r.cpu_s);
      p["cpu time REAL"] = buf;
      p["solved BOOLEAN"] = r.solved ? "1" : "0";
      p["problem INTEGER"] = std::to_string(r.problem);
      p["goal samples tried INTEGER"] = std::to_string(r.goal_samples_tried);
      p["goal samples valid INTEGER"] = std::to_string(r.goal_samples_valid);
      if (r.solved) {
        std::snprintf(buf, sizeof buf, "%.9g", r.joint_length_rad);
        p["length REAL"] = buf;
        std::snprintf(buf, sizeof buf, "%.9g", r.hand_length_m);
        p["hand length REAL"] = buf;
        p["solution states INTEGER"] = std::to_string(r.states);
        p["dense check free BOOLEAN"] = r.dense_free ? "1" : "0";
      }
      pe.runs.push_back(p);
    }
    exp.planners.push_back(pe);
  };
  for (const auto& [name, runs] : report.ours) add("shelly_" + name, runs);
  for (const auto& [name, runs] : report.peer) add("peer_" + name, runs);
  if (!writer.saveResultsToFile(options.log_path.c_str())) {
    throw ProblemError("cannot write the benchmark log '" + options.log_path + "'");
  }
}

}  // namespace

PlannerStats Summarize(const std::vector<RunRecord>& runs) {
  PlannerStats s;
  s.runs = static_cast<int>(runs.size());
  std::vector<double> ms, cpu;
  std::array<std::vector<double>, 4> phases;
  double jl = 0, hl = 0;
  for (const RunRecord& r : runs) {
    ms.push_back(r.time_s * 1e3);
    phases[0].push_back(r.goal_s * 1e3);
    phases[1].push_back(r.planner_s * 1e3);
    phases[2].push_back(r.simplify_s * 1e3);
    phases[3].push_back(r.validate_s * 1e3);
    cpu.push_back(r.cpu_s * 1e3);
    if (r.solved) {
      ++s.solved;
      jl += r.joint_length_rad;
      hl += r.hand_length_m;
      if (!r.dense_free) ++s.dense_collisions;
      const PlanResult::StepWork* work[3] = {&r.reduce_vertices, &r.shortcut, &r.smoothing};
      for (int k = 0; k < 3; ++k) {
        s.simplify_work[k][0] += work[k]->motions_free;
        s.simplify_work[k][1] += work[k]->motions_colliding;
        s.simplify_work[k][2] += static_cast<double>(work[k]->states_checked);
      }
      if (r.simplify_budget_reached) ++s.simplify_budget_reached;
    }
  }
  s.success_rate = s.runs > 0 ? static_cast<double>(s.solved) / s.runs : 0.0;
  s.median_ms = Percentile(ms, 0.5);
  s.p95_ms = Percentile(ms, 0.95);
  s.median_cpu_ms = Percentile(cpu, 0.5);
  s.p95_cpu_ms = Percentile(cpu, 0.95);
  for (int k = 0; k < 4; ++k) s.phase_median_ms[k] = Percentile(phases[k], 0.5);
  double sum = 0;
  for (double v : ms) sum += v;
  s.mean_ms = ms.empty() ? std::nan("") : sum / static_cast<double>(ms.size());
  if (s.solved > 0) {
    for (auto& step : s.simplify_work) {
      for (double& v : step) v /= s.solved;
    }
  }
  s.path_length = s.solved > 0 ? jl / s.solved : std::nan("");
  s.hand_path_length_m = s.solved > 0 ? hl / s.solved : std::nan("");
  return s;
}

PlanningBenchReport RunPlanningBenchmark(const PlanningBenchOptions& options,
                                         const PlanningProgress& progress) {
  const auto t0 = Clock::now();
  const ompl::time::point ompl_start = ompl::time::now();
  internal::SilenceOmpl();
  PlanningBenchReport report;
  const ik::RobotModel model = ik::RobotModel::FromUrdfFile(options.urdf_path);
  const auto geometry =
      std::make_shared<const collision::RobotGeometry>(collision::RobotGeometry::Load(model));
  const collision::AllowedCollisionMatrix acm =
      collision::AllowedCollisionMatrix::Load(options.acm_path, &model);
  const ik::KinematicChain chain(model, "base_link", "grabPositionHandR");
  const ProblemSet set = ReadProblemSet(options.problems_path, chain.num_joints());
  report.problems = static_cast<int>(set.problems.size());
  const int total = report.problems * options.runs * static_cast<int>(options.planners.size()) *
                    (options.peer ? 2 : 1);
  int done = 0;
  for (int pi = 0; pi < report.problems; ++pi) {
    const ProblemSpec& problem = set.problems[pi];
    report.problem_names.push_back(problem.name);
    collision::World world;
    BuildWorld(set.scene(problem.scene), &world);
    // Ours checks with the sphere pre-check in front of FCL; the peer with FCL alone (its
    // AABB cull, then every remaining pair to FCL's narrowphase): the same answers, slower.
    const collision::CollisionChecker checker(model, geometry, acm, &world);
    collision::CheckerOptions fcl_only;
    fcl_only.sphere_precheck = false;
    const collision::CollisionChecker peer_checker(model, geometry, acm, &world, fcl_only);
    const Eigen::VectorXd q_start = ResolveStart(set, problem, checker);
    Planner planner(checker);
    for (const PlannerType type : options.planners) {
      const std::string name = ToString(type);
      for (int run = 0; run < options.runs; ++run) {
        const std::uint64_t seed = options.seed + static_cast<std::uint64_t>(run);
        PlanOptions po;
        po.planner = type;
        po.time_limit_s = options.time_limit_s;
        po.seed = seed;
        po.max_step_m = options.max_step_m;
        const double cpu0 = ThreadCpuSeconds();
        const PlanResult r = planner.Plan(q_start, problem.goal, po);
        const double cpu_s = ThreadCpuSeconds() - cpu0;
        RunRecord rec;
        rec.cpu_s = cpu_s;
        rec.problem = pi;
        rec.run = run;
        rec.solved = r.status == PlanStatus::kSolved;
        rec.status = ToString(r.status);
        rec.time_s = r.total_time_s;
        rec.joint_length_rad = r.joint_path_length_rad;
        rec.hand_length_m = r.hand_path_length_m;
        rec.goal_samples_tried = r.goal_samples_tried;
        rec.goal_samples_valid = r.goal_samples_valid;
        rec.states = static_cast<int>(r.path.size());
        rec.reduce_vertices = r.reduce_vertices;
        rec.shortcut = r.shortcut;
        rec.smoothing = r.smoothing;
        rec.planner_work = r.planner_work;
        rec.simplify_budget_reached = r.simplify_budget_reached;
        rec.goal_s = r.cpu.goal_s;
        rec.planner_s = r.cpu.planner_s;
        rec.simplify_s = r.cpu.simplify_s;
        rec.validate_s = r.cpu.validate_s;
        if (rec.solved) {
          rec.dense_free = DenseCheck(checker, r.path, options.dense_step_m) < 0 &&
                           planner.Satisfies(problem.goal, r.path.back());
        } else {
          report.failures.push_back("shelly " + name + " " + problem.name + " run " +
                                    std::to_string(run) + ": " + rec.status + " " + r.message);
        }
        report.ours[name].push_back(rec);
        if (progress) progress(name + " " + problem.name, ++done, total);
        if (!options.peer) continue;
        RunRecord peer = RunPeer(peer_checker, q_start, problem.goal, type, options.time_limit_s, seed,
                                 options.dense_step_m);
        peer.problem = pi;
        peer.run = run;
        if (!peer.solved) {
          report.failures.push_back("peer " + name + " " + problem.name + " run " +
                                    std::to_string(run) + ": " + peer.status);
        }
        report.peer[name].push_back(peer);
        if (progress) progress("peer " + name + " " + problem.name, ++done, total);
      }
    }
  }
  for (const auto& [name, runs] : report.ours) report.ours_stats[name] = Summarize(runs);
  for (const auto& [name, runs] : report.peer) report.peer_stats[name] = Summarize(runs);
  for (const auto& [name, runs] : report.ours) {
    auto it = report.peer.find(name);
    if (it == report.peer.end()) continue;
    double oj = 0, pj = 0, oh = 0, ph = 0;
    int k = 0;
    for (size_t i = 0; i < runs.size() && i < it->second.size(); ++i) {
      if (!runs[i].solved || !it->second[i].solved) continue;
      oj += runs[i].joint_length_rad;
      pj += it->second[i].joint_length_rad;
      oh += runs[i].hand_length_m;
      ph += it->second[i].hand_length_m;
      ++k;
    }
    const double d = k > 0 ? k : std::nan("");
    report.paired_lengths[name] = {oj / d, pj / d, oh / d, ph / d, static_cast<double>(k)};
  }
  report.total_s = Seconds(t0, Clock::now());
  {
    std::ifstream la("/proc/loadavg");
    la >> report.load_average;
  }
  report.log_path = options.log_path;
  if (!options.log_path.empty()) WriteLog(options, report, chain, ompl_start, report.total_s);
  return report;
}

std::vector<shelly::bench::BenchGoal> EvaluateGoals(const PlanningBenchOptions& /*options*/,
                                                    const PlanningBenchReport& report) {
  using shelly::bench::Goal;
  std::vector<shelly::bench::BenchGoal> goals;
  for (const auto& [name, s] : report.ours_stats) {
    goals.push_back(Goal(name + "_dense_collisions", s.dense_collisions, "==", 0));
  }
  const auto it = report.ours_stats.find("RRTConnect");
  if (it == report.ours_stats.end()) return goals;
  const PlannerStats& s = it->second;
  goals.push_back(Goal("RRTConnect_success_rate", s.success_rate, ">=", 1.0));
  goals.push_back(Goal("RRTConnect_median_ms", s.median_ms, "<=", 2.0));
  goals.push_back(Goal("RRTConnect_p95_ms", s.p95_ms, "<=", 20.0));
  const auto p = report.peer_stats.find("RRTConnect");
  if (p != report.peer_stats.end()) {
    goals.push_back(Goal("RRTConnect_peer_median_over_ours", p->second.median_ms / s.median_ms, ">=", 10.0));
    const auto& l = report.paired_lengths.at("RRTConnect");
    goals.push_back(Goal("RRTConnect_joint_length_over_peer", l[0] / l[1], "<=", 1.0));
    goals.push_back(Goal("RRTConnect_hand_length_over_peer", l[2] / l[3], "<=", 1.0));
  }
  return goals;
}

void PrintReport(std::ostream& out, const PlanningBenchOptions& options,
                 const PlanningBenchReport& report) {
  Printf(out,
         "planning benchmark: %d problems (%s) x %d runs (seeds %llu..), time limit %.3g s, "
         "motion resolution %.3g m\n",
         report.problems, options.problems_path.c_str(), options.runs,
         static_cast<unsigned long long>(options.seed), options.time_limit_s, options.max_step_m);
  Printf(out, "  %-12s %-7s %8s %9s %9s %9s %9s %9s %10s %9s %6s\n", "planner", "who", "success",
         "median ms", "mean ms", "p95 ms", "cpu med", "cpu p95", "length rad", "hand m", "dense");
  auto row = [&](const std::string& name, const char* who, const PlannerStats& s) {
    Printf(out, "  %-12s %-7s %7.1f%% %9.3f %9.3f %9.3f %9.3f %9.3f %10.3f %9.3f %6d\n",
           name.c_str(), who, 100 * s.success_rate, s.median_ms, s.mean_ms, s.p95_ms,
           s.median_cpu_ms, s.p95_cpu_ms, s.path_length, s.hand_path_length_m, s.dense_collisions);
  };
  for (const auto& [name, s] : report.ours_stats) {
    row(name, "shelly", s);
    const auto& w = s.simplify_work;
    Printf(out,
           "  %-12s shelly's simplification per solved run (motions free + colliding, states "
           "checked): reduceVertices %.1f + %.1f, %.0f; shortcuts %.1f + %.1f, %.0f; smoothing "
           "%.1f + %.1f, %.0f; runs cut by its time budget %d\n",
           name.c_str(), w[0][0], w[0][1], w[0][2], w[1][0], w[1][1], w[1][2], w[2][0], w[2][1],
           w[2][2], s.simplify_budget_reached);
    const auto& ph = s.phase_median_ms;
    Printf(out,
           "  %-12s shelly's phases, median CPU ms: goal sampling %.3f, planner %.3f, "
           "simplification %.3f, re-validation %.3f\n",
           name.c_str(), ph[0], ph[1], ph[2], ph[3]);
    const auto p = report.peer_stats.find(name);
    if (p != report.peer_stats.end()) {
      row(name, "peer", p->second);
      const auto& l = report.paired_lengths.at(name);
      Printf(out,
             "  %-12s runs both solved: %d; mean length shelly %.3f rad / %.3f m, peer %.3f "
             "rad / %.3f m; peer median / ours %.1fx\n",
             name.c_str(), static_cast<int>(l[4]), l[0], l[2], l[1], l[3],
             p->second.median_ms / s.median_ms);
    }
  }
  // Per problem: which problems make the median and the p95 (CPU, the fair column under load).
  for (const auto& [name, runs] : report.ours) {
    const auto p = report.peer.find(name);
    Printf(out, "  %-12s per problem, median CPU ms (shelly: total = goal + planner + simplification + "
           "re-validation; max; planner / simplification states checked; peer):\n", name.c_str());
    for (int pi = 0; pi < report.problems; ++pi) {
      std::vector<double> cpu, ph[4], states, planner_states, peer_cpu;
      for (const RunRecord& r : runs) {
        if (r.problem != pi) continue;
        cpu.push_back(r.cpu_s * 1e3);
        ph[0].push_back(r.goal_s * 1e3);
        ph[1].push_back(r.planner_s * 1e3);
        ph[2].push_back(r.simplify_s * 1e3);
        ph[3].push_back(r.validate_s * 1e3);
        states.push_back(static_cast<double>(r.reduce_vertices.states_checked + r.shortcut.states_checked +
                                             r.smoothing.states_checked));
        planner_states.push_back(static_cast<double>(r.planner_work.states_checked));
      }
      if (p != report.peer.end()) {
        for (const RunRecord& r : p->second) {
          if (r.problem == pi) peer_cpu.push_back(r.cpu_s * 1e3);
        }
      }
      if (cpu.empty()) continue;
      Printf(out, "    %-22s %8.3f = %6.3f + %6.3f + %7.3f + %6.3f; max %8.3f; %6.0f / %6.0f; peer %8.3f\n",
             report.problem_names[pi].c_str(), Percentile(cpu, 0.5), Percentile(ph[0], 0.5),
             Percentile(ph[1], 0.5), Percentile(ph[2], 0.5), Percentile(ph[3], 0.5),
             Percentile(cpu, 1.0), Percentile(planner_states, 0.5), Percentile(states, 0.5),
             peer_cpu.empty() ? std::nan("") : Percentile(peer_cpu, 0.5));
    }
  }
  out << "  (times: goal sampling + planning + post-processing, wall-clock, failures at the time "
         "spent; cpu: the planning thread's CPU time; dense: solved paths in collision at 1 mm)\n";
  for (size_t i = 0; i < report.failures.size() && i < 20; ++i) out << "  failed: " << report.failures[i] << "\n";
  if (report.failures.size() > 20) out << "  ... " << report.failures.size() - 20 << " more failures\n";
  Printf(out, "  total %.1f s, load average %.2f; OMPL log: %s\n", report.total_s,
         report.load_average, report.log_path.empty() ? "(none)" : report.log_path.c_str());
  shelly::bench::PrintGoals(out, EvaluateGoals(options, report));
}

nlohmann::json ReportJson(const PlanningBenchOptions& options, const PlanningBenchReport& report) {
  auto stats = [](const PlannerStats& s) {
    return nlohmann::json{{"success_rate", Num(s.success_rate)}, {"median_ms", Num(s.median_ms)},
                          {"mean_ms", Num(s.mean_ms)},           {"p95_ms", Num(s.p95_ms)},
                          {"median_cpu_ms", Num(s.median_cpu_ms)},
                          {"p95_cpu_ms", Num(s.p95_cpu_ms)},
                          {"path_length", Num(s.path_length)},
                          {"hand_path_length_m", Num(s.hand_path_length_m)},
                          {"runs", s.runs},
                          {"dense_collisions", s.dense_collisions}};
  };
  auto simplification = [](const PlannerStats& s) {
    nlohmann::json j{{"runs_cut_by_budget", s.simplify_budget_reached}};
    const char* names[3] = {"reduce_vertices", "shortcut", "smoothing"};
    for (int k = 0; k < 3; ++k) {
      j[names[k]] = {{"motions_free", Num(s.simplify_work[k][0])},
                     {"motions_colliding", Num(s.simplify_work[k][1])},
                     {"states_checked", Num(s.simplify_work[k][2])}};
    }
    return j;
  };
  nlohmann::json j;
  j["log"] = report.log_path;
  j["problems"] = report.problems;
  j["runs"] = options.runs;
  j["time_limit_s"] = options.time_limit_s;
  j["load_average"] = Num(report.load_average);
  j["planners"] = nlohmann::json::object();
  for (const auto& [name, s] : report.ours_stats) {
    j["planners"][name] = stats(s);
    j["planners"][name]["simplification"] = simplification(s);
    j["planners"][name]["phase_median_cpu_ms"] = {{"goal_sampling", Num(s.phase_median_ms[0])},
                                                  {"planner", Num(s.phase_median_ms[1])},
                                                  {"simplification", Num(s.phase_median_ms[2])},
                                                  {"revalidation", Num(s.phase_median_ms[3])}};
  }
  j["peer"] = nlohmann::json::object();
  for (const auto& [name, s] : report.peer_stats) j["peer"][name] = stats(s);
  j["failures"] = report.failures;
  shelly::bench::AddGoalsJson(EvaluateGoals(options, report), &j);
  return j;
}

}  // namespace shelly::planning::bench
