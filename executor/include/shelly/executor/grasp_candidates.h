// Where to grasp a mug by its handle: a ranked list of side grasps of the handle's outer bar,
// each with its grasp and pre-grasp configurations, the straight tool-axis approach between
// them, and a servo pose (the pre-grasp) scored by how well the head camera sees the hand's tag.
// Model side only: it sees the controller's RobotModel, the collision world the controller
// believes (through the caller's CollisionChecker) and the perceived mug, never the world robot.
//
// The candidates (all in base_link B, metres, radians):
//   - the grasp frame G (`grasp_frame`, contract of issue 10: origin between the fingertip pads
//     with the fingers open, +z the approach, +x the closing direction) has its origin on the
//     outer bar's axis at the handle's mid-height: PerceivedMug::BarAxisPoint_B();
//   - the approach direction z_G = (cos t cos psi, cos t sin psi, -sin t): tilted down by t (each
//     of GraspOptions::tilts_rad) at the azimuth psi = handle_direction + pi + alpha, where alpha
//     (the approach offset) runs from -max_approach_offset_rad to +max_approach_offset_rad in
//     steps of approach_step_rad: alpha = 0 points at the bar from straight outside the mug, ±90°
//     along the tangent; x_G = s (-sin psi, cos psi, 0) horizontal (s = ±1: the two ways round
//     the hand can hold the bar), y_G = z_G × x_G, so the bar lies in G's y-z plane (y_G along
//     the bar exactly when t = 0, within t of it otherwise);
//   - the pre-grasp X_BGpre = X_BG · translation(0, 0, -pregrasp_distance_m) (default 0.08 m).
// Enumeration order (the candidate's `index`): tilts outer, then alpha ascending, then s = +1,
// -1; tried = their number (3 tilts × 13 offsets × 2 = 78 with the defaults).
//
// Each candidate passes, in order (the first failed stage is where it is counted; a candidate
// with several IK solutions is counted at the furthest stage any of them reached):
//   1. IK: LmIkSolver POSE6D of grasp_link (deterministic: max_time_s = 0, ik_max_iterations,
//      its own seeded restarts), first from the chain's home: a pose that solve does not reach
//      is rejected by IK. A reached pose whose solution fails a later stage is solved again from
//      up to `ik_seeds - 1` seeds drawn uniformly within the limits by SplitMix64 from
//      (seed, index), for another branch: same seed, same list, whatever else is asked;
//   2. collision at the grasp: CollisionChecker::Check with every contact listed; every contact
//      must pair a touch link (default the two fingers) with a touch object (default the handle's
//      three boxes, AddMugToWorld's names: NOT the mug's body); anything else rejects it. Then
//      every body of the clearance_links (default the fingers and the hand, rightWrist2_link;
//      the other links may touch nothing at all) must be at least min_body_clearance_m from each
//      of the clear_objects (default the mug's body; CollisionChecker::PairDistance at the
//      grasp): the candidate's body_clearance_m. Then the pre-grasp (found by the
//      tool-axis retreat of step 3) must be free of every contact and at least
//      min_pregrasp_clearance_m from everything (CollisionChecker::Distance);
//   3. approach: planning::PlanToolAxisMove retreats -pregrasp_distance_m along z_G from the grasp
//      configuration (this gives the pre-grasp configuration on the same IK branch), then moves
//      +pregrasp_distance_m from the pre-grasp: kOk both ways, and the forward move must end
//      within 1e-3 rad (every joint) of the grasp configuration. Every forward step's joint-space
//      motion is checked at states no body point moves more than approach_check_step_m apart
//      (CollisionChecker::DisplacementBound), each with the contact rule of stage 2 (the fingers
//      may touch the mug on the way in, nothing else may);
//   3b. with GraspOptions::body_margin_m > 0: the approach's states (every (size / 4)-th
//      waypoint and the last) keep each body of margin_links at least body_margin_m from each
//      body of robot_body_links (CollisionChecker::PairDistance): GraspCandidate::
//      arm_body_clearance_m; counted in rejected.body_margin;
//   4. visibility from the head camera at the pre-grasp (the servo pose): head_yaw and
//      head_pitch turned (Newton on the tag centre's angular offset from the optical axis,
//      within their limits, never beyond) so that the tag's centre is on the optical axis; then the tag (the black square,
//      tag_size_m, on `tag_link`'s z = 0 plane, outward normal tag_normal_T) must be fully inside
//      the image with image_margin_px to spare, its normal within max_view_angle_rad of the ray
//      to the camera, and at least min_visible_fraction of the pixels inside its projected square must
//      show `tag_plate_link` in a render of the model robot (perception's renderer labels, over
//      the tag's bounding box only): the arm hides nothing. Scene objects are not rendered (an
//      object between the head and the hand is not detected here). With more tags
//      (GraspOptions::more_tags: the hand's second plate by default) each is scored so and the
//      best view kept (GraspCandidate::tag).
// The survivors are ranked by score = cos(view angle) · visible fraction (1: the tag faces the
// camera, fully seen), ties in enumeration order.
//
// With no survivor the status is kNotGraspable, with the counts per stage and a reason naming
// the stage that stopped most candidates (and the most frequent colliding pair): decided before
// any motion. Bad input to Find (a non-finite or non-positive mug field, a checker over another
// chain, a clear object the checker's world lacks) is kInvalidInput naming the field; a bad
// option throws std::invalid_argument naming it, and a model without grasp_link, camera_link,
// tag_link, tag_plate_link, a more_tags link or a clearance link ik::ModelError, both at
// construction.
//
// Thread safety: one GraspCandidateFinder per thread (it owns an IK solver). Find does not
// modify the checker or its world; it uses one checker Context of its own per call.
#pragma once
#include <limits>

