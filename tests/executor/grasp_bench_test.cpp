// `shelly bench grasp` around the runner: the randomized tasks (seeded, the documented region,
// the handle over 360 degrees, per-task world seeds and backlash), success as the issue defines
// it, and the aggregation on synthetic task results with known answers.
#include "grasp_bench.h"

#include <gtest/gtest.h>

#include <cmath>
#include <set>
#include <utility>

#include "grasp_bench_audit.h"
#include "grasp_bench_refusal.h"
#include "grasp_bench_runner.h"
#include "shelly/executor/simulated_shelly.h"
#include "shelly_paths.h"

namespace shelly::executor::bench {
namespace {

constexpr double kPi = 3.14159265358979323846;

GraspBenchOptions Options(int tasks, std::uint64_t seed = 1) {
  GraspBenchOptions o;
  o.tasks = tasks;
  o.seed = seed;
  return o;
}

TEST(GraspBenchTasks, SeededAndEachTaskDependsOnlyOnSeedAndIndex) {
  const auto a = MakeGraspTasks(Options(50));
  const auto b = MakeGraspTasks(Options(50));
  const auto longer = MakeGraspTasks(Options(80));
  const auto other = MakeGraspTasks(Options(50, 2));
  ASSERT_EQ(a.size(), 50u);
  for (size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].index, static_cast<int>(i));
    for (const auto* t : {&b[i], &longer[i]}) {
      EXPECT_EQ(a[i].task_seed, t->task_seed);
      EXPECT_EQ(a[i].world_seed, t->world_seed);
      EXPECT_EQ(a[i].mug_center_W, t->mug_center_W);
      EXPECT_EQ(a[i].handle_direction_rad, t->handle_direction_rad);
      EXPECT_EQ(a[i].backlash_rad, t->backlash_rad);
    }
    EXPECT_NE(a[i].mug_center_W, other[i].mug_center_W);
  }
}

// --task I: only task I, the same task as in the run of all N; an index outside [-1, N) is
// refused naming the field.
TEST(GraspBenchTasks, OnlyTaskIsTheSameTaskAsInTheWholeRun) {
  GraspBenchOptions o = Options(12, 5);
  const auto all = MakeGraspTasks(o);
  o.only_task = 7;
  const auto one = MakeGraspTasks(o);
  ASSERT_EQ(one.size(), 1u);
  EXPECT_EQ(one[0].index, 7);
  EXPECT_EQ(one[0].task_seed, all[7].task_seed);
  EXPECT_EQ(one[0].world_seed, all[7].world_seed);
  EXPECT_EQ(one[0].mug_center_W, all[7].mug_center_W);
  EXPECT_EQ(one[0].backlash_scale, all[7].backlash_scale);
  for (int bad : {12, -2}) {
    o.only_task = bad;
    try {
      MakeGraspTasks(o);
      ADD_FAILURE() << bad;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("only_task"), std::string::npos) << e.what();
    }
  }
}

