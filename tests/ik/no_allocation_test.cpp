// Hot paths allocate nothing: forward kinematics, the Jacobian, and the LM iterations (Solve
// allocates its result only, however many iterations it runs). Counts every global operator
// new in this executable.
#include <gtest/gtest.h>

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

TEST(NoAllocationTest, SolveAllocationsDoNotGrowWithIterations) {
  const RobotModel model = RobotModel::FromUrdfFile(SHELLY_URDF);
  const KinematicChain chain(model, "base_link", "grabPositionHandR");
  IkOptions o;
  o.max_time_s = 0.0;
  o.max_iterations = 5000;
  LmIkSolver solver(chain, o);
  test::Rng rng(2);
  Eigen::Isometry3d far = Eigen::Isometry3d::Identity();
  far.translation() << 2.0, 0.0, 1.0;  // unreachable: runs the whole iteration budget
  std::vector<IkTarget> targets = {IkTarget::Pose6D(far)};
  for (int i = 0; i < 20; ++i) {
    targets.push_back(
        IkTarget::Pose6D(chain.TipPose(rng.Within(chain.lower_limits(), chain.upper_limits()))));
  }
  targets.push_back(IkTarget::AlignAxis(Eigen::Vector3d::UnitZ(), Eigen::Vector3d::UnitX()));
  const Eigen::VectorXd seed = chain.mid_limits();
  long reference = -1;
  for (const auto& t : targets) {
    const long before = test::g_allocations.load();
    const IkResult r = solver.Solve(t, seed);
    const long used = test::g_allocations.load() - before;
    if (reference < 0) {
      reference = used;
      EXPECT_EQ(r.iterations, 5000);
    }
    EXPECT_EQ(used, reference) << "iterations " << r.iterations;
  }
  EXPECT_LE(reference, 2);  // the result's joint vector
}

}  // namespace
}  // namespace shelly::ik
