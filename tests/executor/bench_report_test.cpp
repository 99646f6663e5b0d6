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
    if (i == 3) {  // not graspable, refused before any motion
      t.status = GraspTaskStatus::kNotGraspable;
      t.message = "no collision-free grasp";
      t.compute_s = 0.2;
      continue;
    }
    t.status = GraspTaskStatus::kGrasped;
    t.graspable = t.moved = t.fingers_closed_on_handle = t.lifted = true;
    t.servo_error_m = 0.0004 * (i + 1);  // 0.4, 0.8, 1.2 mm: mean 0.8
    t.servo_error_rad = 0.002 * (i + 1);
    t.grasp_error_m = 0.002;
    t.corrections = 2;
    t.compute_s = 0.6;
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
        "mean_compute_s", "mean_sim_s", "per_task", "goals", "goals_met"}) {
    EXPECT_TRUE(j.contains(field)) << field;
  }
  EXPECT_EQ(j["tasks"], 4);
  EXPECT_EQ(j["graspable"], 3);
  EXPECT_EQ(j["refused"], 1);
  EXPECT_EQ(j["collisions"], 0);
  EXPECT_NEAR(j["max_servo_error_mm"].get<double>(), 1.2, 1e-12);
  EXPECT_EQ(j["goals_met"], true);
  ASSERT_EQ(j["per_task"].size(), 4u);
  EXPECT_EQ(j["per_task"][3]["status"], "not_graspable");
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

}  // namespace