TEST(GraspBenchTasks, MugsOverTheRegionHandlesOverAllDirections) {
  GraspBenchOptions o = Options(4000);
  o.sigma_t_m = 0.05;
  o.sigma_r_rad = 0.26;
  const auto tasks = MakeGraspTasks(o);
  const GraspTaskRegion& g = o.region;
  std::set<std::uint64_t> world_seeds;
  int quadrant[4] = {0, 0, 0, 0};
  double x_lo = 1, x_hi = 0, y_lo = 1, y_hi = -1;
  const auto backlash = DefaultBacklash();
  for (const auto& t : tasks) {
    world_seeds.insert(t.world_seed);
    EXPECT_EQ(t.sigma_t_m, 0.05);
    EXPECT_EQ(t.sigma_r_rad, 0.26);
    const Eigen::Vector3d& c = t.mug_center_W;
    EXPECT_GE(c.x(), g.x_min_m);
    EXPECT_LE(c.x(), g.x_max_m);
    EXPECT_GE(c.y(), g.y_min_m);
    EXPECT_LE(c.y(), g.y_max_m);
    x_lo = std::min(x_lo, c.x()), x_hi = std::max(x_hi, c.x());
    y_lo = std::min(y_lo, c.y()), y_hi = std::max(y_hi, c.y());
    // Standing on the table: its base on the top, its whole footprint inside the top.
    EXPECT_NEAR(c.z() - 0.5 * t.mug_height_m, g.table_top_m, 1e-12);
    EXPECT_GE(c.x() - t.mug_radius_m, g.table_center_xy.x() - 0.5 * g.table_size_xy.x());
    EXPECT_LE(c.x() + t.mug_radius_m, g.table_center_xy.x() + 0.5 * g.table_size_xy.x());
    EXPECT_GE(c.y() - t.mug_radius_m, g.table_center_xy.y() - 0.5 * g.table_size_xy.y());
    EXPECT_LE(c.y() + t.mug_radius_m, g.table_center_xy.y() + 0.5 * g.table_size_xy.y());
    EXPECT_EQ(t.mug_radius_m, 0.04);  // the task file's mug
    EXPECT_EQ(t.mug_height_m, 0.10);
    // The outer bar's axis: 24 mm beyond the wall (30 mm reach less half the 12 mm bar), in
    // the handle's direction, 2.5 mm above the body's centre (bottom bar 20 mm above the
    // base, top bar 15 mm below the rim).
    const Eigen::Vector3d d = t.handle_grasp_point_W - c;
    EXPECT_NEAR(std::hypot(d.x(), d.y()), 0.064, 1e-12);
    EXPECT_NEAR(std::atan2(d.y(), d.x()), t.handle_direction_rad, 1e-9);
    EXPECT_NEAR(d.z(), 0.0025, 1e-12);
    EXPECT_GE(t.handle_direction_rad, -kPi);
    EXPECT_LT(t.handle_direction_rad, kPi);
    ++quadrant[std::min(3, static_cast<int>((t.handle_direction_rad + kPi) / (0.5 * kPi)))];
    // Backlash: every motor's default band times the task's factor.
    EXPECT_GE(t.backlash_scale, o.backlash_scale_min);
    EXPECT_LE(t.backlash_scale, o.backlash_scale_max);
    ASSERT_EQ(t.backlash_rad.size(), backlash.size());
    for (const auto& [joint, b] : backlash) {
      EXPECT_DOUBLE_EQ(t.backlash_rad.at(joint), b * t.backlash_scale) << joint;
    }
  }
  EXPECT_EQ(world_seeds.size(), tasks.size());
  for (int q : quadrant) {  // uniform: 1000 expected, 5 sigma is about 140
    EXPECT_GT(q, 860);
    EXPECT_LT(q, 1140);
  }
  // The whole region is covered.
  EXPECT_LT(x_lo, g.x_min_m + 0.01);
  EXPECT_GT(x_hi, g.x_max_m - 0.01);
  EXPECT_LT(y_lo, g.y_min_m + 0.01);
  EXPECT_GT(y_hi, g.y_max_m - 0.01);
}

TEST(GraspBenchTasks, BadOptionsAreRefusedNamingTheField) {
  auto expect_field = [](GraspBenchOptions o, const std::string& field) {
    try {
      MakeGraspTasks(o);
      ADD_FAILURE() << "accepted bad " << field;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(field), std::string::npos) << e.what();
    }
  };
  GraspBenchOptions o = Options(0);
  expect_field(o, "tasks");
  o = Options(3);
  o.sigma_t_m = -0.01;
  expect_field(o, "sigma_t_m");
  o = Options(3);
  o.sigma_r_rad = std::nan("");
  expect_field(o, "sigma_r_rad");
  o = Options(3);
  o.backlash_scale_min = 2;
  expect_field(o, "backlash_scale_max");
  o = Options(3);
  o.region.x_min_m = 0.7;
  expect_field(o, "region");
}

