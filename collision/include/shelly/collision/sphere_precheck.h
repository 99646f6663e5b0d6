// Bounding volumes of the sphere pre-check (CheckerOptions::sphere_precheck): each can only
// prove that a pair is apart, never that it touches. A pair that they cannot prove apart goes
// to FCL, so the checker's answer is FCL's answer.
//
// - Robot links: spheres covering the whole surface of each mesh (CoverSurface). FCL's
//   mesh queries are made of the triangles, so a body whose surface is farther than the
//   padding from the other body's is free for FCL too.
// - World meshes: a tree of axis-aligned boxes over their triangles (TriangleBoxTree).
// - OctoMaps: the exact distance from each cell centre to the occupied cells, less the
//   point's distance from its cell's centre, and near contact the exact point-to-cube distance
//   to the occupied cells around the point (OccupancyDistanceField).
// Units: metres. Everything here is immutable after construction and allocates nothing per
// query.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <limits>
#include <vector>

#include "shelly/collision/geometry.h"

namespace shelly::collision {

struct BoundingSphere {
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  double radius = 0.0;
};

struct SphereCover {
  BoundingSphere bound;                 ///< one sphere holding every vertex (hence the surface)
  std::vector<BoundingSphere> spheres;  ///< their union holds every point of every triangle
};

/// Spheres whose union contains every point of every triangle of `mesh` (in the mesh's frame).
/// Construction: each triangle is cut into pieces by CutTriangle (triangle_pieces.h: the pieces
/// tile it exactly; their edges at most `piece_edge_m` long up to a 256 piece_edge_m triangle,
/// longest / 256 beyond); the pieces are grouped by
/// repeatedly halving (median of their centroids along the longest side of their box) the
/// group with the largest sphere, until there are `max_spheres` groups, the largest radius is
/// at most `min_radius_m`, or no group can be split. Each group's sphere contains the three
/// vertices of each of its pieces, hence the piece (a ball is convex), hence the whole triangle
/// is inside the union. Radii carry 1e-9 m of slack for rounding. `bound` contains every
/// vertex, hence (convexity again) every triangle.
/// @throws CollisionError if the mesh has no triangle, max_spheres < 1, piece_edge_m <= 0 or
///         a vertex is not finite.
SphereCover CoverSurface(const TriangleMesh& mesh, int max_spheres = 12,
                         double piece_edge_m = 0.01, double min_radius_m = 0.005);

/// A tree of axis-aligned boxes over a mesh's triangles (in the mesh's frame): each leaf's box
/// holds its triangles (at most `leaf_triangles`), each node's box its children's.
class TriangleBoxTree {
 public:
  /// @throws CollisionError if the mesh has no triangle or leaf_triangles < 1.
  explicit TriangleBoxTree(const TriangleMesh& mesh, int leaf_triangles = 2);
  /// True only if no point of any triangle is within `r` of `p` (p in the mesh frame): every
  /// leaf box is farther than r. No allocation.
  bool FartherThan(const Eigen::Vector3d& p, double r) const;
  /// A lower bound on the distance from p (mesh frame) to the nearest point of any triangle:
  /// min(cap, the distance to the nearest leaf box), 0 inside a leaf box. Nodes farther than
  /// the best found so far (at first `cap`) are not visited. No allocation.
  double LowerBound(const Eigen::Vector3d& p, double cap) const;
  int num_nodes() const { return static_cast<int>(nodes_.size()); }

 private:
  struct Node {
    Eigen::Vector3d lo = Eigen::Vector3d::Zero(), hi = Eigen::Vector3d::Zero();
    int left = -1, right = -1;  // children; -1: a leaf
  };
  int Build(std::vector<int>* order, int begin, int end, const std::vector<Eigen::Vector3d>& lo,
            const std::vector<Eigen::Vector3d>& hi, const std::vector<Eigen::Vector3d>& centroid,
            int leaf_triangles, int depth);
  std::vector<Node> nodes_;
  int depth_ = 0;
};

struct PolytopeAxes;

/// A lower bound on the distance from a point to the union of occupied axis-aligned cubes (the
/// occupied leaves of an OctoMap, in its frame). The cubes are filled into a grid whose cell is
/// the smallest cube (every cube must be a whole number of cells on that grid, as OctoMap leaves
/// are). For every cell centre c the field holds E(c), the exact distance from c to the union
/// of the cubes (rounded down to a float): the point of a cube nearest to c lies on the lattice
/// of half cells, so E is an exact Euclidean distance transform (Felzenszwalb and
/// Huttenlocher's lower envelope of parabolas, one axis at a time) of the lattice points inside
/// cubes, read at the centres. For a point p in the cell of c the distance is >= E(c) - |p - c|
/// (a distance is 1-Lipschitz), at most 2 |p - c| <= sqrt(3) cell below the truth (exact at a
/// centre, less 1 nm for rounding). The grid spans the occupied cells' box grown by `margin_m` (less if that would
/// exceed `max_cells`); outside it, and wherever it is larger, the bound is the distance to the
/// occupied cells' box. No cube: +infinity everywhere.
class OccupancyDistanceField {
 public:
  struct Cube {
    Eigen::Vector3d center;
    double size = 0.0;  ///< edge length, m
  };
  /// @throws CollisionError if a cube is not finite, not positive, or off the grid of the
  ///         smallest cube; if max_cells < 1 or margin_m < 0.
  explicit OccupancyDistanceField(const std::vector<Cube>& cubes, double margin_m = 0.10,
                                  long max_cells = 16L << 20);
  /// <= the distance from p to the nearest point of any cube (<= 0 near or inside one).
  /// No allocation.
  double LowerBound(const Eigen::Vector3d& p) const;
  /// The same, raised where it is below `cap` by the exact point-to-cube distance to the
  /// occupied cells near p: the result is >= LowerBound(p), still <= the true distance D(p), and
  /// >= min(D(p), cap, kExactReachCells cells) - 1 nm (exact near contact, where D(p) is below
  /// both). It scans the cells within that reach of p (at most (2 kExactReachCells + 2)^3).
  /// No allocation.
  double LowerBound(const Eigen::Vector3d& p, double cap) const;
  static constexpr int kExactReachCells = 3;
  /// A lower bound on the distance between the convex hull of the points X_OG * v_G[i] (i < n,
  /// a mesh's vertices; O the field's frame) and the cubes: min over the occupied cells within
  /// reach = min(cap, kHullReachCells cells) of the points' box of HullPrimitiveLowerBound
  /// against that cell (a box; with `axes`), and reach itself (the other cells are farther);
  /// <= 0 where the hull may touch one; -infinity without a grid or past kHullMaxCells cells
  /// in reach; +infinity without cubes. p_O (n entries) is scratch. No allocation.
  double HullLowerBound(const Eigen::Isometry3d& X_OG, const Eigen::Vector3d* v_G, int n,
                        Eigen::Vector3d* p_O, const PolytopeAxes* axes, double cap) const;
  static constexpr int kHullReachCells = 2;
  static constexpr double kHullMaxCells = 4096;
  /// False when even the occupied box needs more than max_cells cells: LowerBound is then the
  /// distance to the occupied box alone.
  bool has_grid() const { return !bound_.empty(); }
  double cell_size() const { return cell_; }
  /// The box of all the cubes (empty() without any).
  bool empty() const { return empty_; }
  const Eigen::Vector3d& occupied_lo() const { return occupied_lo_; }
  const Eigen::Vector3d& occupied_hi() const { return occupied_hi_; }
  Eigen::Vector3i grid_size() const { return n_; }

