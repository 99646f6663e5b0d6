#include "shelly/collision/collision_checker.h"

#include <fcl/geometry/bvh/BVH_model.h>
#include <fcl/geometry/octree/octree.h>
#include <fcl/geometry/shape/box.h>
#include <fcl/geometry/shape/cylinder.h>
#include <fcl/geometry/shape/halfspace.h>
#include <fcl/geometry/shape/sphere.h>
#include <fcl/math/bv/OBBRSS.h>
#include <fcl/math/bv/AABB.h>
#include <fcl/narrowphase/collision.h>
#include <fcl/narrowphase/collision_object.h>
#include <fcl/narrowphase/detail/gjk_solver_libccd.h>
#include <fcl/narrowphase/detail/traversal/collision/mesh_shape_collision_traversal_node.h>
#include <fcl/narrowphase/detail/traversal/collision_node.h>
#include <fcl/narrowphase/distance.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <deque>
#include <limits>
#include <mutex>
#include <stdexcept>

#include "shelly/collision/sphere_precheck.h"
#include "shelly/ik/random.h"

namespace shelly::collision {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

using Object = fcl::CollisionObject<double>;

fcl::Transform3d ToFcl(const Eigen::Isometry3d& X) {
  fcl::Transform3d T = fcl::Transform3d::Identity();
  T.linear() = X.linear();
  T.translation() = X.translation();
  return T;
}

bool AabbOverlap(const fcl::AABBd& a, const fcl::AABBd& b, double pad) {
  return (a.min_.array() - pad <= b.max_.array()).all() &&
         (b.min_.array() - pad <= a.max_.array()).all();
}

double AabbDistance(const fcl::AABBd& a, const fcl::AABBd& b) {
  double d2 = 0.0;
  for (int k = 0; k < 3; ++k) {
    const double gap = std::max({0.0, a.min_[k] - b.max_[k], b.min_[k] - a.max_[k]});
    if (std::isfinite(gap)) d2 += gap * gap;
  }
  return std::sqrt(d2);
}

// fcl::collide of a link mesh against a primitive fixed in the world, without its per-call fit
// of the primitive's bounding volume. FCL 0.7's collide(mesh, shape) (BVHShapeCollider for
// OBBRSS: orientedBVHShapeCollide) builds a MeshShapeCollisionTraversalNodeOBBRSS whose
// initialize() fits an OBBRSS around the shape at its pose (computeBV: the shape's bound
// vertices, their covariance, an eigen decomposition; 2 allocations) and then runs the
// traversal. A fixed object's pose never changes, so that volume is the same on every call:
// `shape_bv` is it, computed once by the same computeBV (FixedShapeBv). The node is set up
// field by field as initialize() does (setupMeshShapeCollisionOrientedNode), with the solver
// fcl::collide makes (libccd's, collision_tolerance = the request's gjk_tolerance), and run by
// FCL's own fcl::detail::collide: the same traversal, the same triangle tests, the same contact.
// (Tested: every colliding pair's contact equals fcl::collide's bit for bit over seeded states,
// sphere_precheck_test's CachedShapeVolume tests.) Not for cost sources or approximate cost
// (the checker asks for neither).
template <typename Shape>
bool CollideMeshFixedShape(const fcl::BVHModel<fcl::OBBRSSd>& mesh, const fcl::Transform3d& tf1,
                           const Shape& shape, const fcl::Transform3d& tf2,
                           const fcl::OBBRSSd& shape_bv, const fcl::CollisionRequestd& request,
                           fcl::CollisionResultd* result) {
  using Solver = fcl::detail::GJKSolver_libccd<double>;
  Solver solver;
  solver.collision_tolerance = request.gjk_tolerance;
  fcl::detail::MeshShapeCollisionTraversalNodeOBBRSS<Shape, Solver> node;
  node.model1 = &mesh;
  node.tf1 = tf1;
  node.model2 = &shape;
  node.tf2 = tf2;
  node.nsolver = &solver;
  node.model2_bv = shape_bv;
  node.vertices = mesh.vertices;
  node.tri_indices = mesh.tri_indices;
  node.request = request;
  node.result = result;
  node.cost_density = mesh.cost_density * shape.cost_density;
  fcl::detail::collide(&node);
  return result->isCollision();
}

// The OBBRSS FCL fits around a fixed world primitive at its pose (see CollideMeshFixedShape);
// false for other shapes (meshes, octrees, half-spaces: FCL fits nothing costly for them).
bool FixedShapeBv(const fcl::CollisionObjectd& object, fcl::OBBRSSd* bv) {
  const fcl::CollisionGeometryd& g = *object.collisionGeometry();
  switch (g.getNodeType()) {
    case fcl::GEOM_BOX:
      fcl::computeBV(static_cast<const fcl::Boxd&>(g), object.getTransform(), *bv);
      return true;
    case fcl::GEOM_CYLINDER:
      fcl::computeBV(static_cast<const fcl::Cylinderd&>(g), object.getTransform(), *bv);
      return true;
    case fcl::GEOM_SPHERE:
      fcl::computeBV(static_cast<const fcl::Sphered&>(g), object.getTransform(), *bv);
      return true;
    default:
      return false;
  }
}

// FCL's collide and distance dispatch through function-local static tables; build them once
// here, before threads use them (fcl#253).
void WarmUpFcl() {
  static std::once_flag once;
  std::call_once(once, [] {
    auto s = std::make_shared<fcl::Sphered>(0.1);
    Object a(s), b(s);
    fcl::CollisionRequestd creq;
    fcl::CollisionResultd cres;
    fcl::collide(&a, &b, creq, cres);
    fcl::DistanceRequestd dreq;
    fcl::DistanceResultd dres;
    fcl::distance(&a, &b, dreq, dres);
  });
}

// The pre-check's slack, m: a pair is skipped only when its bounding volumes are farther apart
// than its padding plus this (FCL's GJK distances and contacts carry tolerances near 1e-6 m).
constexpr double kPrecheckMargin = 1e-4;
// CheckMotion's walk: the hull bound of a world pair stops raising itself once it proves this
// many of the walk's steps ahead (WorldPairFree).
constexpr double kHullEnoughSteps = 8.0;

double Sq(double x) { return x * x; }

// Moving meshes with at most this many vertices get the hull bound against fixed primitives
// (Shelly's link meshes have 8 to 104).
constexpr int kMaxHullVertices = 256;
// Meshes of at most this many triangles (Shelly's box-like links: the tag plates, the wrists,
// the chest screen) also get the hull bound's candidate directions (PolytopeAxes).
constexpr int kMaxAxesTriangles = 12;

// What the pre-check knows of a fixed world object's shape, in its frame O (immutable, shared
// by every context of a checker). kNone: the pre-check cannot bound it and FCL decides.
struct ShapeBound {
  enum Kind { kNone, kBox, kCylinder, kSphere, kHalfspace, kMesh, kOcTree } kind = kNone;
  Eigen::Vector3d half = Eigen::Vector3d::Zero();  // box half sizes
  double radius = 0.0, half_length = 0.0;          // cylinder, sphere
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();  // half-space n.p <= offset
  double offset = 0.0;
  std::unique_ptr<TriangleBoxTree> tree;
  std::unique_ptr<OccupancyDistanceField> field;

  // A lower bound on the distance from p_O to the shape (<= 0 inside it), or at least `cap`
  // where that is all that matters (a mesh's tree stops there); -inf for kNone.
  double LowerBound(const Eigen::Vector3d& p, double cap) const {
    switch (kind) {
      case kBox:
        return (p.cwiseAbs() - half).cwiseMax(Eigen::Vector3d::Zero()).norm();
      case kCylinder:
        return std::hypot(std::max(0.0, std::hypot(p.x(), p.y()) - radius),
                          std::max(0.0, std::abs(p.z()) - half_length));
      case kSphere:
        return p.norm() - radius;
      case kHalfspace:
        return normal.dot(p) - offset;
      case kMesh:
        return tree->LowerBound(p, cap);
      case kOcTree:
        return field->LowerBound(p, cap);
      case kNone:
        break;
    }
    return -kInf;
  }

  // True only if every point of the shape is farther than r from p_O.
  bool Apart(const Eigen::Vector3d& p, double r) const {
    switch (kind) {
      case kBox:
        return (p.cwiseAbs() - half).cwiseMax(Eigen::Vector3d::Zero()).squaredNorm() > r * r;
      case kCylinder: {
        const double radial = std::max(0.0, std::hypot(p.x(), p.y()) - radius);
        const double axial = std::max(0.0, std::abs(p.z()) - half_length);
        return radial * radial + axial * axial > r * r;
      }
      case kSphere:
        return p.squaredNorm() > Sq(r + radius);
      case kHalfspace:
        return normal.dot(p) - offset > r;
      case kMesh:
        return tree->FartherThan(p, r);
      case kOcTree:
        return field->LowerBound(p, r + 1e-6) > r;
      case kNone:
        break;
    }
    return false;
  }
};

std::shared_ptr<const ShapeBound> MakeShapeBound(const fcl::CollisionGeometry<double>& g) {
  auto b = std::make_shared<ShapeBound>();
  switch (g.getNodeType()) {
    case fcl::GEOM_BOX:
      b->kind = ShapeBound::kBox;
      b->half = 0.5 * static_cast<const fcl::Boxd&>(g).side;
      break;
    case fcl::GEOM_CYLINDER:
      b->kind = ShapeBound::kCylinder;
      b->radius = static_cast<const fcl::Cylinderd&>(g).radius;
      b->half_length = 0.5 * static_cast<const fcl::Cylinderd&>(g).lz;
      break;
    case fcl::GEOM_SPHERE:
      b->kind = ShapeBound::kSphere;
      b->radius = static_cast<const fcl::Sphered&>(g).radius;
      break;
    case fcl::GEOM_HALFSPACE:
      b->kind = ShapeBound::kHalfspace;
      b->normal = static_cast<const fcl::Halfspaced&>(g).n;
      b->offset = static_cast<const fcl::Halfspaced&>(g).d;
      break;
    case fcl::BV_OBBRSS: {
      const auto& m = static_cast<const fcl::BVHModel<fcl::OBBRSSd>&>(g);
      if (m.num_tris < 1) break;
      TriangleMesh mesh;
      mesh.vertices.assign(m.vertices, m.vertices + m.num_vertices);
      for (int t = 0; t < m.num_tris; ++t) {
        const fcl::Triangle& tri = m.tri_indices[t];
        mesh.triangles.emplace_back(static_cast<int>(tri[0]), static_cast<int>(tri[1]),
                                    static_cast<int>(tri[2]));
      }
      b->kind = ShapeBound::kMesh;
      b->tree = std::make_unique<TriangleBoxTree>(mesh);
      break;
    }
    case fcl::GEOM_OCTREE: {
      // FCL's own notion of occupied (its threshold), leaf by leaf: [x, y, z, size, p, t].
      std::vector<OccupancyDistanceField::Cube> cubes;
      for (const auto& box : static_cast<const fcl::OcTreed&>(g).toBoxes())
        cubes.push_back({Eigen::Vector3d(box[0], box[1], box[2]), box[3]});
      b->kind = ShapeBound::kOcTree;
      b->field = std::make_unique<OccupancyDistanceField>(cubes);
      break;
    }
    default:
      break;
  }
  return b;
}

// Clearance tables of robot pairs whose relative pose depends on at most one chain joint:
// FCL's distance minus the pair's padding at the centre of each bin of the joint's range, less
// the most any point of the pair can move relative to the other within half a bin (a revolute
// joint moves a point at most |dq| times its distance from the joint's origin; a prismatic one
// by |dd|), rounded down. A pair with no chain joint between its links keeps one value.
constexpr double kTableBinRad = 0.005;  // bin width (rad or m)
constexpr size_t kClusterSlots = 4;     // NearSelfPairs' clusters: at most this many pairs

struct PairTable {
  int q_index = -1;  // the joint's index in the model configuration; -1: constant pose
  double lo = 0.0, inv_width = 0.0;
  int bins = 0;
  std::vector<float> clearance;
  // An apart-proof (ApartProof) over the joints proof_q (model q indices; proof_chain: their
  // chain indices) within [proof_lo, proof_hi]: there, the pair's clearance less its padding is
  // at least proof_slack (> kPrecheckMargin). Empty: no proof (the fields above apply).
  std::vector<int> proof_q, proof_chain;
  std::vector<double> proof_lo, proof_hi;
  double proof_slack = -kInf;
  // A partial proof (ApartProof::partial) over the same joints and box: a kd-tree whose leaves
  // hold the pair's clearance less its padding over the leaf's cell, -inf where not proven.
  struct Node {
    int first_child = -1;  // -1: a leaf
    std::array<int, 3> parts{}, stride{};
    std::array<double, 3> lo{}, inv_width{};
    double slack = -kInf;
  };
  std::vector<Node> tree;

