// The hull bound of the pre-check (HullPrimitiveLowerBound, CollisionChecker's HullClearance):
// a lower bound on the distance between the convex hull of a link mesh's vertices (which holds
// every triangle) and a fixed box, cylinder, sphere or half-space. Checked
// - against FCL's own distance and collide of each of Shelly's meshes with each primitive, over
//   seeded poses near contact, touching and apart (never above FCL's distance; <= 0 whenever
//   FCL finds them colliding), and on known answers;
// - through the checker: the pre-checked Check equals CheckExhaustive, and CheckMotion the dense
//   1 mm walk of CheckExhaustive, in a scene of every primitive kind, unpadded and padded, on
//   uniform and near-contact states and motions (more than 100 000 states).
#include <gtest/gtest.h>

#include <fcl/geometry/bvh/BVH_model.h>
#include <fcl/geometry/shape/box.h>
#include <fcl/geometry/shape/cylinder.h>
#include <fcl/geometry/shape/halfspace.h>
#include <fcl/geometry/shape/sphere.h>
#include <fcl/math/bv/OBBRSS.h>
#include <fcl/narrowphase/collision.h>
#include <fcl/narrowphase/distance.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <limits>
#include <map>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "random.h"
#include "shelly/collision/collision_checker.h"
#include "shelly/collision/sphere_precheck.h"
#include "shelly_paths.h"
#include "tabletop_scene.h"

