// Self-filter, OctoMap and tabletop detection on seeded simulated frames (the renderer knows
// the truth).
#include <gtest/gtest.h>
#include <octomap/OcTree.h>

#include <cstdio>
#include <opencv2/imgproc.hpp>

#include "perception_benchmark.h"
#include "shelly/perception/occupancy_map.h"
#include "shelly/perception/self_filter.h"
#include "shelly/perception/tabletop.h"
#include "tabletop_sim.h"

namespace shelly::perception {
namespace {

class PipelineTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    model_ = new ik::RobotModel(ik::RobotModel::FromUrdfFile(SHELLY_URDF));
    const bench::TabletopSimulator sim(*model_);
    for (std::uint64_t seed : {11, 12, 13}) {
      bench::SimOptions o;
      o.seed = seed;
      frames_.push_back(sim.Make(o));
    }
  }
  static void TearDownTestSuite() {
    delete model_;
    frames_.clear();
  }
  static ik::RobotModel* model_;
  static std::vector<bench::SimFrame> frames_;
};
ik::RobotModel* PipelineTest::model_ = nullptr;
std::vector<bench::SimFrame> PipelineTest::frames_;

// The filter is told a belief off the rendered world (issue 7's numbers: joints +-0.03 rad,
// camera 1 cm / 0.5 degrees), four seeded beliefs a frame.
TEST_F(PipelineTest, SelfFilterRemovesTheArmAndKeepsTheTableWithBacklashAndMiscalibration) {
  const SelfFilter filter(*model_);
  SelfFilterOptions thin_options;
  thin_options.padding_m = 0.01;
  const SelfFilter thin(*model_, thin_options);  // the errors are real: 1 cm does not cover them
  long robot = 0, leaked = 0, table = 0, kept = 0, band = 0, band_kept = 0;
  double worst = 0, worst_thin = 0;
  for (const auto& f : frames_) {
    for (std::uint64_t seed = 1; seed <= 4; ++seed) {
      bench::BeliefError e;
      e.seed = seed;
      const bench::Belief b = bench::PerturbBelief(*model_, f, e);
      // The belief really is off: the camera by 1 cm, and some joint by more than 0.02 rad.
      ASSERT_NEAR((b.X_WC.translation() - f.frame.X_WC.translation()).norm(), 0.01, 1e-12);
      ASSERT_GT((b.q_model - f.q_model).cwiseAbs().maxCoeff(), 0.02);
      const cv::Mat out = filter.Apply(f.frame.depth_m, f.frame.intrinsics, b.X_WC, b.q_model);
      cv::Mat near_arm;
      cv::dilate(
          f.label >= kRobotLabelBase, near_arm,
          cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(2 * bench::kTableBandPx + 1,
                                                                2 * bench::kTableBandPx + 1)));
      long frame_robot = 0, frame_leaked = 0;
      for (int v = 0; v < out.rows; ++v) {
        for (int u = 0; u < out.cols; ++u) {
          if (!(f.frame.depth_m.at<float>(v, u) > 0)) continue;
          const int label = f.label.at<int>(v, u);
          if (IsRobotLabel(label)) {
            ++frame_robot;
            frame_leaked += out.at<float>(v, u) > 0;
          } else if (label == 1) {
            ++table;
            kept += out.at<float>(v, u) > 0;
            if (near_arm.at<unsigned char>(v, u)) {
              ++band;
              band_kept += out.at<float>(v, u) > 0;
            }
          }
        }
      }
      robot += frame_robot;
      leaked += frame_leaked;
      const cv::Mat out_thin = thin.Apply(f.frame.depth_m, f.frame.intrinsics, b.X_WC, b.q_model);
      long thin_leaked = 0;
      for (int v = 0; v < out.rows; ++v) {
        for (int u = 0; u < out.cols; ++u) {
          thin_leaked += IsRobotLabel(f.label.at<int>(v, u)) && out_thin.at<float>(v, u) > 0;
        }
      }
      worst_thin = std::max(worst_thin, static_cast<double>(thin_leaked) / frame_robot);
      worst = std::max(worst, static_cast<double>(frame_leaked) / frame_robot);
    }
  }
  ASSERT_GT(robot, 40000);  // the arm is in view
  EXPECT_LT(static_cast<double>(leaked) / robot, 0.01);
  EXPECT_LT(worst, 0.01);
  EXPECT_GT(worst_thin, 0.01);
  // What goes of the table is what the padded arm (2 cm, 2 px) covers in front of it: measured
  // 8.4 % of the table's pixels, 60 % of those within 40 px of the arm (the padding alone is
  // 17 px at 0.6 m). It was 3.9 % / 55 % before issue 10 moved the tag plate: the simulator now
  // finds the tag in view in more frames (7 of seeds 1-12, was 3), holding the arm in front of
  // the table more often; the leak, the self-filter's own figure, stays 0.
  const double dropped = 1.0 - static_cast<double>(kept) / table,
               band_dropped = 1.0 - static_cast<double>(band_kept) / band;
  std::printf(
      "leak %.4f %% (worst %.4f %%; 1 cm padding: %.2f %%), table dropped %.2f %%, within %d px "
      "of the robot %.2f %%\n",
      100.0 * leaked / robot, 100 * worst, 100 * worst_thin, 100 * dropped, bench::kTableBandPx,
      100 * band_dropped);
  EXPECT_LT(dropped, 0.10);
  EXPECT_LT(band_dropped, 0.60);
}

