#include "shelly/executor/task_file.h"

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>

#include "shelly/common/control_byte.h"
#include "shelly/executor/simulated_shelly.h"

namespace shelly::executor {
namespace {

constexpr double kPi = 3.14159265358979323846;

std::string Where(const std::string& file, int line) {
  return file + ":" + std::to_string(line);
}

// Bytes >= 0x80 of what the message echoes from the file (a keyword, a field, a name) as \xHH:
// the file's text reaches the user's terminal, where such bytes may be C1 control codes or
// broken UTF-8 (control bytes below 0x20 are refused before anything is echoed).
std::string Printable(const std::string& text) {
  std::string out;
  for (const char ch : text) {
    const unsigned char c = static_cast<unsigned char>(ch);
    if (c < 0x80) {
      out += ch;
    } else {
      char hex[8];
      std::snprintf(hex, sizeof hex, "\\x%02X", c);
      out += hex;
    }
  }
  return out;
}

std::string Message(const std::string& file, int line, const std::string& field,
                    const std::string& problem) {
  return Where(file, line) + ": " + Printable(field) + ": " + Printable(problem);
}

// The fields of one line after the comment is cut.
std::vector<std::string> Split(const std::string& line) {
  std::vector<std::string> fields;
  std::istringstream in(line.substr(0, line.find('#')));
  std::string f;
  while (in >> f) fields.push_back(f);
  return fields;
}

std::string Folder(const std::string& path) {
  const auto slash = path.find_last_of('/');
  return slash == std::string::npos ? std::string() : path.substr(0, slash + 1);
}

class LineParser {
 public:
  LineParser(const std::string& file, int line, std::vector<std::string> fields)
      : file_(file), line_(line), f_(std::move(fields)) {}

  [[noreturn]] void Fail(const std::string& field, const std::string& problem) const {
    throw TaskFileError(file_, line_, field, problem);
  }
  size_t size() const { return f_.size(); }
  const std::string& at(size_t i) const { return f_[i]; }
  const std::string& keyword() const { return f_[0]; }

  // Field i must exist (named `name` in the message).
  const std::string& Need(size_t i, const std::string& name) const {
    if (i >= f_.size()) Fail(name, "missing (the line ends after " + std::to_string(i) + " fields)");
    return f_[i];
  }
  void ExpectCount(size_t n, const std::string& syntax) const {
    if (f_.size() > n)
      Fail("field " + std::to_string(n + 1) + " '" + f_[n] + "'",
           "unexpected extra field (syntax: " + syntax + ")");
  }
  double Number(size_t i, const std::string& name, double lo, double hi,
                const std::string& unit) const {
    const std::string& text = Need(i, name);
    const char* s = text.c_str();
    char* end = nullptr;
    errno = 0;
    const double v = std::strtod(s, &end);
    bool ok = end != s && *end == '\0';
    for (char c : text)
      if (!(std::isdigit(static_cast<unsigned char>(c)) || c == '.' || c == '-' || c == '+' ||
            c == 'e' || c == 'E'))
        ok = false;  // no nan, inf, hexadecimal
    if (!ok) Fail(name, "'" + text + "' is not a decimal number");
    if (!std::isfinite(v) || errno == ERANGE)
      Fail(name, "'" + text + "' is not a finite number within range");
    if (!(v >= lo && v <= hi)) {
      std::ostringstream os;
      os << "'" << text << "' is outside [" << lo << ", " << hi << "] " << unit;
      Fail(name, os.str());
    }
    return v;
  }
  std::uint64_t Seed(size_t i, const std::string& name) const {
    const std::string& text = Need(i, name);
    if (text.empty() || text.size() > 20 ||
        text.find_first_not_of("0123456789") != std::string::npos)
      Fail(name, "'" + text + "' is not a seed (decimal digits, 0 .. 18446744073709551615)");
    errno = 0;
    const unsigned long long v = std::strtoull(text.c_str(), nullptr, 10);
    if (errno == ERANGE) Fail(name, "'" + text + "' is above 18446744073709551615");
    return v;
  }
  // Expects the literal keyword `word` at field i.
  void Literal(size_t i, const std::string& word, const std::string& syntax) const {
    const std::string& text = Need(i, word);
    if (text != word) Fail("field " + std::to_string(i + 1), "expected '" + word + "', got '" + text +
                                                                  "' (syntax: " + syntax + ")");
  }
  std::string Name(size_t i) const {
    const std::string& text = Need(i, "NAME");
    if (text.size() > 64) Fail("NAME", "longer than 64 characters");
    for (char c : text)
      if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-'))
        Fail("NAME", "'" + text + "' has a character other than letters, digits, '_' and '-'");
    return text;
  }
  Eigen::Vector3d Vector(size_t i, const std::string& prefix, double lo, double hi,
                         const std::string& unit) const {
    static const char* kAxes[] = {"X", "Y", "Z"};
    Eigen::Vector3d v;
    for (int k = 0; k < 3; ++k) v[k] = Number(i + k, prefix + kAxes[k], lo, hi, unit);
    return v;
  }
  Eigen::Vector3d Direction(size_t i, const std::string& prefix) const {
    const Eigen::Vector3d v = Vector(i, prefix, -1e3, 1e3, "");
    if (v.norm() < 1e-9) Fail(prefix + "X.." + prefix + "Z", "a direction, not the zero vector");
    return v;
  }
  TaskIntrinsics Intrinsics(size_t i) const {
    TaskIntrinsics k;
    k.fx = Number(i, "FX", 1e-6, 1e5, "px");
    k.fy = Number(i + 1, "FY", 1e-6, 1e5, "px");
    k.cx = Number(i + 2, "CX", 0, 1e5, "px");
    k.cy = Number(i + 3, "CY", 0, 1e5, "px");
    return k;
  }

