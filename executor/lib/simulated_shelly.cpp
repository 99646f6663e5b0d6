#include "shelly/executor/simulated_shelly.h"

#include <cmath>
#include <set>
#include <sstream>
#include <utility>

namespace shelly::executor {

std::vector<std::string> DefaultMotorJoints() {
  return {"rightShoulder1", "rightShoulder2", "rightShoulder3", "rightElbow",  "rightForeArm",
          "rightWrist1",    "rightWrist2",    "rightFinger1",   "rightFinger2"};
}

std::map<std::string, double> DefaultBacklash() {
  std::map<std::string, double> b;
  for (const char* j :
       {"rightShoulder1", "rightShoulder2", "rightShoulder3", "rightElbow", "rightForeArm"}) {
    b[j] = kFaulhaberBacklashRad;
  }
  for (const char* j : {"rightWrist1", "rightWrist2", "rightFinger1", "rightFinger2"}) {
    b[j] = kDynamixelBacklashRad;
  }
  return b;
}

std::vector<std::string> DefaultHeadJoints() { return {"head_yaw_joint", "head_pitch_joint"}; }

namespace {

// The motor parameters of a revolute joint with a positive velocity limit, and its q index.
MotorParams MotorOf(const ik::RobotModel& world, const std::string& name, int* q_index) {
  int j = -1;
  try {
    j = world.joint_index(name);
  } catch (const ik::ModelError&) {
    throw BackendError("motor joint '" + name + "' is not a joint of the world robot '" +
                       world.name() + "'");
  }
  const ik::Joint& joint = world.joint(j);
  if (joint.type != ik::JointType::kRevolute) {
    throw BackendError("motor joint '" + name + "' is not a revolute joint with limits");
  }
  if (!(joint.velocity > 0.0) || !std::isfinite(joint.velocity)) {
    throw BackendError("motor joint '" + name + "': URDF velocity limit must be finite and > 0");
  }
  *q_index = joint.q_index;
  return {name, joint.lower, joint.upper, joint.velocity};
}

// One constant-speed step of a motor and its dead-band output.
void StepMotor(double target, double speed, double half_band, double dt_s, double* motor,
               double* velocity, double* out) {
  const double d = target - *motor;
  const double step = speed * dt_s;
  const double next = std::abs(d) <= step ? target : *motor + std::copysign(step, d);
  *velocity = (next - *motor) / dt_s;
  *motor = next;
  // The dead-band: the output follows only once the motor is more than half a band away.
  if (next - *out > half_band) *out = next - half_band;
  if (next - *out < -half_band) *out = next + half_band;
}

}  // namespace

SimulatedShelly::SimulatedShelly(ik::RobotModel world, SimulatedShellyOptions options)
    : world_(std::move(world)) {
  const int n = static_cast<int>(options.motor_joints.size());
  std::set<std::string> seen;
  for (const std::string& name : options.motor_joints) {
    if (!seen.insert(name).second) throw BackendError("motor joint '" + name + "' listed twice");
    int q = -1;
    params_.push_back(MotorOf(world_, name, &q));
    q_index_.push_back(q);
  }
  band_ = Eigen::VectorXd::Zero(n);
  for (const auto& [name, b] : options.backlash_rad) {
    int i = -1;
    for (int k = 0; k < n; ++k) {
      if (params_[k].name == name) i = k;
    }
    if (i < 0) throw BackendError("backlash for '" + name + "', which is not a motor joint");
    if (!std::isfinite(b) || b < 0.0) {
      std::ostringstream msg;
      msg << "backlash of '" << name << "' must be finite and >= 0 rad, got " << b;
      throw BackendError(msg.str());
    }
    band_[i] = b;
  }
  if (options.initial_q.size() == 0) {
    q_true_ = world_.home_configuration();
  } else {
    if (options.initial_q.size() != world_.num_positions()) {
      std::ostringstream msg;
      msg << "initial_q has " << options.initial_q.size() << " values; the world robot has "
          << world_.num_positions() << " joints";
      throw BackendError(msg.str());
    }
    q_true_ = options.initial_q;
  }
  for (int k = 0; k < world_.num_positions(); ++k) {
    const ik::Joint& joint = world_.movable_joint(k);
    if (!std::isfinite(q_true_[k]) || q_true_[k] < joint.lower || q_true_[k] > joint.upper) {
      std::ostringstream msg;
      msg.precision(17);
      msg << "initial_q: joint '" << joint.name << "' at " << q_true_[k] << " outside ["
          << joint.lower << ", " << joint.upper << "]";
      throw BackendError(msg.str());
    }
  }
  motor_.resize(n);
  for (int i = 0; i < n; ++i) motor_[i] = q_true_[q_index_[i]];
  target_ = motor_;
  speed_.resize(n);
  for (int i = 0; i < n; ++i) speed_[i] = params_[i].max_velocity_rad_s;
  velocity_ = Eigen::VectorXd::Zero(n);

  // The head's motors.
  for (const std::string& name : options.head_joints) {
    if (!seen.insert(name).second) throw BackendError("motor joint '" + name + "' listed twice");
    int q = -1;
    head_.params.push_back(MotorOf(world_, name, &q));
    head_.q_index.push_back(q);
  }
  const int nh = static_cast<int>(head_.params.size());
  head_.band = Eigen::VectorXd::Zero(nh);
  for (const auto& [name, b] : options.head_backlash_rad) {
    int i = -1;
    for (int k = 0; k < nh; ++k) {
      if (head_.params[k].name == name) i = k;
    }
    if (i < 0) throw BackendError("head backlash for '" + name + "', which is not a head motor");
    if (!std::isfinite(b) || b < 0.0) {
      std::ostringstream msg;
      msg << "head backlash of '" << name << "' must be finite and >= 0 rad, got " << b;
      throw BackendError(msg.str());
    }
    head_.band[i] = b;
  }
  head_.motor.resize(nh);
  for (int i = 0; i < nh; ++i) head_.motor[i] = q_true_[head_.q_index[i]];
  head_.target = head_.motor;
  head_.speed.resize(nh);
  for (int i = 0; i < nh; ++i) head_.speed[i] = head_.params[i].max_velocity_rad_s;
  head_.velocity = Eigen::VectorXd::Zero(nh);
}

void SimulatedShelly::SetHeadPositions(const Eigen::VectorXd& targets_rad,
                                       const Eigen::VectorXd& max_speeds_rad_s) {
  const int n = num_head_motors();
  if (targets_rad.size() != n || max_speeds_rad_s.size() != n) {
    std::ostringstream msg;
    msg << "head targets (" << targets_rad.size() << ") and max speeds ("
        << max_speeds_rad_s.size() << ") must have one value per head motor (" << n << ")";
    throw BackendError(msg.str());
  }
  for (int i = 0; i < n; ++i) {
    const MotorParams& m = head_.params[i];
    const double q = targets_rad[i], v = max_speeds_rad_s[i];
    if (!std::isfinite(q) || q < m.min_position_rad || q > m.max_position_rad) {
      std::ostringstream msg;
      msg.precision(17);
      msg << "joint '" << m.name << "': target " << q << " rad outside its limits ["
          << m.min_position_rad << ", " << m.max_position_rad << "]";
      throw BackendError(msg.str());
    }
    if (!std::isfinite(v) || v <= 0.0 || v > m.max_velocity_rad_s) {
      std::ostringstream msg;
      msg.precision(17);
      msg << "joint '" << m.name << "': max speed " << v << " rad/s not in (0, "
          << m.max_velocity_rad_s << "] (its velocity limit)";
      throw BackendError(msg.str());
    }
  }
  head_.target = targets_rad;
  head_.speed = max_speeds_rad_s;
}

void SimulatedShelly::HeadStates(std::vector<MotorState>* states) const {
  states->resize(head_.params.size());
  for (int i = 0; i < head_.motor.size(); ++i) {
    (*states)[i] = {head_.motor[i], head_.velocity[i], head_.motor[i] != head_.target[i]};
  }
}

void SimulatedShelly::SetPositions(const Eigen::VectorXd& targets_rad,
                                   const Eigen::VectorXd& max_speeds_rad_s) {
  CheckCommand(targets_rad, max_speeds_rad_s);
  target_ = targets_rad;
  speed_ = max_speeds_rad_s;
}

void SimulatedShelly::States(std::vector<MotorState>* states) const {
  states->resize(params_.size());
  for (int i = 0; i < motor_.size(); ++i) {
    (*states)[i] = {motor_[i], velocity_[i], motor_[i] != target_[i]};
  }
}

void SimulatedShelly::Advance(double dt_s) {
  if (!std::isfinite(dt_s) || dt_s <= 0.0) {
    std::ostringstream msg;
    msg << "Advance: dt_s must be finite and > 0, got " << dt_s;
    throw BackendError(msg.str());
  }
  for (int i = 0; i < motor_.size(); ++i) {
    StepMotor(target_[i], speed_[i], 0.5 * band_[i], dt_s, &motor_[i], &velocity_[i],
              &q_true_[q_index_[i]]);
  }
  for (int i = 0; i < head_.motor.size(); ++i) {
    StepMotor(head_.target[i], head_.speed[i], 0.5 * head_.band[i], dt_s, &head_.motor[i],
              &head_.velocity[i], &q_true_[head_.q_index[i]]);
  }
  time_s_ += dt_s;
}

Eigen::Isometry3d SimulatedShelly::TrueLinkPose(const std::string& link) const {
  const int l = world_.link_index(link);
  world_.ForwardKinematicsAllLinks(q_true_, &X_RL_);
  return X_RL_[l];
}

}  // namespace shelly::executor
