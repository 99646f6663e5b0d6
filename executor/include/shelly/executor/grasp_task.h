// The task runner: runs a parsed task file (task_file.h) on a simulated Shelly and reports each
// step. The controller side sees only its model (the task's `model` URDF and assumed camera),
// the encoders and the head camera's images; the world (the world robot behind its backlash,
// the scene objects, the true camera) is simulated and only read for the report's truth
// fields (`sim` in the JSON) and for the simulation itself (rendering, finger contact, the mug
// carried by the hand).
//
// Steps:
//  - look: the head points over the table (the model's head FK), a few views are captured
//    (the world rendered at its true configuration, Kinect noise seeded by the task's seed),
//    each self-filtered at the encoders' configuration and inserted into an OctoMap, and
//    DetectTabletop runs on the fused points: the believed table and objects, the mug's centre,
//    radius, handle direction and grasp point. Without the cup or its handle there, the mug from
//    one frame with the head pointed at it (the fused cup, else up to two objects of a mug's
//    height): the views of a miscalibrated head disagree by a few mm, which smears a fused
//    wall. A view whose tabletop has the cup and its handle is the look's (one with the cup
//    only, when the fused points had none). A handle not seen whose points give its direction: a
//    view from a head pose that sees its outer bar clear of the body, or, when no head pose
//    does, kPerceptionFailed "the mug's handle is hidden: ...". look_views counts the frames.
//    The planning world: the map, minus the cells inside
//    the believed mug (which is added as its own cylinder and handle), plus the robot's body.
//  - grasp NAME: grasp candidates about the believed handle (GraspCandidateFinder,
//    grasp_candidates.h: IK, collision, approach and tag visibility in the planning world). No
//    candidate: kNotGraspable, before any motion. With the best candidate: plan to its
//    pre-grasp (planning::Planner, configuration goal), time it (TOTG), ExecuteTrajectory with
//    the collision look-ahead against the planning world; visual servo at the pre-grasp
//    (h-servo's VisualServo, visual_servo.h: the hand's tag seen by the head camera, D = O P^-1,
//    IK(D^-1 T), approach from below against backlash) until within ServoOptions' tolerance, at most
//    max_corrections, continuing if then within 5 mm / 0.05 rad; approach along +z
//    (PlanToolAxisMove from the servoed pre-grasp configuration along the model's tool axis, so
//    the learned correction carries over); a second servo at the grasp
//    (same rule, 4 mm / 0.05 rad); close the fingers (CloseSimulatedFingers: each stalls when it
//    touches a world object or the other finger); verify from the finger encoders: both
//    stopped short of where the fingers meet (closed on something, not on air). The planning
//    world's mug is then attached to the grasp frame, and the world's mug moves with the world
//    hand.
//  - lift M: the grasp frame straight up by M along +z of base_link (PlanToolAxisMove), the
//    mug attached in the world (it moves with the hand) and in the planning world. First each
//    arm motor the lift's first move reverses crosses its dead-band (a backlash observer on the
//    encoders with the task's declared widths), so no joint holds while the others move the
//    hand sideways; the path is shifted by that take-up.
//  - place, move pose6d / alignaxis / advanceaxis, home: plan (or a tool-axis line) and execute.
// Every step has a status, the controller's compute time (CPU time of planning, IK,
// perception, servo computation; compute_clock.h) and the simulated time (back-end seconds),
// separated.
#pragma once

#include <Eigen/Geometry>
#include <functional>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "shelly/executor/task_file.h"
#include "shelly/ik/kinematic_chain.h"

namespace shelly::collision {
class RobotGeometry;
class AllowedCollisionMatrix;
}  // namespace shelly::collision

