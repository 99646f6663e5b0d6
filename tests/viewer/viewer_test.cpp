// The viewer without a browser: the trajectory CSV (round trip, every error names
// file:line:column), the page's data (sampled poses equal FK, meshes once each, objects from
// the world, OctoMap cells of .bt and .ot ColorOcTree files), and bad input.
#include <gtest/gtest.h>
#include <octomap/ColorOcTree.h>
#include <octomap/OcTree.h>

#include <algorithm>
#include <cstdlib>
#include <fstream>
#include <iterator>
#include <sstream>
#include <array>
#include <cmath>
#include <set>

#include "hostile_text.h"
#include "shelly/collision/world.h"
#include "viewer_test_util.h"

namespace shelly::viewer::test {
namespace {

const ik::RobotModel& Model() {
  static const ik::RobotModel model = ik::RobotModel::FromUrdfFile(SHELLY_URDF);
  return model;
}

std::string ErrorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const ViewerError& e) {
    return e.what();
  }
  return "(no error)";
}

std::string ReadCsvError(const std::string& name, const std::string& text) {
  const std::string path = TempPath(name);
  WriteText(path, text);
  return ErrorOf([&] { ReadTrajectoryCsv(path, Model(), RightArmJoints()); });
}

std::string Header() {
  std::string h = "t";
  for (const auto& n : RightArmJoints()) h += "," + n;
  return h + "\n";
}

TEST(TrajectoryCsv, RoundTripIsExact) {
  const Trajectory tr = Linear(Model(), ArmAt(Model(), 0.7), 2.5, 11);
  const std::string path = TempPath("round.csv");
  WriteTrajectoryCsv(path, Model(), RightArmJoints(), tr);
  EXPECT_EQ(ReadText(path).substr(0, Header().size()), Header());
  const Trajectory back = ReadTrajectoryCsv(path, Model(), RightArmJoints());
  ASSERT_EQ(back.t_s.size(), tr.t_s.size());
  for (std::size_t i = 0; i < tr.t_s.size(); ++i) {
    EXPECT_EQ(back.t_s[i], tr.t_s[i]);
    EXPECT_EQ(back.q[i], tr.q[i]) << "sample " << i;  // 17 digits: exact; others at home
  }
}

// Hostile trajectory files made from a written one (as planning_problems_prefix_test does for
// problem files): every byte prefix either parses — then its samples are the whole file's first
// ones, the last possibly cut inside its last number — or is a ViewerError naming the file and a
// line of the prefix (or saying the file is empty / has no sample); never another exception.
// And NaN, infinities, 1e999, hex, an empty field or two numbers in every field of every sample
// are refused naming that line and column (huge finite values too in a joint's column: outside
// its limits).
TEST(TrajectoryCsv, EveryBytePrefixAndEveryBadFieldNamesFileLineAndColumn) {
  const Trajectory tr = Linear(Model(), ArmAt(Model(), 0.7), 2.5, 4);
  const std::string full_path = TempPath("prefix_full.csv");
  WriteTrajectoryCsv(full_path, Model(), RightArmJoints(), tr);
  const std::string text = ReadText(full_path);
  const std::string path = TempPath("prefix.csv");
  int parsed = 0, refused = 0;
  for (size_t n = 0; n <= text.size(); ++n) {
    const std::string prefix = text.substr(0, n);
    WriteText(path, prefix);
    const int lines = shelly::test::LineCount(prefix);
    try {
      const Trajectory back = ReadTrajectoryCsv(path, Model(), RightArmJoints());
      ++parsed;
      ASSERT_LE(back.t_s.size(), tr.t_s.size()) << n;
      ASSERT_GE(back.t_s.size(), 1u) << n;
      for (size_t i = 0; i + 1 < back.t_s.size(); ++i) {
        EXPECT_EQ(back.t_s[i], tr.t_s[i]) << "prefix " << n << " sample " << i;
        EXPECT_EQ(back.q[i], tr.q[i]) << "prefix " << n << " sample " << i;
      }
    } catch (const ViewerError& e) {
      ++refused;
      const std::string m = e.what();
      if (m.rfind("trajectory file '" + path + "'", 0) == 0) continue;  // empty, no sample
      const int line = shelly::test::LineAfterPath(m, path);
      EXPECT_GE(line, 1) << "prefix " << n << ": " << m;
      EXPECT_LE(line, lines) << "prefix " << n << ": " << m;
    } catch (const std::exception& e) {
      ADD_FAILURE() << "prefix " << n << ": not a ViewerError: " << e.what();
    }
  }
  std::printf("%zu prefixes: %d parsed, %d refused\n", text.size() + 1, parsed, refused);
  EXPECT_GT(parsed, 0);
  EXPECT_GT(refused, 0);

  // Every field of every sample line.
  const std::vector<std::string> lines = shelly::test::LinesOf(text);
  int mutated = 0;
  for (size_t li = 0; li < lines.size(); ++li) {
    if (lines[li].empty() || lines[li][0] == '#' || lines[li][0] == 't') continue;  // not a sample
    std::vector<std::string> fields;
    std::istringstream in(lines[li]);
    for (std::string f; std::getline(in, f, ',');) fields.push_back(f);
    for (size_t c = 0; c < fields.size(); ++c) {
      std::vector<std::string> bad = {"nan", "inf", "-inf", "1e999", "0x10", "", "1 2", "0.1e"};
      if (c > 0) bad.insert(bad.end(), {"1e308", "-1e308"});  // a joint: outside its limits
      for (const std::string& b : bad) {
        const std::string out = shelly::test::WithField(lines, li, fields, c, b, ",");
        const std::string want = path + ":" + std::to_string(li + 1) + ":" + std::to_string(c + 1) + ":";
        WriteText(path, out);
        const std::string got = ErrorOf([&] { ReadTrajectoryCsv(path, Model(), RightArmJoints()); });
        EXPECT_EQ(got.rfind(want, 0), 0u) << "line " << li + 1 << " column " << c + 1 << " = '" << b
                                          << "': " << got;
        ++mutated;
      }
    }
  }
  std::printf("%d mutated fields refused on their line and column\n", mutated);
  EXPECT_GT(mutated, 100);
}

