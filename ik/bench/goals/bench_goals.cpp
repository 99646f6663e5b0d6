#include "bench_goals.h"

#include <cmath>
#include <cstdio>
#include <stdexcept>

namespace shelly::bench {

BenchGoal Goal(const std::string& name, double measured, const std::string& comparison,
               double threshold) {
  bool met = false;
  if (comparison == "<=") {
    met = measured <= threshold;
  } else if (comparison == "<") {
    met = measured < threshold;
  } else if (comparison == ">=") {
    met = measured >= threshold;
  } else if (comparison == ">") {
    met = measured > threshold;
  } else if (comparison == "==") {
    met = measured == threshold;
  } else {
    throw std::invalid_argument("goal '" + name + "': unknown comparison '" + comparison + "'");
  }
  return {name, met && std::isfinite(measured), measured, comparison, threshold};
}

nlohmann::json Num(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(); }

void PrintGoals(std::ostream& out, const std::vector<BenchGoal>& goals) {
  std::string missed;
  char line[256];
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

void AddGoalsJson(const std::vector<BenchGoal>& goals, nlohmann::json* j) {
  nlohmann::json array = nlohmann::json::array();
  bool all = true;
  for (const auto& g : goals) {
    array.push_back({{"name", g.name},
                     {"met", g.met},
                     {"measured", Num(g.measured)},
                     {"comparison", g.comparison},
                     {"threshold", Num(g.threshold)}});
    all = all && g.met;
  }
  (*j)["goals"] = array;
  (*j)["goals_met"] = all;
}

}  // namespace shelly::bench
