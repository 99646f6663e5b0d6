// One abstract suite, run with the table as primitives, as a mesh file and as OctoMap cells
// (Drake's collision_checker_abstract_test_suite idea): known colliding and free states,
// symmetry, distance vs collision, continuity, cull vs brute force, thin obstacles.
#include "shelly/collision/collision_checker.h"

#include <gtest/gtest.h>
#include <octomap/OcTree.h>

#include <cmath>
#include <thread>

#include "random.h"
#include "shelly/ik/lm_ik.h"
#include "shelly_paths.h"
#include "tabletop_scene.h"

namespace shelly::collision {
namespace {

using bench::Representation;

// Position-only IK for the tip link `tip`, deterministic.
Eigen::VectorXd ReachWith(const ik::RobotModel& model, const std::string& tip,
                          const Eigen::Vector3d& p_W, const Eigen::VectorXd& seed_arm) {
  ik::KinematicChain chain(model, "base_link", tip);
  ik::IkOptions o;
  o.max_time_s = 0;
  o.max_iterations = 50000;
  ik::LmIkSolver solver(chain, o);
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.translation() = p_W;
  ik::Vector6d w;
  w << 1, 1, 1, 0, 0, 0;
  const Eigen::VectorXd seed = seed_arm.head(chain.num_joints());
  const ik::IkResult r = solver.Solve(ik::IkTarget::Pose6D(X, w), seed);
  EXPECT_TRUE(r.converged()) << tip;
  Eigen::VectorXd q = seed_arm;
  q.head(chain.num_joints()) = r.q;
  return q;
}

// The first seeded random arm configuration that satisfies `accept`.
template <typename Predicate>
Eigen::VectorXd FindWhere(const ik::KinematicChain& arm, std::uint64_t seed, Predicate accept) {
  test::Rng rng(seed);
  for (int s = 0; s < 2000000; ++s) {
    const Eigen::VectorXd q = rng.Within(arm.lower_limits(), arm.upper_limits());
    if (accept(q)) return q;
  }
  ADD_FAILURE() << "no configuration found";
  return arm.home();
}

Eigen::Vector3d LinkOrigin(const ik::RobotModel& model, const std::string& link,
                           const Eigen::VectorXd& q_arm) {
  const ik::KinematicChain to_link(model, "base_link", link);
  return to_link.TipPose(q_arm.head(to_link.num_joints())).translation();
}

// Distance between segments [a0, a1] and [b0, b1] (dense sampling of one, exact on the other).
double SegmentDistance(const Eigen::Vector3d& a0, const Eigen::Vector3d& a1,
                       const Eigen::Vector3d& b0, const Eigen::Vector3d& b1) {
  double best = 1e9;
  const Eigen::Vector3d db = b1 - b0;
  for (int k = 0; k <= 200; ++k) {
    const Eigen::Vector3d p = a0 + (k / 200.0) * (a1 - a0);
    const double t = std::clamp((p - b0).dot(db) / db.squaredNorm(), 0.0, 1.0);
    best = std::min(best, (p - (b0 + t * db)).norm());
  }
  return best;
}

class CollisionSuite : public ::testing::TestWithParam<Representation> {
 protected:
  void SetUp() override {
    bench::AddBoxes(bench::TableBoxes(), GetParam(), "table", mesh_path_, 0.01, &world_);
    checker_ = std::make_unique<CollisionChecker>(
        model_, geometry_, AllowedCollisionMatrix::Load(test::ShippedAcmPath(), &model_), &world_);
    ctx_ = std::make_unique<CollisionChecker::Context>(checker_->MakeContext());
  }
  const ik::KinematicChain& arm() const { return checker_->chain(); }
  std::string Name(int body) const { return checker_->body_name(body, *ctx_); }
  // FCL's OctoMap-mesh distance costs milliseconds a pair: fewer samples there.
  int Samples(int n) const { return GetParam() == Representation::kOcTree ? n / 8 : n; }
  bool Involves(const Contact& c, const std::string& prefix) const {
    return Name(c.body_a).rfind(prefix, 0) == 0 || Name(c.body_b).rfind(prefix, 0) == 0;
  }
  bool AnyContactWith(const Eigen::VectorXd& q, const std::string& prefix) {
    std::vector<Contact> all;
    checker_->Check(q, ctx_.get(), CheckScope::kAll, &all);
    for (const auto& c : all) {
      if (Involves(c, prefix)) return true;
    }
    return false;
  }

