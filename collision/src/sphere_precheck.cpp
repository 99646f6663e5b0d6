#include "shelly/collision/sphere_precheck.h"

#include "shelly/collision/triangle_pieces.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <map>
#include <stdexcept>
#include <string>

namespace shelly::collision {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kRadiusSlack = 1e-9;  // m, for rounding

using Piece = std::array<Eigen::Vector3d, 3>;

// A sphere holding every vertex of the pieces [begin, end) of `order`: the centre of their box,
// the largest distance to it.
BoundingSphere SphereOf(const std::vector<Piece>& pieces, const std::vector<int>& order, int begin,
                        int end) {
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(kInf), hi = -lo;
  for (int k = begin; k < end; ++k) {
    for (const auto& v : pieces[order[k]]) {
      lo = lo.cwiseMin(v);
      hi = hi.cwiseMax(v);
    }
  }
  BoundingSphere s;
  s.center = 0.5 * (lo + hi);
  double r2 = 0.0;
  for (int k = begin; k < end; ++k) {
    for (const auto& v : pieces[order[k]]) r2 = std::max(r2, (v - s.center).squaredNorm());
  }
  s.radius = std::sqrt(r2) * (1 + 1e-12) + kRadiusSlack;
  return s;
}

// The grid's steps along each edge of a triangle whose longest edge is `longest`.
int Cuts(double longest, double piece_edge_m) {
  return std::clamp(static_cast<int>(std::ceil(longest / piece_edge_m)), 1, 256);
}

void CheckPieceEdge(double piece_edge_m, const char* who) {
  if (!(piece_edge_m > 0) || !std::isfinite(piece_edge_m))
    throw CollisionError(std::string(who) + ": field 'piece_edge_m' must be finite and > 0");
}

}  // namespace

void CutTriangle(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c,
                 double piece_edge_m, std::vector<Piece>* pieces) {
  CheckPieceEdge(piece_edge_m, "CutTriangle");
  // n^2 pieces: the "upward" (i, j), (i+1, j), (i, j+1) and the "downward" (i+1, j),
  // (i+1, j+1), (i, j+1).
  const int n = Cuts(std::max({(b - a).norm(), (c - b).norm(), (a - c).norm()}), piece_edge_m);
  auto P = [&](int i, int j) {
    return Eigen::Vector3d(a + (static_cast<double>(i) / n) * (b - a) +
                           (static_cast<double>(j) / n) * (c - a));
  };
  for (int i = 0; i < n; ++i) {
    for (int j = 0; i + j < n; ++j) {
      pieces->push_back({P(i, j), P(i + 1, j), P(i, j + 1)});
      if (i + j < n - 1) pieces->push_back({P(i + 1, j), P(i + 1, j + 1), P(i, j + 1)});
    }
  }
}

SphereCover CoverSurface(const TriangleMesh& mesh, int max_spheres, double piece_edge_m,
                         double min_radius_m) {
  if (mesh.triangles.empty()) throw CollisionError("CoverSurface: the mesh has no triangle");
  if (max_spheres < 1) throw CollisionError("CoverSurface: field 'max_spheres' must be >= 1");
  CheckPieceEdge(piece_edge_m, "CoverSurface");
  for (const auto& v : mesh.vertices) {
    if (!v.allFinite()) throw CollisionError("CoverSurface: a vertex is not finite");
  }
  std::vector<Piece> pieces;
  auto cuts = [&](const Eigen::Vector3i& t) {
    const Eigen::Vector3d a = mesh.vertices[t[0]], b = mesh.vertices[t[1]],
                          c = mesh.vertices[t[2]];
    return Cuts(std::max({(b - a).norm(), (c - b).norm(), (a - c).norm()}), piece_edge_m);
  };
  size_t total_pieces = 0;
  for (const auto& t : mesh.triangles) total_pieces += static_cast<size_t>(cuts(t)) * cuts(t);
  pieces.reserve(total_pieces);
  for (const auto& t : mesh.triangles)
    CutTriangle(mesh.vertices[t[0]], mesh.vertices[t[1]], mesh.vertices[t[2]], piece_edge_m,
                &pieces);
  std::vector<int> order(pieces.size());
  for (size_t k = 0; k < order.size(); ++k) order[k] = static_cast<int>(k);
  struct Group {
    int begin, end;
    BoundingSphere sphere;
  };
  const int total = static_cast<int>(pieces.size());
  std::vector<Group> groups{{0, total, SphereOf(pieces, order, 0, total)}};
  SphereCover cover;
  cover.bound = groups[0].sphere;
  while (static_cast<int>(groups.size()) < max_spheres) {
    int worst = -1;
    for (size_t g = 0; g < groups.size(); ++g) {
      if (groups[g].end - groups[g].begin < 2) continue;
      if (worst < 0 || groups[g].sphere.radius > groups[worst].sphere.radius)
        worst = static_cast<int>(g);
    }
    if (worst < 0 || groups[worst].sphere.radius <= min_radius_m) break;
    const Group g = groups[worst];
    Eigen::Vector3d lo = Eigen::Vector3d::Constant(kInf), hi = -lo;
    auto centroid = [&](int piece) {
      return Eigen::Vector3d((pieces[piece][0] + pieces[piece][1] + pieces[piece][2]) / 3.0);
    };
    for (int k = g.begin; k < g.end; ++k) {
      lo = lo.cwiseMin(centroid(order[k]));
      hi = hi.cwiseMax(centroid(order[k]));
    }
    int axis = 0;
    (hi - lo).maxCoeff(&axis);
    const int mid = g.begin + (g.end - g.begin) / 2;
    std::nth_element(order.begin() + g.begin, order.begin() + mid, order.begin() + g.end,
                     [&](int p, int q) { return centroid(p)[axis] < centroid(q)[axis]; });
    groups[worst] = {g.begin, mid, SphereOf(pieces, order, g.begin, mid)};
    groups.push_back({mid, g.end, SphereOf(pieces, order, mid, g.end)});
  }
  for (const Group& g : groups) cover.spheres.push_back(g.sphere);
  return cover;
}

