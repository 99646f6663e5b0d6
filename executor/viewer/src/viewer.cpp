// The replay page: scene data gathered here (meshes, sampled link poses, objects, OctoMap
// cells, frustum) as one JSON object, inlined with three.js into page_template.cpp's page.
#include "shelly/viewer/viewer.h"

#include <fcl/geometry/bvh/BVH_model.h>
#include <fcl/geometry/octree/octree.h>
#include <fcl/geometry/shape/box.h>
#include <fcl/geometry/shape/cylinder.h>
#include <fcl/geometry/shape/sphere.h>
#include <fcl/math/bv/OBBRSS.h>
#include <octomap/ColorOcTree.h>
#include <octomap/OcTree.h>
#include <sys/stat.h>

#include <algorithm>
#include <bitset>
#include <cctype>
#include <cstdlib>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <iomanip>
#include <iterator>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <sstream>

#include "page_template.h"
#include "shelly/collision/geometry.h"

namespace shelly::viewer {
namespace {

using nlohmann::json;

std::string Base64(const void* data, std::size_t size) {
  static const char* kAlphabet =
      "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  const auto* p = static_cast<const unsigned char*>(data);
  std::string out;
  out.reserve((size + 2) / 3 * 4);
  std::size_t i = 0;
  for (; i + 2 < size; i += 3) {
    const std::uint32_t v = (p[i] << 16) | (p[i + 1] << 8) | p[i + 2];
    out += kAlphabet[(v >> 18) & 63];
    out += kAlphabet[(v >> 12) & 63];
    out += kAlphabet[(v >> 6) & 63];
    out += kAlphabet[v & 63];
  }
  if (i < size) {
    std::uint32_t v = p[i] << 16;
    if (i + 1 < size) v |= p[i + 1] << 8;
    out += kAlphabet[(v >> 18) & 63];
    out += kAlphabet[(v >> 12) & 63];
    out += i + 1 < size ? kAlphabet[(v >> 6) & 63] : '=';
    out += '=';
  }
  return out;
}

template <typename T>
std::string Base64(const std::vector<T>& v) {
  return Base64(v.data(), v.size() * sizeof(T));
}

// A file to read: "does not exist", or "is a folder, not a file", or not a regular file.
void CheckInputFile(const std::string& path, const std::string& what) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) throw ViewerError(what + " '" + path + "' does not exist");
  if (S_ISDIR(st.st_mode)) throw ViewerError(what + " '" + path + "' is a folder, not a file");
  if (!S_ISREG(st.st_mode)) throw ViewerError(what + " '" + path + "' is not a regular file");
}

