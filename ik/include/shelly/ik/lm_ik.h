// Levenberg-Marquardt inverse kinematics with box-constrained joints, weighted 6-D error and
// seeded random restarts: the thesis's solver (the master's thesis on Shelly's visual IK,
// Escuela Politécnica de Cáceres, Universidad de Extremadura, 2015; sections 3.1.3 and
// 3.2.2-3.2.3) done right.
//
// @par External documentation
// What is taken from where, and nothing more:
// - M. Lourakis, "levmar: Levenberg-Marquardt nonlinear least squares algorithms in C/C++"
//   (2004), itself following K. Madsen, H. B. Nielsen, O. Tingleff, "Methods for non-linear
//   least squares problems" (2004): the damping initialisation mu0 = tau * max diag(J^T W J),
//   the gain ratio rho = (F - F_new) / (predicted decrease) with a step accepted iff rho > 0,
//   Nielsen's update (accepted: mu *= max(1/3, 1 - (2 rho - 1)^3), nu = 2; rejected: mu *= nu,
//   nu *= 2), the gradient test ||g||_inf <= epsilon_gradient, and the step test in Madsen et
//   al.'s form ||dq|| <= epsilon_step (||q|| + epsilon_step). levmar's other tests (on ||e||
//   and the relative cost reduction) are not used; the tolerance test below replaces them.
// - Bounds: the projection of the damped step onto the box [lower, upper], as in the projected
//   LM method of C. Kanzow, N. Yamashita, M. Fukushima, "Levenberg-Marquardt methods with
//   strong local convergence properties for solving nonlinear equations with convex
//   constraints", J. Comput. Appl. Math. 172 (2004), which levmar's dlevmar_bc_der implements.
//   Not taken: their (and levmar's) projected-gradient line search when the projected step
//   fails; here a failed step is rejected and the damping grows. The active set below, the
//   stall window, the restart policy, the reach bound (kUnreachable), the repeated-residual
//   test and its polishing (kLocalMinimum), and the per-component tolerance test are this
//   file's own; no source is claimed for them.
// - Restarts from configurations drawn uniformly within the limits, and the benchmark protocol
//   (ik/bench), follow P. Beeson, B. Ames, "TRAC-IK: An open-source library for improved
//   solving of generic inverse kinematics", Humanoids 2015.
//
// Honesty of the status: every trial point is evaluated into a candidate buffer and becomes
// the current state only when accepted (the buffers are swapped), so the convergence test, the
// stall test and the fallback answer only ever read accepted points; a non-finite error is
// never converged (every comparison is written so that NaN fails it). kConverged means: the
// answer's error, recomputed from the answer's q, is within tolerance.
//
// Joint limits: every iterate is kept inside the box [lower, upper]. Each iteration splits the
// joints into an active set (at a bound, with the descent direction pointing out of the box)
// and a free set; the damped normal equations are solved on the free set only and the step is
// projected onto the box; the gain ratio uses the projected step. Unlike the thesis's "block
// the motor and drop it from the problem", the active set is rebuilt every iteration, so a
// joint leaves its bound as soon as the error asks it to; and the answer is never clamped after
// the fact. Why projection rather than a limit-aware reparameterisation (q = mid + half *
// sin(z)): the latter flattens the cost near the limits (dq/dz -> 0), slowing convergence
// exactly where this arm's one-sided elbow and wrist keep solutions; projection keeps
// Gauss-Newton's quadratic convergence for interior solutions and exact bounds on the boundary.
//
// Error weighting: the 6-D error e = [p_target - p ; log(R_target R^T)] (metres, radians, in
// the chain's root frame) is scaled as r = S e, S = diag(w_t * 1, w_r * L) with L =
// `rotation_scale_m`: a rotation error of theta radians counts as much as the displacement
// L * theta of a point L metres from the tool frame. With L = 0.1 m (the hand's size) a
// millimetre and 10 mrad weigh the same; per-component weights w in [0, 1] (POSE6D) select or
// soften components, 0 leaving a component free.
#pragma once

#include <Eigen/Cholesky>
#include <Eigen/Geometry>
#include <cstdint>
#include <string>

#include "shelly/ik/kinematic_chain.h"

