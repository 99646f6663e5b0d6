#include "shelly/perception/camera.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <sstream>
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
// kMaxImageSide a side and at least 1), checked before libpng sees the file: a truncated,
// corrupt, empty (0 pixels a side) or huge PNG is our error naming the file, not libpng's
// message on stderr or OpenCV's exception. Other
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
      if (width == 0 || height == 0) {
        throw PerceptionError(std::string(what) + " image '" + path + "' is " +
                              std::to_string(width) + "x" + std::to_string(height) +
                              " pixels; a side must be at least 1");
      }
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

namespace {

// Splits a line into whitespace-separated fields after removing a '#' comment.
std::vector<std::string> Fields(const std::string& line) {
  std::istringstream in(line.substr(0, line.find('#')));
  std::vector<std::string> out;
  for (std::string f; in >> f;) out.push_back(f);
  return out;
}

double FiniteField(const std::string& text, const std::string& where, const char* field) {
  char* end = nullptr;
  const double v = std::strtod(text.c_str(), &end);
  if (text.empty() || end != text.c_str() + text.size() || !std::isfinite(v)) {
    throw PerceptionError(where + ": field '" + field + "' = '" + text +
                          "' is not a finite number");
  }
  return v;
}

// The non-comment lines of a text file, with their numbers. @throws PerceptionError if the
// file is missing, not a regular file or unreadable.
std::vector<std::pair<int, std::vector<std::string>>> ReadLines(const std::string& path) {
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) throw PerceptionError("'" + path + "' does not exist");
  if (!std::filesystem::is_regular_file(path, ec))
    throw PerceptionError("'" + path + "' is not a regular file");
  std::ifstream in(path);
  if (!in) throw PerceptionError("cannot read '" + path + "'");
  std::vector<std::pair<int, std::vector<std::string>>> lines;
  std::string line;
  for (int number = 1; std::getline(in, line); ++number) {
    std::vector<std::string> f = Fields(line);
    if (!f.empty()) lines.emplace_back(number, std::move(f));
  }
  if (in.bad()) throw PerceptionError("cannot read '" + path + "'");
  if (lines.empty()) {
    throw PerceptionError("'" + path + "' has no entries (empty, or only comments)");
  }
  return lines;
}

constexpr double kMaxPoseTranslationM = 1000.0;

double Timestamp(const std::string& text, const std::string& where) {
  const double t = FiniteField(text, where, "timestamp");
  if (t < 0) throw PerceptionError(where + ": field 'timestamp' = '" + text + "' is negative");
  return t;
}

}  // namespace

Eigen::Isometry3d PoseFromFields(const std::vector<std::string>& f, const std::string& where) {
  static const char* names[7] = {"tx", "ty", "tz", "qx", "qy", "qz", "qw"};
  if (f.size() < 7) {
    throw PerceptionError(where + ": field '" + names[f.size()] +
                          "' is missing (want: tx ty tz qx qy qz qw)");
  }
  if (f.size() > 7) {
    throw PerceptionError(where + ": unexpected field '" + f[7] +
                          "' after qw (want: tx ty tz qx qy qz qw)");
  }
  double v[7];
  for (int i = 0; i < 7; ++i) v[i] = FiniteField(f[static_cast<size_t>(i)], where, names[i]);
  for (int i = 0; i < 3; ++i) {
    if (!(std::abs(v[i]) <= kMaxPoseTranslationM)) {
      throw PerceptionError(where + ": field '" + names[i] + "' = '" + f[static_cast<size_t>(i)] +
                            "' is beyond +-1000 m (a camera position, metres)");
    }
  }
  Eigen::Quaterniond q(v[6], v[3], v[4], v[5]);
  const double norm = q.norm();
  if (!(std::abs(norm - 1.0) <= kQuaternionNormTolerance)) {
    std::ostringstream o;
    o << where << ": fields 'qx qy qz qw': the quaternion's norm is " << norm
      << ", not 1 within " << kQuaternionNormTolerance << " (refused, not normalised)";
    throw PerceptionError(o.str());
  }
  q.normalize();
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.linear() = q.toRotationMatrix();
  X.translation() << v[0], v[1], v[2];
  return X;
}

Eigen::Isometry3d ReadPoseFile(const std::string& path) {
  const auto lines = ReadLines(path);
  if (lines.size() > 1) {
    throw PerceptionError(path + ":" + std::to_string(lines[1].first) +
                          ": a second pose line (a .pose file holds one: tx ty tz qx qy qz qw)");
  }
  return PoseFromFields(lines[0].second, path + ":" + std::to_string(lines[0].first));
}