 private:
  const std::string& file_;
  int line_;
  std::vector<std::string> f_;
};

constexpr double kMaxPosition = 5.0;  // m: every scene position and place target
// How far a mug's bottom may be from the face it stands on, m.
constexpr double kSupportToleranceM = 1e-3;

}  // namespace

TaskFileError::TaskFileError(const std::string& file, int line, const std::string& field,
                             const std::string& problem)
    : std::invalid_argument(Message(file, line, field, problem)),
      file_(file),
      line_(line),
      field_(field) {}

const char* ToString(TaskCommandType type) {
  switch (type) {
    case TaskCommandType::kLook: return "look";
    case TaskCommandType::kGrasp: return "grasp";
    case TaskCommandType::kLift: return "lift";
    case TaskCommandType::kPlace: return "place";
    case TaskCommandType::kMovePose6d: return "move pose6d";
    case TaskCommandType::kMoveAlignAxis: return "move alignaxis";
    case TaskCommandType::kMoveAdvanceAxis: return "move advanceaxis";
    case TaskCommandType::kHome: return "home";
    case TaskCommandType::kCalibrate: return "calibrate";
  }
  return "?";
}

const TaskObject* TaskSpec::Find(const std::string& name) const {
  for (const auto& o : objects)
    if (o.name == name) return &o;
  return nullptr;
}

namespace {

// A horizontal face something can stand on: its height and the rectangle (centre, half sides,
// yaw about +z) in base_link.
struct Support {
  std::string what;
  double z_m = 0;
  Eigen::Vector2d c = Eigen::Vector2d::Zero(), half = Eigen::Vector2d::Zero();
  double yaw_rad = 0;
  bool unbounded = false;  // the floor
};

std::string Fixed(double v, int digits) {
  std::ostringstream os;
  os.setf(std::ios::fixed);
  os.precision(digits);
  os << v;
  return os.str();
}

// The mug's whole base (radius kTaskMugRadiusM) on the floor, the table's top, a box's top or a
// shelf's board, its bottom within kSupportToleranceM of that face; else a TaskFileError naming
// the mug's line: "Z" when nothing is at its bottom's height, "X Y" when something is but the
// base is not wholly on it.
void CheckMugStandsOnSomething(const TaskSpec& spec, const TaskObject& mug) {
  std::vector<Support> supports;
  Support floor;
  floor.what = "the floor";
  floor.unbounded = true;
  supports.push_back(floor);
  if (spec.table) {
    const TaskTable& t = *spec.table;
    supports.push_back(
        {"the table's top", t.top_z_m, {t.cx_m, t.cy_m}, {t.sx_m / 2, t.sy_m / 2}, 0, false});
  }
  for (const auto& o : spec.objects) {
    if (o.kind == TaskObjectKind::kMug) continue;
    supports.push_back(
        {std::string(o.kind == TaskObjectKind::kBox ? "the top of box '" : "the board of shelf '") +
             o.name + "'",
         o.p_W.z() + o.size.z(), o.p_W.head<2>(), o.size.head<2>() / 2, o.yaw_rad, false});
  }
  std::string heights, at_height;
  for (const Support& s : supports) {
    heights += (heights.empty() ? "" : ", ") + s.what + " at " + Fixed(s.z_m, 3) + " m";
    if (std::abs(mug.p_W.z() - s.z_m) > kSupportToleranceM) continue;
    if (s.unbounded) return;
    // The base's centre in the face's frame, at least the radius inside every edge.
    const Eigen::Vector2d d = mug.p_W.head<2>() - s.c;
    const double ca = std::cos(s.yaw_rad), sa = std::sin(s.yaw_rad);
    const Eigen::Vector2d local(ca * d.x() + sa * d.y(), -sa * d.x() + ca * d.y());
    if (std::abs(local.x()) <= s.half.x() - kTaskMugRadiusM &&
        std::abs(local.y()) <= s.half.y() - kTaskMugRadiusM)
      return;
    at_height += (at_height.empty() ? "" : "; ") + s.what;
    if (s.yaw_rad == 0) {
      at_height += " spans x " + Fixed(s.c.x() - s.half.x(), 3) + ".." +
                   Fixed(s.c.x() + s.half.x(), 3) + ", y " + Fixed(s.c.y() - s.half.y(), 3) + ".." +
                   Fixed(s.c.y() + s.half.y(), 3) + " m";
    } else {
      at_height += " is " + Fixed(2 * s.half.x(), 3) + " x " + Fixed(2 * s.half.y(), 3) +
                   " m centred at (" + Fixed(s.c.x(), 3) + ", " + Fixed(s.c.y(), 3) + ") turned " +
                   Fixed(s.yaw_rad, 3) + " rad";
    }
  }
  const std::string name = "mug '" + mug.name + "': ";
  if (!at_height.empty()) {
    throw TaskFileError(spec.file, mug.line, "X Y",
                        name + "its base (radius " + Fixed(kTaskMugRadiusM, 3) + " m, centre (" +
                            Fixed(mug.p_W.x(), 3) + ", " + Fixed(mug.p_W.y(), 3) +
                            ")) is not wholly on what is at its height: " + at_height);
  }
  throw TaskFileError(
      spec.file, mug.line, "Z",
      name + "its bottom at " + Fixed(mug.p_W.z(), 3) + " m stands on nothing (" + heights + ")");
}

}  // namespace

TaskSpec ParseTaskText(const std::string& text, const std::string& file) {
  TaskSpec spec;
  spec.file = file;
  spec.backlash_rad = DefaultBacklash();
  const std::string folder = Folder(file);
  auto resolve = [&](const std::string& p) {
    return (p.empty() || p[0] == '/') ? p : folder + p;
  };
  std::map<std::string, int> declared_line;
  auto once = [&](const LineParser& lp, const std::string& key) {
    auto it = declared_line.find(key);
    if (it != declared_line.end())
      lp.Fail(key, "declared twice (first at line " + std::to_string(it->second) + ")");
    declared_line[key] = -1;
  };
  std::istringstream in(text);
  std::string raw;
  int line = 0;
  bool in_commands = false;
  while (std::getline(in, raw)) {
    ++line;
    if (raw.find('\0') != std::string::npos)
      throw TaskFileError(file, line, "line", "contains a NUL byte (not a text file?)");
    if (const auto c = FirstControlByte(raw)) {
      throw TaskFileError(file, line, "line",
                          "contains the control byte " + c->Hex() + " at column " +
                              std::to_string(c->column) + " (not a text file?)");
    }
    auto fields = Split(raw);
    if (fields.empty()) continue;
    LineParser lp(file, line, fields);
    const std::string& kw = lp.keyword();
    auto declaration = [&]() {
      if (in_commands)
        lp.Fail(kw, "a declaration after the first command (declarations come first)");
    };
    auto mark = [&](const std::string& key) {
      once(lp, key);
      declared_line[key] = line;
    };
    if (kw == "model") {
      declaration();
      mark("model");
      spec.model_line = line;
      const std::string& p = lp.Need(1, "URDF");
      lp.ExpectCount(2, "model URDF");
      spec.model_urdf = p == "default" ? std::string() : resolve(p);
    } else if (kw == "world") {
      declaration();
      mark("world");
      spec.world_line = line;
      const std::string& how = lp.Need(1, "SOURCE (urdf|perturb)");
      if (how == "urdf") {
        spec.world = WorldSource::kUrdf;
        spec.world_urdf = resolve(lp.Need(2, "FILE"));
        lp.ExpectCount(3, "world urdf FILE");
      } else if (how == "perturb") {
        const std::string syntax = "world perturb sigma_t M sigma_r R seed S";
        spec.world = WorldSource::kPerturb;
        lp.Literal(2, "sigma_t", syntax);
        spec.sigma_t_m = lp.Number(3, "sigma_t", 0, 0.2, "m");
        lp.Literal(4, "sigma_r", syntax);
        spec.sigma_r_rad = lp.Number(5, "sigma_r", 0, 0.5, "rad");
        lp.Literal(6, "seed", syntax);
        spec.world_seed = lp.Seed(7, "seed");
        if (lp.size() > 8) {  // what sigma is the sigma of (simulated_shelly.h: SigmaReading)
          const std::string with = syntax + " [sigma_at transforms|end-frames]";
          lp.Literal(8, "sigma_at", with);
          if (!ParseSigmaReading(lp.Need(9, "sigma_at"), &spec.sigma_at))
            lp.Fail("sigma_at", "'" + lp.at(9) + "' is neither 'transforms' nor 'end-frames'");
          lp.ExpectCount(10, with);
        }
      } else {
        lp.Fail("SOURCE", "'" + how + "' is neither 'urdf' nor 'perturb'");
      }
    } else if (kw == "backlash" || kw == "assumed") {
      // `backlash ...` (the world's gears) and `assumed backlash ...` (the controller's belief)
      // share one syntax after their keyword(s).
      declaration();
      const bool assumed = kw == "assumed";
      if (assumed) lp.Literal(1, "backlash", "assumed backlash default|none|JOINT RAD ...");
      const std::string key = assumed ? "assumed backlash" : "backlash";
      mark(key);
      const size_t f0 = assumed ? 2 : 1;  // the first field after the keyword(s)
      if (assumed) spec.assumed_backlash_rad = DefaultBacklash();
      std::map<std::string, double>& band = assumed ? *spec.assumed_backlash_rad : spec.backlash_rad;
      const std::string& first = lp.Need(f0, "default|none|JOINT");
      if (first == "default") {
        lp.ExpectCount(f0 + 1, key + " default");
      } else if (first == "none") {
        lp.ExpectCount(f0 + 1, key + " none");
        band.clear();
      } else {
        const auto motors = DefaultMotorJoints();
        std::set<std::string> seen;
        for (size_t i = f0; i < lp.size(); i += 2) {
          const std::string& joint = lp.at(i);
          bool known = false;
          for (const auto& m : motors) known = known || m == joint;
          if (!known) lp.Fail("JOINT '" + joint + "'", "not a motor of the simulated arm");
          if (!seen.insert(joint).second) lp.Fail("JOINT '" + joint + "'", "given twice");
          band[joint] = lp.Number(i + 1, "RAD of " + joint, 0, 0.5, "rad");
        }
      }
    } else if (kw == "camera") {
      declaration();
      const std::string& which = lp.Need(1, "true|assumed");
      if (which != "true" && which != "assumed")
        lp.Fail("field 2", "'" + which + "' is neither 'true' nor 'assumed'");
      mark("camera " + which);
      const TaskIntrinsics k = lp.Intrinsics(2);
      lp.ExpectCount(6, "camera " + which + " FX FY CX CY");
      (which == "true" ? spec.camera_true : spec.camera_assumed) = k;
    } else if (kw == "seed") {
      declaration();
      mark("seed");
      spec.seed = lp.Seed(1, "S");
      lp.ExpectCount(2, "seed S");
    } else if (kw == "table") {
      declaration();
      mark("table");
      TaskTable t;
      t.cx_m = lp.Number(1, "CX", -kMaxPosition, kMaxPosition, "m");
      t.cy_m = lp.Number(2, "CY", -kMaxPosition, kMaxPosition, "m");
      t.top_z_m = lp.Number(3, "TOP_Z", 0.3, 1.5, "m");
      t.sx_m = lp.Number(4, "SX", 0.1, 5, "m");
      t.sy_m = lp.Number(5, "SY", 0.1, 5, "m");
      lp.ExpectCount(6, "table CX CY TOP_Z SX SY");
      spec.table = t;
    } else if (kw == "mug" || kw == "box" || kw == "shelf") {
      declaration();
      TaskObject o;
      o.line = line;
      o.kind = kw == "mug" ? TaskObjectKind::kMug
                           : (kw == "box" ? TaskObjectKind::kBox : TaskObjectKind::kShelf);
      o.name = lp.Name(1);
      if (const TaskObject* prev = spec.Find(o.name))
        lp.Fail("NAME '" + o.name + "'",
                "already the name of the object at line " + std::to_string(prev->line));
      o.p_W = lp.Vector(2, "", -kMaxPosition, kMaxPosition, "m");
      if (o.kind == TaskObjectKind::kMug) {
        o.yaw_rad = lp.Number(5, "HANDLE_YAW", -2 * kPi, 2 * kPi, "rad");
        lp.ExpectCount(6, "mug NAME X Y Z HANDLE_YAW");
      } else {
        o.size = lp.Vector(5, "S", 0.005, 3, "m");
        o.yaw_rad = lp.Number(8, "YAW", -2 * kPi, 2 * kPi, "rad");
        lp.ExpectCount(9, kw + " NAME X Y Z SX SY SZ YAW");
      }
      spec.objects.push_back(o);
    } else if (kw == "calibrate") {
      in_commands = true;
      TaskCommand c;
      c.line = line;
      c.type = TaskCommandType::kCalibrate;
      lp.ExpectCount(1, kw);
      spec.commands.push_back(c);
    } else if (kw == "look" || kw == "home") {
      in_commands = true;
      TaskCommand c;
      c.line = line;
      c.type = kw == "look" ? TaskCommandType::kLook : TaskCommandType::kHome;
      lp.ExpectCount(1, kw);
      spec.commands.push_back(c);
    } else if (kw == "grasp") {
      in_commands = true;
      TaskCommand c;
      c.line = line;
      c.type = TaskCommandType::kGrasp;
      c.object = lp.Need(1, "NAME");
      lp.ExpectCount(2, "grasp NAME");
      spec.commands.push_back(c);
    } else if (kw == "lift") {
      in_commands = true;
      TaskCommand c;
      c.line = line;
      c.type = TaskCommandType::kLift;
      c.distance_m = lp.size() > 1 ? lp.Number(1, "M", 0.005, 0.5, "m") : 0.10;
      lp.ExpectCount(2, "lift [M]");
      spec.commands.push_back(c);
    } else if (kw == "place") {
      in_commands = true;
      TaskCommand c;
      c.line = line;
      c.type = TaskCommandType::kPlace;
      c.xyz = lp.Vector(1, "", -kMaxPosition, kMaxPosition, "m");
      lp.ExpectCount(4, "place X Y Z");
      spec.commands.push_back(c);
    } else if (kw == "move") {
      in_commands = true;
      TaskCommand c;
      c.line = line;
      const std::string& how = lp.Need(1, "TARGET (pose6d|alignaxis|advanceaxis)");
      if (how == "pose6d") {
        c.type = TaskCommandType::kMovePose6d;
        c.xyz = lp.Vector(2, "", -kMaxPosition, kMaxPosition, "m");
        c.rpy.x() = lp.Number(5, "ROLL", -2 * kPi, 2 * kPi, "rad");
        c.rpy.y() = lp.Number(6, "PITCH", -2 * kPi, 2 * kPi, "rad");
        c.rpy.z() = lp.Number(7, "YAW", -2 * kPi, 2 * kPi, "rad");
        lp.ExpectCount(8, "move pose6d X Y Z ROLL PITCH YAW");
      } else if (how == "alignaxis") {
        c.type = TaskCommandType::kMoveAlignAxis;
        c.axis = lp.Direction(2, "A").normalized();
        c.target = lp.Direction(5, "T").normalized();
        lp.ExpectCount(8, "move alignaxis AX AY AZ TX TY TZ");
      } else if (how == "advanceaxis") {
        c.type = TaskCommandType::kMoveAdvanceAxis;
        c.axis = lp.Direction(2, "A").normalized();
        c.distance_m = lp.Number(5, "D", -0.5, 0.5, "m");
        lp.ExpectCount(6, "move advanceaxis AX AY AZ D");
      } else {
        lp.Fail("TARGET", "'" + how + "' is not pose6d, alignaxis or advanceaxis");
      }
      spec.commands.push_back(c);
    } else {
      lp.Fail("keyword '" + kw + "'",
              "unknown (declarations: model world backlash assumed camera seed table mug box shelf; "
              "commands: look grasp lift place move home)");
    }
  }
  // The whole file.
  if (spec.commands.empty())
    throw TaskFileError(file, line == 0 ? 0 : line, "commands",
                        line == 0 ? "the file is empty: no commands"
                                  : "no commands (look, grasp, lift, ...) after the declarations");
  bool looked = false, grasped = false, calibrated = false;
  for (const auto& c : spec.commands) {
    switch (c.type) {
      case TaskCommandType::kCalibrate:
        if (calibrated) throw TaskFileError(file, c.line, "calibrate", "only once per task");
        if (looked)
          throw TaskFileError(file, c.line, "calibrate",
                              "must come before the first 'look' (the look maps with the model)");
        calibrated = true;
        break;
      case TaskCommandType::kLook: looked = true; break;
      case TaskCommandType::kGrasp: {
        const TaskObject* o = spec.Find(c.object);
        if (!o) throw TaskFileError(file, c.line, "NAME '" + c.object + "'", "no object of that name");
        if (o->kind != TaskObjectKind::kMug)
          throw TaskFileError(file, c.line, "NAME '" + c.object + "'",
                              "not a mug (only mugs are grasped, by their handle)");
        if (!looked)
          throw TaskFileError(file, c.line, "grasp", "needs a 'look' before it (the controller "
                                                     "grasps what it has seen)");
        if (grasped)
          throw TaskFileError(file, c.line, "grasp", "the hand already holds a mug");
        grasped = true;
        break;
      }
      case TaskCommandType::kLift:
        if (!grasped) throw TaskFileError(file, c.line, "lift", "needs a 'grasp' before it");
        break;
      case TaskCommandType::kPlace:
        if (!grasped) throw TaskFileError(file, c.line, "place", "needs a 'grasp' before it");
        grasped = false;
        break;
      default: break;
    }
  }
  for (const auto& o : spec.objects) {
    if (o.kind == TaskObjectKind::kMug) CheckMugStandsOnSomething(spec, o);
  }
  return spec;
}

TaskSpec ParseTaskFile(const std::string& path) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec))
    throw TaskFileError(path, 0, "file", "is a folder, not a task file");
  // Not a regular file (/dev/zero reads forever, a FIFO blocks the open) or too big for one:
  // refused before it is opened. The shipped tasks are under 2 KB.
  if (std::filesystem::exists(path, ec) && !std::filesystem::is_regular_file(path, ec))
    throw TaskFileError(path, 0, "file", "is not a regular file");
  constexpr std::uintmax_t kMaxTaskFileBytes = 1 << 20;
  const std::uintmax_t bytes = std::filesystem::file_size(path, ec);
  if (!ec && bytes > kMaxTaskFileBytes)
    throw TaskFileError(path, 0, "file",
                        "is " + std::to_string(bytes) + " bytes, more than a task file's limit of " +
                            std::to_string(kMaxTaskFileBytes) + " (1 MiB)");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw TaskFileError(path, 0, "file", "cannot be read");
  std::ostringstream text;
  text << in.rdbuf();
  if (in.bad()) throw TaskFileError(path, 0, "file", "read error");
  return ParseTaskText(text.str(), path);
}

}  // namespace shelly::executor
