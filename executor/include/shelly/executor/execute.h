// Trajectory execution on an ArmBackend: the timed trajectory is sampled every control step and
// sent to the motors, tracking is monitored on the encoders, the commanded configurations
// ahead are checked against the current map, and the whole move is bounded in (back-end) time.
// One report per move.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "shelly/collision/collision_checker.h"
#include "shelly/executor/arm_backend.h"
#include "shelly/planning/time_parameterization.h"

namespace shelly::executor {

enum class ExecutionStatus {
  kOk = 0,                  ///< the goal reached within goal_tolerance_rad, motors at rest
  kTrackingError = 1,       ///< an encoder left the commanded position by > tracking_tolerance
  kPredictedCollision = 2,  ///< a commanded state ahead collides: stopped before it
  kTimeout = 3,             ///< not done within timeout_s of back-end time
  kInvalidInput = 4,        ///< see message (bad option, joint name, size, limit, ...)
};
const char* ToString(ExecutionStatus status);

struct ExecutionOptions {
  /// The trajectory's joints in its order; each must be a motor of the back-end (the other
  /// motors are left alone). With a checker they must be the checker's chain joints, in order.
  std::vector<std::string> joint_names;
  double control_dt_s = 0.01;            ///< > 0: a command every step
  double tracking_tolerance_rad = 0.02;  ///< > 0: |encoder - commanded position now|
  double goal_tolerance_rad = 1e-6;      ///< > 0: |encoder - goal| at the end
  double timeout_s = 60.0;               ///< > 0, back-end seconds from the start of the move
  /// Optional: checks the commanded configurations (the checker's chain) against the robot and
  /// its world (the current map). Not owned; nullptr: no collision monitoring.
  const collision::CollisionChecker* checker = nullptr;
  double lookahead_s = 0.5;         ///< >= control_dt_s: how far ahead the commands are checked
  double check_dt_s = 0.01;         ///< > 0: spacing of the checked trajectory samples
  double check_max_step_m = 0.005;  ///< > 0: CheckMotion's step between two checked samples
  /// Optional: the joints' gear play as the controller models it (the dead-band of
  /// simulated_shelly.h: an output stays put while |motor - output| <= b/2 and is dragged at
  /// motor -/+ b/2 otherwise). Per trajectory joint the band's width b, rad (finite, >= 0);
  /// empty: no play. With it the look-ahead checks the OUTPUTS the commands will leave (the
  /// dead-band run over the checked samples from `output_rad`), not the commands: where the
  /// model predicts the arm will be.
  std::vector<double> backlash_rad;
  /// Where each output is believed to be at the start (size joint_names, each within b/2 of
  /// its encoder); empty: at the encoders. Only with backlash_rad.
  Eigen::VectorXd output_rad;
};

struct ExecutionReport {
  ExecutionStatus status = ExecutionStatus::kInvalidInput;
  std::string message;                  ///< empty for kOk; names the joint/field otherwise
  double duration_s = 0.0;              ///< back-end time from the start to the end of the move
  double max_tracking_error_rad = 0.0;  ///< max over steps and joints of |encoder - command|
  std::string failed_joint;             ///< tracking error / invalid target: the joint
  double failure_time_s = -1.0;         ///< trajectory time of the failure (collision: of the
                                        ///< first colliding state); -1 for kOk
  double stop_time_s = -1.0;            ///< trajectory time of the last command sent (on a stop)
  int commands = 0;                     ///< SetPositions calls
  int collision_checks = 0;             ///< CheckMotion calls
  std::string collision_bodies;         ///< "body_a / body_b" of a predicted collision
  /// With ExecutionOptions::backlash_rad and a checker: the outputs the dead-band predicts at the last checked
  /// sample (the end of the trajectory when it ran through). Empty otherwise.
  Eigen::VectorXd predicted_output_rad;
};

/// Follows `trajectory` on `backend`: at each step k (t = k * control_dt_s, then the duration)
/// commands q(t) at the motors' velocity limits, advances one step and compares the encoders
/// with q(t). With a checker, every command is sent only after the trajectory up to
/// t + lookahead_s has been checked (CheckMotion between samples check_dt_s apart), so a
/// colliding state is never commanded: at a predicted collision the motors finish the last
/// (free) command and stop. After the trajectory the motors settle on the goal. Never throws for
/// bad input: kInvalidInput, with the joint or field named, before any command (a trajectory
/// sample outside a motor's limits is one, naming the joint and time).
ExecutionReport ExecuteTrajectory(ArmBackend* backend, const planning::Trajectory& trajectory,
                                  const ExecutionOptions& options);

/// The dead-band's output after its motor moved to `motor` (straight, monotone): `output`
/// clamped into [motor - b/2, motor + b/2], per joint.
Eigen::VectorXd DeadBandOutput(const Eigen::VectorXd& output, const Eigen::VectorXd& motor,
                               const Eigen::VectorXd& band_rad);

/// Backlash compensation: the MOTOR waypoints that make the outputs behind the dead-band
/// (band_rad per joint, the model of ExecutionOptions::backlash_rad) follow `path` moved to
/// start where they are: output_k = output + (path[k] - path[0]). The first waypoint is
/// `encoders`; then a take-up waypoint where every joint that moves along the path has its
/// motor crossed to the side of its first motion (output + s b/2, s = +-1; the outputs stay);
/// then each waypoint at output_k + s b/2, s the side of that joint's latest motion; before a
/// segment where joints reverse, a waypoint where only their motors cross the band (outputs
/// still). Along each straight motor segment every output moves on the straight segment between
/// its output waypoints (exact for the dead-band; a time parameterization's blend of at most
/// d rad at a corner moves that corner by at most d). A joint moving less than 1e-12 rad in a
/// segment does not move in it.
/// @throws std::invalid_argument naming the field for an empty path, sizes that differ, a
///         non-finite value, a negative band or an output more than b/2 (+1e-9) from its encoder.
std::vector<Eigen::VectorXd> BacklashCompensatedPath(const std::vector<Eigen::VectorXd>& path,
                                                     const Eigen::VectorXd& encoders,
                                                     const Eigen::VectorXd& output,
                                                     const Eigen::VectorXd& band_rad);

}  // namespace shelly::executor
