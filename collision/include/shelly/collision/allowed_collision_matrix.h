// Allowed collision matrix: link pairs that are never checked, each with the reason why.
// File format (meshes/shelly/shelly.acm), one pair a line, '#' starts a comment:
//   LINK_A LINK_B REASON
// REASON is one of: adjacent (joined by a joint, perhaps through frame-only links), never
// (no collision in any of the sampled configurations), always (in collision in every sample),
// user (added by hand).
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "shelly/ik/robot_model.h"

namespace shelly::collision {

enum class AllowedReason { kAdjacent, kNever, kAlways, kUser };
const char* ToString(AllowedReason reason);

struct AcmEntry {
  std::string link_a, link_b;  ///< link_a < link_b (lexicographic)
  AllowedReason reason = AllowedReason::kUser;
};

class AllowedCollisionMatrix {
 public:
  /// Allows the pair (order does not matter); replaces the reason of an existing entry.
  void Allow(const std::string& link_a, const std::string& link_b, AllowedReason reason);
  bool IsAllowed(const std::string& link_a, const std::string& link_b) const;
  std::optional<AllowedReason> Reason(const std::string& link_a, const std::string& link_b) const;
  const std::vector<AcmEntry>& entries() const { return entries_; }

  /// Writes the file format above; `header` lines are written as comments first.
  /// @throws CollisionError naming the file if it cannot be written.
  void Save(const std::string& path, const std::vector<std::string>& header = {}) const;
  /// Reads the file format above. With a model, every link name is checked against it.
  /// @throws CollisionError "FILE:LINE: field 'F' ..." for a malformed line, an unknown reason
  ///         or link, or a missing file.
  static AllowedCollisionMatrix Load(const std::string& path,
                                     const ik::RobotModel* model = nullptr);

 private:
  std::vector<AcmEntry> entries_;  // sorted by (link_a, link_b)
};

}  // namespace shelly::collision
