// State and motion validity for one kinematic chain (the right arm by default) of the robot:
// the chain's bodies against the rest of the robot (pairs not allowed by the ACM) and against
// every world object, with exact FCL narrowphase behind an AABB cull and, by default, a
// conservative pre-check (CheckerOptions::sphere_precheck) that only ever skips pairs FCL would
// find free: Check's answer is CheckExhaustive's.
//
// Threads: the checker is immutable after construction; each thread makes its own Context
// (FK buffers and FCL objects) with MakeContext(). Geometry is shared and read-only: a
// Context's FCL objects are copies of each CollisionShape's object, so neither MakeContext nor
// a check writes to anything another thread reads. Tested under ThreadSanitizer (`ctest
// --preset tsan -L collision`, 4 threads against 1) and, because TSan cannot see writes made
// inside libfcl (built without it), by a geometry that counts FCL's writes of its bounding
// box (geometry_test). The world may only change while no check runs; contexts resynchronise
// when its version moves.
//
// Allocation: Check of a free state, DisplacementBound and CheckMotion of a free motion
// allocate nothing (counted: operator new and malloc) against the robot and world meshes.
// Against world primitives FCL 0.7 itself allocates in its mesh-vs-shape narrowphase, none of
// it ours: 2 per fcl::collide call that reaches a box, cylinder or sphere (the fit of the shape's
// bounding volume; the pre-checked Check and CheckMotion fit a fixed object's volume once and
// skip these, CheckExhaustive and the checker without the pre-check do not), plus 2 per mesh
// triangle it then tests against a box or cylinder (libccd's GJK objects); none for a
// half-space. Against an OctoMap FCL allocates the same 2 per triangle it
// tests against an occupied cell's box, when a cell's and a triangle's bounding boxes overlap
// in a free state (tests/collision/no_allocation_test.cpp counts these on FCL alone and shows
// the checker's count against boxes and an OctoMap equals FCL's on the same pairs).
//
// FCL 0.7 pitfalls handled here: signed distance of penetrating meshes is not reliable
// (fcl#491), so Distance() reports 0 for a colliding state and the depth comes from the
// collision contact; box-octree distances are wrong (fcl#640), and the robot's bodies are
// meshes, never boxes; the collide/distance dispatch tables are initialised once in the
// constructor, before any thread can race on them (fcl#253).
#pragma once

#include <Eigen/Geometry>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "shelly/collision/allowed_collision_matrix.h"
#include "shelly/collision/robot_geometry.h"
#include "shelly/collision/world.h"
#include "shelly/ik/kinematic_chain.h"

namespace fcl {
template <typename S>
class CollisionObject;
}  // namespace fcl

