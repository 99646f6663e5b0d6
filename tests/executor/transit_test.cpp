// The transit (the planned move from home to the pre-grasp) touches nothing on the runs where
// it did: the screen task (rightFinger2_link / table_top at t 4.0 s before backlash
// compensation) and bench grasp seed 1 tasks 10 (hand_tag2_plate / table_top) and 4 (826
// states), each run as the bench runs it (the task spec from the bench's generator) and judged
// by the runner's audit AND the bench's own dense audit (grasp_bench_audit.h), up to the end of
// the transit. Bench task 39 (every step ok): the two audits agree on every state.
// The runner's planning budgets are never reached on these runs (RunOptions: the planner ends
// when it has a path, the simplifier after its rounds), so the answers do not depend on the
// machine's load.
#include <gtest/gtest.h>

#include <cstdint>
#include <cstdio>
#include <limits>
#include <memory>
#include <string>

#include "grasp_bench.h"
#include "grasp_bench_audit.h"
#include "grasp_bench_runner.h"
#include "shelly/collision/allowed_collision_matrix.h"
#include "shelly/collision/collision_checker.h"
#include "shelly/collision/robot_geometry.h"
#include "shelly/executor/grasp_task.h"
#include "shelly/executor/task_file.h"
#include "shelly_paths.h"

