#include "ik_benchmark_report.h"

#include <cmath>
#include <cstdio>
#include <stdexcept>

namespace shelly::ik::bench {
namespace {

IkBenchGoal Goal(const std::string& name, double measured, const std::string& comparison,
                 double threshold) {
  bool met = false;
  if (std::isfinite(measured)) {
    if (comparison == "<=") met = measured <= threshold;
    if (comparison == "<") met = measured < threshold;
    if (comparison == ">=") met = measured >= threshold;
    if (comparison == ">") met = measured > threshold;
    if (comparison == "==") met = measured == threshold;
  }
  return {name, met, measured, comparison, threshold};
}

nlohmann::json Num(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(); }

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
          {"p95_ms", Num(s.p95_ms)},   {"converged_outside_limits", s.converged_outside_limits}};
}

}  // namespace

std::vector<IkBenchGoal> EvaluateGoals(const IkBenchOptions& /*options*/,
                                       const IkBenchReport& report) {
  const ProtocolReport& mid = Protocol(report, "mid_limits_seed");
  const SolverStats& us = Solver(mid, "shelly");
  const SolverStats& lma = Solver(mid, "kdl_lma");
  const SolverStats& nr = Solver(mid, "kdl_nr_jl");
  return {Goal("shelly_success_rate", us.success_rate, ">=", 0.999),
          Goal("shelly_mean_ms", us.mean_ms, "<=", 0.1),
          Goal("shelly_success_rate_vs_kdl_lma", us.success_rate, ">", lma.success_rate),
          Goal("shelly_success_rate_vs_kdl_nr_jl", us.success_rate, ">", nr.success_rate),
          Goal("shelly_mean_ms_vs_kdl_lma", us.mean_ms, "<", lma.mean_ms),
          Goal("shelly_mean_ms_vs_kdl_nr_jl", us.mean_ms, "<", nr.mean_ms)};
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
    std::snprintf(line, sizeof line, "\n%s\n  %-10s %9s %10s %10s %10s %16s\n", pr.protocol.c_str(),
                  "solver", "success", "mean ms", "median ms", "p95 ms", "outside limits");
    out << line;
    for (const auto& s : pr.solvers) {
      std::snprintf(line, sizeof line, "  %-10s %8.2f%% %10.4f %10.4f %10.4f %16d\n",
                    s.name.c_str(), 100.0 * s.success_rate, s.mean_ms, s.median_ms, s.p95_ms,
                    s.converged_outside_limits);
      out << line;
    }
  }
  out << "\n";
  std::string missed;
  const auto goals = EvaluateGoals(options, report);
  for (const auto& g : goals) {
    std::snprintf(line, sizeof line, "goal %s %s %.6g: %s (%.6g)\n", g.name.c_str(),
                  g.comparison.c_str(), g.threshold, g.met ? "met" : "MISSED", g.measured);
    out << line;
    if (!g.met) missed += (missed.empty() ? "" : ", ") + g.name;
  }
  if (missed.empty()) {
    out << "all " << goals.size() << " goals met\n";
  } else {
    out << "goals MISSED: " << missed << "\n";
  }
}

nlohmann::json ReportJson(const IkBenchOptions& options, const IkBenchReport& report) {
  nlohmann::json j;
  j["samples"] = options.samples;
  j["seed"] = options.seed;
  j["budget_ms"] = Num(options.budget_s * 1e3);
  const ProtocolReport& mid = Protocol(report, "mid_limits_seed");
  const ProtocolReport& random = Protocol(report, "random_seed");
  for (const auto& s : mid.solvers) {
    j[s.name] = StatsJson(s);
    j[s.name]["random_seed"] = StatsJson(Solver(random, s.name));
  }
  nlohmann::json goals = nlohmann::json::array();
  bool all = true;
  for (const auto& g : EvaluateGoals(options, report)) {
    goals.push_back({{"name", g.name},
                     {"met", g.met},
                     {"measured", Num(g.measured)},
                     {"comparison", g.comparison},
                     {"threshold", Num(g.threshold)}});
    all = all && g.met;
  }
  j["goals"] = goals;
  j["goals_met"] = all;
  return j;
}

}  // namespace shelly::ik::bench