  bool proven() const { return !proof_q.empty() && tree.empty(); }
  bool partial() const { return !tree.empty(); }
  // The partial proof's leaf slack at q_model (inside the box). A value on a children's border
  // rounded into the neighbour is off its cell by an ulp, far below kPrecheckMargin.
  double TreeSlack(const Eigen::VectorXd& q_model) const {
    int n = 0;
    const size_t k = proof_q.size();
    while (tree[n].first_child >= 0) {
      const Node& node = tree[n];
      int child = node.first_child;
      for (size_t d = 0; d < k; ++d) {
        const int part = static_cast<int>((q_model[proof_q[d]] - node.lo[d]) * node.inv_width[d]);
        child += std::clamp(part, 0, node.parts[d] - 1) * node.stride[d];
      }
      n = child;
    }
    return tree[n].slack;
  }
  bool InProofBox(const Eigen::VectorXd& q_model) const {
    for (size_t k = 0; k < proof_q.size(); ++k) {
      const double v = q_model[proof_q[k]];
      if (!(v >= proof_lo[k] && v <= proof_hi[k])) return false;
    }
    return true;
  }
  template <typename Q>
  bool ChainInProofBox(const Q& q_chain) const {
    for (size_t k = 0; k < proof_chain.size(); ++k) {
      const double v = q_chain[proof_chain[k]];
      if (!(v >= proof_lo[k] && v <= proof_hi[k])) return false;
    }
    return true;
  }
  // True only if the pair is farther apart than its padding (plus the pre-check's margin).
  bool Apart(const Eigen::VectorXd& q_model) const {
    if (partial()) return InProofBox(q_model) && TreeSlack(q_model) > kPrecheckMargin;
    if (proven()) return InProofBox(q_model);
    if (q_index < 0) return clearance[0] > kPrecheckMargin;
    const double x = (q_model[q_index] - lo) * inv_width;
    if (!(x >= 0 && x < bins)) return false;  // outside the limits: no table
    return clearance[static_cast<int>(x)] > kPrecheckMargin;
  }
  // A lower bound on the pair's distance less its padding at q_model; -inf outside the table.
  double Lower(const Eigen::VectorXd& q_model) const {
    if (partial()) return InProofBox(q_model) ? TreeSlack(q_model) : -kInf;
    if (proven()) return InProofBox(q_model) ? proof_slack : -kInf;
    if (q_index < 0) return clearance[0];
    const double x = (q_model[q_index] - lo) * inv_width;
    if (!(x >= 0 && x < bins)) return -kInf;
    return clearance[static_cast<int>(x)];
  }
};

float RoundDown(double v) {
  float f = static_cast<float>(v);
  if (static_cast<double>(f) > v) f = std::nextafter(f, -std::numeric_limits<float>::infinity());
  return f;
}

struct PairTables {
  std::map<std::pair<int, int>, PairTable> by_bodies;  // robot body indices, first < second
  // The joints outside the chain on the tree paths between the tabled pairs' links (model q
  // indices) and their stationary values at the build: a pair's clearance depends only on the
  // joints between its two links, so tables built at other values of every other joint (the
  // chain's, and stationary joints elsewhere, e.g. the head for arm-screen pairs) are the same.
  std::vector<int> depends_on_q;
  std::vector<double> built_at;
  std::vector<ApartProof> proofs;  // every apart-proof tried (ApartProofs)
};

// The apart-proof search's limits (ApartProof): joints between the pair, cells, smallest bound.
constexpr size_t kProofMaxJoints = 3;
constexpr int kProofMaxCells = 20000;
constexpr double kProofMinBound = 1e-4;  // m
// A refused pair's partial proof (ApartProof::partial): leaves left to FCL below these bounds
// (m; the larger where the centre is within the padding), and at most this many evaluations.
constexpr double kPartialMinBound = 1e-3;
constexpr double kPartialMinBoundInside = 1e-2;
constexpr int kPartialMaxEvaluations = 10000;

// Apart-proofs are shared by every checker of the process whose pair has the same content: the
// two bodies' shapes (compared by content, ShapesEqual: a model loaded twice shares its proofs),
// their placement in their links, the padding, and every joint from both links up to the root
// (type, offset, axis, limits). Searched once, a proof is a lookup for every later checker on the
// same model (tests, every grasp task's runner, the runner's plans). The cache holds at most
// kApartProofCacheEntries entries and kApartProofCacheBytes of proofs (ProofBytes; the oldest go first):
// Shelly's checker tries 6 pairs, whose proofs (mostly the refused pairs' partial trees) take
// 4.9 MB (apart_proof_cache_test prints both; a second load searches none), so about 13 models
// or paddings fit. An entry keeps its two shapes alive (the first load's, shared with its
// RobotGeometry while that lives).
// The bounds in force (SetApartProofCacheHooksForTest changes them; under proof_cache_mutex).
CollisionChecker::ApartProofCacheHooks proof_cache_hooks;
struct ProofCacheEntry {
  GeometryPtr shape_a, shape_b;
  uint64_t content_hash = 0;  // ShapeHash of both shapes, then the key's bytes
  std::vector<double> key;
  ApartProof proof;
  size_t bytes = 0;  // ProofBytes(proof)
};
std::mutex proof_cache_mutex;
std::deque<ProofCacheEntry> proof_cache;  // the newest last (all under proof_cache_mutex)
size_t proof_cache_bytes = 0;             // the sum of the entries' bytes
long proof_searches = 0;

// FNV-1a over bytes, from `h`.
uint64_t HashBytes(const void* data, size_t n, uint64_t h = 14695981039346656037ull) {
  const auto* p = static_cast<const unsigned char*>(data);
  for (size_t k = 0; k < n; ++k) h = (h ^ p[k]) * 1099511628211ull;
  return h;
}

// The shape's content as ShapesEqual compares it: FCL's object and node types, then a BVH's
// vertices and triangles or a primitive's parameters (0 for other geometry: compared by object).
uint64_t ShapeHash(const CollisionShape& shape) {
  const fcl::CollisionGeometry<double>& g = shape.geometry();
  const int types[2] = {static_cast<int>(g.getObjectType()), static_cast<int>(g.getNodeType())};
  uint64_t h = HashBytes(types, sizeof types);
  if (const auto* bvh = dynamic_cast<const fcl::BVHModel<fcl::OBBRSSd>*>(&g)) {
    h = HashBytes(&bvh->num_vertices, sizeof bvh->num_vertices, h);
    h = HashBytes(&bvh->num_tris, sizeof bvh->num_tris, h);
    for (int v = 0; v < bvh->num_vertices; ++v) h = HashBytes(bvh->vertices[v].data(), 3 * sizeof(double), h);
    for (int t = 0; t < bvh->num_tris; ++t) {
      const int idx[3] = {static_cast<int>(bvh->tri_indices[t][0]), static_cast<int>(bvh->tri_indices[t][1]),
                          static_cast<int>(bvh->tri_indices[t][2])};
      h = HashBytes(idx, sizeof idx, h);
    }
  } else if (const auto* box = dynamic_cast<const fcl::Boxd*>(&g)) {
    h = HashBytes(box->side.data(), 3 * sizeof(double), h);
  } else if (const auto* sphere = dynamic_cast<const fcl::Sphered*>(&g)) {
    h = HashBytes(&sphere->radius, sizeof sphere->radius, h);
  } else if (const auto* cylinder = dynamic_cast<const fcl::Cylinderd*>(&g)) {
    h = HashBytes(&cylinder->radius, sizeof cylinder->radius, h);
    h = HashBytes(&cylinder->lz, sizeof cylinder->lz, h);
  }
  return h;
}

// Exactly the same geometry: the same object, or FCL types equal and, for an OBBRSS BVH, every
// vertex (==) and triangle equal (MakeBvh builds the same hierarchy from them), for a box,
// sphere or cylinder its parameters. Anything else only as the same object.
bool ShapesEqual(const CollisionShape& a, const CollisionShape& b) {
  if (&a == &b) return true;
  const fcl::CollisionGeometry<double>& ga = a.geometry();
  const fcl::CollisionGeometry<double>& gb = b.geometry();
  if (ga.getObjectType() != gb.getObjectType() || ga.getNodeType() != gb.getNodeType()) return false;
  const auto* ma = dynamic_cast<const fcl::BVHModel<fcl::OBBRSSd>*>(&ga);
  const auto* mb = dynamic_cast<const fcl::BVHModel<fcl::OBBRSSd>*>(&gb);
  if (ma && mb) {
    if (ma->num_vertices != mb->num_vertices || ma->num_tris != mb->num_tris) return false;
    for (int v = 0; v < ma->num_vertices; ++v) {
      if (ma->vertices[v] != mb->vertices[v]) return false;
    }
    for (int t = 0; t < ma->num_tris; ++t) {
      for (int c = 0; c < 3; ++c) {
        if (ma->tri_indices[t][c] != mb->tri_indices[t][c]) return false;
      }
    }
    return true;
  }
  if (ma || mb) return false;
  const auto* ba = dynamic_cast<const fcl::Boxd*>(&ga);
  const auto* bb = dynamic_cast<const fcl::Boxd*>(&gb);
  if (ba && bb) return ba->side == bb->side;
  const auto* sa = dynamic_cast<const fcl::Sphered*>(&ga);
  const auto* sb = dynamic_cast<const fcl::Sphered*>(&gb);
  if (sa && sb) return sa->radius == sb->radius;
  const auto* ca = dynamic_cast<const fcl::Cylinderd*>(&ga);
  const auto* cb = dynamic_cast<const fcl::Cylinderd*>(&gb);
  if (ca && cb) return ca->radius == cb->radius && ca->lz == cb->lz;
  return false;
}

// A proof's heap bytes, about (the cache's bound).
size_t ProofBytes(const ApartProof& p) {
  const auto cell = [](const ApartProofCell& c) {
    return sizeof c + (c.center_rad.capacity() + c.half_width_rad.capacity()) * sizeof(double);
  };
  size_t n = sizeof p + p.link_a.capacity() + p.link_b.capacity() + p.reason.capacity() +
             (p.lower.capacity() + p.upper.capacity() + p.reach_m.capacity() + p.failed_at_rad.capacity()) *
                 sizeof(double);
  for (const std::string& j : p.joints) n += sizeof j + j.capacity();
  for (const ApartProofCell& c : p.cells) n += cell(c);
  for (const ApartProofCell& c : p.partial_cells) n += cell(c);
  for (const ApartTreeNode& t : p.partial) {
    n += sizeof t + t.parts.capacity() * sizeof(int) +
         (t.lower_rad.capacity() + t.width_rad.capacity()) * sizeof(double);
  }
  return n;
}

}  // namespace

// ------------------------------------------------------------------------------------- state

struct Unit {
  std::string name;
  GeometryPtr geometry;
  int link = -1;                                           // -1: fixed in the world
  Eigen::Isometry3d X_LG = Eigen::Isometry3d::Identity();  // or X_WO for fixed world objects
  bool moving = false;                                     // moved by the chain
  bool robot = false;                                      // a robot body (not a world object)
  double padding = 0.0;
  double radius = 0.0;           // moving units: bound on |p_L| over its padded geometry, m
  std::vector<int> touch_links;  // attached objects: links allowed to touch
};

// The pre-check's view of a unit. Robot bodies and attached objects: spheres in the link frame
// (radii padded), the world centres of those of moving units computed when first needed after
// each SetState (stamp). Fixed world objects: the shape's bound and the pose X_OW.
struct UnitSpheres {
  int begin = 0, end = 0;  // range in State::sphere_*
  double bound_r = -1.0;   // < 0: no spheres (the pre-check leaves the unit's pairs to FCL)
  Eigen::Vector3d bound_L = Eigen::Vector3d::Zero();
  std::uint64_t stamp = 0;
  std::shared_ptr<const ShapeBound> shape;  // fixed world objects
  Eigen::Isometry3d X_OW = Eigen::Isometry3d::Identity();
};

struct CollisionChecker::Context::State {
  std::uint64_t world_version = ~0ULL;
  std::uint64_t stationary_version = ~0ULL;
  std::vector<Unit> units;
  std::vector<std::unique_ptr<Object>> objects;
  std::vector<int> moving_units;
  std::vector<std::pair<int, int>> self_pairs;   // robot/attached vs robot/attached
  std::vector<std::pair<int, int>> world_pairs;  // moving vs fixed world objects
  std::vector<double> R;                         // per chain joint, m per rad (1 for prismatic)
  Eigen::VectorXd q_model;
  Eigen::VectorXd q_motion;  // CheckMotion's interpolated state
  std::vector<Eigen::Isometry3d> X_RL;
  // SetState's forward kinematics: the moving links some unit is placed on, and their moving
  // ancestors, in topological order; `fixed`: a fixed joint (X_RL = X_parent * X_PJ, what the
  // full product gives, the joint's motion being the identity).
  // Revolute joints about an axis with one non-zero component (`axis`: its index, else -1)
  // take a shorter product with the same values (FkRevoluteAxisAligned), and those outside the
  // chain keep the rotation of their stationary value (`R`, from the same AngleAxis as
  // ik::JointMotion). `pj_rotation_identity`: X_PJ's rotation is exactly the identity.
  struct FkStep {
    int link, parent, joint;
    bool fixed;
    int axis = -1;
    bool stationary = false;
    bool pj_rotation_identity = false;
    Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  };
  std::vector<FkStep> fk_steps;
  // The sphere pre-check.
  std::vector<UnitSpheres> spheres;
  std::vector<Eigen::Vector3d> sphere_L, sphere_W;
  std::vector<double> sphere_r;
  std::uint64_t stamp = 1;  // increases with every SetState
  std::shared_ptr<const PairTables> tables;
  std::vector<const PairTable*> self_tables;  // per self pair, or null
  // The pairs the pre-check goes through, in the order of self_pairs / world_pairs (so that the
  // first colliding pair is the same), without the self pairs whose table proves them apart at
  // every configuration.
  struct PrePair {
    int a, b;
    double pad;
    const PairTable* table;
    double reach2;  // self pairs: (bound radii + margin)^2, or -1 without spheres
  };
  std::vector<Eigen::Vector3d> bound_W;  // per unit: its bounding sphere's centre in W
  // The box of every fixed world object's AABB: a moving unit's bounding sphere outside it
  // skips all its world pairs.
  Eigen::Vector3d world_lo = Eigen::Vector3d::Zero(), world_hi = Eigen::Vector3d::Zero();
  std::vector<PrePair> pre_self, pre_world;
  // Run's bounding-sphere pass over pre_self, the same test per pair as a loop over it: the
  // pairs of a moving unit and a unit that does not move, by moving unit (self_groups: the unit
  // and its range in the static_* arrays, which hold the other unit's bounding-sphere centre in
  // W, reach2 (+inf without spheres) and the pair's index in pre_self); the pairs of two moving
  // units (moving_pairs, pre_self indices). near_bits: per pre_self pair (bit k % 64 of word
  // k / 64) whether the bounding spheres may touch.
  // A group's slots are cut into clusters (runs of at most kClusterSlots slots, sorted along
  // the axis of their centres' widest spread), each with a sphere (centre, squared radius) that
  // holds every slot's reach ball (its centre grown by sqrt(reach2)): a moving unit's centre
  // outside it is apart from all of them.
  struct SelfCluster {
    int begin, end;
    double x, y, z, r2;
  };
  struct SelfGroup {
    int unit, begin, end;  // clusters
  };
  std::vector<SelfGroup> self_groups;
  std::vector<SelfCluster> self_clusters;
  std::vector<double> static_x, static_y, static_z, static_reach2;
  std::vector<int> static_pair, moving_pairs;
  std::vector<std::uint64_t> near_bits;
  // pre_world by moving unit: [begin, end) of its pairs (pre_world keeps world_pairs' order).
  struct WorldGroup {
    int unit, begin, end;
  };
  std::vector<WorldGroup> world_groups;
  // Conservative advancement (CheckMotion): per pre_self pair, the chain joints above its first
  // unit's link and not above its second's, and the other way round (bit i: chain joint i; bits
  // past 63 are taken as set on both sides), and its approach rate along the current motion;
  // per unit its own displacement rate (world pairs), from R_unit: per unit and chain joint
  // (unit * joints + joint), the reach DisplacementBound found for that unit below that joint
  // (0 where the joint does not move it). free_until: per pre_self pair, then per pre_world
  // pair, the t along the current motion up to which the pair is proven free.
  std::vector<std::uint64_t> pre_self_joints_a, pre_self_joints_b;
  std::vector<double> pre_self_rate;
  std::vector<size_t> pre_self_proven;  // the pre_self pairs with an apart-proof
  std::vector<double> R_unit;
  std::vector<double> unit_rate;
  // The local rates (LocalRates): per unit, the motion's quadratic coefficient (world pairs) and
  // per pre_self pair; dq_abs = |q1 - q0| per chain joint; per unit and chain joint,
  // |dq_i| times the distance bound to joint i's axis at the last visited state (local_stamp).
  std::vector<double> unit_accel, pre_self_accel, dq_abs, local_term;
  std::vector<std::uint64_t> local_stamp;
  std::vector<double> free_until;
  std::vector<std::uint64_t> posed;  // per unit: the stamp at which its FCL object was posed
  // Per unit: a fixed world primitive's OBBRSS at its pose, as FCL fits it on every collide
  // against a mesh (CollideMeshFixedShape); has_fixed_bv false for every other unit.
  std::vector<fcl::OBBRSSd> fixed_bv;
  std::vector<char> has_fixed_bv;
  // Per unit: its geometry is a BVHModel<OBBRSS> (a mesh).
  std::vector<char> is_obbrss_mesh;
  // Per unit: the range [vert_begin, vert_end) of vert_G holding a moving mesh's vertices in
  // its geometry frame (empty for other units, or meshes past kMaxHullVertices), for the hull
  // bound against fixed primitives (HullPrimitiveClearance); vert_O is its scratch.
  std::vector<int> vert_begin, vert_end;
  std::vector<Eigen::Vector3d> vert_G, vert_O;
  // Per unit: the candidate directions of a small moving mesh's hull (empty for other units).
  std::vector<PolytopeAxes> axes;
};

namespace {

// X_RL = X_RP * j.X_PJ * ik::JointMotion(j, q) for a revolute joint about an axis with one
// non-zero component k, with the same values as that product (ForwardKinematicsAllLinks'),
// the products by exact zeros and ones left out: x * 0 is +-0 and adding +-0 to a number leaves
// it unchanged, x * 1 is x; so a sum with at most two other terms is the same whatever its order,
// and only zeros' signs can differ (equal by ==). JointMotion's rotation R (Eigen's AngleAxis,
// computed the same way) has R(m, k) = R(k, m) = +-0 for m != k (its products with the zero axis
// components), and no translation: X_RL's translation is X_RP * X_PJ's, column k of its rotation
// that one's column k times R(k, k), and each other column j the two-term sum over m != k of
// column m times R(m, j). X_RP * X_PJ: where X_PJ's rotation is exactly the identity, the
// rotation is X_RP's and the translation Eigen's own expression for it (as in its product).
// Tested: every body pose equals ForwardKinematicsAllLinks' by == (precheck_shortcuts_test).
void FkRevoluteAxisAligned(const Eigen::Isometry3d& X_RP, const ik::Joint& j, int k,
                           bool pj_rotation_identity, const Eigen::Matrix3d* R_stationary,
                           double q, Eigen::Isometry3d* X_RL) {
  Eigen::Matrix3d L;
  Eigen::Vector3d t;
  if (pj_rotation_identity) {
    L = X_RP.linear();
    t = X_RP.linear() * j.X_PJ.translation() + X_RP.translation();
  } else {
    const Eigen::Isometry3d X_RJ = X_RP * j.X_PJ;
    L = X_RJ.linear();
    t = X_RJ.translation();
  }
  const Eigen::Matrix3d R =
      R_stationary ? *R_stationary : Eigen::AngleAxisd(q, j.axis_J).toRotationMatrix();
  const int m1 = (k + 1) % 3, m2 = (k + 2) % 3;
  auto& M = X_RL->matrix();
  M.block<3, 1>(0, k) = L.col(k) * R(k, k);
  for (const int c : {m1, m2}) M.block<3, 1>(0, c) = L.col(m1) * R(m1, c) + L.col(m2) * R(m2, c);
  M.block<3, 1>(0, 3) = t;
  M.row(3) << 0.0, 0.0, 0.0, 1.0;
}

}  // namespace

