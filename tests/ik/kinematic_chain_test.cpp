#include "shelly/ik/kinematic_chain.h"

#include <gtest/gtest.h>

#include "kdl_reference.h"
#include "random.h"
#include "shelly/ik/lm_ik.h"

namespace shelly::ik {
namespace {

struct ChainCase {
  const char* name;
  const char* tip;
  int joints;
};

const ChainCase kChains[] = {{"right_arm", "grabPositionHandR", 7},
                             {"left_arm", "grabPositionHandL", 5},
                             {"head", "rgbd_optical_frame", 2}};

class ShellyChainTest : public ::testing::TestWithParam<ChainCase> {
 protected:
  RobotModel model_ = RobotModel::FromUrdfFile(SHELLY_URDF);
};

TEST_P(ShellyChainTest, ForwardKinematicsMatchesKdlOn1000RandomConfigurations) {
  const KinematicChain chain(model_, "base_link", GetParam().tip);
  ASSERT_EQ(chain.num_joints(), GetParam().joints);
  const KDL::Chain kchain = test::KdlChain(SHELLY_URDF, "base_link", GetParam().tip);
  ASSERT_EQ(static_cast<int>(kchain.getNrOfJoints()), chain.num_joints());
  KDL::ChainFkSolverPos_recursive kfk(kchain);
  ChainWorkspace ws = chain.MakeWorkspace();
  test::Rng rng(42);
  for (int s = 0; s < 1000; ++s) {
    const Eigen::VectorXd q = rng.Within(chain.lower_limits(), chain.upper_limits());
    chain.ForwardKinematics(q, &ws);
    KDL::JntArray kq(chain.num_joints());
    kq.data = q;
    KDL::Frame F;
    ASSERT_GE(kfk.JntToCart(kq, F), 0);
    const Eigen::Isometry3d X_kdl = test::ToEigen(F);
    ASSERT_LT((ws.X_RT.matrix() - X_kdl.matrix()).cwiseAbs().maxCoeff(), 1e-9) << "sample " << s;
  }
}

TEST_P(ShellyChainTest, JacobianMatchesCentralFiniteDifferencesAndKdl) {
  const KinematicChain chain(model_, "base_link", GetParam().tip);
  const int n = chain.num_joints();
  const KDL::Chain kchain = test::KdlChain(SHELLY_URDF, "base_link", GetParam().tip);
  KDL::ChainJntToJacSolver kjac(kchain);
  ChainWorkspace ws = chain.MakeWorkspace();
  Matrix6Xd J(6, n);
  test::Rng rng(3);
  const double h = 1e-6;
  for (int s = 0; s < 300; ++s) {
    const Eigen::VectorXd q = rng.Within(chain.lower_limits(), chain.upper_limits());
    chain.ForwardKinematics(q, &ws);
    chain.Jacobian(ws, &J);
    const Eigen::Isometry3d X0 = ws.X_RT;
    for (int i = 0; i < n; ++i) {
      Eigen::VectorXd qp = q, qm = q;
      qp[i] += h;
      qm[i] -= h;
      const Eigen::Isometry3d Xp = chain.TipPose(qp), Xm = chain.TipPose(qm);
      const Eigen::Vector3d v = (Xp.translation() - Xm.translation()) / (2 * h);
      // Angular: rotation vector of Xp R Xm^T over 2h.
      const Vector6d dR = PoseError(Xm, Xp);
      const Eigen::Vector3d w = dR.tail<3>() / (2 * h);
      ASSERT_LT((J.col(i).head<3>() - v).norm(), 1e-7) << "joint " << i;
      ASSERT_LT((J.col(i).tail<3>() - w).norm(), 1e-7) << "joint " << i;
    }
    KDL::JntArray kq(n);
    kq.data = q;
    KDL::Jacobian kJ(n);
    ASSERT_GE(kjac.JntToJac(kq, kJ), 0);
    ASSERT_LT((J - kJ.data).cwiseAbs().maxCoeff(), 1e-9);
    (void)X0;
  }
}

TEST_P(ShellyChainTest, ChainForwardKinematicsAgreesWithEveryLinkForwardKinematics) {
  const KinematicChain chain(model_, "base_link", GetParam().tip);
  test::Rng rng(5);
  std::vector<Eigen::Isometry3d> X_RL;
  for (int s = 0; s < 100; ++s) {
    const Eigen::VectorXd q_model = rng.Within(model_.lower_limits(), model_.upper_limits());
    model_.ForwardKinematicsAllLinks(q_model, &X_RL);
    Eigen::VectorXd q(chain.num_joints());
    for (int i = 0; i < q.size(); ++i) q[i] = q_model[chain.model_q_indices()[i]];
    const Eigen::Isometry3d X = chain.TipPose(q);
    ASSERT_LT((X.matrix() - X_RL[model_.link_index(GetParam().tip)].matrix()).norm(), 1e-12);
  }
}

INSTANTIATE_TEST_SUITE_P(Shelly, ShellyChainTest, ::testing::ValuesIn(kChains),
                         [](const ::testing::TestParamInfo<ChainCase>& param_info) {
                           return std::string(param_info.param.name);
                         });

// A synthetic chain with prismatic and revolute joints, axes off the coordinate axes and a
// sub-chain whose root is not the model root.
const char* kSynthetic = R"(<robot name="synthetic">
  <link name="world"/><link name="a"/><link name="b"/><link name="c"/><link name="tool"/>
  <joint name="slide" type="prismatic"><parent link="world"/><child link="a"/>
    <origin xyz="0.1 0 0.2" rpy="0.3 0 0"/><axis xyz="0 1 1"/>
    <limit lower="-0.5" upper="0.5" effort="1" velocity="1"/></joint>
  <joint name="turn" type="revolute"><parent link="a"/><child link="b"/>
    <origin xyz="0 0.2 0" rpy="0 0.4 0.1"/><axis xyz="1 1 0"/>
    <limit lower="-2" upper="2" effort="1" velocity="1"/></joint>
  <joint name="spin" type="continuous"><parent link="b"/><child link="c"/>
    <origin xyz="0.3 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/></joint>
  <joint name="fixed_tool" type="fixed"><parent link="c"/><child link="tool"/>
    <origin xyz="0.05 0.02 0.1" rpy="0.1 0.2 0.3"/></joint>
</robot>)";

TEST(SyntheticChainTest, PrismaticAndRevoluteJacobiansMatchFiniteDifferencesAndKdl) {
  const RobotModel model = RobotModel::FromUrdfString(kSynthetic, "synthetic.urdf");
  KDL::Tree tree;
  ASSERT_TRUE(kdl_parser::treeFromString(kSynthetic, tree));
  for (const char* root : {"world", "a"}) {
    const KinematicChain chain(model, root, "tool");
    const int n = chain.num_joints();
    EXPECT_EQ(n, std::string(root) == "world" ? 3 : 2);
    EXPECT_EQ(chain.is_revolute(0), std::string(root) != "world");
    KDL::Chain kchain;
    ASSERT_TRUE(tree.getChain(root, "tool", kchain));
    KDL::ChainFkSolverPos_recursive kfk(kchain);
    KDL::ChainJntToJacSolver kjac(kchain);
    ChainWorkspace ws = chain.MakeWorkspace();
    Matrix6Xd J(6, n);
    test::Rng rng(9);
    for (int s = 0; s < 200; ++s) {
      Eigen::VectorXd q(n);
      for (int i = 0; i < n; ++i) q[i] = rng.Uniform(-0.5, 0.5);
      chain.ForwardKinematics(q, &ws);
      chain.Jacobian(ws, &J);
      KDL::JntArray kq(n);
      kq.data = q;
      KDL::Frame F;
      kfk.JntToCart(kq, F);
      ASSERT_LT((ws.X_RT.matrix() - test::ToEigen(F).matrix()).cwiseAbs().maxCoeff(), 1e-12);
      KDL::Jacobian kJ(n);
      kjac.JntToJac(kq, kJ);
      ASSERT_LT((J - kJ.data).cwiseAbs().maxCoeff(), 1e-12);
      for (int i = 0; i < n; ++i) {
        Eigen::VectorXd qp = q, qm = q;
        qp[i] += 1e-6;
        qm[i] -= 1e-6;
        const Vector6d d = PoseError(chain.TipPose(qm), chain.TipPose(qp)) / 2e-6;
        ASSERT_LT((J.col(i) - d).norm(), 1e-7);
      }
    }
  }
}

TEST(SyntheticChainTest, ContinuousJointHasInfiniteLimitsAndZeroMidpoint) {
  const RobotModel model = RobotModel::FromUrdfString(kSynthetic, "synthetic.urdf");
  const KinematicChain chain(model, "world", "tool");
  EXPECT_TRUE(std::isinf(chain.lower_limits()[2]));
  EXPECT_EQ(chain.mid_limits()[2], 0.0);
  EXPECT_DOUBLE_EQ(chain.mid_limits()[1], 0.0);
}

// The reach bound counts fixed offsets between joint origins (not the one before joint 1) and
// a prismatic joint's largest travel: known answer on a small model, and sampled tips never
// beyond it.
TEST(ReachBoundTest, KnownAnswerWithAPrismaticJoint) {
  const char* xml = R"(<robot name="reach">
  <link name="base"/><link name="l1"/><link name="l2"/><link name="l3"/><link name="tip"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
    <origin xyz="5 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="j2" type="prismatic"><parent link="l1"/><child link="l2"/>
    <origin xyz="0.3 0.4 0"/><axis xyz="1 0 0"/>
    <limit lower="-0.2" upper="0.5" effort="1" velocity="1"/></joint>
  <joint name="j3" type="revolute"><parent link="l2"/><child link="l3"/>
    <origin xyz="0 0 0.1"/><axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" effort="1" velocity="1"/></joint>
  <joint name="f" type="fixed"><parent link="l3"/><child link="tip"/>
    <origin xyz="0 0.2 0"/></joint>
</robot>)";
  const RobotModel model = RobotModel::FromUrdfString(xml, "reach.urdf");
  const KinematicChain chain(model, "base", "tip");
  EXPECT_TRUE(chain.first_joint_origin_R().isApprox(Eigen::Vector3d(5, 0, 0)));
  // |(0.3, 0.4, 0)| + max(|-0.2|, |0.5|) + |(0, 0, 0.1)| + |(0, 0.2, 0)|
  EXPECT_NEAR(chain.reach_bound_m(), 0.5 + 0.5 + 0.1 + 0.2, 1e-15);
  test::Rng rng(4);
  for (int s = 0; s < 10000; ++s) {
    const Eigen::VectorXd q = rng.Within(chain.lower_limits(), chain.upper_limits());
    ASSERT_LE((chain.TipPose(q).translation() - chain.first_joint_origin_R()).norm(),
              chain.reach_bound_m());
  }
}

}  // namespace
}  // namespace shelly::ik
