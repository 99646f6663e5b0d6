#include "shelly/ik/lm_ik.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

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

TEST_F(RightArmIkTest, UnreachableTargetIsAStatusAndStaysWithinLimits) {
  IkOptions o = Deterministic();
  o.max_iterations = 3000;
  LmIkSolver solver(chain_, o);
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.translation() << 2.0, -0.2, 1.0;  // 2 m in front of the robot
  const IkResult r = solver.Solve(IkTarget::Pose6D(X), chain_.home());
  EXPECT_EQ(r.status, IkStatus::kBudgetExhausted);
  EXPECT_EQ(r.iterations, 3000);
  EXPECT_GT(r.translation_error_m, 1.0);
  ExpectWithinLimits(r.q);

  o.max_attempts = 1;  // no restarts: the single attempt stalls in a local minimum
  solver.set_options(o);
  const IkResult r1 = solver.Solve(IkTarget::Pose6D(X), chain_.home());
  EXPECT_EQ(r1.status, IkStatus::kLocalMinimum);
  EXPECT_EQ(r1.attempts, 1);
  ExpectWithinLimits(r1.q);
}

TEST_F(RightArmIkTest, TimeBudgetIsHonoured) {
  IkOptions o;
  o.max_time_s = 0.002;
  LmIkSolver solver(chain_, o);
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.translation() << 2.0, -0.2, 1.0;
  const IkResult r = solver.Solve(IkTarget::Pose6D(X), chain_.home());
  EXPECT_EQ(r.status, IkStatus::kBudgetExhausted);
  EXPECT_GE(r.time_s, 0.002);
  EXPECT_GT(r.attempts, 1);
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

TEST(IkConstructionTest, ChainWithoutJointsIsRejected) {
  const RobotModel model = RobotModel::FromUrdfFile(SHELLY_URDF);
  EXPECT_THROW(LmIkSolver(KinematicChain(model, "base_link", "chest_screen")),
               std::invalid_argument);
}

}  // namespace
}  // namespace shelly::ik
