// The right hand's geometry, checked against the shipped URDF and its STL meshes from
// independent evidence: the finger meshes' own vertices, the joints' origins and axes.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <memory>
#include <set>
#include <string>
#include <vector>

#include "shelly/collision/allowed_collision_matrix.h"
#include "shelly/collision/collision_checker.h"
#include "shelly/collision/geometry.h"
#include "shelly/collision/robot_geometry.h"
#include "shelly/collision/world.h"
#include "shelly/ik/robot_model.h"
#include "shelly_paths.h"

namespace shelly::collision {
namespace {

const ik::RobotModel& Model() {
  static const ik::RobotModel model = ik::RobotModel::FromUrdfFile(SHELLY_URDF);
  return model;
}

// Link poses in the root frame at q.
std::vector<Eigen::Isometry3d> Fk(const Eigen::VectorXd& q) {
  std::vector<Eigen::Isometry3d> X;
  Model().ForwardKinematicsAllLinks(q, &X);
  return X;
}

// The pad face of a finger: of the finger mesh's vertices (expressed in frame F by X_FL), those
// nearest the other finger along `towards_other_F`; returns the centre of their bounding box.
Eigen::Vector3d PadFaceCentre(const std::string& finger_link, const Eigen::Isometry3d& X_FL,
                              const Eigen::Vector3d& towards_other_F) {
  const ik::Link& link = Model().link(Model().link_index(finger_link));
  EXPECT_EQ(link.collision_meshes.size(), 1u) << finger_link;
  const ik::MeshRef& ref = link.collision_meshes.at(0);
  const TriangleMesh mesh = LoadMesh(ref.path, ref.scale);
  double best = -1e9;
  for (const Eigen::Vector3d& v : mesh.vertices) best = std::max(best, (X_FL * ref.X_LG * v).dot(towards_other_F));
  Eigen::AlignedBox3d face;
  for (const Eigen::Vector3d& v : mesh.vertices) {
    const Eigen::Vector3d p = X_FL * ref.X_LG * v;
    if (p.dot(towards_other_F) > best - 1e-7) face.extend(p);
  }
  return face.center();
}

TEST(GraspFrameTest, MidwayBetweenTheOpenFingersPadsWithTheContractsAxes) {
  const ik::RobotModel& m = Model();
  Eigen::VectorXd q = m.home_configuration();
  q[m.joint(m.joint_index("rightFinger1")).q_index] = 0.0;  // fingers open
  q[m.joint(m.joint_index("rightFinger2")).q_index] = 0.0;
  const std::vector<Eigen::Isometry3d> X_RL = Fk(q);
  const Eigen::Isometry3d X_RH = X_RL[m.link_index("rightWrist2_link")];  // the hand
  const Eigen::Isometry3d X_HR = X_RH.inverse();
  const Eigen::Isometry3d X_HF1 = X_HR * X_RL[m.link_index("rightFinger1_link")];
  const Eigen::Isometry3d X_HF2 = X_HR * X_RL[m.link_index("rightFinger2_link")];
  const Eigen::Isometry3d X_HG = X_HR * X_RL[m.link_index("grasp_frame")];

  // The fingers' pivots, from their joints; the other finger lies along pivot2 - pivot1.
  const Eigen::Vector3d pivot1_H = X_HF1.translation(), pivot2_H = X_HF2.translation();
  const Eigen::Vector3d across_H = (pivot2_H - pivot1_H).normalized();
  const Eigen::Vector3d pad1_H = PadFaceCentre("rightFinger1_link", X_HF1, across_H);
  const Eigen::Vector3d pad2_H = PadFaceCentre("rightFinger2_link", X_HF2, -across_H);

  // The fingers open 26 mm (the facts), measured between the pads' faces.
  EXPECT_NEAR((pad2_H - pad1_H).norm(), 0.026, 1e-6);
  // Origin midway between the pad centres (STL stores floats: 1 um).
  EXPECT_LT((X_HG.translation() - 0.5 * (pad1_H + pad2_H)).norm(), 1e-6);
  // +x: the closing direction, from rightFinger1 towards rightFinger2.
  EXPECT_LT((X_HG.linear().col(0) - (pad2_H - pad1_H).normalized()).norm(), 1e-6);
  // +z: the approach, from the pivots' midpoint out along the open fingers to the origin.
  const Eigen::Vector3d approach_H = (X_HG.translation() - 0.5 * (pivot1_H + pivot2_H)).normalized();
  EXPECT_LT((X_HG.linear().col(2) - approach_H).norm(), 1e-6);
  // ... and out of the palm: the wrist-2 frame's origin (the hand's pivot) lies behind.
  EXPECT_GT(X_HG.translation().dot(X_HG.linear().col(2)), 0.1);
  // +y = z x x (a proper rotation), parallel to both fingers' pivot axes.
  EXPECT_LT((X_HG.linear().col(1) - X_HG.linear().col(2).cross(X_HG.linear().col(0))).norm(), 1e-12);
  EXPECT_NEAR(X_HG.linear().determinant(), 1.0, 1e-12);
  for (const char* finger : {"rightFinger1", "rightFinger2"}) {
    const ik::Joint& j = m.joint(m.joint_index(finger));
    const Eigen::Vector3d axis_H = (X_HR * X_RL[j.parent_link]).linear() * j.X_PJ.linear() * j.axis_J;
    EXPECT_NEAR(std::abs(axis_H.dot(X_HG.linear().col(1))), 1.0, 1e-12) << finger;
  }
  // A fixed frame of the hand: the same pose in the hand at any arm configuration.
  Eigen::VectorXd q2 = q;
  for (int i = 0; i < m.num_positions(); ++i) q2[i] = 0.5 * (m.lower_limits()[i] + m.upper_limits()[i]);
  const std::vector<Eigen::Isometry3d> X2 = Fk(q2);
  EXPECT_TRUE((X2[m.link_index("rightWrist2_link")].inverse() * X2[m.link_index("grasp_frame")])
                  .isApprox(X_HG, 1e-12));
}

// A checker of the right arm (base_link -> grasp_frame) that allows no pair at all (pair
// queries are then FCL's answer for any two bodies), or the shipped ACM.
struct Rig {
  explicit Rig(bool shipped_acm, World* world = nullptr)
      : geometry(std::make_shared<const RobotGeometry>(RobotGeometry::Load(Model()))),
        checker(Model(), geometry,
                shipped_acm ? AllowedCollisionMatrix::Load(test::ShippedAcmPath(), &Model())
                            : AllowedCollisionMatrix(),
                world ? world : &empty, Options()),
        ctx(checker.MakeContext()) {}
  static CheckerOptions Options() {
    CheckerOptions o;
    o.tip_link = "grasp_frame";
    o.sphere_precheck = false;  // plain FCL behind the AABB cull; no per-configuration tables
    return o;
  }
  int Body(const std::string& name) const {
    for (int i = 0; i < checker.num_bodies(ctx); ++i)
      if (checker.body_name(i, ctx) == name) return i;
    ADD_FAILURE() << "no body " << name;
    return 0;
  }
  int ArmIndex(const std::string& joint) const {
    const auto& names = checker.chain().joint_names();
    return static_cast<int>(std::find(names.begin(), names.end(), joint) - names.begin());
  }
  World empty;
  std::shared_ptr<const RobotGeometry> geometry;
  CollisionChecker checker;
  CollisionChecker::Context ctx;
};

// Issue 10: the tag plate hit rightWrist1_link once rightWrist2 passed 0.284 rad. Now no wrist
// joint value within the limits brings it into contact with the links that carry it: the
// plate against rightWrist1_link depends on rightWrist2 alone, against rightForeArm_link on
// both wrist joints, against the forearm tube also on the forearm joint. Sampled densely enough
// that the clearance found exceeds what any point can move between samples, so the whole
// continuum is free, not only the samples.
// Both plates: hand_tag_plate (+y of grasp_frame) and hand_tag2_plate (-y, the mirror image).
class TagPlateTest : public ::testing::TestWithParam<const char*> {};

TEST_P(TagPlateTest, NeverTouchesTheWristOrForearmWithinTheJointLimits) {
  Rig rig(false);
  const ik::KinematicChain& chain = rig.checker.chain();
  const int plate = rig.Body(GetParam());
  const int w2 = rig.ArmIndex("rightWrist2"), w1 = rig.ArmIndex("rightWrist1"),
            fa = rig.ArmIndex("rightForeArm");
  const double w2_lo = chain.lower_limits()[w2], w2_hi = chain.upper_limits()[w2];
  const double w1_lo = chain.lower_limits()[w1], w1_hi = chain.upper_limits()[w1];
  Eigen::VectorXd q = chain.home();
  // Largest distance of a plate point from the wrist-2 axis, and from the wrist-1 axis.
  const double r2 = 0.145, r1 = 0.20;
  {  // rightWrist1_link: rightWrist2 every 1 mrad.
    const int body = rig.Body("rightWrist1_link");
    const int n = static_cast<int>(std::ceil((w2_hi - w2_lo) / 0.001));
    double clearance = 1e9;
    for (int k = 0; k <= n; ++k) {
      q[w2] = w2_lo + (w2_hi - w2_lo) * k / n;
      rig.checker.Check(q, &rig.ctx, CheckScope::kWorld);  // poses the bodies (no world)
      ASSERT_FALSE(rig.checker.PairInCollision(plate, body, &rig.ctx)) << "rightWrist2 " << q[w2];
      clearance = std::min(clearance, rig.checker.PairDistance(plate, body, &rig.ctx));
    }
    EXPECT_GT(clearance, r2 * 0.5 * (w2_hi - w2_lo) / n);
    EXPECT_GT(clearance, 0.010);  // the design's margin: 40 mm near edge vs at most 23.3 mm
  }
  {  // rightForeArm_link (the wrist-1 motor) and the forearm tube at 5 forearm angles.
    const int motor = rig.Body("rightForeArm_link"), tube = rig.Body("rightElbow_link");
    const int n1 = 90, n2 = 60;
    double clearance = 1e9;
    for (const double forearm : {-1.8, -0.9, 0.0, 0.9, 1.8}) {
      q[fa] = forearm;
      for (int i = 0; i <= n1; ++i) {
        for (int j = 0; j <= n2; ++j) {
          q[w1] = w1_lo + (w1_hi - w1_lo) * i / n1;
          q[w2] = w2_lo + (w2_hi - w2_lo) * j / n2;
          rig.checker.Check(q, &rig.ctx, CheckScope::kWorld);  // poses the bodies
          ASSERT_FALSE(rig.checker.PairInCollision(plate, motor, &rig.ctx)) << q.transpose();
          ASSERT_FALSE(rig.checker.PairInCollision(plate, tube, &rig.ctx)) << q.transpose();
          if (forearm == 0.0) clearance = std::min(clearance, rig.checker.PairDistance(plate, motor, &rig.ctx));
        }
      }
    }
    // Between grid points a plate point moves at most r1 dq1/2 + r2 dq2/2 relative to the motor.
    EXPECT_GT(clearance, 0.5 * (r1 * (w1_hi - w1_lo) / n1 + r2 * (w2_hi - w2_lo) / n2));
  }
}

// The ACM's hand-checked "user" pairs (each finger with each plate): the fingers swing in the
// wrist-2 frame's x-z plane within |y| <= 10 mm and the plates are at |y| 13-16 mm. Each
// finger over its whole range every 1 mrad (a finger point moves at most 0.08 m x 0.5 mrad =
// 0.04 mm between samples) keeps more than 2 mm from both plates.
TEST_P(TagPlateTest, TheFingersNeverTouchItOverTheirWholeRange) {
  Rig rig(false);
  const int plate = rig.Body(GetParam());
  const ik::RobotModel& model = Model();
  for (const char* finger : {"rightFinger1", "rightFinger2"}) {
    const int body = rig.Body(std::string(finger) + "_link");
    const ik::Joint& j = model.joint(model.joint_index(finger));
    Eigen::VectorXd q_all = model.home_configuration();
    const int n = static_cast<int>(std::ceil((j.upper - j.lower) / 0.001));
    double clearance = 1e9;
    for (int k = 0; k <= n; ++k) {
      q_all[j.q_index] = j.lower + (j.upper - j.lower) * k / n;
      rig.checker.SetStationaryConfiguration(q_all);
      rig.checker.Check(rig.checker.chain().home(), &rig.ctx, CheckScope::kWorld);  // poses the bodies
      ASSERT_FALSE(rig.checker.PairInCollision(plate, body, &rig.ctx)) << finger << " " << q_all[j.q_index];
      clearance = std::min(clearance, rig.checker.PairDistance(plate, body, &rig.ctx));
    }
    EXPECT_GT(clearance, 0.002) << finger;
  }
}

INSTANTIATE_TEST_SUITE_P(BothPlates, TagPlateTest, ::testing::Values("hand_tag_plate", "hand_tag2_plate"));

// Issue 10: the upper arm hit the forearm once the elbow passed 1.195 rad of its 2.6 rad limit
// (80 / 70 mm thick tubes). With the motors' sizes the arm folds to its limit: the elbow swept
// every 5 mrad over its whole range, at every forearm angle (-1.8 .. 1.8 by 0.9) and wrist
// pose (each wrist joint at its limits and middle), touches no pair of the arm's own links
// (shoulder 2 down to the fingers, the ACM's adjacent pairs aside).
TEST(ArmMeshTest, TheElbowFoldsToItsLimitWithoutTheArmTouchingItself) {
  Rig rig(true);
  const ik::KinematicChain& chain = rig.checker.chain();
  const int elbow = rig.ArmIndex("rightElbow"), fa = rig.ArmIndex("rightForeArm"),
            w1 = rig.ArmIndex("rightWrist1"), w2 = rig.ArmIndex("rightWrist2");
  const std::set<std::string> arm = {"rightShoulder2_link", "rightShoulder3_link", "rightElbow_link",
                                     "rightForeArm_link",   "rightWrist1_link",    "rightWrist2_link",
                                     "rightFinger1_link",   "rightFinger2_link",   "hand_tag_plate"};
  const double lo = chain.lower_limits()[elbow], hi = chain.upper_limits()[elbow];
  EXPECT_EQ(hi, 2.6);
  const int n = static_cast<int>(std::ceil((hi - lo) / 0.005));
  std::vector<Contact> contacts;
  int states = 0;
  // The second plate (hand_tag2_plate, -y side) is not in `arm`: it does touch the upper arm
  // with the arm folded to the elbow's limit; where, is recorded and asserted below.
  int plate2_states = 0;
  double plate2_min_elbow = 1e9;
  std::set<std::string> plate2_touches;
  for (const double forearm : {-1.8, -0.9, 0.0, 0.9, 1.8}) {
    for (const double t1 : {0.0, 0.5, 1.0}) {
      for (const double t2 : {0.0, 0.5, 1.0}) {
        Eigen::VectorXd q = chain.home();
        q[fa] = forearm;
        q[w1] = chain.lower_limits()[w1] + t1 * (chain.upper_limits()[w1] - chain.lower_limits()[w1]);
        q[w2] = chain.lower_limits()[w2] + t2 * (chain.upper_limits()[w2] - chain.lower_limits()[w2]);
        for (int k = 0; k <= n; ++k) {
          q[elbow] = lo + (hi - lo) * k / n;
          contacts.clear();
          rig.checker.Check(q, &rig.ctx, CheckScope::kSelf, &contacts);
          ++states;
          bool plate2 = false;
          for (const Contact& c : contacts) {
            const std::string a = rig.checker.body_name(c.body_a, rig.ctx),
                              b = rig.checker.body_name(c.body_b, rig.ctx);
            if ((a == "hand_tag2_plate" && arm.count(b)) || (b == "hand_tag2_plate" && arm.count(a))) {
              plate2 = true;
              plate2_touches.insert(a == "hand_tag2_plate" ? b : a);
              plate2_min_elbow = std::min(plate2_min_elbow, q[elbow]);
            }
            ASSERT_FALSE(arm.count(a) && arm.count(b))
                << a << " touches " << b << " at elbow " << q[elbow] << ", forearm " << forearm
                << ", wrist " << q[w1] << " " << q[w2];
          }
          plate2_states += plate2;
        }
      }
    }
  }
  EXPECT_EQ(states, 45 * (n + 1));
  std::printf("hand_tag2_plate touches the arm in %d of %d states, elbow >= %.3f rad\n",
              plate2_states, states, plate2_min_elbow);
  // Measured: 10 of the 23 355 states, all with rightWrist1 at its upper limit (pi/2) and the
  // elbow within 35 mrad of its 2.6 rad limit. The pair is checked (not in the ACM), so the
  // planner and IK consumers avoid it like any other self-contact.
  EXPECT_EQ(plate2_touches, std::set<std::string>{"rightShoulder2_link"});
  EXPECT_LE(plate2_states, 10);
  EXPECT_GE(plate2_min_elbow, 2.56);
}

// The fingers close (rightFinger1 = -theta, rightFinger2 = +theta) until their pads touch a
// 12 mm bar along grasp_frame's y through its origin, before they touch each other. Figures
// (the URDF's comment states them): the mug handle's square 12 mm bar (faces across x and z)
// at kSquareBarContactRad, a round 12 mm bar at kRoundBarContactRad, the empty fingers touch
// each other at kFingersTouchRad. FCL on the meshes, by bisection to 1e-5 rad.
constexpr double kSquareBarContactRad = 0.1091, kRoundBarContactRad = 0.1195,
                 kFingersTouchRad = 0.1886;

TEST(FingerTest, PadsCloseOnATwelveMillimetreBarBeforeTheyMeetEachOther) {
  const ik::RobotModel& m = Model();
  const Eigen::VectorXd q_home = m.home_configuration();
  std::vector<Eigen::Isometry3d> X;
  m.ForwardKinematicsAllLinks(q_home, &X);
  const Eigen::Isometry3d X_WG = X[m.link_index("grasp_frame")];
  World world;
  world.AddBox("square_bar", Eigen::Vector3d(0.012, 0.100, 0.012), X_WG);  // along grasp y
  Eigen::Isometry3d X_Wround = X_WG;
  X_Wround.linear() = X_WG.linear() * Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitX());
  world.AddCylinder("round_bar", 0.006, 0.100, X_Wround);  // its z along grasp y
  Rig rig(true, &world);
  const int f1 = rig.Body("rightFinger1_link"), f2 = rig.Body("rightFinger2_link");
  const int square = rig.Body("square_bar"), round = rig.Body("round_bar");
  const int q1 = m.joint(m.joint_index("rightFinger1")).q_index,
            q2 = m.joint(m.joint_index("rightFinger2")).q_index;
  const Eigen::VectorXd q_arm = rig.checker.chain().home();
  auto touching = [&](double theta, int a, int b) {
    Eigen::VectorXd q = q_home;
    q[q1] = -theta;
    q[q2] = theta;
    rig.checker.SetStationaryConfiguration(q);
    rig.checker.Check(q_arm, &rig.ctx, CheckScope::kWorld);  // poses the bodies
    return rig.checker.PairInCollision(a, b, &rig.ctx);
  };
  auto first_contact = [&](int a, int b) {
    double free = 0.0, hit = 0.5;
    EXPECT_FALSE(touching(free, a, b));
    EXPECT_TRUE(touching(hit, a, b));
    while (hit - free > 1e-5) {
      const double mid = 0.5 * (free + hit);
      (touching(mid, a, b) ? hit : free) = mid;
    }
    return 0.5 * (free + hit);
  };
  // Both pads reach the bar at the same angle (the frame is midway).
  EXPECT_NEAR(first_contact(f1, square), kSquareBarContactRad, 1e-4);
  EXPECT_NEAR(first_contact(f2, square), kSquareBarContactRad, 1e-4);
  EXPECT_NEAR(first_contact(f1, round), kRoundBarContactRad, 1e-4);
  EXPECT_NEAR(first_contact(f2, round), kRoundBarContactRad, 1e-4);
  EXPECT_NEAR(first_contact(f1, f2), kFingersTouchRad, 1e-4);
  EXPECT_GT(kFingersTouchRad, kSquareBarContactRad + 0.05);
  // Where the pad meets the bar: on the pad (the distal 45-70 mm), not on the finger's body.
  Eigen::VectorXd q = q_home;
  q[q1] = -(kSquareBarContactRad + 2e-4);
  q[q2] = kSquareBarContactRad + 2e-4;
  rig.checker.SetStationaryConfiguration(q);
  std::vector<Contact> contacts;
  rig.checker.Check(q_arm, &rig.ctx, CheckScope::kWorld, &contacts);
  int on_pads = 0;
  for (const Contact& c : contacts) {
    if (c.body_b != square && c.body_a != square) continue;
    const int finger = c.body_a == square ? c.body_b : c.body_a;
    ASSERT_TRUE(finger == f1 || finger == f2) << rig.checker.body_name(finger, rig.ctx);
    const Eigen::Vector3d p_F = rig.ctx.BodyPose(finger).inverse() * c.p_W;
    // The finger's frame has the wrist-2 frame's axes: along the finger is its x.
    EXPECT_GT(p_F.x(), 0.045 - 1e-3) << p_F.transpose();
    EXPECT_LT(p_F.x(), 0.070 + 1e-3) << p_F.transpose();
    ++on_pads;
  }
  EXPECT_EQ(on_pads, 2);
}

}  // namespace
}  // namespace shelly::collision
