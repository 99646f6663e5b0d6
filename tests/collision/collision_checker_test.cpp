// One abstract suite, run with the table as primitives, as a mesh file and as OctoMap cells
// (Drake's collision_checker_abstract_test_suite idea): known colliding and free states,
// symmetry, distance vs collision, continuity, cull vs brute force, thin obstacles.
#include "shelly/collision/collision_checker.h"

#include <gtest/gtest.h>
#include <octomap/OcTree.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <memory>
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
  // The forearm (22 mm radius, from the elbow) within 4.5 cm of the torso column's axis
  // (x -0.06, y 0, z 0.45-1.12 m; 45 mm radius): at least 2 cm of overlap.
  const Eigen::VectorXd q = FindWhere(arm(), 2, [&](const Eigen::VectorXd& qa) {
    return SegmentDistance(LinkOrigin(model_, "rightElbow_link", qa),
                           LinkOrigin(model_, "rightForeArm_link", qa), {-0.06, 0.0, 0.45},
                           {-0.06, 0.0, 1.12}) < 0.045;
  });
  EXPECT_TRUE(checker_->Check(q, ctx_.get(), CheckScope::kSelf).in_collision);
  EXPECT_TRUE(AnyContactWith(q, "torso"));
}

TEST_P(CollisionSuite, FingersAroundAHeldCupAreFreeOnlyWhenAllowedToTouch) {
  // A 15 mm radius cylinder between the fingertip pads, at grasp_frame (the pads' faces are
  // 13 mm from the hand's mid-plane): it touches both fingers. (Held nearer the palm, 0.13 m,
  // it would reach under the tag plate, which covers the hand up to 0.125 m.)
  Eigen::Isometry3d X_LO = Eigen::Isometry3d::Identity();
  X_LO.translation() << 0.1525, 0.0, 0.0;  // wrist-2 frame: x along the fingers, z the pivots' axis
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
  EXPECT_EQ(coarse.steps, 1);
  EXPECT_EQ(coarse.checks + coarse.proven_free, 2);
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

// ------------------------------------------------------------- the motion check's bound
// Independently of the checker: every point of every moving body, in its link's frame. Robot
// bodies: each vertex of each <collision> mesh, scaled and placed by its <origin>; attached
// objects: points of their surface. Padding grows each point set by `pad` in many directions
// (the padded body's farthest points lie there).
struct MovingPoints {
  std::string what;
  int link = -1;
  std::vector<Eigen::Vector3d> p_L;
};

std::vector<Eigen::Vector3d> PadDirections() {
  std::vector<Eigen::Vector3d> u;
  for (int k = 0; k < 3; ++k) {
    u.push_back(Eigen::Vector3d::Unit(k));
    u.push_back(-Eigen::Vector3d::Unit(k));
  }
  for (int i = 0; i < 8; ++i)
    u.push_back(Eigen::Vector3d(i & 1 ? 1 : -1, i & 2 ? 1 : -1, i & 4 ? 1 : -1).normalized());
  test::Rng rng(99);
  for (int i = 0; i < 12; ++i) u.push_back(rng.UnitVector());
  return u;
}

void AddPadded(const Eigen::Vector3d& p_L, double pad, MovingPoints* out) {
  out->p_L.push_back(p_L);
  if (pad > 0) {
    static const std::vector<Eigen::Vector3d> kDirections = PadDirections();
    for (const auto& u : kDirections) out->p_L.push_back(p_L + pad * u);
  }
}

double PaddingOf(const CheckerOptions& o, const std::string& link) {
  const auto it = o.link_padding_m.find(link);
  return it != o.link_padding_m.end() ? it->second : o.default_padding_m;
}

std::vector<MovingPoints> RobotPoints(const ik::RobotModel& model, const CheckerOptions& o) {
  std::vector<MovingPoints> all;
  for (int li = 0; li < model.num_links(); ++li) {
    const double pad = PaddingOf(o, model.link(li).name);
    for (const auto& ref : model.link(li).collision_meshes) {
      MovingPoints m{model.link(li).name + " mesh " + ref.path, li, {}};
      for (const auto& v : LoadMesh(ref.path, ref.scale).vertices) AddPadded(ref.X_LG * v, pad, &m);
      all.push_back(std::move(m));
    }
  }
  return all;
}

// A sphere of `radius` attached at X_LO, as points of its padded surface.
MovingPoints SpherePoints(const std::string& what, int link, const Eigen::Isometry3d& X_LO,
                          double radius, double pad) {
  MovingPoints m{what, link, {}};
  test::Rng rng(7);
  for (int i = 0; i < 200; ++i) m.p_L.push_back(X_LO * ((radius + pad) * rng.UnitVector()));
  return m;
}

// A box of full size `size` attached at X_LO: its padded corners.
MovingPoints BoxPoints(const std::string& what, int link, const Eigen::Isometry3d& X_LO,
                       const Eigen::Vector3d& size, double pad) {
  MovingPoints m{what, link, {}};
  for (const auto& v : BoxMesh(size).vertices) AddPadded(X_LO * v, pad, &m);
  return m;
}

// The whole model's link poses with the chain at q_arm and every other joint at q_stationary.
void ChainFk(const CollisionChecker& checker, const Eigen::VectorXd& q_stationary,
             const Eigen::VectorXd& q_arm, std::vector<Eigen::Isometry3d>* X) {
  const ik::KinematicChain& arm = checker.chain();
  Eigen::VectorXd q = q_stationary;
  for (int i = 0; i < arm.num_joints(); ++i) q[arm.model_q_indices()[i]] = q_arm[i];
  checker.model().ForwardKinematicsAllLinks(q, X);
}

// Motion s of a seeded set, q0 -> q1 within the chain's limits: every joint moving (s % 3 == 0),
// one joint alone (s % 3 == 1, each R_i on its own in turn) or a random subset.
void RandomMotion(const ik::KinematicChain& arm, int s, test::Rng* rng, Eigen::VectorXd* q0,
                  Eigen::VectorXd* q1) {
  *q0 = rng->Within(arm.lower_limits(), arm.upper_limits());
  *q1 = rng->Within(arm.lower_limits(), arm.upper_limits());
  for (int i = 0; i < arm.num_joints(); ++i) {
    const bool moves = s % 3 == 0   ? true
                       : s % 3 == 1 ? i == (s / 3) % arm.num_joints()
                                    : rng->Uniform(0, 1) < 0.5;
    if (!moves) (*q1)[i] = (*q0)[i];
  }
}

// Along `motions` seeded random motions q0 -> q1 (within the chain's limits), sampled at
// t = k / 64: the largest |p(t_k+1) - p(t_k)| / ((t_k+1 - t_k) DisplacementBound) over every
// point. The bound holds iff this is <= 1 (the motion is linear in t, so the bound per unit
// of t is uniform along it).
double WorstBoundRatio(const CollisionChecker& checker, CollisionChecker::Context* ctx,
                       const Eigen::VectorXd& q_stationary, const std::vector<MovingPoints>& bodies,
                       std::uint64_t seed, int motions, std::string* worst_what) {
  const ik::KinematicChain& arm = checker.chain();
  test::Rng rng(seed);
  constexpr int kSteps = 64;
  double worst = 0.0;
  std::vector<Eigen::Isometry3d> Xa, Xb;
  auto fk = [&](const Eigen::VectorXd& q_arm, std::vector<Eigen::Isometry3d>* X) {
    ChainFk(checker, q_stationary, q_arm, X);
  };
  // Bodies the chain does not move cannot break the bound: leave them out.
  fk(arm.lower_limits(), &Xa);
  fk(arm.upper_limits(), &Xb);
  std::vector<const MovingPoints*> moving;
  for (const auto& body : bodies) {
    if (!Xa[body.link].isApprox(Xb[body.link], 1e-12)) moving.push_back(&body);
  }
  EXPECT_FALSE(moving.empty());
  for (int s = 0; s < motions; ++s) {
    Eigen::VectorXd q0, q1;
    RandomMotion(arm, s, &rng, &q0, &q1);
    const double bound = checker.DisplacementBound(q0, q1, ctx);
    if (bound == 0.0) continue;  // nothing moved
    fk(q0, &Xa);
    for (int k = 1; k <= kSteps; ++k) {
      fk(q0 + (static_cast<double>(k) / kSteps) * (q1 - q0), &Xb);
      for (const MovingPoints* body : moving) {
        for (const auto& p : body->p_L) {
          const double ratio = (Xb[body->link] * p - Xa[body->link] * p).norm() / (bound / kSteps);
          if (ratio > worst) {
            worst = ratio;
            *worst_what = body->what;
          }
        }
      }
      std::swap(Xa, Xb);
    }
  }
  return worst;
}

// A robot whose meshes sit off their link origins, rotated and scaled, two meshes on a link, a
// prismatic joint in the chain and one below it (a finger) outside it; written with its STL
// files into a temporary directory.
std::string WriteOffsetRobot() {
  const std::string dir = ::testing::TempDir() + "/offset_robot";
  std::filesystem::create_directories(dir);
  bench::WriteStl(BoxMesh({0.06, 0.04, 0.03}), dir + "/box.stl");
  bench::WriteStl(BoxMesh({0.05, 0.03, 0.02}, {0.04, 0.03, -0.02}), dir + "/offcentre.stl");
  const std::string limit = "effort='1' velocity='1'/>";
  const std::string urdf =
      "<robot name='offset_robot'>"
      "<link name='base'><collision><geometry><mesh filename='box.stl'/></geometry></collision>"
      "</link>"
      "<joint name='j1' type='revolute'><parent link='base'/><child link='l1'/>"
      "<origin xyz='0 0 0.3'/><axis xyz='0 0 1'/><limit lower='-2' upper='2' " +
      limit +
      "</joint>"
      "<link name='l1'>"
      "<collision><origin xyz='0.15 0.05 -0.02' rpy='0.3 0 0.5'/>"
      "<geometry><mesh filename='box.stl' scale='1 2 0.5'/></geometry></collision>"
      "<collision><origin xyz='0 -0.1 0.08' rpy='0 0.7 0'/>"
      "<geometry><mesh filename='offcentre.stl' scale='0.5 0.5 3'/></geometry></collision>"
      "</link>"
      "<joint name='j2' type='prismatic'><parent link='l1'/><child link='l2'/>"
      "<origin xyz='0.25 0 0' rpy='0 0 0.4'/><axis xyz='1 0 0'/>"
      "<limit lower='-0.1' upper='0.3' " +
      limit +
      "</joint>"
      "<link name='l2'><collision><origin xyz='0.05 0 0'/>"
      "<geometry><mesh filename='box.stl' scale='2 1 1'/></geometry></collision></link>"
      "<joint name='j3' type='revolute'><parent link='l2'/><child link='wrist'/>"
      "<origin xyz='0.1 0.05 0' rpy='1.2 0 0'/><axis xyz='0 1 0'/>"
      "<limit lower='-2.5' upper='2.5' " +
      limit +
      "</joint>"
      "<link name='wrist'><collision><origin xyz='0.04 0 0.02' rpy='0 0 1'/>"
      "<geometry><mesh filename='offcentre.stl'/></geometry></collision></link>"
      "<joint name='j4' type='revolute'><parent link='wrist'/><child link='hand'/>"
      "<origin xyz='0.08 0 0'/><axis xyz='1 0 0'/><limit lower='-3' upper='3' " +
      limit +
      "</joint>"
      "<link name='hand'><collision><origin xyz='0.03 0 0' rpy='0.5 0.5 0'/>"
      "<geometry><mesh filename='box.stl' scale='0.5 1.5 1'/></geometry></collision></link>"
      "<joint name='tool_joint' type='fixed'><parent link='hand'/><child link='tool'/>"
      "<origin xyz='0.1 0 0'/></joint><link name='tool'/>"
      "<joint name='finger_joint' type='prismatic'><parent link='hand'/><child link='finger'/>"
      "<origin xyz='0.05 0.02 0'/><axis xyz='0 1 0'/>"
      "<limit lower='-0.05' upper='0.05' " +
      limit +
      "</joint>"
      "<link name='finger'><collision><origin xyz='0.02 0 0'/>"
      "<geometry><mesh filename='box.stl' scale='0.5 0.5 0.5'/></geometry></collision></link>"
      "</robot>";
  std::ofstream(dir + "/offset_robot.urdf") << urdf;
  return dir + "/offset_robot.urdf";
}

// The two bound tests' robot: the offset robot (padded 5 mm, l1 20 mm, the wrist 15 mm) holding
// a ball 0.4 m from its wrist and a tilted tray in its hand, the finger (outside the chain) at
// 0.045 m; the checker over it with no ACM, and the ball's and the tray's padded points.
struct OffsetRobotHolding {
  OffsetRobotHolding() {
    o.root_link = "base";
    o.tip_link = "tool";
    o.default_padding_m = 0.005;
    o.link_padding_m = {{"l1", 0.02}, {"wrist", 0.015}};
    X_LO.translation() << 0.4, 0.0, 0.0;
    world.AddSphere("ball", 0.03, Eigen::Isometry3d::Identity());
    world.Attach("ball", "wrist", X_LO, {});
    X_HB.linear() = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
    X_HB.translation() << 0.12, -0.1, 0.05;
    world.AddBox("tray", {0.2, 0.1, 0.02}, Eigen::Isometry3d::Identity());
    world.Attach("tray", "hand", X_HB, {});
    checker = std::make_unique<CollisionChecker>(model, geometry, AllowedCollisionMatrix(), &world, o);
    q_stationary[model.joint(model.joint_index("finger_joint")).q_index] = 0.045;
    checker->SetStationaryConfiguration(q_stationary);
  }
  std::vector<MovingPoints> HeldPoints() const {
    return {SpherePoints("ball", model.link_index("wrist"), X_LO, 0.03, 0.015),
            BoxPoints("tray", model.link_index("hand"), X_HB, {0.2, 0.1, 0.02}, 0.005)};
  }
  const ik::RobotModel model = ik::RobotModel::FromUrdfFile(WriteOffsetRobot());
  const std::shared_ptr<const RobotGeometry> geometry =
      std::make_shared<const RobotGeometry>(RobotGeometry::Load(model));
  CheckerOptions o;
  World world;
  Eigen::Isometry3d X_LO = Eigen::Isometry3d::Identity();  ///< the ball in the wrist's frame
  Eigen::Isometry3d X_HB = Eigen::Isometry3d::Identity();  ///< the tray in the hand's frame
  std::unique_ptr<CollisionChecker> checker;
  Eigen::VectorXd q_stationary = model.home_configuration();
};

TEST(DisplacementBoundTest, HoldsForEveryPointOfOffsetScaledPaddedBodiesAndHeldObjects) {
  const OffsetRobotHolding held;
  const ik::RobotModel& model = held.model;
  ASSERT_EQ(held.geometry->bodies().size(), 7u);  // base, l1 (two meshes), l2, wrist, hand, finger
  const CollisionChecker& checker = *held.checker;
  const Eigen::VectorXd& q_stationary = held.q_stationary;
  auto ctx = checker.MakeContext();

  std::vector<MovingPoints> bodies = RobotPoints(model, held.o);
  for (MovingPoints& h : held.HeldPoints()) bodies.push_back(std::move(h));
  std::string worst_what;
  const double worst = WorstBoundRatio(checker, &ctx, q_stationary, bodies, 5, 200, &worst_what);
  EXPECT_LE(worst, 1.0 + 1e-9) << worst_what;
  EXPECT_GT(worst, 0.3) << worst_what;  // the bound is not vacuous
  RecordProperty("worst_ratio", std::to_string(worst));

  // CheckMotion takes exactly the states the bound asks for (an empty world never collides:
  // the first state's clearance, +infinity, proves all the others free).
  test::Rng rng(6);
  const auto& arm = checker.chain();
  for (int s = 0; s < 20; ++s) {
    const Eigen::VectorXd q0 = rng.Within(arm.lower_limits(), arm.upper_limits());
    const Eigen::VectorXd q1 = rng.Within(arm.lower_limits(), arm.upper_limits());
    const double bound = checker.DisplacementBound(q0, q1, &ctx);
    const MotionResult m = checker.CheckMotion(q0, q1, 0.01, &ctx, CheckScope::kWorld);
    EXPECT_TRUE(m.valid);
    EXPECT_EQ(m.steps, static_cast<int>(std::ceil(bound / 0.01)));
    EXPECT_EQ(m.checks, 1);
    EXPECT_EQ(m.checks + m.proven_free, m.steps + 1);
  }
}

// MotionStepBound (conservative advancement's local rates) against the points themselves: along
// `motions` seeded random motions (every joint, one joint alone, or a random subset moving), at
// seeded t and for steps d from 0.1 % to the rest of the motion, sampled at 8 sub-steps s <= d,
// the largest |p(t + s) - p(t)| / MotionStepBound(t, s) over every point of every moving body
// (bodies[k] is checker body body_of[k]). The bound holds iff this is <= 1. *mean_share: the
// mean of MotionStepBound / (the body's share of DisplacementBound), how much the local bound
// saves (1: nothing).
double WorstStepBoundRatio(const CollisionChecker& checker, CollisionChecker::Context* ctx,
                           const Eigen::VectorXd& q_stationary, const std::vector<MovingPoints>& bodies,
                           const std::vector<int>& body_of, std::uint64_t seed, int motions,
                           std::string* worst_what, double* mean_share, long* samples) {
  const ik::KinematicChain& arm = checker.chain();
  test::Rng rng(seed);
  double worst = 0.0, share_sum = 0.0;
  long shares = 0;
  *samples = 0;
  std::vector<Eigen::Isometry3d> Xa, Xb;
  auto fk = [&](const Eigen::VectorXd& q_arm, std::vector<Eigen::Isometry3d>* X) {
    ChainFk(checker, q_stationary, q_arm, X);
  };
  for (int s = 0; s < motions; ++s) {
    Eigen::VectorXd q0, q1;
    RandomMotion(arm, s, &rng, &q0, &q1);
    for (int trial = 0; trial < 4; ++trial) {
      const double t = rng.Uniform(0, 1);
      const double d = trial == 3 ? 1.0 - t : (1.0 - t) * std::pow(10.0, rng.Uniform(-3, 0));
      fk(q0 + t * (q1 - q0), &Xa);
      for (int k = 1; k <= 8; ++k) {
        const double step = d * k / 8.0;
        fk(q0 + (t + step) * (q1 - q0), &Xb);
        for (size_t b = 0; b < bodies.size(); ++b) {
          const double bound = checker.MotionStepBound(q0, q1, t, step, body_of[b], ctx);
          double moved = 0.0;
          for (const auto& p : bodies[b].p_L) {
            moved = std::max(moved, (Xb[bodies[b].link] * p - Xa[bodies[b].link] * p).norm());
          }
          ++*samples;
          if (bound == 0.0) {
            EXPECT_LE(moved, 1e-12) << bodies[b].what;
            continue;
          }
          if (moved / bound > worst) {
            worst = moved / bound;
            *worst_what = bodies[b].what;
          }
        }
      }
    }
  }
  // The local bound's saving: at t = 0 over the whole motion the old rate bounds (d = 1 is
  // beyond what the quadratic term helps), so compare a 1 % step's bound with 1 % of the rate.
  test::Rng rng2(seed + 1);
  for (int s = 0; s < motions; ++s) {
    const Eigen::VectorXd q0 = rng2.Within(arm.lower_limits(), arm.upper_limits());
    const Eigen::VectorXd q1 = rng2.Within(arm.lower_limits(), arm.upper_limits());
    for (size_t b = 0; b < bodies.size(); ++b) {
      const double old_share = checker.MotionStepBound(q0, q1, 0.5, 1e9, body_of[b], ctx) / 1e9;
      if (!(old_share > 0)) continue;
      share_sum += checker.MotionStepBound(q0, q1, 0.5, 0.01, body_of[b], ctx) / (0.01 * old_share);
      ++shares;
    }
  }
  *mean_share = shares ? share_sum / shares : 1.0;
  return worst;
}

TEST(MotionStepBoundTest, HoldsForEveryPointOfOffsetScaledPaddedBodiesAndHeldObjects) {
  const OffsetRobotHolding held;
  ASSERT_EQ(held.geometry->bodies().size(), 7u);
  const CollisionChecker& checker = *held.checker;
  const Eigen::VectorXd& q_stationary = held.q_stationary;
  auto ctx = checker.MakeContext();
  std::vector<MovingPoints> bodies = RobotPoints(held.model, held.o);
  std::vector<int> body_of;
  for (size_t k = 0; k < bodies.size(); ++k) {
    ASSERT_EQ(held.geometry->bodies()[k].link, bodies[k].link);  // RobotPoints is in body order
    body_of.push_back(static_cast<int>(k));
  }
  for (MovingPoints& h : held.HeldPoints()) bodies.push_back(std::move(h));
  for (const char* name : {"ball", "tray"}) {
    int found = -1;
    for (int i = 0; i < checker.num_bodies(ctx); ++i) {
      if (checker.body_name(i, ctx) == name) found = i;
    }
    ASSERT_GE(found, 0) << name;
    body_of.push_back(found);
  }
  std::string worst_what;
  double mean_share = 1.0;
  long samples = 0;
  const double worst = WorstStepBoundRatio(checker, &ctx, q_stationary, bodies, body_of, 11, 150,
                                           &worst_what, &mean_share, &samples);
  EXPECT_LE(worst, 1.0 + 1e-9) << worst_what;
  EXPECT_GT(worst, 0.3) << worst_what;  // not vacuous
  EXPECT_LT(mean_share, 1.0);           // the local bound is below the rate somewhere
  std::printf("%ld body steps: worst ratio %.4f (%s); a 1 %% step's bound is %.3f of the rate's\n",
              samples, worst, worst_what.c_str(), mean_share);
  EXPECT_THROW(checker.MotionStepBound(q_stationary.head(4), q_stationary.head(4), -0.1, 0.1, 1, &ctx),
               std::invalid_argument);
  EXPECT_THROW(checker.MotionStepBound(Eigen::VectorXd::Zero(4), Eigen::VectorXd::Zero(4), 0.1, 0.1, 99, &ctx),
               std::invalid_argument);
}

TEST(DisplacementBoundTest, PrismaticTravelCountsAtTheMotionsEndsAndStationaryValue) {
  const ik::RobotModel model = ik::RobotModel::FromUrdfFile(WriteOffsetRobot());
  const auto geometry = std::make_shared<const RobotGeometry>(RobotGeometry::Load(model));
  CheckerOptions o;
  o.root_link = "base";
  o.tip_link = "tool";
  CollisionChecker checker(model, geometry, AllowedCollisionMatrix(), nullptr, o);
  auto ctx = checker.MakeContext();
  Eigen::VectorXd q0 = Eigen::VectorXd::Zero(4), q1 = q0;
  // Only the prismatic joint moves: every point moves by |dd| exactly.
  q1[1] = 0.25;
  EXPECT_DOUBLE_EQ(checker.DisplacementBound(q0, q1, &ctx), 0.25);
  // j1 turns; the bound grows with the prismatic extension beyond j1 (by at least the
  // extension: everything past j2 is that much farther from j1's axis).
  q1 = q0;
  q1[0] = 1.0;
  const double retracted = checker.DisplacementBound(q0, q1, &ctx);
  q0[1] = q1[1] = 0.3;
  EXPECT_GE(checker.DisplacementBound(q0, q1, &ctx), retracted + 0.3 - 1e-12);
  // The finger's stationary travel, outside the chain, counts too.
  q0 = q1 = Eigen::VectorXd::Zero(4);
  q1[3] = 1.0;  // j4 turns the hand and the finger
  const double closed = checker.DisplacementBound(q0, q1, &ctx);
  Eigen::VectorXd q_stationary = model.home_configuration();
  q_stationary[model.joint(model.joint_index("finger_joint")).q_index] = -0.05;
  checker.SetStationaryConfiguration(q_stationary);
  EXPECT_GE(checker.DisplacementBound(q0, q1, &ctx), closed + 0.05 - 1e-12);
  EXPECT_THROW(checker.DisplacementBound(q0, Eigen::VectorXd::Zero(3), &ctx),
               std::invalid_argument);
}

// The case for the two bounds below: Shelly (padded 10 mm, the wrist 30 mm, the forearm
// 20 mm) holding a ball of 4 cm 0.40 m from the wrist (the old bound was 2.27x too small); the
// checker (checker_) with the shipped ACM and its options (o_); the ball's padded points.
class ShellyHoldingABallTest : public CheckerTest {
 protected:
  ShellyHoldingABallTest() {
    o_.default_padding_m = 0.01;
    o_.link_padding_m = {{"rightWrist2_link", 0.03}, {"rightForeArm_link", 0.02}};
    X_LO_.translation() << 0.40, 0.0, 0.0;
    world_.AddSphere("ball", 0.04, Eigen::Isometry3d::Identity());
    world_.Attach("ball", "rightWrist2_link", X_LO_, {});
    checker_ = std::make_unique<const CollisionChecker>(
        model_, geometry_, AllowedCollisionMatrix::Load(test::ShippedAcmPath(), &model_), &world_, o_);
  }
  MovingPoints BallPoints() const {
    return SpherePoints("ball", model_.link_index("rightWrist2_link"), X_LO_, 0.04, 0.03);
  }
  CheckerOptions o_;
  Eigen::Isometry3d X_LO_ = Eigen::Isometry3d::Identity();
  std::unique_ptr<const CollisionChecker> checker_;
};

TEST_F(ShellyHoldingABallTest, DisplacementBoundHoldsForEveryVertexOfShellyHoldingABall) {
  const CollisionChecker& checker = *checker_;
  auto ctx = checker.MakeContext();
  std::vector<MovingPoints> bodies = RobotPoints(model_, o_);
  bodies.push_back(BallPoints());
  std::string worst_what;
  const double worst =
      WorstBoundRatio(checker, &ctx, model_.home_configuration(), bodies, 4, 40, &worst_what);
  EXPECT_LE(worst, 1.0 + 1e-9) << worst_what;
  EXPECT_GT(worst, 0.3) << worst_what;
  RecordProperty("worst_ratio", std::to_string(worst));
}
TEST_F(ShellyHoldingABallTest, MotionStepBoundHoldsForEveryVertexOfShellyHoldingABall) {
  const CollisionChecker& checker = *checker_;
  auto ctx = checker.MakeContext();
  std::vector<MovingPoints> bodies = RobotPoints(model_, o_);
  std::vector<int> body_of;
  for (size_t k = 0; k < bodies.size(); ++k) {
    ASSERT_EQ(geometry_->bodies()[k].link, bodies[k].link);
    body_of.push_back(static_cast<int>(k));
  }
  bodies.push_back(BallPoints());
  int ball = -1;
  for (int i = 0; i < checker.num_bodies(ctx); ++i) {
    if (checker.body_name(i, ctx) == "ball") ball = i;
  }
  ASSERT_GE(ball, 0);
  body_of.push_back(ball);
  std::string worst_what;
  double mean_share = 1.0;
  long samples = 0;
  const double worst = WorstStepBoundRatio(checker, &ctx, model_.home_configuration(), bodies,
                                           body_of, 12, 40, &worst_what, &mean_share, &samples);
  EXPECT_LE(worst, 1.0 + 1e-9) << worst_what;
  EXPECT_GT(worst, 0.3) << worst_what;
  EXPECT_LT(mean_share, 0.9);
  std::printf("%ld body steps: worst ratio %.4f (%s); a 1 %% step's bound is %.3f of the rate's\n",
              samples, worst, worst_what.c_str(), mean_share);
}

TEST_F(CheckerTest, AHeldObjectIsPaddedAsItsLink) {
  Eigen::Isometry3d X_LO = Eigen::Isometry3d::Identity();
  X_LO.translation() << 0.40, 0.0, 0.0;
  world_.AddSphere("ball", 0.04, Eigen::Isometry3d::Identity());
  world_.Attach("ball", "rightWrist2_link", X_LO, {});
  const AllowedCollisionMatrix acm = AllowedCollisionMatrix::Load(test::ShippedAcmPath(), &model_);
  const CollisionChecker plain(model_, geometry_, acm, &world_);
  auto ctx = plain.MakeContext();
  const int ball = static_cast<int>(geometry_->bodies().size());
  plain.Check(plain.chain().home(), &ctx);
  ASSERT_EQ(plain.body_name(ball, ctx), "ball");
  Eigen::Isometry3d X_WP = Eigen::Isometry3d::Identity();  // a post 6 cm beyond the ball
  X_WP.translation() = ctx.BodyPose(ball).translation() + Eigen::Vector3d(0.15, 0.0, 0.0);
  world_.AddSphere("post", 0.05, X_WP);
  plain.Check(plain.chain().home(), &ctx);
  EXPECT_NEAR(plain.PairDistance(ball, ball + 1, &ctx), 0.06, 1e-6);
  CheckerOptions o;
  o.link_padding_m["rightWrist2_link"] = 0.025;
  const CollisionChecker padded(model_, geometry_, acm, &world_, o);
  auto ctx2 = padded.MakeContext();
  padded.Check(padded.chain().home(), &ctx2);
  EXPECT_NEAR(padded.PairDistance(ball, ball + 1, &ctx2), 0.035, 1e-6);
  EXPECT_FALSE(padded.PairInCollision(ball, ball + 1, &ctx2));
  o.link_padding_m["rightWrist2_link"] = 0.07;
  const CollisionChecker more(model_, geometry_, acm, &world_, o);
  auto ctx3 = more.MakeContext();
  more.Check(more.chain().home(), &ctx3);
  EXPECT_TRUE(more.PairInCollision(ball, ball + 1, &ctx3));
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

// With nothing to check (a chain that moves nothing, or an ACM that allows every pair), the
// CLI crashed in body_name(-1) (vector::_M_range_check). Now: free, distance +inf, the bodies
// kNoBody named "(none)", and any other index out of range is a CollisionError.
TEST_F(CheckerTest, NothingToCheckIsFreeAtInfiniteDistance) {
  const AllowedCollisionMatrix shipped = AllowedCollisionMatrix::Load(test::ShippedAcmPath(), &model_);
  AllowedCollisionMatrix everything;
  for (int a = 0; a < model_.num_links(); ++a) {
    for (int b = a + 1; b < model_.num_links(); ++b)
      everything.Allow(model_.link(a).name, model_.link(b).name, AllowedReason::kUser, "test");
  }
  struct Case {
    std::string root, tip;
    const AllowedCollisionMatrix* acm;
  };
  for (const Case& c : {Case{"base_link", "base_link", &shipped},
                        Case{"base_link", "chest_screen", &shipped},
                        Case{"rightElbow_link", "rightElbow_link", &shipped},
                        Case{"base_link", "grabPositionHandR", &everything}}) {
    SCOPED_TRACE(c.root + " -> " + c.tip);
    CheckerOptions o;
    o.root_link = c.root;
    o.tip_link = c.tip;
    const CollisionChecker checker(model_, geometry_, *c.acm, &world_, o);
    auto ctx = checker.MakeContext();
    const Eigen::VectorXd q = checker.chain().home();
    const CollisionResult r = checker.Check(q, &ctx);
    EXPECT_FALSE(r.in_collision);
    EXPECT_EQ(r.narrowphase_checks, 0);
    EXPECT_FALSE(checker.CheckExhaustive(q, &ctx).in_collision);
    const DistanceResult d = checker.Distance(q, &ctx);
    EXPECT_EQ(d.distance_m, std::numeric_limits<double>::infinity());
    EXPECT_EQ(d.body_a, kNoBody);
    EXPECT_EQ(d.body_b, kNoBody);
    EXPECT_EQ(checker.body_name(d.body_a, ctx), "(none)");
    EXPECT_TRUE(checker.CheckMotion(q, q, 0.01, &ctx).valid);
    try {
      checker.body_name(checker.num_bodies(ctx), ctx);
      ADD_FAILURE();
    } catch (const CollisionError& e) {
      EXPECT_NE(std::string(e.what()).find("out of range"), std::string::npos) << e.what();
    }
  }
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