// A world robot's true configuration passes a limit by its backlash: the tolerance admits that
// much and no more; the value is kept as written (not clamped).
TEST(TrajectoryCsv, ALimitToleranceAdmitsBacklashAndNoMore) {
  const ik::Joint& elbow = Model().joint(Model().joint_index("rightElbow"));
  auto csv = [&](const std::string& name, double elbow_q) {
    std::ostringstream v;
    v.precision(17);
    v << elbow_q;
    const std::string path = TempPath(name);
    WriteText(path, Header() + "0,0.1,0.1,0.1," + v.str() + ",0.1,0.1,0.1\n");
    return path;
  };
  const std::string past = csv("past_by_0.03.csv", elbow.lower - 0.03);
  EXPECT_NE(ErrorOf([&] { ReadTrajectoryCsv(past, Model(), RightArmJoints()); }), "(no error)");
  const Trajectory tr = ReadTrajectoryCsv(past, Model(), RightArmJoints(), 0.1);
  ASSERT_EQ(tr.q.size(), 1u);
  EXPECT_EQ(tr.q[0][elbow.q_index], elbow.lower - 0.03);
  const std::string far = csv("past_by_0.2.csv", elbow.upper + 0.2);
  std::ostringstream expected;
  expected << far << ":2:5: joint 'rightElbow' = " << elbow.upper + 0.2 << " is outside its limits ["
           << elbow.lower << ", " << elbow.upper << "] by more than 0.1";
  EXPECT_EQ(ErrorOf([&] { ReadTrajectoryCsv(far, Model(), RightArmJoints(), 0.1); }),
            expected.str());
  EXPECT_NE(ErrorOf([&] { ReadTrajectoryCsv(past, Model(), RightArmJoints(), std::nan("")); }),
            "(no error)");
  EXPECT_NE(ErrorOf([&] { ReadTrajectoryCsv(past, Model(), RightArmJoints(), -1.0); }),
            "(no error)");
}

TEST(TrajectoryCsv, ColumnsInAnyOrderOtherJointsAtHomeCommentsAndBlankLines) {
  const std::string path = TempPath("order.csv");
  WriteText(path,
            "# a comment\n\nt,rightElbow,rightShoulder1,rightShoulder2,rightShoulder3,"
            "rightForeArm,rightWrist1,rightWrist2,head_yaw_joint\n"
            "0, 0.5, 0.1, 0.2, 0.3, 0.4, 0.05, 0.06, 0.2\n\n1.5,0.6,0.1,0.2,0.3,0.4,0.05,0.06,0.25\n");
  const Trajectory tr = [&] {
    try {
      return ReadTrajectoryCsv(path, Model(), RightArmJoints());
    } catch (const ViewerError& e) {
      ADD_FAILURE() << e.what();
      return Trajectory{};
    }
  }();
  ASSERT_EQ(tr.t_s.size(), 2u);
  EXPECT_EQ(tr.t_s[1], 1.5);
  const ik::RobotModel& m = Model();
  EXPECT_EQ(tr.q[0][m.joint(m.joint_index("rightElbow")).q_index], 0.5);
  EXPECT_EQ(tr.q[1][m.joint(m.joint_index("rightElbow")).q_index], 0.6);
  EXPECT_EQ(tr.q[0][m.joint(m.joint_index("rightShoulder1")).q_index], 0.1);
  const int left = m.joint(m.joint_index("leftShoulder1")).q_index;
  EXPECT_EQ(tr.q[0][left], m.home_configuration()[left]);
}

TEST(TrajectoryCsv, ErrorsNameFileLineAndColumn) {
  // Values within every right-arm limit (rightElbow's lower limit is 0.01).
  auto Row = [](const std::string& t) { return t + ",0.1,0.1,0.1,0.5,0.1,0.1,0.1\n"; };
  const std::string row = Row("0");
  std::string bad_header = Header();
  bad_header.replace(bad_header.find("rightElbow"), 10, "rightElbox");
  EXPECT_EQ(ReadCsvError("unknown.csv", bad_header + row),
            TempPath("unknown.csv") + ":1:5: unknown joint 'rightElbox' (not in " +
                Model().source() + ")");
  EXPECT_EQ(ReadCsvError("missing.csv", "t,rightShoulder1,rightShoulder2\n0,0,0\n"),
            TempPath("missing.csv") + ":1:1: missing joint 'rightShoulder3' in the header");
  EXPECT_EQ(ReadCsvError("repeat.csv", "t,rightShoulder1,rightShoulder1\n"),
            TempPath("repeat.csv") + ":1:3: joint 'rightShoulder1' repeats column 2");
  EXPECT_EQ(ReadCsvError("fixed.csv", "t,rightWrist2_link_to_ThandMesh2_pre\n"),
            TempPath("fixed.csv") + ":1:2: joint 'rightWrist2_link_to_ThandMesh2_pre' is fixed in " +
                Model().source());
  EXPECT_EQ(ReadCsvError("first.csv", "time,rightShoulder1\n"),
            TempPath("first.csv") +
                ":1:1: the header's first column must be 't' (seconds), not 'time'");
  EXPECT_EQ(ReadCsvError("short.csv", Header() + row + "0.1,0.1,0.1,0.1\n"),
            TempPath("short.csv") + ":3:5: 4 columns, the header has 8");
  EXPECT_EQ(ReadCsvError("long.csv", Header() + "0,0.1,0.1,0.1,0.5,0.1,0.1,0.1,0.1\n"),
            TempPath("long.csv") + ":2:9: 9 columns, the header has 8");
  EXPECT_EQ(ReadCsvError("nan.csv", Header() + row + "0.1,0.1,0.1,nan,0.5,0.1,0.1,0.1\n"),
            TempPath("nan.csv") + ":3:4: 'rightShoulder3' is not a finite number: 'nan'");
  EXPECT_EQ(ReadCsvError("text.csv", Header() + "0,0.1,0.1,0.1,0x,0.1,0.1,0.1\n"),
            TempPath("text.csv") + ":2:5: 'rightElbow' is not a finite number: '0x'");
  EXPECT_EQ(ReadCsvError("empty_field.csv", Header() + "0,0.1,0.1,0.1,,0.1,0.1,0.1\n"),
            TempPath("empty_field.csv") + ":2:5: 'rightElbow' is not a finite number: ''");
  EXPECT_EQ(ReadCsvError("order.csv", Header() + Row("1") + Row("0.5")),
            TempPath("order.csv") + ":3:1: t = 0.5 s is not after the previous sample's 1 s");
  EXPECT_EQ(ReadCsvError("same.csv", Header() + row + row),
            TempPath("same.csv") + ":3:1: t = 0 s is not after the previous sample's 0 s");
  const ik::Joint& elbow = Model().joint(Model().joint_index("rightElbow"));
  std::ostringstream outside;
  outside << TempPath("limits.csv") << ":2:5: joint 'rightElbow' = " << elbow.upper + 0.5
          << " is outside its limits [" << elbow.lower << ", " << elbow.upper << "]";
  std::ostringstream value;
  value.precision(17);
  value << elbow.upper + 0.5;
  EXPECT_EQ(ReadCsvError("limits.csv", Header() + "0,0.1,0.1,0.1," + value.str() + ",0.1,0.1,0.1\n"),
            outside.str());
  EXPECT_EQ(ReadCsvError("nosample.csv", "# only\n" + Header()),
            "trajectory file '" + TempPath("nosample.csv") + "' has a header and no sample");
  EXPECT_EQ(ReadCsvError("blank.csv", "\n\n"),
            "trajectory file '" + TempPath("blank.csv") + "' is empty (no header)");
  EXPECT_EQ(ErrorOf([] { ReadTrajectoryCsv(TempPath("absent.csv"), Model(), {}); }),
            "trajectory file '" + TempPath("absent.csv") + "' does not exist");
  EXPECT_EQ(ErrorOf([] { ReadTrajectoryCsv(::testing::TempDir(), Model(), {}); }),
            "trajectory file '" + ::testing::TempDir() + "' is a folder, not a file");
}

