// Z1Robot: the I/O thread streams joint-position commands at the SDK rate and
// collects states; step() shapes the 30 Hz action into a velocity-limited
// segment the I/O thread interpolates. Safety rules are documented in the header.
#include "clap/robot/z1_robot.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <stdexcept>
#include <thread>

#include "clap/sim/fovea.h"
#include "udp_socket.h"

namespace clap::robot {

namespace {
using Clock = std::chrono::steady_clock;
double to_s(Clock::time_point t) { return std::chrono::duration<double>(t.time_since_epoch()).count(); }
Clock::time_point from_s(double s) {
  return Clock::time_point(std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(s)));
}
double now_s() { return to_s(Clock::now()); }

JointVector measured_q(const z1::RecvState& s) {
  JointVector q{};
  for (int j = 0; j < kNumArmJoints; ++j) q[j] = s.joint_state[j].Pos;
  return q;
}
}  // namespace

void Z1Config::validate() const {
  auto bad = [](const std::string& what) { throw std::invalid_argument("Z1Config: " + what); };
  if (ctrl_port == 0) bad("ctrl_port must be set (z1_ctrl listens on 8071)");
  if (!(io_hz >= 50.0 && io_hz <= 2000.0)) bad("io_hz must be in [50, 2000], got " + std::to_string(io_hz));
  if (!(control_hz > 0.0 && control_hz < io_hz)) bad("control_hz must be in (0, io_hz)");
  if (!(state_timeout_s > 1.0 / io_hz)) bad("state_timeout_s must exceed one I/O period");
  if (!sim::is_valid_fovea_zoom(fovea_zoom))
    bad("fovea_zoom must be 0 (no fovea) or in [1, 16], got " + std::to_string(fovea_zoom));
  if (fovea_px < 1) bad("fovea_px must be >= 1");
  if (!(max_first_offset_rad > 0.0)) bad("max_first_offset_rad must be > 0");
  if (!(max_joint_speed > 0.0)) bad("max_joint_speed must be > 0");
  if (mode != z1::ArmFsmState::kLowCmd && mode != z1::ArmFsmState::kJointCtrl)
    bad("mode must be LOWCMD or JOINTCTRL, got " + std::string(z1::to_string(mode)));
  for (int j = 0; j < kNumArmJoints; ++j) {
    if (!(q_min[j] < q_max[j])) bad("q_min must be below q_max for joint" + std::to_string(j + 1));
    if (!(kp[j] >= 0 && kw[j] >= 0 && hold_kp[j] >= 0 && hold_kw[j] >= 0))
      bad("gains must be >= 0 (joint" + std::to_string(j + 1) + ")");
  }
}

Z1Robot::Z1Robot(Z1Config config) : cfg_(std::move(config)) {
  cfg_.validate();
  (void)detail::make_address(cfg_.host, cfg_.ctrl_port);  // throws on a bad host
  socket_ = std::make_unique<detail::UdpSocket>(cfg_.bind_host, cfg_.state_port);
  io_thread_ = std::thread([this] { io_loop(); });
}

Z1Robot::~Z1Robot() {
  running_ = false;
  if (io_thread_.joinable()) io_thread_.join();
}

RobotSchema Z1Robot::schema() const {
  RobotSchema s;
  s.name = "unitree-z1";
  s.q_min = cfg_.q_min;
  s.q_max = cfg_.q_max;
  s.control_hz = cfg_.control_hz;
  s.image_width = 0;  // no camera backend yet (devices.h)
  s.image_height = 0;
  return s;
}

std::uint16_t Z1Robot::state_port() const { return socket_->port(); }

bool Z1Robot::state_fresh(double t) const { return have_state_ && t - state_time_s_ <= cfg_.state_timeout_s; }

JointVector Z1Robot::setpoint_at(double t) const {
  const double period = 1.0 / cfg_.control_hz;
  const double a = std::clamp((t - seg_t0_) / period, 0.0, 1.0);
  JointVector q{};
  for (int j = 0; j < kNumArmJoints; ++j) q[j] = seg_from_[j] + a * (seg_to_[j] - seg_from_[j]);
  return q;
}

void Z1Robot::latch_fault(double t) {
  // Freeze the setpoint where it is at this instant: the hold is at the last
  // commanded position, not at a target the interpolation had not reached.
  seg_from_ = seg_to_ = setpoint_at(t);
  seg_t0_ = t;
  fault_ = true;
}

