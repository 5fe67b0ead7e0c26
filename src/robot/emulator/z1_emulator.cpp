// The loopback z1_ctrl: first-order joint lag, states at a fixed rate on
// absolute deadlines.
#include "clap/robot/z1_emulator.h"

#include <algorithm>
#include <chrono>
#include <cmath>

#include "../udp_socket.h"
#include "clap/kinematics/z1_kinematics.h"

namespace clap::robot {

using Clock = std::chrono::steady_clock;

Z1Emulator::Z1Emulator(Z1EmulatorConfig config) : cfg_(std::move(config)) {
  q_ = kinematics::clamp_to_limits(cfg_.q0);
  q_cmd_ = q_;
}

Z1Emulator::~Z1Emulator() { stop(); }

void Z1Emulator::start() {
  if (running_) return;
  if (!(cfg_.rate_hz > 0) || !(cfg_.tau_s > 0)) throw std::invalid_argument("Z1Emulator: rate_hz and tau_s must be > 0");
  if (!socket_) socket_ = std::make_unique<detail::UdpSocket>(cfg_.bind_host, cfg_.listen_port);
  running_ = true;
  thread_ = std::thread([this] { loop(); });
}

void Z1Emulator::stop() {
  running_ = false;
  if (thread_.joinable()) thread_.join();
}

std::uint16_t Z1Emulator::port() const { return socket_ ? socket_->port() : 0; }
JointVector Z1Emulator::q() const { std::lock_guard lk(mu_); return q_; }
JointVector Z1Emulator::last_command() const { std::lock_guard lk(mu_); return q_cmd_; }
z1::JointCmd Z1Emulator::last_joint_command(int joint) const {
  std::lock_guard lk(mu_);
  return last_cmd_[std::clamp(joint, 0, z1::kWireJoints - 1)];
}
z1::ArmFsmState Z1Emulator::fsm_state() const { std::lock_guard lk(mu_); return fsm_; }
std::uint64_t Z1Emulator::commands_received() const { std::lock_guard lk(mu_); return commands_; }
std::uint64_t Z1Emulator::states_sent() const { std::lock_guard lk(mu_); return states_; }

void Z1Emulator::loop() {
  const double dt_s = 1.0 / cfg_.rate_hz;
  const auto dt = std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(dt_s));
  std::optional<sockaddr_in> peer;
  if (cfg_.reply_port != 0) peer = detail::make_address(cfg_.bind_host, cfg_.reply_port);
  const JointVector lo = kinematics::joint_lower_limits(), hi = kinematics::joint_upper_limits();
  JointVector q_prev = q();
  auto deadline = Clock::now() + dt;
  while (running_) {
    sockaddr_in from{};
    while (auto dg = socket_->receive_until(deadline, &from)) {
      auto cmd = z1::decode_command(*dg);
      if (!cmd) continue;
      std::lock_guard lk(mu_);
      ++commands_;
      fsm_ = cmd->state;
      const bool joint_mode = cmd->state == z1::ArmFsmState::kLowCmd || cmd->state == z1::ArmFsmState::kJointCtrl;
      tracking_ = joint_mode && cmd->track;
      if (joint_mode)
        for (int j = 0; j < z1::kWireJoints; ++j) last_cmd_[j] = cmd->value.joint_cmd[j];
      if (tracking_)
        for (int j = 0; j < kNumArmJoints; ++j) q_cmd_[j] = cmd->value.joint_cmd[j].Pos;
      if (cfg_.reply_port == 0) peer = from;
      if (!running_) break;
    }
    if (!running_) break;
    deadline += dt;
    if (Clock::now() > deadline + dt) deadline = Clock::now() + dt;
    // Integrate the lag (exact discretisation of the first-order system) and reply.
    z1::RecvState st = z1::make_state(z1::ArmFsmState::kPassive);
    {
      std::lock_guard lk(mu_);
      const double a = 1.0 - std::exp(-dt_s / cfg_.tau_s);
      for (int j = 0; j < kNumArmJoints; ++j) {
        if (tracking_) q_[j] = std::clamp(q_[j] + a * (q_cmd_[j] - q_[j]), lo[j], hi[j]);
        st.joint_state[j].Pos = static_cast<float>(q_[j]);
        st.joint_state[j].W = static_cast<float>((q_[j] - q_prev[j]) / dt_s);
      }
      q_prev = q_;
      st.state = fsm_;
    }
    const auto link06 = kinematics::forward_kinematics(q_prev, kinematics::Frame::kLink06);
    const auto rpy = kinematics::rpy_from_rotation(link06.rotation);
    st.cartesian_state = {rpy[0], rpy[1], rpy[2], link06.position.x, link06.position.y, link06.position.z};
    if (peer && socket_->send_to(*peer, z1::encode(st))) {
      std::lock_guard lk(mu_);
      ++states_;
    }
  }
}

}  // namespace clap::robot
