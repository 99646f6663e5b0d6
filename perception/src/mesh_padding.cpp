#include "shelly/perception/mesh_padding.h"

#include <Eigen/Dense>
#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <numeric>
#include <utility>

#include "shelly/perception/camera.h"

namespace shelly::perception {
namespace {

// Triangles whose normals are within this angle belong to one face (distinct faces of Shelly's
// shells differ by 15 degrees or more; STL's float coordinates tilt coplanar triangles by
// about 1e-6 rad).
constexpr double kFaceAngleRad = 1e-4;
constexpr double kOnPlaneM = 1e-6;  // a face's vertices lie this close to its plane
constexpr double kMeetM = 1e-9;     // the shifted planes of a vertex meet within this

int Find(std::vector<int>& parent, int i) {
  while (parent[i] != i) i = parent[i] = parent[parent[i]];
  return i;
}

}  // namespace

collision::TriangleMesh PadConvexShells(const collision::TriangleMesh& mesh, double padding_m,
                                        const std::string& name) {
  if (!std::isfinite(padding_m) || padding_m < 0) {
    throw PerceptionError("mesh padding of '" + name + "': padding_m = " +
                          std::to_string(padding_m) + " must be finite and >= 0");
  }
  // One vertex per position.
  std::map<std::array<double, 3>, int> id_of;
  std::vector<int> weld(mesh.vertices.size());
  std::vector<Eigen::Vector3d> pos;
  for (size_t i = 0; i < mesh.vertices.size(); ++i) {
    const auto& v = mesh.vertices[i];
    const auto [it, added] =
        id_of.emplace(std::array<double, 3>{v.x(), v.y(), v.z()}, static_cast<int>(pos.size()));
    if (added) pos.push_back(v);
    weld[i] = it->second;
  }
  const int n = static_cast<int>(pos.size());
  std::vector<Eigen::Vector3i> tris;
  tris.reserve(mesh.triangles.size());
  for (const auto& t : mesh.triangles) tris.emplace_back(weld[t[0]], weld[t[1]], weld[t[2]]);

  // Closed and consistently wound: every directed edge once, its reverse once.
  std::map<std::pair<int, int>, int> directed;
  for (const auto& t : tris) {
    for (int k = 0; k < 3; ++k) ++directed[{t[k], t[(k + 1) % 3]}];
  }
  for (const auto& [e, count] : directed) {
    const auto rev = directed.find({e.second, e.first});
    if (count != 1 || rev == directed.end() || rev->second != 1) {
      throw PerceptionError("mesh padding of '" + name +
                            "': the mesh is not closed and consistently wound (edge " +
                            std::to_string(e.first) + "-" + std::to_string(e.second) + ")");
    }
  }
  // Shells: connected components.
  std::vector<int> parent(n);
  std::iota(parent.begin(), parent.end(), 0);
  for (const auto& t : tris) {
    parent[Find(parent, t[1])] = Find(parent, t[0]);
    parent[Find(parent, t[2])] = Find(parent, t[0]);
  }
  std::vector<Eigen::Vector3d> moved(pos);
  std::map<int, std::vector<int>> shell_tris;
  for (size_t i = 0; i < tris.size(); ++i)
    shell_tris[Find(parent, tris[i][0])].push_back(static_cast<int>(i));
  const double cos_face = std::cos(kFaceAngleRad);
  for (const auto& [root, members] : shell_tris) {
    // Faces: triangles grouped by normal direction.
    std::vector<Eigen::Vector3d> face_sum;  // area-weighted normal sums
    std::vector<int> face_of(members.size(), -1);
    for (size_t m = 0; m < members.size(); ++m) {
      const auto& t = tris[members[m]];
      const Eigen::Vector3d a = (pos[t[1]] - pos[t[0]]).cross(pos[t[2]] - pos[t[0]]);
      if (a.norm() == 0) continue;  // degenerate: no plane of its own
      const Eigen::Vector3d u = a.normalized();
      for (size_t f = 0; f < face_sum.size() && face_of[m] < 0; ++f) {
        if (face_sum[f].normalized().dot(u) > cos_face) face_of[m] = static_cast<int>(f);
      }
      if (face_of[m] < 0) {
        face_of[m] = static_cast<int>(face_sum.size());
        face_sum.push_back(Eigen::Vector3d::Zero());
      }
      face_sum[face_of[m]] += a;
    }
    std::vector<int> shell_vertices;
    for (int i = 0; i < n; ++i) {
      if (Find(parent, i) == root) shell_vertices.push_back(i);
    }
    // Face planes n.x = d, d the shell's support value along n (the max over its vertices),
    // so the half-spaces contain the shell's convex hull exactly.
    std::vector<Eigen::Vector3d> normal(face_sum.size());
    std::vector<double> d(face_sum.size(), -1e300);
    for (size_t f = 0; f < face_sum.size(); ++f) {
      normal[f] = face_sum[f].normalized();
      for (int i : shell_vertices) d[f] = std::max(d[f], normal[f].dot(pos[i]));
    }
    // Convex: every face lies on its supporting plane. Incident faces of each vertex.
    std::map<int, std::vector<int>> faces_at;
    for (size_t m = 0; m < members.size(); ++m) {
      if (face_of[m] < 0) continue;
      const int f = face_of[m];
      for (int k = 0; k < 3; ++k) {
        const int i = tris[members[m]][k];
        const double below = d[f] - normal[f].dot(pos[i]);
        if (below > kOnPlaneM) {
          throw PerceptionError("mesh padding of '" + name + "': a shell is not convex (vertex " +
                                std::to_string(i) + " is " + std::to_string(below) +
                                " m inside a face's supporting plane)");
        }
        auto& list = faces_at[i];
        if (std::find(list.begin(), list.end(), f) == list.end()) list.push_back(f);
      }
    }
    // Each vertex to where its shifted planes meet: the smallest move delta with
    // n_f . (v + delta) = d_f + p for every incident face f.
    for (const auto& [i, faces] : faces_at) {
      Eigen::MatrixXd N(faces.size(), 3);
      Eigen::VectorXd b(faces.size());
      for (size_t r = 0; r < faces.size(); ++r) {
        N.row(static_cast<Eigen::Index>(r)) = normal[faces[r]].transpose();
        b[static_cast<Eigen::Index>(r)] = d[faces[r]] + padding_m - normal[faces[r]].dot(pos[i]);
      }
      const Eigen::Vector3d delta = N.completeOrthogonalDecomposition().solve(b);
      const double miss = (N * delta - b).cwiseAbs().maxCoeff();
      if (!(miss <= kMeetM)) {
        throw PerceptionError("mesh padding of '" + name + "': at vertex " + std::to_string(i) +
                              " the " + std::to_string(faces.size()) +
                              " shifted face planes do not meet in one point (off by " +
                              std::to_string(miss) + " m)");
      }
      moved[i] = pos[i] + delta;
    }
  }
  collision::TriangleMesh out = mesh;
  for (size_t i = 0; i < out.vertices.size(); ++i) out.vertices[i] = moved[weld[i]];
  return out;
}

}  // namespace shelly::perception
