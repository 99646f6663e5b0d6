#include "collision_benchmark_report.h"

#include <cmath>
#include <cstdio>
#include <stdexcept>

namespace shelly::collision::bench {
namespace {

using shelly::bench::Goal;
using shelly::bench::Num;

}  // namespace

std::vector<CollisionBenchGoal> EvaluateGoals(const CollisionBenchOptions& /*options*/,
                                              const CollisionBenchReport& report) {
  std::vector<CollisionBenchGoal> goals;
  const CaseStats* scene = nullptr;
  for (const auto& c : report.cases) {
    if (c.name == "scene") scene = &c;
  }
  if (scene == nullptr) throw std::runtime_error("collision benchmark report has no 'scene' case");
  goals.push_back(Goal("scene_median_us", scene->median_us, "<=", 10.0));
  for (const auto& c : report.cases) {
    goals.push_back(Goal(c.name + "_mismatches", c.mismatches_vs_exhaustive, "==", 0.0));
  }
  for (const auto& f : report.free_cases) {
    goals.push_back(Goal("free_" + f.name + "_us", f.median_us, "<=", f.name == "scene" ? 1.0 : 2.0));
  }
  goals.push_back(Goal("precheck_mismatches", report.precheck_mismatches, "==", 0.0));
  return goals;
}

void PrintReport(std::ostream& out, const CollisionBenchOptions& options,
                 const CollisionBenchReport& report) {
  char line[256];
  std::snprintf(line, sizeof line,
                "collision benchmark: right arm, %d random configurations (seed %llu), medians "
                "in microseconds\n",
                options.samples, static_cast<unsigned long long>(options.seed));
  out << line;
  std::snprintf(line, sizeof line, "  %-11s %9s %9s %9s %10s %22s %11s %9s\n", "case", "median",
                "free", "mean", "colliding", "differs from exhaustive", "FCL median", "FCL free");
  out << line;
  for (const auto& c : report.cases) {
    std::snprintf(line, sizeof line, "  %-11s %9.2f %9.2f %9.2f %9.1f%% %22d %11.2f %9.2f\n",
                  c.name.c_str(), c.median_us, c.median_free_us, c.mean_us,
                  c.samples > 0 ? 100.0 * c.colliding / c.samples : 0.0,
                  c.mismatches_vs_exhaustive, c.median_plain_us, c.median_free_plain_us);
    out << line;
  }
  out << "free states (seeded uniform, kept when free), full check, medians in microseconds:\n";
  std::snprintf(line, sizeof line, "  %-11s %7s %11s %10s %7s %18s %22s\n", "case", "states",
                "pre-check", "FCL alone", "ratio", "decided by spheres", "differs from exhaustive");
  out << line;
  for (const auto& f : report.free_cases) {
    std::snprintf(line, sizeof line, "  %-11s %7d %11.2f %10.2f %6.1fx %17.1f%% %22d\n",
                  f.name.c_str(), f.states, f.median_us, f.median_plain_us,
                  f.median_us > 0 ? f.median_plain_us / f.median_us : 0.0,
                  f.states > 0 ? 100.0 * f.decided_by_spheres / f.states : 0.0,
                  f.mismatches_vs_exhaustive);
    out << line;
  }
  std::snprintf(line, sizeof line,
                "  pre-checked vs exhaustive over every benchmark state: %d differences\n",
                report.precheck_mismatches);
  out << line;
  std::snprintf(
      line, sizeof line,
      "  table as boxes vs as a mesh: %d differing states; OctoMap: %d cells at %.0f mm\n",
      report.primitive_vs_mesh_mismatches, report.octree_cells, options.octree_resolution * 1e3);
  out << line;
  for (const ApartProof& p : report.apart_proofs) {
    std::string joints;
    for (const auto& j : p.joints) joints += (joints.empty() ? "" : ", ") + j;
    out << "  apart-proof " << p.link_a << " / " << p.link_b << " over " << joints << ": "
        << (p.proven ? "proven, " + std::to_string(p.cells.size()) + " cells"
                     : "not proven: " + p.reason)
        << " (" << p.evaluations << " evaluations)";
    if (!p.partial.empty()) {
      std::snprintf(line, sizeof line, "; partial proof: %.1f %% of the box in %zu cells (%d evaluations)",
                    100.0 * p.partial_fraction, p.partial_cells.size(), p.partial_evaluations);
      out << line;
    }
    out << "\n";
  }
  shelly::bench::PrintGoals(out, EvaluateGoals(options, report));
}

nlohmann::json ReportJson(const CollisionBenchOptions& options,
                          const CollisionBenchReport& report) {
  nlohmann::json j;
  j["samples"] = options.samples;
  j["seed"] = options.seed;
  nlohmann::json cases = nlohmann::json::array();
  int mismatches = 0;
  for (const auto& c : report.cases) {
    j[c.name + "_us"] = Num(c.median_us);
    j[c.name + "_free_us"] = Num(c.median_free_us);
    cases.push_back({{"name", c.name},
                     {"samples", c.samples},
                     {"colliding", c.colliding},
                     {"median_us", Num(c.median_us)},
                     {"median_free_us", Num(c.median_free_us)},
                     {"mean_us", Num(c.mean_us)},
                     {"mismatches_vs_exhaustive", c.mismatches_vs_exhaustive},
                     {"median_plain_us", Num(c.median_plain_us)},
                     {"median_free_plain_us", Num(c.median_free_plain_us)}});
    mismatches += c.mismatches_vs_exhaustive;
  }
  j["cases"] = cases;
  nlohmann::json free_cases = nlohmann::json::array();
  for (const auto& f : report.free_cases) {
    j["free_" + f.name + "_us"] = Num(f.median_us);
    j["free_" + f.name + "_fcl_us"] = Num(f.median_plain_us);
    free_cases.push_back({{"name", f.name},
                          {"states", f.states},
                          {"median_us", Num(f.median_us)},
                          {"median_plain_us", Num(f.median_plain_us)},
                          {"decided_by_spheres", f.decided_by_spheres},
                          {"mismatches_vs_exhaustive", f.mismatches_vs_exhaustive}});
  }
  j["free_cases"] = free_cases;
  j["precheck_mismatches"] = report.precheck_mismatches;
  j["mismatches"] = mismatches;
  j["primitive_vs_mesh_mismatches"] = report.primitive_vs_mesh_mismatches;
  j["octree_cells"] = report.octree_cells;
  nlohmann::json proofs = nlohmann::json::array();
  for (const ApartProof& p : report.apart_proofs) {
    proofs.push_back({{"link_a", p.link_a},
                      {"link_b", p.link_b},
                      {"joints", p.joints},
                      {"proven", p.proven},
                      {"cells", p.cells.size()},
                      {"evaluations", p.evaluations},
                      {"reason", p.reason},
                      {"partial_fraction", Num(p.partial_fraction)},
                      {"partial_cells", p.partial_cells.size()},
                      {"partial_evaluations", p.partial_evaluations}});
  }
  j["apart_proofs"] = proofs;
  shelly::bench::AddGoalsJson(EvaluateGoals(options, report), &j);
  return j;
}

}  // namespace shelly::collision::bench
