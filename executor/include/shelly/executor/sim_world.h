// The simulated world: the WORLD robot (a SimulatedShelly over the world's own URDF, e.g.
// PerturbUrdf's output; arm and head motors with backlash), the scene's objects (tables and
// boxes, mugs with handles), and the head camera that renders the world robot at its TRUE
// configuration and the scene, from the world's camera pose (world FK of the head at the head
// motors' true outputs) with the world's true intrinsics, plus Kinect depth noise and colour
// noise, seeded. The controller uses it only through RobotIo (robot_io.h): motors, encoders,
// images. Everything under "Truth" is for tests and the benchmark only.
#pragma once

#include <Eigen/Geometry>
#include <cstdint>
#include <memory>
#include <opencv2/core.hpp>
#include <set>
#include <string>
#include <vector>

#include "shelly/collision/world.h"
#include "shelly/executor/robot_io.h"
#include "shelly/executor/simulated_shelly.h"
#include "shelly/ik/robot_model.h"
#include "shelly/perception/renderer.h"
#include "shelly/perception/simulated_camera.h"

namespace shelly::executor {

/// A box of the scene (a table top, a leg, a shelf board, a box), W = the robot's base_link.
struct SimBox {
  std::string name;
  Eigen::Vector3d size_m = Eigen::Vector3d::Constant(0.1);  ///< full sides, > 0
  Eigen::Isometry3d X_WO = Eigen::Isometry3d::Identity();   ///< the box's centre
  cv::Vec3b color_bgr{40, 90, 140};
};

/// A mug (perception's CylinderMesh body and HandleMesh handle, mug.h). Its frame O: origin at
/// the body's centre, z up its axis, the handle along +x.
struct SimMug {
  std::string name = "mug";
  double radius_m = 0.04;   ///< body, > 0
  double height_m = 0.10;   ///< body, > 0.059 m (kHandleTopBelowRimM + kHandleBottomAboveBaseM
                            ///< + 2 kHandleBarM: room for the handle's outer bar)
  Eigen::Isometry3d X_WO = Eigen::Isometry3d::Identity();
  cv::Vec3b color_bgr{30, 30, 210};
};

struct SimScene {
  std::vector<SimBox> boxes;
  std::vector<SimMug> mugs;
};

/// A table as boxes: a top of size_xy x thickness_m whose upper surface is at top_height_m,
/// centred at center_xy, and four legs (leg_m square, inset_m from the top's edges) from the
/// floor (z = 0) to the top. Named NAME_top, NAME_leg0..NAME_leg3.
std::vector<SimBox> TableBoxes(const std::string& name, const Eigen::Vector2d& center_xy,
                               const Eigen::Vector2d& size_xy, double top_height_m,
                               double thickness_m = 0.03, double leg_m = 0.04,
                               double inset_m = 0.03);
/// A mug standing on a surface at height surface_z_m (its bottom there) at xy, its handle
/// pointing handle_direction_rad about +z from +x of W.
SimMug MugOn(const std::string& name, const Eigen::Vector2d& xy, double surface_z_m,
             double handle_direction_rad, double radius_m = 0.04, double height_m = 0.10);

/// The scene's objects as the collision audit and SimWorld::TrueCollisionWorld see them,
/// added to `world`: each box (AddBox, its name), each mug's body (AddCylinder, its name) and
/// handle (AddMesh of perception's HandleMesh, NAME_handle). Sizes are not checked here
/// (SimWorld checks them).
void AddSceneObjects(const SimScene& scene, collision::World* world);

// ---- The world robot drawn from a seed: a perturbation that can exist --------------------

/// How DrawWorldRobot draws a world robot. A draw is PerturbUrdf(urdf, perturbation) with the
/// seed RedrawSeed(perturbation.seed, k) for draw k = 0, 1, ...; it is refused when, at the
/// world's start configuration (the home of the URDF: every arm, finger and head joint at its
/// <home>), a body moved by the arm (root -> grasp chain: arm links, hand, fingers, tag plates)
/// touches the robot's own body (the chest screen, the base, the head, the other arm: pairs
/// the ACM does not allow) or a scene object: such a robot cannot stand there (its arm would
/// be inside the screen or the table). The judge is CollisionAudit::Judge, the dense audit's
/// own rule, so an accepted world has no colliding state at its start.
///
/// The head moves during the look and the servo (the controller points it anywhere within its
/// limits, arm at home for the look): a draw is also refused when, with the arm at home, a
/// head pose of a head_grid x head_grid grid over the head joints' limits (corners included)
/// makes the audit find a contact (the world's head in its arm: the model's never is, so no
/// controller could foresee it). head_grid 0: home only (the rule before).
struct WorldDrawOptions {
  PerturbationOptions perturbation;  ///< sigma, the first draw's seed, the transforms
  std::string mesh_base_dir = ".";   ///< the folder the URDF's relative mesh paths start from
  std::string acm_path;              ///< the allowed collision matrix applied to every draw
  const collision::World* scene = nullptr;  ///< not owned; null: the robot's own body only
  int max_draws = 1000;                     ///< >= 1; then BackendError
  /// The head's joints whose range is judged (each a movable joint of the URDF; the rest at
  /// home) and the grid's points per joint (0: none; else >= 2).
  std::vector<std::string> head_joints = {"head_yaw_joint", "head_pitch_joint"};
  int head_grid = 9;
};

struct WorldDraw {
  PerturbationResult perturbation;  ///< the accepted draw
  std::uint64_t seed = 0;           ///< its PerturbUrdf seed: RedrawSeed(options' seed, draws - 1)
  int draws = 0;                    ///< draws made, the accepted one included (>= 1)
  /// Per refused draw, in order: the first contact found at the start ("body / body"), or at
  /// a head pose of the grid ("body / body at head_yaw_joint Y head_pitch_joint P", rad).
  std::vector<std::string> refusals;
};

/// The PerturbUrdf seed of draw k of a world drawn from `seed`: `seed` itself for k = 0 (so a
/// first draw that stands is PerturbUrdf's world for that seed, as before redraws existed), a
/// SplitMix64 mix of (seed, k) after it. @throws std::invalid_argument for k < 0.
std::uint64_t RedrawSeed(std::uint64_t seed, int k);

/// Draws a world robot that can exist (WorldDrawOptions): deterministic, the same options give
/// the same world and the same count of draws. With both sigmas 0 every draw is the URDF
/// itself, so only one is made.
/// @throws BackendError as PerturbUrdf, for max_draws < 1, and when no draw of max_draws stands
///         (naming the last contact and the seed); ik::ModelError / collision::CollisionError for
///         a URDF, mesh or ACM that cannot be read.
WorldDraw DrawWorldRobot(const std::string& urdf_xml, const WorldDrawOptions& options,
                         const std::string& source_name = "URDF");

struct SimWorldOptions {
  SimulatedShellyOptions robot;  ///< backlash, motors, start configuration
  /// The camera as it really is (the renderer's pinhole; distortion is not rendered, so it
  /// must have none).
  perception::Intrinsics true_intrinsics;
  /// The intrinsics written into every frame: the controller's calibration. Same width and
  /// height as true_intrinsics.
  perception::Intrinsics assumed_intrinsics;
  std::string camera_link = "rgbd_optical_frame";  ///< the world robot's optical frame
  int tag_id = 25;              ///< the hand's AprilTag 36h11
  double tag_size_m = 0.070;    ///< its black square
  std::string tag_plate_link = "hand_tag_plate", tag_frame_link = "hand_tag";
  /// Further tag plates rendered beside the first (same tag_size_m): by default the hand's
  /// second plate, tag 26 on its -y side. Each link must be a link of the world robot.
  std::vector<perception::TagPlate> more_tags = {perception::TagPlate{26, "hand_tag2_plate", "hand_tag2"}};
  bool depth_noise = true;      ///< perception's Kinect model (its seed is set per capture)
  perception::DepthNoiseOptions depth_noise_options;
  /// Gaussian noise on every colour channel of every pixel, grey levels (>= 0, 0: none).
  double color_noise_sigma = 2.0;
  std::uint64_t noise_seed = 1;  ///< capture k's noise is drawn from (noise_seed, k)
  /// The render: by default 1x with 3x3 samples at edges (the tag's corners sub-pixel sharp).
  perception::RenderOptions render = DefaultRender();
  static perception::RenderOptions DefaultRender() {
    perception::RenderOptions r;
    r.edge_supersample = 3;
    return r;
  }
};

/// Render labels: scene boxes 1.., mug bodies and handles after them (kSceneLabelMugBase + 2k,
/// + 2k + 1); the robot's: perception::kRobotLabelBase + link index.
constexpr int kSceneLabelMugBase = 500;

/// What one capture really was (truth: for tests and the benchmark only).
struct CaptureTruth {
  Eigen::Isometry3d X_WC = Eigen::Isometry3d::Identity();  ///< the world camera's pose
  Eigen::VectorXd q_true;  ///< the world robot's configuration
  cv::Mat label;           ///< CV_32S render labels
  cv::Mat clean_depth_m;   ///< the depth before noise
  double render_s = 0.0;   ///< wall-clock seconds of the render and the noise
  cv::Rect roi_px;         ///< the window rendered (the whole image for Capture())
};

class SimWorld : public RobotIo {
 public:
  /// @throws BackendError (SimulatedShelly's, or naming the field: a camera or tag link absent
  ///         from the world robot, true intrinsics with distortion, assumed intrinsics of
  ///         another size, a negative or non-finite colour noise, duplicate object names, an
  ///         object size not finite and > 0); PerceptionError for bad intrinsics;
  ///         CollisionError / PerceptionError naming a missing mesh.
  SimWorld(ik::RobotModel world, SimScene scene, SimWorldOptions options = {});
  ~SimWorld() override;
  SimWorld(const SimWorld&) = delete;
  SimWorld& operator=(const SimWorld&) = delete;

