#include "shelly/executor/sim_world.h"

#include <chrono>
#include <cmath>
#include <sstream>
#include <utility>

#include "shelly/ik/random.h"
#include "shelly/perception/mug.h"

namespace shelly::executor {

std::vector<SimBox> TableBoxes(const std::string& name, const Eigen::Vector2d& center_xy,
                               const Eigen::Vector2d& size_xy, double top_height_m,
                               double thickness_m, double leg_m, double inset_m) {
  std::vector<SimBox> out;
  SimBox top;
  top.name = name + "_top";
  top.size_m << size_xy, thickness_m;
  top.X_WO.translation() << center_xy, top_height_m - 0.5 * thickness_m;
  out.push_back(top);
  const double leg_h = top_height_m - thickness_m;
  const Eigen::Vector2d half = 0.5 * size_xy - Eigen::Vector2d::Constant(inset_m + 0.5 * leg_m);
  int k = 0;
  for (const double sx : {-1.0, 1.0}) {
    for (const double sy : {-1.0, 1.0}) {
      SimBox leg;
      leg.name = name + "_leg" + std::to_string(k++);
      leg.size_m << leg_m, leg_m, leg_h;
      leg.X_WO.translation() << center_xy + Eigen::Vector2d(sx * half.x(), sy * half.y()),
          0.5 * leg_h;
      out.push_back(leg);
    }
  }
  return out;
}

SimMug MugOn(const std::string& name, const Eigen::Vector2d& xy, double surface_z_m,
             double handle_direction_rad, double radius_m, double height_m) {
  SimMug m;
  m.name = name;
  m.radius_m = radius_m;
  m.height_m = height_m;
  m.X_WO.linear() =
      Eigen::AngleAxisd(handle_direction_rad, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  m.X_WO.translation() << xy, surface_z_m + 0.5 * height_m;
  return m;
}

namespace {

void CheckPositive(double v, const std::string& what) {
  if (!std::isfinite(v) || v <= 0.0) {
    std::ostringstream msg;
    msg << "SimWorld: " << what << " must be finite and > 0, got " << v;
    throw BackendError(msg.str());
  }
}

void CheckPose(const Eigen::Isometry3d& X, const std::string& what) {
  const bool finite = X.matrix().allFinite();
  const Eigen::Matrix3d R = X.linear();
  if (!finite || !(R.transpose() * R).isIdentity(1e-9) || !(R.determinant() > 0.0)) {
    throw BackendError("SimWorld: " + what + " is not a finite proper rigid transform");
  }
}

std::uint64_t Mix(std::uint64_t a, std::uint64_t b) {
  ik::SplitMix64 r(a ^ (0x9E3779B97F4A7C15ULL * (b + 1)));
  r.Next();
  return r.Next();
}

}  // namespace

SimWorld::SimWorld(ik::RobotModel world, SimScene scene, SimWorldOptions options)
    : shelly_(std::move(world), options.robot),
      scene_(std::move(scene)),
      options_(std::move(options)) {
  const ik::RobotModel& w = shelly_.world_model();
  std::vector<const std::string*> links = {&options_.camera_link, &options_.tag_plate_link,
                                           &options_.tag_frame_link};
  for (const perception::TagPlate& t : options_.more_tags) {
    links.push_back(&t.plate_link);
    links.push_back(&t.frame_link);
  }
  for (const std::string* link : links) {
    if (!w.has_link(*link)) {
      throw BackendError("SimWorld: link '" + *link + "' is not a link of the world robot '" +
                         w.name() + "'");
    }
  }
  camera_link_ = w.link_index(options_.camera_link);
  options_.true_intrinsics.Validate();
  options_.assumed_intrinsics.Validate();
  if (options_.true_intrinsics.HasDistortion()) {
    throw BackendError(
        "SimWorld: true_intrinsics has distortion, which the renderer does not model");
  }
  if (options_.true_intrinsics.width != options_.assumed_intrinsics.width ||
      options_.true_intrinsics.height != options_.assumed_intrinsics.height) {
    throw BackendError("SimWorld: assumed_intrinsics must have the true image size");
  }
  if (!std::isfinite(options_.color_noise_sigma) || options_.color_noise_sigma < 0.0) {
    std::ostringstream msg;
    msg << "SimWorld: color_noise_sigma must be finite and >= 0, got "
        << options_.color_noise_sigma;
    throw BackendError(msg.str());
  }
  CheckPositive(options_.tag_size_m, "tag_size_m");
  std::set<std::string> names;
  for (const SimBox& b : scene_.boxes) {
    if (!names.insert(b.name).second)
      throw BackendError("SimWorld: scene object '" + b.name + "' named twice");
    for (int i = 0; i < 3; ++i) CheckPositive(b.size_m[i], "box '" + b.name + "' size");
    CheckPose(b.X_WO, "box '" + b.name + "' pose");
  }
  for (const SimMug& m : scene_.mugs) {
    if (!names.insert(m.name).second || !names.insert(m.name + "_handle").second)
      throw BackendError("SimWorld: scene object '" + m.name + "' named twice");
    CheckPositive(m.radius_m, "mug '" + m.name + "' radius");
    CheckPositive(m.height_m, "mug '" + m.name + "' height");
    const double bars = perception::kHandleTopBelowRimM + perception::kHandleBottomAboveBaseM +
                        2 * perception::kHandleBarM;
    if (!(m.height_m > bars)) {
      std::ostringstream msg;
      msg << "SimWorld: mug '" << m.name << "' height " << m.height_m
          << " m leaves no room for the handle (needs > " << bars << " m)";
      throw BackendError(msg.str());
    }
    CheckPose(m.X_WO, "mug '" + m.name + "' pose");
  }
  std::vector<perception::TagPlate> plates = {
      perception::TagPlate{options_.tag_id, options_.tag_plate_link, options_.tag_frame_link}};
  plates.insert(plates.end(), options_.more_tags.begin(), options_.more_tags.end());
  robot_render_ = perception::RobotRenderModel::Load(w, plates, options_.tag_size_m);
  // Render meshes: boxes, then each mug's body and handle.
  int label = 1;
  for (const SimBox& b : scene_.boxes) {
    perception::RenderMesh rm;
    rm.mesh = collision::BoxMesh(b.size_m);
    rm.color_bgr = b.color_bgr;
    rm.label = label++;
    scene_meshes_.push_back(std::move(rm));
  }
  int mug_label = kSceneLabelMugBase;
  for (const SimMug& m : scene_.mugs) {
    perception::RenderMesh body;
    body.mesh = perception::CylinderMesh(m.radius_m, m.height_m);
    body.color_bgr = m.color_bgr;
    body.label = mug_label++;
    perception::RenderMesh handle = body;
    handle.mesh = perception::HandleMesh(m.radius_m, m.height_m);
    handle.label = mug_label++;
    scene_meshes_.push_back(std::move(body));
    scene_meshes_.push_back(std::move(handle));
  }
  AddSceneObjects(scene_, &collision_);
  RebuildSceneInstances();
}

SimWorld::~SimWorld() = default;

void AddSceneObjects(const SimScene& scene, collision::World* world) {
  for (const SimBox& b : scene.boxes) world->AddBox(b.name, b.size_m, b.X_WO);
  for (const SimMug& m : scene.mugs) {
    world->AddCylinder(m.name, m.radius_m, m.height_m, m.X_WO);
    world->AddMesh(m.name + "_handle", perception::HandleMesh(m.radius_m, m.height_m), m.X_WO);
  }
}

void SimWorld::RebuildSceneInstances() {
  X_W_scene_mesh_.clear();
  for (const SimBox& b : scene_.boxes) X_W_scene_mesh_.push_back(b.X_WO);
  for (const SimMug& m : scene_.mugs) {
    X_W_scene_mesh_.push_back(m.X_WO);
    X_W_scene_mesh_.push_back(m.X_WO);
  }
}

perception::Intrinsics WindowIntrinsics(const perception::Intrinsics& k, const cv::Rect& r) {
  if (r.width <= 0 || r.height <= 0 || r.x < 0 || r.y < 0 || r.x + r.width > k.width ||
      r.y + r.height > k.height) {
    std::ostringstream msg;
    msg << "capture window " << r.width << "x" << r.height << " at (" << r.x << ", " << r.y
        << ") is empty or not inside the " << k.width << "x" << k.height << " image";
    throw BackendError(msg.str());
  }
  perception::Intrinsics w = k;
  w.width = r.width;
  w.height = r.height;
  w.cx = k.cx - r.x;
  w.cy = k.cy - r.y;
  return w;
}

perception::RgbdFrame SimWorld::Capture() {
  return Capture(cv::Rect(0, 0, options_.true_intrinsics.width, options_.true_intrinsics.height));
}

perception::RgbdFrame SimWorld::Capture(const cv::Rect& roi_px) {
  const perception::Intrinsics true_k = WindowIntrinsics(options_.true_intrinsics, roi_px);
  const perception::Intrinsics assumed_k = WindowIntrinsics(options_.assumed_intrinsics, roi_px);
  const auto t0 = std::chrono::steady_clock::now();
  const ik::RobotModel& w = shelly_.world_model();
  const Eigen::VectorXd& q = shelly_.TrueConfiguration();
  w.ForwardKinematicsAllLinks(q, &X_RL_);
  const Eigen::Isometry3d X_WC = X_RL_[camera_link_];
  std::vector<perception::RenderInstance> instances;
  instances.reserve(scene_meshes_.size() + robot_render_.num_parts());
  for (size_t i = 0; i < scene_meshes_.size(); ++i)
    instances.push_back({&scene_meshes_[i], X_W_scene_mesh_[i]});
  const size_t first_robot = instances.size();
  robot_render_.AppendInstances(X_RL_, &instances);
  if (!hidden_links_.empty()) {
    // AppendInstances adds one instance per part, in part order.
    std::vector<perception::RenderInstance> kept(instances.begin(),
                                                 instances.begin() + first_robot);
    for (int k = 0; k < robot_render_.num_parts(); ++k) {
      if (!hidden_links_.count(robot_render_.part_link(k)))
        kept.push_back(instances[first_robot + k]);
    }
    instances.swap(kept);
  }
  perception::Render(instances, true_k, X_WC, options_.render, &images_);

  const std::uint64_t seed = Mix(options_.noise_seed, static_cast<std::uint64_t>(captures_));
  perception::RgbdFrame frame;
  frame.intrinsics = assumed_k;
  frame.X_WC = Eigen::Isometry3d::Identity();
  if (options_.depth_noise) {
    perception::DepthNoiseOptions no = options_.depth_noise_options;
    no.seed = seed;
    frame.depth_m = perception::ApplyDepthNoise(images_.depth_m, images_.incidence, no);
  } else {
    frame.depth_m = images_.depth_m.clone();
  }
  frame.color_bgr = images_.color_bgr.clone();
  if (options_.color_noise_sigma > 0.0) {
    cv::Mat noise(frame.color_bgr.size(), CV_32FC3);
    cv::RNG rng(Mix(seed, 0xC0104ULL));
    rng.fill(noise, cv::RNG::NORMAL, 0.0, options_.color_noise_sigma);
    cv::Mat c;
    frame.color_bgr.convertTo(c, CV_32FC3);
    c += noise;
    c.convertTo(frame.color_bgr, CV_8UC3);  // saturating round to 0..255
  }
  truth_.X_WC = X_WC;
  truth_.roi_px = roi_px;
  truth_.q_true = q;
  truth_.label = images_.label.clone();
  truth_.clean_depth_m = images_.depth_m.clone();
  truth_.render_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  ++captures_;
  return frame;
}

Eigen::Isometry3d SimWorld::TrueObjectPose(const std::string& name) const {
  for (const SimBox& b : scene_.boxes) {
    if (b.name == name) return b.X_WO;
  }
  for (const SimMug& m : scene_.mugs) {
    if (m.name == name) return m.X_WO;
  }
  throw BackendError("unknown scene object '" + name + "'");
}

void SimWorld::SetObjectPose(const std::string& name, const Eigen::Isometry3d& X_WO) {
  CheckPose(X_WO, "pose of '" + name + "'");
  for (SimBox& b : scene_.boxes) {
    if (b.name != name) continue;
    b.X_WO = X_WO;
    collision_.SetPose(name, X_WO);
    RebuildSceneInstances();
    return;
  }
  for (SimMug& m : scene_.mugs) {
    if (m.name != name) continue;
    m.X_WO = X_WO;
    collision_.SetPose(name, X_WO);
    collision_.SetPose(name + "_handle", X_WO);
    RebuildSceneInstances();
    return;
  }
  throw BackendError("unknown scene object '" + name + "'");
}

Eigen::Isometry3d SimWorld::TrueHandleBarPose(const std::string& mug) const {
  for (const SimMug& m : scene_.mugs) {
    if (m.name != mug) continue;
    Eigen::Isometry3d X_OB = Eigen::Isometry3d::Identity();
    X_OB.translation() = perception::HandleOuterBarCenter(m.radius_m, m.height_m);
    return m.X_WO * X_OB;
  }
  throw BackendError("unknown mug '" + mug + "'");
}

void SimWorld::SetLinkHidden(const std::string& link, bool hidden) {
  const int l = shelly_.world_model().link_index(link);
  if (hidden) {
    hidden_links_.insert(l);
  } else {
    hidden_links_.erase(l);
  }
}

}  // namespace shelly::executor
