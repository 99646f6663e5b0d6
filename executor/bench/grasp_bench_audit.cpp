#include "grasp_bench_audit.h"

#include <fstream>
#include <sstream>
#include <stdexcept>

#include "shelly/executor/simulated_shelly.h"
#include "tabletop_scene.h"
#include "tabletop_sim.h"

namespace shelly::executor::bench {
namespace {

std::string FolderOf(const std::string& path) {
  const auto slash = path.find_last_of('/');
  return slash == std::string::npos ? std::string(".") : path.substr(0, slash);
}

std::string ReadText(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw ik::ModelError("cannot read '" + path + "'");
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

}  // namespace

std::pair<std::string, std::string> WorldUrdfOf(const GraspTaskSpec& spec,
                                                const std::string& model_urdf_path) {
  if (!spec.world_urdf_path.empty()) {
    return {ReadText(spec.world_urdf_path), FolderOf(spec.world_urdf_path)};
  }
  PerturbationOptions p;
  p.sigma_t_m = spec.sigma_t_m;
  p.sigma_r_rad = spec.sigma_r_rad;
  p.seed = spec.world_seed;
  p.sigma_at = spec.sigma_at;
  return {PerturbUrdf(ReadText(model_urdf_path), p, model_urdf_path).urdf,
          FolderOf(model_urdf_path)};
}

void AddTableOf(const GraspTaskSpec& spec, collision::World* world) {
  collision::bench::TabletopSpec table;
  table.center_xy = spec.region.table_center_xy;
  table.top_size_xy = spec.region.table_size_xy;
  table.top_height = spec.region.table_top_m;
  const auto boxes = collision::bench::TableBoxes(table);
  for (size_t i = 0; i < boxes.size(); ++i) {
    world->AddBox(i == 0 ? std::string(kAuditTableTop) : "table_leg" + std::to_string(i - 1),
                  boxes[i].size, Eigen::Isometry3d(Eigen::Translation3d(boxes[i].center)));
  }
}

collision::World SceneOf(const GraspTaskSpec& spec) {
  collision::World world;
  AddTableOf(spec, &world);
  const Eigen::Isometry3d X_WM =
      Eigen::Translation3d(spec.mug_center_W) *
      Eigen::AngleAxisd(spec.handle_direction_rad, Eigen::Vector3d::UnitZ());
  world.AddMesh(kAuditMugBody,
                perception::bench::CylinderMesh(spec.mug_radius_m, spec.mug_height_m), X_WM);
  world.AddMesh(kAuditMugHandle,
                perception::bench::HandleMesh(spec.mug_radius_m, spec.mug_height_m), X_WM);
  return world;
}

CollisionAuditReport AuditRecord(const GraspTaskSpec& spec, const std::string& model_urdf_path,
                                 const std::string& acm_path, const RunRecord& record) {
  const auto [urdf, base] = WorldUrdfOf(spec, model_urdf_path);
  const ik::RobotModel world_model = ik::RobotModel::FromUrdfString(
      urdf, "the world robot of task " + std::to_string(spec.index), base);
  auto geometry =
      std::make_shared<const collision::RobotGeometry>(collision::RobotGeometry::Load(world_model));
  auto acm = collision::AllowedCollisionMatrix::Load(acm_path, &world_model);
  collision::World scene = SceneOf(spec);
  std::vector<int> q_index;
  for (const auto& name : record.joint_names) {
    int found = -1;
    for (int i = 0; i < world_model.num_positions(); ++i) {
      if (world_model.movable_joint(i).name == name) found = i;
    }
    if (found < 0) {
      throw std::invalid_argument("AuditRecord: the record's joint '" + name +
                                  "' is not a movable joint of the world robot");
    }
    q_index.push_back(found);
  }
  if (record.q_world.size() != record.t_s.size()) {
    throw std::invalid_argument("AuditRecord: " + std::to_string(record.q_world.size()) +
                                " world states for " + std::to_string(record.t_s.size()) +
                                " times");
  }
  double t_allow_handle = -1, t_hold = -1;
  for (const auto& e : record.events) {
    if (t_allow_handle < 0 && e.kind == "handle_allowed") t_allow_handle = e.t_s;
    if (t_hold < 0 && e.kind == "grasp") t_hold = e.t_s;
  }
  CollisionAudit audit(world_model, geometry, std::move(acm), &scene);
  const std::vector<AllowedContact> handle = {{kAuditMugHandle, "rightFinger1_link"},
                                              {kAuditMugHandle, "rightFinger2_link"}};
  std::vector<AllowedContact> held = handle;
  held.push_back({kAuditMugBody, kAuditTableTop, kRestingDepthM});  // resting, not pressed in
  Eigen::VectorXd q = world_model.home_configuration();
  bool allowing = false, holding = false;
  std::vector<Eigen::Isometry3d> X;
  for (size_t k = 0; k < record.t_s.size(); ++k) {
    const double t = record.t_s[k];
    if (record.q_world[k].size() != static_cast<int>(q_index.size())) {
      throw std::invalid_argument("AuditRecord: world state " + std::to_string(k) + " has " +
                                  std::to_string(record.q_world[k].size()) + " values for " +
                                  std::to_string(q_index.size()) + " joints");
    }
    // The previous state is where the event happened: the contacts change from the next motion.
    if (!holding && t_hold >= 0 && t > t_hold) {
      world_model.ForwardKinematicsAllLinks(q, &X);
      const Eigen::Isometry3d X_WG = X[world_model.link_index("grasp_frame")];
      for (const char* name : {kAuditMugBody, kAuditMugHandle}) {
        scene.Attach(name, "grasp_frame", X_WG.inverse() * scene.object(name).X_PO,
                     {"rightFinger1_link", "rightFinger2_link", "rightWrist2_link"});
      }
      audit.SetAllowed(held);
      holding = allowing = true;
    } else if (!allowing && t_allow_handle >= 0 && t > t_allow_handle) {
      audit.SetAllowed(handle);
      allowing = true;
    }
    for (size_t j = 0; j < q_index.size(); ++j) q[q_index[j]] = record.q_world[k][j];
    audit.AddState(t, q);
  }
  return audit.report();
}

}  // namespace shelly::executor::bench