namespace shelly::executor {
namespace {

RunOptions Options() {
  RunOptions o;
  o.default_urdf = SHELLY_URDF;
  return o;
}

std::string Events(const TaskResult& r) {
  std::string s;
  for (const auto& st : r.steps)
    s += "  line " + std::to_string(st.line) + " " + ToString(st.type) + ": " +
         ToString(st.status) + " " + st.message + "\n";
  for (const auto& e : r.record.events)
    s += "  t " + std::to_string(e.t_s) + " " + e.kind + ": " + e.detail + "\n";
  return s + "  first world collision: " + r.first_world_collision + "\n";
}

// When the transit ended (the arm at the pre-grasp): the first "execute" event of a move to the
// pre-grasp — "to the pre-grasp: ..." planned from home, or, with the transit observed first
// (RunOptions::transit_observe_backoff_m, on by default; --transit-observe 0 turns it off), "to the pre-grasp
// (from the raised observation pose): ..." / "(from the observation pose)", the line after the
// servo at the observation pose; -1 if none.
double TransitEnd(const TaskResult& r) {
  for (const auto& e : r.record.events)
    if (e.kind == "execute" && (e.detail.rfind("to the pre-grasp:", 0) == 0 ||
                                e.detail.rfind("to the pre-grasp (from the", 0) == 0))
      return e.t_s;
  return -1;
}

// The time in the runner's "a / b at t T s" (its first colliding world state); -1 if none.
double FirstCollisionTime(const TaskResult& r) {
  const auto at = r.first_world_collision.rfind(" at t ");
  return at == std::string::npos ? -1 : std::stod(r.first_world_collision.substr(at + 6));
}

// The padded plans that fell back to the planning world are counted (StepReport::unpadded_plans,
// the README's "counted"): one for each "plan_padding" event that ends "(planned unpadded)", and
// a plan the shell guard solved after the solid refused it is not among them.
void ExpectUnpaddedPlansCounted(const TaskResult& r) {
  const std::string unpadded = " (planned unpadded)";
  int logged = 0, on_shell = 0, counted = 0;
  for (const auto& e : r.record.events) {
    if (e.kind != "plan_padding") continue;
    const bool fell_back = e.detail.size() >= unpadded.size() &&
                           e.detail.compare(e.detail.size() - unpadded.size(), unpadded.size(), unpadded) == 0;
    logged += fell_back;
    on_shell += !fell_back && e.detail.find("; shell guard: solved") != std::string::npos;
  }
  for (const auto& st : r.steps) counted += st.unpadded_plans;
  std::printf("  padded plans solved on the shell guard %d, planned unpadded %d (counted %d)\n", on_shell,
              logged, counted);
  EXPECT_EQ(counted, logged) << Events(r);
}

void Print(const char* what, const TaskResult& r) {
  std::printf("%s: %s; world states %d, colliding %d %s; compute %.3f s\n", what,
              r.success ? "success" : "failed", r.world_states_checked, r.world_collisions,
              r.first_world_collision.c_str(), r.compute_s);
  for (const auto& st : r.steps) {
    std::printf("  line %d %s: %s %s\n   ", st.line, ToString(st.type), ToString(st.status),
                st.message.c_str());
    for (const auto& [name, sec] : st.compute_parts_s) std::printf(" %s %.3f s", name.c_str(), sec);
    std::printf("\n");
  }
  for (const auto& e : r.record.events)
    if (e.kind == "path_clearance" || e.kind == "plan_padding" || e.kind == "plan" ||
        e.kind == "backlash_compensation")
      std::printf("  t %.3f %s: %s\n", e.t_s, e.kind.c_str(), e.detail.c_str());
}

// The diagnosis: the WORLD robot's least clearance to the true scene (the table and the mug,
// the bench's SceneOf) over the recorded states up to t_end, and the pair; printed beside the
// model's planned clearance (the runner's "path_clearance" event).
struct Clearance {
  double m = std::numeric_limits<double>::infinity();
  double t_s = -1;
  std::string pair;
};
Clearance WorldClearanceUntil(const bench::GraspTaskSpec& spec, const RunRecord& record,
                              double t_end) {
  const auto [urdf, base] = bench::WorldUrdfOf(spec, SHELLY_URDF);
  const ik::RobotModel world = ik::RobotModel::FromUrdfString(urdf, "world", base);
  auto geometry =
      std::make_shared<const collision::RobotGeometry>(collision::RobotGeometry::Load(world));
  const collision::World scene = bench::SceneOf(spec);
  collision::CheckerOptions co;
  co.tip_link = "grasp_frame";
  collision::CollisionChecker checker(
      world, geometry, collision::AllowedCollisionMatrix::Load(test::ShippedAcmPath(), &world),
      &scene, co);
  auto ctx = checker.MakeContext();
  std::vector<int> column;
  for (const auto& name : record.joint_names) {
    int found = -1;
    for (int i = 0; i < world.num_positions(); ++i)
      if (world.movable_joint(i).name == name) found = i;
    column.push_back(found);
  }
  const auto& chain_q = checker.chain().model_q_indices();
  Eigen::VectorXd q = world.home_configuration(), qc(chain_q.size());
  Clearance c;
  for (size_t k = 0; k < record.t_s.size() && record.t_s[k] <= t_end; ++k) {
    for (size_t j = 0; j < column.size(); ++j)
      if (column[j] >= 0) q[column[j]] = record.q_world[k][j];
    for (size_t i = 0; i < chain_q.size(); ++i) qc[i] = q[chain_q[i]];
    checker.SetStationaryConfiguration(q);
    const auto d = checker.Distance(qc, &ctx, collision::CheckScope::kWorld);
    if (d.distance_m < c.m) {
      c.m = d.distance_m;
      c.t_s = record.t_s[k];
      c.pair = checker.body_name(d.body_a, ctx) + " / " + checker.body_name(d.body_b, ctx);
    }
  }
  return c;
}

bench::GraspBenchOptions BenchOptions(int tasks) {
  bench::GraspBenchOptions o;
  o.tasks = tasks;
  o.seed = 1;
  o.urdf_path = SHELLY_URDF;
  o.acm_path = test::ShippedAcmPath();
  return o;
}

// Bench seed `seed` task `index` through the runner: no colliding state up to the end of the
// transit, by the runner's audit and by the bench's.
void ExpectBenchTransitTouchesNothing(int index, std::uint64_t seed = 1) {
  bench::GraspBenchOptions o = BenchOptions(index + 1);
  o.seed = seed;
  bench::GraspTaskSpec spec = bench::MakeGraspTasks(o)[index];
  const TaskResult r = RunTask(bench::ToTaskSpec(spec, o), Options());
  if (r.world_draws > 0) spec.world_seed = r.world_seed_used;
  const auto audit = bench::AuditRecord(spec, o.urdf_path, o.acm_path, r.record);
  Print(("bench seed " + std::to_string(seed) + " task " + std::to_string(index)).c_str(), r);
  const double t_end = TransitEnd(r);
  std::printf("  transit ended at t %.3f s; bench audit %lld of %lld colliding, first at %.3f s "
              "(%s)\n",
              t_end, audit.colliding, audit.states, audit.first_time_s,
              audit.bodies.empty() ? "none" : audit.bodies[0].c_str());
  ASSERT_GT(t_end, 0) << Events(r);
  const Clearance c = WorldClearanceUntil(spec, r.record, t_end);
  std::printf("  the world robot's least clearance on the transit: %.1f mm (%s) at t %.3f s\n",
              1e3 * c.m, c.pair.c_str(), c.t_s);
  EXPECT_GT(r.world_states_checked, 0);
  EXPECT_TRUE(audit.colliding == 0 || audit.first_time_s > t_end) << Events(r);
  EXPECT_TRUE(r.world_collisions == 0 || FirstCollisionTime(r) > t_end) << Events(r);
  ExpectUnpaddedPlansCounted(r);
}


// The screen task, judged by the runner's audit and by the bench's on the same scene (the
// task's table is the bench's, its mug the task file's: radius 4 cm, 10 cm tall).
TEST(Transit, ScreenTaskTransitTouchesNothing) {
  const TaskSpec task =
      ParseTaskFile(std::string(SHELLY_SOURCE_DIR) + "/executor/tasks/grasp_mug_screen.task");
  const TaskResult r = RunTask(task, Options());
  Print("screen task", r);
  bench::GraspTaskSpec spec;
  spec.world_seed = r.world_seed_used;
  spec.sigma_t_m = task.sigma_t_m;
  spec.sigma_r_rad = task.sigma_r_rad;
  ASSERT_EQ(task.objects.size(), 1u);
  spec.mug_radius_m = 0.04;
  spec.mug_height_m = 0.10;
  spec.mug_center_W = task.objects[0].p_W + Eigen::Vector3d(0, 0, 0.5 * spec.mug_height_m);
  spec.handle_direction_rad = task.objects[0].yaw_rad;
  ASSERT_TRUE(task.table.has_value());
  spec.region.table_center_xy = {task.table->cx_m, task.table->cy_m};
  spec.region.table_size_xy = {task.table->sx_m, task.table->sy_m};
  spec.region.table_top_m = task.table->top_z_m;
  const auto audit = bench::AuditRecord(spec, SHELLY_URDF, test::ShippedAcmPath(), r.record);
  const double t_end = TransitEnd(r);
  ASSERT_GT(t_end, 0) << Events(r);
  const Clearance c = WorldClearanceUntil(spec, r.record, t_end);
  std::printf("  transit ended at t %.3f s; the world robot's least clearance on it %.1f mm (%s) "
              "at t %.3f s; bench audit %lld of %lld colliding, first at %.3f s (%s)\n",
              t_end, 1e3 * c.m, c.pair.c_str(), c.t_s, audit.colliding, audit.states,
              audit.first_time_s, audit.bodies.empty() ? "none" : audit.bodies[0].c_str());
  EXPECT_GT(r.world_states_checked, 1000);
  EXPECT_TRUE(r.world_collisions == 0 || FirstCollisionTime(r) > t_end) << Events(r);
  EXPECT_TRUE(audit.colliding == 0 || audit.first_time_s > t_end) << Events(r);
  ExpectUnpaddedPlansCounted(r);
}

TEST(Transit, BenchSeed1Task10TransitTouchesNothing) { ExpectBenchTransitTouchesNothing(10); }
TEST(Transit, BenchSeed1Task4TransitTouchesNothing) { ExpectBenchTransitTouchesNothing(4); }
// The hand rose from below the top (at home, in front of the table) past the table's near right
// corner through the slab under the seen surface, where the map has no cells and the guard was
// a 5 cm shell over the seen cells' extent (which stopped 20 mm short of the true edge): seed 1
// task 35 (182 states hand_tag2_plate / table_top from t 3.56 s), seed 2 tasks 18 and 30
// (rightFinger1_link, rightWrist2_link / table_top at t 2.75, 2.37 s). The guard is now the seen
// top as a solid down to the floor, widened by the padding (TransitChecker).
TEST(Transit, BenchSeed1Task35TransitTouchesNothing) { ExpectBenchTransitTouchesNothing(35); }
TEST(Transit, BenchSeed2Task18TransitTouchesNothing) { ExpectBenchTransitTouchesNothing(18, 2); }
TEST(Transit, BenchSeed2Task30TransitTouchesNothing) { ExpectBenchTransitTouchesNothing(30, 2); }

// Task 39: the runner's audit and the bench's judge the same record alike.
TEST(Transit, BenchSeed1Task39AuditsAgree) {
  const bench::GraspBenchOptions o = BenchOptions(40);
  bench::GraspTaskSpec spec = bench::MakeGraspTasks(o)[39];
  const TaskResult r = RunTask(bench::ToTaskSpec(spec, o), Options());
  if (r.world_draws > 0) spec.world_seed = r.world_seed_used;
  const auto audit = bench::AuditRecord(spec, o.urdf_path, o.acm_path, r.record);
  Print("bench seed 1 task 39", r);
  std::printf("  bench audit %lld of %lld colliding, first at %.3f s (%s)\n", audit.colliding,
              audit.states, audit.first_time_s,
              audit.bodies.empty() ? "none" : audit.bodies[0].c_str());
  EXPECT_EQ(r.world_collisions == 0, audit.colliding == 0) << Events(r);
}

}  // namespace
}  // namespace shelly::executor
