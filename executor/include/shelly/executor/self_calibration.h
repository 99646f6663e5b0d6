// Kinematic self-calibration on the robot (calibration.h's fit, observations gathered through
// RobotIo only: arm and head motors, encoders, camera frames; never the world's truth).
//
// FIND FIRST (find_first; the runner's `calibrate` sets it): before anything else the head scans
// its range with the arm still. No tag seen: no arm move, the model unchanged. The first tag
// within far_threshold of the model's prediction: the rounds below, as without the scan. Farther
// (the literal sigma): the routine GROWS from the start instead of the rounds (small
// one-joint moves from the last seen pose, re-fitted after each, judged by the estimate's self
// clearance and by what the last frame shows around the hand; see the grow_* options).
//
// The routine, in rounds (SelfCalibrationOptions::round_poses; the model re-fitted after each):
//  1. candidate arm configurations are drawn (seeded, uniform within the joint limits less
//     limit_margin) and kept when the CURRENT estimate of the model (the model, then the last
//     fit's calibrated model) predicts a hand tag facing the head camera once the head points
//     at it (PointHeadAt, not at a head limit; tag 0.25-1.0 m ahead of the camera, its normal
//     within acos(min_view_cos) of the view ray, its corners inside the image); the
//     configuration and its overshoot are min_clearance_m clear, and both legs of the move to
//     it free, of the robot's own body and of the KEEP-OUT box by the collision module's
//     checker with that model;
//  2. the first pose is the passing candidate nearest the arm's start (over candidates_per_pose
//     uniform draws); after it, round r draws each candidate uniformly within round_spread_rad[r]
//     (per joint, inside the limits) of a pose where a tag was seen (drawn at random; none seen
//     yet: the first passing uniform draw over the limits): the first poses
//     are close together, where a fit of few observations already predicts well, and later
//     rounds widen;
//  3. the arm moves there with every joint ARRIVING FROM BELOW (an overshoot to q - overshoot
//     first, clamped at the lower limit), as the servo does: each gear's dead-band then sits on
//     the same side at every observation, so backlash is a constant offset (the controller's
//     believed outputs, encoder - band/2 with its ASSUMED bands, are what the fit sees; the
//     difference between true and assumed band is a constant joint offset the corrections of
//     the joint's origin absorb);
//  4. the head points at the predicted tag; a window around it is captured (then the whole
//     frame: use_window); the hand's tags are
//     detected (perception's DetectTags, then RefineTagPoseWithDepth) and the one with the
//     largest square is kept (reprojection error <= max_reprojection_px); not seen: the head
//     search (ServoOptions::DefaultSearchOffsets around the pointing pose);
//  4b. each fit leaves out outliers (a tag pose gone wrong) and fits the rest again;
//  5. after the last round the arm goes back to its start configuration: straight when that
//     move is free (model, keep-out box), else back the way it came (every move of the way out
//     reversed, newest first, overshoots included, the head where it was for that move).
//
// SAFETY (the table): the controller does not know the table before a look, and a look with a
// badly wrong head model fails (its views disagree), so calibration comes first and keeps the
// arm out of a KEEP-OUT box: everything in front of the body from keepout_x_min_m forward and
// from the floor up to keepout_top_z_m (default: 0.20 m forward (the bench's table edge; the hand at home reaches 0.17 m), up to 0.95 m: the task files'
// tables the issue considers have tops 0.70-0.85 m, plus 0.10 m). The box is judged on the
// controller's MODEL: at the literal sigma the world arm is tens of centimetres from the
// model, which no margin covers; the runner's dense audit of the world robot counts any contact.
#pragma once

#include <Eigen/Geometry>
#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "shelly/executor/calibration.h"
#include "shelly/executor/robot_io.h"
#include "shelly/executor/simulated_shelly.h"
#include "shelly/perception/camera.h"
#include "shelly/perception/fiducials.h"

namespace shelly::collision {
class RobotGeometry;
class AllowedCollisionMatrix;
}  // namespace shelly::collision