namespace shelly::collision {

struct CheckerOptions {
  std::string root_link = "base_link";
  std::string tip_link = "grabPositionHandR";  ///< the chain whose configuration is checked
  /// Padding added around a link's geometry, metres (>= 0): a pair collides when its distance
  /// is below the sum of the two paddings. Links not listed get default_padding_m. An object
  /// attached to a link is padded as that link; fixed world objects are not padded.
  std::map<std::string, double> link_padding_m;
  double default_padding_m = 0.0;
  /// A conservative pre-check in front of FCL in Check (and so in CheckMotion and Distance's
  /// collision test): each robot body is covered by a few spheres (RobotBody::spheres_L, grown
  /// by its padding), an attached object by one sphere about its frame (WorldObject::radius_m),
  /// and a pair is skipped when its bounding volumes are provably more than the pair's padding
  /// (plus 0.1 mm) apart: sphere-sphere for self pairs; sphere against the box, cylinder,
  /// sphere or half-space, against a tree of boxes over a world mesh's triangles, or against a
  /// distance field over an OctoMap's occupied cells (sphere_precheck.h). Every other pair goes
  /// to FCL as before, so the answer equals CheckExhaustive's (tested over 100 000 seeded
  /// states, near-contact ones included). Robot pairs whose relative pose depends on at most
  /// one chain joint (links that stay close, e.g. the shoulder and the chest screen) also get a
  /// table, built once per checker and stationary configuration: FCL's clearance at the centre
  /// of each 0.005 rad bin of that joint's range less the most any point moves within half a
  /// bin (one value when no chain joint lies between them); a configuration outside the limits
  /// skips the table. false: plain FCL behind the AABB cull (the peer).
  bool sphere_precheck = true;
};

enum class CheckScope {
  kAll,    ///< the chain against the rest of the robot and against the world
  kSelf,   ///< the chain against the robot (and attached objects) only
  kWorld,  ///< the chain (and attached objects) against world objects only
};

struct Contact {
  int body_a = -1, body_b = -1;                        ///< CollisionChecker::body_name(i)
  Eigen::Vector3d p_W = Eigen::Vector3d::Zero();       ///< a contact point (FCL's), m
  Eigen::Vector3d normal_W = Eigen::Vector3d::Zero();  ///< FCL's contact normal, a to b
  double depth_m = 0.0;      ///< FCL's penetration depth (0 where FCL gives none)
  bool has_contact = false;  ///< false for a padded pair found by distance
};

struct CollisionResult {
  bool in_collision = false;
  Contact first;               ///< the first colliding pair found
  int narrowphase_checks = 0;  ///< pairs that passed the AABB cull (and the sphere pre-check)
};

/// The body index of a DistanceResult with no pair checked; body_name(kNoBody) is "(none)".
constexpr int kNoBody = -1;

/// With no pair to check (a chain with no joints or only fixed links below it, e.g.
/// base_link -> base_link: nothing moves; or an ACM that allows every pair): distance_m is
/// +infinity and body_a = body_b = kNoBody.
struct DistanceResult {
  double distance_m = 0.0;  ///< minimum over the checked pairs; 0 when in collision, +inf if none
  int body_a = kNoBody, body_b = kNoBody;
  Eigen::Vector3d p_a_W = Eigen::Vector3d::Zero(), p_b_W = Eigen::Vector3d::Zero();
};

struct MotionResult {
  bool valid = true;
  int steps = 0;        ///< n: the motion's states are t = k / n, k = 0..n (see CheckMotion)
  int checks = 0;       ///< states checked by Check, end points included
  int proven_free = 0;  ///< states not checked because a clearance bound proved them free
  /// States evaluated ahead of the walk's next (probes, see CheckMotion): those whose proofs all
  /// reached back to the states before them are in `checks` too; the others (`probes_failed`)
  /// are not (the walk went on from its next state without them).
  int probes = 0;
  int probes_failed = 0;
  /// Valid, and every pair's clearance proofs joined end to end over all of [0, 1] (each proof
  /// reaching back, at the pair's approach rate, to where the pair's previous one ended): every
  /// configuration of the motion, not only the states t = k / n, is free for Check, so the
  /// motion is valid at any finer max_step_m too (tested against CheckMotion and the dense
  /// CheckExhaustive walk at 1 mm). False when a proof left a gap (the walk relied on a checked
  /// state there), when the motion collides, and without the sphere pre-check.
  bool proven_continuous = false;
  double t_first_collision = -1;  ///< in [0, 1] along q0 -> q1; -1 when valid
  CollisionResult collision;      ///< at t_first_collision
};

/// One cell of an apart-proof (CollisionChecker::ApartProofs): the box of the proof's joints
/// center_rad +- half_width_rad. clearance_m is a lower bound on the pair's distance less its
/// padding at the centre (bounding spheres or FCL's distance); bound_m = sum_i half_width_i
/// reach_i bounds how far any point of either body moves relative to the other between the
/// centre and any configuration of the cell (the collision module's displacement bound, each
/// joint with the reach of the body it moves). A proven cell has clearance_m > bound_m + 0.1 mm:
/// no configuration in it brings the pair within its padding.
struct ApartProofCell {
  std::vector<double> center_rad, half_width_rad;
  double clearance_m = 0.0;
  double bound_m = 0.0;
};

/// A robot pair whose relative pose depends on 2 or 3 chain joints (the others, and the
/// stationary joints off the path between the two links, move both rigidly), searched for a
/// proof that it never comes within its padding while those joints are within their limits: the
/// limits' box is split in halves (the side with the largest half_width * reach first) until
/// every cell is proven (ApartProofCell), or the search fails (a centre within the padding, a
/// cell whose bound is below 0.1 mm, or 20 000 cells). A proven pair is skipped by Check, and
/// for a whole CheckMotion whose two ends are inside the box, at every configuration whose
/// proof joints are within the limits (elsewhere it is checked as before), so answers stay
/// CheckExhaustive's. Built with the pre-check's clearance tables (once per checker and
/// stationary configuration; CheckerOptions::sphere_precheck only). A search's result is shared
/// by every checker of the process whose pair has the same content (shapes equal in content:
/// FCL type and a mesh's every vertex and triangle, or a primitive's parameters; placement in
/// their links, padding, and joints from both links up to the root: type, offset, axis, limits):
/// another checker on the same model, also from another RobotGeometry::Load, looks it up
/// (ApartProofSearches counts the searches).
/// A node of a refused pair's partial proof (ApartProof::partial): a box of the proof's joints,
/// a leaf (a proven cell, ApartProof::partial_cells, or left to FCL) or split into a grid of
/// children.
struct ApartTreeNode {
  int first_child = -1;             ///< -1: a leaf; else the first of prod(parts) children
  std::vector<int> parts;           ///< per joint, the grid's divisions (joint 0 varies fastest)
  std::vector<double> lower_rad;    ///< per joint, the box's lower corner
  std::vector<double> width_rad;    ///< per joint, a child's width
  int cell = -1;                    ///< a leaf: its index in ApartProof::partial_cells, or -1
};

struct ApartProof {
  int body_a = -1, body_b = -1;  ///< body indices (robot bodies: RobotGeometry's order)
  std::string link_a, link_b;
  std::vector<std::string> joints;   ///< the chain joints between the two links
  std::vector<double> lower, upper;  ///< their limits (the box the cells tile), rad or m
  std::vector<double> reach_m;       ///< per joint: the reach of the body it moves, m (1: prismatic)
  double padding_m = 0.0;            ///< the pair's padding (both links')
  bool proven = false;
  std::string reason;                ///< why not, when not proven
  std::vector<double> failed_at_rad; ///< not proven: the cell centre where the search stopped
  std::vector<ApartProofCell> cells; ///< proven: the cells, which tile the box
  int evaluations = 0;               ///< clearance evaluations the search made
  /// Refused pairs: a partial proof. The box is split breadth first as the search splits it (or
  /// halved across the joint with the largest half_width * reach where the centre is within the
  /// padding); a cell is a proven leaf as above (clearance at its centre > bound + 0.1 mm), a
  /// leaf left to FCL when its bound is below 1 mm (3 mm where the centre is within the padding)
  /// or the search has made 4 000 evaluations, else split. Check skips
  /// the pair at a configuration inside a proven leaf (its proof joints within their limits),
  /// and CheckMotion's conservative advancement takes the leaf's clearance - bound as the pair's
  /// lower bound there. Empty when the pair is proven or its joints have no finite limits.
  std::vector<ApartTreeNode> partial;         ///< the tree, root first
  std::vector<ApartProofCell> partial_cells;  ///< its proven leaves
  double partial_fraction = 0.0;              ///< their share of the box's volume
  int partial_evaluations = 0;                ///< clearance evaluations the partial search made
};

class CollisionChecker {
 public:
  class Context;

