// Allowed collision matrix: link pairs that are never checked, each with the reason why.
// File format (meshes/shelly/shelly.acm), one pair a line, '#' starts a comment:
//   LINK_A LINK_B REASON [# NOTE]
// REASON is one of: adjacent (joined by a joint, perhaps through frame-only links), never
// (no collision in any of the sampled configurations), always (in collision in every sample),
// user (checked by hand; NOTE says why it is safe). A generated file also holds the settings
// it was generated with, read back by Load:
//   # generator: samples N seed S margin M
// so that GenerateAcm(settings(), previous) reproduces it, user pairs and notes included.
#pragma once

#include <cstdint>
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
  std::string note;  ///< the line's trailing comment (why a user pair is safe); may be empty
};

/// GenerateAcm's settings (collision_checker.h): configurations sampled, their seed, and the
/// margin below which a pair is not "never".
struct AcmSettings {
  int samples = 100000;
  std::uint64_t seed = 1;
  double never_margin_m = 0.02;
};

class AllowedCollisionMatrix {
 public:
  /// Allows the pair (order does not matter); replaces the reason and note of an existing
  /// entry. @throws CollisionError if the note holds a line break.
  void Allow(const std::string& link_a, const std::string& link_b, AllowedReason reason,
             const std::string& note = "");
  bool IsAllowed(const std::string& link_a, const std::string& link_b) const;
  std::optional<AllowedReason> Reason(const std::string& link_a, const std::string& link_b) const;
  const std::vector<AcmEntry>& entries() const { return entries_; }
  /// The settings of the generation that produced the matrix, if it was generated.
  const std::optional<AcmSettings>& settings() const { return settings_; }
  void set_settings(const std::optional<AcmSettings>& settings) { settings_ = settings; }

  /// Writes the file format above: `header` lines as comments, then (for a generated matrix)
  /// what each reason means and the generator line, then the entries. The text depends on
  /// nothing else: the same matrix and header give the same bytes.
  /// @throws CollisionError naming the file if it cannot be written.
  void Save(const std::string& path, const std::vector<std::string>& header = {}) const;
  /// The text Save writes.
  std::string ToText(const std::vector<std::string>& header = {}) const;
  /// Reads the file format above. With a model, every link name is checked against it.
  /// @throws CollisionError "FILE:LINE: field 'F' ..." for a malformed line or generator line,
  ///         an unknown reason or link, or a missing file; "ACM file 'PATH' is not a regular
  ///         file" for a directory, a device or a FIFO (never read as an empty matrix).
  static AllowedCollisionMatrix Load(const std::string& path,
                                     const ik::RobotModel* model = nullptr);

 private:
  std::vector<AcmEntry> entries_;  // sorted by (link_a, link_b)
  std::optional<AcmSettings> settings_;
};

}  // namespace shelly::collision