#include <Eigen/Geometry>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "shelly/ik/robot_model.h"
#include "shelly/perception/camera.h"

namespace shelly::collision {
class CollisionChecker;
class World;
}  // namespace shelly::collision
namespace shelly::perception {
struct Tabletop;
}  // namespace shelly::perception

namespace shelly::executor {

/// The mug as perception reports it (perception::Tabletop's fields) plus the handle's shape,
/// which perception does not measure (defaults: perception's simulated mug, issue 10's contract).
struct PerceivedMug {
  Eigen::Vector3d center_B = Eigen::Vector3d::Zero();  ///< the body cylinder's centre (half height)
  double radius_m = 0.04;                              ///< > 0
  double height_m = 0.10;                              ///< > 0
  double handle_direction_rad = 0.0;  ///< from the axis to the handle, about +z from +x of B
  /// Perception's grasp point (the handle loop's centre); only its z is used: the handle's
  /// mid-height, where the grasp frame's origin goes.
  Eigen::Vector3d handle_grasp_point_B = Eigen::Vector3d::Zero();
  double handle_bar_m = 0.012;    ///< > 0: the bars' square section
  double handle_reach_m = 0.030;  ///< > handle_bar_m: outer face of the outer bar beyond the wall
  double handle_top_below_rim_m = 0.015;     ///< >= 0: top of the top bar below the rim
  double handle_bottom_above_base_m = 0.020; ///< >= 0: bottom of the bottom bar above the base