std::vector<TimedName> ReadTumList(const std::string& path) {
  std::vector<TimedName> out;
  for (const auto& [number, f] : ReadLines(path)) {
    const std::string where = path + ":" + std::to_string(number);
    if (f.size() < 2) {
      throw PerceptionError(where + ": field 'filename' is missing (want: timestamp filename)");
    }
    if (f.size() > 2) {
      throw PerceptionError(where + ": unexpected field '" + f[2] +
                            "' (want: timestamp filename)");
    }
    out.push_back({Timestamp(f[0], where), f[1], number});
  }
  return out;
}

std::vector<TimedPose> ReadTumTrajectory(const std::string& path) {
  std::vector<TimedPose> out;
  for (const auto& [number, f] : ReadLines(path)) {
    const std::string where = path + ":" + std::to_string(number);
    const double t = Timestamp(f[0], where);
    out.push_back({t, PoseFromFields(std::vector<std::string>(f.begin() + 1, f.end()), where),
                   number});
  }
  return out;
}

std::vector<int> AssociateTimestamps(const std::vector<double>& a, const std::vector<double>& b,
                                     double max_dt) {
  if (!(max_dt >= 0)) throw PerceptionError("association: max_dt must be >= 0");
  // Candidates within max_dt: b sorted, a window of it per a_i.
  std::vector<int> order(b.size());
  for (size_t j = 0; j < b.size(); ++j) order[j] = static_cast<int>(j);
  std::sort(order.begin(), order.end(), [&b](int x, int y) { return b[x] < b[y]; });
  struct Candidate {
    double dt;
    int i, j;
  };
  std::vector<Candidate> candidates;
  for (size_t i = 0; i < a.size(); ++i) {
    auto it = std::lower_bound(order.begin(), order.end(), a[i] - max_dt,
                               [&b](int j, double t) { return b[j] < t; });
    for (; it != order.end() && b[*it] <= a[i] + max_dt; ++it) {
      const double dt = std::abs(a[i] - b[*it]);
      if (dt <= max_dt) candidates.push_back({dt, static_cast<int>(i), *it});
    }
  }
  std::stable_sort(candidates.begin(), candidates.end(),
                   [](const Candidate& x, const Candidate& y) { return x.dt < y.dt; });
  std::vector<int> match(a.size(), -1);
  std::vector<char> used(b.size(), 0);
  for (const Candidate& c : candidates) {
    if (match[static_cast<size_t>(c.i)] >= 0 || used[static_cast<size_t>(c.j)]) continue;
    match[static_cast<size_t>(c.i)] = c.j;
    used[static_cast<size_t>(c.j)] = 1;
  }
  return match;
}

TumSequence ReadTumSequence(const std::string& dir, double max_dt) {
  namespace fs = std::filesystem;
  const std::string depth_txt = (fs::path(dir) / "depth.txt").string();
  const std::string rgb_txt = (fs::path(dir) / "rgb.txt").string();
  const std::string gt_txt = (fs::path(dir) / "groundtruth.txt").string();
  const std::vector<TimedName> depth = ReadTumList(depth_txt);
  const std::vector<TimedName> rgb = ReadTumList(rgb_txt);
  const std::vector<TimedPose> gt = ReadTumTrajectory(gt_txt);
  std::vector<double> td, tr, tg;
  for (const auto& d : depth) td.push_back(d.stamp_s);
  for (const auto& r : rgb) tr.push_back(r.stamp_s);
  for (const auto& g : gt) tg.push_back(g.stamp_s);
  const std::vector<int> to_rgb = AssociateTimestamps(td, tr, max_dt);
  const std::vector<int> to_gt = AssociateTimestamps(td, tg, max_dt);
  TumSequence seq;
  seq.depth_entries = static_cast<int>(depth.size());
  auto check_file = [](const std::string& list, int line, const std::string& path) {
    std::error_code ec;
    if (!fs::exists(path, ec)) {
      throw PerceptionError(list + ":" + std::to_string(line) + ": field 'filename': '" + path +
                            "' does not exist");
    }
    if (!fs::is_regular_file(path, ec)) {
      throw PerceptionError(list + ":" + std::to_string(line) + ": field 'filename': '" + path +
                            "' is not a regular file");
    }
  };
  for (size_t i = 0; i < depth.size(); ++i) {
    if (to_rgb[i] < 0) {
      ++seq.without_rgb;
      continue;
    }
    if (to_gt[i] < 0) {
      ++seq.without_pose;
      continue;
    }
    const TimedName& r = rgb[static_cast<size_t>(to_rgb[i])];
    const TimedPose& g = gt[static_cast<size_t>(to_gt[i])];
    TumFrame f;
    f.depth_path = (fs::path(dir) / depth[i].name).string();
    f.rgb_path = (fs::path(dir) / r.name).string();
    check_file(depth_txt, depth[i].line, f.depth_path);
    check_file(rgb_txt, r.line, f.rgb_path);
    f.depth_stamp_s = depth[i].stamp_s;
    f.rgb_stamp_s = r.stamp_s;
    f.pose_stamp_s = g.stamp_s;
    f.X_WC = g.X_WC;
    seq.frames.push_back(f);
  }
  if (seq.frames.empty()) {
    std::ostringstream o;
    o << dir << ": no depth frame has both an rgb image and a groundtruth pose within "
      << max_dt << " s (" << seq.depth_entries << " depth frames: " << seq.without_rgb
      << " without rgb, " << seq.without_pose << " without a pose)";
    throw PerceptionError(o.str());
  }
  return seq;
}