void Z1Robot::io_loop() {
  const sockaddr_in ctrl = detail::make_address(cfg_.host, cfg_.ctrl_port);
  const auto dt = std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(1.0 / cfg_.io_hz));
  auto deadline = Clock::now();
  while (running_) {
    // 1. The command for this tick.
    z1::SendCmd cmd = z1::make_command(z1::ArmFsmState::kPassive, false);
    {
      std::lock_guard lk(mu_);
      const double t = now_s();
      if (have_state_ && !state_fresh(t) && !fault_) latch_fault(t);
      if (have_setpoint_) {
        cmd = z1::make_command(cfg_.mode, true);
        const JointVector q = fault_ ? seg_to_ : setpoint_at(t);
        const auto& kp = fault_ ? cfg_.hold_kp : cfg_.kp;
        const auto& kw = fault_ ? cfg_.hold_kw : cfg_.kw;
        for (int j = 0; j < kNumArmJoints; ++j) {
          auto& jc = cmd.value.joint_cmd[j];
          jc.Pos = static_cast<float>(q[j]);
          jc.W = 0.0f;
          jc.T = 0.0f;
          jc.K_P = kp[j];
          jc.K_W = kw[j];
        }
        // Joint 7 (stock gripper) is not ours: zero gains, its own position.
        cmd.value.joint_cmd[6] = {0.0f, 0.0f, gripper_pos_, 0.0f, 0.0f};
      }
    }
    const auto bytes = z1::encode(cmd);
    const bool sent = socket_->send_to(ctrl, bytes);
    // 2. Read states until the next deadline (absolute: ros2_control's sleeping policy).
    // A tick that starts after its deadline is an overrun; more than a period
    // late restarts the schedule instead of bursting catch-up commands.
    deadline += dt;
    const auto now = Clock::now();
    if (now > deadline) {
      std::lock_guard lk(mu_);
      ++stats_.io_overruns;
      if (now > deadline + dt) deadline = now + dt;
    }
    {
      std::lock_guard lk(mu_);
      if (sent) ++stats_.commands_sent;
    }
    while (running_) {
      auto dg = socket_->receive_until(deadline);
      if (!dg) break;
      auto st = z1::decode_state(*dg);
      std::lock_guard lk(mu_);
      if (!st) {
        ++stats_.bad_datagrams;
        continue;
      }
      state_ = *st;
      state_time_s_ = now_s();
      history_[history_next_ % kHistory] = {state_time_s_, measured_q(*st)};
      ++history_next_;
      ++stats_.states_received;
      gripper_pos_ = st->joint_state[6].Pos;
      if (!have_state_) {
        // Hold where the arm was measured until the first accepted command.
        have_state_ = true;
        seg_from_ = seg_to_ = measured_q(*st);
        seg_t0_ = state_time_s_;
        have_setpoint_ = true;
        last_applied_.q_target = seg_to_;
      }
    }
  }
}

JointVector Z1Robot::q_at(double t) const {
  // Linear interpolation between the two received states around t; before the
  // kept history the oldest state, after the newest the newest (no extrapolation).
  const std::size_t n = std::min<std::size_t>(history_next_, kHistory);
  const auto& newest = history_[(history_next_ - 1) % kHistory];
  if (t >= newest.time_s || n == 1) return newest.q;
  for (std::size_t i = 1; i < n; ++i) {
    const auto& later = history_[(history_next_ - i) % kHistory];
    const auto& earlier = history_[(history_next_ - i - 1) % kHistory];
    if (t >= earlier.time_s) {
      const double span = later.time_s - earlier.time_s;
      const double a = span > 0 ? (t - earlier.time_s) / span : 1.0;
      JointVector q{};
      for (int j = 0; j < kNumArmJoints; ++j) q[j] = earlier.q[j] + a * (later.q[j] - earlier.q[j]);
      return q;
    }
  }
  return history_[(history_next_ - n) % kHistory].q;
}

