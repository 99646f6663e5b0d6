// The servo at the grasp: bench tasks whose fingers went into the mug's body while the servo
// corrected the hand around the handle (label executor).
#include <gtest/gtest.h>

#include <cstdint>
#include <string>

#include "grasp_bench.h"
#include "grasp_bench_runner.h"
#include "shelly/executor/grasp_task.h"
#include "bench_task.h"
#include "shelly_paths.h"

namespace shelly::executor {
namespace {

using test::BenchTask;

// Seed 1 task 16: the approach planned from the encoders (the model's tool axis at the motors,
// half a band off every output) ended 8.6 mm / 0.006 rad off the grasp; the learned move and
// the first correction there, their overshoots refused around the handle, took the observed
// error to 12.6 and 20.0 mm: 77 states rightFinger2_link / cup_body. Planned from the outputs
// the servo believes (PlanApproach) it ends 3.5 mm off and nothing but the handle is touched.
TEST(GraspServo, BenchSeed1Task16GraspsAndLiftsTouchingNothing) {
  const bench::GraspTaskResult r = BenchTask(16, 1);
  test::ExpectSucceededTouchingNothing(r);
}

// Seed 2 task 18: the same (17 states rightFinger2_link / cup_body in the servo at the grasp),
// and the lift's tool-axis line from the configuration that servo left jumped rightElbow
// 0.109 rad (approach_failed).
TEST(GraspServo, BenchSeed2Task18GraspsAndLiftsTouchingNothing) {
  const bench::GraspTaskResult r = BenchTask(18, 2);
  test::ExpectSucceededTouchingNothing(r);
}

// Seed 2 task 8: the servo at the grasp, every overshoot refused around the handle, changed
// joints' sides by the ASSUMED band (the true one is 0.5-1.5 of it) and the observed error went
// 5.4 -> 10.3 -> 7.4 -> 9.9 -> 4.0 -> 13.9 mm: 18 states rightFinger1_link / cup_body, then
// servo_failed. With the sides held (RunOptions::grasp_hold_sides, off by default), every correction checked
// against the mug placed by the servo's discrepancy, and a servo at a 20 mm stand-off, the
// fingers close on the handle touching nothing but it, and the servo error meets the 1 mm goal.
// (The lift that follows still dips the mug into the table: not asserted here.)
TEST(GraspServo, BenchSeed2Task8ServoAtTheGraspKeepsTheFingersOutOfTheMug) {
  const bench::GraspTaskResult r = BenchTask(8, 2, true);
  EXPECT_TRUE(r.fingers_closed_on_handle) << bench::TaskOutcome(r) << ": " << r.message;
  EXPECT_EQ(r.collision_bodies.find("Finger"), std::string::npos) << r.collision_bodies;
  EXPECT_EQ(r.collision_bodies.find("Wrist"), std::string::npos) << r.collision_bodies;
  EXPECT_LE(r.servo_error_m, 0.001) << bench::TaskOutcome(r);
}

// Seed 2 task 8 with RunOptions::grasp_standoff (off by default): a servo at a 20 mm stand-off
// and at the grasp that make the IK's moves but hold the gears' sides wherever a move would turn
// a large band through its dead-band (ServoOptions::hold_before_side_change): the grasp servo's
// first observation is 2.3 mm (5.4 at main) and its held steps take it to 0.74 mm without a
// side change; the fingers close on the handle touching nothing. At main the same task ends
// servo_failed (13.9 mm observed) with 18 states rightFinger1_link / cup_body. The lift then
// rises 89 mm (rightShoulder3's motor held at its limit), under the bench's 90 mm: not asserted.
TEST(GraspServo, BenchSeed2Task8WithTheStandoffClosesOnTheHandleTouchingNothing) {
  const bench::GraspTaskResult r = BenchTask(8, 2, false, true);
  EXPECT_TRUE(r.fingers_closed_on_handle) << bench::TaskOutcome(r) << ": " << r.message;
  EXPECT_EQ(r.colliding_states, 0) << r.collision_bodies;
  EXPECT_LE(r.servo_error_m, 0.001) << bench::TaskOutcome(r);
}

// Seed 2 tasks 15 and 18: after the grasp's servo with its sides held (grasp_hold_sides), the lift's tool-axis line
// at 5 mm steps from the grasp configuration would jump rightElbow 0.11 / 0.11-0.18 rad in its
// first step (approach_failed; task 18 with 196-205 states rightForeArm_link / rightWrist2_link);
// the same line at 1 mm steps is continuous and the mug is lifted touching nothing.
TEST(GraspServo, BenchSeed2Task15GraspsAndLiftsTouchingNothing) {
  const bench::GraspTaskResult r = BenchTask(15, 2, true);
  test::ExpectSucceededTouchingNothing(r);
}

}  // namespace
}  // namespace shelly::executor
