// `shelly bench planning`: a problem set (planning/bench/problems.txt by default), each problem
// run R times per planner with distinct seeds and a time limit, by this module's planner and by
// a peer in the same run: OMPL as most users set it up (SimpleSetup, the planner's default
// settings, DiscreteMotionValidator at OMPL's default resolution, the exhaustive FCL check as
// the state validity checker, one collision-free IK solution as the goal state,
// SimpleSetup::simplifySolution). Times are wall-clock per run, planning + post-processing
// (goal sampling and, for the peer, its IK solve included); a failed run counts at the time it
// spent. Every solved path of both is re-checked densely (no body point moves more than 1 mm
// between checks, CheckExhaustive). The runs are written as one OMPL benchmark log
// (ompl::tools::Benchmark's own writer): `ompl_benchmark_statistics LOG -d out.db` reads it.
#pragma once

#include <cstdint>
#include <functional>
#include <array>
#include <map>
#include <string>
#include <vector>

#include "bench_goals.h"
#include "planning_problems.h"
#include "shelly/planning/planner.h"

namespace shelly::planning::bench {

struct PlanningBenchOptions {
  std::string urdf_path, acm_path, problems_path;
  std::vector<PlannerType> planners{PlannerType::kRRTConnect};
  int runs = 10;              ///< per problem and planner
  std::uint64_t seed = 1;     ///< run r of a problem uses seed + r
  double time_limit_s = 1.0;  ///< per run
  double max_step_m = 0.01;   ///< our motion resolution
  double dense_step_m = 0.001;  ///< the re-check of every solved path
  bool peer = true;
  std::string log_path = "planning_bench.log";  ///< empty: none
};

struct RunRecord {
  int problem = 0, run = 0;
  bool solved = false;
  std::string status;
  double time_s = 0.0;
  double cpu_s = 0.0;  ///< CPU time of the planning thread (what the machine's load does not inflate)
  double joint_length_rad = 0.0, hand_length_m = 0.0;
  int goal_samples_tried = 0, goal_samples_valid = 0;
  int states = 0;
  bool dense_free = true;  ///< the dense re-check found no collision (solved runs)
  /// Ours only (PlanResult): the simplification's work by step.
  PlanResult::StepWork reduce_vertices, shortcut, smoothing;
  PlanResult::StepWork planner_work;  ///< ours: the planner phase's work (PlanResult::planner_work)
  bool simplify_budget_reached = false;
  /// Ours only (PlanResult::cpu, the planning thread's CPU time): goal sampling, the planner,
  /// the simplification and the final re-validation, s.
  double goal_s = 0.0, planner_s = 0.0, simplify_s = 0.0, validate_s = 0.0;
};

struct PlannerStats {
  int runs = 0, solved = 0;
  double success_rate = 0.0;
  double median_ms = 0.0, mean_ms = 0.0, p95_ms = 0.0;  ///< wall-clock
  double median_cpu_ms = 0.0, p95_cpu_ms = 0.0;        ///< the planning thread's CPU time
  double path_length = 0.0;    ///< mean joint-space length of solved paths, rad
  double hand_path_length_m = 0.0;  ///< mean hand path length of solved paths, m
  int dense_collisions = 0;    ///< solved paths the dense re-check found in collision
  /// Ours: means per solved run of RunRecord's simplification work, by step (reduceVertices,
  /// shortcuts, smoothing) {free motions, colliding motions, states checked}; runs whose
  /// simplification reached its safety-net budget (PlanOptions::simplify_time_s).
  std::array<std::array<double, 3>, 3> simplify_work{};
  int simplify_budget_reached = 0;
  /// Ours: medians over the runs of RunRecord's phases (goal, planner, simplify, validate), ms.
  std::array<double, 4> phase_median_ms{};
};

struct PlanningBenchReport {
  int problems = 0;
  std::vector<std::string> problem_names;
  std::map<std::string, std::vector<RunRecord>> ours, peer;  ///< by planner name
  std::map<std::string, PlannerStats> ours_stats, peer_stats;
  /// Over runs both solved: mean lengths of ours and the peer's (joint rad, hand m).
  std::map<std::string, std::vector<double>> paired_lengths;  ///< {ours_j, peer_j, ours_h, peer_h, n}
  std::vector<std::string> failures;  ///< "planner problem run: status message"
  double load_average = 0.0;          ///< 1-minute, at the end
  double total_s = 0.0;
  std::string log_path;
};

using PlanningProgress = std::function<void(const std::string& label, int done, int total)>;

/// @throws ProblemError, ik::ModelError, collision::CollisionError for bad input files.
PlanningBenchReport RunPlanningBenchmark(const PlanningBenchOptions& options,
                                         const PlanningProgress& progress = {});

PlannerStats Summarize(const std::vector<RunRecord>& runs);

std::vector<shelly::bench::BenchGoal> EvaluateGoals(const PlanningBenchOptions& options,
                                                    const PlanningBenchReport& report);
void PrintReport(std::ostream& out, const PlanningBenchOptions& options,
                 const PlanningBenchReport& report);
nlohmann::json ReportJson(const PlanningBenchOptions& options, const PlanningBenchReport& report);

}  // namespace shelly::planning::bench