  /// The outer bar's axis at the grasp height: centre + (radius + reach - bar / 2) · u in x-y
  /// (u = the handle direction), z of handle_grasp_point_B.
  Eigen::Vector3d BarAxisPoint_B() const;
  /// Unit vector from the mug's axis towards the handle (horizontal).
  Eigen::Vector3d HandleDirection_B() const;
  /// From perception's result. @throws std::invalid_argument unless the cup and its handle
  /// were found (handle_status kFound), naming what is missing.
  static PerceivedMug FromTabletop(const perception::Tabletop& tabletop);
};

/// Names AddMugToWorld gives the mug's objects.
struct MugObjectNames {
  std::string body = "mug";                   ///< a cylinder
  std::string handle_top = "mug_handle_top";  ///< three boxes: top bar, bottom bar, outer bar
  std::string handle_bottom = "mug_handle_bottom";
  std::string handle_bar = "mug_handle_bar";
  std::vector<std::string> all() const { return {body, handle_top, handle_bottom, handle_bar}; }
};

/// The least upward speed of any point of the mug's bottom rim (the circle of radius_m about
/// center_B - height_m / 2 · z, in B) moved rigidly with the twist (v_B, w_B) taken at the point
/// about_B: min over the whole circle of (v + w x (p - about)).z, in m/s (m per rad for a
/// Jacobian column). Exact, in closed form: v.z + (w x (centre - about)).z - radius · |w_xy|;
/// > 0 means every rim point rises (to first order).
double BottomRimLeastRise(const PerceivedMug& mug, const Eigen::Vector3d& v_B,
                          const Eigen::Vector3d& w_B, const Eigen::Vector3d& about_B);

/// Why AddMugToWorld and GraspCandidateFinder::Find refuse this mug ("PerceivedMug: field 'F'
/// ..."), or "" when they accept it: every field finite and in range, and the height leaving
/// room for the handle's outer bar (height - top_below_rim - bottom_above_base > 2 bars).
std::string ValidateMug(const PerceivedMug& mug);

/// Adds the perceived mug to the controller's world: the body as a cylinder, the handle as
/// three boxes (its top and bottom bars reaching handle_bar_m / 3 into the wall, so the handle
/// and the body leave no gap). @throws std::invalid_argument for an invalid mug (as Find).
void AddMugToWorld(const PerceivedMug& mug, collision::World* world,
                   const MugObjectNames& names = {});

struct GraspOptions {
  std::string grasp_link = "grasp_frame";  ///< the link whose pose is the grasp
  /// The grasp frame G in grasp_link L (identity: the link itself is the grasp frame).
  Eigen::Isometry3d X_LG = Eigen::Isometry3d::Identity();
  std::vector<double> tilts_rad = {0.0, 0.2617993877991494, 0.5235987755982988};  ///< in [0, pi/2)
  double approach_step_rad = 0.2617993877991494;         ///< > 0: 15°
  double max_approach_offset_rad = 1.5707963267948966;   ///< in [0, pi/2]: 90° includes tangents
  bool both_senses = true;                               ///< s = -1 too
  double pregrasp_distance_m = 0.08;                     ///< > 0, <= 0.5
  double approach_step_m = 0.005;                        ///< > 0: PlanToolAxisMove's step
  double max_joint_jump_rad = 0.1;                       ///< > 0: per tool-axis step
  double approach_check_step_m = 0.005;                  ///< > 0: dense check of the approach
  double min_pregrasp_clearance_m = 0.005;               ///< >= 0
  int ik_seeds = 4;                                      ///< >= 1: home + random seeds
  int ik_max_iterations = 200;                           ///< >= 1 per solve
  std::uint64_t seed = 1;                                ///< the random IK seeds
  /// >= 0. Stop once this many candidates survived (0: try all): `tried` then counts only the
  /// candidates enumerated so far, and the ranking is over those (the first survivors in
  /// enumeration order). For a caller that needs a few grasps within its compute budget.
  int max_candidates = 0;
  std::vector<std::string> touch_links = {"rightFinger1_link", "rightFinger2_link"};
  /// What the touch links may touch at the grasp and on the approach: the handle only.
  std::vector<std::string> touch_objects = {MugObjectNames().handle_top,
                                            MugObjectNames().handle_bottom,
                                            MugObjectNames().handle_bar};
  /// Objects every robot body must keep min_body_clearance_m from at the grasp (the fingers
  /// open, before they close): the mug's body. An object the world lacks is an error (Find:
  /// kInvalidInput naming it).
  std::vector<std::string> clear_objects = {MugObjectNames().body};
  /// The links whose clearance to clear_objects is measured (the ones that reach the mug).
  std::vector<std::string> clearance_links = {"rightFinger1_link", "rightFinger2_link",
                                              "rightWrist2_link"};
  /// >= 0. 5 mm: the servo's goal (1 mm) plus the grasp-error goal (3 mm) with 1 mm to spare,
  /// and no more than the pads' own margin about the 12 mm bar (5.7-7 mm each side, 5.1 mm along
  /// the pads), so an error the pads tolerate keeps the fingers off the body. Measured on the
  /// shipped hand (grasp_candidates_test): the near finger's clearance to a 40 mm mug's body is
  /// 13.1 / 11.0 / 9.9 mm straight at the bar (offset 0, tilt 0 / 15 / 30 deg), 9.3 / 7.2 / 6.0
  /// mm at 15 deg off, 1.1 mm or in the body at 30 deg and beyond (the tangents put a finger
  /// between the bar and the wall, 18 mm for a 14 mm finger).
  double min_body_clearance_m = 0.005;
  /// >= 0; 0 (the default): not applied. The arm's own body: a solution whose approach
  /// (PlanToolAxisMove's waypoints from the pre-grasp, every (size / 4)-th and the last) brings
  /// a body of margin_links nearer than this to a body of robot_body_links (the robot's fixed
  /// body, in the checker's robot) fails (stage 3b below), and the next IK seed is tried. The
  /// servo's corrections and the approach are judged on the model, whose upper arm stands off
  /// the world's (bench seed 4 task 2: rightElbow_link 1.4 mm from the chest screen on the
  /// model, 349 world states in it). The task runner sets 5 mm (every search it makes: the
  /// grasp, the look placed on the table's outline, the hidden handle's hypotheses); the bench's
  /// truth search keeps 0.
  double body_margin_m = 0.0;
  std::vector<std::string> margin_links = {"rightShoulder2_link", "rightShoulder3_link",
                                           "rightElbow_link", "rightForeArm_link"};
  std::vector<std::string> robot_body_links = {"chest_screen", "torso", "base_body"};
  // Visibility of the tag at the servo pose.
  bool require_visible_tag = true;  ///< false: stage 4 scores but never rejects
  std::string camera_link = "rgbd_optical_frame";
  std::string head_yaw_joint = "head_yaw_joint", head_pitch_joint = "head_pitch_joint";
  std::string tag_link = "hand_tag", tag_plate_link = "hand_tag_plate";
  /// Further tags on the hand (frame link, plate link; same size and normal convention): stage 4
  /// scores every tag, pointing the head at each in turn, and keeps the best view (one that
  /// passes first, then the highest score, then the earlier tag): GraspCandidate::tag says
  /// which. Default: the second plate on grasp_frame's -y side. Empty: tag_link alone.
  struct TagLinks {
    std::string tag_link, plate_link;
  };
  std::vector<TagLinks> more_tags = {TagLinks{"hand_tag2", "hand_tag2_plate"}};
  /// The tag face's outward normal in tag_link's frame (unit). Default -z: perception's tag
  /// frame (fiducials.h, libapriltag's convention) has z INTO the tag, and the shipped URDF's
  /// hand_tag follows it (tested: a camera on its -z side sees the plate, on +z the wrist).
  Eigen::Vector3d tag_normal_T = -Eigen::Vector3d::UnitZ();
  double tag_size_m = 0.070;                        ///< > 0: the black square's side
  perception::Intrinsics intrinsics;                ///< the model's camera (640 × 480)
  double image_margin_px = 4.0;                     ///< >= 0
  double max_view_angle_rad = 1.0471975511965976;   ///< in (0, pi/2]: 60°
  double min_visible_fraction = 0.99;               ///< in [0, 1]
  /// Joints outside the arm and the head (left arm, fingers) for FK and rendering, size
  /// model.num_positions(); empty: the model's home. The arm's and head's entries are ignored.
  Eigen::VectorXd q_model_rest;
};

enum class GraspStatus {
  kOk = 0,            ///< at least one candidate
  kNotGraspable = 1,  ///< none survived: see counts and reason
  kInvalidInput = 2,  ///< see message: which field and why
};
const char* ToString(GraspStatus status);

/// Where each stage stopped candidates (GraspCandidatesResult::rejected).
struct GraspRejections {
  int ik = 0;             ///< no converged IK solution
  int ik_unreachable = 0; ///< of those, every solve said kUnreachable (beyond the arm's reach)
  int collision = 0;      ///< grasp or pre-grasp in collision, or the pre-grasp too close
  /// Of those, at the grasp: a robot body within min_body_clearance_m of a clear object (and
  /// no other contact rule broken).
  int body_clearance = 0;
  int approach = 0;       ///< retreat, approach or the approach's dense check failed
  /// The approach within GraspOptions::body_margin_m of the robot's own body (3b).
  int body_margin = 0;
  int visibility = 0;     ///< the tag not fully seen, too oblique or hidden by the arm
};

struct GraspCandidate {
  int index = 0;                      ///< enumeration order (see the top of the file)
  double tilt_rad = 0.0;              ///< t
  double approach_offset_rad = 0.0;   ///< alpha: 0 straight at the bar from outside, ±pi/2 tangent
  double approach_yaw_rad = 0.0;      ///< psi, in (-pi, pi]
  int sense = 1;                      ///< s
  Eigen::Isometry3d X_BG = Eigen::Isometry3d::Identity();     ///< the grasp
  Eigen::Isometry3d X_BGpre = Eigen::Isometry3d::Identity();  ///< the pre-grasp (servo pose)
  Eigen::VectorXd q_grasp;     ///< the arm (CollisionChecker::chain() order), radians
  /// Likewise; its FK is X_BGpre within PlanToolAxisMove's step tolerance (each component
  /// 1e-5 m, 1e-4 rad), q_grasp's is X_BG within the IK's 1e-6.
  Eigen::VectorXd q_pregrasp;
  std::vector<Eigen::VectorXd> approach;  ///< PlanToolAxisMove's waypoints, q_pregrasp first
  int ik_seed = 0;                        ///< which seed gave q_grasp (0: home)
  double pregrasp_clearance_m = 0.0;      ///< CollisionChecker::Distance at q_pregrasp
  /// The least distance over the approach (3b's states) from a margin link to the robot's
  /// fixed body; +inf when GraspOptions::body_margin_m is 0 (not measured).
  double arm_body_clearance_m = std::numeric_limits<double>::infinity();
  /// At q_grasp: the least distance from a body of clearance_links to any of clear_objects
  /// (+inf with none), >= min_body_clearance_m; body_clearance_link: the link of that least.
  double body_clearance_m = 0.0;
  std::string body_clearance_link;
  // The servo pose's view of the tag.
  double head_yaw_rad = 0.0, head_pitch_rad = 0.0;  ///< within their limits
  /// The head's pointing converged: the tag centre's two angles off the optical axis (camera
  /// frame, atan x/z and atan y/z) each within 1e-6 rad, so the angle between the ray to it
  /// and the axis within 1.5e-6 rad (false: a head joint stopped at its limit, the tag was
  /// behind the camera's plane, or 30 Gauss-Newton steps did not get there).
  bool head_centred = false;
  Eigen::Isometry3d X_BC = Eigen::Isometry3d::Identity();  ///< camera (optical frame)
  Eigen::Isometry3d X_BTag = Eigen::Isometry3d::Identity();
  double tag_distance_m = 0.0;
  double view_angle_rad = 0.0;   ///< tag face's outward normal vs the ray from it to the camera
  bool tag_in_image = false;     ///< all four corners inside the image with the margin
  double visible_fraction = 0.0; ///< of the tag's pixels showing the plate (0 if not in image)
  Eigen::Vector2d tag_center_px = Eigen::Vector2d::Zero();
  double score = 0.0;            ///< cos(view angle) · visible fraction
  /// ViewFrom with ring_px > 0: the least distance (pixels) from the judged square to a robot
  /// surface in front of the tag's plane; +inf if none within the ring (or not measured).
  double occluder_px = std::numeric_limits<double>::infinity();
  /// The tag the view fields are about: 0 GraspOptions::tag_link, k >= 1 more_tags[k - 1].
  int tag = 0;
};

struct GraspCandidatesResult {
  GraspStatus status = GraspStatus::kInvalidInput;
  std::string message;  ///< kInvalidInput: the field; kNotGraspable: the reason with numbers
  std::vector<GraspCandidate> candidates;  ///< best first
  int tried = 0;
  GraspRejections rejected;
  int ik_solves = 0;          ///< LmIkSolver::Solve calls for the grasp poses
  double time_s = 0.0;        ///< wall-clock time of Find
};

class GraspCandidateFinder {
 public:
  /// Keeps copies of the chains (base_link to grasp_link and to camera_link) and the robot's
  /// render meshes. @throws ik::ModelError for a link or joint the model lacks;
  /// perception::PerceptionError / collision::CollisionError for a missing mesh;
  /// std::invalid_argument for a bad option (naming it).
  GraspCandidateFinder(const ik::RobotModel& model, GraspOptions options = {});
  ~GraspCandidateFinder();
  GraspCandidateFinder(GraspCandidateFinder&&) noexcept;

