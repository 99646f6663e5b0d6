// The page in a real browser: Debian's chromium, headless, offline (file://, a private
// profile under TEST_TMPDIR), WebGL through SwiftShader. The page reports readiness, counts
// and script errors into the DOM (read with --dump-dom); screenshots of the first and last
// frame are compared with the arm's silhouette projected here, independently of three.js.
// A missing chromium is a failure, not a skip.
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <array>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <octomap/OcTree.h>
#include <regex>

#include "shelly/collision/geometry.h"
#include "viewer_test_util.h"

namespace shelly::viewer::test {
namespace {

constexpr int kWidth = 640, kHeight = 480;
const Eigen::Vector3d kEye(2.2, -1.9, 1.7), kTarget(0.25, -0.15, 0.85);
constexpr double kFovDeg = 40.0;
const cv::Vec3b kBackground(0x28, 0x22, 0x1e);  // BGR of the page's clear colour #1e2228

const ik::RobotModel& Model() {
  static const ik::RobotModel model = ik::RobotModel::FromUrdfFile(SHELLY_URDF);
  return model;
}

std::string Chromium() {
  if (const char* env = std::getenv("SHELLY_CHROMIUM")) return env;
  for (const char* path : {"/usr/bin/chromium", "/usr/bin/chromium-browser"}) {
    if (::access(path, X_OK) == 0) return path;
  }
  return "";
}

// Runs chromium on `url` with `extra` flags; returns its stdout (the DOM for --dump-dom).
std::string RunChromium(const std::string& url, const std::string& extra, int* status) {
  static int run = 0;
  const std::string profile = TempPath("chromium-profile-" + std::to_string(run++));
  const std::string log = profile + ".log";
  const std::string command = "timeout 60 '" + Chromium() +
                              "' --headless --no-sandbox --no-first-run --disable-extensions "
                              "--use-angle=swiftshader --enable-unsafe-swiftshader "
                              "--hide-scrollbars --mute-audio --user-data-dir='" + profile +
                              "' --window-size=" + std::to_string(kWidth) + "," +
                              std::to_string(kHeight) + " " + extra + " '" + url + "' 2>'" +
                              log + "'";
  FILE* pipe = ::popen(command.c_str(), "r");
  if (pipe == nullptr) {
    *status = -1;
    return "";
  }
  std::string out;
  std::array<char, 65536> buffer{};
  std::size_t n;
  while ((n = std::fread(buffer.data(), 1, buffer.size(), pipe)) > 0) out.append(buffer.data(), n);
  *status = ::pclose(pipe);
  if (*status != 0) out += "\n[chromium log]\n" + ReadText(log);
  return out;
}

struct PageStatus {
  std::map<std::string, std::string> data;  // data-* attributes of #status
  std::string errors;                        // text of #errors
};

PageStatus DumpDom(const std::string& page, const std::string& fragment) {
  int status = 0;
  const std::string dom =
      RunChromium("file://" + page + fragment, "--virtual-time-budget=10000 --dump-dom", &status);
  EXPECT_EQ(status, 0) << dom;
  PageStatus s;
  const std::regex element("<div id=\"status\"([^>]*)>");
  std::smatch m;
  if (!std::regex_search(dom, m, element)) {
    ADD_FAILURE() << "no #status element in the DOM:\n" << dom.substr(0, 2000);
    return s;
  }
  const std::string attrs = m[1];
  const std::regex attr("data-([a-z-]+)=\"([^\"]*)\"");
  for (auto it = std::sregex_iterator(attrs.begin(), attrs.end(), attr); it != std::sregex_iterator(); ++it) {
    s.data[(*it)[1]] = (*it)[2];
  }
  const std::regex errors("<pre id=\"errors\">([^<]*)</pre>");
  if (std::regex_search(dom, m, errors)) s.errors = m[1];
  return s;
}

cv::Mat Screenshot(const std::string& page, const std::string& fragment, const std::string& png) {
  int status = 0;
  const std::string out = RunChromium("file://" + page + fragment,
                                      "--virtual-time-budget=10000 --screenshot='" + png + "'",
                                      &status);
  EXPECT_EQ(status, 0) << out;
  cv::Mat image = cv::imread(png, cv::IMREAD_COLOR);
  EXPECT_FALSE(image.empty()) << "no screenshot " << png << "\n" << out;
  return image;
}

// The pixels the robot's meshes cover at q (all links, or those whose name starts with
// `prefix`), by projecting every triangle with the page's camera (look-at, z up).
// The pixels a mesh covers at X_WG with the page's camera (look-at, z up), added to `mask`.
void Project(const collision::TriangleMesh& mesh, const Eigen::Isometry3d& X_WG, cv::Mat* mask) {
  const Eigen::Vector3d f = (kTarget - kEye).normalized();
  const Eigen::Vector3d r = f.cross(Eigen::Vector3d::UnitZ()).normalized();
  const Eigen::Vector3d u = r.cross(f);
  const double ty = std::tan(kFovDeg * M_PI / 360.0), tx = ty * kWidth / kHeight;
  std::vector<cv::Point> px;
  for (const auto& v : mesh.vertices) {
    const Eigen::Vector3d d = X_WG * v - kEye;
    const double x = d.dot(r) / (d.dot(f) * tx), y = d.dot(u) / (d.dot(f) * ty);
    px.emplace_back(static_cast<int>(std::lround((x + 1) / 2 * kWidth)),
                    static_cast<int>(std::lround((1 - y) / 2 * kHeight)));
  }
  for (const auto& t : mesh.triangles) {
    const cv::Point tri[3] = {px[t[0]], px[t[1]], px[t[2]]};
    cv::fillConvexPoly(*mask, tri, 3, cv::Scalar(255));
  }
}

cv::Mat Silhouette(const ik::RobotModel& m, const Eigen::VectorXd& q, const std::string& prefix) {
  std::vector<Eigen::Isometry3d> X_WL;
  m.ForwardKinematicsAllLinks(q, &X_WL);
  cv::Mat mask(kHeight, kWidth, CV_8U, cv::Scalar(0));
  for (int l = 0; l < m.num_links(); ++l) {
    if (m.link(l).name.rfind(prefix, 0) != 0) continue;
    for (const ik::MeshRef& ref : m.link(l).visual_meshes) {
      Project(collision::LoadMesh(ref.path, ref.scale), X_WL[l] * ref.X_LG, &mask);
    }
  }
  return mask;
}

cv::Mat Silhouette(const Eigen::VectorXd& q, const std::string& prefix) {
  return Silhouette(Model(), q, prefix);
}

cv::Mat NotBackground(const cv::Mat& image) {
  cv::Mat diff;
  cv::absdiff(image, cv::Scalar(kBackground[0], kBackground[1], kBackground[2]), diff);
  std::vector<cv::Mat> ch;
  cv::split(diff, ch);
  cv::Mat m = cv::max(cv::max(ch[0], ch[1]), ch[2]);
  return m > 12;
}

cv::Mat Grow(const cv::Mat& mask, int px) {
  cv::Mat out;
  cv::dilate(mask, out, cv::getStructuringElement(cv::MORPH_ELLIPSE, {2 * px + 1, 2 * px + 1}));
  return out;
}
cv::Mat Shrink(const cv::Mat& mask, int px) {
  cv::Mat out;
  cv::erode(mask, out, cv::getStructuringElement(cv::MORPH_ELLIPSE, {2 * px + 1, 2 * px + 1}));
  return out;
}

// Fraction of the pixels of `region` that are set in `value`.
double Fraction(const cv::Mat& value, const cv::Mat& region) {
  const int n = cv::countNonZero(region);
  if (n == 0) return 0.0;
  cv::Mat both;
  cv::bitwise_and(value, region, both);
  return static_cast<double>(cv::countNonZero(both)) / n;
}

class Browser : public ::testing::Test {
 protected:
  void SetUp() override {
    ASSERT_FALSE(Chromium().empty())
        << "chromium is not installed: scripts/install-deps.sh installs Debian's chromium "
           "(or set SHELLY_CHROMIUM to a Chromium binary)";
  }
  static HtmlOptions Options() {
    HtmlOptions o;
    o.view_eye_W = kEye;
    o.view_target_W = kTarget;
    o.fov_deg = kFovDeg;
    return o;
  }
  // Home -> the arm raised sideways (the hand 0.53 m to the robot's right of home, 0.54 m
  // higher), 3 s; written as CSV and read back, as `shelly view` does.
  static ReplayScene ArmReplay(const std::string& csv, Eigen::VectorXd* q_end) {
    *q_end = ArmConfig(Model(), {0, -1.5, 0, 0.3, 0, 0, 0});
    WriteTrajectoryCsv(csv, Model(), RightArmJoints(), Linear(Model(), *q_end, 3.0, 31));
    ReplayScene scene;
    scene.world = ReadTrajectoryCsv(csv, Model(), RightArmJoints());
    return scene;
  }
};

TEST_F(Browser, PageIsReadyWithNoErrorAndEveryMeshLoaded) {
  Eigen::VectorXd q_end;
  ReplayScene scene = ArmReplay(TempPath("arm.csv"), &q_end);
  scene.model = Linear(Model(), ArmAt(Model(), 0.75), 2.0, 3);
  scene.frames = {"base_link", "grabPositionHandR", "hand_tag"};
  scene.events = {{0.0, "plan"}, {1.5, "servo correction 1"}, {2.5, "grasp"}, {3.0, "lift"}};
  SceneObject table;
  table.name = "table";
  table.box_size_m = {0.6, 0.8, 0.03};
  table.X_WO.translation() << 0.55, -0.15, 0.735;
  SceneObject cup = table;
  cup.name = "cup";
  cup.shape = Shape::kCylinder;
  cup.radius_m = 0.04;
  cup.length_m = 0.1;
  cup.X_WO.translation() << 0.45, -0.25, 0.80;
  SceneObject plate = table;
  plate.name = "plate";
  plate.shape = Shape::kMesh;
  plate.mesh = collision::BoxMesh({0.1, 0.1, 0.01});
  scene.objects = {table, cup, plate};
  octomap::OcTree tree(0.01);
  for (int i = 0; i < 30; ++i) {
    for (int j = 0; j < 20; ++j) tree.updateNode(octomap::point3d(0.305 + 0.01 * i, -0.295 + 0.01 * j, 0.755), true);  // cell centres
  }
  scene.octomap_path = TempPath("map.bt");
  ASSERT_TRUE(tree.writeBinary(scene.octomap_path));
  scene.camera = CameraView{};
  scene.camera->link = "rgbd_optical_frame";
  const std::string page = TempPath("full.html");
  const HtmlReport report = WriteReplayHtml(page, Model(), scene, Options());

  PageStatus s = DumpDom(page, "#frame=last");
  EXPECT_EQ(s.data["ready"], "1") << s.errors;
  EXPECT_EQ(s.data["errors"], "0") << s.errors;
  EXPECT_EQ(s.errors, "");
  EXPECT_EQ(s.data["meshes-expected"], std::to_string(report.meshes + 1));  // + the plate
  EXPECT_EQ(s.data["meshes-loaded"], s.data["meshes-expected"]);
  EXPECT_EQ(s.data["robot-meshes"], std::to_string(report.meshes));
  EXPECT_EQ(s.data["robots"], "2");
  ASSERT_GT(report.ghost_parts, 0);
  EXPECT_LT(report.ghost_parts, report.robot_parts);  // only the arm differs
  EXPECT_EQ(s.data["parts"], std::to_string(report.robot_parts) + "," +
                                 std::to_string(report.ghost_parts));
  EXPECT_EQ(s.data["cells"], std::to_string(report.octomap_cells));
  EXPECT_EQ(report.octomap_cells, 600);
  // A 30 x 20 layer: every top and bottom face and the 100 faces of its rim; none inside.
  EXPECT_EQ(s.data["cell-faces"], "1300");
  EXPECT_EQ(s.data["frames"], std::to_string(report.frames));
  EXPECT_EQ(s.data["frame"], std::to_string(report.frames - 1));
}

TEST_F(Browser, ErrorsReachTheDom) {
  // The readiness check above means something only if a failure shows: a frame that does not
  // exist is reported.
  Eigen::VectorXd q_end;
  const std::string page = TempPath("arm.html");
  const HtmlReport report = WriteReplayHtml(page, Model(), ArmReplay(TempPath("arm.csv"), &q_end), Options());
  PageStatus s = DumpDom(page, "#frame=100000");
  EXPECT_EQ(s.data["errors"], "1");
  EXPECT_EQ(s.errors, "frame=100000 is not a frame number in 0.." +
                          std::to_string(report.frames - 1) + " or \"last\"\n");
  PageStatus t = DumpDom(page, "#t=1.5");
  EXPECT_EQ(t.data["errors"], "0") << t.errors;
  EXPECT_EQ(t.data["frame"], "45");  // 30 Hz
}

TEST_F(Browser, PlayRunsToTheEnd) {
  // On the page's clock (--virtual-time-budget 10 s): play=1 reaches the 3 s replay's last
  // frame.
  Eigen::VectorXd q_end;
  const std::string page = TempPath("arm.html");
  const HtmlReport report = WriteReplayHtml(page, Model(), ArmReplay(TempPath("arm.csv"), &q_end), Options());
  // How far the page's clock gets within the budget depends on the machine (headless Chromium
  // ticks animation frames as fast as SwiftShader draws them: 35 frames of 90 on a loaded 2-core
  // VM), so play starts 5 frames (1/6 s) before the end.
  PageStatus s = DumpDom(page, "#frame=" + std::to_string(report.frames - 6) + "&play=1");
  EXPECT_EQ(s.data["errors"], "0") << s.errors;
  EXPECT_EQ(s.data["frame"], std::to_string(report.frames - 1));
  // The frame rate (#fps=S) is measured by tools/measure_fps.py in real time, not here: under
  // --virtual-time-budget the animation-frame timestamps need not advance with the page's
  // clock (on a loaded VM no 0.2 s measurement completed), and timing is not a unit test.
}

TEST_F(Browser, ScreenshotsShowTheArmWhereItProjectsAndWhereItMoved) {
  Eigen::VectorXd q_end;
  const std::string page = TempPath("arm.html");
  WriteReplayHtml(page, Model(), ArmReplay(TempPath("arm.csv"), &q_end), Options());
  const cv::Mat first = Screenshot(page, "#frame=0&clean=1", TempPath("first.png"));
  const cv::Mat last = Screenshot(page, "#frame=last&clean=1", TempPath("last.png"));
  ASSERT_EQ(first.size(), cv::Size(kWidth, kHeight));
  ASSERT_EQ(last.size(), cv::Size(kWidth, kHeight));
  const Eigen::VectorXd home = Model().home_configuration();
  const cv::Mat arm0 = Silhouette(home, "right"), arm1 = Silhouette(q_end, "right");
  const cv::Mat all0 = Silhouette(home, ""), all1 = Silhouette(q_end, "");
  ASSERT_GT(cv::countNonZero(Shrink(arm0, 2)), 1000);
  // The arm is drawn where it projects, and nothing is drawn away from the robot.
  EXPECT_GT(Fraction(NotBackground(first), Shrink(arm0, 2)), 0.98);
  EXPECT_GT(Fraction(NotBackground(last), Shrink(arm1, 2)), 0.98);
  EXPECT_GT(Fraction(~NotBackground(first), ~Grow(all0, 3)), 0.999);
  EXPECT_GT(Fraction(~NotBackground(last), ~Grow(all1, 3)), 0.999);
  // Where the arm was and is no more (and the reverse), the two frames differ.
  cv::Mat changed;
  cv::absdiff(first, last, changed);
  std::vector<cv::Mat> ch;
  cv::split(changed, ch);
  const cv::Mat differs = cv::max(cv::max(ch[0], ch[1]), ch[2]) > 12;
  cv::Mat left, arrived;
  cv::bitwise_and(Shrink(arm0, 2), ~Grow(all1, 3), left);
  cv::bitwise_and(Shrink(arm1, 2), ~Grow(all0, 3), arrived);
  ASSERT_GT(cv::countNonZero(left), 500);
  ASSERT_GT(cv::countNonZero(arrived), 500);
  EXPECT_GT(Fraction(differs, left), 0.98);
  EXPECT_GT(Fraction(differs, arrived), 0.98);
  // And where the robot is in neither frame, they are the same.
  EXPECT_LT(Fraction(differs, ~(Grow(all0, 3) | Grow(all1, 3))), 0.001);
}

TEST_F(Browser, ARunReplayShowsBothRobotsAndTheMugCarriedAfterTheGrasp) {
  // A synthetic run record: the world robot's arm sits 10 cm off the model's (its own URDF),
  // both follow the same encoder/true configurations from home to the arm raised sideways;
  // the mug (a 8 x 8 x 10 cm box mesh) stays until the grasp at 2 s, then rises 30 cm by 3 s.
  const ik::RobotModel world = ik::RobotModel::FromUrdfFile(ShiftedArmUrdf(TempPath("world.urdf"), 0.10));
  const Eigen::VectorXd q_end = ArmConfig(Model(), {0, -1.5, 0, 0.3, 0, 0, 0});
  RunReplay record;
  record.model = Linear(Model(), q_end, 3.0, 31);
  record.world = record.model;
  record.events = {{0.0, "plan"}, {0.8, "servo 1"}, {1.4, "servo 2"}, {2.0, "grasp"}, {3.0, "lift"}};
  SceneObject mug;
  mug.name = "mug";
  mug.shape = Shape::kMesh;
  mug.mesh = collision::BoxMesh({0.08, 0.08, 0.10});
  mug.rgba = {0.9, 0.9, 0.95, 1.0};
  Eigen::Isometry3d X_start = Eigen::Isometry3d::Identity(), X_end = Eigen::Isometry3d::Identity();
  X_start.translation() << 0.10, -0.95, 0.55;   // low and right, clear of both arms
  X_end.translation() << 0.10, -0.95, 0.85;
  mug.X_WO = X_start;
  record.objects = {mug};
  record.tracks = {{"mug", {2.0, 3.0}, {X_start, X_end}}};
  OctoMapCells floor_cells;
  floor_cells.source = "map";
  floor_cells.resolution_m = 0.05;
  for (int i = 0; i < 4; ++i) floor_cells.cells.emplace_back(-0.6 + 0.05 * i, 0.6, 0.025, 0.05);
  record.octomaps = {floor_cells};
  record.camera = CameraView{};
  record.camera->link = "rgbd_optical_frame";
  const std::string page = TempPath("run.html");
  const HtmlReport report = WriteRunReplayHtml(page, Model(), world, record, Options());

  PageStatus s = DumpDom(page, "#frame=last");
  EXPECT_EQ(s.data["ready"], "1") << s.errors;
  EXPECT_EQ(s.data["errors"], "0") << s.errors;
  EXPECT_EQ(s.data["meshes-loaded"], s.data["meshes-expected"]);
  EXPECT_EQ(s.data["meshes-expected"], std::to_string(report.meshes + 1));  // + the mug
  EXPECT_EQ(s.data["robots"], "2");
  EXPECT_EQ(s.data["parts"], std::to_string(report.robot_parts) + "," + std::to_string(report.ghost_parts));
  EXPECT_GT(report.ghost_parts, 0);
  EXPECT_EQ(s.data["moving"], "1");
  EXPECT_EQ(s.data["cells"], "4");

  const cv::Mat first = Screenshot(page, "#frame=0&clean=1", TempPath("run_first.png"));
  const cv::Mat last = Screenshot(page, "#frame=last&clean=1", TempPath("run_last.png"));
  ASSERT_EQ(first.size(), cv::Size(kWidth, kHeight));
  const Eigen::VectorXd home = Model().home_configuration();
  // The solid world robot's arm, from its own model, where it projects in both frames.
  const cv::Mat world0 = Silhouette(world, home, "right"), world1 = Silhouette(world, q_end, "right");
  const cv::Mat all0 = Silhouette(world, home, ""), all1 = Silhouette(world, q_end, "");
  EXPECT_GT(Fraction(NotBackground(first), Shrink(world0, 2)), 0.98);
  EXPECT_GT(Fraction(NotBackground(last), Shrink(world1, 2)), 0.98);
  // The ghost: where the model's arm projects and the world robot does not, something is drawn.
  cv::Mat ghost_only;
  cv::bitwise_and(Shrink(Silhouette(Model(), q_end, "right"), 2), ~Grow(all1, 3), ghost_only);
  ASSERT_GT(cv::countNonZero(ghost_only), 300);
  EXPECT_GT(Fraction(NotBackground(last), ghost_only), 0.95);
  // The mug: drawn where it is at each end, gone from where it was.
  cv::Mat mug0(kHeight, kWidth, CV_8U, cv::Scalar(0)), mug1 = mug0.clone();
  Project(mug.mesh, X_start, &mug0);
  Project(mug.mesh, X_end, &mug1);
  ASSERT_GT(cv::countNonZero(mug0), 300);
  EXPECT_GT(Fraction(NotBackground(first), Shrink(mug0, 2)), 0.98);
  EXPECT_GT(Fraction(NotBackground(last), Shrink(mug1, 2)), 0.98);
  cv::Mat vacated;
  cv::bitwise_and(Shrink(mug0, 2), ~Grow(mug1 | all1 | Silhouette(Model(), q_end, ""), 3), vacated);
  ASSERT_GT(cv::countNonZero(vacated), 200);
  EXPECT_GT(Fraction(~NotBackground(last), vacated), 0.98);
}

}  // namespace
}  // namespace shelly::viewer::test