TEST(Page, SampledPosesAreTheModelsForwardKinematics) {
  const ik::RobotModel& m = Model();
  ReplayScene scene;
  scene.world = Linear(m, ArmAt(m, 0.8), 2.0, 5);   // sample every 0.5 s
  scene.model = Linear(m, ArmAt(m, 0.3), 1.05, 3);  // shorter: holds its last configuration
  scene.frames = {"base_link", "grabPositionHandR", "hand_tag"};
  HtmlOptions options;
  options.sample_rate_hz = 10;
  HtmlReport report;
  const std::string page = RenderReplayHtml(m, scene, options, &report);
  const nlohmann::json d = PageData(page);
  ASSERT_EQ(report.frames, 21);  // 0, 0.1, ..., 2.0
  ASSERT_EQ(d["times"].size(), 21u);
  EXPECT_NEAR(d["times"][20].get<double>(), 2.0, 1e-12);
  const std::vector<std::string> slots = d["slots"];
  ASSERT_EQ(d["robots"].size(), 2u);
  EXPECT_FALSE(d["robots"][0]["ghost"].get<bool>());
  EXPECT_TRUE(d["robots"][1]["ghost"].get<bool>());
  std::vector<Eigen::Isometry3d> X;
  double worst_p = 0, worst_r = 0;
  for (int r = 0; r < 2; ++r) {
    const Trajectory& tr = r == 0 ? *scene.world : *scene.model;
    const std::vector<float> poses = DecodeArray<float>(d["robots"][r]["poses"]);
    ASSERT_EQ(poses.size(), 21 * slots.size() * 7);
    for (int f = 0; f < 21; ++f) {
      // Independent interpolation: the linear trajectory's own formula.
      const double t = f * 0.1, end = tr.t_s.back();
      const double a = std::min(t, end) / end;
      const Eigen::VectorXd q = (1 - a) * tr.q.front() + a * tr.q.back();
      m.ForwardKinematicsAllLinks(q, &X);
      for (std::size_t s = 0; s < slots.size(); ++s) {
        const float* p = &poses[(f * slots.size() + s) * 7];
        const Eigen::Isometry3d& X_WL = X[m.link_index(slots[s])];
        worst_p = std::max(worst_p, (Eigen::Vector3d(p[0], p[1], p[2]) - X_WL.translation()).norm());
        const Eigen::Quaterniond qq(p[6], p[3], p[4], p[5]);
        worst_r = std::max(worst_r, Eigen::AngleAxisd(qq.toRotationMatrix().transpose() *
                                                      X_WL.linear()).angle());
      }
    }
  }
  EXPECT_LT(worst_p, 1e-6);  // float32 of metres
  EXPECT_LT(worst_r, 1e-5);
  // The ghost hides exactly the links the arm's joints do not move (its body would coincide).
  std::set<std::string> hidden, expected_hidden;
  for (const auto& k : d["robots"][1]["hide"]) hidden.insert(slots.at(k.get<int>()));
  const int shoulder = m.joint_index("rightShoulder1");
  int ghost_parts = 0;
  for (const std::string& name : slots) {
    bool moved = false;  // is rightShoulder1 between the root and this link?
    for (int l = m.link_index(name); m.link(l).parent_joint >= 0; l = m.joint(m.link(l).parent_joint).parent_link) {
      moved = moved || m.link(l).parent_joint == shoulder;
    }
    if (!moved) expected_hidden.insert(name);
    if (moved) ghost_parts += static_cast<int>(m.link(m.link_index(name)).visual_meshes.size());
  }
  EXPECT_EQ(hidden, expected_hidden);
  EXPECT_TRUE(d["robots"][0]["hide"].empty());
  EXPECT_EQ(report.ghost_parts, ghost_parts);
  EXPECT_GT(ghost_parts, 5);
  // Frames are slots too.
  std::set<std::string> framed;
  for (const auto& f : d["frames"]) framed.insert(slots.at(f["slot"].get<int>()));
  EXPECT_EQ(framed, (std::set<std::string>{"base_link", "grabPositionHandR", "hand_tag"}));
}

TEST(Page, LastInstantIsAFrameOffTheGrid) {
  ReplayScene scene;
  scene.world = Linear(Model(), ArmAt(Model(), 0.8), 1.05, 2);
  HtmlOptions options;
  options.sample_rate_hz = 4;
  HtmlReport report;
  const nlohmann::json d = PageData(RenderReplayHtml(Model(), scene, options, &report));
  EXPECT_EQ(d["times"], nlohmann::json({0.0, 0.25, 0.5, 0.75, 1.0, 1.05}));
  EXPECT_EQ(report.frames, 6);
}

// Too long a replay is an error giving the frame count; a last sample at 1e308 s (a finite time
// the CSV reader admits) makes the count infinite, which used to print as a negative integer.
TEST(Page, TooManyFramesIsAnErrorGivingTheCount) {
  ReplayScene scene;
  scene.world = Linear(Model(), ArmAt(Model(), 0.8), 3600, 2);
  EXPECT_EQ(ErrorOf([&] { RenderReplayHtml(Model(), scene); }),
            "the replay would have 108001 frames (3600 s at 30 Hz), more than the limit 20000");
  scene.world = Linear(Model(), ArmAt(Model(), 0.8), 1e308, 2);
  EXPECT_EQ(ErrorOf([&] { RenderReplayHtml(Model(), scene); }),
            "the replay would have inf frames (1e+308 s at 30 Hz), more than the limit 20000");
}

TEST(Page, NoTrajectoryIsOneFrameAtHome) {
  const nlohmann::json d = PageData(RenderReplayHtml(Model(), {}));
  EXPECT_EQ(d["times"].size(), 1u);
  ASSERT_EQ(d["robots"].size(), 1u);
  EXPECT_EQ(d["robots"][0]["name"], "robot at home");
}

