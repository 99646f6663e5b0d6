// The apart-proofs (CollisionChecker::ApartProofs, collision_checker.h) are proofs, checked here
// independently of the search that made them: the cells tile the joints' limit box; every
// cell's reach is an upper bound on how far the joint moves the body's mesh vertices (sampled
// against the mesh itself); and at every cell's centre, with the other chain joints anywhere,
// FCL's distance of the pair less its padding exceeds the cell's displacement bound plus the
// pre-check's 0.1 mm, so no configuration of the cell brings the pair within its padding. A
// pair the search refused does come within its padding where it stopped. Checkers that skip the
// proven pairs still answer as CheckExhaustive, also outside the limits; and a proof is searched
// once per content, then shared.
#include <fcl/geometry/bvh/BVH_model.h>
#include <fcl/math/bv/OBBRSS.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "random.h"
#include "shelly/collision/collision_checker.h"
#include "shelly_paths.h"

namespace shelly::collision {
namespace {

struct Robot {
  ik::RobotModel model = ik::RobotModel::FromUrdfFile(SHELLY_URDF);
  std::shared_ptr<const RobotGeometry> geometry =
      std::make_shared<const RobotGeometry>(RobotGeometry::Load(model));
  AllowedCollisionMatrix acm = AllowedCollisionMatrix::Load(test::ShippedAcmPath(), &model);
};

const Robot& Shelly() {
  static const Robot robot;
  return robot;
}

const ApartProof* Find(const std::vector<ApartProof>& proofs, const std::string& a,
                       const std::string& b) {
  for (const ApartProof& p : proofs) {
    if ((p.link_a == a && p.link_b == b) || (p.link_a == b && p.link_b == a)) return &p;
  }
  return nullptr;
}

// The body's mesh vertices in its link frame.
std::vector<Eigen::Vector3d> VerticesL(const RobotBody& body) {
  const auto& bvh = static_cast<const fcl::BVHModel<fcl::OBBRSSd>&>(body.geometry->geometry());
  std::vector<Eigen::Vector3d> v;
  for (int i = 0; i < bvh.num_vertices; ++i) v.push_back(body.X_LG * bvh.vertices[i]);
  return v;
}

// The chain configuration `q` with the proof's joints set to `values`.
Eigen::VectorXd WithJoints(const CollisionChecker& checker, const ApartProof& proof,
                           const std::vector<double>& values, Eigen::VectorXd q) {
  const auto& names = checker.chain().joint_names();
  for (size_t d = 0; d < proof.joints.size(); ++d) {
    const auto it = std::find(names.begin(), names.end(), proof.joints[d]);
    EXPECT_NE(it, names.end()) << proof.joints[d];
    q[it - names.begin()] = values[d];
  }
  return q;
}

TEST(ApartProofTest, ShoulderElbowIsProvenAndEveryCellOfEveryProofHoldsByFcl) {
  const Robot& r = Shelly();
  const CollisionChecker checker(r.model, r.geometry, r.acm, nullptr);
  const std::vector<ApartProof> proofs = checker.ApartProofs();
  const ApartProof* shoulder_elbow = Find(proofs, "rightShoulder2_link", "rightElbow_link");
  ASSERT_NE(shoulder_elbow, nullptr);
  EXPECT_TRUE(shoulder_elbow->proven) << shoulder_elbow->reason;
  EXPECT_EQ(shoulder_elbow->joints, (std::vector<std::string>{"rightElbow", "rightShoulder3"}));

  auto ctx = checker.MakeContext();
  test::Rng rng(91);
  const ik::KinematicChain& chain = checker.chain();
  int proven = 0;
  long cells = 0;
  for (const ApartProof& proof : proofs) {
    if (!proof.proven) continue;
    ++proven;
    const size_t k = proof.joints.size();
    ASSERT_GE(k, 2u);
    ASSERT_LE(k, 3u);
    for (size_t d = 0; d < k; ++d) {  // the box is the URDF's limits
      const ik::Joint& j = r.model.joint(r.model.joint_index(proof.joints[d]));
      EXPECT_EQ(proof.lower[d], j.lower);
      EXPECT_EQ(proof.upper[d], j.upper);
    }
    // The cells tile the box: inside it, their volumes sum to its volume, and no two overlap.
    double box = 1.0, sum = 0.0;
    for (size_t d = 0; d < k; ++d) box *= proof.upper[d] - proof.lower[d];
    for (const ApartProofCell& c : proof.cells) {
      double v = 1.0;
      for (size_t d = 0; d < k; ++d) {
        EXPECT_GE(c.center_rad[d] - c.half_width_rad[d], proof.lower[d] - 1e-12);
        EXPECT_LE(c.center_rad[d] + c.half_width_rad[d], proof.upper[d] + 1e-12);
        v *= 2 * c.half_width_rad[d];
      }
      sum += v;
    }
    EXPECT_NEAR(sum, box, 1e-9 * box) << proof.link_a << " / " << proof.link_b;
    int overlaps = 0;
    for (size_t a = 0; a < proof.cells.size(); ++a) {
      for (size_t b = a + 1; b < proof.cells.size(); ++b) {
        bool overlap = true;
        for (size_t d = 0; d < k && overlap; ++d) {
          const double gap = std::abs(proof.cells[a].center_rad[d] - proof.cells[b].center_rad[d]);
          overlap = gap < proof.cells[a].half_width_rad[d] + proof.cells[b].half_width_rad[d] - 1e-12;
        }
        overlaps += overlap;
      }
    }
    EXPECT_EQ(overlaps, 0) << proof.link_a << " / " << proof.link_b;

    // Each joint's reach bounds how far it moves the vertices of the body it moves, relative to
    // the other body (sampled: one joint turned by up to 0.05 rad, the others anywhere).
    const RobotBody& body_a = r.geometry->bodies()[proof.body_a];
    const RobotBody& body_b = r.geometry->bodies()[proof.body_b];
    const std::vector<Eigen::Vector3d> va = VerticesL(body_a), vb = VerticesL(body_b);
    std::vector<Eigen::Isometry3d> X0, X1;
    for (size_t d = 0; d < k; ++d) {
      double worst = 0.0;
      for (int s = 0; s < 200; ++s) {
        Eigen::VectorXd q_model = r.model.home_configuration();
        const Eigen::VectorXd q = rng.Within(chain.lower_limits(), chain.upper_limits());
        for (int i = 0; i < chain.num_joints(); ++i) q_model[chain.model_q_indices()[i]] = q[i];
        const int qi = r.model.joint(r.model.joint_index(proof.joints[d])).q_index;
        const double delta = rng.Uniform(-0.05, 0.05);
        r.model.ForwardKinematicsAllLinks(q_model, &X0);
        q_model[qi] += delta;
        r.model.ForwardKinematicsAllLinks(q_model, &X1);
        // The joint moves one body (the one below it) relative to the other: the displacement
        // of the moved body's vertices in the other body's link frame.
        const int jd = r.model.joint_index(proof.joints[d]);
        bool below_a = false;
        for (int l = body_a.link; r.model.link(l).parent_joint >= 0 && !below_a;
             l = r.model.joint(r.model.link(l).parent_joint).parent_link) {
          below_a = r.model.link(l).parent_joint == jd;
        }
        const RobotBody& moving = below_a ? body_a : body_b;
        const RobotBody& fixed = below_a ? body_b : body_a;
        const std::vector<Eigen::Vector3d>& vm = below_a ? va : vb;
        const Eigen::Isometry3d m_in_f0 = X0[fixed.link].inverse() * X0[moving.link];
        const Eigen::Isometry3d m_in_f1 = X1[fixed.link].inverse() * X1[moving.link];
        double moved = 0.0;
        for (const auto& v : vm) moved = std::max(moved, (m_in_f1 * v - m_in_f0 * v).norm());
        if (delta != 0) worst = std::max(worst, moved / std::abs(delta));
      }
      EXPECT_LE(worst, proof.reach_m[d]) << proof.link_a << " / " << proof.link_b << " joint "
                                         << proof.joints[d];
    }

    // Every cell: FCL's distance less the padding at its centre (the other chain joints
    // anywhere) exceeds its displacement bound plus 0.1 mm.
    for (const ApartProofCell& c : proof.cells) {
      double bound = 0.0;
      for (size_t d = 0; d < k; ++d) bound += c.half_width_rad[d] * proof.reach_m[d];
      EXPECT_NEAR(c.bound_m, bound, 1e-12);
      const Eigen::VectorXd q = WithJoints(
          checker, proof, c.center_rad, rng.Within(chain.lower_limits(), chain.upper_limits()));
      checker.CheckExhaustive(q, &ctx);
      const double d = checker.PairDistance(proof.body_a, proof.body_b, &ctx);
      ASSERT_GT(d, bound + 1e-4) << proof.link_a << " / " << proof.link_b << " cell at "
                                 << c.center_rad[0] << ", " << c.center_rad[1];
      ++cells;
    }
  }
  EXPECT_GE(proven, 1);
  std::printf("%d proven pairs, %ld cells checked\n", proven, cells);
}

TEST(ApartProofTest, APairTheSearchRefusesComesWithinItsPaddingWhereItStopped) {
  const Robot& r = Shelly();
  const CollisionChecker checker(r.model, r.geometry, r.acm, nullptr);
  const std::vector<ApartProof> proofs = checker.ApartProofs();
  const ApartProof* p = Find(proofs, "rightForeArm_link", "rightWrist2_link");
  ASSERT_NE(p, nullptr);
  EXPECT_FALSE(p->proven);
  ASSERT_EQ(p->failed_at_rad.size(), p->joints.size()) << p->reason;
  EXPECT_TRUE(p->cells.empty());
  auto ctx = checker.MakeContext();
  const Eigen::VectorXd q = WithJoints(checker, *p, p->failed_at_rad, checker.chain().home());
  checker.CheckExhaustive(q, &ctx);
  EXPECT_LE(checker.PairDistance(p->body_a, p->body_b, &ctx), 1e-4) << p->reason;
  int refused = 0;
  for (const ApartProof& proof : proofs) refused += !proof.proven;
  EXPECT_GE(refused, 1);
}

// A proven pair is skipped only while its joints are within their limits: beyond them (the
// elbow up to 0.3 rad past either limit) Check and CheckMotion still give CheckExhaustive's and
// the dense walk's answers.
TEST(ApartProofTest, CheckAndCheckMotionStayExhaustiveInsideAndOutsideTheLimits) {
  const Robot& r = Shelly();
  const CollisionChecker checker(r.model, r.geometry, r.acm, nullptr);
  ASSERT_TRUE(Find(checker.ApartProofs(), "rightShoulder2_link", "rightElbow_link")->proven);
  auto ctx = checker.MakeContext();
  auto ref = checker.MakeContext();
  const ik::KinematicChain& chain = checker.chain();
  Eigen::VectorXd lo = chain.lower_limits(), hi = chain.upper_limits();
  const int elbow = 3;  // rightElbow in the chain
  ASSERT_EQ(chain.joint_names()[elbow], "rightElbow");
  lo[elbow] -= 0.3;
  hi[elbow] += 0.3;
  test::Rng rng(7);
  int colliding = 0, outside = 0, differs = 0;
  for (int s = 0; s < 4000; ++s) {
    const Eigen::VectorXd q = rng.Within(lo, hi);
    outside += q[elbow] < chain.lower_limits()[elbow] || q[elbow] > chain.upper_limits()[elbow];
    const CollisionResult a = checker.Check(q, &ctx);
    const CollisionResult b = checker.CheckExhaustive(q, &ref);
    differs += a.in_collision != b.in_collision;
    colliding += b.in_collision;
  }
  EXPECT_EQ(differs, 0);
  EXPECT_GT(outside, 300);
  EXPECT_GT(colliding, 0);
  int motions = 0, motion_differs = 0;
  for (int s = 0; s < 150; ++s) {
    const Eigen::VectorXd q0 = rng.Within(lo, hi);
    const Eigen::VectorXd q1 = q0 + 0.2 * (rng.Within(lo, hi) - q0);
    const MotionResult m = checker.CheckMotion(q0, q1, 0.01, &ctx);
    // The dense walk: every state k / n by CheckExhaustive.
    double t_first = -1;
    for (int k = 0; k <= m.steps && t_first < 0; ++k) {
      const double t = static_cast<double>(k) / m.steps;
      if (checker.CheckExhaustive(q0 + t * (q1 - q0), &ref).in_collision) t_first = t;
    }
    motion_differs += m.valid != (t_first < 0) || m.t_first_collision != t_first;
    ++motions;
  }
  EXPECT_EQ(motion_differs, 0) << motions << " motions";
}

TEST(ApartProofTest, AProofIsSearchedOncePerContentAndSharedByLaterCheckers) {
  const Robot& r = Shelly();
  const CollisionChecker first(r.model, r.geometry, r.acm, nullptr);
  const std::vector<ApartProof> a = first.ApartProofs();
  const long searches = CollisionChecker::ApartProofSearches();
  const CollisionChecker second(r.model, r.geometry, r.acm, nullptr);
  const std::vector<ApartProof> b = second.ApartProofs();
  EXPECT_EQ(CollisionChecker::ApartProofSearches(), searches);
  ASSERT_EQ(a.size(), b.size());
  for (size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].link_a, b[i].link_a);
    EXPECT_EQ(a[i].proven, b[i].proven);
    EXPECT_EQ(a[i].cells.size(), b[i].cells.size());
  }
  // A padded checker is another content: searched again, for its own padding.
  CheckerOptions padded;
  padded.default_padding_m = 0.002;
  const CollisionChecker third(r.model, r.geometry, r.acm, nullptr, padded);
  const std::vector<ApartProof> c = third.ApartProofs();
  EXPECT_GT(CollisionChecker::ApartProofSearches(), searches);
  for (const ApartProof& p : c) EXPECT_DOUBLE_EQ(p.padding_m, 0.004) << p.link_a << " / " << p.link_b;
}

}  // namespace
}  // namespace shelly::collision
