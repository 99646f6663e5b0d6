#include "shelly/perception/fiducials.h"

#include <gtest/gtest.h>


#include <cstdint>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <set>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "perception_benchmark.h"
#include "random.h"
#include "shelly/perception/simulated_camera.h"
#include "tabletop_sim.h"
#include "not_regular_files.h"

namespace shelly::perception {
namespace {

RenderMesh TagPlate(int id) {
  RenderMesh plate;
  plate.mesh = collision::BoxMesh({0.085, 0.085, 0.003}, {0, 0, 0.0015});  // face at z = 0, into +z
  plate.color_bgr = {255, 255, 255};
  plate.texture_gray = Tag36h11Image(id);
  plate.texture_size_m = 0.070;
  return plate;
}

TEST(Tag36h11ImageTest, IsTheBlackBorderedEightByEightSquare) {
  const cv::Mat t = Tag36h11Image(25);
  ASSERT_EQ(t.rows, 8);
  ASSERT_EQ(t.cols, 8);
  for (int k = 0; k < 8; ++k) {
    EXPECT_EQ(t.at<unsigned char>(0, k), 0);
    EXPECT_EQ(t.at<unsigned char>(7, k), 0);
    EXPECT_EQ(t.at<unsigned char>(k, 0), 0);
    EXPECT_EQ(t.at<unsigned char>(k, 7), 0);
  }
  EXPECT_THROW(Tag36h11Image(100000), PerceptionError);
}

TEST(TagDetectionTest, CornersWithinAThirdOfAPixelAndPoseWithinTwoMillimetresAtSixtyCentimetres) {
  const RenderMesh plate = TagPlate(25);
  const Intrinsics K;
  RenderOptions ro;
  ro.supersample = 3;
  test::Rng rng(6);
  double worst_t = 0, worst_r = 0;
  for (int s = 0; s < 12; ++s) {
    Eigen::Isometry3d X_CT = Eigen::Isometry3d::Identity();
    X_CT.linear() = (Eigen::AngleAxisd(rng.Uniform(-3.1, 3.1), Eigen::Vector3d::UnitZ()) *
                     Eigen::AngleAxisd(rng.Uniform(-0.6, 0.6), Eigen::Vector3d::UnitX()) *
                     Eigen::AngleAxisd(rng.Uniform(-0.6, 0.6), Eigen::Vector3d::UnitY()))
                        .toRotationMatrix();
    X_CT.translation() << rng.Uniform(-0.1, 0.1), rng.Uniform(-0.08, 0.08), 0.6;
    const RenderImages img = Render({{&plate, X_CT}}, K, Eigen::Isometry3d::Identity(), ro);
    const auto dets = DetectTags(img.color_bgr, K);
    ASSERT_EQ(dets.size(), 1u) << "sample " << s;
    EXPECT_EQ(dets[0].id, 25);
    EXPECT_EQ(dets[0].hamming, 0);
    worst_t = std::max(worst_t, (dets[0].X_CT.translation() - X_CT.translation()).norm());
    worst_r = std::max(
        worst_r, Eigen::AngleAxisd(dets[0].X_CT.linear() * X_CT.linear().transpose()).angle());
    EXPECT_EQ(dets[0].tag_size_m, 0.070);
    EXPECT_EQ(dets[0].quad_decimate, 1.0f);  // found at full resolution
    EXPECT_LT(dets[0].reprojection_error_px, dets[0].reprojection_error_max_px + 1e-12);
    // Corners in the documented order: top-left of the printed tag first.
    const Eigen::Vector2d tl = K.Project(X_CT * Eigen::Vector3d(-0.035, -0.035, 0));
    EXPECT_LT((dets[0].corners_px[0] - tl).norm(), 0.5);
    // Every corner is libapriltag's, within 0.35 px of the truth (measured: at most 0.30).
    const double sign[4][2] = {{-1, -1}, {1, -1}, {1, 1}, {-1, 1}};
    for (int k = 0; k < 4; ++k) {
      const Eigen::Vector2d truth =
          K.Project(X_CT * Eigen::Vector3d(0.035 * sign[k][0], 0.035 * sign[k][1], 0));
      EXPECT_LT((dets[0].corners_px[k] - truth).norm(), 0.35) << "sample " << s << " corner " << k;
    }
  }
  // Four corners 0.1-0.3 px off constrain the tilt of a 7 cm tag at 0.6 m (61 px wide) only to
  // a few hundredths of a radian: measured 0.028 rad at worst (sample 5), 0.0017-0.0089 for
  // the other 11. (The photometric refinement that brought it under 0.01 rad here was removed:
  // it made ViSP's real photo and tagStandard41h12 worse.)
  EXPECT_LT(worst_t, 0.002);
  EXPECT_LT(worst_r, 0.03);
}

TEST(TagDetectionTest, NoTagNoDetectionAndBadInputIsAnError) {
  const Intrinsics K;
  const cv::Mat blank(K.height, K.width, CV_8UC1, cv::Scalar(128));
  EXPECT_TRUE(DetectTags(blank, K).empty());
  TagDetectorOptions o;
  o.family = "tag99h1";
  EXPECT_THROW(DetectTags(blank, K, o), PerceptionError);
  for (int field = 0; field < 9; ++field) {
    o = TagDetectorOptions();
    const char* name[] = {"tag_size_m", "tag_size_by_id_m", "quad_decimate",
                          "fallback_quad_decimate", "fallback_quad_decimate", "threads",
                          "decode_sharpening", "max_bits_corrected", "max_bits_corrected"};
    if (field == 0) o.tag_size_m = -1;
    if (field == 1) o.tag_size_by_id_m[3] = std::nan("");
    if (field == 2) o.quad_decimate = 0;
    if (field == 3) o.fallback_quad_decimate = 0.5f;  // not above quad_decimate
    if (field == 4) o.fallback_quad_decimate = -1;
    if (field == 5) o.threads = 0;
    if (field == 6) o.decode_sharpening = -0.1;
    if (field == 7) o.max_bits_corrected = 4;
    if (field == 8) o.max_bits_corrected = -2;
    try {
      TagDetector d(o);
      ADD_FAILURE() << name[field] << " accepted";
    } catch (const PerceptionError& e) {
      EXPECT_NE(std::string(e.what()).find(name[field]), std::string::npos) << e.what();
    }
  }
  EXPECT_THROW(DetectTags(cv::Mat(10, 10, CV_8UC1), K), PerceptionError);
  Intrinsics bad = K;
  bad.fx = std::nan("");
  EXPECT_THROW(DetectTags(blank, bad), PerceptionError);
}

Intrinsics SizedIntrinsics(int width, int height) {
  Intrinsics K;
  K.width = width;
  K.height = height;
  K.cx = (width - 1) / 2.0;
  K.cy = (height - 1) / 2.0;
  return K;
}

// libapriltag crashes on images of 2 quad_decimate pixels or less in a dimension (1x1, 4x4,
// 640x1 at the default 2): they give no tag, and so do the sizes just above the guard, which
// do reach libapriltag.
TEST(TagDetectionTest, TinyImagesGiveNoTagAndDoNotCrash) {
  for (const float decimate : {1.0f, 1.5f, 2.0f, 3.0f, 8.0f}) {
    for (const float fallback : {0.0f, 2 * decimate}) {  // the fallback pass has its own guard
      TagDetectorOptions o;
      o.quad_decimate = decimate;
      o.fallback_quad_decimate = fallback;
      TagDetector detector(o);
      const int guard = 3 * static_cast<int>(std::ceil(std::max(decimate, fallback)));
      for (int side = 1; side <= guard + 1; ++side) {
        for (const auto& [w, h] : {std::pair{side, side}, {side, 640}, {640, side}}) {
          const cv::Mat grey(h, w, CV_8UC1, cv::Scalar(128));
          cv::Mat noise(h, w, CV_8UC3);
          cv::randu(noise, 0, 256);
          EXPECT_TRUE(detector.Detect(noise, SizedIntrinsics(w, h)).empty()) << w << "x" << h;
          if (side < guard) {
            EXPECT_TRUE(detector.Detect(grey, SizedIntrinsics(w, h)).empty());
          }
        }
      }
    }
  }
  TagDetectorOptions huge;
  huge.quad_decimate = 1000;  // decimates 640x480 to 1x1
  huge.fallback_quad_decimate = 0;
  EXPECT_TRUE(DetectTags(cv::Mat(480, 640, CV_8UC1, cv::Scalar(200)), Intrinsics(), huge).empty());
}

TEST(TagDetectionTest, EmptyAndWrongTypeImagesAreErrorsNamingTheType) {
  auto error_of = [](const cv::Mat& image, const Intrinsics& K) {
    try {
      DetectTags(image, K);
    } catch (const PerceptionError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  const Intrinsics K;
  EXPECT_NE(error_of(cv::Mat(), K).find("empty"), std::string::npos);
  EXPECT_NE(error_of(cv::Mat::zeros(K.height, K.width, CV_32F), K).find("CV_32FC1"),
            std::string::npos);
  EXPECT_NE(error_of(cv::Mat::zeros(K.height, K.width, CV_16UC3), K).find("CV_16UC3"),
            std::string::npos);
  EXPECT_NE(error_of(cv::Mat::zeros(K.height, K.width, CV_8UC2), K).find("CV_8UC2"),
            std::string::npos);
  EXPECT_NE(error_of(cv::Mat::zeros(1, 1, CV_8UC1), K).find("1x1"), std::string::npos);
  TagDetectorOptions o;
  o.quad_decimate = std::numeric_limits<float>::infinity();
  EXPECT_THROW(DetectTags(cv::Mat::zeros(K.height, K.width, CV_8UC1), K, o), PerceptionError);
}

// Grey, BGR and BGRA give the same result; a non-continuous grey view too; lens distortion is
// in the pose (the corners are libapriltag's either way); a per-id size scales the pose.
TEST(TagDetectionTest, ImageTypesDistortionAndPerIdSizes) {
  const RenderMesh plate = TagPlate(25);
  const Intrinsics K;
  RenderOptions ro;
  ro.supersample = 3;
  Eigen::Isometry3d X_CT = Eigen::Isometry3d::Identity();
  X_CT.linear() = Eigen::AngleAxisd(0.4, Eigen::Vector3d(1, 1, 0).normalized()).toRotationMatrix();
  X_CT.translation() << 0.03, -0.02, 0.6;
  const RenderImages img = Render({{&plate, X_CT}}, K, Eigen::Isometry3d::Identity(), ro);
  TagDetector detector;
  const auto bgr = detector.Detect(img.color_bgr, K);
  ASSERT_EQ(bgr.size(), 1u);
  cv::Mat grey, bgra, wide;
  cv::cvtColor(img.color_bgr, grey, cv::COLOR_BGR2GRAY);
  cv::cvtColor(img.color_bgr, bgra, cv::COLOR_BGR2BGRA);
  cv::hconcat(grey, grey, wide);
  const cv::Mat view = wide(cv::Rect(0, 0, K.width, K.height));  // not continuous
  ASSERT_FALSE(view.isContinuous());
  for (const cv::Mat& m : {grey, bgra, view}) {
    const auto d = detector.Detect(m, K);
    ASSERT_EQ(d.size(), 1u);
    EXPECT_TRUE(d[0].X_CT.isApprox(bgr[0].X_CT, 1e-12));
    for (int k = 0; k < 4; ++k) EXPECT_EQ(d[0].corners_px[k], bgr[0].corners_px[k]);
  }
  Intrinsics distorted = K;
  distorted.k1 = 0.05;
  const auto d = detector.Detect(img.color_bgr, distorted);
  ASSERT_EQ(d.size(), 1u);
  for (int k = 0; k < 4; ++k) EXPECT_EQ(d[0].corners_px[k], bgr[0].corners_px[k]);
  EXPECT_GT((d[0].X_CT.translation() - bgr[0].X_CT.translation()).norm(), 1e-5);
  TagDetectorOptions o;
  o.tag_size_by_id_m[25] = 0.035;
  o.tag_size_by_id_m[3] = 1.0;  // another id: unused
  const auto half = TagDetector(o).Detect(img.color_bgr, K);
  ASSERT_EQ(half.size(), 1u);
  EXPECT_EQ(half[0].tag_size_m, 0.035);
  EXPECT_TRUE(half[0].X_CT.translation().isApprox(0.5 * bgr[0].X_CT.translation(), 1e-9));
  EXPECT_TRUE(half[0].X_CT.linear().isApprox(bgr[0].X_CT.linear(), 1e-9));
}

// The bench's timing image: five tags, each found with its id, within 2 mm and 0.03 rad.
TEST(FiveTagImageTest, FiveTagsFoundWithTheirPoses) {
  const bench::FiveTagImage img = bench::MakeFiveTagImage();
  ASSERT_EQ(img.color_bgr.size(), cv::Size(640, 480));
  const auto dets = DetectTags(img.color_bgr, Intrinsics());
  ASSERT_EQ(dets.size(), 5u);
  std::set<int> ids;
  for (const TagDetection& d : dets) {
    ASSERT_GE(d.id, 0);
    ASSERT_LT(d.id, 5);
    ids.insert(d.id);
    const Eigen::Isometry3d& truth = img.X_CT[d.id];
    EXPECT_LT((d.X_CT.translation() - truth.translation()).norm(), 0.002) << d.id;
    EXPECT_LT(Eigen::AngleAxisd(d.X_CT.linear() * truth.linear().transpose()).angle(), 0.03)
        << d.id;
  }
  EXPECT_EQ(ids.size(), 5u);
}

TEST(HandPoseFromTagTest, SimulatedFrameGivesTheHandWithinThreeMillimetres) {
  const ik::RobotModel model = ik::RobotModel::FromUrdfFile(SHELLY_URDF);
  const bench::TabletopSimulator sim(model);
  bench::SimOptions o;
  o.seed = 1;  // a frame whose tag is in view
  const bench::SimFrame f = sim.Make(o);
  ASSERT_TRUE(f.tag_in_view);
  const auto dets = DetectTags(f.frame.color_bgr, f.frame.intrinsics);
  ASSERT_EQ(dets.size(), 1u);
  const Eigen::Isometry3d X_WH = HandPoseFromTag(model, f.frame.X_WC, dets[0].X_CT);
  std::vector<Eigen::Isometry3d> X;
  model.ForwardKinematicsAllLinks(f.q_model, &X);
  const Eigen::Isometry3d& truth = X[model.link_index("grabPositionHandR")];
  // The composition itself is exact: the true tag pose gives the true hand.
  EXPECT_TRUE(HandPoseFromTag(model, f.frame.X_WC, f.frame.X_WC.inverse() * f.X_WT)
                  .isApprox(truth, 1e-12));
  // Through the detected tag: its error (2 mm, 0.03 rad at most; TagDetectionTest) carried to
  // the hand.
  EXPECT_LT((X_WH.translation() - truth.translation()).norm(), 0.003);
  EXPECT_LT(Eigen::AngleAxisd(X_WH.linear() * truth.linear().transpose()).angle(), 0.03);
  EXPECT_THROW(HandPoseFromTag(model, f.frame.X_WC, dets[0].X_CT, "hand_tag", "rightElbow_link"),
               PerceptionError);
  // Since issue 10 moved the tag plate (40 mm up the hand) this frame's tag is found by the
  // first, full-resolution pass (it needed the decimated fallback before); the fallback pass
  // then does not run, and without it the same tag is found.
  EXPECT_EQ(dets[0].quad_decimate, 1.0f);
  TagDetectorOptions no_fallback;
  no_fallback.fallback_quad_decimate = 0;
  const auto plain = DetectTags(f.frame.color_bgr, f.frame.intrinsics, no_fallback);
  ASSERT_EQ(plain.size(), 1u);
  EXPECT_TRUE(plain[0].X_CT.isApprox(dets[0].X_CT, 1e-12));
}

TEST(RgbdIoTest, DepthRoundTripAndErrorsNameTheFile) {
  const Intrinsics K;
  cv::Mat depth(K.height, K.width, CV_32F, cv::Scalar(0.8123f));
  const std::string path = ::testing::TempDir() + "/d.png";
  WriteDepthPng(path, depth);
  const cv::Mat back = ReadDepthPng(path, K);
  EXPECT_NEAR(back.at<float>(10, 10), 0.812, 1e-6);
  auto error_of = [&](const std::function<void()>& f) {
    try {
      f();
    } catch (const PerceptionError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_NE(error_of([&] { ReadDepthPng("/nonexistent/d.png", K); }).find("/nonexistent/d.png"),
            std::string::npos);
  const std::string garbage = ::testing::TempDir() + "/garbage.png";
  std::ofstream(garbage) << "not a png";
  EXPECT_NE(error_of([&] { ReadDepthPng(garbage, K); }).find("could not be decoded"),
            std::string::npos);
  const std::string color = ::testing::TempDir() + "/c.png";
  cv::imwrite(color, cv::Mat(K.height, K.width, CV_8UC3, cv::Scalar(1, 2, 3)));
  EXPECT_NE(error_of([&] { ReadDepthPng(color, K); }).find("not a 16-bit"), std::string::npos);
  Intrinsics small = K;
  small.width = 320;
  EXPECT_NE(error_of([&] { ReadColor(color, small); }).find("640x480"), std::string::npos);
  EXPECT_EQ(ReadColor(color, K).at<cv::Vec3b>(0, 0), cv::Vec3b(1, 2, 3));
  EXPECT_EQ(ReadColor(color).size(), cv::Size(K.width, K.height));
}

// A truncated or corrupt PNG is our error naming the file, and nothing reaches stderr (libpng
// would print "libpng error: Read Error").
TEST(RgbdIoTest, TruncatedOrCorruptPngIsAnErrorAndLibpngSaysNothing) {
  const Intrinsics K;
  cv::Mat depth(K.height, K.width, CV_32F);
  cv::randu(depth, 0.5, 2.0);
  const std::string good = ::testing::TempDir() + "/good.png";
  WriteDepthPng(good, depth);
  std::ifstream in(good, std::ios_base::binary);
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  ASSERT_GT(bytes.size(), 1000u);
  auto write = [](const std::string& path, const std::string& data) {
    std::ofstream(path, std::ios_base::binary) << data;
    return path;
  };
  const std::string truncated =
      write(::testing::TempDir() + "/truncated.png", bytes.substr(0, 100));
  std::string flipped = bytes;
  flipped[bytes.size() / 2] = static_cast<char>(flipped[bytes.size() / 2] ^ 0x5A);
  const std::string corrupt = write(::testing::TempDir() + "/corrupt.png", flipped);
  for (const auto& [path, says] : {std::pair{truncated, "truncated"}, {corrupt, "CRC error"}}) {
    ::testing::internal::CaptureStderr();
    std::string message;
    try {
      ReadDepthPng(path, K);
    } catch (const PerceptionError& e) {
      message = e.what();
    }
    try {
      ReadColor(path);
    } catch (const PerceptionError&) {
      message += " (colour too)";
    }
    EXPECT_EQ(::testing::internal::GetCapturedStderr(), "");
    EXPECT_NE(message.find(path), std::string::npos) << message;
    EXPECT_NE(message.find(says), std::string::npos) << message;
    EXPECT_NE(message.find("(colour too)"), std::string::npos);
  }
  EXPECT_EQ(ReadDepthPng(good, K).size(), depth.size());
}

// A directory used to be "basic_filebuf::underflow" (an internal error), /dev/zero (or a
// symlink to it) and a FIFO were read forever: each is an error naming the path.
TEST(RgbdIoTest, NotARegularFileIsAnErrorNamingIt) {
  const Intrinsics K;
  for (const std::string& path : test::NotRegularFiles("png", ".png")) {
    for (int reader = 0; reader < 3; ++reader) {
      try {
        if (reader == 0) ReadDepthPng(path, K);
        if (reader == 1) ReadColor(path, K);
        if (reader == 2) ReadColor(path);
        ADD_FAILURE() << path << " read";
      } catch (const PerceptionError& e) {
        EXPECT_NE(std::string(e.what()).find("'" + path + "' is not a regular file"),
                  std::string::npos)
            << e.what();
      }
    }
  }
}

std::uint32_t TestCrc32(const std::string& data) {
  std::uint32_t crc = ~0u;
  for (const unsigned char c : data) {
    crc ^= c;
    for (int k = 0; k < 8; ++k) crc = (crc & 1) ? 0xEDB88320u ^ (crc >> 1) : crc >> 1;
  }
  return ~crc;
}

std::string Be32(std::uint32_t v) {
  return {static_cast<char>(v >> 24), static_cast<char>(v >> 16), static_cast<char>(v >> 8),
          static_cast<char>(v)};
}

std::string PngChunk(const std::string& type, const std::string& data) {
  return Be32(static_cast<std::uint32_t>(data.size())) + type + data +
         Be32(TestCrc32(type + data));
}

// A 16-bit grey PNG whose IHDR claims w x h pixels, with one tiny IDAT (not that many pixels).
std::string PngClaiming(std::uint32_t w, std::uint32_t h) {
  const std::string ihdr = Be32(w) + Be32(h) + std::string("\x10\x00\x00\x00\x00", 5);
  return std::string("\x89PNG\r\n\x1a\n", 8) + PngChunk("IHDR", ihdr) +
         PngChunk("IDAT", std::string("\x78\x9c\x03\x00\x00\x00\x00\x01", 8)) +
         PngChunk("IEND", "");
}

// ReadDepthPng and ReadColor each refuse `file`, naming it and saying `says`.
void ExpectBothReadersRefuse(const std::string& file, const std::string& says) {
  for (int reader = 0; reader < 2; ++reader) {
    try {
      if (reader == 0) ReadDepthPng(file, Intrinsics());
      if (reader == 1) ReadColor(file);
      ADD_FAILURE() << file << " read";
    } catch (const PerceptionError& e) {
      EXPECT_NE(std::string(e.what()).find("'" + file + "'"), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(says), std::string::npos) << e.what();
    }
  }
}

// A header claiming 100000x100000 pixels made OpenCV throw cv::Exception ("pixels <=
// CV_IO_MAX_IMAGE_PIXELS"), an internal error: now our error naming the file and the size.
TEST(RgbdIoTest, HugeImageHeaderIsAnErrorNamingTheFile) {
  const std::string png = PngClaiming(100000, 100000);
  const std::string path = ::testing::TempDir() + "/huge.png";
  std::ofstream(path, std::ios_base::binary) << png;
  // The same size in a format we do not check ourselves: OpenCV's exception is caught.
  const std::string pgm = ::testing::TempDir() + "/huge.pgm";
  std::ofstream(pgm, std::ios_base::binary) << "P5\n100000 100000\n255\n" << std::string(16, '\0');
  for (const auto& [file, says] :
       {std::pair<std::string, std::string>{path, "100000x100000 pixels; at most 16384"},
        {pgm, "could not be decoded"}}) {
    ExpectBothReadersRefuse(file, says);
  }
}

// A PNG whose IHDR says 0 pixels a side (0x0, 0x10): libpng printed "Image width is zero in
// IHDR" / "Invalid IHDR data" on stderr before our "could not be decoded"; now our error alone,
// naming the file and the size (`shelly tag`, `shelly map`).
TEST(RgbdIoTest, ZeroPixelPngIsAnErrorNamingTheFileAndLibpngSaysNothing) {
  for (const auto& [w, h] : {std::pair<std::uint32_t, std::uint32_t>{0, 0}, {0, 10}, {10, 0}}) {
    const std::string png = PngClaiming(w, h);
    const std::string path = ::testing::TempDir() + "/zero_" + std::to_string(w) + "x" +
                             std::to_string(h) + ".png";
    std::ofstream(path, std::ios_base::binary) << png;
    const std::string says = std::to_string(w) + "x" + std::to_string(h) + " pixels";
    ::testing::internal::CaptureStderr();
    ExpectBothReadersRefuse(path, says);
    EXPECT_EQ(::testing::internal::GetCapturedStderr(), "") << path;
  }
}

}  // namespace
}  // namespace shelly::perception