// ------------------------------------------------------------------------------ box tree

TriangleBoxTree::TriangleBoxTree(const TriangleMesh& mesh, int leaf_triangles) {
  if (mesh.triangles.empty()) throw CollisionError("TriangleBoxTree: the mesh has no triangle");
  if (leaf_triangles < 1)
    throw CollisionError("TriangleBoxTree: field 'leaf_triangles' must be >= 1");
  const size_t n = mesh.triangles.size();
  std::vector<Eigen::Vector3d> lo(n), hi(n), centroid(n);
  std::vector<int> order(n);
  for (size_t t = 0; t < n; ++t) {
    const auto& tri = mesh.triangles[t];
    lo[t] = mesh.vertices[tri[0]].cwiseMin(mesh.vertices[tri[1]]).cwiseMin(mesh.vertices[tri[2]]);
    hi[t] = mesh.vertices[tri[0]].cwiseMax(mesh.vertices[tri[1]]).cwiseMax(mesh.vertices[tri[2]]);
    centroid[t] = 0.5 * (lo[t] + hi[t]);
    order[t] = static_cast<int>(t);
  }
  nodes_.reserve(2 * n);
  Build(&order, 0, static_cast<int>(n), lo, hi, centroid, leaf_triangles, 1);
}

int TriangleBoxTree::Build(std::vector<int>* order, int begin, int end,
                           const std::vector<Eigen::Vector3d>& lo,
                           const std::vector<Eigen::Vector3d>& hi,
                           const std::vector<Eigen::Vector3d>& centroid, int leaf_triangles,
                           int depth) {
  depth_ = std::max(depth_, depth);
  const int index = static_cast<int>(nodes_.size());
  nodes_.push_back(Node{});
  Eigen::Vector3d box_lo = Eigen::Vector3d::Constant(kInf), box_hi = -box_lo;
  Eigen::Vector3d c_lo = box_lo, c_hi = box_hi;
  for (int k = begin; k < end; ++k) {
    const int t = (*order)[k];
    box_lo = box_lo.cwiseMin(lo[t]);
    box_hi = box_hi.cwiseMax(hi[t]);
    c_lo = c_lo.cwiseMin(centroid[t]);
    c_hi = c_hi.cwiseMax(centroid[t]);
  }
  nodes_[index].lo = box_lo;
  nodes_[index].hi = box_hi;
  if (end - begin <= leaf_triangles) return index;
  int axis = 0;
  (c_hi - c_lo).maxCoeff(&axis);
  const int mid = begin + (end - begin) / 2;
  std::nth_element(order->begin() + begin, order->begin() + mid, order->begin() + end,
                   [&](int p, int q) { return centroid[p][axis] < centroid[q][axis]; });
  const int left = Build(order, begin, mid, lo, hi, centroid, leaf_triangles, depth + 1);
  const int right = Build(order, mid, end, lo, hi, centroid, leaf_triangles, depth + 1);
  nodes_[index].left = left;
  nodes_[index].right = right;
  return index;
}

