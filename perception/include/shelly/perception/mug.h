// The mug of the tabletop scenes as triangle meshes: its body (a closed cylinder) and its
// handle (a loop of square bars). The simulated world (executor's SimWorld) and the perception
// benchmark's tabletop simulator render and collide with these. Metres.
#pragma once

#include <Eigen/Core>

#include "shelly/collision/geometry.h"

namespace shelly::perception {

/// The handle: square bars this thick, reaching this far out of the wall; its top bar 15 mm
/// below the rim, its bottom bar 20 mm above the table.
constexpr double kHandleBarM = 0.012, kHandleReachM = 0.030;
constexpr double kHandleTopBelowRimM = 0.015, kHandleBottomAboveBaseM = 0.020;

/// A triangle mesh of a closed cylinder along z, centred.
collision::TriangleMesh CylinderMesh(double radius_m, double height_m, int segments = 48);

/// The handle of a mug of this radius and height in the mug's frame (origin at the body's
/// centre, z up, the handle along +x): three closed boxes (top bar, outer bar, bottom bar),
/// the bars 4 mm into the wall.
collision::TriangleMesh HandleMesh(double radius_m, double height_m);

/// Centre of the handle's outer vertical bar (the one the fingers close on) in the mug's frame:
/// x = radius + kHandleReachM - kHandleBarM / 2 (the bar's axis), y = 0, z the bar's
/// mid-height (midway between the top bar's top and the bottom bar's bottom). The bar's axis
/// is the mug frame's z.
Eigen::Vector3d HandleOuterBarCenter(double radius_m, double height_m);

}  // namespace shelly::perception