TEST_F(PipelineTest, ABeliefWithoutErrorIsTheTruthAndTheErrorIsSeeded) {
  const auto& f = frames_[0];
  bench::BeliefError none;
  none.joint_rad = none.camera_offset_m = none.camera_offset_rad = 0;
  const bench::Belief b0 = bench::PerturbBelief(*model_, f, none);
  EXPECT_EQ(b0.q_model, f.q_model);
  EXPECT_TRUE(b0.X_WC.isApprox(f.frame.X_WC, 1e-15));
  bench::BeliefError e;
  const bench::Belief b1 = bench::PerturbBelief(*model_, f, e),
                      b2 = bench::PerturbBelief(*model_, f, e);
  EXPECT_EQ(b1.q_model, b2.q_model);
  EXPECT_TRUE(b1.X_WC.isApprox(b2.X_WC, 0));
  EXPECT_NEAR(Eigen::AngleAxisd(b1.X_WC.linear().transpose() * f.frame.X_WC.linear()).angle(),
              0.5 * M_PI / 180, 1e-12);
  EXPECT_LE((b1.q_model - f.q_model).cwiseAbs().maxCoeff(), 0.03);
  const int pitch = model_->joint(model_->joint_index("head_pitch_joint")).q_index;
  EXPECT_EQ(b1.q_model[pitch], f.q_model[pitch]);  // the head's error is the camera's
  e.seed = 2;
  EXPECT_NE(bench::PerturbBelief(*model_, f, e).q_model, b1.q_model);
  e.joint_rad = -1;
  EXPECT_THROW(bench::PerturbBelief(*model_, f, e), std::invalid_argument);
}

TEST_F(PipelineTest, TableAndCupWithinThreeMillimetres) {
  const SelfFilter filter(*model_);
  for (const auto& f : frames_) {
    const cv::Mat out = filter.Apply(f.frame.depth_m, f.frame.intrinsics, f.frame.X_WC, f.q_model);
    const Tabletop t = DetectTabletop(DepthToPoints(out, f.frame.intrinsics, f.frame.X_WC));
    ASSERT_TRUE(t.table_found);
    EXPECT_LT(std::acos(std::min(1.0, t.normal_W.z())), 0.01);
    EXPECT_NEAR(t.offset_m, 0.75, 0.003);
    ASSERT_TRUE(t.cup_found);
    EXPECT_LT((t.cup_center_W - f.cup_center_W).norm(), 0.003);
    EXPECT_NEAR(t.cup_radius_m, f.cup_radius_m, 0.003);
  }
}