bool TriangleBoxTree::FartherThan(const Eigen::Vector3d& p, double r) const {
  // Median splits: depth <= log2(triangles) + 2, far below the stack's size.
  std::array<int, 128> stack;
  int top = 0;
  stack[top++] = 0;
  const double r2 = r * r;
  while (top > 0) {
    const Node& node = nodes_[stack[--top]];
    const Eigen::Vector3d gap =
        (node.lo - p).cwiseMax(p - node.hi).cwiseMax(Eigen::Vector3d::Zero());
    if (gap.squaredNorm() > r2) continue;
    if (node.left < 0) return false;
    stack[top++] = node.left;
    stack[top++] = node.right;
  }
  return true;
}

double TriangleBoxTree::LowerBound(const Eigen::Vector3d& p, double cap) const {
  std::array<int, 128> stack;
  int top = 0;
  stack[top++] = 0;
  double best2 = cap > 0 ? cap * cap : 0.0;
  if (!(cap > 0)) return cap;
  while (top > 0) {
    const Node& node = nodes_[stack[--top]];
    const double d2 =
        (node.lo - p).cwiseMax(p - node.hi).cwiseMax(Eigen::Vector3d::Zero()).squaredNorm();
    if (d2 >= best2) continue;
    if (node.left < 0) {
      best2 = d2;
      if (best2 == 0.0) return 0.0;
      continue;
    }
    stack[top++] = node.left;
    stack[top++] = node.right;
  }
  return std::min(cap, std::sqrt(best2));
}

// ------------------------------------------------------------------------ distance field

namespace {

constexpr double kFar = 1e30;  // squared cell distance of "no occupied cell on this line"
inline double Sq(double x) { return x * x; }

// Squared distance transform of one line (Felzenszwalb & Huttenlocher 2012, "Distance
// transforms of sampled functions"): d[q] = min_p (q - p)^2 + f[p] over the lower envelope of
// the parabolas rooted at the finite f[p]. v, z: scratch of size n and n + 1.
void Edt1d(const double* f, int n, double* d, int* v, double* z) {
  int k = -1;
  for (int q = 0; q < n; ++q) {
    if (f[q] >= kFar) continue;
    if (k < 0) {
      k = 0;
      v[0] = q;
      z[0] = -kInf;
      z[1] = kInf;
      continue;
    }
    double s = 0.0;
    while (true) {
      const int p = v[k];
      s = ((f[q] + static_cast<double>(q) * q) - (f[p] + static_cast<double>(p) * p)) /
          (2.0 * (q - p));
      if (s <= z[k]) {
        --k;  // z[0] = -inf, so k stays >= 0
      } else {
        break;
      }
    }
    ++k;
    v[k] = q;
    z[k] = s;
    z[k + 1] = kInf;
  }
  if (k < 0) {
    std::fill(d, d + n, kFar);
    return;
  }
  int j = 0;
  for (int q = 0; q < n; ++q) {
    while (z[j + 1] < q) ++j;
    const double dq = q - v[j];
    d[q] = dq * dq + f[v[j]];
  }
}

}  // namespace

