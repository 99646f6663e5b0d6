#include "planning_problems.h"

#include <sys/stat.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <set>
#include <sstream>

#include "shelly/common/control_byte.h"
#include "shelly/ik/lm_ik.h"
#include "shelly/ik/random.h"
#include "tabletop_scene.h"

namespace shelly::planning::bench {
namespace {

class LineParser {
 public:
  LineParser(const std::string& source, int line, std::vector<std::string> fields)
      : source_(source), line_(line), fields_(std::move(fields)) {}

  [[noreturn]] void Fail(const std::string& message) const {
    throw ProblemError(source_ + ":" + std::to_string(line_) + ": " + message);
  }
  size_t size() const { return fields_.size(); }
  const std::string& word(size_t i) const { return fields_.at(i); }
  void ExpectCount(size_t lo, size_t hi, const std::string& usage) const {
    if (fields_.size() < lo || fields_.size() > hi) {
      Fail("'" + fields_[0] + "' expects: " + usage + " (got " + std::to_string(fields_.size() - 1) +
           " values)");
    }
  }
  double Number(size_t i, const std::string& field, double lo = -1e3, double hi = 1e3) const {
    const std::string& t = fields_.at(i);
    char* end = nullptr;
    const double v = std::strtod(t.c_str(), &end);
    // Decimal only: strtod also reads hexadecimal ("0x1p-3"), which the format does not have.
    if (t.empty() || end != t.c_str() + t.size() || !std::isfinite(v) ||
        t.find_first_of("xX") != std::string::npos) {
      Fail("field '" + field + "': '" + t + "' is not a finite number");
    }
    if (v < lo || v > hi) {
      std::ostringstream s;
      s << "field '" << field << "': " << v << " is outside [" << lo << ", " << hi << "]";
      Fail(s.str());
    }
    return v;
  }
  Eigen::Vector3d Vec3(size_t i, const std::string& field, double lo = -1e3, double hi = 1e3) const {
    return {Number(i, field + " x", lo, hi), Number(i + 1, field + " y", lo, hi),
            Number(i + 2, field + " z", lo, hi)};
  }
  std::string Name(size_t i, const std::string& field) const {
    const std::string& t = fields_.at(i);
    for (const char c : t) {
      if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-' || c == '.')) {
        Fail("field '" + field + "': '" + t + "' is not a name (letters, digits, _ - .)");
      }
    }
    return t;
  }
  Eigen::Isometry3d Pose(size_t i, const std::string& field) const {
    Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
    X.translation() = Vec3(i, field);
    const double r = Number(i + 3, field + " roll", -10, 10), p = Number(i + 4, field + " pitch", -10, 10),
                 y = Number(i + 5, field + " yaw", -10, 10);
    X.linear() = (Eigen::AngleAxisd(y, Eigen::Vector3d::UnitZ()) *
                  Eigen::AngleAxisd(p, Eigen::Vector3d::UnitY()) *
                  Eigen::AngleAxisd(r, Eigen::Vector3d::UnitX()))
                     .toRotationMatrix();
    return X;
  }
  int line() const { return line_; }

 private:
  std::string source_;
  int line_;
  std::vector<std::string> fields_;
};

std::vector<std::string> Split(const std::string& line) {
  std::string text = line.substr(0, line.find('#'));
  std::istringstream in(text);
  std::vector<std::string> out;
  std::string w;
  while (in >> w) out.push_back(w);
  return out;
}

}  // namespace

double VoxelBoxCells(const BoxSpec& box, double resolution) {
  // VoxelizeBoxes's cells: the centres (k + 0.5) * resolution strictly inside the box.
  const Eigen::Vector3d lo = box.center - 0.5 * box.size, hi = box.center + 0.5 * box.size;
  double cells = 1.0;
  for (int a = 0; a < 3; ++a) {
    const double k0 = std::floor(lo[a] / resolution - 0.5 + 1e-9) + 1;
    const double k1 = std::ceil(hi[a] / resolution - 0.5 - 1e-9) - 1;
    cells *= std::max(0.0, k1 - k0 + 1);
  }
  return cells;
}

const SceneSpec& ProblemSet::scene(const std::string& name) const {
  for (const auto& s : scenes) {
    if (s.name == name) return s;
  }
  throw ProblemError(source + ": no scene '" + name + "'");
}

