// Helpers of the viewer tests: a test trajectory from FK-valid configurations, the page's
// embedded JSON and base64, and files.
#pragma once

#include <gtest/gtest.h>

#include <Eigen/Core>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "shelly/ik/kinematic_chain.h"
#include "shelly/ik/robot_model.h"
#include "shelly/viewer/viewer.h"

namespace shelly::viewer::test {

inline const std::vector<std::string>& RightArmJoints() {
  static const std::vector<std::string> names = {"rightShoulder1", "rightShoulder2",
                                                 "rightShoulder3", "rightElbow",
                                                 "rightForeArm",   "rightWrist1",
                                                 "rightWrist2"};
  return names;
}

/// The right arm's configuration a fraction `a` of the way from its lower to its upper limits
/// (every other joint at home).
inline Eigen::VectorXd ArmAt(const ik::RobotModel& model, double a) {
  Eigen::VectorXd q = model.home_configuration();
  for (const std::string& name : RightArmJoints()) {
    const ik::Joint& j = model.joint(model.joint_index(name));
    q[j.q_index] = j.lower + a * (j.upper - j.lower);
  }
  return q;
}

/// Home with the right arm's joints (RightArmJoints() order) at `arm`, radians.
inline Eigen::VectorXd ArmConfig(const ik::RobotModel& model, const std::vector<double>& arm) {
  Eigen::VectorXd q = model.home_configuration();
  for (std::size_t i = 0; i < arm.size(); ++i) {
    q[model.joint(model.joint_index(RightArmJoints()[i])).q_index] = arm[i];
  }
  return q;
}

/// Home to `q_end`, linear in joint space, `samples` samples over `duration_s`.
inline Trajectory Linear(const ik::RobotModel& model, const Eigen::VectorXd& q_end,
                         double duration_s, int samples) {
  Trajectory tr;
  const Eigen::VectorXd q0 = model.home_configuration();
  for (int i = 0; i < samples; ++i) {
    const double a = static_cast<double>(i) / (samples - 1);
    tr.t_s.push_back(a * duration_s);
    tr.q.push_back(q0 + a * (q_end - q0));  // joints that do not move stay exact
  }
  return tr;
}

inline std::string TempPath(const std::string& name) { return ::testing::TempDir() + name; }

inline void WriteText(const std::string& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary);
  out << text;
}

inline std::string ReadText(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

/// A world robot's URDF: the model's (SHELLY_URDF) with its mesh paths made absolute and the
/// right arm's first joint origin moved by `dx_m` along its parent's x (every arm link moves
/// with it), written to `path`.
inline std::string ShiftedArmUrdf(const std::string& path, double dx_m) {
  std::string text = ReadText(SHELLY_URDF);
  const std::string dir = std::string(SHELLY_URDF).substr(0, std::string(SHELLY_URDF).find_last_of('/') + 1);
  for (std::size_t at = 0; (at = text.find("filename=\"", at)) != std::string::npos;) {
    at += 10;
    text.insert(at, dir);
  }
  const std::string joint = "<joint name=\"rightShoulder1\"";
  const auto j = text.find(joint);
  const auto o = text.find("<origin xyz=\"", j) + 13;
  const auto space = text.find(' ', o);
  const double x = std::stod(text.substr(o, space - o));
  std::ostringstream nx;
  nx.precision(17);
  nx << x + dx_m;
  text.replace(o, space - o, nx.str());
  WriteText(path, text);
  return path;
}

/// The JSON the page embeds (between its data script's tags), "<\/" read back as "</".
inline nlohmann::json PageData(const std::string& page) {
  const std::string open = "<script id=\"data\" type=\"application/json\">";
  const auto b = page.find(open);
  if (b == std::string::npos) throw std::runtime_error("no data script in the page");
  const auto e = page.find("</script>", b);
  return nlohmann::json::parse(page.substr(b + open.size(), e - b - open.size()));
}

inline std::vector<std::uint8_t> DecodeBase64(const std::string& s) {
  auto value = [](char c) -> int {
    if (c >= 'A' && c <= 'Z') return c - 'A';
    if (c >= 'a' && c <= 'z') return c - 'a' + 26;
    if (c >= '0' && c <= '9') return c - '0' + 52;
    if (c == '+') return 62;
    if (c == '/') return 63;
    return -1;
  };
  std::vector<std::uint8_t> out;
  std::uint32_t acc = 0;
  int bits = 0;
  for (char c : s) {
    if (c == '=') break;
    const int v = value(c);
    if (v < 0) throw std::runtime_error("not base64");
    acc = (acc << 6) | static_cast<std::uint32_t>(v);
    bits += 6;
    if (bits >= 8) {
      bits -= 8;
      out.push_back(static_cast<std::uint8_t>((acc >> bits) & 0xff));
    }
  }
  return out;
}

template <typename T>
std::vector<T> DecodeArray(const std::string& s) {
  const std::vector<std::uint8_t> bytes = DecodeBase64(s);
  std::vector<T> out(bytes.size() / sizeof(T));
  std::memcpy(out.data(), bytes.data(), out.size() * sizeof(T));
  return out;
}

}  // namespace shelly::viewer::test
