#include "collision_benchmark.h"

#include <octomap/OcTree.h>

#include <unistd.h>
#include <algorithm>
#include <cstdio>
#include <string>
#include <chrono>
#include <memory>

#include "shelly/collision/collision_checker.h"
#include "shelly/ik/random.h"
#include "tabletop_scene.h"

namespace shelly::collision::bench {
namespace {

using Clock = std::chrono::steady_clock;

double Median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

}  // namespace

CollisionBenchReport RunCollisionBenchmark(const CollisionBenchOptions& opt,
                                           const CollisionProgressFn& progress) {
  if (opt.samples < 1) throw std::invalid_argument("collision bench: samples must be >= 1");
  const ik::RobotModel model = ik::RobotModel::FromUrdfFile(opt.urdf_path);
  const auto geometry = std::make_shared<const RobotGeometry>(RobotGeometry::Load(model));
  const AllowedCollisionMatrix acm = AllowedCollisionMatrix::Load(opt.acm_path, &model);

  // The tabletop: a table, and a cup on it.
  const std::vector<Box> table = TableBoxes();
  std::vector<Box> tabletop = table;
  tabletop.push_back({Eigen::Vector3d(0.07, 0.07, 0.10), Eigen::Vector3d(0.40, -0.20, 0.80)});
  World empty, boxes, mesh, octo;
  AddBoxes(tabletop, Representation::kPrimitives, "table", "", opt.octree_resolution, &boxes);
  // The table mesh goes through a file (World loads meshes from files): one per process, so
  // that benchmarks run side by side (ctest -j) never read each other's half-written file;
  // removed once loaded.
  const std::string mesh_path =
      opt.temp_dir + "/shelly_bench_table_" + std::to_string(static_cast<long>(getpid())) + ".stl";
  AddBoxes(tabletop, Representation::kMesh, "table", mesh_path, opt.octree_resolution, &mesh);
  std::remove(mesh_path.c_str());
  AddBoxes(tabletop, Representation::kOcTree, "tabletop", "", opt.octree_resolution, &octo);

  const CollisionChecker self(model, geometry, acm, &empty);
  const CollisionChecker scene(model, geometry, acm, &boxes);
  const CollisionChecker scene_mesh(model, geometry, acm, &mesh);
  const CollisionChecker octomap(model, geometry, acm, &octo);
  CheckerOptions plain_options;  // the peer: FCL alone behind the AABB cull
  plain_options.sphere_precheck = false;
  const CollisionChecker self_plain(model, geometry, acm, &empty, plain_options);
  const CollisionChecker scene_plain(model, geometry, acm, &boxes, plain_options);
  const CollisionChecker scene_mesh_plain(model, geometry, acm, &mesh, plain_options);
  const CollisionChecker octomap_plain(model, geometry, acm, &octo, plain_options);
  const auto& arm = self.chain();
  ik::SplitMix64 rng(opt.seed);
  std::vector<Eigen::VectorXd> qs(opt.samples, Eigen::VectorXd(arm.num_joints()));
  for (auto& q : qs) rng.FillWithin(arm.lower_limits(), arm.upper_limits(), &q);

  CollisionBenchReport report;
  report.octree_cells = 0;
  report.apart_proofs = self.ApartProofs();
  std::vector<std::vector<bool>> outcome;
  struct Case {
    const char* name;
    const CollisionChecker* checker;
    const CollisionChecker* plain;
  };
  for (const Case& c : {Case{"self", &self, &self_plain}, Case{"scene", &scene, &scene_plain},
                        Case{"octomap", &octomap, &octomap_plain},
                        Case{"scene_mesh", &scene_mesh, &scene_mesh_plain}}) {
    auto ctx = c.checker->MakeContext();
    auto plain_ctx = c.plain->MakeContext();
    CaseStats st;
    st.name = c.name;
    st.samples = opt.samples;
    std::vector<double> all, free;
    std::vector<bool> hit(opt.samples);
    all.reserve(opt.samples);
    free.reserve(opt.samples);
    double sum = 0.0;
    const int tick = std::max(1, opt.samples / 100);
    for (int s = 0; s < opt.samples; ++s) {
      const auto t0 = Clock::now();
      const CollisionResult r = c.checker->Check(qs[s], &ctx);
      const double us = std::chrono::duration<double, std::micro>(Clock::now() - t0).count();
      all.push_back(us);
      sum += us;
      hit[s] = r.in_collision;
      if (r.in_collision) {
        ++st.colliding;
      } else {
        free.push_back(us);
      }
      if (progress && (s % tick == 0 || s + 1 == opt.samples)) progress(c.name, s + 1, opt.samples);
    }
    std::vector<double> plain_all, plain_free;
    for (int s = 0; s < opt.samples; ++s) {
      const auto t0 = Clock::now();
      const CollisionResult r = c.plain->Check(qs[s], &plain_ctx);
      const double us = std::chrono::duration<double, std::micro>(Clock::now() - t0).count();
      plain_all.push_back(us);
      if (!r.in_collision) plain_free.push_back(us);
    }
    // Exhaustive reference after the timing loop (so that it does not warm the timed caches).
    for (int s = 0; s < opt.samples; ++s) {
      if (c.checker->CheckExhaustive(qs[s], &ctx).in_collision != hit[s])
        ++st.mismatches_vs_exhaustive;
    }
    report.precheck_mismatches += st.mismatches_vs_exhaustive;
    st.median_plain_us = Median(plain_all);
    st.median_free_plain_us = Median(plain_free);
    st.median_us = Median(all);
    st.median_free_us = Median(free);
    st.mean_us = sum / opt.samples;
    outcome.push_back(hit);
    report.cases.push_back(st);
  }
  for (int s = 0; s < opt.samples; ++s)
    report.primitive_vs_mesh_mismatches += outcome[1][s] != outcome[3][s];

  // Free states: seeded uniform configurations kept when free (rejection sampling, FCL alone
  // decides), as many as `samples`; then each timed with and without the pre-check.
  struct FreeCase {
    const char* name;
    const CollisionChecker* checker;
    const CollisionChecker* plain;
    std::uint64_t seed;
  };
  for (const FreeCase& c : {FreeCase{"scene", &scene, &scene_plain, opt.seed + 1},
                            FreeCase{"octomap", &octomap, &octomap_plain, opt.seed + 2}}) {
    auto ctx = c.checker->MakeContext();
    auto plain_ctx = c.plain->MakeContext();
    ik::SplitMix64 free_rng(c.seed);
    std::vector<Eigen::VectorXd> free;
    Eigen::VectorXd q(arm.num_joints());
    const std::string label = std::string("free_") + c.name;
    const int tick = std::max(1, opt.samples / 100);
    while (static_cast<int>(free.size()) < opt.samples) {
      free_rng.FillWithin(arm.lower_limits(), arm.upper_limits(), &q);
      if (c.plain->Check(q, &plain_ctx).in_collision) continue;
      free.push_back(q);
      if (progress && (free.size() % tick == 0))
        progress(std::string("find_") + c.name, static_cast<int>(free.size()), opt.samples);
    }
    FreeStats st;
    st.name = c.name;
    st.states = static_cast<int>(free.size());
    std::vector<double> on, off;
    std::vector<bool> pre_hit(free.size());
    on.reserve(free.size());
    off.reserve(free.size());
    // One pass per checker, as in the cases above (alternating the two would have each evict
    // the other's data from the caches at every state).
    for (size_t s = 0; s < free.size(); ++s) {
      const auto t0 = Clock::now();
      const CollisionResult r = c.checker->Check(free[s], &ctx);
      on.push_back(std::chrono::duration<double, std::micro>(Clock::now() - t0).count());
      st.decided_by_spheres += r.narrowphase_checks == 0;
      pre_hit[s] = r.in_collision;
      if (progress && (s % tick == 0 || s + 1 == free.size()))
        progress(label, static_cast<int>(s + 1), st.states);
    }
    for (size_t s = 0; s < free.size(); ++s) {
      const auto t0 = Clock::now();
      c.plain->Check(free[s], &plain_ctx);
      off.push_back(std::chrono::duration<double, std::micro>(Clock::now() - t0).count());
    }
    for (size_t s = 0; s < free.size(); ++s) {
      if (c.checker->CheckExhaustive(free[s], &ctx).in_collision != pre_hit[s])
        ++st.mismatches_vs_exhaustive;
    }
    st.median_us = Median(on);
    st.median_plain_us = Median(off);
    report.precheck_mismatches += st.mismatches_vs_exhaustive;
    report.free_cases.push_back(st);
  }
  report.octree_cells =
      static_cast<int>(VoxelizeBoxes(tabletop, opt.octree_resolution)->getNumLeafNodes());
  return report;
}

}  // namespace shelly::collision::bench
