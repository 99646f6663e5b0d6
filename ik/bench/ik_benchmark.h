// The TRAC-IK protocol (trac_ik_examples/ik_tests.cpp) on one chain, with KDL's
// ChainIkSolverPos_LMA and ChainIkSolverPos_NR_JL run on the same targets in the same process.
// KDL is a peer here, never a dependency of shelly_ik. Prints nothing: progress goes to the
// caller's callback.
//
// Three protocols on the same targets: "mid_limits_seed" and "random_seed" (a wall-clock
// budget per solve, TRAC-IK's), and "mid_limits_seed_iterations" (deterministic: no clock,
// an iteration budget per solve, so the success rate does not depend on the machine's load).
// Every answer is judged by KDL's forward kinematics (not the solver's own buffers).
#pragma once

#include <cstdint>
#include <functional>
#include <map>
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
  /// >= 1. Deterministic protocol: shelly runs with max_time_s = 0 and this max_iterations;
  /// NR_JL is re-called at most this many times (one iteration a call); LMA keeps its own
  /// deterministic limit (500 iterations, KDL's default).
  int deterministic_iterations = 2000;
  /// >= 0. Provably unreachable targets timed (positions 1.05 to 2 times the chain's reach
  /// bound from its first joint, random directions and orientations, mid-limits seed).
  int unreachable_samples = 1000;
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
  /// Solves the solver reported as solved (shelly: kConverged; LMA: return code 0; NR_JL:
  /// return code >= 0 on its last call).
  int reported_successes = 0;
  /// Results whose reported status disagrees with the independent check (KDL FK of the
  /// answer): shelly: kConverged <=> every twist component within the solver's own tolerance
  /// (IkOptions default 1e-6) and every joint within limits; KDL: reported success <=> the
  /// benchmark's success (every component <= success_tolerance, within limits). LMA ignores
  /// the limits, so its "success" outside them counts here (and in converged_outside_limits).
  int status_mismatches = 0;
  /// shelly only: how many solves ended with each IkStatus (ToString names).
  std::map<std::string, int> statuses;
};

struct ProtocolReport {
  /// "mid_limits_seed", "random_seed" or "mid_limits_seed_iterations"
  std::string protocol;
  double budget_s = 0.0;   ///< wall-clock budget per solve; 0 for the deterministic protocol
  int max_iterations = 0;  ///< shelly's and NR_JL's iteration budget; 0 for the timed ones
  std::vector<SolverStats> solvers;
};

/// shelly on provably unreachable targets (default options: 5 ms budget).
struct UnreachableStats {
  int samples = 0;
  int unreachable = 0;  ///< solves that returned kUnreachable (all of them, if honest)
  long iterations = 0;  ///< LM iterations spent over all of them (0 expected)
  double mean_ms = 0.0;
  double max_ms = 0.0;
};

struct IkBenchReport {
  std::vector<ProtocolReport> protocols;  ///< in the order above
  UnreachableStats unreachable;
};

/// (protocol, solver, done, total)
using ProgressFn = std::function<void(const std::string&, const std::string&, int, int)>;

/// Runs the three protocols and the unreachable timing. @throws std::runtime_error naming the file
/// or link if the URDF cannot be read by either implementation.
IkBenchReport RunIkBenchmark(const IkBenchOptions& options, const ProgressFn& progress = {});

/// Saves a PNG: for each protocol and solver, the fraction of targets solved within a time
/// budget (log scale, 1 us to the budget). @throws std::runtime_error if it cannot be written.
void PlotIkBenchmark(const IkBenchReport& report, double budget_s, const std::string& png_path);

}  // namespace shelly::ik::bench