GraspTaskResult Grasped(double servo_mm, double servo_rad, double grasp_mm, int corrections) {
  GraspTaskResult r;
  r.status = GraspTaskStatus::kGrasped;
  r.graspable = r.moved = r.fingers_closed_on_handle = r.lifted = true;
  r.servo_error_m = 1e-3 * servo_mm;
  r.servo_error_rad = servo_rad;
  r.grasp_error_m = 1e-3 * grasp_mm;
  r.corrections = corrections;
  r.compute_s = 0.5;
  r.sim_s = 2.0;
  r.audited_states = 1000;
  return r;
}
GraspTaskResult Refused(bool moved) {
  GraspTaskResult r;
  r.status = GraspTaskStatus::kNotGraspable;
  r.moved = moved;
  r.compute_s = 0.1;
  r.message = "not graspable: 48 candidates, 0 collision-free";
  return r;
}

TEST(GraspBenchSuccess, AsTheIssueDefinesIt) {
  EXPECT_TRUE(TaskSucceeded(Grasped(0.5, 0.005, 2, 3)));
  EXPECT_TRUE(TaskSucceeded(Refused(false)));
  EXPECT_TRUE(TaskRefused(Refused(false)));
  EXPECT_FALSE(TaskSucceeded(Refused(true)));  // refused after moving
  EXPECT_FALSE(TaskRefused(Refused(true)));
  auto r = Grasped(0.5, 0.005, 2, 3);
  r.colliding_states = 1;  // touched something but the handle
  EXPECT_FALSE(TaskSucceeded(r));
  r = Grasped(0.5, 0.005, 2, 3);
  r.lifted = false;
  EXPECT_FALSE(TaskSucceeded(r));
  r = Grasped(0.5, 0.005, 2, 3);
  r.fingers_closed_on_handle = false;
  EXPECT_FALSE(TaskSucceeded(r));
  // A graspable task the runner gave up on before moving is not a refusal that counts.
  r = Refused(false);
  r.graspable = true;
  EXPECT_FALSE(TaskSucceeded(r));
  r = GraspTaskResult{};  // failed (e.g. planning), not graspable by the selection
  EXPECT_FALSE(TaskSucceeded(r));
}

TEST(GraspBenchAggregate, KnownFigures) {
  const auto specs = MakeGraspTasks(Options(5));
  std::vector<GraspTaskResult> results = {Grasped(0.4, 0.004, 2.0, 2), Grasped(1.0, 0.008, 3.0, 4),
                                          Refused(false), Refused(true),
                                          Grasped(0.7, 0.006, 1.0, 3)};
  results[4].colliding_states = 7;
  results[4].collision_bodies = "rightFinger1_link / table_top";
  results[0].corrections_pregrasp = 1, results[1].corrections_pregrasp = 2;
  results[4].corrections_pregrasp = 6;  // mean 3 over the servoed tasks
  results[0].servo_moves = results[1].servo_moves = 4, results[4].servo_moves = 7;  // mean 5
  const GraspBenchReport r = Aggregate(specs, results);
  EXPECT_EQ(r.tasks, 5);
  EXPECT_EQ(r.graspable, 3);
  EXPECT_EQ(r.refused, 1);
  EXPECT_EQ(r.succeeded, 3);  // two grasps and the refusal
  EXPECT_DOUBLE_EQ(r.success_rate, 0.6);
  EXPECT_EQ(r.collisions, 7);
  EXPECT_EQ(r.tasks_with_collisions, 1);
  EXPECT_EQ(r.servoed, 3);
  EXPECT_NEAR(r.mean_servo_error_mm, 0.7, 1e-12);
  EXPECT_NEAR(r.max_servo_error_mm, 1.0, 1e-12);
  EXPECT_NEAR(r.mean_servo_error_rad, 0.006, 1e-15);
  EXPECT_EQ(r.grasped, 3);
  EXPECT_NEAR(r.mean_grasp_error_mm, 2.0, 1e-12);
  EXPECT_NEAR(r.mean_corrections, 3.0, 1e-12);
  EXPECT_NEAR(r.mean_corrections_pregrasp, 3.0, 1e-12);
  EXPECT_NEAR(r.mean_servo_moves, 5.0, 1e-12);
  EXPECT_NEAR(r.mean_compute_s, (3 * 0.5 + 2 * 0.1) / 5, 1e-12);
  EXPECT_NEAR(r.mean_sim_s, 3 * 2.0 / 5, 1e-12);
  EXPECT_THROW(Aggregate(specs, {}), std::invalid_argument);
}

