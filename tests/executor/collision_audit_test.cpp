// The dense collision audit against brute force (the exhaustive check at 10 001 states along
// the motion) on known cases: a sweep through a box, one beside it, a graze 1 mm deep and a
// near miss 0.5 mm off; allowed contacts; its displacement bound against every mesh vertex.
#include "shelly/executor/collision_audit.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <memory>

#include "random.h"
#include "shelly/collision/allowed_collision_matrix.h"
#include "shelly/collision/geometry.h"
#include "shelly_paths.h"

namespace shelly::executor {
namespace {

constexpr int kBruteStates = 10000;

struct Brute {
  long long colliding = 0;
  double first_s = -1;  // fraction of the motion
};

class CollisionAuditTest : public ::testing::Test {
 protected:
  ik::RobotModel model_ = ik::RobotModel::FromUrdfFile(SHELLY_URDF);
  std::shared_ptr<const collision::RobotGeometry> geometry_ =
      std::make_shared<const collision::RobotGeometry>(collision::RobotGeometry::Load(model_));
  collision::AllowedCollisionMatrix acm_ =
      collision::AllowedCollisionMatrix::Load(test::ShippedAcmPath(), &model_);
  collision::World world_;
  ik::KinematicChain chain_{model_, "base_link", "grabPositionHandR"};