TEST_F(PipelineTest, NoCupIsAFlagNotAnError) {
  const auto& f = frames_[0];
  cv::Mat depth = f.frame.depth_m.clone();
  depth.setTo(0, f.label == bench::kMugLabel);  // remove the mug's pixels, body and handle
  depth.setTo(0, f.label == bench::kHandleLabel);
  const SelfFilter filter(*model_);
  const cv::Mat out = filter.Apply(depth, f.frame.intrinsics, f.frame.X_WC, f.q_model);
  const Tabletop t = DetectTabletop(DepthToPoints(out, f.frame.intrinsics, f.frame.X_WC));
  EXPECT_TRUE(t.table_found);
  EXPECT_FALSE(t.cup_found);
  EXPECT_FALSE(DetectTabletop({}).table_found);
}

TEST_F(PipelineTest, OctoMapCellsLieOnTheSceneAndClearWhenTheCupGoes) {
  const auto& f = frames_[1];
  const SelfFilter filter(*model_);
  const cv::Mat out = filter.Apply(f.clean_depth_m, f.frame.intrinsics, f.frame.X_WC, f.q_model);
  OccupancyMap map;
  map.Insert(out, f.frame.intrinsics, f.frame.X_WC);
  // Every occupied cell is on the table top (z 0.75) or on the mug (within a cell and a half of
  // its body, or of the circle its handle reaches).
  int on_scene = 0, total = 0;
  for (auto it = map.tree()->begin_leafs(); it != map.tree()->end_leafs(); ++it) {
    if (!map.tree()->isNodeOccupied(*it)) continue;
    ++total;
    const Eigen::Vector3d c(it.getX(), it.getY(), it.getZ());
    const Eigen::Vector2d d_xy = (c - f.cup_center_W).head<2>();
    const bool table = std::abs(c.z() - 0.75) < 0.015;
    const bool cup = d_xy.norm() < f.cup_radius_m + bench::kHandleReachM + 0.015 &&
                     std::abs(c.z() - f.cup_center_W.z()) < 0.5 * f.cup_height_m + 0.015;
    on_scene += table || cup;
  }
  ASSERT_GT(total, 3000);
  EXPECT_GT(static_cast<double>(on_scene) / total,
            0.97);  // the rest: the table's edge faces and legs
  const Eigen::Vector3d cup_side = f.cup_center_W - Eigen::Vector3d(0, 0, 0);
  int cup_cells = 0;
  for (auto it = map.tree()->begin_leafs(); it != map.tree()->end_leafs(); ++it) {
    if (map.tree()->isNodeOccupied(*it) &&
        (Eigen::Vector3d(it.getX(), it.getY(), it.getZ()) - cup_side).head<2>().norm() <
            f.cup_radius_m + 0.01 &&
        it.getZ() > 0.76) {
      ++cup_cells;
    }
  }
  ASSERT_GT(cup_cells, 30);
  // The cup is taken away: the camera now sees the table through where it stood.
  cv::Mat without = f.clean_depth_m.clone();
  const Eigen::Isometry3d X_CW = f.frame.X_WC.inverse();
  for (int v = 0; v < without.rows; ++v) {
    for (int u = 0; u < without.cols; ++u) {
      const int label = f.label.at<int>(v, u);
      if (label != bench::kMugLabel && label != bench::kHandleLabel) continue;
      // Depth of the table top plane z = 0.75 along this pixel's ray.
      const Eigen::Vector3d ray_W = f.frame.X_WC.linear() * f.frame.intrinsics.Unproject(u, v, 1.0);
      const double t = (0.75 - f.frame.X_WC.translation().z()) / ray_W.z();
      without.at<float>(v, u) = static_cast<float>(t);
    }
  }
  (void)X_CW;
  const cv::Mat out2 = filter.Apply(without, f.frame.intrinsics, f.frame.X_WC, f.q_model);
  for (int k = 0; k < 5; ++k) map.Insert(out2, f.frame.intrinsics, f.frame.X_WC);
  int still = 0;
  for (auto it = map.tree()->begin_leafs(); it != map.tree()->end_leafs(); ++it) {
    if (map.tree()->isNodeOccupied(*it) &&
        (Eigen::Vector3d(it.getX(), it.getY(), it.getZ()) - cup_side).head<2>().norm() <
            f.cup_radius_m - 0.01 &&
        it.getZ() > 0.77) {
      ++still;
    }
  }
  EXPECT_EQ(still, 0);
  // The map reads back with OctoMap.
  const std::string bt = ::testing::TempDir() + "/map.bt";
  map.Save(bt);
  octomap::OcTree back(0.01);
  ASSERT_TRUE(back.readBinary(bt));
  EXPECT_GT(back.getNumLeafNodes(), 1000u);
  // Every leaf, its size and its occupancy as saved (OctoMap's own reader, leaf by leaf).
  const octomap::OcTree& saved = *map.tree();
  EXPECT_EQ(back.getResolution(), saved.getResolution());
  EXPECT_EQ(back.getNumLeafNodes(), saved.getNumLeafNodes());
  int differ = 0;
  for (auto it = saved.begin_leafs(), end = saved.end_leafs(); it != end; ++it) {
    const octomap::OcTreeNode* n = back.search(it.getKey(), it.getDepth());
    if (n == nullptr || back.isNodeOccupied(n) != saved.isNodeOccupied(*it)) ++differ;
  }
  EXPECT_EQ(differ, 0);
}

