// The visual servo: corrects the arm until the grasp frame the head camera OBSERVES (the hand's
// AprilTag, through the model's fixed tag -> grasp_frame transform) matches a target measured
// by the same camera. Model side: it sees only the controller's model, the encoders and the
// camera's images (RobotIo); never the world's truth.
//
// One observation and correction:
//   0. if ServoState holds a correction learned on an earlier target (D, below), the arm first
//      moves to IK(D^-1 X_WG*) (ServoResult::learned_move);
//   1. the head goes where the target was measured (ServoTarget::head_q) or points at the tag
//      as the model (times the learned D) places it; a window around the predicted tag is
//      captured (then the whole frame, then the head search: ServoOptions::search_offsets_rad,
//      within the head's limits); tag `tag_id` (or one of more_tags: the one seen best) is
//      detected (captures_per_observation frames averaged), its position and plate normal
//      refined with the depth image (use_depth);
//   2. observed grasp frame X_WG_obs = X_WC(h) X_CT X_TG, with X_WC(h) the MODEL's camera pose
//      at the head encoders h and X_TG the model's fixed tag -> grasp transform; the target
//      X_WG* was measured the same way (X_WC(h0) X_CG*), so with h = h0 an error of the
//      model's camera pose (head transforms, camera mounting) cancels exactly: the error is
//      the one in the camera's frame, mapped into W by one and the same transform;
//   3. if |p_obs - p*| <= tolerance_m and angle(R_obs^T R*) <= tolerance_rad: kConverged -- with
//      ServoTarget::head_q set, only when the tag was seen from head_q (every observation looks
//      from there first; seen only from a pose the head search found, within the tolerance is
//      kOutOfTargetView: the camera errors do not cancel there);
//   4. else the thesis's scheme (target + accumulated observed error) in closed form: the
//      discrepancy between what the camera sees and the model's FK at the encoders,
//      D = X_WG_obs X_WG_model^-1 (in W), and the IK (LM, model chain base_link -> grasp_link,
//      seeded at the encoders, deterministic) aims at D^-1 X_WG*: exact for a constant D; D
//      varies slowly with the configuration, so a few corrections converge. The arm moves
//      there (backlash compensation below) and the next observation follows.
//
// Backlash: every arm joint approaches its servo target from one side, its direction
// ServoTarget::approach_dir[j] (+1: from BELOW, increasing motor angle, the default; -1: from
// above), so every dead-band settles on a known side (output = motor - dir band/2) and the gear
// play becomes a constant offset the correction learns. A joint whose new target lies against
// its direction (on the first move: every joint) first overshoots to target - dir overshoot_j
// (overshoot_j = max(overshoot_min_rad, overshoot_band_factor x the ASSUMED band of the joint,
// ServoOptions::backlash_rad: it must exceed the TRUE band, or the output is left inside the
// dead-band; clamped at the limit: then it arrives from the limit, which is still the right
// side), then returns. Before the first observation the dead-bands are put on their sides
// (unless ServoTarget::arm_settled says they are): by the learned move when there is a learned
// correction, else by a settle move to where the arm already is (ServoResult::settle_move); the
// discrepancy D is then measured with the gears as every later move leaves them (measured
// before it, the first correction's overshoot moved the play after D was measured and made the
// error worse: 10.8 -> 45.6 mm at the default task's pre-grasp). Neither move is a correction
// (ServoResult::correction_moves counts the moves made from an observation).
// The servo's model of the gears: joint j's output is its motor minus dir_j times half its
// assumed band; FK, the discrepancy D and the IK work on these believed outputs, and a move to
// outputs q commands the motors q + dir band/2 (held at a motor limit when that passes it: the
// output is then up to band/2 short, which the next observation sees). So D holds the model's
// error, not the gears' play (which is a joint offset, and as a Cartesian correction changed
// by 11.3 mm over the default task's approach; 4.6 mm with no backlash at all). A joint that
// must go against its side while its overshoot is refused (motion_valid) changes side: its
// motor goes a whole assumed band further, through the dead-band, and dir_j flips (motion_valid
// judged the move without that band: the output, not the motor, ends where it was checked).
// With ServoOptions::motion_valid set, both legs of an overshoot (encoders ->
// overshoot -> target) are checked first; a leg it rejects makes the servo drop the overshoot
// of the joint whose overshoot moves the grasp frame most (model FK), one joint at a time, and
// check again; with no overshoot left and ServoOptions::check_direct_move, the direct move
// encoders -> target is checked too, and a rejected direct move ends the servo with
// kMotionInvalid (nothing moved). The callback judges the MODEL at the commanded joints: where
// the observed discrepancy D is large (backlash taken up by an earlier move) the model's hand
// is not where the real one is, so a correction toward the target may look like a collision
// in the model (the runner leaves check_direct_move off). Without the callback nothing is
// checked (the report gives the largest hand displacement an overshoot
// caused, by the model's FK).
//
// SERVO ERROR (what the servo removes; the truth only tests and the runner's report know). A
// target is a camera measurement: the camera at head encoders h0 saw the target frame at X_CG*
// (its own frame); the controller writes it X_WG* = X_WC_model(h0) X_CG*. The place the camera
// saw is X_WG*_true = X_WC_true(h0) X_CG* = X_WC_true(h0) X_WC_model(h0)^-1 X_WG*
// (TrueTargetPose), the WORLD camera at the same head pose h0. The servo error is the true
// grasp frame X_WG_true against that place (ServoErrorOf: |p_true - p*_true| and the angle of
// R_true^T R*_true), both in the world's base frame. Comparing X_WG_true with X_WG* itself (a
// pose in the MODEL's base frame) mixes in the model's error of the camera pose, which no
// observation can remove and which the grasp error (true grasp frame vs the true handle)
// already counts.
#pragma once

