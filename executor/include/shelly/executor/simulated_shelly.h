// The simulated Shelly: motors that move at bounded speed, gears with backlash, and a WORLD
// robot (its own URDF, possibly a seeded perturbation of the controller's model) whose links
// are where the outputs put them. Encoders read the motors; only tests and the simulator's
// renderer may read the truth (TrueConfiguration, TrueLinkPose).
//
// Motor model: each motor moves at a constant speed (the commanded maximum speed, never above
// the URDF velocity limit) straight to its target and stops there; acceleration is not
// modelled. Backlash: a dead-band of width b between motor m and output o: the output stays
// put while |m - o| <= b/2 and is dragged along at m -/+ b/2 otherwise, so approaching a
// position from below leaves o = m - b/2 and from above o = m + b/2 (they differ by b). At
// construction the output equals the motor. The URDF limits bound the motors (the commands);
// an output may pass a limit by up to b/2, as a geared joint with play does.
#pragma once

#include <Eigen/Geometry>
#include <cstdint>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "shelly/executor/arm_backend.h"
#include "shelly/ik/robot_model.h"

namespace shelly::executor {

/// Backlash of the Faulhaber gear motors (joints 1-5), rad: the width of the dead-band. Chosen
/// so that the play of rightShoulder2 alone moves the elbow (the rightElbow joint frame) by
/// 1.5 cm at home, the thesis's figure (section 4.2; computed with FK in the tests: 14.98 mm).
constexpr double kFaulhaberBacklashRad = 0.059;
/// Backlash of the Dynamixel RX-64 servos (wrist, fingers), rad: an assumption (0.25 deg); the
/// thesis gives no figure for them.
constexpr double kDynamixelBacklashRad = 0.0044;

/// The motors of the simulated arm: the right arm's seven joints, then the two fingers.
std::vector<std::string> DefaultMotorJoints();
/// Default backlash per motor joint: Faulhaber for rightShoulder1..rightForeArm, Dynamixel for
/// the wrists and fingers.
std::map<std::string, double> DefaultBacklash();
/// The head's motors (pan, tilt): head_yaw_joint, head_pitch_joint, in that order.
std::vector<std::string> DefaultHeadJoints();

struct SimulatedShellyOptions {
  std::vector<std::string> motor_joints = DefaultMotorJoints();
  /// Dead-band width per joint, rad (>= 0, finite); joints not listed have none.
  std::map<std::string, double> backlash_rad = DefaultBacklash();
  /// Starting configuration of the world model (size num_positions()); empty: its home.
  Eigen::VectorXd initial_q;
  /// The head's motors, a second group beside the arm's (SetHeadPositions, HeadStates): same
  /// motor model (constant speed up to the URDF velocity limit, dead-band). Empty: no head.
  std::vector<std::string> head_joints = DefaultHeadJoints();
  /// Dead-band width per head joint, rad (>= 0, finite); none by default (the thesis gives no
  /// figure for the head's servos; an assumption).
  std::map<std::string, double> head_backlash_rad;
};

class SimulatedShelly : public ArmBackend {
 public:
  /// @throws BackendError for an unknown or non-revolute motor joint, a negative or non-finite
  ///         backlash or one for a joint that is not a motor, an initial_q of the wrong size or
  ///         outside the limits, a velocity limit that is not > 0.
  SimulatedShelly(ik::RobotModel world, SimulatedShellyOptions options = {});

  const std::vector<MotorParams>& motors() const override { return params_; }
  void SetPositions(const Eigen::VectorXd& targets_rad,
                    const Eigen::VectorXd& max_speeds_rad_s) override;
  void States(std::vector<MotorState>* states) const override;
  void Advance(double dt_s) override;
  double time_s() const override { return time_s_; }

