// Test helper: the project's shipped robot files.
#pragma once

#include <string>

namespace shelly::test {

/// The allowed collision matrix shipped beside SHELLY_URDF (its .urdf replaced by .acm).
inline std::string ShippedAcmPath() {
  const std::string urdf = SHELLY_URDF;
  return urdf.substr(0, urdf.rfind(".urdf")) + ".acm";
}

}  // namespace shelly::test
