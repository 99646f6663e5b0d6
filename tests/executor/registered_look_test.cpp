// The look placed on the known table's outline before a refusal (grasp_task.cpp RegisteredLook,
// perception/table_outline.h; RunOptions::refusal_table_outline, off by default), on bench
// tasks at the default noise (label executor). Without it task 18 is wrongly refused.
#include <gtest/gtest.h>

#include <cstdint>
#include <string>

#include "bench_task.h"
#include "grasp_bench.h"
#include "grasp_bench_refusal.h"
#include "shelly_paths.h"

namespace shelly::executor {
namespace {

// Task `index` of `seed` as the bench runs it, with RunOptions::refusal_table_outline.
bench::GraspTaskResult BenchTaskWithOutline(int index, std::uint64_t seed) {
  return test::BenchTaskWith(index, seed, [](RunOptions& run) { run.refusal_table_outline = true; });
}

// Seed 1 task 18: the look's mug was 47 mm off in base_link (the head chain's error: the camera
// 26 mm / 0.074 rad off, its table within the 10 deg the look keeps), no candidate survived on
// it, and the truth has one (a wrong refusal). Placed on the table's outline the look's mug is
// within 1 mm, the candidates find grasps there and the task is grasped and lifted.
TEST(RegisteredLook, BenchSeed1Task18IsGraspedAndLiftedTouchingNothing) {
  const bench::GraspTaskResult r = BenchTaskWithOutline(18, 1);
  EXPECT_TRUE(r.graspable) << bench::TaskOutcome(r) << ": " << r.message;
  test::ExpectSucceededTouchingNothing(r);
}

// Seed 1 task 11: the truth has no grasp (the runner's search on the true mug and table), and
// the look placed on the table's outline (its mug 11 mm -> 1 mm from the truth) finds none
// either: still refused before any motion.
TEST(RegisteredLook, BenchSeed1Task11StaysRefusedBeforeAnyMotion) {
  const bench::GraspTaskResult r = BenchTaskWithOutline(11, 1);
  EXPECT_TRUE(bench::TaskRefused(r)) << bench::TaskOutcome(r) << ": " << r.message;
  EXPECT_FALSE(r.moved) << r.message;
  EXPECT_NE(r.message.find("placed on the known table's outline"), std::string::npos) << r.message;
  bench::GraspBenchOptions o;
  o.tasks = 12;
  o.seed = 1;
  const auto specs = bench::MakeGraspTasks(o);
  const bench::RefusalCheck truth = bench::CheckRefusal(specs.at(11), SHELLY_URDF, test::ShippedAcmPath());
  EXPECT_EQ(truth.runner_feasible, 0) << "the truth has a grasp: the refusal would be wrong";
}

}  // namespace
}  // namespace shelly::executor