TEST(GraspBenchAggregate, RefusalsSearchedOnTheTruthAreCountedBesideTheSuccessRate) {
  const auto specs = MakeGraspTasks(Options(4));
  std::vector<GraspTaskResult> results = {Refused(false), Refused(false), Refused(false),
                                          Grasped(0.4, 0.004, 2.0, 2)};
  results[0].refusal_runner_feasible = 0;  // both searches agree: nothing reaches the handle
  results[0].refusal_dense_feasible = 0;
  results[1].refusal_runner_feasible = 0;  // only the dense search finds one
  results[1].refusal_dense_feasible = 12;
  results[2].refusal_runner_feasible = 3;  // perception's doing
  results[2].refusal_dense_feasible = 40;
  const GraspBenchReport r = Aggregate(specs, results);
  EXPECT_EQ(r.refusals_checked, 3);
  EXPECT_EQ(r.refused_graspable_runner, 1);
  EXPECT_EQ(r.refused_graspable_dense, 2);
  EXPECT_EQ(r.refused, 3);
  // The judge: a refusal the runner's own search on the truth contradicts (task 2) is a wrong
  // refusal, a failure; one only the dense search contradicts (task 1) stays a success.
  EXPECT_EQ(r.wrong_refusals, std::vector<int>{2});
  EXPECT_EQ(r.dense_contradicted_refusals, std::vector<int>{1});
  EXPECT_EQ(r.refusals_unchecked, 0);
  EXPECT_EQ(r.succeeded, 3);  // tasks 0, 1 and the grasp
  EXPECT_DOUBLE_EQ(r.success_rate, 0.75);
  EXPECT_TRUE(TaskWronglyRefused(results[2]));
  EXPECT_FALSE(TaskSucceeded(results[2]));
  EXPECT_EQ(TaskOutcome(results[2]),
            "refused before any motion, but the truth has a grasp (wrong refusal)");
  EXPECT_FALSE(TaskWronglyRefused(results[1]));
  EXPECT_TRUE(TaskSucceeded(results[1]));
  // A refusal not searched on the truth counts on the controller's word, and is counted so.
  results[2].refusal_runner_feasible = results[2].refusal_dense_feasible = -1;
  const GraspBenchReport unchecked = Aggregate(specs, results);
  EXPECT_EQ(unchecked.refusals_unchecked, 1);
  EXPECT_TRUE(unchecked.wrong_refusals.empty());
  EXPECT_DOUBLE_EQ(unchecked.success_rate, 1.0);
  // A refusal after motion is a failure whatever the truth says, and not a wrong refusal.
  GraspTaskResult moved = Refused(true);
  moved.refusal_runner_feasible = 3;
  EXPECT_FALSE(TaskWronglyRefused(moved));
  EXPECT_FALSE(TaskSucceeded(moved));
}

