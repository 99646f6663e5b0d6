// The benchmark reports: goals named and judged on known figures, a non-finite measurement
// never meets its goal, the JSON holds it as null (and parses), and the text has one line per
// goal and a last line naming the missed goals.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <sstream>
#include <string>

#include "collision_benchmark_report.h"
#include "grasp_bench_report.h"
#include "ik_benchmark_report.h"
#include "perception_benchmark_report.h"
#include "planning_benchmark.h"

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

std::string LastLine(const std::string& text) {
  std::string t = text;
  while (!t.empty() && t.back() == '\n') t.pop_back();
  return t.substr(t.find_last_of('\n') + 1);
}

shelly::perception::bench::PerceptionBenchReport GoodPerception() {
  shelly::perception::bench::PerceptionBenchReport r;
  r.frames = 10;
  r.self_filter_ms = 3.9;
  r.self_filter_arm_ms = 4.1;
  r.insert_ms = 3.6;
  r.leak_rate = 0.00076;
  r.leak_rate_max = 0.0021;
  r.padding_m = 0.02;
  r.joint_perturbation_rad = 0.03;
  r.camera_offset_m = 0.01;
  r.camera_offset_rad = 0.0087;
  r.cups_found = 10;
  r.cup_error_mm = 2.04;
  r.cup_error_max_mm = 2.31;
  r.handles_found = 8;
  r.handles_not_seen = 2;
  r.handle_error_deg = 1.1;
  r.handle_error_max_deg = 2.4;
  r.tags_in_view = 20;
  r.tags_detected = 20;
  r.tag_detect_ms = 6.5;
  r.apriltag_only_ms = 5.5;
  r.tag_timing_runs = 21;
  r.tag_timing_tags_found = 5;
  r.tag_error_mm = 0.21;
  r.tag_error_rad = 0.0028;
  r.tag_error_max_mm = 0.24;
  r.tag_error_max_rad = 0.0033;
  r.render_ms = 12.0;
  r.render_supersample3_ms = 340.0;
  return r;
}

TEST(PerceptionBenchReport, GoalsOnKnownFigures) {
  using namespace shelly::perception::bench;
  const PerceptionBenchOptions options;
  auto r = GoodPerception();
  auto goals = EvaluateGoals(options, r);
  ASSERT_EQ(goals.size(), 13u);
  EXPECT_EQ(goals[0].name, "self_filter_plus_insert_ms");
  EXPECT_EQ(goals[7].name, "leak_rate_max");  // the worst frame's leak
  EXPECT_EQ(goals[8].name, "render_ms");
  EXPECT_DOUBLE_EQ(goals[8].threshold, 50.0);
  EXPECT_EQ(goals[9].name, "handle_error_max_deg");  // the worst frame's handle direction
  EXPECT_DOUBLE_EQ(goals[9].threshold, 5.0);
  EXPECT_DOUBLE_EQ(goals[0].measured, 4.1 + 3.6);  // the slower filter median counts
  EXPECT_EQ(goals[0].comparison, "<=");
  EXPECT_DOUBLE_EQ(goals[0].threshold, 30.0);
  for (const auto& g : goals) EXPECT_TRUE(g.met) << g.name;

  // 29.87 with the all-frames filter but 31 with the arm in view: missed, and named.
  r.self_filter_ms = 26.27;
  r.self_filter_arm_ms = 27.4;
  r.cups_found = 9;
  goals = EvaluateGoals(options, r);
  EXPECT_FALSE(goals[0].met);
  EXPECT_DOUBLE_EQ(goals[0].measured, 27.4 + 3.6);
  EXPECT_EQ(goals[2].name, "cups_found");
  EXPECT_FALSE(goals[2].met);
  std::ostringstream text;
  PrintReport(text, options, r);
  EXPECT_NE(text.str().find("\ngoal self_filter_plus_insert_ms <= 30: MISSED (31)\n"),
            std::string::npos)
      << text.str();
  EXPECT_NE(text.str().find("\ngoal leak_rate < 0.01: met (0.00076)\n"), std::string::npos);
  EXPECT_EQ(LastLine(text.str()), "goals MISSED: self_filter_plus_insert_ms, cups_found");
}

