#include "shelly/perception/renderer.h"

#include <gtest/gtest.h>

#include <cmath>

#include "random.h"
#include "shelly/perception/fiducials.h"
#include "shelly/perception/simulated_camera.h"

namespace shelly::perception {
namespace {

// Analytic ray-box intersection (slab method) in the box frame: the first hit's ray parameter.
double RayBox(const Eigen::Vector3d& o, const Eigen::Vector3d& d, const Eigen::Vector3d& half) {
  double t0 = -1e300, t1 = 1e300;
  for (int k = 0; k < 3; ++k) {
    if (std::abs(d[k]) < 1e-15) {
      if (std::abs(o[k]) > half[k]) return -1;
      continue;
    }
    double a = (-half[k] - o[k]) / d[k], b = (half[k] - o[k]) / d[k];
    if (a > b) std::swap(a, b);
    t0 = std::max(t0, a);
    t1 = std::min(t1, b);
  }
  return t0 <= t1 && t0 > 0 ? t0 : -1;
}

TEST(RendererTest, DepthEqualsAnalyticRayDistancesToATiltedBox) {
  const Eigen::Vector3d size(0.3, 0.2, 0.25);
  RenderMesh box;
  box.mesh = collision::BoxMesh(size);
  Eigen::Isometry3d X_WB = Eigen::Isometry3d::Identity();
  X_WB.linear() = (Eigen::AngleAxisd(0.5, Eigen::Vector3d::UnitY()) *
                   Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitX()))
                      .toRotationMatrix();
  X_WB.translation() << 0.05, -0.03, 0.8;
  const Intrinsics K;
  const RenderImages img = Render({{&box, X_WB}}, K, Eigen::Isometry3d::Identity());
  int compared = 0, silhouette = 0;
  for (int v = 0; v < K.height; ++v) {
    for (int u = 0; u < K.width; ++u) {
      const Eigen::Vector3d ray = K.Unproject(u, v, 1.0);  // z = 1: t is the depth
      const double t = RayBox(X_WB.inverse() * Eigen::Vector3d::Zero(),
                              X_WB.linear().transpose() * ray, 0.5 * size);
      const float z = img.depth_m.at<float>(v, u);
      if ((t > 0) != (z > 0)) {
        ++silhouette;  // pixel centres on an edge, within round-off
        continue;
      }
      if (t <= 0) continue;
      ++compared;
      ASSERT_NEAR(z, t, 1e-5) << u << "," << v;  // float storage
      EXPECT_EQ(img.label.at<int>(v, u), 1);
    }
  }
  EXPECT_GT(compared, 20000);
  EXPECT_LT(silhouette, 10);
}

TEST(RendererTest, TrianglesCrossingTheNearPlaneAreClippedNotDropped) {
  // A floor plane 1 m below the camera, running from behind the camera to 5 m ahead.
  RenderMesh floor;
  floor.mesh = collision::BoxMesh({4.0, 0.01, 6.0}, {0, 1.005, 2.0});
  const Intrinsics K;
  const RenderImages img =
      Render({{&floor, Eigen::Isometry3d::Identity()}}, K, Eigen::Isometry3d::Identity());
  for (int v = 250; v < K.height; v += 10) {
    const double expected = 1.0 / ((v - K.cy) / K.fy);  // y = 1 plane: z = 1 / ((v - cy) / fy)
    if (expected > 5.0) continue;
    EXPECT_NEAR(img.depth_m.at<float>(v, 320), expected, 1e-4) << v;
  }
}

TEST(RendererTest, SupersamplingKeepsTheCentreRayDepth) {
  RenderMesh box;
  box.mesh = collision::BoxMesh({0.3, 0.2, 0.25});
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.translation() << 0, 0, 0.7;
  const Intrinsics K;
  RenderOptions ss;
  ss.supersample = 3;
  const RenderImages a = Render({{&box, X}}, K, Eigen::Isometry3d::Identity());
  const RenderImages b = Render({{&box, X}}, K, Eigen::Isometry3d::Identity(), ss);
  double worst = 0;
  for (int v = 0; v < K.height; ++v) {
    for (int u = 0; u < K.width; ++u) {
      if (a.depth_m.at<float>(v, u) > 0 && b.depth_m.at<float>(v, u) > 0) {
        worst = std::max(worst,
                         std::abs(double(a.depth_m.at<float>(v, u)) - b.depth_m.at<float>(v, u)));
      }
    }
  }
  EXPECT_LT(worst, 1e-5);
  ss.supersample = 2;
  EXPECT_THROW(Render({{&box, X}}, K, Eigen::Isometry3d::Identity(), ss), PerceptionError);
}

// renderer.h: with supersampling "depth, label and incidence are the centre sample, i.e. exactly
// the pixel centre's ray": a tilted box (edges across pixels) rendered at 1x, 3x and 5x, the
// three images compared pixel by pixel (which pixels are hit, the label, depth and incidence).
TEST(RendererTest, SupersamplingsDepthLabelAndIncidenceAreThe1xImages) {
  RenderMesh box;
  box.mesh = collision::BoxMesh({0.3, 0.2, 0.25});
  box.label = 7;
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.linear() = (Eigen::AngleAxisd(0.4, Eigen::Vector3d::UnitY()) *
                Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitX())).toRotationMatrix();
  X.translation() << 0.03, -0.02, 0.8;
  const Intrinsics K;
  const RenderImages one = Render({{&box, X}}, K, Eigen::Isometry3d::Identity());
  for (const int n : {3, 5}) {
    RenderOptions ss;
    ss.supersample = n;
    const RenderImages b = Render({{&box, X}}, K, Eigen::Isometry3d::Identity(), ss);
    int hit = 0, label_diff = 0, depth_diff = 0, incidence_diff = 0;
    double worst_depth = 0, worst_incidence = 0;
    for (int v = 0; v < K.height; ++v) {
      for (int u = 0; u < K.width; ++u) {
        hit += one.label.at<int>(v, u) != 0;
        label_diff += one.label.at<int>(v, u) != b.label.at<int>(v, u);
        const double dd = std::abs(double(one.depth_m.at<float>(v, u)) - b.depth_m.at<float>(v, u));
        const double di = std::abs(double(one.incidence.at<float>(v, u)) - b.incidence.at<float>(v, u));
        depth_diff += dd != 0;
        incidence_diff += di != 0;
        worst_depth = std::max(worst_depth, dd);
        worst_incidence = std::max(worst_incidence, di);
      }
    }
    std::printf("supersample %d: %d pixels hit; differ from 1x: label %d, depth %d (worst %.3g m), "
                "incidence %d (worst %.3g)\n", n, hit, label_diff, depth_diff, worst_depth,
                incidence_diff, worst_incidence);
    EXPECT_GT(hit, 10000);
    EXPECT_EQ(label_diff, 0) << "supersample " << n;
    EXPECT_EQ(depth_diff, 0) << "supersample " << n << ", worst " << worst_depth << " m";
    EXPECT_EQ(incidence_diff, 0) << "supersample " << n << ", worst " << worst_incidence;
  }
}