namespace shelly::ik {

/// Largest chain the solver handles (its scratch space is fixed-size, so nothing is allocated
/// per iteration).
constexpr int kMaxIkJoints = 16;

enum class IkStatus {
  kConverged = 0,  ///< every constrained error component within tolerance (finite)
  /// All attempts allowed ended without convergence (max_attempts reached), or
  /// `local_minimum_repeats` attempts ended at the same lowest cost (see IkOptions).
  kLocalMinimum = 1,
  kBudgetExhausted = 2,  ///< iteration or time budget spent without convergence
  /// A NaN/Inf, a target too large for the error computation (> kMaxTargetNorm), a seed
  /// outside limits, a zero axis...; see message.
  kInvalidInput = 3,
  /// Provably out of reach: the constrained components of the target position are farther
  /// from the chain's first joint than KinematicChain::reach_bound_m() (plus the tolerance).
  /// Returned before any iteration (iterations == 0, attempts == 0, q = the seed).
  kUnreachable = 4,
};
const char* ToString(IkStatus status);

enum class TargetType {
  kPose6D,       ///< tip pose X_RT with per-component weights
  kAlignAxis,    ///< align a tool axis with a direction; translation and roll about it free
  kAdvanceAxis,  ///< move the tip a distance along a direction from the seed's pose
};
const char* ToString(TargetType type);

/// Largest accepted norm of a target's translation (m), ADVANCEAXIS distance (m), and of an
/// axis or direction vector: beyond it, squared norms in the error computation could overflow
/// (DBL_MAX is about 1.8e308). Larger values are kInvalidInput naming the field.
constexpr double kMaxTargetNorm = 1e150;

/// An IK target in the chain's root frame. Build with the factory functions.
struct IkTarget {
  TargetType type = TargetType::kPose6D;
  /// POSE6D: desired pose of the tip frame T in the root frame R (metres).
  Eigen::Isometry3d X_RT = Eigen::Isometry3d::Identity();
  /// POSE6D: weights of [tx ty tz rx ry rz] (root-frame components), each in [0, 1]; 0 frees
  /// the component; not all zero.
  Vector6d weights = Vector6d::Ones();
  /// ALIGNAXIS: the tool axis, in the tip frame (need not be unit; not zero).
  Eigen::Vector3d axis_T = Eigen::Vector3d::UnitZ();
  /// ALIGNAXIS: the direction the tool axis must point to, in the root frame;
  /// ADVANCEAXIS: the direction of motion, in the root frame. Need not be unit; not zero.
  Eigen::Vector3d direction_R = Eigen::Vector3d::UnitZ();
  /// ADVANCEAXIS: distance to move along direction_R, metres (may be negative).
  double distance_m = 0.0;

  static IkTarget Pose6D(const Eigen::Isometry3d& X_RT, const Vector6d& weights = Vector6d::Ones());
  static IkTarget AlignAxis(const Eigen::Vector3d& axis_T, const Eigen::Vector3d& direction_R);
  static IkTarget AdvanceAxis(const Eigen::Vector3d& direction_R, double distance_m);
};

/// Options; every field has a sensible default. Invariants are checked by Solve.
struct IkOptions {
  double tolerance_m = 1e-6;        ///< > 0: max |error| of each constrained translation component
  double tolerance_rad = 1e-6;      ///< > 0: max |error| of each constrained rotation component
  double rotation_scale_m = 0.1;    ///< > 0: L, metres per radian of rotation error (see top)
  double tau = 1e-3;                ///< > 0: mu0 = tau * max diag(J^T W J) (levmar's default)
  double epsilon_gradient = 1e-15;  ///< >= 0: stall when ||g_free||_inf <= this (m^2)
  double epsilon_step = 1e-14;      ///< >= 0: stall when ||dq|| <= eps (||q|| + eps)
  int max_iterations_per_attempt = 40;  ///< >= 1: then the attempt counts as stalled
  /// >= 0: every `stall_window` iterations (twice that for the seed's own attempt) an attempt
  /// whose cost did not fall below stall_ratio times the window's starting cost counts as
  /// stalled and restarts (0: off).
  int stall_window = 5;
  double stall_ratio = 0.5;     ///< in (0, 1]
  int max_iterations = 100000;  ///< >= 1: over all attempts
  double max_time_s = 0.005;    ///< wall-clock budget in seconds; <= 0: none (deterministic)
  int max_attempts = 100000;    ///< >= 1: the seed, then seeded random restarts
  /// >= 0 (0: off). The solve ends as kLocalMinimum when this many attempts ended without
  /// converging at "the same" lowest cost, with no attempt in between finding a lower one:
  /// an attempt's final (accepted) weighted cost F = 0.5 ||S e||^2 is "the same" as the lowest
  /// cost F_best seen so far when |F - F_best| <= local_minimum_rel_tol * min(F, F_best); a
  /// lower F that is not the same restarts the count at 1 (that attempt); a higher one leaves
  /// it. Attempts cut by the budget do not count.
  /// So that stalled attempts end at their minimum rather than anywhere on the plateau, an
  /// attempt that stalls within 1 % of the lowest cost so far (or is the first to stall) is
  /// polished: LM continues without the stall window until an accepted step lowers the cost by
  /// less than a relative 1e-3 * local_minimum_rel_tol, or levmar's tests end it, or
  /// max_iterations_per_attempt more iterations are spent (all counted in the budgets).
  int local_minimum_repeats = 8;
  double local_minimum_rel_tol = 1e-6;  ///< >= 0, see local_minimum_repeats
  /// >= 1. After a restart (not the seed's own attempt) converges, keep restarting until this
  /// many solutions are found (or the budget ends) and return the one closest to the seed
  /// (Euclidean in joint space). A solution reached from the seed itself returns at once.
  int max_solutions = 1;
  std::uint64_t random_seed = 0;  ///< restarts are drawn from this seed: same seed, same answer
};

struct IkResult {
  IkStatus status = IkStatus::kInvalidInput;
  /// The solution; otherwise the lowest-cost accepted point of all attempts; for kUnreachable
  /// and kInvalidInput the seed. Always within limits (except an invalid seed, returned as is).
  Eigen::VectorXd q;
  /// Norm of the constrained translation error at q, m (recomputed from q; +inf or NaN if the
  /// model's FK overflows).
  double translation_error_m = 0.0;
  double rotation_error_rad = 0.0;  ///< norm of the constrained rotation error at q, rad
  int iterations = 0;               ///< LM iterations, all attempts (polishing included)
  int attempts = 0;                 ///< 1 + restarts; 0 for kUnreachable
  int solutions_found = 0;
  double time_s = 0.0;  ///< wall-clock time of Solve, s
  std::string message;  ///< for kInvalidInput: which field and why
  bool converged() const { return status == IkStatus::kConverged; }
};

/// The solver. Holds a copy of the chain and fixed-size scratch space; Solve allocates only
/// its result. Not thread-safe: use one solver per thread.
class LmIkSolver {
 public:
  /// @throws ModelError (bad input, like any other model/chain error) "LmIkSolver: chain 'ROOT'
  ///         -> 'TIP' has N joints; supported 1..kMaxIkJoints" if the chain has no joints or
  ///         more than kMaxIkJoints.
  explicit LmIkSolver(KinematicChain chain, IkOptions options = {});