TEST(PerceptionBenchReport, NonFiniteIsNullAndNeverMet) {
  using namespace shelly::perception::bench;
  const PerceptionBenchOptions options;
  auto r = GoodPerception();
  r.tag_error_max_mm = kNaN;
  r.cup_error_max_mm = kInf;
  const auto goals = EvaluateGoals(options, r);
  EXPECT_FALSE(goals[3].met);  // cup_error_max_mm
  EXPECT_FALSE(goals[5].met);  // tag_error_max_mm
  const nlohmann::json j = ReportJson(options, r);
  EXPECT_TRUE(j["tag_error_max_mm"].is_null());
  EXPECT_TRUE(j["cup_error_max_mm"].is_null());
  EXPECT_TRUE(j["goals"][5]["measured"].is_null());
  EXPECT_FALSE(j["goals"][5]["met"].get<bool>());
  EXPECT_FALSE(j["goals_met"].get<bool>());
  // The text JSON is valid: it parses back to the same object.
  const std::string dumped = j.dump();
  EXPECT_EQ(dumped.find("nan"), std::string::npos);
  EXPECT_EQ(dumped.find("inf"), std::string::npos);
  EXPECT_EQ(nlohmann::json::parse(dumped), j);
}

TEST(PerceptionBenchReport, AllMetSaysSo) {
  using namespace shelly::perception::bench;
  std::ostringstream text;
  PrintReport(text, {}, GoodPerception());
  EXPECT_EQ(LastLine(text.str()), "all 13 goals met");
  EXPECT_NE(text.str().find("its belief is off by up to 0.030 rad a joint and the camera by "
                            "0.010 m / 0.0087 rad"),
            std::string::npos)
      << text.str();
  const nlohmann::json j = ReportJson({}, GoodPerception());
  EXPECT_TRUE(j["goals_met"].get<bool>());
  EXPECT_DOUBLE_EQ(j["perturbation"]["joint_rad"].get<double>(), 0.03);
  EXPECT_DOUBLE_EQ(j["perturbation"]["camera_offset_m"].get<double>(), 0.01);
}

shelly::ik::bench::IkBenchReport IkReport(double us_rate, double us_mean_ms) {
  using namespace shelly::ik::bench;
  IkBenchReport report;
  for (const char* protocol : {"mid_limits_seed", "random_seed"}) {
    ProtocolReport p;
    p.protocol = protocol;
    SolverStats us, lma, nr;
    us.name = "shelly";
    us.samples = lma.samples = nr.samples = 100;
    us.success_rate = us_rate;
    us.mean_ms = us_mean_ms;
    lma.name = "kdl_lma";
    lma.success_rate = 0.69;
    lma.mean_ms = 0.109;
    nr.name = "kdl_nr_jl";
    nr.success_rate = 0.59;
    nr.mean_ms = 2.3;
    p.solvers = {us, lma, nr};
    report.protocols.push_back(p);
  }
  return report;
}

TEST(IkBenchReport, GoalsOnKnownFigures) {
  using namespace shelly::ik::bench;
  const IkBenchOptions options;
  auto goals = EvaluateGoals(options, IkReport(1.0, 0.027));
  ASSERT_EQ(goals.size(), 7u);  // the six of the timed protocol and 0 status mismatches
  for (const auto& g : goals) EXPECT_TRUE(g.met) << g.name;
  // Slower than KDL's LMA (0.109 ms) and above 0.1 ms: two goals missed, both named.
  goals = EvaluateGoals(options, IkReport(1.0, 0.2));
  EXPECT_FALSE(goals[1].met);
  EXPECT_EQ(goals[4].name, "shelly_mean_ms_vs_kdl_lma");
  EXPECT_FALSE(goals[4].met);
  EXPECT_DOUBLE_EQ(goals[4].threshold, 0.109);
  EXPECT_TRUE(goals[5].met);
  std::ostringstream text;
  PrintReport(text, options, IkReport(1.0, 0.2));
  EXPECT_NE(text.str().find("\ngoal shelly_mean_ms <= 0.1: MISSED (0.2)\n"), std::string::npos)
      << text.str();
  EXPECT_EQ(LastLine(text.str()), "goals MISSED: shelly_mean_ms, shelly_mean_ms_vs_kdl_lma");
}

