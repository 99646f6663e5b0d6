// The look when the world camera is far from the model's (bench grasp at the sigma 50 mm
// / 0.26 rad read literally, per transform: the camera 33-89 deg and 0.19-0.63 m off): the
// model-aimed views see no table, the head scans its range, the frame showing the table (and an
// object on it) is placed on the known table (TableCameraFix in grasp_task.cpp: levelled, at the
// top's height, the least turn and move that puts its points inside the top), and the mug is
// found there. Judged against the simulator's true mug (base_link), an independent check.
// And a hostile case: the table and the mug out of every view: a clear status, a bounded scan.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <string>

#include "grasp_bench.h"
#include "grasp_bench_runner.h"
#include "shelly/executor/grasp_task.h"
#include "shelly_paths.h"

namespace shelly::executor::bench {
namespace {

struct LookRun {
  GraspTaskSpec spec;
  TaskResult result;
};

LookRun LookOnly(std::uint64_t seed, int task, double sigma_t, double sigma_r,
                 double table_shift_x = 0) {
  GraspBenchOptions o;
  o.tasks = task + 1;
  o.seed = seed;
  o.sigma_t_m = sigma_t;
  o.sigma_r_rad = sigma_r;
  o.urdf_path = SHELLY_URDF;
  LookRun r;
  r.spec = MakeGraspTasks(o).at(static_cast<size_t>(task));
  if (table_shift_x != 0) {
    r.spec.region.table_center_xy.x() += table_shift_x;
    r.spec.mug_center_W.x() += table_shift_x;
  }
  TaskSpec t = ToTaskSpec(r.spec, o);
  t.commands.resize(1);
  RunOptions ro;
  ro.default_urdf = SHELLY_URDF;
  r.result = RunTask(t, ro);
  return r;
}

void Print(const LookRun& r) {
  const StepReport& s = r.result.steps.at(0);
  std::printf("task %d: %s %s\n", r.spec.index, ToString(s.status), s.message.c_str());
  for (const auto& e : r.result.record.events)
    if (e.kind == "table_scan" || e.kind == "camera_on_table")
      std::printf("  %s: %s\n", e.kind.c_str(), e.detail.c_str());
  if (s.mug_found)
    std::printf("  mug centre error %.1f mm (xy %.1f, z %.1f), handle %.1f deg\n",
                1e3 * (s.mug_center_W - r.spec.mug_center_W).norm(),
                1e3 * (s.mug_center_W - r.spec.mug_center_W).head<2>().norm(),
                1e3 * (s.mug_center_W.z() - r.spec.mug_center_W.z()),
                180 / M_PI * std::abs(std::remainder(s.handle_direction_rad - r.spec.handle_direction_rad, 2 * M_PI)));
}

bool HasEvent(const TaskResult& r, const std::string& kind, const std::string& start) {
  for (const auto& e : r.record.events)
    if (e.kind == kind && e.detail.rfind(start, 0) == 0) return true;
  return false;
}

class LookFarOnBench : public ::testing::TestWithParam<int> {};

// Bench seed 1 at the literal sigma: tasks whose look the scan made succeed (before: no table,
// or no mug, in the model-aimed views). Measured (24 Dec): mug centre 95.2 / 17.5 / 33.6 / 25.4
// / 43.7 mm off in xy, z within 0.2 mm (the top's known height); the bound stated: 100 mm in xy
// (what the least-move rule leaves of the camera's yaw and position along edges a partial view
// does not show) and 5 mm in z.
TEST_P(LookFarOnBench, TheScanPlacesTheCameraOnTheTableAndFindsTheMug) {
  const LookRun r = LookOnly(1, GetParam(), 0.05, 0.26);
  Print(r);
  const StepReport& s = r.result.steps.at(0);
  ASSERT_EQ(s.status, StepStatus::kOk) << s.message;
  EXPECT_TRUE(HasEvent(r.result, "table_scan", "the table found from head"));
  EXPECT_LE((s.mug_center_W - r.spec.mug_center_W).head<2>().norm(), 0.100);
  EXPECT_LE(std::abs(s.mug_center_W.z() - r.spec.mug_center_W.z()), 0.005);
  EXPECT_EQ(r.result.world_collisions, 0);
}

INSTANTIATE_TEST_SUITE_P(LiteralSigma, LookFarOnBench, ::testing::Values(0, 14, 16, 24, 30),
                         [](const ::testing::TestParamInfo<int>& i) {
                           return "task" + std::to_string(i.param);
                         });

// Hostile: the table and the mug 3 m further out, in no view of the head's range: the look says
// so (perception_failed, naming the scan), in a bounded number of frames, moving no arm joint.
TEST(LookFar, NothingInViewIsAClearStatusInBoundedFrames) {
  const LookRun r = LookOnly(1, 0, 0.05, 0.26, 3.0);
  Print(r);
  const StepReport& s = r.result.steps.at(0);
  EXPECT_EQ(s.status, StepStatus::kPerceptionFailed);
  EXPECT_NE(s.message.find("no table"), std::string::npos) << s.message;
  EXPECT_NE(s.message.find("head scan of 25 poses"), std::string::npos) << s.message;
  EXPECT_LE(s.look_views, 3 + 25);
  EXPECT_EQ(r.result.world_collisions, 0);
  // Each frame of the scan says what it saw (the `scan_frame` events, numbered 1..25): here
  // nothing, so no frame is placed.
  int frames = 0;
  for (const auto& e : r.result.record.events) {
    if (e.kind != "scan_frame") continue;
    ++frames;
    EXPECT_EQ(e.detail.rfind(std::to_string(frames) + " at head (", 0), 0u) << e.detail;
    EXPECT_EQ(e.detail.find("placed"), std::string::npos) << e.detail;
  }
  EXPECT_EQ(frames, 25);
}

// The default noise keeps its look: the model-aimed views find the table at the known height,
// so no scan (bench seed 1 task 0, whose look succeeds there).
TEST(LookFar, DefaultNoiseDoesNotScan) {
  const LookRun r = LookOnly(1, 0, 0.003, 0.01);
  EXPECT_EQ(r.result.steps.at(0).status, StepStatus::kOk) << r.result.steps.at(0).message;
  for (const auto& e : r.result.record.events) EXPECT_NE(e.kind, "table_scan") << e.detail;
  EXPECT_EQ(r.result.steps.at(0).look_views, 3);
}

}  // namespace
}  // namespace shelly::executor::bench
