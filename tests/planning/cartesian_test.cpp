// PlanToolAxisMove on the right arm: straight approach and retreat along the tool axis (line and
// orientation checked independently between the waypoints and along the timed trajectory),
// failures that name the step and the joint (a limit, a singularity, a branch jump, a collision),
// bad input.
#include "shelly/planning/cartesian.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <limits>
#include <memory>
#include <string>

#include "random.h"
#include "shelly/collision/collision_checker.h"
#include "shelly/ik/robot_model.h"
#include "shelly/planning/time_parameterization.h"
#include "shelly_paths.h"

namespace shelly::planning {
namespace {

const ik::RobotModel& Model() {
  static const ik::RobotModel model = ik::RobotModel::FromUrdfFile(SHELLY_URDF);
  return model;
}
const ik::KinematicChain& Arm() {
  static const ik::KinematicChain chain(Model(), "base_link", "grabPositionHandR");
  return chain;
}

// Distance of the tool of q from the line through X_RT0's origin along u_R, and its rotation
// from X_RT0.
void Deviation(const Eigen::VectorXd& q, const Eigen::Isometry3d& X_RT0, const Eigen::Vector3d& u_R,
               double* line_m, double* rot_rad) {
  const Eigen::Isometry3d X = Arm().TipPose(q);
  const Eigen::Vector3d d = X.translation() - X_RT0.translation();
  *line_m = (d - d.dot(u_R) * u_R).norm();
  *rot_rad = Eigen::AngleAxisd(X_RT0.linear().transpose() * X.linear()).angle();
}

// Seeded configurations spread over the limits; the moves below start from them.
std::vector<Eigen::VectorXd> Starts(int count) {
  test::Rng rng(3);
  std::vector<Eigen::VectorXd> qs;
  for (int i = 0; i < count; ++i)
    qs.push_back(rng.Within(Arm().lower_limits(), Arm().upper_limits()));
  return qs;
}

TEST(PlanToolAxisMove, TenCentimetreApproachAlongToolZStaysOnTheLine) {
  int ok = 0;
  double all_line = 0, all_rot = 0, timed_line = 0, timed_rot = 0;
  for (const Eigen::VectorXd& q0 : Starts(20)) {
    const CartesianResult r =
        PlanToolAxisMove(Arm(), q0, Eigen::Vector3d::UnitZ(), 0.10, 0.005, 0.2);
    ASSERT_NE(r.status, CartesianStatus::kInvalidInput) << r.message;
    EXPECT_EQ(r.steps, 20);
    const Eigen::Isometry3d X_RT0 = Arm().TipPose(q0);
    const Eigen::Vector3d u_R = X_RT0.linear().col(2);
    if (r.status != CartesianStatus::kOk) {
      // A failure names its step (and the waypoints stop before it).
      EXPECT_GE(r.failed_step, 1);
      EXPECT_LE(r.failed_step, 20);
      EXPECT_EQ(r.waypoints.size(), static_cast<size_t>(r.failed_step));
      EXPECT_EQ(r.message.rfind("step " + std::to_string(r.failed_step) + " of 20", 0), 0u)
          << r.message;
      if (r.status == CartesianStatus::kJointJump || r.status == CartesianStatus::kIkFailed) {
        ASSERT_GE(r.failed_joint, 0) << r.message;
        EXPECT_EQ(r.failed_joint_name, Arm().joint_names()[r.failed_joint]);
        EXPECT_NE(r.message.find(r.failed_joint_name), std::string::npos) << r.message;
      }
      continue;
    }
    ++ok;
    ASSERT_EQ(r.waypoints.size(), 21u);
    EXPECT_EQ(r.waypoints.front(), q0);
    EXPECT_EQ(r.distance_done_m, 0.10);
    // The end: 10 cm along the tool's z, to the IK's tolerance.
    const Eigen::Isometry3d X_end = Arm().TipPose(r.waypoints.back());
    EXPECT_LT((X_end.translation() - (X_RT0.translation() + 0.10 * u_R)).norm(), 1e-5);
    // Between the waypoints (the joint-space lines a controller follows), 10 points a step.
    double worst_line = 0, worst_rot = 0;
    for (size_t k = 1; k < r.waypoints.size(); ++k) {
      EXPECT_LE((r.waypoints[k] - r.waypoints[k - 1]).cwiseAbs().maxCoeff(), 0.2);
      for (int j = 0; j <= 10; ++j) {
        const Eigen::VectorXd q =
            r.waypoints[k - 1] + (j / 10.0) * (r.waypoints[k] - r.waypoints[k - 1]);
        double line_m, rot_rad;
        Deviation(q, X_RT0, u_R, &line_m, &rot_rad);
        worst_line = std::max(worst_line, line_m);
        worst_rot = std::max(worst_rot, rot_rad);
      }
    }
    EXPECT_LE(worst_line, 1e-3);
    EXPECT_LE(worst_rot, 1e-3);
    all_line = std::max(all_line, worst_line);
    all_rot = std::max(all_rot, worst_rot);
    // Timed with small blends, the tool still keeps to the line.
    TimingOptions timing;
    timing.max_deviation_rad = 1e-3;
    const TimingResult t = TimeParameterize(r.waypoints, ChainLimits(Arm()), timing);
    ASSERT_EQ(t.status, TimingStatus::kOk) << t.message;
    for (double time = 0; time <= t.trajectory.duration_s(); time += 1e-3) {
      double line_m, rot_rad;
      Deviation(t.trajectory.Sample(time).q, X_RT0, u_R, &line_m, &rot_rad);
      EXPECT_LE(line_m, 1e-3) << time;
      EXPECT_LE(rot_rad, 1e-3) << time;
      timed_line = std::max(timed_line, line_m);
      timed_rot = std::max(timed_rot, rot_rad);
    }
  }
  EXPECT_GE(ok, 8);  // 11 of the 20 seeded starts when written
  std::printf(
      "%d of 20 moves ok; worst between waypoints %.3g m, %.3g rad; timed %.3g m, %.3g rad\n", ok,
      all_line, all_rot, timed_line, timed_rot);
}

TEST(PlanToolAxisMove, SameInputsSameAnswer) {
  for (const Eigen::VectorXd& q0 : Starts(6)) {
    const CartesianResult a =
        PlanToolAxisMove(Arm(), q0, Eigen::Vector3d::UnitZ(), 0.10, 0.005, 0.2);
    const CartesianResult b =
        PlanToolAxisMove(Arm(), q0, Eigen::Vector3d::UnitZ(), 0.10, 0.005, 0.2);
    EXPECT_EQ(a.status, b.status);
    EXPECT_EQ(a.message, b.message);
    ASSERT_EQ(a.waypoints.size(), b.waypoints.size());
    for (size_t k = 0; k < a.waypoints.size(); ++k) EXPECT_EQ(a.waypoints[k], b.waypoints[k]);
  }
}

TEST(PlanToolAxisMove, RetreatComesBackAlongTheLine) {
  const Eigen::VectorXd q0 = Starts(3)[2];
  const CartesianResult in =
      PlanToolAxisMove(Arm(), q0, Eigen::Vector3d::UnitZ(), 0.05, 0.005, 0.2);
  ASSERT_EQ(in.status, CartesianStatus::kOk) << in.message;
  const CartesianResult out =
      PlanToolAxisMove(Arm(), in.waypoints.back(), Eigen::Vector3d::UnitZ(), -0.05, 0.005, 0.2);
  ASSERT_EQ(out.status, CartesianStatus::kOk) << out.message;
  EXPECT_EQ(out.distance_done_m, -0.05);
  const ik::Vector6d e = ik::PoseError(Arm().TipPose(q0), Arm().TipPose(out.waypoints.back()));
  EXPECT_LT(e.head<3>().norm(), 2e-5);
  EXPECT_LT(e.tail<3>().norm(), 2e-4);
}

TEST(PlanToolAxisMove, StretchingTheStraightArmFailsNamingTheElbow) {
  // Elbow 0.02 rad (its limit is 0.01): the arm is nearly straight; moving the tool away from
  // the shoulder needs the elbow past its limit (a singularity at 0).
  Eigen::VectorXd q = Arm().home();
  q[3] = 0.02;
  ik::ChainWorkspace ws = Arm().MakeWorkspace();
  Arm().ForwardKinematics(q, &ws);
  const Eigen::Vector3d out_R = (ws.X_RT.translation() - ws.p_RJ[0]).normalized();
  const Eigen::Vector3d axis_T = ws.X_RT.linear().transpose() * out_R;
  const CartesianResult r = PlanToolAxisMove(Arm(), q, axis_T, 0.10, 0.005, 0.2);
  EXPECT_EQ(r.status, CartesianStatus::kIkFailed) << r.message;
  EXPECT_EQ(r.failed_step, 1);
  EXPECT_EQ(r.failed_joint_name, "rightElbow") << r.message;
  EXPECT_NE(r.message.find("step 1 of 20"), std::string::npos) << r.message;
  EXPECT_NE(r.message.find("rightElbow"), std::string::npos) << r.message;
  EXPECT_EQ(r.waypoints.size(), 1u);
}

TEST(PlanToolAxisMove, MovingIntoALimitNamesTheJointAtIt) {
  Eigen::VectorXd q = Arm().home();
  q[4] = Arm().lower_limits()[4];  // rightForeArm at its lower limit
  const CartesianResult r = PlanToolAxisMove(Arm(), q, Eigen::Vector3d::UnitX(), 0.05, 0.005, 0.2);
  EXPECT_EQ(r.status, CartesianStatus::kIkFailed) << r.message;
  EXPECT_EQ(r.failed_step, 1);
  EXPECT_EQ(r.failed_joint_name, "rightForeArm") << r.message;
  EXPECT_NE(r.message.find("at a limit: rightForeArm"), std::string::npos) << r.message;
}

TEST(PlanToolAxisMove, AJumpToAnotherBranchIsRefusedNamingTheJoint) {
  Eigen::VectorXd q = Arm().home();
  q[4] = Arm().upper_limits()[4];  // rightForeArm at its upper limit: the IK's answer flips
  const CartesianResult r = PlanToolAxisMove(Arm(), q, Eigen::Vector3d::UnitY(), 0.05, 0.005, 0.2);
  ASSERT_EQ(r.status, CartesianStatus::kJointJump) << r.message;
  EXPECT_EQ(r.failed_step, 1);
  EXPECT_EQ(r.failed_joint_name, "rightShoulder3");
  EXPECT_GT(std::abs(r.failed_joint_change_rad), 1.0);
  EXPECT_NE(r.message.find("joint 'rightShoulder3' would jump"), std::string::npos) << r.message;
  // A jump limit below what any step needs fails at step 1 too, naming the joint that moves most.
  const CartesianResult tight =
      PlanToolAxisMove(Arm(), Starts(3)[2], Eigen::Vector3d::UnitZ(), 0.10, 0.005, 1e-4);
  ASSERT_EQ(tight.status, CartesianStatus::kJointJump) << tight.message;
  EXPECT_EQ(tight.failed_step, 1);
  const CartesianResult loose =
      PlanToolAxisMove(Arm(), Starts(3)[2], Eigen::Vector3d::UnitZ(), 0.005, 0.005, 0.2);
  ASSERT_EQ(loose.status, CartesianStatus::kOk);
  const Eigen::VectorXd dq = loose.waypoints[1] - loose.waypoints[0];
  int worst = 0;
  dq.cwiseAbs().maxCoeff(&worst);
  EXPECT_EQ(tight.failed_joint, worst);
  EXPECT_EQ(tight.failed_joint_change_rad, dq[worst]);
}

TEST(PlanToolAxisMove, ACollisionOnTheLineStopsTheMoveNamingTheObject) {
  auto geometry =
      std::make_shared<collision::RobotGeometry>(collision::RobotGeometry::Load(Model()));
  const auto acm = collision::AllowedCollisionMatrix::Load(test::ShippedAcmPath(), &Model());
  collision::World world;
  const collision::CollisionChecker free_checker(Model(), geometry, acm, &world);
  // The first seeded collision-free start whose move stays free (uniform configurations are
  // mostly in self-collision: the elbow against the shoulder).
  auto context = free_checker.MakeContext();
  Eigen::VectorXd q0;
  test::Rng rng(7);
  for (int i = 0; i < 500 && q0.size() == 0; ++i) {
    const Eigen::VectorXd q = rng.Within(Arm().lower_limits(), Arm().upper_limits());
    if (free_checker.Check(q, &context).in_collision) continue;
    const CartesianResult free_move =
        PlanToolAxisMove(Arm(), q, Eigen::Vector3d::UnitZ(), 0.10, 0.005, 0.2, &free_checker);
    if (free_move.status == CartesianStatus::kOk) q0 = q;
  }
  ASSERT_EQ(q0.size(), 7);
  const Eigen::Isometry3d X_RT0 = Arm().TipPose(q0);
  const Eigen::Vector3d u_R = X_RT0.linear().col(2);

  Eigen::Isometry3d X_WO = Eigen::Isometry3d::Identity();
  X_WO.translation() = X_RT0.translation() + 0.09 * u_R;  // a 2 cm cube 9 cm ahead
  world.AddBox("obstacle", Eigen::Vector3d::Constant(0.02), X_WO);
  const collision::CollisionChecker checker(Model(), geometry, acm, &world);
  const CartesianResult r =
      PlanToolAxisMove(Arm(), q0, Eigen::Vector3d::UnitZ(), 0.10, 0.005, 0.2, &checker);
  ASSERT_EQ(r.status, CartesianStatus::kCollision) << r.message;
  // Not at the start (the cube's near face is 8 cm ahead of the grab point, which sits between
  // the fingers: step 18 of 20 when written); the steps before it are free.
  EXPECT_GE(r.failed_step, 2);
  EXPECT_EQ(r.waypoints.size(), static_cast<size_t>(r.failed_step));
  auto ctx = checker.MakeContext();
  for (size_t k = 1; k < r.waypoints.size(); ++k) {
    EXPECT_TRUE(checker.CheckMotion(r.waypoints[k - 1], r.waypoints[k], 0.005, &ctx).valid) << k;
  }
  EXPECT_NE(r.message.find("obstacle"), std::string::npos) << r.message;

  const ik::KinematicChain wrist(Model(), "base_link", "rightWrist2_link");
  const CartesianResult mismatch =
      PlanToolAxisMove(wrist, q0, Eigen::Vector3d::UnitZ(), 0.10, 0.005, 0.2, &checker);
  EXPECT_EQ(mismatch.status, CartesianStatus::kInvalidInput);
  EXPECT_NE(mismatch.message.find("checker"), std::string::npos) << mismatch.message;
}

TEST(PlanToolAxisMove, BadInputIsAStatusNamingTheArgument) {
  const Eigen::VectorXd q = Arm().home();
  const Eigen::Vector3d z = Eigen::Vector3d::UnitZ();
  auto expect_invalid = [](const CartesianResult& r, const std::string& needle) {
    EXPECT_EQ(r.status, CartesianStatus::kInvalidInput) << needle;
    EXPECT_NE(r.message.find(needle), std::string::npos) << r.message;
    EXPECT_EQ(r.failed_step, -1);
  };
  const double nan = std::nan("");
  expect_invalid(PlanToolAxisMove(Arm(), Eigen::VectorXd::Zero(6), z, 0.1, 0.005, 0.2),
                 "q_start: size 6");
  Eigen::VectorXd bad = q;
  bad[2] = nan;
  expect_invalid(PlanToolAxisMove(Arm(), bad, z, 0.1, 0.005, 0.2), "rightShoulder3");
  bad = q;
  bad[3] = -1.0;
  expect_invalid(PlanToolAxisMove(Arm(), bad, z, 0.1, 0.005, 0.2), "outside its limits");
  expect_invalid(PlanToolAxisMove(Arm(), q, Eigen::Vector3d::Zero(), 0.1, 0.005, 0.2), "axis_T");
  expect_invalid(PlanToolAxisMove(Arm(), q, Eigen::Vector3d(nan, 0, 1), 0.1, 0.005, 0.2), "axis_T");
  expect_invalid(PlanToolAxisMove(Arm(), q, z, nan, 0.005, 0.2), "distance_m");
  expect_invalid(PlanToolAxisMove(Arm(), q, z, 11.0, 0.005, 0.2), "distance_m");
  expect_invalid(PlanToolAxisMove(Arm(), q, z, 0.1, 0.0, 0.2), "step_m");
  expect_invalid(PlanToolAxisMove(Arm(), q, z, 10.0, 1e-5, 0.2), "at most 100000");
  expect_invalid(PlanToolAxisMove(Arm(), q, z, 0.1, 0.005, -1.0), "max_joint_jump_rad");
  CartesianOptions o;
  o.max_line_deviation_m = 0;
  expect_invalid(PlanToolAxisMove(Arm(), q, z, 0.1, 0.005, 0.2, nullptr, o),
                 "max_line_deviation_m");
  o = {};
  o.max_rotation_deviation_rad = nan;
  expect_invalid(PlanToolAxisMove(Arm(), q, z, 0.1, 0.005, 0.2, nullptr, o),
                 "max_rotation_deviation_rad");
  o = {};
  o.line_checks_per_step = -1;
  expect_invalid(PlanToolAxisMove(Arm(), q, z, 0.1, 0.005, 0.2, nullptr, o),
                 "line_checks_per_step");
  o = {};
  o.collision_step_m = 0;
  expect_invalid(PlanToolAxisMove(Arm(), q, z, 0.1, 0.005, 0.2, nullptr, o), "collision_step_m");
  // Distance 0: no step, the start alone.
  const CartesianResult none = PlanToolAxisMove(Arm(), q, z, 0.0, 0.005, 0.2);
  EXPECT_EQ(none.status, CartesianStatus::kOk);
  EXPECT_EQ(none.steps, 0);
  ASSERT_EQ(none.waypoints.size(), 1u);
}

TEST(PlanToolAxisMove, OffLineStepsAreRefused) {
  // A 5 mm step whose joint-space interpolation turns the tool by more than 1e-3 rad (seeded
  // start 12, step 4, when written) passes when the rotation tolerance is relaxed and is cured
  // by smaller steps.
  const Eigen::VectorXd q0 = Starts(13)[12];
  const CartesianResult r = PlanToolAxisMove(Arm(), q0, Eigen::Vector3d::UnitZ(), 0.10, 0.005, 0.2);
  ASSERT_EQ(r.status, CartesianStatus::kOffLine) << r.message;
  EXPECT_GT(r.max_rotation_deviation_rad, 1e-3);
  EXPECT_NE(r.message.find("leaves the line"), std::string::npos);
  CartesianOptions relaxed;
  relaxed.max_rotation_deviation_rad = 1e-2;
  const CartesianResult r2 =
      PlanToolAxisMove(Arm(), q0, Eigen::Vector3d::UnitZ(), 0.10, 0.005, 0.2, nullptr, relaxed);
  EXPECT_GT(r2.failed_step == -1 ? 21 : r2.failed_step, r.failed_step) << r2.message;
  const CartesianResult fine =
      PlanToolAxisMove(Arm(), q0, Eigen::Vector3d::UnitZ(), 0.10, 0.001, 0.2);
  EXPECT_GT(fine.failed_step == -1 ? 1000 : fine.failed_step, 5 * r.failed_step) << fine.message;
}

// PlanVerticalMoveYawFree: from seeded starts, every move that succeeds keeps the tool on the
// vertical through its start and untilted (the angle R_RT R_RT0^T turns e_z by), checked here
// independently at 10 points a step; its yaw about z changes by at most max_yaw_step_rad a step;
// its end is distance_m up to the IK's tolerance; a failure names its step; and where the 6-D
// line fails and the yaw-free one holds, the held tool only turned about z. Bad input: a status.
TEST(PlanVerticalMoveYawFree, TheToolRisesOnTheVerticalUntiltedWithItsYawBounded) {
  int ok = 0, ok_where_6d_fails = 0;
  double worst_line = 0, worst_tilt = 0;
  for (const Eigen::VectorXd& q0 : Starts(20)) {
    const CartesianResult r = PlanVerticalMoveYawFree(Arm(), q0, 0.10, 0.005, 0.2, 0.05);
    ASSERT_NE(r.status, CartesianStatus::kInvalidInput) << r.message;
    EXPECT_EQ(r.steps, 20);
    if (r.status != CartesianStatus::kOk) {
      EXPECT_GE(r.failed_step, 1);
      EXPECT_EQ(r.waypoints.size(), static_cast<size_t>(r.failed_step));
      EXPECT_EQ(r.message.rfind("step " + std::to_string(r.failed_step) + " of 20", 0), 0u)
          << r.message;
      continue;
    }
    ++ok;
    const Eigen::Isometry3d X_RT0 = Arm().TipPose(q0);
    const Eigen::Vector3d up = Eigen::Vector3d::UnitZ();
    ASSERT_EQ(r.waypoints.size(), 21u);
    EXPECT_LT((Arm().TipPose(r.waypoints.back()).translation() -
               (X_RT0.translation() + 0.10 * up)).norm(),
              std::sqrt(3.0) * 1e-5);  // the IK's tolerance is 1e-5 m per component
    double yaw_prev = 0;
    for (size_t k = 1; k < r.waypoints.size(); ++k) {
      EXPECT_LE((r.waypoints[k] - r.waypoints[k - 1]).cwiseAbs().maxCoeff(), 0.2);
      for (int j = 0; j <= 10; ++j) {
        const Eigen::VectorXd q =
            r.waypoints[k - 1] + (j / 10.0) * (r.waypoints[k] - r.waypoints[k - 1]);
        const Eigen::Isometry3d X = Arm().TipPose(q);
        const Eigen::Vector3d d = X.translation() - X_RT0.translation();
        worst_line = std::max(worst_line, (d - d.dot(up) * up).norm());
        const Eigen::Vector3d ez = X.linear() * X_RT0.linear().transpose() * up;
        worst_tilt = std::max(worst_tilt, std::acos(std::min(1.0, ez.dot(up))));
      }
      // The yaw at the waypoint: the angle the start-relative rotation turns e_x about z by.
      const Eigen::Vector3d ex =
          Arm().TipPose(r.waypoints[k]).linear() * X_RT0.linear().transpose() *
          Eigen::Vector3d::UnitX();
      const double yaw = std::atan2(ex.y(), ex.x());
      EXPECT_LE(std::abs(std::remainder(yaw - yaw_prev, 2 * M_PI)), 0.05 + 1e-3) << k;
      yaw_prev = yaw;
    }
    const CartesianResult six = PlanToolAxisMove(
        Arm(), q0, X_RT0.linear().transpose() * up, 0.10, 0.005, 0.2);
    ok_where_6d_fails += six.status != CartesianStatus::kOk;
  }
  EXPECT_LE(worst_line, 1e-3);
  EXPECT_LE(worst_tilt, 1e-3);
  EXPECT_GE(ok, 1);
  std::printf("%d of 20 vertical moves ok (%d where the 6-D line fails); worst %.3g m, %.3g rad tilt\n",
              ok, ok_where_6d_fails, worst_line, worst_tilt);
  const Eigen::VectorXd q = Arm().home();
  EXPECT_EQ(PlanVerticalMoveYawFree(Arm(), q, 0.1, 0.005, 0.2, 0.0).status,
            CartesianStatus::kInvalidInput);
  EXPECT_EQ(PlanVerticalMoveYawFree(Arm(), q, 0.1, -1.0, 0.2, 0.05).status,
            CartesianStatus::kInvalidInput);
  EXPECT_EQ(PlanVerticalMoveYawFree(Arm(), Eigen::VectorXd::Zero(6), 0.1, 0.005, 0.2, 0.05).status,
            CartesianStatus::kInvalidInput);
}

// The yaw-free vertical move's header: "Invalid input as for PlanToolAxisMove" (a status naming
// the argument, never a throw) and, with PlanToolAxisMove's deterministic IK, the same inputs
// give the same answer.
TEST(PlanVerticalMoveYawFree, BadInputIsAStatusNamingTheArgument) {
  const Eigen::VectorXd q = Arm().home();
  auto expect_invalid = [](const CartesianResult& r, const std::string& needle) {
    EXPECT_EQ(r.status, CartesianStatus::kInvalidInput) << needle;
    EXPECT_NE(r.message.find(needle), std::string::npos) << r.message;
    EXPECT_EQ(r.failed_step, -1);
  };
  const double nan = std::nan(""), inf = std::numeric_limits<double>::infinity();
  expect_invalid(PlanVerticalMoveYawFree(Arm(), Eigen::VectorXd::Zero(6), 0.1, 0.005, 0.2, 0.05),
                 "q_start: size 6");
  Eigen::VectorXd bad = q;
  bad[2] = nan;
  expect_invalid(PlanVerticalMoveYawFree(Arm(), bad, 0.1, 0.005, 0.2, 0.05), "rightShoulder3");
  bad = q;
  bad[3] = -1.0;
  expect_invalid(PlanVerticalMoveYawFree(Arm(), bad, 0.1, 0.005, 0.2, 0.05), "outside its limits");
  expect_invalid(PlanVerticalMoveYawFree(Arm(), q, nan, 0.005, 0.2, 0.05), "distance_m");
  expect_invalid(PlanVerticalMoveYawFree(Arm(), q, inf, 0.005, 0.2, 0.05), "distance_m");
  expect_invalid(PlanVerticalMoveYawFree(Arm(), q, -11.0, 0.005, 0.2, 0.05), "distance_m");
  expect_invalid(PlanVerticalMoveYawFree(Arm(), q, 0.1, nan, 0.2, 0.05), "step_m");
  expect_invalid(PlanVerticalMoveYawFree(Arm(), q, 10.0, 1e-5, 0.2, 0.05), "at most 100000");
  expect_invalid(PlanVerticalMoveYawFree(Arm(), q, 0.1, 0.005, nan, 0.05), "max_joint_jump_rad");
  expect_invalid(PlanVerticalMoveYawFree(Arm(), q, 0.1, 0.005, 0.2, nan), "max_yaw_step_rad");
  expect_invalid(PlanVerticalMoveYawFree(Arm(), q, 0.1, 0.005, 0.2, -inf), "max_yaw_step_rad");
  CartesianOptions o;
  o.max_line_deviation_m = nan;
  expect_invalid(PlanVerticalMoveYawFree(Arm(), q, 0.1, 0.005, 0.2, 0.05, nullptr, o),
                 "max_line_deviation_m");
  o = {};
  o.collision_step_m = -1;
  expect_invalid(PlanVerticalMoveYawFree(Arm(), q, 0.1, 0.005, 0.2, 0.05, nullptr, o),
                 "collision_step_m");
}

TEST(PlanVerticalMoveYawFree, SameInputsSameAnswer) {
  int ok = 0;
  for (const Eigen::VectorXd& q : Starts(20)) {  // the seeded starts above, ok or not
    const CartesianResult a = PlanVerticalMoveYawFree(Arm(), q, 0.1, 0.005, 0.2, 0.05);
    const CartesianResult b = PlanVerticalMoveYawFree(Arm(), q, 0.1, 0.005, 0.2, 0.05);
    EXPECT_EQ(a.status, b.status);
    EXPECT_EQ(a.message, b.message);
    ASSERT_EQ(a.waypoints.size(), b.waypoints.size());
    for (size_t k = 0; k < a.waypoints.size(); ++k) EXPECT_EQ(a.waypoints[k], b.waypoints[k]) << k;
    ok += a.status == CartesianStatus::kOk;
  }
  EXPECT_GE(ok, 1);  // the whole 21-waypoint answer repeats somewhere
}

}  // namespace
}  // namespace shelly::planning