struct CollisionChecker::Impl {
  ik::RobotModel model;
  ik::KinematicChain chain;
  std::shared_ptr<const RobotGeometry> geometry;
  AllowedCollisionMatrix acm;
  const World* world;
  CheckerOptions options;
  Eigen::VectorXd q_stationary;
  std::uint64_t stationary_version = 0;
  std::vector<bool> link_moves;                 // per link: has a chain joint among its ancestors
  std::vector<int> chain_joint_of_model_joint;  // model joint -> chain index or -1
  std::vector<int> moving_links;                // links that link_moves, in topological order
  std::vector<int> chain_child_link;            // per chain joint: its child link (frame J)
  std::vector<Eigen::Vector3d> chain_axis_J;    // per chain joint: its unit axis in J
  // Shape bounds of fixed world objects, shared by contexts (built once per shape).
  mutable std::mutex bound_mutex;
  mutable std::vector<std::pair<std::weak_ptr<const CollisionShape>,
                                std::shared_ptr<const ShapeBound>>>
      bound_cache;
  mutable std::mutex table_mutex;
  mutable std::shared_ptr<const PairTables> tables;  // for tables_version
  mutable std::uint64_t tables_version = ~0ULL;
  mutable int table_builds = 0;  // PairTablesFor's builds (under table_mutex)
  // Apart-proofs by robot body pair (under table_mutex): they depend on chain joints only, so a
  // table rebuild for another stationary configuration reuses them.
  mutable std::map<std::pair<int, int>, ApartProof> proofs_done;
  std::shared_ptr<const PairTables> PairTablesFor(std::uint64_t version) const;

  Impl(const ik::RobotModel& m, std::shared_ptr<const RobotGeometry> g, AllowedCollisionMatrix a,
       const World* w, CheckerOptions o)
      : model(m),
        chain(m, o.root_link, o.tip_link),
        geometry(std::move(g)),
        acm(std::move(a)),
        world(w),
        options(std::move(o)) {}

  static std::array<const std::vector<std::pair<int, int>>*, 2> PairsInScope(
      const Context::State& st, CheckScope scope);
  void Sync(Context::State* st) const;
  double PaddingOf(int link) const;
  double DisplacementBound(const Eigen::Ref<const Eigen::VectorXd>& q0,
                           const Eigen::Ref<const Eigen::VectorXd>& q1, Context::State* st) const;
  void SetState(const Eigen::Ref<const Eigen::VectorXd>& q, Context::State* st) const;
  bool Narrow(Context::State* st, int a, int b, Contact* contact) const;
  bool NarrowWorld(Context::State* st, int a, int b, Contact* contact) const;
  bool FillContact(Context::State* st, int a, int b, const fcl::CollisionResultd& res,
                   Contact* contact) const;
  std::shared_ptr<const ShapeBound> BoundOf(const GeometryPtr& shape) const;
  void PlaceSpheres(Context::State* st, int unit) const;
  bool BoundsApart(const Context::State& st, int a, int b) const;
  static void NearSelfPairs(Context::State* st);
  bool LeavesApart(Context::State* st, int a, int b, double extra_m = 0.0) const;
  void Pose(Context::State* st, int unit) const;
  void PoseAll(Context::State* st) const;
  double PairDistanceRaw(Context::State* st, int a, int b, Eigen::Vector3d* pa,
                         Eigen::Vector3d* pb) const;
  CollisionResult Run(Context::State* st, CheckScope scope, bool cull,
                      std::vector<Contact>* all) const;
  double LeafClearance(Context::State* st, int a, int b, double cap) const;
  double HullClearance(Context::State* st, int a, int b, double enough) const;
  void MotionRates(const Eigen::Ref<const Eigen::VectorXd>& q0,
                   const Eigen::Ref<const Eigen::VectorXd>& q1, Context::State* st) const;
  const double* LocalRates(Context::State* st, int unit) const;
  bool SelfPairFree(Context::State* st, const Context::State::PrePair& p, double need,
                    double step, double* lower) const;
  bool WorldPairFree(Context::State* st, const Context::State::PrePair& p, double outside,
                     double need, double step, double* lower) const;
  bool ExactPairFree(Context::State* st, const Context::State::PrePair& p, double* lower) const;
  template <typename Exact>
  bool BoundThenExact(Context::State* st, const Context::State::PrePair& p, double lb,
                      double* lower, Exact&& exact) const;
  void Walk(const Eigen::Ref<const Eigen::VectorXd>& q0, const Eigen::Ref<const Eigen::VectorXd>& q1,
            int steps, CheckScope scope, Context::State* st, MotionResult* result) const;
};

// The two pair lists, self then world; the one a scope leaves out is replaced by an empty list.
std::array<const std::vector<std::pair<int, int>>*, 2> CollisionChecker::Impl::PairsInScope(
    const Context::State& st, CheckScope scope) {
  static const std::vector<std::pair<int, int>> kNone;
  return {scope == CheckScope::kWorld ? &kNone : &st.self_pairs,
          scope == CheckScope::kSelf ? &kNone : &st.world_pairs};
}

double CollisionChecker::Impl::PaddingOf(int link) const {
  const auto pad = options.link_padding_m.find(model.link(link).name);
  return pad != options.link_padding_m.end() ? pad->second : options.default_padding_m;
}

void CollisionChecker::Impl::Sync(Context::State* st) const {
  const std::uint64_t wv = world ? world->version() : 0;
  if (st->world_version == wv && st->stationary_version == stationary_version) return;
  st->world_version = wv;
  st->stationary_version = stationary_version;
  st->units.clear();
  st->objects.clear();
  st->moving_units.clear();
  st->self_pairs.clear();
  st->world_pairs.clear();

  for (const RobotBody& b : geometry->bodies()) {
    Unit u;
    u.name = b.name;
    u.geometry = b.geometry;
    u.link = b.link;
    u.X_LG = b.X_LG;
    u.moving = link_moves[b.link];
    u.robot = true;
    u.padding = PaddingOf(b.link);
    u.radius = b.radius_m + u.padding;
    st->units.push_back(std::move(u));
  }
  if (world) {
    for (const WorldObject& o : world->objects()) {
      Unit u;
      u.name = o.name;
      u.geometry = o.geometry;
      u.X_LG = o.X_PO;
      u.radius = o.radius_m;
      if (!o.attached_link.empty()) {
        auto link_of = [&](const std::string& link, const char* field) {
          if (!model.has_link(link)) {
            throw CollisionError("world object '" + o.name + "': field '" + field +
                                 "' names unknown link '" + link + "' of " + model.source());
          }
          return model.link_index(link);
        };
        u.link = link_of(o.attached_link, "attached_link");
        u.moving = link_moves[u.link];
        // Held by the link: padded as the link, and as far from the link's origin as its own
        // frame is plus its radius about that frame.
        u.padding = PaddingOf(u.link);
        u.radius = o.X_PO.translation().norm() + o.radius_m + u.padding;
        u.touch_links.push_back(u.link);
        for (const auto& t : o.touch_links) u.touch_links.push_back(link_of(t, "touch_links"));
      }
      st->units.push_back(std::move(u));
    }
  }
  const int n = static_cast<int>(st->units.size());
  {
    std::vector<bool> needed(model.num_links(), false);
    for (const Unit& u : st->units) {
      for (int l = u.link; l >= 0 && link_moves[l] && !needed[l];) {
        needed[l] = true;
        const int pj = model.link(l).parent_joint;
        l = pj >= 0 ? model.joint(pj).parent_link : -1;
      }
    }
    st->fk_steps.clear();
    for (const int li : moving_links) {
      if (!needed[li]) continue;
      const int pj = model.link(li).parent_joint;
      const ik::Joint& j = model.joint(pj);
      Context::State::FkStep f{li, j.parent_link, pj, j.type == ik::JointType::kFixed};
      if (j.type == ik::JointType::kRevolute || j.type == ik::JointType::kContinuous) {
        int nonzero = 0;
        for (int c = 0; c < 3; ++c) {
          if (j.axis_J[c] != 0.0) {
            ++nonzero;
            f.axis = c;
          }
        }
        if (nonzero != 1) f.axis = -1;
        f.pj_rotation_identity = (j.X_PJ.linear().array() == Eigen::Matrix3d::Identity().array()).all();
        f.stationary = chain_joint_of_model_joint[pj] < 0;
        if (f.stationary) {
          f.R = Eigen::AngleAxisd(j.q_index >= 0 ? q_stationary[j.q_index] : 0.0, j.axis_J)
                    .toRotationMatrix();
        }
      }
      st->fk_steps.push_back(f);
    }
  }
  for (int i = 0; i < n; ++i) {
    st->objects.push_back(std::make_unique<Object>(st->units[i].geometry->object()));  // a copy
    if (st->units[i].moving) st->moving_units.push_back(i);
  }
  auto touches = [](const Unit& attached, int link) {
    return std::find(attached.touch_links.begin(), attached.touch_links.end(), link) !=
           attached.touch_links.end();
  };
  for (int i = 0; i < n; ++i) {
    const Unit& a = st->units[i];
    if (a.link < 0) continue;  // fixed world objects pair below
    for (int j = i + 1; j < n; ++j) {
      const Unit& b = st->units[j];
      if (b.link < 0 || !(a.moving || b.moving) || a.link == b.link) continue;
      if (a.robot && b.robot) {
        if (acm.IsAllowed(model.link(a.link).name, model.link(b.link).name)) continue;
      } else if (a.robot && !b.robot) {
        if (touches(b, a.link)) continue;
      } else if (!a.robot && b.robot) {
        if (touches(a, b.link)) continue;
      }
      st->self_pairs.emplace_back(i, j);
    }
  }
  for (const int i : st->moving_units) {
    for (int j = 0; j < n; ++j) {
      if (st->units[j].link < 0) st->world_pairs.emplace_back(i, j);
    }
  }
  st->R.assign(chain.num_joints(), 0.0);
  st->R_unit.assign(static_cast<size_t>(n) * chain.num_joints(), 0.0);
  st->unit_rate.assign(n, 0.0);
  st->unit_accel.assign(n, 0.0);
  st->dq_abs.assign(chain.num_joints(), 0.0);
  st->local_term.assign(static_cast<size_t>(n) * chain.num_joints(), 0.0);
  st->local_stamp.assign(n, 0);
  st->q_motion.resize(chain.num_joints());
  // Static units get their pose once.
  st->q_model = q_stationary;
  model.ForwardKinematicsAllLinks(st->q_model, &st->X_RL);
  for (int i = 0; i < n; ++i) {
    const Unit& u = st->units[i];
    const Eigen::Isometry3d X = u.link < 0 ? u.X_LG : st->X_RL[u.link] * u.X_LG;
    st->objects[i]->setTransform(ToFcl(X));
    st->objects[i]->computeAABB();
  }
  st->fixed_bv.assign(n, fcl::OBBRSSd());
  st->has_fixed_bv.assign(n, 0);
  st->is_obbrss_mesh.assign(n, 0);
  st->vert_begin.assign(n, 0);
  st->vert_end.assign(n, 0);
  st->vert_G.clear();
  st->axes.assign(n, PolytopeAxes());
  for (int i = 0; i < n; ++i) {
    st->is_obbrss_mesh[i] = st->objects[i]->collisionGeometry()->getNodeType() == fcl::BV_OBBRSS;
    if (st->units[i].link < 0) st->has_fixed_bv[i] = FixedShapeBv(*st->objects[i], &st->fixed_bv[i]);
    if (st->units[i].moving && st->is_obbrss_mesh[i]) {
      const auto& m = static_cast<const fcl::BVHModel<fcl::OBBRSSd>&>(*st->objects[i]->collisionGeometry());
      if (m.num_vertices > 0 && m.num_vertices <= kMaxHullVertices) {
        st->vert_begin[i] = static_cast<int>(st->vert_G.size());
        st->vert_G.insert(st->vert_G.end(), m.vertices, m.vertices + m.num_vertices);
        st->vert_end[i] = static_cast<int>(st->vert_G.size());
        if (m.num_tris <= kMaxAxesTriangles) {
          std::vector<std::array<int, 3>> tris(m.num_tris);
          for (int t = 0; t < m.num_tris; ++t) {
            for (int c = 0; c < 3; ++c) tris[t][c] = static_cast<int>(m.tri_indices[t][c]);
          }
          st->axes[i] = MakePolytopeAxes(m.vertices, m.num_vertices, tris);
        }
      }
    }
  }
  st->vert_O.resize(st->vert_G.size());
  // The pre-check's spheres, shape bounds and clearance tables.
  st->spheres.assign(n, UnitSpheres{});
  st->bound_W.assign(n, Eigen::Vector3d::Zero());
  st->sphere_L.clear();
  st->sphere_r.clear();
  st->self_tables.assign(st->self_pairs.size(), nullptr);
  st->tables.reset();
  st->pre_self.clear();
  st->pre_world.clear();
  st->posed.assign(n, st->stamp);
  if (!options.sphere_precheck) return;
  st->tables = PairTablesFor(stationary_version);
  const int num_robot = static_cast<int>(geometry->bodies().size());
  for (size_t k = 0; k < st->self_pairs.size(); ++k) {
    const auto [a, b] = st->self_pairs[k];
    if (a >= num_robot || b >= num_robot) continue;
    const auto it = st->tables->by_bodies.find({a, b});
    if (it != st->tables->by_bodies.end()) st->self_tables[k] = &it->second;
  }
  for (int i = 0; i < n; ++i) {
    const Unit& u = st->units[i];
    UnitSpheres& us = st->spheres[i];
    if (u.link < 0) {
      us.shape = BoundOf(u.geometry);
      us.X_OW = u.X_LG.inverse();
      continue;
    }
    us.begin = static_cast<int>(st->sphere_L.size());
    if (u.robot) {
      const SphereCover& cover = geometry->bodies()[i].spheres_L;
      for (const BoundingSphere& s : cover.spheres) {
        st->sphere_L.push_back(s.center);
        st->sphere_r.push_back(s.radius + u.padding);
      }
      us.bound_L = cover.bound.center;
      us.bound_r = cover.bound.radius + u.padding;
    } else {  // attached: its geometry lies within radius_m of its frame's origin
      const double r = world->objects()[i - geometry->bodies().size()].radius_m;
      if (std::isfinite(r)) {
        st->sphere_L.push_back(u.X_LG.translation());
        st->sphere_r.push_back(r + u.padding);
        us.bound_L = u.X_LG.translation();
        us.bound_r = r + u.padding;
      }
    }
    us.end = static_cast<int>(st->sphere_L.size());
  }
  st->sphere_W.resize(st->sphere_L.size());
  for (int i = 0; i < n; ++i) {
    if (st->units[i].link >= 0) PlaceSpheres(st, i);
  }
  // The pre-check's pair lists (after the spheres and shape bounds they read).
  for (size_t k = 0; k < st->self_pairs.size(); ++k) {
    const auto [a, b] = st->self_pairs[k];
    const PairTable* t = st->self_tables[k];
    if (t && t->q_index < 0 && t->proof_q.empty() && t->Apart(st->q_model))
      continue;  // apart at every configuration
    const double ra = st->spheres[a].bound_r, rb = st->spheres[b].bound_r;
    st->pre_self.push_back({a, b, st->units[a].padding + st->units[b].padding, t,
                            ra >= 0 && rb >= 0 ? Sq(ra + rb + kPrecheckMargin) : -1.0});
  }
  st->self_groups.clear();
  st->self_clusters.clear();
  st->static_x.clear();
  st->static_y.clear();
  st->static_z.clear();
  st->static_reach2.clear();
  st->static_pair.clear();
  st->moving_pairs.clear();
  for (const int m : st->moving_units) {
    std::vector<int> slots;  // pre_self indices of m's pairs with units that do not move
    Eigen::Vector3d lo = Eigen::Vector3d::Constant(kInf), hi = -lo;
    auto other = [&](int k) -> const Eigen::Vector3d& {
      const auto& p = st->pre_self[k];
      return st->bound_W[st->units[p.a].moving ? p.b : p.a];
    };
    for (size_t k = 0; k < st->pre_self.size(); ++k) {
      const auto& p = st->pre_self[k];
      const bool a_moves = st->units[p.a].moving, b_moves = st->units[p.b].moving;
      if (a_moves == b_moves || (a_moves ? p.a : p.b) != m) continue;
      slots.push_back(static_cast<int>(k));
      lo = lo.cwiseMin(other(static_cast<int>(k)));
      hi = hi.cwiseMax(other(static_cast<int>(k)));
    }
    if (slots.empty()) continue;
    int axis = 0;
    (hi - lo).maxCoeff(&axis);
    std::stable_sort(slots.begin(), slots.end(),
                     [&](int x, int y) { return other(x)[axis] < other(y)[axis]; });
    const int cbegin = static_cast<int>(st->self_clusters.size());
    for (size_t first = 0; first < slots.size(); first += kClusterSlots) {
      const size_t last = std::min(slots.size(), first + kClusterSlots);
      Eigen::Vector3d centre = Eigen::Vector3d::Zero();
      for (size_t i = first; i < last; ++i) centre += other(slots[i]);
      centre /= static_cast<double>(last - first);
      double radius = 0.0;
      Context::State::SelfCluster cl{static_cast<int>(st->static_pair.size()), 0, centre.x(),
                                     centre.y(), centre.z(), 0.0};
      for (size_t i = first; i < last; ++i) {
        const auto& p = st->pre_self[slots[i]];
        const Eigen::Vector3d& c = other(slots[i]);
        const double reach2 = p.reach2 >= 0 ? p.reach2 : kInf;
        radius = std::max(radius, (c - centre).norm() + std::sqrt(reach2));
        st->static_x.push_back(c.x());
        st->static_y.push_back(c.y());
        st->static_z.push_back(c.z());
        st->static_reach2.push_back(reach2);
        st->static_pair.push_back(slots[i]);
      }
      cl.end = static_cast<int>(st->static_pair.size());
      // Rounding: 1 um more than the sum (the pairs' reach2 hold kPrecheckMargin, 0.1 mm).
      cl.r2 = Sq(radius + 1e-6);
      st->self_clusters.push_back(cl);
    }
    st->self_groups.push_back({m, cbegin, static_cast<int>(st->self_clusters.size())});
  }
  for (size_t k = 0; k < st->pre_self.size(); ++k) {
    const auto& p = st->pre_self[k];
    if (st->units[p.a].moving && st->units[p.b].moving) st->moving_pairs.push_back(static_cast<int>(k));
  }
  st->near_bits.assign((st->pre_self.size() + 63) / 64, 0);
  // The chain joints between each pair's links: those above one link and not the other.
  auto chain_joints_above = [&](int link) {
    std::uint64_t mask = 0;
    for (int l = link; model.link(l).parent_joint >= 0;) {
      const int j = model.link(l).parent_joint;
      const int ci = chain_joint_of_model_joint[j];
      if (ci >= 0 && ci < 64) mask |= std::uint64_t{1} << ci;  // past 63: always counted
      l = model.joint(j).parent_link;
    }
    return mask;
  };
  st->pre_self_joints_a.clear();
  st->pre_self_joints_b.clear();
  for (const auto& p : st->pre_self) {
    const std::uint64_t above_a = chain_joints_above(st->units[p.a].link);
    const std::uint64_t above_b = chain_joints_above(st->units[p.b].link);
    st->pre_self_joints_a.push_back(above_a & ~above_b);
    st->pre_self_joints_b.push_back(above_b & ~above_a);
  }
  st->pre_self_rate.assign(st->pre_self.size(), 0.0);
  st->pre_self_accel.assign(st->pre_self.size(), 0.0);
  st->pre_self_proven.clear();
  for (size_t k = 0; k < st->pre_self.size(); ++k) {
    if (st->pre_self[k].table && st->pre_self[k].table->proven()) st->pre_self_proven.push_back(k);
  }
  st->world_groups.clear();
  for (const auto& [a, b] : st->world_pairs) {
    const int k = static_cast<int>(st->pre_world.size());
    if (st->world_groups.empty() || st->world_groups.back().unit != a) st->world_groups.push_back({a, k, k});
    ++st->world_groups.back().end;
    st->pre_world.push_back({a, b, st->units[a].padding + st->units[b].padding, nullptr, -1.0});
  }
  st->free_until.assign(st->pre_self.size() + st->pre_world.size(), -1.0);
  st->world_lo = Eigen::Vector3d::Constant(kInf);
  st->world_hi = -st->world_lo;
  for (int i = 0; i < n; ++i) {
    if (st->units[i].link >= 0) continue;
    const UnitSpheres& us = st->spheres[i];
    if (us.shape && us.shape->kind == ShapeBound::kOcTree) {
      // FCL's box of an octree is its root cube; the occupied cells' box is far smaller.
      const OccupancyDistanceField& f = *us.shape->field;
      if (f.empty()) continue;
      for (int corner = 0; corner < 8; ++corner) {
        const Eigen::Vector3d p_O((corner & 1) ? f.occupied_hi().x() : f.occupied_lo().x(),
                                  (corner & 2) ? f.occupied_hi().y() : f.occupied_lo().y(),
                                  (corner & 4) ? f.occupied_hi().z() : f.occupied_lo().z());
        const Eigen::Vector3d p_W = st->units[i].X_LG * p_O;
        st->world_lo = st->world_lo.cwiseMin(p_W);
        st->world_hi = st->world_hi.cwiseMax(p_W);
      }
      continue;
    }
    const fcl::AABBd& box = st->objects[i]->getAABB();
    st->world_lo = st->world_lo.cwiseMin(box.min_);
    st->world_hi = st->world_hi.cwiseMax(box.max_);
  }
}

