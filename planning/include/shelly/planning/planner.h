// Joint-space motion planning for one kinematic chain (the collision checker's chain: the right
// arm by default) with OMPL 1.5. OMPL stays inside this module; this header shows none of it.
//
// The space: one real axis per joint, bounded by the URDF limits. States are checked by
// collision::CollisionChecker::Check, and motions by CheckMotion with `max_step_m`: no point of
// any checked body moves more than max_step_m between two checked states (the collision
// module's DisplacementBound; OMPL's DiscreteMotionValidator checks every 1 % of the space's
// extent instead, which bounds no distance in the workspace). A motion asked only free or not
// (the planner's, the simplifier's) is walked from its far end, CheckMotion(q1, q0): the same
// states up to rounding and the same verdict (tested), found sooner when it collides near q1.
//
// Goals are joint configurations, tip poses (POSE6D IK targets) or tip poses with a free yaw
// about a vertical axis (a side grasp around a cylinder). Pose goals are sampled with the LM-IK,
// each solve `ik_iterations` at most (its own seeded restarts included), seeded alternately from
// the start configuration (solves 0, 2, 4, ...) and from seeded uniform configurations; a free
// yaw goal's solves walk its yaw range in a golden-ratio sequence that starts near the yaw
// bringing the target closest to the chain's first joint (the shoulder), with a seeded offset
// (GoalSampler::YawOfSolve). Solutions outside the limits or in collision are rejected and
// counted. Two sampling modes:
//  - kPresampled (default, deterministic): up to `goal_attempts` IK solves before planning,
//    keeping up to `goal_samples` valid distinct solutions; the planner samples only these.
//  - kLazy: OMPL's GoalLazySamples keeps solving IK in a thread while the planner runs (more
//    goal diversity, not reproducible: the interleaving depends on the scheduler).
// A fixed seed, kPresampled and one thread give the same path (tested), as long as the planner
// finishes before its time limit (a planner cut by the clock stops at a time-dependent point).
//
// Straight first (PlanOptions::direct_first, default): the straight motion from the start to a
// goal state known before planning (a configuration goal, kPresampled's samples) is checked
// first; when free it is the path and no planner runs (PlanResult::direct).
//
// Post-processing (PlanOptions::simplify), through this module's motion validator, two kinds
// (PlanOptions::simplifier):
//  - kGreedyCorners (default, no randomness): a farthest-visible pass (from each kept vertex,
//    the farthest later vertex it reaches by a free motion, tried from the goal down), then
//    rounds of corner cuts (at each corner b between a and c the chord from b + s (a - b) to
//    b + s (c - b), s = 1/2, 1/4, 1/8, when free and shorter by corner_min_gain of the path's
//    length) until a round gains < 0.1 % (at
//    most corner_rounds), the first corner_reduce_rounds of them each followed by another
//    farthest-visible pass (PlanResult counts each step's motions and states: bench planning
//    prints them).
//  - kOmplRounds (before session 11; the task runner's transits): OMPL's PathSimplifier:
//    rounds of vertex reduction + shortcuts until a round shortens the joint-space length by
//    less than 0.1 % (at most simplify_rounds), then smoothing_passes of B-spline smoothing,
//    then shortcut rounds over the smoothed path (its subdivided states give the shortcuts many
//    more places to start) until one changes nothing (at most final_shortcut_rounds).
// Both are bounded by these counts, not by the clock: the same seed gives the same path at any
// load. simplify_time_s is only a safety net, checked between the steps, that the normal case
// does not reach (PlanResult::simplify_budget_reached says if it did).
//
// Validation: every final segment is re-checked with CheckMotion at validate_step_m (1 mm by
// default: CheckMotion's answer is that of the states DenseCheck at 1 mm visits, so a returned
// path passes it by construction; a max_step_m finer than that is the resolution of the
// re-check too). CheckMotion skips the states a clearance bound proves free (conservative
// advancement, collision_checker.h), which makes the 1 mm re-check cost about as many checks
// as the segment has near-contact stretches rather than one per millimetre. A final segment
// the motion validator already walked (the same two states, in path order) with every pair's
// proofs joined end to end (MotionResult::proven_continuous: every configuration of it is free
// for Check, not only its states) is not walked again (PlanResult::revalidation_skipped; tested:
// the skipped segments are exactly the final segments with such a walk, and each passes
// CheckMotion and DenseCheck at 1 mm).
// The planner's checks are max_step_m apart, so a contact between two of them (a graze) can
// show up here; and B-spline smoothing subdivides checked segments and keeps a new midpoint
// where it finds it colliding (the midpoint is not one of the states checked 1 cm apart). A
// colliding state (never the start or the goal) is dropped and the segment across it checked
// instead. A colliding segment a -> b is
// repaired, never returned as is: first by a via state
// (the colliding state moved by a seeded random step of 5 mm .. 5 cm, both new segments free at
// validate_step_m; 60 tries), else by planning a -> b again at max_step_m = validate_step_m
// within the time left; PlanResult::repaired_segments counts them. A repair that finds no path
// in the time left is kTimeout (kInternalError if it fails otherwise), the message naming the
// segment, t and the colliding pair.
//
// Seeding: OMPL's random generators are seeded from one global generator (ompl::RNG::setSeed),
// read whenever a planner, sampler or simplifier is created. Plan() re-seeds it with
// PlanOptions::seed before creating any of them, so a Plan() is reproducible whatever ran before
// in the process; Plan() is therefore not safe to call from two threads at once (one Planner
// per thread does not help: the generator is process-wide). Everything else is per-Planner.
#pragma once