TEST(IkBenchReport, JsonHasBothProtocolsAndNullForNonFinite) {
  using namespace shelly::ik::bench;
  auto report = IkReport(1.0, kNaN);
  report.protocols[1].solvers[0].success_rate = 0.5;
  const nlohmann::json j = ReportJson({}, report);
  EXPECT_TRUE(j["shelly"]["mean_ms"].is_null());
  EXPECT_DOUBLE_EQ(j["shelly"]["random_seed"]["success_rate"].get<double>(), 0.5);
  EXPECT_EQ(j["goals"].size(), 7u);
  EXPECT_FALSE(j["goals"][1]["met"].get<bool>());
  EXPECT_EQ(nlohmann::json::parse(j.dump()), j);
}

TEST(IkBenchReport, DeterministicProtocolStatusMismatchesAndUnreachableAreGoals) {
  using namespace shelly::ik::bench;
  auto report = IkReport(1.0, 0.027);
  ProtocolReport iterations = report.protocols[0];
  iterations.protocol = "mid_limits_seed_iterations";
  iterations.max_iterations = 2000;
  iterations.solvers[0].success_rate = 0.99;  // misses the deterministic goal only
  report.protocols.push_back(iterations);
  report.protocols[0].solvers[0].status_mismatches = 1;
  report.unreachable.samples = 10;
  report.unreachable.unreachable = 10;
  report.unreachable.mean_ms = 0.2;
  const auto goals = EvaluateGoals({}, report);
  ASSERT_EQ(goals.size(), 16u);
  std::ostringstream text;
  PrintReport(text, {}, report);
  EXPECT_EQ(LastLine(text.str()),
            "goals MISSED: shelly_status_mismatches, "
            "shelly_success_rate_mid_limits_seed_iterations, unreachable_mean_ms")
      << text.str();
  const nlohmann::json j = ReportJson({}, report);
  EXPECT_EQ(j["shelly"]["mid_limits_seed_iterations"]["success_rate"].get<double>(), 0.99);
  EXPECT_EQ(j["shelly"]["status_mismatches"].get<int>(), 1);
  EXPECT_EQ(j["unreachable"]["samples"].get<int>(), 10);
  EXPECT_EQ(j["deterministic_max_iterations"].get<int>(), 2000);
}

TEST(IkBenchReport, MissingSolverIsAnError) {
  using namespace shelly::ik::bench;
  auto report = IkReport(1.0, 0.027);
  report.protocols[0].solvers.pop_back();
  EXPECT_THROW(EvaluateGoals({}, report), std::runtime_error);
}

TEST(CollisionBenchReport, GoalPerCaseAndMissedNamed) {
  using namespace shelly::collision::bench;
  CollisionBenchReport report;
  for (const char* name : {"self", "scene", "octomap"}) {
    CaseStats c;
    c.name = name;
    c.samples = 100;
    c.median_us = 8.0;
    report.cases.push_back(c);
  }
  auto goals = EvaluateGoals({}, report);
  ASSERT_EQ(goals.size(), 5u);  // no free-state sets in this report: no free_*_us goal
  EXPECT_EQ(goals[0].name, "scene_median_us");
  EXPECT_EQ(goals[4].name, "precheck_mismatches");
  for (const auto& g : goals) EXPECT_TRUE(g.met) << g.name;
  report.cases[2].mismatches_vs_exhaustive = 3;
  report.cases[1].median_us = kNaN;
  goals = EvaluateGoals({}, report);
  EXPECT_FALSE(goals[0].met);
  EXPECT_EQ(goals[3].name, "octomap_mismatches");
  EXPECT_FALSE(goals[3].met);
  std::ostringstream text;
  PrintReport(text, {}, report);
  EXPECT_NE(text.str().find("\ngoal octomap_mismatches == 0: MISSED (3)\n"), std::string::npos)
      << text.str();
  EXPECT_EQ(LastLine(text.str()), "goals MISSED: scene_median_us, octomap_mismatches");
  const nlohmann::json j = ReportJson({}, report);
  EXPECT_TRUE(j["scene_us"].is_null());
  EXPECT_EQ(j["mismatches"].get<int>(), 3);
  EXPECT_EQ(nlohmann::json::parse(j.dump()), j);
}

