// `shelly`: the command line of the Shelly manipulation stack.
//
// Exit codes: 0 success; 1 an expected failure (IK did not converge, a benchmark goal
// missed); 2 usage error (unknown subcommand or option, malformed number); 3 input error
// (unreadable or invalid URDF, unknown link, invalid target).
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <opencv2/imgcodecs.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "collision_benchmark.h"
#include "ik_benchmark.h"
#include "perception_benchmark.h"
#include "shelly/collision/allowed_collision_matrix.h"
#include "shelly/collision/collision_checker.h"
#include "shelly/collision/robot_geometry.h"
#include "shelly/ik/kinematic_chain.h"
#include "shelly/ik/lm_ik.h"
#include "shelly/ik/robot_model.h"
#include "shelly/perception/fiducials.h"
#include "shelly/perception/occupancy_map.h"
#include "shelly/perception/self_filter.h"
#include "shelly/perception/tabletop.h"
#include "tabletop_sim.h"

#ifndef SHELLY_DEFAULT_URDF
#define SHELLY_DEFAULT_URDF "meshes/shelly/shelly.urdf"
#endif

namespace {

using shelly::ik::IkOptions;
using shelly::ik::IkResult;
using shelly::ik::IkStatus;
using shelly::ik::IkTarget;
using shelly::ik::KinematicChain;
using shelly::ik::LmIkSolver;
using shelly::ik::RobotModel;

constexpr int kExitOk = 0;
constexpr int kExitFailure = 1;
constexpr int kExitUsage = 2;
constexpr int kExitInput = 3;

struct UsageError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

const char* kMainHelp =
    "shelly - motion stack for the Shelly social robot\n"
    "\n"
    "usage: shelly <command> [options]\n"
    "\n"
    "commands:\n"
    "  ik          solve one IK target for a chain and print the joint values and errors\n"
    "  fk          print the tip pose of a chain at a configuration\n"
    "  check       is a configuration of a chain in collision? distance to the nearest body\n"
    "  acm         generate the allowed collision matrix by sampling (writes <urdf>.acm)\n"
    "  bench ik    the TRAC-IK protocol against KDL's LMA and NR_JL solvers\n"
    "  bench collision  median time of a full right-arm state check (self, scene, OctoMap)\n"
    "  bench perception self-filter + OctoMap time, leak rate, cup and tag errors\n"
    "  tag IMAGE   every AprilTag in an image with its id, corners and pose\n"
    "  simulate DIR  write simulated RGB-D frames of the tabletop (the layout 'map' reads)\n"
    "  map DIR     OctoMap (.bt) from a directory of RGB-D frames; prints the table and cup\n"
    "  help        this text; 'shelly <command> --help' for a command's options\n"
    "\n"
    "common options:\n"
    "  --urdf PATH       robot description (default: $SHELLY_URDF or the project's\n"
    "                    meshes/shelly/shelly.urdf)\n"
    "\n"
    "units: metres, radians, seconds. exit codes: 0 ok, 1 expected failure (no IK solution,\n"
    "benchmark goal missed), 2 usage error, 3 input error (bad URDF, link, target).\n";

const char* kIkHelp =
    "usage: shelly ik [options]\n"
    "\n"
    "target (one of; all in the chain's root frame, metres and radians):\n"
    "  --xyz X Y Z [--rpy R P Y] [--weights TX TY TZ RX RY RZ]\n"
    "        POSE6D: tip position and roll-pitch-yaw (URDF convention, R = Rz(Y)Ry(P)Rx(R));\n"
    "        without --rpy the orientation is free (rotation weights 0). Weights in [0, 1].\n"
    "  --align AX AY AZ --to DX DY DZ\n"
    "        ALIGNAXIS: point the tool axis A (tip frame) along direction D (root frame).\n"
    "  --advance DX DY DZ --distance D\n"
    "        ADVANCEAXIS: move the tip D metres along direction D from the seed's pose.\n"
    "chain:\n"
    "  --chain right_arm|left_arm|head   (default right_arm), or --root LINK --tip LINK\n"
    "seed and solver:\n"
    "  --seed-config home|mid|Q1,Q2,...  start configuration (default home)\n"
    "  --random-seed N                   seed of the restarts (default 0)\n"
    "  --timeout S                       wall-clock budget in seconds (default 0.05)\n"
    "  --solutions N                     after a restart converges, look for N solutions\n"
    "                                    and keep the closest to the seed (default 4)\n"
    "  --json                            one JSON object instead of text\n"
    "example: shelly ik --xyz 0.30 -0.25 0.80 --rpy 0 1.5708 0\n";

const char* kFkHelp =
    "usage: shelly fk [--chain right_arm|left_arm|head | --root L --tip L] "
    "[--config home|mid|Q1,Q2,...] [--urdf PATH]\n";

const char* kBenchIkHelp =
    "usage: shelly bench ik [--samples N] [--seed S] [--budget-ms MS] [--plot PNG] [--json]\n"
    "                       [--urdf PATH]\n"
    "  N configurations drawn uniformly within the right arm's limits (seed S) -> FK -> target;\n"
    "  protocol 1 solves from the mid-limits seed, protocol 2 from independent random seeds.\n"
    "  Success: every component of the 6-D twist error <= 1e-5 (m, rad) and every joint within\n"
    "  its limits. Mean time counts failures at what they spent (the budget, 5 ms default).\n"
    "  Defaults: N 10000, S 1. --json prints {solver: {samples, success_rate, mean_ms,\n"
    "  median_ms, p95_ms, random_seed: {...}}}. --plot (default ik_bench.png) saves the\n"
    "  success rate against the time budget per solver. Exit 1 if shelly misses its goal\n"
    "  (success >= 99.9 %, mean <= 0.1 ms, ahead of both KDL solvers) in protocol 1.\n";

class Args {
 public:
  Args(int argc, char** argv, int first) {
    for (int i = first; i < argc; ++i) items_.emplace_back(argv[i]);
  }
  bool Flag(const std::string& name) {
    for (size_t i = 0; i < items_.size(); ++i) {
      if (items_[i] == name) {
        items_.erase(items_.begin() + static_cast<long>(i));
        return true;
      }
    }
    return false;
  }
  // Removes "--name v1 .. vk" and returns the values; empty if absent.
  std::vector<std::string> Option(const std::string& name, int count) {
    for (size_t i = 0; i < items_.size(); ++i) {
      if (items_[i] != name) continue;
      if (i + static_cast<size_t>(count) >= items_.size()) {
        throw UsageError(name + " needs " + std::to_string(count) + " value(s)");
      }
      std::vector<std::string> v(items_.begin() + static_cast<long>(i) + 1,
                                 items_.begin() + static_cast<long>(i) + 1 + count);
      items_.erase(items_.begin() + static_cast<long>(i),
                   items_.begin() + static_cast<long>(i) + 1 + count);
      return v;
    }
    return {};
  }
  /// Removes and returns the first argument that is not an option. @throws UsageError if none.
  std::string Positional(const std::string& what) {
    for (size_t i = 0; i < items_.size(); ++i) {
      if (items_[i].rfind("--", 0) == 0) continue;
      const std::string v = items_[i];
      items_.erase(items_.begin() + static_cast<long>(i));
      return v;
    }
    throw UsageError("missing " + what);
  }
  void ExpectEmpty() const {
    if (!items_.empty()) throw UsageError("unknown or misplaced argument '" + items_[0] + "'");
  }

