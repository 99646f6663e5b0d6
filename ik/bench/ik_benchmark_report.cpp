#include "ik_benchmark_report.h"

#include <cmath>
#include <cstdio>
#include <stdexcept>

namespace shelly::ik::bench {
namespace {

using shelly::bench::Goal;
using shelly::bench::Num;

const ProtocolReport& Protocol(const IkBenchReport& report, const std::string& name) {
  for (const auto& p : report.protocols) {
    if (p.protocol == name) return p;
  }
  throw std::runtime_error("IK benchmark report has no protocol '" + name + "'");
}

const SolverStats& Solver(const ProtocolReport& protocol, const std::string& name) {
  for (const auto& s : protocol.solvers) {
    if (s.name == name) return s;
  }
  throw std::runtime_error("IK benchmark report has no solver '" + name + "' in " +
                           protocol.protocol);
}

nlohmann::json StatsJson(const SolverStats& s) {
  return {{"samples", s.samples},      {"success_rate", Num(s.success_rate)},
          {"mean_ms", Num(s.mean_ms)}, {"median_ms", Num(s.median_ms)},
          {"p95_ms", Num(s.p95_ms)},   {"converged_outside_limits", s.converged_outside_limits},
          {"reported_successes", s.reported_successes},
          {"status_mismatches", s.status_mismatches}};
}

// The goal on one protocol, names suffixed with the protocol unless it is the timed mid-limits
// one (the TRAC-IK protocol the goal was first stated on).
void ProtocolGoals(const ProtocolReport& p, std::vector<IkBenchGoal>* goals) {
  const std::string suffix = p.protocol == "mid_limits_seed" ? "" : "_" + p.protocol;
  const SolverStats& us = Solver(p, "shelly");
  const SolverStats& lma = Solver(p, "kdl_lma");
  const SolverStats& nr = Solver(p, "kdl_nr_jl");
  goals->push_back(Goal("shelly_success_rate" + suffix, us.success_rate, ">=", 0.999));
  goals->push_back(Goal("shelly_mean_ms" + suffix, us.mean_ms, "<=", 0.1));
  goals->push_back(
      Goal("shelly_success_rate_vs_kdl_lma" + suffix, us.success_rate, ">", lma.success_rate));
  goals->push_back(
      Goal("shelly_success_rate_vs_kdl_nr_jl" + suffix, us.success_rate, ">", nr.success_rate));
  goals->push_back(Goal("shelly_mean_ms_vs_kdl_lma" + suffix, us.mean_ms, "<", lma.mean_ms));
  goals->push_back(Goal("shelly_mean_ms_vs_kdl_nr_jl" + suffix, us.mean_ms, "<", nr.mean_ms));
  goals->push_back(Goal("shelly_status_mismatches" + suffix, us.status_mismatches, "==", 0));
}

}  // namespace

std::vector<IkBenchGoal> EvaluateGoals(const IkBenchOptions& /*options*/,
                                       const IkBenchReport& report) {
  std::vector<IkBenchGoal> goals;
  ProtocolGoals(Protocol(report, "mid_limits_seed"), &goals);
  // The same goal with a deterministic iteration budget (no clock), when it was run.
  for (const auto& p : report.protocols) {
    if (p.protocol == "mid_limits_seed_iterations") ProtocolGoals(p, &goals);
  }
  // A provably unreachable target is reported, without iterating, in <= 0.05 ms on average.
  if (report.unreachable.samples > 0) {
    goals.push_back(Goal("unreachable_reported", report.unreachable.unreachable, "==",
                         report.unreachable.samples));
    goals.push_back(Goal("unreachable_mean_ms", report.unreachable.mean_ms, "<=", 0.05));
  }
  return goals;
}

void PrintReport(std::ostream& out, const IkBenchOptions& options, const IkBenchReport& report) {
  char line[256];
  std::snprintf(line, sizeof line,
                "IK benchmark, %s -> %s, %d samples, seed %llu, budget %.1f ms, success: every "
                "twist component <= %g and within limits\n",
                options.root_link.c_str(), options.tip_link.c_str(), options.samples,
                static_cast<unsigned long long>(options.seed), options.budget_s * 1e3,
                options.success_tolerance);
  out << line;
  for (const auto& pr : report.protocols) {
    std::snprintf(line, sizeof line, "\n%s (%s %g)\n  %-10s %9s %10s %10s %10s %15s %9s %11s\n",
                  pr.protocol.c_str(), pr.max_iterations > 0 ? "no clock, max iterations" : "budget ms",
                  pr.max_iterations > 0 ? pr.max_iterations : pr.budget_s * 1e3, "solver",
                  "success", "mean ms", "median ms", "p95 ms", "outside limits", "reported",
                  "mismatches");
    out << line;
    for (const auto& s : pr.solvers) {
      std::snprintf(line, sizeof line, "  %-10s %8.2f%% %10.4f %10.4f %10.4f %15d %9d %11d\n",
                    s.name.c_str(), 100.0 * s.success_rate, s.mean_ms, s.median_ms, s.p95_ms,
                    s.converged_outside_limits, s.reported_successes, s.status_mismatches);
      out << line;
      if (!s.statuses.empty()) {
        out << "  " << s.name << " statuses:";
        for (const auto& [status, count] : s.statuses) out << " " << status << " " << count;
        out << "\n";
      }
    }
  }
  out << "  (reported: the solver said solved; mismatches: its status disagrees with KDL's FK of "
         "its answer)\n";
  const UnreachableStats& u = report.unreachable;
  if (u.samples > 0) {
    std::snprintf(line, sizeof line,
                  "\nprovably unreachable targets (shelly): %d of %d reported unreachable, %ld "
                  "iterations, mean %.4f ms, max %.4f ms\n",
                  u.unreachable, u.samples, u.iterations, u.mean_ms, u.max_ms);
    out << line;
  }
  out << "\n";
  shelly::bench::PrintGoals(out, EvaluateGoals(options, report));
}

nlohmann::json ReportJson(const IkBenchOptions& options, const IkBenchReport& report) {
  nlohmann::json j;
  j["samples"] = options.samples;
  j["seed"] = options.seed;
  j["budget_ms"] = Num(options.budget_s * 1e3);
  const ProtocolReport& mid = Protocol(report, "mid_limits_seed");
  for (const auto& s : mid.solvers) {
    j[s.name] = StatsJson(s);
    for (const auto& p : report.protocols) {
      if (p.protocol != mid.protocol) j[s.name][p.protocol] = StatsJson(Solver(p, s.name));
    }
    if (!s.statuses.empty()) j[s.name]["statuses"] = s.statuses;
  }
  for (const auto& p : report.protocols) {
    if (p.max_iterations > 0) j["deterministic_max_iterations"] = p.max_iterations;
  }
  const UnreachableStats& u = report.unreachable;
  j["unreachable"] = {{"samples", u.samples},
                      {"unreachable", u.unreachable},
                      {"iterations", u.iterations},
                      {"mean_ms", Num(u.mean_ms)},
                      {"max_ms", Num(u.max_ms)}};
  shelly::bench::AddGoalsJson(EvaluateGoals(options, report), &j);
  return j;
}

}  // namespace shelly::ik::bench