  ik::RobotModel model_ = ik::RobotModel::FromUrdfFile(SHELLY_URDF);
  std::shared_ptr<const RobotGeometry> geometry_ =
      std::make_shared<RobotGeometry>(RobotGeometry::Load(model_));
  std::string mesh_path_ =
      ::testing::TempDir() + "/table_" + std::to_string(static_cast<int>(GetParam())) + ".stl";
  World world_;
  std::unique_ptr<CollisionChecker> checker_;
  std::unique_ptr<CollisionChecker::Context> ctx_;
};

TEST_P(CollisionSuite, HomeIsFreeWithClearance) {
  const CollisionResult r = checker_->Check(arm().home(), ctx_.get());
  EXPECT_FALSE(r.in_collision) << Name(r.first.body_a) << " / " << Name(r.first.body_b);
  EXPECT_GT(checker_->Distance(arm().home(), ctx_.get()).distance_m, 0.005);
}

TEST_P(CollisionSuite, ForearmThroughTheTableTopCollidesWithTheTable) {
  // The forearm cannot reach down to a 0.75 m table in front of the robot: use a counter-high
  // table (top at 0.95 m) and put the forearm's far end inside its 3 cm top.
  bench::TabletopSpec counter;
  counter.top_height = 0.95;
  counter.center_xy = {0.45, -0.20};
  bench::AddBoxes(bench::TableBoxes(counter), GetParam(), "counter", mesh_path_ + ".counter.stl",
                  0.01, &world_);
  const Eigen::VectorXd q = FindWhere(arm(), 1, [&](const Eigen::VectorXd& qa) {
    const Eigen::Vector3d p = LinkOrigin(model_, "rightForeArm_link", qa);
    return p.z() > 0.926 && p.z() < 0.944 && p.x() > 0.17 && p.x() < 0.73 && p.y() > -0.58 &&
           p.y() < 0.18;
  });
  const CollisionResult r = checker_->Check(q, ctx_.get(), CheckScope::kWorld);
  ASSERT_TRUE(r.in_collision);
  EXPECT_TRUE(Involves(r.first, "counter"));
  EXPECT_TRUE(checker_->Check(q, ctx_.get()).in_collision);
  EXPECT_EQ(checker_->Distance(q, ctx_.get()).distance_m, 0.0);
}

TEST_P(CollisionSuite, HandAboveTheTableIsFree) {
  const Eigen::VectorXd q =
      ReachWith(model_, "grabPositionHandR", {0.42, -0.22, 0.90}, arm().home());
  const CollisionResult r = checker_->Check(q, ctx_.get());
  EXPECT_FALSE(r.in_collision) << Name(r.first.body_a) << " / " << Name(r.first.body_b);
  const DistanceResult d = checker_->Distance(q, ctx_.get(), CheckScope::kWorld);
  EXPECT_GT(d.distance_m, 0.02);
  EXPECT_LT(d.distance_m, 0.25);
}

TEST_P(CollisionSuite, HandInsideTheChestScreenCollidesWithTheScreen) {
  const Eigen::VectorXd q =
      ReachWith(model_, "grabPositionHandR", {0.035, -0.03, 0.935}, arm().home());
  EXPECT_TRUE(checker_->Check(q, ctx_.get(), CheckScope::kSelf).in_collision);
  EXPECT_TRUE(AnyContactWith(q, "chest_screen"));
}

TEST_P(CollisionSuite, ElbowAgainstTheTorsoCollides) {
  // The forearm (35 mm radius, from the elbow) within 6 cm of the torso column's axis
  // (x -0.06, y 0, z 0.45-1.12 m; 45 mm radius): at least 2 cm of overlap.
  const Eigen::VectorXd q = FindWhere(arm(), 2, [&](const Eigen::VectorXd& qa) {
    return SegmentDistance(LinkOrigin(model_, "rightElbow_link", qa),
                           LinkOrigin(model_, "rightForeArm_link", qa), {-0.06, 0.0, 0.45},
                           {-0.06, 0.0, 1.12}) < 0.06;
  });
  EXPECT_TRUE(checker_->Check(q, ctx_.get(), CheckScope::kSelf).in_collision);
  EXPECT_TRUE(AnyContactWith(q, "torso"));
}

TEST_P(CollisionSuite, FingersAroundAHeldCupAreFreeOnlyWhenAllowedToTouch) {
  // A 15 mm radius cylinder between the fingers (whose inner faces are 13 mm from the hand's
  // mid-plane): it touches both fingers.
  Eigen::Isometry3d X_LO = Eigen::Isometry3d::Identity();
  X_LO.translation() << 0.13, 0.0, 0.0;  // wrist-2 frame: x along the fingers, z the palm normal
  world_.AddCylinder("cup", 0.015, 0.04, Eigen::Isometry3d::Identity());
  world_.Attach("cup", "rightWrist2_link", X_LO, {"rightFinger1_link", "rightFinger2_link"});
  EXPECT_FALSE(checker_->Check(arm().home(), ctx_.get()).in_collision);
  world_.Attach("cup", "rightWrist2_link", X_LO, {});
  const CollisionResult r = checker_->Check(arm().home(), ctx_.get(), CheckScope::kSelf);
  ASSERT_TRUE(r.in_collision);
  EXPECT_TRUE(Involves(r.first, "cup"));
  EXPECT_TRUE(Involves(r.first, "rightFinger"));
  // The held cup moves with the hand: lowered into the table top, it collides with the table.
  world_.Attach("cup", "rightWrist2_link", X_LO, {"rightFinger1_link", "rightFinger2_link"});
  const Eigen::VectorXd q =
      ReachWith(model_, "grabPositionHandR", {0.45, -0.2, 0.85}, arm().home());
  checker_->Check(q, ctx_.get());
  const int cup = checker_->num_bodies(*ctx_) - 1;
  ASSERT_EQ(Name(cup), "cup");
  const Eigen::Isometry3d X_WL = ctx_->BodyPose(geometry_->body_index("rightWrist2_link"));
  EXPECT_LT((ctx_->BodyPose(cup).translation() - X_WL * X_LO.translation()).norm(), 1e-9);
}

TEST_P(CollisionSuite, PairQueriesAreSymmetric) {
  test::Rng rng(31);
  const int table = static_cast<int>(geometry_->bodies().size());  // first world object
  const int torso = geometry_->body_index("torso");
  for (int s = 0; s < Samples(100); ++s) {
    const Eigen::VectorXd q = rng.Within(arm().lower_limits(), arm().upper_limits());
    checker_->Check(q, ctx_.get());
    for (const char* link : {"rightWrist2_link", "rightElbow_link", "rightFinger1_link"}) {
      const int a = geometry_->body_index(link);
      for (const int b : {table, torso}) {
        EXPECT_EQ(checker_->PairInCollision(a, b, ctx_.get()),
                  checker_->PairInCollision(b, a, ctx_.get()));
        EXPECT_NEAR(checker_->PairDistance(a, b, ctx_.get()),
                    checker_->PairDistance(b, a, ctx_.get()), 1e-6);
      }
    }
  }
}

TEST_P(CollisionSuite, DistanceIsPositiveExactlyWhenFreeAndCullMatchesBruteForce) {
  test::Rng rng(8);
  int colliding = 0;
  const int samples = Samples(400);
  for (int s = 0; s < samples; ++s) {
    const Eigen::VectorXd q = rng.Within(arm().lower_limits(), arm().upper_limits());
    const bool hit = checker_->Check(q, ctx_.get()).in_collision;
    ASSERT_EQ(hit, checker_->CheckExhaustive(q, ctx_.get()).in_collision) << "sample " << s;
    const double d = checker_->Distance(q, ctx_.get()).distance_m;
    if (hit) {
      EXPECT_EQ(d, 0.0);
      ++colliding;
    } else {
      EXPECT_GT(d, 0.0) << "sample " << s;
    }
  }
  EXPECT_GT(colliding, samples / 20);  // both kinds of state were exercised
  EXPECT_LT(colliding, samples - samples / 20);
}

TEST_P(CollisionSuite, DistanceIsContinuousAlongSmallMotions) {
  test::Rng rng(12);
  int checked = 0;
  const int samples = Samples(800);
  for (int s = 0; s < samples; ++s) {
    const Eigen::VectorXd q0 = rng.Within(arm().lower_limits(), arm().upper_limits());
    Eigen::VectorXd q1 = q0;
    for (int i = 0; i < q1.size(); ++i)
      q1[i] = std::clamp(q1[i] + rng.Uniform(-1e-3, 1e-3), arm().lower_limits()[i],
                         arm().upper_limits()[i]);
    const double d0 = checker_->Distance(q0, ctx_.get()).distance_m;
    const double d1 = checker_->Distance(q1, ctx_.get()).distance_m;
    if (d0 == 0.0 || d1 == 0.0) continue;
    ++checked;
    // Each body moves at most the bound, so a distance changes by at most twice that.
    EXPECT_LE(std::abs(d1 - d0), 2.0 * checker_->DisplacementBound(q0, q1, ctx_.get()) + 1e-6)
        << "sample " << s;
  }
  EXPECT_GT(checked, samples / 20);
}

TEST_P(CollisionSuite, MotionCheckCatchesAThinObstacleBetweenTwoFreeStates) {
  // Two free hand positions above the table, 20 cm apart in y, and a 1 cm wall between them.
  const Eigen::VectorXd q0 =
      ReachWith(model_, "grabPositionHandR", {0.42, -0.30, 0.95}, arm().home());
  const Eigen::VectorXd q1 = ReachWith(model_, "grabPositionHandR", {0.42, -0.10, 0.95}, q0);
  // Off the 1 cm grid, so that the OctoMap's copy is one cell thick.
  const std::vector<bench::Box> wall = {
      {Eigen::Vector3d(0.16, 0.01, 0.16), Eigen::Vector3d(0.42, -0.2025, 0.95)}};
  bench::AddBoxes(wall, GetParam(), "wall", mesh_path_ + ".wall.stl", 0.01, &world_);
  const CollisionResult r0 = checker_->Check(q0, ctx_.get()), r1 = checker_->Check(q1, ctx_.get());
  ASSERT_FALSE(r0.in_collision) << Name(r0.first.body_a) << " / " << Name(r0.first.body_b);
  ASSERT_FALSE(r1.in_collision) << Name(r1.first.body_a) << " / " << Name(r1.first.body_b);
  const MotionResult coarse = checker_->CheckMotion(q0, q1, 10.0, ctx_.get());
  EXPECT_TRUE(coarse.valid);  // only the two end points: the wall is missed
  EXPECT_EQ(coarse.checks, 2);
  const MotionResult fine = checker_->CheckMotion(q0, q1, 0.005, ctx_.get());
  EXPECT_FALSE(fine.valid);
  EXPECT_GT(fine.t_first_collision, 0.0);
  EXPECT_LT(fine.t_first_collision, 1.0);
  EXPECT_TRUE(Involves(fine.collision.first, "wall"));
}

TEST_P(CollisionSuite, ChecksFromSeveralThreadsAgreeWithOneThread) {
  test::Rng rng(21);
  std::vector<Eigen::VectorXd> qs;
  for (int s = 0; s < 300; ++s)
    qs.push_back(rng.Within(arm().lower_limits(), arm().upper_limits()));
  std::vector<int> expected;
  for (const auto& q : qs) expected.push_back(checker_->Check(q, ctx_.get()).in_collision);
  std::vector<std::vector<int>> got(4);
  std::vector<std::thread> threads;
  for (int t = 0; t < 4; ++t) {
    threads.emplace_back([&, t] {
      CollisionChecker::Context ctx = checker_->MakeContext();
      for (int rep = 0; rep < 3; ++rep) {
        for (size_t i = t; i < qs.size(); i += 2)
          got[t].push_back(checker_->Check(qs[i], &ctx).in_collision);
      }
    });
  }
  for (auto& th : threads) th.join();
  for (int t = 0; t < 4; ++t) {
    size_t k = 0;
    for (int rep = 0; rep < 3; ++rep) {
      for (size_t i = t; i < qs.size(); i += 2)
        ASSERT_EQ(got[t][k++], expected[i]) << "thread " << t;
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Table, CollisionSuite,
                         ::testing::Values(Representation::kPrimitives, Representation::kMesh,
                                           Representation::kOcTree),
                         [](const ::testing::TestParamInfo<Representation>& param_info) {
                           return std::string(bench::ToString(param_info.param));
                         });

// ------------------------------------------------------------------------ backend-independent

class CheckerTest : public ::testing::Test {
 protected:
  ik::RobotModel model_ = ik::RobotModel::FromUrdfFile(SHELLY_URDF);
  std::shared_ptr<const RobotGeometry> geometry_ =
      std::make_shared<RobotGeometry>(RobotGeometry::Load(model_));
  World world_;
};

TEST_F(CheckerTest, DisplacementBoundHoldsForEveryVertexBetweenChecks) {
  const CollisionChecker checker(
      model_, geometry_, AllowedCollisionMatrix::Load(test::ShippedAcmPath(), &model_), &world_);
  auto ctx = checker.MakeContext();
  const auto& arm = checker.chain();
  std::vector<TriangleMesh> meshes;
  for (const auto& b : geometry_->bodies())
    meshes.push_back(LoadMesh(model_.link(b.link).collision_meshes[0].path));
  test::Rng rng(4);
  const double max_step = 0.02;
  for (int s = 0; s < 30; ++s) {
    const Eigen::VectorXd q0 = rng.Within(arm.lower_limits(), arm.upper_limits());
    const Eigen::VectorXd q1 = rng.Within(arm.lower_limits(), arm.upper_limits());
    const double bound = checker.DisplacementBound(q0, q1, &ctx);
    const int steps = std::max(1, static_cast<int>(std::ceil(bound / max_step)));
    // Between two consecutive checks, sample the continuous motion and measure every vertex.
    const int k = s % steps;
    const Eigen::VectorXd qa = q0 + (static_cast<double>(k) / steps) * (q1 - q0);
    std::vector<Eigen::Isometry3d> Xa, Xb;
    Eigen::VectorXd qm = model_.home_configuration();
    auto fk = [&](const Eigen::VectorXd& q, std::vector<Eigen::Isometry3d>* X) {
      for (int i = 0; i < arm.num_joints(); ++i) qm[arm.model_q_indices()[i]] = q[i];
      model_.ForwardKinematicsAllLinks(qm, X);
    };
    fk(qa, &Xa);
    double worst = 0.0;
    for (int sub = 1; sub <= 10; ++sub) {
      const Eigen::VectorXd qb = q0 + ((k + sub / 10.0) / steps) * (q1 - q0);
      fk(qb, &Xb);
      for (size_t bi = 0; bi < meshes.size(); ++bi) {
        const int link = geometry_->bodies()[bi].link;
        for (const auto& v : meshes[bi].vertices)
          worst = std::max(worst, (Xb[link] * v - Xa[link] * v).norm());
      }
    }
    EXPECT_LE(worst, max_step + 1e-12) << "sample " << s << " bound " << bound;
  }
}

TEST_F(CheckerTest, PaddingTurnsNearMissesIntoCollisions) {
  bench::AddBoxes(bench::TableBoxes(), Representation::kPrimitives, "table", "", 0.01, &world_);
  const AllowedCollisionMatrix acm = AllowedCollisionMatrix::Load(test::ShippedAcmPath(), &model_);
  const CollisionChecker plain(model_, geometry_, acm, &world_);
  auto ctx = plain.MakeContext();
  const Eigen::VectorXd q =
      ReachWith(model_, "grabPositionHandR", {0.42, -0.22, 0.90}, plain.chain().home());
  const double d = plain.Distance(q, &ctx, CheckScope::kWorld).distance_m;
  ASSERT_GT(d, 0.02);
  CheckerOptions padded;
  padded.default_padding_m = 0.6 * d;  // two padded bodies: 1.2 d > d
  const CollisionChecker with_padding(model_, geometry_, acm, &world_, padded);
  auto ctx2 = with_padding.MakeContext();
  // The world objects have no padding: only the arm's half counts.
  EXPECT_FALSE(with_padding.Check(q, &ctx2, CheckScope::kWorld).in_collision);
  padded.default_padding_m = 1.01 * d;
  const CollisionChecker more(model_, geometry_, acm, &world_, padded);
  auto ctx3 = more.MakeContext();
  EXPECT_TRUE(more.Check(q, &ctx3, CheckScope::kWorld).in_collision);
  EXPECT_NEAR(more.Distance(q, &ctx3, CheckScope::kWorld).distance_m, 0.0, 0.0);
}

TEST_F(CheckerTest, BadOptionsAndInputsAreClearErrors) {
  const AllowedCollisionMatrix acm;
  CheckerOptions o;
  o.link_padding_m["nolink"] = 0.01;
  try {
    CollisionChecker(model_, geometry_, acm, &world_, o);
    FAIL();
  } catch (const CollisionError& e) {
    EXPECT_NE(std::string(e.what()).find("'nolink'"), std::string::npos);
  }
  o = CheckerOptions();
  o.default_padding_m = -0.1;
  EXPECT_THROW(CollisionChecker(model_, geometry_, acm, &world_, o), CollisionError);
  const CollisionChecker checker(model_, geometry_, acm, &world_);
  auto ctx = checker.MakeContext();
  Eigen::VectorXd q = checker.chain().home();
  q[2] = std::nan("");
  EXPECT_THROW(checker.Check(q, &ctx), std::invalid_argument);
  EXPECT_THROW(checker.Check(Eigen::VectorXd::Zero(3), &ctx), std::invalid_argument);
  EXPECT_THROW(checker.CheckMotion(checker.chain().home(), checker.chain().home(), 0.0, &ctx),
               std::invalid_argument);
  world_.AddSphere("ball", 0.05, Eigen::Isometry3d::Identity());
  world_.Attach("ball", "no_such_link", Eigen::Isometry3d::Identity(), {});
  try {
    checker.Check(checker.chain().home(), &ctx);
    FAIL();
  } catch (const std::exception& e) {
    EXPECT_NE(std::string(e.what()).find("no_such_link"), std::string::npos);
  }
}

}  // namespace
}  // namespace shelly::collision