TEST(GraspBenchAggregate, FailuresSearchedOnTheTruthAreCountedApartFromRefusals) {
  const auto specs = MakeGraspTasks(Options(4));
  GraspTaskResult look_failed;  // e.g. the handle hidden from every head pose
  look_failed.status = GraspTaskStatus::kFailed;
  look_failed.message = "look (line 3): perception_failed: the mug's handle is hidden";
  std::vector<GraspTaskResult> results = {Refused(false), look_failed, look_failed,
                                          Refused(true)};
  results[0].refusal_runner_feasible = 5;
  results[0].refusal_dense_feasible = 9;
  results[1].refusal_runner_feasible = 0;  // no grasp on the truth: should have been refused
  results[1].refusal_dense_feasible = 0;
  results[2].refusal_runner_feasible = 2;  // graspable, and missed
  results[2].refusal_dense_feasible = 7;
  results[3].refusal_runner_feasible = 0;  // refused after moving: a failure
  results[3].refusal_dense_feasible = 4;
  const GraspBenchReport r = Aggregate(specs, results);
  EXPECT_EQ(r.refusals_checked, 1);
  EXPECT_EQ(r.refused_graspable_runner, 1);
  EXPECT_EQ(r.refused_graspable_dense, 1);
  EXPECT_EQ(r.failures_checked, 3);
  EXPECT_EQ(r.failed_graspable_runner, 1);
  EXPECT_EQ(r.failed_graspable_dense, 2);
  // Task 0's refusal is contradicted by the runner's own search on the truth: a wrong refusal,
  // so no task succeeds; the failures' searches change nothing (they failed anyway).
  EXPECT_EQ(r.wrong_refusals, std::vector<int>{0});
  EXPECT_EQ(r.succeeded, 0);
}

TEST(GraspBenchRefusal, KnownAnswersOfSeedOne) {
  // Seed 1 of the bench (the README's run): task 0's mug is at (0.56, -0.43) with its handle
  // pointing -101 deg (away to the right): neither search finds a grasp; task 15's (0.54,
  // -0.20, handle 159 deg, pointing back-left) has grasps only without the tag rule; task 25's
  // the runner grasps (its candidates on the truth too).
  const auto specs = MakeGraspTasks(Options(26));
  const std::string urdf = SHELLY_URDF;
  const std::string acm = test::ShippedAcmPath();
  const RefusalCheck far = CheckRefusal(specs[0], urdf, acm);
  EXPECT_EQ(far.runner_tried, 78);
  EXPECT_EQ(far.runner_feasible, 0);
  EXPECT_EQ(far.dense_feasible, 0);
  EXPECT_EQ(far.dense_tried, 37 * 7 * 2);  // offsets -90..90 every 5 deg, 7 tilts, both senses
  EXPECT_FALSE(far.runner_reason.empty());
  const RefusalCheck back = CheckRefusal(specs[15], urdf, acm);
  EXPECT_EQ(back.runner_feasible, 0) << back.runner_reason;
  EXPECT_GT(back.dense_feasible, 0) << back.dense_reason;
  const RefusalCheck grasped = CheckRefusal(specs[25], urdf, acm);
  EXPECT_GT(grasped.runner_feasible, 0) << grasped.runner_reason;
  EXPECT_GT(grasped.dense_feasible, 0) << grasped.dense_reason;

  // The bench's one checker, loaded once and used for task after task, answers as a checker
  // loaded for each task: nothing of one check leaks into the next.
  const RefusalChecker once(urdf, acm);
  for (const auto& [task, fresh] : {std::pair{25, grasped}, std::pair{0, far}, std::pair{15, back}}) {
    const RefusalCheck again = once.Check(specs[task]);
    EXPECT_EQ(again.runner_tried, fresh.runner_tried) << "task " << task;
    EXPECT_EQ(again.runner_feasible, fresh.runner_feasible) << "task " << task;
    EXPECT_EQ(again.dense_tried, fresh.dense_tried) << "task " << task;
    EXPECT_EQ(again.dense_feasible, fresh.dense_feasible) << "task " << task;
    EXPECT_EQ(again.runner_reason, fresh.runner_reason) << "task " << task;
  }
}