namespace shelly::executor {

class SimWorld;
class ArmBackend;

enum class StepStatus {
  kOk = 0,
  kPerceptionFailed = 1,   ///< no table, no mug or its handle not seen (message: why)
  kNotGraspable = 2,       ///< no candidate grasp is reachable and free: before any motion
  kPlanFailed = 3,         ///< the planner found no path (message: its status and reason)
  kExecutionFailed = 4,    ///< ExecuteTrajectory stopped (predicted collision, tracking, timeout)
  kServoFailed = 5,        ///< tag lost or not within tolerance after max_corrections
  kApproachFailed = 6,     ///< the tool-axis line failed (IK, jump, collision)
  kGraspMissed = 7,        ///< the fingers closed on air or on something else
  kNotRun = 8,             ///< an earlier step failed
  kInvalidInput = 9,       ///< the task's files (URDF) or values the model rejects
};
const char* ToString(StepStatus status);

struct StepReport {
  TaskCommandType type = TaskCommandType::kLook;
  int line = 0;  ///< the task file's line
  StepStatus status = StepStatus::kNotRun;
  std::string message;
  /// The controller's computing (planning, IK, perception), CPU s: the process's CPU time over
  /// the step less the simulator's (rendering, motion integration, the world audit, the
  /// fingers' simulated stall). Process CPU, not the thread's: OpenCV gives part of its work to
  /// a TBB worker thread (compute_clock.h). A sleep or a wait for the CPU is not in it.
  double compute_s = 0;
  /// The same in wall clock (the steady clock less the simulator's wall time): what a person
  /// waits on this machine, inflated by its load; kept beside compute_s.
  double compute_wall_s = 0;
  double sim_s = 0;      ///< simulated time (motion) of the step
  /// Where compute_s went: named parts (e.g. "candidates", "plan", "execute", "servo"), in the
  /// order first met, CPU seconds of controller computing each (the simulator's rendering and
  /// motion excluded, as in compute_s); their sum is at most compute_s, the rest is the
  /// runner's own bookkeeping between them. A dotted name is a sub-part of the part before the
  /// dot, included in it ("servo.ik", "servo.detect": the servo's IK and tag detection).
  std::vector<std::pair<std::string, double>> compute_parts_s;
  // Planner figures (the step's main plan; zero if it planned nothing).
  int plans = 0;
  /// Planned moves made unpadded because the padded plan failed (RunOptions::transit_padding_m;
  /// each says why in a "plan_padding" event).
  int unpadded_plans = 0;
  std::string plan_status;
  double planning_time_s = 0, joint_path_length_rad = 0, hand_path_length_m = 0;
  int goal_samples_tried = 0, goal_samples_valid = 0;
  double trajectory_duration_s = 0;
  // look
  bool mug_found = false;
  Eigen::Vector3d mug_center_W = Eigen::Vector3d::Zero();  ///< believed
  double handle_direction_rad = 0;                          ///< believed
  int map_cells = 0;
  /// The largest turn the look gave its belief of the camera's orientation to make the table
  /// it saw level (the runner's LevelCameraOnTable: the camera's roll/pitch error measured on
  /// the table, known horizontal), rad; -1 when no view saw a table to level on.
  double camera_level_rad = -1;
  int look_views = 0;  ///< frames the look captured (the table's views, then the mug's)
  // grasp
  int candidates = 0, candidates_feasible = 0;
  /// Servo corrections (moves made from an observation, ServoResult::correction_moves) to reach
  /// the grasp target: the servo at the grasp's, the "<= 5 corrections" (the learned
  /// correction it starts from was found at the pre-grasp: the thesis's E_c).
  int corrections = 0;
  int corrections_pregrasp = 0;  ///< the same for the servo at the pre-grasp (all candidates)
  /// Every arm move of both servos: corrections, and each servo's one settle or learned move.
  int servo_moves = 0;
  /// The last servo ended within its stopping tolerance (ServoOptions::tolerance_m / _rad: the
  /// one rule; else it ended within the step's safe bound after max_corrections, which the
  /// report states).
  bool servo_converged = false;
  /// Servo error: true grasp frame vs the target the controller aims at (truth), m / rad.
  double servo_error_m = -1, servo_error_rad = -1;
  /// Observed (controller side): the tag-derived grasp frame vs the target at the servo's end.
  double observed_error_m = -1, observed_error_rad = -1;
  /// Grasp error: true grasp frame vs the true handle's grasp pose (position on the bar's axis
  /// at mid-height), m (truth).
  double grasp_error_m = -1;
  bool fingers_on_handle = false;
  // lift
  double mug_lift_m = 0;  ///< how far the true mug rose (truth)
  // calibrate (self_calibration.h)
  std::string calibration_status;      ///< SelfCalibrationStatus, then the fit's status
  int calibration_observations = 0, calibration_poses = 0, calibration_iterations = 0;
  /// The fit's residual RMS over the observations, before and after (m, rad; -1: no fit).
  double calibration_rms_before_m = -1, calibration_rms_before_rad = -1;
  double calibration_rms_after_m = -1, calibration_rms_after_rad = -1;
  /// Truth (CalibrationTruthError at the midpoints between observed poses): the grasp frame in
  /// the camera frame, the model before / the calibrated model after vs the world robot.
  double calibration_true_before_m = -1, calibration_true_before_rad = -1;
  double calibration_true_after_m = -1, calibration_true_after_rad = -1;
  /// Truth, after a grown fit: the calibrated model's camera (optical frame) in base_link vs
  /// the world's at the head pose the fit was placed on the known table from, before and after
  /// that placement (m, rad; -1: not placed). The fit alone does not claim it (calibration.h).
  double calibration_camera_before_m = -1, calibration_camera_before_rad = -1;
  double calibration_camera_after_m = -1, calibration_camera_after_rad = -1;
};

struct RunEvent {
  double t_s = 0;    ///< simulated time
  std::string kind;  ///< "plan", "execute", "servo_correction", "close", "grasp", "lift", ...
  std::string detail;
};

/// The run's record, for the viewer: the model's trajectory (encoders) and the world robot's
/// true configuration at the same times, the events, and the map's path.
struct RunRecord {
  std::vector<std::string> joint_names;  ///< the columns of q_model / q_world (arm, fingers)
  std::vector<double> t_s;
  std::vector<Eigen::VectorXd> q_model;  ///< encoders
  std::vector<Eigen::VectorXd> q_world;  ///< the world robot's true joint outputs
  std::vector<RunEvent> events;
  std::string map_path;  ///< the OctoMap written (empty without an output folder)
};

struct TaskResult {
  /// Every step kOk AND no executed world state collided (world_collisions == 0): a step that
  /// reports ok while the world robot touched something is not a success.
  bool success = false;
  std::vector<StepReport> steps;
  RunRecord record;
  /// The steps' compute_s (CPU) and compute_wall_s summed, and their simulated time.
  double compute_s = 0, compute_wall_s = 0, sim_s = 0;
  /// The controller's setup before the first step, CPU s (not in compute_s): the planning
  /// checker's first build for the model, whose apart-proofs of the robot's own pairs depend on
  /// the model alone (once per model; a calibrated model's are searched in its calibrate step).
  double setup_compute_s = 0;
  /// Executed world states touching anything (other than the held handle) found by the dense
  /// re-check of the world robot's recorded path against the true scene; and how many
  /// states were checked.
  int world_collisions = 0, world_states_checked = 0;
  std::string first_world_collision;  ///< "body / body at t" of the first, if any
  /// `world perturb`: the draws made until a world robot whose home touches neither its own
  /// body nor the scene (DrawWorldRobot; 1: the task's seed stood), and the seed of the world
  /// used (RedrawSeed of the task's world seed). 0 and 0 for another world source.
  int world_draws = 0;
  std::uint64_t world_seed_used = 0;
  /// Files written (absolute or as given), empty when not written.
  std::string camera_png, scene_png, map_bt, trajectory_csv, world_trajectory_csv;
};

struct RunOptions {
  std::string out_dir;  ///< where the PNGs, map and CSVs go; empty: nothing written
  /// The model URDF when the task says `default` (the shipped robot; found by the caller).
  std::string default_urdf;
  double plan_time_limit_s = 2.0;
  /// > 0: the planned moves' simplification budget, s of wall clock (PlanOptions::
  /// simplify_time_s). Its rounds (PlanOptions::simplify_rounds) end a normal plan's
  /// simplification long before it, so the path does not depend on the machine's load; a plan
  /// that reaches it says so in its "plan" event.
  double plan_simplify_time_s = 1.0;
  /// Padding over the perceived table's top (m, >= 0; 0: none) for the planned moves made with
  /// nothing held (to a pre-grasp, home): they are planned in the planning world plus a guard
  /// box, the table top raised by this much over the extent of its map cells. When no such plan
  /// is found (the start or the goal within the padding, no path) the move is planned unpadded,
  /// said in a "plan_padding" event and counted in StepReport::unpadded_plans. The servo, the
  /// approach and the lift are not padded. The default is the bound assumed on what backlash
  /// compensation leaves of the hand's vertical error against the perceived table: the default
  /// miscalibration's (PerturbUrdf 3 mm / 0.01 rad; the head's error moves the perceived table
  /// too), 15 mm, between the median (10.9 mm) and the 95th percentile (31.8 mm) s6-transit
  /// measured over hand poses above the table; 30 mm puts the hand at home within it of the map.
  double transit_padding_m = 0.015;
  /// Before the grasp step refuses a mug: the look's frames placed on the known table's
  /// outline (perception/table_outline.h), the look redone from them and the candidates
  /// searched again there (grasp_task.cpp RegisteredLook). On by default (session 14): bench
  /// seed 1 task 18 and seed 2 task 25, wrong refusals without it, are grasped and lifted; it
  /// runs only on a mug the look's own search refuses. Seed 1 task 15 (whose truth has no grasp
  /// by the runner's search: its nearest candidate fails the approach's 1e-3 rad end check by
  /// 1.3 mrad) is then attempted, grasped and lifted, and its transit touches the table (26
  /// states, the world hand 53.5 mm / 0.117 rad off the model at the pre-grasp; README, session
  /// 14 s14-look). false: the look's search alone decides (`shelly bench grasp
  /// --no-table-outline`).
  bool refusal_table_outline = true;
  /// The transit to a grasp's pre-grasp, while no servo has observed the hand yet in the task
  /// (ServoState::targets_served 0): first to an observation pose, the pre-grasp moved back
  /// along the approach axis (the tool-axis retreat from the pre-grasp, checked in the planning
  /// world), a servo there (the camera measures the hand: the discrepancy D, the thesis's E_c),
  /// then the tool-axis line from that servo's belief to the pre-grasp, checked in the planning
  /// world. The world arm is off the model by up to ~90 mm there at the default noise (bench
  /// seed 4 task 23: 89.5 mm observed at the pre-grasp), and a transit judged on the model
  /// passed the true mug within that error (README, "the transit observed first"). The plan is
  /// judged against the arm's error bound (the noise model's, ArmErrorBoundM in the runner),
  /// which every pre-grasp's clearance is under at the default noise: every transit observes
  /// first. The observation pose is raised until the model's hand is clear of the perceived
  /// table by that bound, and the move there is planned with the bound kept over and beside the
  /// table (the runner's ObserveRaised; bench seed 1 task 4's move to an unraised observation
  /// pose touched the table: 430 states); the line from it down to the pre-grasp is made after
  /// the servo there. 0.06 m by default (it removes the colliding states of bench seed 2 task 8,
  /// seed 3 task 8 and seed 4 tasks 21 and 23); 0 turns it off (the transit goes straight to
  /// the pre-grasp; `--transit-observe 0`). Off at the session-14 merge because two lifts after
  /// it went wrong (seed 2 task 18's mug 85.8 mm of 100, seed 1 task 10's 116.6 mm): the
  /// arm then reaches the grasp with more gears' sides unknown, and the lift counted its rise
  /// from the encoders and trusted the assumed bands; it now counts from the believed outputs
  /// and the camera measures the rise (the runner's Lift, LiftTopUp).
  double transit_observe_backoff_m = 0.06;
  int max_corrections = 5;
  /// Called with a short line at each stage (the CLI prints it on a terminal).
  std::function<void(const std::string&)> progress;
};

/// Runs the task. Expected failures are step statuses (the steps after a failed one are
/// kNotRun); a URDF or mesh that cannot be read throws (ik::ModelError, collision::
/// CollisionError, perception::PerceptionError) before any motion, and so does a RunOptions
/// transit field out of its range (std::invalid_argument naming it).
TaskResult RunTask(const TaskSpec& spec, const RunOptions& options);

/// The joints (chain order) a move of net joint change `d` turns against `sides` (+1 / -1 per
/// joint: the side its gears sit on), by more than 1e-9 rad.
std::vector<int> AgainstSides(const Eigen::VectorXd& d, const Eigen::VectorXd& sides);
/// The sides a move of net change `d` turns each joint (+1 / -1), `sides` where d moves it by
/// at most 1e-9 rad.
Eigen::VectorXd ApproachSides(const Eigen::VectorXd& d, const Eigen::VectorXd& sides);

/// The noise model's bound (m) on how far the world's grasp frame stands from the model's,
/// relative to the perceived mug, before any observation (the runner's observe-first trigger,
/// RunOptions::transit_observe_backoff_m), at `arm` (base_link -> grasp_frame) configuration q
/// (the rest of `model` at home, `head` (base_link -> the camera) at head_q, the look's head
/// pose): 2 times the RMS error of the perturbation (DefaultPerturbedJoints, each origin's xyz
/// sigma_t_m per axis and rpy sigma_r_rad per angle, untruncated: each origin on the grasp
/// frame's path moves it by its offset and its rotation about the origin's point, each on the
/// camera's path moves the perceived mug_center_B so; with SigmaReading::kEndFrames sigma is
/// the end frames' RMS itself), plus the gears' play the observer cannot know (the true band
/// 0.5-1.5 of the assumed band_rad, chain order: a quarter of it per arm joint, about its axis
/// at its lever, summed). The factor 2 is an assumption; arm_error_bound_test measures it
/// against seeded perturbed worlds.
double ArmErrorBoundM(const ik::RobotModel& model, const ik::KinematicChain& arm,
                      const Eigen::VectorXd& q, const Eigen::VectorXd& band_rad,
                      const ik::KinematicChain& head, const Eigen::Vector2d& head_q,
                      const Eigen::Vector3d& mug_center_B, double sigma_t_m, double sigma_r_rad,
                      SigmaReading sigma_at);

/// The lift's motor path after the backlash take-up: each waypoint (chain order, rad) plus the
/// take-up's `shift` (motor minus believed output's side of the band). Per joint, how far that
/// shifted path passes [lower, upper] at its worst, rad (0: within).
Eigen::VectorXd LiftLimitOvershoot(const std::vector<Eigen::VectorXd>& path,
                                   const Eigen::VectorXd& shift, const Eigen::VectorXd& lower,
                                   const Eigen::VectorXd& upper);
/// The shifted path, each joint held at its limit where the shift takes it past (a motor cannot
/// pass its limit: its output then stops short of the unshifted path by at most |shift|; the
/// runner's lift says so in a "lift_limit" event with LiftLimitOvershoot's figure).
std::vector<Eigen::VectorXd> ShiftedWithinLimits(std::vector<Eigen::VectorXd> path,
                                                 const Eigen::VectorXd& shift,
                                                 const Eigen::VectorXd& lower,
                                                 const Eigen::VectorXd& upper);

/// LiftMotorPath's figures.
struct LiftMotorPathOptions {
  double spacing_m = 0.005;         ///< the line's rise between waypoints
  double catch_up_from_m = 0.02;    ///< the catch-up starts at this rise
  double catch_up_over_m = 0.02;    ///< and is complete this much higher
  double reverse_rad = 1e-4;        ///< a joint turns back once the line goes back this far
};
struct LiftMotorPathResult {
  std::vector<Eigen::VectorXd> path;           ///< the motors' path (chain order, rad)
  std::vector<std::pair<int, int>> reversed;   ///< (joint, waypoint) where the line first turns a joint back
};
/// The lift's motor path after the backlash take-up, from the model's lift line `line` (joint
/// paths from the encoders, chain order), `dir` the way the line first turns each joint (0:
/// never), `shift` the take-up's motor move (encoders after it minus line.front()) and
/// `assumed_shift` the move that would cross each joint's assumed band `band` to dir's side.
/// Each waypoint is ShiftedWithinLimits's; per joint, with a(k) rising 0 -> 1 from
/// catch_up_from_m over catch_up_over_m of rise, rest = assumed_shift - shift:
/// - while the line turns the joint dir's way: crossed short (dir x rest > 0), the motor gains
///   a(k) x rest; crossed past (dir x rest < 0), it waits where it stands until w + rest (the
///   assumed crossing's line) passes it, never turned back;
/// - once the line turns the joint back by more than reverse_rad (and at each later turn),
///   the motor goes (by a(k)) to the assumed band crossed the new way: the line plus rest minus
///   dir x band; so no joint is held while the line turns it back (a held motor left bench seed
///   1 task 35's mug 41 mm up for 100).
/// Every value is clamped to [lower, upper].
LiftMotorPathResult LiftMotorPath(const std::vector<Eigen::VectorXd>& line,
                                  const Eigen::VectorXd& dir, const Eigen::VectorXd& shift,
                                  const Eigen::VectorXd& assumed_shift, const Eigen::VectorXd& band,
                                  const Eigen::VectorXd& lower, const Eigen::VectorXd& upper,
                                  const LiftMotorPathOptions& o = {});

/// How each joint may move in the lift's first part (PreLiftPath), chain order.
enum class PreLiftFreedom { kLocked = 0, kUpOnly = 1, kDownOnly = 2, kFree = 3 };
/// The lift's first part, made only of joint motions whose gears need no take-up: the tool (the
/// chain's tip, e.g. grasp_frame) rises `height_m` along the root's +z in steps of `step_m`,
/// its roll and pitch (the root's x and y rotations) held at q0's, its yaw free. A joint moves
/// only as `freedom` allows it (kUpOnly: its angle never decreases along the path, ...;
/// kLocked: never). Each Newton iteration of a step: the least joint motion of five joints that
/// also holds the tool's x and y (straight up), each turned only its way, within the limits;
/// when no five can, three joints with x and y free (a nonnegative combination of their signed
/// Jacobian columns; by Caratheodory three suffice when any combination does), the triple moving
/// the tool least sideways. Returns q0 then one configuration per step reached: it ends early
/// at the first step that cannot be made so within 1e-5 m / 1e-4 rad (e.g. at q0 itself when
/// fewer than three joints may move) or that moves the tool sideways more than twice its rise
/// (a slide of the mug, not a lift).
std::vector<Eigen::VectorXd> PreLiftPath(const ik::KinematicChain& chain, const Eigen::VectorXd& q0,
                                         const std::vector<PreLiftFreedom>& freedom,
                                         double height_m, double step_m);

/// Where the empty fingers' meshes meet (rightFinger1 = -theta, rightFinger2 = +theta), rad:
/// FCL on the shipped meshes (tests/collision/hand_test.cpp bisects it to 1e-5 rad: 0.1886).
/// The mug handle's 12 mm bar stops the pads at 0.1091 rad.
constexpr double kFingersMeetRad = 0.1886;
/// A finger encoder within this of kFingersMeetRad (or past it) closed on air, rad: the stall
/// leaves the encoder up to half the finger's dead-band (2.2 mrad) plus one stall check's
/// travel (2.5 mrad) past the meeting angle; a finger on the handle stops 0.08 rad short.
constexpr double kFingersOnAirMarginRad = 0.01;

/// What CloseSimulatedFingers did.
struct FingerCloseResult {
  double q1_rad = 0, q2_rad = 0;  ///< the finger encoders at the end (rightFinger1, 2)
  /// Truth: what each finger touches at the end: "" nothing, else the handle, another world
  /// object, or the other finger's link (rightFinger2_link / rightFinger1_link).
  std::string on1, on2;
  bool fingers_on_handle = false;  ///< truth: both on `handle`
  /// kNotRun: closed on something short of where the fingers meet (the grasp goes on);
  /// kGraspMissed: a finger stopped on a world object other than the handle (truth, named in
  /// the message), or the encoders read a close to within kFingersOnAirMarginRad of
  /// kFingersMeetRad (the controller's "closed on air").
  StepStatus status = StepStatus::kNotRun;
  std::string message;
};

/// The grasp's close on the simulated Shelly: both finger motors close at 0.5 rad/s towards
/// 0.30 rad; every 5 ms (2.5 mrad of travel) each finger's meshes are checked against the
/// world's objects and the other finger (truth), and a finger that touches one stalls there
/// (its motor is commanded to where it is). The fingers stall on each other as a real hand's
/// do, so an empty close stops at kFingersMeetRad (within one check), never at the travel's end.
/// Steps `arm` (which must drive world's arm: the runner passes its recording arm).
/// @throws BackendError if the arm has no rightFinger1 / rightFinger2 motor;
///         collision::CollisionError if the world robot has no finger link.
FingerCloseResult CloseSimulatedFingers(SimWorld* world, ArmBackend* arm,
                                        std::shared_ptr<const collision::RobotGeometry> geometry,
                                        const collision::AllowedCollisionMatrix& acm,
                                        const std::string& handle);

/// The record as two CSV files: `t,<joint>...` (the model: encoders) and the same columns for
/// the world robot's true configuration. Returns false with `error` set on failure.
bool WriteRecordCsv(const RunRecord& record, const std::string& model_csv,
                    const std::string& world_csv, std::string* error);

}  // namespace shelly::executor
