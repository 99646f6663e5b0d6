#include "shelly/ik/robot_model.h"

#include <tinyxml.h>
#include <urdf_parser/urdf_parser.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <sstream>

namespace shelly::ik {
namespace {

std::string DirName(const std::string& path) {
  const auto slash = path.find_last_of('/');
  if (slash == std::string::npos) return ".";
  if (slash == 0) return "/";
  return path.substr(0, slash);
}

std::string ResolvePath(const std::string& base_dir, const std::string& filename) {
  std::string f = filename;
  const std::string file_scheme = "file://";
  if (f.rfind(file_scheme, 0) == 0) f = f.substr(file_scheme.size());
  if (!f.empty() && f[0] == '/') return f;
  return base_dir + "/" + f;
}

Eigen::Isometry3d ToIsometry(const urdf::Pose& pose) {
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.linear() =
      Eigen::Quaterniond(pose.rotation.w, pose.rotation.x, pose.rotation.y, pose.rotation.z)
          .normalized()
          .toRotationMatrix();
  X.translation() = Eigen::Vector3d(pose.position.x, pose.position.y, pose.position.z);
  return X;
}

// An origin is a length of the robot: beyond 1000 m it is a unit error (urdfdom takes 1e300,
// whose squares overflow in FK, IK and the collision checks downstream).
bool OriginWithin1000Metres(const Eigen::Isometry3d& X) {
  return X.matrix().allFinite() && X.translation().cwiseAbs().maxCoeff() <= 1e3;
}

// <visual> and <collision> elements alike: both carry a geometry and an origin. `where` names
// the file, the link and the element ("visual" or "collision"). A mesh origin beyond 1000 m or
// a scale that is zero, beyond 1000 or not finite is a ModelError (urdfdom takes both: a
// collision mesh 1e300 m away was simply never touched, a 1e300 scale broke Eigen's
// eigen-solver in the bounding volumes).
template <typename Element>
void AppendMeshes(const std::vector<std::shared_ptr<Element>>& elements,
                  const std::string& base_dir, const std::string& where,
                  std::vector<MeshRef>* out) {
  for (const auto& e : elements) {
    if (!e || !e->geometry || e->geometry->type != urdf::Geometry::MESH) continue;
    const auto* mesh = static_cast<const urdf::Mesh*>(e->geometry.get());
    MeshRef ref;
    ref.path = ResolvePath(base_dir, mesh->filename);
    ref.scale = Eigen::Vector3d(mesh->scale.x, mesh->scale.y, mesh->scale.z);
    ref.X_LG = ToIsometry(e->origin);
    const std::string what = where + " mesh '" + mesh->filename + "'";
    if (!OriginWithin1000Metres(ref.X_LG)) {
      throw ModelError(what + ": field 'origin' xyz is beyond 1000 m or not finite");
    }
    if (!(ref.scale.allFinite() && ref.scale.cwiseAbs().maxCoeff() <= 1e3 &&
          ref.scale.cwiseAbs().minCoeff() > 0)) {
      throw ModelError(what + ": field 'scale' is zero, beyond 1000 or not finite");
    }
    out->push_back(ref);
  }
}

// Reads <shelly:home joint="value" .../> under <robot>. urdfdom drops unknown elements, so
// the home configuration is read here with TinyXML, the XML layer urdfdom itself uses.
std::map<std::string, double> ReadHome(const std::string& xml, const std::string& source) {
  std::map<std::string, double> home;
  TiXmlDocument doc;
  doc.Parse(xml.c_str());
  if (doc.Error()) return home;  // urdfdom reports the parse error itself
  const TiXmlElement* robot = doc.FirstChildElement("robot");
  if (!robot) return home;
  for (const TiXmlElement* e = robot->FirstChildElement("shelly:home"); e;
       e = e->NextSiblingElement("shelly:home")) {
    for (const TiXmlAttribute* a = e->FirstAttribute(); a; a = a->Next()) {
      const std::string name = a->Name();
      if (name.rfind("xmlns", 0) == 0) continue;
      char* end = nullptr;
      const double v = std::strtod(a->Value(), &end);
      if (end == a->Value() || *end != '\0' || !std::isfinite(v)) {
        throw ModelError(source + ": <shelly:home> attribute '" + name + "' = '" + a->Value() +
                         "' is not a finite number");
      }
      home[name] = v;
    }
  }
  return home;
}

}  // namespace

Eigen::Isometry3d JointMotion(const Joint& joint, double q) {
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  switch (joint.type) {
    case JointType::kRevolute:
    case JointType::kContinuous:
      X.linear() = Eigen::AngleAxisd(q, joint.axis_J).toRotationMatrix();
      break;
    case JointType::kPrismatic:
      X.translation() = q * joint.axis_J;
      break;
    case JointType::kFixed:
      break;
  }
  return X;
}

RobotModel RobotModel::FromUrdfFile(const std::string& path) {
  // A directory would read as empty, /dev/zero or a FIFO forever.
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) throw ModelError("cannot open URDF file '" + path + "'");
  if (!std::filesystem::is_regular_file(path, ec)) {
    throw ModelError("URDF file '" + path + "' is not a regular file");
  }
  std::ifstream in(path);
  if (!in) throw ModelError("cannot open URDF file '" + path + "'");
  std::stringstream ss;
  ss << in.rdbuf();
  if (ss.str().empty()) throw ModelError("URDF file '" + path + "' is empty");
  return FromUrdfString(ss.str(), path, DirName(path));
}