  // Whole configurations: home with the arm at `arm`.
  Eigen::VectorXd Whole(const Eigen::VectorXd& arm) const {
    Eigen::VectorXd q = model_.home_configuration();
    for (int i = 0; i < chain_.num_joints(); ++i) {
      q[model_.joint(model_.joint_index(chain_.joint_names()[i])).q_index] = arm[i];
    }
    return q;
  }
  Eigen::VectorXd ArmA() const {
    Eigen::VectorXd q(7);
    q << -0.9, -0.5, 0.3, 1.0, 0.2, 0.3, 0.2;
    return q;
  }
  Eigen::VectorXd ArmB() const {
    Eigen::VectorXd q = ArmA();
    q[0] += 0.6;
    q[3] -= 0.3;
    return q;
  }
  Eigen::Vector3d HandAt(double s) const {
    std::vector<Eigen::Isometry3d> X;
    model_.ForwardKinematicsAllLinks(Whole(ArmA() + s * (ArmB() - ArmA())), &X);
    return X[model_.link_index("grabPositionHandR")].translation();
  }
  // Brute force: the exhaustive check of a plain checker at kBruteStates + 1 states.
  Brute BruteForce() const {
    collision::CollisionChecker checker(model_, geometry_, acm_, &world_);
    auto ctx = checker.MakeContext();
    Brute b;
    for (int k = 0; k <= kBruteStates; ++k) {
      const double s = static_cast<double>(k) / kBruteStates;
      if (checker.CheckExhaustive(ArmA() + s * (ArmB() - ArmA()), &ctx).in_collision) {
        ++b.colliding;
        if (b.first_s < 0) b.first_s = s;
      }
    }
    return b;
  }
  CollisionAuditReport Audit(std::vector<AllowedContact> allowed = {}) const {
    CollisionAuditOptions o;
    o.allowed = std::move(allowed);
    CollisionAudit audit(model_, geometry_, acm_, &world_, o);
    audit.AddState(1.0, Whole(ArmA()));
    audit.AddState(3.0, Whole(ArmB()));
    return audit.report();
  }
  // The audit's states over the motion, to compare fractions with brute force.
  long long AuditStates() const {
    CollisionAudit audit(model_, geometry_, acm_, &world_);
    return static_cast<long long>(
        std::ceil(audit.DisplacementBound(Whole(ArmA()), Whole(ArmB())) / 0.001));
  }
  // Closest approach of the motion to the object `name` (brute force): distance and the
  // direction from the object to the robot there.
  std::pair<double, Eigen::Vector3d> Closest(const std::string& name) const {
    collision::CollisionChecker checker(model_, geometry_, acm_, &world_);
    auto ctx = checker.MakeContext();
    double best = 1e9;
    Eigen::Vector3d dir = Eigen::Vector3d::Zero();
    for (int k = 0; k <= kBruteStates; ++k) {
      const double s = static_cast<double>(k) / kBruteStates;
      const auto d =
          checker.Distance(ArmA() + s * (ArmB() - ArmA()), &ctx, collision::CheckScope::kWorld);
      if (d.distance_m < best) {
        best = d.distance_m;
        const bool a_is_object = checker.body_name(d.body_a, ctx) == name;
        dir = a_is_object ? (d.p_b_W - d.p_a_W) : (d.p_a_W - d.p_b_W);
      }
    }
    return {best, dir.normalized()};
  }
};

TEST_F(CollisionAuditTest, FreeMotionInAnEmptyWorldPassesAndIsDense) {
  ASSERT_EQ(BruteForce().colliding, 0);
  const auto r = Audit();
  EXPECT_EQ(r.colliding, 0);
  EXPECT_EQ(r.first_time_s, -1);
  EXPECT_EQ(r.segments, 1);
  EXPECT_EQ(r.states, 1 + AuditStates());
  EXPECT_LE(r.max_bound_per_step_m, 0.001);
  EXPECT_GT(r.states, 100);  // the hand sweeps tens of centimetres
}

TEST_F(CollisionAuditTest, SweepThroughABoxCollidesAsBruteForceSays) {
  world_.AddBox("box", Eigen::Vector3d(0.04, 0.04, 0.04),
                Eigen::Isometry3d(Eigen::Translation3d(HandAt(0.5))));
  const Brute b = BruteForce();
  ASSERT_GT(b.colliding, 0);
  const auto r = Audit();
  EXPECT_GT(r.colliding, 0);
  ASSERT_FALSE(r.bodies.empty());
  EXPECT_NE(r.bodies[0].find("box"), std::string::npos) << r.bodies[0];
  // Same part of the motion: first time within two audit steps, fraction within 2 %.
  const double step_s = 2.0 / static_cast<double>(AuditStates());
  EXPECT_NEAR(r.first_time_s, 1.0 + 2.0 * b.first_s, 2 * step_s);
  EXPECT_NEAR(static_cast<double>(r.colliding) / r.states,
              static_cast<double>(b.colliding) / (kBruteStates + 1), 0.02);
}

TEST_F(CollisionAuditTest, BoxBesideThePathIsFree) {
  world_.AddBox("box", Eigen::Vector3d(0.04, 0.04, 0.04),
                Eigen::Isometry3d(Eigen::Translation3d(HandAt(0.5) + Eigen::Vector3d(0, 0, 0.25))));
  ASSERT_EQ(BruteForce().colliding, 0);
  EXPECT_EQ(Audit().colliding, 0);
}

TEST_F(CollisionAuditTest, GrazeOneMillimetreDeepIsFoundAndHalfAMillimetreOffIsNot) {
  const Eigen::Vector3d p0 = HandAt(0.5) + Eigen::Vector3d(0, 0, 0.25);  // free: see above
  world_.AddBox("box", Eigen::Vector3d(0.04, 0.04, 0.04),
                Eigen::Isometry3d(Eigen::Translation3d(p0)));
  const auto [d, dir] = Closest("box");
  ASSERT_GT(d, 0.01);
  // 1 mm into the swept volume at the closest approach.
  world_.SetPose("box", Eigen::Isometry3d(Eigen::Translation3d(p0 + (d + 0.001) * dir)));
  const Brute deep = BruteForce();
  ASSERT_GT(deep.colliding, 0);
  const auto r_deep = Audit();
  EXPECT_GT(r_deep.colliding, 0);
  // 0.5 mm short of it.
  world_.SetPose("box", Eigen::Isometry3d(Eigen::Translation3d(p0 + (d - 0.0005) * dir)));
  ASSERT_EQ(BruteForce().colliding, 0);
  EXPECT_EQ(Audit().colliding, 0);
}

TEST_F(CollisionAuditTest, AllowedContactsAreNotCountedOthersAre) {
  world_.AddBox("handle", Eigen::Vector3d(0.04, 0.04, 0.04),
                Eigen::Isometry3d(Eigen::Translation3d(HandAt(0.5))));
  const auto all = Audit();
  ASSERT_GT(all.colliding, 0);
  // Allowing every link against the box makes the motion free; allowing only the fingers
  // leaves the states where other links touch it.
  std::vector<AllowedContact> allowed;
  for (const auto& b : geometry_->bodies()) {
    allowed.push_back({model_.link(b.link).name, "handle"});
  }
  EXPECT_EQ(Audit(allowed).colliding, 0);
  const auto fingers_only =
      Audit({{"rightFinger1_link", "handle"}, {"rightFinger2_link", "handle"}});
  EXPECT_GT(fingers_only.colliding, 0);
  EXPECT_LE(fingers_only.colliding, all.colliding);
  EXPECT_THROW(Audit({{"no_such_body", "handle"}}), std::invalid_argument);
}

TEST_F(CollisionAuditTest, AnAllowedContactDeeperThanItsDepthCounts) {
  // A 40 mm cube around the hand: the links pass through it centimetres deep.
  world_.AddBox("handle", Eigen::Vector3d(0.04, 0.04, 0.04),
                Eigen::Isometry3d(Eigen::Translation3d(HandAt(0.5))));
  const auto all = Audit();
  ASSERT_GT(all.colliding, 0);
  auto allow = [&](double depth_m) {
    std::vector<AllowedContact> allowed;
    for (const auto& b : geometry_->bodies()) allowed.push_back({model_.link(b.link).name, "handle", depth_m});
    return Audit(allowed).colliding;
  };
  EXPECT_EQ(allow(std::numeric_limits<double>::infinity()), 0);  // the default: any depth
  EXPECT_EQ(allow(1.0), 0);                                      // deeper than anything here
  // Resting (0.5 mm): the states where a link is pressed deeper count again, and no state
  // counts that the audit without any allowance did not.
  const long long resting = allow(kRestingDepthM);
  EXPECT_GT(resting, 0);
  EXPECT_LE(resting, all.colliding);
  EXPECT_THROW(allow(-0.001), std::invalid_argument);
  EXPECT_THROW(allow(std::numeric_limits<double>::quiet_NaN()), std::invalid_argument);
}

TEST_F(CollisionAuditTest, FingerAndHeadMotionsAreAudited) {
  // Fingers closing from 0 with the arm still: checked, and the bound counts their travel.
  CollisionAudit audit(model_, geometry_, acm_, &world_);
  Eigen::VectorXd q0 = Whole(ArmA()), q1 = q0;
  q1[model_.joint(model_.joint_index("rightFinger1")).q_index] = 0.15;
  q1[model_.joint(model_.joint_index("head_yaw_joint")).q_index] += 0.2;
  EXPECT_GT(audit.DisplacementBound(q0, q1), 0.0);
  audit.AddState(0, q0);
  audit.AddState(1, q1);
  EXPECT_GT(audit.report().states, 2);
  EXPECT_THROW(audit.AddState(0.5, q1), std::invalid_argument);  // time going back
  EXPECT_THROW(audit.AddState(2, Eigen::VectorXd::Zero(3)), std::invalid_argument);
}

// An object attached to a link between two states moves with it from then on and may touch
// the links it names; a link it does not name is a collision.
TEST_F(CollisionAuditTest, AttachedObjectsMoveWithTheHandAndTouchOnlyTheirLinks) {
  std::vector<Eigen::Isometry3d> X;
  model_.ForwardKinematicsAllLinks(Whole(ArmA()), &X);
  const Eigen::Isometry3d X_WG = X[model_.link_index("grasp_frame")];
  // A ball 0.5 m below the hand: free until attached.
  world_.AddSphere(
      "ball", 0.01,
      Eigen::Isometry3d(Eigen::Translation3d(X_WG.translation() - Eigen::Vector3d(0, 0, 0.5))));
  CollisionAudit audit(model_, geometry_, acm_, &world_);
  audit.AddState(0, Whole(ArmA()));
  // Held at the grasp frame: a 4 cm ball in the fingers' 26 mm gap touches them.
  world_.Remove("ball");
  world_.AddSphere("ball", 0.02, Eigen::Isometry3d::Identity());
  world_.Attach("ball", "grasp_frame", Eigen::Isometry3d::Identity(),
                {"rightFinger1_link", "rightFinger2_link", "rightWrist2_link", "ThandMesh2_pre",
                 "hand_tag_plate"});
  audit.AddState(1, Whole(ArmB()));
  EXPECT_EQ(audit.report().colliding, 0) << audit.report().bodies[0];
  EXPECT_GT(audit.report().states, 100);
  // The same ball allowed to touch nothing but its own link: the fingers touch it.
  world_.Attach("ball", "grasp_frame", Eigen::Isometry3d::Identity(), {});
  audit.AddState(2, Whole(ArmA()));
  EXPECT_GT(audit.report().colliding, 0);
  ASSERT_FALSE(audit.report().bodies.empty());
  EXPECT_NE(audit.report().bodies[0].find("ball"), std::string::npos) << audit.report().bodies[0];
}

// The bound holds every mesh vertex's path length along seeded motions of the whole
// configuration (arm, fingers, head), measured with 400 sub-steps.
TEST_F(CollisionAuditTest, DisplacementBoundHoldsEveryVertex) {
  CollisionAudit audit(model_, geometry_, acm_, &world_);
  std::vector<std::pair<int, std::vector<Eigen::Vector3d>>> points;  // link, vertices in L
  for (int l = 0; l < model_.num_links(); ++l) {
    for (const auto& m : model_.link(l).collision_meshes) {
      const auto mesh = collision::LoadMesh(m.path, m.scale);
      std::vector<Eigen::Vector3d> v;
      for (const auto& p : mesh.vertices) v.push_back(m.X_LG * p);
      points.emplace_back(l, std::move(v));
    }
  }
  ASSERT_FALSE(points.empty());
  test::Rng rng(7);
  double worst = 0;
  for (int trial = 0; trial < 20; ++trial) {
    const Eigen::VectorXd q0 = rng.Within(model_.lower_limits(), model_.upper_limits());
    const Eigen::VectorXd q1 = rng.Within(model_.lower_limits(), model_.upper_limits());
    const double bound = audit.DisplacementBound(q0, q1);
    std::vector<Eigen::Isometry3d> X, X_prev;
    model_.ForwardKinematicsAllLinks(q0, &X_prev);
    double longest = 0;
    std::vector<std::vector<double>> length(points.size());
    for (size_t i = 0; i < points.size(); ++i) length[i].assign(points[i].second.size(), 0.0);
    for (int k = 1; k <= 400; ++k) {
      model_.ForwardKinematicsAllLinks(q0 + (k / 400.0) * (q1 - q0), &X);
      for (size_t i = 0; i < points.size(); ++i) {
        const int l = points[i].first;
        for (size_t v = 0; v < points[i].second.size(); ++v) {
          const Eigen::Vector3d& p = points[i].second[v];
          length[i][v] += (X[l] * p - X_prev[l] * p).norm();
          longest = std::max(longest, length[i][v]);
        }
      }
      X_prev = X;
    }
    EXPECT_LE(longest, bound) << "trial " << trial;
    worst = std::max(worst, longest / bound);
  }
  EXPECT_GT(worst, 0.2);  // the bound is not vacuous
}

}  // namespace
}  // namespace shelly::executor
