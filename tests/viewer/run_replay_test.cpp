// `shelly run --html`'s converter (executor/src/run_replay.cpp): the shipped default task and a
// synthetic run record become the viewer's RunReplay — the task's world robot, its scene, the
// events named as the viewer marks them, and the grasped mug riding with the world robot's
// grasp frame from the lift on.
#include <gtest/gtest.h>

#include <cmath>

#include "run_replay.h"
#include "viewer_test_util.h"

namespace shelly::viewer::test {
namespace {

std::string SourceFile(const std::string& relative) {  // SHELLY_URDF is <src>/meshes/shelly/shelly.urdf
  const std::string urdf = SHELLY_URDF;
  return urdf.substr(0, urdf.rfind("/meshes/")) + "/" + relative;
}

const ik::RobotModel& Model() {
  static const ik::RobotModel model = ik::RobotModel::FromUrdfFile(SHELLY_URDF);
  return model;
}

// Home to the arm at 60 % of its range over 4 s (the model: encoders); the world's true q
// 0.01 rad off on every arm joint; plan, two servo corrections, grasp, lift.
executor::RunRecord Record() {
  executor::RunRecord r;
  r.joint_names = RightArmJoints();
  const Eigen::VectorXd q_end = ArmAt(Model(), 0.6);
  for (int i = 0; i <= 40; ++i) {
    const double a = i / 40.0;
    Eigen::VectorXd q(7);
    for (int k = 0; k < 7; ++k) {
      const int qi = Model().joint(Model().joint_index(RightArmJoints()[k])).q_index;
      q[k] = (1 - a) * Model().home_configuration()[qi] + a * q_end[qi];
    }
    r.t_s.push_back(4.0 * a);
    r.q_model.push_back(q);
    r.q_world.push_back(q.array() + 0.01);
  }
  r.events = {{0.0, "plan", ""}, {1.0, "servo_correction", "1"}, {1.5, "servo_correction", "2"},
              {2.0, "grasp", ""}, {3.0, "lift", "0.10"}};
  return r;
}

TEST(RunReplayOf, TheDefaultTasksWorldRobotSceneEventsAndTheCarriedMug) {
  const executor::TaskSpec spec = executor::ParseTaskFile(SourceFile("executor/tasks/grasp_mug.task"));
  ASSERT_EQ(spec.world, executor::WorldSource::kPerturb);
  const ik::RobotModel world = cli::WorldRobotOf(spec, SHELLY_URDF);
  const ik::RobotModel again = cli::WorldRobotOf(spec, SHELLY_URDF);  // the seed fixes it
  std::vector<Eigen::Isometry3d> X_model, X_world, X_again;
  const Eigen::VectorXd home = Model().home_configuration();
  Model().ForwardKinematicsAllLinks(home, &X_model);
  world.ForwardKinematicsAllLinks(home, &X_world);
  again.ForwardKinematicsAllLinks(home, &X_again);
  const int hand_m = Model().link_index("grasp_frame"), hand_w = world.link_index("grasp_frame");
  const double offset = (X_model[hand_m].translation() - X_world[hand_w].translation()).norm();
  EXPECT_GT(offset, 1e-4);  // perturbed (3 mm per axis per joint) ...
  EXPECT_LT(offset, 0.2);   // ... not another robot
  EXPECT_EQ(X_world[hand_w].matrix(), X_again[hand_w].matrix());

  const executor::RunRecord record = Record();
  const RunReplay replay = cli::RunReplayOf(spec, record, Model(), world);
  std::vector<std::string> events;
  for (const auto& e : replay.events) events.push_back(e.name);
  EXPECT_EQ(events, (std::vector<std::string>{"plan", "servo 1", "servo 2", "grasp", "lift"}));
  std::vector<std::string> objects;
  for (const auto& o : replay.objects) objects.push_back(o.name);
  EXPECT_EQ(objects, (std::vector<std::string>{"table top", "table leg 1", "table leg 2", "table leg 3",
                                                "table leg 4", "cup", "cup handle"}));
  // The table top's upper face at the task's 0.70 m; the mug standing on it at the task's (0.51, -0.37), handle 2.88 rad.
  EXPECT_NEAR(replay.objects[0].X_WO.translation().z() + replay.objects[0].box_size_m.z() / 2, 0.70, 1e-12);
  const Eigen::Isometry3d X_mug0 = replay.objects[5].X_WO;
  EXPECT_TRUE(X_mug0.translation().isApprox(Eigen::Vector3d(0.51, -0.37, 0.75)));
  EXPECT_NEAR(std::atan2(X_mug0.linear()(1, 0), X_mug0.linear()(0, 0)), 2.88, 1e-12);

  // The mug rides with the world's grasp_frame from the lift (t = 3 s) on: its first sample is
  // where it stood, and its pose in grasp_frame stays what it was at the lift.
  ASSERT_EQ(replay.tracks.size(), 2u);
  const ObjectTrack& track = replay.tracks[0];
  EXPECT_EQ(track.object, "cup");
  EXPECT_EQ(replay.tracks[1].object, "cup handle");
  ASSERT_EQ(track.t_s.front(), 3.0);
  EXPECT_EQ(track.t_s.back(), 4.0);
  EXPECT_EQ(track.t_s.size(), 11u);  // the lift, then the record's samples after it
  EXPECT_TRUE(track.X_WO.front().isApprox(X_mug0, 1e-12));
  Eigen::VectorXd q_lift = home, q_end = home;
  for (int k = 0; k < 7; ++k) {
    const int qi = world.joint(world.joint_index(RightArmJoints()[k])).q_index;
    q_lift[qi] = record.q_world[30][k];
    q_end[qi] = record.q_world[40][k];
  }
  world.ForwardKinematicsAllLinks(q_lift, &X_world);
  const Eigen::Isometry3d X_GO = X_world[hand_w].inverse() * X_mug0;
  world.ForwardKinematicsAllLinks(q_end, &X_world);
  EXPECT_TRUE(track.X_WO.back().isApprox(X_world[hand_w] * X_GO, 1e-9));
  EXPECT_GT((track.X_WO.back().translation() - X_mug0.translation()).norm(), 0.01);  // it moved

  // The world robot is solid at the true q (its own model), the ghost at the encoders'.
  const int qi0 = Model().joint(Model().joint_index("rightShoulder1")).q_index;
  EXPECT_DOUBLE_EQ(replay.world.q[5][qi0], record.q_world[5][0]);
  EXPECT_DOUBLE_EQ(replay.model.q[5][qi0], record.q_model[5][0]);
  ASSERT_TRUE(replay.camera.has_value());
  EXPECT_EQ(replay.camera->link, "rgbd_optical_frame");

  const std::string page = TempPath("run.html");
  const HtmlReport report = WriteRunReplayHtml(page, Model(), world, replay);
  EXPECT_EQ(report.frames, 121);  // 4 s at 30 Hz
  EXPECT_GT(report.ghost_parts, 0);
  const nlohmann::json d = PageData(ReadText(page));
  EXPECT_TRUE(d["objects"][5].contains("poses"));
  EXPECT_TRUE(d["objects"][6].contains("poses"));
  EXPECT_FALSE(d["objects"][0].contains("poses"));
}

TEST(RunReplayOf, ARecordThatDoesNotFitTheModelIsNamed) {
  const executor::TaskSpec spec = executor::ParseTaskFile(SourceFile("executor/tasks/grasp_mug.task"));
  executor::RunRecord record = Record();
  record.joint_names[3] = "rightElbo";
  try {
    cli::RunReplayOf(spec, record, Model(), Model());
    ADD_FAILURE() << "no error";
  } catch (const ViewerError& e) {
    EXPECT_EQ(std::string(e.what()).substr(0, 54), "the run's model record: unknown joint 'rightElbo' (not");
  }
  record = Record();
  record.q_world.pop_back();
  try {
    cli::RunReplayOf(spec, record, Model(), Model());
    ADD_FAILURE() << "no error";
  } catch (const ViewerError& e) {
    EXPECT_EQ(std::string(e.what()), "the run's world record: 41 times and 40 rows");
  }
}

}  // namespace
}  // namespace shelly::viewer::test