std::shared_ptr<const PairTables> CollisionChecker::Impl::PairTablesFor(
    std::uint64_t version) const {
  std::lock_guard<std::mutex> lock(table_mutex);
  if (tables && tables_version == version) return tables;
  if (tables) {  // the stationary joints the tables depend on unchanged: the same tables
    bool same = true;
    for (size_t k = 0; k < tables->depends_on_q.size() && same; ++k)
      same = q_stationary[tables->depends_on_q[k]] == tables->built_at[k];
    if (same) {
      tables_version = version;
      return tables;
    }
  }
  ++table_builds;
  auto result = std::make_shared<PairTables>();
  const auto& bodies = geometry->bodies();
  const int nb = static_cast<int>(bodies.size());
  std::vector<std::unique_ptr<Object>> objects;
  for (const auto& b : bodies) objects.push_back(std::make_unique<Object>(b.geometry->object()));
  Eigen::VectorXd q = q_stationary;
  std::vector<Eigen::Isometry3d> X;
  auto joints_above = [&](int link) {
    std::vector<int> joints;
    for (int l = link; model.link(l).parent_joint >= 0; l = model.joint(model.link(l).parent_joint).parent_link)
      joints.push_back(model.link(l).parent_joint);
    return joints;
  };
  auto contains = [](const std::vector<int>& v, int x) {
    return std::find(v.begin(), v.end(), x) != v.end();
  };
  // A lower bound on the clearance of bodies i, j at the model configuration q: their bounding
  // spheres' when these are `enough` or more apart, else FCL's (-inf when they collide).
  auto clearance = [&](int i, int j, double pad, double enough = 0.02) {
    model.ForwardKinematicsAllLinks(q, &X);
    const BoundingSphere& si = bodies[i].spheres_L.bound;
    const BoundingSphere& sj = bodies[j].spheres_L.bound;
    const double spheres = (X[bodies[i].link] * si.center - X[bodies[j].link] * sj.center).norm() -
                           si.radius - sj.radius - pad;
    if (spheres >= enough) return spheres;
    for (const int k : {i, j}) {
      objects[k]->setTransform(ToFcl(X[bodies[k].link] * bodies[k].X_LG));
      objects[k]->computeAABB();
    }
    fcl::CollisionRequestd creq;
    fcl::CollisionResultd cres;
    fcl::collide(objects[i].get(), objects[j].get(), creq, cres);
    if (cres.isCollision()) return -kInf;
    fcl::DistanceRequestd dreq;
    fcl::DistanceResultd dres;
    fcl::distance(objects[i].get(), objects[j].get(), dreq, dres);
    return dres.min_distance - pad;
  };
  // The apart-proof of bodies i, j over the chain joints `between` (ApartProof): cells of the
  // joints' limit box, breadth first (a contact is found at a coarse level), each proven when
  // the clearance at its centre exceeds its displacement bound plus kPrecheckMargin, else halved
  // across the side with the largest half width * reach.
  auto search = [&](int i, int j, const std::vector<int>& between, const std::vector<int>& above_i,
                    double pad) {
    ApartProof proof;
    proof.body_a = i;
    proof.body_b = j;
    proof.link_a = model.link(bodies[i].link).name;
    proof.link_b = model.link(bodies[j].link).name;
    proof.padding_m = pad;
    const size_t k = between.size();
    for (const int jt : between) {
      const ik::Joint& joint = model.joint(jt);
      proof.joints.push_back(joint.name);
      proof.lower.push_back(joint.lower);
      proof.upper.push_back(joint.upper);
      // The reach of the body the joint moves (the side below it), as DisplacementBound walks
      // it: the body's radius about its link, plus every joint offset (and prismatic travel, its
      // largest |d| over the limits, or its stationary value off the chain) up to the joint.
      const int side = contains(above_i, jt) ? i : j;
      double r = bodies[side].radius_m + PaddingOf(bodies[side].link);
      double reach = 1.0;
      for (int l = bodies[side].link; model.link(l).parent_joint >= 0;) {
        const int pj = model.link(l).parent_joint;
        const ik::Joint& up = model.joint(pj);
        if (pj == jt) {
          reach = up.type == ik::JointType::kPrismatic ? 1.0 : r;
          break;
        }
        r += up.X_PJ.translation().norm();
        if (up.type == ik::JointType::kPrismatic) {
          r += chain_joint_of_model_joint[pj] >= 0
                   ? std::max(std::abs(up.lower), std::abs(up.upper))
                   : std::abs(q_stationary[up.q_index]);
        }
        l = up.parent_link;
      }
      proof.reach_m.push_back(reach);
    }
    for (size_t d = 0; d < k; ++d) {
      if (!std::isfinite(proof.lower[d]) || !std::isfinite(proof.upper[d]) ||
          !std::isfinite(proof.reach_m[d])) {
        proof.reason = "joint " + proof.joints[d] + " has no finite limits";
        return proof;
      }
    }
    std::vector<ApartProofCell> queue(1);
    for (size_t d = 0; d < k; ++d) {
      queue[0].center_rad.push_back(0.5 * (proof.lower[d] + proof.upper[d]));
      queue[0].half_width_rad.push_back(0.5 * (proof.upper[d] - proof.lower[d]));
    }
    auto at = [&](const ApartProofCell& c) {
      std::string where;
      for (size_t d = 0; d < k; ++d)
        where += (d ? ", " : "") + proof.joints[d] + " " + std::to_string(c.center_rad[d]);
      return where;
    };
    for (size_t next = 0; next < queue.size(); ++next) {
      if (proof.evaluations >= kProofMaxCells) {
        proof.reason = std::to_string(kProofMaxCells) + " cells evaluated, not all proven";
        proof.cells.clear();
        return proof;
      }
      ApartProofCell cell = queue[next];
      cell.bound_m = 0.0;
      for (size_t d = 0; d < k; ++d) cell.bound_m += cell.half_width_rad[d] * proof.reach_m[d];
      for (size_t d = 0; d < k; ++d) q[model.joint(between[d]).q_index] = cell.center_rad[d];
      const double need = cell.bound_m + kPrecheckMargin;
      cell.clearance_m = clearance(i, j, pad, need + 1e-3);
      ++proof.evaluations;
      if (cell.clearance_m > need) {
        proof.cells.push_back(std::move(cell));
        continue;
      }
      if (!(cell.clearance_m > kPrecheckMargin)) {
        proof.reason = "within its padding + 0.1 mm at " + at(cell);
        proof.failed_at_rad = cell.center_rad;
        proof.cells.clear();
        return proof;
      }
      if (cell.bound_m < kProofMinBound) {
        proof.reason = "a cell of bound < 0.1 mm not proven at " + at(cell);
        proof.failed_at_rad = cell.center_rad;
        proof.cells.clear();
        return proof;
      }
      // Split each side d into m_d equal parts so that sum_d (h_d / m_d) R_d is at most this
      // centre's clearance (the children near it then pass on about the same clearance); when
      // that would make more than 64 children, halve the side with the largest h_d R_d.
      const double share = (cell.clearance_m - kPrecheckMargin) / static_cast<double>(k);
      std::array<int, kProofMaxJoints> parts{};
      long children = 1;
      for (size_t d = 0; d < k; ++d) {
        parts[d] = std::max(1, static_cast<int>(std::ceil(
                                   std::min(64.0, cell.half_width_rad[d] * proof.reach_m[d] / share))));
        children *= parts[d];
      }
      if (children > 64 || children < 2) {
        size_t split = 0;
        for (size_t d = 1; d < k; ++d) {
          if (cell.half_width_rad[d] * proof.reach_m[d] > cell.half_width_rad[split] * proof.reach_m[split])
            split = d;
        }
        parts.fill(1);
        parts[split] = 2;
        children = 2;
      }
      for (long c = 0; c < children; ++c) {
        ApartProofCell child;
        long rest = c;
        for (size_t d = 0; d < k; ++d) {
          const int part = static_cast<int>(rest % parts[d]);
          rest /= parts[d];
          const double h = cell.half_width_rad[d] / parts[d];
          child.half_width_rad.push_back(h);
          child.center_rad.push_back(cell.center_rad[d] - cell.half_width_rad[d] + (2 * part + 1) * h);
        }
        queue.push_back(std::move(child));
      }
    }
    proof.proven = true;
    return proof;
  };
  // A refused pair's partial proof (ApartProof::partial): the box halved breadth first across
  // the joint with the largest half width * reach; a cell is proven as in `search`, left to FCL
  // when its bound is small (kPartialMinBound, or kPartialMinBoundInside where its centre is
  // within the padding) or the evaluations are spent, else split.
  auto partial = [&](int i, int j, const std::vector<int>& between, double pad, ApartProof* proof) {
    const size_t k = between.size();
    struct Item {
      int node;
      std::vector<double> c, h;
    };
    std::vector<Item> queue(1);
    queue[0].node = 0;
    for (size_t d = 0; d < k; ++d) {
      queue[0].c.push_back(0.5 * (proof->lower[d] + proof->upper[d]));
      queue[0].h.push_back(0.5 * (proof->upper[d] - proof->lower[d]));
    }
    proof->partial.assign(1, ApartTreeNode{});
    double box = 1.0, proven_volume = 0.0;
    for (size_t d = 0; d < k; ++d) box *= 2 * queue[0].h[d];
    for (size_t next = 0; next < queue.size(); ++next) {
      const Item item = queue[next];
      ApartProofCell cell;
      cell.center_rad = item.c;
      cell.half_width_rad = item.h;
      for (size_t d = 0; d < k; ++d) cell.bound_m += item.h[d] * proof->reach_m[d];
      if (proof->partial_evaluations >= kPartialMaxEvaluations) continue;  // a leaf left to FCL
      for (size_t d = 0; d < k; ++d) q[model.joint(between[d]).q_index] = item.c[d];
      const double need = cell.bound_m + kPrecheckMargin;
      cell.clearance_m = clearance(i, j, pad, need + 1e-3);
      ++proof->partial_evaluations;
      if (cell.clearance_m > need) {
        proof->partial[item.node].cell = static_cast<int>(proof->partial_cells.size());
        double v = 1.0;
        for (size_t d = 0; d < k; ++d) v *= 2 * item.h[d];
        proven_volume += v;
        proof->partial_cells.push_back(std::move(cell));
        continue;
      }
      const bool inside = !(cell.clearance_m > kPrecheckMargin);
      if (cell.bound_m < (inside ? kPartialMinBoundInside : kPartialMinBound)) continue;
      // The search's split where the centre clears the padding, else halves.
      std::array<int, kProofMaxJoints> parts{};
      parts.fill(1);
      long children = 1;
      if (!inside) {
        const double share = (cell.clearance_m - kPrecheckMargin) / static_cast<double>(k);
        for (size_t d = 0; d < k; ++d) {
          parts[d] = std::max(1, static_cast<int>(std::ceil(
                                     std::min(64.0, item.h[d] * proof->reach_m[d] / share))));
          children *= parts[d];
        }
      }
      if (inside || children > 64 || children < 2) {
        size_t split = 0;
        for (size_t d = 1; d < k; ++d) {
          if (item.h[d] * proof->reach_m[d] > item.h[split] * proof->reach_m[split]) split = d;
        }
        parts.fill(1);
        parts[split] = 2;
        children = 2;
      }
      const int first = static_cast<int>(proof->partial.size());
      proof->partial.resize(proof->partial.size() + children);
      ApartTreeNode& node = proof->partial[item.node];
      node.first_child = first;
      for (size_t d = 0; d < k; ++d) {
        node.parts.push_back(parts[d]);
        node.lower_rad.push_back(item.c[d] - item.h[d]);
        node.width_rad.push_back(2 * item.h[d] / parts[d]);
      }
      for (long c = 0; c < children; ++c) {
        Item child;
        child.node = first + static_cast<int>(c);
        long rest = c;
        for (size_t d = 0; d < k; ++d) {
          const int part = static_cast<int>(rest % parts[d]);
          rest /= parts[d];
          const double h = item.h[d] / parts[d];
          child.h.push_back(h);
          child.c.push_back(item.c[d] - item.h[d] + (2 * part + 1) * h);
        }
        queue.push_back(std::move(child));
      }
    }
    proof->partial_fraction = proven_volume / box;
  };
  auto prove = [&](int i, int j, const std::vector<int>& between, const std::vector<int>& above_i,
                   double pad) {
    const auto done = proofs_done.find({i, j});
    if (done != proofs_done.end()) return done->second;
    std::vector<double> key = {pad, bodies[i].radius_m, bodies[j].radius_m};
    for (const int body : {i, j}) {
      const Eigen::Matrix4d& X_LG = bodies[body].X_LG.matrix();
      key.insert(key.end(), X_LG.data(), X_LG.data() + 16);
      for (int l = bodies[body].link; model.link(l).parent_joint >= 0;) {
        const ik::Joint& up = model.joint(model.link(l).parent_joint);
        const Eigen::Matrix4d& P = up.X_PJ.matrix();
        key.push_back(static_cast<double>(up.type));
        key.insert(key.end(), P.data(), P.data() + 16);
        key.insert(key.end(), up.axis_J.data(), up.axis_J.data() + 3);
        key.push_back(up.lower);
        key.push_back(up.upper);
        key.push_back(chain_joint_of_model_joint[model.link(l).parent_joint] >= 0 ? 1.0 : 0.0);
        l = up.parent_link;
      }
      key.push_back(-1.0);  // separates the two walks
    }
    const GeometryPtr& shape_a = bodies[i].geometry;
    const GeometryPtr& shape_b = bodies[j].geometry;
    const uint64_t shapes_hash[2] = {ShapeHash(*shape_a), ShapeHash(*shape_b)};
    uint64_t content_hash =
        HashBytes(key.data(), key.size() * sizeof(double), HashBytes(shapes_hash, sizeof shapes_hash));
    // The hash finds candidates; the key and both shapes are then compared in full, so a hash
    // collision never reuses another pair's proof.
    const auto same = [&](const ProofCacheEntry& e) {
      return e.content_hash == content_hash && e.key == key && ShapesEqual(*e.shape_a, *shape_a) &&
             ShapesEqual(*e.shape_b, *shape_b);
    };
    ApartProof proof;
    bool cached = false;
    {
      std::lock_guard<std::mutex> cache_lock(proof_cache_mutex);
      if (proof_cache_hooks.constant_hash) content_hash = 0;
      for (const ProofCacheEntry& e : proof_cache) {
        if (same(e)) {
          proof = e.proof;
          cached = true;
          break;
        }
      }
    }
    if (!cached) {
      proof = search(i, j, between, above_i, pad);
      if (!proof.proven && proof.failed_at_rad.size() == between.size()) partial(i, j, between, pad, &proof);
      for (const int jt : between) q[model.joint(jt).q_index] = q_stationary[model.joint(jt).q_index];
      const size_t bytes = ProofBytes(proof);
      std::lock_guard<std::mutex> cache_lock(proof_cache_mutex);
      ++proof_searches;
      // Another checker may have searched the same content meanwhile: keep one entry.
      if (std::none_of(proof_cache.begin(), proof_cache.end(), same)) {
        proof_cache.push_back({shape_a, shape_b, content_hash, std::move(key), proof, bytes});
        proof_cache_bytes += bytes;
        while (proof_cache.size() > proof_cache_hooks.max_entries ||
               (proof_cache_bytes > proof_cache_hooks.max_bytes && proof_cache.size() > 1)) {
          proof_cache_bytes -= proof_cache.front().bytes;
          proof_cache.pop_front();
        }
      }
    }
    proof.body_a = i;  // the same content under this model's indices and names
    proof.body_b = j;
    proof.link_a = model.link(bodies[i].link).name;
    proof.link_b = model.link(bodies[j].link).name;
    proofs_done.emplace(std::make_pair(i, j), proof);
    return proof;
  };
  for (int i = 0; i < nb; ++i) {
    for (int j = i + 1; j < nb; ++j) {
      const int li = bodies[i].link, lj = bodies[j].link;
      if (li == lj || !(link_moves[li] || link_moves[lj])) continue;
      if (acm.IsAllowed(model.link(li).name, model.link(lj).name)) continue;
      const std::vector<int> above_i = joints_above(li), above_j = joints_above(lj);
      std::vector<int> between;  // chain joints on the tree path between the two links
      for (const int jt : above_i) {
        if (!contains(above_j, jt) && chain_joint_of_model_joint[jt] >= 0) between.push_back(jt);
      }
      for (const int jt : above_j) {
        if (!contains(above_i, jt) && chain_joint_of_model_joint[jt] >= 0) between.push_back(jt);
      }
      if (between.size() > kProofMaxJoints) continue;
      if (between.size() >= 2) {
        // Proofs only for pairs whose relative pose depends on chain joints alone (no movable
        // joint off the chain between them): they never need rebuilding.
        bool chain_only = true;
        for (const auto* side : {&above_i, &above_j}) {
          const auto& other = side == &above_i ? above_j : above_i;
          for (const int jt : *side) {
            if (!contains(other, jt) && chain_joint_of_model_joint[jt] < 0 && model.joint(jt).q_index >= 0)
              chain_only = false;
          }
        }
        if (!chain_only) continue;
      }
      for (const int jt : above_i) {
        if (!contains(above_j, jt) && chain_joint_of_model_joint[jt] < 0 &&
            model.joint(jt).q_index >= 0 && !contains(result->depends_on_q, model.joint(jt).q_index))
          result->depends_on_q.push_back(model.joint(jt).q_index);
      }
      for (const int jt : above_j) {
        if (!contains(above_i, jt) && chain_joint_of_model_joint[jt] < 0 &&
            model.joint(jt).q_index >= 0 && !contains(result->depends_on_q, model.joint(jt).q_index))
          result->depends_on_q.push_back(model.joint(jt).q_index);
      }
      const double pad = PaddingOf(li) + PaddingOf(lj);
      PairTable table;
      if (between.size() >= 2) {
        ApartProof proof = prove(i, j, between, above_i, pad);
        const bool proven = proof.proven;
        if (proven) {
          double slack = kInf;
          for (const ApartProofCell& c : proof.cells) slack = std::min(slack, c.clearance_m - c.bound_m);
          table.proof_slack = static_cast<double>(RoundDown(slack));
          for (const int jt : between) {
            table.proof_q.push_back(model.joint(jt).q_index);
            table.proof_chain.push_back(chain_joint_of_model_joint[jt]);
            table.proof_lo.push_back(model.joint(jt).lower);
            table.proof_hi.push_back(model.joint(jt).upper);
          }
        }
        if (!proven && !proof.partial.empty()) {
          for (const int jt : between) {
            table.proof_q.push_back(model.joint(jt).q_index);
            table.proof_chain.push_back(chain_joint_of_model_joint[jt]);
            table.proof_lo.push_back(model.joint(jt).lower);
            table.proof_hi.push_back(model.joint(jt).upper);
          }
          for (const ApartTreeNode& n : proof.partial) {
            PairTable::Node node;
            node.first_child = n.first_child;
            int stride = 1;
            for (size_t d = 0; d < n.parts.size(); ++d) {
              node.parts[d] = n.parts[d];
              node.stride[d] = stride;
              stride *= n.parts[d];
              node.lo[d] = n.lower_rad[d];
              node.inv_width[d] = 1.0 / n.width_rad[d];
            }
            if (n.first_child < 0 && n.cell >= 0) {
              const ApartProofCell& c = proof.partial_cells[n.cell];
              node.slack = static_cast<double>(RoundDown(c.clearance_m - c.bound_m));
            }
            table.tree.push_back(node);
          }
        }
        const bool partial_table = !proven && !proof.partial.empty();
        result->proofs.push_back(std::move(proof));
        if (!proven && !partial_table) continue;
      } else if (between.empty()) {
        table.clearance.push_back(RoundDown(clearance(i, j, pad)));
      } else {
        const ik::Joint& joint = model.joint(between[0]);
        if (!std::isfinite(joint.lower) || !std::isfinite(joint.upper)) continue;
        table.q_index = joint.q_index;
        table.lo = joint.lower;
        table.bins = std::max(1, static_cast<int>(std::ceil((joint.upper - joint.lower) / kTableBinRad)));
        const double width = (joint.upper - joint.lower) / table.bins;
        table.inv_width = 1.0 / width;
        // The side the joint moves relative to the other.
        const int side = contains(above_i, between[0]) ? i : j;
        double reach = 1.0;  // prismatic: |dd|
        if (joint.type != ik::JointType::kPrismatic) {
          model.ForwardKinematicsAllLinks(q, &X);
          reach = (X[bodies[side].link].translation() - X[joint.child_link].translation()).norm() +
                  bodies[side].radius_m;
        }
        for (int k = 0; k < table.bins; ++k) {
          q[joint.q_index] = joint.lower + (k + 0.5) * width;
          table.clearance.push_back(RoundDown(clearance(i, j, pad) - 0.5 * width * reach));
        }
        q[joint.q_index] = q_stationary[joint.q_index];
      }
      result->by_bodies.emplace(std::make_pair(i, j), std::move(table));
    }
  }
  for (const int k : result->depends_on_q) result->built_at.push_back(q_stationary[k]);
  tables = result;
  tables_version = version;
  return result;
}

