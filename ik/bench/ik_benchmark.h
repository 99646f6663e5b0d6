// The TRAC-IK protocol (trac_ik_examples/ik_tests.cpp) on one chain, with KDL's
// ChainIkSolverPos_LMA and ChainIkSolverPos_NR_JL run on the same targets in the same process.
// KDL is a peer here, never a dependency of shelly_ik. Prints nothing: progress goes to the
// caller's callback.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

namespace shelly::ik::bench {

struct IkBenchOptions {
  std::string urdf_path;  ///< the URDF both KDL and shelly_ik read
  std::string root_link = "base_link";
  std::string tip_link = "grabPositionHandR";
  int samples = 10000;              ///< >= 1 configurations per protocol
  std::uint64_t seed = 1;           ///< draws the targets and the random seeds
  double budget_s = 0.005;          ///< per solve, seconds
  double success_tolerance = 1e-5;  ///< every twist component, m and rad
};

struct SolverStats {
  std::string name;  ///< "shelly", "kdl_lma", "kdl_nr_jl"
  int samples = 0;
  int successes = 0;
  int converged_outside_limits = 0;  ///< pose reached but a joint outside its limits
  double success_rate = 0.0;         ///< 0..1
  double mean_ms = 0.0;              ///< every solve, failures at what they spent
  double median_ms = 0.0;
  double p95_ms = 0.0;
  std::vector<double> success_times_ms;  ///< sorted times of the successful solves
};

struct ProtocolReport {
  std::string protocol;  ///< "mid_limits_seed" or "random_seed"
  std::vector<SolverStats> solvers;
};

struct IkBenchReport {
  std::vector<ProtocolReport> protocols;
};

/// (protocol, solver, done, total)
using ProgressFn = std::function<void(const std::string&, const std::string&, int, int)>;

/// Runs both protocols. @throws std::runtime_error naming the file or link if the URDF cannot
/// be read by either implementation.
IkBenchReport RunIkBenchmark(const IkBenchOptions& options, const ProgressFn& progress = {});

/// Saves a PNG: for each protocol and solver, the fraction of targets solved within a time
/// budget (log scale, 1 us to the budget). @throws std::runtime_error if it cannot be written.
void PlotIkBenchmark(const IkBenchReport& report, double budget_s, const std::string& png_path);

}  // namespace shelly::ik::bench
