#include "ik_benchmark.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <kdl/chainfksolverpos_recursive.hpp>
#include <kdl/chainiksolverpos_lma.hpp>
#include <kdl/chainiksolverpos_nr_jl.hpp>
#include <kdl/chainiksolvervel_pinv.hpp>
#include <kdl/tree.hpp>
#include <kdl_parser/kdl_parser.hpp>
#include <stdexcept>

#include "shelly/ik/kinematic_chain.h"
#include "shelly/ik/lm_ik.h"
#include "shelly/ik/random.h"
#include "shelly/ik/robot_model.h"

namespace shelly::ik::bench {
namespace {

using Clock = std::chrono::steady_clock;

Eigen::VectorXd RandomConfiguration(const KinematicChain& chain, SplitMix64* rng) {
  Eigen::VectorXd q(chain.num_joints());
  rng->FillWithin(chain.lower_limits(), chain.upper_limits(), &q);
  return q;
}

struct Outcome {
  bool success = false;
  bool outside_limits = false;
  double ms = 0.0;
};

SolverStats Summarize(const std::string& name, const std::vector<Outcome>& outcomes) {
  SolverStats s;
  s.name = name;
  s.samples = static_cast<int>(outcomes.size());
  std::vector<double> times;
  times.reserve(outcomes.size());
  double sum = 0.0;
  for (const auto& o : outcomes) {
    s.successes += o.success ? 1 : 0;
    s.converged_outside_limits += o.outside_limits ? 1 : 0;
    times.push_back(o.ms);
    sum += o.ms;
    if (o.success) s.success_times_ms.push_back(o.ms);
  }
  std::sort(s.success_times_ms.begin(), s.success_times_ms.end());
  if (s.samples == 0) return s;
  s.success_rate = static_cast<double>(s.successes) / s.samples;
  s.mean_ms = sum / s.samples;
  std::sort(times.begin(), times.end());
  const auto n = times.size();
  s.median_ms = n % 2 ? times[n / 2] : 0.5 * (times[n / 2 - 1] + times[n / 2]);
  s.p95_ms = times[std::min(n - 1, static_cast<size_t>(std::ceil(0.95 * n)) - 1)];
  return s;
}

}  // namespace

IkBenchReport RunIkBenchmark(const IkBenchOptions& opt, const ProgressFn& progress) {
  if (opt.samples < 1) throw std::invalid_argument("ik bench: samples must be >= 1");
  if (!(opt.budget_s > 0)) throw std::invalid_argument("ik bench: budget_s must be > 0");
  const RobotModel model = RobotModel::FromUrdfFile(opt.urdf_path);
  const KinematicChain chain(model, opt.root_link, opt.tip_link);
  const int n = chain.num_joints();

  KDL::Tree tree;
  if (!kdl_parser::treeFromFile(opt.urdf_path, tree)) {
    throw std::runtime_error("kdl_parser could not read '" + opt.urdf_path + "'");
  }
  KDL::Chain kchain;
  if (!tree.getChain(opt.root_link, opt.tip_link, kchain) ||
      static_cast<int>(kchain.getNrOfJoints()) != n) {
    throw std::runtime_error("KDL chain '" + opt.root_link + "' -> '" + opt.tip_link +
                             "' not found or of a different size in '" + opt.urdf_path + "'");
  }
  KDL::JntArray kmin(n), kmax(n);
  for (int i = 0; i < n; ++i) {
    kmin(i) = chain.lower_limits()[i];
    kmax(i) = chain.upper_limits()[i];
  }
  KDL::ChainFkSolverPos_recursive kfk(kchain);
  KDL::ChainIkSolverVel_pinv kvel(kchain);
  // NR_JL: one iteration per call, re-called from its last result until the budget ends, as
  // trac_ik_examples/ik_tests.cpp does.
  KDL::ChainIkSolverPos_NR_JL knrjl(kchain, kmin, kmax, kfk, kvel, 1, opt.success_tolerance);
  // LMA with unit weights (KDL's default rotation weight 0.01 fails the 1e-5 rotation test).
  Eigen::Matrix<double, 6, 1> L = Eigen::Matrix<double, 6, 1>::Ones();
  KDL::ChainIkSolverPos_LMA klma(kchain, L, opt.success_tolerance);

  IkOptions iko;
  iko.max_time_s = opt.budget_s;
  LmIkSolver shelly_solver(chain, iko);

  auto judge = [&](const Eigen::VectorXd& q, const Eigen::Isometry3d& X_target, Outcome* o) {
    bool inside = true;
    for (int i = 0; i < n; ++i) {
      inside = inside && q[i] >= chain.lower_limits()[i] && q[i] <= chain.upper_limits()[i];
    }
    const Vector6d e = PoseError(chain.TipPose(q), X_target);
    const bool reached = e.cwiseAbs().maxCoeff() <= opt.success_tolerance;
    o->success = reached && inside;
    o->outside_limits = reached && !inside;
  };
  auto to_kdl = [&](const Eigen::Isometry3d& X) {
    const Eigen::Matrix3d& R = X.linear();
    return KDL::Frame(KDL::Rotation(R(0, 0), R(0, 1), R(0, 2), R(1, 0), R(1, 1), R(1, 2), R(2, 0),
                                    R(2, 1), R(2, 2)),
                      KDL::Vector(X.translation().x(), X.translation().y(), X.translation().z()));
  };

  IkBenchReport report;
  for (const bool random_seeds : {false, true}) {
    const std::string protocol = random_seeds ? "random_seed" : "mid_limits_seed";
    SplitMix64 rng(opt.seed);
    std::vector<Eigen::VectorXd> seeds(opt.samples);
    std::vector<Eigen::Isometry3d> targets(opt.samples);
    for (int s = 0; s < opt.samples; ++s) {
      targets[s] = chain.TipPose(RandomConfiguration(chain, &rng));
      seeds[s] = random_seeds ? RandomConfiguration(chain, &rng) : chain.mid_limits();
    }
    std::vector<Outcome> ours(opt.samples), lma(opt.samples), nrjl(opt.samples);
    const int tick = std::max(1, opt.samples / 100);

    for (int s = 0; s < opt.samples; ++s) {
      IkOptions o = iko;
      o.random_seed = opt.seed + static_cast<std::uint64_t>(s);
      shelly_solver.set_options(o);
      const auto t0 = Clock::now();
      const IkResult r = shelly_solver.Solve(IkTarget::Pose6D(targets[s]), seeds[s]);
      ours[s].ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
      judge(r.q, targets[s], &ours[s]);
      if (progress && (s % tick == 0 || s + 1 == opt.samples))
        progress(protocol, "shelly", s + 1, opt.samples);
    }
    for (int s = 0; s < opt.samples; ++s) {
      KDL::JntArray q0(n), q(n);
      for (int i = 0; i < n; ++i) q0(i) = seeds[s][i];
      const KDL::Frame F = to_kdl(targets[s]);
      const auto t0 = Clock::now();
      klma.CartToJnt(q0, F, q);
      lma[s].ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
      judge(q.data, targets[s], &lma[s]);
      if (progress && (s % tick == 0 || s + 1 == opt.samples))
        progress(protocol, "kdl_lma", s + 1, opt.samples);
    }
    for (int s = 0; s < opt.samples; ++s) {
      KDL::JntArray q0(n), q(n);
      for (int i = 0; i < n; ++i) q0(i) = seeds[s][i];
      q = q0;
      const KDL::Frame F = to_kdl(targets[s]);
      const auto t0 = Clock::now();
      double elapsed = 0.0;
      int rc = -1;
      do {
        q0 = q;
        rc = knrjl.CartToJnt(q0, F, q);
        elapsed = std::chrono::duration<double>(Clock::now() - t0).count();
      } while (rc < 0 && elapsed < opt.budget_s);
      nrjl[s].ms = elapsed * 1e3;
      judge(q.data, targets[s], &nrjl[s]);
      if (progress && (s % tick == 0 || s + 1 == opt.samples))
        progress(protocol, "kdl_nr_jl", s + 1, opt.samples);
    }
    ProtocolReport pr;
    pr.protocol = protocol;
    pr.solvers = {Summarize("shelly", ours), Summarize("kdl_lma", lma),
                  Summarize("kdl_nr_jl", nrjl)};
    report.protocols.push_back(pr);
  }
  return report;
}

}  // namespace shelly::ik::bench
