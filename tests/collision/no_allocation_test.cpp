// The allocation claims of collision_checker.h, counted exactly (every operator new and every
// malloc/calloc/realloc/memalign: Eigen allocates with malloc; tests/support/count_allocations.h):
// a free state's Check, DisplacementBound and a free motion's CheckMotion allocate nothing
// against the robot and a world mesh. Against primitives FCL 0.7 itself allocates
// in its mesh-vs-shape narrowphase: 2 to fit the shape's OBBRSS (computeBV: the std::vector of
// Shape::getBoundVertices, then the fit), plus 2 per triangle it tests with libccd's GJK (box,
// cylinder: the two ccd objects FCL makes with new), none for a half-space. Those counts are
// checked on FCL alone; then the checker's allocations against the table's boxes (and its
// OctoMap, whose occupied cells FCL tests as boxes against the robot's triangles: free states
// near a cell reach that GJK too) are shown to be exactly those of FCL's calls on the same pairs
// (with the sphere pre-check off, so that every pair past the AABB cull reaches FCL). With the pre-check on (the default), a free state
// that the pre-check decides alone allocates nothing even against primitives, and none allocates
// more than FCL alone would.
#include <fcl/geometry/shape/box.h>
#include <fcl/geometry/shape/cylinder.h>
#include <fcl/geometry/shape/halfspace.h>
#include <fcl/geometry/shape/sphere.h>
#include <fcl/geometry/shape/utility.h>
#include <fcl/math/bv/OBBRSS.h>
#include <fcl/narrowphase/collision.h>
#include <fcl/narrowphase/collision_object.h>
#include <gtest/gtest.h>

#include <cmath>

#include "count_allocations.h"
#include "random.h"
#include "shelly/collision/collision_checker.h"
#include "shelly_paths.h"
#include "tabletop_scene.h"

namespace shelly::collision {
namespace {

// Allocations of one fcl::collide call of a mesh against a shape at a pose (free or not).
long FclCollideAllocations(const fcl::CollisionObjectd& mesh, const fcl::CollisionObjectd& shape) {
  fcl::CollisionRequestd request(1, true);  // as the checker asks: one contact, with its point
  fcl::CollisionResultd result;
  const long before = test::g_allocations.load();
  fcl::collide(&mesh, &shape, request, result);
  return test::g_allocations.load() - before;
}

TEST(FclAllocationTest, MeshVsPrimitiveCallsAllocateTwoForTheFitAndTwoPerGjkTriangle) {
  const auto tr = [] {
    TriangleMesh m;
    m.vertices = {{0, 0, 0}, {0.1, 0, 0}, {0, 0.1, 0}};
    m.triangles = {{0, 1, 2}};
    return m;
  }();
  const fcl::CollisionObjectd triangle = MakeBvh(tr, "triangle")->object();
  auto at = [](const GeometryPtr& shape, double x, double z) {
    fcl::CollisionObjectd o = shape->object();
    fcl::Transform3d T = fcl::Transform3d::Identity();
    T.translation() << x, 0.03, z;
    o.setTransform(T);
    o.computeAABB();
    return o;
  };
  const auto box =
      std::make_shared<const CollisionShape>(std::make_shared<fcl::Boxd>(0.04, 0.04, 0.04));
  const auto sphere = std::make_shared<const CollisionShape>(std::make_shared<fcl::Sphered>(0.02));
  const auto cylinder =
      std::make_shared<const CollisionShape>(std::make_shared<fcl::Cylinderd>(0.02, 0.04));
  const auto floor = std::make_shared<const CollisionShape>(
      std::make_shared<fcl::Halfspaced>(fcl::Vector3d::UnitZ(), -0.5));
  // The fit alone.
  auto fit_allocations = [](const auto& shape) {
    fcl::OBBRSSd bv;
    const long before = test::g_allocations.load();
    fcl::computeBV(shape, fcl::Transform3d::Identity(), bv);
    return test::g_allocations.load() - before;
  };
  EXPECT_EQ(fit_allocations(fcl::Boxd(0.04, 0.04, 0.04)), 2);
  EXPECT_EQ(fit_allocations(fcl::Sphered(0.02)), 2);
  EXPECT_EQ(fit_allocations(fcl::Cylinderd(0.02, 0.04)), 2);
  // Far (bounding volumes apart): the fit only. Near (within the triangle's bounding volume,
  // 15 mm above it, free): the fit and, for GJK shapes, one triangle test.
  EXPECT_EQ(FclCollideAllocations(triangle, at(box, 2.0, 0.035)), 2);
  EXPECT_EQ(FclCollideAllocations(triangle, at(box, 0.05, 0.035)), 4);
  // A cylinder 0.5 mm beside the triangle's long edge.
  const double beside = 0.05 + 0.0205 / std::sqrt(2.0);
  fcl::CollisionObjectd cyl = cylinder->object();
  fcl::Transform3d T = fcl::Transform3d::Identity();
  T.translation() << beside, beside, 0.0;
  cyl.setTransform(T);
  cyl.computeAABB();
  EXPECT_EQ(FclCollideAllocations(triangle, cyl), 4);
  EXPECT_EQ(FclCollideAllocations(triangle, at(sphere, 0.05, 0.021)), 2);  // analytic test
  EXPECT_EQ(FclCollideAllocations(triangle, at(floor, 0.0, 0.0)), 0);
}

class NoAllocationTest : public ::testing::TestWithParam<bench::Representation> {
 protected:
  void SetUp() override {
    bench::AddBoxes(bench::TableBoxes(), GetParam(), "table",
                    ::testing::TempDir() + "/na_table.stl", 0.01, &world_);
    CheckerOptions plain;
    plain.sphere_precheck = false;
    const auto acm = AllowedCollisionMatrix::Load(test::ShippedAcmPath(), &model_);
    checker_ = std::make_unique<CollisionChecker>(model_, geometry_, acm, &world_, plain);
    ctx_ = std::make_unique<CollisionChecker::Context>(checker_->MakeContext());
    pre_ = std::make_unique<CollisionChecker>(model_, geometry_, acm, &world_);
    pre_ctx_ = std::make_unique<CollisionChecker::Context>(pre_->MakeContext());
    // 100 free states, then 60 more that reach the table's narrowphase.
    test::Rng rng(3);
    while (free_.size() < 160) {
      const Eigen::VectorXd q = rng.Within(arm().lower_limits(), arm().upper_limits());
      if (checker_->Check(q, ctx_.get()).in_collision) continue;
      if (free_.size() < 100 ||
          checker_->Check(q, ctx_.get(), CheckScope::kWorld).narrowphase_checks > 0) {
        free_.push_back(q);
      }
    }
  }
  const ik::KinematicChain& arm() const { return checker_->chain(); }
  bool Primitives() const { return GetParam() == bench::Representation::kPrimitives; }
  bool Mesh() const { return GetParam() == bench::Representation::kMesh; }