TEST(GraspBenchOutcome, EachWayATaskEndsHasItsWords) {
  EXPECT_EQ(TaskOutcome(Grasped(0.5, 0.005, 2, 3)), "grasped and lifted");
  EXPECT_EQ(TaskOutcome(Refused(false)), "refused before any motion (not_graspable)");
  auto r = Refused(true);
  r.failed_step = "grasp: not_graspable";
  EXPECT_EQ(TaskOutcome(r), "grasp: not_graspable after motion");
  r = GraspTaskResult{};
  r.failed_step = "look: perception_failed";
  EXPECT_EQ(TaskOutcome(r), "look: perception_failed");
  r.colliding_states = 4;
  EXPECT_EQ(TaskOutcome(r), "look: perception_failed + colliding states");
  r = Grasped(0.5, 0.005, 2, 3);
  r.colliding_states = 2;
  EXPECT_EQ(TaskOutcome(r), "colliding states");
  r = Grasped(0.5, 0.005, 2, 3);
  r.fingers_closed_on_handle = false;
  EXPECT_EQ(TaskOutcome(r), "grasped, fingers not on the handle");
  r = Grasped(0.5, 0.005, 2, 3);
  r.lifted = false;
  EXPECT_EQ(TaskOutcome(r), "grasped, mug not lifted");
  EXPECT_EQ(TaskOutcome(GraspTaskResult{}), "failed");
  r = GraspTaskResult{};  // every step ok, the runner failed the run for its colliding states
  r.graspable = r.moved = true;
  r.colliding_states = 67;
  EXPECT_EQ(TaskOutcome(r), "colliding states");
}

TEST(GraspBenchOutcome, CountedMostTasksFirstEveryTaskOnce) {
  const auto specs = MakeGraspTasks(Options(6));
  auto look = GraspTaskResult{};
  look.failed_step = "look: perception_failed";
  auto servo = GraspTaskResult{};
  servo.graspable = servo.moved = true;
  servo.failed_step = "grasp: servo_failed";
  const GraspBenchReport r =
      Aggregate(specs, {look, Refused(false), servo, look, Grasped(0.5, 0.005, 2, 3), look});
  ASSERT_EQ(r.outcomes.size(), 4u);
  EXPECT_EQ(r.outcomes[0].outcome, "look: perception_failed");
  EXPECT_EQ(r.outcomes[0].tasks, (std::vector<int>{0, 3, 5}));
  // Equal counts in the words' order.
  EXPECT_EQ(r.outcomes[1].outcome, "grasp: servo_failed");
  EXPECT_EQ(r.outcomes[2].outcome, "grasped and lifted");
  EXPECT_EQ(r.outcomes[3].outcome, "refused before any motion (not_graspable)");
  size_t counted = 0;
  for (const auto& o : r.outcomes) counted += o.tasks.size();
  EXPECT_EQ(counted, specs.size());
}

TEST(GraspBenchOutcome, TheRunnersFirstFailedStepIsNamed) {
  TaskResult run;
  StepReport look, grasp, lift;
  look.type = TaskCommandType::kLook;
  look.line = 1;
  look.status = StepStatus::kPerceptionFailed;
  look.message = "no mug";
  grasp.type = TaskCommandType::kGrasp;
  grasp.line = 2;
  lift.type = TaskCommandType::kLift;
  lift.line = 3;
  run.steps = {look, grasp, lift};
  const GraspTaskResult r = FromTaskResult(run);
  EXPECT_EQ(r.status, GraspTaskStatus::kFailed);
  EXPECT_EQ(r.failed_step, "look: perception_failed");
  EXPECT_EQ(r.message, "look (line 1): perception_failed: no mug");
  EXPECT_EQ(TaskOutcome(r), "look: perception_failed");
  run.steps[0].status = StepStatus::kOk;
  run.steps[1].status = StepStatus::kNotGraspable;
  EXPECT_EQ(FromTaskResult(run).failed_step, "grasp: not_graspable");
  EXPECT_EQ(TaskOutcome(FromTaskResult(run)), "refused before any motion (not_graspable)");
}

