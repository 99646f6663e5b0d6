// The dense collision audit of an executed motion, on the WORLD side (truth, for tests and
// `shelly bench grasp` only; the controller never sees it): the world robot's true
// configurations as the simulation passed through them, against the true scene.
//
// Between two consecutive recorded states the whole configuration (arm, fingers, head) is
// interpolated linearly in n = max(1, ceil(DisplacementBound / max_step_m)) steps, so that no
// point of any audited body moves more than max_step_m (default 1 mm) between two checks, and
// every interpolated state goes to the checker's EXHAUSTIVE FCL check (no cull, no pre-check).
// Audited: every body moved by the arm chain's joints (root_link -> tip_link: the arm, the
// hand, the fingers, the tag plate, objects attached to them) against the rest of the robot
// (pairs the ACM does not allow), against each other, and against every world object. Pairs
// in `allowed` (a grasped handle against the fingers) are not counted; an object attached to a
// link (World::Attach: the lifted mug) may touch that link and its touch_links, as in the
// checker.
#pragma once

#include <Eigen/Core>
#include <limits>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "shelly/collision/allowed_collision_matrix.h"
#include "shelly/collision/collision_checker.h"
#include "shelly/collision/robot_geometry.h"
#include "shelly/collision/world.h"
#include "shelly/ik/robot_model.h"

namespace shelly::executor {

/// Two bodies allowed to touch: names as CollisionChecker::body_name gives them (a robot
/// link's name, a world object's name); order does not matter. A contact deeper than
/// max_depth_m (FCL's penetration depth) still counts: e.g. a carried mug resting on the table
/// (kRestingDepthM) but not pressed into it.
struct AllowedContact {
  std::string body_a, body_b;
  double max_depth_m = std::numeric_limits<double>::infinity();
};

/// A carried object's contact no deeper than this is resting on what it touches, metres (the
/// runner's audit and the bench's).
constexpr double kRestingDepthM = 0.0005;

struct CollisionAuditOptions {
  std::string root_link = "base_link";
  std::string tip_link = "grabPositionHandR";  ///< the chain whose moved bodies are audited
  double max_step_m = 0.001;                   ///< > 0: largest move of any point between checks
  std::vector<AllowedContact> allowed;         ///< contacts not counted
};

struct CollisionAuditReport {
  int segments = 0;          ///< recorded states after the first (motions checked)
  long long states = 0;      ///< states checked (recorded and interpolated)
  long long colliding = 0;   ///< of them, touching something not allowed
  double first_time_s = -1;  ///< time of the first colliding state; -1 if none
  /// Distinct colliding pairs, "a / b" (body names), in the order first found.
  std::vector<std::string> bodies;
  double max_bound_per_step_m = 0;  ///< largest DisplacementBound / n over the segments
};

/// An incremental audit: AddState after every simulation step (or with a whole recorded
/// trace). The world may change between two calls (an object attached, a pose set): the
/// motion from the previous state is checked in the world as it is at the call.
class CollisionAudit {
 public:
  /// `world_model`, `world` are not owned and must outlive the audit.
  /// @throws collision::CollisionError / ik::ModelError for an unknown chain link, and
  ///         std::invalid_argument for max_step_m not finite and > 0 or an allowed contact
  ///         naming no body of the robot or the world (at construction).
  CollisionAudit(const ik::RobotModel& world_model,
                 std::shared_ptr<const collision::RobotGeometry> geometry,
                 collision::AllowedCollisionMatrix acm, const collision::World* world,
                 CollisionAuditOptions options = {});
  ~CollisionAudit();
  CollisionAudit(CollisionAudit&&) noexcept;

  /// The next true state: `q_world` the world model's whole configuration (size
  /// num_positions(), finite), `t_s` its time (not before the previous state's). The first
  /// state is checked alone; each later one checks the motion from the previous state (its
  /// start excluded, being the previous end).
  /// @throws std::invalid_argument naming the field for a wrong size, a non-finite value or
  ///         a time going back.
  void AddState(double t_s, const Eigen::VectorXd& q_world);
  /// Replaces the allowed contacts for the motions that follow.
  /// @throws std::invalid_argument for a name that is no body.
  void SetAllowed(const std::vector<AllowedContact>& allowed);

  const CollisionAuditReport& report() const;

  /// Upper bound on how far any point of any audited body (attached objects included) moves
  /// along the straight motion q0 -> q1 of the whole configuration, metres: sum over the
  /// world model's movable joints of |dq_j| R_j, R_j bounding the distance from joint j's
  /// origin to any audited point below it (joint offsets down the tree plus the body's radius
  /// about its link; a prismatic joint: |dd| plus its travel in R of the joints above it).
  /// Tested point by point (every mesh vertex) along seeded motions of arm, fingers and head.
  double DisplacementBound(const Eigen::VectorXd& q0, const Eigen::VectorXd& q1) const;

  /// One whole configuration as the audit judges it (not recorded in the report): {true,
  /// "a / b"} naming a contact that is not allowed, or {false, ""}.
  /// @throws std::invalid_argument for a wrong size or a non-finite value.
  std::pair<bool, std::string> Judge(const Eigen::VectorXd& q_world);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace shelly::executor