// A tilted box in front of a textured plate (an AprilTag's black and white cells) and a
// second box partly behind the first: silhouettes, occlusion edges and texture edges.
std::vector<RenderInstance> EdgeScene(std::vector<RenderMesh>* meshes) {
  meshes->resize(3);
  (*meshes)[0].mesh = collision::BoxMesh({0.3, 0.2, 0.25});
  (*meshes)[0].color_bgr = cv::Vec3b(30, 30, 210);
  (*meshes)[1].mesh = collision::BoxMesh({0.4, 0.3, 0.1});
  (*meshes)[1].color_bgr = cv::Vec3b(200, 120, 40);
  (*meshes)[1].label = 2;
  (*meshes)[2].mesh = collision::BoxMesh({0.2, 0.2, 0.01});
  (*meshes)[2].color_bgr = cv::Vec3b(255, 255, 255);
  (*meshes)[2].label = 3;
  (*meshes)[2].texture_gray = Tag36h11Image(25);
  (*meshes)[2].texture_size_m = 0.15;
  (*meshes)[2].X_MT.translation() << 0, 0, -0.005;  // the face towards the camera
  Eigen::Isometry3d X_W0 = Eigen::Isometry3d::Identity(), X_W1 = X_W0, X_W2 = X_W0;
  X_W0.linear() = Eigen::AngleAxisd(0.4, Eigen::Vector3d(0.3, 1, 0.2).normalized()).toRotationMatrix();
  X_W0.translation() << -0.1, 0.02, 0.8;
  X_W1.translation() << 0.1, -0.05, 1.0;
  X_W2.linear() = Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  X_W2.translation() << 0.18, 0.12, 0.7;
  return {{&(*meshes)[0], X_W0}, {&(*meshes)[1], X_W1}, {&(*meshes)[2], X_W2}};
}

