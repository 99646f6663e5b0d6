// Kinematic self-calibration from the hand's tags: the controller moves the arm through poses,
// the head camera (at known head encoders) measures the hand's AprilTag plates, and small 6-D
// corrections of the model's joint origins are fitted to those measurements by
// Levenberg-Marquardt with a Gaussian prior on the corrections (maximum a posteriori). The
// calibrated model then predicts where the camera sees the hand. Eigen and the ik module only
// (the URDF is rewritten by SetJointOrigins, simulated_shelly.h).
//
// PARAMETERS: one correction c_j = [t_j (m); w_j (rad)] per calibrated joint j (by default the
// 18 joint origins PerturbUrdf perturbs: the arm's 7, the hand's 2, the head chain's 9), applied
// on the right of the model's origin:
//   X_PJ'(c_j) = X_PJ * Translation(t_j) * AngleAxis(|w_j|, w_j / |w_j|),
// i.e. expressed in the joint frame J, before the joint's motion.
//
// OBSERVATIONS: arm encoders, head encoders, a tag id, the measured pose X_CT of the tag in the
// camera's optical frame, a weight. Predicted: X_CT(c) = X_RC(c, head)^-1 X_RT(c, arm), both by
// FK of the corrected model from its root (every other joint at the model's home).
//
// RESIDUAL of an observation (6-D, in the camera frame):
//   r = sqrt(weight) [ (p_meas - p_pred) / obs_sigma_t_m ; log(R_pred^T R_meas) / obs_sigma_r_rad ]
// (log: the rotation vector, angle in [0, pi)); the PRIOR adds c_j's translation / prior_sigma_t_m
// and rotation / prior_sigma_r_rad. Levenberg-Marquardt (Marquardt's diagonal scaling, the
// Jacobian by central differences) minimises the sum of squares from c = 0.
//
// WHAT IS NOT OBSERVABLE (the prior keeps it at 0, or splits it evenly between equivalent
// parameters; none of it changes a prediction of X_CT):
//  - base_link's own pose: only the camera-vs-hand relative pose is seen, so one rigid motion of
//    both chains' roots (the arm's first origin rightShoulder1 and the head's first
//    base_body_to_head_base_pre, moved together) changes no observation: the calibrated model's
//    base-frame poses (e.g. X_WC alone) are not claimed to be the world's;
//  - joints on neither the camera's path nor a tag's: the hand-mesh origins
//    rightWrist2_link_to_ThandMesh2_pre and ThandMesh2_pre_to_grabPositionHandR (their
//    corrections stay exactly 0: calibration_test checks it). grasp_frame hangs off
//    rightWrist2_link beside the tags, so the grasp frame is seen through them;
//  - the part of a revolute joint's correction that commutes with its motion (translation
//    along the axis, rotation about it) is the same as a correction of the next origin on the
//    path, and consecutive fixed origins (the head's) are seen only as their product.
#pragma once

#include <Eigen/Geometry>
#include <map>
#include <string>
#include <vector>

#include "shelly/ik/robot_model.h"