  /// The world robot (for the renderer and tests only).
  const ik::RobotModel& world_model() const { return world_; }
  /// Configuration of the world robot: the outputs of the motors behind their backlash, the
  /// other joints where they started. Size world_model().num_positions().
  const Eigen::VectorXd& TrueConfiguration() const { return q_true_; }
  /// Pose of a link of the world robot in its root frame at TrueConfiguration().
  /// @throws ik::ModelError for an unknown link.
  Eigen::Isometry3d TrueLinkPose(const std::string& link) const;
  /// Output of motor i behind its backlash.
  double output_rad(int i) const { return q_true_[q_index_[i]]; }

  // ---- The head's motors (the same motor model; not part of the ArmBackend interface) ----
  const std::vector<MotorParams>& head_motors() const { return head_.params; }
  int num_head_motors() const { return static_cast<int>(head_.params.size()); }
  /// Each head motor moves towards its target at up to its speed (order: head_motors()).
  /// @throws BackendError as SetPositions (naming the joint); nothing is sent then.
  void SetHeadPositions(const Eigen::VectorXd& targets_rad, const Eigen::VectorXd& max_speeds_rad_s);
  /// States of the head motors (encoders read the motors).
  void HeadStates(std::vector<MotorState>* states) const;
  /// Output of head motor i behind its backlash (truth: for tests and the renderer only).
  double head_output_rad(int i) const { return q_true_[head_.q_index[i]]; }

 protected:
  Eigen::VectorXd EncoderPositions() const override { return motor_; }