// ---- shelly bench grasp ----------------------------------------------------------------

shelly::executor::bench::GraspBenchReport GoodGrasp() {
  using namespace shelly::executor::bench;
  GraspBenchOptions o;
  o.tasks = 4;
  std::vector<GraspTaskResult> results(4);
  for (int i = 0; i < 4; ++i) {
    auto& t = results[i];
    t.world_draws = 1;  // the world robot's first draw stood
    if (i == 3) {  // not graspable, refused before any motion
      t.status = GraspTaskStatus::kNotGraspable;
      t.message = "no collision-free grasp";
      t.compute_s = 0.2;
      t.compute_wall_s = 0.4;  // CPU and wall reported apart
      t.refusal_runner_feasible = t.refusal_dense_feasible = 0;  // the truth agrees
      continue;
    }
    t.status = GraspTaskStatus::kGrasped;
    t.graspable = t.moved = t.fingers_closed_on_handle = t.lifted = true;
    t.servo_error_m = 0.0004 * (i + 1);  // 0.4, 0.8, 1.2 mm: mean 0.8
    t.servo_error_rad = 0.002 * (i + 1);
    t.grasp_error_m = 0.002;
    t.corrections = 2;
    t.corrections_pregrasp = 1 + i;  // 1, 2, 3
    t.servo_moves = 5;
    t.compute_s = 0.6;
    t.compute_wall_s = 1.2;
    t.sim_s = 3.0;
    t.audited_states = 5000;
  }
  return Aggregate(MakeGraspTasks(o), results);
}

TEST(GraspBenchReport, GoalsOnKnownFigures) {
  using namespace shelly::executor::bench;
  auto r = GoodGrasp();
  auto goals = EvaluateGoals(r);
  ASSERT_EQ(goals.size(), 6u);
  const char* names[] = {"success_rate",         "collisions",          "mean_servo_error_mm",
                         "mean_servo_error_rad", "mean_grasp_error_mm", "mean_compute_s"};
  const double thresholds[] = {0.995, 0, 1, 0.01, 3, 1};
  for (size_t i = 0; i < goals.size(); ++i) {
    EXPECT_EQ(goals[i].name, names[i]);
    EXPECT_DOUBLE_EQ(goals[i].threshold, thresholds[i]);
    EXPECT_TRUE(goals[i].met) << goals[i].name;
  }
  EXPECT_DOUBLE_EQ(goals[0].measured, 1.0);
  EXPECT_NEAR(goals[2].measured, 0.8, 1e-12);
  std::ostringstream text;
  PrintReport(text, {}, r);
  EXPECT_NE(text.str().find("goal success_rate >= 0.995: met (1)"), std::string::npos) << text.str();
  EXPECT_EQ(LastLine(text.str()), "all 6 goals met");

  // One colliding state fails its task and both goals; the task is named with its bodies.
  r.results[1].colliding_states = 3;
  r.results[1].first_collision_s = 4.25;
  r.results[1].collision_bodies = "rightForeArm_link / table_top";
  r = Aggregate(r.specs, r.results);
  goals = EvaluateGoals(r);
  EXPECT_FALSE(goals[0].met);
  EXPECT_DOUBLE_EQ(goals[0].measured, 0.75);
  EXPECT_FALSE(goals[1].met);
  EXPECT_DOUBLE_EQ(goals[1].measured, 3);
  text.str("");
  PrintReport(text, {}, r);
  EXPECT_NE(text.str().find("task 1 failed: grasped (3 colliding states from t = 4.25 s: "
                            "rightForeArm_link / table_top)"),
            std::string::npos)
      << text.str();
  EXPECT_EQ(LastLine(text.str()), "goals MISSED: success_rate, collisions");
}