  // ---- RobotIo: what the controller may use ----
  ArmBackend& arm() override { return shelly_; }
  const std::vector<MotorParams>& head_motors() const override { return shelly_.head_motors(); }
  void SetHeadPositions(const Eigen::VectorXd& targets_rad,
                        const Eigen::VectorXd& max_speeds_rad_s) override {
    shelly_.SetHeadPositions(targets_rad, max_speeds_rad_s);
  }
  void HeadStates(std::vector<MotorState>* states) const override { shelly_.HeadStates(states); }
  /// Renders the world (robot at its true configuration, scene) from the true camera pose with
  /// the true intrinsics; applies the depth and colour noise of capture k = captures(); returns
  /// depth, colour and the ASSUMED intrinsics (X_WC identity: see RobotIo). Same options and
  /// the same commands give the same frames.
  perception::RgbdFrame Capture() override;
  /// The same for a window (RobotIo): only the window is rendered (with the true intrinsics of
  /// the window), so it costs less; its noise is capture k's too (a window of another frame
  /// than the full capture k would be: the noise is drawn over the window's pixels).
  perception::RgbdFrame Capture(const cv::Rect& roi_px) override;

  // ---- Truth: for tests and the benchmark only ----
  SimulatedShelly& shelly() { return shelly_; }
  const SimulatedShelly& shelly() const { return shelly_; }
  const ik::RobotModel& world_model() const { return shelly_.world_model(); }
  /// A world-robot link's pose in W at the true configuration. @throws ik::ModelError.
  Eigen::Isometry3d TrueLinkPose(const std::string& link) const {
    return shelly_.TrueLinkPose(link);
  }
  /// The world camera's optical frame in W now.
  Eigen::Isometry3d TrueCameraPose() const { return TrueLinkPose(options_.camera_link); }
  const SimScene& scene() const { return scene_; }
  /// A box's or mug's X_WO. @throws BackendError "unknown scene object 'NAME'".
  Eigen::Isometry3d TrueObjectPose(const std::string& name) const;
  /// Moves a box or a mug (rendering and TrueCollisionWorld follow). @throws BackendError.
  void SetObjectPose(const std::string& name, const Eigen::Isometry3d& X_WO);
  /// The handle's outer vertical bar of a mug: origin at its centre (HandleOuterBarCenter), z
  /// along the bar (the mug's z), x radially out of the mug (the handle's direction).
  /// @throws BackendError for an unknown mug.
  Eigen::Isometry3d TrueHandleBarPose(const std::string& mug) const;
  /// The true scene for collision audits: boxes (AddBox, their names), each mug's body
  /// (AddCylinder, its name) and handle (AddMesh of HandleMesh, NAME_handle).
  const collision::World& TrueCollisionWorld() const { return collision_; }
  /// Leaves a world-robot link out of every render (a test's "plate hidden"); links not
  /// listed render. @throws ik::ModelError for an unknown link.
  void SetLinkHidden(const std::string& link, bool hidden);
  int captures() const { return captures_; }
  /// The truth of the last Capture() (empty before the first).
  const CaptureTruth& last_capture_truth() const { return truth_; }
  const SimWorldOptions& options() const { return options_; }

 private:
  void RebuildSceneInstances();
  SimulatedShelly shelly_;
  SimScene scene_;
  SimWorldOptions options_;
  perception::RobotRenderModel robot_render_;
  std::vector<perception::RenderMesh> scene_meshes_;  // boxes, then mug body/handle pairs
  std::vector<Eigen::Isometry3d> X_W_scene_mesh_;
  collision::World collision_;
  std::set<int> hidden_links_;
  int camera_link_ = -1;
  int captures_ = 0;
  CaptureTruth truth_;
  perception::RenderImages images_;      // reused between captures
  std::vector<Eigen::Isometry3d> X_RL_;  // world FK scratch
};

}  // namespace shelly::executor
