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

std::string TooLarge(const std::string& field) {
  std::ostringstream m;
  m << field << ": its norm overflows or exceeds kMaxTargetNorm = " << kMaxTargetNorm;
  return m.str();
}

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
    case IkStatus::kUnreachable:
      return "unreachable";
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
    throw ModelError("LmIkSolver: chain '" + chain_.root_link() + "' -> '" +
                                chain_.tip_link() + "' has " + std::to_string(n) +
                                " joints; supported 1.." + std::to_string(kMaxIkJoints));
  }
  for (Evaluation& ev : evals_) ev.ws = chain_.MakeWorkspace();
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
      !(o.stall_ratio > 0 && o.stall_ratio <= 1) || o.local_minimum_repeats < 0 ||
      !(o.local_minimum_rel_tol >= 0)) {
    return "options: tolerances, rotation_scale_m and tau must be > 0, epsilons >= 0, "
           "iteration/attempt/solution counts >= 1, max_time_s not NaN, stall_window >= 0, "
           "stall_ratio in (0, 1], local_minimum_repeats >= 0, local_minimum_rel_tol >= 0";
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
      if (!(target.X_RT.translation().norm() <= kMaxTargetNorm)) {
        m << "target.pose.translation: |p| = " << target.X_RT.translation().norm()
          << " m exceeds kMaxTargetNorm = " << kMaxTargetNorm << " m";
        return m.str();
      }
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
      if (!(target.axis_T.norm() <= kMaxTargetNorm)) return TooLarge("target.axis");
      if (!target.direction_R.allFinite()) return "target.direction contains NaN or Inf";
      if (!(target.direction_R.norm() > 1e-12)) return "target.direction is zero";
      if (!(target.direction_R.norm() <= kMaxTargetNorm)) return TooLarge("target.direction");
      break;
    case TargetType::kAdvanceAxis:
      if (!target.direction_R.allFinite()) return "target.direction contains NaN or Inf";
      if (!(target.direction_R.norm() > 1e-12)) return "target.direction is zero";
      if (!(target.direction_R.norm() <= kMaxTargetNorm)) return TooLarge("target.direction");
      if (!std::isfinite(target.distance_m)) return "target.distance is not finite";
      if (!(std::abs(target.distance_m) <= kMaxTargetNorm)) {
        m << "target.distance = " << target.distance_m
          << " m exceeds kMaxTargetNorm = " << kMaxTargetNorm << " m in magnitude";
        return m.str();
      }
      break;
  }
  return "";
}

void LmIkSolver::Evaluate(const VecN& x, Evaluation* ev) const {
  chain_.ForwardKinematics(x, &ev->ws);
  const Eigen::Matrix3d& R = ev->ws.X_RT.linear();
  Vector6d& e = ev->e;
  if (type_ == TargetType::kAlignAxis) {
    ev->u.noalias() = R * axis_T_;
    const Eigen::Vector3d c = ev->u.cross(dir_R_);
    const double s = c.norm();
    const double cosang = ev->u.dot(dir_R_);
    const double angle = std::atan2(s, cosang);
    e.head<3>().setZero();
    if (s > 1e-15) {
      e.tail<3>() = (angle / s) * c;
    } else if (cosang > 0) {
      e.tail<3>().setZero();
    } else {  // antiparallel: rotate by pi about any axis perpendicular to u
      Eigen::Vector3d perp = ev->u.cross(Eigen::Vector3d::UnitX());
      if (perp.norm() < 1e-6) perp = ev->u.cross(Eigen::Vector3d::UnitY());
      e.tail<3>() = kPi * perp.normalized();
    }
  } else {
    e.head<3>() = p_target_ - ev->ws.X_RT.translation();
    e.tail<3>() = RotationVector(R_target_ * R.transpose());
  }
  ev->r = scale_.cwiseProduct(e);
  const double F = 0.5 * ev->r.squaredNorm();
  // A non-finite error is never a candidate: it can be neither accepted nor converged.
  ev->F = e.allFinite() && std::isfinite(F) ? F : std::numeric_limits<double>::infinity();
}