TEST(GraspBenchReport, JsonHasTheIssuesFieldsAndNullForNothingMeasured) {
  using namespace shelly::executor::bench;
  GraspBenchOptions o;
  o.tasks = 4;
  const nlohmann::json j = ReportJson(o, GoodGrasp());
  for (const char* field :
       {"tasks", "graspable", "refused", "success_rate", "collisions", "mean_servo_error_mm",
        "max_servo_error_mm", "mean_servo_error_rad", "mean_grasp_error_mm", "mean_corrections",
        "mean_corrections_pregrasp", "mean_servo_moves", "mean_compute_s", "mean_sim_s", "per_task", "goals", "goals_met",
        "mean_compute_wall_s", "mean_setup_compute_s"}) {
    EXPECT_TRUE(j.contains(field)) << field;
  }
  // The issue's mean_compute_s is the CPU figure; the wall figure beside it.
  EXPECT_NEAR(j["mean_compute_s"].get<double>(), 0.5, 1e-12);
  EXPECT_NEAR(j["mean_compute_wall_s"].get<double>(), 1.0, 1e-12);
  EXPECT_NEAR(j["per_task"][3]["compute_wall_s"].get<double>(), 0.4, 1e-12);
  EXPECT_EQ(j["tasks"], 4);
  EXPECT_EQ(j["graspable"], 3);
  EXPECT_EQ(j["refused"], 1);
  EXPECT_EQ(j["collisions"], 0);
  EXPECT_NEAR(j["max_servo_error_mm"].get<double>(), 1.2, 1e-12);
  EXPECT_EQ(j["goals_met"], true);
  ASSERT_EQ(j["per_task"].size(), 4u);
  EXPECT_EQ(j["per_task"][3]["status"], "not_graspable");
  EXPECT_EQ(j["per_task"][3]["outcome"], "refused before any motion (not_graspable)");
  EXPECT_EQ(j["per_task"][0]["outcome"], "grasped and lifted");
  ASSERT_EQ(j["outcomes"].size(), 2u);
  EXPECT_EQ(j["outcomes"][0]["outcome"], "grasped and lifted");
  EXPECT_EQ(j["outcomes"][0]["count"], 3);
  EXPECT_EQ(j["outcomes"][0]["tasks"], nlohmann::json({0, 1, 2}));
  EXPECT_EQ(j["outcomes"][1]["tasks"], nlohmann::json({3}));
  EXPECT_EQ(j["per_task"][3]["refused"], true);
  EXPECT_EQ(j["per_task"][3]["success"], true);
  EXPECT_TRUE(j["per_task"][3]["servo_error_mm"].is_null());
  EXPECT_TRUE(j["per_task"][3]["first_collision_s"].is_null());
  EXPECT_EQ(nlohmann::json::parse(j.dump()), j);

  // Every task refused: the servo and grasp means are null and their goals missed.
  auto r = GoodGrasp();
  for (auto& t : r.results) t = r.results[3];
  r = Aggregate(r.specs, r.results);
  const nlohmann::json k = ReportJson(o, r);
  EXPECT_TRUE(k["mean_servo_error_mm"].is_null());
  EXPECT_TRUE(k["mean_grasp_error_mm"].is_null());
  EXPECT_EQ(k["goals_met"], false);
  const auto goals = EvaluateGoals(r);
  EXPECT_TRUE(goals[0].met);  // refusals before motion are successes
  EXPECT_FALSE(goals[2].met);
  EXPECT_FALSE(goals[4].met);
}

// ---- the reports' text, line for line -----------------------------------------------------
// The text of each report on known figures, as the reports printed it before their lines
// went through bench_goals.h's Printf (kept identical: a reader's scripts may parse it), and
// since then the grasp report's outcome table.

