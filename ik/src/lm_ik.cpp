#include "shelly/ik/lm_ik.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "shelly/ik/random.h"

namespace shelly::ik {
namespace {

constexpr double kPi = 3.14159265358979323846;

// Rotation vector of R (radians), robust near 0 and pi.
Eigen::Vector3d RotationVector(const Eigen::Matrix3d& R) {
  const Eigen::AngleAxisd aa(R);
  return aa.angle() * aa.axis();
}

double Now() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

bool AllFinite(const Eigen::Isometry3d& X) { return X.matrix().allFinite(); }

}  // namespace

const char* ToString(IkStatus status) {
  switch (status) {
    case IkStatus::kConverged:
      return "converged";
    case IkStatus::kLocalMinimum:
      return "local_minimum";
    case IkStatus::kBudgetExhausted:
      return "budget_exhausted";
    case IkStatus::kInvalidInput:
      return "invalid_input";
  }
  return "unknown";
}

const char* ToString(TargetType type) {
  switch (type) {
    case TargetType::kPose6D:
      return "POSE6D";
    case TargetType::kAlignAxis:
      return "ALIGNAXIS";
    case TargetType::kAdvanceAxis:
      return "ADVANCEAXIS";
  }
  return "unknown";
}

IkTarget IkTarget::Pose6D(const Eigen::Isometry3d& X_RT, const Vector6d& weights) {
  IkTarget t;
  t.type = TargetType::kPose6D;
  t.X_RT = X_RT;
  t.weights = weights;
  return t;
}

IkTarget IkTarget::AlignAxis(const Eigen::Vector3d& axis_T, const Eigen::Vector3d& direction_R) {
  IkTarget t;
  t.type = TargetType::kAlignAxis;
  t.axis_T = axis_T;
  t.direction_R = direction_R;
  return t;
}

IkTarget IkTarget::AdvanceAxis(const Eigen::Vector3d& direction_R, double distance_m) {
  IkTarget t;
  t.type = TargetType::kAdvanceAxis;
  t.direction_R = direction_R;
  t.distance_m = distance_m;
  return t;
}

Vector6d PoseError(const Eigen::Isometry3d& X_a, const Eigen::Isometry3d& X_b) {
  Vector6d e;
  e.head<3>() = X_b.translation() - X_a.translation();
  e.tail<3>() = RotationVector(X_b.linear() * X_a.linear().transpose());
  return e;
}

LmIkSolver::LmIkSolver(KinematicChain chain, IkOptions options)
    : chain_(std::move(chain)), options_(options) {
  const int n = chain_.num_joints();
  if (n < 1 || n > kMaxIkJoints) {
    throw std::invalid_argument("LmIkSolver: chain '" + chain_.root_link() + "' -> '" +
                                chain_.tip_link() + "' has " + std::to_string(n) +
                                " joints; supported 1.." + std::to_string(kMaxIkJoints));
  }
  ws_ = chain_.MakeWorkspace();
  J_geo_.resize(6, n);
  Jr_.resize(6, n);
  A_.resize(n, n);
  M_.resize(n, n);
  g_.resize(n);
  delta_.resize(n);
  x_new_.resize(n);
  lo_.resize(n);
  hi_.resize(n);
  for (int i = 0; i < n; ++i) {
    lo_[i] = chain_.lower_limits()[i];
    hi_[i] = chain_.upper_limits()[i];
  }
}

std::string LmIkSolver::Validate(const IkTarget& target,
                                 const Eigen::Ref<const Eigen::VectorXd>& seed) const {
  std::ostringstream m;
  const IkOptions& o = options_;
  if (!(o.tolerance_m > 0) || !(o.tolerance_rad > 0) || !(o.rotation_scale_m > 0) || !(o.tau > 0) ||
      !(o.epsilon_gradient >= 0) || !(o.epsilon_step >= 0) || o.max_iterations_per_attempt < 1 ||
      o.max_iterations < 1 || o.max_attempts < 1 || o.max_solutions < 1 ||
      std::isnan(o.max_time_s) || o.stall_window < 0 ||
      !(o.stall_ratio > 0 && o.stall_ratio <= 1)) {
    return "options: tolerances, rotation_scale_m and tau must be > 0, epsilons >= 0, "
           "iteration/attempt/solution counts >= 1, max_time_s not NaN, stall_window >= 0, "
           "stall_ratio in (0, 1]";
  }
  const int n = chain_.num_joints();
  if (seed.size() != n) {
    m << "seed has " << seed.size() << " values; chain has " << n << " joints";
    return m.str();
  }
  for (int i = 0; i < n; ++i) {
    if (!std::isfinite(seed[i])) {
      m << "seed[" << i << "] (" << chain_.joint_names()[i] << ") is not finite";
      return m.str();
    }
    if (seed[i] < lo_[i] || seed[i] > hi_[i]) {
      m << "seed[" << i << "] (" << chain_.joint_names()[i] << ") = " << seed[i]
        << " is outside its limits [" << lo_[i] << ", " << hi_[i] << "]";
      return m.str();
    }
  }
  switch (target.type) {
    case TargetType::kPose6D: {
      if (!AllFinite(target.X_RT)) return "target.pose contains NaN or Inf";
      const Eigen::Matrix3d R = target.X_RT.linear();
      if ((R.transpose() * R - Eigen::Matrix3d::Identity()).norm() > 1e-6 || R.determinant() < 0) {
        return "target.pose.rotation is not a rotation (not orthonormal or det < 0)";
      }
      for (int i = 0; i < 6; ++i) {
        if (!(target.weights[i] >= 0.0 && target.weights[i] <= 1.0)) {
          m << "target.weights[" << i << "] = " << target.weights[i] << " is not in [0, 1]";
          return m.str();
        }
      }
      if (target.weights.maxCoeff() <= 0.0) return "target.weights are all zero";
      break;
    }
    case TargetType::kAlignAxis:
      if (!target.axis_T.allFinite()) return "target.axis contains NaN or Inf";
      if (!(target.axis_T.norm() > 1e-12)) return "target.axis is zero";
      if (!target.direction_R.allFinite()) return "target.direction contains NaN or Inf";
      if (!(target.direction_R.norm() > 1e-12)) return "target.direction is zero";
      break;
    case TargetType::kAdvanceAxis:
      if (!target.direction_R.allFinite()) return "target.direction contains NaN or Inf";
      if (!(target.direction_R.norm() > 1e-12)) return "target.direction is zero";
      if (!std::isfinite(target.distance_m)) return "target.distance is not finite";
      break;
  }
  return "";
}

double LmIkSolver::Evaluate(const VecN& x) {
  chain_.ForwardKinematics(x, &ws_);
  const Eigen::Matrix3d& R = ws_.X_RT.linear();
  if (type_ == TargetType::kAlignAxis) {
    u_.noalias() = R * axis_T_;
    const Eigen::Vector3d c = u_.cross(dir_R_);
    const double s = c.norm();
    const double cosang = u_.dot(dir_R_);
    const double angle = std::atan2(s, cosang);
    e_.head<3>().setZero();
    if (s > 1e-15) {
      e_.tail<3>() = (angle / s) * c;
    } else if (cosang > 0) {
      e_.tail<3>().setZero();
    } else {  // antiparallel: rotate by pi about any axis perpendicular to u
      Eigen::Vector3d perp = u_.cross(Eigen::Vector3d::UnitX());
      if (perp.norm() < 1e-6) perp = u_.cross(Eigen::Vector3d::UnitY());
      e_.tail<3>() = kPi * perp.normalized();
    }
  } else {
    e_.head<3>() = p_target_ - ws_.X_RT.translation();
    e_.tail<3>() = RotationVector(R_target_ * R.transpose());
  }
  r_ = scale_.cwiseProduct(e_);
  return 0.5 * r_.squaredNorm();
}

void LmIkSolver::Linearize() {
  chain_.Jacobian(ws_, &J_geo_);
  if (type_ == TargetType::kAlignAxis) {
    Jr_.topRows<3>().setZero();
    const Eigen::Matrix3d P = Eigen::Matrix3d::Identity() - u_ * u_.transpose();
    Jr_.bottomRows<3>().noalias() = scale_[3] * P * J_geo_.bottomRows<3>();
  } else {
    Jr_ = scale_.asDiagonal() * J_geo_;
  }
  A_.noalias() = Jr_.transpose() * Jr_;
  g_.noalias() = Jr_.transpose() * r_;
}

bool LmIkSolver::IsConverged() const {
  for (int i = 0; i < 6; ++i) {
    if (scale_[i] <= 0.0) continue;
    const double tol = i < 3 ? options_.tolerance_m : options_.tolerance_rad;
    if (std::abs(e_[i]) > tol) return false;
  }
  return true;
}

double LmIkSolver::Elapsed(double t_start) const { return Now() - t_start; }

LmIkSolver::AttemptEnd LmIkSolver::RunAttempt(VecN* x_ptr, bool from_seed, int* total_iterations,
                                              double t_start) {
  VecN& x = *x_ptr;
  const int n = chain_.num_joints();
  double F = Evaluate(x);
  Linearize();
  double mu = options_.tau * A_.diagonal().maxCoeff();
  if (!(mu > 0)) mu = options_.tau;
  double nu = 2.0;
  const bool timed = options_.max_time_s > 0;
  double F_window = F;  // cost at the start of the current progress window
  // The seed's own attempt gets twice the patience: a solution near the seed is worth more.
  const int window = from_seed ? 2 * options_.stall_window : options_.stall_window;
  for (int k = 0; k < options_.max_iterations_per_attempt; ++k) {
    if (IsConverged()) return AttemptEnd::kConverged;
    if (window > 0 && k > 0 && k % window == 0) {
      // Converging LM (Gauss-Newton near the end) shrinks the cost far faster than this;
      // a plateau means a local minimum or a slow crawl along a singular boundary.
      if (F > options_.stall_ratio * F_window) return AttemptEnd::kStalled;
      F_window = F;
    }
    if (*total_iterations >= options_.max_iterations) return AttemptEnd::kBudget;
    if (timed && Elapsed(t_start) >= options_.max_time_s) return AttemptEnd::kBudget;
    ++*total_iterations;

    // Active set: joints at a bound whose descent direction (g) points out of the box.
    double g_inf = 0.0;
    M_ = A_;
    M_.diagonal().array() += mu;
    VecN& rhs = delta_;
    rhs = g_;
    for (int i = 0; i < n; ++i) {
      const bool blocked = (x[i] <= lo_[i] && g_[i] < 0.0) || (x[i] >= hi_[i] && g_[i] > 0.0);
      if (blocked) {
        M_.row(i).setZero();
        M_.col(i).setZero();
        M_(i, i) = 1.0;
        rhs[i] = 0.0;
      } else {
        g_inf = std::max(g_inf, std::abs(g_[i]));
      }
    }
    if (g_inf <= options_.epsilon_gradient) return AttemptEnd::kStalled;
    llt_.compute(M_);
    llt_.solveInPlace(rhs);  // delta_ now holds the step
    if (delta_.norm() <= options_.epsilon_step * (x.norm() + options_.epsilon_step)) {
      return AttemptEnd::kStalled;
    }
    x_new_ = (x + delta_).cwiseMax(lo_).cwiseMin(hi_);
    delta_ = x_new_ - x;  // the projected step actually taken
    const double predicted = g_.dot(delta_) - 0.5 * delta_.dot(A_ * delta_);
    const double F_new = Evaluate(x_new_);
    const double rho = predicted > 0.0 ? (F - F_new) / predicted : -1.0;
    if (rho > 0.0 && F_new < F) {
      x = x_new_;
      F = F_new;
      Linearize();
      const double t = 2.0 * rho - 1.0;
      mu *= std::max(1.0 / 3.0, 1.0 - t * t * t);
      nu = 2.0;
    } else {
      mu *= nu;
      nu *= 2.0;
      if (!(mu < 1e50)) return AttemptEnd::kStalled;
      // Keep e_/r_/ws_ consistent with x for IsConverged and the caller.
      if (k + 1 == options_.max_iterations_per_attempt) Evaluate(x);
    }
  }
  Evaluate(x);
  return IsConverged() ? AttemptEnd::kConverged : AttemptEnd::kStalled;
}

IkResult LmIkSolver::Solve(const IkTarget& target, const Eigen::Ref<const Eigen::VectorXd>& seed) {
  const double t_start = Now();
  IkResult result;
  result.message = Validate(target, seed);
  if (!result.message.empty()) {
    result.status = IkStatus::kInvalidInput;
    result.q = seed;
    result.time_s = Elapsed(t_start);
    return result;
  }
  const int n = chain_.num_joints();
  const double L = options_.rotation_scale_m;

  // Resolve the target.
  type_ = target.type;
  switch (target.type) {
    case TargetType::kPose6D:
      R_target_ = target.X_RT.linear();
      p_target_ = target.X_RT.translation();
      scale_ << target.weights.head<3>(), L * target.weights.tail<3>();
      break;
    case TargetType::kAlignAxis:
      axis_T_ = target.axis_T.normalized();
      dir_R_ = target.direction_R.normalized();
      scale_ << 0, 0, 0, L, L, L;
      break;
    case TargetType::kAdvanceAxis: {
      const Eigen::Isometry3d X_seed = chain_.TipPose(seed);
      R_target_ = X_seed.linear();
      p_target_ = X_seed.translation() + target.distance_m * target.direction_R.normalized();
      scale_ << 1, 1, 1, L, L, L;
      break;
    }
  }

  SplitMix64 rng(options_.random_seed);
  VecN seed_n = seed;
  VecN x(n);
  VecN best_q = seed_n;
  double best_cost = std::numeric_limits<double>::infinity();
  VecN sol_q = seed_n;
  double sol_dist = std::numeric_limits<double>::infinity();
  int total_iterations = 0;
  AttemptEnd last_end = AttemptEnd::kStalled;
  bool budget_hit = false;

  for (int attempt = 0; attempt < options_.max_attempts; ++attempt) {
    if (attempt == 0) {
      x = seed_n;
    } else {
      rng.FillWithin(lo_, hi_, &x);
    }
    ++result.attempts;
    last_end = RunAttempt(&x, attempt == 0, &total_iterations, t_start);
    if (last_end == AttemptEnd::kConverged) {
      ++result.solutions_found;
      const double dist = (x - seed_n).norm();
      if (dist < sol_dist) {
        sol_dist = dist;
        sol_q = x;
      }
      if (attempt == 0 || result.solutions_found >= options_.max_solutions) break;
    } else {
      const double cost = 0.5 * r_.squaredNorm();
      if (cost < best_cost) {
        best_cost = cost;
        best_q = x;
      }
    }
    if (last_end == AttemptEnd::kBudget || total_iterations >= options_.max_iterations ||
        (options_.max_time_s > 0 && Elapsed(t_start) >= options_.max_time_s)) {
      budget_hit = true;
      break;
    }
  }

  if (result.solutions_found > 0) {
    result.status = IkStatus::kConverged;
    result.q = sol_q;
  } else {
    result.status = budget_hit ? IkStatus::kBudgetExhausted : IkStatus::kLocalMinimum;
    result.q = best_q;
  }
  Evaluate(result.q);
  Eigen::Vector3d et = e_.head<3>(), er = e_.tail<3>();
  for (int i = 0; i < 3; ++i) {
    if (scale_[i] <= 0.0) et[i] = 0.0;
    if (scale_[3 + i] <= 0.0) er[i] = 0.0;
  }
  result.translation_error_m = et.norm();
  result.rotation_error_rad = er.norm();
  result.iterations = total_iterations;
  result.time_s = Elapsed(t_start);
  return result;
}

}  // namespace shelly::ik