  const KinematicChain& chain() const { return chain_; }
  const IkOptions& options() const { return options_; }
  void set_options(const IkOptions& options) { options_ = options; }

  /// Solves `target` from `seed` (size chain().num_joints(), within limits). Never throws for
  /// bad input: returns kInvalidInput with a message naming the field.
  IkResult Solve(const IkTarget& target, const Eigen::Ref<const Eigen::VectorXd>& seed);

 private:
  using VecN = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, kMaxIkJoints, 1>;
  using MatN = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kMaxIkJoints, kMaxIkJoints>;
  using Mat6N = Eigen::Matrix<double, 6, Eigen::Dynamic, 0, 6, kMaxIkJoints>;

  enum class AttemptEnd { kConverged, kStalled, kBudget };

  // One evaluated point: FK, 6-D error e, scaled residual r = S e, cost F = 0.5 ||r||^2
  // (+inf when e is not finite).
  struct Evaluation {
    ChainWorkspace ws;
    Vector6d e = Vector6d::Zero();
    Vector6d r = Vector6d::Zero();
    Eigen::Vector3d u = Eigen::Vector3d::UnitZ();  // current tool axis (ALIGNAXIS)
    double F = 0.0;
  };

  std::string Validate(const IkTarget& target, const Eigen::Ref<const Eigen::VectorXd>& seed) const;
  // True if the constrained target position is farther from the first joint than the reach.
  bool ProvablyUnreachable() const;
  void Evaluate(const VecN& x, Evaluation* ev) const;
  void Linearize();  // J_r, A = J_r^T J_r, g = J_r^T r at the current (accepted) point
  bool IsConverged(const Evaluation& ev) const;
  // One LM run from *x. `polish`: no stall window; ends when an accepted step lowers the cost
  // by less than a relative 1e-3 * local_minimum_rel_tol (a minimum reached) or by the tests.
  AttemptEnd RunAttempt(VecN* x, bool from_seed, bool polish, int* total_iterations,
                        double t_start);
  double Elapsed(double t_start) const;
  Evaluation& current() { return evals_[current_]; }
  Evaluation& candidate() { return evals_[1 - current_]; }
  void AcceptCandidate() { current_ = 1 - current_; }

  KinematicChain chain_;
  IkOptions options_;
  Matrix6Xd J_geo_;
  // Resolved target of the current Solve.
  TargetType type_ = TargetType::kPose6D;
  Eigen::Matrix3d R_target_;
  Eigen::Vector3d p_target_;
  Vector6d scale_;          // S diagonal
  Eigen::Vector3d axis_T_;  // unit
  Eigen::Vector3d dir_R_;   // unit
  // The accepted point (evals_[current_]) and the trial point (the other one).
  Evaluation evals_[2];
  int current_ = 0;
  // Scratch (fixed capacity).
  Mat6N Jr_;
  MatN A_, M_;
  VecN g_, delta_, x_new_, lo_, hi_;
  Eigen::LLT<MatN> llt_;
};

/// 6-D error [p_b - p_a ; log(R_b R_a^T)] of pose b relative to pose a, both in the same frame
/// (KDL::diff convention: translation in metres, rotation vector in radians).
Vector6d PoseError(const Eigen::Isometry3d& X_a, const Eigen::Isometry3d& X_b);

}  // namespace shelly::ik