TEST(Page, EveryRobotMeshOnceAndEveryVisualPartDrawn) {
  const ik::RobotModel& m = Model();
  std::set<std::string> files;
  int parts = 0;
  for (int l = 0; l < m.num_links(); ++l) {
    for (const auto& v : m.link(l).visual_meshes) files.insert(v.path);
    parts += static_cast<int>(m.link(l).visual_meshes.size());
  }
  ASSERT_GT(files.size(), 10u);
  HtmlReport report;
  const nlohmann::json d = PageData(RenderReplayHtml(m, {}, {}, &report));
  EXPECT_EQ(report.meshes, static_cast<int>(files.size()));
  EXPECT_EQ(d["meshes"].size(), files.size());
  EXPECT_EQ(d["parts"].size(), static_cast<std::size_t>(parts));
  // Each embedded mesh decodes to the triangles assimp reads from its file.
  for (const auto& mesh : d["meshes"]) {
    const auto v = DecodeArray<float>(mesh["v"]);
    EXPECT_EQ(v.size(), 3 * mesh["nv"].get<std::size_t>());
    EXPECT_EQ(DecodeArray<std::uint16_t>(mesh["i"]).size(), 3 * mesh["nt"].get<std::size_t>());
  }
}

TEST(Page, ObjectsFromTheWorldKeepTheirSizesAndPoses) {
  collision::World world;
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.translation() << 0.5, -0.2, 0.76;
  world.AddBox("table", {0.6, 0.8, 0.03}, X);
  world.AddCylinder("cup", 0.04, 0.1, X);
  world.AddSphere("ball", 0.03, X);
  world.AddMesh("plate", collision::BoxMesh({0.1, 0.2, 0.01}), X);
  world.AddPlane("floor", {0, 0, 1}, 0.0);
  world.Attach("ball", "grabPositionHandR", Eigen::Isometry3d::Identity(), {});
  std::vector<std::string> skipped;
  const Eigen::VectorXd q = Model().home_configuration();
  const auto objects = ObjectsFromWorld(world, Model(), q, {1, 0, 0, 1}, &skipped);
  ASSERT_EQ(objects.size(), 4u);
  EXPECT_EQ(skipped, std::vector<std::string>{"floor (plane)"});
  EXPECT_EQ(objects[0].shape, Shape::kBox);
  EXPECT_TRUE(objects[0].box_size_m.isApprox(Eigen::Vector3d(0.6, 0.8, 0.03)));
  EXPECT_TRUE(objects[0].X_WO.isApprox(X));
  EXPECT_EQ(objects[1].shape, Shape::kCylinder);
  EXPECT_DOUBLE_EQ(objects[1].radius_m, 0.04);
  EXPECT_DOUBLE_EQ(objects[1].length_m, 0.1);
  EXPECT_EQ(objects[2].shape, Shape::kSphere);
  std::vector<Eigen::Isometry3d> X_WL;
  Model().ForwardKinematicsAllLinks(q, &X_WL);
  EXPECT_TRUE(objects[2].X_WO.isApprox(X_WL[Model().link_index("grabPositionHandR")]));
  EXPECT_EQ(objects[3].shape, Shape::kMesh);
  EXPECT_EQ(objects[3].mesh.triangles.size(), 12u);
  ReplayScene scene;
  scene.objects = objects;
  const nlohmann::json d = PageData(RenderReplayHtml(Model(), scene));
  ASSERT_EQ(d["objects"].size(), 4u);
  EXPECT_EQ(d["objects"][3]["shape"], "mesh");
  EXPECT_EQ(d["meshes"][d["objects"][3]["mesh"].get<int>()]["nt"], 12);
}

TEST(Page, OctoMapCellsFromBtAndColorOt) {
  octomap::OcTree tree(0.02);
  octomap::ColorOcTree color(0.02);
  int expected = 0;
  for (int i = 0; i < 5; ++i) {
    for (int j = 0; j < 3; ++j) {
      const octomap::point3d p(0.4 + 0.02 * i + 0.01, -0.1 + 0.02 * j + 0.01, 0.75 + 0.01 * j);
      tree.updateNode(p, true);
      color.updateNode(p, true);
      color.setNodeColor(p.x(), p.y(), p.z(), 200, static_cast<std::uint8_t>(40 * i), 10);
      ++expected;
    }
  }
  const std::string bt = TempPath("map.bt"), ot = TempPath("map.ot"), plain_ot = TempPath("plain.ot");
  ASSERT_TRUE(tree.writeBinary(bt));
  ASSERT_TRUE(color.write(ot));
  ASSERT_TRUE(tree.write(plain_ot));  // an OcTree in the .ot format
  for (const std::string& path : {bt, ot, plain_ot}) {
    ReplayScene scene;
    scene.octomap_path = path;
    HtmlReport report;
    const nlohmann::json d = PageData(RenderReplayHtml(Model(), scene, {}, &report));
    EXPECT_EQ(report.octomap_cells, expected) << path;
    EXPECT_DOUBLE_EQ(report.octomap_resolution_m, 0.02) << path;
    const auto cells = DecodeArray<float>(d["octomaps"][0]["cells"]);
    const auto rgb = DecodeBase64(d["octomaps"][0]["rgb"]);
    ASSERT_EQ(cells.size(), 4u * expected);
    ASSERT_EQ(rgb.size(), 3u * expected);
    for (int c = 0; c < expected; ++c) {
      EXPECT_NEAR(cells[4 * c + 3], 0.02, 1e-7);
      // Each drawn cell is occupied in the source tree.
      const auto* node = tree.search(cells[4 * c], cells[4 * c + 1], cells[4 * c + 2]);
      ASSERT_NE(node, nullptr);
      EXPECT_TRUE(tree.isNodeOccupied(node));
      if (path == ot) {
        const auto* cn = color.search(cells[4 * c], cells[4 * c + 1], cells[4 * c + 2]);
        EXPECT_EQ(rgb[3 * c], cn->getColor().r);
        EXPECT_EQ(rgb[3 * c + 1], cn->getColor().g);
      }
    }
    EXPECT_EQ(report.octomap_colored, path == ot);
  }
}