// `shelly map --raycast` printed 0 occupied cells per frame: the ray-cast insert reported no
// cells. Both modes count the same points within range and the same distinct cells.
TEST_F(PipelineTest, RayCastInsertReportsItsOccupiedCells) {
  const auto& f = frames_[1];
  const SelfFilter filter(*model_);
  const cv::Mat out = filter.Apply(f.clean_depth_m, f.frame.intrinsics, f.frame.X_WC, f.q_model);
  OccupancyMap projected;
  MapOptions o;
  o.free_space = MapOptions::FreeSpace::kRayCast;
  OccupancyMap raycast(o);
  const InsertStats p = projected.Insert(out, f.frame.intrinsics, f.frame.X_WC);
  const InsertStats r = raycast.Insert(out, f.frame.intrinsics, f.frame.X_WC);
  EXPECT_GT(r.occupied_cells, 3000);
  EXPECT_EQ(r.occupied_cells, p.occupied_cells);
  EXPECT_EQ(r.points, p.points);
  // Nothing within range: no points, no cells (the rays still clear space).
  MapOptions near = o;
  near.max_range_m = 0.1;
  OccupancyMap short_range(near);
  const InsertStats none = short_range.Insert(out, f.frame.intrinsics, f.frame.X_WC);
  EXPECT_EQ(none.points, 0);
  EXPECT_EQ(none.occupied_cells, 0);
}

TEST(PerceptionBadInputTest, MapAndFilterRejectMismatchedDepth) {
  OccupancyMap map;
  const Intrinsics K;
  EXPECT_THROW(map.Insert(cv::Mat::zeros(10, 10, CV_32F), K, Eigen::Isometry3d::Identity()),
               PerceptionError);
  Eigen::Isometry3d bad = Eigen::Isometry3d::Identity();
  bad.translation().x() = std::nan("");
  EXPECT_THROW(map.Insert(cv::Mat::zeros(K.height, K.width, CV_32F), K, bad), PerceptionError);
  MapOptions o;
  o.resolution_m = 0;
  EXPECT_THROW(OccupancyMap{o}, PerceptionError);
  // An unwritable map file is our error naming it; OctoMap prints nothing.
  ::testing::internal::CaptureStderr();
  std::string message;
  try {
    map.Save("/nonexistent/dir/map.bt");
  } catch (const PerceptionError& e) {
    message = e.what();
  }
  EXPECT_EQ(::testing::internal::GetCapturedStderr(), "");
  EXPECT_NE(message.find("/nonexistent/dir/map.bt"), std::string::npos) << message;
}

}  // namespace
}  // namespace shelly::perception
