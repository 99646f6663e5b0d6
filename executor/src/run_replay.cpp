// The replay page of `shelly run`: the task's scene and world robot, the run's record.
#include "run_replay.h"

#include <cmath>
#include <fstream>
#include <sstream>

#include "shelly/executor/simulated_shelly.h"
#include "tabletop_scene.h"
#include "tabletop_sim.h"

namespace shelly::cli {
namespace {

// The task file's mug (perception's: radius 4 cm, 10 cm tall).
constexpr double kMugRadiusM = 0.04, kMugHeightM = 0.10;
// The task file's shelf: boards and panels 2 cm thick.
constexpr double kShelfBoardM = 0.02;

Eigen::Isometry3d At(const Eigen::Vector3d& p_W, double yaw_rad) {
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.translation() = p_W;
  X.linear() = Eigen::AngleAxisd(yaw_rad, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  return X;
}

// A scene object of the page without its geometry (Box and Mesh add it).
viewer::SceneObject Placed(const std::string& name, viewer::Shape shape,
                           const Eigen::Isometry3d& X_WO, const Eigen::Vector4d& rgba) {
  viewer::SceneObject o;
  o.name = name;
  o.shape = shape;
  o.X_WO = X_WO;
  o.rgba = rgba;
  return o;
}

viewer::SceneObject Box(const std::string& name, const Eigen::Vector3d& size,
                        const Eigen::Isometry3d& X_WO, const Eigen::Vector4d& rgba) {
  viewer::SceneObject o = Placed(name, viewer::Shape::kBox, X_WO, rgba);
  o.box_size_m = size;
  return o;
}

viewer::SceneObject Mesh(const std::string& name, const collision::TriangleMesh& mesh,
                         const Eigen::Isometry3d& X_WO, const Eigen::Vector4d& rgba) {
  viewer::SceneObject o = Placed(name, viewer::Shape::kMesh, X_WO, rgba);
  o.mesh = mesh;
  return o;
}

std::string ReadText(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  if (!in) throw ik::ModelError("URDF file '" + path + "' cannot be read");
  return s.str();
}

}  // namespace

ik::RobotModel WorldRobotOf(const executor::TaskSpec& spec, const std::string& model_urdf) {
  switch (spec.world) {
    case executor::WorldSource::kModel:
      return ik::RobotModel::FromUrdfFile(model_urdf);
    case executor::WorldSource::kUrdf:
      return ik::RobotModel::FromUrdfFile(spec.world_urdf);
    case executor::WorldSource::kPerturb: {
      executor::PerturbationOptions o;
      o.sigma_t_m = spec.sigma_t_m;
      o.sigma_r_rad = spec.sigma_r_rad;
      o.seed = spec.world_seed;
      o.sigma_at = spec.sigma_at;
      const std::string dir = model_urdf.substr(0, model_urdf.find_last_of('/') + 1);
      const executor::PerturbationResult r = executor::PerturbUrdf(ReadText(model_urdf), o, model_urdf);
      return ik::RobotModel::FromUrdfString(r.urdf, "the world robot (" + model_urdf + " perturbed)",
                                            dir.empty() ? "." : dir);
    }
  }
  throw std::logic_error("unknown world source");
}

viewer::RunReplay RunReplayOf(const executor::TaskSpec& spec, const executor::RunRecord& record,
                              const ik::RobotModel& model, const ik::RobotModel& world) {
  viewer::RunReplay replay;
  replay.title = "shelly run " + spec.file.substr(spec.file.find_last_of('/') + 1);
  replay.model = viewer::TrajectoryFromSamples(model, record.joint_names, record.t_s, record.q_model,
                                               "controller's model (encoders)", "the run's model record");
  replay.world = viewer::TrajectoryFromSamples(world, record.joint_names, record.t_s, record.q_world,
                                               "world robot (true q)", "the run's world record");
  int servo = 0;
  for (const executor::RunEvent& e : record.events) {
    replay.events.push_back(
        {e.t_s, e.kind == "servo_correction" ? "servo " + std::to_string(++servo) : e.kind});
  }

  const Eigen::Vector4d wood(0.62, 0.47, 0.33, 1.0), grey(0.55, 0.57, 0.62, 1.0),
      mug_white(0.92, 0.92, 0.96, 1.0);
  if (spec.table) {
    collision::bench::TabletopSpec t;
    t.center_xy = {spec.table->cx_m, spec.table->cy_m};
    t.top_size_xy = {spec.table->sx_m, spec.table->sy_m};
    t.top_height = spec.table->top_z_m;
    int i = 0;
    for (const auto& b : collision::bench::TableBoxes(t)) {
      Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
      X.translation() = b.center;
      replay.objects.push_back(Box(i == 0 ? "table top" : "table leg " + std::to_string(i), b.size, X, wood));
      ++i;
    }
  }
  const std::string grasped = [&] {
    for (const auto& c : spec.commands) {
      if (c.type == executor::TaskCommandType::kGrasp) return c.object;
    }
    return std::string();
  }();
  std::size_t grasped_body = 0;
  for (const executor::TaskObject& o : spec.objects) {
    switch (o.kind) {
      case executor::TaskObjectKind::kMug: {
        // The mug's frame: the body's centre, the handle along its +x at the handle's yaw.
        const Eigen::Isometry3d X = At(o.p_W + Eigen::Vector3d(0, 0, kMugHeightM / 2), o.yaw_rad);
        if (o.name == grasped) grasped_body = replay.objects.size();
        replay.objects.push_back(Mesh(o.name, perception::bench::CylinderMesh(kMugRadiusM, kMugHeightM), X, mug_white));
        replay.objects.push_back(Mesh(o.name + " handle", perception::bench::HandleMesh(kMugRadiusM, kMugHeightM), X, mug_white));
        break;
      }
      case executor::TaskObjectKind::kBox:
        replay.objects.push_back(
            Box(o.name, o.size, At(o.p_W + Eigen::Vector3d(0, 0, o.size.z() / 2), o.yaw_rad), grey));
        break;
      case executor::TaskObjectKind::kShelf: {
        const Eigen::Isometry3d X = At(o.p_W, o.yaw_rad);
        const double sx = o.size.x(), sy = o.size.y(), sz = o.size.z();
        replay.objects.push_back(Box(o.name + " board", {sx, sy, kShelfBoardM},
                                     X * Eigen::Translation3d(0, 0, sz - kShelfBoardM / 2), grey));
        for (int side : {-1, 1}) {
          replay.objects.push_back(Box(o.name + (side < 0 ? " left panel" : " right panel"),
                                       {kShelfBoardM, sy, sz - kShelfBoardM},
                                       X * Eigen::Translation3d(side * sx / 2, 0, (sz - kShelfBoardM) / 2), grey));
        }
        break;
      }
    }
  }

  // The grasped mug rides with the world robot's grasp frame from the lift to the place.
  double t_lift = NAN, t_place = INFINITY;
  for (const executor::RunEvent& e : record.events) {
    if (e.kind == "lift" && std::isnan(t_lift)) t_lift = e.t_s;
    if (e.kind == "place" && !std::isnan(t_lift) && e.t_s >= t_lift && std::isinf(t_place)) t_place = e.t_s;
  }
  const std::string hand = world.has_link("grasp_frame") ? "grasp_frame" : "grabPositionHandR";
  if (!grasped.empty() && !std::isnan(t_lift) && grasped_body < replay.objects.size()) {
    const int hand_link = world.link_index(hand);
    std::vector<Eigen::Isometry3d> X_WL;
    auto X_WG_at = [&](double t) {
      // The world trajectory's configuration at t (linear between samples, as the page).
      const viewer::Trajectory& tr = replay.world;
      std::size_t i = 0;
      while (i + 1 < tr.t_s.size() && tr.t_s[i + 1] <= t) ++i;
      Eigen::VectorXd q = tr.q[i];
      if (i + 1 < tr.t_s.size() && t > tr.t_s[i]) {
        const double a = (t - tr.t_s[i]) / (tr.t_s[i + 1] - tr.t_s[i]);
        q = (1 - a) * tr.q[i] + a * tr.q[i + 1];
      }
      world.ForwardKinematicsAllLinks(q, &X_WL);
      return X_WL[hand_link];
    };
    const Eigen::Isometry3d X_GO = X_WG_at(t_lift).inverse() * replay.objects[grasped_body].X_WO;
    viewer::ObjectTrack body{grasped, {}, {}}, handle{grasped + " handle", {}, {}};
    auto add = [&](double t) {
      const Eigen::Isometry3d X_WO = X_WG_at(t) * X_GO;
      for (viewer::ObjectTrack* track : {&body, &handle}) {
        track->t_s.push_back(t);
        track->X_WO.push_back(X_WO);
      }
    };
    add(t_lift);
    for (double t : record.t_s) {
      if (t > t_lift && t <= t_place) add(t);
    }
    replay.tracks = {body, handle};
  }

  if (!record.map_path.empty()) replay.octomap_path = record.map_path;
  viewer::CameraView camera;
  camera.name = "head (true intrinsics)";
  camera.link = "rgbd_optical_frame";
  camera.range_m = 0.6;
  if (spec.camera_true) {
    camera.fx = spec.camera_true->fx;
    camera.fy = spec.camera_true->fy;
    camera.cx = spec.camera_true->cx;
    camera.cy = spec.camera_true->cy;
  }
  replay.camera = camera;
  return replay;
}

}  // namespace shelly::cli