OccupancyDistanceField::OccupancyDistanceField(const std::vector<Cube>& cubes, double margin_m,
                                               long max_cells) {
  if (max_cells < 1) throw CollisionError("OccupancyDistanceField: field 'max_cells' must be >= 1");
  if (!(margin_m >= 0) || !std::isfinite(margin_m))
    throw CollisionError("OccupancyDistanceField: field 'margin_m' must be finite and >= 0");
  if (cubes.empty()) return;
  empty_ = false;
  cell_ = kInf;
  occupied_lo_ = Eigen::Vector3d::Constant(kInf);
  occupied_hi_ = -occupied_lo_;
  for (size_t k = 0; k < cubes.size(); ++k) {
    const Cube& c = cubes[k];
    if (!c.center.allFinite() || !(c.size > 0) || !std::isfinite(c.size)) {
      throw CollisionError("OccupancyDistanceField: cube " + std::to_string(k) +
                           " is not finite with a positive size");
    }
    cell_ = std::min(cell_, c.size);
    occupied_lo_ = occupied_lo_.cwiseMin(c.center - Eigen::Vector3d::Constant(0.5 * c.size));
    occupied_hi_ = occupied_hi_.cwiseMax(c.center + Eigen::Vector3d::Constant(0.5 * c.size));
  }
  // The grid: the occupied box (a whole number of cells) grown by the margin, in whole cells.
  const Eigen::Vector3d extent = (occupied_hi_ - occupied_lo_) / cell_;
  const Eigen::Vector3i core = (extent.array() - 1e-6).ceil().cast<int>().max(1);
  int m = static_cast<int>(std::ceil(margin_m / cell_ - 1e-9));
  auto cells = [&](int margin) {
    return static_cast<double>(core.x() + 2 * margin) * (core.y() + 2 * margin) *
           (core.z() + 2 * margin);
  };
  while (m > 0 && cells(m) > static_cast<double>(max_cells)) --m;
  if (cells(m) > static_cast<double>(max_cells)) return;  // no grid: the occupied box alone
  n_ = core.array() + 2 * m;
  origin_ = occupied_lo_ - Eigen::Vector3d::Constant(m * cell_);
  const long total = static_cast<long>(n_.x()) * n_.y() * n_.z();
  auto index = [&](int x, int y, int z) {
    return static_cast<size_t>(x) + static_cast<size_t>(n_.x()) * (y + static_cast<size_t>(n_.y()) * z);
  };
  std::vector<unsigned char> occupied(static_cast<size_t>(total), 0);
  for (size_t k = 0; k < cubes.size(); ++k) {
    const Cube& c = cubes[k];
    const double ratio = c.size / cell_;
    const int w = static_cast<int>(std::lround(ratio));
    const Eigen::Vector3d first = (c.center - Eigen::Vector3d::Constant(0.5 * c.size) - origin_) / cell_;
    const Eigen::Vector3i i0 = first.array().round().cast<int>();
    if (std::abs(ratio - w) > 1e-4 || ((first - i0.cast<double>()).array().abs() > 1e-4).any()) {
      throw CollisionError("OccupancyDistanceField: cube " + std::to_string(k) +
                           " is not on the grid of the smallest cube (" +
                           std::to_string(cell_) + " m)");
    }
    for (int z = i0.z(); z < i0.z() + w; ++z) {
      for (int y = i0.y(); y < i0.y() + w; ++y) {
        for (int x = i0.x(); x < i0.x() + w; ++x) occupied[index(x, y, z)] = 1;
      }
    }
  }
  // The exact distance from each cell centre to the union of the closed cubes. Measured in half
  // cells, a centre is at odd coordinates, a cell of index o spans [2o, 2o + 2], and the point of
  // a cube nearest to a centre has, on each axis, the centre's coordinate or one of the cube's
  // faces: a point of the half-cell lattice inside the cube. So the squared distance is the
  // squared distance transform of the lattice points inside occupied cubes, read at the centres;
  // separable, one axis at a time, each pass keeping only the centres of the axes done.
  const int sy_n = 2 * n_.y() + 1, sz_n = 2 * n_.z() + 1;
  // Cells whose closed cube holds lattice coordinate s on one axis: s/2 - 1 and s/2 (even s,
  // those inside the grid), (s - 1)/2 (odd s).
  auto cells_at = [](int s, int n, int* out) {
    int k = 0;
    if (s % 2 == 1) {
      out[k++] = (s - 1) / 2;
    } else {
      if (s / 2 - 1 >= 0) out[k++] = s / 2 - 1;
      if (s / 2 < n) out[k++] = s / 2;
    }
    return k;
  };
  // After x and y: per (x centre, y centre, z lattice).
  std::vector<double> xy(static_cast<size_t>(n_.x()) * n_.y() * sz_n, kFar);
  const int longest = 2 * n_.maxCoeff() + 1;
  std::vector<double> f(longest), d(longest), z(longest + 1);
  std::vector<int> v(longest);
  std::vector<double> plane(static_cast<size_t>(n_.x()) * sy_n);  // after x: (x centre, y lattice)
  std::vector<unsigned char> line(n_.x());
  for (int sz = 0; sz < sz_n; ++sz) {
    int oz[2];
    const int nz = cells_at(sz, n_.z(), oz);
    for (int sy = 0; sy < sy_n; ++sy) {
      int oy[2];
      const int ny = cells_at(sy, n_.y(), oy);
      // The line's lattice points inside a cube, cell by cell along x; then, for each x centre,
      // the nearest such cell's near face (2 |dx| - 1 half cells away) or 0 inside one.
      for (int x = 0; x < n_.x(); ++x) {
        unsigned char any = 0;
        for (int a = 0; a < ny; ++a) {
          for (int b = 0; b < nz; ++b) any |= occupied[index(x, oy[a], oz[b])];
        }
        line[x] = any;
      }
      double* out = &plane[static_cast<size_t>(sy) * n_.x()];
      int last = -1;
      for (int x = 0; x < n_.x(); ++x) {
        if (line[x]) last = x;
        out[x] = last < 0 ? kFar : (last == x ? 0.0 : Sq(2.0 * (x - last) - 1.0));
      }
      last = -1;
      for (int x = n_.x() - 1; x >= 0; --x) {
        if (line[x]) last = x;
        if (last >= 0 && last != x) out[x] = std::min(out[x], Sq(2.0 * (last - x) - 1.0));
      }
    }
    for (int x = 0; x < n_.x(); ++x) {
      for (int sy = 0; sy < sy_n; ++sy) f[sy] = plane[static_cast<size_t>(sy) * n_.x() + x];
      Edt1d(f.data(), sy_n, d.data(), v.data(), z.data());
      for (int y = 0; y < n_.y(); ++y) {
        xy[static_cast<size_t>(x) + static_cast<size_t>(n_.x()) * (y + static_cast<size_t>(n_.y()) * sz)] =
            d[2 * y + 1];
      }
    }
  }
  plane = {};
  occupied = {};
  bound_.assign(static_cast<size_t>(total), 0.0f);
  for (int y = 0; y < n_.y(); ++y) {
    for (int x = 0; x < n_.x(); ++x) {
      for (int sz = 0; sz < sz_n; ++sz) {
        f[sz] = xy[static_cast<size_t>(x) + static_cast<size_t>(n_.x()) * (y + static_cast<size_t>(n_.y()) * sz)];
      }
      Edt1d(f.data(), sz_n, d.data(), v.data(), z.data());
      for (int zc = 0; zc < n_.z(); ++zc) {
        const double sq = d[2 * zc + 1];
        // Less 1 nm: the rounding of the grid's coordinates (origin + index * cell) and of a
        // query's (|p - c|) is some 1e-17 m, and the field must stay below the true distance.
        const double b = sq >= kFar ? kInf : 0.5 * std::sqrt(sq) * cell_ - 1e-9;
        float fb = static_cast<float>(b);
        if (static_cast<double>(fb) > b) fb = std::nextafter(fb, -std::numeric_limits<float>::infinity());
        bound_[index(x, y, zc)] = fb;
      }
    }
  }
}

