// Straight tool-axis moves by stepped IK with continuity checks; see the header.
#include "shelly/planning/cartesian.h"

#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <iomanip>
#include <sstream>

#include "shelly/collision/collision_checker.h"

namespace shelly::planning {

namespace {

constexpr double kMaxDistanceM = 10.0;
constexpr int kMaxSteps = 100000;

std::string Num(double v) {
  std::ostringstream os;
  os << std::setprecision(6) << v;
  return os.str();
}

// The joints of q at or past a limit, named and comma-separated (empty when none); the first one
// becomes result's failed joint unless one is already set. Shared by the Cartesian moves' IK
// failure messages.
std::string JointsAtLimits(const ik::KinematicChain& chain, const Eigen::VectorXd& q,
                           CartesianResult* result) {
  std::string at_bound;
  for (int i = 0; i < chain.num_joints(); ++i) {
    if (q[i] <= chain.lower_limits()[i] || q[i] >= chain.upper_limits()[i]) {
      if (result->failed_joint < 0) {
        result->failed_joint = i;
        result->failed_joint_name = chain.joint_names()[i];
      }
      at_bound += (at_bound.empty() ? "" : ", ") + chain.joint_names()[i];
    }
  }
  return at_bound;
}

// The motion q_from -> q_to checked at step_m: empty when free, otherwise the failure's reason
// naming the first colliding pair and where along the motion it is.
std::string MotionCollision(const collision::CollisionChecker& checker,
                            collision::CollisionChecker::Context* context,
                            const Eigen::VectorXd& q_from, const Eigen::VectorXd& q_to,
                            double step_m) {
  const collision::MotionResult motion = checker.CheckMotion(q_from, q_to, step_m, context);
  if (motion.valid) return {};
  return "collision between '" + checker.body_name(motion.collision.first.body_a, *context) +
         "' and '" + checker.body_name(motion.collision.first.body_b, *context) +
         "' at fraction " + Num(motion.t_first_collision);
}

// The arguments' checks shared by the moves: empty when valid, else what is wrong.
std::string CheckMoveInput(const ik::KinematicChain& chain, const Eigen::VectorXd& q_start,
                           double distance_m, double step_m, double max_joint_jump_rad,
                           const collision::CollisionChecker* checker,
                           const CartesianOptions& options, double* steps_out) {
  const int n = chain.num_joints();
  if (q_start.size() != n) {
    return std::string("q_start: size " + std::to_string(q_start.size()) + ", the chain has " +
                   std::to_string(n) + " joints");
  }
  for (int i = 0; i < n; ++i) {
    if (!std::isfinite(q_start[i])) {
      return std::string("q_start: joint '" + chain.joint_names()[i] + "' is " + Num(q_start[i]));
    }
    if (q_start[i] < chain.lower_limits()[i] || q_start[i] > chain.upper_limits()[i]) {
      return std::string("q_start: joint '" + chain.joint_names()[i] + "' = " + Num(q_start[i]) +
                     " is outside its limits [" + Num(chain.lower_limits()[i]) + ", " +
                     Num(chain.upper_limits()[i]) + "]");
    }
  }
  if (!(std::isfinite(distance_m) && std::abs(distance_m) <= kMaxDistanceM)) {
    return std::string("distance_m = " + Num(distance_m) + ": must be finite, |distance| <= 10 m");
  }
  if (!(std::isfinite(step_m) && step_m > 0.0)) {
    return std::string("step_m = " + Num(step_m) + ": must be finite and > 0");
  }
  if (!(std::isfinite(max_joint_jump_rad) && max_joint_jump_rad > 0.0)) {
    return std::string("max_joint_jump_rad = " + Num(max_joint_jump_rad) + ": must be finite and > 0");
  }
  if (!(std::isfinite(options.max_line_deviation_m) && options.max_line_deviation_m > 0.0)) {
    return std::string("options.max_line_deviation_m = " + Num(options.max_line_deviation_m) +
                   ": must be finite and > 0");
  }
  if (!(std::isfinite(options.max_rotation_deviation_rad) &&
        options.max_rotation_deviation_rad > 0.0)) {
    return std::string("options.max_rotation_deviation_rad = " +
                   Num(options.max_rotation_deviation_rad) + ": must be finite and > 0");
  }
  if (options.line_checks_per_step < 0 || options.line_checks_per_step > 1000) {
    return std::string("options.line_checks_per_step = " +
                   std::to_string(options.line_checks_per_step) + ": must be in [0, 1000]");
  }
  if (!(std::isfinite(options.collision_step_m) && options.collision_step_m > 0.0)) {
    return std::string("options.collision_step_m = " + Num(options.collision_step_m) +
                   ": must be finite and > 0");
  }
  const double steps_real = std::ceil(std::abs(distance_m) / step_m);
  if (steps_real > kMaxSteps) {
    return std::string("step_m = " + Num(step_m) + ": " + Num(steps_real) +
                   " steps for the distance (at most 100000)");
  }
  if (checker) {
    const ik::KinematicChain& cc = checker->chain();
    if (cc.root_link() != chain.root_link() || cc.tip_link() != chain.tip_link() ||
        cc.joint_names() != chain.joint_names()) {
      return std::string("checker: its chain '" + cc.root_link() + "' -> '" + cc.tip_link() +
                     "' is not the move's chain '" + chain.root_link() + "' -> '" +
                     chain.tip_link() + "'");
    }
  }
  *steps_out = steps_real;
  return "";
}

}  // namespace

const char* ToString(CartesianStatus status) {
  switch (status) {
    case CartesianStatus::kOk:
      return "ok";
    case CartesianStatus::kInvalidInput:
      return "invalid_input";
    case CartesianStatus::kIkFailed:
      return "ik_failed";
    case CartesianStatus::kJointJump:
      return "joint_jump";
    case CartesianStatus::kOffLine:
      return "off_line";
    case CartesianStatus::kCollision:
      return "collision";
  }
  return "unknown";
}

ik::IkOptions CartesianOptions::DefaultIkOptions() {
  ik::IkOptions o;
  o.tolerance_m = 1e-5;
  o.tolerance_rad = 1e-4;
  o.max_time_s = 0.0;
  o.max_iterations = 400;
  o.max_attempts = 4;
  o.random_seed = 0;
  return o;
}

CartesianResult PlanToolAxisMove(const ik::KinematicChain& chain, const Eigen::VectorXd& q_start,
                                 const Eigen::Vector3d& axis_T, double distance_m, double step_m,
                                 double max_joint_jump_rad,
                                 const collision::CollisionChecker* checker,
                                 const CartesianOptions& options) {
  CartesianResult result;
  auto invalid = [&](const std::string& message) {
    result.status = CartesianStatus::kInvalidInput;
    result.message = message;
    return result;
  };
  const int n = chain.num_joints();
  if (q_start.size() != n) {
    return invalid("q_start: size " + std::to_string(q_start.size()) + ", the chain has " +
                   std::to_string(n) + " joints");
  }
  for (int i = 0; i < n; ++i) {
    if (!std::isfinite(q_start[i])) {
      return invalid("q_start: joint '" + chain.joint_names()[i] + "' is " + Num(q_start[i]));
    }
    if (q_start[i] < chain.lower_limits()[i] || q_start[i] > chain.upper_limits()[i]) {
      return invalid("q_start: joint '" + chain.joint_names()[i] + "' = " + Num(q_start[i]) +
                     " is outside its limits [" + Num(chain.lower_limits()[i]) + ", " +
                     Num(chain.upper_limits()[i]) + "]");
    }
  }
  if (!axis_T.allFinite() || !(axis_T.norm() > 1e-12) || axis_T.norm() > ik::kMaxTargetNorm) {
    return invalid("axis_T: must be finite and not zero");
  }
  if (!(std::isfinite(distance_m) && std::abs(distance_m) <= kMaxDistanceM)) {
    return invalid("distance_m = " + Num(distance_m) + ": must be finite, |distance| <= 10 m");
  }
  if (!(std::isfinite(step_m) && step_m > 0.0)) {
    return invalid("step_m = " + Num(step_m) + ": must be finite and > 0");
  }
  if (!(std::isfinite(max_joint_jump_rad) && max_joint_jump_rad > 0.0)) {
    return invalid("max_joint_jump_rad = " + Num(max_joint_jump_rad) + ": must be finite and > 0");
  }
  if (!(std::isfinite(options.max_line_deviation_m) && options.max_line_deviation_m > 0.0)) {
    return invalid("options.max_line_deviation_m = " + Num(options.max_line_deviation_m) +
                   ": must be finite and > 0");
  }
  if (!(std::isfinite(options.max_rotation_deviation_rad) &&
        options.max_rotation_deviation_rad > 0.0)) {
    return invalid("options.max_rotation_deviation_rad = " +
                   Num(options.max_rotation_deviation_rad) + ": must be finite and > 0");
  }
  if (options.line_checks_per_step < 0 || options.line_checks_per_step > 1000) {
    return invalid("options.line_checks_per_step = " +
                   std::to_string(options.line_checks_per_step) + ": must be in [0, 1000]");
  }
  if (!(std::isfinite(options.collision_step_m) && options.collision_step_m > 0.0)) {
    return invalid("options.collision_step_m = " + Num(options.collision_step_m) +
                   ": must be finite and > 0");
  }
  const double steps_real = std::ceil(std::abs(distance_m) / step_m);
  if (steps_real > kMaxSteps) {
    return invalid("step_m = " + Num(step_m) + ": " + Num(steps_real) +
                   " steps for the distance (at most 100000)");
  }
  if (checker) {
    const ik::KinematicChain& cc = checker->chain();
    if (cc.root_link() != chain.root_link() || cc.tip_link() != chain.tip_link() ||
        cc.joint_names() != chain.joint_names()) {
      return invalid("checker: its chain '" + cc.root_link() + "' -> '" + cc.tip_link() +
                     "' is not the move's chain '" + chain.root_link() + "' -> '" +
                     chain.tip_link() + "'");
    }
  }
  const int steps = static_cast<int>(steps_real);
  result.steps = steps;
  result.waypoints.push_back(q_start);
  const Eigen::Isometry3d X_RT0 = chain.TipPose(q_start);
  const Eigen::Vector3d u_R = X_RT0.linear() * axis_T.normalized();
  const Eigen::Vector3d p0 = X_RT0.translation();

  ik::LmIkSolver solver(chain, options.ik);
  ik::ChainWorkspace ws = chain.MakeWorkspace();
  std::unique_ptr<collision::CollisionChecker::Context> context;
  if (checker) {
    context = std::make_unique<collision::CollisionChecker::Context>(checker->MakeContext());
  }
  // Deviation of configuration q's tool from the line and from the start orientation.
  auto deviation = [&](const Eigen::VectorXd& q, double* line_m, double* rot_rad) {
    chain.ForwardKinematics(q, &ws);
    const Eigen::Vector3d d = ws.X_RT.translation() - p0;
    *line_m = (d - d.dot(u_R) * u_R).norm();
    *rot_rad = Eigen::AngleAxisd(X_RT0.linear().transpose() * ws.X_RT.linear()).angle();
  };
  double d_k = 0.0;  // the current step's distance along the axis, m
  auto fail = [&](CartesianStatus status, int step, const std::string& why) {
    result.status = status;
    result.failed_step = step;
    result.message = "step " + std::to_string(step) + " of " + std::to_string(steps) + " (to " +
                     Num(d_k * 1e3) + " mm along the axis): " + why;
    return result;
  };
  Eigen::VectorXd q_mid(n);
  for (int k = 1; k <= steps; ++k) {
    d_k = (k == steps) ? distance_m : k * step_m * (distance_m < 0 ? -1.0 : 1.0);
    Eigen::Isometry3d X_target = X_RT0;
    X_target.translation() = p0 + d_k * u_R;
    const Eigen::VectorXd& q_prev = result.waypoints.back();
    const ik::IkResult ik = solver.Solve(ik::IkTarget::Pose6D(X_target), q_prev);
    if (ik.status == ik::IkStatus::kInvalidInput) {
      return fail(CartesianStatus::kIkFailed, k, "IK refused the target: " + ik.message);
    }
    if (!ik.converged()) {
      const std::string at_bound = JointsAtLimits(chain, ik.q, &result);
      std::string blame;
      if (at_bound.empty()) {
        // No joint at a limit: near a singularity. Blame the joint that the least-squares
        // (pseudo-inverse) step from the previous configuration to the target asks most of.
        ik::Matrix6Xd J(6, n);
        chain.ForwardKinematics(q_prev, &ws);
        chain.Jacobian(ws, &J);
        const ik::Vector6d e = ik::PoseError(ws.X_RT, X_target);
        Eigen::JacobiSVD<Eigen::MatrixXd> svd(J, Eigen::ComputeThinU | Eigen::ComputeThinV);
        const Eigen::VectorXd dq_ls = svd.solve(e);
        int worst = 0;
        dq_ls.cwiseAbs().maxCoeff(&worst);
        result.failed_joint = worst;
        result.failed_joint_name = chain.joint_names()[worst];
        result.failed_joint_change_rad = dq_ls[worst];
        blame = "no joint at a limit; the least-squares step asks joint '" +
                chain.joint_names()[worst] + "' for " + Num(dq_ls[worst]) +
                " rad (smallest singular value of the Jacobian " +
                Num(svd.singularValues()[svd.singularValues().size() - 1]) + ")";
      } else {
        blame = "joint(s) at a limit: " + at_bound;
      }
      return fail(CartesianStatus::kIkFailed, k,
                  std::string("no IK solution (") + ik::ToString(ik.status) + ", error " +
                      Num(ik.translation_error_m) + " m, " + Num(ik.rotation_error_rad) +
                      " rad); " + blame);
    }
    int worst = 0;
    const Eigen::VectorXd dq = ik.q - q_prev;
    dq.cwiseAbs().maxCoeff(&worst);
    if (std::abs(dq[worst]) > max_joint_jump_rad) {
      result.failed_joint = worst;
      result.failed_joint_name = chain.joint_names()[worst];
      result.failed_joint_change_rad = dq[worst];
      return fail(CartesianStatus::kJointJump, k,
                  "joint '" + chain.joint_names()[worst] + "' would jump " + Num(dq[worst]) +
                      " rad (more than max_joint_jump_rad = " + Num(max_joint_jump_rad) + ")");
    }
    for (int j = 0; j <= options.line_checks_per_step + 1; ++j) {
      if (j == 0) continue;  // the previous step's end, already checked
      const double f = static_cast<double>(j) / (options.line_checks_per_step + 1);
      q_mid = q_prev + f * dq;
      double line_m = 0.0, rot_rad = 0.0;
      deviation(q_mid, &line_m, &rot_rad);
      result.max_line_deviation_m = std::max(result.max_line_deviation_m, line_m);
      result.max_rotation_deviation_rad = std::max(result.max_rotation_deviation_rad, rot_rad);
      if (!(line_m <= options.max_line_deviation_m) ||
          !(rot_rad <= options.max_rotation_deviation_rad)) {
        return fail(CartesianStatus::kOffLine, k,
                    "the joint-space step leaves the line by " + Num(line_m) + " m and turns " +
                        "the tool by " + Num(rot_rad) + " rad at fraction " + Num(f) + " (limits " +
                        Num(options.max_line_deviation_m) + " m, " +
                        Num(options.max_rotation_deviation_rad) + " rad)");
      }
    }
    if (checker) {
      const std::string hit =
          MotionCollision(*checker, context.get(), q_prev, ik.q, options.collision_step_m);
      if (!hit.empty()) return fail(CartesianStatus::kCollision, k, hit);
    }
    result.waypoints.push_back(ik.q);
    result.distance_done_m = d_k;
  }
  result.status = CartesianStatus::kOk;
  return result;
}

CartesianResult PlanVerticalMoveYawFree(const ik::KinematicChain& chain,
                                        const Eigen::VectorXd& q_start, double distance_m,
                                        double step_m, double max_joint_jump_rad,
                                        double max_yaw_step_rad,
                                        const collision::CollisionChecker* checker,
                                        const CartesianOptions& options) {
  CartesianResult result;
  double steps_real = 0.0;
  std::string bad = CheckMoveInput(chain, q_start, distance_m, step_m, max_joint_jump_rad,
                                   checker, options, &steps_real);
  if (bad.empty() && !(std::isfinite(max_yaw_step_rad) && max_yaw_step_rad > 0.0)) {
    bad = "max_yaw_step_rad = " + Num(max_yaw_step_rad) + ": must be finite and > 0";
  }
  if (!bad.empty()) {
    result.status = CartesianStatus::kInvalidInput;
    result.message = bad;
    return result;
  }
  const int n = chain.num_joints();
  const int steps = static_cast<int>(steps_real);
  result.steps = steps;
  result.waypoints.push_back(q_start);
  const Eigen::Isometry3d X_RT0 = chain.TipPose(q_start);
  const Eigen::Vector3d u_R = Eigen::Vector3d::UnitZ();
  const Eigen::Vector3d p0 = X_RT0.translation();
  ik::Vector6d weights = ik::Vector6d::Ones();
  weights[5] = 0.0;  // the rotation about root z: free

  ik::LmIkSolver solver(chain, options.ik);
  ik::ChainWorkspace ws = chain.MakeWorkspace();
  std::unique_ptr<collision::CollisionChecker::Context> context;
  if (checker) {
    context = std::make_unique<collision::CollisionChecker::Context>(checker->MakeContext());
  }
  // The tool's yaw about root z relative to the start (atan2 of the turned x axis's projection)
  // and its tilt (the angle the start-relative rotation turns e_z by).
  auto yaw_and_tilt = [&](const Eigen::Matrix3d& R_RT, double* yaw, double* tilt) {
    const Eigen::Matrix3d D = R_RT * X_RT0.linear().transpose();
    *tilt = std::acos(std::clamp(D(2, 2), -1.0, 1.0));
    *yaw = std::atan2(D(1, 0) - D(0, 1), D(0, 0) + D(1, 1));
  };
  auto deviation = [&](const Eigen::VectorXd& q, double* line_m, double* tilt_rad) {
    chain.ForwardKinematics(q, &ws);
    const Eigen::Vector3d d = ws.X_RT.translation() - p0;
    *line_m = (d - d.dot(u_R) * u_R).norm();
    double yaw = 0.0;
    yaw_and_tilt(ws.X_RT.linear(), &yaw, tilt_rad);
  };
  double d_k = 0.0;
  auto fail = [&](CartesianStatus status, int step, const std::string& why) {
    result.status = status;
    result.failed_step = step;
    result.message = "step " + std::to_string(step) + " of " + std::to_string(steps) + " (to " +
                     Num(d_k * 1e3) + " mm up, yaw free): " + why;
    return result;
  };
  Eigen::VectorXd q_mid(n);
  double yaw_prev = 0.0;
  for (int k = 1; k <= steps; ++k) {
    d_k = (k == steps) ? distance_m : k * step_m * (distance_m < 0 ? -1.0 : 1.0);
    Eigen::Isometry3d X_target = chain.TipPose(result.waypoints.back());
    X_target.translation() = p0 + d_k * u_R;
    // The previous step's yaw kept as the target's (only the tilt and position constrained).
    X_target.linear() = Eigen::AngleAxisd(yaw_prev, u_R).toRotationMatrix() * X_RT0.linear();
    const Eigen::VectorXd& q_prev = result.waypoints.back();
    const ik::IkResult ik = solver.Solve(ik::IkTarget::Pose6D(X_target, weights), q_prev);
    if (ik.status == ik::IkStatus::kInvalidInput) {
      return fail(CartesianStatus::kIkFailed, k, "IK refused the target: " + ik.message);
    }
    if (!ik.converged()) {
      const std::string at_bound = JointsAtLimits(chain, ik.q, &result);
      return fail(CartesianStatus::kIkFailed, k,
                  std::string("no IK solution (") + ik::ToString(ik.status) + ", error " +
                      Num(ik.translation_error_m) + " m, " + Num(ik.rotation_error_rad) +
                      " rad); " +
                      (at_bound.empty() ? std::string("no joint at a limit")
                                        : "joint(s) at a limit: " + at_bound));
    }
    int worst = 0;
    const Eigen::VectorXd dq = ik.q - q_prev;
    dq.cwiseAbs().maxCoeff(&worst);
    double yaw = 0.0, tilt = 0.0;
    yaw_and_tilt(chain.TipPose(ik.q).linear(), &yaw, &tilt);
    const double yaw_step = std::remainder(yaw - yaw_prev, 2.0 * M_PI);
    if (std::abs(dq[worst]) > max_joint_jump_rad || std::abs(yaw_step) > max_yaw_step_rad) {
      result.failed_joint = worst;
      result.failed_joint_name = chain.joint_names()[worst];
      result.failed_joint_change_rad = dq[worst];
      return fail(CartesianStatus::kJointJump, k,
                  "joint '" + chain.joint_names()[worst] + "' would jump " + Num(dq[worst]) +
                      " rad, the tool turn " + Num(yaw_step) +
                      " rad about z (limits max_joint_jump_rad = " + Num(max_joint_jump_rad) +
                      ", max_yaw_step_rad = " + Num(max_yaw_step_rad) + ")");
    }
    for (int j = 1; j <= options.line_checks_per_step + 1; ++j) {
      const double f = static_cast<double>(j) / (options.line_checks_per_step + 1);
      q_mid = q_prev + f * dq;
      double line_m = 0.0, tilt_rad = 0.0;
      deviation(q_mid, &line_m, &tilt_rad);
      result.max_line_deviation_m = std::max(result.max_line_deviation_m, line_m);
      result.max_rotation_deviation_rad = std::max(result.max_rotation_deviation_rad, tilt_rad);
      if (!(line_m <= options.max_line_deviation_m) ||
          !(tilt_rad <= options.max_rotation_deviation_rad)) {
        return fail(CartesianStatus::kOffLine, k,
                    "the joint-space step leaves the vertical by " + Num(line_m) +
                        " m and tilts the tool by " + Num(tilt_rad) + " rad at fraction " +
                        Num(f) + " (limits " + Num(options.max_line_deviation_m) + " m, " +
                        Num(options.max_rotation_deviation_rad) + " rad)");
      }
    }
    if (checker) {
      const std::string hit =
          MotionCollision(*checker, context.get(), q_prev, ik.q, options.collision_step_m);
      if (!hit.empty()) return fail(CartesianStatus::kCollision, k, hit);
    }
    result.waypoints.push_back(ik.q);
    result.distance_done_m = d_k;
    yaw_prev = yaw;
  }
  result.status = CartesianStatus::kOk;
  return result;
}

}  // namespace shelly::planning