TEST(GraspBenchAggregate, NothingMeasuredIsNaNNotZero) {
  const auto specs = MakeGraspTasks(Options(2));
  const GraspBenchReport r = Aggregate(specs, {Refused(false), Refused(false)});
  EXPECT_DOUBLE_EQ(r.success_rate, 1.0);
  EXPECT_TRUE(std::isnan(r.mean_servo_error_mm));
  EXPECT_TRUE(std::isnan(r.max_servo_error_mm));
  EXPECT_TRUE(std::isnan(r.mean_servo_error_rad));
  EXPECT_TRUE(std::isnan(r.mean_grasp_error_mm));
  EXPECT_TRUE(std::isnan(r.mean_corrections));
  // A servo error without its rotation is not dropped from the mean.
  auto g = Grasped(0.5, 0.0, 1.0, 1);
  g.servo_error_rad = std::nan("");
  EXPECT_TRUE(std::isnan(Aggregate(specs, {g, Refused(false)}).mean_servo_error_rad));
}

TEST(GraspBenchRun, EveryTaskThroughTheRunnerWithProgress) {
  GraspBenchOptions o = Options(6, 9);
  std::vector<int> seen;
  std::vector<int> progress;
  const GraspBenchReport r = RunGraspBenchmark(
      o,
      [&](const GraspTaskSpec& s) {
        seen.push_back(s.index);
        return s.index % 2 == 0 ? Grasped(0.5, 0.005, 1.0, 2) : Refused(false);
      },
      [&](int done, int total, int successes) {
        EXPECT_EQ(total, 6);
        EXPECT_EQ(successes, done);
        progress.push_back(done);
      });
  EXPECT_EQ(seen, (std::vector<int>{0, 1, 2, 3, 4, 5}));
  EXPECT_EQ(progress, (std::vector<int>{1, 2, 3, 4, 5, 6}));
  EXPECT_EQ(r.tasks, 6);
  EXPECT_EQ(r.graspable, 3);
  EXPECT_EQ(r.refused, 3);
  EXPECT_DOUBLE_EQ(r.success_rate, 1.0);
  EXPECT_EQ(r.specs[3].world_seed, MakeGraspTasks(o)[3].world_seed);
}

// The bench's own audit of a recorded run: the world robot rebuilt from the spec (sigma 0:
// the model's kinematics exactly), the scene from the spec; a still arm clear of the table is
// free, the same arm with the mug where its hand is collides, naming the mug.
RunRecord StillRecord(const ik::RobotModel& m, int states) {
  RunRecord r;
  for (const auto& j : DefaultMotorJoints()) r.joint_names.push_back(j);
  Eigen::VectorXd q(r.joint_names.size());
  for (size_t i = 0; i < r.joint_names.size(); ++i) {
    q[static_cast<int>(i)] = m.movable_joint(m.joint(m.joint_index(r.joint_names[i])).q_index).home;
  }
  for (int k = 0; k < states; ++k) {
    r.t_s.push_back(0.01 * k);
    r.q_world.push_back(q);
    r.q_model.push_back(q);
  }
  return r;
}

