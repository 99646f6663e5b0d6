// Seeded perturbation of a URDF's joint origins (the thesis's miscalibrated world robot), and
// the draw of a world robot that can exist (redrawn while its start touches itself or the scene).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <memory>
#include <sstream>
#include <stdexcept>
#include <tuple>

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


// A listed joint's <origin> in the URDF text: where the joint element starts, where its
// <origin ...> tag is (npos: none) and ends, and its xyz / rpy (zero when absent).
struct OriginTag {
  size_t start = std::string::npos, tag = std::string::npos, tag_end = std::string::npos;
  Eigen::Vector3d xyz = Eigen::Vector3d::Zero(), rpy = Eigen::Vector3d::Zero();
};

OriginTag FindOrigin(const std::string& urdf, const std::string& name,
                     const std::string& source_name) {
  OriginTag o;
  // The joint element: <joint name="NAME" ...> ... </joint>.
  for (size_t p = 0; (p = urdf.find("<joint", p)) != std::string::npos; p += 6) {
    const size_t close = urdf.find('>', p);
    if (close == std::string::npos) break;
    std::string value;
    if (Attribute(urdf.substr(p, close - p), "name", &value) && value == name) {
      o.start = p;
      break;
    }
  }
  if (o.start == std::string::npos) {
    throw BackendError(source_name + ": joint '" + name + "' to perturb is not in the URDF");
  }
  const size_t end = urdf.find("</joint>", o.start);
  if (end == std::string::npos) {
    throw BackendError(source_name + ": joint '" + name + "' has no </joint>");
  }
  const size_t t = urdf.find("<origin", o.start);
  if (t != std::string::npos && t < end) {
    o.tag = t;
    o.tag_end = urdf.find('>', t);
    const std::string tag = urdf.substr(t, o.tag_end - t);
    std::string value;
    if (Attribute(tag, "xyz", &value))
      o.xyz = Parse3(value, source_name + ": joint '" + name + "' origin xyz");
    if (Attribute(tag, "rpy", &value))
      o.rpy = Parse3(value, source_name + ": joint '" + name + "' origin rpy");
  }
  return o;
}

void CheckSigmas(const PerturbationOptions& options) {
  if (!std::isfinite(options.sigma_t_m) || options.sigma_t_m < 0.0 ||
      !std::isfinite(options.sigma_r_rad) || options.sigma_r_rad < 0.0) {
    std::ostringstream msg;
    msg << "perturbation: sigma_t_m (" << options.sigma_t_m << ") and sigma_r_rad ("
        << options.sigma_r_rad << ") must be finite and >= 0";
    throw BackendError(msg.str());
  }
}

// URDF's rpy: fixed axes x, y, z (R = Rz(yaw) Ry(pitch) Rx(roll)).
Eigen::Matrix3d RpyMatrix(const Eigen::Vector3d& rpy) {
  return (Eigen::AngleAxisd(rpy.z(), Eigen::Vector3d::UnitZ()) *
          Eigen::AngleAxisd(rpy.y(), Eigen::Vector3d::UnitY()) *
          Eigen::AngleAxisd(rpy.x(), Eigen::Vector3d::UnitX()))
      .toRotationMatrix();
}

// The root path of one end frame, as the solver composes it: a fixed part (everything from
// the previous perturbed joint's motion to this joint's origin), then the perturbed origin
// (xyz, rpy as the URDF text has them) and the joint's motion at home.
struct PathStep {
  Eigen::Isometry3d X_before = Eigen::Isometry3d::Identity();
  Eigen::Vector3d xyz = Eigen::Vector3d::Zero(), rpy = Eigen::Vector3d::Zero();
  Eigen::Isometry3d X_motion = Eigen::Isometry3d::Identity();
};

struct ChainSampler {
  std::vector<PathStep> steps;                       // the perturbed joints on the path
  Eigen::Isometry3d X_after = Eigen::Isometry3d::Identity();  // the last one to the end link
  Eigen::Isometry3d X_nominal = Eigen::Isometry3d::Identity();  // the model's end at home
  std::vector<double> z;  // per sample, per step: 3 translation, 3 rotation standard normals
  double sigma_t = 0, sigma_r = 0;
  int samples = 0;

