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
#include <limits>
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
  bool reported_success = false;
  bool status_mismatch = false;
  std::string status;  // shelly only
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
    s.reported_successes += o.reported_success ? 1 : 0;
    s.status_mismatches += o.status_mismatch ? 1 : 0;
    if (!o.status.empty()) ++s.statuses[o.status];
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
  if (opt.deterministic_iterations < 1) {
    throw std::invalid_argument("ik bench: deterministic_iterations must be >= 1");
  }
  if (opt.unreachable_samples < 0) {
    throw std::invalid_argument("ik bench: unreachable_samples must be >= 0");
  }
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

  // The independent check: KDL's FK of the answer. Returns the largest twist component.
  auto kdl_error = [&](const Eigen::VectorXd& q, const Eigen::Isometry3d& X_target) {
    KDL::JntArray jq(n);
    for (int i = 0; i < n; ++i) jq(i) = q[i];
    KDL::Frame F;
    if (kfk.JntToCart(jq, F) < 0) return std::numeric_limits<double>::infinity();
    Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) X.linear()(r, c) = F.M(r, c);
      X.translation()[r] = F.p[r];
    }
    const double e = PoseError(X, X_target).cwiseAbs().maxCoeff();
    return std::isfinite(e) ? e : std::numeric_limits<double>::infinity();
  };
  auto within_limits = [&](const Eigen::VectorXd& q) {
    bool inside = true;
    for (int i = 0; i < n; ++i) {
      inside = inside && q[i] >= chain.lower_limits()[i] && q[i] <= chain.upper_limits()[i];
    }
    return inside;
  };
  // success: the benchmark's criterion; mismatch: against `claim_tolerance`, the tolerance the
  // solver's reported success stands for.
  auto judge = [&](const Eigen::VectorXd& q, const Eigen::Isometry3d& X_target,
                   bool reported_success, double claim_tolerance, Outcome* o) {
    const bool inside = within_limits(q);
    const double e = kdl_error(q, X_target);
    const bool reached = e <= opt.success_tolerance;
    o->success = reached && inside;
    o->outside_limits = reached && !inside;
    o->reported_success = reported_success;
    o->status_mismatch = reported_success != (e <= claim_tolerance && inside);
  };
  auto to_kdl = [&](const Eigen::Isometry3d& X) {
    const Eigen::Matrix3d& R = X.linear();
    return KDL::Frame(KDL::Rotation(R(0, 0), R(0, 1), R(0, 2), R(1, 0), R(1, 1), R(1, 2), R(2, 0),
                                    R(2, 1), R(2, 2)),
                      KDL::Vector(X.translation().x(), X.translation().y(), X.translation().z()));
  };

  IkBenchReport report;
  struct Protocol {
    std::string name;
    bool random_seeds;
    bool deterministic;
  };
  const Protocol protocols[] = {{"mid_limits_seed", false, false},
                                {"random_seed", true, false},
                                {"mid_limits_seed_iterations", false, true}};
  for (const Protocol& proto : protocols) {
    const std::string& protocol = proto.name;
    const bool random_seeds = proto.random_seeds;
    SplitMix64 rng(opt.seed);
    std::vector<Eigen::VectorXd> seeds(opt.samples);
    std::vector<Eigen::Isometry3d> targets(opt.samples);
    for (int s = 0; s < opt.samples; ++s) {
      targets[s] = chain.TipPose(RandomConfiguration(chain, &rng));
      seeds[s] = random_seeds ? RandomConfiguration(chain, &rng) : chain.mid_limits();
    }
    std::vector<Outcome> ours(opt.samples), lma(opt.samples), nrjl(opt.samples);
    const int tick = std::max(1, opt.samples / 100);

    IkOptions proto_options = iko;
    if (proto.deterministic) {
      proto_options.max_time_s = 0.0;
      proto_options.max_iterations = opt.deterministic_iterations;
    }
    for (int s = 0; s < opt.samples; ++s) {
      IkOptions o = proto_options;
      o.random_seed = opt.seed + static_cast<std::uint64_t>(s);
      shelly_solver.set_options(o);
      const auto t0 = Clock::now();
      const IkResult r = shelly_solver.Solve(IkTarget::Pose6D(targets[s]), seeds[s]);
      ours[s].ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
      judge(r.q, targets[s], r.converged(), std::max(o.tolerance_m, o.tolerance_rad), &ours[s]);
      ours[s].status = ToString(r.status);
      if (progress && (s % tick == 0 || s + 1 == opt.samples))
        progress(protocol, "shelly", s + 1, opt.samples);
    }
    for (int s = 0; s < opt.samples; ++s) {
      KDL::JntArray q0(n), q(n);
      for (int i = 0; i < n; ++i) q0(i) = seeds[s][i];
      const KDL::Frame F = to_kdl(targets[s]);
      const auto t0 = Clock::now();
      const int rc = klma.CartToJnt(q0, F, q);
      lma[s].ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
      judge(q.data, targets[s], rc == KDL::SolverI::E_NOERROR, opt.success_tolerance, &lma[s]);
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
      int calls = 0;
      do {
        q0 = q;
        rc = knrjl.CartToJnt(q0, F, q);
        ++calls;
        elapsed = std::chrono::duration<double>(Clock::now() - t0).count();
      } while (rc < 0 && (proto.deterministic ? calls < opt.deterministic_iterations
                                              : elapsed < opt.budget_s));
      nrjl[s].ms = elapsed * 1e3;
      judge(q.data, targets[s], rc >= 0, opt.success_tolerance, &nrjl[s]);
      if (progress && (s % tick == 0 || s + 1 == opt.samples))
        progress(protocol, "kdl_nr_jl", s + 1, opt.samples);
    }
    ProtocolReport pr;
    pr.protocol = protocol;
    pr.budget_s = proto.deterministic ? 0.0 : opt.budget_s;
    pr.max_iterations = proto.deterministic ? opt.deterministic_iterations : 0;
    pr.solvers = {Summarize("shelly", ours), Summarize("kdl_lma", lma),
                  Summarize("kdl_nr_jl", nrjl)};
    report.protocols.push_back(pr);
  }

  // Provably unreachable targets: the time to say so.
  {
    SplitMix64 rng(opt.seed + 7);
    shelly_solver.set_options(iko);
    const Eigen::Vector3d o1 = chain.first_joint_origin_R();
    UnreachableStats& u = report.unreachable;
    double sum_ms = 0.0;
    for (int s = 0; s < opt.unreachable_samples; ++s) {
      Eigen::Vector3d dir;
      do {
        dir = Eigen::Vector3d(rng.Uniform(-1, 1), rng.Uniform(-1, 1), rng.Uniform(-1, 1));
      } while (dir.norm() < 0.1 || dir.norm() > 1.0);
      Eigen::Isometry3d X = chain.TipPose(RandomConfiguration(chain, &rng));
      X.translation() = o1 + rng.Uniform(1.05, 2.0) * chain.reach_bound_m() * dir.normalized();
      const auto t0 = Clock::now();
      const IkResult r = shelly_solver.Solve(IkTarget::Pose6D(X), chain.mid_limits());
      const double ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
      ++u.samples;
      u.unreachable += r.status == IkStatus::kUnreachable ? 1 : 0;
      u.iterations += r.iterations;
      sum_ms += ms;
      u.max_ms = std::max(u.max_ms, ms);
    }
    if (u.samples > 0) u.mean_ms = sum_ms / u.samples;
    if (progress && u.samples > 0) progress("unreachable", "shelly", u.samples, u.samples);
  }
  return report;
}

}  // namespace shelly::ik::bench
