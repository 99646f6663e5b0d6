// Trajectory CSV: `t,<joint>,...` and one row of numbers per sample.
#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <map>
#include <sstream>
#include <sys/stat.h>

#include "shelly/common/control_byte.h"
#include "shelly/viewer/viewer.h"

namespace shelly::viewer {
namespace {

constexpr int kDerivativeColumn = -2;  // a <joint>_vel or <joint>_acc column: checked, not drawn

std::string Trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t\r");
  if (b == std::string::npos) return "";
  const auto e = s.find_last_not_of(" \t\r");
  return s.substr(b, e - b + 1);
}

std::vector<std::string> SplitFields(const std::string& line) {
  std::vector<std::string> out;
  std::string field;
  std::istringstream in(line);
  while (std::getline(in, field, ',')) out.push_back(Trim(field));
  if (!line.empty() && line.back() == ',') out.push_back("");
  return out;
}

std::string At(const std::string& path, int line, int column) {
  return path + ":" + std::to_string(line) + ":" + std::to_string(column);
}

}  // namespace

Trajectory ReadTrajectoryCsv(const std::string& path, const ik::RobotModel& model,
                             const std::vector<std::string>& required_joints,
                             double limit_tolerance_rad) {
  if (!(limit_tolerance_rad >= 0.0) || !std::isfinite(limit_tolerance_rad)) {
    throw ViewerError("trajectory file '" + path + "': limit tolerance " +
                      std::to_string(limit_tolerance_rad) + " is not a finite number >= 0");
  }
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) {
    throw ViewerError("trajectory file '" + path + "' does not exist");
  }
  if (S_ISDIR(st.st_mode)) throw ViewerError("trajectory file '" + path + "' is a folder, not a file");
  if (!S_ISREG(st.st_mode)) {
    throw ViewerError("trajectory file '" + path + "' is not a regular file");
  }
  std::ifstream in(path);
  if (!in) throw ViewerError("trajectory file '" + path + "' cannot be read");

  Trajectory trajectory;
  trajectory.source = path;
  std::vector<int> column_q;  // column (0 = t) -> configuration index, or kDerivativeColumn
  std::vector<std::string> header;
  std::string line;
  int line_number = 0;
  bool have_header = false;
  const Eigen::VectorXd home = model.home_configuration();
  while (std::getline(in, line)) {
    ++line_number;
    // A binary file is refused on its first control byte (never echoed into a message).
    if (const auto c = FirstControlByte(line)) {
      throw ViewerError(path + ":" + std::to_string(line_number) + ": contains the control byte " +
                        c->Hex() + " at byte " + std::to_string(c->column) +
                        " of the line (not a text file?)");
    }
    const std::string trimmed = Trim(line);
    if (trimmed.empty() || trimmed[0] == '#') continue;
    const std::vector<std::string> fields = SplitFields(trimmed);
    if (!have_header) {
      have_header = true;
      if (fields[0] != "t") {
        throw ViewerError(At(path, line_number, 1) + ": the header's first column must be 't' "
                          "(seconds), not '" + fields[0] + "'");
      }
      std::map<std::string, int> seen;
      column_q.push_back(-1);
      header = fields;
      for (std::size_t c = 1; c < fields.size(); ++c) {
        const std::string& name = fields[c];
        const int column = static_cast<int>(c) + 1;
        // `<joint>_vel` and `<joint>_acc` after that joint's column (the trajectory CSV of
        // `shelly plan`): read as numbers and not drawn.
        const std::size_t n = name.size();
        if (n > 4 && (name.compare(n - 4, 4, "_vel") == 0 || name.compare(n - 4, 4, "_acc") == 0) &&
            seen.count(name.substr(0, n - 4)) != 0) {
          if (seen.count(name) != 0) {
            throw ViewerError(At(path, line_number, column) + ": column '" + name +
                              "' repeats column " + std::to_string(seen[name]));
          }
          seen[name] = column;
          column_q.push_back(kDerivativeColumn);
          continue;
        }
        int joint = -1;
        for (int j = 0; j < model.num_joints(); ++j) {
          if (model.joint(j).name == name) joint = j;
        }
        if (joint < 0) {
          throw ViewerError(At(path, line_number, column) + ": unknown joint '" + name + "' (not in " +
                            model.source() + ")");
        }
        if (model.joint(joint).q_index < 0) {
          throw ViewerError(At(path, line_number, column) + ": joint '" + name +
                            "' is fixed in " + model.source());
        }
        if (seen.count(name) != 0) {
          throw ViewerError(At(path, line_number, column) + ": joint '" + name +
                            "' repeats column " + std::to_string(seen[name]));
        }
        seen[name] = column;
        column_q.push_back(model.joint(joint).q_index);
      }
      for (const std::string& name : required_joints) {
        if (seen.count(name) == 0) {
          throw ViewerError(At(path, line_number, 1) + ": missing joint '" + name +
                            "' in the header");
        }
      }
      continue;
    }
    if (fields.size() != column_q.size()) {
      throw ViewerError(At(path, line_number, static_cast<int>(std::min(fields.size(), column_q.size())) + 1) +
                        ": " + std::to_string(fields.size()) + " columns, the header has " +
                        std::to_string(column_q.size()));
    }
    Eigen::VectorXd q = home;
    double t = 0.0;
    for (std::size_t c = 0; c < fields.size(); ++c) {
      const int column = static_cast<int>(c) + 1;
      const std::string what =
          c == 0 ? "t" : (column_q[c] == kDerivativeColumn ? header[c] : model.movable_joint(column_q[c]).name);
      const char* begin = fields[c].c_str();
      char* end = nullptr;
      errno = 0;
      const double value = std::strtod(begin, &end);
      // strtod also reads hexadecimal ("0x10" = 16 s): a sample takes decimals only.
      if (fields[c].empty() || end == begin || *end != '\0' || !std::isfinite(value) ||
          errno == ERANGE || fields[c].find_first_of("xX") != std::string::npos) {
        throw ViewerError(At(path, line_number, column) + ": '" + what +
                          "' is not a finite number: '" + fields[c] + "'");
      }
      if (c == 0) {
        t = value;
        if (!trajectory.t_s.empty() && !(t > trajectory.t_s.back())) {
          std::ostringstream msg;
          msg.precision(17);
          msg << At(path, line_number, column) << ": t = " << t
              << " s is not after the previous sample's " << trajectory.t_s.back() << " s";
          throw ViewerError(msg.str());
        }
        continue;
      }
      if (column_q[c] == kDerivativeColumn) continue;
      const ik::Joint& joint = model.movable_joint(column_q[c]);
      if (value < joint.lower - limit_tolerance_rad || value > joint.upper + limit_tolerance_rad) {
        std::ostringstream msg;
        msg << At(path, line_number, column) << ": joint '" << joint.name << "' = " << value
            << " is outside its limits [" << joint.lower << ", " << joint.upper << "]";
        if (limit_tolerance_rad > 0.0) msg << " by more than " << limit_tolerance_rad;
        throw ViewerError(msg.str());
      }
      q[column_q[c]] = value;
    }
    trajectory.t_s.push_back(t);
    trajectory.q.push_back(q);
  }
  if (!have_header) throw ViewerError("trajectory file '" + path + "' is empty (no header)");
  if (trajectory.t_s.empty()) {
    throw ViewerError("trajectory file '" + path + "' has a header and no sample");
  }
  return trajectory;
}

