// Seeded simulated tabletop frames for tests and `shelly bench perception`: a table with a
// red mug (a cylinder with a handle: a loop of 12 mm square bars, 30 mm out from the wall, an
// 18 mm gap inside; Shelly's fingers open 26 mm), on a cluttered table also a box and a bottle,
// Shelly's right hand holding its tag plate towards the head camera, rendered from the head's
// optical frame with the depth-noise model. Knows the truth of everything.
//
// The scene (table shift, objects, the handle's direction) comes from the scene seed, the view
// (head pose, arm pose, noise) from the frame's seed: frames with one scene seed are one scene
// seen from several head poses (MakeSequence). A frame whose scene seed is its seed (the
// default) has the table, the mug's body, the head and the arm of the simulator before scene
// seeds existed; the handle and the clutter are new.
#pragma once

#include <cmath>
#include <cstdint>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "shelly/ik/robot_model.h"
#include "shelly/perception/mug.h"
#include "shelly/perception/simulated_camera.h"

namespace shelly::perception::bench {

/// Render labels of the scene (the robot's: >= kRobotLabelBase).
constexpr int kTableLabel = 1, kMugLabel = 2, kHandleLabel = 3, kBoxLabel = 4, kBottleLabel = 5;

enum class SimScene {
  kMug,      ///< the table and the mug
  kClutter,  ///< the table, the mug, a box and a bottle (radius 3-4 cm, 18-25 cm tall)
};

/// The handle's sizes and the mug's meshes live in the perception library (mug.h).
using perception::kHandleBarM;
using perception::kHandleBottomAboveBaseM;
using perception::kHandleReachM;
using perception::kHandleTopBelowRimM;

struct SimOptions {
  std::uint64_t seed = 1;  ///< the view (head, arm, noise), and the scene unless scene_seed
  std::optional<std::uint64_t> scene_seed;  ///< the objects; unset: `seed`
  SimScene scene = SimScene::kMug;
  /// The handle's direction (about +z from +x of W); NaN: drawn uniformly from the scene seed.
  double handle_direction_rad = std::numeric_limits<double>::quiet_NaN();
  /// The mug's place on the table (W, m); unset: drawn from the scene seed.
  std::optional<Eigen::Vector2d> mug_xy;
  double tag_distance_m = 0.6;  ///< camera to tag
  bool noise = true;
  /// RenderOptions::supersample and edge_supersample of the render (1x with 3x3 samples at
  /// edges: the colour of full 3x supersampling where it differs, at a fraction of the cost).
  int supersample = 1;
  int edge_supersample = 3;
};

/// The scene's objects of a frame (table, cup; not the robot) as rendered, in W.
struct RenderedScene {
  std::vector<RenderMesh> meshes;
  std::vector<Eigen::Isometry3d> X_WM;  ///< one per mesh
  RenderOptions render;                 ///< the options the frame was rendered with
};

struct SimFrame {
  RgbdFrame frame;               ///< noisy depth, colour, intrinsics, X_WC
  Eigen::VectorXd q_model;       ///< the joint state of the frame
  cv::Mat clean_depth_m;         ///< noiseless render
  cv::Mat label;                 ///< RenderMesh labels (robot: >= kRobotLabelBase)
  Eigen::Vector3d cup_center_W;  ///< truth: centre of the cup cylinder (the mug's body)
  double cup_radius_m = 0, cup_height_m = 0;
  double handle_direction_rad = 0;       ///< truth: about +z from +x of W, in [-pi, pi)
  Eigen::Vector3d handle_grasp_point_W;  ///< truth: the centre of the handle's loop
  /// Truth of the other objects (kClutter): "box" (size = its sides, yawed about z) or
  /// "bottle" (size = diameter, diameter, height); centres in W.
  struct Object {
    std::string kind;
    Eigen::Isometry3d X_WO = Eigen::Isometry3d::Identity();
    Eigen::Vector3d size = Eigen::Vector3d::Zero();
  };
  std::vector<Object> clutter;
  double cup_distance_m = 0;  ///< camera to the mug's centre
  Eigen::Isometry3d X_WT;     ///< truth: the tag frame (hand_tag) in W
  bool tag_in_view =
      false;  ///< plate centre and corners visible; else the arm may still be in view
  std::shared_ptr<const RenderedScene> scene;  ///< what was rendered besides the robot
};

using perception::CylinderMesh;
using perception::HandleMesh;

/// How far the robot's belief (joint encoders, camera calibration) is from the world the
/// simulator rendered. Defaults: issue 7's backlash and calibration numbers.
struct BeliefError {
  std::uint64_t seed = 1;
  double joint_rad = 0.03;  ///< every movable joint off the head's: uniform in [-j, j]
  /// The believed camera pose X_WC_true * dX: a translation of exactly this length in a uniform
  /// random direction and a rotation by exactly this angle about a uniform random axis. It
  /// stands for the head joints' error as well (the head links stay rigid with the camera).
  double camera_offset_m = 0.01;
  double camera_offset_rad = 0.5 * M_PI / 180;
};

/// What the robot believes at a frame: joints and camera pose.
struct Belief {
  Eigen::VectorXd q_model;
  Eigen::Isometry3d X_WC = Eigen::Isometry3d::Identity();
};

/// The belief of frame `f` under `error`, seeded (error.seed): f.q_model with every joint
/// except head_yaw_joint and head_pitch_joint moved by its uniform error (not clamped to the
/// limits: an encoder may read past one), and f.frame.X_WC moved by the camera offset.
/// @throws std::invalid_argument for a negative or non-finite error.
Belief PerturbBelief(const ik::RobotModel& model, const SimFrame& f, const BeliefError& error);

class TabletopSimulator {
 public:
  explicit TabletopSimulator(const ik::RobotModel& model);
  ~TabletopSimulator();
  /// One frame; the same options give the same frame. The mug is 0.5-1.0 m from the camera and
  /// its centre at least 60 px inside the image.
  SimFrame Make(const SimOptions& options) const;
  /// The scene of `f` (f.scene) and the robot at `q_model`, rendered from X_WC with
  /// f.scene->render: Make's render of f when given f.q_model, f.frame.X_WC and Intrinsics().
  RenderImages RenderScene(const SimFrame& f, const Eigen::VectorXd& q_model,
                           const Eigen::Isometry3d& X_WC,
                           const Intrinsics& intrinsics = Intrinsics()) const;
  /// The same into `out` (Render's reusing form: for repeated renders, the benchmark).
  void RenderScene(const SimFrame& f, const Eigen::VectorXd& q_model,
                   const Eigen::Isometry3d& X_WC, const Intrinsics& intrinsics,
                   RenderImages* out) const;
  /// The same scene as `f` (table, cup, the arm where it is) seen with the head at
  /// head_pitch_rad / head_yaw_rad: camera pose by the head's FK, depth noise seeded with
  /// noise_seed (none if !noise), through `intrinsics`. The truth fields are f's; tag_in_view is re-evaluated (the
  /// tag's centre and plate corners visible in this view).
  /// @throws std::invalid_argument for a head angle outside its joint's limits.
  SimFrame MakeView(const SimFrame& f, double head_pitch_rad, double head_yaw_rad,
                    std::uint64_t noise_seed, bool noise = true,
                    const Intrinsics& intrinsics = Intrinsics()) const;
  /// `frames` views of one scene: frame k has seed options.seed + k and the scene seed
  /// options.scene_seed (unset: options.seed). @throws std::invalid_argument if frames < 1 or
  /// the seeds overflow.
  std::vector<SimFrame> MakeSequence(const SimOptions& options, int frames) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace shelly::perception::bench