ProblemSet ParseProblemSet(const std::string& text, const std::string& source, int num_joints) {
  ProblemSet set;
  set.source = source;
  std::istringstream in(text);
  std::string raw;
  int line_no = 0;
  SceneSpec* scene = nullptr;
  ProblemSpec* problem = nullptr;
  std::set<std::string> object_names;
  auto finish_problem = [&](int line) {
    if (problem == nullptr) return;
    const std::string where = source + ":" + std::to_string(problem->line) + ": problem '" +
                              problem->name + "'";
    if (problem->start.kind == StateSpec::Kind::kNone) {
      throw ProblemError(where + " has no 'start' line (before line " + std::to_string(line) + ")");
    }
    if (problem->goal_line == 0) {
      throw ProblemError(where + " has no 'goal' line (before line " + std::to_string(line) + ")");
    }
  };
  while (std::getline(in, raw)) {
    ++line_no;
    // A binary file is refused on its first control byte (never echoed back into a message).
    if (const auto c = FirstControlByte(raw)) {
      throw ProblemError(source + ":" + std::to_string(line_no) + ": line: contains " +
                         (c->byte == 0 ? std::string("a NUL byte") : "the control byte " + c->Hex()) +
                         " at column " + std::to_string(c->column) + " (not a text file?)");
    }
    const std::vector<std::string> f = Split(raw);
    if (f.empty()) continue;
    const LineParser p(source, line_no, f);
    const std::string& key = f[0];
    if (key == "scene") {
      p.ExpectCount(2, 2, "scene NAME");
      finish_problem(line_no);
      problem = nullptr;
      const std::string name = p.Name(1, "scene name");
      for (const auto& s : set.scenes) {
        if (s.name == name) p.Fail("scene '" + name + "' is defined twice");
      }
      set.scenes.push_back({});
      scene = &set.scenes.back();
      scene->name = name;
      scene->line = line_no;
      object_names.clear();
    } else if (key == "table" || key == "box" || key == "cylinder" || key == "octree" ||
               key == "voxel_box") {
      if (scene == nullptr || problem != nullptr) p.Fail("'" + key + "' outside a scene");
      if (key == "table") {
        p.ExpectCount(4, 6, "table HEIGHT X Y [SX SY]");
        collision::bench::TabletopSpec t;
        t.top_height = p.Number(1, "height", 0.05, 3.0);
        t.center_xy = {p.Number(2, "x"), p.Number(3, "y")};
        if (p.size() == 5) p.Fail("'table' expects both SX and SY or neither");
        if (p.size() == 6) t.top_size_xy = {p.Number(4, "sx", 0.1, 10), p.Number(5, "sy", 0.1, 10)};
        const std::string name = "table" + std::to_string(line_no);
        int k = 0;
        for (const auto& b : collision::bench::TableBoxes(t)) {
          scene->boxes.push_back({name + "_" + std::to_string(k++), b.size, b.center});
        }
      } else if (key == "box" || key == "voxel_box") {
        const bool voxel = key == "voxel_box";
        const size_t o = voxel ? 1 : 2;
        p.ExpectCount(o + 6, o + 6, voxel ? "voxel_box SX SY SZ X Y Z" : "box NAME SX SY SZ X Y Z");
        BoxSpec b;
        b.name = voxel ? "voxel" : p.Name(1, "box name");
        if (!voxel && !object_names.insert(b.name).second) p.Fail("object '" + b.name + "' defined twice");
        b.size = p.Vec3(o, "size", 1e-3, 10);
        b.center = p.Vec3(o + 3, "centre");
        if (voxel) {
          if (scene->octree_resolution <= 0) p.Fail("'voxel_box' before 'octree RESOLUTION'");
          const double cells = VoxelBoxCells(b, scene->octree_resolution);
          scene->voxel_cells += cells;
          if (scene->voxel_cells > kMaxVoxelCells) {
            std::ostringstream s;
            s << "scene '" << scene->name << "': its voxel_box lines make " << scene->voxel_cells
              << " cells of " << scene->octree_resolution << " m (this box " << cells
              << "), more than the limit of " << kMaxVoxelCells
              << " (a coarser 'octree RESOLUTION' or smaller boxes)";
            p.Fail(s.str());
          }
          scene->voxel_boxes.push_back(b);
        } else {
          scene->boxes.push_back(b);
        }
      } else if (key == "cylinder") {
        p.ExpectCount(7, 7, "cylinder NAME RADIUS LENGTH X Y Z");
        CylinderSpec c;
        c.name = p.Name(1, "cylinder name");
        if (!object_names.insert(c.name).second) p.Fail("object '" + c.name + "' defined twice");
        c.radius = p.Number(2, "radius", 1e-3, 10);
        c.length = p.Number(3, "length", 1e-3, 10);
        c.center = p.Vec3(4, "centre");
        scene->cylinders.push_back(c);
      } else {
        p.ExpectCount(2, 2, "octree RESOLUTION");
        if (scene->octree_resolution > 0) p.Fail("a second 'octree' line in scene '" + scene->name + "'");
        scene->octree_resolution = p.Number(1, "resolution", 1e-3, 1.0);
      }
    } else if (key == "problem") {
      p.ExpectCount(3, 3, "problem NAME SCENE");
      finish_problem(line_no);
      const std::string name = p.Name(1, "problem name");
      for (const auto& q : set.problems) {
        if (q.name == name) p.Fail("problem '" + name + "' is defined twice");
      }
      const std::string scene_name = p.Name(2, "scene");
      bool known = false;
      for (const auto& s : set.scenes) known = known || s.name == scene_name;
      if (!known) p.Fail("field 'scene': no scene '" + scene_name + "' defined above");
      set.problems.push_back({});
      problem = &set.problems.back();
      problem->name = name;
      problem->scene = scene_name;
      problem->line = line_no;
      scene = nullptr;
    } else if (key == "start" || key == "goal") {
      if (problem == nullptr) p.Fail("'" + key + "' outside a problem");
      if (p.size() < 2) p.Fail("'" + key + "' expects a kind (" +
                               std::string(key == "start" ? "home, q, pose" : "q, pose, yaw") + ")");
      const std::string kind = f[1];
      const std::string nq = std::to_string(num_joints);
      Eigen::VectorXd q;
      if (kind == "q") {
        p.ExpectCount(2 + num_joints, 2 + num_joints, key + " q Q1 .. Q" + nq);
        q.resize(num_joints);
        for (int i = 0; i < num_joints; ++i) q[i] = p.Number(2 + i, "q" + std::to_string(i + 1), -100, 100);
      }
      if (key == "start") {
        if (problem->start.kind != StateSpec::Kind::kNone) p.Fail("a second 'start' line");
        problem->start.line = line_no;
        if (kind == "home") {
          p.ExpectCount(2, 2, "start home");
          problem->start.kind = StateSpec::Kind::kHome;
        } else if (kind == "q") {
          problem->start.kind = StateSpec::Kind::kConfiguration;
          problem->start.q = q;
        } else if (kind == "pose") {
          p.ExpectCount(8, 8, "start pose X Y Z ROLL PITCH YAW");
          problem->start.kind = StateSpec::Kind::kPose;
          problem->start.X_RT = p.Pose(2, "start pose");
        } else {
          p.Fail("field 'start': unknown kind '" + kind + "' (home, q, pose)");
        }
      } else {
        if (problem->goal_line != 0) p.Fail("a second 'goal' line");
        problem->goal_line = line_no;
        if (kind == "q") {
          problem->goal = Goal::Configuration(q);
        } else if (kind == "pose") {
          p.ExpectCount(8, 8, "goal pose X Y Z ROLL PITCH YAW");
          problem->goal = Goal::Pose(p.Pose(2, "goal pose"));
        } else if (kind == "yaw") {
          p.ExpectCount(10, 12, "goal yaw AX AY X Y Z ROLL PITCH YAW [YAW_MIN YAW_MAX]");
          if (p.size() == 11) p.Fail("'goal yaw' expects both YAW_MIN and YAW_MAX or neither");
          const Eigen::Isometry3d X = p.Pose(4, "goal pose");
          problem->goal = Goal::PoseFreeYaw(
              X, Eigen::Vector3d(p.Number(2, "axis x"), p.Number(3, "axis y"), X.translation().z()));
          if (p.size() == 12) {
            const double pi = 3.14159265358979323846;
            problem->goal.yaw_min_rad = p.Number(10, "yaw min", -pi, pi);
            problem->goal.yaw_max_rad = p.Number(11, "yaw max", problem->goal.yaw_min_rad, pi);
          }
        } else {
          p.Fail("field 'goal': unknown kind '" + kind + "' (q, pose, yaw)");
        }
      }
    } else {
      p.Fail("unknown keyword '" + key +
             "' (scene, table, box, cylinder, octree, voxel_box, problem, start, goal)");
    }
  }
  finish_problem(line_no + 1);
  if (set.problems.empty()) throw ProblemError(source + ": no problem defined");
  return set;
}