#include <Eigen/Geometry>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "shelly/collision/collision_checker.h"

namespace shelly::planning {

enum class PlannerType { kRRTConnect, kRRTstar, kBITstar, kPRMstar, kLazyPRMstar, kKPIECE1, kBKPIECE1 };
/// OMPL's name: "RRTConnect", "RRTstar", "BITstar", "PRMstar", "LazyPRMstar", "KPIECE1", "BKPIECE1".
const char* ToString(PlannerType type);
/// Every planner, in the order above.
std::vector<PlannerType> AllPlanners();
/// By OMPL's name (as ToString), also "RRT*", "BIT*", "PRM*", "LazyPRM*". False if unknown.
bool ParsePlannerType(const std::string& name, PlannerType* type);

enum class GoalType {
  kConfiguration,  ///< `q`
  kPose,           ///< tip pose X_RT (chain root R), POSE6D
  kPoseFreeYaw,    ///< X_RT turned by any yaw about the vertical axis through axis_point_R
};

struct Goal {
  GoalType type = GoalType::kConfiguration;
  Eigen::VectorXd q;  ///< kConfiguration: the chain's configuration, rad
  /// kPose: the tip's pose. kPoseFreeYaw: the tip's pose at yaw 0; every pose
  /// Rz(yaw) about the axis applied to it, yaw in [yaw_min_rad, yaw_max_rad], is a goal.
  Eigen::Isometry3d X_RT = Eigen::Isometry3d::Identity();
  Eigen::Vector3d axis_point_R = Eigen::Vector3d::Zero();  ///< kPoseFreeYaw: a point on the axis, m
  /// kPoseFreeYaw: the yaws allowed, rad, -pi <= min <= max <= pi (IK samples them uniformly).
  double yaw_min_rad = -3.14159265358979323846, yaw_max_rad = 3.14159265358979323846;
  /// A state satisfies a pose goal when its tip is within these of the (nearest) target.
  double tolerance_m = 1e-4;
  double tolerance_rad = 1e-3;