 private:
  // One group of motors: the head's (the arm's are the members below, kept as they were).
  struct MotorGroup {
    std::vector<MotorParams> params;
    std::vector<int> q_index;  // motor -> world configuration index
    Eigen::VectorXd band, motor, target, speed, velocity;
  };
  ik::RobotModel world_;
  std::vector<MotorParams> params_;
  std::vector<int> q_index_;  // motor -> world configuration index
  Eigen::VectorXd band_, motor_, target_, speed_, velocity_;
  MotorGroup head_;
  Eigen::VectorXd q_true_;
  double time_s_ = 0.0;
  mutable std::vector<Eigen::Isometry3d> X_RL_;
};

// ---- The perturbed world robot ----------------------------------------------------------

/// Truncation of the perturbation's Gaussian: draws beyond this many sigmas are rejected and
/// drawn again (so no component is ever off by more than 2 sigma).
constexpr double kPerturbationTruncationSigmas = 2.0;

/// The transforms the thesis perturbed: the right arm's joints, the hand mesh and hand tip,
/// the head's transforms down to the camera (not the fixed optical-frame rotation).
///
/// WHAT SIGMA PERTURBS (the issue's "--sigma-t metres and --sigma-r radians on each arm
/// transform, the hand mesh, the head transforms", read literally): each of these 18 joint
/// origins on its own, every xyz component with sigma_t and every rpy angle with sigma_r, so
/// sigma is NOT the error of the hand or of the camera. A rotation error is carried by the
/// lever arm of everything below it (rightShoulder1's origin is 1.19 m above base_link, the
/// head's 1.225 m), and 9 transforms add up on each chain. Measured with `shelly world
/// --redraw --json` (grasp_frame and rgbd_optical_frame at home, world vs model):
///   3 mm / 0.01 rad (the default task's), seeds 1-10: grasp frame median 20 mm / 0.043 rad
///     (10-29 mm), camera 31 mm / 0.049 rad (15-52 mm, up to 3.9 deg); no draw refused;
///   50 mm / 0.26 rad (the issue's), seeds 1-51: grasp frame median 393 mm / 1.03 rad
///     (10-90 %: 187-630 mm, 0.47-1.50 rad), camera 511 mm / 1.12 rad (262-911 mm,
///     0.58-1.56 rad: the camera frame turned by 33-89 deg); 65 % of
///     the draws (98 of 150) had the arm inside the chest screen, the torso, its own links
///     or the table at home and were redrawn (DrawWorldRobot, sim_world.h).
/// So at the sigma in this reading the world robot is another robot, not a
/// miscalibrated Shelly: its camera mostly does not see the table the model points it at.
///
/// SigmaReading::kEndFrames (below) reads sigma as the end frames' RMS error at home instead.
/// Its scales (SolveEndFrameSigma; tested against independent draws): per-transform rpy sigma
/// 0.247 x sigma_r on the arm, 0.218 x sigma_r on the head (7 and 9 transforms on their end
/// frames' paths). A rotation spread that way moves the end frames through the lever arms, by
/// 0.348 m (grasp frame) and 0.496 m (camera: the head's first transform turns about the
/// floor, 1.2 m below it) RMS per radian of RMS end rotation; so sigma_t must be at least
/// 0.496 sigma_r: the 50 mm / 0.26 rad is no end-frame error of this robot (it needs
/// sigma_t >= 0.129 m at 0.26 rad, or sigma_r <= 0.1007 rad at 50 mm) and is refused.
std::vector<std::string> DefaultPerturbedJoints();

/// What sigma_t_m / sigma_r_rad of a perturbation are the sigma OF. Nothing is redefined: the
/// literal reading stays the default, and the other is asked for by name.
enum class SigmaReading {
  /// "transforms" (the default; the issue read literally): sigma on each listed joint origin,
  /// per xyz axis and per rpy angle. The end frames' errors are much larger (see above).
  kPerTransform,
  /// "end-frames": each CHAIN's per-transform sigmas are scaled (one factor for xyz, one for
  /// rpy, per chain) so that its END frame's error at home has the stated sigma: the ROOT MEAN
  /// SQUARE of the translation norm |p_world - p_model| is sigma_t_m, and the RMS of the
  /// rotation angle (angle of R_model^T R_world) is sigma_r_rad, over the truncated Gaussian's
  /// draws (SolveEndFrameSigma). The chains are PerturbationOptions::end_frames (the grasp
  /// frame for the arm, the camera's optical frame for the head).
  kEndFrames,
};
/// "transforms" or "end-frames" (the words of --sigma-at and the task file).
const char* ToString(SigmaReading reading);
/// The reading named `word` ("transforms", "end-frames"); false for another word.
bool ParseSigmaReading(const std::string& word, SigmaReading* reading);

struct PerturbationOptions {
  double sigma_t_m = 0.0;    ///< per axis of each joint origin's xyz, metres (>= 0); see sigma_at
  double sigma_r_rad = 0.0;  ///< per angle of each joint origin's rpy, radians (>= 0); see sigma_at
  std::uint64_t seed = 1;
  std::vector<std::string> joints = DefaultPerturbedJoints();
  /// What the two sigmas are the sigma of (default: each transform's, the literal reading).
  SigmaReading sigma_at = SigmaReading::kPerTransform;
  /// kEndFrames: the chains' end frames (links of the URDF). Each listed joint belongs to the
  /// end frame whose root path shares the deepest link with the joint's child link (the
  /// hand's ThandMesh2_pre and grabPositionHandR go with the grasp frame: they share
  /// rightWrist2_link, though they do not move it).
  std::vector<std::string> end_frames = {"grasp_frame", "rgbd_optical_frame"};
  /// Non-empty: every relative <mesh filename> is rewritten as MESH_BASE_DIR/filename, so the
  /// world URDF can be saved in another folder (its meshes stay where they are). Empty: mesh
  /// filenames are left as they are.
  std::string mesh_base_dir;
};

/// One chain of the end-frame reading (SolveEndFrameSigma).
struct EndFrameChain {
  std::string end_link;             ///< the chain's end frame
  std::vector<std::string> joints;  ///< the listed joints scaled with it, in list order
  int moving_joints = 0;            ///< of them, those on the end link's root path
  /// The per-transform sigmas of this chain are scale_t x sigma_t_m and scale_r x sigma_r_rad.
  double scale_t = 0, scale_r = 0;
  /// The end frame's error at home over the solver's draws, with these scales: RMS (the
  /// stated sigmas, to the solver's precision) and median of the translation norm (m) and of
  /// the rotation angle (rad).
  double rms_t_m = 0, rms_r_rad = 0, median_t_m = 0, median_r_rad = 0;
  /// The translation RMS the rotations alone give (scale_t = 0): the least sigma_t_m this
  /// sigma_r_rad allows (their lever arms), m.
  double rotation_only_rms_t_m = 0;
};

/// The draws SolveEndFrameSigma averages over (fixed: the scales are deterministic).
constexpr int kEndFrameSamples = 4000;
constexpr std::uint64_t kEndFrameSeed = 0x5EED5C41E;

struct EndFrameSigma {
  std::vector<EndFrameChain> chains;  ///< in PerturbationOptions::end_frames order
  int samples = kEndFrameSamples;
  std::uint64_t seed = kEndFrameSeed;
};

/// The scales of the end-frame reading for `options` (its sigmas, joints, end_frames; its seed
/// and sigma_at are not used), computed deterministically: kEndFrameSamples seeded draws of
/// the truncated Gaussian (the same per-transform distribution PerturbUrdf draws, rpy angles
/// added to the URDF's), each chain's end frame by FK at the URDF's home. The rotation scale
/// is found first (the end rotation does not depend on the translations; bisection-secant to a
/// relative 1e-10), then the translation scale exactly (the end position is affine in it).
/// @throws BackendError for a negative or non-finite sigma, an end link absent from the URDF,
///         a listed joint absent or in no chain (or equally deep in two), and when the stated
///         sigma_t_m is below what the rotations alone give (naming the chain, that least
///         sigma_t and the sigma_r that would fit sigma_t): that pair cannot be an end-frame
///         error of this robot with one rotation factor per chain.
EndFrameSigma SolveEndFrameSigma(const std::string& urdf_xml, const PerturbationOptions& options,
                                 const std::string& source_name = "URDF");

struct PerturbationResult {
  std::string urdf;  ///< the world robot's URDF: the input with the listed <origin>s rewritten
  /// Per perturbed joint, in options order: the offsets added, [dx dy dz droll dpitch dyaw].
  std::vector<Eigen::Matrix<double, 6, 1>> offsets;
  /// Per perturbed joint, in options order: the sigmas drawn with (m, rad): the options'
  /// sigmas for kPerTransform, times the joint's chain scales for kEndFrames.
  std::vector<double> joint_sigma_t_m, joint_sigma_r_rad;
  /// kEndFrames: the solved chains (empty chains for kPerTransform).
  EndFrameSigma end_frames;
};

/// Seeded perturbation of a URDF's joint origins with a truncated Gaussian
/// (kPerturbationTruncationSigmas): the same seed gives the same URDF, sigma = 0 the input's
/// kinematics exactly (the origins are rewritten with 17 significant digits). A joint with no
/// <origin> gets one. Everything outside the listed joints' <origin> tags is left as it is.
/// Both readings draw the same standard normals from a seed: the end-frame offsets of a joint
/// are its per-transform offsets times its chain's scales.
/// @throws BackendError for a negative or non-finite sigma, or a listed joint absent from the
///         URDF (naming it and `source_name`), or a malformed <origin> (naming the joint);
///         for kEndFrames also as SolveEndFrameSigma.
PerturbationResult PerturbUrdf(const std::string& urdf_xml, const PerturbationOptions& options,
                               const std::string& source_name = "URDF");

/// The URDF text with each named joint's <origin> replaced by the pose X_PJ (xyz and URDF rpy,
/// fixed axes x-y-z, written with 17 significant digits; a joint with no <origin> gets one);
/// everything else left as it is. Used by the kinematic calibration (calibration.h).
/// @throws BackendError naming `source_name` for a joint absent from the URDF or a malformed
///         <origin>.
std::string SetJointOrigins(const std::string& urdf_xml,
                            const std::vector<std::pair<std::string, Eigen::Isometry3d>>& origins,
                            const std::string& source_name = "URDF");

}  // namespace shelly::executor