  /// @throws CollisionError for an unknown link in the options or a negative padding;
  ///         ik::ModelError for an unknown chain.
  CollisionChecker(const ik::RobotModel& model, std::shared_ptr<const RobotGeometry> geometry,
                   AllowedCollisionMatrix acm, const World* world, CheckerOptions options = {});
  ~CollisionChecker();
  CollisionChecker(CollisionChecker&&) noexcept;

  const ik::KinematicChain& chain() const;
  const ik::RobotModel& model() const;
  const AllowedCollisionMatrix& acm() const;

  /// Joints outside the chain (left arm, head, fingers), size model().num_positions(); the
  /// chain's entries are ignored. Default: the model's home. Do not call while checking.
  /// Values equal outside the chain to the current ones change nothing (contexts are not
  /// re-synchronised); the pre-check's clearance tables are rebuilt only when a joint outside
  /// the chain on the path between two tabled links changed (pair_table_builds counts builds).
  /// @throws CollisionError if the size is wrong or a value is not finite.
  void SetStationaryConfiguration(const Eigen::VectorXd& q_model);
  /// How many times the sphere pre-check's clearance tables were built (diagnostic).
  int pair_table_builds() const;
  /// The apart-proofs tried for the current stationary configuration (see ApartProof), proven
  /// or not, in body order; empty without the sphere pre-check. Builds the tables if needed.
  std::vector<ApartProof> ApartProofs() const;
  /// Apart-proof searches run in this process so far, by every checker (diagnostic).
  static long ApartProofSearches();
  /// The process-wide apart-proof cache's bound: at most this many bytes of proofs (about: the
  /// vectors' capacities) and kApartProofCacheEntries entries; the oldest entries go first (one
  /// entry larger than the byte bound is kept alone).
  static constexpr size_t kApartProofCacheBytes = size_t{64} << 20;
  static constexpr size_t kApartProofCacheEntries = 256;
  /// The bytes of proofs the cache holds now (diagnostic; at most kApartProofCacheBytes).
  static size_t ApartProofCacheBytes();
  /// The entries the cache holds now (diagnostic; at most kApartProofCacheEntries).
  static size_t ApartProofCacheEntries();
  /// Test hook (apart_proof_cache_test; the library never calls it): the cache's bounds,
  /// and `constant_hash` to give every entry the same content hash, so that every lookup meets
  /// hash-equal candidates and only the full comparison of key and shapes decides. Applies to
  /// later insertions and lookups (entries are evicted at the next insertion). Returns the
  /// previous hooks; the defaults are {kApartProofCacheEntries, kApartProofCacheBytes, false}.
  struct ApartProofCacheHooks {
    size_t max_entries = kApartProofCacheEntries;
    size_t max_bytes = kApartProofCacheBytes;
    bool constant_hash = false;
  };
  static ApartProofCacheHooks SetApartProofCacheHooksForTest(const ApartProofCacheHooks& hooks);