// Every byte prefix of an .ot file (OcTree and ColorOcTree) reads the whole map or is a
// ViewerError naming the file: OctoMap's own reader checks neither its stream nor the depth,
// and gave a part of a truncated map without a word (exit 0). A header whose node count is not
// the data's is refused too. Trailing bytes after the tree are OctoMap's to ignore.
// A map's cell size from its header's "res" line: OctoMap drew 1e-300 and 1e300 m cells and
// refused 0, negative, NaN and inf only as "not a binary OctoMap"; each is now an error naming
// the file, the line and the field, in .bt and .ot alike, and [0.001, 1] m (what `shelly map
// --resolution` writes) is read.
TEST(Page, AMapsResolutionOutsideAMillimetreToAMetreNamesTheFileLineAndField) {
  octomap::OcTree tree(0.02);
  for (int i = 0; i < 3; ++i) tree.updateNode(octomap::point3d(0.4 + 0.05 * i, -0.1, 0.75), true);
  const std::string whole_bt = TempPath("res_whole.bt"), whole_ot = TempPath("res_whole.ot");
  ASSERT_TRUE(tree.writeBinary(whole_bt));
  ASSERT_TRUE(tree.write(whole_ot));
  for (const std::string& whole : {whole_bt, whole_ot}) {
    std::ifstream in(whole, std::ios_base::binary);
    const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    const size_t res_at = bytes.find("\nres ") + 5;
    ASSERT_GT(res_at, 5u);
    ASSERT_LT(res_at, bytes.find("\ndata\n"));
    const int line = 1 + static_cast<int>(std::count(bytes.begin(), bytes.begin() + res_at, '\n'));
    const std::string ext = whole.substr(whole.size() - 3);
    const std::string path = TempPath("res_bad" + ext);
    auto with_res = [&](const std::string& v) {
      std::string b = bytes;
      b.replace(res_at, b.find('\n', res_at) - res_at, v);
      WriteText(path, b);
    };
    for (const std::string v : {"0", "-0.01", "nan", "-nan", "inf", "1e-300", "4e-320", "1e300",
                                "1e308", "0.0009", "1.5", "abc", "0.02x", ""}) {
      with_res(v);
      EXPECT_EQ(ErrorOf([&] { ReadOctoMapCells(path); }),
                "map file '" + path + "' line " + std::to_string(line) + ": field 'res': '" + v +
                    "' is not a cell size in [0.001, 1] m")
          << ext << " res " << v;
    }
    for (const double v : {0.001, 0.02, 1.0}) {
      std::ostringstream text;
      text << v;
      with_res(text.str());
      OctoMapCells cells;
      EXPECT_EQ(ErrorOf([&] { cells = ReadOctoMapCells(path); }), "(no error)")
          << ext << " res " << v;
      EXPECT_EQ(cells.resolution_m, v) << ext;
      EXPECT_EQ(cells.cells.size(), 3u) << ext << " res " << v;
    }
  }
}

TEST(Page, EveryBytePrefixOfAnOtFileIsTheWholeMapOrNamesTheFile) {
  octomap::OcTree tree(0.02);
  octomap::ColorOcTree color(0.02);
  for (int i = 0; i < 4; ++i) {
    const octomap::point3d p(0.4 + 0.05 * i, -0.1, 0.75 + 0.03 * i);
    tree.updateNode(p, true);
    color.updateNode(p, true);
  }
  const std::string whole = TempPath("whole.ot"), cut = TempPath("cut.ot");
  for (const bool colored : {false, true}) {
    ASSERT_TRUE(colored ? color.write(whole) : tree.write(whole));
    std::ifstream in(whole, std::ios_base::binary);
    const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    const size_t data = bytes.find("\ndata\n") + 6;
    ASSERT_GT(data, 6u);
    int refused = 0;
    for (size_t n = 0; n <= bytes.size(); ++n) {
      WriteText(cut, bytes.substr(0, n));
      try {
        const OctoMapCells cells = ReadOctoMapCells(cut);
        EXPECT_EQ(n, bytes.size()) << "prefix " << n << " of " << bytes.size() << " read as a map";
        EXPECT_EQ(cells.cells.size(), 4u);
      } catch (const ViewerError& e) {
        ++refused;
        const std::string m = e.what();
        EXPECT_EQ(m.rfind("map file '" + cut + "'", 0), 0u) << m;
        if (n >= data) {
          EXPECT_NE(m.find("is truncated: its tree data ends at byte " + std::to_string(n)), std::string::npos) << m;
        }
      }
    }
    EXPECT_EQ(refused, static_cast<int>(bytes.size()));
    std::string wrong = bytes;
    const size_t size_at = wrong.find("\nsize ") + 6;
    wrong.replace(size_at, wrong.find('\n', size_at) - size_at, "3");
    WriteText(cut, wrong);
    EXPECT_NE(ErrorOf([&] { ReadOctoMapCells(cut); }).find("its header gives 3 nodes, its tree data holds"),
              std::string::npos);
  }
}

TEST(Page, APrunedOctoMapLeafIsOneLargerBox) {
  octomap::OcTree tree(0.02);
  for (int i = 0; i < 2; ++i) {  // the 8 cells of one 4 cm parent: pruned into it
    for (int j = 0; j < 2; ++j) {
      for (int k = 0; k < 2; ++k) tree.updateNode(octomap::point3d(0.01 + 0.02 * i, 0.01 + 0.02 * j, 0.01 + 0.02 * k), true);
    }
  }
  tree.prune();
  ASSERT_EQ(tree.getNumLeafNodes(), 1u);
  const std::string bt = TempPath("pruned.bt");
  ASSERT_TRUE(tree.writeBinary(bt));
  ReplayScene scene;
  scene.octomap_path = bt;
  const nlohmann::json d = PageData(RenderReplayHtml(Model(), scene));
  const auto cells = DecodeArray<float>(d["octomaps"][0]["cells"]);
  ASSERT_EQ(cells.size(), 4u);
  EXPECT_NEAR(cells[0], 0.02, 1e-7);
  EXPECT_NEAR(cells[1], 0.02, 1e-7);
  EXPECT_NEAR(cells[2], 0.02, 1e-7);
  EXPECT_NEAR(cells[3], 0.04, 1e-7);
}