std::string ReadFile(const std::string& path, const std::string& what) {
  CheckInputFile(path, what);
  std::ifstream in(path, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  if (!in) throw ViewerError(what + " '" + path + "' cannot be read");
  return s.str();
}

json Matrix(const Eigen::Isometry3d& X) {  // column-major 4x4, three.js Matrix4.fromArray
  json m = json::array();
  for (int c = 0; c < 4; ++c) {
    for (int r = 0; r < 4; ++r) m.push_back(X.matrix()(r, c));
  }
  return m;
}

void CheckPose(const Eigen::Isometry3d& X, const std::string& what) {
  const Eigen::Matrix3d R = X.linear();
  if (!X.matrix().allFinite() ||
      (R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() > 1e-6 ||
      R.determinant() < 0) {
    throw ViewerError(what + ": the pose is not finite with a proper rotation");
  }
}

void CheckPositive(double v, const std::string& what) {
  if (!std::isfinite(v) || v <= 0) {
    throw ViewerError(what + " must be a finite length > 0, not " + std::to_string(v));
  }
}

// The meshes of the page, each once (robot link files by path and scale; object meshes).
struct MeshTable {
  json list = json::array();
  std::map<std::string, int> by_key;
  int Add(const std::string& name, const collision::TriangleMesh& mesh) {
    std::vector<float> v;
    v.reserve(mesh.vertices.size() * 3);
    for (const auto& p : mesh.vertices) {
      for (int k = 0; k < 3; ++k) v.push_back(static_cast<float>(p[k]));
    }
    const bool wide = mesh.vertices.size() > 65535;
    json m{{"name", name},
           {"nv", mesh.vertices.size()},
           {"nt", mesh.triangles.size()},
           {"v", Base64(v)},
           {"i32", wide}};
    if (wide) {
      std::vector<std::uint32_t> i;
      for (const auto& t : mesh.triangles) {
        for (int k = 0; k < 3; ++k) i.push_back(static_cast<std::uint32_t>(t[k]));
      }
      m["i"] = Base64(i);
    } else {
      std::vector<std::uint16_t> i;
      for (const auto& t : mesh.triangles) {
        for (int k = 0; k < 3; ++k) i.push_back(static_cast<std::uint16_t>(t[k]));
      }
      m["i"] = Base64(i);
    }
    list.push_back(std::move(m));
    return static_cast<int>(list.size()) - 1;
  }
  int AddFile(const std::string& path, const Eigen::Vector3d& scale) {
    std::ostringstream key;
    key.precision(17);
    key << path << "|" << scale.transpose();
    if (auto it = by_key.find(key.str()); it != by_key.end()) return it->second;
    collision::TriangleMesh mesh;
    try {
      mesh = collision::LoadMesh(path, scale);
    } catch (const collision::CollisionError& e) {
      throw ViewerError(std::string("robot mesh: ") + e.what());
    }
    const int id = Add(path.substr(path.find_last_of('/') + 1), mesh);
    by_key[key.str()] = id;
    return id;
  }
};

// Colours of Shelly's parts (the URDF has no materials): right arm orange, left arm blue,
// fingers dark, the tag plate white, the rest grey.
Eigen::Vector3d PartColour(const std::string& link) {
  if (link.find("Finger") != std::string::npos) return {0.25, 0.25, 0.27};
  if (link.find("tag") != std::string::npos) return {0.95, 0.95, 0.95};
  if (link.rfind("right", 0) == 0) return {0.89, 0.52, 0.18};
  if (link.rfind("left", 0) == 0) return {0.36, 0.50, 0.66};
  if (link.find("head") != std::string::npos) return {0.75, 0.76, 0.78};
  return {0.58, 0.60, 0.64};
}

Eigen::VectorXd Interpolate(const Trajectory& tr, double t) {
  if (t <= tr.t_s.front()) return tr.q.front();
  if (t >= tr.t_s.back()) return tr.q.back();
  const auto it = std::upper_bound(tr.t_s.begin(), tr.t_s.end(), t);
  const std::size_t i = static_cast<std::size_t>(it - tr.t_s.begin());  // t_s[i-1] <= t < t_s[i]
  const double a = (t - tr.t_s[i - 1]) / (tr.t_s[i] - tr.t_s[i - 1]);
  return (1.0 - a) * tr.q[i - 1] + a * tr.q[i];
}

void CheckTrajectory(const Trajectory& tr, const ik::RobotModel& robot, const std::string& what) {
  if (tr.t_s.empty() || tr.t_s.size() != tr.q.size()) {
    throw ViewerError(what + " trajectory '" + tr.name + "': " + std::to_string(tr.t_s.size()) +
                      " times and " + std::to_string(tr.q.size()) + " configurations");
  }
  for (std::size_t i = 0; i < tr.t_s.size(); ++i) {
    if (!std::isfinite(tr.t_s[i]) || (i > 0 && !(tr.t_s[i] > tr.t_s[i - 1]))) {
      throw ViewerError(what + " trajectory '" + tr.name + "': sample " + std::to_string(i) +
                        ": times must be finite and increasing");
    }
    if (tr.q[i].size() != robot.num_positions() || !tr.q[i].allFinite()) {
      throw ViewerError(what + " trajectory '" + tr.name + "': sample " + std::to_string(i) +
                        ": a configuration needs " + std::to_string(robot.num_positions()) +
                        " finite values");
    }
  }
}

// A colour ramp (blue, cyan, green, yellow, red) for heights in [0, 1].
Eigen::Vector3d Ramp(double a) {
  static const double stops[5][3] = {
      {0.19, 0.33, 0.80}, {0.10, 0.75, 0.85}, {0.30, 0.80, 0.30}, {0.95, 0.85, 0.20}, {0.90, 0.25, 0.20}};
  a = std::clamp(a, 0.0, 1.0) * 4.0;
  const int i = std::min(3, static_cast<int>(a));
  const double f = a - i;
  return {stops[i][0] * (1 - f) + stops[i + 1][0] * f, stops[i][1] * (1 - f) + stops[i + 1][1] * f,
          stops[i][2] * (1 - f) + stops[i + 1][2] * f};
}

// Checks the cells (finite, sizes > 0, colours one a cell) and writes them as the page's map.
json CellsJson(const OctoMapCells& m, HtmlReport* report) {
  const std::string what = "OctoMap '" + m.source + "'";
  CheckPose(m.X_WM, what);
  CheckPositive(m.resolution_m, what + " resolution");
  if (!m.rgb.empty() && m.rgb.size() != m.cells.size()) {
    throw ViewerError(what + ": " + std::to_string(m.rgb.size()) + " colours for " +
                      std::to_string(m.cells.size()) + " cells");
  }
  std::vector<float> cells;
  cells.reserve(4 * m.cells.size());
  for (std::size_t i = 0; i < m.cells.size(); ++i) {
    const Eigen::Vector4d& c = m.cells[i];
    if (!c.allFinite() || !(c[3] > 0)) {
      throw ViewerError(what + ": cell " + std::to_string(i) + " is not finite with a size > 0");
    }
    for (int k = 0; k < 4; ++k) cells.push_back(static_cast<float>(c[k]));
  }
  std::vector<std::uint8_t> rgb;
  rgb.reserve(3 * m.cells.size());
  if (!m.rgb.empty()) {
    for (const auto& c : m.rgb) rgb.insert(rgb.end(), c.begin(), c.end());
  } else {  // by height, over the cells' own range
    double lo = INFINITY, hi = -INFINITY;
    for (const auto& c : m.cells) {
      lo = std::min(lo, c[2]);
      hi = std::max(hi, c[2]);
    }
    for (const auto& c : m.cells) {
      const Eigen::Vector3d col = Ramp(hi > lo ? (c[2] - lo) / (hi - lo) : 0.5);
      for (int k = 0; k < 3; ++k) rgb.push_back(static_cast<std::uint8_t>(std::lround(col[k] * 255)));
    }
  }
  report->octomap_cells += static_cast<int>(m.cells.size());
  report->octomap_resolution_m = report->octomap_resolution_m > 0
                                     ? std::min(report->octomap_resolution_m, m.resolution_m)
                                     : m.resolution_m;
  report->octomap_colored = report->octomap_colored || !m.rgb.empty();
  return json{{"source", m.source},
              {"resolution", m.resolution_m},
              {"colored", !m.rgb.empty()},
              {"count", m.cells.size()},
              {"X", Matrix(m.X_WM)},
              {"cells", Base64(cells)},
              {"rgb", Base64(rgb)}};
}

json FrustumJson(const CameraView& c, int slot) {
  CheckPose(c.X_WC, "camera '" + c.name + "'");
  if (c.width <= 0 || c.height <= 0) throw ViewerError("camera '" + c.name + "': image size must be > 0");
  CheckPositive(c.fx, "camera '" + c.name + "' fx");
  CheckPositive(c.fy, "camera '" + c.name + "' fy");
  CheckPositive(c.range_m, "camera '" + c.name + "' range");
  if (!std::isfinite(c.cx) || !std::isfinite(c.cy)) throw ViewerError("camera '" + c.name + "': cx, cy must be finite");
  const double us[4] = {0, static_cast<double>(c.width), static_cast<double>(c.width), 0};
  const double vs[4] = {0, 0, static_cast<double>(c.height), static_cast<double>(c.height)};
  Eigen::Vector3d corner_W[4];
  for (int i = 0; i < 4; ++i) {
    const Eigen::Vector3d p_C((us[i] - c.cx) / c.fx * c.range_m, (vs[i] - c.cy) / c.fy * c.range_m,
                              c.range_m);
    corner_W[i] = p_C;  // in C; the page places C (at X_WC, or X_LC on the link's slot)
  }
  const Eigen::Vector3d o_W = Eigen::Vector3d::Zero();
  json lines = json::array();
  auto seg = [&](const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
    lines.insert(lines.end(), {a.x(), a.y(), a.z(), b.x(), b.y(), b.z()});
  };
  for (int i = 0; i < 4; ++i) {
    seg(o_W, corner_W[i]);
    seg(corner_W[i], corner_W[(i + 1) % 4]);
  }
  // A short mark on the image's top edge says which way is up in the image (-y of C).
  const Eigen::Vector3d top_mid = 0.5 * (corner_W[0] + corner_W[1]);
  seg(top_mid, top_mid + Eigen::Vector3d(0, -0.15 * c.range_m, 0));
  return json{{"name", c.name}, {"lines", lines}, {"X", Matrix(c.X_WC)}, {"slot", slot},
              {"link", c.link}};
}

// The track's pose at each of `times` (x y z qx qy qz qw, floats). @throws ViewerError for a
// track whose times are not finite and increasing or whose poses are not proper.
std::vector<float> TrackPoses(const ObjectTrack& track, const std::vector<double>& times) {
  const std::string what = "track of '" + track.object + "'";
  if (track.t_s.empty() || track.t_s.size() != track.X_WO.size()) {
    throw ViewerError(what + ": " + std::to_string(track.t_s.size()) + " times and " +
                      std::to_string(track.X_WO.size()) + " poses");
  }
  for (std::size_t i = 0; i < track.t_s.size(); ++i) {
    if (!std::isfinite(track.t_s[i]) || (i > 0 && !(track.t_s[i] > track.t_s[i - 1]))) {
      throw ViewerError(what + ": sample " + std::to_string(i) + ": times must be finite and increasing");
    }
    CheckPose(track.X_WO[i], what + " sample " + std::to_string(i));
  }
  std::vector<float> poses;
  poses.reserve(7 * times.size());
  for (double t : times) {
    Eigen::Vector3d p;
    Eigen::Quaterniond r;
    if (t <= track.t_s.front() || t >= track.t_s.back()) {
      const Eigen::Isometry3d& X = t <= track.t_s.front() ? track.X_WO.front() : track.X_WO.back();
      p = X.translation();
      r = Eigen::Quaterniond(X.linear());
    } else {
      const auto it = std::upper_bound(track.t_s.begin(), track.t_s.end(), t);
      const std::size_t i = static_cast<std::size_t>(it - track.t_s.begin());
      const double a = (t - track.t_s[i - 1]) / (track.t_s[i] - track.t_s[i - 1]);
      p = (1 - a) * track.X_WO[i - 1].translation() + a * track.X_WO[i].translation();
      r = Eigen::Quaterniond(track.X_WO[i - 1].linear())
              .slerp(a, Eigen::Quaterniond(track.X_WO[i].linear()));
    }
    poses.insert(poses.end(), {static_cast<float>(p.x()), static_cast<float>(p.y()),
                               static_cast<float>(p.z()), static_cast<float>(r.x()),
                               static_cast<float>(r.y()), static_cast<float>(r.z()),
                               static_cast<float>(r.w())});
  }
  return poses;
}

json ObjectJson(const SceneObject& o, MeshTable* meshes) {
  const std::string what = "object '" + o.name + "'";
  CheckPose(o.X_WO, what);
  for (int k = 0; k < 4; ++k) {
    if (!(o.rgba[k] >= 0.0 && o.rgba[k] <= 1.0)) {
      throw ViewerError(what + ": colour components must be in [0, 1]");
    }
  }
  json j{{"name", o.name},
         {"X", Matrix(o.X_WO)},
         {"rgba", {o.rgba[0], o.rgba[1], o.rgba[2], o.rgba[3]}}};
  switch (o.shape) {
    case Shape::kBox:
      for (int k = 0; k < 3; ++k) CheckPositive(o.box_size_m[k], what + " box size");
      j["shape"] = "box";
      j["size"] = {o.box_size_m.x(), o.box_size_m.y(), o.box_size_m.z()};
      break;
    case Shape::kCylinder:
      CheckPositive(o.radius_m, what + " radius");
      CheckPositive(o.length_m, what + " length");
      j["shape"] = "cylinder";
      j["radius"] = o.radius_m;
      j["length"] = o.length_m;
      break;
    case Shape::kSphere:
      CheckPositive(o.radius_m, what + " radius");
      j["shape"] = "sphere";
      j["radius"] = o.radius_m;
      break;
    case Shape::kMesh:
      if (o.mesh.triangles.empty()) throw ViewerError(what + ": the mesh has no triangles");
      for (const auto& v : o.mesh.vertices) {
        if (!v.allFinite()) throw ViewerError(what + ": a mesh vertex is not finite");
      }
      for (const auto& t : o.mesh.triangles) {
        if (t.minCoeff() < 0 || t.maxCoeff() >= static_cast<int>(o.mesh.vertices.size())) {
          throw ViewerError(what + ": a triangle indexes no vertex");
        }
      }
      j["shape"] = "mesh";
      j["mesh"] = meshes->Add(o.name, o.mesh);
      break;
  }
  return j;
}

// The cell size of a .bt or .ot file, read from its header's "res" line before OctoMap reads the
// file: OctoMap takes any positive finite value (1e-300 and 1e300 m were drawn as cells) and
// refuses 0, negative, NaN and inf only as "not a binary OctoMap". A value outside
// [0.001, 1] m, the range `shelly map --resolution` writes, is an error naming the file, the
// line and the field. The header ends at its "data" line (the tree's bytes follow).
void CheckMapResolution(const std::string& path) {
  std::ifstream in(path, std::ios_base::binary);
  std::string line;
  for (int n = 1; n <= 64 && std::getline(in, line); ++n) {
    if (line == "data") return;
    if (line.size() < 4 || line.compare(0, 3, "res") != 0 ||
        !std::isspace(static_cast<unsigned char>(line[3]))) {
      continue;
    }
    std::string value = line.substr(4);
    value.erase(0, value.find_first_not_of(" \t"));
    value.erase(value.find_last_not_of(" \t\r") + 1);
    char* end = nullptr;
    const double res = std::strtod(value.c_str(), &end);
    if (value.empty() || *end != '\0' || !(res >= 1e-3 && res <= 1.0)) {
      throw ViewerError("map file '" + path + "' line " + std::to_string(n) + ": field 'res': '" +
                        value + "' is not a cell size in [0.001, 1] m");
    }
  }
}

// An .ot file's tree data, walked before OctoMap reads it. OctoMap's readNodesRecurs reads each
// node's value and a byte of child flags, children depth first, and checks neither the stream
// nor the depth: a truncated file gave a part of the map without a word (and child flags from a
// byte the failed read never wrote). The header ends at its "data" line; an OcTree node's value
// is a float (4 bytes), a ColorOcTree's a float and three colour bytes (7); leaves are at depth
// 16. Other tree types are left to OctoMap (and refused after it). @throws ViewerError naming
// the file and the byte.
void CheckOtData(const std::string& path) {
  std::ifstream in(path, std::ios_base::binary);
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  size_t at = 0;
  std::string id;
  long long size = -1;
  while (true) {
    const size_t end = std::min(bytes.find('\n', at), bytes.size());
    const std::string line = bytes.substr(at, end - at);
    if (end == bytes.size() && line != "data") return;  // no "data" line: OctoMap refuses it
    at = std::min(end + 1, bytes.size());
    if (line == "data") break;
    if (line.rfind("id ", 0) == 0) id = line.substr(3);
    if (line.rfind("size ", 0) == 0) size = std::atoll(line.c_str() + 5);
  }
  const size_t value_bytes = id == "OcTree" ? 4 : id == "ColorOcTree" ? 7 : 0;
  if (value_bytes == 0 || size <= 0) return;  // OctoMap reads no data for size 0
  const std::string where = "map file '" + path + "'";
  long long nodes = 0;
  auto read_node = [&](size_t depth) {
    if (at + value_bytes + 1 > bytes.size()) {
      throw ViewerError(where + " is truncated: its tree data ends at byte " +
                        std::to_string(bytes.size()) + " after " + std::to_string(nodes) +
                        " of the " + std::to_string(size) + " nodes its header gives");
    }
    at += value_bytes;
    const std::bitset<8> children(static_cast<unsigned char>(bytes[at++]));
    ++nodes;
    if (children.any() && depth >= 16) {
      throw ViewerError(where + ": node " + std::to_string(nodes) + " (byte " +
                        std::to_string(at - 1) + ") has children below depth 16");
    }
    return children.count();
  };
  std::vector<size_t> unread_children{read_node(0)};  // per level of the walk
  while (!unread_children.empty()) {
    if (unread_children.back() == 0) {
      unread_children.pop_back();
      continue;
    }
    --unread_children.back();
    unread_children.push_back(read_node(unread_children.size()));
  }
  if (nodes != size) {
    throw ViewerError(where + ": its header gives " + std::to_string(size) +
                      " nodes, its tree data holds " + std::to_string(nodes));
  }
}

}  // namespace

OctoMapCells OctoMapCellsOf(const octomap::AbstractOcTree& tree, const std::string& source) {
  OctoMapCells m;
  m.source = source;
  auto collect = [&](const auto& t, bool colored) {
    m.resolution_m = t.getResolution();
    for (auto it = t.begin_leafs(), end = t.end_leafs(); it != end; ++it) {
      if (!t.isNodeOccupied(*it)) continue;
      m.cells.emplace_back(it.getX(), it.getY(), it.getZ(), it.getSize());
      if constexpr (std::is_same_v<std::decay_t<decltype(t)>, octomap::ColorOcTree>) {
        if (colored) {
          const auto c = it->getColor();
          m.rgb.push_back({c.r, c.g, c.b});
        }
      }
    }
  };
  if (const auto* color = dynamic_cast<const octomap::ColorOcTree*>(&tree)) {
    collect(*color, true);
  } else if (const auto* plain = dynamic_cast<const octomap::OcTree*>(&tree)) {
    collect(*plain, false);
  } else {
    throw ViewerError("OctoMap '" + source + "' holds a " + tree.getTreeType() +
                      " (an OcTree or ColorOcTree is needed)");
  }
  return m;
}

OctoMapCells ReadOctoMapCells(const std::string& path) {
  CheckInputFile(path, "map file");
  const std::string name = path.substr(path.find_last_of('/') + 1);
  const auto dot = path.find_last_of('.');
  const std::string ext = dot == std::string::npos ? "" : path.substr(dot);
  if (ext == ".bt" || ext == ".ot") CheckMapResolution(path);
  if (ext == ".bt") {
    octomap::OcTree t(0.1);
    if (!t.readBinary(path)) throw ViewerError("map file '" + path + "' is not a binary OctoMap");
    return OctoMapCellsOf(t, name);
  }
  if (ext == ".ot") {
    CheckOtData(path);
    std::unique_ptr<octomap::AbstractOcTree> tree(octomap::AbstractOcTree::read(path));
    if (!tree) throw ViewerError("map file '" + path + "' is not an OctoMap (.ot) file");
    try {
      return OctoMapCellsOf(*tree, name);
    } catch (const ViewerError&) {
      throw ViewerError("map file '" + path + "' holds a " + tree->getTreeType() +
                        " (an OcTree or ColorOcTree is needed)");
    }
  }
  throw ViewerError("map file '" + path + "': the name must end in .bt or .ot");
}

std::vector<OctoMapCells> OctoMapsFromWorld(const collision::World& world) {
  std::vector<OctoMapCells> out;
  for (const collision::WorldObject& w : world.objects()) {
    const auto* tree = dynamic_cast<const fcl::OcTree<double>*>(&w.geometry->geometry());
    if (tree == nullptr) continue;
    OctoMapCells m;
    m.source = w.name;
    m.X_WM = w.X_PO;  // OctoMaps cannot be attached: X_PO is X_WO
    for (const std::array<double, 6>& b : tree->toBoxes()) {  // x, y, z, size, p, threshold
      m.cells.emplace_back(b[0], b[1], b[2], b[3]);
    }
    // FCL does not hand the tree out; its root box is 2^16 leaves of the resolution wide
    // (octomap's trees are 16 levels deep).
    m.resolution_m = tree->getRootBV().width() / 65536.0;
    out.push_back(std::move(m));
  }
  return out;
}

std::vector<SceneObject> ObjectsFromWorld(const collision::World& world,
                                          const ik::RobotModel& model,
                                          const Eigen::VectorXd& q_attach,
                                          const Eigen::Vector4d& rgba,
                                          std::vector<std::string>* skipped) {
  std::vector<Eigen::Isometry3d> X_WL;
  model.ForwardKinematicsAllLinks(q_attach, &X_WL);
  std::vector<SceneObject> out;
  for (const collision::WorldObject& w : world.objects()) {
    SceneObject o;
    o.name = w.name;
    o.rgba = rgba;
    o.X_WO = w.attached_link.empty() ? w.X_PO : X_WL[model.link_index(w.attached_link)] * w.X_PO;
    const fcl::CollisionGeometry<double>& g = w.geometry->geometry();
    if (const auto* box = dynamic_cast<const fcl::Box<double>*>(&g)) {
      o.shape = Shape::kBox;
      o.box_size_m = box->side;
    } else if (const auto* cyl = dynamic_cast<const fcl::Cylinder<double>*>(&g)) {
      o.shape = Shape::kCylinder;
      o.radius_m = cyl->radius;
      o.length_m = cyl->lz;
    } else if (const auto* sphere = dynamic_cast<const fcl::Sphere<double>*>(&g)) {
      o.shape = Shape::kSphere;
      o.radius_m = sphere->radius;
    } else if (const auto* bvh = dynamic_cast<const fcl::BVHModel<fcl::OBBRSS<double>>*>(&g)) {
      o.shape = Shape::kMesh;
      for (int i = 0; i < bvh->num_vertices; ++i) o.mesh.vertices.push_back(bvh->vertices[i]);
      for (int i = 0; i < bvh->num_tris; ++i) {
        const fcl::Triangle& t = bvh->tri_indices[i];
        o.mesh.triangles.emplace_back(static_cast<int>(t[0]), static_cast<int>(t[1]),
                                      static_cast<int>(t[2]));
      }
    } else {
      if (skipped != nullptr) skipped->push_back(w.name + " (" + collision::ToString(w.shape) + ")");
      continue;
    }
    out.push_back(std::move(o));
  }
  return out;
}

std::string RenderReplayHtml(const ik::RobotModel& robot, const ReplayScene& scene,
                             const HtmlOptions& options, HtmlReport* report_out) {
  HtmlReport report;
  if (!(options.sample_rate_hz > 0 && options.sample_rate_hz <= 1000)) {
    throw ViewerError("sample rate must be in (0, 1000] Hz");
  }
  if (!options.view_eye_W.allFinite() || !options.view_target_W.allFinite() ||
      (options.view_eye_W - options.view_target_W).norm() < 1e-6) {
    throw ViewerError("the initial view needs finite, distinct eye and target points");
  }
  if (!(options.fov_deg > 1 && options.fov_deg < 170)) throw ViewerError("fov must be in (1, 170) degrees");
  const std::string three = ReadFile(options.three_dir + "/three.min.js", "three.js file");
  const std::string orbit =
      ReadFile(options.three_dir + "/examples/js/controls/OrbitControls.js", "three.js file");

  json data;
  data["title"] = scene.title;
  data["view"] = {{"eye", {options.view_eye_W.x(), options.view_eye_W.y(), options.view_eye_W.z()}},
                  {"target",
                   {options.view_target_W.x(), options.view_target_W.y(), options.view_target_W.z()}},
                  {"fov", options.fov_deg}};

  // Links drawn or framed: their poses go into every frame.
  std::vector<int> slots;
  std::vector<int> slot_of(robot.num_links(), -1);
  auto slot = [&](int link) {
    if (slot_of[link] < 0) {
      slot_of[link] = static_cast<int>(slots.size());
      slots.push_back(link);
    }
    return slot_of[link];
  };
  // The world robot's own model has the same links by name: world_index_of[l] is the world
  // model's index of the robot's link l.
  const ik::RobotModel& world_model = scene.world_robot != nullptr ? *scene.world_robot : robot;
  const bool own_world_model = scene.world_robot != nullptr && scene.world_robot != &robot;
  std::vector<int> world_index_of(robot.num_links());
  for (int l = 0; l < robot.num_links(); ++l) world_index_of[l] = l;
  if (own_world_model) {
    for (int l = 0; l < robot.num_links(); ++l) {
      if (!world_model.has_link(robot.link(l).name)) {
        throw ViewerError("the world robot has no link '" + robot.link(l).name +
                          "' (the model's links and the world robot's must be the same)");
      }
      world_index_of[l] = world_model.link_index(robot.link(l).name);
    }
    for (int l = 0; l < world_model.num_links(); ++l) {
      if (!robot.has_link(world_model.link(l).name)) {
        throw ViewerError("the model has no link '" + world_model.link(l).name +
                          "' of the world robot (the two must have the same links)");
      }
    }
  }
  MeshTable meshes;
  // The link meshes of a model, each on the slot of the robot's link of the same name.
  auto parts_of = [&](const ik::RobotModel& m) {
    json parts = json::array();
    for (int wl : m.topological_links()) {
      const ik::Link& link = m.link(wl);
      const int l = robot.link_index(link.name);
      const auto& refs = link.visual_meshes.empty() ? link.collision_meshes : link.visual_meshes;
      for (const ik::MeshRef& ref : refs) {
        const int id = meshes.AddFile(ref.path, ref.scale);
        const Eigen::Vector3d c = PartColour(link.name);
        parts.push_back({{"slot", slot(l)}, {"mesh", id}, {"X", Matrix(ref.X_LG)},
                         {"color", {c.x(), c.y(), c.z()}}, {"link", link.name}});
      }
    }
    return parts;
  };
  const json parts = parts_of(robot);
  const json world_parts = own_world_model ? parts_of(world_model) : json();
  report.meshes = static_cast<int>(meshes.list.size());
  report.robot_parts = static_cast<int>((own_world_model ? world_parts : parts).size());
  json frames = json::array();
  for (const std::string& name : scene.frames) {
    if (!robot.has_link(name)) {
      std::string known;
      for (int l = 0; l < robot.num_links(); ++l) known += (l ? ", " : "") + robot.link(l).name;
      throw ViewerError("unknown frame link '" + name + "' (known: " + known + ")");
    }
    frames.push_back({{"slot", slot(robot.link_index(name))}, {"name", name}});
  }

  if (scene.camera && !scene.camera->link.empty() && robot.has_link(scene.camera->link)) {
    slot(robot.link_index(scene.camera->link));
  }

  // The clock: both trajectories' span, sampled at the rate, plus the last instant.
  std::vector<const Trajectory*> trajectories;
  if (scene.world) CheckTrajectory(*scene.world, world_model, "world");
  if (own_world_model && !scene.world) {
    throw ViewerError("a world robot's model is given without its trajectory");
  }
  if (scene.model) CheckTrajectory(*scene.model, robot, "model");
  double t0 = 0, t1 = 0;
  bool any = false;
  for (const auto* tr : {scene.world ? &*scene.world : nullptr, scene.model ? &*scene.model : nullptr}) {
    if (tr == nullptr) continue;
    t0 = any ? std::min(t0, tr->t_s.front()) : tr->t_s.front();
    t1 = any ? std::max(t1, tr->t_s.back()) : tr->t_s.back();
    any = true;
  }
  std::vector<double> times;
  const double steps = std::floor((t1 - t0) * options.sample_rate_hz + 1e-9);
  if (steps + 2 > options.max_frames) {
    // As a double: a span of 1e308 s makes steps infinite, whose cast to an integer printed
    // "-9223372036854775807 frames".
    std::ostringstream m;
    m << std::setprecision(15) << "the replay would have " << steps + 1 << " frames ("
      << t1 - t0 << " s at " << options.sample_rate_hz << " Hz), more than the limit "
      << options.max_frames;
    throw ViewerError(m.str());
  }
  for (long long i = 0; i <= static_cast<long long>(steps); ++i) {
    times.push_back(t0 + static_cast<double>(i) / options.sample_rate_hz);
  }
  if (t1 - times.back() > 1e-9) times.push_back(t1);
  report.frames = static_cast<int>(times.size());
  report.start_s = t0;
  report.end_s = t1;
  data["times"] = times;

  json slot_names = json::array();
  for (int l : slots) slot_names.push_back(robot.link(l).name);
  data["slots"] = slot_names;
  data["parts"] = parts;
  data["frames"] = frames;

  json robots = json::array();
  std::vector<Eigen::Isometry3d> X_WL;
  auto poses_of = [&](const Trajectory* tr, const ik::RobotModel& m, bool by_name) {
    std::vector<float> poses;
    poses.reserve(times.size() * slots.size() * 7);
    for (double t : times) {
      const Eigen::VectorXd q = tr ? Interpolate(*tr, t) : m.home_configuration();
      m.ForwardKinematicsAllLinks(q, &X_WL);
      for (int rl : slots) {
        const int l = by_name ? world_index_of[rl] : rl;
        const Eigen::Vector3d p = X_WL[l].translation();
        const Eigen::Quaterniond r(X_WL[l].linear());
        poses.insert(poses.end(), {static_cast<float>(p.x()), static_cast<float>(p.y()),
                                   static_cast<float>(p.z()), static_cast<float>(r.x()),
                                   static_cast<float>(r.y()), static_cast<float>(r.z()),
                                   static_cast<float>(r.w())});
      }
    }
    return poses;
  };
  std::vector<float> world_poses;
  if (scene.world || !scene.model) {
    const Trajectory* tr = scene.world ? &*scene.world : nullptr;
    world_poses = poses_of(tr, world_model, own_world_model);
    json r{{"name", tr ? (tr->name.empty() ? "world robot" : tr->name) : "robot at home"},
           {"ghost", false},
           {"poses", Base64(world_poses)},
           {"hide", json::array()}};
    if (own_world_model) r["parts"] = world_parts;
    robots.push_back(std::move(r));
  }
  if (scene.model) {
    const std::vector<float> model_poses = poses_of(&*scene.model, robot, false);
    // Beside a world robot, the ghost shows only the links whose pose differs from it in some
    // frame (the body the two share would only tint the solid robot).
    json hide = json::array();
    std::vector<bool> hidden(slots.size(), false);
    if (!world_poses.empty()) {
      for (std::size_t k = 0; k < slots.size(); ++k) {
        bool same = true;
        for (std::size_t f = 0; f < times.size() && same; ++f) {
          const std::size_t o = (f * slots.size() + k) * 7;
          same = std::equal(&model_poses[o], &model_poses[o] + 7, &world_poses[o]);
        }
        hidden[k] = same;
        if (same) hide.push_back(k);
      }
    }
    for (const auto& part : parts) {
      if (!hidden[part["slot"].get<std::size_t>()]) ++report.ghost_parts;
    }
    robots.push_back({{"name", scene.model->name.empty() ? "controller's model" : scene.model->name},
                      {"ghost", true},
                      {"poses", Base64(model_poses)},
                      {"hide", hide}});
  }
  data["robots"] = robots;

  json objects = json::array();
  for (const SceneObject& o : scene.objects) objects.push_back(ObjectJson(o, &meshes));
  std::vector<bool> tracked(scene.objects.size(), false);
  for (const ObjectTrack& track : scene.tracks) {
    std::size_t i = 0;
    while (i < scene.objects.size() && scene.objects[i].name != track.object) ++i;
    if (i == scene.objects.size()) {
      throw ViewerError("track of '" + track.object + "': no object of that name");
    }
    if (tracked[i]) throw ViewerError("object '" + track.object + "' has two tracks");
    tracked[i] = true;
    objects[i]["poses"] = Base64(TrackPoses(track, times));
  }
  data["objects"] = objects;
  data["meshes"] = meshes.list;
  data["robot_meshes"] = report.meshes;
  json maps = json::array();
  for (const OctoMapCells& m : scene.octomaps) maps.push_back(CellsJson(m, &report));
  if (!scene.octomap_path.empty()) maps.push_back(CellsJson(ReadOctoMapCells(scene.octomap_path), &report));
  data["octomaps"] = maps;
  if (scene.camera) {
    int camera_slot = -1;
    if (!scene.camera->link.empty()) {
      if (!robot.has_link(scene.camera->link)) {
        throw ViewerError("camera '" + scene.camera->name + "': unknown link '" +
                          scene.camera->link + "'");
      }
      camera_slot = slot_of[robot.link_index(scene.camera->link)];
    }
    data["camera"] = FrustumJson(*scene.camera, camera_slot);
  }
  json events = json::array();
  for (const Event& e : scene.events) {
    if (!std::isfinite(e.t_s) || e.name.empty()) {
      throw ViewerError("event '" + e.name + "': needs a finite time and a name");
    }
    if (e.t_s < t0 - 1e-9 || e.t_s > t1 + 1e-9) {
      std::ostringstream msg;
      msg << "event '" << e.name << "' at " << e.t_s << " s is outside the replay's " << t0
          << " - " << t1 << " s";
      throw ViewerError(msg.str());
    }
    events.push_back({{"t", e.t_s}, {"name", e.name}});
  }
  data["events"] = events;

  // "</" would end the inline script; "<\/" is the same JSON string.
  std::string data_text = data.dump();
  std::string escaped;
  escaped.reserve(data_text.size() + 64);
  for (std::size_t i = 0; i < data_text.size(); ++i) {
    escaped += data_text[i];
    if (data_text[i] == '<' && i + 1 < data_text.size() && data_text[i + 1] == '/') escaped += '\\';
  }
  std::string title;
  for (char c : scene.title) {
    if (c == '<') title += "&lt;";
    else if (c == '>') title += "&gt;";
    else if (c == '&') title += "&amp;";
    else title += c;
  }
  const std::string page = AssemblePage(title, three, orbit, escaped);
  report.bytes = page.size();
  if (report_out != nullptr) *report_out = report;
  return page;
}

HtmlReport WriteRunReplayHtml(const std::string& path, const ik::RobotModel& model_robot,
                              const ik::RobotModel& world_robot, const RunReplay& record,
                              const HtmlOptions& options) {
  ReplayScene scene;
  scene.title = record.title;
  scene.objects = record.objects;
  scene.tracks = record.tracks;
  scene.octomap_path = record.octomap_path;
  scene.octomaps = record.octomaps;
  scene.camera = record.camera;
  scene.events = record.events;
  scene.world = record.world;
  if (scene.world->name.empty()) scene.world->name = "world robot (true q)";
  scene.model = record.model;
  if (scene.model->name.empty()) scene.model->name = "controller's model (encoders)";
  scene.world_robot = &world_robot;
  for (const char* frame : {"grabPositionHandR", "grasp_frame", "hand_tag"}) {
    if (model_robot.has_link(frame)) scene.frames.push_back(frame);
  }
  return WriteReplayHtml(path, model_robot, scene, options);
}

HtmlReport WriteReplayHtml(const std::string& path, const ik::RobotModel& robot,
                           const ReplayScene& scene, const HtmlOptions& options) {
  HtmlReport report;
  const std::string page = RenderReplayHtml(robot, scene, options, &report);
  std::ofstream out(path, std::ios::binary);
  out << page;
  out.close();
  if (!out) throw ViewerError("cannot write the page '" + path + "'");
  return report;
}

}  // namespace shelly::viewer