double OccupancyDistanceField::BoxDistance(const Eigen::Vector3d& p) const {
  // Less 1 nm for rounding, as the grid's values: the box's faces are sums of cube centres and
  // half sizes, a few 1e-17 m from where a cube's own faces are computed.
  return (occupied_lo_ - p).cwiseMax(p - occupied_hi_).cwiseMax(Eigen::Vector3d::Zero()).norm() - 1e-9;
}

double OccupancyDistanceField::LowerBound(const Eigen::Vector3d& p) const {
  if (empty_) return kInf;
  const double box = BoxDistance(p);
  if (bound_.empty()) return box;
  const Eigen::Vector3d g = (p - origin_) / cell_;
  const Eigen::Vector3d fl = g.array().floor();
  if ((fl.array() < 0).any() || (fl.array() >= n_.cast<double>().array()).any()) return box;
  const Eigen::Vector3i i = fl.cast<int>();
  const double e = bound_[static_cast<size_t>(i.x()) +
                          static_cast<size_t>(n_.x()) *
                              (i.y() + static_cast<size_t>(n_.y()) * i.z())];
  const Eigen::Vector3d c = origin_ + (fl.array() + 0.5).matrix() * cell_;
  return std::max(box, e - (p - c).norm());
}

double OccupancyDistanceField::LowerBound(const Eigen::Vector3d& p, double cap) const {
  const double lb = LowerBound(p);
  if (!(lb < cap) || bound_.empty()) return lb;
  // The true distance D(p) is at most E(c) + |p - c| = lb + 2 |p - c| (1-Lipschitz again), so
  // within reach = min(cap, that, kExactReachCells cells) of p: every occupied cell nearer
  // than `reach` lies in the cells p +- reach overlaps (a cube outside that box is farther than
  // reach along one axis), and min(reach, the exact distance to those cells) <= D(p), equal to
  // it where D(p) < reach. An occupied cell is one whose centre's value is <= 0 (E(c) >= half a
  // cell elsewhere).
  const Eigen::Vector3d g = (p - origin_) / cell_;
  const Eigen::Vector3d fl = g.array().floor();
  const Eigen::Vector3d c = origin_ + (fl.array() + 0.5).matrix() * cell_;
  const double reach = std::min({cap, lb + 2.0 * (p - c).norm(), kExactReachCells * cell_});
  if (!(reach > lb)) return lb;
  const Eigen::Vector3i lo =
      ((p.array() - reach - origin_.array()) / cell_).floor().cast<int>().max(0);
  const Eigen::Vector3i hi = ((p.array() + reach - origin_.array()) / cell_)
                                 .floor()
                                 .cast<int>()
                                 .min(n_.array() - 1);
  const double half = 0.5 * cell_;
  double best2 = reach * reach;
  for (int z = lo.z(); z <= hi.z(); ++z) {
    const double dz = std::max(0.0, std::abs(p.z() - (origin_.z() + (z + 0.5) * cell_)) - half);
    const double dz2 = dz * dz;
    if (dz2 >= best2) continue;
    for (int y = lo.y(); y <= hi.y(); ++y) {
      const double dy = std::max(0.0, std::abs(p.y() - (origin_.y() + (y + 0.5) * cell_)) - half);
      const double dyz2 = dz2 + dy * dy;
      if (dyz2 >= best2) continue;
      const float* row = &bound_[static_cast<size_t>(n_.x()) * (y + static_cast<size_t>(n_.y()) * z)];
      for (int x = lo.x(); x <= hi.x(); ++x) {
        if (row[x] > 0.0f) continue;
        const double dx = std::max(0.0, std::abs(p.x() - (origin_.x() + (x + 0.5) * cell_)) - half);
        best2 = std::min(best2, dyz2 + dx * dx);
      }
    }
  }
  // Less 1 nm for rounding, as the field's values.
  return std::max(lb, std::sqrt(best2) - 1e-9);
}

