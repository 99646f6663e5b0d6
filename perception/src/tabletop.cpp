#include "shelly/perception/tabletop.h"

#include <Eigen/Eigenvalues>
#include <cmath>
#include <queue>
#include <unordered_map>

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

}  // namespace

Tabletop DetectTabletop(const std::vector<Eigen::Vector3d>& pts, const TabletopOptions& o) {
  Tabletop r;
  if (pts.size() < 3) return r;
  ik::SplitMix64 rng(o.seed);
  const int n = static_cast<int>(pts.size());
  auto pick = [&] { return std::min(n - 1, static_cast<int>(rng.Uniform01() * n)); };
  // RANSAC on a subsample for speed (every point still votes at the refinement).
  std::vector<int> sample;
  for (int i = 0; i < n; i += std::max(1, n / 5000)) sample.push_back(i);
  int best_count = 0;
  Eigen::Vector3d best_n = Eigen::Vector3d::UnitZ();
  double best_d = 0;
  for (int it = 0; it < o.ransac_iterations; ++it) {
    const Eigen::Vector3d &a = pts[pick()], &b = pts[pick()], &c = pts[pick()];
    Eigen::Vector3d nn = (b - a).cross(c - a);
    if (nn.norm() < 1e-9) continue;
    nn.normalize();
    if (nn.z() < 0) nn = -nn;
    if (std::acos(std::min(1.0, nn.z())) > o.max_tilt_rad) continue;
    const double d = nn.dot(a);
    int count = 0;
    for (const int i : sample) count += std::abs(nn.dot(pts[i]) - d) < o.plane_tolerance_m;
    // Prefer the higher plane on ties (the table over the floor).
    if (count > best_count || (count == best_count && d > best_d)) {
      best_count = count;
      best_n = nn;
      best_d = d;
    }
  }
  if (best_count < 3) return r;
  // Least-squares refinement on all inliers (PCA).
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  std::vector<const Eigen::Vector3d*> inliers;
  for (const auto& p : pts) {
    if (std::abs(best_n.dot(p) - best_d) < o.plane_tolerance_m) {
      inliers.push_back(&p);
      mean += p;
    }
  }
  mean /= static_cast<double>(inliers.size());
  Eigen::Matrix3d C = Eigen::Matrix3d::Zero();
  for (const auto* p : inliers) C += (*p - mean) * (*p - mean).transpose();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(C);
  Eigen::Vector3d normal = eig.eigenvectors().col(0);
  if (normal.z() < 0) normal = -normal;
  r.table_found = true;
  r.normal_W = normal;
  r.offset_m = normal.dot(mean);
  r.table_inliers = static_cast<int>(inliers.size());
  // Table extent (in the plane's xy): the inliers' bounding box, shrunk by nothing.
  Eigen::Vector3d ex = (Eigen::Vector3d::UnitX() - normal.x() * normal).normalized();
  Eigen::Vector3d ey = normal.cross(ex);
  double x0 = 1e9, x1 = -1e9, y0 = 1e9, y1 = -1e9;
  for (const auto* p : inliers) {
    x0 = std::min(x0, ex.dot(*p)), x1 = std::max(x1, ex.dot(*p));
    y0 = std::min(y0, ey.dot(*p)), y1 = std::max(y1, ey.dot(*p));
  }
  // Points above the table, over it.
  std::vector<Eigen::Vector3d> above;
  for (const auto& p : pts) {
    const double h = normal.dot(p) - r.offset_m;
    const double x = ex.dot(p), y = ey.dot(p);
    if (h > o.min_object_height_m && h < o.max_object_height_m && x > x0 && x < x1 && y > y0 &&
        y < y1)
      above.push_back(p);
  }
  // Grid-connectivity clusters.
  std::unordered_map<Eigen::Vector3i, std::vector<int>, CellHash, CellEq> grid;
  for (int i = 0; i < static_cast<int>(above.size()); ++i) {
    grid[(above[i] / o.cluster_cell_m).array().floor().cast<int>()].push_back(i);
  }
  std::unordered_map<Eigen::Vector3i, int, CellHash, CellEq> cluster_of;
  std::vector<std::vector<int>> clusters;
  for (const auto& [cell, members] : grid) {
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
  const std::vector<int>* cup = nullptr;
  for (const auto& c : clusters) {
    if (static_cast<int>(c.size()) >= o.min_cluster_points && (!cup || c.size() > cup->size()))
      cup = &c;
  }
  if (!cup) return r;
  // The cup's side wall: its points below the rim (a camera looking down also sees the top,
  // whose points lie inside the circle and would shrink it).
  double height = 0;
  for (const int i : *cup) height = std::max(height, normal.dot(above[i]) - r.offset_m);
  std::vector<int> wall;
  for (const int i : *cup) {
    if (normal.dot(above[i]) - r.offset_m < height - o.rim_band_m) wall.push_back(i);
  }
  if (wall.size() < 20) return r;
  // Circle fit in the plane: algebraic (Kasa) start, then Gauss-Newton on the geometric error.
  const int m = static_cast<int>(wall.size());
  Eigen::MatrixXd A(m, 3);
  Eigen::VectorXd b(m);
  for (int k = 0; k < m; ++k) {
    const Eigen::Vector3d& p = above[wall[k]];
    const double x = ex.dot(p), y = ey.dot(p);
    A.row(k) << x, y, 1;
    b[k] = -(x * x + y * y);
  }
  const Eigen::Vector3d s = A.colPivHouseholderQr().solve(b);
  Eigen::Vector3d c(-s[0] / 2, -s[1] / 2, 0);
  c[2] = std::sqrt(std::max(1e-12, c[0] * c[0] + c[1] * c[1] - s[2]));
  for (int it = 0; it < 20; ++it) {
    Eigen::MatrixXd J(m, 3);
    Eigen::VectorXd e(m);
    for (int k = 0; k < m; ++k) {
      const double dx = A(k, 0) - c[0], dy = A(k, 1) - c[1];
      const double dist = std::max(1e-12, std::hypot(dx, dy));
      e[k] = dist - c[2];
      J.row(k) << -dx / dist, -dy / dist, -1;
    }
    const Eigen::Vector3d step = (J.transpose() * J).ldlt().solve(-J.transpose() * e);
    c += step;
    if (step.norm() < 1e-9) break;
  }
  r.cup_found = true;
  r.cup_radius_m = c[2];
  r.cup_height_m = height;
  r.cup_center_W = c[0] * ex + c[1] * ey + (r.offset_m + 0.5 * height) * normal;
  r.cup_points = static_cast<int>(cup->size());
  return r;
}

}  // namespace shelly::perception
