#include "shelly/executor/execute.h"

#include <algorithm>
#include <cmath>
#include <optional>
#include <set>
#include <sstream>
#include <stdexcept>
#include <string>

namespace shelly::executor {

const char* ToString(ExecutionStatus status) {
  switch (status) {
    case ExecutionStatus::kOk:
      return "ok";
    case ExecutionStatus::kTrackingError:
      return "tracking_error";
    case ExecutionStatus::kPredictedCollision:
      return "predicted_collision";
    case ExecutionStatus::kTimeout:
      return "timeout";
    case ExecutionStatus::kInvalidInput:
      return "invalid_input";
  }
  return "unknown";
}

namespace {

bool Positive(double x) { return std::isfinite(x) && x > 0.0; }

ExecutionReport Invalid(const std::string& message) {
  ExecutionReport r;
  r.status = ExecutionStatus::kInvalidInput;
  r.message = message;
  return r;
}

}  // namespace

ExecutionReport ExecuteTrajectory(ArmBackend* backend, const planning::Trajectory& trajectory,
                                  const ExecutionOptions& o) {
  if (backend == nullptr) return Invalid("backend is null");
  if (!Positive(o.control_dt_s)) return Invalid("control_dt_s must be finite and > 0");
  if (!Positive(o.tracking_tolerance_rad))
    return Invalid("tracking_tolerance_rad must be finite and > 0");
  if (!Positive(o.goal_tolerance_rad)) return Invalid("goal_tolerance_rad must be finite and > 0");
  if (!Positive(o.timeout_s)) return Invalid("timeout_s must be finite and > 0");
  if (o.checker != nullptr) {
    if (!Positive(o.check_dt_s)) return Invalid("check_dt_s must be finite and > 0");
    if (!Positive(o.check_max_step_m)) return Invalid("check_max_step_m must be finite and > 0");
    if (!std::isfinite(o.lookahead_s) || o.lookahead_s < o.control_dt_s) {
      return Invalid("lookahead_s must be finite and >= control_dt_s");
    }
  }
  const int n = trajectory.num_joints();
  if (n == 0 || trajectory.samples().empty()) return Invalid("the trajectory is empty");
  if (static_cast<int>(o.joint_names.size()) != n) {
    std::ostringstream msg;
    msg << "joint_names has " << o.joint_names.size() << " names; the trajectory has " << n
        << " joints";
    return Invalid(msg.str());
  }
  std::vector<int> motor(n);
  std::set<std::string> seen;
  for (int j = 0; j < n; ++j) {
    motor[j] = backend->motor_index(o.joint_names[j]);
    if (motor[j] < 0)
      return Invalid("joint_names: '" + o.joint_names[j] + "' is not a motor of the back-end");
    if (!seen.insert(o.joint_names[j]).second)
      return Invalid("joint_names: '" + o.joint_names[j] + "' listed twice");
  }
  const bool play = !o.backlash_rad.empty();
  Eigen::VectorXd band;
  if (play) {
    if (static_cast<int>(o.backlash_rad.size()) != n)
      return Invalid("backlash_rad has " + std::to_string(o.backlash_rad.size()) +
                     " values; the trajectory has " + std::to_string(n) + " joints");
    band.resize(n);
    for (int j = 0; j < n; ++j) {
      if (!std::isfinite(o.backlash_rad[j]) || o.backlash_rad[j] < 0.0)
        return Invalid("backlash_rad: '" + o.joint_names[j] + "' must be finite and >= 0");
      band[j] = o.backlash_rad[j];
    }
    if (o.output_rad.size() != 0 && o.output_rad.size() != n)
      return Invalid("output_rad has " + std::to_string(o.output_rad.size()) +
                     " values; the trajectory has " + std::to_string(n) + " joints");
  } else if (o.output_rad.size() != 0) {
    return Invalid("output_rad is given without backlash_rad");
  }
  if (o.checker != nullptr && o.checker->chain().joint_names() != o.joint_names) {
    return Invalid("joint_names differ from the collision checker's chain joints (" +
                   o.checker->chain().root_link() + " -> " + o.checker->chain().tip_link() + ")");
  }
  const auto& params = backend->motors();
  const double T = trajectory.duration_s();
  // Command times t_k = k * dt (k >= 1), the last one at the duration.
  const long steps = std::max(1L, static_cast<long>(std::ceil(T / o.control_dt_s - 1e-9)));
  auto command_time = [&](long k) {
    return k >= steps ? T : static_cast<double>(k) * o.control_dt_s;
  };
  Eigen::VectorXd q(n);
  for (long k = 0; k <= steps; ++k) {
    const double t = command_time(k);
    trajectory.Sample(t, &q, nullptr, nullptr);
    for (int j = 0; j < n; ++j) {
      const MotorParams& p = params[motor[j]];
      if (!std::isfinite(q[j]) || q[j] < p.min_position_rad || q[j] > p.max_position_rad) {
        std::ostringstream msg;
        msg.precision(17);
        msg << "joint '" << p.name << "': the trajectory reaches " << q[j] << " rad at t = " << t
            << " s, outside its limits [" << p.min_position_rad << ", " << p.max_position_rad
            << "]";
        ExecutionReport r = Invalid(msg.str());
        r.failed_joint = p.name;
        r.failure_time_s = t;
        return r;
      }
    }
  }
  std::vector<MotorState> states;
  backend->States(&states);
  trajectory.Sample(0.0, &q, nullptr, nullptr);
  for (int j = 0; j < n; ++j) {
    if (std::abs(states[motor[j]].position_rad - q[j]) > o.tracking_tolerance_rad) {
      std::ostringstream msg;
      msg.precision(17);
      msg << "joint '" << o.joint_names[j] << "': the trajectory starts at " << q[j]
          << " rad, the encoder reads " << states[motor[j]].position_rad
          << " (more than tracking_tolerance_rad apart)";
      ExecutionReport r = Invalid(msg.str());
      r.failed_joint = o.joint_names[j];
      r.failure_time_s = 0.0;
      return r;
    }
  }

  // The outputs at the start: given, or at the encoders; each within half its band of them.
  Eigen::VectorXd output(n);
  for (int j = 0; j < n; ++j) output[j] = states[motor[j]].position_rad;
  if (play && o.output_rad.size() == n) {
    for (int j = 0; j < n; ++j) {
      if (!std::isfinite(o.output_rad[j]) ||
          std::abs(o.output_rad[j] - output[j]) > 0.5 * band[j] + 1e-9) {
        std::ostringstream msg;
        msg.precision(17);
        msg << "output_rad: '" << o.joint_names[j] << "' is " << o.output_rad[j]
            << " rad, more than half its band from the encoder " << output[j];
        return Invalid(msg.str());
      }
    }
    output = o.output_rad;
  }

  ExecutionReport r;
  r.status = ExecutionStatus::kOk;
  const double t_start = backend->time_s();
  const int m = backend->num_motors();
  Eigen::VectorXd targets(m), speeds(m);
  for (int i = 0; i < m; ++i) {
    targets[i] = states[i].position_rad;  // the other motors are held where they are
    speeds[i] = params[i].max_velocity_rad_s;
  }
  // q_a: the state the look-ahead checked last (with play: the outputs the dead-band predicts
  // there).
  Eigen::VectorXd q_a(n), q_b(n);
  auto timed_out = [&]() { return backend->time_s() - t_start > o.timeout_s; };
  auto finish = [&](ExecutionStatus s, const std::string& message) {
    if (play && o.checker != nullptr) r.predicted_output_rad = q_a;
    r.status = s;
    r.message = message;
    r.duration_s = backend->time_s() - t_start;
    return r;
  };

  // Collision look-ahead: [0, checked_until] is known free.
  std::optional<collision::CollisionChecker::Context> context;
  if (o.checker != nullptr) context.emplace(o.checker->MakeContext());
  double checked_until = 0.0;
  trajectory.Sample(0.0, &q_a, nullptr, nullptr);
  if (play) q_a = DeadBandOutput(output, q_a, band);
  bool collision_ahead = false;
  auto check_ahead = [&](double horizon) {
    while (!collision_ahead && checked_until < horizon) {
      const double t_next = std::min(checked_until + o.check_dt_s, T);
      trajectory.Sample(t_next, &q_b, nullptr, nullptr);
      if (play) q_b = DeadBandOutput(q_a, q_b, band);
      const collision::MotionResult mr =
          o.checker->CheckMotion(q_a, q_b, o.check_max_step_m, &*context);
      ++r.collision_checks;
      if (!mr.valid) {
        collision_ahead = true;
        r.failure_time_s = checked_until + mr.t_first_collision * (t_next - checked_until);
        r.collision_bodies = o.checker->body_name(mr.collision.first.body_a, *context) + " / " +
                             o.checker->body_name(mr.collision.first.body_b, *context);
        return;
      }
      checked_until = t_next;
      q_a = q_b;
      if (checked_until >= T) return;
    }
  };

  double t_prev = 0.0;
  for (long k = 1; k <= steps; ++k) {
    const double t = command_time(k);
    if (o.checker != nullptr) {
      if (T == 0.0) {  // a single state: check it alone
        if (!collision_ahead && checked_until == 0.0 && r.collision_checks == 0) {
          const collision::MotionResult mr =
              o.checker->CheckMotion(q_a, q_a, o.check_max_step_m, &*context);
          ++r.collision_checks;
          if (!mr.valid) {
            collision_ahead = true;
            r.failure_time_s = 0.0;
            r.collision_bodies = o.checker->body_name(mr.collision.first.body_a, *context) + " / " +
                                 o.checker->body_name(mr.collision.first.body_b, *context);
          }
        }
      } else {
        check_ahead(std::min(t + o.lookahead_s, T));
      }
      if (collision_ahead) break;
    }
    trajectory.Sample(t, &q, nullptr, nullptr);
    for (int j = 0; j < n; ++j) targets[motor[j]] = q[j];
    backend->SetPositions(targets, speeds);
    ++r.commands;
    r.stop_time_s = t;
    backend->Advance(t > t_prev ? t - t_prev : o.control_dt_s);
    t_prev = t;
    backend->States(&states);
    for (int j = 0; j < n; ++j) {
      const double e = std::abs(states[motor[j]].position_rad - q[j]);
      r.max_tracking_error_rad = std::max(r.max_tracking_error_rad, e);
      if (e > o.tracking_tolerance_rad) {
        r.failed_joint = o.joint_names[j];
        r.failure_time_s = t;
        for (int i = 0; i < m; ++i) targets[i] = states[i].position_rad;
        backend->SetPositions(targets, speeds);  // stop where the motors are
        ++r.commands;
        std::ostringstream msg;
        msg << "joint '" << o.joint_names[j] << "' is " << e << " rad from its command at t = " << t
            << " s (tolerance " << o.tracking_tolerance_rad << ")";
        return finish(ExecutionStatus::kTrackingError, msg.str());
      }
    }
    if (timed_out()) {
      r.failure_time_s = t;
      return finish(ExecutionStatus::kTimeout, "not done within timeout_s of back-end time");
    }
  }

  // Settle on the last command: the goal, or the last free state before a predicted collision.
  for (;;) {
    backend->States(&states);
    bool done = true;
    for (int j = 0; j < n; ++j) {
      const MotorState& s = states[motor[j]];
      if (s.moving || std::abs(s.position_rad - targets[motor[j]]) > o.goal_tolerance_rad)
        done = false;
    }
    if (done) break;
    if (timed_out()) {
      if (r.failure_time_s < 0.0) r.failure_time_s = T;
      return finish(ExecutionStatus::kTimeout, "the motors did not settle within timeout_s");
    }
    backend->Advance(o.control_dt_s);
  }
  if (collision_ahead) {
    std::ostringstream msg;
    msg << "predicted collision " << r.collision_bodies << " at t = " << r.failure_time_s
        << " s; stopped after the command for t = " << r.stop_time_s << " s";
    return finish(ExecutionStatus::kPredictedCollision, msg.str());
  }
  return finish(ExecutionStatus::kOk, "");
}

Eigen::VectorXd DeadBandOutput(const Eigen::VectorXd& output, const Eigen::VectorXd& motor,
                               const Eigen::VectorXd& band_rad) {
  Eigen::VectorXd o = output;
  for (int j = 0; j < o.size(); ++j)
    o[j] = std::clamp(o[j], motor[j] - 0.5 * band_rad[j], motor[j] + 0.5 * band_rad[j]);
  return o;
}

std::vector<Eigen::VectorXd> BacklashCompensatedPath(const std::vector<Eigen::VectorXd>& path,
                                                     const Eigen::VectorXd& encoders,
                                                     const Eigen::VectorXd& output,
                                                     const Eigen::VectorXd& band_rad) {
  if (path.empty()) throw std::invalid_argument("BacklashCompensatedPath: path is empty");
  const Eigen::Index n = encoders.size();
  if (output.size() != n || band_rad.size() != n)
    throw std::invalid_argument("BacklashCompensatedPath: encoders, output and band_rad differ in size");
  for (size_t k = 0; k < path.size(); ++k)
    if (path[k].size() != n || !path[k].allFinite())
      throw std::invalid_argument("BacklashCompensatedPath: path[" + std::to_string(k) +
                                  "] has the wrong size or a non-finite value");
  for (Eigen::Index j = 0; j < n; ++j) {
    if (!std::isfinite(encoders[j]) || !std::isfinite(output[j]))
      throw std::invalid_argument("BacklashCompensatedPath: encoders / output: joint " +
                                  std::to_string(j) + " is not finite");
    if (!std::isfinite(band_rad[j]) || band_rad[j] < 0)
      throw std::invalid_argument("BacklashCompensatedPath: band_rad: joint " + std::to_string(j) +
                                  " must be finite and >= 0");
    if (std::abs(output[j] - encoders[j]) > 0.5 * band_rad[j] + 1e-9)
      throw std::invalid_argument("BacklashCompensatedPath: output: joint " + std::to_string(j) +
                                  " is more than half its band from its encoder");
  }
  constexpr double kStill = 1e-12;
  // side[j]: the side of its band the motor pushes from (+1: the motor above the output);
  // 0 until the joint first moves (its motor stays where it is).
  Eigen::VectorXd side = Eigen::VectorXd::Zero(n);
  for (size_t k = 1; k < path.size(); ++k)
    for (Eigen::Index j = 0; j < n; ++j) {
      const double d = path[k][j] - path[k - 1][j];
      if (side[j] == 0 && std::abs(d) > kStill) side[j] = d > 0 ? 1.0 : -1.0;
    }
  auto motor_at = [&](const Eigen::VectorXd& out_k, const Eigen::VectorXd& s, const Eigen::VectorXd& m_still) {
    Eigen::VectorXd m = m_still;
    for (Eigen::Index j = 0; j < n; ++j)
      if (s[j] != 0) m[j] = out_k[j] + 0.5 * s[j] * band_rad[j];
    return m;
  };
  std::vector<Eigen::VectorXd> motors{encoders};
  Eigen::VectorXd out_k = output;
  Eigen::VectorXd m = motor_at(out_k, side, encoders);  // the take-up
  auto push = [&](const Eigen::VectorXd& w) {  // consecutive equal waypoints are one
    if ((w - motors.back()).cwiseAbs().maxCoeff() > 0) motors.push_back(w);
  };
  push(m);
  for (size_t k = 1; k < path.size(); ++k) {
    const Eigen::VectorXd d = path[k] - path[k - 1];
    bool reverse = false;
    Eigen::VectorXd s = side;
    for (Eigen::Index j = 0; j < n; ++j) {
      if (std::abs(d[j]) <= kStill) continue;
      const double sj = d[j] > 0 ? 1.0 : -1.0;
      if (sj != s[j]) {
        s[j] = sj;
        reverse = true;
      }
    }
    if (reverse) {  // only the reversing motors cross their bands; the outputs stay
      side = s;
      m = motor_at(out_k, side, m);
      push(m);
    }
    out_k += d;
    m = motor_at(out_k, side, m);
    push(m);
  }
  return motors;
}

}  // namespace shelly::executor