std::shared_ptr<const ShapeBound> CollisionChecker::Impl::BoundOf(const GeometryPtr& shape) const {
  std::lock_guard<std::mutex> lock(bound_mutex);
  for (const auto& [weak, bound] : bound_cache) {
    if (weak.lock() == shape) return bound;
  }
  bound_cache.erase(std::remove_if(bound_cache.begin(), bound_cache.end(),
                                   [](const auto& e) { return e.first.expired(); }),
                    bound_cache.end());
  auto bound = MakeShapeBound(shape->geometry());
  bound_cache.emplace_back(shape, bound);
  return bound;
}

// World centres of a robot body's or attached object's spheres at the current state.
void CollisionChecker::Impl::PlaceSpheres(Context::State* st, int unit) const {
  UnitSpheres& us = st->spheres[unit];
  const Eigen::Isometry3d& X = st->X_RL[st->units[unit].link];
  st->bound_W[unit] = X * us.bound_L;
  for (int k = us.begin; k < us.end; ++k) st->sphere_W[k] = X * st->sphere_L[k];
  us.stamp = st->stamp;
}

// Sets near_bits: the pre_self pairs whose bounding spheres are not provably farther apart than
// reach2 (the test `(c_a - c_b).squaredNorm() > reach2` of each pair, no spheres: never apart).
// The pairs of a moving unit and a unit that does not move are tested by moving unit over
// contiguous arrays of the other units' centres (the squared distance less reach2 not above 0:
// near); the pairs of two moving units one by one.
void CollisionChecker::Impl::NearSelfPairs(Context::State* st) {
  std::fill(st->near_bits.begin(), st->near_bits.end(), 0);
  auto mark = [st](int k) { st->near_bits[k >> 6] |= std::uint64_t{1} << (k & 63); };
  const double* __restrict sx = st->static_x.data();
  const double* __restrict sy = st->static_y.data();
  const double* __restrict sz = st->static_z.data();
  const double* __restrict sr2 = st->static_reach2.data();
  const int* __restrict pair = st->static_pair.data();
  for (const auto& g : st->self_groups) {
    const Eigen::Vector3d& c = st->bound_W[g.unit];
    const double cx = c.x(), cy = c.y(), cz = c.z();
    for (int ci = g.begin; ci < g.end; ++ci) {
      const Context::State::SelfCluster& cl = st->self_clusters[ci];
      const double ex = cx - cl.x, ey = cy - cl.y, ez = cz - cl.z;
      if (ex * ex + ey * ey + ez * ez > cl.r2) continue;  // outside every slot's reach ball
      for (int i = cl.begin; i < cl.end; ++i) {
        const double dx = cx - sx[i], dy = cy - sy[i], dz = cz - sz[i];
        if (!(dx * dx + dy * dy + dz * dz - sr2[i] > 0)) mark(pair[i]);
      }
    }
  }
  for (const int k : st->moving_pairs) {
    const auto& p = st->pre_self[k];
    if (!(p.reach2 >= 0 && (st->bound_W[p.a] - st->bound_W[p.b]).squaredNorm() > p.reach2)) mark(k);
  }
}

// True only if the pair (a, b) is provably farther apart than its padding, so that FCL would
// find it free too: by the bounding spheres of a and b (b fixed in the world: a's bounding
// sphere against b's shape bound).
bool CollisionChecker::Impl::BoundsApart(const Context::State& st, int a, int b) const {
  const UnitSpheres& A = st.spheres[a];
  const UnitSpheres& B = st.spheres[b];
  if (A.bound_r < 0) return false;
  if (st.units[b].link < 0) {  // a fixed world object
    return B.shape && B.shape->kind != ShapeBound::kNone &&
           B.shape->Apart(B.X_OW * st.bound_W[a], A.bound_r + kPrecheckMargin);
  }
  return B.bound_r >= 0 && (st.bound_W[a] - st.bound_W[b]).squaredNorm() >
                               Sq(A.bound_r + B.bound_r + kPrecheckMargin);
}

// The same by the leaf spheres: a's against b's, or a's against b's shape bound; with extra_m,
// provably farther apart than the padding plus extra_m.
bool CollisionChecker::Impl::LeavesApart(Context::State* st, int a, int b, double extra_m) const {
  const double margin = kPrecheckMargin + extra_m;
  UnitSpheres& A = st->spheres[a];
  UnitSpheres& B = st->spheres[b];
  if (A.bound_r < 0) return false;
  if (st->units[a].moving && A.stamp != st->stamp) PlaceSpheres(st, a);
  if (st->units[b].link < 0) {  // a fixed world object
    if (!B.shape || B.shape->kind == ShapeBound::kNone) return false;
    for (int i = A.begin; i < A.end; ++i) {
      if (!B.shape->Apart(B.X_OW * st->sphere_W[i], st->sphere_r[i] + margin))
        return false;
    }
    return true;
  }
  if (B.bound_r < 0) return false;
  if (st->units[b].moving && B.stamp != st->stamp) PlaceSpheres(st, b);
  for (int i = A.begin; i < A.end; ++i) {
    const Eigen::Vector3d& c = st->sphere_W[i];
    const double r = st->sphere_r[i] + margin;
    if ((c - st->bound_W[b]).squaredNorm() > Sq(r + B.bound_r)) continue;
    for (int j = B.begin; j < B.end; ++j) {
      if ((c - st->sphere_W[j]).squaredNorm() <= Sq(r + st->sphere_r[j])) return false;
    }
  }
  return true;
}

// A lower bound on the distance less the padding of the pair (a, b) by their leaf spheres (b
// fixed in the world: a's leaf spheres against b's shape bound), or at least `cap` when that
// is all the caller needs; -inf where there are no spheres or shape bound.
double CollisionChecker::Impl::LeafClearance(Context::State* st, int a, int b, double cap) const {
  UnitSpheres& A = st->spheres[a];
  UnitSpheres& B = st->spheres[b];
  if (A.bound_r < 0) return -kInf;
  if (st->units[a].moving && A.stamp != st->stamp) PlaceSpheres(st, a);
  double best = cap;
  if (st->units[b].link < 0) {
    if (!B.shape || B.shape->kind == ShapeBound::kNone) return -kInf;
    for (int i = A.begin; i < A.end; ++i) {
      const double r = st->sphere_r[i];
      best = std::min(best, B.shape->LowerBound(B.X_OW * st->sphere_W[i], best + r) - r);
    }
    return best;
  }
  if (B.bound_r < 0) return -kInf;
  if (st->units[b].moving && B.stamp != st->stamp) PlaceSpheres(st, b);
  for (int i = A.begin; i < A.end; ++i) {
    const Eigen::Vector3d& c = st->sphere_W[i];
    const double r = st->sphere_r[i];
    if ((c - st->bound_W[b]).norm() - r - B.bound_r >= best) continue;
    for (int j = B.begin; j < B.end; ++j) {
      const double reach = best + r + st->sphere_r[j];
      const double d2 = (c - st->sphere_W[j]).squaredNorm();
      if (reach > 0 && d2 >= reach * reach) continue;
      best = std::min(best, std::sqrt(d2) - r - st->sphere_r[j]);
    }
  }
  return best;
}

