// The report of `shelly bench ik`: the goals it is judged by, the text table and the JSON.
// To report a new field of IkBenchReport/SolverStats: print it in PrintReport, add it to
// ReportJson, and if it has a goal add one line to EvaluateGoals.
#pragma once

#include <nlohmann/json.hpp>
#include <ostream>
#include <string>
#include <vector>

#include "bench_goals.h"
#include "ik_benchmark.h"

namespace shelly::ik::bench {

/// One goal (see bench_goals.h).
using IkBenchGoal = shelly::bench::BenchGoal;

/// The goals of shelly in the mid-limits protocol: success >= 99.9 %, mean <= 0.1 ms, and
/// ahead of both KDL solvers in success rate and mean time (a threshold there is the KDL
/// solver's own figure). @throws std::runtime_error if a solver or protocol is missing.
std::vector<IkBenchGoal> EvaluateGoals(const IkBenchOptions& options, const IkBenchReport& report);

/// Both protocols as tables, one line per goal ("goal NAME <= T: met (M)"), and a final line
/// naming the missed goals.
void PrintReport(std::ostream& out, const IkBenchOptions& options, const IkBenchReport& report);

/// {"samples", "seed", "budget_ms", "<solver>": {samples, success_rate, mean_ms, median_ms,
/// p95_ms, converged_outside_limits, "random_seed": {the same in the random-seed protocol}},
/// "goals": [{name, met, measured, comparison, threshold}], "goals_met"}. Non-finite numbers
/// are null.
nlohmann::json ReportJson(const IkBenchOptions& options, const IkBenchReport& report);

}  // namespace shelly::ik::bench