ProblemSet ReadProblemSet(const std::string& path, int num_joints) {
  struct stat st {};
  if (stat(path.c_str(), &st) != 0) throw ProblemError("cannot read problem file '" + path + "'");
  if (!S_ISREG(st.st_mode)) throw ProblemError("problem file '" + path + "' is not a regular file");
  std::ifstream in(path);
  if (!in) throw ProblemError("cannot read problem file '" + path + "'");
  std::ostringstream text;
  text << in.rdbuf();
  if (in.bad()) throw ProblemError("error reading problem file '" + path + "'");
  return ParseProblemSet(text.str(), path, num_joints);
}

void BuildWorld(const SceneSpec& scene, collision::World* world) {
  for (const auto& b : scene.boxes) {
    Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
    X.translation() = b.center;
    world->AddBox(b.name, b.size, X);
  }
  for (const auto& c : scene.cylinders) {
    Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
    X.translation() = c.center;
    world->AddCylinder(c.name, c.radius, c.length, X);
  }
  if (scene.octree_resolution > 0 && !scene.voxel_boxes.empty()) {
    std::vector<collision::bench::Box> boxes;
    for (const auto& b : scene.voxel_boxes) boxes.push_back({b.size, b.center});
    world->AddOcTree("octree", collision::bench::VoxelizeBoxes(boxes, scene.octree_resolution));
  }
}

