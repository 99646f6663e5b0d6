#include "shelly/perception/camera.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <vector>

namespace shelly::perception {
namespace {

void CheckFinitePositive(double v, const char* field) {
  if (!std::isfinite(v) || v <= 0) {
    throw PerceptionError(std::string("intrinsics: field '") + field + "' = " + std::to_string(v) +
                          " must be finite and > 0");
  }
}

// CRC-32 of PNG chunks (ISO 3309, polynomial 0xEDB88320, reflected).
std::uint32_t Crc32(const unsigned char* data, size_t n, std::uint32_t crc) {
  static const auto table = [] {
    std::array<std::uint32_t, 256> t{};
    for (std::uint32_t i = 0; i < 256; ++i) {
      std::uint32_t c = i;
      for (int k = 0; k < 8; ++k) c = (c & 1) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
      t[i] = c;
    }
    return t;
  }();
  crc = ~crc;
  for (size_t i = 0; i < n; ++i) crc = table[(crc ^ data[i]) & 0xFF] ^ (crc >> 8);
  return ~crc;
}

// The largest width or height a PNG's IHDR may claim (OpenCV would throw on 100000x100000).
constexpr std::uint32_t kMaxImageSide = 16384;

// A PNG's chunk structure (lengths, CRCs, IHDR first, IEND last, IHDR size at most
// kMaxImageSide a side), checked before libpng sees the file: a truncated, corrupt or huge PNG
// is our error naming the file, not libpng's message on stderr or OpenCV's exception. Other
// formats pass (OpenCV's decoders report through imread's empty result or a cv::Exception).

void CheckPngStructure(const std::string& path, const char* what) {
  std::ifstream in(path, std::ios_base::binary);
  std::vector<unsigned char> bytes((std::istreambuf_iterator<char>(in)),
                                   std::istreambuf_iterator<char>());
  static const unsigned char kSignature[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1A, '\n'};
  if (bytes.size() < 8 || !std::equal(kSignature, kSignature + 8, bytes.begin())) return;
  auto be32 = [&bytes](size_t at) {
    return (std::uint32_t{bytes[at]} << 24) | (std::uint32_t{bytes[at + 1]} << 16) |
           (std::uint32_t{bytes[at + 2]} << 8) | std::uint32_t{bytes[at + 3]};
  };
  size_t at = 8;
  bool first = true;
  while (true) {
    if (at + 12 > bytes.size()) {
      throw PerceptionError(std::string(what) + " image '" + path +
                            "' could not be decoded: the PNG is truncated at byte " +
                            std::to_string(bytes.size()));
    }
    const std::uint32_t length = be32(at);
    if (length > bytes.size() - at - 12) {
      throw PerceptionError(std::string(what) + " image '" + path +
                            "' could not be decoded: the PNG is truncated (a chunk at byte " +
                            std::to_string(at) + " runs past its end)");
    }
    const std::string type(bytes.begin() + static_cast<long>(at) + 4,
                           bytes.begin() + static_cast<long>(at) + 8);
    if (first && type != "IHDR") {
      throw PerceptionError(std::string(what) + " image '" + path +
                            "' could not be decoded: the PNG does not start with IHDR");
    }
    if (first && length >= 8) {
      const std::uint32_t width = be32(at + 8), height = be32(at + 12);
      if (width > kMaxImageSide || height > kMaxImageSide) {
        throw PerceptionError(std::string(what) + " image '" + path + "' is " +
                              std::to_string(width) + "x" + std::to_string(height) +
                              " pixels; at most " + std::to_string(kMaxImageSide) +
                              " a side is supported");
      }
    }
    first = false;
    if (Crc32(bytes.data() + at + 4, length + 4, 0) != be32(at + 8 + length)) {
      throw PerceptionError(std::string(what) + " image '" + path +
                            "' could not be decoded: CRC error in PNG chunk " + type + " at byte " +
                            std::to_string(at));
    }
    at += 12 + length;
    if (type == "IEND") return;
  }
}

cv::Mat ReadImage(const std::string& path, int flags, const char* what) {
  // A directory would fail inside the stream ("basic_filebuf::underflow"), /dev/zero or a FIFO
  // would be read forever.
  // Checked before opening: opening a FIFO blocks until a writer comes.
  std::error_code ec;
  if (!std::filesystem::exists(path, ec))
    throw PerceptionError(std::string(what) + " image '" + path + "' cannot be opened");
  if (!std::filesystem::is_regular_file(path, ec))
    throw PerceptionError(std::string(what) + " image '" + path + "' is not a regular file");
  if (!std::ifstream(path).good())
    throw PerceptionError(std::string(what) + " image '" + path + "' cannot be opened");
  CheckPngStructure(path, what);
  cv::Mat m;
  try {
    m = cv::imread(path, flags);
  } catch (const cv::Exception& e) {
    // E.g. a header larger than OpenCV's limit (CV_IO_MAX_IMAGE_PIXELS) in a non-PNG format.
    throw PerceptionError(std::string(what) + " image '" + path +
                          "' could not be decoded: " + e.err);
  }
  if (m.empty())
    throw PerceptionError(std::string(what) + " image '" + path + "' could not be decoded");
  return m;
}

void CheckSize(const cv::Mat& m, const Intrinsics& in, const std::string& path) {
  if (m.cols != in.width || m.rows != in.height) {
    throw PerceptionError("image '" + path + "' is " + std::to_string(m.cols) + "x" +
                          std::to_string(m.rows) + ", the intrinsics say " +
                          std::to_string(in.width) + "x" + std::to_string(in.height));
  }
}

}  // namespace

void Intrinsics::Validate() const {
  if (width < 1 || height < 1) throw PerceptionError("intrinsics: width and height must be >= 1");
  CheckFinitePositive(fx, "fx");
  CheckFinitePositive(fy, "fy");
  for (const auto& [v, name] : {std::pair{cx, "cx"},
                                {cy, "cy"},
                                {k1, "k1"},
                                {k2, "k2"},
                                {p1, "p1"},
                                {p2, "p2"},
                                {k3, "k3"}}) {
    if (!std::isfinite(v))
      throw PerceptionError(std::string("intrinsics: field '") + name + "' is not finite");
  }
}

cv::Mat PixelRays(const Intrinsics& K) {
  K.Validate();
  cv::Mat rays(K.height, K.width, CV_32FC2);
  if (!K.HasDistortion()) {
    for (int v = 0; v < K.height; ++v) {
      for (int u = 0; u < K.width; ++u) {
        rays.at<cv::Vec2f>(v, u) =
            cv::Vec2f(static_cast<float>((u - K.cx) / K.fx), static_cast<float>((v - K.cy) / K.fy));
      }
    }
    return rays;
  }
  std::vector<cv::Point2f> px, out;
  px.reserve(static_cast<size_t>(K.width) * K.height);
  for (int v = 0; v < K.height; ++v) {
    for (int u = 0; u < K.width; ++u) px.emplace_back(static_cast<float>(u), static_cast<float>(v));
  }
  cv::undistortPoints(px, out, K.K(), K.Distortion());
  for (int v = 0; v < K.height; ++v) {
    for (int u = 0; u < K.width; ++u) {
      const cv::Point2f& p = out[static_cast<size_t>(v) * K.width + u];
      rays.at<cv::Vec2f>(v, u) = cv::Vec2f(p.x, p.y);
    }
  }
  return rays;
}

cv::Mat ReadDepthPng(const std::string& path, const Intrinsics& intrinsics, double scale) {
  if (!(scale > 0) || !std::isfinite(scale))
    throw PerceptionError("depth scale must be finite and > 0");
  const cv::Mat raw = ReadImage(path, cv::IMREAD_UNCHANGED, "depth");
  if (raw.type() != CV_16UC1) {
    throw PerceptionError("depth image '" + path + "' is not a 16-bit single-channel PNG");
  }
  CheckSize(raw, intrinsics, path);
  cv::Mat depth;
  raw.convertTo(depth, CV_32F, scale);
  return depth;
}

void WriteDepthPng(const std::string& path, const cv::Mat& depth_m, double scale) {
  cv::Mat units(depth_m.size(), CV_16UC1);
  for (int v = 0; v < depth_m.rows; ++v) {
    for (int u = 0; u < depth_m.cols; ++u) {
      const double z = depth_m.at<float>(v, u) / scale;
      units.at<std::uint16_t>(v, u) = (std::isfinite(z) && z > 0 && z < 65535.5)
                                          ? static_cast<std::uint16_t>(std::lround(z))
                                          : 0;
    }
  }
  if (!cv::imwrite(path, units)) throw PerceptionError("cannot write depth image '" + path + "'");
}

cv::Mat ReadColor(const std::string& path, const Intrinsics& intrinsics) {
  cv::Mat m = ReadColor(path);
  CheckSize(m, intrinsics, path);
  return m;
}

cv::Mat ReadColor(const std::string& path) { return ReadImage(path, cv::IMREAD_COLOR, "colour"); }

}  // namespace shelly::perception