  double* Z(int s, int k) { return &z[(static_cast<size_t>(s) * steps.size() + k) * 6]; }

  // The end pose of sample s with per-transform sigmas (kt sigma_t, kr sigma_r).
  Eigen::Isometry3d End(int s, double kt, double kr) {
    Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
    for (size_t k = 0; k < steps.size(); ++k) {
      const double* zk = Z(s, static_cast<int>(k));
      Eigen::Isometry3d O = Eigen::Isometry3d::Identity();
      O.translation() = steps[k].xyz + kt * sigma_t * Eigen::Vector3d(zk[0], zk[1], zk[2]);
      O.linear() = RpyMatrix(steps[k].rpy + kr * sigma_r * Eigen::Vector3d(zk[3], zk[4], zk[5]));
      X = X * steps[k].X_before * O * steps[k].X_motion;
    }
    return X * X_after;
  }
  double Angle(const Eigen::Isometry3d& X) const {
    return Eigen::AngleAxisd(X_nominal.linear().transpose() * X.linear()).angle();
  }
  double RmsAngle(double kr) {
    double sum = 0;
    for (int s = 0; s < samples; ++s) sum += std::pow(Angle(End(s, 0, kr)), 2);
    return std::sqrt(sum / samples);
  }
  // mean |a|^2, mean a.b, mean |b|^2 of the end position error a + kt b at rotation scale kr.
  void TranslationMoments(double kr, double* A, double* C, double* B) {
    *A = *C = *B = 0;
    for (int s = 0; s < samples; ++s) {
      const Eigen::Vector3d a = End(s, 0, kr).translation() - X_nominal.translation();
      const Eigen::Vector3d b = End(s, 1, kr).translation() - X_nominal.translation() - a;
      *A += a.squaredNorm();
      *C += a.dot(b);
      *B += b.squaredNorm();
    }
    *A /= samples, *C /= samples, *B /= samples;
  }
};

// The root of g(k) = target on [lo, hi] with g(lo) < target <= g(hi), g increasing:
// Illinois regula falsi (bisection when it stalls), to a relative 1e-10 of target.
template <typename G>
double SolveIncreasing(G g, double target, double lo, double hi) {
  double glo = g(lo) - target, ghi = g(hi) - target;
  int side = 0;
  for (int it = 0; it < 200; ++it) {
    if (std::abs(ghi) <= 1e-10 * target) return hi;
    if (std::abs(glo) <= 1e-10 * target) return lo;
    double m = (lo * ghi - hi * glo) / (ghi - glo);
    if (!(m > lo && m < hi) || it % 8 == 7) m = 0.5 * (lo + hi);
    const double gm = g(m) - target;
    if (gm < 0) {
      lo = m, glo = gm;
      if (side == -1) ghi *= 0.5;
      side = -1;
    } else {
      hi = m, ghi = gm;
      if (side == 1) glo *= 0.5;
      side = 1;
    }
    if (hi - lo <= 1e-14 * hi) break;
  }
  return std::abs(glo) < std::abs(ghi) ? lo : hi;
}

// The smallest power of two k >= 1/1024 with g(k) >= target; BackendError past 2^20.
template <typename G>
double Bracket(G g, double target, const std::string& what) {
  double k = 1.0 / 1024;
  while (g(k) < target) {
    k *= 2;
    if (k > 1048576.0) throw BackendError(what);
  }
  return k;
}

double Median(std::vector<double> v) {
  if (v.empty()) return 0;
  const size_t m = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + static_cast<long>(m), v.end());
  if (v.size() % 2 == 1) return v[m];
  const double hi = v[m];
  return 0.5 * (hi + *std::max_element(v.begin(), v.begin() + static_cast<long>(m)));
}

// The link indices from the root to `link`, root first.
std::vector<int> RootPath(const ik::RobotModel& model, int link) {
  std::vector<int> path;
  for (int l = link; l >= 0;) {
    path.push_back(l);
    const int j = model.link(l).parent_joint;
    l = j < 0 ? -1 : model.joint(j).parent_link;
  }
  std::reverse(path.begin(), path.end());
  return path;
}