bool Z1Robot::wait_for_state(double timeout_s) {
  const double end = now_s() + timeout_s;
  while (now_s() < end) {
    {
      std::lock_guard lk(mu_);
      if (state_fresh(now_s())) return true;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  return false;
}

bool Z1Robot::clear_fault() {
  std::lock_guard lk(mu_);
  if (!state_fresh(now_s())) return false;
  fault_ = false;
  armed_ = false;
  seg_from_ = seg_to_ = measured_q(state_);
  seg_t0_ = now_s();
  return true;
}

Z1Stats Z1Robot::stats() const {
  std::lock_guard lk(mu_);
  Z1Stats s = stats_;
  s.last_state_age_s = have_state_ ? now_s() - state_time_s_ : 1e9;
  s.reported_state = have_state_ ? state_.state : z1::ArmFsmState::kInvalid;
  return s;
}

z1::RecvState Z1Robot::last_state(double* receive_time_s) const {
  std::lock_guard lk(mu_);
  if (receive_time_s) *receive_time_s = state_time_s_;
  return state_;
}

Observation Z1Robot::observe() {
  Observation o;
  std::optional<StampedImage> head = cfg_.third_person ? cfg_.third_person->latest() : std::nullopt;
  std::optional<StampedImage> wrist = cfg_.wrist ? cfg_.wrist->latest() : std::nullopt;
  // The observation is stamped at the third-person exposure when there is one,
  // so the contact reading is synchronised to what the camera saw.
  o.time_s = head ? head->time_s : (wrist ? wrist->time_s : now_s());
  if (head) o.third_person = std::move(head->image);
  if (wrist) o.wrist = std::move(wrist->image);
  {
    std::lock_guard lk(mu_);
    if (have_state_) o.q = q_at(o.time_s);
    o.suction_command = last_applied_.suction;
  }
  if (cfg_.fovea_zoom > 0 && !o.third_person.empty())
    o.fovea = crop_window(o.third_person, sim::fovea_window(o.q, cfg_.fovea_zoom), cfg_.fovea_px);
  if (cfg_.contact) o.contact = cfg_.contact(o.time_s);  // default-constructed: kUnknown
  o.instruction = cfg_.instruction;
  return o;
}

StepResult Z1Robot::step(const Action& action) {
  const double period = 1.0 / cfg_.control_hz;
  StepResult r;
  bool clipped = false;
  {
    std::lock_guard lk(mu_);
    const double t = now_s();
    r.applied = last_applied_;
    if (fault_ || !state_fresh(t)) {
      if (have_state_ && !fault_) latch_fault(t);
      r.status = StepStatus::kFault;
      return r;
    }
    JointVector target{};
    for (int j = 0; j < kNumArmJoints; ++j) {
      target[j] = std::clamp(action.q_target[j], cfg_.q_min[j], cfg_.q_max[j]);
      if (target[j] != action.q_target[j]) clipped = true;
    }
    if (!armed_) {
      const JointVector q = measured_q(state_);
      for (int j = 0; j < kNumArmJoints; ++j)
        if (std::abs(target[j] - q[j]) > cfg_.max_first_offset_rad) {
          r.status = StepStatus::kFault;  // refused, not jumped to
          return r;
        }
      armed_ = true;
      seg_from_ = seg_to_ = q;  // the first segment starts from the measured joints
      seg_t0_ = t;
    }
    // Velocity limit: the segment starts where the setpoint is now and moves
    // at most max_joint_speed * period per joint.
    const JointVector from = setpoint_at(t);
    const double max_step = cfg_.max_joint_speed * period;
    JointVector to{};
    for (int j = 0; j < kNumArmJoints; ++j) to[j] = from[j] + std::clamp(target[j] - from[j], -max_step, max_step);
    seg_from_ = from;
    seg_to_ = to;
    seg_t0_ = t;
    last_applied_.q_target = to;
    last_applied_.suction = action.suction;
    r.applied = last_applied_;
  }
  if (cfg_.suction && !cfg_.suction->apply(action.suction)) {
    r.status = StepStatus::kFault;
    return r;
  }
  r.status = clipped ? StepStatus::kClipped : StepStatus::kOk;
  // Pace against absolute deadlines: the call returns at the end of its period.
  // This call's period ends one period after the previous deadline (absolute
  // schedule). If that end has already passed the loop overran: count it and
  // restart the schedule from now rather than bunching catch-up steps.
  const double t = now_s();
  const double deadline = next_step_deadline_s_ + period;
  if (next_step_deadline_s_ > 0.0 && t > deadline) {
    std::lock_guard lk(mu_);
    ++stats_.step_overruns;
  }
  next_step_deadline_s_ = (next_step_deadline_s_ <= 0.0 || t > deadline) ? t + period : deadline;
  std::this_thread::sleep_until(from_s(next_step_deadline_s_));
  return r;
}

}  // namespace clap::robot