 private:
  std::vector<std::string> items_;
};

// One progress line on a terminal ("  LABEL  done / total (pct %)"), ended when done; nothing
// when stderr is not a terminal (CI logs stay clean).
void ShowProgress(const char* label, int done, int total) {
  static const bool tty = isatty(STDERR_FILENO);
  if (!tty || total <= 0) return;
  std::fprintf(stderr, "\r  %s %6d / %d (%3d %%)", label, done, total, 100 * done / total);
  if (done == total) std::fprintf(stderr, "\n");
  std::fflush(stderr);
}

double ParseDouble(const std::string& s, const std::string& field) {
  char* end = nullptr;
  const double v = std::strtod(s.c_str(), &end);
  if (s.empty() || end != s.c_str() + s.size()) {
    throw UsageError(field + ": '" + s + "' is not a number");
  }
  if (!std::isfinite(v)) throw UsageError(field + ": '" + s + "' is not finite");
  return v;
}

long ParseInt(const std::string& s, const std::string& field, long min_value) {
  char* end = nullptr;
  const long v = std::strtol(s.c_str(), &end, 10);
  if (s.empty() || end != s.c_str() + s.size()) {
    throw UsageError(field + ": '" + s + "' is not an integer");
  }
  if (v < min_value) {
    throw UsageError(field + ": " + s + " is below the minimum " + std::to_string(min_value));
  }
  return v;
}

Eigen::Vector3d Parse3(const std::vector<std::string>& v, const std::string& field) {
  return Eigen::Vector3d(ParseDouble(v[0], field + "[0]"), ParseDouble(v[1], field + "[1]"),
                         ParseDouble(v[2], field + "[2]"));
}

std::string UrdfPath(Args* args) {
  const auto v = args->Option("--urdf", 1);
  if (!v.empty()) return v[0];
  if (const char* env = std::getenv("SHELLY_URDF")) return env;
  return SHELLY_DEFAULT_URDF;
}

KinematicChain ChainFromArgs(const RobotModel& model, Args* args) {
  const auto root = args->Option("--root", 1);
  const auto tip = args->Option("--tip", 1);
  const auto name = args->Option("--chain", 1);
  if (!root.empty() || !tip.empty()) {
    if (root.empty() || tip.empty() || !name.empty()) {
      throw UsageError("give --root and --tip together, or --chain");
    }
    return KinematicChain(model, root[0], tip[0]);
  }
  const std::string chain = name.empty() ? "right_arm" : name[0];
  static const std::map<std::string, std::string> tips = {{"right_arm", "grabPositionHandR"},
                                                          {"left_arm", "grabPositionHandL"},
                                                          {"head", "rgbd_optical_frame"}};
  const auto it = tips.find(chain);
  if (it == tips.end()) {
    throw UsageError("--chain '" + chain + "' is not one of right_arm, left_arm, head");
  }
  return KinematicChain(model, "base_link", it->second);
}

Eigen::VectorXd ConfigFromArg(const KinematicChain& chain, const std::string& spec,
                              const std::string& field) {
  if (spec == "home") return chain.home();
  if (spec == "mid") return chain.mid_limits();
  std::vector<double> values;
  std::stringstream ss(spec);
  std::string item;
  int i = 0;
  while (std::getline(ss, item, ',')) {
    values.push_back(ParseDouble(item, field + "[" + std::to_string(i++) + "]"));
  }
  if (static_cast<int>(values.size()) != chain.num_joints()) {
    throw UsageError(field + " has " + std::to_string(values.size()) + " values; the chain has " +
                     std::to_string(chain.num_joints()) + " joints");
  }
  return Eigen::Map<Eigen::VectorXd>(values.data(), static_cast<long>(values.size()));
}

Eigen::Matrix3d RpyToMatrix(const Eigen::Vector3d& rpy) {
  return (Eigen::AngleAxisd(rpy[2], Eigen::Vector3d::UnitZ()) *
          Eigen::AngleAxisd(rpy[1], Eigen::Vector3d::UnitY()) *
          Eigen::AngleAxisd(rpy[0], Eigen::Vector3d::UnitX()))
      .toRotationMatrix();
}

Eigen::Vector3d MatrixToRpy(const Eigen::Matrix3d& R) {
  const double pitch = std::asin(std::max(-1.0, std::min(1.0, -R(2, 0))));
  if (std::abs(std::cos(pitch)) < 1e-9) {
    return Eigen::Vector3d(std::atan2(-R(1, 2), R(1, 1)), pitch, 0.0);
  }
  return Eigen::Vector3d(std::atan2(R(2, 1), R(2, 2)), pitch, std::atan2(R(1, 0), R(0, 0)));
}

std::string Vec(const Eigen::VectorXd& v, int precision = 6) {
  std::ostringstream o;
  o.precision(precision);
  o << std::fixed;
  for (int i = 0; i < v.size(); ++i) o << (i ? ", " : "") << v[i];
  return o.str();
}

int CmdIk(Args args) {
  if (args.Flag("--help") || args.Flag("-h")) {
    std::cout << kIkHelp;
    return kExitOk;
  }
  const bool json = args.Flag("--json");
  const std::string urdf = UrdfPath(&args);
  const auto xyz = args.Option("--xyz", 3);
  const auto rpy = args.Option("--rpy", 3);
  const auto weights = args.Option("--weights", 6);
  const auto align = args.Option("--align", 3);
  const auto to = args.Option("--to", 3);
  const auto advance = args.Option("--advance", 3);
  const auto distance = args.Option("--distance", 1);
  const auto seed_spec = args.Option("--seed-config", 1);
  const auto random_seed = args.Option("--random-seed", 1);
  const auto timeout = args.Option("--timeout", 1);
  const auto solutions = args.Option("--solutions", 1);
  const RobotModel model = RobotModel::FromUrdfFile(urdf);
  const KinematicChain chain = ChainFromArgs(model, &args);
  args.ExpectEmpty();

  const int kinds = (!xyz.empty()) + (!align.empty()) + (!advance.empty());
  if (kinds != 1) throw UsageError("give exactly one target: --xyz, --align or --advance");
  IkTarget target;
  if (!xyz.empty()) {
    Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
    X.translation() = Parse3(xyz, "--xyz");
    shelly::ik::Vector6d w = shelly::ik::Vector6d::Ones();
    if (!rpy.empty()) {
      X.linear() = RpyToMatrix(Parse3(rpy, "--rpy"));
    } else {
      w.tail<3>().setZero();
    }
    if (!weights.empty()) {
      for (int i = 0; i < 6; ++i)
        w[i] = ParseDouble(weights[i], "--weights[" + std::to_string(i) + "]");
    }
    target = IkTarget::Pose6D(X, w);
  } else if (!align.empty()) {
    if (to.empty()) throw UsageError("--align needs --to DX DY DZ");
    target = IkTarget::AlignAxis(Parse3(align, "--align"), Parse3(to, "--to"));
  } else {
    if (distance.empty()) throw UsageError("--advance needs --distance D");
    target =
        IkTarget::AdvanceAxis(Parse3(advance, "--advance"), ParseDouble(distance[0], "--distance"));
  }

  IkOptions options;
  options.max_time_s = timeout.empty() ? 0.05 : ParseDouble(timeout[0], "--timeout");
  options.max_solutions =
      solutions.empty() ? 4 : static_cast<int>(ParseInt(solutions[0], "--solutions", 1));
  options.random_seed =
      random_seed.empty()
          ? 0
          : static_cast<std::uint64_t>(ParseInt(random_seed[0], "--random-seed", 0));
  const Eigen::VectorXd seed =
      ConfigFromArg(chain, seed_spec.empty() ? "home" : seed_spec[0], "--seed-config");

  LmIkSolver solver(chain, options);
  const IkResult r = solver.Solve(target, seed);
  if (r.status == IkStatus::kInvalidInput) {
    std::cerr << "shelly ik: invalid input: " << r.message << "\n";
    return kExitInput;
  }
  const Eigen::Isometry3d X = chain.TipPose(r.q);
  if (json) {
    std::ostringstream o;
    o.precision(9);
    o << "{\"status\": \"" << ToString(r.status) << "\", \"target_type\": \""
      << ToString(target.type) << "\", \"joints\": {";
    for (int i = 0; i < chain.num_joints(); ++i) {
      o << (i ? ", " : "") << "\"" << chain.joint_names()[i] << "\": " << r.q[i];
    }
    o << "}, \"translation_error_m\": " << r.translation_error_m
      << ", \"rotation_error_rad\": " << r.rotation_error_rad
      << ", \"iterations\": " << r.iterations << ", \"attempts\": " << r.attempts
      << ", \"time_ms\": " << r.time_s * 1e3 << ", \"tip_xyz_m\": [" << Vec(X.translation(), 9)
      << "], \"tip_rpy_rad\": [" << Vec(MatrixToRpy(X.linear()), 9) << "]}\n";
    std::cout << o.str();
  } else {
    std::printf("chain %s -> %s, target %s: %s\n", chain.root_link().c_str(),
                chain.tip_link().c_str(), ToString(target.type), ToString(r.status));
    for (int i = 0; i < chain.num_joints(); ++i) {
      std::printf("  %-16s % .6f rad   [% .3f, % .3f]\n", chain.joint_names()[i].c_str(), r.q[i],
                  chain.lower_limits()[i], chain.upper_limits()[i]);
    }
    std::printf("  tip xyz  %s m\n  tip rpy  %s rad\n", Vec(X.translation()).c_str(),
                Vec(MatrixToRpy(X.linear())).c_str());
    std::printf("  error    %.3g m, %.3g rad   (%d iterations, %d attempts, %.3f ms)\n",
                r.translation_error_m, r.rotation_error_rad, r.iterations, r.attempts,
                r.time_s * 1e3);
  }
  return r.converged() ? kExitOk : kExitFailure;
}

int CmdFk(Args args) {
  if (args.Flag("--help") || args.Flag("-h")) {
    std::cout << kFkHelp;
    return kExitOk;
  }
  const std::string urdf = UrdfPath(&args);
  const auto config = args.Option("--config", 1);
  const RobotModel model = RobotModel::FromUrdfFile(urdf);
  const KinematicChain chain = ChainFromArgs(model, &args);
  args.ExpectEmpty();
  const Eigen::VectorXd q = ConfigFromArg(chain, config.empty() ? "home" : config[0], "--config");
  const Eigen::Isometry3d X = chain.TipPose(q);
  std::printf("%s in %s: xyz %s m, rpy %s rad\n", chain.tip_link().c_str(),
              chain.root_link().c_str(), Vec(X.translation()).c_str(),
              Vec(MatrixToRpy(X.linear())).c_str());
  return kExitOk;
}

void PrintStatsJson(std::ostream& o, const shelly::ik::bench::SolverStats& s) {
  o << "\"samples\": " << s.samples << ", \"success_rate\": " << s.success_rate
    << ", \"mean_ms\": " << s.mean_ms << ", \"median_ms\": " << s.median_ms
    << ", \"p95_ms\": " << s.p95_ms
    << ", \"converged_outside_limits\": " << s.converged_outside_limits;
}

int CmdBenchIk(Args args) {
  if (args.Flag("--help") || args.Flag("-h")) {
    std::cout << kBenchIkHelp;
    return kExitOk;
  }
  const bool json = args.Flag("--json");
  shelly::ik::bench::IkBenchOptions opt;
  opt.urdf_path = UrdfPath(&args);
  const auto samples = args.Option("--samples", 1);
  const auto seed = args.Option("--seed", 1);
  const auto budget = args.Option("--budget-ms", 1);
  const auto plot = args.Option("--plot", 1);
  args.ExpectEmpty();
  if (!samples.empty()) opt.samples = static_cast<int>(ParseInt(samples[0], "--samples", 1));
  if (!seed.empty()) opt.seed = static_cast<std::uint64_t>(ParseInt(seed[0], "--seed", 0));
  if (!budget.empty()) opt.budget_s = ParseDouble(budget[0], "--budget-ms") * 1e-3;
  const auto report = shelly::ik::bench::RunIkBenchmark(
      opt, [](const std::string& protocol, const std::string& solver, int done, int total) {
        char label[40];
        std::snprintf(label, sizeof label, "%-16s %-10s", protocol.c_str(), solver.c_str());
        ShowProgress(label, done, total);
      });
  const std::string png = plot.empty() ? "ik_bench.png" : plot[0];
  shelly::ik::bench::PlotIkBenchmark(report, opt.budget_s, png);
  const auto& p1 = report.protocols.at(0).solvers;
  const auto& p2 = report.protocols.at(1).solvers;
  if (json) {
    std::ostringstream o;
    o.precision(6);
    o << "{";
    for (size_t i = 0; i < p1.size(); ++i) {
      o << (i ? ", " : "") << "\"" << p1[i].name << "\": {";
      PrintStatsJson(o, p1[i]);
      o << ", \"random_seed\": {";
      PrintStatsJson(o, p2[i]);
      o << "}}";
    }
    o << "}\n";
    std::cout << o.str();
  } else {
    std::printf(
        "IK benchmark, %s -> %s, %d samples, seed %llu, budget %.1f ms, success: |twist| <= 1e-5 "
        "and within limits\n",
        opt.root_link.c_str(), opt.tip_link.c_str(), opt.samples,
        static_cast<unsigned long long>(opt.seed), opt.budget_s * 1e3);
    for (const auto& pr : report.protocols) {
      std::printf("\n%s\n  %-10s %9s %10s %10s %10s %16s\n", pr.protocol.c_str(), "solver",
                  "success", "mean ms", "median ms", "p95 ms", "outside limits");
      for (const auto& s : pr.solvers) {
        std::printf("  %-10s %8.2f%% %10.4f %10.4f %10.4f %16d\n", s.name.c_str(),
                    100.0 * s.success_rate, s.mean_ms, s.median_ms, s.p95_ms,
                    s.converged_outside_limits);
      }
    }
    std::printf("\nsaved %s (success rate against time budget)\n", png.c_str());
    std::printf(
        "goal (shelly, mid_limits_seed): success >= 99.90%%, mean <= 0.1000 ms, ahead of both KDL "
        "solvers\n");
  }
  const auto& us = p1[0];
  const bool ahead = us.success_rate > p1[1].success_rate && us.success_rate > p1[2].success_rate &&
                     us.mean_ms < p1[1].mean_ms && us.mean_ms < p1[2].mean_ms;
  const bool goal = us.success_rate >= 0.999 && us.mean_ms <= 0.1 && ahead;
  if (!json) std::printf("goal %s\n", goal ? "met" : "MISSED");
  return goal ? kExitOk : kExitFailure;
}

const char* kAcmHelp =
    "usage: shelly acm [--samples N] [--seed S] [--margin M] [--allow LINK_A LINK_B]...\n"
    "                  [--out FILE] [--urdf PATH]\n"
    "  Adjacent pairs (a link and its nearest ancestor with geometry), then N configurations\n"
    "  uniform within all joint limits (default 100000, seed 1): pairs that never came within\n"
    "  M metres (default 0.02) are allowed as 'never', pairs always in collision as 'always'.\n"
    "  --allow adds a pair by hand ('user'; say why in the URDF). Default FILE: the URDF's\n"
    "  path with .acm for .urdf (the file the checker loads).\n";

std::string AcmPathFor(const std::string& urdf) {
  const auto dot = urdf.rfind(".urdf");
  return (dot == std::string::npos ? urdf : urdf.substr(0, dot)) + ".acm";
}

int CmdAcm(Args args) {
  if (args.Flag("--help") || args.Flag("-h")) {
    std::cout << kAcmHelp;
    return kExitOk;
  }
  const std::string urdf = UrdfPath(&args);
  const auto samples = args.Option("--samples", 1);
  const auto seed = args.Option("--seed", 1);
  const auto out = args.Option("--out", 1);
  const auto margin = args.Option("--margin", 1);
  std::vector<std::vector<std::string>> allowed;
  for (auto a = args.Option("--allow", 2); !a.empty(); a = args.Option("--allow", 2))
    allowed.push_back(a);
  args.ExpectEmpty();
  const double margin_m = margin.empty() ? 0.02 : ParseDouble(margin[0], "--margin");
  const int n = samples.empty() ? 100000 : static_cast<int>(ParseInt(samples[0], "--samples", 1));
  const std::uint64_t s =
      seed.empty() ? 1 : static_cast<std::uint64_t>(ParseInt(seed[0], "--seed", 0));
  const std::string path = out.empty() ? AcmPathFor(urdf) : out[0];
  const RobotModel model = RobotModel::FromUrdfFile(urdf);
  const auto geometry = shelly::collision::RobotGeometry::Load(model);
  auto acm = shelly::collision::GenerateAcm(
      model, geometry, n, s, margin_m,
      [](int done, int total) { ShowProgress("sampling", done, total); });
  std::string allow_text;
  for (const auto& a : allowed) {
    for (const auto& l : a) {
      if (!model.has_link(l)) throw shelly::ik::ModelError("--allow: unknown link '" + l + "'");
    }
    acm.Allow(a[0], a[1], shelly::collision::AllowedReason::kUser);
    allow_text += " --allow " + a[0] + " " + a[1];
  }
  std::map<std::string, int> counts;
  for (const auto& e : acm.entries()) ++counts[ToString(e.reason)];
  const std::string file_name = urdf.substr(urdf.find_last_of('/') + 1);
  std::ostringstream margin_text;
  margin_text << margin_m;
  acm.Save(
      path,
      {"Allowed collision matrix of " + file_name + ", GENERATED by 'shelly acm --samples " +
           std::to_string(n) + " --seed " + std::to_string(s) + " --margin " + margin_text.str() +
           allow_text + "'.",
       "adjacent: a link and its nearest ancestor with geometry; never: never within " +
           margin_text.str() + " m in any of the " + std::to_string(n) + " samples;",
       "always: in collision in every sample. Regenerate after changing the URDF or its meshes."});
  std::printf(
      "wrote %s: %zu allowed pairs (%d adjacent, %d never, %d always, %d user) from %d samples\n",
      path.c_str(), acm.entries().size(), counts["adjacent"], counts["never"], counts["always"],
      counts["user"], n);
  return kExitOk;
}

const char* kBenchCollisionHelp =
    "usage: shelly bench collision [--samples N] [--seed S] [--json] [--urdf PATH] [--acm FILE]\n"
    "  N seeded random right-arm configurations within limits (default 10000, seed 1); median\n"
    "  time of one full check (every chain pair not allowed by the ACM, plus every world\n"
    "  object) against: self (the robot alone), scene (the robot, chest screen included, and a\n"
    "  table with a cup as boxes), octomap (the robot and the same tabletop as 1 cm OctoMap\n"
    "  cells), scene_mesh (the tabletop as one mesh file). Each result is compared with the\n"
    "  exhaustive check (every pair through FCL, no cull), and boxes with the mesh.\n"
    "  --json: {self_us, scene_us, octomap_us, scene_mesh_us, mismatches, ...}. Exit 1 if\n"
    "  scene_us > 10 or any result differs from the exhaustive check.\n";

int CmdBenchCollision(Args args) {
  if (args.Flag("--help") || args.Flag("-h")) {
    std::cout << kBenchCollisionHelp;
    return kExitOk;
  }
  const bool json = args.Flag("--json");
  shelly::collision::bench::CollisionBenchOptions opt;
  opt.urdf_path = UrdfPath(&args);
  const auto acm = args.Option("--acm", 1);
  const auto samples = args.Option("--samples", 1);
  const auto seed = args.Option("--seed", 1);
  args.ExpectEmpty();
  opt.acm_path = acm.empty() ? AcmPathFor(opt.urdf_path) : acm[0];
  if (!samples.empty()) opt.samples = static_cast<int>(ParseInt(samples[0], "--samples", 1));
  if (!seed.empty()) opt.seed = static_cast<std::uint64_t>(ParseInt(seed[0], "--seed", 0));
  if (const char* tmp = std::getenv("TMPDIR")) opt.temp_dir = tmp;
  const auto report = shelly::collision::bench::RunCollisionBenchmark(
      opt, [](const std::string& name, int done, int total) {
        char label[16];
        std::snprintf(label, sizeof label, "%-10s", name.c_str());
        ShowProgress(label, done, total);
      });
  int mismatches = 0;
  double scene_us = 0.0;
  for (const auto& c : report.cases) {
    mismatches += c.mismatches_vs_exhaustive;
    if (c.name == "scene") scene_us = c.median_us;
  }
  if (json) {
    std::ostringstream o;
    o.precision(4);
    o << "{";
    for (const auto& c : report.cases) o << "\"" << c.name << "_us\": " << c.median_us << ", ";
    for (const auto& c : report.cases)
      o << "\"" << c.name << "_free_us\": " << c.median_free_us << ", ";
    o << "\"samples\": " << opt.samples << ", \"mismatches\": " << mismatches
      << ", \"primitive_vs_mesh_mismatches\": " << report.primitive_vs_mesh_mismatches
      << ", \"octree_cells\": " << report.octree_cells << "}\n";
    std::cout << o.str();
  } else {
    std::printf(
        "collision benchmark: right arm, %d random configurations (seed %llu), medians in "
        "microseconds\n",
        opt.samples, static_cast<unsigned long long>(opt.seed));
    std::printf("  %-11s %9s %9s %9s %10s %22s\n", "case", "median", "free", "mean", "colliding",
                "differs from exhaustive");
    for (const auto& c : report.cases) {
      std::printf("  %-11s %9.2f %9.2f %9.2f %9.1f%% %22d\n", c.name.c_str(), c.median_us,
                  c.median_free_us, c.mean_us, 100.0 * c.colliding / c.samples,
                  c.mismatches_vs_exhaustive);
    }
    std::printf(
        "  table as boxes vs as a mesh: %d differing states; OctoMap: %d cells at %.0f mm\n",
        report.primitive_vs_mesh_mismatches, report.octree_cells, opt.octree_resolution * 1e3);
    std::printf("goal: scene_us <= 10, every result identical to the exhaustive check\n");
  }
  const bool goal = scene_us <= 10.0 && mismatches == 0;
  if (!json) std::printf("goal %s\n", goal ? "met" : "MISSED");
  return goal ? kExitOk : kExitFailure;
}

const char* kCheckHelp =
    "usage: shelly check [--config home|mid|Q1,...] [--chain right_arm|left_arm | --root L --tip "
    "L]\n"
    "                    [--padding M] [--urdf PATH] [--acm FILE]\n"
    "  Collision check of the chain at a configuration against the rest of the robot (pairs not\n"
    "  in the ACM): every colliding pair with FCL's contact point and depth, or the distance and\n"
    "  closest pair when free. Exit 0 free, 1 in collision.\n";

int CmdCheck(Args args) {
  if (args.Flag("--help") || args.Flag("-h")) {
    std::cout << kCheckHelp;
    return kExitOk;
  }
  const std::string urdf = UrdfPath(&args);
  const auto acm_arg = args.Option("--acm", 1);
  const auto config = args.Option("--config", 1);
  const auto padding = args.Option("--padding", 1);
  const RobotModel model = RobotModel::FromUrdfFile(urdf);
  const KinematicChain chain = ChainFromArgs(model, &args);
  args.ExpectEmpty();
  const Eigen::VectorXd q = ConfigFromArg(chain, config.empty() ? "home" : config[0], "--config");
  shelly::collision::CheckerOptions options;
  options.root_link = chain.root_link();
  options.tip_link = chain.tip_link();
  if (!padding.empty()) options.default_padding_m = ParseDouble(padding[0], "--padding");
  const auto geometry = std::make_shared<const shelly::collision::RobotGeometry>(
      shelly::collision::RobotGeometry::Load(model));
  const auto acm = shelly::collision::AllowedCollisionMatrix::Load(
      acm_arg.empty() ? AcmPathFor(urdf) : acm_arg[0], &model);
  const shelly::collision::CollisionChecker checker(model, geometry, acm, nullptr, options);
  auto ctx = checker.MakeContext();
  std::vector<shelly::collision::Contact> contacts;
  const auto r = checker.Check(q, &ctx, shelly::collision::CheckScope::kAll, &contacts);
  if (r.in_collision) {
    std::printf("in collision: %zu pair(s)\n", contacts.size());
    for (const auto& c : contacts) {
      std::printf("  %-20s %-20s", checker.body_name(c.body_a, ctx).c_str(),
                  checker.body_name(c.body_b, ctx).c_str());
      if (c.has_contact) {
        std::printf(" at %s m, depth %.4f m", Vec(c.p_W, 4).c_str(), c.depth_m);
      }
      std::printf("\n");
    }
    return kExitFailure;
  }
  const auto d = checker.Distance(q, &ctx);
  std::printf("free: distance %.4f m between %s and %s\n", d.distance_m,
              checker.body_name(d.body_a, ctx).c_str(), checker.body_name(d.body_b, ctx).c_str());
  return kExitOk;
}

// --fx --fy --cx --cy --k1 --k2 --p1 --p2 --k3 over `K` (whose size is already set).
void IntrinsicsFromArgs(Args* args, shelly::perception::Intrinsics* K) {
  const std::pair<const char*, double*> fields[] = {
      {"--fx", &K->fx}, {"--fy", &K->fy}, {"--cx", &K->cx}, {"--cy", &K->cy}, {"--k1", &K->k1},
      {"--k2", &K->k2}, {"--p1", &K->p1}, {"--p2", &K->p2}, {"--k3", &K->k3}};
  for (const auto& [flag, value] : fields) {
    const auto v = args->Option(flag, 1);
    if (!v.empty()) *value = ParseDouble(v[0], flag);
  }
  K->Validate();
}

const char* kTagHelp =
    "usage: shelly tag IMAGE [--fx F --fy F --cx C --cy C --k1 .. --k3] [--size M] [--family NAME] "
    "[--json]\n"
    "  Detects AprilTags (default tag36h11, 0.070 m black square; Shelly's head camera\n"
    "  intrinsics: f 523.5 px, centre of the image) and prints id, corners (px, top-left of\n"
    "  the printed tag first) and the pose of the tag in the camera's optical frame (x right,\n"
    "  y down, z forward; the tag's z points into it). Exit 1 if no tag is found.\n";

int CmdTag(Args args) {
  if (args.Flag("--help") || args.Flag("-h")) {
    std::cout << kTagHelp;
    return kExitOk;
  }
  const bool json = args.Flag("--json");
  shelly::perception::Intrinsics K;
  shelly::perception::TagDetectorOptions o;
  const auto size = args.Option("--size", 1), family = args.Option("--family", 1);
  if (!size.empty()) o.tag_size_m = ParseDouble(size[0], "--size");
  if (!family.empty()) o.family = family[0];
  const std::string path = args.Positional("IMAGE");
  const cv::Mat image = cv::imread(path, cv::IMREAD_COLOR);
  if (image.empty())
    throw shelly::perception::PerceptionError("image '" + path + "' cannot be read");
  K.width = image.cols;
  K.height = image.rows;
  K.cx = (image.cols - 1) / 2.0;
  K.cy = (image.rows - 1) / 2.0;
  IntrinsicsFromArgs(&args, &K);
  args.ExpectEmpty();
  const auto dets = shelly::perception::DetectTags(image, K, o);
  std::ostringstream out;
  out.precision(6);
  if (json) out << "{\"image\": \"" << path << "\", \"tags\": [";
  for (size_t i = 0; i < dets.size(); ++i) {
    const auto& d = dets[i];
    const Eigen::Quaterniond qt(d.X_CT.linear());
    if (json) {
      out << (i ? ", " : "") << "{\"family\": \"" << d.family << "\", \"id\": " << d.id
          << ", \"hamming\": " << d.hamming << ", \"corners_px\": [";
      for (int k = 0; k < 4; ++k)
        out << (k ? ", " : "") << "[" << d.corners_px[k].x() << ", " << d.corners_px[k].y() << "]";
      out << "], \"xyz_m\": [" << Vec(d.X_CT.translation(), 6) << "], \"quaternion_xyzw\": ["
          << qt.x() << ", " << qt.y() << ", " << qt.z() << ", " << qt.w()
          << "], \"reprojection_error_px\": " << d.reprojection_error_px << "}";
    } else {
      out << d.family << " id " << d.id << " (hamming " << d.hamming << ")\n  corners px:";
      for (int k = 0; k < 4; ++k)
        out << " (" << d.corners_px[k].x() << ", " << d.corners_px[k].y() << ")";
      out << "\n  pose in camera: xyz " << Vec(d.X_CT.translation(), 4) << " m, rpy "
          << Vec(MatrixToRpy(d.X_CT.linear()), 4) << " rad, reprojection "
          << d.reprojection_error_px << " px\n";
    }
  }
  if (json) out << "]}\n";
  if (!json && dets.empty()) out << "no tag found in " << path << "\n";
  std::cout << out.str();
  return dets.empty() ? kExitFailure : kExitOk;
}

// Frame layout (the one 'simulate' writes and 'map' reads), per frame NNNN:
//   NNNN.depth.png  16-bit depth, millimetres (0 = missing)
//   NNNN.color.png  colour (optional)
//   NNNN.joints     "joint_name value" lines, radians: the camera pose comes from the head's FK
const char* kSimulateHelp =
    "usage: shelly simulate DIR [--frames N] [--seed S] [--no-noise] [--urdf PATH]\n"
    "  Writes N simulated tabletop frames (default 3) to DIR: NNNN.depth.png (16-bit mm),\n"
    "  NNNN.color.png, NNNN.joints (joint name and radians a line), NNNN.truth (cup centre m).\n";

int CmdSimulate(Args args) {
  if (args.Flag("--help") || args.Flag("-h")) {
    std::cout << kSimulateHelp;
    return kExitOk;
  }
  const std::string urdf = UrdfPath(&args);
  const auto frames = args.Option("--frames", 1), seed = args.Option("--seed", 1);
  const bool no_noise = args.Flag("--no-noise");
  const std::string dir = args.Positional("DIR");
  args.ExpectEmpty();
  const int n = frames.empty() ? 3 : static_cast<int>(ParseInt(frames[0], "--frames", 1));
  const std::uint64_t s =
      seed.empty() ? 1 : static_cast<std::uint64_t>(ParseInt(seed[0], "--seed", 0));
  std::filesystem::create_directories(dir);
  const RobotModel model = RobotModel::FromUrdfFile(urdf);
  const shelly::perception::bench::TabletopSimulator sim(model);
  for (int k = 0; k < n; ++k) {
    shelly::perception::bench::SimOptions o;
    o.seed = s + static_cast<std::uint64_t>(k);
    o.noise = !no_noise;
    const auto f = sim.Make(o);
    char stem[32];
    std::snprintf(stem, sizeof stem, "/%04d", k);
    shelly::perception::WriteDepthPng(dir + stem + ".depth.png", f.frame.depth_m);
    cv::imwrite(dir + stem + ".color.png", f.frame.color_bgr);
    std::ofstream joints(dir + stem + ".joints");
    joints.precision(17);
    for (int i = 0; i < model.num_positions(); ++i)
      joints << model.movable_joint(i).name << " " << f.q_model[i] << "\n";
    std::ofstream truth(dir + stem + ".truth");
    truth << "cup_center_m " << Vec(f.cup_center_W, 6) << "\ncup_radius_m " << f.cup_radius_m
          << "\n";
    std::printf("wrote %s%s.{depth.png,color.png,joints,truth}\n", dir.c_str(), stem);
  }
  return kExitOk;
}

const char* kMapHelp =
    "usage: shelly map DIR [--out FILE.bt] [--resolution M] [--max-range M] [--raycast] "
    "[--depth-scale M]\n"
    "                  [--fx F --fy F --cx C --cy C --k1 .. --k3] [--urdf PATH]\n"
    "  Reads every NNNN.depth.png with its NNNN.joints in DIR (see 'shelly simulate'), removes\n"
    "  the robot (self-filter), inserts the frames into an OctoMap (default 0.01 m, 2 m range;\n"
    "  --raycast: OctoMap's full free-space ray casting), writes FILE.bt (default DIR/map.bt)\n"
    "  and prints the table plane and the cup found in the last frame. Exit 1 if no cup.\n"
    "  Intrinsics default to Shelly's head camera (640x480, f 523.5 px, centred); depth units\n"
    "  default to 0.001 m.\n";

int CmdMap(Args args) {
  if (args.Flag("--help") || args.Flag("-h")) {
    std::cout << kMapHelp;
    return kExitOk;
  }
  const std::string urdf = UrdfPath(&args);
  const auto out = args.Option("--out", 1), res = args.Option("--resolution", 1),
             range = args.Option("--max-range", 1);
  const bool raycast = args.Flag("--raycast");
  const auto depth_scale = args.Option("--depth-scale", 1);
  shelly::perception::Intrinsics K;
  IntrinsicsFromArgs(&args, &K);
  const std::string dir = args.Positional("DIR");
  args.ExpectEmpty();
  const double scale = depth_scale.empty() ? 0.001 : ParseDouble(depth_scale[0], "--depth-scale");
  const RobotModel model = RobotModel::FromUrdfFile(urdf);
  const KinematicChain head(model, "base_link", "rgbd_optical_frame");
  shelly::perception::MapOptions mo;
  if (!res.empty()) mo.resolution_m = ParseDouble(res[0], "--resolution");
  if (!range.empty()) mo.max_range_m = ParseDouble(range[0], "--max-range");
  if (raycast) mo.free_space = shelly::perception::MapOptions::FreeSpace::kRayCast;
  shelly::perception::OccupancyMap map(mo);
  const shelly::perception::SelfFilter filter(model);
  std::vector<std::string> stems;
  if (!std::filesystem::is_directory(dir)) {
    throw shelly::perception::PerceptionError("frames directory '" + dir + "' does not exist");
  }
  for (const auto& e : std::filesystem::directory_iterator(dir)) {
    const std::string name = e.path().filename().string();
    const auto pos = name.find(".depth.png");
    if (pos != std::string::npos && pos + 10 == name.size())
      stems.push_back(dir + "/" + name.substr(0, pos));
  }
  std::sort(stems.begin(), stems.end());
  if (stems.empty())
    throw shelly::perception::PerceptionError("no NNNN.depth.png frames in '" + dir + "'");
  shelly::perception::Tabletop last;
  for (const auto& stem : stems) {
    const cv::Mat depth = shelly::perception::ReadDepthPng(stem + ".depth.png", K, scale);
    std::ifstream jf(stem + ".joints");
    if (!jf) throw shelly::perception::PerceptionError("frame '" + stem + "' has no .joints file");
    Eigen::VectorXd q = model.home_configuration();
    std::string line;
    int number = 0;
    while (std::getline(jf, line)) {
      ++number;
      std::istringstream ls(line);
      std::string name, value;
      if (!(ls >> name)) continue;
      if (!(ls >> value))
        throw shelly::perception::PerceptionError(stem + ".joints:" + std::to_string(number) +
                                                  ": field 'value' missing");
      const int ji = model.joint_index(name);
      if (model.joint(ji).q_index < 0)
        throw shelly::perception::PerceptionError(stem + ".joints:" + std::to_string(number) +
                                                  ": '" + name + "' is a fixed joint");
      q[model.joint(ji).q_index] =
          ParseDouble(value, stem + ".joints:" + std::to_string(number) + ": field 'value'");
    }
    Eigen::VectorXd qh(2);
    qh << q[head.model_q_indices()[0]], q[head.model_q_indices()[1]];
    const Eigen::Isometry3d X_WC = head.TipPose(qh);
    const cv::Mat filtered = filter.Apply(depth, K, X_WC, q);
    const auto st = map.Insert(filtered, K, X_WC);
    last =
        shelly::perception::DetectTabletop(shelly::perception::DepthToPoints(filtered, K, X_WC, 1));
    std::printf("%s: %d points, %d occupied cells, %d cleared\n", stem.c_str(), st.points,
                st.occupied_cells, st.cleared_cells);
  }
  const std::string bt = out.empty() ? dir + "/map.bt" : out[0];
  map.Save(bt);
  std::printf("wrote %s: %d occupied cells at %.3f m\n", bt.c_str(), map.NumOccupiedLeaves(),
              mo.resolution_m);
  if (last.table_found) {
    std::printf("table: normal %s, height %.4f m (%d points)\n", Vec(last.normal_W, 4).c_str(),
                last.offset_m, last.table_inliers);
  } else {
    std::printf("table: not found\n");
  }
  if (!last.cup_found) {
    std::printf("cup: not found\n");
    return kExitFailure;
  }
  std::printf("cup: centre %s m, radius %.4f m, height %.4f m (%d points)\n",
              Vec(last.cup_center_W, 4).c_str(), last.cup_radius_m, last.cup_height_m,
              last.cup_points);
  return kExitOk;
}

const char* kBenchPerceptionHelp =
    "usage: shelly bench perception [--frames N] [--seed S] [--plot PNG] [--json] [--urdf PATH]\n"
    "                               [--joint-error RAD] [--camera-error M RAD] [--padding M]\n"
    "  The self-filter is given joints off by up to RAD (default 0.03) and a camera pose off by\n"
    "  M and RAD (default 0.01 m, 0.0087 rad) from the rendered world's.\n"
    "  N seeded noisy renders (default 10): median self-filter and OctoMap insert times of one\n"
    "  640x480 frame at 1 cm, leak rate of the arm's pixels, cup centre error, tag pose error\n"
    "  at 0.6 m; --plot (default perception_bench.png) saves one frame as seen and as filtered.\n"
    "  --json: {insert_ms, self_filter_ms, leak_rate, cup_error_mm, tag_error_mm,\n"
    "  tag_error_rad, ...}. Exit 1 if a goal is missed (filter + insert <= 30 ms, leaks < 1 %,\n"
    "  cup <= 3 mm, tag <= 2 mm and 0.01 rad).\n";

int CmdBenchPerception(Args args) {
  if (args.Flag("--help") || args.Flag("-h")) {
    std::cout << kBenchPerceptionHelp;
    return kExitOk;
  }
  const bool json = args.Flag("--json");
  shelly::perception::bench::PerceptionBenchOptions opt;
  opt.urdf_path = UrdfPath(&args);
  const auto frames = args.Option("--frames", 1), seed = args.Option("--seed", 1),
             plot = args.Option("--plot", 1), joint_error = args.Option("--joint-error", 1),
             camera_error = args.Option("--camera-error", 2), padding = args.Option("--padding", 1);
  args.ExpectEmpty();
  opt.png_path = plot.empty() ? "perception_bench.png" : plot[0];
  if (!joint_error.empty())
    opt.joint_perturbation_rad = ParseDouble(joint_error[0], "--joint-error");
  if (!padding.empty()) opt.padding_m = ParseDouble(padding[0], "--padding");
  if (!camera_error.empty()) {
    opt.camera_offset_m = ParseDouble(camera_error[0], "--camera-error");
    opt.camera_offset_rad = ParseDouble(camera_error[1], "--camera-error");
  }
  if (!frames.empty()) opt.frames = static_cast<int>(ParseInt(frames[0], "--frames", 1));
  if (!seed.empty()) opt.seed = static_cast<std::uint64_t>(ParseInt(seed[0], "--seed", 0));
  const auto r = shelly::perception::bench::RunPerceptionBenchmark(
      opt, [](int done, int total) { ShowProgress("frame", done, total); });
  const bool goal = std::max(r.self_filter_ms, r.self_filter_arm_ms) + r.insert_ms <= 30.0 &&
                    r.leak_rate < 0.01 && r.cups_found == r.frames && r.cup_error_max_mm <= 3.0 &&
                    r.tags_detected > 0 && r.tag_error_max_mm <= 2.0 && r.tag_error_max_rad <= 0.01;
  if (json) {
    std::ostringstream o;
    o.precision(5);
    o << "{\"frames\": " << r.frames << ", \"insert_ms\": " << r.insert_ms
      << ", \"insert_raycast_ms\": " << r.insert_raycast_ms
      << ", \"self_filter_ms\": " << r.self_filter_ms
      << ", \"self_filter_arm_in_view_ms\": " << r.self_filter_arm_ms
      << ", \"frames_with_arm\": " << r.frames_with_arm << ", \"leak_rate\": " << r.leak_rate
      << ", \"leak_rate_max\": " << r.leak_rate_max << ", \"padding_m\": " << r.padding_m
      << ", \"joint_perturbation_rad\": " << r.joint_perturbation_rad
      << ", \"camera_offset_m\": " << r.camera_offset_m
      << ", \"camera_offset_rad\": " << r.camera_offset_rad
      << ", \"table_dropped_rate\": " << r.table_dropped_rate
      << ", \"table_near_arm_dropped_rate\": " << r.table_near_arm_dropped_rate
      << ", \"cups_found\": " << r.cups_found << ", \"cup_error_mm\": " << r.cup_error_mm
      << ", \"cup_error_max_mm\": " << r.cup_error_max_mm
      << ", \"tags_in_view\": " << r.tags_in_view << ", \"tags_detected\": " << r.tags_detected
      << ", \"tag_error_mm\": " << r.tag_error_mm << ", \"tag_error_rad\": " << r.tag_error_rad
      << ", \"tag_error_max_mm\": " << r.tag_error_max_mm
      << ", \"tag_error_max_rad\": " << r.tag_error_max_rad << "}\n";
    std::cout << o.str();
  } else {
    std::printf("perception benchmark: %d seeded noisy 640x480 tabletop frames (seed %llu)\n",
                r.frames, static_cast<unsigned long long>(opt.seed));
    std::printf(
        "  self-filter %.2f ms + OctoMap insert at 1 cm %.2f ms (medians) = %.2f ms   goal <= 30\n",
        r.self_filter_ms, r.insert_ms, r.self_filter_ms + r.insert_ms);
    std::printf("  self-filter with the arm in view (%d frames): %.2f ms (median)\n",
                r.frames_with_arm, r.self_filter_arm_ms);
    std::printf("  (OctoMap's own ray casting of the same frames, discretized + lazy: %.1f ms)\n",
                r.insert_raycast_ms);
    std::printf(
        "  self-filter padding %.3f m; its belief is off by up to %.3f rad a joint and the camera "
        "by %.3f m / %.4f rad\n",
        r.padding_m, r.joint_perturbation_rad, r.camera_offset_m, r.camera_offset_rad);
    std::printf("  arm pixels leaking into the map %.3f %% (worst frame %.3f %%)   goal < 1 %%\n",
                100.0 * r.leak_rate, 100.0 * r.leak_rate_max);
    std::printf("  table pixels dropped %.2f %%, within %d px of the robot %.2f %%\n",
                100.0 * r.table_dropped_rate, shelly::perception::bench::kTableBandPx,
                100.0 * r.table_near_arm_dropped_rate);
    std::printf("  cup found %d / %d, centre error mean %.2f mm, max %.2f mm   goal <= 3 mm\n",
                r.cups_found, r.frames, r.cup_error_mm, r.cup_error_max_mm);
    std::printf(
        "  tag in view %d, detected %d, error mean %.3f mm / %.4f rad, max %.3f mm / %.4f rad   "
        "goal <= 2 mm / 0.01 rad\n",
        r.tags_in_view, r.tags_detected, r.tag_error_mm, r.tag_error_rad, r.tag_error_max_mm,
        r.tag_error_max_rad);
    std::printf("saved %s\n", opt.png_path.c_str());
    std::printf("goal %s\n", goal ? "met" : "MISSED");
  }
  return goal ? kExitOk : kExitFailure;
}

int Dispatch(int argc, char** argv) {
  if (argc < 2) {
    std::cerr << kMainHelp;
    return kExitUsage;
  }
  const std::string cmd = argv[1];
  if (cmd == "help" || cmd == "--help" || cmd == "-h") {
    std::cout << kMainHelp;
    return kExitOk;
  }
  if (cmd == "ik") return CmdIk(Args(argc, argv, 2));
  if (cmd == "fk") return CmdFk(Args(argc, argv, 2));
  if (cmd == "acm") return CmdAcm(Args(argc, argv, 2));
  if (cmd == "check") return CmdCheck(Args(argc, argv, 2));
  if (cmd == "tag") return CmdTag(Args(argc, argv, 2));
  if (cmd == "simulate") return CmdSimulate(Args(argc, argv, 2));
  if (cmd == "map") return CmdMap(Args(argc, argv, 2));
  if (cmd == "bench") {
    if (argc < 3 || std::string(argv[2]) == "--help") {
      std::cout << "usage: shelly bench ik|collision [options]   (see 'shelly bench ik --help')\n";
      return argc < 3 ? kExitUsage : kExitOk;
    }
    const std::string what = argv[2];
    if (what == "ik") return CmdBenchIk(Args(argc, argv, 3));
    if (what == "collision") return CmdBenchCollision(Args(argc, argv, 3));
    if (what == "perception") return CmdBenchPerception(Args(argc, argv, 3));
    throw UsageError("unknown benchmark '" + what + "' (available: ik, collision, perception)");
  }
  throw UsageError("unknown command '" + cmd + "'");
}

}  // namespace

int main(int argc, char** argv) {
  try {
    return Dispatch(argc, argv);
  } catch (const UsageError& e) {
    std::cerr << "shelly: " << e.what() << "\n(see 'shelly help')\n";
    return kExitUsage;
  } catch (const std::exception& e) {
    std::cerr << "shelly: " << e.what() << "\n";
    return kExitInput;
  }
}