// A lower bound on the distance (unpadded) between the moving mesh unit a and the fixed world
// primitive b (box, cylinder, sphere or half-space): HullPrimitiveLowerBound over a's vertices,
// whose convex hull holds every triangle of the mesh, with a's candidate directions (if any)
// tried while it is below `enough`; -inf for other pairs.
double CollisionChecker::Impl::HullClearance(Context::State* st, int a, int b, double enough) const {
  const int begin = st->vert_begin[a], end = st->vert_end[a];
  const ShapeBound* shape = st->spheres[b].shape.get();
  if (begin == end || !shape) return -kInf;
  const PolytopeAxes* axes = st->axes[a].normals_G.empty() ? nullptr : &st->axes[a];
  if (shape->kind == ShapeBound::kOcTree) {
    // Against the occupied cells near the hull, only where more than the plain bound is asked
    // for (CheckMotion's walk; Check passes -inf and leaves the pair to FCL).
    if (!(enough > -kInf)) return -kInf;
    const Eigen::Isometry3d X_OG =
        st->spheres[b].X_OW * (st->X_RL[st->units[a].link] * st->units[a].X_LG);
    return shape->field->HullLowerBound(X_OG, &st->vert_G[begin], end - begin, &st->vert_O[begin],
                                        axes, enough);
  }
  HullShape h;
  switch (shape->kind) {
    case ShapeBound::kBox:
      h.kind = HullShape::kBox;
      h.half = shape->half;
      break;
    case ShapeBound::kCylinder:
      h.kind = HullShape::kCylinder;
      h.radius = shape->radius;
      h.half_length = shape->half_length;
      break;
    case ShapeBound::kSphere:
      h.kind = HullShape::kSphere;
      h.radius = shape->radius;
      break;
    case ShapeBound::kHalfspace:
      h.kind = HullShape::kHalfspace;
      h.normal = shape->normal;
      h.offset = shape->offset;
      break;
    default:
      return -kInf;
  }
  const Eigen::Isometry3d X_OG = st->spheres[b].X_OW * (st->X_RL[st->units[a].link] * st->units[a].X_LG);
  return HullPrimitiveLowerBound(h, X_OG, &st->vert_G[begin], end - begin, &st->vert_O[begin], axes, enough);
}

// The approach rates of conservative advancement for the motion q0 -> q1 (per unit of t, m),
// after DisplacementBound filled st->R_unit: a moving unit moves at most sum_i |dq_i| R_u,i,
// R_u,i its own reach below chain joint i (the world pairs' rate); a robot pair's relative
// motion is at most the first unit's share over the chain joints above it and not above the
// second, plus the second's over those above it and not the first (the joints above both move
// the two rigidly together).
void CollisionChecker::Impl::MotionRates(const Eigen::Ref<const Eigen::VectorXd>& q0,
                                         const Eigen::Ref<const Eigen::VectorXd>& q1,
                                         Context::State* st) const {
  const int nj = chain.num_joints();
  for (const int u : st->moving_units) {
    const double* R = &st->R_unit[static_cast<size_t>(u) * nj];
    double rate = 0.0;
    for (int i = 0; i < nj; ++i) rate += std::abs(q1[i] - q0[i]) * R[i];
    st->unit_rate[u] = rate;
  }
  for (size_t k = 0; k < st->pre_self.size(); ++k) {
    const auto& p = st->pre_self[k];
    const double* Ra = &st->R_unit[static_cast<size_t>(p.a) * nj];
    const double* Rb = &st->R_unit[static_cast<size_t>(p.b) * nj];
    const std::uint64_t ma = st->pre_self_joints_a[k], mb = st->pre_self_joints_b[k];
    double rate = 0.0;
    for (int i = 0; i < nj; ++i) {
      const double dq = std::abs(q1[i] - q0[i]);
      if (i >= 64 || (ma >> i) & 1U) rate += dq * Ra[i];
      if (i >= 64 || (mb >> i) & 1U) rate += dq * Rb[i];
    }
    st->pre_self_rate[k] = rate;
  }
  // The local rates' quadratic terms (LocalRates): along the motion a point's distance from
  // revolute joint i's axis grows at most as fast as the joints below i move it relative to i's
  // frame, S_u,i = sum_{j > i} |dq_j| R_u,j; a pair's coefficient is sum_i |dq_i| S_u,i over the
  // joints of its rate (both sides for a robot pair).
  for (int i = 0; i < nj; ++i) st->dq_abs[i] = std::abs(q1[i] - q0[i]);
  auto accel = [&](int u, std::uint64_t mask) {
    const double* R = &st->R_unit[static_cast<size_t>(u) * nj];
    double tail = 0.0, sum = 0.0;
    for (int i = nj - 1; i >= 0; --i) {
      if (R[i] == 0.0) continue;
      if (chain.is_revolute(i) && (i >= 64 || (mask >> i) & 1U)) sum += st->dq_abs[i] * tail;
      tail += st->dq_abs[i] * R[i];
    }
    return sum;
  };
  for (const int u : st->moving_units) st->unit_accel[u] = accel(u, ~std::uint64_t{0});
  for (size_t k = 0; k < st->pre_self.size(); ++k) {
    const auto& p = st->pre_self[k];
    st->pre_self_accel[k] = accel(p.a, st->pre_self_joints_a[k]) + accel(p.b, st->pre_self_joints_b[k]);
  }
}

// The local rates at the current state of the walk (after MotionRates): per chain joint i,
// |dq_i| times a bound on the distance of any point of the (padded) unit from joint i's axis
// here: the bounding sphere's centre's distance from the axis plus its radius, at most the
// reach R_u,i (prismatic joints, and units without spheres: |dq_i| R_u,i, the old rate). A
// revolute joint turning by dq moves a point by at most |dq| times its distance from the axis,
// and that distance changes along the motion only through the joints below i (S_u,i, see
// MotionRates), so over t .. t + d a point of the unit moves at most
// d sum_i term_i + d^2 / 2 sum_i |dq_i| S_u,i.
const double* CollisionChecker::Impl::LocalRates(Context::State* st, int unit) const {
  const int nj = chain.num_joints();
  double* term = &st->local_term[static_cast<size_t>(unit) * nj];
  if (st->local_stamp[unit] == st->stamp) return term;
  st->local_stamp[unit] = st->stamp;
  const double* R = &st->R_unit[static_cast<size_t>(unit) * nj];
  const UnitSpheres& us = st->spheres[unit];
  const Eigen::Vector3d& c = st->bound_W[unit];
  for (int i = 0; i < nj; ++i) {
    if (R[i] == 0.0) {
      term[i] = 0.0;
    } else if (!chain.is_revolute(i) || us.bound_r < 0) {
      term[i] = st->dq_abs[i] * R[i];
    } else {
      const Eigen::Isometry3d& X = st->X_RL[chain_child_link[i]];
      const double r = (X.linear() * chain_axis_J[i]).cross(c - X.translation()).norm() + us.bound_r;
      term[i] = st->dq_abs[i] * std::min(r, R[i]);
    }
  }
  return term;
}

// The tail SelfPairFree and WorldPairFree share: `lb` is the best lower bound on the pair's
// clearance less its padding so far; if it does not decide, the pair's FCL objects are posed and
// their AABB gap tried, and only then `exact(lower)` (FCL) decides. *lower is the best bound
// met (exact may raise it).
template <typename Exact>
inline bool CollisionChecker::Impl::BoundThenExact(Context::State* st,
                                                   const Context::State::PrePair& p, double lb,
                                                   double* lower, Exact&& exact) const {
  *lower = lb;
  if (lb > kPrecheckMargin) return true;
  Pose(st, p.a);
  Pose(st, p.b);
  lb = std::max(lb, AabbDistance(st->objects[p.a]->getAABB(), st->objects[p.b]->getAABB()) - p.pad);
  *lower = lb;
  if (lb > kPrecheckMargin) return true;
  return exact(lower);
}

// One robot pair at the current state, as Run checks it (the pair's table, bounding spheres,
// leaf spheres, the AABB cull, FCL), keeping the best lower bound on its clearance less its
// padding met on the way (capped at `need`: no more is asked). False if the pair collides;
// true with *lower >= need, or > kPrecheckMargin where a bound decided, or the bound FCL's
// free answer leaves (possibly <= kPrecheckMargin or -inf). A bound that decides the pair free
// but is below `step` (it would not prove the walk's next state) is replaced by FCL's distance
// when that is larger (exact between two meshes: one distance costs less than the states a
// weak bound makes the walk visit).
bool CollisionChecker::Impl::SelfPairFree(Context::State* st, const Context::State::PrePair& p,
                                          double need, double step, double* lower) const {
  double lb = p.table ? p.table->Lower(st->q_model) : -kInf;
  if (lb < need && p.reach2 >= 0) {
    lb = std::max(lb, (st->bound_W[p.a] - st->bound_W[p.b]).norm() - st->spheres[p.a].bound_r -
                          st->spheres[p.b].bound_r);
    if (lb < need) lb = std::max(lb, LeafClearance(st, p.a, p.b, need));
  }
  bool distance_done = false;
  if (!BoundThenExact(st, p, lb, lower, [&](double* low) {
        distance_done = true;
        return ExactPairFree(st, p, low);
      })) {
    return false;
  }
  if (!distance_done && *lower > kPrecheckMargin && *lower < step) {
    Pose(st, p.a);
    Pose(st, p.b);
    Eigen::Vector3d pa, pb;
    *lower = std::max(*lower, PairDistanceRaw(st, p.a, p.b, &pa, &pb) - p.pad);
  }
  return true;
}

// The same for a world pair; `outside` is the moving unit's bounding sphere's clearance of the
// box of all fixed world objects (-inf without spheres).
bool CollisionChecker::Impl::WorldPairFree(Context::State* st, const Context::State::PrePair& p,
                                           double outside, double need, double step,
                                           double* lower) const {
  double lb = outside;
  const UnitSpheres& A = st->spheres[p.a];
  const UnitSpheres& B = st->spheres[p.b];
  if (lb < need && A.bound_r >= 0 && B.shape && B.shape->kind != ShapeBound::kNone) {
    lb = std::max(lb, B.shape->LowerBound(B.X_OW * st->bound_W[p.a], need + A.bound_r) - A.bound_r);
    if (lb < need) lb = std::max(lb, LeafClearance(st, p.a, p.b, need));
    // The hull bound where the spheres do not prove the next state of the walk (`step`: the
    // bound that does), or leave the pair to FCL. Its candidate directions are tried until it
    // proves kHullEnoughSteps states ahead (or the rest of the motion, `need`, if less), not the
    // whole rest: any direction's separation is a lower bound, so a bound cut short is still one
    // and the walk's answer is the same (the states it visits are checked in full); session 15,
    // callgrind over 6 problems x 2 runs: 1135.5 M -> 1105.7 M instructions, the same states.
    if (lb < step) {
      lb = std::max(lb, HullClearance(st, p.a, p.b, std::min(need, kHullEnoughSteps * step) + p.pad) - p.pad);
    }
  }
  return BoundThenExact(st, p, lb, lower, [&](double*) { return !NarrowWorld(st, p.a, p.b, nullptr); });
}

// FCL decides a robot pair the bounds could not: by its distance, which also bounds the
// clearance for the motion (two meshes farther apart than their padding plus kPrecheckMargin
// are free for Narrow's collide too: no triangles of the two meet), else by Narrow, the exact
// answer. (World pairs go to Narrow alone: FCL's mesh-primitive distance runs GJK per triangle
// and cost more than the checks it saved; the leaf spheres bound those well.)
bool CollisionChecker::Impl::ExactPairFree(Context::State* st, const Context::State::PrePair& p,
                                           double* lower) const {
  Eigen::Vector3d pa, pb;
  const double d = PairDistanceRaw(st, p.a, p.b, &pa, &pb) - p.pad;
  if (d > kPrecheckMargin) {
    *lower = std::max(*lower, d);
    return true;
  }
  return !Narrow(st, p.a, p.b, nullptr);
}

// CheckMotion's walk with the pre-check (conservative advancement per pair): every pair keeps
// the t up to which it is proven free (free_until). At a state, only the pairs whose proof ran
// out are checked (SelfPairFree / WorldPairFree); a free pair's lower bound c on its clearance
// (less its padding) proves it free for (c - kPrecheckMargin) / rate more of the motion, rate
// its approach rate (MotionRates). The next state checked is the first that some pair's proof
// does not cover; the others are proven free. Or first a probe past it (as far past it as the
// proof that ran out reached): where every pair evaluated there is proven back to its own old
// proof's end, the states before the probe are proven too and the walk goes on from the probe;
// otherwise (or if the probe collides) it goes on from the first uncovered state, keeping only
// the probe's proofs that joined. A colliding pair ends the walk at a state that is not a probe,
// the first colliding one of the dense walk (every state before it was proven free): Run then
// checks it whole, so the result (first pair, contact) is Check's.
void CollisionChecker::Impl::Walk(const Eigen::Ref<const Eigen::VectorXd>& q0,
                                  const Eigen::Ref<const Eigen::VectorXd>& q1, int steps,
                                  CheckScope scope, Context::State* st, MotionResult* result) const {
  MotionRates(q0, q1, st);
  const size_t num_self = st->pre_self.size();
  const bool self = scope != CheckScope::kWorld, world = scope != CheckScope::kSelf;
  std::fill(st->free_until.begin(), st->free_until.end(), -1.0);
  if (self) {  // a proven pair is apart all along a motion whose ends are in its proof's box
    for (const size_t i : st->pre_self_proven) {
      const PairTable& table = *st->pre_self[i].table;
      if (table.ChainInProofBox(q0) && table.ChainInProofBox(q1)) st->free_until[i] = kInf;
    }
  }
  Eigen::VectorXd& q = st->q_motion;  // sized by Sync: no allocation here
  // `local(&v, &accel)` gives the pair's local rate v here and its quadratic coefficient
  // (LocalRates): the pair's clearance shrinks by at most min(rate d, v d + accel d^2 / 2) over
  // t .. t + d, so it stays above the margin for the larger of the two d that reach lb.
  auto prove = [&](size_t slot, double t, double rate, double lb, auto&& local) {
    if (!(rate > 0)) {  // the pair's relative pose is the same all along the motion
      st->free_until[slot] = kInf;
    } else if (lb > kPrecheckMargin) {
      const double room = lb - kPrecheckMargin;
      double d = room / rate;
      double v = 0.0, accel = 0.0;
      local(&v, &accel);
      if (v < rate) d = std::max(d, 2.0 * room / (v + std::sqrt(v * v + 2.0 * accel * room)));
      st->free_until[slot] = t + d;
    } else {
      st->free_until[slot] = t;
    }
  };
  // Do the proofs join end to end (MotionResult::proven_continuous)? A pair evaluated at t
  // whose proof had ended at `old` joins when its new one reaches back to it: t - old <= its
  // clearance over its rate (the rate bounds either direction). At t = 0 every pair is new.
  bool continuous = true;
  auto chain_proof = [&](double old, double t, double rate, double lb) {
    if (!continuous || !(rate > 0) || (t == 0.0 && old < 0)) return;
    const double back = lb > kPrecheckMargin ? (lb - kPrecheckMargin) / rate : 0.0;
    if (!(t - back <= old)) continuous = false;
  };
  const int nj = chain.num_joints();
  // A probe is a state ahead of the first one no proof covers: a free pair's clearance there
  // also proves the states before it, (lb - kPrecheckMargin) / rate back (rate bounds how fast
  // the pair approaches in either direction along the motion). A pair the probe evaluates keeps
  // its new proof only when that reaches back to the first state after its old proof's end (so
  // its proven states stay one run from the walk's start); otherwise its old proof stays.
  auto joins = [&](size_t slot, double old, double t, double rate, double lb) {
    if (!(rate > 0)) return true;  // free here, and the same relative pose all along
    const double back = lb > kPrecheckMargin ? (lb - kPrecheckMargin) / rate : 0.0;
    const double first = (std::floor(old * steps) + 1.0) / steps;
    if (t - first <= back) return true;
    st->free_until[slot] = old;
    return false;
  };
  // Evaluates at t every pair whose proof ends before t (a probe: only the proofs that join are
  // kept). False if a pair collides at t; `joined` false if a probe's proof did not join.
  auto visit = [&](double t, bool probe, bool* joined) {
    q = q0 + t * (q1 - q0);
    SetState(q, st);
    if (self) {
      for (size_t i = 0; i < num_self; ++i) {
        if (!(st->free_until[i] < t)) continue;
        const double old = st->free_until[i];
        const double rate = st->pre_self_rate[i];
        double lb;
        if (!SelfPairFree(st, st->pre_self[i], rate * (1.0 - t) + kPrecheckMargin,
                          rate / steps + kPrecheckMargin, &lb)) {
          return false;
        }
        prove(i, t, rate, lb, [&](double* v, double* accel) {
          const auto& p = st->pre_self[i];
          const std::uint64_t ma = st->pre_self_joints_a[i], mb = st->pre_self_joints_b[i];
          const double* ta = ma ? LocalRates(st, p.a) : nullptr;
          const double* tb = mb ? LocalRates(st, p.b) : nullptr;
          for (int j = 0; j < nj; ++j) {
            if (ta && (j >= 64 || (ma >> j) & 1U)) *v += ta[j];
            if (tb && (j >= 64 || (mb >> j) & 1U)) *v += tb[j];
          }
          *accel = st->pre_self_accel[i];
        });
        if (probe && !joins(i, old, t, rate, lb)) {
          *joined = false;  // its new proof is dropped: the coverage is the old one
        } else {
          chain_proof(old, t, rate, lb);
        }
      }
    }
    if (world) {
      int unit = -1;
      double outside = -kInf, rate = 0.0;
      for (size_t i = 0; i < st->pre_world.size(); ++i) {
        const size_t slot = num_self + i;
        const auto& p = st->pre_world[i];
        if (!(st->free_until[slot] < t)) continue;
        const double old = st->free_until[slot];
        if (p.a != unit) {
          unit = p.a;
          rate = st->unit_rate[unit];
          const UnitSpheres& A = st->spheres[unit];
          outside = A.bound_r >= 0 ? (st->world_lo - st->bound_W[unit])
                                             .cwiseMax(st->bound_W[unit] - st->world_hi)
                                             .cwiseMax(Eigen::Vector3d::Zero())
                                             .norm() -
                                         A.bound_r
                                   : -kInf;
        }
        double lb;
        if (!WorldPairFree(st, p, outside, rate * (1.0 - t) + kPrecheckMargin,
                           rate / steps + kPrecheckMargin, &lb)) {
          return false;
        }
        prove(slot, t, rate, lb, [&](double* v, double* accel) {
          const double* term = LocalRates(st, p.a);
          for (int j = 0; j < nj; ++j) *v += term[j];
          *accel = st->unit_accel[p.a];
        });
        if (probe && !joins(slot, old, t, rate, lb)) {
          *joined = false;
        } else {
          chain_proof(old, t, rate, lb);
        }
      }
    }
    return true;
  };
  auto earliest = [&] {  // over the pairs in scope
    double next = kInf;
    const size_t begin = self ? 0 : num_self, end = world ? st->free_until.size() : num_self;
    for (size_t i = begin; i < end; ++i) next = std::min(next, st->free_until[i]);
    return next;
  };
  int k = 0;
  bool probing = true;  // off for one step after a probe that failed
  ++result->checks;
  bool unused = true;
  bool hit = !visit(0.0, false, &unused);
  while (!hit && k < steps) {
    const double t = static_cast<double>(k) / steps;
    const double next = earliest();
    // States up to `next` are proven free; the first after it is checked next.
    const double last = std::floor(next * steps);
    if (!(last < steps)) {
      result->proven_free += steps - k;
      result->proven_continuous = continuous;
      return;
    }
    const int k_next = std::max(k + 1, static_cast<int>(last) + 1);
    // A probe as far past k_next as the proof that ran out first reached past k.
    const double reach = std::floor((next - t) * steps);
    const int k_probe = static_cast<int>(std::min<double>(steps, k_next + reach));
    if (probing && k_probe > k_next) {
      const double t_probe = static_cast<double>(k_probe) / steps;
      bool joined = true;
      ++result->probes;
      if (visit(t_probe, true, &joined) && joined) {
        ++result->checks;
        result->proven_free += k_probe - k - 1;
        k = k_probe;
        continue;
      }
      ++result->probes_failed;
      probing = false;
    } else {
      probing = true;
    }
    ++result->checks;
    result->proven_free += k_next - k - 1;
    k = k_next;
    hit = !visit(static_cast<double>(k) / steps, false, &unused);
  }
  if (!hit) result->proven_continuous = continuous;  // the end state was visited
  if (hit) {
    result->valid = false;
    result->t_first_collision = static_cast<double>(k) / steps;
    result->collision = Run(st, scope, true, nullptr);
  }
}

