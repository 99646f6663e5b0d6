#include "shelly/perception/renderer.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <opencv2/imgproc.hpp>

namespace shelly::perception {
namespace {

struct ClipVertex {
  Eigen::Vector3d p_C;  // camera frame
  Eigen::Vector3d p_M;  // mesh frame (for textures)
};

// Clips a triangle against z >= near (Sutherland-Hodgman, one plane): up to 4 vertices.
int ClipNear(const std::array<ClipVertex, 3>& in, double near, std::array<ClipVertex, 4>* out) {
  int n = 0;
  for (int i = 0; i < 3; ++i) {
    const ClipVertex& a = in[i];
    const ClipVertex& b = in[(i + 1) % 3];
    const bool a_in = a.p_C.z() >= near, b_in = b.p_C.z() >= near;
    if (a_in) (*out)[n++] = a;
    if (a_in != b_in) {
      const double t = (near - a.p_C.z()) / (b.p_C.z() - a.p_C.z());
      (*out)[n++] = ClipVertex{a.p_C + t * (b.p_C - a.p_C), a.p_M + t * (b.p_M - a.p_M)};
    }
  }
  return n;
}

}  // namespace

namespace {
RenderImages RenderOnce(const std::vector<RenderInstance>& instances, const Intrinsics& K,
                        const Eigen::Isometry3d& X_WC, const RenderOptions& options);
}  // namespace

RenderImages Render(const std::vector<RenderInstance>& instances, const Intrinsics& K,
                    const Eigen::Isometry3d& X_WC, const RenderOptions& options) {
  K.Validate();
  if (options.supersample < 1 || options.supersample % 2 == 0) {
    throw PerceptionError("Render: field 'supersample' must be odd and >= 1");
  }
  if (options.supersample == 1) return RenderOnce(instances, K, X_WC, options);
  const int k = options.supersample;
  Intrinsics Kk = K;
  Kk.width = K.width * k;
  Kk.height = K.height * k;
  Kk.fx = K.fx * k;
  Kk.fy = K.fy * k;
  Kk.cx = K.cx * k + (k - 1) / 2;  // the 1x pixel centre u maps to the kx pixel k u + (k - 1) / 2
  Kk.cy = K.cy * k + (k - 1) / 2;
  const RenderImages big = RenderOnce(instances, Kk, X_WC, options);
  RenderImages out;
  cv::resize(big.color_bgr, out.color_bgr, cv::Size(K.width, K.height), 0, 0, cv::INTER_AREA);
  out.depth_m.create(K.height, K.width, CV_32F);
  out.label.create(K.height, K.width, CV_32S);
  out.incidence.create(K.height, K.width, CV_32F);
  const int c = (k - 1) / 2;
  for (int v = 0; v < K.height; ++v) {
    for (int u = 0; u < K.width; ++u) {
      out.depth_m.at<float>(v, u) = big.depth_m.at<float>(k * v + c, k * u + c);
      out.label.at<int>(v, u) = big.label.at<int>(k * v + c, k * u + c);
      out.incidence.at<float>(v, u) = big.incidence.at<float>(k * v + c, k * u + c);
    }
  }
  return out;
}

namespace {

RenderImages RenderOnce(const std::vector<RenderInstance>& instances, const Intrinsics& K,
                        const Eigen::Isometry3d& X_WC, const RenderOptions& options) {
  if (!X_WC.matrix().allFinite()) throw PerceptionError("Render: field 'X_WC' contains NaN or Inf");
  RenderImages out;
  out.depth_m = cv::Mat::zeros(K.height, K.width, CV_32F);
  out.color_bgr = cv::Mat(
      K.height, K.width, CV_8UC3,
      cv::Scalar(options.background_bgr[0], options.background_bgr[1], options.background_bgr[2]));
  out.label = cv::Mat::zeros(K.height, K.width, CV_32S);
  out.incidence = cv::Mat::zeros(K.height, K.width, CV_32F);
  const Eigen::Isometry3d X_CW = X_WC.inverse();

  for (const RenderInstance& inst : instances) {
    if (!inst.mesh) continue;
    if (!inst.X_WM.matrix().allFinite())
      throw PerceptionError("Render: an instance pose contains NaN or Inf");
    const RenderMesh& rm = *inst.mesh;
    const Eigen::Isometry3d X_CM = X_CW * inst.X_WM;
    const bool textured = !rm.texture_gray.empty() && rm.texture_size_m > 0;
    const Eigen::Isometry3d X_TM = rm.X_MT.inverse();
    for (const auto& tri : rm.mesh.triangles) {
      std::array<ClipVertex, 3> v;
      for (int k = 0; k < 3; ++k) {
        v[k].p_M = rm.mesh.vertices[tri[k]];
        v[k].p_C = X_CM * v[k].p_M;
      }
      const Eigen::Vector3d normal_C = (v[1].p_C - v[0].p_C).cross(v[2].p_C - v[0].p_C);
      if (normal_C.squaredNorm() == 0) continue;
      const Eigen::Vector3d n_C = normal_C.normalized();
      if (options.cull_back_faces && n_C.dot(v[0].p_C) >= 0) continue;  // facing away from C
      std::array<ClipVertex, 4> poly;
      const int count = ClipNear(v, options.near_m, &poly);
      for (int f = 1; f + 1 < count; ++f) {  // fan of the clipped polygon
        const std::array<const ClipVertex*, 3> t = {&poly[0], &poly[f], &poly[f + 1]};
        Eigen::Vector2d s[3];
        double inv_z[3];
        for (int k = 0; k < 3; ++k) {
          s[k] = K.Project(t[k]->p_C);
          inv_z[k] = 1.0 / t[k]->p_C.z();
        }
        const double area =
            (s[1] - s[0]).x() * (s[2] - s[0]).y() - (s[1] - s[0]).y() * (s[2] - s[0]).x();
        if (std::abs(area) < 1e-12) continue;
        const int u0 =
            std::max(0, static_cast<int>(std::ceil(std::min({s[0].x(), s[1].x(), s[2].x()}))));
        const int u1 = std::min(
            K.width - 1, static_cast<int>(std::floor(std::max({s[0].x(), s[1].x(), s[2].x()}))));
        const int v0 =
            std::max(0, static_cast<int>(std::ceil(std::min({s[0].y(), s[1].y(), s[2].y()}))));
        const int v1 = std::min(
            K.height - 1, static_cast<int>(std::floor(std::max({s[0].y(), s[1].y(), s[2].y()}))));
        for (int pv = v0; pv <= v1; ++pv) {
          float* depth_row = out.depth_m.ptr<float>(pv);
          for (int pu = u0; pu <= u1; ++pu) {
            const Eigen::Vector2d p(pu, pv);
            // Barycentric coordinates in screen space.
            const double w0 =
                ((s[1] - p).x() * (s[2] - p).y() - (s[1] - p).y() * (s[2] - p).x()) / area;
            const double w1 =
                ((s[2] - p).x() * (s[0] - p).y() - (s[2] - p).y() * (s[0] - p).x()) / area;
            const double w2 = 1.0 - w0 - w1;
            if (w0 < 0 || w1 < 0 || w2 < 0) continue;
            const double iz = w0 * inv_z[0] + w1 * inv_z[1] + w2 * inv_z[2];
            const double z = 1.0 / iz;
            const float current = depth_row[pu];
            if (current > 0 && current <= z) continue;
            depth_row[pu] = static_cast<float>(z);
            out.label.at<int>(pv, pu) = rm.label;
            const Eigen::Vector3d ray = K.Unproject(pu, pv, 1.0).normalized();
            const double cosang = std::abs(ray.dot(n_C));
            out.incidence.at<float>(pv, pu) = static_cast<float>(cosang);
            cv::Vec3b color = rm.color_bgr;
            if (textured) {
              // Perspective-correct position in the mesh frame, then in the texture frame.
              const Eigen::Vector3d p_M =
                  z * (w0 * inv_z[0] * t[0]->p_M + w1 * inv_z[1] * t[1]->p_M +
                       w2 * inv_z[2] * t[2]->p_M);
              const Eigen::Vector3d p_T = X_TM * p_M;
              const double half = 0.5 * rm.texture_size_m;
              if (std::abs(p_T.z()) < 1e-4 && std::abs(p_T.x()) <= half &&
                  std::abs(p_T.y()) <= half) {
                const int tx = std::min(
                    rm.texture_gray.cols - 1,
                    static_cast<int>((p_T.x() + half) / rm.texture_size_m * rm.texture_gray.cols));
                const int ty = std::min(
                    rm.texture_gray.rows - 1,
                    static_cast<int>((p_T.y() + half) / rm.texture_size_m * rm.texture_gray.rows));
                const unsigned char g = rm.texture_gray.at<unsigned char>(ty, tx);
                color = cv::Vec3b(g, g, g);
              }
            }
            const double shade = options.ambient + (1.0 - options.ambient) * cosang;
            out.color_bgr.at<cv::Vec3b>(pv, pu) =
                cv::Vec3b(static_cast<unsigned char>(color[0] * shade),
                          static_cast<unsigned char>(color[1] * shade),
                          static_cast<unsigned char>(color[2] * shade));
          }
        }
      }
    }
  }
  return out;
}

}  // namespace
}  // namespace shelly::perception