  Context MakeContext() const;

  /// In collision? `q` is the chain's configuration (radians). With `all_contacts`, every
  /// colliding pair is appended to it. No allocation for a free state (see the top of the file
  /// for FCL's own allocations against primitives).
  CollisionResult Check(const Eigen::Ref<const Eigen::VectorXd>& q, Context* context,
                        CheckScope scope = CheckScope::kAll,
                        std::vector<Contact>* all_contacts = nullptr) const;
  /// The same answer by brute force: every pair to FCL's narrowphase, no cull (the reference).
  CollisionResult CheckExhaustive(const Eigen::Ref<const Eigen::VectorXd>& q, Context* context,
                                  CheckScope scope = CheckScope::kAll) const;
  /// Minimum distance over the checked pairs and the closest pair; 0 when in collision.
  /// No pair to check (see DistanceResult): +infinity, bodies kNoBody. Check is then free with
  /// 0 narrowphase checks and CheckMotion valid: a chain that moves nothing collides with
  /// nothing it could be blamed for (the rest of the robot is not checked against itself).
  DistanceResult Distance(const Eigen::Ref<const Eigen::VectorXd>& q, Context* context,
                          CheckScope scope = CheckScope::kAll) const;
  /// Is the straight joint-space motion q0 -> q1 free? The answer is that of checking every
  /// state t = k / n, k = 0..n, n = max(1, ceil(DisplacementBound / max_step_m)), so that no
  /// point of any body (padding included) moves more than `max_step_m` between two of them, in
  /// order: `valid`, `t_first_collision` (the first colliding k / n) and `collision` are exactly
  /// those. With the sphere pre-check, states and pairs are skipped by conservative advancement,
  /// pair by pair: when a pair is found free at a state, the pre-check's bounds (or the AABB
  /// cull's boxes) give a lower bound c on its clearance less its padding and the pre-check's
  /// margin; a world pair approaches by at most |dt| sum_i |dq_i| R_u,i (R_u,i: the moving
  /// body's own reach below chain joint i, as in DisplacementBound), a robot pair by the same
  /// sum over the chain joints between its two links, each side with its own reach; so the pair
  /// stays free for FCL over c / rate of the motion and is not checked there. A state is
  /// visited (`checks`) when some pair's proof ends before it, and then only those pairs are
  /// checked; the others are counted in `proven_free`. Where the proof that ran out first
  /// reached a step or more, the walk first probes a state as far past the next one: a pair's
  /// clearance there proves the states before it too (the rate bounds either direction), and
  /// where every pair evaluated at the probe is proven back to its own previous proof, the walk
  /// goes on from the probe (`probes`; else it goes on from its next state, `probes_failed`).
  /// At the first colliding state every pair is checked, so `collision` is Check's result there.
  /// Tested against the dense walk by CheckExhaustive on seeded random and near-contact motions.
  /// No allocation for a free motion.
  /// @throws std::invalid_argument if max_step_m <= 0 or not finite, if q0 or q1 has the wrong
  ///         size or a non-finite value, or if n would exceed 2^31 - 1.
  MotionResult CheckMotion(const Eigen::Ref<const Eigen::VectorXd>& q0,
                           const Eigen::Ref<const Eigen::VectorXd>& q1, double max_step_m,
                           Context* context, CheckScope scope = CheckScope::kAll) const;
  /// Upper bound on how far any point of any chain-moved body (attached objects included, each
  /// body grown by its padding) travels along q0 -> q1, metres: sum_i |dq_i| R_i. For a
  /// revolute joint R_i bounds the distance from the joint's origin to any point it moves: the
  /// joint offsets down the tree (plus, below a prismatic joint, its largest |d| at q0, q1 or
  /// the stationary configuration) plus the body's radius about its link's origin (every mesh of
  /// the link with its <origin> and scale; an attached object's offset from its link plus its
  /// radius) plus its padding. For a prismatic joint R_i = 1 (|dd| moves every point by |dd|).
  /// Tested vertex by vertex along seeded random motions. No allocation.
  /// @throws std::invalid_argument if q0 or q1 has the wrong size or a non-finite value.
  double DisplacementBound(const Eigen::Ref<const Eigen::VectorXd>& q0,
                           const Eigen::Ref<const Eigen::VectorXd>& q1, Context* context) const;

