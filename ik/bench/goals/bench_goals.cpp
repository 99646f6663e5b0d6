#include "bench_goals.h"

#include <cmath>
#include <cstdarg>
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

namespace {

std::string VFormat(const char* format, va_list args) {
  va_list again;
  va_copy(again, args);
  const int n = std::vsnprintf(nullptr, 0, format, args);
  std::string text;
  if (n > 0) {
    text.resize(static_cast<size_t>(n) + 1);
    std::vsnprintf(text.data(), text.size(), format, again);
    text.pop_back();  // the terminating NUL
  }
  va_end(again);
  return text;
}

}  // namespace

std::string Format(const char* format, ...) {
  va_list args;
  va_start(args, format);
  std::string text = VFormat(format, args);
  va_end(args);
  return text;
}

void Printf(std::ostream& out, const char* format, ...) {
  va_list args;
  va_start(args, format);
  out << VFormat(format, args);
  va_end(args);
}

std::string GoalLine(const BenchGoal& g) {
  return Format("goal %s %s %.6g: %s (%.6g)", g.name.c_str(), g.comparison.c_str(), g.threshold,
                g.met ? "met" : "MISSED", g.measured);
}

nlohmann::json Num(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(); }

void PrintGoals(std::ostream& out, const std::vector<BenchGoal>& goals) {
  std::string missed;
  for (const auto& g : goals) {
    out << GoalLine(g) << "\n";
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