Eigen::VectorXd ResolveStart(const ProblemSet& set, const ProblemSpec& problem,
                             const collision::CollisionChecker& checker) {
  const ik::KinematicChain& chain = checker.chain();
  const std::string where = set.source + ":" + std::to_string(problem.start.line) + ": ";
  Eigen::VectorXd q;
  switch (problem.start.kind) {
    case StateSpec::Kind::kNone:
      throw ProblemError(where + "problem '" + problem.name + "' has no start");
    case StateSpec::Kind::kHome:
      return chain.home();
    case StateSpec::Kind::kConfiguration:
      q = problem.start.q;
      break;
    case StateSpec::Kind::kPose: {
      ik::IkOptions o;
      o.max_time_s = 0.0;
      o.max_iterations = 2000;
      ik::LmIkSolver solver(chain, o);
      ik::SplitMix64 rng(1);
      Eigen::VectorXd seed = chain.home();
      auto ctx = checker.MakeContext();
      for (int k = 0; k < 100; ++k) {
        if (k > 0) rng.FillWithin(chain.lower_limits(), chain.upper_limits(), &seed);
        o.random_seed = rng.Next();
        solver.set_options(o);
        const ik::IkResult r = solver.Solve(ik::IkTarget::Pose6D(problem.start.X_RT), seed);
        if (r.converged() && !checker.Check(r.q, &ctx).in_collision) return r.q;
      }
      throw ProblemError(where + "field 'start pose': no free IK solution in 100 seeded tries");
    }
  }
  for (int i = 0; i < chain.num_joints(); ++i) {
    if (!(q[i] >= chain.lower_limits()[i] && q[i] <= chain.upper_limits()[i])) {
      std::ostringstream s;
      s << where << "field 'q" << i + 1 << "' (" << chain.joint_names()[i] << ") = " << q[i]
        << " is outside [" << chain.lower_limits()[i] << ", " << chain.upper_limits()[i] << "]";
      throw ProblemError(s.str());
    }
  }
  return q;
}

}  // namespace shelly::planning::bench
