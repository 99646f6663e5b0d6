#include "shelly/collision/allowed_collision_matrix.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "shelly/collision/geometry.h"

namespace shelly::collision {
namespace {

std::pair<std::string, std::string> Ordered(const std::string& a, const std::string& b) {
  return a < b ? std::make_pair(a, b) : std::make_pair(b, a);
}

bool Less(const AcmEntry& e, const std::pair<std::string, std::string>& key) {
  return std::tie(e.link_a, e.link_b) < std::tie(key.first, key.second);
}

constexpr const char* kGeneratorPrefix = "# generator:";

// The shortest text that reads back as the same double.
std::string Shortest(double v) {
  char buf[64];
  const auto r = std::to_chars(buf, buf + sizeof(buf), v);
  return std::string(buf, r.ptr);
}

std::string Trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t\r");
  if (b == std::string::npos) return "";
  return s.substr(b, s.find_last_not_of(" \t\r") - b + 1);
}

// "# generator: samples N seed S margin M" -> settings; `where` is "FILE:LINE: ".
AcmSettings ParseGenerator(const std::string& line, const std::string& where) {
  std::istringstream ss(line.substr(std::string(kGeneratorPrefix).size()));
  std::vector<std::string> f;
  for (std::string t; ss >> t;) f.push_back(t);
  if (f.size() != 6 || f[0] != "samples" || f[2] != "seed" || f[4] != "margin") {
    throw CollisionError(where + "expected '" + kGeneratorPrefix + " samples N seed S margin M'");
  }
  auto number = [&](const std::string& text, const char* field, auto* value) {
    const auto r = std::from_chars(text.data(), text.data() + text.size(), *value);
    if (r.ec != std::errc() || r.ptr != text.data() + text.size()) {
      throw CollisionError(where + "field '" + field + "': '" + text + "' is not a number");
    }
  };
  AcmSettings settings;
  number(f[1], "samples", &settings.samples);
  number(f[3], "seed", &settings.seed);
  number(f[5], "margin", &settings.never_margin_m);
  if (settings.samples < 1) throw CollisionError(where + "field 'samples': must be >= 1");
  if (!(settings.never_margin_m >= 0) || !std::isfinite(settings.never_margin_m)) {
    throw CollisionError(where + "field 'margin': must be finite and >= 0 (metres)");
  }
  return settings;
}

}  // namespace

const char* ToString(AllowedReason reason) {
  switch (reason) {
    case AllowedReason::kAdjacent:
      return "adjacent";
    case AllowedReason::kNever:
      return "never";
    case AllowedReason::kAlways:
      return "always";
    case AllowedReason::kUser:
      return "user";
  }
  return "unknown";
}

void AllowedCollisionMatrix::Allow(const std::string& link_a, const std::string& link_b,
                                   AllowedReason reason, const std::string& note) {
  if (note.find_first_of("\r\n") != std::string::npos) {
    throw CollisionError("ACM pair " + link_a + " " + link_b + ": field 'note' holds a line break");
  }
  const auto key = Ordered(link_a, link_b);
  auto it = std::lower_bound(entries_.begin(), entries_.end(), key, Less);
  if (it != entries_.end() && it->link_a == key.first && it->link_b == key.second) {
    it->reason = reason;
    it->note = Trim(note);
    return;
  }
  entries_.insert(it, AcmEntry{key.first, key.second, reason, Trim(note)});
}

std::optional<AllowedReason> AllowedCollisionMatrix::Reason(const std::string& link_a,
                                                            const std::string& link_b) const {
  const auto key = Ordered(link_a, link_b);
  auto it = std::lower_bound(entries_.begin(), entries_.end(), key, Less);
  if (it != entries_.end() && it->link_a == key.first && it->link_b == key.second)
    return it->reason;
  return std::nullopt;
}

bool AllowedCollisionMatrix::IsAllowed(const std::string& link_a, const std::string& link_b) const {
  return Reason(link_a, link_b).has_value();
}