namespace shelly::executor {

struct SelfCalibrationOptions {
  CalibrationOptions fit;  ///< the fit (prior, noise, joints, tags)
  /// Observations gathered per round; the model is re-fitted after each round (>= 1 each).
  std::vector<int> round_poses = {3, 3, 6, 8};
  /// Per round: candidates drawn within this of a visited pose (per joint, rad).
  std::vector<double> round_spread_rad = {0.35, 0.5, 0.8, 10.0};
  std::uint64_t seed = 1;
  int candidates_per_pose = 300;  ///< draws per wanted pose before the round gives up on it
  double limit_margin = 0.05;     ///< share of each joint's range kept clear of its limits
  double min_view_cos = 0.5;
  double min_distance_m = 0.25, max_distance_m = 1.0;
  int image_margin_px = 20;  ///< the predicted corners this far inside the image
  double keepout_x_min_m = 0.20;
  double keepout_top_z_m = 0.95;
  double check_step_m = 0.01;  ///< CheckMotion's step
  /// Each pose and its overshoot at least this far (m, >= 0) from every body the checker sees
  /// (the robot's other links, ACM pairs aside, and the keep-out box): the arm waits there for
  /// the captures, and bench grasp --calibrate at 3 mm / 0.01 rad with only a collision check
  /// had world contacts rightForeArm_link / rightWrist2_link in 13 of 40 tasks.
  double min_clearance_m = 0.01;
  /// Outliers (see Refit in self_calibration.cpp; with >= 4 observations): an observation whose
  /// residual after the fit exceeds max(outlier_min_m, outlier_factor x the median) in
  /// translation, or the same in rotation, is left out and the rest fitted again.
  double outlier_factor = 5.0;
  double outlier_min_m = 0.002, outlier_min_rad = 0.02;
  /// The controller's belief of the dead-bands (rad) and the overshoot (as the servo's).
  std::map<std::string, double> backlash_rad = DefaultBacklash();
  double overshoot_band_factor = 1.6;
  double overshoot_min_rad = 0.01;
  double speed_fraction = 0.5;  ///< share of each motor's velocity limit, (0, 1]
  double settle_dt_s = 0.01;
  double max_move_s = 30.0;
  /// The camera as the controller assumes it (the frames' intrinsics): for the predicted corners.
  perception::Intrinsics camera;
  /// First capture a window around the tag the estimate predicts (its corners' bounding box
  /// grown by window_margin_px; the whole frame when not seen there or not predicted inside).
  bool use_window = true;
  int window_margin_px = 48;
  perception::TagDetectorOptions detector;
  double max_reprojection_px = 2.0;
  std::vector<Eigen::Vector2d> search_offsets_rad;  ///< empty: ServoOptions' default rings
  /// The head search runs for at most this many poses (>= 0); later poses whose tag is not
  /// where predicted are left unseen.
  int max_searched_poses = 4;

