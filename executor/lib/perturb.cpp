// Seeded perturbation of a URDF's joint origins (the thesis's miscalibrated world robot), and
// the draw of a world robot that can exist (redrawn while its start touches itself or the scene).
#include <cmath>
#include <cstdio>
#include <memory>
#include <sstream>
#include <stdexcept>

#include "shelly/collision/allowed_collision_matrix.h"
#include "shelly/collision/robot_geometry.h"
#include "shelly/executor/collision_audit.h"
#include "shelly/executor/sim_world.h"
#include "shelly/executor/simulated_shelly.h"
#include "shelly/ik/random.h"

namespace shelly::executor {
namespace {

// Standard normal by Box-Muller on SplitMix64 (portable: the same numbers everywhere),
// redrawn until within +-kPerturbationTruncationSigmas.
double TruncatedNormal(ik::SplitMix64* rng) {
  constexpr double kTwoPi = 6.283185307179586;
  for (;;) {
    const double u1 = 1.0 - rng->Uniform01();  // (0, 1]
    const double u2 = rng->Uniform01();
    const double z = std::sqrt(-2.0 * std::log(u1)) * std::cos(kTwoPi * u2);
    if (std::abs(z) <= kPerturbationTruncationSigmas) return z;
  }
}

std::string Format3(const Eigen::Vector3d& v) {
  char buf[128];
  std::snprintf(buf, sizeof buf, "%.17g %.17g %.17g", v.x(), v.y(), v.z());
  return buf;
}

// The value of attribute `name` inside the tag text, or false.
bool Attribute(const std::string& tag, const std::string& name, std::string* value) {
  for (size_t pos = 0; (pos = tag.find(name, pos)) != std::string::npos; pos += name.size()) {
    if (pos > 0 && !std::isspace(static_cast<unsigned char>(tag[pos - 1]))) continue;
    size_t p = pos + name.size();
    while (p < tag.size() && std::isspace(static_cast<unsigned char>(tag[p]))) ++p;
    if (p >= tag.size() || tag[p] != '=') continue;
    ++p;
    while (p < tag.size() && std::isspace(static_cast<unsigned char>(tag[p]))) ++p;
    if (p >= tag.size() || (tag[p] != '"' && tag[p] != '\'')) return false;
    const size_t end = tag.find(tag[p], p + 1);
    if (end == std::string::npos) return false;
    *value = tag.substr(p + 1, end - p - 1);
    return true;
  }
  return false;
}

Eigen::Vector3d Parse3(const std::string& text, const std::string& what) {
  std::istringstream in(text);
  Eigen::Vector3d v;
  std::string rest;
  if (!(in >> v.x() >> v.y() >> v.z()) || (in >> rest) || !v.allFinite()) {
    throw BackendError(what + ": '" + text + "' is not three finite numbers");
  }
  return v;
}

}  // namespace

std::vector<std::string> DefaultPerturbedJoints() {
  return {"rightShoulder1",
          "rightShoulder2",
          "rightShoulder3",
          "rightElbow",
          "rightForeArm",
          "rightWrist1",
          "rightWrist2",
          "rightWrist2_link_to_ThandMesh2_pre",
          "ThandMesh2_pre_to_grabPositionHandR",
          "base_body_to_head_base_pre",
          "head_base_pre_to_base_head",
          "head_yaw_joint",
          "head_yaw_link_to_head_rot_tilt_pose",
          "head_rot_tilt_pose_to_head_pre_tilt",
          "head_pitch_joint",
          "head_pitch_link_to_head_post_tilt",
          "head_post_tilt_to_rgbd_transform0",
          "rgbd_transform0_to_rgbd_transform"};
}

PerturbationResult PerturbUrdf(const std::string& urdf_xml, const PerturbationOptions& options,
                               const std::string& source_name) {
  if (!std::isfinite(options.sigma_t_m) || options.sigma_t_m < 0.0 ||
      !std::isfinite(options.sigma_r_rad) || options.sigma_r_rad < 0.0) {
    std::ostringstream msg;
    msg << "perturbation: sigma_t_m (" << options.sigma_t_m << ") and sigma_r_rad ("
        << options.sigma_r_rad << ") must be finite and >= 0";
    throw BackendError(msg.str());
  }
  ik::SplitMix64 rng(options.seed);
  PerturbationResult result;
  result.urdf = urdf_xml;
  for (const std::string& name : options.joints) {
    // The joint element: <joint name="NAME" ...> ... </joint>.
    size_t start = std::string::npos;
    for (size_t p = 0; (p = result.urdf.find("<joint", p)) != std::string::npos; p += 6) {
      const size_t close = result.urdf.find('>', p);
      if (close == std::string::npos) break;
      std::string value;
      if (Attribute(result.urdf.substr(p, close - p), "name", &value) && value == name) {
        start = p;
        break;
      }
    }
    if (start == std::string::npos) {
      throw BackendError(source_name + ": joint '" + name + "' to perturb is not in the URDF");
    }
    const size_t end = result.urdf.find("</joint>", start);
    if (end == std::string::npos) {
      throw BackendError(source_name + ": joint '" + name + "' has no </joint>");
    }
    Eigen::Vector3d xyz = Eigen::Vector3d::Zero(), rpy = Eigen::Vector3d::Zero();
    size_t o = result.urdf.find("<origin", start);
    size_t o_end = std::string::npos;
    if (o != std::string::npos && o < end) {
      o_end = result.urdf.find('>', o);
      const std::string tag = result.urdf.substr(o, o_end - o);
      std::string value;
      if (Attribute(tag, "xyz", &value))
        xyz = Parse3(value, source_name + ": joint '" + name + "' origin xyz");
      if (Attribute(tag, "rpy", &value))
        rpy = Parse3(value, source_name + ": joint '" + name + "' origin rpy");
    } else {
      o = std::string::npos;
    }
    Eigen::Matrix<double, 6, 1> offset;
    for (int k = 0; k < 3; ++k) offset[k] = options.sigma_t_m * TruncatedNormal(&rng);
    for (int k = 3; k < 6; ++k) offset[k] = options.sigma_r_rad * TruncatedNormal(&rng);
    xyz += offset.head<3>();
    rpy += offset.tail<3>();
    const std::string origin =
        "<origin xyz=\"" + Format3(xyz) + "\" rpy=\"" + Format3(rpy) + "\"/>";
    if (o == std::string::npos) {
      const size_t open_end = result.urdf.find('>', start);
      result.urdf.insert(open_end + 1, "\n    " + origin);
    } else {
      result.urdf.replace(o, o_end + 1 - o, origin);
    }
    result.offsets.push_back(offset);
  }
  if (!options.mesh_base_dir.empty()) {
    const std::string key = "filename=\"";
    for (size_t p = 0; (p = result.urdf.find("<mesh", p)) != std::string::npos; p += 5) {
      const size_t close = result.urdf.find('>', p);
      const size_t f = result.urdf.find(key, p);
      if (f == std::string::npos || f > close) continue;
      const size_t v = f + key.size();
      const std::string name = result.urdf.substr(v, result.urdf.find('"', v) - v);
      if (name.empty() || name[0] == '/' || name.find("://") != std::string::npos) continue;
      result.urdf.insert(v, options.mesh_base_dir + "/");
    }
  }
  return result;
}

std::uint64_t RedrawSeed(std::uint64_t seed, int k) {
  if (k < 0) throw std::invalid_argument("RedrawSeed: k must be >= 0, got " + std::to_string(k));
  if (k == 0) return seed;
  ik::SplitMix64 mix(seed ^ (0xD1B54A32D192ED03ULL * static_cast<std::uint64_t>(k)));
  mix.Next();
  return mix.Next();
}

WorldDraw DrawWorldRobot(const std::string& urdf_xml, const WorldDrawOptions& options,
                         const std::string& source_name) {
  if (options.max_draws < 1) {
    throw BackendError("DrawWorldRobot: max_draws must be >= 1, got " +
                       std::to_string(options.max_draws));
  }
  const collision::World empty;
  const collision::World* scene = options.scene != nullptr ? options.scene : &empty;
  // PerturbUrdf rewrites only <origin>s: every draw has the same links and meshes, so the
  // link-local geometry is loaded once, from the first draw.
  std::shared_ptr<const collision::RobotGeometry> geometry;
  const bool unperturbed = options.perturbation.sigma_t_m == 0 && options.perturbation.sigma_r_rad == 0;
  WorldDraw draw;
  for (int k = 0; k < options.max_draws; ++k) {
    PerturbationOptions p = options.perturbation;
    p.seed = RedrawSeed(options.perturbation.seed, k);
    PerturbationResult r = PerturbUrdf(urdf_xml, p, source_name);
    const ik::RobotModel world =
        ik::RobotModel::FromUrdfString(r.urdf, source_name + " (perturbed)", options.mesh_base_dir);
    if (!geometry) {
      geometry = std::make_shared<const collision::RobotGeometry>(collision::RobotGeometry::Load(world));
    }
    CollisionAudit audit(world, geometry,
                         collision::AllowedCollisionMatrix::Load(options.acm_path, &world), scene);
    const auto [colliding, pair] = audit.Judge(world.home_configuration());
    draw.draws = k + 1;
    if (!colliding) {
      draw.perturbation = std::move(r);
      draw.seed = p.seed;
      return draw;
    }
    draw.refusals.push_back(pair);
    if (unperturbed) break;  // every draw is the URDF itself
  }
  std::ostringstream msg;
  msg << source_name << ": no world robot drawn from seed " << options.perturbation.seed
      << " (sigma " << options.perturbation.sigma_t_m << " m, " << options.perturbation.sigma_r_rad
      << " rad) stands at its start in " << draw.draws << " draw(s): the last touches "
      << draw.refusals.back();
  throw BackendError(msg.str());
}

}  // namespace shelly::executor