TEST(Page, TheWorldsOctoMapIsDrawnFromItsCollisionGeometry) {
  auto tree = std::make_shared<octomap::OcTree>(0.01);
  for (int i = 0; i < 6; ++i) {
    for (int j = 0; j < 4; ++j) tree->updateNode(octomap::point3d(0.3 + 0.01 * i + 0.005, -0.2 + 0.01 * j + 0.005, 0.755 + 0.01 * (i % 2)), true);
  }
  tree->updateNode(octomap::point3d(0.9, 0.9, 0.9), false);  // a free leaf: not drawn
  std::set<std::array<double, 4>> expected;
  for (auto it = tree->begin_leafs(); it != tree->end_leafs(); ++it) {
    if (tree->isNodeOccupied(*it)) expected.insert({it.getX(), it.getY(), it.getZ(), it.getSize()});
  }
  ASSERT_EQ(expected.size(), 24u);
  collision::World world;
  Eigen::Isometry3d X_WM = Eigen::Isometry3d::Identity();
  X_WM.translation() << 0.02, -0.01, 0.005;
  world.AddBox("table", {0.6, 0.8, 0.03}, Eigen::Isometry3d::Identity());
  world.AddOcTree("octree", tree, X_WM);
  std::vector<std::string> skipped;
  ObjectsFromWorld(world, Model(), Model().home_configuration(), {1, 0, 0, 1}, &skipped);
  EXPECT_EQ(skipped, std::vector<std::string>{"octree (octree)"});
  const std::vector<OctoMapCells> maps = OctoMapsFromWorld(world);
  ASSERT_EQ(maps.size(), 1u);
  EXPECT_EQ(maps[0].source, "octree");
  EXPECT_DOUBLE_EQ(maps[0].resolution_m, 0.01);
  EXPECT_TRUE(maps[0].X_WM.isApprox(X_WM));
  EXPECT_TRUE(maps[0].rgb.empty());
  std::set<std::array<double, 4>> got;
  for (const auto& c : maps[0].cells) got.insert({c[0], c[1], c[2], c[3]});
  EXPECT_EQ(got, expected);  // exactly the tree's occupied leaves

  ReplayScene scene;
  scene.octomaps = maps;
  HtmlReport report;
  const nlohmann::json d = PageData(RenderReplayHtml(Model(), scene, {}, &report));
  EXPECT_EQ(report.octomap_cells, 24);
  EXPECT_DOUBLE_EQ(report.octomap_resolution_m, 0.01);
  ASSERT_EQ(d["octomaps"].size(), 1u);
  EXPECT_EQ(d["octomaps"][0]["source"], "octree");
  EXPECT_EQ(d["octomaps"][0]["X"][12], 0.02);  // the map's pose, column-major
  EXPECT_EQ(d["octomaps"][0]["X"][14], 0.005);
  EXPECT_EQ(DecodeArray<float>(d["octomaps"][0]["cells"]).size(), 4u * 24);
  // A file map and the in-memory one: both drawn, counted together.
  const std::string bt = TempPath("also.bt");
  ASSERT_TRUE(tree->writeBinary(bt));
  scene.octomap_path = bt;
  const nlohmann::json e = PageData(RenderReplayHtml(Model(), scene, {}, &report));
  EXPECT_EQ(e["octomaps"].size(), 2u);
  EXPECT_EQ(e["octomaps"][1]["source"], "also.bt");
  EXPECT_EQ(report.octomap_cells, 48);
}

TEST(Page, InMemoryCellsAreChecked) {
  OctoMapCells m;
  m.source = "m";
  m.resolution_m = 0.01;
  m.cells = {{0, 0, 0, 0.01}, {0.01, 0, 0, 0.01}};
  m.rgb = {{1, 2, 3}};
  ReplayScene scene;
  scene.octomaps = {m};
  EXPECT_EQ(ErrorOf([&] { RenderReplayHtml(Model(), scene); }), "OctoMap 'm': 1 colours for 2 cells");
  m.rgb.clear();
  m.cells[1][3] = 0.0;
  scene.octomaps = {m};
  EXPECT_EQ(ErrorOf([&] { RenderReplayHtml(Model(), scene); }),
            "OctoMap 'm': cell 1 is not finite with a size > 0");
  m.cells[1][3] = 0.01;
  m.resolution_m = std::nan("");
  scene.octomaps = {m};
  EXPECT_EQ(ErrorOf([&] { RenderReplayHtml(Model(), scene); }),
            "OctoMap 'm' resolution must be a finite length > 0, not nan");
}

// The decoded per-frame pose (x y z qx qy qz qw) of slot `slot` of robot `r` at frame f.
Eigen::Isometry3d PoseAt(const std::vector<float>& poses, std::size_t num_slots, std::size_t f,
                         std::size_t slot) {
  const float* P = &poses[(f * num_slots + slot) * 7];
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.translation() << P[0], P[1], P[2];
  X.linear() = Eigen::Quaterniond(P[6], P[3], P[4], P[5]).normalized().toRotationMatrix();
  return X;
}

TEST(Page, TheWorldRobotIsDrawnFromItsOwnModel) {
  const ik::RobotModel world = ik::RobotModel::FromUrdfFile(ShiftedArmUrdf(TempPath("world.urdf"), 0.1));
  ASSERT_EQ(world.num_positions(), Model().num_positions());
  const Eigen::VectorXd q_end = ArmAt(Model(), 0.7);
  ReplayScene scene;
  scene.model = Linear(Model(), q_end, 2.0, 5);
  scene.world = scene.model;  // same encoder and true q: only the models differ
  scene.world_robot = &world;
  HtmlReport report;
  const nlohmann::json d = PageData(RenderReplayHtml(Model(), scene, {}, &report));
  ASSERT_EQ(d["robots"].size(), 2u);
  EXPECT_FALSE(d["robots"][0]["ghost"].get<bool>());
  ASSERT_TRUE(d["robots"][0].contains("parts"));  // its own meshes
  EXPECT_FALSE(d["robots"][1].contains("parts"));
  EXPECT_EQ(report.robot_parts, static_cast<int>(d["robots"][0]["parts"].size()));
  const std::vector<std::string> slots = d["slots"];
  const auto solid = DecodeArray<float>(d["robots"][0]["poses"]);
  const auto ghost = DecodeArray<float>(d["robots"][1]["poses"]);
  const std::vector<double> times = d["times"];
  std::vector<Eigen::Isometry3d> X_world, X_model;
  for (std::size_t f : {std::size_t{0}, times.size() / 2, times.size() - 1}) {
    const double a = times[f] / 2.0;
    const Eigen::VectorXd q = Model().home_configuration() + a * (q_end - Model().home_configuration());
    world.ForwardKinematicsAllLinks(q, &X_world);
    Model().ForwardKinematicsAllLinks(q, &X_model);
    for (std::size_t k = 0; k < slots.size(); ++k) {
      const Eigen::Isometry3d Xs = PoseAt(solid, slots.size(), f, k), Xg = PoseAt(ghost, slots.size(), f, k);
      EXPECT_LT((Xs.matrix() - X_world[world.link_index(slots[k])].matrix()).cwiseAbs().maxCoeff(), 1e-5) << slots[k];
      EXPECT_LT((Xg.matrix() - X_model[Model().link_index(slots[k])].matrix()).cwiseAbs().maxCoeff(), 1e-5) << slots[k];
    }
  }
  // The arm moved 10 cm in the world robot: the ghost shows the arm, not the body.
  const std::vector<int> hidden = d["robots"][1]["hide"];
  for (int k : hidden) EXPECT_EQ(slots[k].rfind("right", 0), std::string::npos) << slots[k];
  EXPECT_GT(report.ghost_parts, 0);
  EXPECT_LT(report.ghost_parts, report.robot_parts);

  // A world robot with other links is refused, naming one.
  WriteText(TempPath("one_link.urdf"), "<robot name=\"r\"><link name=\"base_link\"/></robot>");
  const ik::RobotModel other = ik::RobotModel::FromUrdfFile(TempPath("one_link.urdf"));
  scene.world_robot = &other;
  EXPECT_NE(ErrorOf([&] { RenderReplayHtml(Model(), scene); }).find("the world robot has no link '"),
            std::string::npos);
  ReplayScene no_world;
  no_world.world_robot = &world;
  EXPECT_EQ(ErrorOf([&] { RenderReplayHtml(Model(), no_world); }),
            "a world robot's model is given without its trajectory");
}

