// Outward offset ("padding") of a link mesh for the self-filter.
//
// Every Shelly link mesh is a set of closed convex shells (boxes and 24-sided prisms,
// meshes/tools/gen_shelly.py). For a convex shell P with face planes n_f . x <= d_f, the
// polytope P' = { x : n_f . x <= d_f + p for every face f } contains the Minkowski sum
// P (+) ball(p): a point within p of P is within p of every supporting half-space. Its
// boundary is the shell with each vertex moved to the intersection of its (at most three
// independent) shifted face planes, so a box grows by exactly p on every face and its corners
// move by p along each axis (sqrt(3) p along a cube's diagonal). A per-vertex normal offset
// needs this same corner handling to contain the sum; the convex hull would merge shells that
// are apart. A link made of several shells is padded shell by shell (the union of the padded
// shells contains the padded union).
#pragma once

#include <string>

#include "shelly/collision/geometry.h"

namespace shelly::perception {

/// `mesh` with every closed convex shell offset outward by `padding_m` (>= 0) as above; the
/// triangles (indices, winding) are kept, only vertices move. Vertices at the same position
/// are one vertex. `name` (the mesh file) is used in errors.
/// @throws PerceptionError naming `name` if padding_m is negative or not finite, or a shell is
///         not closed and consistently wound outward, not convex (a vertex more than 1e-6 m
///         outside a face's plane), or has a vertex whose shifted face planes do not meet in one
///         point (e.g. a pyramid's apex with four unequal faces).
collision::TriangleMesh PadConvexShells(const collision::TriangleMesh& mesh, double padding_m,
                                        const std::string& name);

}  // namespace shelly::perception
