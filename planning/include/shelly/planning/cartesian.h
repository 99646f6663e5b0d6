// Cartesian straight-line moves of the tool along one of its own axes (approach and retreat:
// the thesis's ADVANCEAXIS as a path, not a single IK target), with IK continuity checks.
//
// The line: the tool frame T starts at X_RT0 = FK(q_start) and moves by d_k = k * step (the last
// step shorter, to end at distance_m exactly) along the unit axis R_RT0 * axis_T, its orientation
// kept at R_RT0. Each step solves a POSE6D IK target seeded with the previous step's answer
// (ik::LmIkSolver, deterministic: no wall-clock budget). The move fails, at the first step that
// breaks a rule, with a status naming the step (1-based) and, where one is to blame, the joint:
//   - kIkFailed: the step's pose has no IK solution within the options' budget. Named: the
//     joints of the best answer found that sit at a joint limit (moving into a limit); if none,
//     near a singularity, the joint the least-squares (Jacobian pseudo-inverse) step from the
//     previous configuration asks most of, with that change and the smallest singular value;
//   - kJointJump: a solution exists but some joint would move more than max_joint_jump_rad in one
//     step (near a singularity, or the IK's only answer is on another branch); the joint that
//     moves most is named, with its change;
//   - kOffLine: the joint-space straight line between the two steps' configurations (what a
//     controller interpolating the waypoints does) leaves the tool line by more than
//     max_line_deviation_m or turns the tool by more than max_rotation_deviation_rad, checked at
//     `line_checks_per_step` evenly spaced interior points of every step;
//   - kCollision: with a checker, CheckMotion between the two steps' configurations is not free.
// On failure `waypoints` holds the configurations reached before the failing step (q_start
// first), so a caller may still use the part of the move that was achieved.
//
// Time-parameterize the waypoints with TimingOptions::max_deviation_rad small (say 1e-3 rad):
// consecutive configurations are nearly collinear in joint space, so the blends barely leave the
// line; max_deviation_rad = 0 would stop at every step.
#pragma once

#include <Eigen/Geometry>
#include <string>
#include <vector>

#include "shelly/ik/kinematic_chain.h"
#include "shelly/ik/lm_ik.h"

namespace shelly::collision {
class CollisionChecker;
}  // namespace shelly::collision

namespace shelly::planning {

enum class CartesianStatus {
  kOk = 0,
  kInvalidInput = 1,  ///< see message: which argument and why
  kIkFailed = 2,
  kJointJump = 3,
  kOffLine = 4,
  kCollision = 5,
};
const char* ToString(CartesianStatus status);

struct CartesianOptions {
  double max_line_deviation_m = 1e-3;        ///< > 0: tool origin's distance from the line
  double max_rotation_deviation_rad = 1e-3;  ///< > 0: angle between the tool's and R_RT0
  int line_checks_per_step = 3;              ///< >= 0 interior points checked per step
  double collision_step_m = 0.005;           ///< > 0: CheckMotion's max_step_m (with a checker)
  /// The IK of each step: tolerances 1e-5 m and 1e-4 rad (100 and 10 times inside the line
  /// tolerances; every step targets the line itself, so errors do not accumulate),
  /// deterministic (max_time_s 0, 400 iterations and 4 attempts per step, seed 0: same inputs,
  /// same answer).
  ik::IkOptions ik = DefaultIkOptions();
  static ik::IkOptions DefaultIkOptions();
};

struct CartesianResult {
  CartesianStatus status = CartesianStatus::kInvalidInput;
  std::string message;  ///< empty for kOk; otherwise names the step and the joint
  /// q_start, then one configuration per step completed (all of them for kOk).
  std::vector<Eigen::VectorXd> waypoints;
  double distance_done_m = 0.0;  ///< signed distance along the axis reached by waypoints.back()
  int steps = 0;                 ///< steps of the whole move
  int failed_step = -1;          ///< 1-based; -1 for kOk and kInvalidInput
  int failed_joint = -1;         ///< chain joint index blamed (kJointJump, kIkFailed), else -1
  std::string failed_joint_name;
  /// kJointJump: the blamed joint's change in the step; kIkFailed with no joint at a limit: the
  /// least-squares step's change of the blamed joint.
  double failed_joint_change_rad = 0.0;
  double max_line_deviation_m = 0.0;  ///< largest deviation seen at the checked points
  double max_rotation_deviation_rad = 0.0;
};

/// Moves the tool `distance_m` (may be negative: retreat) along `axis_T` (tool frame; not zero,
/// need not be unit) from `q_start` (size chain.num_joints(), within limits), in steps of at most
/// `step_m` (> 0), each step changing no joint by more than `max_joint_jump_rad` (> 0). With a
/// `checker` (its chain must be `chain`: same root, tip and joints), every step's motion must be
/// collision free. Never throws for bad input: kInvalidInput naming the argument (NaN or
/// infinite values, |distance_m| > 10 m, more than 100 000 steps, a zero axis, a mismatched
/// checker, a bad option).
CartesianResult PlanToolAxisMove(const ik::KinematicChain& chain, const Eigen::VectorXd& q_start,
                                 const Eigen::Vector3d& axis_T, double distance_m, double step_m,
                                 double max_joint_jump_rad,
                                 const collision::CollisionChecker* checker = nullptr,
                                 const CartesianOptions& options = {});

/// A vertical move with the tool's yaw about the root z axis free (a 5-D task: the executor's lift
/// takes its joints' first turns from it where the 6-D tool line fails; a mug hanging from its
/// handle may turn about the vertical).
/// The tool frame's origin moves `distance_m` along the root frame's +z from FK(q_start) in steps
/// of at most `step_m`; each step's IK is POSE6D with the rotation weight about root z set to 0,
/// seeded with the previous step's answer (the arm's remaining redundancy is resolved by the
/// solver's answer nearest that seed). The rules are PlanToolAxisMove's, with the line the
/// vertical through FK(q_start) and kOffLine judging, instead of the whole rotation, the tool's
/// tilt: the angle between R_RT R_RT0^T e_z and e_z (0 when the tool only turned about root z).
/// `max_yaw_step_rad` (> 0) bounds the tool's turn about root z in one step (a larger one is
/// kJointJump, naming the joint that moves most). Invalid input as for PlanToolAxisMove.
CartesianResult PlanVerticalMoveYawFree(const ik::KinematicChain& chain,
                                        const Eigen::VectorXd& q_start, double distance_m,
                                        double step_m, double max_joint_jump_rad,
                                        double max_yaw_step_rad,
                                        const collision::CollisionChecker* checker = nullptr,
                                        const CartesianOptions& options = {});

}  // namespace shelly::planning