// Edge anti-aliasing gives the colour of full 3x3 supersampling (the average of the same nine
// samples where colour changes, the centre sample elsewhere), and depth, label and incidence
// of the 1x render, bit for bit.
TEST(RendererTest, EdgeAntialiasingMatchesFullSupersamplingAndKeepsTheCentreSamples) {
  std::vector<RenderMesh> meshes;
  const std::vector<RenderInstance> scene = EdgeScene(&meshes);
  const Intrinsics K;
  RenderOptions full, edges;
  full.supersample = 3;
  edges.edge_supersample = 3;
  const RenderImages one = Render(scene, K, Eigen::Isometry3d::Identity());
  const RenderImages ss = Render(scene, K, Eigen::Isometry3d::Identity(), full);
  const RenderImages aa = Render(scene, K, Eigen::Isometry3d::Identity(), edges);
  EXPECT_EQ(cv::norm(one.depth_m, aa.depth_m, cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(one.incidence, aa.incidence, cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::countNonZero(one.label != aa.label), 0);
  // The scene shows all three labels and the tag's black cells.
  for (int label : {1, 2, 3}) EXPECT_GT(cv::countNonZero(one.label == label), 2000) << label;
  int aliased = 0, worst = 0;
  for (int v = 0; v < K.height; ++v) {
    for (int u = 0; u < K.width; ++u) {
      for (int c = 0; c < 3; ++c) {
        const int d1 = std::abs(one.color_bgr.at<cv::Vec3b>(v, u)[c] - ss.color_bgr.at<cv::Vec3b>(v, u)[c]);
        const int da = std::abs(aa.color_bgr.at<cv::Vec3b>(v, u)[c] - ss.color_bgr.at<cv::Vec3b>(v, u)[c]);
        aliased += c == 0 && d1 > 20;
        worst = std::max(worst, da);
      }
    }
  }
  EXPECT_GT(aliased, 500);  // the 1x render's edges are hard: there is something to fix
  EXPECT_LE(worst, 2);      // rounding of the average and of the shading only
  edges.edge_supersample = 2;
  EXPECT_THROW(Render(scene, K, Eigen::Isometry3d::Identity(), edges), PerceptionError);
  edges.edge_supersample = 3;
  edges.supersample = 3;
  EXPECT_THROW(Render(scene, K, Eigen::Isometry3d::Identity(), edges), PerceptionError);
}

TEST(DepthNoiseTest, SigmaFollowsTheKinectModelAndTheSeedRepeats) {
  const Intrinsics K;
  cv::Mat depth(K.height, K.width, CV_32F, cv::Scalar(1.0f));
  cv::Mat incidence(K.height, K.width, CV_32F, cv::Scalar(1.0f));
  DepthNoiseOptions o;
  const cv::Mat a = ApplyDepthNoise(depth, incidence, o), b = ApplyDepthNoise(depth, incidence, o);
  EXPECT_EQ(cv::norm(a, b, cv::NORM_INF), 0.0);
  double sum = 0, sum2 = 0;
  int n = 0;
  for (int v = 1; v < K.height - 1; ++v) {
    for (int u = 1; u < K.width - 1; ++u) {
      const double e = a.at<float>(v, u) - 1.0;
      sum += e;
      sum2 += e * e;
      ++n;
    }
  }
  const double mean = sum / n, stddev = std::sqrt(sum2 / n - mean * mean);
  // sigma(1 m) = 1.2 + 1.9 * 0.36 = 1.88 mm, plus disparity quantisation (2.9 mm steps at 1 m,
  // f 580 px, b 7.5 cm, 1/8 px): sqrt(1.88^2 + 2.9^2 / 12) = 2.06 mm.
  EXPECT_NEAR(stddev, 0.00206, 0.0004);
  EXPECT_LT(std::abs(mean), 0.0005);
  o.seed = 2;
  EXPECT_GT(cv::norm(a, ApplyDepthNoise(depth, incidence, o), cv::NORM_INF), 0.0);
}

TEST(DepthNoiseTest, EdgesGrazingAnglesAndRangeLimitsGoMissing) {
  cv::Mat depth(10, 10, CV_32F, cv::Scalar(1.0f));
  cv::Mat incidence(10, 10, CV_32F, cv::Scalar(1.0f));
  depth.colRange(5, 10).setTo(2.0f);  // a step of 1 m: the far side's border goes missing
  depth.at<float>(0, 0) = 0.3f;       // closer than the 0.4 m minimum
  depth.at<float>(9, 0) = 5.0f;       // beyond 4 m
  incidence.at<float>(2, 2) = 0.1f;   // grazing
  const cv::Mat out = ApplyDepthNoise(depth, incidence, DepthNoiseOptions{});
  EXPECT_EQ(out.at<float>(4, 5), 0.0f);
  EXPECT_GT(out.at<float>(4, 4), 0.0f);  // the near side stays
  EXPECT_EQ(out.at<float>(0, 0), 0.0f);
  EXPECT_EQ(out.at<float>(9, 0), 0.0f);
  EXPECT_EQ(out.at<float>(2, 2), 0.0f);
  EXPECT_GT(out.at<float>(4, 7), 1.9f);
}

}  // namespace
}  // namespace shelly::perception

