#include "shelly/collision/allowed_collision_matrix.h"

#include <algorithm>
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
                                   AllowedReason reason) {
  const auto key = Ordered(link_a, link_b);
  auto it = std::lower_bound(entries_.begin(), entries_.end(), key, Less);
  if (it != entries_.end() && it->link_a == key.first && it->link_b == key.second) {
    it->reason = reason;
    return;
  }
  entries_.insert(it, AcmEntry{key.first, key.second, reason});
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

void AllowedCollisionMatrix::Save(const std::string& path,
                                  const std::vector<std::string>& header) const {
  std::ofstream out(path);
  if (!out) throw CollisionError("cannot write ACM file '" + path + "'");
  for (const auto& h : header) out << "# " << h << "\n";
  out << "# LINK_A LINK_B REASON (adjacent | never | always | user)\n";
  for (const auto& e : entries_)
    out << e.link_a << " " << e.link_b << " " << ToString(e.reason) << "\n";
  if (!out) throw CollisionError("error writing ACM file '" + path + "'");
}

AllowedCollisionMatrix AllowedCollisionMatrix::Load(const std::string& path,
                                                    const ik::RobotModel* model) {
  std::ifstream in(path);
  if (!in) throw CollisionError("cannot open ACM file '" + path + "'");
  AllowedCollisionMatrix acm;
  std::string line;
  int number = 0;
  while (std::getline(in, line)) {
    ++number;
    const auto hash = line.find('#');
    if (hash != std::string::npos) line.resize(hash);
    std::istringstream ss(line);
    std::vector<std::string> fields;
    for (std::string f; ss >> f;) fields.push_back(f);
    if (fields.empty()) continue;
    const std::string where = path + ":" + std::to_string(number) + ": ";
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
    acm.Allow(fields[0], fields[1], reason);
  }
  return acm;
}

}  // namespace shelly::collision