void LmIkSolver::Linearize() {
  const Evaluation& cur = current();
  chain_.Jacobian(cur.ws, &J_geo_);
  if (type_ == TargetType::kAlignAxis) {
    Jr_.topRows<3>().setZero();
    const Eigen::Matrix3d P = Eigen::Matrix3d::Identity() - cur.u * cur.u.transpose();
    Jr_.bottomRows<3>().noalias() = scale_[3] * P * J_geo_.bottomRows<3>();
  } else {
    Jr_ = scale_.asDiagonal() * J_geo_;
  }
  A_.noalias() = Jr_.transpose() * Jr_;
  g_.noalias() = Jr_.transpose() * cur.r;
}

bool LmIkSolver::IsConverged(const Evaluation& ev) const {
  if (!(ev.F < std::numeric_limits<double>::infinity())) return false;
  for (int i = 0; i < 6; ++i) {
    if (scale_[i] <= 0.0) continue;
    const double tol = i < 3 ? options_.tolerance_m : options_.tolerance_rad;
    if (!(std::abs(ev.e[i]) <= tol)) return false;  // NaN fails
  }
  return true;
}

bool LmIkSolver::ProvablyUnreachable() const {
  if (type_ == TargetType::kAlignAxis) return false;  // orientation only: always reachable
  // Converged means |p_target_i - p_i| <= tolerance_m on each constrained component i, and
  // |p - o1| <= reach for every configuration, so the constrained part of p_target - o1 is at
  // most reach + sqrt(k) tolerance_m long (k = number of constrained components).
  const Eigen::Vector3d d = p_target_ - chain_.first_joint_origin_R();
  double d2 = 0.0;
  int k = 0;
  for (int i = 0; i < 3; ++i) {
    if (scale_[i] <= 0.0) continue;
    d2 += d[i] * d[i];
    ++k;
  }
  if (k == 0) return false;
  const double bound =
      chain_.reach_bound_m() + std::sqrt(static_cast<double>(k)) * options_.tolerance_m;
  return std::sqrt(d2) > bound;
}

double LmIkSolver::Elapsed(double t_start) const { return Now() - t_start; }

