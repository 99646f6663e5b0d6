// Cross-checks of the pre-checked Check's shortcuts past the sphere pre-check, each against the
// path it replaces, over seeded states (uniform and within 5 mm of contact):
// - a link mesh against a fixed world box, cylinder or sphere goes through FCL's traversal with
//   the shape's bounding volume fitted once (CollideMeshFixedShape in collision_checker.cpp)
//   instead of fcl::collide, which fits it on every call: every colliding pair and its contact
//   (point, normal, depth) must be fcl::collide's bit for bit;
// - SetState poses only the moving links that carry a body (or lead to one) and leaves out the
//   identity product below fixed joints: every body's pose must be the model's forward
//   kinematics bit for bit.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "random.h"
#include "shelly/collision/collision_checker.h"
#include "shelly_paths.h"
#include "tabletop_scene.h"

namespace shelly::collision {
namespace {

// The tabletop of the benchmark (table and cup as boxes), a cylinder lying on the table and a
// ball beside it: every primitive the fixed-volume path takes.
void AddPrimitiveScene(World* world) {
  std::vector<bench::Box> tabletop = bench::TableBoxes();
  tabletop.push_back({Eigen::Vector3d(0.07, 0.07, 0.10), Eigen::Vector3d(0.40, -0.20, 0.80)});
  bench::AddBoxes(tabletop, bench::Representation::kPrimitives, "table", "", 0.01, world);
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.linear() = Eigen::AngleAxisd(1.2, Eigen::Vector3d(0.3, 1.0, 0.1).normalized()).matrix();
  X.translation() << 0.35, -0.05, 0.80;
  world->AddCylinder("bottle", 0.035, 0.22, X);
  X = Eigen::Isometry3d::Identity();
  X.translation() << 0.30, -0.35, 0.82;
  world->AddSphere("ball", 0.05, X);
}

bool SameContact(const Contact& a, const Contact& b) {
  return a.body_a == b.body_a && a.body_b == b.body_b && a.has_contact == b.has_contact &&
         a.p_W == b.p_W && a.normal_W == b.normal_W && a.depth_m == b.depth_m;
}

// Every world pair's collision and contact by the pre-checked Check (fixed-volume path for the
// primitives) and by the checker without the pre-check (fcl::collide on every pair past the
// AABB cull), all contacts listed: the lists are the same, bit for bit.
TEST(FixedShapeVolumeTest, EveryWorldContactIsFclCollidesBitForBit) {
  const ik::RobotModel model = ik::RobotModel::FromUrdfFile(SHELLY_URDF);
  const auto geometry = std::make_shared<const RobotGeometry>(RobotGeometry::Load(model));
  const auto acm = AllowedCollisionMatrix::Load(test::ShippedAcmPath(), &model);
  World world;
  AddPrimitiveScene(&world);
  CheckerOptions off;
  off.sphere_precheck = false;
  const CollisionChecker pre(model, geometry, acm, &world);
  const CollisionChecker plain(model, geometry, acm, &world, off);
  auto a = pre.MakeContext(), b = plain.MakeContext();
  const auto& arm = pre.chain();
  test::Rng rng(901);
  long states = 0, differences = 0, colliding = 0, contacts = 0, narrowphase = 0;
  std::vector<Contact> ca, cb;
  auto compare = [&](const Eigen::VectorXd& q) {
    ca.clear();
    cb.clear();
    const CollisionResult ra = pre.Check(q, &a, CheckScope::kWorld, &ca);
    const CollisionResult rb = plain.Check(q, &b, CheckScope::kWorld, &cb);
    ++states;
    narrowphase += ra.narrowphase_checks;
    colliding += rb.in_collision;
    contacts += static_cast<long>(cb.size());
    bool same = ra.in_collision == rb.in_collision && SameContact(ra.first, rb.first) &&
                ca.size() == cb.size();
    for (size_t i = 0; same && i < ca.size(); ++i) same = SameContact(ca[i], cb[i]);
    if (!same) {
      ++differences;
      ADD_FAILURE() << "state " << q.transpose() << ": " << ca.size() << " contacts against "
                    << cb.size();
    }
    return rb.in_collision;
  };
  std::vector<Eigen::VectorXd> free;
  for (int s = 0; s < 45000; ++s) {
    const Eigen::VectorXd q = rng.Within(arm.lower_limits(), arm.upper_limits());
    if (!compare(q)) free.push_back(q);
  }
  ASSERT_GT(free.size(), 1000u);
  // Near contact: from a free state towards a colliding one, bisected to 5 mm.
  int near = 0;
  for (size_t k = 0; near < 6000 && k < 20 * free.size(); ++k) {
    const Eigen::VectorXd& q0 = free[k % free.size()];
    Eigen::VectorXd q1(arm.num_joints());
    for (int i = 0; i < q1.size(); ++i) q1[i] = q0[i] + rng.Uniform(-0.6, 0.6);
    q1 = q1.cwiseMax(arm.lower_limits()).cwiseMin(arm.upper_limits());
    if (!plain.Check(q1, &b, CheckScope::kWorld).in_collision) continue;
    Eigen::VectorXd lo = q0, hi = q1;
    while (pre.DisplacementBound(lo, hi, &a) > 0.005) {
      const Eigen::VectorXd mid = 0.5 * (lo + hi);
      (compare(mid) ? hi : lo) = mid;
    }
    compare(lo);
    compare(hi);
    ++near;
  }
  EXPECT_EQ(near, 6000);
  EXPECT_EQ(differences, 0);
  EXPECT_GE(states, 100000);
  EXPECT_GT(colliding, 10000);  // not vacuous: many contacts compared
  EXPECT_GT(narrowphase, 20000);  // pairs the pre-check sent to FCL's narrowphase
  std::printf("%ld states, %ld colliding, %ld contacts, %ld pre-checked narrowphase calls\n",
              states, colliding, contacts, narrowphase);
}

// Every robot body's and an attached object's pose after Check is X_RL * X_LG with X_RL from
// RobotModel::ForwardKinematicsAllLinks, bit for bit, over seeded states.
TEST(ShortcutForwardKinematicsTest, BodyPosesAreTheModelsForwardKinematicsBitForBit) {
  const ik::RobotModel model = ik::RobotModel::FromUrdfFile(SHELLY_URDF);
  const auto geometry = std::make_shared<const RobotGeometry>(RobotGeometry::Load(model));
  const auto acm = AllowedCollisionMatrix::Load(test::ShippedAcmPath(), &model);
  World world;
  Eigen::Isometry3d X_LO = Eigen::Isometry3d::Identity();
  X_LO.translation() << 0.0, 0.01, 0.05;
  world.AddCylinder("held", 0.03, 0.09, Eigen::Isometry3d::Identity());
  world.Attach("held", "grabPositionHandR", X_LO, {"rightFinger1_link", "rightFinger2_link"});
  const CollisionChecker checker(model, geometry, acm, &world);
  auto ctx = checker.MakeContext();
  const auto& arm = checker.chain();
  test::Rng rng(905);
  std::vector<Eigen::Isometry3d> X;
  const int num_robot = static_cast<int>(geometry->bodies().size());
  const int held_link = model.link_index("grabPositionHandR");
  long compared = 0, differences = 0;
  for (int s = 0; s < 5000; ++s) {
    const Eigen::VectorXd q = rng.Within(arm.lower_limits(), arm.upper_limits());
    checker.Check(q, &ctx);
    Eigen::VectorXd q_model = model.home_configuration();
    for (int i = 0; i < arm.num_joints(); ++i) q_model[arm.model_q_indices()[i]] = q[i];
    model.ForwardKinematicsAllLinks(q_model, &X);
    for (int b = 0; b < num_robot; ++b) {
      const RobotBody& body = geometry->bodies()[b];
      const Eigen::Isometry3d expected = X[body.link] * body.X_LG;
      differences += !(expected.matrix().array() == ctx.BodyPose(b).matrix().array()).all();
      ++compared;
    }
    const Eigen::Isometry3d held = X[held_link] * X_LO;
    differences += !(held.matrix().array() == ctx.BodyPose(num_robot).matrix().array()).all();
    ++compared;
  }
  EXPECT_EQ(differences, 0) << "of " << compared;
}

}  // namespace
}  // namespace shelly::collision
