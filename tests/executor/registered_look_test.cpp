// The look placed on the known table's outline before a refusal (grasp_task.cpp RegisteredLook,
// perception/table_outline.h; RunOptions::refusal_table_outline, on by default since session
// 14), on bench tasks at the default noise (label executor). Without it seed 1 task 18 and seed
// 2 task 25 are wrongly refused. And a handle seen in part only (PartlySeenHandle), or too
// little for a direction or behind the mug from every head pose (HiddenHandle), refused when no
// direction it may have has a grasp.
#include <gtest/gtest.h>

#include <cstdint>
#include <string>

#include "bench_task.h"
#include "grasp_bench.h"
#include "grasp_bench_refusal.h"
#include "shelly_paths.h"

namespace shelly::executor {
namespace {

// Task `index` of `seed` as the bench runs it, by default (the outline on).
bench::GraspTaskResult BenchTaskWithOutline(int index, std::uint64_t seed) {
  return test::BenchTask(index, seed);
}

// The bench's truth search (the runner's candidates on the true mug and table) for task `index`
// of `seed`: how many candidates survive.
int TruthFeasible(int index, std::uint64_t seed) {
  bench::GraspBenchOptions o;
  o.tasks = index + 1;
  o.seed = seed;
  const auto specs = bench::MakeGraspTasks(o);
  return bench::CheckRefusal(specs.at(static_cast<size_t>(index)), SHELLY_URDF, test::ShippedAcmPath())
      .runner_feasible;
}

// The refusals below, each the same check: task `index` of `seed` as the bench runs it is
// refused before any motion, its message says `says`, and the truth (the runner's search on the
// true mug and table) has no grasp either, so the refusal is right.
void ExpectRightRefusalBeforeAnyMotion(int index, std::uint64_t seed, const std::string& says) {
  SCOPED_TRACE("bench seed " + std::to_string(seed) + " task " + std::to_string(index));
  const bench::GraspTaskResult r = test::BenchTask(index, seed);
  EXPECT_TRUE(bench::TaskRefused(r)) << bench::TaskOutcome(r) << ": " << r.message;
  EXPECT_FALSE(r.moved) << r.message;
  EXPECT_NE(r.message.find(says), std::string::npos) << r.message;
  EXPECT_EQ(TruthFeasible(index, seed), 0) << "the truth has a grasp: the refusal would be wrong";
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
  ExpectRightRefusalBeforeAnyMotion(11, 1, "placed on the known table's outline");
}

// Seed 2 task 25: the look's mug 44.8 mm off (the camera 26 mm / 0.034 rad), no candidate on
// it, and the truth has one (candidate 67, tilt 30 deg, offset 15 deg: body clearance 6.0 mm,
// pre-grasp clearance 11.5 mm on the true mug and table), so without the outline it is a wrong
// refusal. Placed on the outline (its mug 43.6 mm moved) the placed map, each frame
// self-filtered again at its placed pose, passes candidate 67 on its third IK solution: grasped
// and lifted touching nothing.
TEST(RegisteredLook, BenchSeed2Task25IsGraspedAndLiftedTouchingNothing) {
  const bench::GraspTaskResult r = BenchTaskWithOutline(25, 2);
  EXPECT_TRUE(r.graspable) << bench::TaskOutcome(r) << ": " << r.message;
  EXPECT_TRUE(bench::TaskSucceeded(r)) << bench::TaskOutcome(r) << ": " << r.message << " ("
                                       << r.colliding_states << " colliding: "
                                       << r.collision_bodies << ")";
  EXPECT_EQ(r.colliding_states, 0) << r.collision_bodies;
  EXPECT_GE(TruthFeasible(25, 2), 1) << "the truth has no grasp: a refusal would be right";
}

// Seed 4 task 27: the handle turned away from the head (43 deg right of straight ahead), 9 mm
// of its reach seen: its points give a direction, too little to fit it (grasp_task.cpp
// PartlySeenHandle). At session 12's main the look failed (perception_failed); session 13
// searched the hypotheses within 30 deg of that direction. Since the direction counts the points
// that reach a handle's reach first (session 14) it is -43 deg, the truth's, and the bar there is
// behind the body from every head pose (HiddenHandle): none of the directions no view saw has a
// grasp, and the task is refused before any motion; the truth agrees (the runner's search on the
// true mug: 78 of 78 beyond the reach).
TEST(PartlySeenHandle, BenchSeed4Task27IsRefusedBeforeAnyMotion) {
  ExpectRightRefusalBeforeAnyMotion(27, 4, "handle is hidden: its outer bar (at -43 deg");
}

// Seed 1 task 18 with the outline off (RunOptions::refusal_table_outline false): the look's
// own search refuses it, and the truth has a grasp — the wrong refusal the default removes.
TEST(RegisteredLook, BenchSeed1Task18WithoutTheOutlineIsRefused) {
  const bench::GraspTaskResult r =
      test::BenchTaskWith(18, 1, [](RunOptions& run) { run.refusal_table_outline = false; });
  EXPECT_TRUE(bench::TaskRefused(r)) << bench::TaskOutcome(r) << ": " << r.message;
  EXPECT_GE(TruthFeasible(18, 1), 1) << "the truth has no grasp: a refusal would be right";
}

// Seed 3 task 16: the handle turned away from the head (-53 deg; the head sees the mug at
// about -29 deg), its top bar seen over the rim. The fused views' wall lay up to 11 mm outside
// the fitted circle all round the seen side, and the most points 6-45 mm outside gave the
// handle's direction as 177 deg (PartlySeenHandle: 4 of 5 hypotheses with a grasp,
// perception_failed). The points that reach a handle's reach give -52 deg: the bar there is
// behind the body from every head pose, no direction no view saw has a grasp, refused before
// any motion; the truth agrees (no candidate on the true mug).
TEST(HiddenHandle, BenchSeed3Task16IsRefusedBeforeAnyMotion) {
  ExpectRightRefusalBeforeAnyMotion(16, 3, "handle is hidden: its outer bar (at -52 deg");
}

// Seed 4 task 24: the handle turned straight away from the head (-45 deg, the mug at -49 deg
// from the head), 27 of its points seen (30 give a direction): perception_failed. Now the bar
// lies at a direction no view saw; no head pose sees any of those (HeadPoseSeeingMost), none
// of them has a grasp: refused before any motion; the truth agrees.
TEST(HiddenHandle, BenchSeed4Task24IsRefusedBeforeAnyMotion) {
  ExpectRightRefusalBeforeAnyMotion(24, 4, "too few of its points seen to give its direction");
}

}  // namespace
}  // namespace shelly::executor