namespace shelly::perception {
namespace {

TEST(PixelRaysTest, InvertTheDistortedProjection) {
  Intrinsics K;
  K.k1 = -0.2;
  K.k2 = 0.05;
  K.p1 = 0.001;
  K.p2 = -0.002;
  const cv::Mat rays = PixelRays(K);
  for (int v = 0; v < K.height; v += 37) {
    for (int u = 0; u < K.width; u += 41) {
      const cv::Vec2f r = rays.at<cv::Vec2f>(v, u);
      const Eigen::Vector2d px = K.ProjectDistorted(Eigen::Vector3d(r[0], r[1], 1.0));
      EXPECT_NEAR(px.x(), u, 0.02);
      EXPECT_NEAR(px.y(), v, 0.02);
    }
  }
  const Intrinsics plain;
  const cv::Vec2f r = PixelRays(plain).at<cv::Vec2f>(100, 200);
  EXPECT_NEAR(r[0], (200 - plain.cx) / plain.fx, 1e-6);
}

// Shelly's two hand plates (ShellyTagPlates): each shows its own tag, unmirrored and in its
// frame's orientation: a camera 0.3 m in front of each tag frame's face (on its -z side,
// looking along its +z) detects that id, and only it, at X_CT = (0, 0, 0.3) with no rotation
// (a tag turned on its plate would show as a turn about z).
TEST(RobotRenderModelTest, EachHandPlateShowsItsOwnTagInItsFramesOrientation) {
  const ik::RobotModel model = ik::RobotModel::FromUrdfFile(SHELLY_URDF);
  const RobotRenderModel robot = RobotRenderModel::Load(model);
  std::vector<Eigen::Isometry3d> X;
  model.ForwardKinematicsAllLinks(model.home_configuration(), &X);
  std::vector<RenderInstance> instances;
  robot.AppendInstances(X, &instances);
  const std::vector<TagPlate> plates = ShellyTagPlates();
  ASSERT_EQ(plates.size(), 2u);
  EXPECT_EQ(plates[0].tag_id, 25);
  EXPECT_EQ(plates[1].tag_id, 26);
  RenderOptions ro;
  ro.supersample = 3;
  for (const TagPlate& t : plates) {
    SCOPED_TRACE(t.frame_link);
    const Eigen::Isometry3d X_BT = X[model.link_index(t.frame_link)];
    const Eigen::Isometry3d X_BC = X_BT * Eigen::Translation3d(0, 0, -0.3);
    // The plate alone (at home other links may stand between such a camera and the plate).
    std::vector<RenderInstance> plate;
    for (const RenderInstance& i : instances)
      if (i.mesh->label == kRobotLabelBase + model.link_index(t.plate_link)) plate.push_back(i);
    ASSERT_EQ(plate.size(), 1u);
    const RenderImages img = Render(plate, Intrinsics(), X_BC, ro);
    const std::vector<TagDetection> dets = DetectTags(img.color_bgr, Intrinsics());
    ASSERT_EQ(dets.size(), 1u);
    EXPECT_EQ(dets[0].id, t.tag_id);
    EXPECT_LT((dets[0].X_CT.translation() - Eigen::Vector3d(0, 0, 0.3)).norm(), 0.002);
    EXPECT_LT(Eigen::AngleAxisd(dets[0].X_CT.linear()).angle(), 0.02);
  }
  // The one-plate form textures that plate only: the second shows no tag.
  const RobotRenderModel first = RobotRenderModel::Load(model, 25);
  instances.clear();
  first.AppendInstances(X, &instances);
  std::vector<RenderInstance> plate2;
  for (const RenderInstance& i : instances)
    if (i.mesh->label == kRobotLabelBase + model.link_index("hand_tag2_plate")) plate2.push_back(i);
  ASSERT_EQ(plate2.size(), 1u);
  const Eigen::Isometry3d X_BC2 = X[model.link_index("hand_tag2")] * Eigen::Translation3d(0, 0, -0.3);
  const RenderImages img2 = Render(plate2, Intrinsics(), X_BC2, ro);
  EXPECT_GT(cv::countNonZero(img2.label == kRobotLabelBase + model.link_index("hand_tag2_plate")), 10000);
  EXPECT_TRUE(DetectTags(img2.color_bgr, Intrinsics()).empty());
  // A plate the robot lacks, or listed twice, is an error naming it.
  try {
    RobotRenderModel::Load(model, {TagPlate{26, "no_such_plate", "hand_tag2"}});
    ADD_FAILURE() << "no throw";
  } catch (const PerceptionError& e) {
    EXPECT_NE(std::string(e.what()).find("no_such_plate"), std::string::npos) << e.what();
  }
  EXPECT_THROW(RobotRenderModel::Load(model, {plates[0], TagPlate{27, "hand_tag_plate", "hand_tag"}}),
               PerceptionError);
}

}  // namespace
}  // namespace shelly::perception
