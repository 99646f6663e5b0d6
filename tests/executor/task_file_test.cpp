// The task-file parser: every statement's known answer, and hostile input refused naming
// file:line and the field (NaN, 1e300, an empty file, a truncated line, an unknown object,
// duplicate names, declarations after commands, ...).
#include "shelly/executor/task_file.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <utility>

#include "not_regular_files.h"
#include "shelly/executor/simulated_shelly.h"

namespace shelly::executor {
namespace {

const char* kGood = R"(# a full task
model default
world perturb sigma_t 0.003 sigma_r 0.01 seed 7   # realistic miscalibration
backlash rightElbow 0.03 rightWrist1 0
camera true 580 581 319.5 239.5
camera assumed 575 575 320 240
seed 9
table 0.50 -0.15 0.70 0.60 0.80
mug cup1 0.40 -0.20 0.70 -2.0
box b1 0.6 0.0 0.70 0.1 0.1 0.2 0.3
shelf s1 0.8 0.2 0.0 0.4 0.3 1.0 0

look
grasp cup1
lift 0.12
place 0.40 -0.10 0.70
move pose6d 0.3 -0.2 0.9 0 1.5708 0
move alignaxis 0 0 1 1 0 0
move advanceaxis 0 0 1 -0.05
home
)";

std::string ErrorOf(const std::string& text, const std::string& file = "t.task") {
  try {
    ParseTaskText(text, file);
  } catch (const TaskFileError& e) {
    return e.what();
  }
  return "(no error)";
}

TEST(TaskFile, ParsesEveryStatement) {
  const TaskSpec s = ParseTaskText(kGood, "dir/t.task");
  EXPECT_EQ(s.model_urdf, "");
  EXPECT_EQ(s.world, WorldSource::kPerturb);
  EXPECT_DOUBLE_EQ(s.sigma_t_m, 0.003);
  EXPECT_DOUBLE_EQ(s.sigma_r_rad, 0.01);
  EXPECT_EQ(s.world_seed, 7u);
  auto defaults = DefaultBacklash();
  EXPECT_EQ(s.backlash_rad.size(), defaults.size());
  EXPECT_DOUBLE_EQ(s.backlash_rad.at("rightElbow"), 0.03);
  EXPECT_DOUBLE_EQ(s.backlash_rad.at("rightWrist1"), 0.0);
  EXPECT_DOUBLE_EQ(s.backlash_rad.at("rightShoulder2"), defaults.at("rightShoulder2"));
  ASSERT_TRUE(s.camera_true && s.camera_assumed);
  EXPECT_DOUBLE_EQ(s.camera_true->fy, 581);
  EXPECT_DOUBLE_EQ(s.camera_assumed->cx, 320);
  EXPECT_EQ(s.seed, 9u);
  ASSERT_TRUE(s.table);
  EXPECT_DOUBLE_EQ(s.table->top_z_m, 0.70);
  EXPECT_DOUBLE_EQ(s.table->sy_m, 0.80);
  ASSERT_EQ(s.objects.size(), 3u);
  EXPECT_EQ(s.objects[0].kind, TaskObjectKind::kMug);
  EXPECT_EQ(s.objects[0].line, 9);
  EXPECT_DOUBLE_EQ(s.objects[0].yaw_rad, -2.0);
  EXPECT_TRUE(s.objects[0].p_W.isApprox(Eigen::Vector3d(0.40, -0.20, 0.70)));
  EXPECT_EQ(s.objects[1].kind, TaskObjectKind::kBox);
  EXPECT_TRUE(s.objects[1].size.isApprox(Eigen::Vector3d(0.1, 0.1, 0.2)));
  EXPECT_EQ(s.objects[2].kind, TaskObjectKind::kShelf);
  ASSERT_EQ(s.commands.size(), 8u);
  EXPECT_EQ(s.commands[0].type, TaskCommandType::kLook);
  EXPECT_EQ(s.commands[0].line, 13);
  EXPECT_EQ(s.commands[1].object, "cup1");
  EXPECT_DOUBLE_EQ(s.commands[2].distance_m, 0.12);
  EXPECT_TRUE(s.commands[3].xyz.isApprox(Eigen::Vector3d(0.40, -0.10, 0.70)));
  EXPECT_DOUBLE_EQ(s.commands[4].rpy.y(), 1.5708);
  EXPECT_TRUE(s.commands[5].target.isApprox(Eigen::Vector3d::UnitX()));
  EXPECT_DOUBLE_EQ(s.commands[6].distance_m, -0.05);
  EXPECT_EQ(s.commands[7].type, TaskCommandType::kHome);
}

TEST(TaskFile, DefaultsAndRelativePaths) {
  const TaskSpec s = ParseTaskText(
      "model robot/my.urdf\nworld urdf /abs/world.urdf\nbacklash none\nlook\nhome\n",
      "tasks/a.task");
  EXPECT_EQ(s.model_urdf, "tasks/robot/my.urdf");
  EXPECT_EQ(s.world, WorldSource::kUrdf);
  EXPECT_EQ(s.world_urdf, "/abs/world.urdf");
  EXPECT_TRUE(s.backlash_rad.empty());
  EXPECT_FALSE(s.camera_true.has_value());
  const TaskSpec d = ParseTaskText("table 0.5 0 0.7 0.6 0.8\nmug m 0.4 -0.2 0.7 0\nlook\ngrasp m\nlift\n", "b.task");
  EXPECT_EQ(d.world, WorldSource::kModel);
  EXPECT_EQ(d.backlash_rad, DefaultBacklash());
  EXPECT_DOUBLE_EQ(d.commands[2].distance_m, 0.10);
  EXPECT_EQ(d.seed, 1u);
}

// The controller's belief of the dead-bands is its own line, never the world's `backlash`: the
// nominal widths unless `assumed backlash` says otherwise (the rule of two robots).
TEST(TaskFile, AssumedBacklashIsTheControllersOwnLine) {
  const TaskSpec world_only = ParseTaskText("backlash none\nlook\n", "a.task");
  EXPECT_TRUE(world_only.backlash_rad.empty());
  EXPECT_FALSE(world_only.assumed_backlash_rad.has_value());  // the runner: DefaultBacklash()
  const TaskSpec scaled = ParseTaskText(
      "backlash rightElbow 0.08\nassumed backlash rightElbow 0.05 rightWrist2 0\nlook\n", "b.task");
  EXPECT_DOUBLE_EQ(scaled.backlash_rad.at("rightElbow"), 0.08);
  ASSERT_TRUE(scaled.assumed_backlash_rad.has_value());
  EXPECT_DOUBLE_EQ(scaled.assumed_backlash_rad->at("rightElbow"), 0.05);
  EXPECT_DOUBLE_EQ(scaled.assumed_backlash_rad->at("rightWrist2"), 0.0);
  EXPECT_DOUBLE_EQ(scaled.assumed_backlash_rad->at("rightShoulder2"),
                   DefaultBacklash().at("rightShoulder2"));
  EXPECT_TRUE(ParseTaskText("assumed backlash none\nlook\n", "c.task").assumed_backlash_rad->empty());
  EXPECT_EQ(*ParseTaskText("assumed backlash default\nlook\n", "d.task").assumed_backlash_rad,
            DefaultBacklash());
  const std::pair<const char*, const char*> errors[] = {
      {"assumed backlash rightElbow\nlook\n", "t.task:1: RAD of rightElbow: missing"},
      {"assumed gears none\nlook\n", "t.task:1: field 2: expected 'backlash', got 'gears'"},
      {"assumed backlash none\nassumed backlash default\nlook\n",
       "t.task:2: assumed backlash: declared twice (first at line 1)"},
      {"assumed backlash headYaw 0.01\nlook\n", "t.task:1: JOINT 'headYaw': not a motor"},
      {"assumed backlash none extra\nlook\n", "t.task:1: field 4 'extra': unexpected extra field"},
      {"look\nassumed backlash none\n", "t.task:2: assumed: a declaration after the first command"},
  };
  for (const auto& [text, expected] : errors) {
    const std::string e = ErrorOf(text);
    EXPECT_EQ(e.rfind(expected, 0), 0u) << "input:\n" << text << "\ngot: " << e;
  }
}

TEST(TaskFile, HostileInputNamesFileLineAndField) {
  const std::string decl = "table 0.5 0 0.7 0.6 0.8\n";
  struct Case {
    std::string text, expected;
  };
  const std::vector<Case> cases = {
      {"", "t.task:0: commands: the file is empty"},
      {"# only a comment\n\n", "t.task:2: commands: no commands"},
      {decl, "t.task:1: commands: no commands"},
      {"mug m 0.4 nan 0.7 0\nlook\n", "t.task:1: Y: 'nan' is not a decimal number"},
      {"mug m 0.4 -0.2 1e300 0\nlook\n", "t.task:1: Z: '1e300' is outside [-5, 5] m"},
      {"mug m 0.4 -0.2 1e999 0\nlook\n", "t.task:1: Z: '1e999' is not a finite number"},
      {"mug m 0.4 inf 0.7 0\nlook\n", "t.task:1: Y: 'inf' is not a decimal number"},
      {"mug m 0.4 0x10 0.7 0\nlook\n", "t.task:1: Y: '0x10' is not a decimal number"},
      {"mug m 0.4 -0.2\nlook\n", "t.task:1: Z: missing"},
      {"mug m 0.4 -0.2 0.7\nlook\n", "t.task:1: HANDLE_YAW: missing"},
      {"mug m 0.4 -0.2 0.7 0 5\nlook\n", "t.task:1: field 7 '5': unexpected extra field"},
      {"mug m 0.4 -0.2 0.7 0\nbox m 0.4 0 0.7 0.1 0.1 0.1 0\nlook\n",
       "t.task:2: NAME 'm': already the name of the object at line 1"},
      {"mug m 0.4 -0.2 0.7 0\nlook\ngrasp cup\n", "t.task:3: NAME 'cup': no object of that name"},
      {"box b 0.4 0 0.7 0.1 0.1 0.1 0\nlook\ngrasp b\n", "t.task:3: NAME 'b': not a mug"},
      {"mug m 0.4 -0.2 0.7 0\ngrasp m\n", "t.task:2: grasp: needs a 'look' before it"},
      {"look\nlift\n", "t.task:2: lift: needs a 'grasp' before it"},
      {"look\nplace 0 0 1\n", "t.task:2: place: needs a 'grasp' before it"},
      {"look\ntable 0.5 0 0.7 0.6 0.8\n", "t.task:2: table: a declaration after the first command"},
      {decl + decl + "look\n", "t.task:2: table: declared twice (first at line 1)"},
      {"world perturb sigma_t 0.003 sigma_r 0.01\nlook\n", "t.task:1: seed: missing"},
      {"world perturb sigma_t -1 sigma_r 0.01 seed 1\nlook\n",
       "t.task:1: sigma_t: '-1' is outside"},
      {"world perturb sigma 0.003 sigma_r 0.01 seed 1\nlook\n",
       "t.task:1: field 3: expected 'sigma_t', got 'sigma'"},
      {"world perturb sigma_t 0 sigma_r 0 seed -3\nlook\n", "t.task:1: seed: '-3' is not a seed"},
      {"world perturb sigma_t 0 sigma_r 0 seed 18446744073709551616\nlook\n",
       "t.task:1: seed: '18446744073709551616' is above"},
      {"world file x.urdf\nlook\n", "t.task:1: SOURCE: 'file' is neither"},
      {"world urdf a.urdf\nworld urdf b.urdf\nlook\n", "t.task:2: world: declared twice"},
      {"backlash rightElbow\nlook\n", "t.task:1: RAD of rightElbow: missing"},
      {"backlash headYaw 0.01\nlook\n", "t.task:1: JOINT 'headYaw': not a motor"},
      {"backlash rightElbow 0.01 rightElbow 0.02\nlook\n",
       "t.task:1: JOINT 'rightElbow': given twice"},
      {"camera true 580 580 320\nlook\n", "t.task:1: CY: missing"},
      {"camera true 0 580 320 240\nlook\n", "t.task:1: FX: '0' is outside"},
      {"camera fake 580 580 320 240\nlook\n", "t.task:1: field 2: 'fake' is neither"},
      {"look\nmove pose6d 0.3 -0.2 0.9 0 1.57\n", "t.task:2: YAW: missing"},
      {"look\nmove alignaxis 0 0 0 1 0 0\n", "t.task:2: AX..AZ: a direction, not the zero vector"},
      {"look\nmove advanceaxis 0 0 1 2\n", "t.task:2: D: '2' is outside [-0.5, 0.5] m"},
      {"look\nmove spin 1\n", "t.task:2: TARGET: 'spin' is not pose6d"},
      {"look\nfly\n", "t.task:2: keyword 'fly': unknown"},
      {"mug m/1 0.4 -0.2 0.7 0\nlook\n", "t.task:1: NAME: 'm/1' has a character"},
      {"look\nhome now\n", "t.task:2: field 2 'now': unexpected extra field"},
      {"look\nlift 0\n", "t.task:2: M: '0' is outside"},
      {std::string("look\nho\0me\n", 11), "t.task:2: line: contains a NUL byte"},
      {"look\nho\x1bme\n", "t.task:2: line: contains the control byte 0x1B at column 3"},
      {"look\x7f\n", "t.task:1: line: contains the control byte 0x7F at column 5"},
      // Bytes >= 0x80 are not echoed to the terminal as they are (C1 controls, broken UTF-8).
      {"look\nfl\xc2\x9by\n", "t.task:2: keyword 'fl\\xC2\\x9By': unknown"},
      {"look\nlift 0.1\xff\n", "t.task:2: M: '0.1\\xFF' is not a decimal number"},
      // A mug stands on something, its whole base on it (a new user's trial).
      {decl + "mug m 1.5 0 0.7 0\nlook\n",
       "t.task:2: X Y: mug 'm': its base (radius 0.040 m, centre (1.500, 0.000)) is not wholly on "
       "what is at its height: the table's top spans x 0.200..0.800, y -0.400..0.400 m"},
      {decl + "mug m 0.78 0 0.7 0\nlook\n", "t.task:2: X Y: mug 'm': its base"},  // over the edge
      {decl + "mug m 0.5 0 0.9 0\nlook\n",
       "t.task:2: Z: mug 'm': its bottom at 0.900 m stands on nothing (the floor at 0.000 m, the "
       "table's top at 0.700 m)"},
      {decl + "mug m 0.5 0 0.65 0\nlook\n", "t.task:2: Z: mug 'm': its bottom at 0.650 m"},  // sunk
      {"mug m 0.0 -0.15 0.8 0\nlook\n",  // in the air at the robot's shoulder, no table
       "t.task:1: Z: mug 'm': its bottom at 0.800 m stands on nothing (the floor at 0.000 m)"},
      {"box b 0.5 0 0.7 0.3 0.1 0.1 1.5707963\nmug m 0.6 0 0.8 0\nlook\n",
       "t.task:2: X Y: mug 'm': its base (radius 0.040 m, centre (0.600, 0.000)) is not wholly on "
       "what is at its height: the top of box 'b' is 0.300 x 0.100 m centred at (0.500, 0.000) "
       "turned 1.571 rad"},
  };
  for (const auto& c : cases) {
    const std::string e = ErrorOf(c.text);
    EXPECT_EQ(e.rfind(c.expected, 0), 0u) << "input:\n" << c.text << "\ngot: " << e;
  }
}

TEST(TaskFile, MugsStandOnTheFloorTheTableABoxOrAShelfBoard) {
  const std::string table = "table 0.5 0 0.7 0.6 0.8\n";
  for (const std::string& text : {
           table + "mug m 0.5 0 0.7 0\n",           // on the table
           table + "mug m 0.755 0.355 0.7005 0\n",  // at its corner, 0.5 mm up
           std::string("mug m 0.0 1.0 0 0\n"),      // on the floor
           table + "box b 0.5 0 0.7 0.2 0.2 0.1 0.3\nmug m 0.5 0 0.8 0\n",  // on a box
           // on a box turned 90 degrees: 0.3 m long along y in base_link
           table + "box b 0.5 0 0.7 0.3 0.1 0.1 1.5707963\nmug m 0.5 0.1 0.8 0\n",
           std::string("shelf s 0.8 0.2 0.0 0.4 0.3 1.0 0\nmug m 0.8 0.2 1.0 0\n"),  // its board
       }) {
    EXPECT_NO_THROW(ParseTaskText(text + "look\n", "t.task")) << text << ErrorOf(text + "look\n");
  }
}

TEST(TaskFile, ModelAndWorldLinesAreKept) {
  const TaskSpec s = ParseTaskText(kGood, "dir/t.task");
  EXPECT_EQ(s.model_line, 2);
  EXPECT_EQ(s.world_line, 3);
  const TaskSpec d = ParseTaskText("look\n", "b.task");
  EXPECT_EQ(d.model_line, 0);
  EXPECT_EQ(d.world_line, 0);
}

TEST(TaskFile, AFolderIsNotATaskFile) {
  const std::string dir = ::testing::TempDir();
  try {
    ParseTaskFile(dir);
    FAIL() << "no error";
  } catch (const TaskFileError& e) {
    EXPECT_EQ(std::string(e.what()), dir + ":0: file: is a folder, not a task file");
  }
}

// /dev/zero (read forever), a FIFO (the open blocks), a symlink to /dev/zero and a file over the
// 1 MiB limit are refused before they are read, naming the path (a new user's hostile trial:
// `shelly run /dev/zero` used to read until memory ran out).
TEST(TaskFile, NotRegularOrHugeFilesAreRefusedBeforeReading) {
  for (const std::string& path : test::NotRegularFiles("task", ".task")) {
    try {
      ParseTaskFile(path);
      FAIL() << "no error for " << path;
    } catch (const TaskFileError& e) {
      const std::string want = std::filesystem::is_directory(path)
                                   ? path + ":0: file: is a folder, not a task file"
                                   : path + ":0: file: is not a regular file";
      EXPECT_EQ(std::string(e.what()), want);
    }
  }
  const std::string huge = ::testing::TempDir() + "/huge.task";
  {
    std::ofstream out(huge);
    out << "look\n";
  }
  std::filesystem::resize_file(huge, (1 << 20) + 1);
  try {
    ParseTaskFile(huge);
    FAIL() << "no error";
  } catch (const TaskFileError& e) {
    EXPECT_EQ(std::string(e.what()),
              huge + ":0: file: is 1048577 bytes, more than a task file's limit of 1048576 (1 MiB)");
  }
  std::filesystem::remove(huge);
}

TEST(TaskFile, ErrorCarriesItsParts) {
  try {
    ParseTaskText("look\n\nlift 0.1\n", "x.task");
    FAIL() << "no error";
  } catch (const TaskFileError& e) {
    EXPECT_EQ(e.file(), "x.task");
    EXPECT_EQ(e.line(), 3);
    EXPECT_EQ(e.field(), "lift");
  }
}

TEST(TaskFile, MissingFileIsAnError) {
  try {
    ParseTaskFile("/nonexistent/dir/none.task");
    FAIL() << "no error";
  } catch (const TaskFileError& e) {
    EXPECT_EQ(std::string(e.what()), "/nonexistent/dir/none.task:0: file: cannot be read");
  }
}

// The shipped tasks parse (they are what `shelly run` runs by default).
TEST(TaskFile, ShippedTasksParse) {
  for (const char* name : {"grasp_mug.task", "grasp_mug_screen.task"}) {
    const std::string path = std::string(SHELLY_SOURCE_DIR) + "/executor/tasks/" + name;
    const TaskSpec s = ParseTaskFile(path);
    EXPECT_EQ(s.world, WorldSource::kPerturb) << name;
    EXPECT_TRUE(s.table.has_value()) << name;
    ASSERT_GE(s.commands.size(), 3u) << name;
    EXPECT_EQ(s.commands[1].type, TaskCommandType::kGrasp) << name;
  }
}

}  // namespace
}  // namespace shelly::executor

