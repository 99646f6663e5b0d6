#include "tabletop_sim.h"

#include <cmath>
#include <limits>
#include <stdexcept>

#include "shelly/ik/kinematic_chain.h"
#include "shelly/ik/lm_ik.h"
#include "shelly/ik/random.h"
#include "tabletop_scene.h"

namespace shelly::perception::bench {

Belief PerturbBelief(const ik::RobotModel& model, const SimFrame& f, const BeliefError& e) {
  for (const double v : {e.joint_rad, e.camera_offset_m, e.camera_offset_rad}) {
    if (!std::isfinite(v) || v < 0)
      throw std::invalid_argument("belief error: joint_rad and camera offsets must be >= 0");
  }
  ik::SplitMix64 rng(e.seed);
  Belief b;
  b.q_model = f.q_model;
  const int yaw = model.joint(model.joint_index("head_yaw_joint")).q_index;
  const int pitch = model.joint(model.joint_index("head_pitch_joint")).q_index;
  for (int i = 0; i < b.q_model.size(); ++i) {
    const double d = rng.Uniform(-e.joint_rad, e.joint_rad);  // drawn for every joint
    if (i != yaw && i != pitch) b.q_model[i] += d;
  }
  auto unit = [&rng]() {
    Eigen::Vector3d v;
    do {
      v = Eigen::Vector3d(rng.Uniform(-1, 1), rng.Uniform(-1, 1), rng.Uniform(-1, 1));
    } while (v.norm() < 0.1 || v.norm() > 1.0);
    return Eigen::Vector3d(v.normalized());
  };
  Eigen::Isometry3d dX = Eigen::Isometry3d::Identity();
  dX.translation() = e.camera_offset_m * unit();
  dX.linear() = Eigen::AngleAxisd(e.camera_offset_rad, unit()).toRotationMatrix();
  b.X_WC = f.frame.X_WC * dX;
  return b;
}

namespace {

// The scene's meshes and their poses (the instances that point into `meshes`).
std::shared_ptr<const RenderedScene> KeepScene(const std::vector<RenderMesh>& meshes,
                                          const std::vector<RenderInstance>& instances,
                                          const RenderOptions& render) {
  auto scene = std::make_shared<RenderedScene>();
  scene->render = render;
  for (const RenderInstance& inst : instances) {
    for (size_t i = 0; i < meshes.size(); ++i) {
      if (inst.mesh != &meshes[i]) continue;
      scene->meshes.push_back(meshes[i]);
      scene->X_WM.push_back(inst.X_WM);
    }
  }
  return scene;
}

}  // namespace

struct TabletopSimulator::Impl {
  ik::RobotModel model;
  RobotRenderModel robot;
  ik::KinematicChain head;
  ik::KinematicChain to_tag;
  int pitch_q, yaw_q;
  explicit Impl(const ik::RobotModel& m)
      : model(m),
        robot(RobotRenderModel::Load(m)),
        head(m, "base_link", "rgbd_optical_frame"),
        to_tag(m, "base_link", "hand_tag"),
        pitch_q(m.joint(m.joint_index("head_pitch_joint")).q_index),
        yaw_q(m.joint(m.joint_index("head_yaw_joint")).q_index) {}
};

TabletopSimulator::TabletopSimulator(const ik::RobotModel& model)
    : impl_(std::make_unique<Impl>(model)) {}
TabletopSimulator::~TabletopSimulator() = default;

std::vector<SimFrame> TabletopSimulator::MakeSequence(const SimOptions& o, int frames) const {
  if (frames < 1) throw std::invalid_argument("MakeSequence: frames must be >= 1");
  if (o.seed > std::numeric_limits<std::uint64_t>::max() - static_cast<std::uint64_t>(frames - 1))
    throw std::invalid_argument("MakeSequence: seed + frames - 1 overflows");
  std::vector<SimFrame> out;
  for (int k = 0; k < frames; ++k) {
    SimOptions v = o;
    v.seed = o.seed + static_cast<std::uint64_t>(k);
    v.scene_seed = o.scene_seed.value_or(o.seed);
    out.push_back(Make(v));
  }
  return out;
}

SimFrame TabletopSimulator::Make(const SimOptions& o) const {
  const Impl& m = *impl_;
  // The scene's stream draws the table shift and the mug's size and place; the view's stream
  // (seed) skips those six draws and draws the head and the arm: with seed == scene seed the
  // two are one stream, the frames of the simulator before it had scene seeds. The handle and
  // the clutter come from a third stream of the scene seed.
  const std::uint64_t scene_seed = o.scene_seed.value_or(o.seed);
  ik::SplitMix64 scene_rng(scene_seed);
  ik::SplitMix64 rng(o.seed);
  for (int k = 0; k < 6; ++k) rng.Next();
  ik::SplitMix64 object_rng(scene_seed ^ 0x4D55474841ull);
  SimFrame f;
  // The table, shifted a little, and a mug on its left half (away from the right arm).
  collision::bench::TabletopSpec spec;
  spec.center_xy += Eigen::Vector2d(scene_rng.Uniform(-0.03, 0.03), scene_rng.Uniform(-0.03, 0.03));
  const auto boxes = collision::bench::TableBoxes(spec);
  f.cup_radius_m = scene_rng.Uniform(0.035, 0.045);
  f.cup_height_m = scene_rng.Uniform(0.09, 0.12);
  const bool clutter = o.scene == SimScene::kClutter;
  f.cup_center_W << scene_rng.Uniform(0.38, clutter ? 0.48 : 0.62), scene_rng.Uniform(-0.02, 0.18),
      spec.top_height + 0.5 * f.cup_height_m;
  if (o.mug_xy) f.cup_center_W.head<2>() = *o.mug_xy;
  const double drawn = object_rng.Uniform(-M_PI, M_PI);
  f.handle_direction_rad = std::isnan(o.handle_direction_rad) ? drawn : o.handle_direction_rad;
  if (!std::isfinite(f.handle_direction_rad))
    throw std::invalid_argument("SimOptions: handle_direction_rad must be finite or NaN");
  const Eigen::Vector3d dir(std::cos(f.handle_direction_rad), std::sin(f.handle_direction_rad), 0);
  f.handle_grasp_point_W =
      f.cup_center_W + (f.cup_radius_m + 0.5 * kHandleReachM) * dir +
      Eigen::Vector3d(0, 0, 0.5 * (kHandleBottomAboveBaseM - kHandleTopBelowRimM));
  if (clutter) {
    // A box and a bottle behind the mug (farther from the robot), 3.5 cm clear of each other
    // and of the mug's footprint (body and handle), on the table.
    const double mug_r = f.cup_radius_m + kHandleReachM;
    SimFrame::Object box{
        "box", Eigen::Isometry3d::Identity(),
        Eigen::Vector3d(object_rng.Uniform(0.08, 0.12), object_rng.Uniform(0.06, 0.10),
                        object_rng.Uniform(0.06, 0.12))};
    const double bottle_r = object_rng.Uniform(0.03, 0.04);
    SimFrame::Object bottle{
        "bottle", Eigen::Isometry3d::Identity(),
        Eigen::Vector3d(2 * bottle_r, 2 * bottle_r, object_rng.Uniform(0.18, 0.25))};
    box.X_WO.linear() = Eigen::AngleAxisd(object_rng.Uniform(-M_PI, M_PI), Eigen::Vector3d::UnitZ())
                            .toRotationMatrix();
    const double box_r = 0.5 * box.size.head<2>().norm();
    for (int attempt = 0;; ++attempt) {
      const Eigen::Vector2d pb(object_rng.Uniform(0.52, 0.72), object_rng.Uniform(-0.20, 0.12));
      const Eigen::Vector2d pc(object_rng.Uniform(0.52, 0.72), object_rng.Uniform(-0.20, 0.12));
      const Eigen::Vector2d pm = f.cup_center_W.head<2>();
      const double gap = 0.035;
      if (((pb - pm).norm() > box_r + mug_r + gap && (pc - pm).norm() > bottle_r + mug_r + gap &&
           (pb - pc).norm() > box_r + bottle_r + gap) ||
          attempt == 200) {
        if (attempt == 200) throw std::logic_error("simulator: cannot place the clutter");
        box.X_WO.translation() << pb, spec.top_height + 0.5 * box.size.z();
        bottle.X_WO.translation() << pc, spec.top_height + 0.5 * bottle.size.z();
        break;
      }
    }
    f.clutter = {box, bottle};
  }
  // Head looking down at the table, the mug's centre in view at 0.5-1.0 m.
  f.q_model = m.model.home_configuration();
  Eigen::Isometry3d X_WC = Eigen::Isometry3d::Identity();
  for (int attempt = 0;; ++attempt) {
    f.q_model[m.pitch_q] = rng.Uniform(0.85, 0.95);
    f.q_model[m.yaw_q] = rng.Uniform(-0.05, 0.05);
    Eigen::VectorXd qh(2);
    qh << f.q_model[m.head.model_q_indices()[0]], f.q_model[m.head.model_q_indices()[1]];
    X_WC = m.head.TipPose(qh);
    const Eigen::Vector3d p_C = X_WC.inverse() * f.cup_center_W;
    const Eigen::Vector2d px = Intrinsics().Project(p_C);
    f.cup_distance_m = p_C.norm();
    if (p_C.z() > 0 && px.x() > 60 && px.y() > 60 && px.x() < Intrinsics().width - 60 &&
        px.y() < Intrinsics().height - 60 && f.cup_distance_m > 0.5 && f.cup_distance_m < 1.0)
      break;
    if (attempt == 100) throw std::logic_error("simulator: no head pose sees the mug");
  }
  // The hand shows its tag to the camera at tag_distance_m, right of and below the centre.
  ik::IkOptions iko;
  iko.max_time_s = 0;
  iko.max_iterations = 20000;
  iko.random_seed = o.seed;
  ik::LmIkSolver solver(m.to_tag, iko);
  Eigen::VectorXd q_fallback;  // a reached pose whose tag is hidden: the arm is still in view
  for (int attempt = 0; attempt < 60 && !f.tag_in_view; ++attempt) {
    const Eigen::Vector3d ray_C =
        Eigen::Vector3d(rng.Uniform(0.10, 0.30), rng.Uniform(0.05, 0.25), 1.0).normalized();
    Eigen::Isometry3d X_CT = Eigen::Isometry3d::Identity();
    X_CT.translation() = o.tag_distance_m * ray_C;
    // z into the tag along the ray (tilted up to 0.3 rad), any roll about it (the arm decides).
    const Eigen::Vector3d z =
        (ray_C + Eigen::Vector3d(rng.Uniform(-0.3, 0.3), rng.Uniform(-0.3, 0.3), 0)).normalized();
    const double roll = rng.Uniform(-M_PI, M_PI);
    const Eigen::Vector3d x0 = (Eigen::Vector3d::UnitX() - z.x() * z).normalized();
    const Eigen::Vector3d x = Eigen::AngleAxisd(roll, z) * x0;
    X_CT.linear().col(0) = x;
    X_CT.linear().col(1) = z.cross(x);
    X_CT.linear().col(2) = z;
    const ik::IkResult r = solver.Solve(ik::IkTarget::Pose6D(X_WC * X_CT), m.to_tag.mid_limits());
    if (!r.converged()) continue;
    Eigen::VectorXd q = f.q_model;
    for (int i = 0; i < r.q.size(); ++i) q[m.to_tag.model_q_indices()[i]] = r.q[i];
    // Keep it only if the arm does not hide the tag: its centre and the plate's four corners
    // (the white margin the detector needs) must show the plate.
    std::vector<Eigen::Isometry3d> X;
    m.model.ForwardKinematicsAllLinks(q, &X);
    std::vector<RenderInstance> robot_only;
    m.robot.AppendInstances(X, &robot_only);
    const RenderImages check = Render(robot_only, Intrinsics(), X_WC);
    const int plate_label = kRobotLabelBase + m.model.link_index("hand_tag_plate");
    bool visible = true;
    const double c = 0.040;
    for (const Eigen::Vector3d& p_T :
         {Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(-c, -c, 0), Eigen::Vector3d(c, -c, 0),
          Eigen::Vector3d(c, c, 0), Eigen::Vector3d(-c, c, 0)}) {
      const Eigen::Vector2d px = Intrinsics().Project(X_CT * p_T);
      const int u = static_cast<int>(std::lround(px.x())),
                v = static_cast<int>(std::lround(px.y()));
      visible = visible && u >= 0 && v >= 0 && u < check.label.cols && v < check.label.rows &&
                check.label.at<int>(v, u) == plate_label;
    }
    if (!visible) {
      if (q_fallback.size() == 0) q_fallback = q;
      continue;
    }
    f.q_model = q;
    f.tag_in_view = true;
  }
  if (!f.tag_in_view && q_fallback.size() > 0) f.q_model = q_fallback;
  std::vector<Eigen::Isometry3d> X_RL;
  m.model.ForwardKinematicsAllLinks(f.q_model, &X_RL);
  f.X_WT = X_RL[m.model.link_index("hand_tag")];
  // Render.
  std::vector<RenderMesh> scene;
  for (const auto& b : boxes) {
    RenderMesh rm;
    rm.mesh = collision::BoxMesh(b.size, b.center);
    rm.color_bgr = cv::Vec3b(40, 90, 140);
    rm.label = kTableLabel;
    scene.push_back(rm);
  }
  std::vector<Eigen::Isometry3d> X_WM(scene.size(), Eigen::Isometry3d::Identity());
  Eigen::Isometry3d X_Wcup = Eigen::Isometry3d::Identity();
  X_Wcup.translation() = f.cup_center_W;
  RenderMesh cup;
  cup.mesh = CylinderMesh(f.cup_radius_m, f.cup_height_m);
  cup.color_bgr = cv::Vec3b(30, 30, 210);
  cup.label = kMugLabel;
  scene.push_back(cup);
  X_WM.push_back(X_Wcup);
  RenderMesh handle = cup;
  handle.mesh = HandleMesh(f.cup_radius_m, f.cup_height_m);
  handle.label = kHandleLabel;
  scene.push_back(handle);
  X_WM.push_back(X_Wcup * Eigen::AngleAxisd(f.handle_direction_rad, Eigen::Vector3d::UnitZ()));
  for (const auto& obj : f.clutter) {
    RenderMesh rm;
    if (obj.kind == "box") {
      rm.mesh = collision::BoxMesh(obj.size);
      rm.color_bgr = cv::Vec3b(60, 160, 60);
      rm.label = kBoxLabel;
    } else {
      rm.mesh = CylinderMesh(0.5 * obj.size.x(), obj.size.z());
      rm.color_bgr = cv::Vec3b(160, 120, 40);
      rm.label = kBottleLabel;
    }
    scene.push_back(rm);
    X_WM.push_back(obj.X_WO);
  }
  std::vector<RenderInstance> instances;
  for (size_t i = 0; i < scene.size(); ++i) instances.push_back({&scene[i], X_WM[i]});
  RenderOptions ro;
  ro.supersample = o.supersample;
  ro.edge_supersample = o.edge_supersample;
  f.scene = KeepScene(scene, instances, ro);
  m.robot.AppendInstances(X_RL, &instances);
  const RenderImages img = Render(instances, Intrinsics(), X_WC, ro);
  f.frame.intrinsics = Intrinsics();
  f.frame.X_WC = X_WC;
  f.frame.color_bgr = img.color_bgr;
  f.clean_depth_m = img.depth_m;
  f.label = img.label;
  DepthNoiseOptions noise;
  noise.seed = o.seed;
  f.frame.depth_m =
      o.noise ? ApplyDepthNoise(img.depth_m, img.incidence, noise) : img.depth_m.clone();
  return f;
}

RenderImages TabletopSimulator::RenderScene(const SimFrame& f, const Eigen::VectorXd& q_model,
                                            const Eigen::Isometry3d& X_WC,
                                            const Intrinsics& K) const {
  RenderImages out;
  RenderScene(f, q_model, X_WC, K, &out);
  return out;
}

void TabletopSimulator::RenderScene(const SimFrame& f, const Eigen::VectorXd& q_model,
                                    const Eigen::Isometry3d& X_WC, const Intrinsics& K,
                                    RenderImages* out) const {
  if (!f.scene) throw std::invalid_argument("RenderScene: the frame has no scene");
  std::vector<RenderInstance> instances;
  for (size_t i = 0; i < f.scene->meshes.size(); ++i)
    instances.push_back({&f.scene->meshes[i], f.scene->X_WM[i]});
  std::vector<Eigen::Isometry3d> X_RL;
  impl_->model.ForwardKinematicsAllLinks(q_model, &X_RL);
  impl_->robot.AppendInstances(X_RL, &instances);
  Render(instances, K, X_WC, f.scene->render, out);
}

SimFrame TabletopSimulator::MakeView(const SimFrame& base, double head_pitch_rad,
                                     double head_yaw_rad, std::uint64_t noise_seed,
                                     bool noise, const Intrinsics& K) const {
  const Impl& m = *impl_;
  for (const auto& [name, value] :
       {std::pair{"head_pitch_joint", head_pitch_rad}, {"head_yaw_joint", head_yaw_rad}}) {
    const auto& j = m.model.joint(m.model.joint_index(name));
    if (!(value >= j.lower && value <= j.upper)) {
      throw std::invalid_argument(std::string("MakeView: ") + name + " = " +
                                  std::to_string(value) + " rad is outside its limits");
    }
  }
  SimFrame f = base;
  f.q_model[m.pitch_q] = head_pitch_rad;
  f.q_model[m.yaw_q] = head_yaw_rad;
  Eigen::VectorXd qh(2);
  qh << f.q_model[m.head.model_q_indices()[0]], f.q_model[m.head.model_q_indices()[1]];
  const Eigen::Isometry3d X_WC = m.head.TipPose(qh);
  const RenderImages img = RenderScene(f, f.q_model, X_WC, K);
  f.frame.intrinsics = K;
  f.frame.X_WC = X_WC;
  f.frame.color_bgr = img.color_bgr;
  f.clean_depth_m = img.depth_m;
  f.label = img.label;
  DepthNoiseOptions no;
  no.seed = noise_seed;
  f.frame.depth_m = noise ? ApplyDepthNoise(img.depth_m, img.incidence, no) : img.depth_m.clone();
  // The tag is in view if its centre and the plate's corners show the plate.
  const Eigen::Isometry3d X_CT = X_WC.inverse() * f.X_WT;
  const int plate_label = kRobotLabelBase + m.model.link_index("hand_tag_plate");
  const double c = 0.040;
  f.tag_in_view = true;
  for (const Eigen::Vector3d& p_T :
       {Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(-c, -c, 0), Eigen::Vector3d(c, -c, 0),
        Eigen::Vector3d(c, c, 0), Eigen::Vector3d(-c, c, 0)}) {
    const Eigen::Vector3d p_C = X_CT * p_T;
    const Eigen::Vector2d px = K.Project(p_C);
    const int u = static_cast<int>(std::lround(px.x())), v = static_cast<int>(std::lround(px.y()));
    f.tag_in_view = f.tag_in_view && p_C.z() > 0 && u >= 0 && v >= 0 && u < f.label.cols &&
                    v < f.label.rows && f.label.at<int>(v, u) == plate_label;
  }
  return f;
}

}  // namespace shelly::perception::bench
