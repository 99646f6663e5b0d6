// `shelly ik` and `shelly fk`.
#include <cstdio>
#include <memory>

#include "commands.h"
#include "shelly/ik/kinematic_chain.h"
#include "shelly/ik/lm_ik.h"
#include "shelly/ik/robot_model.h"

namespace shelly::cli {
namespace {

using ik::IkStatus;

/// Exit code of an IK status: converged 0, invalid input 3, every other (expected) failure 1.
int ExitCodeOf(IkStatus status) {
  switch (status) {
    case IkStatus::kConverged:
      return kExitOk;
    case IkStatus::kInvalidInput:
      return kExitInput;
    case IkStatus::kLocalMinimum:
    case IkStatus::kBudgetExhausted:
      return kExitFailure;
    default:  // statuses added later (e.g. unreachable) are expected failures too
      return kExitFailure;
  }
}

struct IkFlags {
  std::string urdf;
  ChainFlags chain;
  std::vector<std::string> xyz, rpy, weights, align, to, advance;
  std::string distance, seed_config = "home", random_seed = "0", timeout = "0.05", solutions = "4";
  bool json = false;
};

int RunIk(const IkFlags& f) {
  // Every flag is checked before the model is read, so a bad flag never costs the load.
  const int kinds = !f.xyz.empty() + !f.align.empty() + !f.advance.empty();
  if (kinds != 1) throw UsageError("give exactly one target: --xyz, --align or --advance");
  if (!f.rpy.empty() && f.xyz.empty()) throw UsageError("--rpy needs --xyz");
  if (!f.weights.empty() && f.xyz.empty()) throw UsageError("--weights needs --xyz");
  if (!f.to.empty() && f.align.empty()) throw UsageError("--to needs --align");
  if (!f.distance.empty() && f.advance.empty()) throw UsageError("--distance needs --advance");
  ik::IkTarget target;
  if (!f.xyz.empty()) {
    Eigen::Isometry3d X_RT = Eigen::Isometry3d::Identity();
    X_RT.translation() = ParsePoint(f.xyz, "--xyz");
    ik::Vector6d w = ik::Vector6d::Ones();
    if (!f.rpy.empty()) {
      if (f.rpy.size() != 3) throw UsageError("--rpy needs 3 values");
      Eigen::Vector3d rpy;
      for (int i = 0; i < 3; ++i) {
        rpy[i] = ParseInRange(f.rpy[static_cast<size_t>(i)], "--rpy[" + std::to_string(i) + "]",
                              -1e3, 1e3, "rad");
      }
      X_RT.linear() = RpyToMatrix(rpy);
    } else {
      w.tail<3>().setZero();
    }
    if (!f.weights.empty()) {
      if (f.weights.size() != 6) throw UsageError("--weights needs 6 values");
      for (int i = 0; i < 6; ++i) {
        w[i] = ParseInRange(f.weights[static_cast<size_t>(i)],
                            "--weights[" + std::to_string(i) + "]", 0.0, 1.0, "");
      }
      if (w.isZero()) throw UsageError("--weights: all six are zero");
    }
    target = ik::IkTarget::Pose6D(X_RT, w);
  } else if (!f.align.empty()) {
    if (f.to.empty()) throw UsageError("--align needs --to DX DY DZ");
    target =
        ik::IkTarget::AlignAxis(ParseDirection(f.align, "--align"), ParseDirection(f.to, "--to"));
  } else {
    if (f.distance.empty()) throw UsageError("--advance needs --distance D");
    target = ik::IkTarget::AdvanceAxis(
        ParseDirection(f.advance, "--advance"),
        ParseInRange(f.distance, "--distance", -kMaxCoordinate, kMaxCoordinate, "m"));
  }
  ik::IkOptions options;
  options.max_time_s = ParseDuration(f.timeout, "--timeout", 3600.0);
  options.max_solutions = static_cast<int>(ParseInteger(f.solutions, "--solutions", 1, 1000));
  options.random_seed = ParseSeed(f.random_seed, "--random-seed");

  const ik::RobotModel model = ik::RobotModel::FromUrdfFile(ResolveUrdf(f.urdf));
  const ik::KinematicChain chain = MakeChain(model, f.chain);
  // Checked here too (the solver would say "seed[i]"): the message names the flag.
  const Eigen::VectorXd seed = ParseConfiguration(chain, f.seed_config, "--seed-config", true);
  ik::LmIkSolver solver(chain, options);
  const ik::IkResult r = solver.Solve(target, seed);
  if (r.status == IkStatus::kInvalidInput) {
    std::fprintf(stderr, "shelly ik: invalid input: %s\n", r.message.c_str());
    return ExitCodeOf(r.status);
  }
  const Eigen::Isometry3d X_RT = chain.TipPose(r.q);
  if (f.json) {
    nlohmann::json j;
    j["status"] = ToString(r.status);
    j["target_type"] = ToString(target.type);
    j["root_link"] = chain.root_link();
    j["tip_link"] = chain.tip_link();
    nlohmann::json joints = nlohmann::json::object();
    for (int i = 0; i < chain.num_joints(); ++i) joints[chain.joint_names()[i]] = Number(r.q[i]);
    j["joints"] = joints;
    j["translation_error_m"] = Number(r.translation_error_m);
    j["rotation_error_rad"] = Number(r.rotation_error_rad);
    j["iterations"] = r.iterations;
    j["attempts"] = r.attempts;
    j["time_ms"] = Number(r.time_s * 1e3);
    j["tip_xyz_m"] = Array(X_RT.translation());
    j["tip_rpy_rad"] = Array(MatrixToRpy(X_RT.linear()));
    PrintJson(j);
  } else {
    std::printf("chain %s -> %s, target %s: %s\n", chain.root_link().c_str(),
                chain.tip_link().c_str(), ToString(target.type), ToString(r.status));
    for (int i = 0; i < chain.num_joints(); ++i) {
      std::printf("  %-16s % .6f rad   [% .3f, % .3f]\n", chain.joint_names()[i].c_str(), r.q[i],
                  chain.lower_limits()[i], chain.upper_limits()[i]);
    }
    std::printf("  tip xyz  %s m\n  tip rpy  %s rad\n", Join(X_RT.translation()).c_str(),
                Join(MatrixToRpy(X_RT.linear())).c_str());
    std::printf("  error    %.3g m, %.3g rad   (%d iterations, %d attempts, %.3f ms)\n",
                r.translation_error_m, r.rotation_error_rad, r.iterations, r.attempts,
                r.time_s * 1e3);
  }
  return ExitCodeOf(r.status);
}

struct FkFlags {
  std::string urdf;
  ChainFlags chain;
  std::string config = "home";
  bool allow_outside_limits = false;
  bool json = false;
};

int RunFk(const FkFlags& f) {
  const ik::RobotModel model = ik::RobotModel::FromUrdfFile(ResolveUrdf(f.urdf));
  const ik::KinematicChain chain = MakeChain(model, f.chain);
  const Eigen::VectorXd q =
      ParseConfiguration(chain, f.config, "--config", !f.allow_outside_limits);
  const Eigen::Isometry3d X_RT = chain.TipPose(q);
  const Eigen::Vector3d rpy = MatrixToRpy(X_RT.linear());
  if (f.json) {
    nlohmann::json j;
    j["root_link"] = chain.root_link();
    j["tip_link"] = chain.tip_link();
    nlohmann::json joints = nlohmann::json::object();
    for (int i = 0; i < chain.num_joints(); ++i) joints[chain.joint_names()[i]] = Number(q[i]);
    j["joints"] = joints;
    j["tip_xyz_m"] = Array(X_RT.translation());
    j["tip_rpy_rad"] = Array(rpy);
    PrintJson(j);
  } else {
    std::printf("%s in %s: xyz %s m, rpy %s rad\n", chain.tip_link().c_str(),
                chain.root_link().c_str(), Join(X_RT.translation()).c_str(), Join(rpy).c_str());
  }
  return kExitOk;
}

}  // namespace

void AddIkCommands(CLI::App* app, Commands* commands) {
  {
    auto f = std::make_shared<IkFlags>();
    CLI::App* c = app->add_subcommand("ik", "solve one IK target for a chain (LM-IK)");
    c->footer(
        "Targets are in the chain's root frame (base_link), metres and radians; coordinates and\n"
        "distances within +-1000 m, directions not zero. POSE6D: R = Rz(Y) Ry(P) Rx(R) (URDF);\n"
        "without --rpy the orientation is free. Exit 0 converged, 1 not converged (status\n"
        "printed), 2 bad flag, 3 invalid input (URDF, link, seed outside limits).\n"
        "example: shelly ik --xyz 0.30 -0.25 0.80 --rpy 0 1.5708 0");
    c->add_option("--xyz", f->xyz, "POSE6D: tip position, m")->expected(3)->type_name("M");
    c->add_option("--rpy", f->rpy, "POSE6D: tip roll-pitch-yaw, rad")
        ->expected(3)
        ->type_name("RAD");
    c->add_option("--weights", f->weights,
                  "POSE6D: weights of tx ty tz rx ry rz, each in [0, 1] (default 1 1 1 1 1 1, "
                  "rotation 0 without --rpy)")
        ->expected(6)
        ->type_name("W");
    c->add_option("--align", f->align, "ALIGNAXIS: tool axis in the tip frame (with --to)")
        ->expected(3)
        ->type_name("D");
    c->add_option("--to", f->to, "ALIGNAXIS: direction in the root frame the axis must point to")
        ->expected(3)
        ->type_name("D");
    c->add_option("--advance", f->advance,
                  "ADVANCEAXIS: direction of motion in the root frame (with --distance)")
        ->expected(3)
        ->type_name("D");
    c->add_option("--distance", f->distance,
                  "ADVANCEAXIS: distance to move from the seed's pose, m")
        ->type_name("M");
    AddChainFlags(c, &f->chain);
    c->add_option("--seed-config", f->seed_config,
                  "start configuration: home (default), mid or Q1,Q2,... rad")
        ->type_name("home|mid|Q1,...");
    c->add_option("--random-seed", f->random_seed,
                  "seed of the random restarts, 0 .. 2^64-1 (default 0)")
        ->type_name("N");
    c->add_option("--timeout", f->timeout, "wall-clock budget, s, in (0, 3600] (default 0.05)")
        ->type_name("S");
    c->add_option("--solutions", f->solutions,
                  "after a restart converges, look for N solutions (1..1000) and keep the "
                  "closest to the seed (default 4)")
        ->type_name("N");
    AddUrdfFlag(c, &f->urdf);
    c->add_flag("--json", f->json, "one JSON object instead of text (non-finite numbers: null)");
    commands->push_back({c, [f] { return RunIk(*f); }});
  }
  {
    auto f = std::make_shared<FkFlags>();
    CLI::App* c = app->add_subcommand("fk", "print the tip pose of a chain at a configuration");
    c->footer(
        "Prints the tip's position (m) and roll-pitch-yaw (rad, URDF convention) in the chain's\n"
        "root frame. A configuration outside the joint limits is an input error (exit 3)\n"
        "unless --allow-outside-limits.");
    AddChainFlags(c, &f->chain);
    c->add_option("--config", f->config, "home (default), mid or Q1,Q2,... rad")
        ->type_name("home|mid|Q1,...");
    c->add_flag("--allow-outside-limits", f->allow_outside_limits,
                "evaluate a configuration outside the joint limits too");
    AddUrdfFlag(c, &f->urdf);
    c->add_flag("--json", f->json, "one JSON object instead of text");
    commands->push_back({c, [f] { return RunFk(*f); }});
  }
}

}  // namespace shelly::cli