  static Goal Configuration(const Eigen::VectorXd& q);
  static Goal Pose(const Eigen::Isometry3d& X_RT);
  static Goal PoseFreeYaw(const Eigen::Isometry3d& X_RT_at_yaw0, const Eigen::Vector3d& axis_point_R);
};

/// The target pose of a kPoseFreeYaw goal at `yaw`: Rz(yaw) about the axis applied to X_RT.
Eigen::Isometry3d FreeYawTarget(const Goal& goal, double yaw);

enum class GoalSampling { kPresampled, kLazy };

/// The post-processing's shortening (PlanOptions::simplifier; see the top of the file).
enum class Simplifier {
  kGreedyCorners,  ///< default: a farthest-visible vertex pass, then corner cuts (no randomness)
  kOmplRounds,     ///< OMPL's PathSimplifier rounds (the default before session 11)
};

struct PlanOptions {
  PlannerType planner = PlannerType::kRRTConnect;
  double time_limit_s = 1.0;  ///< > 0: planning (goal sampling included), not post-processing
  std::uint64_t seed = 1;     ///< OMPL's generator (lower 32 bits, 0 -> 1) and the IK's seeds
  double max_step_m = 0.01;   ///< > 0: the planner's motion resolution (see the top of the file)
  /// > 0: every final segment is re-checked at min(validate_step_m, max_step_m) (see the top).
  double validate_step_m = 0.001;
  bool simplify = true;       ///< the simplification (see the top), then re-validation
  Simplifier simplifier = Simplifier::kGreedyCorners;
  /// >= 0, kGreedyCorners: rounds of corner cuts at most (a round that shortens the path by less
  /// than 0.1 % ends them).
  int corner_rounds = 8;
  /// >= 0, kGreedyCorners: the first this many corner rounds are each followed by another
  /// farthest-visible pass (bench planning --runs 3, 24 December: 0 / 1 / 2 / 3 / 8 passes give
  /// 3.49 / 2.86 / 2.65 / 2.56 / 2.50 rad at 1.8 / 1.7 / 2.2 / 2.7 / 6.3 ms CPU of simplification).
  int corner_reduce_rounds = 2;
  /// >= 0, kGreedyCorners: a corner cut is tried only when it would shorten the path by at least
  /// this fraction of its length (1e-4 before session 12: bench planning --runs 2 --no-peer, 25
  /// December, 1e-4 -> 1e-3 cut the corner cuts' motions 26.0 -> 16.0 and their states 591 ->
  /// 424 per solved run for 2.639 -> 2.641 rad of joint path).
  double corner_min_gain = 1e-3;
  /// >= 0: the simplification's safety net (not the planner's; see the top of the file), s
  double simplify_time_s = 1.0;
  /// >= 1, kOmplRounds: shortcut rounds at most (see the top of the file). 2 rounds and 2 smoothing passes
  /// cut the simplification's CPU time by a third on the problem set (bench planning --runs 10)
  /// for 4 % more joint-space length, but the task runner's transits change with them and bench
  /// grasp seed 1 task 10 then fails its pre-grasp servo (lift_test): 10 and 3 stay the default.
  int simplify_rounds = 10;
  int smoothing_passes = 3;   ///< >= 0, kOmplRounds: B-spline smoothing passes after the shortcut rounds
  int final_shortcut_rounds = 6;  ///< >= 0, kOmplRounds: shortcut rounds after the smoothing, at most
  /// Check the straight motion from the start to each goal state known before planning (a
  /// configuration goal, kPresampled's samples) first; a free one is the path, and the planner
  /// does not run (false: the planner always runs, as before session 11).
  bool direct_first = true;
  /// > 0: the planner's "range" parameter, rad (RRTConnect, RRT*, ...: the longest tree
  /// extension); 0: OMPL's default (0.2 of the space's extent: the diagonal of the joint-limit box).
  double range_rad = 0.0;
  GoalSampling goal_sampling = GoalSampling::kPresampled;
  int goal_samples = 1;     ///< >= 1: valid IK solutions to keep (kPresampled)
  int goal_attempts = 100;  ///< >= 1: IK solves at most (kPresampled; kLazy: before giving up)
  int ik_iterations = 150;  ///< >= 1: iteration budget of one IK solve (no clock: deterministic)
  /// >= 0. A start state in collision is kStartInCollision unless this is > 0: then up to 200
  /// seeded random configurations within this displacement bound of the start (no point of any
  /// body moves farther) are tried, and the first free one becomes the path's second state
  /// (PlanResult::escape_m says how far; the segment start -> escape is not free, by nature).
  double escape_max_m = 0.0;
  /// Remember every state's and motion's answer within the Plan and answer a repeated question
  /// from it (the same answers, less work; false: ask the checker every time, for the test).
  bool memoize = true;
  /// Skip the re-validation of a final segment the motion validator walked free with its proofs
  /// joined end to end (PlanResult::revalidation_skipped; needs `memoize`). False: every final
  /// segment is walked at validate_step_m (the same path: tested).
  bool reuse_proofs = true;
};

enum class PlanStatus {
  kSolved = 0,
  kInvalidInput,       ///< a bad option, start or goal (see message)
  kStartOutsideLimits, ///< message names the joint
  kStartInCollision,   ///< message names the colliding pair (and the escape tried, if any)
  kNoValidGoal,        ///< every goal sample was unreachable, outside limits or colliding
  kTimeout,            ///< no path within the time limit
  kInternalError,      ///< a post-processed segment failed its re-check (a bug; message)
};
const char* ToString(PlanStatus status);

struct PlanResult {
  PlanStatus status = PlanStatus::kInvalidInput;
  std::string message;  ///< the reason for any status but kSolved
  /// Start first, then the path's states; the last satisfies the goal. Empty unless solved.
  std::vector<Eigen::VectorXd> path;
  int raw_states = 0;           ///< states of the planner's path before post-processing
  bool direct = false;          ///< the straight motion was free (PlanOptions::direct_first): no planner ran
  int repaired_segments = 0;    ///< final segments that failed at validate_step_m (see the top)
  /// Final segments not walked again at validate_step_m: the motion validator had walked them
  /// (the same two states, in this order) free with MotionResult::proven_continuous, every
  /// configuration of the segment proven free (see the top).
  int revalidation_skipped = 0;
  /// Per state i of `path`: was the segment path[i - 1] -> path[i] one of those (entry 0 false)?
  std::vector<bool> revalidation_skipped_at;
  int goal_samples_tried = 0;   ///< IK solves run
  int goal_samples_valid = 0;   ///< converged, within limits, free (and kept)
  double escape_m = 0.0;        ///< displacement bound of the escape move, 0 if none
  /// The simplification's work (counts, not times): rounds run and, per step (kOmplRounds:
  /// OMPL's reduceVertices; shortcutPath before and after the smoothing; smoothBSpline.
  /// kGreedyCorners: the farthest-visible passes; the corner cuts; none), the motions
  /// asked of the motion validator, free and colliding, and the states it checked for them
  /// (the end state's Check plus CheckMotion's MotionResult::checks).
  struct StepWork {
    int motions_free = 0, motions_colliding = 0;
    long states_checked = 0;
  };
  /// Rounds run (kGreedyCorners: corner rounds in simplify_rounds_run, final_shortcut_rounds_run 0).
  int simplify_rounds_run = 0, final_shortcut_rounds_run = 0;
  StepWork reduce_vertices, shortcut, smoothing;
  /// The planner phase's work (direct_first's straight motion included): motions asked of the
  /// motion validator, free and colliding, and the states checked for them and for the
  /// planner's own state checks (memo hits not counted).
  StepWork planner_work;
  bool simplify_budget_reached = false;  ///< simplify_time_s cut the simplification (not normal)
  double goal_time_s = 0.0;     ///< checks and goal sampling before the planner starts
  double planning_time_s = 0.0; ///< goal sampling + planner
  double simplify_time_s = 0.0; ///< post-processing incl. re-validation
  double validate_time_s = 0.0; ///< of which the re-validation (and repairs) at validate_step_m
  double total_time_s = 0.0;
  /// The planning thread's CPU time by phase, s (diagnostic, as the times above): checks and goal
  /// sampling before the planner, the planner, the simplification, the re-validation (and
  /// repairs). A phase not reached stays 0.
  struct PhaseCpu {
    double goal_s = 0.0, planner_s = 0.0, simplify_s = 0.0, validate_s = 0.0;
  } cpu;
  double joint_path_length_rad = 0.0;  ///< sum of Euclidean joint-space segment lengths
  double hand_path_length_m = 0.0;     ///< HandPathLength of `path`
};

/// Sum of the Euclidean lengths of the segments, rad.
double JointPathLength(const std::vector<Eigen::VectorXd>& path);
/// Length of the tip's path (the chain's tip link: grabPositionHandR) along the joint-space
/// segments, sampled every `step_rad` (max joint change) or finer, m.
double HandPathLength(const ik::KinematicChain& chain, const std::vector<Eigen::VectorXd>& path,
                      double step_rad = 0.005);

/// The reference re-check of a path: every segment path[i-1] -> path[i] (i >= first_segment)
/// checked by CheckExhaustive at t = k / n, n = ceil(DisplacementBound / step_m) (no body point
/// moves more than step_m between checks). Returns the first colliding segment's i, or -1.
int DenseCheck(const collision::CollisionChecker& checker, const std::vector<Eigen::VectorXd>& path,
               double step_m, int first_segment = 1);

/// Plans for the checker's chain. The checker (and its world) must outlive the Planner and not
/// change during a Plan. Not thread-safe (see Seeding above).
class Planner {
 public:
  explicit Planner(const collision::CollisionChecker& checker);
  ~Planner();
  Planner(Planner&&) noexcept;

  /// Never throws for bad input: returns kInvalidInput naming the field.
  PlanResult Plan(const Eigen::VectorXd& q_start, const Goal& goal, const PlanOptions& options);

  /// Is `q` satisfying `goal` (the tolerances above)? Configuration goals: |q - goal.q|_inf <= 1e-9.
  bool Satisfies(const Goal& goal, const Eigen::VectorXd& q) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace shelly::planning