TEST(GraspBenchAudit, RebuildsTheWorldAndAuditsTheRecord) {
  const ik::RobotModel model = ik::RobotModel::FromUrdfFile(SHELLY_URDF);
  GraspBenchOptions o = Options(1);
  o.sigma_t_m = 0;
  o.sigma_r_rad = 0;
  GraspTaskSpec spec = MakeGraspTasks(o)[0];
  // sigma 0: the world robot is the model.
  const auto [urdf, base] = WorldUrdfOf(spec, SHELLY_URDF);
  const ik::RobotModel world = ik::RobotModel::FromUrdfString(urdf, "world", base);
  std::vector<Eigen::Isometry3d> Xm, Xw;
  model.ForwardKinematicsAllLinks(model.home_configuration(), &Xm);
  world.ForwardKinematicsAllLinks(world.home_configuration(), &Xw);
  const int g = model.link_index("grasp_frame");
  EXPECT_LT((Xm[g].translation() - Xw[g].translation()).norm(), 1e-12);
  // The scene: table top at the region's height, the mug where the spec puts it.
  const collision::World scene = SceneOf(spec);
  EXPECT_EQ(scene.objects().size(), 7u);
  EXPECT_LT((scene.object(kAuditMugBody).X_PO.translation() - spec.mug_center_W).norm(), 1e-12);

  const RunRecord still = StillRecord(model, 5);
  const auto free = AuditRecord(spec, SHELLY_URDF, test::ShippedAcmPath(), still);
  EXPECT_EQ(free.states, 5);
  EXPECT_EQ(free.colliding, 0) << (free.bodies.empty() ? "" : free.bodies[0]);
  // The mug moved into the hand at home.
  spec.mug_center_W = Xm[g].translation();
  spec.handle_direction_rad = 0;
  const auto hit = AuditRecord(spec, SHELLY_URDF, test::ShippedAcmPath(), still);
  EXPECT_EQ(hit.colliding, 5);
  ASSERT_FALSE(hit.bodies.empty());
  EXPECT_NE(hit.bodies[0].find("cup_"), std::string::npos) << hit.bodies[0];
  RunRecord bad = still;
  bad.joint_names[0] = "no_such_joint";
  EXPECT_THROW(AuditRecord(spec, SHELLY_URDF, test::ShippedAcmPath(), bad), std::invalid_argument);
}

}  // namespace
}  // namespace shelly::executor::bench

namespace shelly::executor::bench {
namespace {

// The judge on real tasks (the runner on the simulated Shelly, the refusal check on): bench
// seed 1 task 18 and seed 2 task 25 are refused before any motion ("78 candidates tried,
// rejected 61 by IK, 17 by collision" / "78 by IK": the look's mug 47 / 43 mm off the true one
// under the task's head miscalibration), yet the runner's own search on the true mug finds 1
// grasp on each: wrong refusals, counted as failures, and the report names them. The look runs
// without the table-outline registration (session 13's default, `--no-table-outline`): with it
// (the default since session 14) both tasks are grasped and make no wrong refusal to count.
TEST(GraspBenchJudge, BenchRefusalsTheTruthContradictsAreFailures) {
  for (const auto& [seed, index] : {std::pair<std::uint64_t, int>{1, 18}, {2, 25}}) {
    GraspBenchOptions o = Options(index + 1, seed);
    o.only_task = index;
    o.urdf_path = SHELLY_URDF;
    o.acm_path = test::ShippedAcmPath();
    RunOptions run;
    run.default_urdf = SHELLY_URDF;
    run.refusal_table_outline = false;
    const auto specs = MakeGraspTasks(o);
    ASSERT_EQ(specs.size(), 1u);
    const GraspTaskResult r = MakeTaskRunner(o, run)(specs[0]);
    EXPECT_TRUE(TaskRefused(r)) << "seed " << seed << " task " << index << ": " << TaskOutcome(r);
    EXPECT_EQ(r.refusal_runner_feasible, 1) << "seed " << seed << " task " << index;
    EXPECT_GT(r.refusal_dense_feasible, 1) << "seed " << seed << " task " << index;
    EXPECT_TRUE(TaskWronglyRefused(r)) << "seed " << seed << " task " << index;
    EXPECT_FALSE(TaskSucceeded(r)) << "seed " << seed << " task " << index;
    const GraspBenchReport report = Aggregate(specs, {r});
    EXPECT_EQ(report.wrong_refusals, std::vector<int>{index});
    EXPECT_EQ(report.succeeded, 0);
    EXPECT_EQ(report.refused, 1);
  }
}

}  // namespace
}  // namespace shelly::executor::bench