// Rewrites the listed joints' origins with offsets drawn at the given per-joint sigmas.
PerturbationResult Apply(const std::string& urdf_xml, const PerturbationOptions& options,
                         const std::vector<double>& sigma_t_m, const std::vector<double>& sigma_r_rad,
                         const std::string& source_name) {
  ik::SplitMix64 rng(options.seed);
  PerturbationResult result;
  result.urdf = urdf_xml;
  for (size_t j = 0; j < options.joints.size(); ++j) {
    const std::string& name = options.joints[j];
    const OriginTag o = FindOrigin(result.urdf, name, source_name);
    Eigen::Matrix<double, 6, 1> offset;
    for (int k = 0; k < 3; ++k) offset[k] = sigma_t_m[j] * TruncatedNormal(&rng);
    for (int k = 3; k < 6; ++k) offset[k] = sigma_r_rad[j] * TruncatedNormal(&rng);
    const Eigen::Vector3d xyz = o.xyz + offset.head<3>();
    const Eigen::Vector3d rpy = o.rpy + offset.tail<3>();
    const std::string origin =
        "<origin xyz=\"" + Format3(xyz) + "\" rpy=\"" + Format3(rpy) + "\"/>";
    if (o.tag == std::string::npos) {
      const size_t open_end = result.urdf.find('>', o.start);
      result.urdf.insert(open_end + 1, "\n    " + origin);
    } else {
      result.urdf.replace(o.tag, o.tag_end + 1 - o.tag, origin);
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
  result.joint_sigma_t_m = sigma_t_m;
  result.joint_sigma_r_rad = sigma_r_rad;
  return result;
}

// The per-joint sigmas of `options` (with `ef` solved for kEndFrames).
void JointSigmas(const PerturbationOptions& options, const EndFrameSigma& ef,
                 std::vector<double>* sigma_t_m, std::vector<double>* sigma_r_rad) {
  sigma_t_m->assign(options.joints.size(), options.sigma_t_m);
  sigma_r_rad->assign(options.joints.size(), options.sigma_r_rad);
  if (options.sigma_at != SigmaReading::kEndFrames) return;
  for (size_t j = 0; j < options.joints.size(); ++j) {
    for (const EndFrameChain& c : ef.chains) {
      if (std::find(c.joints.begin(), c.joints.end(), options.joints[j]) == c.joints.end())
        continue;
      (*sigma_t_m)[j] = c.scale_t * options.sigma_t_m;
      (*sigma_r_rad)[j] = c.scale_r * options.sigma_r_rad;
    }
  }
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

const char* ToString(SigmaReading reading) {
  switch (reading) {
    case SigmaReading::kPerTransform:
      return "transforms";
    case SigmaReading::kEndFrames:
      return "end-frames";
  }
  return "?";
}

bool ParseSigmaReading(const std::string& word, SigmaReading* reading) {
  for (const SigmaReading r : {SigmaReading::kPerTransform, SigmaReading::kEndFrames}) {
    if (word == ToString(r)) {
      *reading = r;
      return true;
    }
  }
  return false;
}

EndFrameSigma SolveEndFrameSigma(const std::string& urdf_xml, const PerturbationOptions& options,
                                 const std::string& source_name) {
  CheckSigmas(options);
  const ik::RobotModel model = ik::RobotModel::FromUrdfString(urdf_xml, source_name);
  const Eigen::VectorXd q_home = model.home_configuration();
  std::vector<Eigen::Isometry3d> X_home;
  model.ForwardKinematicsAllLinks(q_home, &X_home);
  auto q_of = [&](const ik::Joint& j) { return j.q_index >= 0 ? q_home[j.q_index] : 0.0; };

  EndFrameSigma ef;
  std::vector<std::vector<int>> paths;
  for (const std::string& end : options.end_frames) {
    if (!model.has_link(end))
      throw BackendError(source_name + ": end frame '" + end + "' (end-frames sigma) is not a link");
    paths.push_back(RootPath(model, model.link_index(end)));
    EndFrameChain c;
    c.end_link = end;
    ef.chains.push_back(c);
  }
  // Each listed joint goes to the chain whose path shares the deepest link with its child's.
  for (const std::string& name : options.joints) {
    const int ji = model.joint_index(name);
    const std::vector<int> own = RootPath(model, model.joint(ji).child_link);
    int best = -1, best_depth = -1;
    bool tie = false;
    for (size_t c = 0; c < paths.size(); ++c) {
      int depth = -1;
      for (size_t d = 0; d < std::min(own.size(), paths[c].size()) && own[d] == paths[c][d]; ++d)
        depth = static_cast<int>(d);
      if (depth > best_depth) {
        best = static_cast<int>(c), best_depth = depth, tie = false;
      } else if (depth == best_depth) {
        tie = true;
      }
    }
    if (best < 0 || tie) {
      throw BackendError(source_name + ": joint '" + name +
                         "' (end-frames sigma) belongs to no one end frame's chain (" +
                         (tie ? "equally deep in two" : "none") + ")");
    }
    ef.chains[best].joints.push_back(name);
  }
  std::vector<std::string> short_by;  // chains whose rotations alone exceed sigma_t
  double least_t = 0, most_r = std::numeric_limits<double>::infinity();
  for (size_t c = 0; c < ef.chains.size(); ++c) {
    EndFrameChain& chain = ef.chains[c];
    ChainSampler sm;
    sm.sigma_t = options.sigma_t_m;
    sm.sigma_r = options.sigma_r_rad;
    sm.samples = kEndFrameSamples;
    sm.X_nominal = X_home[paths[c].back()];
    Eigen::Isometry3d X_fixed = Eigen::Isometry3d::Identity();
    for (size_t d = 1; d < paths[c].size(); ++d) {
      const ik::Joint& j = model.joint(model.link(paths[c][d]).parent_joint);
      if (std::find(chain.joints.begin(), chain.joints.end(), j.name) == chain.joints.end()) {
        X_fixed = X_fixed * j.X_PJ * ik::JointMotion(j, q_of(j));
        continue;
      }
      const OriginTag o = FindOrigin(urdf_xml, j.name, source_name);
      PathStep step;
      step.X_before = X_fixed;
      step.xyz = o.xyz;
      step.rpy = o.rpy;
      step.X_motion = ik::JointMotion(j, q_of(j));
      sm.steps.push_back(step);
      X_fixed = Eigen::Isometry3d::Identity();
    }
    sm.X_after = X_fixed;
    chain.moving_joints = static_cast<int>(sm.steps.size());
    ik::SplitMix64 rng(kEndFrameSeed ^ (0x9E3779B97F4A7C15ULL * (c + 1)));
    sm.z.resize(static_cast<size_t>(sm.samples) * sm.steps.size() * 6);
    for (double& v : sm.z) v = TruncatedNormal(&rng);

    const std::string what = source_name + ": end-frames sigma, chain of '" + chain.end_link + "'";
    // The rotation scale: the end rotation depends on the rpy offsets alone.
    if (options.sigma_r_rad > 0 && chain.moving_joints > 0) {
      auto g = [&](double k) { return sm.RmsAngle(k); };
      const double hi = Bracket(g, options.sigma_r_rad,
                                what + ": no scale reaches an RMS rotation of " +
                                    std::to_string(options.sigma_r_rad) + " rad");
      chain.scale_r = SolveIncreasing(g, options.sigma_r_rad, hi > 1.0 / 1024 ? 0.5 * hi : 0.0, hi);
    }
    // The translation scale: the end position is affine in it, |a + k b|^2 = A + 2Ck + Bk^2.
    double A = 0, C = 0, B = 0;
    sm.TranslationMoments(chain.scale_r, &A, &C, &B);
    chain.rotation_only_rms_t_m = std::sqrt(A);
    const double target2 = options.sigma_t_m * options.sigma_t_m;
    if (A > target2 * (1 + 1e-12) + 1e-300) {
      // The largest sigma_r whose rotations alone leave room for sigma_t (its own bisection).
      auto floor_of = [&](double kr) {
        double a = 0, cc = 0, bb = 0;
        sm.TranslationMoments(kr, &a, &cc, &bb);
        return std::sqrt(a);
      };
      const double kr_fit = options.sigma_t_m > 0
                                ? SolveIncreasing(floor_of, options.sigma_t_m, 0.0, chain.scale_r)
                                : 0.0;
      std::ostringstream one;
      one << chain.end_link << " " << chain.rotation_only_rms_t_m << " m (sigma_r <= "
          << sm.RmsAngle(kr_fit) << " rad would fit)";
      short_by.push_back(one.str());
      least_t = std::max(least_t, chain.rotation_only_rms_t_m);
      most_r = std::min(most_r, sm.RmsAngle(kr_fit));
      continue;
    }
    if (options.sigma_t_m > 0 && chain.moving_joints > 0) {
      if (!(B > 0)) throw BackendError(what + ": the translations do not move the end frame");
      chain.scale_t = (-C + std::sqrt(std::max(0.0, C * C - B * (A - target2)))) / B;
    }
    std::vector<double> t(static_cast<size_t>(sm.samples)), r(t.size());
    double st = 0, sr = 0;
    for (int s = 0; s < sm.samples; ++s) {
      const Eigen::Isometry3d X = sm.End(s, chain.scale_t, chain.scale_r);
      t[s] = (X.translation() - sm.X_nominal.translation()).norm();
      r[s] = sm.Angle(X);
      st += t[s] * t[s];
      sr += r[s] * r[s];
    }
    chain.rms_t_m = std::sqrt(st / sm.samples);
    chain.rms_r_rad = std::sqrt(sr / sm.samples);
    chain.median_t_m = Median(t);
    chain.median_r_rad = Median(r);
  }
  if (!short_by.empty()) {
    std::ostringstream msg;
    msg << source_name << ": end-frames sigma: sigma_t " << options.sigma_t_m
        << " m is below the RMS translation that sigma_r " << options.sigma_r_rad
        << " rad's rotations alone give at home (their lever arms):";
    for (const std::string& b : short_by) msg << " " << b << ";";
    msg << " no end-frame error of this robot with one rotation factor per chain: give sigma_t >= "
        << least_t << " m, or sigma_r <= " << most_r << " rad";
    throw BackendError(msg.str());
  }
  return ef;
}

PerturbationResult PerturbUrdf(const std::string& urdf_xml, const PerturbationOptions& options,
                               const std::string& source_name) {
  CheckSigmas(options);
  EndFrameSigma ef;
  ef.chains.clear();
  if (options.sigma_at == SigmaReading::kEndFrames)
    ef = SolveEndFrameSigma(urdf_xml, options, source_name);
  std::vector<double> st, sr;
  JointSigmas(options, ef, &st, &sr);
  PerturbationResult r = Apply(urdf_xml, options, st, sr, source_name);
  r.end_frames = std::move(ef);
  return r;
}

std::string SetJointOrigins(const std::string& urdf_xml,
                            const std::vector<std::pair<std::string, Eigen::Isometry3d>>& origins,
                            const std::string& source_name) {
  std::string urdf = urdf_xml;
  for (const auto& [name, X_PJ] : origins) {
    const OriginTag o = FindOrigin(urdf, name, source_name);
    // URDF rpy: R = Rz(yaw) Ry(pitch) Rx(roll); eulerAngles(2, 1, 0) gives [yaw, pitch, roll].
    const Eigen::Vector3d ypr = X_PJ.linear().eulerAngles(2, 1, 0);
    const std::string origin = "<origin xyz=\"" + Format3(X_PJ.translation()) + "\" rpy=\"" +
                               Format3(Eigen::Vector3d(ypr.z(), ypr.y(), ypr.x())) + "\"/>";
    if (o.tag == std::string::npos) {
      urdf.insert(urdf.find('>', o.start) + 1, "\n    " + origin);
    } else {
      urdf.replace(o.tag, o.tag_end + 1 - o.tag, origin);
    }
  }
  return urdf;
}

std::uint64_t RedrawSeed(std::uint64_t seed, int k) {
  if (k < 0) throw std::invalid_argument("RedrawSeed: k must be >= 0, got " + std::to_string(k));
  if (k == 0) return seed;
  ik::SplitMix64 mix(seed ^ (0xD1B54A32D192ED03ULL * static_cast<std::uint64_t>(k)));
  mix.Next();
  return mix.Next();
}

namespace {

// The first contact the audit finds with the arm at home and the head at a grid pose over its
// joints' limits (WorldDrawOptions::head_grid), or {false, ""}.
std::pair<bool, std::string> HeadRangeContact(const ik::RobotModel& world,
                                              const WorldDrawOptions& options,
                                              CollisionAudit* audit) {
  std::vector<int> qi;
  for (const std::string& name : options.head_joints) {
    const ik::Joint& j = world.joint(world.joint_index(name));
    if (j.q_index < 0) throw BackendError("DrawWorldRobot: head joint '" + name + "' does not move");
    if (!std::isfinite(j.lower) || !std::isfinite(j.upper))
      throw BackendError("DrawWorldRobot: head joint '" + name + "' has no finite limits");
    qi.push_back(j.q_index);
  }
  Eigen::VectorXd q = world.home_configuration();
  const Eigen::VectorXd lo = world.lower_limits(), hi = world.upper_limits();
  const int n = options.head_grid;
  std::vector<int> at(qi.size(), 0);
  for (;;) {
    for (size_t d = 0; d < qi.size(); ++d)
      q[qi[d]] = lo[qi[d]] + (hi[qi[d]] - lo[qi[d]]) * at[d] / (n - 1);
    auto [colliding, pair] = audit->Judge(q);
    if (colliding) {
      std::ostringstream where;
      where << pair << " at";
      for (size_t d = 0; d < qi.size(); ++d) where << " " << options.head_joints[d] << " " << q[qi[d]];
      return {true, where.str()};
    }
    size_t d = 0;
    while (d < at.size() && ++at[d] == n) at[d++] = 0;
    if (d == at.size()) return {false, ""};
  }
}

}  // namespace

WorldDraw DrawWorldRobot(const std::string& urdf_xml, const WorldDrawOptions& options,
                         const std::string& source_name) {
  if (options.max_draws < 1) {
    throw BackendError("DrawWorldRobot: max_draws must be >= 1, got " +
                       std::to_string(options.max_draws));
  }
  if (options.head_grid < 0 || options.head_grid == 1) {
    throw BackendError("DrawWorldRobot: head_grid must be 0 or >= 2, got " +
                       std::to_string(options.head_grid));
  }
  const collision::World empty;
  const collision::World* scene = options.scene != nullptr ? options.scene : &empty;
  // PerturbUrdf rewrites only <origin>s: every draw has the same links and meshes, so the
  // link-local geometry is loaded once, from the first draw.
  std::shared_ptr<const collision::RobotGeometry> geometry;
  const bool unperturbed = options.perturbation.sigma_t_m == 0 && options.perturbation.sigma_r_rad == 0;
  CheckSigmas(options.perturbation);
  EndFrameSigma ef;  // solved once: every draw has the same scales
  if (options.perturbation.sigma_at == SigmaReading::kEndFrames)
    ef = SolveEndFrameSigma(urdf_xml, options.perturbation, source_name);
  std::vector<double> sigma_t, sigma_r;
  JointSigmas(options.perturbation, ef, &sigma_t, &sigma_r);
  WorldDraw draw;
  for (int k = 0; k < options.max_draws; ++k) {
    PerturbationOptions p = options.perturbation;
    p.seed = RedrawSeed(options.perturbation.seed, k);
    PerturbationResult r = Apply(urdf_xml, p, sigma_t, sigma_r, source_name);
    r.end_frames = ef;
    const ik::RobotModel world =
        ik::RobotModel::FromUrdfString(r.urdf, source_name + " (perturbed)", options.mesh_base_dir);
    if (!geometry) {
      geometry = std::make_shared<const collision::RobotGeometry>(collision::RobotGeometry::Load(world));
    }
    CollisionAudit audit(world, geometry,
                         collision::AllowedCollisionMatrix::Load(options.acm_path, &world), scene);
    auto [colliding, pair] = audit.Judge(world.home_configuration());
    if (!colliding && options.head_grid > 0) std::tie(colliding, pair) = HeadRangeContact(world, options, &audit);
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