  const GraspOptions& options() const;

  /// The ranked candidates for `mug` against `checker`'s world (which should hold the mug:
  /// AddMugToWorld; an OctoMap in it should not hold the mug's cells, which count as any other
  /// obstacle: the touch rule names objects, and an OctoMap is one object). The checker's chain must have the arm joints of base_link -> grasp_link,
  /// in that order (its tip may differ, e.g. grabPositionHandR). Never throws for bad input.
  GraspCandidatesResult Find(const PerceivedMug& mug, const collision::CollisionChecker& checker);

  /// The grasp frame's pose for an arm configuration (chain order), by FK.
  Eigen::Isometry3d GraspPose(const Eigen::VectorXd& q_arm) const;

  /// Stage 4 alone for an arm configuration (chain order, size 7): the head angles, camera and
  /// tag poses and the view fields of GraspCandidate (head_yaw_rad ... score); the other
  /// fields are left as they are in the returned value's defaults.
  GraspCandidate ViewAt(const Eigen::VectorXd& q_arm);
  /// Stage 4's view of tag `tag` (0: tag_link, k >= 1: more_tags[k - 1]) for an arm
  /// configuration (chain order) from a GIVEN head pose (yaw, pitch; rad, not centred:
  /// head_centred false), the square judged (in the image with image_margin_px, unhidden by the
  /// model robot) of side square_m about the tag's centre (0: tag_size_m; larger takes in the
  /// white margin the detector needs around the black square). @throws std::invalid_argument for
  /// a non-finite input, a tag out of range or a negative square or ring. ring_px > 0: also
  /// GraspCandidate::occluder_px, the least image distance from the square to a rendered robot
  /// surface more than 5 mm in front of the tag's plane, searched within ring_px of it (0 when
  /// such a surface hides part of the square; +inf when none is within the ring).
  GraspCandidate ViewFrom(const Eigen::VectorXd& q_arm, const Eigen::Vector2d& head_q, int tag,
                          double square_m = 0.0, double ring_px = 0.0);
  /// Whether ViewAt's fields pass stage 4 (in image, angle, visible fraction).
  bool TagVisible(const GraspCandidate& view) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace shelly::executor
