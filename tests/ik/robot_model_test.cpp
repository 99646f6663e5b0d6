#include "shelly/ik/robot_model.h"

#include <gtest/gtest.h>


#include <cmath>
#include <filesystem>
#include <fstream>
#include <kdl/treefksolverpos_recursive.hpp>

#include "kdl_reference.h"
#include "random.h"
#include "shelly/ik/kinematic_chain.h"
#include "not_regular_files.h"

namespace shelly::ik {
namespace {

constexpr double kHalfPi = 1.5707963267948966;

// ---------------------------------------------------------------------------------------------
// An independent transcription of the facts (docs/robot/shelly-kinematics-facts.md) in
// RoboComp's InnerModel convention: millimetres, p_parent = Rx(rx) Ry(ry) Rz(rz) p_child + t,
// joints rotate about their own axis after the parent transform. The URDF is physically
// correct, i.e. every URDF position is P times the InnerModel position, P: (x,y,z) -> (z,-x,y).
struct ImFrame {
  double tx, ty, tz, rx, ry, rz;
  char axis;  // 'x', 'y', 'z' or 0 for a fixed frame
};

Eigen::Isometry3d ImTransform(const ImFrame& f) {
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.linear() = (Eigen::AngleAxisd(f.rx, Eigen::Vector3d::UnitX()) *
                Eigen::AngleAxisd(f.ry, Eigen::Vector3d::UnitY()) *
                Eigen::AngleAxisd(f.rz, Eigen::Vector3d::UnitZ()))
                   .toRotationMatrix();
  X.translation() = Eigen::Vector3d(f.tx, f.ty, f.tz);
  return X;
}

// FK in InnerModel terms from the robot frame, q consumed in order by the joint frames.
Eigen::Isometry3d ImForward(const std::vector<ImFrame>& frames, const Eigen::VectorXd& q) {
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  int k = 0;
  for (const auto& f : frames) {
    X = X * ImTransform(f);
    if (f.axis) {
      const Eigen::Vector3d a = f.axis == 'x'   ? Eigen::Vector3d::UnitX()
                                : f.axis == 'y' ? Eigen::Vector3d::UnitY()
                                                : Eigen::Vector3d::UnitZ();
      X = X * Eigen::Isometry3d(Eigen::AngleAxisd(q[k++], a));
    }
  }
  return X;
}

const std::vector<ImFrame> kImRightArm = {
    {0, 0, 0, -kHalfPi, 0, 0, 0},  // base_body
    {174, 0, 1192, 0, kHalfPi, kHalfPi, 'z'},
    {0, 0, 41, kHalfPi, 0, 0, 'x'},
    {0, 0, 234, 0, 0, -kHalfPi, 'z'},
    {0, -28, 20, 0, 0, 0, 'x'},
    {0, 28, 166, 0, 0, 0, 'z'},
    {0, 0, 60, 0, 0, 0, 'x'},
    {0, 0, 60, 0, 0, 0, 'y'},
    {0, -25, 55, 0, 0, 0, 0},  // ThandMesh2_pre
    {0, 0, 0, 0, 0, M_PI, 0},  // grabPositionHandR
};

const std::vector<ImFrame> kImHead = {
    {0, 0, 0, -kHalfPi, 0, 0, 0},                                    // base_body
    {0, 0, 0, kHalfPi, 0, 0, 0},   {0, 1225, 0, -kHalfPi, 0, 0, 0},  // base_head
    {0, 0, 0, 0, 0, 0, 'z'},                                         // head_yaw_joint
    {0, 0, 175, kHalfPi, 0, 0, 0},                                   // head_rot_tilt_pose
    {0, 0, 0, 0, kHalfPi, 0, 0},                                     // head_pre_tilt
    {0, 0, 0, 0, 0, 0, 'z'},                                         // head_pitch_joint
    {0, 0, 0, 0, -kHalfPi, 0, 0},                                    // head_post_tilt
    {0, 82, 0, 0, 0, 0, 0},                                          // rgbd_transform0
    {0, 0, 15, 0, 0, 0, 0},                                          // rgbd_transform
};

const Eigen::Matrix3d kP = (Eigen::Matrix3d() << 0, 0, 1, -1, 0, 0, 0, 1, 0).finished();

class ShellyModelTest : public ::testing::Test {
 protected:
  RobotModel model_ = RobotModel::FromUrdfFile(SHELLY_URDF);
};

TEST_F(ShellyModelTest, HasTheFactsJointsAndLimits) {
  EXPECT_EQ(model_.name(), "shelly");
  EXPECT_EQ(model_.num_positions(), 7 + 2 + 5 + 2);
  const Joint& elbow = model_.joint(model_.joint_index("rightElbow"));
  EXPECT_DOUBLE_EQ(elbow.lower, 0.01);
  EXPECT_DOUBLE_EQ(elbow.upper, 2.6);
  EXPECT_DOUBLE_EQ(elbow.home, 0.15);
  EXPECT_GT(elbow.velocity, 0.0);
  EXPECT_GT(elbow.effort, 0.0);
  const Joint& wrist2 = model_.joint(model_.joint_index("rightWrist2"));
  EXPECT_DOUBLE_EQ(wrist2.lower, -0.1);
  EXPECT_DOUBLE_EQ(wrist2.upper, kHalfPi);
  for (const char* link : {"base_link", "torso", "chest_screen", "grabPositionHandR",
                           "grabPositionHandL", "rgbd_transform", "rgbd_optical_frame",
                           "hand_tag_plate", "hand_tag2_plate", "hand_tag", "hand_tag2",
                           "rightFinger1_link", "rightFinger2_link"}) {
    EXPECT_TRUE(model_.has_link(link)) << link;
  }
}

// The facts' measured home hand position, x 264.1 y 612.8 z 133.7 mm in RoboComp's frame.
TEST_F(ShellyModelTest, HomeHandMatchesTheFactsThroughTheReflection) {
  const KinematicChain arm(model_, "base_link", "grabPositionHandR");
  const Eigen::Vector3d p_im_mm(264.1, 612.8, 133.7);
  const Eigen::Vector3d expected = kP * p_im_mm * 1e-3;
  // The facts print 0.1 mm: each component is within half of that.
  EXPECT_LE((arm.TipPose(arm.home()).translation() - expected).cwiseAbs().maxCoeff(), 0.05e-3);
  // Physically: the right hand hangs on the robot's right (y < 0), 58 cm below the shoulder.
  EXPECT_LT(arm.TipPose(arm.home()).translation().y(), -0.2);
}

TEST_F(ShellyModelTest, UrdfEqualsReflectedInnerModelAtRandomConfigurations) {
  struct Case {
    const char* tip;
    const std::vector<ImFrame>* frames;
  };
  for (const Case& c :
       {Case{"grabPositionHandR", &kImRightArm}, Case{"rgbd_transform", &kImHead}}) {
    const KinematicChain chain(model_, "base_link", c.tip);
    test::Rng rng(7);
    for (int s = 0; s < 1000; ++s) {
      const Eigen::VectorXd q = rng.Within(chain.lower_limits(), chain.upper_limits());
      const Eigen::Isometry3d X_im = ImForward(*c.frames, q);
      const Eigen::Isometry3d X = chain.TipPose(q);
      ASSERT_LT((X.translation() - kP * X_im.translation() * 1e-3).norm(), 1e-12) << c.tip;
      ASSERT_LT((X.linear() - kP * X_im.linear() * kP.transpose()).norm(), 1e-12) << c.tip;
    }
  }
}

TEST_F(ShellyModelTest, CameraOpticalFrameLooksForwardWithImageRightOnTheRobotsRight) {
  const KinematicChain head(model_, "base_link", "rgbd_optical_frame");
  const Eigen::Isometry3d X = head.TipPose(Eigen::VectorXd::Zero(2));
  EXPECT_NEAR(X.translation().z(), 1.482, 1e-12);  // 1225 + 175 + 82 mm above the robot frame
  EXPECT_LT((X.linear().col(2) - Eigen::Vector3d::UnitX()).norm(), 1e-12);  // z forward
  EXPECT_LT((X.linear().col(0) + Eigen::Vector3d::UnitY()).norm(), 1e-12);  // x right
  EXPECT_LT((X.linear().col(1) + Eigen::Vector3d::UnitZ()).norm(), 1e-12);  // y down
}

TEST_F(ShellyModelTest, EveryBodyLinkHasVisualAndCollisionMeshesThatExist) {
  int with_meshes = 0;
  for (int i = 0; i < model_.num_links(); ++i) {
    const Link& l = model_.link(i);
    EXPECT_EQ(l.visual_meshes.size(), l.collision_meshes.size()) << l.name;
    for (const auto& m : l.collision_meshes) {
      std::ifstream f(m.path, std::ios::binary | std::ios::ate);
      ASSERT_TRUE(f.good()) << l.name << ": " << m.path;
      const auto size = static_cast<long>(f.tellg());
      // Binary STL: 80-byte header, a count, 50 bytes a triangle.
      f.seekg(80);
      std::uint32_t triangles = 0;
      f.read(reinterpret_cast<char*>(&triangles), 4);
      EXPECT_GT(triangles, 0u) << m.path;
      EXPECT_EQ(size, 84 + 50 * static_cast<long>(triangles)) << m.path;
    }
    with_meshes += l.collision_meshes.empty() ? 0 : 1;
  }
  for (const char* body : {"base_link",           "torso",
                           "chest_screen",        "rightShoulder1_link",
                           "rightShoulder2_link", "rightShoulder3_link",
                           "rightElbow_link",     "rightForeArm_link",
                           "rightWrist1_link",    "rightWrist2_link",
                           "rightFinger1_link",   "rightFinger2_link",
                           "hand_tag_plate",      "hand_tag2_plate",
                           "leftShoulder1_link",
                           "leftShoulder2_link",  "leftShoulder3_link",
                           "leftElbow_link",      "leftForeArm_link",
                           "grabPositionHandL",   "head_yaw_link",
                           "head_post_tilt",      "rgbd_transform"}) {
    EXPECT_FALSE(model_.link(model_.link_index(body)).collision_meshes.empty()) << body;
  }
  EXPECT_EQ(with_meshes, 23);
}

TEST_F(ShellyModelTest, ForwardKinematicsOfEveryLinkMatchesKdl) {
  KDL::Tree tree;
  ASSERT_TRUE(kdl_parser::treeFromFile(SHELLY_URDF, tree));
  KDL::TreeFkSolverPos_recursive fk(tree);
  // KDL's tree joint order: its own q_nr per segment; map by joint name.
  std::map<std::string, unsigned> kdl_index;
  for (const auto& [name, element] : tree.getSegments()) {
    const KDL::Joint& j = GetTreeElementSegment(element).getJoint();
    if (j.getType() != KDL::Joint::None) kdl_index[j.getName()] = GetTreeElementQNr(element);
  }
  test::Rng rng(11);
  std::vector<Eigen::Isometry3d> X_RL;
  for (int s = 0; s < 1000; ++s) {
    const Eigen::VectorXd q = rng.Within(model_.lower_limits(), model_.upper_limits());
    model_.ForwardKinematicsAllLinks(q, &X_RL);
    KDL::JntArray kq(tree.getNrOfJoints());
    for (int i = 0; i < model_.num_positions(); ++i)
      kq(kdl_index.at(model_.movable_joint(i).name)) = q[i];
    for (int li = 0; li < model_.num_links(); ++li) {
      KDL::Frame F;
      ASSERT_GE(fk.JntToCart(kq, F, model_.link(li).name), 0);
      const Eigen::Isometry3d X_kdl = test::ToEigen(F);
      ASSERT_LT((X_RL[li].matrix() - X_kdl.matrix()).cwiseAbs().maxCoeff(), 1e-9)
          << model_.link(li).name;
    }
  }
}

// ----------------------------------------------------------------------------- bad input

std::string ErrorOf(const std::string& xml) {
  try {
    RobotModel::FromUrdfString(xml, "test.urdf");
  } catch (const ModelError& e) {
    return e.what();
  }
  return "";
}

TEST(RobotModelBadInput, MissingFileNamesTheFile) {
  try {
    RobotModel::FromUrdfFile("/nonexistent/shelly.urdf");
    FAIL();
  } catch (const ModelError& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/shelly.urdf"), std::string::npos);
  }
}

TEST(RobotModelBadInput, EmptyFileIsAnError) {
  const std::string path = ::testing::TempDir() + "/empty.urdf";
  std::ofstream(path).close();
  EXPECT_THROW(RobotModel::FromUrdfFile(path), ModelError);
}

// A directory used to say "URDF file is empty", /dev/zero and a FIFO read forever.
TEST(RobotModelBadInput, NotARegularFileIsAnErrorNamingIt) {
  for (const std::string& path : test::NotRegularFiles("urdf")) {
    try {
      RobotModel::FromUrdfFile(path);
      ADD_FAILURE() << path << " loaded";
    } catch (const ModelError& e) {
      EXPECT_NE(std::string(e.what()).find("'" + path + "' is not a regular file"),
                std::string::npos)
          << e.what();
    }
  }
}

TEST(RobotModelBadInput, MalformedXmlIsAnError) {
  EXPECT_NE(ErrorOf("<robot name='x'><link name='a'></robot>").find("test.urdf"),
            std::string::npos);
}

const char* kTwoLinks =
    "<robot name='r' xmlns:shelly='s'>%HOME%<link name='a'/><link name='b'/>"
    "<joint name='j' type='revolute'><parent link='a'/><child link='b'/><axis xyz='0 0 1'/>"
    "<limit lower='-1' upper='1' effort='1' velocity='1'/></joint></robot>";

std::string WithHome(const std::string& home) {
  std::string s = kTwoLinks;
  s.replace(s.find("%HOME%"), 6, home);
  return s;
}

TEST(RobotModelBadInput, HomeErrorsNameTheJoint) {
  EXPECT_EQ(ErrorOf(WithHome("<shelly:home j='0.5'/>")), "");
  EXPECT_NE(ErrorOf(WithHome("<shelly:home j='2'/>")).find("j"), std::string::npos);
  EXPECT_NE(ErrorOf(WithHome("<shelly:home k='0'/>")).find("'k'"), std::string::npos);
  EXPECT_NE(ErrorOf(WithHome("<shelly:home j='abc'/>")).find("'j'"), std::string::npos);
  EXPECT_NE(ErrorOf(WithHome("<shelly:home j='nan'/>")).find("'j'"), std::string::npos);
}

// urdfdom parses 1e300 as a joint origin; the model refuses lengths beyond 1000 m, naming the
// joint and the field (a world URDF with a base 1e300 m away ran a task to perception_failed).
TEST(RobotModelBadInput, AJointOriginBeyond1000MetresIsAnErrorNamingTheJoint) {
  std::string s = kTwoLinks;
  s.replace(s.find("%HOME%"), 6, "");
  const std::string origin = "<parent link='a'/>";
  for (const char* xyz : {"1e300 0 0", "0 -1001 0", "0 0 1e308"}) {
    std::string t = s;
    t.replace(t.find(origin), origin.size(), origin + "<origin xyz='" + std::string(xyz) + "'/>");
    EXPECT_EQ(ErrorOf(t), "test.urdf: joint 'j': field 'origin' xyz is beyond 1000 m or not finite") << xyz;
  }
  std::string ok = s;
  ok.replace(ok.find(origin), origin.size(), origin + "<origin xyz='0 999 -1000'/>");
  EXPECT_EQ(ErrorOf(ok), "");
}

// The same for a link's mesh: urdfdom takes a collision origin of 1e300 m (the check then never
// touched that body: `shelly check` said free) and a scale of 1e300 (Eigen's eigen-solver failed
// on its bounding volumes); each is an error naming the file, the link, the element and the
// field. The shipped robot loads (its meshes at scale 1 within a metre of their links).
TEST(RobotModelBadInput, AMeshOriginBeyond1000MetresOrABadScaleIsAnErrorNamingTheLink) {
  std::string s = kTwoLinks;
  s.replace(s.find("%HOME%"), 6, "");
  const std::string link = "<link name='b'/>";
  auto with_mesh = [&](const std::string& element, const std::string& inner) {
    std::string t = s;
    t.replace(t.find(link), link.size(),
              "<link name='b'><" + element + ">" + inner + "</" + element + "></link>");
    return t;
  };
  for (const char* element : {"visual", "collision"}) {
    const std::string where = "test.urdf: link 'b': " + std::string(element) + " mesh 'm.stl': ";
    for (const char* xyz : {"1e300 0 0", "0 -1001 0", "0 0 1e308"}) {
      EXPECT_EQ(ErrorOf(with_mesh(element, "<origin xyz='" + std::string(xyz) +
                                               "'/><geometry><mesh filename='m.stl'/></geometry>")),
                where + "field 'origin' xyz is beyond 1000 m or not finite")
          << element << " " << xyz;
    }
    for (const char* scale : {"1e300 1 1", "1 0 1", "1 1 1001", "1 -2000 1"}) {
      EXPECT_EQ(ErrorOf(with_mesh(element, "<geometry><mesh filename='m.stl' scale='" +
                                               std::string(scale) + "'/></geometry>")),
                where + "field 'scale' is zero, beyond 1000 or not finite")
          << element << " " << scale;
    }
    EXPECT_EQ(ErrorOf(with_mesh(element, "<origin xyz='0 999 -1000'/><geometry><mesh "
                                         "filename='m.stl' scale='0.001 -1 1000'/></geometry>")),
              "")
        << element;
  }
  EXPECT_NO_THROW(RobotModel::FromUrdfFile(SHELLY_URDF));
}

TEST(RobotModelBadInput, UnknownLinkNamesItAndChainNeedsAnAncestor) {
  const RobotModel model = RobotModel::FromUrdfString(WithHome(""), "test.urdf");
  try {
    KinematicChain(model, "a", "hand");
    FAIL();
  } catch (const ModelError& e) {
    EXPECT_NE(std::string(e.what()).find("'hand'"), std::string::npos);
  }
  EXPECT_THROW(KinematicChain(model, "b", "a"), ModelError);
  EXPECT_THROW(model.joint_index("nope"), ModelError);
}

TEST(RobotModelBadInput, WrongConfigurationSizeThrows) {
  const RobotModel model = RobotModel::FromUrdfString(WithHome(""), "test.urdf");
  std::vector<Eigen::Isometry3d> X;
  EXPECT_THROW(model.ForwardKinematicsAllLinks(Eigen::VectorXd::Zero(3), &X),
               std::invalid_argument);
}

}  // namespace
}  // namespace shelly::ik
