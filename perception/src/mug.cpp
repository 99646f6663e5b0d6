#include "shelly/perception/mug.h"

#include <cmath>

namespace shelly::perception {

collision::TriangleMesh CylinderMesh(double r, double h, int segments) {
  collision::TriangleMesh m;
  for (int k = 0; k < segments; ++k) {
    const double a = 2 * M_PI * k / segments;
    m.vertices.emplace_back(r * std::cos(a), r * std::sin(a), -h / 2);
    m.vertices.emplace_back(r * std::cos(a), r * std::sin(a), h / 2);
  }
  const int bottom = static_cast<int>(m.vertices.size());
  m.vertices.emplace_back(0, 0, -h / 2);
  m.vertices.emplace_back(0, 0, h / 2);
  for (int k = 0; k < segments; ++k) {
    const int a0 = 2 * k, a1 = 2 * k + 1, b0 = 2 * ((k + 1) % segments), b1 = b0 + 1;
    m.triangles.emplace_back(a0, b0, b1);
    m.triangles.emplace_back(a0, b1, a1);
    m.triangles.emplace_back(bottom, b0, a0);
    m.triangles.emplace_back(bottom + 1, a1, b1);
  }
  return m;
}

collision::TriangleMesh HandleMesh(double r, double h) {
  collision::TriangleMesh m;
  const double b = kHandleBarM, in = 0.004;  // bars reach 4 mm into the wall
  const double z_hi = 0.5 * h - kHandleTopBelowRimM, z_lo = -0.5 * h + kHandleBottomAboveBaseM;
  const double x0 = r - in, x1 = r + kHandleReachM;
  auto add = [&m](const Eigen::Vector3d& size, const Eigen::Vector3d& center) {
    const collision::TriangleMesh box = collision::BoxMesh(size, center);
    const int base = static_cast<int>(m.vertices.size());
    m.vertices.insert(m.vertices.end(), box.vertices.begin(), box.vertices.end());
    for (const auto& t : box.triangles) m.triangles.push_back(t + Eigen::Vector3i::Constant(base));
  };
  add({x1 - x0, b, b}, {0.5 * (x0 + x1), 0, z_hi - 0.5 * b});
  add({x1 - x0, b, b}, {0.5 * (x0 + x1), 0, z_lo + 0.5 * b});
  add({b, b, z_hi - z_lo - 2 * b}, {x1 - 0.5 * b, 0, 0.5 * (z_hi + z_lo)});
  return m;
}

Eigen::Vector3d HandleOuterBarCenter(double r, double h) {
  const double z_hi = 0.5 * h - kHandleTopBelowRimM, z_lo = -0.5 * h + kHandleBottomAboveBaseM;
  return {r + kHandleReachM - 0.5 * kHandleBarM, 0.0, 0.5 * (z_hi + z_lo)};
}

}  // namespace shelly::perception