RobotModel RobotModel::FromUrdfString(const std::string& xml, const std::string& source_name,
                                      const std::string& base_dir) {
  const urdf::ModelInterfaceSharedPtr urdf_model = urdf::parseURDF(xml);
  if (!urdf_model) {
    throw ModelError("URDF '" + source_name +
                     "' could not be parsed (urdfdom's message is printed above)");
  }
  const auto home = ReadHome(xml, source_name);

  RobotModel model;
  model.name_ = urdf_model->getName();
  model.source_ = source_name;

  // Links and joints in a deterministic topological order: depth-first from the root, children
  // in the order urdfdom lists them.
  std::map<std::string, int> link_ids;
  const auto root = urdf_model->getRoot();
  if (!root) throw ModelError("URDF '" + source_name + "' has no root link");

  std::vector<urdf::LinkConstSharedPtr> stack{root};
  while (!stack.empty()) {
    const auto ulink = stack.back();
    stack.pop_back();
    Link link;
    link.name = ulink->name;
    const std::string link_where = source_name + ": link '" + ulink->name + "'";
    AppendMeshes(ulink->visual_array, base_dir, link_where + ": visual", &link.visual_meshes);
    AppendMeshes(ulink->collision_array, base_dir, link_where + ": collision",
                 &link.collision_meshes);
    const int id = static_cast<int>(model.links_.size());
    link_ids[link.name] = id;
    model.links_.push_back(link);
    model.topo_links_.push_back(id);
    if (const auto pj = ulink->parent_joint) {
      const urdf::Joint& uj = *pj;
      Joint j;
      j.name = uj.name;
      j.parent_link = link_ids.at(uj.parent_link_name);
      j.child_link = id;
      j.X_PJ = ToIsometry(uj.parent_to_joint_origin_transform);
      const Eigen::Vector3d axis(uj.axis.x, uj.axis.y, uj.axis.z);
      const std::string where = source_name + ": joint '" + uj.name + "'";
      if (!OriginWithin1000Metres(j.X_PJ)) {
        throw ModelError(where + ": field 'origin' xyz is beyond 1000 m or not finite");
      }
      switch (uj.type) {
        case urdf::Joint::FIXED:
          j.type = JointType::kFixed;
          break;
        case urdf::Joint::REVOLUTE:
          j.type = JointType::kRevolute;
          break;
        case urdf::Joint::CONTINUOUS:
          j.type = JointType::kContinuous;
          break;
        case urdf::Joint::PRISMATIC:
          j.type = JointType::kPrismatic;
          break;
        default:
          throw ModelError(where + ": unsupported joint type (floating and planar are not)");
      }
      if (j.type != JointType::kFixed) {
        if (!(axis.norm() > 1e-12) || !axis.allFinite()) {
          throw ModelError(where + ": field 'axis' is zero or not finite");
        }
        j.axis_J = axis.normalized();
        if (j.type == JointType::kContinuous) {
          j.lower = -std::numeric_limits<double>::infinity();
          j.upper = std::numeric_limits<double>::infinity();
        } else {
          if (!uj.limits) throw ModelError(where + ": missing <limit>");
          j.lower = uj.limits->lower;
          j.upper = uj.limits->upper;
          if (!std::isfinite(j.lower) || !std::isfinite(j.upper) || j.lower > j.upper) {
            throw ModelError(where + ": field 'limit' lower/upper not finite and ordered");
          }
        }
        if (uj.limits) {
          j.velocity = uj.limits->velocity;
          j.effort = uj.limits->effort;
        }
        const auto h = home.find(j.name);
        if (h != home.end()) {
          j.home = h->second;
          if (j.home < j.lower || j.home > j.upper) {
            throw ModelError(source_name + ": <shelly:home> " + j.name + " = " +
                             std::to_string(j.home) + " is outside the joint limits");
          }
        } else {
          // No home given: 0 where it is inside the limits, else mid-range (documented).
          j.home = (0.0 >= j.lower && 0.0 <= j.upper) ? 0.0 : 0.5 * (j.lower + j.upper);
        }
        j.q_index = static_cast<int>(model.movable_joints_.size());
        model.movable_joints_.push_back(static_cast<int>(model.joints_.size()));
      }
      model.links_[id].parent_joint = static_cast<int>(model.joints_.size());
      model.links_[j.parent_link].child_joints.push_back(static_cast<int>(model.joints_.size()));
      model.joints_.push_back(j);
    }
    // Push children in reverse so they are visited in urdfdom's order.
    for (auto it = ulink->child_links.rbegin(); it != ulink->child_links.rend(); ++it) {
      stack.push_back(*it);
    }
  }
  for (const auto& [name, value] : home) {
    (void)value;
    bool found = false;
    for (const auto& j : model.joints_) found = found || (j.name == name && j.q_index >= 0);
    if (!found) {
      throw ModelError(source_name + ": <shelly:home> names '" + name +
                       "', which is not a movable joint");
    }
  }
  model.root_link_ = 0;
  return model;
}