namespace {

// The nearest point of `shape` (not a half-space) to p, in O.
Eigen::Vector3d NearestOnShape(const HullShape& shape, const Eigen::Vector3d& p) {
  switch (shape.kind) {
    case HullShape::kBox:
      return p.cwiseMax(-shape.half).cwiseMin(shape.half);
    case HullShape::kCylinder: {
      const double rho = std::hypot(p.x(), p.y());
      const double s = rho > shape.radius ? shape.radius / rho : 1.0;
      return Eigen::Vector3d(s * p.x(), s * p.y(),
                             std::min(std::max(p.z(), -shape.half_length), shape.half_length));
    }
    case HullShape::kSphere: {
      const double r = p.norm();
      return r > shape.radius ? Eigen::Vector3d(p * (shape.radius / r)) : p;
    }
    case HullShape::kHalfspace:
      break;
  }
  return p;
}

// max over the shape's points s of n . s (n of unit length; not a half-space).
double Support(const HullShape& shape, const Eigen::Vector3d& n) {
  switch (shape.kind) {
    case HullShape::kBox:
      return n.cwiseAbs().dot(shape.half);
    case HullShape::kCylinder:
      return shape.radius * std::hypot(n.x(), n.y()) + shape.half_length * std::abs(n.z());
    case HullShape::kSphere:
      return shape.radius;
    case HullShape::kHalfspace:
      break;
  }
  return std::numeric_limits<double>::infinity();
}

// The distance between the boxes [lo, hi] and [-half, half].
double BoxGap(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi, const Eigen::Vector3d& half) {
  return (lo - half).cwiseMax(-half - hi).cwiseMax(Eigen::Vector3d::Zero()).norm();
}

// The separation along the unit direction u of the points p[0 .. n) from a shape symmetric
// about O (box, cylinder, sphere), on whichever side of it they lie: a lower bound on the
// distance of their convex hull from the shape.
double SeparationAlong(const HullShape& shape, const Eigen::Vector3d& u, const Eigen::Vector3d* p,
                       int n) {
  double lo = kInf, hi = -kInf;
  for (int i = 0; i < n; ++i) {
    const double d = u.dot(p[i]);
    lo = std::min(lo, d);
    hi = std::max(hi, d);
  }
  return std::max(lo, -hi) - Support(shape, u);
}

// HullPrimitiveLowerBound's candidate directions (see the header), tried in turn until the
// bound reaches `enough`; `best` is the bound so far. p_O: the points in O.
double AxesLowerBound(const HullShape& shape, const Eigen::Matrix3d& R, const PolytopeAxes& axes,
                      const Eigen::Vector3d* p_O, int n, double best, double enough) {
  const auto along = [&](const Eigen::Vector3d& d) {  // true: enough
    const double len = d.norm();
    if (len > 1e-9) best = std::max(best, SeparationAlong(shape, d / len, p_O, n));
    return best >= enough;
  };
  for (const Eigen::Vector3d& normal : axes.normals_G) {
    if (along(R * normal)) return best;
  }
  switch (shape.kind) {
    case HullShape::kBox:
      for (const Eigen::Vector3d& e_G : axes.edge_dirs_G) {
        const Eigen::Vector3d e = R * e_G;  // e x x, e x y, e x z
        if (along(Eigen::Vector3d(0.0, e.z(), -e.y())) || along(Eigen::Vector3d(-e.z(), 0.0, e.x())) ||
            along(Eigen::Vector3d(e.y(), -e.x(), 0.0))) {
          return best;
        }
      }
      break;
    case HullShape::kCylinder:
      if (along(Eigen::Vector3d::UnitZ())) return best;
      for (const Eigen::Vector3d& e_G : axes.edge_dirs_G) {
        const Eigen::Vector3d e = R * e_G;
        if (along(Eigen::Vector3d(e.y(), -e.x(), 0.0))) return best;
      }
      for (const auto& [i, j] : axes.edges) {  // the radial direction of the edge's nearest point to the axis
        const Eigen::Vector3d& a = p_O[i];
        const Eigen::Vector3d d = p_O[j] - a;
        const double dd = d.x() * d.x() + d.y() * d.y();
        const double s = dd > 0 ? std::clamp(-(a.x() * d.x() + a.y() * d.y()) / dd, 0.0, 1.0) : 0.0;
        if (along(Eigen::Vector3d(a.x() + s * d.x(), a.y() + s * d.y(), 0.0))) return best;
      }
      break;
    case HullShape::kSphere:
      for (const auto& [i, j] : axes.edges) {  // the edge's nearest point to the centre
        const Eigen::Vector3d& a = p_O[i];
        const Eigen::Vector3d d = p_O[j] - a;
        const double dd = d.squaredNorm();
        const double s = dd > 0 ? std::clamp(-a.dot(d) / dd, 0.0, 1.0) : 0.0;
        if (along(a + s * d)) return best;
      }
      break;
    case HullShape::kHalfspace:
      break;
  }
  return best;
}

}  // namespace

