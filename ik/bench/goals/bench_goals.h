// The goals a benchmark is judged by, shared by `shelly bench ik|collision|perception|planning|
// grasp`: one goal is `measured comparison threshold`, printed as one line ("goal NAME <= T:
// met (M)") and, in JSON, as {name, met, measured, comparison, threshold}; the last line names
// the missed goals. Also the reports' printf-style line helper (Format, Printf). Header and
// library of their own (nlohmann-json only), so every module's benchmark can use them without
// depending on another module's benchmark.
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

/// printf-style formatting into a string of whatever length the text needs (no fixed buffer:
/// nothing is cut off). The format is checked against the arguments at compile time.
std::string Format(const char* format, ...) __attribute__((format(printf, 1, 2)));

/// Writes Format(format, ...) to `out` (a report's line carries its own '\n').
void Printf(std::ostream& out, const char* format, ...) __attribute__((format(printf, 2, 3)));

/// The goal's line without its newline: "goal NAME COMPARISON THRESHOLD: met (MEASURED)" or
/// "...: MISSED (MEASURED)", numbers as %.6g.
std::string GoalLine(const BenchGoal& goal);

/// A number for JSON: non-finite values become null.
nlohmann::json Num(double v);

/// One line per goal (GoalLine), then "all N goals met" or "goals MISSED: a, b".
void PrintGoals(std::ostream& out, const std::vector<BenchGoal>& goals);

/// Sets j["goals"] (an array of {name, met, measured, comparison, threshold}) and
/// j["goals_met"].
void AddGoalsJson(const std::vector<BenchGoal>& goals, nlohmann::json* j);

}  // namespace shelly::bench