std::string AllowedCollisionMatrix::ToText(const std::vector<std::string>& header) const {
  std::ostringstream out;
  for (const auto& h : header) out << "# " << h << "\n";
  if (settings_) {
    const std::string margin = Shortest(settings_->never_margin_m);
    out << "# adjacent: a link and its nearest ancestor with geometry; never: never within "
        << margin << " m\n# in any of the " << settings_->samples
        << " sampled configurations; always: in collision in every sample;\n"
        << "# user: checked by hand (why, after '#'), kept when the matrix is regenerated.\n"
        << kGeneratorPrefix << " samples " << settings_->samples << " seed " << settings_->seed
        << " margin " << margin << "\n";
  }
  out << "# LINK_A LINK_B REASON (adjacent | never | always | user) [# NOTE]\n";
  for (const auto& e : entries_) {
    out << e.link_a << " " << e.link_b << " " << ToString(e.reason);
    if (!e.note.empty()) out << "  # " << e.note;
    out << "\n";
  }
  return out.str();
}

void AllowedCollisionMatrix::Save(const std::string& path,
                                  const std::vector<std::string>& header) const {
  std::ofstream out(path);
  if (!out) throw CollisionError("cannot write ACM file '" + path + "'");
  out << ToText(header);
  if (!out) throw CollisionError("error writing ACM file '" + path + "'");
}

AllowedCollisionMatrix AllowedCollisionMatrix::Load(const std::string& path,
                                                    const ik::RobotModel* model) {
  // A directory would read as an empty ACM (every pair checked), /dev/zero or a FIFO forever.
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) throw CollisionError("cannot open ACM file '" + path + "'");
  if (!std::filesystem::is_regular_file(path, ec)) {
    throw CollisionError("ACM file '" + path + "' is not a regular file");
  }
  std::ifstream in(path);
  if (!in) throw CollisionError("cannot open ACM file '" + path + "'");
  AllowedCollisionMatrix acm;
  std::string line;
  int number = 0;
  while (std::getline(in, line)) {
    ++number;
    const std::string where = path + ":" + std::to_string(number) + ": ";
    if (line.rfind(kGeneratorPrefix, 0) == 0) {
      if (acm.settings_) throw CollisionError(where + "a second generator line");
      acm.settings_ = ParseGenerator(line, where);
      continue;
    }
    std::string note;
    const auto hash = line.find('#');
    if (hash != std::string::npos) {
      note = line.substr(hash + 1);
      line.resize(hash);
    }
    std::istringstream ss(line);
    std::vector<std::string> fields;
    for (std::string f; ss >> f;) fields.push_back(f);
    if (fields.empty()) continue;
    if (fields.size() != 3) {
      throw CollisionError(where + "expected 'LINK_A LINK_B REASON', got " +
                           std::to_string(fields.size()) + " fields");
    }
    AllowedReason reason;
    if (fields[2] == "adjacent") {
      reason = AllowedReason::kAdjacent;
    } else if (fields[2] == "never") {
      reason = AllowedReason::kNever;
    } else if (fields[2] == "always") {
      reason = AllowedReason::kAlways;
    } else if (fields[2] == "user") {
      reason = AllowedReason::kUser;
    } else {
      throw CollisionError(where + "field 'reason': '" + fields[2] +
                           "' is not adjacent, never, always or user");
    }
    if (model) {
      for (int k = 0; k < 2; ++k) {
        if (!model->has_link(fields[k])) {
          throw CollisionError(where + "field '" + (k ? "link_b" : "link_a") + "': unknown link '" +
                               fields[k] + "'");
        }
      }
    }
    if (fields[0] == fields[1])
      throw CollisionError(where + "field 'link_b': a link is not paired with itself");
    acm.Allow(fields[0], fields[1], reason, note);
  }
  return acm;
}

}  // namespace shelly::collision