Intrinsics TumDefaultIntrinsics() {
  Intrinsics K;
  K.width = 640;
  K.height = 480;
  K.fx = K.fy = 525.0;
  K.cx = 319.5;
  K.cy = 239.5;
  return K;
}

TumSequenceWriter::TumSequenceWriter(std::string dir, double t0_s, double period_s,
                                     double rgb_delay_s, double pose_delay_s)
    : dir_(std::move(dir)),
      depth_txt_("# depth maps, 5000 units per metre\n# timestamp filename\n"),
      rgb_txt_("# color images\n# timestamp filename\n"),
      gt_txt_("# ground truth trajectory: the optical frame C in W\n"
              "# timestamp tx ty tz qx qy qz qw\n"),
      t0_(t0_s),
      period_(period_s),
      rgb_delay_(rgb_delay_s),
      pose_delay_(pose_delay_s) {
  for (const char* sub : {"rgb", "depth"}) {
    const std::filesystem::path p = std::filesystem::path(dir_) / sub;
    std::error_code ec;
    std::filesystem::create_directories(p, ec);
    if (ec || !std::filesystem::is_directory(p)) {
      throw PerceptionError("cannot create folder '" + p.string() + "'");
    }
  }
}

void TumSequenceWriter::Add(const RgbdFrame& frame) {
  const double t = t0_ + period_ * count_;
  char depth_name[64], rgb_name[64], line[320];
  std::snprintf(depth_name, sizeof depth_name, "depth/%.6f.png", t);
  std::snprintf(rgb_name, sizeof rgb_name, "rgb/%.6f.png", t + rgb_delay_);
  last_depth_ = (std::filesystem::path(dir_) / depth_name).string();
  last_rgb_ = (std::filesystem::path(dir_) / rgb_name).string();
  WriteDepthPng(last_depth_, frame.depth_m, kTumDepthScaleMPerUnit);
  if (!cv::imwrite(last_rgb_, frame.color_bgr))
    throw PerceptionError("cannot write colour image '" + last_rgb_ + "'");
  std::snprintf(line, sizeof line, "%.6f %s\n", t, depth_name);
  depth_txt_ += line;
  std::snprintf(line, sizeof line, "%.6f %s\n", t + rgb_delay_, rgb_name);
  rgb_txt_ += line;
  const Eigen::Quaterniond q(frame.X_WC.linear());
  const Eigen::Vector3d& p = frame.X_WC.translation();
  std::snprintf(line, sizeof line, "%.6f %.9f %.9f %.9f %.9f %.9f %.9f %.9f\n", t + pose_delay_,
                p.x(), p.y(), p.z(), q.x(), q.y(), q.z(), q.w());
  gt_txt_ += line;
  ++count_;
}

void TumSequenceWriter::Finish() {
  for (const auto& [name, text] : {std::pair<const char*, const std::string*>{"depth.txt", &depth_txt_},
                                   {"rgb.txt", &rgb_txt_},
                                   {"groundtruth.txt", &gt_txt_}}) {
    const std::string path = (std::filesystem::path(dir_) / name).string();
    std::ofstream out(path);
    if (!out || !(out << *text) || !out.flush())
      throw PerceptionError("cannot write '" + path + "'");
  }
}

}  // namespace shelly::perception
