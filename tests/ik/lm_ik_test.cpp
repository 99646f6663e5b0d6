#include "shelly/ik/lm_ik.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <ctime>
#include <limits>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "random.h"

namespace shelly::ik {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

// Deterministic options: no wall-clock budget, an iteration budget instead.
IkOptions Deterministic() {
  IkOptions o;
  o.max_time_s = 0.0;
  o.max_iterations = 200000;
  return o;
}

class RightArmIkTest : public ::testing::Test {
 protected:
  RobotModel model_ = RobotModel::FromUrdfFile(SHELLY_URDF);
  KinematicChain chain_{model_, "base_link", "grabPositionHandR"};

  void ExpectWithinLimits(const Eigen::VectorXd& q) const {
    ASSERT_EQ(q.size(), chain_.num_joints());
    for (int i = 0; i < q.size(); ++i) {
      EXPECT_GE(q[i], chain_.lower_limits()[i]) << chain_.joint_names()[i];
      EXPECT_LE(q[i], chain_.upper_limits()[i]) << chain_.joint_names()[i];
    }
  }
};

TEST_F(RightArmIkTest, Pose6DRoundTripsFromMidLimitsAndRandomSeeds) {
  LmIkSolver solver(chain_, Deterministic());
  test::Rng rng(2024);
  for (int s = 0; s < 400; ++s) {
    const Eigen::VectorXd q_true = rng.Within(chain_.lower_limits(), chain_.upper_limits());
    const Eigen::Isometry3d X_target = chain_.TipPose(q_true);
    const Eigen::VectorXd seed =
        s % 2 ? rng.Within(chain_.lower_limits(), chain_.upper_limits()) : chain_.mid_limits();
    const IkResult r = solver.Solve(IkTarget::Pose6D(X_target), seed);
    ASSERT_EQ(r.status, IkStatus::kConverged) << "sample " << s;
    ExpectWithinLimits(r.q);
    const Vector6d e = PoseError(chain_.TipPose(r.q), X_target);
    EXPECT_LE(e.head<3>().cwiseAbs().maxCoeff(), solver.options().tolerance_m);
    EXPECT_LE(e.tail<3>().cwiseAbs().maxCoeff(), solver.options().tolerance_rad);
    EXPECT_NEAR(r.translation_error_m, e.head<3>().norm(), 1e-12);
    EXPECT_NEAR(r.rotation_error_rad, e.tail<3>().norm(), 1e-12);
    EXPECT_GE(r.attempts, 1);
  }
}

TEST_F(RightArmIkTest, PositionOnlyWeightsLeaveOrientationFree) {
  LmIkSolver solver(chain_, Deterministic());
  test::Rng rng(5);
  Vector6d w;
  w << 1, 1, 1, 0, 0, 0;
  for (int s = 0; s < 100; ++s) {
    const Eigen::Isometry3d X =
        chain_.TipPose(rng.Within(chain_.lower_limits(), chain_.upper_limits()));
    Eigen::Isometry3d X_target = X;
    X_target.linear() = Eigen::Matrix3d::Identity();  // ignored: weight 0
    const IkResult r = solver.Solve(IkTarget::Pose6D(X_target, w), chain_.home());
    ASSERT_TRUE(r.converged());
    EXPECT_LT((chain_.TipPose(r.q).translation() - X.translation()).cwiseAbs().maxCoeff(), 1e-6);
    EXPECT_EQ(r.rotation_error_rad, 0.0);
  }
}

TEST_F(RightArmIkTest, AlignAxisRoundTrips) {
  LmIkSolver solver(chain_, Deterministic());
  test::Rng rng(77);
  for (int s = 0; s < 300; ++s) {
    const Eigen::VectorXd q_true = rng.Within(chain_.lower_limits(), chain_.upper_limits());
    const Eigen::Vector3d axis_T = s % 3 == 0 ? Eigen::Vector3d::UnitX() : rng.UnitVector();
    const Eigen::Vector3d dir_R = chain_.TipPose(q_true).linear() * axis_T;
    const IkResult r = solver.Solve(IkTarget::AlignAxis(2.0 * axis_T, dir_R), chain_.home());
    ASSERT_TRUE(r.converged()) << "sample " << s;
    ExpectWithinLimits(r.q);
    const Eigen::Vector3d u = chain_.TipPose(r.q).linear() * axis_T;
    EXPECT_LT(std::acos(std::min(1.0, u.dot(dir_R))), 2e-6);
    EXPECT_EQ(r.translation_error_m, 0.0);
  }
}

TEST_F(RightArmIkTest, AdvanceAxisMovesAlongTheDirectionKeepingOrientation) {
  LmIkSolver solver(chain_, Deterministic());
  test::Rng rng(99);
  int converged = 0;
  const int samples = 200;
  for (int s = 0; s < samples; ++s) {
    const Eigen::VectorXd q0 = rng.Within(chain_.lower_limits(), chain_.upper_limits());
    const Eigen::Vector3d dir = rng.UnitVector();
    const double d = rng.Uniform(-0.03, 0.03);
    const Eigen::Isometry3d X0 = chain_.TipPose(q0);
    const IkResult r = solver.Solve(IkTarget::AdvanceAxis(dir * 3.0, d), q0);
    ExpectWithinLimits(r.q);
    if (!r.converged()) continue;
    ++converged;
    const Eigen::Isometry3d X = chain_.TipPose(r.q);
    EXPECT_LT((X.translation() - (X0.translation() + d * dir)).cwiseAbs().maxCoeff(), 1e-6);
    EXPECT_LT(PoseError(X0, X).tail<3>().cwiseAbs().maxCoeff(), 1e-6);
  }
  // A 7-DOF arm keeps its orientation over a 3 cm move almost everywhere in its limits; the
  // rest are truly out of reach (a joint at a limit); none may be wrong.
  EXPECT_GE(converged, samples * 9 / 10);
}

TEST_F(RightArmIkTest, AdvanceByZeroReturnsTheSeedWithoutIterating) {
  LmIkSolver solver(chain_, Deterministic());
  const IkResult r =
      solver.Solve(IkTarget::AdvanceAxis(Eigen::Vector3d::UnitZ(), 0.0), chain_.home());
  ASSERT_TRUE(r.converged());
  EXPECT_EQ(r.iterations, 0);
  EXPECT_EQ(r.q, chain_.home());
}

// A position 2 % beyond the farthest tip position of 200 000 random configurations, in that
// configuration's direction from the first joint: out of reach, but inside reach_bound_m().
Eigen::Vector3d JustBeyondReach(const KinematicChain& chain) {
  test::Rng rng(3);
  Eigen::Vector3d far = chain.first_joint_origin_R();
  double d_max = 0.0;
  for (int s = 0; s < 200000; ++s) {
    const Eigen::Vector3d p =
        chain.TipPose(rng.Within(chain.lower_limits(), chain.upper_limits())).translation();
    const double d = (p - chain.first_joint_origin_R()).norm();
    if (d > d_max) {
      d_max = d;
      far = p;
    }
  }
  const Eigen::Vector3d o1 = chain.first_joint_origin_R();
  return o1 + 1.02 * (far - o1);
}

TEST_F(RightArmIkTest, TargetOutOfReachButNotProvablySpendsTheBudgetWithinLimits) {
  IkOptions o = Deterministic();
  o.max_iterations = 3000;
  o.local_minimum_repeats = 0;  // the budget, not the repeated-residual test, ends it
  LmIkSolver solver(chain_, o);
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.translation() = JustBeyondReach(chain_);
  ASSERT_LT((X.translation() - chain_.first_joint_origin_R()).norm(), chain_.reach_bound_m());
  Vector6d w;
  w << 1, 1, 1, 0, 0, 0;
  const IkResult r = solver.Solve(IkTarget::Pose6D(X, w), chain_.home());
  EXPECT_EQ(r.status, IkStatus::kBudgetExhausted);
  EXPECT_EQ(r.iterations, 3000);
  EXPECT_GT(r.translation_error_m, 1e-3);
  ExpectWithinLimits(r.q);

  o.max_attempts = 1;  // no restarts: the single attempt stalls
  solver.set_options(o);
  const IkResult r1 = solver.Solve(IkTarget::Pose6D(X, w), chain_.home());
  EXPECT_EQ(r1.status, IkStatus::kLocalMinimum);
  EXPECT_EQ(r1.attempts, 1);
  ExpectWithinLimits(r1.q);
}

// reach_bound_m() bounds |tip - first joint origin| for every configuration: recomputed with
// the model's own link FK (not the chain's), over uniform configurations and every corner of
// the joint box; and it is not vacuous (the farthest sample is within 5 % of it).
TEST_F(RightArmIkTest, NoConfigurationPutsTheTipBeyondTheReachBound) {
  const int tip = model_.link_index("grabPositionHandR");
  const int j1_child = model_.joint(model_.joint_index(chain_.joint_names()[0])).child_link;
  std::vector<Eigen::Isometry3d> X_RL;
  Eigen::VectorXd q_model = model_.home_configuration();
  auto distance = [&](const Eigen::VectorXd& q) {
    for (int i = 0; i < chain_.num_joints(); ++i) q_model[chain_.model_q_indices()[i]] = q[i];
    model_.ForwardKinematicsAllLinks(q_model, &X_RL);
    // Joint 1's origin: its child link's origin (a joint's motion keeps its origin in place).
    EXPECT_LT((X_RL[j1_child].translation() - chain_.first_joint_origin_R()).norm(), 1e-12);
    return (X_RL[tip].translation() - X_RL[j1_child].translation()).norm();
  };
  test::Rng rng(11);
  double d_max = 0.0;
  for (int s = 0; s < 100000; ++s) {
    const double d = distance(rng.Within(chain_.lower_limits(), chain_.upper_limits()));
    ASSERT_LE(d, chain_.reach_bound_m()) << "sample " << s;
    d_max = std::max(d_max, d);
  }
  const int n = chain_.num_joints();
  for (int corner = 0; corner < (1 << n); ++corner) {
    Eigen::VectorXd q(n);
    for (int i = 0; i < n; ++i)
      q[i] = (corner >> i) & 1 ? chain_.upper_limits()[i] : chain_.lower_limits()[i];
    ASSERT_LE(distance(q), chain_.reach_bound_m()) << "corner " << corner;
  }
  EXPECT_GT(d_max, 0.95 * chain_.reach_bound_m());
}

TEST_F(RightArmIkTest, ProvablyUnreachableTargetsReturnBeforeIterating) {
  LmIkSolver solver(chain_, IkOptions{});  // the default, timed options
  const Eigen::Vector3d o1 = chain_.first_joint_origin_R();
  const double reach = chain_.reach_bound_m();
  test::Rng rng(12);
  for (int s = 0; s < 200; ++s) {
    Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
    X.translation() = o1 + (reach * 1.001 + 0.01 * s) * rng.UnitVector();
    Vector6d w = Vector6d::Ones();
    if (s % 2) w.tail<3>().setZero();
    const Eigen::VectorXd seed = rng.Within(chain_.lower_limits(), chain_.upper_limits());
    const IkResult r = solver.Solve(IkTarget::Pose6D(X, w), seed);
    ASSERT_EQ(r.status, IkStatus::kUnreachable) << "sample " << s;
    EXPECT_EQ(r.iterations, 0);
    EXPECT_EQ(r.attempts, 0);
    EXPECT_EQ(r.q, seed);
    EXPECT_NEAR(r.translation_error_m,
                (chain_.TipPose(seed).translation() - X.translation()).norm(), 1e-9);
  }
  // ADVANCEAXIS farther than the reach from wherever the seed is.
  const IkResult adv =
      solver.Solve(IkTarget::AdvanceAxis(Eigen::Vector3d(0, 0, 2), 2.0 * reach), chain_.home());
  EXPECT_EQ(adv.status, IkStatus::kUnreachable);
  EXPECT_EQ(adv.iterations, 0);
  // The largest accepted target is still a status, not an error.
  Eigen::Isometry3d huge = Eigen::Isometry3d::Identity();
  huge.translation() << kMaxTargetNorm, 0, 0;
  EXPECT_EQ(solver.Solve(IkTarget::Pose6D(huge), chain_.home()).status, IkStatus::kUnreachable);
  EXPECT_EQ(
      solver.Solve(IkTarget::AdvanceAxis(Eigen::Vector3d::UnitX(), -kMaxTargetNorm), chain_.home())
          .status,
      IkStatus::kUnreachable);
}

TEST_F(RightArmIkTest, OnlyConstrainedComponentsCountForReach) {
  LmIkSolver solver(chain_, Deterministic());
  // x is 10 m away but free (weight 0); y and z are those of the home pose: reachable.
  Eigen::Isometry3d X = chain_.TipPose(chain_.home());
  X.translation().x() += 10.0;
  Vector6d w;
  w << 0, 1, 1, 0, 0, 0;
  const IkResult r = solver.Solve(IkTarget::Pose6D(X, w), chain_.home());
  EXPECT_EQ(r.status, IkStatus::kConverged);
  // A target just outside the bound on a single constrained axis is provably unreachable.
  Eigen::Isometry3d Y = Eigen::Isometry3d::Identity();
  Y.translation() = chain_.first_joint_origin_R();
  Y.translation().z() += chain_.reach_bound_m() + 1e-3;
  Y.translation().x() += 100.0;  // free
  w << 0, 0, 1, 0, 0, 0;
  EXPECT_EQ(solver.Solve(IkTarget::Pose6D(Y, w), chain_.home()).status, IkStatus::kUnreachable);
}

// A reachable position with an orientation the wrist cannot take (the home hand turned by
// pi about the root z axis): every restart ends in the same residual, and the solve says so
// long before its iteration budget.
TEST_F(RightArmIkTest, RepeatedResidualEndsAsLocalMinimum) {
  IkOptions o = Deterministic();
  o.max_iterations = 100000;
  LmIkSolver solver(chain_, o);
  Eigen::Isometry3d X = chain_.TipPose(chain_.home());
  X.linear() = Eigen::AngleAxisd(3.14159, Eigen::Vector3d::UnitZ()).toRotationMatrix() * X.linear();
  ASSERT_LT((X.translation() - chain_.first_joint_origin_R()).norm(), chain_.reach_bound_m());
  const IkResult r = solver.Solve(IkTarget::Pose6D(X), chain_.home());
  EXPECT_EQ(r.status, IkStatus::kLocalMinimum);
  EXPECT_GE(r.attempts, o.local_minimum_repeats);
  EXPECT_LT(r.iterations, 5000);
  EXPECT_GT(r.rotation_error_rad, 0.05);
  ExpectWithinLimits(r.q);
  // The same residual, not a budget artefact: with the test off the budget is spent, and no
  // answer found with 20x the iterations is better than a relative 1e-4.
  o.local_minimum_repeats = 0;
  o.max_iterations = 20 * std::max(r.iterations, 1000);
  solver.set_options(o);
  const IkResult full = solver.Solve(IkTarget::Pose6D(X), chain_.home());
  EXPECT_EQ(full.status, IkStatus::kBudgetExhausted);
  const double L = o.rotation_scale_m;
  const double F = std::pow(r.translation_error_m, 2) + std::pow(L * r.rotation_error_rad, 2);
  const double F_full =
      std::pow(full.translation_error_m, 2) + std::pow(L * full.rotation_error_rad, 2);
  EXPECT_GT(F_full, F * (1.0 - 1e-4));
}

double ThreadCpuSeconds() {
  timespec t{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
}

// The wall-clock budget is honoured from above (and is spent: the target is not solvable).
// Not a speed test. The work done is bounded by the thread's CPU time, which a loaded machine
// cannot inflate: at most the budget plus 5 ms (one attempt is 40 iterations, ~0.1 ms). The
// wall-clock time seen from outside includes whatever the scheduler took away from the thread,
// so its margin is generous (50 ms); a solver that ignored the budget would run its 100 000
// iterations (~0.1 s) and fail both.
TEST_F(RightArmIkTest, TimeBudgetIsHonoured) {
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.translation() = JustBeyondReach(chain_);
  Vector6d w;
  w << 1, 1, 1, 0, 0, 0;
  for (const double budget : {0.001, 0.002, 0.005}) {
    IkOptions o;
    o.max_time_s = budget;
    o.local_minimum_repeats = 0;
    LmIkSolver solver(chain_, o);
    const double cpu0 = ThreadCpuSeconds();
    const auto t0 = std::chrono::steady_clock::now();
    const IkResult r = solver.Solve(IkTarget::Pose6D(X, w), chain_.home());
    const double outside =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    const double cpu = ThreadCpuSeconds() - cpu0;
    EXPECT_EQ(r.status, IkStatus::kBudgetExhausted);
    EXPECT_LT(r.iterations, o.max_iterations);  // the clock ended it
    EXPECT_GE(r.time_s, budget);
    EXPECT_LE(r.time_s, outside);
    EXPECT_LE(cpu, budget + 0.005) << "budget " << budget;
    EXPECT_LE(outside, budget + 0.050) << "budget " << budget;
  }
}

TEST_F(RightArmIkTest, SameSeedSameAnswer) {
  test::Rng rng(1);
  for (int s = 0; s < 50; ++s) {
    const Eigen::Isometry3d X =
        chain_.TipPose(rng.Within(chain_.lower_limits(), chain_.upper_limits()));
    IkOptions o = Deterministic();
    o.random_seed = 1234 + s;
    o.max_solutions = 3;
    LmIkSolver a(chain_, o), b(chain_, o);
    const Eigen::VectorXd seed = rng.Within(chain_.lower_limits(), chain_.upper_limits());
    const IkResult ra = a.Solve(IkTarget::Pose6D(X), seed);
    const IkResult rb = b.Solve(IkTarget::Pose6D(X), seed);
    const IkResult ra2 = a.Solve(IkTarget::Pose6D(X), seed);  // the solver keeps no state
    EXPECT_EQ(ra.q, rb.q);
    EXPECT_EQ(ra.q, ra2.q);
    EXPECT_EQ(ra.iterations, rb.iterations);
    EXPECT_EQ(ra.attempts, rb.attempts);
  }
}

// lm_ik.h: "Not thread-safe: use one solver per thread". Solvers on four threads at once, each
// its own, over the same 200 seeded targets (each thread in another order): every answer is the
// single-threaded one bit for bit (q, status, iterations, attempts), so solvers share nothing.
TEST_F(RightArmIkTest, OneSolverPerThreadGivesTheSingleThreadedAnswersBitForBit) {
  constexpr int kCases = 200, kThreads = 4;
  constexpr int kStride[kThreads] = {1, 3, 7, 9};  // prime to kCases
  test::Rng rng(77);
  std::vector<Eigen::Isometry3d> targets;
  std::vector<Eigen::VectorXd> seeds;
  for (int s = 0; s < kCases; ++s) {
    targets.push_back(chain_.TipPose(rng.Within(chain_.lower_limits(), chain_.upper_limits())));
    seeds.push_back(rng.Within(chain_.lower_limits(), chain_.upper_limits()));
  }
  IkOptions o = Deterministic();
  o.max_solutions = 2;
  std::vector<IkResult> reference;
  {
    LmIkSolver solver(chain_, o);
    for (int s = 0; s < kCases; ++s) reference.push_back(solver.Solve(IkTarget::Pose6D(targets[s]), seeds[s]));
  }
  std::vector<std::vector<IkResult>> got(kThreads, std::vector<IkResult>(kCases));
  std::vector<std::thread> threads;
  for (int t = 0; t < kThreads; ++t) {
    threads.emplace_back([&, t] {
      LmIkSolver solver(chain_, o);
      for (int k = 0; k < kCases; ++k) {
        const int s = (k * kStride[t] + 37 * t) % kCases;  // every case once
        got[t][s] = solver.Solve(IkTarget::Pose6D(targets[s]), seeds[s]);
      }
    });
  }
  for (auto& th : threads) th.join();
  int converged = 0;
  for (int t = 0; t < kThreads; ++t) {
    for (int s = 0; s < kCases; ++s) {
      EXPECT_EQ(got[t][s].status, reference[s].status) << "thread " << t << " case " << s;
      EXPECT_EQ(got[t][s].q, reference[s].q) << "thread " << t << " case " << s;
      EXPECT_EQ(got[t][s].iterations, reference[s].iterations) << "thread " << t << " case " << s;
      EXPECT_EQ(got[t][s].attempts, reference[s].attempts) << "thread " << t << " case " << s;
    }
  }
  for (const auto& r : reference) converged += r.converged();
  EXPECT_GT(converged, kCases / 2);
}

TEST_F(RightArmIkTest, MoreSolutionsNeverMoveTheAnswerFurtherFromTheSeed) {
  test::Rng rng(8);
  int restarted = 0;
  for (int s = 0; s < 100; ++s) {
    const Eigen::Isometry3d X =
        chain_.TipPose(rng.Within(chain_.lower_limits(), chain_.upper_limits()));
    const Eigen::VectorXd seed = rng.Within(chain_.lower_limits(), chain_.upper_limits());
    IkOptions o = Deterministic();
    LmIkSolver one(chain_, o);
    o.max_solutions = 5;
    LmIkSolver five(chain_, o);
    const IkResult r1 = one.Solve(IkTarget::Pose6D(X), seed);
    const IkResult r5 = five.Solve(IkTarget::Pose6D(X), seed);
    ASSERT_TRUE(r1.converged() && r5.converged());
    EXPECT_LE((r5.q - seed).norm(), (r1.q - seed).norm() + 1e-12);
    if (r1.attempts > 1) {
      ++restarted;
      EXPECT_GE(r5.solutions_found, std::min(5, r5.attempts));
    }
  }
  EXPECT_GT(restarted, 0);  // the property was exercised
}

// ----------------------------------------------------------------------------- bad input

class IkBadInputTest : public RightArmIkTest {
 protected:
  IkResult Solve(const IkTarget& t, const Eigen::VectorXd& seed) {
    LmIkSolver solver(chain_, Deterministic());
    return solver.Solve(t, seed);
  }
  void ExpectInvalid(const IkResult& r, const std::string& field) {
    EXPECT_EQ(r.status, IkStatus::kInvalidInput);
    EXPECT_NE(r.message.find(field), std::string::npos) << r.message;
  }
  Eigen::Isometry3d Reachable() const { return chain_.TipPose(chain_.home()); }
};

TEST_F(IkBadInputTest, NonFiniteTargetsNameTheField) {
  Eigen::Isometry3d X = Reachable();
  X.translation().x() = kNaN;
  ExpectInvalid(Solve(IkTarget::Pose6D(X), chain_.home()), "target.pose");
  X = Reachable();
  X.linear()(1, 2) = kInf;
  ExpectInvalid(Solve(IkTarget::Pose6D(X), chain_.home()), "target.pose");
  X = Reachable();
  X.linear() *= 1.5;
  ExpectInvalid(Solve(IkTarget::Pose6D(X), chain_.home()), "target.pose.rotation");
  ExpectInvalid(Solve(IkTarget::AlignAxis(Eigen::Vector3d(kNaN, 0, 1), Eigen::Vector3d::UnitX()),
                      chain_.home()),
                "target.axis");
  ExpectInvalid(Solve(IkTarget::AlignAxis(Eigen::Vector3d::UnitZ(), Eigen::Vector3d(0, kInf, 0)),
                      chain_.home()),
                "target.direction");
  ExpectInvalid(Solve(IkTarget::AdvanceAxis(Eigen::Vector3d::UnitZ(), kNaN), chain_.home()),
                "target.distance");
}

// Finite but too large for the error computation (its squares would overflow): input errors
// naming the field, never a converged answer with an infinite error or an unmoved tip.
TEST_F(IkBadInputTest, OverflowingTargetsNameTheField) {
  Eigen::Isometry3d X = Reachable();
  X.translation() << 1e308, 0, 0.8;
  ExpectInvalid(Solve(IkTarget::Pose6D(X), chain_.home()), "target.pose.translation");
  X.translation() << 0, -2 * kMaxTargetNorm, 0.8;
  ExpectInvalid(Solve(IkTarget::Pose6D(X), chain_.home()), "target.pose.translation");
  ExpectInvalid(Solve(IkTarget::AdvanceAxis(Eigen::Vector3d::UnitX(), 1e308), chain_.home()),
                "target.distance");
  ExpectInvalid(Solve(IkTarget::AdvanceAxis(Eigen::Vector3d::UnitX(), -1e151), chain_.home()),
                "target.distance");
  ExpectInvalid(Solve(IkTarget::AdvanceAxis(Eigen::Vector3d(1e308, 1e308, 0), 0.05), chain_.home()),
                "target.direction");
  ExpectInvalid(Solve(IkTarget::AlignAxis(Eigen::Vector3d(0, 0, 1e308), Eigen::Vector3d::UnitX()),
                      chain_.home()),
                "target.axis");
  ExpectInvalid(Solve(IkTarget::AlignAxis(Eigen::Vector3d::UnitZ(), Eigen::Vector3d(1e200, 0, 0)),
                      chain_.home()),
                "target.direction");
  // Large directions within the limit are only directions: the same answer as the unit one.
  const IkResult big =
      Solve(IkTarget::AdvanceAxis(Eigen::Vector3d(1e149, 0, 0), 0.01), chain_.mid_limits());
  const IkResult unit =
      Solve(IkTarget::AdvanceAxis(Eigen::Vector3d::UnitX(), 0.01), chain_.mid_limits());
  EXPECT_EQ(big.status, IkStatus::kConverged);
  EXPECT_EQ(big.q, unit.q);
}

TEST(IkStatusTest, EveryStatusHasItsOwnName) {
  const IkStatus all[] = {IkStatus::kConverged, IkStatus::kLocalMinimum, IkStatus::kBudgetExhausted,
                          IkStatus::kInvalidInput, IkStatus::kUnreachable};
  const std::string names[] = {"converged", "local_minimum", "budget_exhausted", "invalid_input",
                               "unreachable"};
  for (int i = 0; i < 5; ++i) EXPECT_EQ(ToString(all[i]), names[i]);
}

TEST_F(IkBadInputTest, ZeroAxesAndBadWeightsNameTheField) {
  ExpectInvalid(
      Solve(IkTarget::AlignAxis(Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitX()), chain_.home()),
      "target.axis is zero");
  ExpectInvalid(
      Solve(IkTarget::AlignAxis(Eigen::Vector3d::UnitZ(), Eigen::Vector3d::Zero()), chain_.home()),
      "target.direction is zero");
  ExpectInvalid(Solve(IkTarget::AdvanceAxis(Eigen::Vector3d::Zero(), 0.1), chain_.home()),
                "target.direction is zero");
  Vector6d w = Vector6d::Ones();
  w[4] = 1.5;
  ExpectInvalid(Solve(IkTarget::Pose6D(Reachable(), w), chain_.home()), "target.weights[4]");
  w[4] = kNaN;
  ExpectInvalid(Solve(IkTarget::Pose6D(Reachable(), w), chain_.home()), "target.weights[4]");
  ExpectInvalid(Solve(IkTarget::Pose6D(Reachable(), Vector6d::Zero()), chain_.home()),
                "target.weights");
}

TEST_F(IkBadInputTest, BadSeedsAreNeverClamped) {
  Eigen::VectorXd seed = chain_.home();
  seed[3] = -0.5;  // rightElbow's lower limit is 0.01
  const IkResult r = Solve(IkTarget::Pose6D(Reachable()), seed);
  ExpectInvalid(r, "seed[3] (rightElbow)");
  EXPECT_EQ(r.q, seed);
  seed = chain_.home();
  seed[0] = kNaN;
  ExpectInvalid(Solve(IkTarget::Pose6D(Reachable()), seed),
                "seed[0] (rightShoulder1) is not finite");
  ExpectInvalid(Solve(IkTarget::Pose6D(Reachable()), Eigen::VectorXd::Zero(5)),
                "seed has 5 values");
}

TEST_F(IkBadInputTest, BadOptionsAreInvalidInput) {
  IkOptions o;
  o.tolerance_m = 0.0;
  LmIkSolver solver(chain_, o);
  ExpectInvalid(solver.Solve(IkTarget::Pose6D(Reachable()), chain_.home()), "options");
  o = IkOptions();
  o.max_time_s = kNaN;
  solver.set_options(o);
  ExpectInvalid(solver.Solve(IkTarget::Pose6D(Reachable()), chain_.home()), "options");
  o = IkOptions();
  o.stall_ratio = 0.0;
  solver.set_options(o);
  ExpectInvalid(solver.Solve(IkTarget::Pose6D(Reachable()), chain_.home()), "stall_ratio");
}

// A NaN error must never pass the convergence test (|NaN| <= tol is false). The model refuses
// a joint origin beyond 1000 m, and with finite origins the chain's FK sums finite terms, so
// its tip can overflow only to +-inf, never NaN: here two prismatic joints along x whose every
// position is >= 1e308 (prismatic travel is the one length the model takes unbounded) put the
// tip at x = +inf everywhere within the limits. An AdvanceAxis target of 0 m from the seed is
// then p_target = (inf, 0, 0), and the error at every configuration is (inf - inf, 0, 0, 0, 0,
// 0) = (NaN, 0, 0, 0, 0, 0): only the NaN component stands between it and "converged".
TEST(IkNonFiniteTest, NaNErrorIsNeverConverged) {
  const char* xml = R"(<robot name="overflowing">
  <link name="base"/><link name="l1"/><link name="tip"/>
  <joint name="p1" type="prismatic"><parent link="base"/><child link="l1"/>
    <axis xyz="1 0 0"/><limit lower="1e308" upper="1.7e308" effort="1" velocity="1"/></joint>
  <joint name="p2" type="prismatic"><parent link="l1"/><child link="tip"/>
    <axis xyz="1 0 0"/><limit lower="1e308" upper="1.7e308" effort="1" velocity="1"/></joint>
</robot>)";
  const RobotModel model = RobotModel::FromUrdfString(xml, "overflowing.urdf");
  const KinematicChain chain(model, "base", "tip");
  Eigen::VectorXd seed(2);
  seed << 1.2e308, 1.5e308;
  const Eigen::Vector3d p = chain.TipPose(seed).translation();
  ASSERT_TRUE(std::isinf(p.x()) && p.x() > 0);
  ASSERT_EQ(p.y(), 0.0);
  ASSERT_EQ(p.z(), 0.0);
  IkOptions o;
  o.max_time_s = 0.0;
  o.max_iterations = 1000;
  o.max_attempts = 50;
  LmIkSolver solver(chain, o);
  const IkResult r = solver.Solve(IkTarget::AdvanceAxis(Eigen::Vector3d::UnitX(), 0.0), seed);
  EXPECT_NE(r.status, IkStatus::kConverged);
  EXPECT_NE(r.status, IkStatus::kInvalidInput) << r.message;
  EXPECT_TRUE(std::isnan(r.translation_error_m));  // reported as it is, not hidden
}

// random.h: FillWithin draws "uniform within [lo, hi] per component" (the IK's restarts). The
// parser takes any finite, ordered limits, so a prismatic joint's span can exceed the largest
// double (limits +-1.7e308: hi - lo overflows to inf, and lo + inf * u drew +inf, outside the
// limits). Every draw is finite and within [lo, hi], and for a finite span the draw is
// lo + (hi - lo) u bit for bit, as before.
TEST(SplitMix64Test, DrawsStayWithinLimitsWhoseSpanExceedsTheLargestDouble) {
  const double big = std::numeric_limits<double>::max();
  for (const auto& [lo, hi] : {std::pair<double, double>{-1.7e308, 1.7e308}, {-big, big},
                               {1e308, 1.7e308}, {-1.0, 1.0}, {0.01, 2.5}}) {
    SplitMix64 rng(9), twin(9);
    Eigen::VectorXd l(1), h(1), q(1);
    l << lo;
    h << hi;
    for (int i = 0; i < 10000; ++i) {
      rng.FillWithin(l, h, &q);
      ASSERT_TRUE(std::isfinite(q[0])) << lo << " " << hi << " draw " << i;
      ASSERT_GE(q[0], lo) << hi << " draw " << i;
      ASSERT_LE(q[0], hi) << lo << " draw " << i;
      const double u = twin.Uniform01();
      if (std::isfinite(hi - lo)) {
        ASSERT_EQ(q[0], lo + (hi - lo) * u) << lo << " " << hi;
      }
    }
  }
}

TEST(IkConstructionTest, ChainWithoutJointsIsRejected) {
  const RobotModel model = RobotModel::FromUrdfFile(SHELLY_URDF);
  // ModelError, the ik module's bad-input type (the CLI reports it as bad input, not an
  // internal error), naming the chain.
  for (const auto& [root, tip] : {std::pair<std::string, std::string>{"base_link", "chest_screen"},
                                  {"base_link", "base_link"}}) {
    try {
      LmIkSolver solver{KinematicChain(model, root, tip)};
      ADD_FAILURE() << root << " -> " << tip << " accepted";
    } catch (const ModelError& e) {
      EXPECT_NE(std::string(e.what()).find("chain '" + root + "' -> '" + tip + "' has 0 joints"),
                std::string::npos)
          << e.what();
    }
  }
}

}  // namespace
}  // namespace shelly::ik
