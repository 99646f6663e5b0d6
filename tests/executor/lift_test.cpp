// The lift (grasp_task.h): its first part moves only joints whose gears sit on the side it
// turns them (PreLiftPath), the rest's motor path stays inside the limits (ShiftedWithinLimits),
// and bench grasp seed 1 tasks whose lift failed now lift the mug touching nothing: task 10
// (the mug dipped 1.2 mm into the table when a reversing joint's wider true band held it at the
// lift's start) and task 4's plan (the take-up's shift put rightWrist2's motor past its limit).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <string>
#include <utility>
#include <vector>

#include "grasp_bench.h"
#include "grasp_bench_runner.h"
#include "shelly/executor/grasp_task.h"
#include "shelly/ik/kinematic_chain.h"
#include "shelly/ik/robot_model.h"
#include "bench_task.h"
#include "shelly_paths.h"

namespace shelly::executor {
namespace {

TEST(LiftLimits, ShiftedPathHeldAtTheLimitsWithTheOvershootReported) {
  const Eigen::VectorXd lower = Eigen::Vector2d(-0.1, -1.0), upper = Eigen::Vector2d(1.5, 1.0);
  const std::vector<Eigen::VectorXd> path = {Eigen::Vector2d(0.0248, 0.5),
                                             Eigen::Vector2d(-0.05, 0.7),
                                             Eigen::Vector2d(-0.1, 0.9)};
  const Eigen::VectorXd shift = Eigen::Vector2d(-0.0044, 0.02);
  const Eigen::VectorXd over = LiftLimitOvershoot(path, shift, lower, upper);
  EXPECT_NEAR(over[0], 0.0044, 1e-12);
  EXPECT_NEAR(over[1], 0.0, 1e-12);  // 0.92 < 1.0
  const auto held = ShiftedWithinLimits(path, shift, lower, upper);
  ASSERT_EQ(held.size(), 3u);
  EXPECT_NEAR(held[0][0], 0.0204, 1e-12);
  EXPECT_NEAR(held[1][0], -0.0544, 1e-12);
  EXPECT_DOUBLE_EQ(held[2][0], -0.1);  // held at the limit
  EXPECT_NEAR(held[2][1], 0.92, 1e-12);
  EXPECT_EQ(LiftLimitOvershoot(held, Eigen::Vector2d::Zero(), lower, upper).maxCoeff(), 0.0);
}

// LiftMotorPath on a line that turns joints 0 and 1 up for 50 mm (0.01 rad per 5 mm waypoint)
// and back down for 50 mm, joint 2 up throughout; band 0.06 rad, so the assumed crossing is
// 0.03 rad. Joint 0 was crossed past it by the take-up (0.045), joint 1 short (0.015), joint 2
// exactly. Before the turn: joint 0 waits at 0.045 until the assumed line (line + 0.03) passes
// it, joint 1 catches up from 20 mm over 20 mm; after the turn, both motors sit the assumed band
// below the line's assumed crossing (line - 0.03: their outputs follow the line down), never
// held where they stood (a held motor left bench seed 1 task 35's mug 41 mm up for 100).
TEST(LiftMotorPath, AJointTheLineTurnsBackCrossesItsBandAndIsNeverHeld) {
  std::vector<Eigen::VectorXd> line;
  for (int k = 0; k <= 20; ++k) {
    const double up = 0.01 * std::min(k, 10) - 0.01 * std::max(0, k - 10);
    line.push_back(Eigen::Vector3d(up, up, 0.01 * k));
  }
  const Eigen::Vector3d dir(1, 1, 1), shift(0.045, 0.015, 0.03), assumed(0.03, 0.03, 0.03);
  const Eigen::Vector3d band = Eigen::Vector3d::Constant(0.06);
  const Eigen::Vector3d lower = Eigen::Vector3d::Constant(-1), upper = Eigen::Vector3d::Constant(1);
  const LiftMotorPathResult r = LiftMotorPath(line, dir, shift, assumed, band, lower, upper);
  ASSERT_EQ(r.path.size(), line.size());
  ASSERT_EQ(r.reversed.size(), 2u);
  EXPECT_EQ(r.reversed[0], std::make_pair(0, 11));
  EXPECT_EQ(r.reversed[1], std::make_pair(1, 11));
  for (int k = 0; k <= 20; ++k) {
    const double l = line[k][0], a = std::clamp((0.005 * k - 0.02) / 0.02, 0.0, 1.0);
    if (k <= 10) {
      EXPECT_NEAR(r.path[k][0], std::max(0.045, l + 0.03), 1e-12) << k;
      EXPECT_NEAR(r.path[k][1], l + 0.015 + a * 0.015, 1e-12) << k;
    } else {
      EXPECT_NEAR(r.path[k][0], l - 0.03, 1e-12) << k;
      EXPECT_NEAR(r.path[k][1], l - 0.03, 1e-12) << k;
      EXPECT_LT(r.path[k][0], r.path[k - 1][0]) << k;  // it moves with the line: never held
    }
    EXPECT_NEAR(r.path[k][2], line[k][2] + 0.03, 1e-12) << k;
  }
}

struct Chain {
  ik::RobotModel model = ik::RobotModel::FromUrdfFile(SHELLY_URDF);
  ik::KinematicChain chain{model, "base_link", "grasp_frame"};
};

// A configuration away from the limits and from home's singular stretch.
Eigen::VectorXd GraspQ(const ik::KinematicChain& c) {
  Eigen::VectorXd q = c.mid_limits();
  const Eigen::VectorXd h = c.home();
  for (int j = 0; j < q.size(); ++j)
    q[j] = std::min(0.5 * (q[j] + h[j]) + 0.1, c.upper_limits()[j] - 0.05);
  return q;
}

void ExpectLiftInvariants(const ik::KinematicChain& c, const std::vector<Eigen::VectorXd>& p,
                          const std::vector<PreLiftFreedom>& f) {
  const Eigen::Isometry3d X0 = c.TipPose(p.front());
  for (size_t k = 1; k < p.size(); ++k) {
    const Eigen::Isometry3d X = c.TipPose(p[k]);
    EXPECT_NEAR(X.translation().z() - X0.translation().z(), 1e-3 * static_cast<double>(k), 1e-5);
    const Eigen::AngleAxisd aa(X0.linear() * X.linear().transpose());
    const Eigen::Vector3d w = aa.angle() * aa.axis();
    EXPECT_LE(std::max(std::abs(w.x()), std::abs(w.y())), 1e-4);
    // No slide: each step's sideways motion at most twice its rise.
    const Eigen::Isometry3d Xp = c.TipPose(p[k - 1]);
    EXPECT_LE((X.translation() - Xp.translation()).head<2>().norm(),
              2 * (X.translation().z() - Xp.translation().z()) + 1e-9)
        << "step " << k;
    for (int j = 0; j < c.num_joints(); ++j) {
      const double d = p[k][j] - p[k - 1][j];
      if (f[j] == PreLiftFreedom::kLocked) {
        EXPECT_EQ(d, 0.0) << "joint " << j;
      } else if (f[j] == PreLiftFreedom::kUpOnly) {
        EXPECT_GE(d, 0.0) << "joint " << j << " step " << k;
      } else if (f[j] == PreLiftFreedom::kDownOnly) {
        EXPECT_LE(d, 0.0) << "joint " << j << " step " << k;
      }
      EXPECT_GE(p[k][j], c.lower_limits()[j]);
      EXPECT_LE(p[k][j], c.upper_limits()[j]);
    }
  }
}

TEST(PreLift, EveryJointFreeRisesTheWholeHeightHoldingRollAndPitch) {
  const Chain c;
  const std::vector<PreLiftFreedom> f(c.chain.num_joints(), PreLiftFreedom::kFree);
  const auto p = PreLiftPath(c.chain, GraspQ(c.chain), f, 0.012, 0.001);
  ASSERT_EQ(p.size(), 13u);
  ExpectLiftInvariants(c.chain, p, f);
}

TEST(PreLift, EveryJointMovesOnlyTheWayItsGearsAllowOverSeededSides) {
  const Chain c;
  const int n = c.chain.num_joints();
  int full = 0;
  for (unsigned seed = 0; seed < 64; ++seed) {
    std::vector<PreLiftFreedom> f(n);
    unsigned x = seed * 2654435761u + 12345u;
    for (int j = 0; j < n; ++j) {
      x = x * 1103515245u + 12345u;
      f[j] = (x >> 16) % 2 == 0 ? PreLiftFreedom::kUpOnly : PreLiftFreedom::kDownOnly;
    }
    if (seed % 8 == 0) f[seed % n] = PreLiftFreedom::kLocked;
    const auto p = PreLiftPath(c.chain, GraspQ(c.chain), f, 0.012, 0.001);
    ExpectLiftInvariants(c.chain, p, f);
    if (p.size() == 13u) ++full;
  }
  // Seven joints with a side each: most sign patterns reach the height (the known answer on the
  // shipped robot at this configuration).
  EXPECT_GE(full, 32);
}

TEST(PreLift, FewerThanThreeJointsMakeNoStep) {
  const Chain c;
  std::vector<PreLiftFreedom> f(c.chain.num_joints(), PreLiftFreedom::kLocked);
  f[1] = f[3] = PreLiftFreedom::kFree;
  EXPECT_EQ(PreLiftPath(c.chain, GraspQ(c.chain), f, 0.012, 0.001).size(), 1u);
}

// The approach's sides (TryReachPregrasp): the joints an approach turns against the sides the
// servo left, and the sides it turns them (bench seed 2 task 8: rightWrist2 -0.027 rad against
// +1).
TEST(ApproachSides, JointsTurnedAgainstTheirSideAndTheApproachsSides) {
  Eigen::VectorXd sides(7), d(7);
  sides << -1, 1, -1, -1, -1, -1, 1;
  d << -0.0448, 0.2596, -0.0209, -0.2214, -0.0012, -0.0891, -0.0269;
  EXPECT_EQ(AgainstSides(d, sides), std::vector<int>{6});
  Eigen::VectorXd want = sides;
  want[6] = -1;
  EXPECT_EQ(ApproachSides(d, sides), want);
  // A joint the approach leaves (within 1e-9 rad) keeps its side and is not against it.
  d[6] = -1e-10;
  EXPECT_TRUE(AgainstSides(d, sides).empty());
  EXPECT_EQ(ApproachSides(d, sides), sides);
}

using test::BenchTask;

TEST(LiftTask, BenchSeed1Task10LiftsTheMugTouchingNothing) {
  const bench::GraspTaskResult r = BenchTask(10);
  test::ExpectSucceededTouchingNothing(r);
  // The lift's catch-up (grasp_task.cpp, Lift: the joints crossed by half their band gain the
  // rest from 20 mm of rise, the over-crossed ones wait): without it this task's mug rose 141 mm
  // for the 100 commanded (README, session 9), with it 100.7 mm.
  std::printf("task 10: the true mug rose %.1f mm\n", 1e3 * r.mug_lift_m);
  EXPECT_NEAR(r.mug_lift_m, 0.10, 0.005);
}

// Seed 2 task 18 with the transit straight to the pre-grasp (observe-first off): two joints'
// sides unknown at the lift, engaged (EngageRaisingJoints) before it: the engage raised the mug
// 26.2 mm and the lift, counted from the encoders, added its 100 on top (121.3 mm). Now the
// rise counts from the believed outputs at the lift's start and the camera's measure of it
// tops it up: within 5 mm of the 100.
TEST(LiftTask, BenchSeed2Task18WithoutObserveFirstRisesItsHundred) {
  const bench::GraspTaskResult r =
      test::BenchTaskWith(18, 2, [](RunOptions& run) { run.transit_observe_backoff_m = 0; });
  test::ExpectSucceededTouchingNothing(r);
  std::printf("seed 2 task 18, observe-first off: the true mug rose %.1f mm\n", 1e3 * r.mug_lift_m);
  EXPECT_NEAR(r.mug_lift_m, 0.10, 0.005);
}

// Task 4: the lift's plan within the limits (it was plan_failed), and the mug never into the
// table: its shoulders' and elbow's sides are unknown at the lift (the gears it knows allow a
// rise only with a 170 mm slide, which PreLiftPath refuses), and the elbow, held through its
// gap while the others moved, dipped the mug 2.8 mm (17 colliding states cup_body / table_top)
// until EngageRaisingJoints. (The mug rose 87 mm of the 100 in session 13, 110.6 mm at main
// baf7d8a with the engage's rise on top of the line's, 100.9 mm since the rise counts from the
// believed outputs, both with observe-first off; not asserted here.)
TEST(LiftTask, BenchSeed1Task4LiftIsPlannedWithinTheLimitsAndTouchesNothing) {
  const bench::GraspTaskResult r = BenchTask(4);
  EXPECT_EQ(r.failed_step, "") << r.message;
  EXPECT_EQ(r.colliding_states, 0) << r.collision_bodies;
  EXPECT_EQ(r.status, bench::GraspTaskStatus::kGrasped) << r.message;
}

// Seed 2 task 6: rightShoulder2's, rightElbow's and rightForeArm's sides unknown at the lift.
// All three turns raise the grasp frame, but the fore-arm's tilts the mug's rim down: engaged
// too, the mug went 0.52 mm into the table (the runner's audit); engaging only the joints whose
// turn raises every rim point lifts it touching nothing.
TEST(LiftTask, BenchSeed2Task6LiftsTheMugTouchingNothing) {
  const bench::GraspTaskResult r = BenchTask(6, 2);
  test::ExpectSucceededTouchingNothing(r);
}

}  // namespace
}  // namespace shelly::executor