int RobotModel::link_index(const std::string& name) const {
  for (int i = 0; i < num_links(); ++i) {
    if (links_[i].name == name) return i;
  }
  std::string known;
  for (const auto& l : links_) known += (known.empty() ? "" : ", ") + l.name;
  throw ModelError("unknown link '" + name + "' in model '" + name_ + "' (" + source_ +
                   "); known links: " + known);
}

bool RobotModel::has_link(const std::string& name) const {
  for (const auto& l : links_) {
    if (l.name == name) return true;
  }
  return false;
}

int RobotModel::joint_index(const std::string& name) const {
  for (int i = 0; i < num_joints(); ++i) {
    if (joints_[i].name == name) return i;
  }
  throw ModelError("unknown joint '" + name + "' in model '" + name_ + "' (" + source_ + ")");
}

Eigen::VectorXd RobotModel::home_configuration() const {
  Eigen::VectorXd q(num_positions());
  for (int i = 0; i < num_positions(); ++i) q[i] = movable_joint(i).home;
  return q;
}

Eigen::VectorXd RobotModel::lower_limits() const {
  Eigen::VectorXd q(num_positions());
  for (int i = 0; i < num_positions(); ++i) q[i] = movable_joint(i).lower;
  return q;
}

Eigen::VectorXd RobotModel::upper_limits() const {
  Eigen::VectorXd q(num_positions());
  for (int i = 0; i < num_positions(); ++i) q[i] = movable_joint(i).upper;
  return q;
}

void RobotModel::ForwardKinematicsAllLinks(const Eigen::Ref<const Eigen::VectorXd>& q,
                                           std::vector<Eigen::Isometry3d>* X_RL) const {
  if (q.size() != num_positions()) {
    throw std::invalid_argument("ForwardKinematicsAllLinks: q has size " +
                                std::to_string(q.size()) + ", model '" + name_ + "' has " +
                                std::to_string(num_positions()) + " positions");
  }
  X_RL->resize(links_.size());
  for (const int li : topo_links_) {
    const Link& l = links_[li];
    if (l.parent_joint < 0) {
      (*X_RL)[li] = Eigen::Isometry3d::Identity();
      continue;
    }
    const Joint& j = joints_[l.parent_joint];
    const double qj = j.q_index >= 0 ? q[j.q_index] : 0.0;
    (*X_RL)[li] = (*X_RL)[j.parent_link] * j.X_PJ * JointMotion(j, qj);
  }
}

}  // namespace shelly::ik