TEST(Page, AnObjectTrackIsSampledAtTheFramesWithSlerp) {
  ReplayScene scene;
  scene.world = Linear(Model(), ArmAt(Model(), 0.6), 2.0, 3);
  SceneObject mug;
  mug.name = "mug";
  mug.shape = Shape::kCylinder;
  mug.radius_m = 0.04;
  mug.length_m = 0.1;
  scene.objects = {mug};
  ObjectTrack track;
  track.object = "mug";
  Eigen::Isometry3d A = Eigen::Isometry3d::Identity(), B = Eigen::Isometry3d::Identity();
  A.translation() << 0.4, -0.2, 0.8;
  B.translation() << 0.3, -0.3, 1.0;
  B.linear() = Eigen::AngleAxisd(1.0, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  track.t_s = {1.0, 1.5};
  track.X_WO = {A, B};
  scene.tracks = {track};
  HtmlOptions options;
  options.sample_rate_hz = 10;
  const nlohmann::json d = PageData(RenderReplayHtml(Model(), scene, options));
  ASSERT_TRUE(d["objects"][0].contains("poses"));
  const auto poses = DecodeArray<float>(d["objects"][0]["poses"]);
  const std::vector<double> times = d["times"];
  ASSERT_EQ(times.size(), 21u);
  ASSERT_EQ(poses.size(), 7u * 21);
  auto at = [&](std::size_t f) { return PoseAt(poses, 1, f, 0); };
  EXPECT_TRUE(at(0).isApprox(A, 1e-6));      // before the first sample: the first pose
  EXPECT_TRUE(at(10).isApprox(A, 1e-6));     // t = 1.0
  EXPECT_TRUE(at(20).isApprox(B, 1e-6));     // after the last: the last
  Eigen::Isometry3d mid = Eigen::Isometry3d::Identity();  // t = 1.2: 40 % of the way
  mid.translation() = 0.6 * A.translation() + 0.4 * B.translation();
  mid.linear() = Eigen::AngleAxisd(0.4, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  EXPECT_TRUE(at(12).isApprox(mid, 1e-6));

  scene.tracks[0].object = "cup";
  EXPECT_EQ(ErrorOf([&] { RenderReplayHtml(Model(), scene); }), "track of 'cup': no object of that name");
  scene.tracks = {track, track};
  EXPECT_EQ(ErrorOf([&] { RenderReplayHtml(Model(), scene); }), "object 'mug' has two tracks");
  track.t_s = {1.0, 1.0};
  scene.tracks = {track};
  EXPECT_EQ(ErrorOf([&] { RenderReplayHtml(Model(), scene); }),
            "track of 'mug': sample 1: times must be finite and increasing");
  track.t_s = {1.0};
  scene.tracks = {track};
  EXPECT_EQ(ErrorOf([&] { RenderReplayHtml(Model(), scene); }), "track of 'mug': 1 times and 2 poses");
}

TEST(RunReplay, TwoRobotsEventsFramesAndTheMugsTrack) {
  const ik::RobotModel world = ik::RobotModel::FromUrdfFile(ShiftedArmUrdf(TempPath("world.urdf"), 0.05));
  RunReplay record;
  record.model = Linear(Model(), ArmAt(Model(), 0.6), 4.0, 9);
  record.world = Linear(Model(), ArmAt(Model(), 0.62), 4.0, 9);
  record.events = {{0.0, "plan"}, {1.0, "servo 1"}, {2.0, "servo 2"}, {3.0, "grasp"}, {4.0, "lift"}};
  SceneObject mug;
  mug.name = "mug";
  mug.shape = Shape::kCylinder;
  mug.radius_m = 0.04;
  mug.length_m = 0.1;
  record.objects = {mug};
  ObjectTrack track;
  track.object = "mug";
  track.t_s = {3.0, 4.0};
  Eigen::Isometry3d up = Eigen::Isometry3d::Identity();
  up.translation().z() = 0.1;
  track.X_WO = {Eigen::Isometry3d::Identity(), up};
  record.tracks = {track};
  const std::string page = TempPath("run.html");
  const HtmlReport report = WriteRunReplayHtml(page, Model(), world, record);
  const nlohmann::json d = PageData(ReadText(page));
  EXPECT_EQ(report.bytes, ReadText(page).size());
  EXPECT_EQ(d["robots"][0]["name"], "world robot (true q)");
  EXPECT_EQ(d["robots"][1]["name"], "controller's model (encoders)");
  EXPECT_TRUE(d["robots"][1]["ghost"].get<bool>());
  EXPECT_EQ(d["events"].size(), 5u);
  EXPECT_EQ(d["events"][3]["name"], "grasp");
  std::vector<std::string> frames;
  for (const auto& f : d["frames"]) frames.push_back(f["name"]);
  std::vector<std::string> want = {"grabPositionHandR"};
  for (const char* link : {"grasp_frame", "hand_tag"}) {
    if (Model().has_link(link)) want.push_back(link);
  }
  EXPECT_EQ(frames, want);
  EXPECT_TRUE(d["objects"][0].contains("poses"));
  EXPECT_DOUBLE_EQ(report.end_s, 4.0);
}

TEST(TrajectoryFromSamples, KnownJointsInAnyOrderOthersAtHomeAndBadInputNamed) {
  const std::vector<std::string> joints = {"rightElbow", "rightShoulder1"};
  const Eigen::VectorXd home = Model().home_configuration();
  const Trajectory tr = TrajectoryFromSamples(Model(), joints, {0.0, 0.5},
                                              {Eigen::Vector2d(0.1, 0.2), Eigen::Vector2d(0.3, 0.4)},
                                              "model", "run record");
  ASSERT_EQ(tr.q.size(), 2u);
  Eigen::VectorXd want = home;
  want[Model().joint(Model().joint_index("rightElbow")).q_index] = 0.3;
  want[Model().joint(Model().joint_index("rightShoulder1")).q_index] = 0.4;
  EXPECT_EQ(tr.q[1], want);
  EXPECT_EQ(tr.name, "model");
  auto error = [&](const std::vector<std::string>& j, const std::vector<double>& t,
                   const std::vector<Eigen::VectorXd>& rows) {
    return ErrorOf([&] { TrajectoryFromSamples(Model(), j, t, rows, "m", "rec"); });
  };
  const Eigen::VectorXd r = Eigen::Vector2d(0.1, 0.2);
  EXPECT_EQ(error({"rightElbo", "rightShoulder1"}, {0}, {r}).substr(0, 30), "rec: unknown joint 'rightElbo'");
  EXPECT_EQ(error({"rightElbow", "rightElbow"}, {0}, {r}), "rec: joint 'rightElbow' is named twice");
  EXPECT_EQ(error(joints, {}, {}), "rec: no sample");
  EXPECT_EQ(error(joints, {0, 0}, {r, r}), "rec: sample 1: t = 0 s is not finite and after the previous sample's");
  EXPECT_EQ(error(joints, {0}, {Eigen::Vector3d(0, 0, 0)}), "rec: sample 0: 3 values for 2 joints");
  EXPECT_EQ(error(joints, {0}, {Eigen::Vector2d(std::nan(""), 0)}), "rec: sample 0: joint 'rightElbow' is not finite");
}

TEST(Page, CameraFrustumIsThePinholePyramid) {
  ReplayScene scene;
  CameraView c;
  c.width = 640;
  c.height = 480;
  c.fx = 500;
  c.fy = 400;
  c.cx = 320;
  c.cy = 240;
  c.range_m = 2.0;
  c.X_WC.translation() << 0.1, 0.2, 1.3;
  scene.camera = c;
  const nlohmann::json d = PageData(RenderReplayHtml(Model(), scene));
  EXPECT_EQ(d["camera"]["slot"], -1);
  EXPECT_EQ(d["camera"]["X"][12], 0.1);
  EXPECT_EQ(d["camera"]["X"][14], 1.3);
  const std::vector<double> lines = d["camera"]["lines"];
  ASSERT_EQ(lines.size(), 9u * 6);  // 4 edges from the centre, 4 of the far rectangle, the up mark
  // Segment 0: centre to the corner of pixel (0, 0) at depth 2 m, in C.
  const std::vector<double> first(lines.begin(), lines.begin() + 6);
  EXPECT_EQ(first, (std::vector<double>{0, 0, 0, -320.0 / 500 * 2, -240.0 / 400 * 2, 2}));
  // Segment 5 is the far edge from corner (640, 0) to (640, 480).
  EXPECT_DOUBLE_EQ(lines[3 * 6 + 1], -1.2);
  EXPECT_DOUBLE_EQ(lines[3 * 6 + 4], 1.2);
  c.link = "rgbd_optical_frame";
  scene.camera = c;
  const nlohmann::json e = PageData(RenderReplayHtml(Model(), scene));
  EXPECT_EQ(e["slots"][e["camera"]["slot"].get<int>()], "rgbd_optical_frame");
  c.link = "nowhere";
  scene.camera = c;
  EXPECT_EQ(ErrorOf([&] { RenderReplayHtml(Model(), scene); }),
            "camera 'camera': unknown link 'nowhere'");
}

TEST(Page, BadInputIsNamed) {
  ReplayScene scene;
  scene.octomap_path = TempPath("nothere.bt");
  EXPECT_EQ(ErrorOf([&] { RenderReplayHtml(Model(), scene); }),
            "map file '" + TempPath("nothere.bt") + "' does not exist");
  scene.octomap_path = ::testing::TempDir();  // a folder
  EXPECT_EQ(ErrorOf([&] { RenderReplayHtml(Model(), scene); }),
            "map file '" + ::testing::TempDir() + "' is a folder, not a file");
  WriteText(TempPath("garbage.bt"), "not a map");
  scene.octomap_path = TempPath("garbage.bt");
  EXPECT_EQ(ErrorOf([&] { RenderReplayHtml(Model(), scene); }),
            "map file '" + TempPath("garbage.bt") + "' is not a binary OctoMap");
  WriteText(TempPath("map.png"), "x");
  scene.octomap_path = TempPath("map.png");
  EXPECT_EQ(ErrorOf([&] { RenderReplayHtml(Model(), scene); }),
            "map file '" + TempPath("map.png") + "': the name must end in .bt or .ot");
  scene = {};
  scene.frames = {"no_such_link"};
  EXPECT_NE(ErrorOf([&] { RenderReplayHtml(Model(), scene); })
                .find("unknown frame link 'no_such_link' (known: base_link,"),
            std::string::npos);
  scene = {};
  SceneObject box;
  box.name = "b";
  box.box_size_m = {0.1, std::nan(""), 0.1};
  scene.objects = {box};
  EXPECT_EQ(ErrorOf([&] { RenderReplayHtml(Model(), scene); }),
            "object 'b' box size must be a finite length > 0, not nan");
  scene = {};
  scene.world = Linear(Model(), ArmAt(Model(), 0.5), 1000.0, 2);
  EXPECT_NE(ErrorOf([&] { RenderReplayHtml(Model(), scene); }).find("more than the limit 20000"),
            std::string::npos);
  scene = {};
  scene.world = Linear(Model(), ArmAt(Model(), 0.5), 2.0, 2);
  scene.events = {{2.5, "lift"}};
  EXPECT_EQ(ErrorOf([&] { RenderReplayHtml(Model(), scene); }),
            "event 'lift' at 2.5 s is outside the replay's 0 - 2 s");
  HtmlOptions bad_view;
  bad_view.view_eye_W = bad_view.view_target_W;
  EXPECT_EQ(ErrorOf([&] { RenderReplayHtml(Model(), {}, bad_view); }),
            "the initial view needs finite, distinct eye and target points");
  HtmlOptions bad_rate;
  bad_rate.sample_rate_hz = 0;
  EXPECT_EQ(ErrorOf([&] { RenderReplayHtml(Model(), {}, bad_rate); }),
            "sample rate must be in (0, 1000] Hz");
  HtmlOptions options;
  options.three_dir = TempPath("no-three");
  EXPECT_EQ(ErrorOf([&] { RenderReplayHtml(Model(), {}, options); }),
            "three.js file '" + TempPath("no-three") + "/three.min.js' does not exist");
}

TEST(Page, TextThatWouldEndTheScriptIsEscaped) {
  ReplayScene scene;
  scene.title = "a </script><b>";
  scene.events = {{0.0, "</script>"}};
  const std::string page = RenderReplayHtml(Model(), scene);
  EXPECT_EQ(page.find("</script><b>"), std::string::npos);
  EXPECT_NE(page.find("<title>a &lt;/script&gt;&lt;b&gt;</title>"), std::string::npos);
  const nlohmann::json d = PageData(page);
  EXPECT_EQ(d["events"][0]["name"], "</script>");
  EXPECT_EQ(d["title"], "a </script><b>");
}

}  // namespace
}  // namespace shelly::viewer::test