shelly::executor::bench::GraspBenchReport MixedGrasp() {
  using namespace shelly::executor::bench;
  auto r = GoodGrasp();
  r.results[1].colliding_states = 3;
  r.results[1].first_collision_s = 4.25;
  r.results[1].collision_bodies = "rightForeArm_link / table_top";
  r.results[1].world_draws = 3;  // redrawn twice (DrawWorldRobot)
  r.results[2].status = GraspTaskStatus::kFailed;
  r.results[2].message = "look (line 1): perception_failed: the mug's handle is not seen";
  r.results[2].failed_step = "look: perception_failed";
  r.results[2].fingers_closed_on_handle = r.results[2].lifted = false;
  r.results[2].servo_error_m = r.results[2].servo_error_rad = r.results[2].grasp_error_m = kNaN;
  r = Aggregate(r.specs, r.results);
  r.wall_s = 12.5;
  return r;
}

TEST(BenchReportText, GraspIsLineForLine) {
  using namespace shelly::executor::bench;
  GraspBenchOptions o;
  o.tasks = 4;
  std::ostringstream text;
  PrintReport(text, o, MixedGrasp());
  EXPECT_EQ(text.str(), R"(grasp benchmark: 4 randomized tasks (seed 1), world robot perturbed with sigma 0.003 m / 0.01 rad per task
  mug centre x 0.25-0.65 m, y -0.45-0.05 m on a 0.70 m table, handle over 360 deg, backlash x 0.50-1.50 of the default
  3 graspable, 1 refused before any motion (0 wrong refusals), 2 succeeded: success rate 50.00 %
  refusals searched again on the truth: 0 of 1 have a grasp by the runner's own search (wrong refusals: failures), 0 by the dense search without the tag rule (0 only by it: counted as successes)
  world robots: 6 draws for 4 tasks (1 tasks redrawn: the first draw's home touched its own body or the table)
  colliding executed states 3 (in 1 tasks; dense audit, 1 mm, exhaustive FCL)
  servo error (true grasp frame vs aim, 2 tasks) mean 0.600 mm / 0.0030 rad, max 0.800 mm; corrections mean 2.00 at the grasp (1.50 at the pre-grasp; servo moves 5.00)
  grasp error (true grasp frame vs true handle, 2 tasks) mean 2.000 mm
  compute 0.500 s CPU / task (planning, IK, perception; 1.000 s wall; setup 0.000 s CPU before it), simulator 2.250 s / task, wall 12.5 s
  outcomes (tasks):
        1  colliding states
        1  grasped and lifted
        1  look: perception_failed
        1  refused before any motion (not_graspable)
  task 1 failed: grasped (3 colliding states from t = 4.25 s: rightForeArm_link / table_top)
  task 2 failed: failed: look (line 1): perception_failed: the mug's handle is not seen
goal success_rate >= 0.995: MISSED (0.5)
goal collisions <= 0: MISSED (3)
goal mean_servo_error_mm <= 1: met (0.6)
goal mean_servo_error_rad <= 0.01: met (0.003)
goal mean_grasp_error_mm <= 3: met (2)
goal mean_compute_s <= 1: met (0.5)
goals MISSED: success_rate, collisions
)") << text.str();
  o.world_urdf_path = "/tmp/world.urdf";
  text.str("");
  PrintReport(text, o, GoodGrasp());
  EXPECT_EQ(text.str(), R"(grasp benchmark: 4 randomized tasks (seed 1), world robot /tmp/world.urdf
  mug centre x 0.25-0.65 m, y -0.45-0.05 m on a 0.70 m table, handle over 360 deg, backlash x 0.50-1.50 of the default
  3 graspable, 1 refused before any motion (0 wrong refusals), 4 succeeded: success rate 100.00 %
  refusals searched again on the truth: 0 of 1 have a grasp by the runner's own search (wrong refusals: failures), 0 by the dense search without the tag rule (0 only by it: counted as successes)
  colliding executed states 0 (in 0 tasks; dense audit, 1 mm, exhaustive FCL)
  servo error (true grasp frame vs aim, 3 tasks) mean 0.800 mm / 0.0040 rad, max 1.200 mm; corrections mean 2.00 at the grasp (2.00 at the pre-grasp; servo moves 5.00)
  grasp error (true grasp frame vs true handle, 3 tasks) mean 2.000 mm
  compute 0.500 s CPU / task (planning, IK, perception; 1.000 s wall; setup 0.000 s CPU before it), simulator 2.250 s / task, wall 0.0 s
  outcomes (tasks):
        3  grasped and lifted
        1  refused before any motion (not_graspable)
goal success_rate >= 0.995: met (1)
goal collisions <= 0: met (0)
goal mean_servo_error_mm <= 1: met (0.8)
goal mean_servo_error_rad <= 0.01: met (0.004)
goal mean_grasp_error_mm <= 3: met (2)
goal mean_compute_s <= 1: met (0.5)
all 6 goals met
)") << text.str();
}

TEST(BenchReportText, PerceptionIsLineForLine) {
  using namespace shelly::perception::bench;
  std::ostringstream text;
  PrintReport(text, {}, GoodPerception());
  EXPECT_EQ(text.str(), R"(perception benchmark: 10 seeded noisy 640x480 tabletop frames (seed 1)
  self-filter 3.90 ms (all frames), 4.10 ms (arm in view, 0 frames), OctoMap insert at 1 cm 3.60 ms (medians)
  (OctoMap's own ray casting of the same frames, discretized + lazy: 0.0 ms)
  render (depth + colour, table + cup + robot) 12.0 ms, 1x with 3x3 samples at edges (full 3x3 supersampling: 340.0 ms) (medians)
  self-filter padding 0.020 m; its belief is off by up to 0.030 rad a joint and the camera by 0.010 m / 0.0087 rad
  arm pixels leaking into the map 0.076 % (worst frame 0.210 %)
  table pixels dropped 0.00 %, within 40 px of the robot 0.00 %
  cup found 10 / 10, centre error mean 2.04 mm, max 2.31 mm
  mug handle found 8, not seen 2; direction error mean 1.10 deg, max 2.40 deg
  tag in view 20, detected 20, error mean 0.210 mm / 0.0028 rad, max 0.240 mm / 0.0033 rad
  (tag error: the frames above with the tag and its margin in view, 0 had the arm across the margin; then 0 frames made with the hand posed for it, until 20)
  tag detection, 640x480 with 5 tags (5 found), medians of 21 runs: TagDetector 6.50 ms, libapriltag alone 5.50 ms
goal self_filter_plus_insert_ms <= 30: met (7.7)
goal leak_rate < 0.01: met (0.00076)
goal cups_found >= 10: met (10)
goal cup_error_max_mm <= 3: met (2.31)
goal tags_detected >= 20: met (20)
goal tag_error_max_mm <= 2: met (0.24)
goal tag_error_max_rad <= 0.01: met (0.0033)
goal leak_rate_max < 0.01: met (0.0021)
goal render_ms <= 50: met (12)
goal handle_error_max_deg <= 5: met (2.4)
goal tags_in_view >= 20: met (20)
goal tag_detect_ms <= 10: met (6.5)
goal tag_timing_tags_found >= 5: met (5)
all 13 goals met
)") << text.str();
}

TEST(BenchReportText, PlanningIsLineForLine) {
  using namespace shelly::planning::bench;
  PlanningBenchOptions o;
  o.problems_path = "planning/bench/problems.txt";
  PlanningBenchReport r;
  r.problems = 20;
  PlannerStats ours, peer;
  ours.runs = peer.runs = 200;
  ours.solved = 200;
  peer.solved = 195;
  ours.success_rate = 1.0;
  peer.success_rate = 0.975;
  ours.median_ms = 40.659;
  ours.mean_ms = 54.711;
  ours.p95_ms = 143.478;
  ours.median_cpu_ms = 19.745;
  ours.p95_cpu_ms = 54.257;
  ours.path_length = 2.895;
  ours.hand_path_length_m = 0.952;
  peer.median_ms = 23.087;
  peer.mean_ms = 32.464;
  peer.p95_ms = 95.519;
  peer.median_cpu_ms = 10.81;
  peer.p95_cpu_ms = 41.1;
  peer.path_length = 2.885;
  peer.hand_path_length_m = 0.969;
  peer.dense_collisions = 63;
  r.ours_stats["RRTConnect"] = ours;
  r.peer_stats["RRTConnect"] = peer;
  r.paired_lengths["RRTConnect"] = {2.9, 2.88, 0.95, 0.97, 195};
  r.failures = {"RRTConnect cup3_side 4: timeout no solution within 1 s"};
  r.load_average = 6.9;
  r.total_s = 321.5;
  r.log_path = "planning_bench.log";
  std::ostringstream text;
  PrintReport(text, o, r);
  EXPECT_EQ(text.str(), R"(planning benchmark: 20 problems (planning/bench/problems.txt) x 10 runs (seeds 1..), time limit 1 s, motion resolution 0.01 m
  planner      who      success median ms   mean ms    p95 ms   cpu med   cpu p95 length rad    hand m  dense
  RRTConnect   shelly    100.0%    40.659    54.711   143.478    19.745    54.257      2.895     0.952      0
  RRTConnect   shelly's simplification per solved run (motions free + colliding, states checked): reduceVertices 0.0 + 0.0, 0; shortcuts 0.0 + 0.0, 0; smoothing 0.0 + 0.0, 0; runs cut by its time budget 0
  RRTConnect   shelly's phases, median CPU ms: goal sampling 0.000, planner 0.000, simplification 0.000, re-validation 0.000
  RRTConnect   peer       97.5%    23.087    32.464    95.519    10.810    41.100      2.885     0.969     63
  RRTConnect   runs both solved: 195; mean length shelly 2.900 rad / 0.950 m, peer 2.880 rad / 0.970 m; peer median / ours 0.6x
  (times: goal sampling + planning + post-processing, wall-clock, failures at the time spent; cpu: the planning thread's CPU time; dense: solved paths in collision at 1 mm)
  failed: RRTConnect cup3_side 4: timeout no solution within 1 s
  total 321.5 s, load average 6.90; OMPL log: planning_bench.log
goal RRTConnect_dense_collisions == 0: met (0)
goal RRTConnect_success_rate >= 1: met (1)
goal RRTConnect_median_ms <= 2: MISSED (40.659)
goal RRTConnect_p95_ms <= 20: MISSED (143.478)
goal RRTConnect_peer_median_over_ours >= 10: MISSED (0.56782)
goal RRTConnect_joint_length_over_peer <= 1: MISSED (1.00694)
goal RRTConnect_hand_length_over_peer <= 1: met (0.979381)
goals MISSED: RRTConnect_median_ms, RRTConnect_p95_ms, RRTConnect_peer_median_over_ours, RRTConnect_joint_length_over_peer
)") << text.str();
}

TEST(BenchReportText, FormatKeepsLinesOfAnyLengthAndGoalLinesAsPrinted) {
  using namespace shelly::bench;
  // The reports formatted into fixed 256- and 512-byte buffers before: a longer line was cut.
  const std::string path(700, 'p');
  EXPECT_EQ(Format("log %s: %d runs, %.2f s", path.c_str(), 20, 1.5),
            "log " + path + ": 20 runs, 1.50 s");
  EXPECT_EQ(Format("%s", ""), "");
  std::ostringstream out;
  Printf(out, "%5zu  %s\n", static_cast<size_t>(17), path.c_str());
  EXPECT_EQ(out.str(), "   17  " + path + "\n");
  EXPECT_EQ(GoalLine(Goal("collisions", 3, "<=", 0)), "goal collisions <= 0: MISSED (3)");
  EXPECT_EQ(GoalLine(Goal("success_rate", 1, ">=", 0.995)), "goal success_rate >= 0.995: met (1)");
  EXPECT_EQ(GoalLine(Goal("mean_ms", std::nan(""), "<=", 1)), "goal mean_ms <= 1: MISSED (nan)");
  // A planning report over a problem file with a long path names it whole.
  shelly::planning::bench::PlanningBenchOptions o;
  o.problems_path = "/" + path + "/problems.txt";
  std::ostringstream text;
  shelly::planning::bench::PrintReport(text, o, {});
  EXPECT_NE(text.str().find("(" + o.problems_path + ") x 10 runs (seeds 1..), time limit 1 s, "
                            "motion resolution 0.01 m\n"),
            std::string::npos)
      << text.str();
}

}  // namespace