namespace shelly::executor {
namespace {

// `calibrate`: no arguments, at most once, before the first look.
TEST(TaskFile, CalibrateComesOnceBeforeTheLook) {
  const TaskSpec s = ParseTaskText("mug m 0.4 -0.2 0 0\ncalibrate\nlook\ngrasp m\n", "t.task");
  ASSERT_EQ(s.commands.size(), 3u);
  EXPECT_EQ(s.commands[0].type, TaskCommandType::kCalibrate);
  EXPECT_EQ(s.commands[0].line, 2);
  EXPECT_STREQ(ToString(TaskCommandType::kCalibrate), "calibrate");
  EXPECT_EQ(ErrorOf("look\ncalibrate\n"),
            "t.task:2: calibrate: must come before the first 'look' (the look maps with the model)");
  EXPECT_EQ(ErrorOf("calibrate\ncalibrate\nlook\n"), "t.task:2: calibrate: only once per task");
  EXPECT_NE(ErrorOf("calibrate 5\nlook\n").find("t.task:1: field 2 '5': unexpected extra field"),
            std::string::npos)
      << ErrorOf("calibrate 5\nlook\n");
}

}  // namespace
}  // namespace shelly::executor

namespace shelly::executor {
namespace {

// task_file.h: object names "at most 64 characters": 64 is read, 65 is refused naming the line.
TEST(TaskFile, AnObjectNameIsAtMost64Characters) {
  const std::string n64(64, 'm'), n65(65, 'm');
  const std::string table = "table 0.5 0 0.7 0.6 0.8\n";
  const TaskSpec s =
      ParseTaskText(table + "mug " + n64 + " 0.4 -0.2 0.7 0\nlook\ngrasp " + n64 + "\n", "t.task");
  ASSERT_EQ(s.commands.size(), 2u);
  EXPECT_EQ(s.commands[1].object, n64);
  const std::string e = ErrorOf(table + "mug " + n65 + " 0.4 -0.2 0.7 0\nlook\n");
  EXPECT_EQ(e.rfind("t.task:2: NAME", 0), 0u) << e;
  EXPECT_NE(e.find("longer than 64 characters"), std::string::npos) << e;
}

// task_file.h: a mug stands on a face when "its bottom [is] within 1 mm of" it: 0.9 mm above or
// below the table's top is read, 1.1 mm is refused (field Z).
TEST(TaskFile, AMugStandsOnAFaceWithin1mmOfIt) {
  const std::string table = "table 0.5 0 0.7 0.6 0.8\n";
  for (const char* z : {"0.7009", "0.6991"}) {
    const TaskSpec s = ParseTaskText(table + "mug m 0.4 -0.2 " + z + " 0\nlook\n", "t.task");
    EXPECT_EQ(s.objects.size(), 1u) << z;
  }
  for (const char* z : {"0.7011", "0.6989"}) {
    const std::string e = ErrorOf(table + "mug m 0.4 -0.2 " + z + " 0\nlook\n");
    EXPECT_EQ(e.rfind("t.task:2: Z: mug 'm': its bottom at", 0), 0u) << z << ": " << e;
  }
}

}  // namespace
}  // namespace shelly::executor