// FCL objects of moving units are posed when a query first needs them after SetState.
void CollisionChecker::Impl::Pose(Context::State* st, int unit) const {
  if (!st->units[unit].moving || st->posed[unit] == st->stamp) return;
  const Unit& u = st->units[unit];
  st->objects[unit]->setTransform(ToFcl(st->X_RL[u.link] * u.X_LG));
  st->objects[unit]->computeAABB();
  st->posed[unit] = st->stamp;
}

void CollisionChecker::Impl::PoseAll(Context::State* st) const {
  for (const int i : st->moving_units) Pose(st, i);
}

void CollisionChecker::Impl::SetState(const Eigen::Ref<const Eigen::VectorXd>& q,
                                      Context::State* st) const {
  Sync(st);
  if (q.size() != chain.num_joints() || !q.allFinite()) {
    throw std::invalid_argument("collision check: q must have " +
                                std::to_string(chain.num_joints()) + " finite values (the chain " +
                                chain.root_link() + " -> " + chain.tip_link() + ")");
  }
  for (int i = 0; i < chain.num_joints(); ++i) st->q_model[chain.model_q_indices()[i]] = q[i];
  // Only the links the chain moves that carry a unit (or lead to one): the others keep the
  // poses Sync gave them. The same products as ForwardKinematicsAllLinks; below a fixed joint the
  // product with its motion, the identity, is left out (it changes no bit: x * 1 + y * 0 + z * 0
  // is x, t + 0 is t).
  for (const Context::State::FkStep& f : st->fk_steps) {
    const ik::Joint& j = model.joint(f.joint);
    if (f.fixed) {
      st->X_RL[f.link] = st->X_RL[f.parent] * j.X_PJ;
      continue;
    }
    const double qj = j.q_index >= 0 ? st->q_model[j.q_index] : 0.0;
    if (f.axis >= 0) {
      FkRevoluteAxisAligned(st->X_RL[f.parent], j, f.axis, f.pj_rotation_identity,
                            f.stationary ? &f.R : nullptr, qj, &st->X_RL[f.link]);
      continue;
    }
    st->X_RL[f.link] = st->X_RL[f.parent] * j.X_PJ * ik::JointMotion(j, qj);
  }
  ++st->stamp;
  if (!options.sphere_precheck) {
    PoseAll(st);
    return;
  }
  for (const int i : st->moving_units) {  // FCL objects: when needed (Pose)
    UnitSpheres& us = st->spheres[i];
    if (us.bound_r >= 0) st->bound_W[i] = st->X_RL[st->units[i].link] * us.bound_L;
  }
}

bool CollisionChecker::Impl::Narrow(Context::State* st, int a, int b, Contact* contact) const {
  const double pad = st->units[a].padding + st->units[b].padding;
  if (pad > 0) {
    Eigen::Vector3d pa, pb;
    const double d = PairDistanceRaw(st, a, b, &pa, &pb);
    if (d >= pad) return false;
    if (contact) {
      *contact =
          Contact{a, b, 0.5 * (pa + pb), Eigen::Vector3d::Zero(), std::max(0.0, pad - d), false};
    }
    return true;
  }
  fcl::CollisionRequestd req(1, contact != nullptr);
  fcl::CollisionResultd res;
  fcl::collide(st->objects[a].get(), st->objects[b].get(), req, res);
  return FillContact(st, a, b, res, contact);
}

// Narrow's answer for a pair (a, b) of Run's world pairs (a moving, b fixed in the world): a
// link mesh against a fixed box, cylinder or sphere without padding goes through
// CollideMeshFixedShape (FCL's traversal with the shape's volume fitted once), every other pair
// through Narrow. The same answer and contact as Narrow's (tested bit for bit).
bool CollisionChecker::Impl::NarrowWorld(Context::State* st, int a, int b, Contact* contact) const {
  if (!st->has_fixed_bv[b] || !st->is_obbrss_mesh[a] ||
      st->units[a].padding + st->units[b].padding > 0) {
    return Narrow(st, a, b, contact);
  }
  const auto& mesh = static_cast<const fcl::BVHModel<fcl::OBBRSSd>&>(*st->objects[a]->collisionGeometry());
  const fcl::CollisionGeometryd& g = *st->objects[b]->collisionGeometry();
  const fcl::Transform3d& tf1 = st->objects[a]->getTransform();
  const fcl::Transform3d& tf2 = st->objects[b]->getTransform();
  fcl::CollisionRequestd req(1, contact != nullptr);
  fcl::CollisionResultd res;
  switch (g.getNodeType()) {
    case fcl::GEOM_BOX:
      CollideMeshFixedShape(mesh, tf1, static_cast<const fcl::Boxd&>(g), tf2, st->fixed_bv[b], req, &res);
      break;
    case fcl::GEOM_CYLINDER:
      CollideMeshFixedShape(mesh, tf1, static_cast<const fcl::Cylinderd&>(g), tf2, st->fixed_bv[b], req, &res);
      break;
    case fcl::GEOM_SPHERE:
      CollideMeshFixedShape(mesh, tf1, static_cast<const fcl::Sphered&>(g), tf2, st->fixed_bv[b], req, &res);
      break;
    default:
      return Narrow(st, a, b, contact);
  }
  return FillContact(st, a, b, res, contact);
}

// Narrow's reading of FCL's collision result for the pair (a, b).
bool CollisionChecker::Impl::FillContact(Context::State* st, int a, int b,
                                         const fcl::CollisionResultd& res, Contact* contact) const {
  if (!res.isCollision()) return false;
  if (contact) {
    *contact = Contact{a, b, Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(), 0.0, false};
    if (res.numContacts() > 0) {
      const auto& c = res.getContact(0);
      const bool swapped = c.o1 != st->objects[a]->collisionGeometry().get();
      contact->p_W = c.pos;
      contact->normal_W = swapped ? Eigen::Vector3d(-c.normal) : Eigen::Vector3d(c.normal);
      contact->depth_m = c.penetration_depth;
      contact->has_contact = true;
    }
  }
  return true;
}

double CollisionChecker::Impl::PairDistanceRaw(Context::State* st, int a, int b,
                                               Eigen::Vector3d* pa, Eigen::Vector3d* pb) const {
  fcl::DistanceRequestd req(true);
  fcl::DistanceResultd res;
  fcl::distance(st->objects[a].get(), st->objects[b].get(), req, res);
  const bool swapped = res.o1 != st->objects[a]->collisionGeometry().get();
  *pa = swapped ? res.nearest_points[1] : res.nearest_points[0];
  *pb = swapped ? res.nearest_points[0] : res.nearest_points[1];
  return res.min_distance;
}

CollisionResult CollisionChecker::Impl::Run(Context::State* st, CheckScope scope, bool cull,
                                            std::vector<Contact>* all) const {
  CollisionResult result;
  auto narrow = [&](int a, int b, bool world_pair = false) {  // true: stop here
    ++result.narrowphase_checks;
    Contact c;
    if (!(world_pair ? NarrowWorld(st, a, b, &c) : Narrow(st, a, b, &c))) return false;
    if (!result.in_collision) {
      result.in_collision = true;
      result.first = c;
    }
    if (!all) return true;
    all->push_back(c);
    return false;
  };
  if (cull && options.sphere_precheck) {
    // Bounding spheres, clearance table, the AABB cull, leaf spheres, then FCL.
    if (scope != CheckScope::kWorld) {
      // The bounding spheres first (small, hot arrays: all pairs in one pass, NearSelfPairs),
      // then, in pre_self's order, for the pairs whose spheres may touch: the pair's table (one
      // bin of a table per pair: a cache miss), the AABB cull and the leaf spheres.
      NearSelfPairs(st);
      for (size_t w = 0; w < st->near_bits.size(); ++w) {
        for (std::uint64_t bits = st->near_bits[w]; bits; bits &= bits - 1) {
          const auto& p = st->pre_self[w * 64 + static_cast<size_t>(__builtin_ctzll(bits))];
          if (p.table && p.table->Apart(st->q_model)) continue;
          Pose(st, p.a);
          Pose(st, p.b);
          if (!AabbOverlap(st->objects[p.a]->getAABB(), st->objects[p.b]->getAABB(), p.pad))
            continue;
          if (LeavesApart(st, p.a, p.b)) continue;
          if (narrow(p.a, p.b)) return result;
        }
      }
    }
    if (scope == CheckScope::kSelf) return result;
    for (const auto& g : st->world_groups) {
      // The unit's bounding sphere outside the world objects' box: none of its pairs is near.
      const double r = st->spheres[g.unit].bound_r;
      if (r >= 0 && (st->world_lo - st->bound_W[g.unit])
                            .cwiseMax(st->bound_W[g.unit] - st->world_hi)
                            .cwiseMax(Eigen::Vector3d::Zero())
                            .squaredNorm() > Sq(r + kPrecheckMargin)) {
        continue;
      }
      for (int k = g.begin; k < g.end; ++k) {
        const auto& p = st->pre_world[k];
        if (BoundsApart(*st, p.a, p.b)) continue;
        Pose(st, p.a);
        Pose(st, p.b);
        if (!AabbOverlap(st->objects[p.a]->getAABB(), st->objects[p.b]->getAABB(), p.pad))
          continue;
        if (LeavesApart(st, p.a, p.b)) continue;
        // The plain hull bound (no candidate directions: near contact the planner's states
        // mostly collide, and the directions then cost a loop for nothing).
        if (HullClearance(st, p.a, p.b, -kInf) - p.pad > kPrecheckMargin) continue;
        if (narrow(p.a, p.b, true)) return result;
      }
    }
    return result;
  }
  PoseAll(st);
  for (const auto* pairs : PairsInScope(*st, scope)) {
    for (const auto& [a, b] : *pairs) {
      const double pad = st->units[a].padding + st->units[b].padding;
      if (cull && !AabbOverlap(st->objects[a]->getAABB(), st->objects[b]->getAABB(), pad)) continue;
      if (narrow(a, b)) return result;
    }
  }
  return result;
}

// ------------------------------------------------------------------------------------ public

CollisionChecker::CollisionChecker(const ik::RobotModel& model,
                                   std::shared_ptr<const RobotGeometry> geometry,
                                   AllowedCollisionMatrix acm, const World* world,
                                   CheckerOptions options)
    : impl_(std::make_unique<Impl>(model, std::move(geometry), std::move(acm), world,
                                   std::move(options))) {
  WarmUpFcl();
  Impl& m = *impl_;
  if (!m.geometry) throw CollisionError("CollisionChecker: robot geometry is null");
  if (!(m.options.default_padding_m >= 0) || !std::isfinite(m.options.default_padding_m)) {
    throw CollisionError("CollisionChecker: field 'default_padding_m' must be finite and >= 0");
  }
  for (const auto& [link, pad] : m.options.link_padding_m) {
    if (!m.model.has_link(link))
      throw CollisionError("CollisionChecker: link_padding_m names unknown link '" + link + "'");
    if (!(pad >= 0) || !std::isfinite(pad)) {
      throw CollisionError("CollisionChecker: link_padding_m['" + link +
                           "'] must be finite and >= 0");
    }
  }
  m.chain_joint_of_model_joint.assign(m.model.num_joints(), -1);
  for (int ci = 0; ci < m.chain.num_joints(); ++ci) {
    m.chain_joint_of_model_joint[m.model.joint_index(m.chain.joint_names()[ci])] = ci;
  }
  m.link_moves.assign(m.model.num_links(), false);
  for (const int li : m.model.topological_links()) {
    const int pj = m.model.link(li).parent_joint;
    if (pj < 0) continue;
    m.link_moves[li] =
        m.link_moves[m.model.joint(pj).parent_link] || m.chain_joint_of_model_joint[pj] >= 0;
    if (m.link_moves[li]) m.moving_links.push_back(li);
  }
  m.q_stationary = m.model.home_configuration();
  for (int ci = 0; ci < m.chain.num_joints(); ++ci) {
    const ik::Joint& j = m.model.joint(m.model.joint_index(m.chain.joint_names()[ci]));
    m.chain_child_link.push_back(j.child_link);
    m.chain_axis_J.push_back(j.axis_J.normalized());
  }
}

CollisionChecker::~CollisionChecker() = default;
CollisionChecker::CollisionChecker(CollisionChecker&&) noexcept = default;

const ik::KinematicChain& CollisionChecker::chain() const { return impl_->chain; }
const ik::RobotModel& CollisionChecker::model() const { return impl_->model; }
const AllowedCollisionMatrix& CollisionChecker::acm() const { return impl_->acm; }

void CollisionChecker::SetStationaryConfiguration(const Eigen::VectorXd& q_model) {
  if (q_model.size() != impl_->model.num_positions() || !q_model.allFinite()) {
    throw CollisionError("SetStationaryConfiguration: q_model must have " +
                         std::to_string(impl_->model.num_positions()) + " finite values");
  }
  // The chain's entries are ignored: a configuration equal to the current one outside the
  // chain changes nothing, and contexts keep their state (no re-sync, no table lookup).
  const std::vector<int>& chain_q = impl_->chain.model_q_indices();
  bool same = true;
  for (int i = 0; i < q_model.size() && same; ++i) {
    if (std::find(chain_q.begin(), chain_q.end(), i) != chain_q.end()) continue;
    same = q_model[i] == impl_->q_stationary[i];
  }
  if (same) return;
  impl_->q_stationary = q_model;
  ++impl_->stationary_version;
}