  // What FCL alone allocates over the free states for the pairs the checker sends it against
  // the world: every moving robot body against every table object whose bounding box its own
  // overlaps (the checker's cull, without padding), with the checker's request.
  long FclAllocationsOnTheTable() {
    const auto& bodies = geometry_->bodies();
    // Moved by the chain: posed differently at its lower and upper limits.
    std::vector<Eigen::Isometry3d> X_lo, X_hi;
    Eigen::VectorXd q_lo = model_.home_configuration(), q_hi = q_lo;
    for (int c = 0; c < arm().num_joints(); ++c) {
      q_lo[arm().model_q_indices()[c]] = arm().lower_limits()[c];
      q_hi[arm().model_q_indices()[c]] = arm().upper_limits()[c];
    }
    model_.ForwardKinematicsAllLinks(q_lo, &X_lo);
    model_.ForwardKinematicsAllLinks(q_hi, &X_hi);
    long total = 0;
    int pairs = 0;
    for (const auto& q : free_) {
      checker_->Check(q, ctx_.get(), CheckScope::kWorld);  // poses every body
      for (size_t i = 0; i < bodies.size(); ++i) {
        if (X_lo[bodies[i].link].isApprox(X_hi[bodies[i].link], 1e-12)) continue;  // not moving
        const fcl::CollisionObjectd a =
            Posed(bodies[i].geometry, ctx_->BodyPose(static_cast<int>(i)));
        for (size_t k = 0; k < world_.objects().size(); ++k) {
          const int j = static_cast<int>(bodies.size() + k);
          const fcl::CollisionObjectd b = Posed(world_.objects()[k].geometry, ctx_->BodyPose(j));
          if (!a.getAABB().overlap(b.getAABB())) continue;
          ++pairs;
          total += FclCollideAllocations(a, b);
        }
      }
    }
    int world_narrowphase = 0;
    for (const auto& q : free_)
      world_narrowphase += checker_->Check(q, ctx_.get(), CheckScope::kWorld).narrowphase_checks;
    EXPECT_EQ(pairs, world_narrowphase);  // the same pairs as the checker's
    return total;
  }
  static fcl::CollisionObjectd Posed(const GeometryPtr& shape, const Eigen::Isometry3d& X) {
    fcl::CollisionObjectd o = shape->object();
    fcl::Transform3d T = fcl::Transform3d::Identity();
    T.linear() = X.linear();
    T.translation() = X.translation();
    o.setTransform(T);
    o.computeAABB();
    return o;
  }

