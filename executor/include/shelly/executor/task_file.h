// Grasp-a-cup command files ("task files"): a line-oriented description of the controller's
// robot model, the simulated world (the world robot, its backlash, its camera), the scene
// objects, and then the commands to run. The whole file is parsed and checked before anything
// runs: a malformed line is a TaskFileError "FILE:LINE: FIELD: problem", and nothing runs.
//
// Syntax: one statement a line, fields separated by blanks; `#` starts a comment (to the end of
// the line); blank lines are ignored. Numbers are decimal (strtod syntax; nan, inf and
// hexadecimal are refused), SI units: metres (m), radians (rad). Every position is in the
// controller's base_link frame (x forward, y left, z up). Declarations come first, commands
// after them (a declaration after the first command is an error).
//
// Declarations (each at most once unless said otherwise):
//   model URDF                      the controller's robot model; `default` (or no `model` line):
//                                   the shipped meshes/shelly/shelly.urdf. A relative path is
//                                   relative to the task file's folder.
//   world urdf FILE                 the world robot is this URDF (relative: to the task file)
//   world perturb sigma_t M sigma_r R seed S
//                                   the world robot is the model perturbed (PerturbUrdf):
//                                   M metres per axis of each perturbed joint origin (0..0.2),
//                                   R radians per rpy angle (0..0.5), S a seed 0..2^64-1.
//                                   A draw whose home touches the robot's own body or the
//                                   scene, or whose head touches its arm at home over a grid
//                                   of the head's range, is redrawn from S (DrawWorldRobot,
//                                   sim_world.h).
//                                   Optional trailing `sigma_at transforms|end-frames`: what
//                                   M and R are the sigma of (SigmaReading, simulated_shelly.h;
//                                   default `transforms`, each origin's: the literal reading;
//                                   `end-frames`: the grasp frame's and camera's RMS error).
//                                   No `world` line: the world robot is the model itself.
//   backlash default                the default dead-bands (DefaultBacklash(): 0.059 rad on joints
//                                   1-5, 0.0044 rad on the wrists and fingers); also without a
//                                   `backlash` line
//   backlash none                   no backlash
//   backlash JOINT RAD [JOINT RAD ...]
//                                   the defaults, with these joints' dead-band widths replaced
//                                   (rad, 0..0.5; each joint once; motors of the simulated arm)
//   assumed backlash default|none|JOINT RAD [JOINT RAD ...]
//                                   what the CONTROLLER believes the dead-bands are (same syntax
//                                   as `backlash`; default: DefaultBacklash(), the nominal
//                                   widths, whatever the `backlash` line says: the world's gears
//                                   are not the controller's knowledge). The lift's backlash
//                                   take-up and the servo's approach-from-below overshoot use it.
//   camera true FX FY CX CY         the world camera's intrinsics (px; fx, fy in (0, 1e5],
//                                   cx, cy in [0, 1e5]); default: perception's Intrinsics()
//   camera assumed FX FY CX CY      what the controller believes (default: the true ones)
//   seed S                          the simulation's noise (depth noise), default 1
//   table CX CY TOP_Z SX SY         a table: its top's centre (CX, CY), the top's height TOP_Z
//                                   above the floor (z = 0 of base_link; m, 0.3..1.5), the top's
//                                   size SX x SY (m, 0.1..5); a 3 cm top on four 4 cm legs
//                                   (collision::bench::TableBoxes). At most one table.
//   mug NAME X Y Z HANDLE_YAW       a mug (perception's: radius 0.04 m, height 0.10 m, the
//                                   handle's bars 12 mm, reach 30 mm): its bottom's centre at
//                                   (X, Y, Z) (m), the handle's direction HANDLE_YAW (rad, about
//                                   +z from +x, in [-2pi, 2pi]).
//   box NAME X Y Z SX SY SZ YAW     a box: its bottom's centre (m), its sides (m, 0.005..3),
//                                   its yaw about +z (rad, [-2pi, 2pi])
//   shelf NAME X Y Z SX SY SZ YAW   an open shelf unit: a board SX x SY (2 cm thick) whose top is
//                                   at Z + SZ, on two side panels (2 cm thick) from Z up, the
//                                   panels at ±SX/2 along the shelf's own x
// Object names: letters, digits, '_' and '-', at most 64 characters, unique among objects.
//
// Commands (run in order):
//   calibrate                       identify the world robot's kinematics before anything else
//                                   (self_calibration.h): the arm moves through seeded poses
//                                   above 0.95 m or within 0.20 m of the body (the table is not
//                                   known yet), the head camera measures the hand's tags, and
//                                   the model's joint origins are fitted (calibration.h); the
//                                   steps after it use the calibrated model. At most once, and
//                                   before the first `look` (the look maps with the model).
//   look                            point the head over the table, capture views, map, detect
//   grasp NAME                      grasp the mug NAME by its handle (plan, move, servo,
//                                   approach, close, verify)
//   lift [M]                        raise the grasp frame by M metres along +z of base_link
//                                   (default 0.10; 0.005..0.5)
//   place X Y Z                     put the held mug down with its bottom's centre at (X, Y, Z)
//                                   (m) and open the fingers
//   move pose6d X Y Z ROLL PITCH YAW
//                                   the grasp frame to this pose (m, rad; fixed-axis rpy)
//   move alignaxis AX AY AZ TX TY TZ
//                                   the grasp frame's axis (AX, AY, AZ) (in grasp_frame) turned
//                                   to point along (TX, TY, TZ) (in base_link); neither zero
//   move advanceaxis AX AY AZ D     the grasp frame moved by D metres (|D| <= 0.5) along its own
//                                   axis (AX, AY, AZ), orientation kept
//   home                            back to the home configuration (the fingers stay as they are)
// At least one command. `grasp` needs a `look` before it and names a declared mug; `lift` and
// `place` need a `grasp` before them (checked statically, in file order).
#pragma once