std::vector<ApartProof> CollisionChecker::ApartProofs() const {
  if (!impl_->options.sphere_precheck) return {};
  return impl_->PairTablesFor(impl_->stationary_version)->proofs;
}

long CollisionChecker::ApartProofSearches() {
  std::lock_guard<std::mutex> lock(proof_cache_mutex);
  return proof_searches;
}

size_t CollisionChecker::ApartProofCacheBytes() {
  std::lock_guard<std::mutex> lock(proof_cache_mutex);
  return proof_cache_bytes;
}

size_t CollisionChecker::ApartProofCacheEntries() {
  std::lock_guard<std::mutex> lock(proof_cache_mutex);
  return proof_cache.size();
}

CollisionChecker::ApartProofCacheHooks CollisionChecker::SetApartProofCacheHooksForTest(
    const ApartProofCacheHooks& hooks) {
  std::lock_guard<std::mutex> lock(proof_cache_mutex);
  const ApartProofCacheHooks previous = proof_cache_hooks;
  proof_cache_hooks = hooks;
  return previous;
}

int CollisionChecker::pair_table_builds() const {
  std::lock_guard<std::mutex> lock(impl_->table_mutex);
  return impl_->table_builds;
}

CollisionChecker::Context CollisionChecker::MakeContext() const {
  Context ctx(std::make_unique<Context::State>());
  impl_->Sync(ctx.state_.get());
  return ctx;
}

CollisionResult CollisionChecker::Check(const Eigen::Ref<const Eigen::VectorXd>& q, Context* ctx,
                                        CheckScope scope, std::vector<Contact>* all) const {
  impl_->SetState(q, ctx->state_.get());
  return impl_->Run(ctx->state_.get(), scope, true, all);
}

CollisionResult CollisionChecker::CheckExhaustive(const Eigen::Ref<const Eigen::VectorXd>& q,
                                                  Context* ctx, CheckScope scope) const {
  impl_->SetState(q, ctx->state_.get());
  return impl_->Run(ctx->state_.get(), scope, false, nullptr);
}

DistanceResult CollisionChecker::Distance(const Eigen::Ref<const Eigen::VectorXd>& q, Context* ctx,
                                          CheckScope scope) const {
  DistanceResult result;
  const CollisionResult c = Check(q, ctx, scope);
  if (c.in_collision) {
    result.distance_m = 0.0;
    result.body_a = c.first.body_a;
    result.body_b = c.first.body_b;
    result.p_a_W = result.p_b_W = c.first.p_W;
    return result;
  }
  Context::State* st = ctx->state_.get();
  impl_->PoseAll(st);
  result.distance_m = kInf;
  for (const auto* pairs : Impl::PairsInScope(*st, scope)) {
    for (const auto& [a, b] : *pairs) {
      const double pad = st->units[a].padding + st->units[b].padding;
      if (AabbDistance(st->objects[a]->getAABB(), st->objects[b]->getAABB()) - pad >=
          result.distance_m)
        continue;
      // The pre-check's leaf spheres (shape bounds, the OctoMap's distance field): a pair
      // provably farther apart than the closest so far cannot be the closest.
      if (impl_->options.sphere_precheck && std::isfinite(result.distance_m) &&
          impl_->LeavesApart(st, a, b, result.distance_m))
        continue;
      Eigen::Vector3d pa, pb;
      const double d = impl_->PairDistanceRaw(st, a, b, &pa, &pb) - pad;
      if (d < result.distance_m) {
        result.distance_m = d;
        result.body_a = a;
        result.body_b = b;
        result.p_a_W = pa;
        result.p_b_W = pb;
      }
    }
  }
  return result;
}

// For every moving unit, walk up its link's ancestry from the unit: `reach` bounds the distance
// from the current link's origin to any point of the padded unit, over the whole motion. A
// revolute chain joint moves each point at most |dq| times that distance from its origin (its
// child link's origin); a prismatic chain joint moves it by |dd| exactly. Going up a joint adds
// the joint's offset in its parent and, for a prismatic joint, its travel: the largest |d| at
// either end of the motion (d is linear along it) or its stationary value.
double CollisionChecker::Impl::DisplacementBound(const Eigen::Ref<const Eigen::VectorXd>& q0,
                                                 const Eigen::Ref<const Eigen::VectorXd>& q1,
                                                 Context::State* st) const {
  std::fill(st->R.begin(), st->R.end(), 0.0);
  const int nj = chain.num_joints();
  for (const int i : st->moving_units) {
    const Unit& u = st->units[i];
    double reach = u.radius;
    for (int l = u.link; model.link(l).parent_joint >= 0;) {
      const ik::Joint& j = model.joint(model.link(l).parent_joint);
      const int ci = chain_joint_of_model_joint[model.link(l).parent_joint];
      if (ci >= 0) {
        const double r = chain.is_revolute(ci) ? reach : 1.0;
        st->R[ci] = std::max(st->R[ci], r);
        st->R_unit[static_cast<size_t>(i) * nj + ci] = r;
      }
      reach += j.X_PJ.translation().norm();
      if (j.type == ik::JointType::kPrismatic) {
        reach += ci >= 0 ? std::max(std::abs(q0[ci]), std::abs(q1[ci]))
                         : std::abs(st->q_model[j.q_index]);
      }
      l = j.parent_link;
    }
  }
  double bound = 0.0;
  for (int i = 0; i < chain.num_joints(); ++i) bound += std::abs(q1[i] - q0[i]) * st->R[i];
  return bound;
}

double CollisionChecker::DisplacementBound(const Eigen::Ref<const Eigen::VectorXd>& q0,
                                           const Eigen::Ref<const Eigen::VectorXd>& q1,
                                           Context* ctx) const {
  if (q0.size() != impl_->chain.num_joints() || q1.size() != q0.size() || !q0.allFinite() ||
      !q1.allFinite()) {
    throw std::invalid_argument("DisplacementBound: q0 and q1 must have " +
                                std::to_string(impl_->chain.num_joints()) + " finite values");
  }
  impl_->Sync(ctx->state_.get());
  return impl_->DisplacementBound(q0, q1, ctx->state_.get());
}

MotionResult CollisionChecker::CheckMotion(const Eigen::Ref<const Eigen::VectorXd>& q0,
                                           const Eigen::Ref<const Eigen::VectorXd>& q1,
                                           double max_step_m, Context* ctx,
                                           CheckScope scope) const {
  if (!(max_step_m > 0) || !std::isfinite(max_step_m)) {
    throw std::invalid_argument("CheckMotion: max_step_m must be finite and > 0 (metres)");
  }
  if (q0.size() != impl_->chain.num_joints() || q1.size() != q0.size() || !q0.allFinite() ||
      !q1.allFinite()) {
    throw std::invalid_argument("CheckMotion: q0 and q1 must have " +
                                std::to_string(impl_->chain.num_joints()) + " finite values");
  }
  MotionResult result;
  impl_->Sync(ctx->state_.get());
  const double bound = impl_->DisplacementBound(q0, q1, ctx->state_.get());
  const double ratio = std::ceil(bound / max_step_m);
  if (!(ratio < std::numeric_limits<int>::max())) {
    throw std::invalid_argument("CheckMotion: max_step_m = " + std::to_string(max_step_m) +
                                " m needs more than 2^31 states for a bound of " +
                                std::to_string(bound) + " m");
  }
  const int steps = std::max(1, static_cast<int>(ratio));
  result.steps = steps;
  if (impl_->options.sphere_precheck) {
    impl_->Walk(q0, q1, steps, scope, ctx->state_.get(), &result);
    return result;
  }
  Eigen::VectorXd& q = ctx->state_->q_motion;  // sized by Sync: no allocation here
  for (int k = 0; k <= steps; ++k) {
    const double t = static_cast<double>(k) / steps;
    q = q0 + t * (q1 - q0);
    ++result.checks;
    const CollisionResult c = Check(q, ctx, scope);
    if (c.in_collision) {
      result.valid = false;
      result.t_first_collision = t;
      result.collision = c;
      return result;
    }
  }
  return result;
}

double CollisionChecker::MotionStepBound(const Eigen::Ref<const Eigen::VectorXd>& q0,
                                         const Eigen::Ref<const Eigen::VectorXd>& q1, double t,
                                         double d, int body, Context* ctx) const {
  Context::State* st = ctx->state_.get();
  const double bound = DisplacementBound(q0, q1, ctx);  // checks q0, q1; syncs
  (void)bound;
  if (!(t >= 0) || !(d >= 0) || !std::isfinite(t) || !std::isfinite(d)) {
    throw std::invalid_argument("MotionStepBound: t and d must be finite and >= 0");
  }
  if (body < 0 || body >= static_cast<int>(st->units.size())) {
    throw std::invalid_argument("MotionStepBound: no body " + std::to_string(body));
  }
  if (!st->units[body].moving) return 0.0;
  impl_->MotionRates(q0, q1, st);
  impl_->SetState(q0 + t * (q1 - q0), st);
  const int nj = impl_->chain.num_joints();
  const double* term = impl_->LocalRates(st, body);
  double v = 0.0;
  for (int i = 0; i < nj; ++i) v += term[i];
  return std::min(st->unit_rate[body] * d, v * d + 0.5 * st->unit_accel[body] * d * d);
}

int CollisionChecker::num_bodies(const Context& ctx) const {
  return static_cast<int>(ctx.state_->units.size());
}

const std::string& CollisionChecker::body_name(int body, const Context& ctx) const {
  static const std::string kNone = "(none)";
  if (body == kNoBody) return kNone;
  const int n = static_cast<int>(ctx.state_->units.size());
  if (body < 0 || body >= n) {
    throw CollisionError("body_name: body " + std::to_string(body) + " out of range (" +
                         std::to_string(n) + " bodies)");
  }
  return ctx.state_->units[static_cast<size_t>(body)].name;
}

bool CollisionChecker::PairInCollision(int a, int b, Context* ctx) const {
  impl_->PoseAll(ctx->state_.get());
  return impl_->Narrow(ctx->state_.get(), a, b, nullptr);
}

double CollisionChecker::PairDistance(int a, int b, Context* ctx) const {
  Context::State* st = ctx->state_.get();
  impl_->PoseAll(st);
  if (impl_->Narrow(st, a, b, nullptr)) return 0.0;
  Eigen::Vector3d pa, pb;
  return impl_->PairDistanceRaw(st, a, b, &pa, &pb) - st->units[a].padding - st->units[b].padding;
}

double CollisionChecker::PairHullLowerBound(int a, int b, Context* ctx) const {
  Context::State* st = ctx->state_.get();
  const int n = static_cast<int>(st->units.size());
  if (a < 0 || a >= n || b < 0 || b >= n) {
    throw CollisionError("PairHullLowerBound: body out of range (" + std::to_string(n) + " bodies)");
  }
  if (st->units[a].link < 0) std::swap(a, b);
  if (st->units[b].link >= 0 || !st->units[a].moving) return -kInf;
  // Primitives only, as documented (the walk's OctoMap bound is OccupancyDistanceField's,
  // tested there).
  const ShapeBound* shape = st->spheres[b].shape.get();
  if (shape && shape->kind == ShapeBound::kOcTree) return -kInf;
  return impl_->HullClearance(st, a, b, kInf);
}

CollisionChecker::Context::Context(std::unique_ptr<State> state) : state_(std::move(state)) {}
CollisionChecker::Context::Context(Context&&) noexcept = default;
CollisionChecker::Context& CollisionChecker::Context::operator=(Context&&) noexcept = default;
CollisionChecker::Context::~Context() = default;

Eigen::Isometry3d CollisionChecker::Context::BodyPose(int body) const {
  const Unit& u = state_->units.at(body);  // the pose its FCL object has or will be given
  return u.link < 0 ? u.X_LG : Eigen::Isometry3d(state_->X_RL[u.link] * u.X_LG);
}

// ------------------------------------------------------------------------------------- ACM

AllowedCollisionMatrix GenerateAcm(const ik::RobotModel& model, const RobotGeometry& geometry,
                                   int samples, std::uint64_t seed, double never_margin_m,
                                   const std::function<void(int, int)>& progress) {
  if (samples < 1) throw std::invalid_argument("GenerateAcm: samples must be >= 1");
  if (!(never_margin_m >= 0) || !std::isfinite(never_margin_m)) {
    throw std::invalid_argument("GenerateAcm: never_margin_m must be finite and >= 0");
  }
  WarmUpFcl();
  AllowedCollisionMatrix acm;
  const auto& bodies = geometry.bodies();
  const int n = static_cast<int>(bodies.size());
  std::vector<std::unique_ptr<Object>> objects;
  for (const auto& b : bodies) objects.push_back(std::make_unique<Object>(b.geometry->object()));
  std::vector<std::pair<int, int>> pairs;
  for (int i = 0; i < n; ++i) {
    for (int j = i + 1; j < n; ++j) {
      const int li = bodies[i].link, lj = bodies[j].link;
      if (li == lj) continue;
      if (geometry.GeometricParentLink(model, li) == lj ||
          geometry.GeometricParentLink(model, lj) == li) {
        acm.Allow(model.link(li).name, model.link(lj).name, AllowedReason::kAdjacent);
        continue;
      }
      pairs.emplace_back(i, j);
    }
  }
  std::vector<int> hits(pairs.size(), 0);       // samples in collision
  std::vector<bool> near(pairs.size(), false);  // closer than the margin in some sample
  ik::SplitMix64 rng(seed);
  const Eigen::VectorXd lo = model.lower_limits(), hi = model.upper_limits();
  Eigen::VectorXd q(model.num_positions());
  std::vector<Eigen::Isometry3d> X_RL;
  const int tick = std::max(1, samples / 100);
  for (int s = 0; s < samples; ++s) {
    rng.FillWithin(lo, hi, &q);
    model.ForwardKinematicsAllLinks(q, &X_RL);
    for (int i = 0; i < n; ++i) {
      objects[i]->setTransform(ToFcl(X_RL[bodies[i].link] * bodies[i].X_LG));
      objects[i]->computeAABB();
    }
    for (size_t p = 0; p < pairs.size(); ++p) {
      const auto [a, b] = pairs[p];
      if (!AabbOverlap(objects[a]->getAABB(), objects[b]->getAABB(), never_margin_m)) continue;
      fcl::CollisionRequestd req;
      fcl::CollisionResultd res;
      fcl::collide(objects[a].get(), objects[b].get(), req, res);
      if (res.isCollision()) {
        ++hits[p];
        near[p] = true;
      } else if (!near[p] && never_margin_m > 0) {
        fcl::DistanceRequestd dreq;
        fcl::DistanceResultd dres;
        fcl::distance(objects[a].get(), objects[b].get(), dreq, dres);
        near[p] = dres.min_distance < never_margin_m;
      }
    }
    if (progress && (s % tick == 0 || s + 1 == samples)) progress(s + 1, samples);
  }
  for (size_t p = 0; p < pairs.size(); ++p) {
    const std::string& a = model.link(bodies[pairs[p].first].link).name;
    const std::string& b = model.link(bodies[pairs[p].second].link).name;
    if (!near[p]) acm.Allow(a, b, AllowedReason::kNever);
    if (hits[p] == samples) acm.Allow(a, b, AllowedReason::kAlways);
  }
  acm.set_settings(AcmSettings{samples, seed, never_margin_m});
  return acm;
}

AllowedCollisionMatrix GenerateAcm(const ik::RobotModel& model, const RobotGeometry& geometry,
                                   const AcmSettings& settings,
                                   const AllowedCollisionMatrix* keep_user_pairs_of,
                                   const std::function<void(int, int)>& progress) {
  if (keep_user_pairs_of) {  // before the long part: a stale pair fails at once
    for (const AcmEntry& e : keep_user_pairs_of->entries()) {
      for (const std::string* link : {&e.link_a, &e.link_b}) {
        if (e.reason == AllowedReason::kUser && !model.has_link(*link)) {
          throw CollisionError("user pair " + e.link_a + " " + e.link_b + ": unknown link '" +
                               *link + "' in " + model.source());
        }
      }
    }
  }
  AllowedCollisionMatrix acm = GenerateAcm(model, geometry, settings.samples, settings.seed,
                                           settings.never_margin_m, progress);
  if (keep_user_pairs_of) {
    for (const AcmEntry& e : keep_user_pairs_of->entries()) {
      if (e.reason == AllowedReason::kUser)
        acm.Allow(e.link_a, e.link_b, AllowedReason::kUser, e.note);
    }
  }
  return acm;
}

}  // namespace shelly::collision