PolytopeAxes MakePolytopeAxes(const Eigen::Vector3d* v_G, int num_vertices,
                              const std::vector<std::array<int, 3>>& triangles) {
  PolytopeAxes out;
  const auto add = [](std::vector<Eigen::Vector3d>* list, const Eigen::Vector3d& d) {
    const double len = d.norm();
    if (!(len > 1e-12)) return;
    const Eigen::Vector3d u = d / len;
    for (const Eigen::Vector3d& w : *list) {
      if (std::abs(u.dot(w)) > 1.0 - 1e-9) return;
    }
    list->push_back(u);
  };
  std::vector<Eigen::Vector3d> normal(triangles.size(), Eigen::Vector3d::Zero());
  std::map<std::array<int, 2>, std::vector<size_t>> edge_triangles;
  for (size_t t = 0; t < triangles.size(); ++t) {
    const std::array<int, 3>& tri = triangles[t];
    for (const int i : tri) {
      if (i < 0 || i >= num_vertices) {
        throw std::invalid_argument("MakePolytopeAxes: triangle " + std::to_string(t) + " names vertex " +
                                    std::to_string(i) + " of " + std::to_string(num_vertices));
      }
    }
    const Eigen::Vector3d n = (v_G[tri[1]] - v_G[tri[0]]).cross(v_G[tri[2]] - v_G[tri[0]]);
    if (n.norm() > 1e-12) normal[t] = n.normalized();
    add(&out.normals_G, n);
    for (int k = 0; k < 3; ++k) {
      const int a = tri[k], b = tri[(k + 1) % 3];
      edge_triangles[{std::min(a, b), std::max(a, b)}].push_back(t);
    }
  }
  for (const auto& [edge, tris] : edge_triangles) {
    if (edge[0] == edge[1]) continue;
    const bool diagonal = tris.size() == 2 && normal[tris[0]].dot(normal[tris[1]]) > 1.0 - 1e-9;
    if (diagonal) continue;
    out.edges.push_back(edge);
    add(&out.edge_dirs_G, v_G[edge[1]] - v_G[edge[0]]);
  }
  return out;
}