  // ---- Find the hand first (far from the model: the literal sigma) ----
  /// Before the rounds, with the arm still at its start: the head scans its range
  /// (scan_yaw_rad x scan_pitch_rad, nearest the estimate's predicted view first) for the hand's
  /// tags, whole frames, until scan_observations are made from different head poses. When the
  /// first one is more than far_threshold_m / far_threshold_rad from the model's prediction, the
  /// routine GROWS instead of running the rounds (see the top of the file).
  bool find_first = false;
  std::vector<double> scan_yaw_rad = {0.0, -0.35, 0.35, -0.7, 0.7, -0.95, 0.95};
  std::vector<double> scan_pitch_rad = {0.0, -0.35, 0.35, -0.7, 0.7, -0.95, 0.95};
  int scan_observations = 2;
  /// (the default task's world at the end-frame sigma 50 mm / 0.10 rad is 70 mm / 0.14 rad
  /// off, and its rounds fit it to 0.1 mm where growing gave 24 mm; the literal sigma's worlds
  /// are 187-630 mm off at home)
  double far_threshold_m = 0.15, far_threshold_rad = 0.3;
  /// Growing: at most grow_poses moves, each one joint of the last pose where a tag was seen by
  /// +-step (the step starts at grow_step0_rad, x grow_step_factor after a seen pose, halved
  /// after an unseen one, at most grow_step_max_rad); the model re-fitted after each observation.
  int grow_poses = 24;
  double grow_step0_rad = 0.06, grow_step_factor = 1.5, grow_step_max_rad = 0.5;
  /// A grow move is kept when, along it (grow_path_samples configurations, the overshoot's leg
  /// included), (a) the estimate finds the arm clear of its own body by min_clearance_m + u and
  /// (b) every sample point of the hand (its links' origins and the midpoints to their parents,
  /// each a sphere of grow_link_radius_m + u), put in the last seen frame's camera by the
  /// estimate, inside that frame, has no surface of the frame (the robot's own pixels removed
  /// by the estimate's self filter) within its sphere or in front of it; the arm's other points
  /// move at most grow_unseen_move_m. u, the
  /// estimate's uncertainty over the move: grow_min_u_m + rel x the move's largest sample-point
  /// displacement (estimate), rel = grow_uncertainty_factor x (the last observation's
  /// innovation, the estimate's tag error before that observation's re-fit) / (the last move's
  /// tag displacement), within [grow_rel_min, grow_rel_max] (grow_rel0 before any grow move).
  double grow_link_radius_m = 0.05;
  double grow_uncertainty_factor = 2.0, grow_min_u_m = 0.01;
  double grow_rel0 = 0.6, grow_rel_min = 0.1, grow_rel_max = 1.0;
  int grow_path_samples = 4;
  /// (b) for a sample point the frame does not judge (outside it, or not on the hand: the
  /// tags pin the hand's pose, not the other links'): it may move at most this from the anchor
  /// (m) over the move (the anchor is a pose the world arm stood at).
  double grow_unseen_move_m = 0.03;
  double grow_min_view_cos = 0.3;
  /// Growing: after each seen pose, one more observation from the head moved by the first of
  /// these (cycled) from which the estimate predicts the tag in view (rad, [yaw, pitch]).
  std::vector<Eigen::Vector2d> grow_head_offsets_rad = {{0.25, 0.0}, {0.0, 0.2}, {-0.25, 0.0}, {0.0, -0.2},
                                                        {0.18, 0.15}, {-0.18, -0.15}};  ///< growing: the predicted tag's normal within acos of the ray
  int grow_candidates = 28;  ///< one-joint moves tried per grow pose before the step is halved
};

enum class SelfCalibrationStatus {
  kOk = 0,             ///< the fit converged (or ran its iterations) on enough observations
  kTooFewObservations, ///< fewer than the fit's min_observations seen: the model is unchanged
  kMoveFailed,         ///< a move did not end within max_move_s (a back-end fault)
};
const char* ToString(SelfCalibrationStatus status);

struct SelfCalibrationReport {
  SelfCalibrationStatus status = SelfCalibrationStatus::kTooFewObservations;
  std::string message;
  CalibrationResult fit;        ///< the last fit (all observations)
  std::string calibrated_urdf;  ///< the model's URDF with the fitted origins (empty: unchanged)
  std::vector<CalibrationObservation> observations;  ///< every one made, outliers included
  std::vector<int> outliers;  ///< indices into observations left out of the last fit
  int poses_visited = 0;     ///< arm poses moved to
  int poses_unseen = 0;      ///< of them, where no tag was found (search included)
  int poses_not_found = 0;   ///< wanted poses for which no candidate passed (per round)
  /// Candidate draws rejected: no tag predicted in view; in collision (self or keep-out box);
  /// the move there (either leg) not free.
  int rejected_view = 0, rejected_collision = 0, rejected_motion = 0;
  int searched = 0;          ///< observations found only by the head search
  int scan_captures = 0;     ///< frames of the head scan at the start (find_first)
  int scan_seen = 0;         ///< of them, frames that showed a tag
  bool grew = false;         ///< the tag was found far from the model: the routine grew
  int grow_rejected_self = 0, grow_rejected_seen = 0;  ///< grow candidates refused: (a), (b)
  double last_innovation_m = -1;  ///< the last observation's innovation (grow), m
  int captures = 0;
  bool returned_straight = false;  ///< the way back to the start was one straight move
  double sim_s = 0;                ///< the back-end's clock over the routine
};

/// Runs the routine (see the top of the file) on `robot`, starting from wherever the arm is.
/// `model_urdf` is the model's URDF text (the calibrated URDF is it with the origins rewritten)
/// and `mesh_base_dir` the folder its relative mesh paths start from; geometry and acm are the
/// model's (link-local: the calibrated model has the same links).
/// @throws std::invalid_argument for options out of range; as KinematicCalibrator.
SelfCalibrationReport RunSelfCalibration(RobotIo* robot, const ik::RobotModel& model,
                                         const std::string& model_urdf,
                                         const std::string& mesh_base_dir,
                                         std::shared_ptr<const collision::RobotGeometry> geometry,
                                         const collision::AllowedCollisionMatrix& acm,
                                         const SelfCalibrationOptions& options = {});

/// Truth (tests, the task runner's report; never the controller): the grasp frame in the
/// camera frame, `model` against the `world` robot, both at the same joint values: each
/// observation's (believed outputs, head encoders), and the midpoints between consecutive
/// observations' (held out: no observation was made there). Mean translation (m) and rotation
/// angle (rad); -1 where there is no configuration.
struct CalibrationTruth {
  double observed_m = -1, observed_rad = -1, midpoints_m = -1, midpoints_rad = -1;
};
CalibrationTruth CalibrationTruthError(const ik::RobotModel& model, const ik::RobotModel& world,
                                       const std::vector<CalibrationObservation>& observations,
                                       const CalibrationOptions& options = {});

}  // namespace shelly::executor