#include <Eigen/Geometry>
#include <cstdint>
#include <functional>
#include <limits>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "shelly/executor/robot_io.h"
#include "shelly/executor/simulated_shelly.h"
#include "shelly/ik/lm_ik.h"
#include "shelly/ik/robot_model.h"
#include "shelly/perception/fiducials.h"

namespace shelly::executor {

enum class ServoStatus {
  kConverged = 0,       ///< observed error within tolerance
  kMaxCorrections = 1,  ///< max_corrections corrections made, still outside the tolerance
  kTagLost = 2,         ///< the tag was not seen at any head pose of the search
  kIkFailed = 3,        ///< the IK found no configuration for the corrected aim
  kTimeout = 4,         ///< max_compute_s of the servo's own computing spent
  kMoveFailed = 5,      ///< a move did not end within max_move_s (a back-end fault)
  kMotionInvalid = 6,   ///< motion_valid rejected the correction's direct move (nothing moved)
  /// Observed within the tolerance, but only from a head pose other than ServoTarget::head_q
  /// (the tag not seen from there): the model's camera errors do not cancel between the two
  /// head poses, so the true error is not known (it was 43.5 mm in servo_sigma_test's
  /// sigma_t 50 mm seed 1). Never kConverged.
  kOutOfTargetView = 7,
};
const char* ToString(ServoStatus status);

/// The grasp-frame target, measured by the head camera: X_WG = X_WC_model(head_q) * X_CG, in the
/// model's base frame. ServoTarget::FromCamera builds it.
struct ServoTarget {
  Eigen::Isometry3d X_WG = Eigen::Isometry3d::Identity();
  /// The head encoders [yaw, pitch] (rad) the target was measured at. Set: the servo observes
  /// the tag from there first (camera errors cancel exactly). Unset: it points the head at
  /// the hand.
  std::optional<Eigen::Vector2d> head_q;
  /// Per grasp-chain joint, the side every move arrives from: +1 from below, -1 from above
  /// (e.g. the direction the motion after the servo turns the joint, so that motion keeps the
  /// gears where the learned correction found them). Empty: +1 for every joint. Else of the
  /// chain's size, each +1 or -1 (@throws BackendError).
  Eigen::VectorXd approach_dir;
  /// The caller knows every joint's last motion went in its approach_dir (a servo that ended
  /// ServoResult::settled, then motion monotonic in approach_dir): no settle move is needed.
  bool arm_settled = false;
};

/// The learned correction (the thesis's E_c) carried between targets: the discrepancy
/// D = X_WG_obs X_WG_model^-1 (W) at the last converged target. Run on the next target moves
/// to IK(D^-1 X_WG*) before its first observation and predicts the tag (head, window) with it;
/// a caller moving to a pre-grasp may correct that pose with D^-1 as well.
struct ServoState {
  Eigen::Isometry3d D = Eigen::Isometry3d::Identity();
  int targets_served = 0;
};

struct ServoOptions {
  std::string grasp_link = "grasp_frame";  ///< the model's grasp frame
  std::string tag_link = "hand_tag";       ///< the model's tag frame (perception's convention)
  std::string camera_link = "rgbd_optical_frame";
  int tag_id = 25;
  /// Further tags on the hand, each (id, the model's tag frame), rigid with grasp_link like
  /// tag_link. Every observation uses the known tag seen best: in its first frame with any, the
  /// one whose detected square covers the most pixels (its later frames take that id only); the
  /// window and the head's pointing aim at the tag the model (times the discrepancy) shows
  /// most squarely to the camera. Default: tag 26 on the hand's second plate (-y of
  /// grasp_frame). Empty: tag_id alone.
  struct Tag {
    int tag_id = 0;
    std::string tag_link;
  };
  std::vector<Tag> more_tags = {Tag{26, "hand_tag2"}};
  perception::TagDetectorOptions detector;  ///< tag36h11, 70 mm
  /// The camera as the controller assumes it (RobotIo frames carry these): used to predict
  /// where the tag will be, for the capture window.
  perception::Intrinsics camera;
  /// Capture a window around where the tag is predicted (model FK at the encoders, corrected by
  /// the last observed discrepancy): the plate's corners' bounding box grown by
  /// window_margin_px on every side. Not seen there: the whole frame. Then the head search.
  bool use_window = true;
  int window_margin_px = 48;
  /// Refine the tag's pose with the depth image (RefineTagPoseWithDepth: the plate's plane
  /// from the depth over the detected square gives the tilt and the distance, the corners met
  /// with it the turn about the normal).
  bool use_depth = true;
  /// > 0: observed errors to stop at: the one stopping rule (the task runner uses these too).
  /// Tighter than the goal (true error <= 1 mm / 0.01 rad) by the tag pose's own error:
  /// stopping at an observed 1 mm / 0.01 rad left true errors of 1.017 mm and 0.0110 rad
  /// (visual_servo_test's sigma_r 0.05 cases), and at 0.8 mm an observed 0.782 mm was a true
  /// 1.080 mm (sigma_t 5 mm, sigma_r 0.05, seed 3); at 0.6 mm / 0.006 rad every asserted case
  /// ends within the goal in <= 5 corrections (visual_servo_test).
  double tolerance_m = 0.0006;
  double tolerance_rad = 0.006;
  /// >= 1: correction moves allowed (ServoResult::correction_moves; the one learned or settle
  /// move before the first observation is not a correction).
  int max_corrections = 8;
  /// > 0: the servo's own computing (IK, detection, FK, the motion_valid calls), CPU seconds of
  /// the calling thread (not wall clock: a loaded machine does not change where the servo
  /// stops; visual_servo_test's TheComputeBudgetIsThreadCpuTimeNotWallClock).
  double max_compute_s = 2.0;
  /// Frames averaged per observation (>= 1): the tag pose of each (translation mean, rotation
  /// chordal mean); the camera noise differs per frame.
  int captures_per_observation = 3;
  /// Arm speed as a share of each joint's velocity limit, (0, 1].
  double speed_fraction = 0.5;
  /// The controller's belief of each arm joint's dead-band width, rad (>= 0; a joint not listed:
  /// 0). Default: the nominal DefaultBacklash() (0.059 rad on joints 1-5, 0.0044 on the wrists).
  std::map<std::string, double> backlash_rad = DefaultBacklash();
  /// The overshoot of joint j, when it must arrive from its side: max(overshoot_min_rad,
  /// overshoot_band_factor x backlash_rad[j]) (both >= 0). It must exceed the TRUE band: 1.6
  /// covers a true band up to 1.6 x the assumed one (the bench draws 0.5-1.5 x the default):
  /// 0.094 rad on joints 1-5, 0.01 rad on the wrists.
  double overshoot_band_factor = 1.6;
  double overshoot_min_rad = 0.01;
  double settle_dt_s = 0.01;  ///< > 0: simulated step while waiting for the motors
  double max_move_s = 30.0;   ///< > 0: a move that has not ended by then is an error
  /// Head search when the tag is not seen: offsets [yaw, pitch] (rad) from the pointing pose,
  /// tried in order (clamped into the head's limits; a pose met before is skipped).
  std::vector<Eigen::Vector2d> search_offsets_rad = DefaultSearchOffsets();
  static std::vector<Eigen::Vector2d> DefaultSearchOffsets();
  /// IK seeded from the encoders; deterministic (no wall-clock budget).
  int ik_max_iterations = 20000;
  std::uint64_t ik_seed = 1;
  /// An IK answer that did not converge (the aim just outside the model's reach, e.g. at a joint
  /// limit) is still moved to when its own error is within these (m, rad; >= 0): the servo
  /// then observes where it got (ServoCorrection::ik_partial); beyond them: kIkFailed. An
  /// answer that would not move the arm (every joint within 1e-6 rad of the encoders) is
  /// kIkFailed too (no progress is possible). The rule: UseOfIkAnswer.
  double ik_accept_m = 0.002;
  double ik_accept_rad = 0.02;
  /// The Jacobian step: once the IK has refused an aim in this run (beyond ik_accept_*: the
  /// model cannot reach D^-1 X_WG* within its limits), on that correction and every later one
  /// (and, with jacobian_first_correction >= 0, from that correction on, 0-based, whatever the
  /// IK says), the arm moves by a damped
  /// least-squares step of an estimate of the WORLD grasp frame's Jacobian (in W) for the
  /// observed error, not to the IK's answer for D^-1 X_WG*: the estimate is the model's
  /// Jacobian at the believed outputs turned by D's rotation (X_obs = D X_model), plus what the
  /// observed motions taught (Broyden's secant update after each correction's move, when the
  /// camera saw the grasp frame move more than jacobian_learn_min_m or _rad). Joints that
  /// would pass a limit are held at it and the rest solved again; no joint turns more than
  /// jacobian_max_joint_rad; the step's grasp motion by the model's FK (rotation weighted by
  /// the IK's rotation_scale_m, 0.1 m/rad) is at most twice the observed error and at most
  /// jacobian_max_step_m (scaled down beyond): each step is a short move toward what the camera
  /// saw, observed again before the next. At the sigma (50 mm / 0.26 rad per
  /// transform) the model's Jacobian is far from the world's (each joint axis off by tenths of
  /// a radian) and D^-1 X_WG* often beyond the model's reach within its limits (kIkFailed on 4
  /// of 5 of servo_sigma_test's worlds). Where the IK never refuses (the default noise), every
  /// correction goes through the IK as before: from the second correction on at the default
  /// noise, the steps made bench seed 1 task 4's grasp servo (every overshoot refused, joints
  /// flipped through their dead-bands) end at 10.4 mm, and the task failed. false: every
  /// correction through the IK, a refusal is kIkFailed.
  bool jacobian_steps = true;
  int jacobian_first_correction = -1;    ///< >= -1: see jacobian_steps (-1: by refusal only)
  double jacobian_damping_m = 0.01;      ///< >= 0: the least squares' damping (m)
  double jacobian_max_joint_rad = 0.1;   ///< > 0: see jacobian_steps
  double jacobian_max_step_m = 0.05;     ///< > 0: see jacobian_steps
  double jacobian_learn_min_m = 0.003;   ///< >= 0: see jacobian_steps
  double jacobian_learn_min_rad = 0.03;  ///< >= 0: see jacobian_steps
  /// An observation whose tag pose fits its corners worse than this (RMS, px) is not used.
  double max_reprojection_px = 2.0;
  /// Optional: is the straight joint-space motion q_from -> q_to (grasp-chain order, rad) safe?
  /// Called for the overshoot's two legs and, when every overshoot was dropped, for the direct
  /// move (see the top of the file). Empty: nothing is checked.
  std::function<bool(const Eigen::VectorXd& q_from, const Eigen::VectorXd& q_to)> motion_valid;
  /// With motion_valid: also check the direct move (no overshoot left); rejected: kMotionInvalid.
  bool check_direct_move = false;
  /// Optional, whatever check_direct_move: is the direct move (no overshoot leg left)
  /// q_from -> q_to safe? Rejected: kMotionInvalid, nothing moved (the runner's:
  /// the arm's margin from the robot's own body, which no perception error places).
  std::function<bool(const Eigen::VectorXd& q_from, const Eigen::VectorXd& q_to)> direct_move_valid;
  /// The learned move (ServoState::D) is made only when D predicts the current pose's error
  /// above these (m, rad; >= 0); below them the servo observes first (a fresh D costs one
  /// observation, a move with its overshoot costs more).
  double learned_move_min_m = 0.003;
  double learned_move_min_rad = 0.03;
};

/// One correction's record. Observed errors are the controller's (camera); `true_*` are filled
/// only by callers that know the truth (tests, the benchmark), NaN otherwise.
struct ServoCorrection {
  double observed_error_m = 0.0;
  double observed_error_rad = 0.0;
  int captures = 0;                 ///< frames taken for this correction (search included)
  bool head_searched = false;       ///< the tag was found only by the head search
  /// Seen from the target's head pose (ServoTarget::head_q), where the camera errors cancel.
  bool from_target_view = false;
  Eigen::Vector2d head_q = Eigen::Vector2d::Zero();  ///< the head encoders it was seen from
  double ik_s = 0.0;                ///< IK wall-clock
  double detect_s = 0.0;            ///< tag detection wall-clock
  double capture_s = 0.0;           ///< the robot's capture call (the simulator's rendering)
  int window_px = 0;                ///< pixels of the frame the tag was found in
  bool depth_refined = false;       ///< the tag's distance came from the depth image
  double overshoot_hand_m = 0.0;    ///< model-FK grasp displacement of the overshoot made
  int overshoot_joints = 0;         ///< joints that overshot in this correction's move
  int overshoot_dropped = 0;        ///< joints whose overshoot motion_valid made the servo drop
  int tag_id = -1;                  ///< the tag observed (ServoOptions::tag_id or more_tags); -1: none
  /// The move after this observation went to an IK answer that had not converged (within
  /// ServoOptions::ik_accept_m / _rad; its errors below).
  bool ik_partial = false;
  /// The move after this observation was a Jacobian step (ServoOptions::jacobian_steps): its
  /// largest joint turn (rad, believed outputs) and its grasp motion by the model's FK (the
  /// rotation-weighted norm, m; both after the bounds were applied).
  bool jacobian_step = false;
  double jacobian_joint_rad = 0.0;
  double jacobian_motion_m = 0.0;
  double ik_error_m = 0.0, ik_error_rad = 0.0;
  double true_error_m = std::numeric_limits<double>::quiet_NaN();
  double true_error_rad = std::numeric_limits<double>::quiet_NaN();
};

struct ServoResult {
  ServoStatus status = ServoStatus::kTagLost;
  /// One per observation; the last is the final observed error (no move after it when
  /// converged).
  std::vector<ServoCorrection> corrections;
  int moves = 0;                  ///< arm moves commanded (learned, settle and correction moves)
  /// Moves made from an observation of this target: the "corrections" (moves minus the
  /// learned and the settle move).
  int correction_moves = 0;
  /// No learned move and the arm not settled: the arm first moved to where it was, every joint
  /// arriving from its side (counted in moves, not in correction_moves).
  bool settle_move = false;
  /// Every joint's last move arrived from its approach_dir side (or did not move it since it
  /// did): the gears are where the last observation found them.
  bool settled = false;
  /// A learned correction (ServoState) existed: the arm first moved to IK(D^-1 X_WG*), before
  /// the first observation (counted in moves, not in corrections).
  bool learned_move = false;
  double learned_move_ik_s = 0.0;
  int overshoots_dropped = 0;     ///< joint overshoots dropped because motion_valid rejected them
  /// Observations that re-estimated the bands of joints the move before turned through their
  /// dead-band (a refused overshoot: the joint changed side by the believed band).
  int band_estimates = 0;
  int captures = 0;               ///< all frames
  int tag_lost_observations = 0;  ///< observations where the first view did not see the tag
  double compute_s = 0.0;         ///< IK + detection + FK: the servo's own computing, CPU s
  double capture_s = 0.0;         ///< waiting for frames (rendering in the simulator)
  double sim_motion_s = 0.0;      ///< arm/head motion time on the back-end's clock
  Eigen::VectorXd q_final;        ///< arm motor targets at the end (model chain order)
  /// The servo's belief of the gears at the end (model chain order): each joint's side (+1 / -1;
  /// a joint whose overshoot was refused may have changed side, so this is not always
  /// ServoTarget::approach_dir) and its believed output, rad (the motor minus side x half the
  /// band, the band as the servo last estimated it). A motion after the servo that should keep
  /// the learned correction plans from out_final and keeps every joint moving toward dir_final.
  Eigen::VectorXd dir_final;
  Eigen::VectorXd out_final;
  std::string message;            ///< for kIkFailed / kTagLost: what happened
};

/// Head angles [yaw, pitch] (rad) that put the model's point p_W on the optical axis of the
/// model's camera (Gauss-Newton on the 2-joint head chain), and whether a limit stopped it.
struct HeadAim {
  Eigen::Vector2d head_q = Eigen::Vector2d::Zero();
  bool at_limit = false;
};
HeadAim PointHeadAt(const ik::RobotModel& model, const Eigen::Vector3d& p_W,
                    const std::string& camera_link = "rgbd_optical_frame");

/// The target in the model's base frame from a camera measurement X_CG at head encoders head_q.
ServoTarget ServoTargetFromCamera(const ik::RobotModel& model, const Eigen::Vector2d& head_q,
                                  const Eigen::Isometry3d& X_CG,
                                  const std::string& camera_link = "rgbd_optical_frame");

/// The place a camera-measured target really is (see SERVO ERROR at the top):
/// X_WC_true_h0 X_WC_model_h0^-1 X_WG_target, with X_WC_model_h0 the model's and X_WC_true_h0
/// the world's camera pose at the head encoders h0 the target was measured from.
Eigen::Isometry3d TrueTargetPose(const Eigen::Isometry3d& X_WG_target,
                                 const Eigen::Isometry3d& X_WC_model_h0,
                                 const Eigen::Isometry3d& X_WC_true_h0);

/// What the servo does with the IK's answer `r` for an aim, solved from `seed` (the believed
/// joint outputs; ServoOptions::ik_accept_m / ik_accept_rad are accept_m / accept_rad).
enum class IkAnswerUse {
  kMove = 0,         ///< converged: the arm moves there
  /// Not converged (the aim just outside the model's reach, e.g. at a joint limit), but within
  /// accept_m AND accept_rad of the aim and some joint more than 1e-6 rad from the seed: the arm
  /// moves there (ServoCorrection::ik_partial) and the next observation sees where it got.
  kMovePartial = 1,
  kRefuseFar = 2,    ///< not converged and beyond accept_m or accept_rad (or kInvalidInput, kUnreachable): kIkFailed
  kRefuseStill = 3,  ///< within them, but no joint would move more than 1e-6 rad: kIkFailed (no progress)
};
IkAnswerUse UseOfIkAnswer(const ik::IkResult& r, const Eigen::VectorXd& seed, double accept_m,
                          double accept_rad);

/// What RefineTagPoseWithDepth did.
struct TagDepthRefinement {
  bool refined = false;      ///< the pose came from the depth's plane and the corners
  bool normal_used = false;  ///< the orientation is the depth plane's (== refined)
  int pixels = 0;            ///< valid depth pixels in the plane's fit
  double plane_rms_m = 0;    ///< the depth's RMS about the plane, m
  double side_m = 0;         ///< the corners' square on the plane: its mean side, m
};
/// ServoOptions::use_depth: the tag's pose from its detected corners and the depth image
/// `depth_m` (CV_32FC1, metres, 0 missing; the frame of intrinsics K). A least-squares plane of
/// 1/z (affine in the pixel on a plane) over the pixels inside the detected square shrunk by
/// 0.9 about its centre (at least half of them valid and 30; fitted again without those beyond
/// 3 RMS and 2 mm) gives the tag's z (the plate's normal, away from the camera) and, on the ray
/// of the square's centre (the diagonals' crossing), its position; the corners' rays met with
/// that plane give the turn about z (the tag's square fitted to them). PnP's pose in *X_CT is
/// used only to name the in-plane axes before the fit, and is kept as it is when the depth has
/// too few pixels or its plane puts the corners on a square more than 10 % off the tag's size.
/// The depth's plane instead of PnP's tilt: four corners of a 7 cm tag at 0.6 m constrain its
/// tilt to about 0.02 rad (README, perception), thousands of depth pixels to a few mrad.
TagDepthRefinement RefineTagPoseWithDepth(const perception::TagDetection& d, const cv::Mat& depth_m,
                                          const perception::Intrinsics& K, Eigen::Isometry3d* X_CT);

/// Translation (m) and rotation angle (rad, [0, pi]) between two poses in one frame.
struct PoseError {
  double m = 0.0;
  double rad = 0.0;
};
PoseError ServoErrorOf(const Eigen::Isometry3d& X_WG_true, const Eigen::Isometry3d& X_WG_target_true);

class VisualServo {
 public:
  /// @throws ik::ModelError for an unknown link; BackendError naming the field for an option
  ///         out of range, a tag link not rigid with the grasp link, a tag id given twice, or arm motors that are not
  ///         the grasp chain's joints (the motors may include more, e.g. the fingers).
  VisualServo(const ik::RobotModel& model, ServoOptions options = {});
  ~VisualServo();
  VisualServo(VisualServo&&) noexcept;
  VisualServo& operator=(VisualServo&&) noexcept;

  /// Servos the arm of `robot` to `target`, updating `state` (its learned correction) when it
  /// converges. The arm must be at rest. @throws BackendError for a non-finite target.
  ServoResult Run(RobotIo* robot, const ServoTarget& target, ServoState* state);

  /// The model's fixed transform from the tag frame (tag_link) to the grasp frame.
  const Eigen::Isometry3d& X_TG() const;
  /// The same for the tag `tag_id` (tag_id or one of more_tags). @throws BackendError otherwise.
  const Eigen::Isometry3d& X_TG(int tag_id) const;
  const ServoOptions& options() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace shelly::executor
