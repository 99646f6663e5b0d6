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

}  // namespace
}  // namespace shelly::executor