  ik::RobotModel model_ = ik::RobotModel::FromUrdfFile(SHELLY_URDF);
  std::shared_ptr<const RobotGeometry> geometry_ =
      std::make_shared<const RobotGeometry>(RobotGeometry::Load(model_));
  World world_;
  std::unique_ptr<CollisionChecker> checker_;
  std::unique_ptr<CollisionChecker::Context> ctx_;
  std::unique_ptr<CollisionChecker> pre_;  // the default: sphere pre-check on
  std::unique_ptr<CollisionChecker::Context> pre_ctx_;
  std::vector<Eigen::VectorXd> free_;
};

TEST_P(NoAllocationTest, FreeStateChecksAllocateNothingOfTheirOwn) {
  for (const CheckScope scope : {CheckScope::kSelf, CheckScope::kWorld, CheckScope::kAll}) {
    const long before = test::g_allocations.load();
    int narrowphase = 0;
    for (const auto& q : free_)
      narrowphase += checker_->Check(q, ctx_.get(), scope).narrowphase_checks;
    const long allocations = test::g_allocations.load() - before;
    // FCL ran, not only the cull.
    EXPECT_GE(narrowphase, scope == CheckScope::kSelf ? 300 : 60)
        << "scope " << static_cast<int>(scope);
    const long expected =
        !Mesh() && scope != CheckScope::kSelf ? FclAllocationsOnTheTable() : 0;
    EXPECT_EQ(allocations, expected) << "scope " << static_cast<int>(scope);
  }
  if (Primitives()) {
    EXPECT_GT(FclAllocationsOnTheTable(), 0);  // the table was reached
  }
}

TEST_P(NoAllocationTest, DisplacementBoundAndFreeMotionsAllocateNothing) {
  // Short motions between free states that stay free.
  test::Rng rng(5);
  std::vector<std::pair<Eigen::VectorXd, Eigen::VectorXd>> motions;
  const CheckScope scope = Mesh() ? CheckScope::kAll : CheckScope::kSelf;
  for (const auto& q0 : free_) {
    Eigen::VectorXd q1 = q0;
    for (int i = 0; i < q1.size(); ++i) q1[i] += rng.Uniform(-0.05, 0.05);
    if (checker_->CheckMotion(q0, q1, 0.01, ctx_.get(), scope).valid) motions.emplace_back(q0, q1);
  }
  ASSERT_GT(motions.size(), 50u);
  const long before = test::g_allocations.load();
  double bound = 0.0;
  int checks = 0, states = 0;
  for (const auto& [q0, q1] : motions) {
    bound += checker_->DisplacementBound(q0, q1, ctx_.get());
    const MotionResult m = checker_->CheckMotion(q0, q1, 0.01, ctx_.get(), scope);
    checks += m.checks;
    states += m.checks + m.proven_free;
  }
  EXPECT_EQ(test::g_allocations.load() - before, 0);
  EXPECT_GT(bound, 0.0);
  EXPECT_GE(checks, static_cast<int>(motions.size()));
  EXPECT_GT(states, 3 * static_cast<int>(motions.size()));  // more than the end points
}

TEST_P(NoAllocationTest, WithThePrecheckFreeStatesAndMotionsAllocateNothingOfTheirOwn) {
  for (const CheckScope scope : {CheckScope::kSelf, CheckScope::kWorld, CheckScope::kAll}) {
    long total = 0;
    int decided = 0;
    for (const auto& q : free_) {
      const long before = test::g_allocations.load();
      const CollisionResult r = pre_->Check(q, pre_ctx_.get(), scope);
      const long allocations = test::g_allocations.load() - before;
      EXPECT_FALSE(r.in_collision);
      total += allocations;
      if (r.narrowphase_checks == 0) {
        ++decided;
        EXPECT_EQ(allocations, 0) << "scope " << static_cast<int>(scope);
      }
    }
    EXPECT_GT(decided, 0) << "scope " << static_cast<int>(scope);
    if (!Primitives() || scope == CheckScope::kSelf) {
      EXPECT_EQ(total, 0) << "scope " << static_cast<int>(scope);
    } else {
      EXPECT_LE(total, FclAllocationsOnTheTable()) << "scope " << static_cast<int>(scope);
    }
  }
  test::Rng rng(8);
  int motions = 0;
  const CheckScope scope = Mesh() ? CheckScope::kAll : CheckScope::kSelf;
  for (const auto& q0 : free_) {
    Eigen::VectorXd q1 = q0;
    for (int i = 0; i < q1.size(); ++i) q1[i] += rng.Uniform(-0.05, 0.05);
    const long before = test::g_allocations.load();
    const MotionResult m = pre_->CheckMotion(q0, q1, 0.01, pre_ctx_.get(), scope);
    if (m.valid) {
      ++motions;
      EXPECT_EQ(test::g_allocations.load() - before, 0);
    }
  }
  EXPECT_GT(motions, 50);
}

INSTANTIATE_TEST_SUITE_P(Table, NoAllocationTest,
                         ::testing::Values(bench::Representation::kPrimitives,
                                           bench::Representation::kMesh,
                                           bench::Representation::kOcTree),
                         [](const ::testing::TestParamInfo<bench::Representation>& param_info) {
                           return std::string(bench::ToString(param_info.param));
                         });

}  // namespace
}  // namespace shelly::collision
