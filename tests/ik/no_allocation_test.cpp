// Hot paths allocate nothing: forward kinematics, the Jacobian, and the LM iterations (Solve
// allocates its result only, however many iterations it runs). Counts every global operator
// new and every C allocation (malloc & co., what Eigen uses) in this executable.
#include <gtest/gtest.h>

#include <vector>

#include "count_allocations.h"
#include "random.h"
#include "shelly/ik/lm_ik.h"

namespace shelly::ik {
namespace {

TEST(NoAllocationTest, ForwardKinematicsAndJacobianAllocateNothing) {
  const RobotModel model = RobotModel::FromUrdfFile(SHELLY_URDF);
  const KinematicChain chain(model, "base_link", "grabPositionHandR");
  ChainWorkspace ws = chain.MakeWorkspace();
  Matrix6Xd J(6, chain.num_joints());
  test::Rng rng(1);
  std::vector<Eigen::VectorXd> qs;
  for (int i = 0; i < 1000; ++i)
    qs.push_back(rng.Within(chain.lower_limits(), chain.upper_limits()));
  const long before = test::g_allocations.load();
  for (const auto& q : qs) {
    chain.ForwardKinematics(q, &ws);
    chain.Jacobian(ws, &J);
  }
  EXPECT_EQ(test::g_allocations.load() - before, 0);
}

// robot_model.h: ForwardKinematicsAllLinks "allocates only when its size changes": into a vector
// of num_links() poses it allocates nothing (1000 configurations of the whole model); into an
// empty one it allocates (the resize), and after that nothing again.
TEST(NoAllocationTest, ForwardKinematicsAllLinksAllocatesOnlyWhenItsSizeChanges) {
  const RobotModel model = RobotModel::FromUrdfFile(SHELLY_URDF);
  test::Rng rng(4);
  std::vector<Eigen::VectorXd> qs;
  for (int i = 0; i < 1000; ++i) {
    qs.push_back(rng.Within(model.lower_limits(), model.upper_limits()));
  }
  std::vector<Eigen::Isometry3d> X_RL;
  const long first = test::g_allocations.load();
  model.ForwardKinematicsAllLinks(qs[0], &X_RL);
  EXPECT_GT(test::g_allocations.load() - first, 0);  // the resize to num_links()
  ASSERT_EQ(static_cast<int>(X_RL.size()), model.num_links());
  const long before = test::g_allocations.load();
  for (const auto& q : qs) model.ForwardKinematicsAllLinks(q, &X_RL);
  EXPECT_EQ(test::g_allocations.load() - before, 0);
}

// A position-only target 2 % beyond the farthest reach of 20 000 random configurations: not
// provably unreachable, so it runs the whole iteration budget.
Eigen::Isometry3d JustBeyondReach(const KinematicChain& chain) {
  test::Rng rng(3);
  const Eigen::Vector3d o1 = chain.first_joint_origin_R();
  Eigen::Vector3d far = o1;
  for (int s = 0; s < 20000; ++s) {
    const Eigen::Vector3d p =
        chain.TipPose(rng.Within(chain.lower_limits(), chain.upper_limits())).translation();
    if ((p - o1).norm() > (far - o1).norm()) far = p;
  }
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.translation() = o1 + 1.02 * (far - o1);
  return X;
}

// Every path through Solve (converged, budget, local minimum, unreachable; every target type)
// allocates the same: the result's joint vector and nothing per iteration or per attempt.
TEST(NoAllocationTest, SolveAllocationsDoNotGrowWithIterations) {
  const RobotModel model = RobotModel::FromUrdfFile(SHELLY_URDF);
  const KinematicChain chain(model, "base_link", "grabPositionHandR");
  IkOptions o;
  o.max_time_s = 0.0;
  o.max_iterations = 5000;
  o.local_minimum_repeats = 0;
  LmIkSolver solver(chain, o);
  test::Rng rng(2);
  Vector6d position_only;
  position_only << 1, 1, 1, 0, 0, 0;
  std::vector<IkTarget> targets = {IkTarget::Pose6D(JustBeyondReach(chain), position_only)};
  for (int i = 0; i < 20; ++i) {
    targets.push_back(
        IkTarget::Pose6D(chain.TipPose(rng.Within(chain.lower_limits(), chain.upper_limits()))));
  }
  targets.push_back(IkTarget::AlignAxis(Eigen::Vector3d::UnitZ(), Eigen::Vector3d::UnitX()));
  targets.push_back(IkTarget::AdvanceAxis(Eigen::Vector3d::UnitZ(), 0.02));
  const Eigen::VectorXd seed = chain.mid_limits();
  long reference = -1;
  for (const auto& t : targets) {
    const long before = test::g_allocations.load();
    const IkResult r = solver.Solve(t, seed);
    const long used = test::g_allocations.load() - before;
    if (reference < 0) {
      reference = used;
      EXPECT_EQ(r.status, IkStatus::kBudgetExhausted);
      EXPECT_EQ(r.iterations, 5000);
      EXPECT_GT(r.attempts, 10);
    }
    EXPECT_EQ(used, reference) << "iterations " << r.iterations;
  }
  EXPECT_LE(reference, 1);  // the result's joint vector
}

TEST(NoAllocationTest, UnreachableAndLocalMinimumPathsAllocateOnlyTheResult) {
  const RobotModel model = RobotModel::FromUrdfFile(SHELLY_URDF);
  const KinematicChain chain(model, "base_link", "grabPositionHandR");
  IkOptions o;
  o.max_time_s = 0.0;
  o.max_iterations = 100000;
  LmIkSolver solver(chain, o);
  const Eigen::VectorXd seed = chain.home();
  // Provably unreachable: 2 m in front of the robot.
  Eigen::Isometry3d far = Eigen::Isometry3d::Identity();
  far.translation() << 2.0, 0.0, 1.0;
  // A reachable position with an orientation the wrist cannot take: repeated residual.
  Eigen::Isometry3d twisted = chain.TipPose(seed);
  twisted.linear() =
      Eigen::AngleAxisd(3.14159, Eigen::Vector3d::UnitZ()).toRotationMatrix() * twisted.linear();
  const IkTarget targets[] = {IkTarget::Pose6D(far), IkTarget::Pose6D(twisted),
                              IkTarget::AdvanceAxis(Eigen::Vector3d::UnitX(), 5.0)};
  const IkStatus expected[] = {IkStatus::kUnreachable, IkStatus::kLocalMinimum,
                               IkStatus::kUnreachable};
  for (int i = 0; i < 3; ++i) {
    const long before = test::g_allocations.load();
    const IkResult r = solver.Solve(targets[i], seed);
    const long used = test::g_allocations.load() - before;
    EXPECT_EQ(r.status, expected[i]) << "target " << i;
    EXPECT_LE(used, 1) << "target " << i << ": " << ToString(r.status);
    if (r.status == IkStatus::kLocalMinimum) {
      EXPECT_GT(r.attempts, 1);
    }
  }
}

}  // namespace
}  // namespace shelly::ik
