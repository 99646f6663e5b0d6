#include "shelly/perception/table_outline.h"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <vector>

#include "shelly/perception/tabletop.h"

namespace shelly::perception {

namespace {

// The nearest side of the rectangle [x0, x1] x [y0, y1] to p (0 x min, 1 x max, 2 y min, 3 y
// max), by the distance to the side's segment.
int NearestSide(const Eigen::Vector2d& p, double x0, double x1, double y0, double y1) {
  const double cx = std::clamp(p.x(), x0, x1), cy = std::clamp(p.y(), y0, y1);
  const double d[4] = {std::hypot(p.x() - x0, p.y() - cy), std::hypot(p.x() - x1, p.y() - cy),
                       std::hypot(p.x() - cx, p.y() - y0), std::hypot(p.x() - cx, p.y() - y1)};
  return static_cast<int>(std::min_element(d, d + 4) - d);
}

}  // namespace

TableOutlineFit FitTableOutline(const cv::Mat& depth_m, const cv::Mat& filtered_m,
                                const Intrinsics& K, const Eigen::Isometry3d& X_WC,
                                const KnownTableTop& top, const TableOutlineOptions& o) {
  TableOutlineFit fit;
  if (depth_m.type() != CV_32F || filtered_m.type() != CV_32F || depth_m.size() != filtered_m.size() ||
      depth_m.cols != K.width || depth_m.rows != K.height)
    throw PerceptionError("FitTableOutline: depth and filtered depth must be CV_32F of the intrinsics' size");
  // (1) The top's plane.
  TabletopOptions to;
  to.max_tilt_rad = o.max_tilt_rad;
  to.min_table_height_m = top.top_z_m - o.max_height_error_m;
  to.max_table_height_m = top.top_z_m + o.max_height_error_m;
  to.min_table_points = 500;
  const Tabletop t = DetectTabletop(DepthToPoints(filtered_m, K, X_WC, 4), to);
  if (!t.table_found) {
    fit.reason = "no plane: " + t.table_reason;
    return fit;
  }
  Eigen::Vector3d n = t.normal_W;
  double off = t.offset_m;
  if (n.z() < 0) n = -n, off = -off;
  // (2) The edge pixels.
  const cv::Mat rays = PixelRays(K);
  auto point = [&](int u, int v, float z) {
    const cv::Vec2f r = rays.at<cv::Vec2f>(v, u);
    return Eigen::Vector3d(X_WC * Eigen::Vector3d(r[0] * z, r[1] * z, z));
  };
  const int s = o.neighbour_px;
  std::vector<Eigen::Vector3d> edge;
  for (int v = s; v < depth_m.rows - s; ++v)
    for (int u = s; u < depth_m.cols - s; ++u) {
      const float z = filtered_m.at<float>(v, u);
      if (!(z > 0)) continue;
      const Eigen::Vector3d p = point(u, v, z);
      if (std::abs(n.dot(p) - off) > o.plane_tolerance_m) continue;
      bool hidden = false;
      int edge_dirs[4], n_edge = 0;
      double edge_at[4];  // pixels from this one to the edge, towards the neighbour
      const int nb[4][2] = {{u - s, v}, {u + s, v}, {u, v - s}, {u, v + s}};
      for (int k = 0; k < 4; ++k) {
        const auto& q = nb[k];
        const float zr = depth_m.at<float>(q[1], q[0]), zf = filtered_m.at<float>(q[1], q[0]);
        if (zr > 0 && !(zf > 0)) { hidden = true; break; }  // the robot
        if (!(zr > 0)) {  // nothing behind the top (the camera lost the top's last pixels)
          edge_at[n_edge] = 0.5 + o.edge_lost_px, edge_dirs[n_edge++] = k;
          continue;
        }
        if (zr < z - 0.02f) { hidden = true; break; }        // something in front
        const double h = n.dot(point(q[0], q[1], zr)) - off;
        if (h > o.plane_tolerance_m) { hidden = true; break; }  // an object on the top
        if (h < -o.plane_tolerance_m) edge_at[n_edge] = 0.5, edge_dirs[n_edge++] = k;  // below the top: its side
      }
      if (hidden) continue;
      // The edge lies edge_at pixels towards the neighbour: the ray there (interpolated between
      // the two pixels' rays) meets the top's plane at the edge (sub-pixel, free of depth noise).
      for (int e = 0; e < n_edge; ++e) {
        const auto& q = nb[edge_dirs[e]];
        const cv::Vec2f r0 = rays.at<cv::Vec2f>(v, u), r1 = rays.at<cv::Vec2f>(q[1], q[0]);
        const double a = edge_at[e] / s;
        const Eigen::Vector3d ray_W =
            X_WC.linear() * Eigen::Vector3d(r0[0] + a * (r1[0] - r0[0]), r0[1] + a * (r1[1] - r0[1]), 1.0);
        const double den = n.dot(ray_W);
        if (std::abs(den) < 1e-9) continue;
        const double along = (off - n.dot(X_WC.translation())) / den;
        if (along > 0) edge.push_back(X_WC.translation() + along * ray_W);
      }
    }
  fit.edge_points = static_cast<int>(edge.size());
  if (fit.edge_points < o.min_edge_points) {
    std::ostringstream os;
    os << edge.size() << " edge pixels of the top (at least " << o.min_edge_points << ")";
    fit.reason = os.str();
    return fit;
  }
  // (3) Level about the camera's centre, the top's height.
  const Eigen::Vector3d c = X_WC.translation();
  const Eigen::Matrix3d R1 = Eigen::Quaterniond::FromTwoVectors(n, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  Eigen::Isometry3d A = Eigen::Isometry3d::Identity();
  A.linear() = R1;
  A.translation() = c - R1 * c;
  const double dist = n.dot(c) - off;  // camera above the plane
  A.translation().z() += (top.top_z_m + dist) - c.z();
  fit.tilt_rad = Eigen::AngleAxisd(R1).angle();
  std::vector<Eigen::Vector2d> e2;
  e2.reserve(edge.size());
  for (const auto& p : edge) e2.push_back((A * p).head<2>());
  const Eigen::Vector2d c2 = (A * c).head<2>();
  // (4) Yaw about the camera's vertical and the horizontal move: Gauss-Newton on the distance of
  // each edge point to its nearest side, a prior of no change worth prior_points points at 1 cm.
  const double x0 = top.cx_m - 0.5 * top.sx_m, x1 = top.cx_m + 0.5 * top.sx_m;
  const double y0 = top.cy_m - 0.5 * top.sy_m, y1 = top.cy_m + 0.5 * top.sy_m;
  double mean_dist = 0;
  for (const auto& p : e2) mean_dist += (p - c2).norm();
  mean_dist /= static_cast<double>(e2.size());
  double yaw = 0;
  Eigen::Vector2d tr = Eigen::Vector2d::Zero();
  double band = 0.05;  // inlier band, shrinking to 3 RMS (at least 3 mm)
  for (int it = 0; it < 20; ++it) {
    const Eigen::Rotation2Dd R(yaw);
    Eigen::Matrix3d H = Eigen::Matrix3d::Zero();
    Eigen::Vector3d g = Eigen::Vector3d::Zero();
    double ss = 0;
    int used = 0, sides[4] = {0, 0, 0, 0};
    for (const auto& p0 : e2) {
      const Eigen::Vector2d p = c2 + R * (p0 - c2) + tr;
      const int side = NearestSide(p, x0, x1, y0, y1);
      const Eigen::Vector2d nrm = side < 2 ? Eigen::Vector2d(1, 0) : Eigen::Vector2d(0, 1);
      const double r = side == 0 ? p.x() - x0 : side == 1 ? p.x() - x1 : side == 2 ? p.y() - y0 : p.y() - y1;
      if (std::abs(r) > band) continue;
      const Eigen::Vector2d d = p - c2 - tr;
      const Eigen::Vector3d J(nrm.dot(Eigen::Vector2d(-d.y(), d.x())), nrm.x(), nrm.y());
      H += J * J.transpose();
      g += J * r;
      ss += r * r;
      ++used;
      ++sides[side];
    }
    if (used < o.min_edge_points / 2) {
      std::ostringstream os;
      os << used << " of " << e2.size() << " edge pixels within " << band << " m of the known top's sides";
      fit.reason = os.str();
      return fit;
    }
    // The prior: (yaw * mean_dist, tr) = 0 with prior_points edge points' weight.
    const double w = o.prior_points;
    H(0, 0) += w * mean_dist * mean_dist;
    H(1, 1) += w;
    H(2, 2) += w;
    g(0) += w * mean_dist * mean_dist * yaw;
    g(1) += w * tr.x();
    g(2) += w * tr.y();
    const Eigen::Vector3d step = -H.ldlt().solve(g);
    yaw += step(0);
    tr += step.tail<2>();
    fit.rms_m = std::sqrt(ss / used);
    fit.inliers = used;
    std::copy(sides, sides + 4, fit.side_inliers);
    band = std::max(0.003, 3 * fit.rms_m);
  }
  Eigen::Isometry3d B = Eigen::Isometry3d::Identity();
  B.linear() = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const Eigen::Vector3d c1 = A * c;
  B.translation() = c1 - B.linear() * c1 + Eigen::Vector3d(tr.x(), tr.y(), 0);
  fit.fix_W = B * A;
  fit.yaw_rad = yaw;
  fit.move_m = fit.fix_W * c - c;
  std::ostringstream os;
  os << fit.inliers << " of " << fit.edge_points << " edge pixels on the sides (x- " << fit.side_inliers[0]
     << ", x+ " << fit.side_inliers[1] << ", y- " << fit.side_inliers[2] << ", y+ " << fit.side_inliers[3]
     << "), RMS " << 1e3 * fit.rms_m << " mm; levelled by " << fit.tilt_rad << " rad, yaw " << yaw
     << " rad, camera moved (" << 1e3 * fit.move_m.x() << ", " << 1e3 * fit.move_m.y() << ", "
     << 1e3 * fit.move_m.z() << ") mm";
  fit.reason = os.str();
  const double turn = Eigen::AngleAxisd(fit.fix_W.linear()).angle();
  if (fit.rms_m > o.max_rms_m || turn > o.max_turn_rad || fit.move_m.norm() > o.max_move_m) {
    fit.reason = "refused (beyond the limits): " + fit.reason;
    fit.fix_W = Eigen::Isometry3d::Identity();
    return fit;
  }
  fit.ok = true;
  return fit;
}

}  // namespace shelly::perception