namespace shelly::executor {

/// The right arm's joints in the grasp chain's order (rightShoulder1 .. rightWrist2).
std::vector<std::string> DefaultCalibrationArmJoints();

struct CalibrationObservation {
  Eigen::VectorXd q_arm;  ///< arm encoders, rad, in CalibrationOptions::arm_joints order
  Eigen::Vector2d q_head = Eigen::Vector2d::Zero();  ///< head encoders [yaw, pitch], rad
  int tag_id = 25;  ///< a key of CalibrationOptions::tag_links
  /// The measured pose of the tag frame in the camera's optical frame (m).
  Eigen::Isometry3d X_CT = Eigen::Isometry3d::Identity();
  double weight = 1.0;  ///< > 0, finite: scales the observation's squared residual
};

struct CalibrationOptions {
  /// The joints whose origins are corrected (default: DefaultPerturbedJoints(), the ones
  /// PerturbUrdf perturbs). Each a joint of the model, at most once.
  std::vector<std::string> joints;
  std::vector<std::string> arm_joints = DefaultCalibrationArmJoints();
  std::vector<std::string> head_joints = {"head_yaw_joint", "head_pitch_joint"};
  std::string camera_link = "rgbd_optical_frame";
  /// The hand's tags: id -> the model's tag frame link (perception's convention).
  std::map<int, std::string> tag_links = {{25, "hand_tag"}, {26, "hand_tag2"}};
  /// The prior: the expected manufacturing error of each origin, per correction component
  /// (> 0, finite). Default: the sigma, 50 mm / 0.26 rad.
  double prior_sigma_t_m = 0.05;
  double prior_sigma_r_rad = 0.26;
  /// The measurements' noise per component (> 0, finite): the tag pose from corners and depth.
  double obs_sigma_t_m = 0.001;
  double obs_sigma_r_rad = 0.01;
  int max_iterations = 200;  ///< >= 1: LM iterations (each one Jacobian)
  /// Fewer observations than this: kTooFewObservations, nothing fitted (>= 1).
  int min_observations = 6;
  /// Converged when an accepted step lowers the cost by less than this fraction of it, or no
  /// damping finds a lower cost (> 0).
  double relative_tolerance = 1e-10;
  double jacobian_step = 1e-6;  ///< central-difference step, m or rad (> 0)
};

enum class CalibrationStatus {
  kConverged = 0,
  kMaxIterations = 1,       ///< max_iterations made; the corrections are the last accepted
  kTooFewObservations = 2,  ///< fewer than min_observations: corrections all zero
};
const char* ToString(CalibrationStatus status);

struct CalibrationResult {
  CalibrationStatus status = CalibrationStatus::kTooFewObservations;
  std::vector<std::string> joints;  ///< the corrected joints, in options order
  /// Per joint: [t (m); w (rad)] (see the top of the file).
  std::vector<Eigen::Matrix<double, 6, 1>> corrections;
  /// Per joint: the corrected origin X_PJ' (the model's X_PJ times the correction).
  std::vector<Eigen::Isometry3d> X_PJ;
  int iterations = 0;
  int observations = 0;
  /// Unweighted residuals over the observations, before (c = 0: the model) and after the fit:
  /// RMS of |p_meas - p_pred| (m) and of the rotation angle (rad).
  double rms_before_m = 0, rms_before_rad = 0, rms_after_m = 0, rms_after_rad = 0;
  /// The objective (weighted squared residuals plus the prior), before and after.
  double cost_before = 0, cost_after = 0;
  std::string message;
};

/// The calibration problem over `model`: FK with corrected origins, the fit.
class KinematicCalibrator {
 public:
  /// @throws ik::ModelError for an unknown joint or link; std::invalid_argument naming the
  ///         field for an option out of range, a joint listed twice, or a tag link / camera
  ///         link / arm or head joint not in the model.
  KinematicCalibrator(const ik::RobotModel& model, CalibrationOptions options = {});

  const CalibrationOptions& options() const { return options_; }
  int num_parameters() const { return 6 * static_cast<int>(options_.joints.size()); }

  /// Fits the corrections to the observations (see the top of the file). `c0` (size
  /// num_parameters(), or empty: 0) is where the iterations start (a previous fit's corrections,
  /// stacked as PredictTagInCamera's c); the "before" figures are the model's (c = 0) either way.
  /// @throws std::invalid_argument naming the observation for a q_arm of the wrong size, a
  ///         non-finite value, an unknown tag id or a weight not > 0; for a c0 of another size
  ///         or not finite.
  CalibrationResult Fit(const std::vector<CalibrationObservation>& observations,
                        const Eigen::VectorXd& c0 = Eigen::VectorXd()) const;

  /// The predicted tag pose in the camera frame with corrections `c` (size num_parameters(),
  /// joint by joint [t; w]; empty: none), at arm/head encoders q_arm / q_head.
  Eigen::Isometry3d PredictTagInCamera(const Eigen::VectorXd& c, const Eigen::VectorXd& q_arm,
                                       const Eigen::Vector2d& q_head, int tag_id) const;
  /// The same for any link of the model (e.g. grasp_frame) in the camera frame.
  Eigen::Isometry3d PredictLinkInCamera(const Eigen::VectorXd& c, const Eigen::VectorXd& q_arm,
                                        const Eigen::Vector2d& q_head, const std::string& link) const;

 private:
  struct Step {
    int joint = -1;       // model joint index
    int correction = -1;  // index into options_.joints, -1: not corrected
  };
  std::vector<Step> PathTo(int link) const;
  Eigen::Isometry3d Fk(const std::vector<Step>& path, const Eigen::VectorXd& c,
                       const Eigen::VectorXd& q) const;
  Eigen::VectorXd FullQ(const Eigen::VectorXd& q_arm, const Eigen::Vector2d& q_head) const;

  ik::RobotModel model_;
  CalibrationOptions options_;
  std::vector<int> arm_q_, head_q_;
  std::vector<Step> camera_path_;
  std::map<int, std::vector<Step>> tag_paths_;
};

/// The model's URDF text with the calibrated joints' origins replaced by result.X_PJ
/// (SetJointOrigins). @throws BackendError as SetJointOrigins.
std::string CalibratedUrdf(const std::string& model_urdf_xml, const CalibrationResult& result,
                           const std::string& source_name = "URDF");

}  // namespace shelly::executor
