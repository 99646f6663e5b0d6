// Test helper: one task of `shelly bench grasp` run through the bench's own runner (the shipped
// robot and ACM, no refusal re-check), as the bench runs it: task `index` of `seed` is the same
// task as in a run of every task.
#pragma once

#include <gtest/gtest.h>

#include <cstdint>

#include "grasp_bench.h"
#include "grasp_bench_runner.h"
#include "shelly/executor/grasp_task.h"
#include "shelly_paths.h"

namespace shelly::test {

// hold_sides: RunOptions::grasp_hold_sides (the opt-in held-sides servo at the grasp);
// standoff: RunOptions::grasp_standoff.
inline executor::bench::GraspTaskResult BenchTask(int index, std::uint64_t seed = 1,
                                                  bool hold_sides = false, bool standoff = false) {
  executor::bench::GraspBenchOptions o;
  o.tasks = index + 1;
  o.seed = seed;
  o.only_task = index;
  o.urdf_path = SHELLY_URDF;
  o.acm_path = ShippedAcmPath();
  o.check_refusals = false;
  executor::RunOptions run;
  run.default_urdf = SHELLY_URDF;
  run.grasp_hold_sides = hold_sides;
  run.grasp_standoff = standoff;
  const auto specs = executor::bench::MakeGraspTasks(o);
  EXPECT_EQ(specs.size(), 1u);
  EXPECT_EQ(specs.at(0).index, index);
  return executor::bench::MakeTaskRunner(o, run)(specs.at(0));
}

}  // namespace shelly::test
