// The right hand's geometry, checked against the shipped URDF and its STL meshes from
// independent evidence: the finger meshes' own vertices, the joints' origins and axes.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <string>
#include <vector>

#include "shelly/collision/geometry.h"
#include "shelly/ik/robot_model.h"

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

}  // namespace
}  // namespace shelly::collision