namespace shelly::collision {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

Eigen::Isometry3d RandomRotation(test::Rng* rng) {
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.linear() = Eigen::AngleAxisd(rng->Uniform(-M_PI, M_PI), rng->UnitVector()).matrix();
  return X;
}

TEST(HullPrimitiveLowerBoundTest, KnownAnswers) {
  // A 2 cm cube 0.1 m above a box's top face: the gap of the two boxes, exactly.
  std::vector<Eigen::Vector3d> cube;
  for (int c = 0; c < 8; ++c) {
    cube.emplace_back((c & 1) ? 0.01 : -0.01, (c & 2) ? 0.01 : -0.01, (c & 4) ? 0.01 : -0.01);
  }
  std::vector<Eigen::Vector3d> scratch(cube.size());
  HullShape box;
  box.kind = HullShape::kBox;
  box.half = Eigen::Vector3d(0.5, 0.3, 0.02);
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.translation() << 0.2, -0.1, 0.02 + 0.1 + 0.01;
  EXPECT_NEAR(HullPrimitiveLowerBound(box, X, cube.data(), 8, scratch.data()), 0.1, 1e-12);
  // Beside an edge of the box, along the diagonal: the separating plane's bound, exactly.
  X.translation() << 0.5 + 0.01 + 0.03, 0.3 + 0.01 + 0.04, 0.0;
  EXPECT_NEAR(HullPrimitiveLowerBound(box, X, cube.data(), 8, scratch.data()), 0.05, 1e-12);
  // Inside: <= 0.
  X.translation() << 0.0, 0.0, 0.0;
  EXPECT_LE(HullPrimitiveLowerBound(box, X, cube.data(), 8, scratch.data()), 0.0);
  // A cylinder of radius 0.04 and half length 0.1, the cube turned about z 0.03 m above its
  // cap: the gap of the turned boxes, exactly.
  HullShape cyl;
  cyl.kind = HullShape::kCylinder;
  cyl.radius = 0.04;
  cyl.half_length = 0.1;
  X.linear() = Eigen::AngleAxisd(0.7, Eigen::Vector3d::UnitZ()).matrix();
  X.translation() << 0.01, -0.02, 0.1 + 0.03 + 0.01;
  EXPECT_NEAR(HullPrimitiveLowerBound(cyl, X, cube.data(), 8, scratch.data()), 0.03, 1e-12);
  // A sphere of radius 0.05, the cube's corner pointing at it from 0.02 m: the separating
  // plane through that corner, exactly.
  HullShape ball;
  ball.kind = HullShape::kSphere;
  ball.radius = 0.05;
  X = Eigen::Isometry3d::Identity();
  X.linear() = Eigen::Quaterniond::FromTwoVectors(Eigen::Vector3d(-1, -1, -1).normalized(),
                                                 Eigen::Vector3d(0, 0, -1)).toRotationMatrix();
  X.translation() << 0.0, 0.0, 0.05 + 0.02 + 0.01 * std::sqrt(3.0);
  EXPECT_NEAR(HullPrimitiveLowerBound(ball, X, cube.data(), 8, scratch.data()), 0.02, 1e-12);
  // A half-space z <= 0.3, the cube's lowest corner 0.05 m above: exact.
  HullShape half;
  half.kind = HullShape::kHalfspace;
  half.normal = Eigen::Vector3d::UnitZ();
  half.offset = 0.3;
  X.linear() = Eigen::AngleAxisd(0.4, Eigen::Vector3d(1, 1, 0).normalized()).matrix();
  X.translation() << 0.0, 0.0, 0.0;
  double lowest = kInf;
  for (const auto& v : cube) lowest = std::min(lowest, (X * v).z());
  X.translation().z() = 0.3 + 0.05 - lowest;
  EXPECT_NEAR(HullPrimitiveLowerBound(half, X, cube.data(), 8, scratch.data()), 0.05, 1e-12);
  EXPECT_EQ(HullPrimitiveLowerBound(half, X, cube.data(), 0, scratch.data()), -kInf);
}

// A cube's 12 triangles (half size a, vertex c at (+-a, +-a, +-a) by the bits of c), outward.
std::vector<std::array<int, 3>> CubeTriangles() {
  return {{0, 2, 3}, {0, 3, 1}, {4, 5, 7}, {4, 7, 6}, {0, 1, 5}, {0, 5, 4},
          {2, 6, 7}, {2, 7, 3}, {0, 4, 6}, {0, 6, 2}, {1, 3, 7}, {1, 7, 5}};
}

// The candidate directions: a cube has 3 face normals and 12 edges of 3 directions (its faces'
// diagonals left out); with them the bound is the exact distance where the closest features
// are two crossing edges (box) or an edge and a sphere's centre, where the bound without them
// is well below it.
TEST(HullPrimitiveLowerBoundTest, CandidateDirectionsGiveExactEdgeDistances) {
  const double a = 0.05;
  std::vector<Eigen::Vector3d> cube;
  for (int c = 0; c < 8; ++c) cube.emplace_back((c & 1) ? a : -a, (c & 2) ? a : -a, (c & 4) ? a : -a);
  const PolytopeAxes axes = MakePolytopeAxes(cube.data(), 8, CubeTriangles());
  EXPECT_EQ(axes.normals_G.size(), 3u);
  EXPECT_EQ(axes.edges.size(), 12u);
  EXPECT_EQ(axes.edge_dirs_G.size(), 3u);
  std::vector<Eigen::Vector3d> scratch(8);
  // A box of half size 0.1; the cube's edge along (1, 0, -1) crosses over the box's top edge
  // along y at x = z = 0.1, g = 1 cm from it along n = (1, 0, 1) / sqrt 2.
  HullShape box;
  box.kind = HullShape::kBox;
  box.half = Eigen::Vector3d::Constant(0.1);
  const double g = 0.01;
  const Eigen::Vector3d u1 = Eigen::Vector3d(1, 0, -1).normalized(), n = Eigen::Vector3d(1, 0, 1).normalized();
  const Eigen::Vector3d u2 = (n + Eigen::Vector3d::UnitY()) / std::sqrt(2.0);
  const Eigen::Vector3d u3 = (n - Eigen::Vector3d::UnitY()) / std::sqrt(2.0);
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.linear().col(0) = u1;
  X.linear().col(1) = u2;
  X.linear().col(2) = u3;
  ASSERT_NEAR(X.linear().determinant(), 1.0, 1e-12);
  X.translation() = Eigen::Vector3d(0.1, 0.0, 0.1) + (g + a * std::sqrt(2.0)) * n;
  const double plain = HullPrimitiveLowerBound(box, X, cube.data(), 8, scratch.data());
  const double with_axes = HullPrimitiveLowerBound(box, X, cube.data(), 8, scratch.data(), &axes);
  EXPECT_NEAR(with_axes, g, 1e-12);
  EXPECT_LT(plain, 0.8 * g);
  // Asked for no more than 2 mm, it stops once it has that (and never passes the exact value).
  const double enough = HullPrimitiveLowerBound(box, X, cube.data(), 8, scratch.data(), &axes, 0.002);
  EXPECT_GE(enough, plain);
  EXPECT_LE(enough, g + 1e-12);
  // A sphere of radius 0.02 at the origin, the cube (axis-aligned) centred at (0.1, 0.1, 0):
  // its nearest point is the middle of its edge x = y = 0.05, 0.0707 m from the centre.
  HullShape ball;
  ball.kind = HullShape::kSphere;
  ball.radius = 0.02;
  X = Eigen::Isometry3d::Identity();
  X.translation() << 0.1, 0.1, 0.0;
  EXPECT_NEAR(HullPrimitiveLowerBound(ball, X, cube.data(), 8, scratch.data(), &axes),
              0.05 * std::sqrt(2.0) - 0.02, 1e-12);
  EXPECT_LT(HullPrimitiveLowerBound(ball, X, cube.data(), 8, scratch.data()), 0.05 * std::sqrt(2.0) - 0.025);
  // A cylinder (radius 0.04, half length 0.1) beside the cube's vertical edge: the radial
  // direction of the edge's nearest point to the axis, exactly.
  HullShape cyl;
  cyl.kind = HullShape::kCylinder;
  cyl.radius = 0.04;
  cyl.half_length = 0.1;
  EXPECT_NEAR(HullPrimitiveLowerBound(cyl, X, cube.data(), 8, scratch.data(), &axes),
              0.05 * std::sqrt(2.0) - 0.04, 1e-12);
  // A triangle naming a vertex past the list is refused.
  EXPECT_THROW(MakePolytopeAxes(cube.data(), 7, CubeTriangles()), std::invalid_argument);
}

// Every one of Shelly's link meshes against a box, a cylinder, a sphere and a half-space, at
// seeded poses: the mesh's bounding-sphere centre at a random direction and a distance from
// the shape's surface of -2 .. 6 cm (near contact, touching, apart). The bound is never above
// FCL's distance (1e-6 m: FCL's GJK tolerance) and is <= 0 when FCL's collide finds contact;
// it is tight where it matters (not vacuous). The same with the mesh's candidate directions
// (MakePolytopeAxes, for every mesh): never below the bound without them, never above FCL's
// distance, and for the box-like meshes (at most 12 triangles: plates, wrists, chest screen)
// against the box, the sphere and the cylinder, within 0.1 mm of FCL's distance in most poses.
TEST(HullPrimitiveLowerBoundTest, NeverAboveFclsDistanceForEveryShellyMeshAndPrimitive) {
  const ik::RobotModel model = ik::RobotModel::FromUrdfFile(SHELLY_URDF);
  const RobotGeometry geometry = RobotGeometry::Load(model);
  struct Prim {
    HullShape hull;
    std::shared_ptr<fcl::CollisionGeometryd> fcl;
    double reach;  // a bound on |p| over the shape (its size scale), m
  };
  std::vector<Prim> prims;
  {
    Prim p;
    p.hull.kind = HullShape::kBox;
    p.hull.half = Eigen::Vector3d(0.4, 0.25, 0.02);
    p.fcl = std::make_shared<fcl::Boxd>(0.8, 0.5, 0.04);
    p.reach = 0.5;
    prims.push_back(p);
    p.hull.kind = HullShape::kCylinder;
    p.hull.radius = 0.035;
    p.hull.half_length = 0.06;
    p.fcl = std::make_shared<fcl::Cylinderd>(0.035, 0.12);
    p.reach = 0.07;
    prims.push_back(p);
    p.hull.kind = HullShape::kSphere;
    p.hull.radius = 0.05;
    p.fcl = std::make_shared<fcl::Sphered>(0.05);
    p.reach = 0.05;
    prims.push_back(p);
    p.hull.kind = HullShape::kHalfspace;
    p.hull.normal = Eigen::Vector3d(0.2, -0.3, 1.0).normalized();
    p.hull.offset = 0.1;
    p.fcl = std::make_shared<fcl::Halfspaced>(p.hull.normal, 0.1);
    p.reach = 0.0;
    prims.push_back(p);
  }
  test::Rng rng(4711);
  long pairs = 0, colliding = 0, tight = 0, apart = 0, violations = 0;
  long small_apart[3] = {0, 0, 0}, small_exact[3] = {0, 0, 0};
  std::vector<Eigen::Vector3d> scratch;
  for (const RobotBody& body : geometry.bodies()) {
    const auto& mesh =
        static_cast<const fcl::BVHModel<fcl::OBBRSSd>&>(body.geometry->geometry());
    ASSERT_EQ(body.geometry->geometry().getNodeType(), fcl::BV_OBBRSS) << body.name;
    scratch.resize(mesh.num_vertices);
    Eigen::Vector3d center = Eigen::Vector3d::Zero();
    double radius = 0.0;
    for (int i = 0; i < mesh.num_vertices; ++i) center += mesh.vertices[i];
    center /= mesh.num_vertices;
    for (int i = 0; i < mesh.num_vertices; ++i) radius = std::max(radius, (mesh.vertices[i] - center).norm());
    std::vector<std::array<int, 3>> tris(mesh.num_tris);
    for (int t = 0; t < mesh.num_tris; ++t) {
      for (int c = 0; c < 3; ++c) tris[t][c] = static_cast<int>(mesh.tri_indices[t][c]);
    }
    const PolytopeAxes axes = MakePolytopeAxes(mesh.vertices, mesh.num_vertices, tris);
    const bool small = mesh.num_tris <= 12;
    for (const Prim& prim : prims) {
      for (int s = 0; s < 1500; ++s) {
        // The mesh turned at random, its centre placed off the shape's surface.
        Eigen::Isometry3d X_OG = RandomRotation(&rng);
        const Eigen::Vector3d dir = rng.UnitVector();
        const double gap = rng.Uniform(-0.02, 0.06);
        Eigen::Vector3d c_O;
        if (prim.hull.kind == HullShape::kHalfspace) {
          c_O = prim.hull.normal * (prim.hull.offset + radius + gap) +
                0.2 * Eigen::Vector3d(rng.Uniform(-1, 1), rng.Uniform(-1, 1), rng.Uniform(-1, 1));
        } else {
          // Along dir, from the surface point the ray from the centre meets (box: its support).
          const Eigen::Vector3d on = prim.hull.kind == HullShape::kBox
                                         ? Eigen::Vector3d(dir.cwiseProduct(prim.hull.half))
                                         : Eigen::Vector3d(dir * prim.hull.radius);
          c_O = on + dir * (radius * rng.Uniform(0.0, 1.0) + gap);
        }
        X_OG.translation() = c_O - X_OG.linear() * center;
        const double bound =
            HullPrimitiveLowerBound(prim.hull, X_OG, mesh.vertices, mesh.num_vertices, scratch.data());
        const double with_axes = HullPrimitiveLowerBound(prim.hull, X_OG, mesh.vertices, mesh.num_vertices,
                                                         scratch.data(), &axes);
        if (with_axes < bound) {
          ++violations;
          ADD_FAILURE() << body.name << " against shape " << prim.hull.kind << ": with the directions "
                        << with_axes << " below the bound without them " << bound;
        }
        // The directions cut short at `enough` (CheckMotion's walk asks for a few steps' worth,
        // session 15): between the plain bound and the full one, and at least enough or the full.
        const double enough = -0.01 + 0.06 * static_cast<double>((s * 7919) % 1000) / 1000.0;  // not rng: its draws stay
        const double cut = HullPrimitiveLowerBound(prim.hull, X_OG, mesh.vertices, mesh.num_vertices,
                                                   scratch.data(), &axes, enough);
        if (cut < bound || cut > with_axes || !(cut >= enough || cut == with_axes)) {
          ++violations;
          ADD_FAILURE() << body.name << " against shape " << prim.hull.kind << ": cut short at " << enough
                        << " the bound is " << cut << " (plain " << bound << ", full " << with_axes << ")";
        }
        const fcl::Transform3d tf_mesh(X_OG.matrix());
        const fcl::Transform3d tf_shape = fcl::Transform3d::Identity();
        fcl::CollisionRequestd creq;
        fcl::CollisionResultd cres;
        fcl::collide(&mesh, tf_mesh, prim.fcl.get(), tf_shape, creq, cres);
        ++pairs;
        if (prim.hull.kind == HullShape::kHalfspace) {
          // A polytope's distance to a half-space is its lowest vertex's (a linear function
          // on a triangle is smallest at a vertex); FCL has no mesh-half-space distance.
          double lowest = kInf;
          for (int i = 0; i < mesh.num_vertices; ++i) {
            lowest = std::min(lowest, prim.hull.normal.dot(X_OG * mesh.vertices[i]) - prim.hull.offset);
          }
          if (std::abs(bound - lowest) > 1e-12 || with_axes != bound || (cres.isCollision() && bound > 1e-9) ||
              (!cres.isCollision() && bound < -1e-9)) {
            ++violations;
            ADD_FAILURE() << body.name << " against the half-space: bound " << bound << ", lowest vertex "
                          << lowest << ", FCL contact " << cres.isCollision();
          }
          colliding += cres.isCollision();
          if (!cres.isCollision()) {
            ++apart;
            ++tight;
          }
          continue;
        }
        if (cres.isCollision()) {
          ++colliding;
          if (bound > 1e-9 || with_axes > 1e-9) {
            ++violations;
            ADD_FAILURE() << body.name << " against shape " << prim.hull.kind << ": bound " << bound
                          << " (with the directions " << with_axes << ") while FCL finds contact";
          }
          continue;
        }
        fcl::DistanceRequestd dreq(true);
        fcl::DistanceResultd dres;
        fcl::distance(&mesh, tf_mesh, prim.fcl.get(), tf_shape, dreq, dres);
        const double d = dres.min_distance;
        ++apart;
        if (bound > d + 1e-6 || with_axes > d + 1e-6) {
          ++violations;
          ADD_FAILURE() << body.name << " against shape " << prim.hull.kind << ": bound " << bound
                        << " (with the directions " << with_axes << ") above FCL's distance " << d;
        }
        if (small) {
          ++small_apart[prim.hull.kind];
          small_exact[prim.hull.kind] += with_axes >= d - 1e-4;
        }
        if (d > 0.005 && bound >= 0.5 * d) ++tight;
      }
    }
  }
  EXPECT_EQ(violations, 0);
  EXPECT_GT(colliding, pairs / 20);  // contact cases were compared
  EXPECT_GT(tight, apart / 3);       // and the bound is worth computing
  for (int k = 0; k < 3; ++k) {
    std::printf("box-like meshes against shape %d: %ld of %ld apart poses within 0.1 mm of FCL's "
                "distance with the directions\n", k, small_exact[k], small_apart[k]);
    EXPECT_GT(small_apart[k], 1000);
    EXPECT_GT(small_exact[k], small_apart[k] * 7 / 10);  // most (measured: 99.7 / 80.7 / 99.9 %)
  }
  std::printf("%ld mesh-primitive poses: %ld colliding, %ld apart (%ld with a bound >= half of "
              "FCL's distance above 5 mm)\n", pairs, colliding, apart, tight);
}

// ------------------------------------------------------------------ through the checker

struct HullCase {
  double padding;      // of the hand's links, m
  int uniform, near;   // states (a padded pair costs FCL's distance: fewer)
  int motions;         // per kind of motion
};

class HullBoundChecker : public ::testing::TestWithParam<HullCase> {
 protected:
  void SetUp() override {
    std::vector<bench::Box> tabletop = bench::TableBoxes();
    tabletop.push_back({Eigen::Vector3d(0.07, 0.07, 0.10), Eigen::Vector3d(0.40, -0.20, 0.80)});
    bench::AddBoxes(tabletop, bench::Representation::kPrimitives, "table", "", 0.01, &world_);
    Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
    X.linear() = Eigen::AngleAxisd(1.2, Eigen::Vector3d(0.3, 1.0, 0.1).normalized()).matrix();
    X.translation() << 0.35, -0.05, 0.80;
    world_.AddCylinder("bottle", 0.035, 0.22, X);
    X = Eigen::Isometry3d::Identity();
    X.translation() << 0.30, -0.35, 0.82;
    world_.AddSphere("ball", 0.05, X);
    X.translation() << 0.32, -0.25, 0.95;
    world_.AddCylinder("mug", 0.04, 0.10, X);
    // Solid where n . p <= offset: the side of y < -0.55 (tilted), beside the table. Unpadded
    // only: a padded pair is decided by FCL's distance, which has no mesh-half-space case (FCL
    // 0.7's distance table holds a null function there: the process crashes, with or without
    // the pre-check).
    if (GetParam().padding == 0) world_.AddPlane("wall", Eigen::Vector3d(0.2, 1.0, 0.0).normalized(), -0.55);
    CheckerOptions on;
    if (GetParam().padding > 0) {
      for (const char* link : {"rightWrist2_link", "hand_tag_plate", "hand_tag2_plate",
                               "rightFinger1_link", "rightFinger2_link", "rightForeArm_link"}) {
        on.link_padding_m[link] = GetParam().padding;
      }
    }
    padding_ = on.link_padding_m;
    const auto acm = AllowedCollisionMatrix::Load(test::ShippedAcmPath(), &model_);
    checker_ = std::make_unique<CollisionChecker>(model_, geometry_, acm, &world_, on);
  }
  ik::RobotModel model_ = ik::RobotModel::FromUrdfFile(SHELLY_URDF);
  std::shared_ptr<const RobotGeometry> geometry_ =
      std::make_shared<const RobotGeometry>(RobotGeometry::Load(model_));
  World world_;
  std::unique_ptr<CollisionChecker> checker_;
  std::map<std::string, double> padding_;
  double PaddingOf(int body) const {  // a robot body's link's padding (names: link or link#k)
    std::string name = geometry_->bodies()[body].name;
    name = name.substr(0, name.find('#'));
    const auto it = padding_.find(name);
    return it == padding_.end() ? 0.0 : it->second;
  }
};

// Uniform states, then near-contact ones (bisected to 5 mm between a free and a colliding
// state, both ends and the midpoint): Check's verdict and first pair are CheckExhaustive's. The
// hull bound is below FCL's padded distance on every world pair of every free state checked.
TEST_P(HullBoundChecker, CheckIsCheckExhaustiveAndTheBoundIsBelowFclsDistance) {
  auto ctx = checker_->MakeContext();
  const auto& arm = checker_->chain();
  const int num_robot = static_cast<int>(geometry_->bodies().size());
  const int num_bodies = checker_->num_bodies(ctx);
  test::Rng rng(610 + static_cast<int>(1000 * GetParam().padding));
  long states = 0, differences = 0, colliding = 0, bounds = 0, positive = 0, above = 0;
  auto compare = [&](const Eigen::VectorXd& q, bool bounds_too) {
    const CollisionResult r = checker_->Check(q, &ctx);
    const CollisionResult e = checker_->CheckExhaustive(q, &ctx);
    ++states;
    colliding += e.in_collision;
    if (r.in_collision != e.in_collision ||
        (e.in_collision && (r.first.body_a != e.first.body_a || r.first.body_b != e.first.body_b))) {
      ++differences;
      ADD_FAILURE() << "state " << q.transpose() << ": pre-checked " << r.in_collision;
    }
    if (bounds_too && !e.in_collision) {
      for (int a = 0; a < num_robot; ++a) {
        for (int b = num_robot; b < num_bodies; ++b) {
          const double lb = checker_->PairHullLowerBound(a, b, &ctx);
          if (lb == -kInf) continue;
          // FCL has no mesh-half-space distance (the half-space bound is exact: the test above).
          if (world_.objects()[b - num_robot].geometry->geometry().getNodeType() == fcl::GEOM_HALFSPACE)
            continue;
          ++bounds;
          const double pad = PaddingOf(a);  // fixed world objects are not padded
          const double d = checker_->PairDistance(a, b, &ctx) + pad;  // FCL's, unpadded
          if (lb - pad > 0) ++positive;
          if (lb > d + 1e-6) {
            ++above;
            ADD_FAILURE() << checker_->body_name(a, ctx) << " / " << checker_->body_name(b, ctx)
                          << ": bound " << lb << ", FCL " << d;
          }
        }
      }
    }
    return e.in_collision;
  };
  std::vector<Eigen::VectorXd> free;
  for (int s = 0; s < GetParam().uniform; ++s) {
    const Eigen::VectorXd q = rng.Within(arm.lower_limits(), arm.upper_limits());
    if (!compare(q, s % 200 == 0)) free.push_back(q);
  }
  ASSERT_GT(free.size(), static_cast<size_t>(GetParam().uniform / 20));
  int near = 0;
  for (size_t k = 0; near < GetParam().near && k < 20 * free.size(); ++k) {
    const Eigen::VectorXd& q0 = free[k % free.size()];
    Eigen::VectorXd q1(arm.num_joints());
    for (int i = 0; i < q1.size(); ++i) q1[i] = q0[i] + rng.Uniform(-0.6, 0.6);
    q1 = q1.cwiseMax(arm.lower_limits()).cwiseMin(arm.upper_limits());
    if (!checker_->CheckExhaustive(q1, &ctx).in_collision) continue;
    Eigen::VectorXd lo = q0, hi = q1;
    while (checker_->DisplacementBound(lo, hi, &ctx) > 0.005) {
      const Eigen::VectorXd mid = 0.5 * (lo + hi);
      (compare(mid, false) ? hi : lo) = mid;
    }
    compare(lo, near % 4 == 0);
    compare(hi, false);
    compare(0.5 * (lo + hi), false);
    ++near;
  }
  EXPECT_EQ(near, GetParam().near);
  EXPECT_EQ(differences, 0);
  EXPECT_EQ(above, 0);
  EXPECT_GE(states, GetParam().uniform + 6 * GetParam().near);  // unpadded: > 100 000
  EXPECT_GT(colliding, states / 10);
  EXPECT_GT(positive, bounds / 4);  // not vacuous
  std::printf("%ld states, %ld colliding; %ld pair bounds against FCL (%ld beyond the padding)\n",
              states, colliding, bounds, positive);
}

// CheckMotion against the dense 1 mm walk of CheckExhaustive on random and near-contact motions
// (into, away from and along a contact, and between two near-contact states): the verdict, the
// first colliding t and pair are the walk's.
TEST_P(HullBoundChecker, CheckMotionIsTheDenseExhaustiveWalk) {
  auto ctx = checker_->MakeContext();
  const auto& arm = checker_->chain();
  test::Rng rng(620 + static_cast<int>(1000 * GetParam().padding));
  const double step = 0.001;
  int motions = 0, colliding = 0, near_motions = 0;
  long dense_states = 0, checked = 0, proven = 0;
  auto compare = [&](const Eigen::VectorXd& q0, const Eigen::VectorXd& q1) {
    const MotionResult m = checker_->CheckMotion(q0, q1, step, &ctx);
    const int n = m.steps;
    int first = -1;
    CollisionResult hit;
    for (int k = 0; k <= n && first < 0; ++k) {
      hit = checker_->CheckExhaustive(q0 + (static_cast<double>(k) / n) * (q1 - q0), &ctx);
      ++dense_states;
      if (hit.in_collision) first = k;
    }
    ++motions;
    checked += m.checks;
    proven += m.proven_free;
    ASSERT_EQ(m.valid, first < 0) << "motion " << q0.transpose() << " -> " << q1.transpose();
    if (first >= 0) {
      ++colliding;
      ASSERT_EQ(m.t_first_collision, static_cast<double>(first) / n);
      ASSERT_EQ(m.collision.first.body_a, hit.first.body_a);
      ASSERT_EQ(m.collision.first.body_b, hit.first.body_b);
    }
  };
  std::vector<Eigen::VectorXd> free;
  const int wanted = GetParam().motions;
  while (static_cast<int>(free.size()) < 4 * wanted) {
    const Eigen::VectorXd q = rng.Within(arm.lower_limits(), arm.upper_limits());
    if (!checker_->Check(q, &ctx).in_collision) free.push_back(q);
  }
  auto random_step = [&](const Eigen::VectorXd& q, double size) {
    Eigen::VectorXd d(arm.num_joints());
    for (int i = 0; i < d.size(); ++i) d[i] = rng.Uniform(-size, size);
    return Eigen::VectorXd((q + d).cwiseMax(arm.lower_limits()).cwiseMin(arm.upper_limits()));
  };
  for (int s = 0; s < wanted; ++s) compare(free[s], random_step(free[s], 0.15));
  Eigen::VectorXd previous_near;
  for (size_t k = 0; near_motions < wanted && k < 20 * free.size(); ++k) {
    const Eigen::VectorXd q0 = free[k % free.size()];
    const Eigen::VectorXd q1 = random_step(q0, 0.6);
    if (!checker_->CheckExhaustive(q1, &ctx).in_collision) continue;
    Eigen::VectorXd lo = q0, hi = q1;
    while (checker_->DisplacementBound(lo, hi, &ctx) > 0.005) {
      const Eigen::VectorXd mid = 0.5 * (lo + hi);
      (checker_->CheckExhaustive(mid, &ctx).in_collision ? hi : lo) = mid;
    }
    compare(lo, hi + (hi - lo));
    compare(lo, lo - 10 * (hi - lo));
    compare(lo, random_step(lo, 0.02));
    if (previous_near.size() > 0) compare(previous_near, lo);
    previous_near = lo;
    ++near_motions;
  }
  EXPECT_EQ(near_motions, wanted);
  EXPECT_GT(colliding, wanted / 2);
  EXPECT_GT(proven, checked / 20);
  std::printf("%d motions (%d colliding): %ld dense states; CheckMotion checked %ld, proved %ld free\n",
              motions, colliding, dense_states, checked, proven);
}

std::string HullCaseName(const ::testing::TestParamInfo<HullCase>& info) {
  return info.param.padding > 0 ? "padded" : "unpadded";
}

INSTANTIATE_TEST_SUITE_P(Padding, HullBoundChecker,
                         ::testing::Values(HullCase{0.0, 50000, 4500, 50},
                                           HullCase{0.01, 1000, 100, 4}),
                         HullCaseName);

}  // namespace
}  // namespace shelly::collision
