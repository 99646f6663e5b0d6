// The goals a benchmark is judged by, shared by `shelly bench ik|collision|perception`: one
// goal is `measured comparison threshold`, printed as one line ("goal NAME <= T: met (M)")
// and, in JSON, as {name, met, measured, comparison, threshold}; the last line names the
// missed goals. Header and library of their own (nlohmann-json only), so every module's
// benchmark can use them without depending on another module's benchmark.
#pragma once

#include <nlohmann/json.hpp>
#include <ostream>
#include <string>
#include <vector>

namespace shelly::bench {

/// One goal (comparison is "<=", "<", ">=", ">" or "=="). A non-finite measurement never
/// meets its goal.
struct BenchGoal {
  std::string name;
  bool met = false;
  double measured = 0.0;
  std::string comparison;
  double threshold = 0.0;
};

/// Judges `measured comparison threshold`. @throws std::invalid_argument for an unknown
/// comparison.
BenchGoal Goal(const std::string& name, double measured, const std::string& comparison,
               double threshold);

/// A number for JSON: non-finite values become null.
nlohmann::json Num(double v);

/// One line per goal, then "all N goals met" or "goals MISSED: a, b".
void PrintGoals(std::ostream& out, const std::vector<BenchGoal>& goals);

/// Sets j["goals"] (an array of {name, met, measured, comparison, threshold}) and
/// j["goals_met"].
void AddGoalsJson(const std::vector<BenchGoal>& goals, nlohmann::json* j);

}  // namespace shelly::bench