  /// CheckMotion's bound on how far any point of body `body` (a robot body or attached object
  /// the chain moves, padding included) travels along q0 -> q1 between t and t + d, metres
  /// (diagnostic: tests compare it with the bodies' points): the smaller of its share of
  /// DisplacementBound, d sum_i |dq_i| R_u,i, and the local bound at t, d sum_i |dq_i| r_i +
  /// d^2 / 2 sum_i |dq_i| S_i, where r_i bounds the body's distance from revolute joint i's axis
  /// at t (its bounding sphere's centre's distance plus its radius; R_u,i for a prismatic joint)
  /// and S_i = sum over the joints j below i of |dq_j| R_u,j bounds how fast that distance
  /// changes. 0 for a body the chain does not move.
  /// @throws std::invalid_argument for a bad q0, q1 (as DisplacementBound), t or d, or body.
  double MotionStepBound(const Eigen::Ref<const Eigen::VectorXd>& q0,
                         const Eigen::Ref<const Eigen::VectorXd>& q1, double t, double d, int body,
                         Context* context) const;

  /// Bodies: robot bodies first, then world objects (in the world's order).
  int num_bodies(const Context& context) const;
  /// "(none)" for kNoBody (a DistanceResult with no pair checked).
  /// @throws CollisionError naming the index and the number of bodies if it is out of range.
  const std::string& body_name(int body, const Context& context) const;
  /// Pair queries at the state of the last Check/Distance on this context (symmetric).
  bool PairInCollision(int body_a, int body_b, Context* context) const;
  double PairDistance(int body_a, int body_b, Context* context) const;
  /// At the same state: the pre-check's lower bound on the distance (unpadded) between a
  /// chain-moved mesh body and a fixed world box, cylinder, sphere or half-space (either order)
  /// from the convex hull of the mesh's vertices (HullPrimitiveLowerBound, with the candidate
  /// directions of a mesh of at most 12 triangles, as CheckMotion uses it); -inf for any other
  /// pair (diagnostic: tests compare it with FCL's distance).
  double PairHullLowerBound(int body_a, int body_b, Context* context) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// Per-thread state of a CollisionChecker. Movable, not copyable.
class CollisionChecker::Context {
 public:
  Context(Context&&) noexcept;
  Context& operator=(Context&&) noexcept;
  ~Context();
  /// World positions of every body at the last checked state (robot bodies, then world objects).
  Eigen::Isometry3d BodyPose(int body) const;

 private:
  friend class CollisionChecker;
  struct State;
  explicit Context(std::unique_ptr<State> state);
  std::unique_ptr<State> state_;
};

/// Generates an ACM as MoveIt's setup assistant does, more conservatively: adjacent pairs (a
/// link and its nearest ancestor with geometry), then over `samples` configurations drawn
/// uniformly within all joint limits from `seed`, pairs that never came within
/// `never_margin_m` of each other ("never": sampling misses rare contacts, the margin keeps
/// pairs that merely came close out of the matrix) and pairs in collision in every sample
/// ("always"). `progress(done, total)` is called now and then. The result's settings() are
/// the arguments.
AllowedCollisionMatrix GenerateAcm(const ik::RobotModel& model, const RobotGeometry& geometry,
                                   int samples, std::uint64_t seed, double never_margin_m = 0.02,
                                   const std::function<void(int, int)>& progress = {});
/// The same from `settings`; then every "user" entry of `keep_user_pairs_of` (hand-checked
/// pairs, with their notes) is added back as "user", whatever the sampling found: regenerating
/// a matrix never loses them. GenerateAcm(m, g, a.settings(), &a) reproduces a generated `a`.
/// @throws CollisionError naming the link if a kept pair names a link `model` lacks.
AllowedCollisionMatrix GenerateAcm(const ik::RobotModel& model, const RobotGeometry& geometry,
                                   const AcmSettings& settings,
                                   const AllowedCollisionMatrix* keep_user_pairs_of,
                                   const std::function<void(int, int)>& progress = {});

}  // namespace shelly::collision
