// The IK's status agrees with its answer: over 108 000 seeded solves (three target types times
// three kinds of configuration: uniform within the limits, joints at their bounds, joints
// within 1e-3 rad of them), every kConverged answer is within tolerance when its error is
// recomputed from scratch with KDL's forward kinematics (an independent implementation), and
// every answer is within the joint limits. The budget is deliberately small (deterministic,
// 60 iterations, two tolerances) so that many solves end unconverged: the point is that status
// and error agree, not that every target is solved.
#include <gtest/gtest.h>

#include <cmath>
#include <kdl/chainfksolverpos_recursive.hpp>
#include <string>

#include "kdl_reference.h"
#include "random.h"
#include "shelly/ik/lm_ik.h"

namespace shelly::ik {
namespace {

enum class ConfigKind { kUniform, kAtBounds, kNearBounds };

struct Case {
  TargetType type;
  ConfigKind kind;
};

std::string CaseName(const ::testing::TestParamInfo<Case>& info) {
  const char* kinds[] = {"Uniform", "AtBounds", "NearBounds"};
  return std::string(ToString(info.param.type)) + "_" + kinds[static_cast<int>(info.param.kind)];
}

// Implementations round differently: 1e-12 below which the two FKs may disagree (six orders
// of magnitude below the loosest tolerance used).
constexpr double kFkAgreement = 1e-12;
constexpr int kSolvesPerCase = 12000;

class IkStatusPropertyTest : public ::testing::TestWithParam<Case> {
 protected:
  RobotModel model_ = RobotModel::FromUrdfFile(SHELLY_URDF);
  KinematicChain chain_{model_, "base_link", "grabPositionHandR"};
  KDL::Chain kdl_chain_ = test::KdlChain(SHELLY_URDF, "base_link", "grabPositionHandR");
  KDL::ChainFkSolverPos_recursive kdl_fk_{kdl_chain_};

  Eigen::Isometry3d KdlTip(const Eigen::VectorXd& q) {
    KDL::JntArray jq(q.size());
    for (int i = 0; i < q.size(); ++i) jq(i) = q[i];
    KDL::Frame F;
    EXPECT_GE(kdl_fk_.JntToCart(jq, F), 0);
    return test::ToEigen(F);
  }

