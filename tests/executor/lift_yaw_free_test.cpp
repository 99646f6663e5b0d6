// The lift's fallback (grasp_task.cpp, Lift): where the 6-D tool line from the grasp fails, the
// sides EngageRaisingJoints turns the joints come from the vertical with the hand's yaw about
// the vertical free (planning::PlanVerticalMoveYawFree); engaged, the pre-lift rises its 12 mm
// and the 6-D line holds from there. Bench seed 1 task 35 (the 6-D line flipped rightShoulder3
// at 50 mm: approach_failed) and seed 2 task 12 (rightShoulder1/2 at their limits at 100 mm:
// ik_failed), both grasped since the servo view's fallback, now end grasped and lifted at least
// the bench's 90 mm of 100, touching nothing (the runner's world-collision audit).
#include <gtest/gtest.h>

#include <cstdint>
#include <cstdio>
#include <string>

#include "bench_task.h"

namespace shelly::executor::bench {
namespace {

using test::BenchCase;

class LiftTaskYawFreeOnBench : public ::testing::TestWithParam<BenchCase> {};

TEST_P(LiftTaskYawFreeOnBench, TheTaskLiftsTheMugTouchingNothing) {
  const TaskSpec t = test::BenchTaskOf(GetParam()).task;
  ASSERT_EQ(t.commands.size(), 3u);
  ASSERT_EQ(t.commands[1].type, TaskCommandType::kGrasp);
  ASSERT_EQ(t.commands[2].type, TaskCommandType::kLift);
  const TaskResult r = RunTask(t, test::BenchRunOptions());
  ASSERT_EQ(r.steps.size(), 3u);
  EXPECT_EQ(r.steps[1].status, StepStatus::kOk) << r.steps[1].message;
  const StepReport& lift = r.steps[2];
  EXPECT_EQ(lift.status, StepStatus::kOk) << lift.message;
  EXPECT_GE(lift.mug_lift_m, kLiftedFraction * kBenchLiftM);
  EXPECT_EQ(r.world_collisions, 0) << r.first_world_collision;
  // The fallback acted: the 6-D line from the grasp failed and the vertical gave the sides.
  std::string fallback;
  for (const auto& e : r.record.events)
    if (e.kind == "lift_engage_yaw_free") fallback = e.detail;
  std::printf("lift_engage_yaw_free: %s\nlifted %.4f m\n", fallback.c_str(), lift.mug_lift_m);
  EXPECT_NE(fallback.find("with the yaw free: ok"), std::string::npos) << fallback;
}

INSTANTIATE_TEST_SUITE_P(DefaultNoise, LiftTaskYawFreeOnBench,
                         ::testing::Values(BenchCase{1, 35}, BenchCase{2, 12}), test::BenchCaseName);

}  // namespace
}  // namespace shelly::executor::bench
