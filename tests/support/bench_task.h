// Test helper: one task of `shelly bench grasp` run through the bench's own runner (the shipped
// robot and ACM, no refusal re-check), as the bench runs it: task `index` of `seed` is the same
// task as in a run of every task.
#pragma once

#include <gtest/gtest.h>

#include <cstdint>
#include <functional>
#include <string>

#include "grasp_bench.h"
#include "grasp_bench_runner.h"
#include "shelly/executor/grasp_task.h"
#include "shelly_paths.h"

namespace shelly::test {

// Task `index` of `seed` as the bench runs it, with the runner's options changed by `set`
// (e.g. an opt-in mode, RunOptions::transit_observe_backoff_m, or a default turned off,
// refusal_table_outline).
inline executor::bench::GraspTaskResult BenchTaskWith(
    int index, std::uint64_t seed, const std::function<void(executor::RunOptions&)>& set) {
  executor::bench::GraspBenchOptions o;
  o.tasks = index + 1;
  o.seed = seed;
  o.only_task = index;
  o.urdf_path = SHELLY_URDF;
  o.acm_path = ShippedAcmPath();
  o.check_refusals = false;
  executor::RunOptions run;
  run.default_urdf = SHELLY_URDF;
  if (set) set(run);
  const auto specs = executor::bench::MakeGraspTasks(o);
  EXPECT_EQ(specs.size(), 1u);
  EXPECT_EQ(specs.at(0).index, index);
  return executor::bench::MakeTaskRunner(o, run)(specs.at(0));
}

// The task succeeded as the bench judges it (bench::TaskSucceeded: a graspable task grasped,
// the fingers on the handle and lifted; a not-graspable one rightly refused) and no executed
// state collided (0 in the runner's dense audit); a failure names the outcome, the message and
// the bodies that touched.
inline void ExpectSucceededTouchingNothing(const executor::bench::GraspTaskResult& r) {
  EXPECT_TRUE(executor::bench::TaskSucceeded(r))
      << executor::bench::TaskOutcome(r) << ": " << r.message << " (" << r.colliding_states
      << " colliding: " << r.collision_bodies << ")";
  EXPECT_EQ(r.colliding_states, 0) << r.collision_bodies;
}

// Task `index` of `seed` with the runner's default options.
inline executor::bench::GraspTaskResult BenchTask(int index, std::uint64_t seed = 1) {
  return BenchTaskWith(index, seed, nullptr);
}

// A bench task by seed and index, for tests parameterised over bench tasks (TEST_P with
// ::testing::Values(BenchCase{1, 35}, ...), named by BenchCaseName: "seed1_task35").
struct BenchCase {
  std::uint64_t seed;
  int task;
};
inline std::string BenchCaseName(const ::testing::TestParamInfo<BenchCase>& i) {
  return "seed" + std::to_string(i.param.seed) + "_task" + std::to_string(i.param.task);
}

// Task c.task of seed c.seed as the bench draws it (its spec) and the task file it runs
// (look, grasp cup, lift): to run it, or a prefix of it, through executor::RunTask with
// BenchRunOptions().
struct BenchTaskFile {
  executor::bench::GraspTaskSpec spec;
  executor::TaskSpec task;
};
inline BenchTaskFile BenchTaskOf(const BenchCase& c) {
  executor::bench::GraspBenchOptions o;
  o.tasks = c.task + 1;
  o.seed = c.seed;
  o.urdf_path = SHELLY_URDF;
  BenchTaskFile f{executor::bench::MakeGraspTasks(o).at(static_cast<size_t>(c.task)), {}};
  f.task = executor::bench::ToTaskSpec(f.spec, o);
  return f;
}
inline executor::RunOptions BenchRunOptions() {
  executor::RunOptions ro;
  ro.default_urdf = SHELLY_URDF;
  return ro;
}

}  // namespace shelly::test
