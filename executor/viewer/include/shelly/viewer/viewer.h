// Self-contained HTML replays of the robot, its world and its trajectories (three.js r111
// from Debian's libjs-three inlined: the page needs no network). One file holds the robot's
// meshes (deduplicated, binary as base64), world objects, an OctoMap's occupied cells, a
// camera frustum, link frames, and zero, one or two trajectories with named events. Forward
// kinematics is done here (ik::RobotModel), sampled at a stated rate; the page only plays
// the per-link poses. SI units: metres, radians, seconds; poses in the robot's root frame W.
#pragma once

#include <Eigen/Geometry>
#include <array>
#include <cstdint>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "shelly/collision/world.h"
#include "shelly/ik/robot_model.h"

namespace octomap {
class AbstractOcTree;
}  // namespace octomap

namespace shelly::viewer {

/// Bad input: a trajectory CSV (the message names file:line:column and the joint), a missing
/// or unreadable map, mesh or three.js file, an unknown frame link, a non-finite pose or size.
class ViewerError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Joint-space samples; `q[i]` is in the model's configuration order (num_positions()).
struct Trajectory {
  std::string name;         ///< shown in the legend ("world robot", "controller's model")
  std::string source;       ///< file it came from, for messages
  std::vector<double> t_s;  ///< strictly increasing, finite
  std::vector<Eigen::VectorXd> q;
};

/// Reads a CSV with the header `t,<joint>,<joint>,...` (any order; the first column is `t`,
/// seconds) and one row of numbers per sample. Every joint of `required_joints` must be in
/// the header; other movable joints of the model may be, and those absent stay at their home
/// value. A column `<joint>_vel` or `<joint>_acc` after that joint's (the trajectory CSV of
/// `shelly plan`) must hold finite numbers and is not drawn. Blank lines and lines starting
/// with `#` are skipped.
/// @throws ViewerError naming file:line:column for: an unreadable or empty file, a first
///         column not named `t`, an unknown, fixed or repeated joint, a missing required
///         joint, a row with a different number of columns than the header, a value that is
///         not a finite number, a time not greater than the previous one, a joint value
///         more than `limit_tolerance_rad` (rad or m, >= 0) outside its limits; and a file
///         with no sample. A world robot's TRUE configuration (`shelly run`'s
///         world_trajectory.csv) may pass a limit by its backlash (half the dead-band: 0.03 rad
///         with the default band): read it with a tolerance above that; a value further out
///         (e.g. degrees for radians) is still refused.
Trajectory ReadTrajectoryCsv(const std::string& path, const ik::RobotModel& model,
                             const std::vector<std::string>& required_joints,
                             double limit_tolerance_rad = 0.0);

/// Samples given in memory (a run's record): `rows[i][k]` is joint `joints[k]` at `t_s[i]`;
/// the model's other joints stay at home. Values outside the joint limits are kept (a world
/// robot's true configuration may pass a limit by its backlash; the model's FK is defined
/// there). @throws ViewerError naming `source` and the sample or joint for: an unknown, fixed
/// or repeated joint, a row with another number of values, a non-finite value or time, a time
/// not greater than the previous one, no sample.
Trajectory TrajectoryFromSamples(const ik::RobotModel& model, const std::vector<std::string>& joints,
                                 const std::vector<double>& t_s,
                                 const std::vector<Eigen::VectorXd>& rows, const std::string& name,
                                 const std::string& source);

/// Writes `t,<joint names>` and one row per sample with full double precision (17 digits),
/// for the joints named (in that order). @throws ViewerError naming the file on failure.
void WriteTrajectoryCsv(const std::string& path, const ik::RobotModel& model,
                        const std::vector<std::string>& joints, const Trajectory& trajectory);

struct Event {
  double t_s = 0.0;  ///< on the trajectories' clock, within their span (else ViewerError)
  std::string name;  ///< "plan", "servo correction 2", "grasp", "lift"
};

enum class Shape { kBox, kCylinder, kSphere, kMesh };

struct SceneObject {
  std::string name;
  Shape shape = Shape::kBox;
  Eigen::Vector3d box_size_m = Eigen::Vector3d::Zero();  ///< full size (kBox)
  double radius_m = 0.0;                                 ///< kCylinder, kSphere
  double length_m = 0.0;                                 ///< kCylinder, along its z
  collision::TriangleMesh mesh;                          ///< kMesh, in the object's frame
  Eigen::Isometry3d X_WO = Eigen::Isometry3d::Identity();
  Eigen::Vector4d rgba{0.55, 0.55, 0.60, 1.0};  ///< each in [0, 1]
};

/// The world's boxes, cylinders, spheres and meshes (FCL's own geometry: the sizes and
/// triangles the collision checker uses), fixed ones at X_WO and attached ones at their link's
/// pose at `q_attach` (the model's configuration), all coloured `rgba`. Planes and OctoMaps
/// are not converted (OctoMapsFromWorld gives the OctoMaps); they are listed in `skipped`
/// when it is not null.
std::vector<SceneObject> ObjectsFromWorld(const collision::World& world,
                                          const ik::RobotModel& model,
                                          const Eigen::VectorXd& q_attach,
                                          const Eigen::Vector4d& rgba,
                                          std::vector<std::string>* skipped = nullptr);

/// A scene object's pose over time (the mug carried by the hand after the grasp).
struct ObjectTrack {
  std::string object;       ///< the name of one of ReplayScene::objects
  std::vector<double> t_s;  ///< strictly increasing, finite, on the trajectories' clock
  /// Pose of the object's frame O in W at each t_s. Between samples the position is
  /// interpolated linearly and the rotation by slerp; before the first sample the object
  /// stays at the first pose, after the last at the last.
  std::vector<Eigen::Isometry3d> X_WO;
};

/// An OctoMap's occupied leaves, in memory: each an axis-aligned cube of the map's frame M,
/// drawn where X_WM puts it.
struct OctoMapCells {
  std::string source;        ///< named in the legend: a file name or a world object's name
  double resolution_m = 0.0; ///< the tree's resolution (its smallest leaf), > 0
  Eigen::Isometry3d X_WM = Eigen::Isometry3d::Identity();
  std::vector<Eigen::Vector4d> cells;  ///< centre x, y, z in M and edge length, m
  /// One colour a cell (the ColorOcTree's); empty: coloured by height (a ramp over the cells'
  /// own z range in M).
  std::vector<std::array<std::uint8_t, 3>> rgb;
};

/// The occupied leaves (octomap's isNodeOccupied) of an OcTree or a ColorOcTree (with its
/// colours); a pruned leaf is one larger cube. @throws ViewerError naming `source` for any
/// other tree type.
OctoMapCells OctoMapCellsOf(const octomap::AbstractOcTree& tree, const std::string& source);

/// The cells of a map file: `.bt` (OcTree, binary) or `.ot` (any tree
/// octomap::AbstractOcTree::read reads: OcTree, ColorOcTree). @throws ViewerError naming the
/// path if it is missing, a folder, unreadable, or not such a map; naming the path, the line and
/// the field if its header's `res` is not a cell size in [0.001, 1] m (0, negative, NaN, inf,
/// 1e-300, 1e300).
OctoMapCells ReadOctoMapCells(const std::string& path);

/// The world's OctoMap objects, each as the cells its collision geometry holds (FCL's
/// octree: the leaves at or above the tree's occupancy threshold, the same test as octomap's
/// isNodeOccupied) at the object's pose; source = the object's name. Other objects: none.
std::vector<OctoMapCells> OctoMapsFromWorld(const collision::World& world);

/// A camera drawn as its frustum: optical frame C (z forward, x right, y down, OpenCV's),
/// pinhole intrinsics in pixels, the pyramid drawn to depth `range_m`.
struct CameraView {
  std::string name = "camera";
  /// Empty: the camera is fixed in W at X_WC. A link name: the camera is on that link of the
  /// solid robot (the ghost's alone) at X_WC read as X_LC, and its frustum moves with it.
  std::string link;
  Eigen::Isometry3d X_WC = Eigen::Isometry3d::Identity();
  int width = 640, height = 480;
  double fx = 523.5, fy = 523.5, cx = 319.5, cy = 239.5;
  double range_m = 0.5;
};

struct ReplayScene {
  std::string title = "Shelly";
  std::vector<SceneObject> objects;
  /// An OctoMap file, read with ReadOctoMapCells and drawn after `octomaps`. Empty: none.
  std::string octomap_path;
  /// OctoMaps given in memory (OctoMapCellsOf, OctoMapsFromWorld). Each map's cells are drawn
  /// as boxes of their size in their colours, as one mesh without the faces that touch an
  /// occupied leaf of the same size in the same map (#status data-cell-faces counts the faces
  /// drawn, data-cells the cells of all maps).
  std::vector<OctoMapCells> octomaps;
  std::optional<CameraView> camera;
  std::vector<std::string> frames;  ///< links whose frames are drawn (x red, y green, z blue)
  /// The world robot, drawn solid; the controller's model, drawn as a translucent ghost (of
  /// the links whose pose differs from the world robot's, when both are given). Neither: the
  /// robot at home. Before its first sample a trajectory shows its first
  /// configuration and after its last its last one (the two may span different times).
  std::optional<Trajectory> world;
  std::optional<Trajectory> model;
  /// The world robot's own model (its URDF: perturbed joint origins, the same link names as
  /// the model's); `world`'s configurations are in its order and it is drawn from its own
  /// meshes. Null: the model given to RenderReplayHtml is the world robot's too. Not owned;
  /// it must outlive the call.
  const ik::RobotModel* world_robot = nullptr;
  /// Objects that move: each object named at most once (ViewerError for an unknown name).
  std::vector<ObjectTrack> tracks;
  std::vector<Event> events;
};

struct HtmlOptions {
  /// Poses are sampled every 1/rate from the earliest to the latest sample of either
  /// trajectory, plus the last instant; joint values are interpolated linearly between samples.
  double sample_rate_hz = 30.0;
  /// Refuse to write a page with more sampled frames than this (ViewerError).
  int max_frames = 20000;
  /// The page's initial view (perspective, vertical field of view fov_deg, z up).
  Eigen::Vector3d view_eye_W{2.2, -1.9, 1.7};
  Eigen::Vector3d view_target_W{0.25, -0.15, 0.85};
  double fov_deg = 40.0;
  /// Folder of libjs-three (three.min.js, examples/js/controls/OrbitControls.js).
  std::string three_dir = "/usr/share/javascript/three";
};

struct HtmlReport {
  std::size_t bytes = 0;
  int frames = 0;          ///< sampled frames
  double start_s = 0.0, end_s = 0.0;
  int meshes = 0;          ///< distinct robot mesh files embedded
  int robot_parts = 0;     ///< link meshes of the solid robot (or of a ghost shown alone)
  /// Link meshes of the ghost beside a world robot: those of links whose pose differs from the
  /// world robot's in at least one frame (the others would coincide); 0 without a ghost.
  int ghost_parts = 0;
  int octomap_cells = 0;   ///< occupied leaves drawn, of all maps
  double octomap_resolution_m = 0.0;  ///< the finest map's resolution (0: no map)
  bool octomap_colored = false;       ///< a map is drawn in its own colours
};

/// The page as a string. The page reads its URL fragment: `#frame=N` or `#frame=last` or
/// `#t=SECONDS` selects the frame shown first, `clean=1` hides the timeline, legend and floor
/// grid (for screenshots), `play=1` plays once to the end, `fps=S` plays in a loop for S
/// seconds of the page's clock and reports the frame rate (requestAnimationFrame callbacks a
/// second, each sets a frame and renders; tools/measure_fps.py times it in real time).
/// It reports into the DOM: `#status` gets data-ready="1" once everything is built,
/// data-errors (script errors, also listed in `#errors`), data-meshes-loaded and
/// data-meshes-expected (every embedded mesh decoded to its stated vertex and triangle
/// counts), data-parts ("solid,ghost" link meshes drawn), data-cells and data-cell-faces,
/// data-frames, data-frame (the frame shown), data-moving (objects with a track), and data-fps,
/// data-fps-frames after an fps run.
/// @throws ViewerError for bad input (see ViewerError); the frame count above max_frames.
std::string RenderReplayHtml(const ik::RobotModel& robot, const ReplayScene& scene,
                             const HtmlOptions& options = {}, HtmlReport* report = nullptr);

/// What a grasp run records (`shelly run`): the controller's model and the world robot over
/// one clock, the scene, the map, the head camera, the events.
struct RunReplay {
  std::string title = "shelly run";
  /// Encoder readings: the controller's model's configuration (the model's order) over time;
  /// drawn as the translucent ghost.
  Trajectory model;
  /// The world robot's true configuration (the world robot's order) over time; drawn solid.
  Trajectory world;
  /// "plan", "servo 1" ... "servo n", "grasp", "lift": marks on the timeline.
  std::vector<Event> events;
  std::vector<SceneObject> objects;
  std::vector<ObjectTrack> tracks;  ///< e.g. the mug's pose after the grasp; may be empty
  std::string octomap_path;         ///< the run's map file; empty: none
  std::vector<OctoMapCells> octomaps;
  std::optional<CameraView> camera;  ///< the head camera (on the world robot's link)
};

/// The run's replay: the world robot solid from `world_robot` at the true configurations, the
/// model as a ghost from `model_robot` at the encoder configurations (only its links that
/// differ from the world robot's are drawn), the frames of grabPositionHandR, grasp_frame and
/// hand_tag (those the model has) on the world robot. @throws ViewerError as RenderReplayHtml (and when the two models'
/// links differ), naming the path if it cannot be written.
HtmlReport WriteRunReplayHtml(const std::string& path, const ik::RobotModel& model_robot,
                              const ik::RobotModel& world_robot, const RunReplay& record,
                              const HtmlOptions& options = {});

/// RenderReplayHtml written to `path`. @throws ViewerError naming the path if it cannot be
/// written.
HtmlReport WriteReplayHtml(const std::string& path, const ik::RobotModel& robot,
                           const ReplayScene& scene, const HtmlOptions& options = {});

}  // namespace shelly::viewer