double HullPrimitiveLowerBound(const HullShape& shape, const Eigen::Isometry3d& X_OG,
                               const Eigen::Vector3d* v_G, int n, Eigen::Vector3d* p_O,
                               const PolytopeAxes* axes, double enough) {
  if (n < 1) return -std::numeric_limits<double>::infinity();
  const Eigen::Matrix3d R = X_OG.linear();
  const Eigen::Vector3d t = X_OG.translation();
  if (shape.kind == HullShape::kHalfspace) {
    double best = std::numeric_limits<double>::infinity();
    for (int i = 0; i < n; ++i) best = std::min(best, shape.normal.dot(R * v_G[i] + t));
    return best - shape.offset;
  }
  // The points in O, their box, and the one nearest to the shape.
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
  Eigen::Vector3d hi = -lo;
  int nearest = 0;
  double nearest_d2 = std::numeric_limits<double>::infinity();
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d p = R * v_G[i] + t;
    p_O[i] = p;
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
    const double d2 = (p - NearestOnShape(shape, p)).squaredNorm();
    if (d2 < nearest_d2) {
      nearest_d2 = d2;
      nearest = i;
    }
  }
  if (!(nearest_d2 > 0)) return 0.0;  // a vertex on or inside the shape
  double best = 0.0;
  if (shape.kind == HullShape::kBox) best = BoxGap(lo, hi, shape.half);
  const Eigen::Vector3d& p_near = p_O[nearest];
  const Eigen::Vector3d dir = (p_near - NearestOnShape(shape, p_near)) / std::sqrt(nearest_d2);
  // The cylinder's box faces the nearest vertex: x' along its radial direction.
  double ux = 1.0, uy = 0.0;
  if (shape.kind == HullShape::kCylinder) {
    const double rho = std::hypot(p_near.x(), p_near.y());
    if (rho > 0) {
      ux = p_near.x() / rho;
      uy = p_near.y() / rho;
    }
    lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
    hi = -lo;
  }
  double sep = std::numeric_limits<double>::infinity();
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d& p = p_O[i];
    sep = std::min(sep, dir.dot(p));
    if (shape.kind == HullShape::kCylinder) {
      const Eigen::Vector3d q(ux * p.x() + uy * p.y(), -uy * p.x() + ux * p.y(), p.z());
      lo = lo.cwiseMin(q);
      hi = hi.cwiseMax(q);
    }
  }
  best = std::max(best, sep - Support(shape, dir));
  if (shape.kind == HullShape::kCylinder) {
    best = std::max(best, BoxGap(lo, hi, Eigen::Vector3d(shape.radius, shape.radius, shape.half_length)));
  }
  if (axes && best < enough) best = AxesLowerBound(shape, R, *axes, p_O, n, best, enough);
  return best;
}

}  // namespace shelly::collision

namespace shelly::collision {

double OccupancyDistanceField::HullLowerBound(const Eigen::Isometry3d& X_OG,
                                              const Eigen::Vector3d* v_G, int n,
                                              Eigen::Vector3d* p_O, const PolytopeAxes* axes,
                                              double cap) const {
  if (empty_) return kInf;
  if (n < 1 || bound_.empty()) return -kInf;
  // The points' box in O; a cube outside the cells that box grown by `reach` overlaps is
  // farther than reach from the box along one axis, hence from the hull inside it.
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(kInf), hi = -lo;
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d p = X_OG * v_G[i];
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  const double reach = std::min(cap, kHullReachCells * cell_);
  if (!(reach > 0)) return std::min(reach, 0.0);
  const Eigen::Vector3i a = ((lo.array() - reach - origin_.array()) / cell_).floor().cast<int>().max(0);
  const Eigen::Vector3i b =
      ((hi.array() + reach - origin_.array()) / cell_).floor().cast<int>().min(n_.array() - 1);
  if ((b.array() - a.array() + 1).max(0).cast<double>().prod() > kHullMaxCells) return -kInf;
  HullShape cube;
  cube.kind = HullShape::kBox;
  cube.half = Eigen::Vector3d::Constant(0.5 * cell_);
  double best = reach;
  for (int z = a.z(); z <= b.z(); ++z) {
    for (int y = a.y(); y <= b.y(); ++y) {
      const float* row = &bound_[static_cast<size_t>(n_.x()) * (y + static_cast<size_t>(n_.y()) * z)];
      for (int x = a.x(); x <= b.x(); ++x) {
        if (row[x] > 0.0f) continue;  // not occupied (see LowerBound(p, cap))
        const Eigen::Vector3d c = origin_ + (Eigen::Vector3d(x, y, z).array() + 0.5).matrix() * cell_;
        // The boxes' gap first (a lower bound of the hull bound's own box gap).
        const double gap = (lo - c - cube.half).cwiseMax(c - cube.half - hi).cwiseMax(Eigen::Vector3d::Zero()).norm();
        if (gap >= best) continue;
        Eigen::Isometry3d X_CG = X_OG;
        X_CG.translation() -= c;
        best = std::min(best, HullPrimitiveLowerBound(cube, X_CG, v_G, n, p_O, axes, best));
        if (!(best > 0)) return best;
      }
    }
  }
  return best - 1e-9;  // for rounding, as the field's values
}

}  // namespace shelly::collision
