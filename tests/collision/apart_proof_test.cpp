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

// The leaf of a refused pair's partial proof holding `values` of its joints (descending the
// public tree, not the checker's copy): the proven cell's index, or -1 (left to FCL).
int PartialCellAt(const ApartProof& proof, const std::vector<double>& values) {
  int n = 0;
  while (proof.partial[n].first_child >= 0) {
    const ApartTreeNode& node = proof.partial[n];
    int child = node.first_child, stride = 1;
    for (size_t d = 0; d < values.size(); ++d) {
      int part = static_cast<int>(std::floor((values[d] - node.lower_rad[d]) / node.width_rad[d]));
      part = std::clamp(part, 0, node.parts[d] - 1);
      child += part * stride;
      stride *= node.parts[d];
    }
    n = child;
  }
  return proof.partial[n].cell;
}

// A refused pair's partial proof: its leaves tile the box, each joint's reach bounds how far it
// moves the body's vertices, and every proven cell holds by FCL at its centre; then, over 120 000
// seeded configurations (uniform, and within 5 mm of a self contact), wherever the tree puts the
// proof's joints in a proven cell, FCL's distance of the pair less its padding is above 0.1 mm,
// and Check answers as CheckExhaustive (verdict, first pair) everywhere.
TEST(ApartProofTest, RefusedPairsPartialProofsHoldByFclAndCheckStaysExhaustive) {
  const Robot& r = Shelly();
  const CollisionChecker checker(r.model, r.geometry, r.acm, nullptr);
  const std::vector<ApartProof> proofs = checker.ApartProofs();
  const ApartProof* fw = Find(proofs, "rightForeArm_link", "rightWrist2_link");
  ASSERT_NE(fw, nullptr);
  ASSERT_FALSE(fw->proven);
  ASSERT_FALSE(fw->partial.empty());
  EXPECT_GT(fw->partial_fraction, 0.5);
  auto ctx = checker.MakeContext();
  auto ref = checker.MakeContext();
  const ik::KinematicChain& chain = checker.chain();
  test::Rng rng(93);
  std::vector<const ApartProof*> partial;
  for (const ApartProof& proof : proofs) {
    if (proof.proven || proof.partial.empty()) continue;
    partial.push_back(&proof);
    const size_t k = proof.joints.size();
    // Leaves tile the box: their volumes sum to it; proven cells are leaves' boxes.
    double box = 1.0, leaves = 0.0, proven_volume = 0.0;
    for (size_t d = 0; d < k; ++d) box *= proof.upper[d] - proof.lower[d];
    std::vector<std::vector<double>> lo(proof.partial.size()), hi(proof.partial.size());
    lo[0] = proof.lower;
    hi[0] = proof.upper;
    for (size_t n = 0; n < proof.partial.size(); ++n) {
      const ApartTreeNode& node = proof.partial[n];
      if (node.first_child < 0) {
        double v = 1.0;
        for (size_t d = 0; d < k; ++d) v *= hi[n][d] - lo[n][d];
        leaves += v;
        if (node.cell >= 0) {
          proven_volume += v;
          const ApartProofCell& c = proof.partial_cells[node.cell];
          for (size_t d = 0; d < k; ++d) {
            ASSERT_NEAR(c.center_rad[d] - c.half_width_rad[d], lo[n][d], 1e-12);
            ASSERT_NEAR(c.center_rad[d] + c.half_width_rad[d], hi[n][d], 1e-12);
          }
        }
        continue;
      }
      int children = 1;
      for (size_t d = 0; d < k; ++d) children *= node.parts[d];
      for (int c = 0; c < children; ++c) {
        const int child = node.first_child + c;
        lo[child].resize(k);
        hi[child].resize(k);
        int rest = c;
        for (size_t d = 0; d < k; ++d) {
          const int part = rest % node.parts[d];
          rest /= node.parts[d];
          lo[child][d] = node.lower_rad[d] + part * node.width_rad[d];
          hi[child][d] = lo[child][d] + node.width_rad[d];
          ASSERT_GE(lo[child][d], lo[n][d] - 1e-12);
          ASSERT_LE(hi[child][d], hi[n][d] + 1e-12);
        }
      }
    }
    EXPECT_NEAR(leaves, box, 1e-9 * box) << proof.link_a << " / " << proof.link_b;
    EXPECT_NEAR(proven_volume / box, proof.partial_fraction, 1e-9);
    // Each joint's reach, sampled on the mesh vertices as for the proven pairs.
    const RobotBody& body_a = r.geometry->bodies()[proof.body_a];
    const RobotBody& body_b = r.geometry->bodies()[proof.body_b];
    const std::vector<Eigen::Vector3d> va = VerticesL(body_a), vb = VerticesL(body_b);
    std::vector<Eigen::Isometry3d> X0, X1;
    for (size_t d = 0; d < k; ++d) {
      const int jd = r.model.joint_index(proof.joints[d]);
      bool below_a = false;
      for (int l = body_a.link; r.model.link(l).parent_joint >= 0 && !below_a;
           l = r.model.joint(r.model.link(l).parent_joint).parent_link) {
        below_a = r.model.link(l).parent_joint == jd;
      }
      const RobotBody& moving = below_a ? body_a : body_b;
      const RobotBody& fixed = below_a ? body_b : body_a;
      const std::vector<Eigen::Vector3d>& vm = below_a ? va : vb;
      double worst = 0.0;
      for (int s = 0; s < 200; ++s) {
        Eigen::VectorXd q_model = r.model.home_configuration();
        const Eigen::VectorXd q = rng.Within(chain.lower_limits(), chain.upper_limits());
        for (int i = 0; i < chain.num_joints(); ++i) q_model[chain.model_q_indices()[i]] = q[i];
        const double delta = rng.Uniform(-0.05, 0.05);
        r.model.ForwardKinematicsAllLinks(q_model, &X0);
        q_model[r.model.joint(jd).q_index] += delta;
        r.model.ForwardKinematicsAllLinks(q_model, &X1);
        const Eigen::Isometry3d m0 = X0[fixed.link].inverse() * X0[moving.link];
        const Eigen::Isometry3d m1 = X1[fixed.link].inverse() * X1[moving.link];
        double moved = 0.0;
        for (const auto& v : vm) moved = std::max(moved, (m1 * v - m0 * v).norm());
        if (delta != 0) worst = std::max(worst, moved / std::abs(delta));
      }
      EXPECT_LE(worst, proof.reach_m[d]) << proof.link_a << " / " << proof.link_b;
    }
    // Every proven cell at its centre, the other chain joints anywhere.
    for (const ApartProofCell& c : proof.partial_cells) {
      const Eigen::VectorXd q = WithJoints(
          checker, proof, c.center_rad, rng.Within(chain.lower_limits(), chain.upper_limits()));
      checker.CheckExhaustive(q, &ref);
      ASSERT_GT(checker.PairDistance(proof.body_a, proof.body_b, &ref) - proof.padding_m,
                c.bound_m + 1e-4)
          << proof.link_a << " / " << proof.link_b;
    }
  }
  ASSERT_FALSE(partial.empty());
  // Seeded states: the tree's proven cells are apart by FCL; Check is CheckExhaustive.
  long states = 0, in_proven = 0, differences = 0, colliding = 0;
  const auto& names = chain.joint_names();
  auto compare = [&](const Eigen::VectorXd& q) {
    const CollisionResult a = checker.Check(q, &ctx);
    const CollisionResult b = checker.CheckExhaustive(q, &ref);
    ++states;
    colliding += b.in_collision;
    if (a.in_collision != b.in_collision || a.first.body_a != b.first.body_a ||
        a.first.body_b != b.first.body_b) {
      ++differences;
      ADD_FAILURE() << "state " << q.transpose();
    }
    for (const ApartProof* p : partial) {
      std::vector<double> values;
      bool inside = true;
      for (size_t d = 0; d < p->joints.size(); ++d) {
        const double v = q[std::find(names.begin(), names.end(), p->joints[d]) - names.begin()];
        inside = inside && v >= p->lower[d] && v <= p->upper[d];
        values.push_back(v);
      }
      if (!inside || PartialCellAt(*p, values) < 0) continue;
      ++in_proven;
      const double d = checker.PairDistance(p->body_a, p->body_b, &ref) - p->padding_m;
      if (!(d > 1e-4)) {
        ++differences;
        ADD_FAILURE() << p->link_a << " / " << p->link_b << " at " << q.transpose() << ": " << d;
      }
    }
    return b.in_collision;
  };
  std::vector<Eigen::VectorXd> free;
  for (int s = 0; s < 60000; ++s) {
    const Eigen::VectorXd q = rng.Within(chain.lower_limits(), chain.upper_limits());
    if (!compare(q)) free.push_back(q);
  }
  int near = 0;
  for (size_t k = 0; near < 6000 && k < 20 * free.size(); ++k) {
    const Eigen::VectorXd& q0 = free[k % free.size()];
    Eigen::VectorXd q1(chain.num_joints());
    for (int i = 0; i < q1.size(); ++i) q1[i] = q0[i] + rng.Uniform(-0.6, 0.6);
    q1 = q1.cwiseMax(chain.lower_limits()).cwiseMin(chain.upper_limits());
    if (!checker.CheckExhaustive(q1, &ref).in_collision) continue;
    Eigen::VectorXd lo = q0, hi = q1;
    while (checker.DisplacementBound(lo, hi, &ref) > 0.005) {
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
  EXPECT_GT(in_proven, states / 2);  // not vacuous: the trees decided these pairs often
  EXPECT_GT(colliding, states / 10);
  std::printf("%ld states (%ld colliding), %ld pair-states inside proven partial cells\n", states,
              colliding, in_proven);
}

// CheckMotion with the partial proofs' bounds in its conservative advancement against the dense
// walk it stands for (every state k / n 1 mm apart by CheckExhaustive), the robot alone: seeded
// random motions and near-contact ones (from a free state within 5 mm of a self contact into
// it, away from it and sideways), over more than 100 000 dense states: the verdict, the first
// colliding t and pair are the dense walk's on every motion.
TEST(ApartProofTest, CheckMotionWithPartialProofsIsTheDenseExhaustiveWalk) {
  const Robot& r = Shelly();
  const CollisionChecker checker(r.model, r.geometry, r.acm, nullptr);
  auto ctx = checker.MakeContext();
  auto ref = checker.MakeContext();
  const ik::KinematicChain& chain = checker.chain();
  test::Rng rng(95);
  const double step = 0.001;
  long dense = 0, checked = 0, proven = 0;
  int motions = 0, colliding = 0, differences = 0;
  auto compare = [&](const Eigen::VectorXd& q0, const Eigen::VectorXd& q1) {
    const MotionResult m = checker.CheckMotion(q0, q1, step, &ctx);
    int first = -1;
    CollisionResult hit;
    for (int k = 0; k <= m.steps && first < 0; ++k) {
      hit = checker.CheckExhaustive(q0 + (static_cast<double>(k) / m.steps) * (q1 - q0), &ref);
      ++dense;
      if (hit.in_collision) first = k;
    }
    ++motions;
    checked += m.checks;
    proven += m.proven_free;
    colliding += first >= 0;
    const bool same = m.valid == (first < 0) &&
                      (first < 0 || (m.t_first_collision == static_cast<double>(first) / m.steps &&
                                     m.collision.first.body_a == hit.first.body_a &&
                                     m.collision.first.body_b == hit.first.body_b));
    if (!same) {
      ++differences;
      ADD_FAILURE() << "motion " << q0.transpose() << " -> " << q1.transpose();
    }
  };
  auto random_step = [&](const Eigen::VectorXd& q, double size) {
    Eigen::VectorXd d(chain.num_joints());
    for (int i = 0; i < d.size(); ++i) d[i] = rng.Uniform(-size, size);
    return Eigen::VectorXd((q + d).cwiseMax(chain.lower_limits()).cwiseMin(chain.upper_limits()));
  };
  std::vector<Eigen::VectorXd> free;
  while (free.size() < 400) {
    const Eigen::VectorXd q = rng.Within(chain.lower_limits(), chain.upper_limits());
    if (!checker.CheckExhaustive(q, &ref).in_collision) free.push_back(q);
  }
  for (int s = 0; s < 400; ++s) compare(free[s], random_step(free[s], 0.3));
  int near = 0;
  for (size_t k = 0; near < 150 && k < 20 * free.size(); ++k) {
    const Eigen::VectorXd& q0 = free[k % free.size()];
    const Eigen::VectorXd q1 = random_step(q0, 0.6);
    if (!checker.CheckExhaustive(q1, &ref).in_collision) continue;
    Eigen::VectorXd lo = q0, hi = q1;
    while (checker.DisplacementBound(lo, hi, &ref) > 0.005) {
      const Eigen::VectorXd mid = 0.5 * (lo + hi);
      (checker.CheckExhaustive(mid, &ref).in_collision ? hi : lo) = mid;
    }
    compare(lo, hi + (hi - lo));
    compare(lo, lo - 10 * (hi - lo));
    compare(lo, random_step(lo, 0.02));
    ++near;
  }
  EXPECT_EQ(near, 150);
  EXPECT_EQ(differences, 0);
  EXPECT_GE(dense, 100000);
  EXPECT_GT(colliding, 50);
  EXPECT_GT(proven, checked / 20);  // states were proven free, not all checked
  std::printf("%d motions (%d colliding), %ld dense states; CheckMotion checked %ld, proved %ld\n",
              motions, colliding, dense, checked, proven);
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