#include <Eigen/Geometry>
#include <cstdint>
#include <map>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "shelly/executor/simulated_shelly.h"

namespace shelly::executor {

/// A malformed task file. what() is "FILE:LINE: FIELD: problem" (LINE 0 for the whole file).
class TaskFileError : public std::invalid_argument {
 public:
  TaskFileError(const std::string& file, int line, const std::string& field,
                const std::string& problem);
  const std::string& file() const { return file_; }
  int line() const { return line_; }
  const std::string& field() const { return field_; }

 private:
  std::string file_;
  int line_;
  std::string field_;
};

/// Pinhole intrinsics of a task's camera, px.
struct TaskIntrinsics {
  double fx = 0, fy = 0, cx = 0, cy = 0;
};

enum class WorldSource { kModel, kUrdf, kPerturb };

enum class TaskObjectKind { kMug, kBox, kShelf };

struct TaskObject {
  TaskObjectKind kind = TaskObjectKind::kBox;
  std::string name;
  int line = 0;                                     ///< where it was declared
  Eigen::Vector3d p_W = Eigen::Vector3d::Zero();    ///< bottom's centre, m
  Eigen::Vector3d size = Eigen::Vector3d::Zero();   ///< box/shelf sides, m (mug: zero)
  double yaw_rad = 0;                               ///< box/shelf yaw; mug: handle direction
};

struct TaskTable {
  double cx_m = 0, cy_m = 0, top_z_m = 0, sx_m = 0, sy_m = 0;
};

enum class TaskCommandType { kLook, kGrasp, kLift, kPlace, kMovePose6d, kMoveAlignAxis,
                             kMoveAdvanceAxis, kHome, kCalibrate };
const char* ToString(TaskCommandType type);

struct TaskCommand {
  TaskCommandType type = TaskCommandType::kLook;
  int line = 0;
  std::string object;                    ///< grasp: the mug's name
  double distance_m = 0;                 ///< lift: height; advanceaxis: distance
  Eigen::Vector3d xyz = Eigen::Vector3d::Zero();  ///< place / pose6d: position, m
  Eigen::Vector3d rpy = Eigen::Vector3d::Zero();  ///< pose6d: rad
  Eigen::Vector3d axis = Eigen::Vector3d::Zero(); ///< alignaxis / advanceaxis: in grasp_frame
  Eigen::Vector3d target = Eigen::Vector3d::Zero();  ///< alignaxis: direction in base_link
};

/// The task file's mug (perception's): its radius, m; a mug's whole base must stand on
/// something (see ParseTaskText).
constexpr double kTaskMugRadiusM = 0.04;

struct TaskSpec {
  std::string file;           ///< as given to ParseTaskFile
  int model_line = 0;         ///< the `model` line (0: none)
  int world_line = 0;         ///< the `world` line (0: none)
  std::string model_urdf;     ///< empty: the shipped robot; else a path (resolved)
  WorldSource world = WorldSource::kModel;
  std::string world_urdf;     ///< kUrdf: path (resolved against the task file's folder)
  double sigma_t_m = 0, sigma_r_rad = 0;
  SigmaReading sigma_at = SigmaReading::kPerTransform;  ///< `sigma_at` of `world perturb`
  std::uint64_t world_seed = 1;
  /// Dead-band widths, rad: the defaults with the file's replacements, or empty for `none`.
  std::map<std::string, double> backlash_rad;
  /// The controller's belief of the dead-band widths (`assumed backlash`), rad: DefaultBacklash()
  /// with the line's replacements, or empty for `none`. Unset (no such line, or a spec built in
  /// code): the nominal DefaultBacklash(). Never taken from `backlash` (the world's).
  std::optional<std::map<std::string, double>> assumed_backlash_rad;
  std::optional<TaskIntrinsics> camera_true, camera_assumed;
  std::uint64_t seed = 1;
  std::optional<TaskTable> table;
  std::vector<TaskObject> objects;
  std::vector<TaskCommand> commands;

  /// The object named `name`, or nullptr.
  const TaskObject* Find(const std::string& name) const;
};

/// Parses `text` as the task file `file` (named in errors; relative paths in it are resolved
/// against its folder). Checks every line, then the whole (at least one command; grasp after
/// look; lift/place after grasp; grasp names a mug; every mug stands on something: its bottom
/// within 1 mm of the floor (z = 0), the table's top, a box's top or a shelf's board, and its
/// whole base, radius kTaskMugRadiusM, on that face — a mug off the table, floating, sunk into
/// it or over an edge is refused, field "Z" or "X Y"). A line with a control byte (other than
/// tab and CR) is refused: not a text file.
/// @throws TaskFileError naming file:line and the field.
TaskSpec ParseTaskText(const std::string& text, const std::string& file);
/// Reads and parses a file. @throws TaskFileError (line 0) if it cannot be read or is a folder.
TaskSpec ParseTaskFile(const std::string& path);

}  // namespace shelly::executor