Trajectory TrajectoryFromSamples(const ik::RobotModel& model, const std::vector<std::string>& joints,
                                 const std::vector<double>& t_s,
                                 const std::vector<Eigen::VectorXd>& rows, const std::string& name,
                                 const std::string& source) {
  std::vector<int> index;
  for (const std::string& joint_name : joints) {
    int joint = -1;
    for (int j = 0; j < model.num_joints(); ++j) {
      if (model.joint(j).name == joint_name) joint = j;
    }
    if (joint < 0) {
      throw ViewerError(source + ": unknown joint '" + joint_name + "' (not in " + model.source() + ")");
    }
    const int q_index = model.joint(joint).q_index;
    if (q_index < 0) throw ViewerError(source + ": joint '" + joint_name + "' is fixed in " + model.source());
    if (std::find(index.begin(), index.end(), q_index) != index.end()) {
      throw ViewerError(source + ": joint '" + joint_name + "' is named twice");
    }
    index.push_back(q_index);
  }
  if (t_s.empty()) throw ViewerError(source + ": no sample");
  if (rows.size() != t_s.size()) {
    throw ViewerError(source + ": " + std::to_string(t_s.size()) + " times and " +
                      std::to_string(rows.size()) + " rows");
  }
  Trajectory trajectory;
  trajectory.name = name;
  trajectory.source = source;
  const Eigen::VectorXd home = model.home_configuration();
  for (std::size_t i = 0; i < t_s.size(); ++i) {
    const std::string at = source + ": sample " + std::to_string(i);
    if (!std::isfinite(t_s[i]) || (i > 0 && !(t_s[i] > t_s[i - 1]))) {
      std::ostringstream msg;
      msg.precision(17);
      msg << at << ": t = " << t_s[i] << " s is not finite and after the previous sample's";
      throw ViewerError(msg.str());
    }
    if (rows[i].size() != static_cast<Eigen::Index>(index.size())) {
      throw ViewerError(at + ": " + std::to_string(rows[i].size()) + " values for " +
                        std::to_string(index.size()) + " joints");
    }
    Eigen::VectorXd q = home;
    for (std::size_t k = 0; k < index.size(); ++k) {
      if (!std::isfinite(rows[i][static_cast<Eigen::Index>(k)])) {
        throw ViewerError(at + ": joint '" + joints[k] + "' is not finite");
      }
      q[index[k]] = rows[i][static_cast<Eigen::Index>(k)];
    }
    trajectory.t_s.push_back(t_s[i]);
    trajectory.q.push_back(std::move(q));
  }
  return trajectory;
}

void WriteTrajectoryCsv(const std::string& path, const ik::RobotModel& model,
                        const std::vector<std::string>& joints, const Trajectory& trajectory) {
  std::vector<int> index;
  for (const std::string& name : joints) {
    const int j = model.joint_index(name);
    if (model.joint(j).q_index < 0) throw ViewerError("joint '" + name + "' is fixed");
    index.push_back(model.joint(j).q_index);
  }
  std::ostringstream out;
  out.precision(17);
  out << "t";
  for (const std::string& name : joints) out << "," << name;
  out << "\n";
  for (std::size_t i = 0; i < trajectory.t_s.size(); ++i) {
    out << trajectory.t_s[i];
    for (int k : index) out << "," << trajectory.q[i][k];
    out << "\n";
  }
  std::ofstream file(path, std::ios::binary);
  file << out.str();
  file.close();
  if (!file) throw ViewerError("cannot write the trajectory file '" + path + "'");
}

}  // namespace shelly::viewer
