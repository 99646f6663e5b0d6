// The transit to the pre-grasp while the hand has not been observed, and the arm's margin from
// the robot's own body: bench tasks whose executed states touched the mug, the table or the
// chest screen at main 4f290c9 (label executor).
#include <gtest/gtest.h>

#include <cstdint>
#include <string>

#include "bench_task.h"
#include "grasp_bench.h"

namespace shelly::executor {
namespace {

using test::BenchTask;

// The task with the transit observed first (RunOptions::transit_observe_backoff_m 0.06 m, the
// default since session 15; set here so that the tests keep it should the default change).
bench::GraspTaskResult ObservedFirst(int index, std::uint64_t seed) {
  return test::BenchTaskWith(index, seed,
                             [](RunOptions& run) { run.transit_observe_backoff_m = 0.06; });
}

void ExpectGraspedTouchingNothing(const bench::GraspTaskResult& r) {
  test::ExpectSucceededTouchingNothing(r);
  EXPECT_EQ(r.status, bench::GraspTaskStatus::kGrasped) << r.message;
}

// Seed 3 task 8: the plan to the pre-grasp passed the perceived mug at 1.1 mm (57 mm at its end)
// and the world's hand, 64.5 mm from the model's there (observed at the pre-grasp), put 413
// states rightFinger1_link / cup_body into the mug. Now the transit goes to an observation pose
// 50 mm behind the pre-grasp (the retreat stops at the shoulders' limits), servos there and
// reaches the pre-grasp along the corrected tool axis.
TEST(TransitObserveFirst, BenchSeed3Task8GraspsTouchingNothing) {
  ExpectGraspedTouchingNothing(ObservedFirst(8, 3));
}

// Seed 2 task 8 (main baf7d8a, observe-first off: 18 states, then servo_failed): with the
// transit observed first, the default since session 15, grasped and lifted touching nothing.
TEST(TransitObserveFirst, BenchSeed2Task8ByDefaultGraspsTouchingNothing) {
  ExpectGraspedTouchingNothing(BenchTask(8, 2));
}

// Seed 4 task 21: the pre-grasp lay within the table's 15 mm padding, both padded plans failed
// and the unpadded plan's world hand touched the table (65 states hand_tag2_plate / table_top).
// Now the unpadded plan is not used: the observation pose is outside the padding.
TEST(TransitObserveFirst, BenchSeed4Task21GraspsTouchingNothing) {
  ExpectGraspedTouchingNothing(ObservedFirst(21, 4));
}

// Seed 4 task 23: the plan passed the perceived mug at 48 mm (its end); the world's hand, 89.5
// mm off the model's at the pre-grasp, brushed the handle before the fingers were allowed on it
// (66 states rightFinger2_link / cup_handle).
TEST(TransitObserveFirst, BenchSeed4Task23GraspsTouchingNothing) {
  ExpectGraspedTouchingNothing(ObservedFirst(23, 4));
}

// Seed 1 task 35, seed 2 task 23, seed 3 task 6: after the observation pose the lift's 6-D line
// turns joints back (task 35: rightShoulder3 at 64 mm, rightWrist1 at 29 mm); their motors were
// held where the take-up left them (or turned back through their dead-band) and the mug rose
// 41 / 87.5 / 84.9 mm for 100 ("grasped, mug not lifted"). Now a joint the line turns back
// crosses its assumed band there (LiftMotorPath).
class TransitObserveFirstLift : public ::testing::TestWithParam<test::BenchCase> {};
TEST_P(TransitObserveFirstLift, GraspsAndLiftsTouchingNothing) {
  ExpectGraspedTouchingNothing(ObservedFirst(GetParam().task, GetParam().seed));
}
INSTANTIATE_TEST_SUITE_P(AfterTheObservationPose, TransitObserveFirstLift,
                         ::testing::Values(test::BenchCase{1, 35}, test::BenchCase{2, 23},
                                           test::BenchCase{3, 6}),
                         test::BenchCaseName);

// Seed 3 task 26: after the observation pose's servo ran out of corrections, the servo at the
// pre-grasp observed 60.7 mm / 0.12 rad and its correction's IK answer (3.2 m of displacement
// bound away) swung rightShoulder3 through the chest screen, on the model too: 1180 states
// rightShoulder3_link / chest_screen. Every direct servo move now keeps the arm's 5 mm margin
// from the robot's own body: the move is refused (servo_failed), nothing is touched.
TEST(TransitObserveFirst, BenchSeed3Task26TouchesNothing) {
  const bench::GraspTaskResult r = ObservedFirst(26, 3);
  EXPECT_EQ(r.colliding_states, 0) << bench::TaskOutcome(r) << ": " << r.message << " ("
                                   << r.collision_bodies << ")";
}

// Seed 4 task 2: the only candidate's approach brought rightElbow_link 1.4 mm from the chest
// screen on the model; the world's approach and servo put 349 states rightElbow_link /
// chest_screen (then servo_failed). The 5 mm body margin is now a stage of the candidate search
// (GraspOptions::body_margin_m): that IK branch fails it and another branch of the same
// candidate keeps the margin, and the task is grasped and lifted touching nothing (it was
// refused when the margin dropped the candidate after the search).
TEST(TransitObserveFirst, BenchSeed4Task2KeepsTheBodyMarginAndGraspsTouchingNothing) {
  ExpectGraspedTouchingNothing(BenchTask(2, 4));
}

// Seed 1 task 4: the plan to the pre-grasp passed the perceived mug at 57 mm for a bound of
// 93 mm, so the transit went to an observation pose 60 mm behind the pre-grasp, 50-60 mm over
// the table; the move there, 15 mm over the padded table on the model, crossed the table's side
// edge with the world's hand 36 mm under the model's (430 states hand_tag2_plate /
// rightFinger1_link / table_top). Now the observation pose is raised until the model's hand is
// clear of the table by the arm's error bound (90 mm) and the move there is planned with that
// bound over and beside the table: grasped and lifted touching nothing.
TEST(TransitObserveFirst, BenchSeed1Task4RaisedObservationPoseGraspsTouchingNothing) {
  ExpectGraspedTouchingNothing(ObservedFirst(4, 1));
}

// Seed 2 task 15: after the observation pose the lift's first 5 mm made rightElbow jump 0.110
// rad (near its singularity), so nothing was engaged and the take-up crossed rightElbow by the
// bound and rightShoulder2 by half its band from part way across its gap: the mug went 2.0 mm
// into the table (94 states cup_body / table_top, every step ok). Now the engage's line is
// planned again at 1 mm steps and the take-up crosses a rim-lowering joint only as far as
// keeps its output still (StillCrossing): grasped and lifted touching nothing.
TEST(TransitObserveFirst, BenchSeed2Task15LiftsTouchingNothing) {
  ExpectGraspedTouchingNothing(ObservedFirst(15, 2));
}

// Seed 2 task 18: the take-up before the lift crossed rightShoulder1 by half its band (+0.030
// rad for 0.059) although its motor had already run +0.037 rad that way: its output moved +0.026
// rad and the mug went 9.1 mm into the table (94 states cup_body / table_top, every step ok).
// Now that joint's motor does not move (StillCrossing): nothing is touched. The mug then rose
// 85.8 mm for 100 ("grasped, mug not lifted"): the true bands are 0.615 x the assumed, and
// every joint the take-up crossed ended the lift off the model's line by the difference (the
// line of 100 mm raised it 70.7 mm). Now the camera measures the rise and the lift goes on up
// the tool line by the shortfall (the runner's LiftTopUp): lifted its 100 mm, within 5.
TEST(TransitObserveFirst, BenchSeed2Task18TakeUpTouchesNothingAndTheMugRisesItsHundred) {
  const bench::GraspTaskResult r = ObservedFirst(18, 2);
  ExpectGraspedTouchingNothing(r);
  EXPECT_TRUE(r.fingers_closed_on_handle) << bench::TaskOutcome(r) << ": " << r.message;
  EXPECT_NEAR(r.mug_lift_m, 0.10, 0.005);
}


}  // namespace
}  // namespace shelly::executor
