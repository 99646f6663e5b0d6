// The problem file format: the committed set parses and covers what the issue asks; errors
// name file:line and the field.
#include <gtest/gtest.h>

#include <set>
#include <string>

#include "planning_problems.h"
#include <octomap/OcTree.h>

#include "tabletop_scene.h"

namespace shelly::planning::bench {
namespace {

TEST(PlanningProblems, CommittedSetCoversTheIssue) {
  const ProblemSet set = ReadProblemSet(SHELLY_PLANNING_PROBLEMS, 7);
  std::set<std::string> cup_positions;
  int octree = 0, from_grasp = 0, free_yaw = 0, shelf = 0;
  std::set<double> table_heights;
  for (const auto& p : set.problems) {
    const SceneSpec& s = set.scene(p.scene);
    for (const auto& c : s.cylinders) {
      cup_positions.insert(std::to_string(c.center.x()) + "," + std::to_string(c.center.y()));
    }
    for (const auto& b : s.boxes) {
      if (b.size.z() <= 0.031 && b.size.x() > 0.3) table_heights.insert(b.center.z());
      if (b.name == "shelf_board") ++shelf;
    }
    if (s.octree_resolution > 0 && !s.voxel_boxes.empty()) ++octree;
    if (p.start.kind != StateSpec::Kind::kHome) ++from_grasp;  // an earlier grasp (q or pose)
    if (p.goal.type == GoalType::kPoseFreeYaw) ++free_yaw;
  }
  EXPECT_GE(cup_positions.size(), 10u);
  EXPECT_GE(table_heights.size(), 3u);
  EXPECT_GE(octree, 1);
  EXPECT_GE(from_grasp, 2);
  EXPECT_GE(free_yaw, 10);
  EXPECT_GE(shelf, 1);
}

void ExpectError(const std::string& text, const std::string& expected) {
  try {
    ParseProblemSet(text, "p.txt", 7);
    ADD_FAILURE() << "no error for:\n" << text;
  } catch (const ProblemError& e) {
    EXPECT_NE(std::string(e.what()).find(expected), std::string::npos) << e.what();
  }
}

TEST(PlanningProblems, ErrorsNameFileLineAndField) {
  ExpectError("scene a\ntable 0.75 x 0\n", "p.txt:2: field 'x': 'x' is not a finite number");
  ExpectError("scene a\ntable 0.75 0.5\n", "p.txt:2: 'table' expects");
  ExpectError("scene a\nproblem p b\n", "p.txt:2: field 'scene': no scene 'b'");
  ExpectError("scene a\nproblem p a\nstart home\n", "p.txt:2: problem 'p' has no 'goal' line");
  ExpectError("scene a\nproblem p a\ngoal q 1 2 3\nstart home\n", "p.txt:3: 'goal' expects: goal q Q1 .. Q7");
  ExpectError("scene a\nproblem p a\nstart home\ngoal pose 0 0 0 0 0 nan\n",
              "p.txt:4: field 'goal pose yaw': 'nan' is not a finite number");
  ExpectError("scene a\nvoxel_box 1 1 1 0 0 0\n", "p.txt:2: 'voxel_box' before 'octree");
  ExpectError("scene a\nwall 1\n", "p.txt:2: unknown keyword 'wall'");
  ExpectError("scene a\nbox b 1 1 1 0 0 0\nbox b 1 1 1 0 0 0\n", "p.txt:3: object 'b' defined twice");
  ExpectError("scene a\nbox b 0 1 1 0 0 0\n", "p.txt:2: field 'size x': 0 is outside");
  ExpectError("# nothing\n", "p.txt: no problem defined");
  ExpectError("scene a\nproblem p a\nstart home\ngoal yaw 0 0 0 0 0 0 0 0 0.5 0.4\n",
              "p.txt:4: field 'yaw max': 0.4 is outside [0.5, 3.14159]");
  EXPECT_THROW(ReadProblemSet("/nonexistent/problems.txt", 7), ProblemError);
  EXPECT_THROW(ReadProblemSet("/tmp", 7), ProblemError);
}

TEST(PlanningProblems, VoxelCountIsLimitedBeforeAnyCellIsBuilt) {
  // A new user's scene: 2 m of boxes at 1 mm (8e9 cells) is refused at its line, at once.
  ExpectError("scene big\noctree 0.001\nvoxel_box 2 2 2 0.5 0 1\n",
              "p.txt:3: scene 'big': its voxel_box lines make 8e+09 cells of 0.001 m");
  ExpectError("scene big\noctree 0.001\nvoxel_box 2 2 2 0.5 0 1\n", "more than the limit of 1e+06");
  // The limit is over the scene: two boxes of 600 000 cells each, the second line is named.
  ExpectError("scene s\noctree 0.01\nvoxel_box 1 1 0.6 0 0 0\nvoxel_box 1 1 0.6 3 0 0\n",
              "p.txt:4: scene 's': its voxel_box lines make 1.2e+06 cells of 0.01 m (this box 600000)");
  // At the limit it parses (1e6 cells, counted, not built).
  const ProblemSet ok = ParseProblemSet(
      "scene s\noctree 0.01\nvoxel_box 1 1 1 0 0 0\nproblem p s\nstart home\ngoal q 0 0 0 0.1 0 0 0\n",
      "p.txt", 7);
  EXPECT_DOUBLE_EQ(ok.scene("s").voxel_cells, 1e6);
  // The count is the voxelisation's: cross-checked against the OctoMap's leaves for boxes
  // on and off the cell grid.
  for (const BoxSpec& b : {BoxSpec{"v", {0.10, 0.06, 0.03}, {0.0, 0.0, 0.015}},
                           BoxSpec{"v", {0.073, 0.041, 0.129}, {0.3217, -0.113, 0.8}},
                           BoxSpec{"v", {0.005, 0.2, 0.2}, {0.0, 0.0, 0.0}}}) {
    const double res = 0.01;
    const auto tree = collision::bench::VoxelizeBoxes({{b.size, b.center}}, res);
    EXPECT_EQ(VoxelBoxCells(b, res), static_cast<double>(tree->getNumLeafNodes()))
        << b.size.transpose() << " at " << b.center.transpose();
  }
}

TEST(PlanningProblems, ParsesEveryKind) {
  const ProblemSet set = ParseProblemSet(
      "scene s  # a comment\n"
      "table 0.7 0.5 -0.1 0.4 0.6\n"
      "box b 0.1 0.2 0.3 1 2 3\n"
      "cylinder c 0.04 0.1 0.3 -0.2 0.8\n"
      "octree 0.02\n"
      "voxel_box 0.1 0.1 0.1 0 0 0\n"
      "problem p s\nstart q 0 0 0 0.1 0 0 0\ngoal yaw 0.3 -0.2 0.22 -0.2 0.8 0 1.5708 0 -0.5 0.7\n"
      "problem r s\nstart pose 0.3 -0.2 0.8 0 1.5708 0\ngoal q 0 0 0 0.2 0 0 0\n",
      "p.txt", 7);
  ASSERT_EQ(set.problems.size(), 2u);
  const SceneSpec& s = set.scene("s");
  EXPECT_EQ(s.boxes.size(), 6u);  // the table's top and legs, and b
  EXPECT_NEAR(s.boxes[0].center.z(), 0.7 - 0.015, 1e-12);
  EXPECT_NEAR(s.boxes[0].size.x(), 0.4, 1e-12);
  EXPECT_EQ(s.cylinders.size(), 1u);
  EXPECT_EQ(s.voxel_boxes.size(), 1u);
  EXPECT_DOUBLE_EQ(s.octree_resolution, 0.02);
  const Goal& g = set.problems[0].goal;
  EXPECT_EQ(g.type, GoalType::kPoseFreeYaw);
  EXPECT_NEAR(g.axis_point_R.x(), 0.3, 1e-12);
  EXPECT_NEAR(g.X_RT.translation().x(), 0.22, 1e-12);
  EXPECT_DOUBLE_EQ(g.yaw_min_rad, -0.5);
  EXPECT_DOUBLE_EQ(g.yaw_max_rad, 0.7);
  EXPECT_DOUBLE_EQ(set.problems[1].goal.yaw_min_rad, -3.14159265358979323846);  // the default
  EXPECT_EQ(set.problems[1].start.kind, StateSpec::Kind::kPose);
  EXPECT_EQ(set.problems[1].goal.type, GoalType::kConfiguration);
  EXPECT_DOUBLE_EQ(set.problems[1].goal.q[3], 0.2);
}

}  // namespace
}  // namespace shelly::planning::bench