  Eigen::VectorXd Config(ConfigKind kind, test::Rng* rng) const {
    const Eigen::VectorXd& lo = chain_.lower_limits();
    const Eigen::VectorXd& hi = chain_.upper_limits();
    Eigen::VectorXd q = rng->Within(lo, hi);
    if (kind == ConfigKind::kUniform) return q;
    for (int i = 0; i < q.size(); ++i) {
      const double u = rng->Uniform01();
      if (u < 0.5) continue;  // half the joints stay uniform
      const bool upper = u >= 0.75;
      const double inset = kind == ConfigKind::kAtBounds ? 0.0 : rng->Uniform(0.0, 1e-3);
      q[i] = upper ? hi[i] - inset : lo[i] + inset;
    }
    return q;
  }
};

// Rotation vector of R (radians), written here rather than taken from the solver.
Eigen::Vector3d RotVec(const Eigen::Matrix3d& R) {
  const Eigen::AngleAxisd aa(R);
  return aa.angle() * aa.axis();
}

TEST_P(IkStatusPropertyTest, EveryConvergedAnswerIsWithinToleranceByKdl) {
  const Case c = GetParam();
  test::Rng rng(1000 + 10 * static_cast<int>(c.type) + static_cast<int>(c.kind));
  IkOptions o;
  o.max_time_s = 0.0;
  o.max_iterations = 60;
  LmIkSolver solver(chain_, o);
  int converged = 0, unconverged = 0;
  for (int s = 0; s < kSolvesPerCase; ++s) {
    IkOptions so = o;
    so.tolerance_m = so.tolerance_rad = s % 2 ? 1e-4 : 1e-6;
    so.random_seed = static_cast<std::uint64_t>(s);
    solver.set_options(so);
    const Eigen::VectorXd seed = Config(c.kind, &rng);
    const Eigen::VectorXd q_true = Config(c.kind, &rng);
    IkTarget target;
    // The target as the independent check sees it: constrained components and their values.
    Eigen::Vector3d p_goal = Eigen::Vector3d::Zero();
    Eigen::Matrix3d R_goal = Eigen::Matrix3d::Identity();
    bool check_p = true, check_R = true;
    Eigen::Vector3d axis_T = Eigen::Vector3d::UnitZ(), dir_R = Eigen::Vector3d::UnitZ();
    switch (c.type) {
      case TargetType::kPose6D: {
        const Eigen::Isometry3d X = chain_.TipPose(q_true);
        Vector6d w = Vector6d::Ones();
        if (s % 3 == 0) w.tail<3>().setZero();
        check_R = s % 3 != 0;
        target = IkTarget::Pose6D(X, w);
        p_goal = X.translation();
        R_goal = X.linear();
        break;
      }
      case TargetType::kAlignAxis: {
        axis_T = rng.UnitVector();
        dir_R =
            s % 2 ? rng.UnitVector() : Eigen::Vector3d(chain_.TipPose(q_true).linear() * axis_T);
        target = IkTarget::AlignAxis(axis_T, dir_R);
        check_p = false;
        break;
      }
      case TargetType::kAdvanceAxis: {
        const Eigen::Vector3d dir = rng.UnitVector();
        const double d = rng.Uniform(-0.05, 0.05);
        target = IkTarget::AdvanceAxis(dir, d);
        const Eigen::Isometry3d X0 = KdlTip(seed);
        p_goal = X0.translation() + d * dir;
        R_goal = X0.linear();
        break;
      }
    }
    const IkResult r = solver.Solve(target, seed);
    ASSERT_NE(r.status, IkStatus::kInvalidInput) << r.message;
    for (int i = 0; i < r.q.size(); ++i) {
      ASSERT_GE(r.q[i], chain_.lower_limits()[i]) << "solve " << s;
      ASSERT_LE(r.q[i], chain_.upper_limits()[i]) << "solve " << s;
    }
    if (!r.converged()) {
      ++unconverged;
      continue;
    }
    ++converged;
    const Eigen::Isometry3d X = KdlTip(r.q);
    double t_err = 0.0, r_err = 0.0;  // max |component|
    if (check_p) t_err = (p_goal - X.translation()).cwiseAbs().maxCoeff();
    if (c.type == TargetType::kAlignAxis) {
      const Eigen::Vector3d u = X.linear() * axis_T;
      const Eigen::Vector3d cr = u.cross(dir_R);
      const double angle = std::atan2(cr.norm(), u.dot(dir_R));
      r_err = cr.norm() > 0 ? (angle / cr.norm() * cr).cwiseAbs().maxCoeff() : angle;
    } else if (check_R) {
      r_err = RotVec(R_goal * X.linear().transpose()).cwiseAbs().maxCoeff();
    }
    ASSERT_TRUE(std::isfinite(t_err) && std::isfinite(r_err)) << "solve " << s;
    ASSERT_LE(t_err, so.tolerance_m + kFkAgreement)
        << "solve " << s << ": converged with translation error " << t_err;
    ASSERT_LE(r_err, so.tolerance_rad + kFkAgreement)
        << "solve " << s << ": converged with rotation error " << r_err;
  }
  // Both outcomes were exercised (the small budget leaves some targets unsolved).
  EXPECT_GT(converged, kSolvesPerCase / 4);
  EXPECT_GT(unconverged, 0);
}

INSTANTIATE_TEST_SUITE_P(AllTargetsAndConfigurations, IkStatusPropertyTest,
                         ::testing::Values(Case{TargetType::kPose6D, ConfigKind::kUniform},
                                           Case{TargetType::kPose6D, ConfigKind::kAtBounds},
                                           Case{TargetType::kPose6D, ConfigKind::kNearBounds},
                                           Case{TargetType::kAlignAxis, ConfigKind::kUniform},
                                           Case{TargetType::kAlignAxis, ConfigKind::kAtBounds},
                                           Case{TargetType::kAlignAxis, ConfigKind::kNearBounds},
                                           Case{TargetType::kAdvanceAxis, ConfigKind::kUniform},
                                           Case{TargetType::kAdvanceAxis, ConfigKind::kAtBounds},
                                           Case{TargetType::kAdvanceAxis, ConfigKind::kNearBounds}),
                         CaseName);

}  // namespace
}  // namespace shelly::ik