 private:
  double BoxDistance(const Eigen::Vector3d& p) const;
  double cell_ = 0.0;
  bool empty_ = true;
  Eigen::Vector3d occupied_lo_ = Eigen::Vector3d::Zero(), occupied_hi_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d origin_ = Eigen::Vector3d::Zero();  // the grid's lowest corner
  Eigen::Vector3i n_ = Eigen::Vector3i::Zero();
  std::vector<float> bound_;  // per cell: E(c), rounded down
};

/// A fixed primitive as FCL defines it, in its own frame O: a box centred at the origin (half
/// sizes), a cylinder about the z axis centred at the origin, a sphere at the origin, or the
/// half-space normal . p <= offset (normal of unit length).
struct HullShape {
  enum Kind { kBox, kCylinder, kSphere, kHalfspace } kind = kBox;
  Eigen::Vector3d half = Eigen::Vector3d::Zero();
  double radius = 0.0, half_length = 0.0;
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();
  double offset = 0.0;
};

/// A lower bound on the distance between the convex hull of the points X_OG * v_G[i] (i < n:
/// a mesh's vertices, so the hull holds every point of every triangle) and `shape`: the best
/// of (1) the gap between the points' axis-aligned box and the shape's box (for a cylinder, the
/// box of half sizes (r, r, half_length) turned about z to face the point nearest to the
/// shape: it holds the cylinder), and (2) the separation along the unit direction n from the
/// shape's point nearest to that vertex to the vertex, min_i n . p_i less the shape's support
/// max_{s in shape} n . s (a half-space: min_i normal . p_i - offset, exact). Both are lower
/// bounds because the hull lies inside the points' box and on the far side of the separating
/// plane. <= 0 when a point is inside the shape. p_O (n entries) is scratch: the points in O.
/// No allocation.
///
/// With `axes` (the candidate directions of the same vertices, MakePolytopeAxes), while the
/// bound is below `enough` it is raised further by the separation along each candidate unit
/// direction u: max(min_i u . p_i, -max_i u . p_i) - max_{s in shape} u . s (box, cylinder and
/// sphere are symmetric about O): the faces' normals, for a box the crosses of the edges'
/// directions with its axes, for a cylinder its axis, the crosses of the edges' directions with
/// it and each edge's direction of nearest approach to it, for a sphere each edge's nearest
/// point to its centre. Any unit direction gives a lower bound; these are the directions of
/// the exact distance of a box-like polytope to a box (face, edge-edge and vertex cases) and
/// of a polytope to a sphere, and of a polytope's faces and edges to a cylinder's side.
double HullPrimitiveLowerBound(const HullShape& shape, const Eigen::Isometry3d& X_OG,
                               const Eigen::Vector3d* v_G, int n, Eigen::Vector3d* p_O,
                               const PolytopeAxes* axes = nullptr,
                               double enough = std::numeric_limits<double>::infinity());

/// Candidate separating directions of a small mesh's convex hull, in the mesh's frame G: the
/// unit normals of its triangles (one of each up to sign and 1e-9), its edges as vertex index
/// pairs (each once; an edge whose two triangles are coplanar — a face's diagonal — left out)
/// and their unit directions (one of each up to sign). Built once per mesh (it allocates).
struct PolytopeAxes {
  std::vector<Eigen::Vector3d> normals_G, edge_dirs_G;
  std::vector<std::array<int, 2>> edges;
};
PolytopeAxes MakePolytopeAxes(const Eigen::Vector3d* v_G, int num_vertices,
                              const std::vector<std::array<int, 3>>& triangles);

}  // namespace shelly::collision