LmIkSolver::AttemptEnd LmIkSolver::RunAttempt(VecN* x_ptr, bool from_seed, bool polish,
                                              int* total_iterations, double t_start) {
  VecN& x = *x_ptr;
  const int n = chain_.num_joints();
  Evaluate(x, &current());
  Linearize();
  double mu = options_.tau * A_.diagonal().maxCoeff();
  if (!(mu > 0)) mu = options_.tau;
  double nu = 2.0;
  const bool timed = options_.max_time_s > 0;
  double F_window = current().F;  // cost at the start of the current progress window
  // The seed's own attempt gets twice the patience: a solution near the seed is worth more.
  const int window = polish ? 0 : from_seed ? 2 * options_.stall_window : options_.stall_window;
  const double polish_rel_decrease = 1e-3 * options_.local_minimum_rel_tol;
  for (int k = 0; k < options_.max_iterations_per_attempt; ++k) {
    // Every test below reads the accepted point only (current()).
    const double F = current().F;
    if (IsConverged(current())) return AttemptEnd::kConverged;
    if (!(F < std::numeric_limits<double>::infinity())) return AttemptEnd::kStalled;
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
    Evaluation& trial = candidate();
    Evaluate(x_new_, &trial);  // into the candidate buffers: current() is untouched
    const double rho = predicted > 0.0 ? (F - trial.F) / predicted : -1.0;
    if (rho > 0.0 && trial.F < F) {
      x = x_new_;
      AcceptCandidate();
      if (polish && F - current().F <= polish_rel_decrease * F && !IsConverged(current())) {
        return AttemptEnd::kStalled;  // at a minimum: the cost no longer moves
      }
      Linearize();
      const double t = 2.0 * rho - 1.0;
      mu *= std::max(1.0 / 3.0, 1.0 - t * t * t);
      nu = 2.0;
    } else {
      mu *= nu;
      nu *= 2.0;
      if (!(mu < 1e50)) return AttemptEnd::kStalled;
    }
  }
  return IsConverged(current()) ? AttemptEnd::kConverged : AttemptEnd::kStalled;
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
  VecN seed_n = seed;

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
      ChainWorkspace& ws = current().ws;
      chain_.ForwardKinematics(seed_n, &ws);
      R_target_ = ws.X_RT.linear();
      p_target_ = ws.X_RT.translation() + target.distance_m * target.direction_R.normalized();
      scale_ << 1, 1, 1, L, L, L;
      break;
    }
  }

  SplitMix64 rng(options_.random_seed);
  VecN x(n);
  VecN best_q = seed_n;
  double best_cost = std::numeric_limits<double>::infinity();
  VecN sol_q = seed_n;
  double sol_dist = std::numeric_limits<double>::infinity();
  int total_iterations = 0;
  bool budget_hit = false;
  bool unreachable = ProvablyUnreachable();
  // Unconverged attempts that ended at the lowest cost seen since it was found (IkOptions).
  int repeats = 0;
  bool repeated_minimum = false;

  for (int attempt = 0; !unreachable && attempt < options_.max_attempts; ++attempt) {
    if (attempt == 0) {
      x = seed_n;
    } else {
      rng.FillWithin(lo_, hi_, &x);
    }
    ++result.attempts;
    AttemptEnd end = RunAttempt(&x, attempt == 0, /*polish=*/false, &total_iterations, t_start);
    if (end == AttemptEnd::kStalled && options_.local_minimum_repeats > 0 &&
        result.solutions_found == 0 && !(current().F > 1.01 * best_cost)) {
      end = RunAttempt(&x, attempt == 0, /*polish=*/true, &total_iterations, t_start);
    }
    if (end == AttemptEnd::kConverged) {
      ++result.solutions_found;
      const double dist = (x - seed_n).norm();
      if (dist < sol_dist) {
        sol_dist = dist;
        sol_q = x;
      }
      if (attempt == 0 || result.solutions_found >= options_.max_solutions) break;
    } else {
      // The attempt's last accepted point: x and current() agree.
      const double cost = current().F;
      if (end != AttemptEnd::kBudget && result.solutions_found == 0 &&
          options_.local_minimum_repeats > 0) {
        const double ref = std::min(cost, best_cost);
        if (ref > 0.0 && std::abs(cost - best_cost) <= options_.local_minimum_rel_tol * ref) {
          ++repeats;
        } else if (cost < best_cost) {
          repeats = 1;  // a new lowest cost: counting starts again
        }
        if (repeats >= options_.local_minimum_repeats) repeated_minimum = true;
      }
      if (cost < best_cost) {
        best_cost = cost;
        best_q = x;
      }
      if (repeated_minimum) break;
    }
    if (end == AttemptEnd::kBudget || total_iterations >= options_.max_iterations ||
        (options_.max_time_s > 0 && Elapsed(t_start) >= options_.max_time_s)) {
      budget_hit = true;
      break;
    }
  }

  if (result.solutions_found > 0) {
    result.status = IkStatus::kConverged;
    result.q = sol_q;
  } else if (unreachable) {
    result.status = IkStatus::kUnreachable;
    result.q = seed_n;
  } else {
    result.status =
        budget_hit && !repeated_minimum ? IkStatus::kBudgetExhausted : IkStatus::kLocalMinimum;
    result.q = best_q;
  }
  // The reported errors are recomputed from the returned q.
  Evaluation& final_eval = current();
  Evaluate(result.q, &final_eval);
  Eigen::Vector3d et = final_eval.e.head<3>(), er = final_eval.e.tail<3>();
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
