#include "grasp_bench_refusal.h"

#include <cmath>
#include <memory>

#include "grasp_bench_audit.h"
#include "shelly/collision/allowed_collision_matrix.h"
#include "shelly/collision/collision_checker.h"
#include "shelly/collision/robot_geometry.h"
#include "shelly/collision/world.h"
#include "shelly/executor/grasp_candidates.h"
#include "tabletop_sim.h"

namespace shelly::executor::bench {

RefusalChecker::RefusalChecker(const std::string& urdf_path, const std::string& acm_path)
    : model_(ik::RobotModel::FromUrdfFile(urdf_path)),
      geometry_(std::make_shared<const collision::RobotGeometry>(collision::RobotGeometry::Load(model_))),
      acm_(collision::AllowedCollisionMatrix::Load(acm_path, &model_)) {}

RefusalCheck CheckRefusal(const GraspTaskSpec& spec, const std::string& urdf_path,
                          const std::string& acm_path) {
  return RefusalChecker(urdf_path, acm_path).Check(spec);
}

RefusalCheck RefusalChecker::Check(const GraspTaskSpec& spec) const {
  const ik::RobotModel& model = model_;
  collision::World world;
  AddTableOf(spec, &world);
  // The true mug in the finder's terms: perception's simulated handle (bars, reach, heights).
  PerceivedMug mug;
  mug.center_B = spec.mug_center_W;
  mug.radius_m = spec.mug_radius_m;
  mug.height_m = spec.mug_height_m;
  mug.handle_direction_rad = spec.handle_direction_rad;
  mug.handle_grasp_point_B = spec.handle_grasp_point_W;
  mug.handle_bar_m = perception::bench::kHandleBarM;
  mug.handle_reach_m = perception::bench::kHandleReachM;
  mug.handle_top_below_rim_m = perception::bench::kHandleTopBelowRimM;
  mug.handle_bottom_above_base_m = perception::bench::kHandleBottomAboveBaseM;
  AddMugToWorld(mug, &world);
  collision::CheckerOptions co;
  co.tip_link = "grasp_frame";
  collision::CollisionChecker checker(model, geometry_, acm_, &world, co);
  const Eigen::VectorXd home = model.home_configuration();
  checker.SetStationaryConfiguration(home);

  // Both searches: feasible candidates, tried, and the finder's reason when none survived.
  auto search = [&](const GraspOptions& o, int* tried, int* feasible, std::string* reason) {
    GraspCandidateFinder finder(model, o);
    const GraspCandidatesResult r = finder.Find(mug, checker);
    *tried = r.tried;
    *feasible = static_cast<int>(r.candidates.size());
    if (r.candidates.empty()) *reason = r.message;
  };
  RefusalCheck out;
  GraspOptions runner;
  runner.seed = spec.task_seed;
  runner.q_model_rest = home;
  search(runner, &out.runner_tried, &out.runner_feasible, &out.runner_reason);
  GraspOptions dense = runner;
  dense.approach_step_rad = 5.0 * M_PI / 180.0;
  dense.tilts_rad.clear();
  for (int k = 0; k <= 6; ++k) dense.tilts_rad.push_back(k * 7.5 * M_PI / 180.0);
  dense.ik_seeds = 8;
  dense.require_visible_tag = false;
  search(dense, &out.dense_tried, &out.dense_feasible, &out.dense_reason);
  return out;
}

}  // namespace shelly::executor::bench
