#include "shelly/perception/tabletop.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <queue>

#include "shelly/ik/random.h"

namespace shelly::perception {

std::vector<Eigen::Vector3d> DepthToPoints(const cv::Mat& depth, const Intrinsics& K,
                                           const Eigen::Isometry3d& X_WC, int stride) {
  if (depth.type() != CV_32F || depth.cols != K.width || depth.rows != K.height) {
    throw PerceptionError("DepthToPoints: depth must be CV_32F and match the intrinsics' size");
  }
  const cv::Mat rays = PixelRays(K);
  std::vector<Eigen::Vector3d> pts;
  for (int v = 0; v < depth.rows; v += stride) {
    for (int u = 0; u < depth.cols; u += stride) {
      const float z = depth.at<float>(v, u);
      const cv::Vec2f r = rays.at<cv::Vec2f>(v, u);
      if (z > 0) pts.push_back(X_WC * Eigen::Vector3d(r[0] * z, r[1] * z, z));
    }
  }
  return pts;
}

const char* ToString(HandleStatus s) {
  switch (s) {
    case HandleStatus::kNoCup:
      return "no cup";
    case HandleStatus::kFound:
      return "found";
    case HandleStatus::kNotSeen:
      return "not seen";
  }
  return "?";
}

namespace {

// A voxel index (each coordinate within +-(2^20 - 1), as Add admits) packed into 63 bits, each
// coordinate offset by 2^20 into 21 bits: never 0, and ordered as the indices are
// lexicographically (x, then y, then z).
constexpr std::int64_t kVoxelOffset = std::int64_t{1} << 20;
std::uint64_t PackVoxel(const Eigen::Vector3i& c) {
  return static_cast<std::uint64_t>(c.x() + kVoxelOffset) << 42 |
         static_cast<std::uint64_t>(c.y() + kVoxelOffset) << 21 |
         static_cast<std::uint64_t>(c.z() + kVoxelOffset);
}
size_t SlotOf(std::uint64_t key, size_t mask) {  // splitmix64's finalizer
  key ^= key >> 30;
  key *= 0xbf58476d1ce4e5b9ull;
  key ^= key >> 27;
  key *= 0x94d049bb133111ebull;
  key ^= key >> 31;
  return static_cast<size_t>(key) & mask;
}

}  // namespace

PointFusion::PointFusion(double voxel_m) : voxel_m_(voxel_m) {
  if (!std::isfinite(voxel_m) || voxel_m < 1e-4 || voxel_m > 0.1) {
    throw PerceptionError("PointFusion: voxel size must be in [1e-4, 0.1] m");
  }
}

void PointFusion::Grow() {
  std::vector<Slot> slots(std::max<size_t>(1024, 2 * slots_.size()));
  const size_t mask = slots.size() - 1;
  for (const Slot& old : slots_) {
    if (old.key == 0) continue;
    size_t s = SlotOf(old.key, mask);
    while (slots[s].key != 0) s = (s + 1) & mask;
    slots[s] = old;
  }
  slots_ = std::move(slots);
}

PointFusion::Slot& PointFusion::SlotFor(std::uint64_t key) {
  if (2 * (used_ + 1) > slots_.size()) Grow();
  const size_t mask = slots_.size() - 1;
  size_t s = SlotOf(key, mask);
  while (slots_[s].key != 0 && slots_[s].key != key) s = (s + 1) & mask;
  if (slots_[s].key == 0) {
    slots_[s].key = key;
    ++used_;
  }
  return slots_[s];
}

void PointFusion::Add(const std::vector<Eigen::Vector3d>& pts) {
  // Neighbouring pixels mostly fall in the same voxel: the last voxel's slot is kept (valid
  // until the next insertion of a new voxel, which may grow the table).
  std::uint64_t last_key = 0;
  Slot* last = nullptr;
  for (const auto& p : pts) {
    // Beyond +-1e6 voxels the integer index would overflow: such a point is as bad as a NaN.
    if (!p.allFinite() || p.cwiseAbs().maxCoeff() > 1e6 * voxel_m_) {
      ++skipped_;
      continue;
    }
    const std::uint64_t key = PackVoxel((p / voxel_m_).array().floor().cast<int>());
    if (key != last_key) {
      last = &SlotFor(key);
      last_key = key;
    }
    last->sum += p;
    ++last->count;
    ++added_;
  }
}

std::vector<Eigen::Vector3d> PointFusion::Points() const {
  std::vector<const Slot*> sorted;
  sorted.reserve(used_);
  for (const Slot& slot : slots_)
    if (slot.key != 0) sorted.push_back(&slot);
  std::sort(sorted.begin(), sorted.end(), [](const Slot* a, const Slot* b) { return a->key < b->key; });
  std::vector<Eigen::Vector3d> out;
  out.reserve(sorted.size());
  for (const Slot* slot : sorted) out.push_back(slot->sum / slot->count);
  return out;
}

namespace {

struct CellHash {
  size_t operator()(const Eigen::Vector3i& c) const {
    return static_cast<size_t>(c.x()) * 73856093u ^ static_cast<size_t>(c.y()) * 19349663u ^
           static_cast<size_t>(c.z()) * 83492791u;
  }
};
struct CellEq {
  bool operator()(const Eigen::Vector3i& a, const Eigen::Vector3i& b) const { return a == b; }
};

constexpr double kDeg = 180.0 / M_PI;

std::string Format(const char* fmt, double a, double b = 0, double c = 0, double d = 0) {
  char buf[256];
  std::snprintf(buf, sizeof buf, fmt, a, b, c, d);
  return buf;
}

double Percentile(std::vector<double> v, double q) {
  if (v.empty()) return std::numeric_limits<double>::quiet_NaN();
  const size_t k = std::min(v.size() - 1, static_cast<size_t>(q * static_cast<double>(v.size())));
  std::nth_element(v.begin(), v.begin() + static_cast<long>(k), v.end());
  return v[k];
}

struct Circle {
  Eigen::Vector2d c = Eigen::Vector2d::Zero();
  double r = 0;
};

// Algebraic (Kasa) circle fit of the points with use[i], on coordinates centred at their mean.
bool KasaFit(const std::vector<Eigen::Vector2d>& p, const std::vector<char>& use, Circle* out) {
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  int n = 0;
  for (size_t i = 0; i < p.size(); ++i) {
    if (use[i]) mean += p[i], ++n;
  }
  if (n < 3) return false;
  mean /= n;
  Eigen::Matrix3d AtA = Eigen::Matrix3d::Zero();
  Eigen::Vector3d Atb = Eigen::Vector3d::Zero();
  for (size_t i = 0; i < p.size(); ++i) {
    if (!use[i]) continue;
    const Eigen::Vector2d q = p[i] - mean;
    const Eigen::Vector3d a(q.x(), q.y(), 1.0);
    AtA += a * a.transpose();
    Atb += a * -q.squaredNorm();
  }
  const Eigen::Vector3d s = AtA.ldlt().solve(Atb);
  const Eigen::Vector2d c(-s[0] / 2, -s[1] / 2);
  const double r2 = c.squaredNorm() - s[2];
  if (!s.allFinite() || !(r2 > 0)) return false;
  out->c = c + mean;
  out->r = std::sqrt(r2);
  return true;
}

// Gauss-Newton on the geometric distance |p - c| - r over the points with use[i].
void GeometricFit(const std::vector<Eigen::Vector2d>& p, const std::vector<char>& use,
                  Circle* circle) {
  for (int it = 0; it < 30; ++it) {
    Eigen::Matrix3d JtJ = Eigen::Matrix3d::Zero();
    Eigen::Vector3d Jte = Eigen::Vector3d::Zero();
    for (size_t i = 0; i < p.size(); ++i) {
      if (!use[i]) continue;
      const Eigen::Vector2d d = p[i] - circle->c;
      const double dist = std::max(1e-12, d.norm());
      const Eigen::Vector3d J(-d.x() / dist, -d.y() / dist, -1.0);
      JtJ += J * J.transpose();
      Jte += J * (dist - circle->r);
    }
    const Eigen::Vector3d step = JtJ.ldlt().solve(-Jte);
    if (!step.allFinite()) return;
    circle->c += step.head<2>();
    circle->r += step[2];
    if (step.norm() < 1e-10) return;
  }
}

// The cluster's cylinder test and, for a cup, its handle. `h` is the height above the table,
// `xy` the coordinates in the plane (ex, ey).
struct CylinderFit {
  bool fitted = false;
  Circle circle;
  double top = 0, rms = 0, coverage = 0, unexplained = 0;
  std::vector<int> handle;  // indices of the handle candidates
};

// The direction (about the circle's centre) of the +-25 degree window holding the most points
// handle_min..max_offset outside the circle that reach min_handle_reach_m outside it, ties (and
// windows with none) broken by all its points handle_min..max_offset outside; all its points
// in *count. A handle the look finds reaches min_handle_reach_m (DetectTabletop's reach test),
// and a wall smeared by fusing views whose head errors differ lies within about a centimetre
// of the circle all round its seen side: the most points alone picked such a smear over a
// handle seen over the rim (bench seed 3 task 16: 177 deg, the handle at -53 deg).
double DensestOutside(const std::vector<Eigen::Vector2d>& xy, const Circle& circle,
                      const TabletopOptions& o, int* count) {
  constexpr int kBins = 72, kHalf = 5;  // 5 degree bins
  int hist[kBins] = {0}, far[kBins] = {0};
  for (const auto& p : xy) {
    const Eigen::Vector2d d = p - circle.c;
    const double e = d.norm() - circle.r;
    if (e > o.handle_min_offset_m && e < o.handle_max_offset_m) {
      const double a = std::atan2(d.y(), d.x());
      const int b = std::clamp(static_cast<int>((a + M_PI) / (2 * M_PI) * kBins), 0, kBins - 1);
      ++hist[b];
      if (e >= o.min_handle_reach_m) ++far[b];
    }
  }
  int best = -1, best_far = -1;
  double dir = 0;
  for (int b = 0; b < kBins; ++b) {
    int sum = 0, sum_far = 0;
    for (int k = -kHalf; k <= kHalf; ++k) {
      sum += hist[(b + k + kBins) % kBins];
      sum_far += far[(b + k + kBins) % kBins];
    }
    if (sum_far > best_far || (sum_far == best_far && sum > best))
      best = sum, best_far = sum_far, dir = -M_PI + (b + 0.5) * 2 * M_PI / kBins;
  }
  if (count) *count = best;
  return dir;
}

// The angle (rad) covered by directions (rad): 2 pi less the largest gap between neighbours;
// 0 for none.
double AngleCovered(std::vector<double> angles) {
  if (angles.empty()) return 0;
  std::sort(angles.begin(), angles.end());
  double gap = 2 * M_PI - (angles.back() - angles.front());
  for (size_t k = 1; k < angles.size(); ++k) gap = std::max(gap, angles[k] - angles[k - 1]);
  return 2 * M_PI - gap;
}

void DescribeAround(const std::vector<Eigen::Vector2d>& xy, const std::vector<double>& h,
                    const std::vector<char>& wall, const TabletopOptions& o, CylinderFit* f);

CylinderFit FitCylinder(const std::vector<Eigen::Vector2d>& xy, const std::vector<double>& h,
                        const TabletopOptions& o) {
  CylinderFit f;
  const double top_max = *std::max_element(h.begin(), h.end());
  std::vector<int> wall_idx;
  std::vector<char> wall(xy.size(), 0);
  for (size_t i = 0; i < xy.size(); ++i) {
    wall[i] = h[i] < top_max - o.rim_band_m;
    if (wall[i]) wall_idx.push_back(static_cast<int>(i));
  }
  const int n_wall = static_cast<int>(wall_idx.size());
  if (n_wall < 20) return f;
  // Seeded RANSAC circles through three wall points (a handle or a box's faces cannot pull
  // it), then Gauss-Newton on shrinking inlier bands.
  ik::SplitMix64 rng(o.seed ^ 0xC1C1Eull);
  std::vector<int> sample;
  const int step = std::max(1, n_wall / 3000);
  for (int k = 0; k < n_wall; k += step) sample.push_back(wall_idx[static_cast<size_t>(k)]);
  int best = 0;
  for (int it = 0; it < 200; ++it) {
    auto pick = [&] {
      return xy[static_cast<size_t>(wall_idx[std::min<size_t>(
          wall_idx.size() - 1, static_cast<size_t>(rng.Uniform01() * n_wall))])];
    };
    const Eigen::Vector2d a = pick(), b = pick(), c = pick();
    // Circumcentre.
    const Eigen::Vector2d ab = b - a, ac = c - a;
    const double den = 2 * (ab.x() * ac.y() - ab.y() * ac.x());
    if (std::abs(den) < 1e-12) continue;
    const Eigen::Vector2d u((ac.y() * ab.squaredNorm() - ab.y() * ac.squaredNorm()) / den,
                            (ab.x() * ac.squaredNorm() - ac.x() * ab.squaredNorm()) / den);
    const double radius = u.norm();
    if (radius > 2 * o.max_cup_radius_m + 0.5) continue;  // hopeless: no cup, keep the Kasa fit
    const Eigen::Vector2d centre = a + u;
    // Score: points on the circle, minus twice those well inside it (a solid cup's wall hides
    // everything inside it: a circle through the wall and the handle has the wall inside).
    int count = 0;
    for (const int i : sample) {
      const double e = (xy[static_cast<size_t>(i)] - centre).norm() - radius;
      count += std::abs(e) < 0.003 ? 1 : e < -0.006 ? -2 : 0;
    }
    if (count > best) best = count, f.circle.c = centre, f.circle.r = radius;
  }
  if (best == 0) {
    if (!KasaFit(xy, wall, &f.circle)) return f;
    GeometricFit(xy, wall, &f.circle);
  }
  // A handle is left out of the fit, with the wall behind it: the arc seen from one side is
  // also fitted within a few mm by a larger circle through the handle's root, and the
  // least-squares fit slides there if the handle's points are in.
  int n_handle = 0;
  const double dir0 = DensestOutside(xy, f.circle, o, &n_handle);
  std::vector<char> fit = wall;
  if (n_handle >= o.min_handle_points) {
    for (size_t i = 0; i < xy.size(); ++i) {
      const Eigen::Vector2d d = xy[i] - f.circle.c;
      if (std::abs(std::remainder(std::atan2(d.y(), d.x()) - dir0, 2 * M_PI)) < 35 * M_PI / 180)
        fit[i] = 0;
    }
  }
  std::vector<char> in = fit;
  for (const double band : {0.010, 0.006, 0.005}) {
    int n_in = 0;
    for (size_t i = 0; i < xy.size(); ++i) {
      in[i] = fit[i] && std::abs((xy[i] - f.circle.c).norm() - f.circle.r) < band;
      n_in += in[i];
    }
    if (n_in < 10) return f;
    GeometricFit(xy, in, &f.circle);
  }
  if (!(f.circle.r > 0) || !std::isfinite(f.circle.r)) return f;
  f.fitted = true;
  DescribeAround(xy, h, wall, o, &f);
  return f;
}

// Given f->circle: the handle's points, the wall's RMS, unexplained fraction and coverage (the
// wall points within 5 mm of the circle) and the top.
void DescribeAround(const std::vector<Eigen::Vector2d>& xy, const std::vector<double>& h,
                    const std::vector<char>& wall, const TabletopOptions& o, CylinderFit* fp) {
  CylinderFit& f = *fp;
  const double top_max = *std::max_element(h.begin(), h.end());
  const int n_wall = static_cast<int>(std::count(wall.begin(), wall.end(), 1));
  // Points outside the wall by handle_min..max_offset: a handle if within +-25 degrees of the
  // densest such direction (a handle is a compact bar; a box's faces are not).
  const double handle_dir = DensestOutside(xy, f.circle, o, nullptr);
  double sq = 0;
  int n_in = 0, unexplained = 0;
  std::vector<double> angles;
  for (size_t i = 0; i < xy.size(); ++i) {
    const Eigen::Vector2d d = xy[i] - f.circle.c;
    const double e = d.norm() - f.circle.r;
    const bool handle = e > o.handle_min_offset_m && e < o.handle_max_offset_m &&
                        std::abs(std::remainder(std::atan2(d.y(), d.x()) - handle_dir, 2 * M_PI)) <
                            27.5 * M_PI / 180;
    if (wall[i] && std::abs(e) < 0.005) {
      sq += e * e;
      ++n_in;
      angles.push_back(std::atan2(d.y(), d.x()));
    } else if (wall[i] && !handle && (e <= -0.005 || e >= o.handle_min_offset_m)) {
      ++unexplained;
    }
    if (handle) f.handle.push_back(static_cast<int>(i));
  }
  f.rms = std::sqrt(sq / std::max(1, n_in));
  f.unexplained = static_cast<double>(unexplained) / std::max(1, n_wall);
  f.coverage = AngleCovered(std::move(angles));
  // The top: the points over the inside of the circle near the highest (the lid or rim seen
  // from above), their median; the maximum of noisy points would sit ~2 sigma too high.
  std::vector<double> cap;
  for (size_t i = 0; i < xy.size(); ++i) {
    if (h[i] > top_max - o.rim_band_m && (xy[i] - f.circle.c).norm() < f.circle.r - 0.005)
      cap.push_back(h[i]);
  }
  f.top = cap.size() >= 20 ? Percentile(cap, 0.5) : top_max;
}

// The circle of the top's outline, for an object whose side wall fails the cup test (a mug seen
// from above: its wall at grazing incidence, or hidden behind its handle): the points of the top
// band (within rim_band_m of the highest), in each 5 degree sector about their centre the
// farthest from it; a circle fitted to those (algebraic, then geometric on the ones within 3 mm
// of it), the sectors taken again about the new centre, three rounds. coverage = the angle
// covered by the outline points within 3 mm of the circle, rms = the RMS distance of all the
// outline's points from it (a square's corners count); the handle, the top and the unexplained
// fraction as for a wall fit (DescribeAround). A handle's top bar is kHandleTopBelowRimM below
// the rim, out of the band.
CylinderFit FitTopOutline(const std::vector<Eigen::Vector2d>& xy, const std::vector<double>& h,
                          const TabletopOptions& o) {
  CylinderFit f;
  const double top_max = *std::max_element(h.begin(), h.end());
  std::vector<char> wall(xy.size(), 0);
  std::vector<Eigen::Vector2d> band;
  Eigen::Vector2d c = Eigen::Vector2d::Zero();
  for (size_t i = 0; i < xy.size(); ++i) {
    wall[i] = h[i] < top_max - o.rim_band_m;
    if (!wall[i]) band.push_back(xy[i]), c += xy[i];
  }
  if (band.size() < 20) return f;
  c /= static_cast<double>(band.size());
  constexpr int kSectors = 72;
  std::vector<Eigen::Vector2d> outline;
  for (int round = 0; round < 3; ++round) {
    int far[kSectors];
    double far_d[kSectors];
    for (int k = 0; k < kSectors; ++k) far[k] = -1, far_d[k] = 0;
    for (size_t i = 0; i < band.size(); ++i) {
      const Eigen::Vector2d d = band[i] - c;
      const int k = std::clamp(
          static_cast<int>((std::atan2(d.y(), d.x()) + M_PI) / (2 * M_PI) * kSectors), 0,
          kSectors - 1);
      if (d.norm() > far_d[k]) far_d[k] = d.norm(), far[k] = static_cast<int>(i);
    }
    outline.clear();
    for (int k = 0; k < kSectors; ++k)
      if (far[k] >= 0) outline.push_back(band[static_cast<size_t>(far[k])]);
    std::vector<char> use(outline.size(), 1);
    Circle circle;
    if (!KasaFit(outline, use, &circle)) return f;
    for (size_t i = 0; i < outline.size(); ++i)
      use[i] = std::abs((outline[i] - circle.c).norm() - circle.r) < 0.003;
    GeometricFit(outline, use, &circle);
    if (!(circle.r > 0) || !std::isfinite(circle.r) || !circle.c.allFinite()) return f;
    f.circle = circle;
    c = circle.c;
  }
  f.fitted = true;
  DescribeAround(xy, h, wall, o, &f);
  double sq = 0;
  std::vector<double> angles;
  for (const auto& p : outline) {
    const Eigen::Vector2d d = p - f.circle.c;
    const double e = d.norm() - f.circle.r;
    sq += e * e;
    if (std::abs(e) < 0.003) angles.push_back(std::atan2(d.y(), d.x()));
  }
  f.rms = std::sqrt(sq / static_cast<double>(outline.size()));
  f.coverage = AngleCovered(std::move(angles));
  return f;
}

}  // namespace

Tabletop DetectTabletop(const std::vector<Eigen::Vector3d>& pts, const TabletopOptions& o) {
  Tabletop r;
  r.table_reason = "fewer than 3 points";
  r.cup_reason = "no table";
  if (pts.size() < 3) return r;
  ik::SplitMix64 rng(o.seed);
  const int n = static_cast<int>(pts.size());
  auto tilt_of = [](const Eigen::Vector3d& nn) { return std::acos(std::clamp(nn.z(), -1.0, 1.0)); };
  auto refusal = [&](double tilt, double height) -> std::string {
    if (tilt > o.max_tilt_rad) {
      return Format("its normal is %.1f deg from +z (at most %.1f)", tilt * kDeg,
                    o.max_tilt_rad * kDeg);
    }
    if (height < o.min_table_height_m || height > o.max_table_height_m) {
      return Format("its height %.3f m is outside [%.2f, %.2f] m", height, o.min_table_height_m,
                    o.max_table_height_m);
    }
    return "";
  };
  // Sequential RANSAC: the largest plane of the points left, refined by least squares (PCA)
  // on all its inliers; a refused one (tilted, or at an implausible height) is removed and
  // the next largest tried, up to four planes.
  std::vector<char> removed(static_cast<size_t>(n), 0);
  PlaneCandidate table;
  std::vector<int> inliers;
  double offset = 0;
  bool have_table = false;
  for (int round = 0; round < 4 && !have_table; ++round) {
    std::vector<int> left;
    for (int i = 0; i < n; ++i) {
      if (!removed[static_cast<size_t>(i)]) left.push_back(i);
    }
    if (static_cast<int>(left.size()) < std::max(3, o.min_table_points)) break;
    std::vector<int> sample;  // RANSAC votes on a subsample (every point votes at refinement)
    const size_t step = std::max<size_t>(1, left.size() / 5000);
    for (size_t k = 0; k < left.size(); k += step) sample.push_back(left[k]);
    const int m = static_cast<int>(sample.size());
    auto pick = [&]() -> const Eigen::Vector3d& {
      return pts[static_cast<size_t>(
          sample[static_cast<size_t>(std::min(m - 1, static_cast<int>(rng.Uniform01() * m)))])];
    };
    int best_count = 0;
    Eigen::Vector3d best_n = Eigen::Vector3d::UnitZ();
    double best_d = 0;
    for (int it = 0; it < o.ransac_iterations; ++it) {
      const Eigen::Vector3d &a = pick(), &b = pick(), &c = pick();
      Eigen::Vector3d nn = (b - a).cross(c - a);
      if (nn.norm() < 1e-9) continue;
      nn.normalize();
      if (nn.z() < 0) nn = -nn;
      const double d = nn.dot(a);
      int count = 0;
      for (const int i : sample)
        count += std::abs(nn.dot(pts[static_cast<size_t>(i)]) - d) < o.plane_tolerance_m;
      if (count > best_count) best_count = count, best_n = nn, best_d = d;
    }
    if (best_count < 3) break;
    PlaneCandidate pc;
    std::vector<int> in;
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    for (const int i : left) {
      const auto& p = pts[static_cast<size_t>(i)];
      if (std::abs(best_n.dot(p) - best_d) < o.plane_tolerance_m) in.push_back(i), mean += p;
    }
    mean /= static_cast<double>(in.size());
    Eigen::Matrix3d C = Eigen::Matrix3d::Zero();
    for (const int i : in) {
      const Eigen::Vector3d q = pts[static_cast<size_t>(i)] - mean;
      C += q * q.transpose();
    }
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(C);
    Eigen::Vector3d normal = eig.eigenvectors().col(0);
    if (normal.z() < 0) normal = -normal;
    pc.normal_W = normal;
    pc.height_m = mean.z();
    pc.inliers = static_cast<int>(in.size());
    pc.tilt_rad = tilt_of(normal);
    if (pc.inliers < o.min_table_points) break;
    const std::string why = refusal(pc.tilt_rad, pc.height_m);
    if (why.empty()) {
      table = pc;
      inliers = std::move(in);
      offset = normal.dot(mean);
      have_table = true;
    } else {
      if (!r.plane_refused) {
        r.plane_refused = true;
        r.refused_plane = pc;
        r.refused_reason = why;
      }
      for (const int i : in) removed[static_cast<size_t>(i)] = 1;
    }
  }
  if (!have_table) {
    r.table_reason = "no plane of at least " + std::to_string(o.min_table_points) +
                     " points is level (normal within " + Format("%.1f", o.max_tilt_rad * kDeg) +
                     " deg of +z) at a plausible height (" +
                     Format("[%.2f, %.2f] m", o.min_table_height_m, o.max_table_height_m) + ")";
    if (r.plane_refused) {
      r.table_reason += "; the largest plane (" + std::to_string(r.refused_plane.inliers) +
                        " points) is refused: " + r.refused_reason;
    }
    return r;
  }
  const Eigen::Vector3d normal = table.normal_W;
  r.table_found = true;
  r.table_reason.clear();
  r.normal_W = normal;
  r.offset_m = offset;
  r.table_height_m = table.height_m;
  r.table_inliers = table.inliers;
  // Table extent (in the plane's xy): the inliers' bounding box.
  const Eigen::Vector3d ex = (Eigen::Vector3d::UnitX() - normal.x() * normal).normalized();
  const Eigen::Vector3d ey = normal.cross(ex);
  double x0 = 1e9, x1 = -1e9, y0 = 1e9, y1 = -1e9;
  for (const int i : inliers) {
    const Eigen::Vector3d& p = pts[static_cast<size_t>(i)];
    x0 = std::min(x0, ex.dot(p)), x1 = std::max(x1, ex.dot(p));
    y0 = std::min(y0, ey.dot(p)), y1 = std::max(y1, ey.dot(p));
  }
  // Points above the table, over it.
  std::vector<Eigen::Vector3d> above;
  for (const auto& p : pts) {
    const double h = normal.dot(p) - offset;
    const double x = ex.dot(p), y = ey.dot(p);
    // A clustering cell index beyond int would overflow its cast (undefined behaviour): a
    // point that far out is left out. Defensive: the table's extent comes from its inliers, and
    // no hostile cloud tried (tabletop_test's) got such a point into the band above it.
    if (h > o.min_object_height_m && h < o.max_object_height_m && x > x0 && x < x1 && y > y0 &&
        y < y1 && p.cwiseAbs().maxCoeff() < 1e9 * o.cluster_cell_m)
      above.push_back(p);
  }
  // Grid-connectivity clusters.
  std::unordered_map<Eigen::Vector3i, std::vector<int>, CellHash, CellEq> grid;
  std::vector<Eigen::Vector3i> cell_order;  // first-seen order: deterministic clusters
  for (int i = 0; i < static_cast<int>(above.size()); ++i) {
    const Eigen::Vector3i cell = (above[i] / o.cluster_cell_m).array().floor().cast<int>();
    auto& members = grid[cell];
    if (members.empty()) cell_order.push_back(cell);
    members.push_back(i);
  }
  std::unordered_map<Eigen::Vector3i, int, CellHash, CellEq> cluster_of;
  std::vector<std::vector<int>> clusters;
  for (const auto& cell : cell_order) {
    if (cluster_of.count(cell)) continue;
    const int id = static_cast<int>(clusters.size());
    clusters.emplace_back();
    std::queue<Eigen::Vector3i> q;
    q.push(cell);
    cluster_of[cell] = id;
    while (!q.empty()) {
      const Eigen::Vector3i c = q.front();
      q.pop();
      const auto& m = grid.at(c);
      clusters[id].insert(clusters[id].end(), m.begin(), m.end());
      for (int dx = -1; dx <= 1; ++dx) {
        for (int dy = -1; dy <= 1; ++dy) {
          for (int dz = -1; dz <= 1; ++dz) {
            const Eigen::Vector3i nb = c + Eigen::Vector3i(dx, dy, dz);
            if (grid.count(nb) && !cluster_of.count(nb)) {
              cluster_of[nb] = id;
              q.push(nb);
            }
          }
        }
      }
    }
  }
  std::vector<const std::vector<int>*> big;
  for (const auto& c : clusters) {
    if (static_cast<int>(c.size()) >= o.min_cluster_points) {
      big.push_back(&c);
    } else {
      ++r.small_clusters;
      r.small_cluster_points += static_cast<int>(c.size());
    }
  }
  std::stable_sort(big.begin(), big.end(),
                   [](const auto* a, const auto* b) { return a->size() > b->size(); });
  // Why a fit is no cup ("" if it is one): of the side wall, or (on_top) of the top's outline.
  auto CupTest = [&o](const CylinderFit& f, bool on_top) -> std::string {
    if (!f.fitted)
      return on_top ? "too few points on its top to fit its outline"
                    : "too few side-wall points to fit a cylinder";
    const double min_coverage = on_top ? o.min_top_coverage_rad : o.min_wall_coverage_rad;
    const double max_rms = on_top ? o.max_top_rms_m : o.max_cup_rms_m;
    if (f.coverage < min_coverage)
      return Format(on_top ? "%.0f deg of it seen (at least %.0f)"
                           : "%.0f deg of its wall seen (at least %.0f)",
                    f.coverage * kDeg, min_coverage * kDeg);
    if (f.circle.r < o.min_cup_radius_m || f.circle.r > o.max_cup_radius_m)
      return Format("radius %.3f m outside [%.3f, %.3f] m", f.circle.r, o.min_cup_radius_m,
                    o.max_cup_radius_m);
    if (f.top < o.min_cup_height_m || f.top > o.max_cup_height_m)
      return Format("height %.3f m outside [%.3f, %.3f] m", f.top, o.min_cup_height_m,
                    o.max_cup_height_m);
    if (f.rms > max_rms)
      return Format(on_top ? "circle fit RMS %.1f mm above %.1f mm"
                           : "cylinder fit RMS %.1f mm above %.1f mm",
                    f.rms * 1e3, max_rms * 1e3);
    if (f.unexplained > o.max_unexplained_fraction)
      return Format("%.0f %% of its wall points are neither on the cylinder nor a handle (at "
                    "most %.0f %%)",
                    100 * f.unexplained, 100 * o.max_unexplained_fraction);
    return "";
  };
  std::vector<CylinderFit> fits;
  double best_rms = 1e9;
  for (const auto* cl : big) {
    TabletopObject obj;
    obj.points = static_cast<int>(cl->size());
    obj.min_W = obj.max_W = above[cl->front()];
    std::vector<Eigen::Vector2d> xy;
    std::vector<double> h;
    for (const int i : *cl) {
      obj.min_W = obj.min_W.cwiseMin(above[i]);
      obj.max_W = obj.max_W.cwiseMax(above[i]);
      xy.emplace_back(ex.dot(above[i]), ey.dot(above[i]));
      h.push_back(normal.dot(above[i]) - offset);
    }
    obj.height_m = *std::max_element(h.begin(), h.end());
    // The box stands on the table: its bottom is the plane's z under the box's centre.
    const Eigen::Vector2d mid = 0.5 * (obj.min_W + obj.max_W).head<2>();
    obj.min_W.z() = (offset - normal.x() * mid.x() - normal.y() * mid.y()) / normal.z();
    CylinderFit f = FitCylinder(xy, h, o);
    std::string why = CupTest(f, false);
    if (!why.empty()) {
      CylinderFit g = FitTopOutline(xy, h, o);
      const std::string why_top = CupTest(g, true);
      if (why_top.empty()) {
        f = std::move(g);
        why.clear();
        obj.fit_on_top = true;
      } else {
        why += "; its top's outline: " + why_top;
      }
    }
    if (f.fitted) {
      obj.radius_m = f.circle.r;
      obj.rms_m = f.rms;
      obj.coverage_rad = f.coverage;
      obj.axis_W = f.circle.c.x() * ex + f.circle.c.y() * ey + offset * normal;
    }
    obj.cup_test = why;
    if (why.empty()) {
      obj.is_cup_shaped = true;
      ++r.cup_candidates;
      if (f.rms < best_rms) {
        best_rms = f.rms;
        r.cup_object = static_cast<int>(r.objects.size());
      }
    }
    r.objects.push_back(obj);
    fits.push_back(std::move(f));
  }
  if (r.cup_object < 0) {
    if (r.objects.empty()) {
      r.cup_reason = "no object on the table (" + std::to_string(r.small_clusters) +
                     " clusters below " + std::to_string(o.min_cluster_points) + " points)";
    } else {
      r.cup_reason = "no object passes the cup test:";
      for (size_t k = 0; k < r.objects.size(); ++k) {
        r.cup_reason += (k ? "; object " : " object ") + std::to_string(k) + " (" +
                        std::to_string(r.objects[k].points) + " points): " + r.objects[k].cup_test;
      }
    }
    return r;
  }
  // The cup and its handle.
  const TabletopObject& cup = r.objects[static_cast<size_t>(r.cup_object)];
  const CylinderFit& f = fits[static_cast<size_t>(r.cup_object)];
  const std::vector<int>& cl = *big[static_cast<size_t>(r.cup_object)];
  r.cup_found = true;
  r.cup_reason.clear();
  r.cup_radius_m = f.circle.r;
  r.cup_height_m = f.top;
  r.cup_rms_m = f.rms;
  r.cup_coverage_rad = f.coverage;
  r.cup_fit_on_top = cup.fit_on_top;
  r.cup_points = cup.points;
  r.cup_center_W = f.circle.c.x() * ex + f.circle.c.y() * ey + (offset + 0.5 * f.top) * normal;
  // Handle candidates: outside the wall, below the rim.
  std::vector<Eigen::Vector2d> off;
  std::vector<double> hh;
  for (const int k : f.handle) {
    const Eigen::Vector3d& p = above[static_cast<size_t>(cl[static_cast<size_t>(k)])];
    const double height = normal.dot(p) - offset;
    if (height > f.top - 0.004) continue;
    off.push_back(Eigen::Vector2d(ex.dot(p), ey.dot(p)) - f.circle.c);
    hh.push_back(height);
  }
  r.handle_points = static_cast<int>(off.size());
  r.handle_status = HandleStatus::kNotSeen;
  if (r.handle_points < o.min_handle_points) {
    r.handle_reason = std::to_string(r.handle_points) + " points outside the wall (at least " +
                      std::to_string(o.min_handle_points) + ")";
    return r;
  }
  // Direction: the mean direction, then centred on the extent across it (a handle seen from
  // its side shows one flank, whose points are half its thickness off its middle plane).
  Eigen::Vector2d sum = Eigen::Vector2d::Zero();
  for (const auto& d : off) sum += d.normalized();
  double theta = std::atan2(sum.y(), sum.x());
  std::vector<double> rho;
  for (const auto& d : off) rho.push_back(d.norm());
  const double rho_mid = Percentile(rho, 0.5), rho_out = Percentile(rho, 0.95);
  for (int it = 0; it < 2; ++it) {
    const Eigen::Vector2d across(-std::sin(theta), std::cos(theta));
    std::vector<double> t;
    for (const auto& d : off) t.push_back(across.dot(d));
    const double t_mid = 0.5 * (Percentile(t, 0.05) + Percentile(t, 0.95));
    theta += std::atan2(t_mid, rho_mid);
  }
  theta = std::atan2(std::sin(theta), std::cos(theta));
  {
    const Eigen::Vector3d d_W = std::cos(theta) * ex + std::sin(theta) * ey;
    r.handle_seen_direction_rad = std::atan2(d_W.y(), d_W.x());
  }
  const double h_lo = Percentile(hh, 0.05), h_hi = Percentile(hh, 0.95);
  if (h_hi - h_lo < o.min_handle_height_m) {
    r.handle_reason = Format("only %.0f mm of its height seen (at least %.0f mm)",
                             (h_hi - h_lo) * 1e3, o.min_handle_height_m * 1e3);
    return r;
  }
  if (rho_out - f.circle.r < o.min_handle_reach_m) {
    r.handle_reason = Format("its points reach %.0f mm outside the wall (at least %.0f mm)",
                             (rho_out - f.circle.r) * 1e3, o.min_handle_reach_m * 1e3);
    return r;
  }
  r.handle_status = HandleStatus::kFound;
  r.handle_seen_direction_rad = std::numeric_limits<double>::quiet_NaN();
  const Eigen::Vector3d d_W = std::cos(theta) * ex + std::sin(theta) * ey;
  r.handle_direction_rad = std::atan2(d_W.y(), d_W.x());
  const Eigen::Vector2d g =
      f.circle.c + 0.5 * (f.circle.r + rho_out) * Eigen::Vector2d(std::cos(theta), std::sin(theta));
  r.handle_grasp_point_W = g.x() * ex + g.y() * ey + (offset + 0.5 * (h_lo + h_hi)) * normal;
  return r;
}

}  // namespace shelly::perception
