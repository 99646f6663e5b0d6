// The pieces CoverSurface (sphere_precheck.h) cuts each mesh triangle into. Units: metres.
#pragma once

#include <Eigen/Core>
#include <array>
#include <vector>

namespace shelly::collision {

/// The pieces of the triangle (a, b, c), appended to *pieces: the regular barycentric grid
/// a + (i/n)(b - a) + (j/n)(c - a) with n = ceil(longest edge / piece_edge_m) clamped to
/// [1, 256], i.e. n^2 triangles that tile it exactly (each inside it, their areas summing to its
/// area), every edge at most longest / n: at most piece_edge_m for a triangle whose longest
/// edge is at most 256 piece_edge_m, longest / 256 beyond.
/// @throws CollisionError if piece_edge_m <= 0 or is not finite.
void CutTriangle(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c,
                 double piece_edge_m, std::vector<std::array<Eigen::Vector3d, 3>>* pieces);

}  // namespace shelly::collision
