#include "cli_common.h"

#include <console_bridge/console.h>
#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <new>
#include <opencv2/core/utils/logger.hpp>
#include <sstream>

#include "shelly/collision/geometry.h"
#include "shelly/executor/sim_world.h"
#include "shelly/executor/simulated_shelly.h"
#include "shelly/perception/camera.h"

namespace shelly::cli {
namespace fs = std::filesystem;

namespace {

// Keeps urdfdom's messages (console_bridge) instead of printing them in colour; an error
// about the URDF then quotes them in our own message.
class KeepLibraryMessages : public console_bridge::OutputHandler {
 public:
  void log(const std::string& text, console_bridge::LogLevel level, const char* /*filename*/,
           int /*line*/) override {
    if (level >= console_bridge::CONSOLE_BRIDGE_LOG_ERROR && messages_.size() < 8) {
      messages_.push_back(text);
    }
  }
  const std::vector<std::string>& messages() const { return messages_; }

 private:
  std::vector<std::string> messages_;
};

KeepLibraryMessages& LibraryMessages() {
  static KeepLibraryMessages handler;
  return handler;
}

}  // namespace

int ReportException(const std::exception& e) {
  if (dynamic_cast<const std::bad_alloc*>(&e) != nullptr) {
    // No allocation on this path.
    std::fputs("shelly: out of memory\n", stderr);
    return kExitInternal;
  }
  if (dynamic_cast<const UsageError*>(&e) != nullptr) {
    std::cerr << "shelly: " << e.what() << "\n(see 'shelly help' or 'shelly COMMAND --help')\n";
    return kExitUsage;
  }
  if (dynamic_cast<const InputError*>(&e) != nullptr ||
      dynamic_cast<const ik::ModelError*>(&e) != nullptr ||
      dynamic_cast<const collision::CollisionError*>(&e) != nullptr ||
      dynamic_cast<const perception::PerceptionError*>(&e) != nullptr) {
    std::string what = e.what();
    const auto& urdfdom = LibraryMessages().messages();
    if (dynamic_cast<const ik::ModelError*>(&e) != nullptr && !urdfdom.empty()) {
      // shelly_ik says urdfdom printed its reason; it is kept (not printed) and quoted here.
      const std::string above = " (urdfdom's message is printed above)";
      if (const auto at = what.find(above); at != std::string::npos) what.erase(at, above.size());
      for (const auto& m : urdfdom) what += "\n  urdfdom: " + m;
    }
    std::cerr << "shelly: " << what << "\n";
    return kExitInput;
  }
  std::cerr << "shelly: internal error: " << e.what() << "\n";
  return kExitInternal;
}

namespace {

std::string Format(double v) {
  std::ostringstream o;
  o << v;
  return o.str();
}

}  // namespace

double ParseDouble(const std::string& text, const std::string& flag) {
  char* end = nullptr;
  const double v = std::strtod(text.c_str(), &end);
  // strtod also reads hexadecimal ("0x10" = 16) and "nan(...)": a flag takes decimals only.
  const bool hex = text.find_first_of("xX") != std::string::npos;
  if (text.empty() || end != text.c_str() + text.size() || hex ||
      std::isspace(static_cast<unsigned char>(text[0]))) {
    throw UsageError(flag + ": '" + text + "' is not a number");
  }
  // Overflow gives +-HUGE_VAL (infinite); underflow a harmless value near zero.
  if (!std::isfinite(v)) throw UsageError(flag + ": '" + text + "' is not a finite number");
  return v;
}

double ParseInRange(const std::string& text, const std::string& flag, double lo, double hi,
                    const std::string& unit) {
  const double v = ParseDouble(text, flag);
  if (v < lo || v > hi) {
    throw UsageError(flag + ": " + text + " is outside [" + Format(lo) + ", " + Format(hi) + "]" +
                     (unit.empty() ? "" : " " + unit));
  }
  return v;
}

double ParseDuration(const std::string& text, const std::string& flag, double max_s) {
  const double v = ParseDouble(text, flag);
  if (!(v > 0.0) || v > max_s) {
    throw UsageError(flag + ": " + text + " s is not a duration in (0, " + Format(max_s) + "] s");
  }
  return v;
}

long long ParseInteger(const std::string& text, const std::string& flag, long long lo,
                       long long hi) {
  const size_t digits_from = (!text.empty() && text[0] == '-') ? 1 : 0;
  if (text.size() == digits_from ||
      !std::all_of(text.begin() + static_cast<long>(digits_from), text.end(),
                   [](char c) { return c >= '0' && c <= '9'; })) {
    throw UsageError(flag + ": '" + text + "' is not an integer");
  }
  errno = 0;
  const long long v = std::strtoll(text.c_str(), nullptr, 10);
  if (errno == ERANGE || v < lo || v > hi) {
    throw UsageError(flag + ": " + text + " is outside [" + std::to_string(lo) + ", " +
                     std::to_string(hi) + "]");
  }
  return v;
}

std::uint64_t ParseSeed(const std::string& text, const std::string& flag) {
  if (text.empty() ||
      !std::all_of(text.begin(), text.end(), [](char c) { return c >= '0' && c <= '9'; })) {
    throw UsageError(flag + ": '" + text + "' is not a non-negative integer");
  }
  errno = 0;
  const unsigned long long v = std::strtoull(text.c_str(), nullptr, 10);
  if (errno == ERANGE) {
    throw UsageError(flag + ": " + text + " is outside [0, " +
                     std::to_string(std::numeric_limits<std::uint64_t>::max()) + "]");
  }
  return static_cast<std::uint64_t>(v);
}

Eigen::Vector3d ParsePoint(const std::vector<std::string>& values, const std::string& flag) {
  if (values.size() != 3) {
    throw UsageError(flag + " needs 3 values, got " + std::to_string(values.size()));
  }
  Eigen::Vector3d p;
  for (int i = 0; i < 3; ++i) {
    p[i] = ParseInRange(values[static_cast<size_t>(i)], flag + "[" + std::to_string(i) + "]",
                        -kMaxCoordinate, kMaxCoordinate, "");
  }
  return p;
}

Eigen::Vector3d ParseDirection(const std::vector<std::string>& values, const std::string& flag) {
  const Eigen::Vector3d d = ParsePoint(values, flag);
  if (d.norm() < 1e-9) throw UsageError(flag + ": the direction is zero (norm < 1e-9)");
  return d;
}

void AddChainFlags(CLI::App* app, ChainFlags* flags) {
  app->add_option("--chain", flags->chain,
                  "right_arm (default), left_arm or head: base_link to the hand's grab point or "
                  "to the head camera's optical frame")
      ->type_name("NAME");
  app->add_option("--root", flags->root, "root link of a custom chain (with --tip)")
      ->type_name("LINK");
  app->add_option("--tip", flags->tip, "tip link of a custom chain (with --root)")
      ->type_name("LINK");
}

ik::KinematicChain MakeChain(const ik::RobotModel& model, const ChainFlags& flags) {
  if (!flags.root.empty() || !flags.tip.empty()) {
    if (flags.root.empty() || flags.tip.empty() || !flags.chain.empty()) {
      throw UsageError("give --root and --tip together, or --chain");
    }
    return ik::KinematicChain(model, flags.root, flags.tip);
  }
  const std::string name = flags.chain.empty() ? "right_arm" : flags.chain;
  static const std::map<std::string, std::string> tips = {{"right_arm", "grabPositionHandR"},
                                                          {"left_arm", "grabPositionHandL"},
                                                          {"head", "rgbd_optical_frame"}};
  const auto it = tips.find(name);
  if (it == tips.end()) {
    throw UsageError("--chain '" + name + "' is not one of right_arm, left_arm, head");
  }
  return ik::KinematicChain(model, "base_link", it->second);
}

Eigen::VectorXd ParseConfiguration(const ik::KinematicChain& chain, const std::string& spec,
                                   const std::string& flag, bool check_limits) {
  Eigen::VectorXd q;
  if (spec == "home") {
    q = chain.home();
  } else if (spec == "mid") {
    q = chain.mid_limits();
  } else {
    std::vector<double> values;
    std::stringstream ss(spec);
    std::string item;
    while (std::getline(ss, item, ',')) {
      values.push_back(ParseDouble(item, flag + "[" + std::to_string(values.size()) + "]"));
    }
    if (!spec.empty() && spec.back() == ',') {
      ParseDouble("", flag + "[" + std::to_string(values.size()) + "]");  // throws: empty value
    }
    if (static_cast<int>(values.size()) != chain.num_joints()) {
      throw UsageError(flag + " has " + std::to_string(values.size()) + " values; the chain " +
                       chain.root_link() + " -> " + chain.tip_link() + " has " +
                       std::to_string(chain.num_joints()) + " joints (or use home, mid)");
    }
    q = Eigen::Map<Eigen::VectorXd>(values.data(), static_cast<long>(values.size()));
  }
  if (check_limits) {
    for (int i = 0; i < q.size(); ++i) {
      const double lo = chain.lower_limits()[i], hi = chain.upper_limits()[i];
      if (q[i] < lo || q[i] > hi) {
        throw InputError(flag + "[" + std::to_string(i) + "] (" + chain.joint_names()[i] +
                         ") = " + Format(q[i]) + " rad is outside its limits [" + Format(lo) +
                         ", " + Format(hi) + "] rad");
      }
    }
  }
  return q;
}

void AddUrdfFlag(CLI::App* app, std::string* urdf) {
  app->add_option("--urdf", *urdf,
                  "robot description (default: $SHELLY_URDF, else the robot shipped with the "
                  "binary: ../share/shelly/shelly.urdf or the source tree's "
                  "meshes/shelly/shelly.urdf)")
      ->type_name("PATH");
}

std::string FindShippedFile(const std::string& installed_name, const std::string& source_path,
                            const std::string& what, const std::string& instead) {
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (ec) throw InputError("cannot locate the shelly binary (/proc/self/exe); " + instead);
  const fs::path dir = exe.parent_path();
  const fs::path candidates[] = {dir / ".." / "share" / "shelly" / installed_name,
                                 dir / ".." / ".." / source_path};
  std::string tried;
  for (const auto& c : candidates) {
    if (fs::is_regular_file(c, ec)) return c.lexically_normal().string();
    tried += (tried.empty() ? "" : ", ") + c.lexically_normal().string();
  }
  throw InputError("no " + what + " found next to " + exe.string() + " (tried " + tried + "); " +
                   instead);
}

std::string ResolveUrdf(const std::string& flag_value) {
  if (!flag_value.empty()) return flag_value;
  if (const char* env = std::getenv("SHELLY_URDF"); env != nullptr && *env != '\0') return env;
  return FindShippedFile("shelly.urdf", "meshes/shelly/shelly.urdf", "robot description",
                         "give --urdf PATH or set SHELLY_URDF");
}

std::string AcmPathFor(const std::string& urdf) {
  const auto dot = urdf.rfind(".urdf");
  return (dot == std::string::npos ? urdf : urdf.substr(0, dot)) + ".acm";
}

void CheckSimulatedRobot(const std::string& path, const std::map<std::string, double>& backlash_rad,
                         const std::string& where) {
  ik::RobotModel robot = [&] {
    try {
      return ik::RobotModel::FromUrdfFile(path);
    } catch (const ik::ModelError& e) {
      throw ik::ModelError(where + e.what());
    }
  }();
  // Every collision mesh read as the run reads it (RobotGeometry::Load): a missing, empty or
  // truncated mesh names the task's line too.
  for (int li = 0; li < robot.num_links(); ++li) {
    const ik::Link& link = robot.link(li);
    for (const ik::MeshRef& ref : link.collision_meshes) {
      try {
        collision::LoadMesh(ref.path, ref.scale);
      } catch (const collision::CollisionError& e) {
        throw InputError(where + "link '" + link.name + "' of '" + path + "': " + e.what());
      }
    }
  }
  // The links the simulated world reads (its camera, the hand's tags and plates): a URDF
  // without one was an internal error from SimWorld after the run had started.
  const executor::SimWorldOptions world_options;
  std::vector<std::string> links = {world_options.camera_link, world_options.tag_plate_link,
                                    world_options.tag_frame_link};
  for (const perception::TagPlate& t : world_options.more_tags) {
    links.push_back(t.plate_link);
    links.push_back(t.frame_link);
  }
  std::string missing;
  for (const std::string& link : links) {
    if (missing.empty() && !robot.has_link(link)) missing = link;
  }
  try {
    executor::SimulatedShellyOptions o;
    o.backlash_rad = backlash_rad;
    const executor::SimulatedShelly arm(std::move(robot), o);
  } catch (const executor::BackendError& e) {
    throw InputError(where + "'" + path +
                     "' is not a robot the simulated Shelly can drive: " + e.what());
  }
  if (!missing.empty()) {  // (after the motors: a robot with neither names its motors first)
    throw InputError(where + "'" + path + "' is not a robot the simulated Shelly can drive: " +
                     "it has no link '" + missing + "' (the simulated world's camera and tags)");
  }
}

void CheckEndFrameSigma(const std::string& urdf_path, double sigma_t_m, double sigma_r_rad,
                        const std::string& where) {
  executor::PerturbationOptions p;
  p.sigma_t_m = sigma_t_m;
  p.sigma_r_rad = sigma_r_rad;
  p.sigma_at = executor::SigmaReading::kEndFrames;
  try {
    std::ifstream in(urdf_path);
    std::stringstream text;
    text << in.rdbuf();
    executor::SolveEndFrameSigma(text.str(), p, urdf_path);
  } catch (const executor::BackendError& e) {
    throw InputError(where + e.what());
  }
}

void CheckWritableFile(const std::string& path, const std::string& flag) {
  if (path.empty()) throw UsageError(flag + ": empty path");
  std::error_code ec;
  const fs::path p(path);
  if (fs::is_directory(p, ec)) throw InputError(flag + ": '" + path + "' is a folder");
  const fs::path parent = p.has_parent_path() ? p.parent_path() : fs::path(".");
  if (!fs::is_directory(parent, ec)) {
    throw InputError(flag + ": cannot write '" + path + "': folder '" + parent.string() +
                     "' does not exist");
  }
  const bool exists = fs::exists(p, ec);
  if (access((exists ? p : parent).c_str(), W_OK) != 0) {
    throw InputError(flag + ": cannot write '" + path +
                     "': " + (exists ? "the file" : "folder '" + parent.string() + "'") +
                     " is not writable");
  }
}

void CheckWritablePng(const std::string& path, const std::string& flag) {
  CheckWritableFile(path, flag);
  std::string ext = fs::path(path).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  if (ext != ".png") throw UsageError(flag + ": '" + path + "' does not end in .png");
  std::error_code ec;
  if (fs::exists(path, ec)) {
    if (!fs::is_regular_file(path, ec)) {
      throw InputError(flag + ": '" + path + "' is not a regular file");
    }
    return;
  }
  // Not there yet: create it now (and remove it again), so that a folder that refuses new
  // files is found before the work, not after it.
  {
    std::ofstream probe(path, std::ios::binary);
    if (!probe) throw InputError(flag + ": cannot create '" + path + "'");
  }
  fs::remove(path, ec);
}

void WriteTextFile(const std::string& path, const std::string& text) {
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  f << text;
  f.close();
  if (!f) throw InputError("cannot write '" + path + "'");
}

nlohmann::json Number(double value) {
  return std::isfinite(value) ? nlohmann::json(value) : nlohmann::json(nullptr);
}

nlohmann::json Array(const Eigen::VectorXd& v) {
  nlohmann::json a = nlohmann::json::array();
  for (int i = 0; i < v.size(); ++i) a.push_back(Number(v[i]));
  return a;
}

void PrintJson(const nlohmann::json& j) { std::cout << j.dump() << "\n"; }

std::string Join(const Eigen::VectorXd& v, int precision) {
  std::ostringstream o;
  o.precision(precision);
  o << std::fixed;
  for (int i = 0; i < v.size(); ++i) o << (i ? ", " : "") << v[i];
  return o.str();
}

Eigen::Matrix3d RpyToMatrix(const Eigen::Vector3d& rpy) {
  return (Eigen::AngleAxisd(rpy[2], Eigen::Vector3d::UnitZ()) *
          Eigen::AngleAxisd(rpy[1], Eigen::Vector3d::UnitY()) *
          Eigen::AngleAxisd(rpy[0], Eigen::Vector3d::UnitX()))
      .toRotationMatrix();
}

Eigen::Vector3d MatrixToRpy(const Eigen::Matrix3d& R) {
  const double pitch = std::asin(std::max(-1.0, std::min(1.0, -R(2, 0))));
  if (std::abs(std::cos(pitch)) < 1e-9) {
    return Eigen::Vector3d(std::atan2(-R(1, 2), R(1, 1)), pitch, 0.0);
  }
  return Eigen::Vector3d(std::atan2(R(2, 1), R(2, 2)), pitch, std::atan2(R(1, 0), R(0, 0)));
}

void ShowProgress(const std::string& label, int done, int total) {
  static const bool tty = isatty(STDERR_FILENO);
  if (!tty || total <= 0) return;
  std::fprintf(stderr, "\r  %s %6d / %d (%3d %%)", label.c_str(), done, total,
               static_cast<int>(100LL * done / total));
  if (done == total) std::fprintf(stderr, "\n");
  std::fflush(stderr);
}

void SilenceLibraries() {
  console_bridge::useOutputHandler(&LibraryMessages());
  console_bridge::setLogLevel(console_bridge::CONSOLE_BRIDGE_LOG_ERROR);
  cv::utils::logging::setLogLevel(cv::utils::logging::LOG_LEVEL_SILENT);
}

void RunQuietly(const std::function<void()>& f) {
  std::fflush(stdout);
  std::fflush(stderr);
  std::cout.flush();
  const int null_fd = open("/dev/null", O_WRONLY);
  const int saved_out = dup(STDOUT_FILENO), saved_err = dup(STDERR_FILENO);
  const bool redirect = null_fd >= 0 && saved_out >= 0 && saved_err >= 0;
  if (redirect) {
    dup2(null_fd, STDOUT_FILENO);
    dup2(null_fd, STDERR_FILENO);
  }
  auto restore = [&] {
    std::fflush(stdout);
    std::fflush(stderr);
    std::cout.flush();
    std::cerr.flush();
    if (redirect) {
      dup2(saved_out, STDOUT_FILENO);
      dup2(saved_err, STDERR_FILENO);
    }
    for (int fd : {null_fd, saved_out, saved_err}) {
      if (fd >= 0) close(fd);
    }
  };
  try {
    f();
  } catch (...) {
    restore();
    throw;
  }
  restore();
}

}  // namespace shelly::cli
