// A loopback stand-in for `z1_ctrl` (and the arm behind it): it speaks the
// same packed UDP protocol (z1_protocol.h) on 127.0.0.1, so Z1Robot is tested
// and exercised without hardware.
//
// Physics: each joint follows its commanded position with a first-order lag,
//   dq/dt = (q_cmd - q) / tau,
// integrated at rate_hz, clamped to the joint limits (FACTS §2); PASSIVE and
// untracked commands leave the joints where they are (no gravity is modelled).
// Every tick a state goes to the peer: reply_port if set, else the address the
// last command came from. The posture is link06's FK pose (roll, pitch, yaw, x,
// y, z), as the SDK reports the end frame.
//
// start() throws std::runtime_error when the port cannot be bound.
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

#include "clap/common/types.h"
#include "clap/robot/z1_protocol.h"

namespace clap::robot {

namespace detail {
class UdpSocket;
}

struct Z1EmulatorConfig {
  std::string bind_host = "127.0.0.1";
  std::uint16_t listen_port = z1::kCtrlPort;  // 0 = ephemeral (tests)
  std::uint16_t reply_port = z1::kSdkPort;    // 0 = reply to the last sender
  double rate_hz = 500.0;                     // state rate
  double tau_s = 0.02;                        // first-order lag time constant
  JointVector q0{0.0, 1.0, -1.0, 0.0, 0.0, 0.0};  // initial joints (inside the limits)
};

class Z1Emulator final {
 public:
  explicit Z1Emulator(Z1EmulatorConfig config);
  ~Z1Emulator();
  Z1Emulator(const Z1Emulator&) = delete;
  Z1Emulator& operator=(const Z1Emulator&) = delete;

  void start();
  void stop();  // stops replying at once (the "link lost" case); idempotent
  bool running() const { return running_; }
  std::uint16_t port() const;  // the bound command port

  JointVector q() const;
  JointVector last_command() const;
  z1::JointCmd last_joint_command(int joint) const;  // as received (gains included), 0..6
  z1::ArmFsmState fsm_state() const;
  std::uint64_t commands_received() const;
  std::uint64_t states_sent() const;

 private:
  void loop();
  Z1EmulatorConfig cfg_;
  std::unique_ptr<detail::UdpSocket> socket_;
  std::thread thread_;
  std::atomic<bool> running_{false};
  mutable std::mutex mu_;
  JointVector q_{}, q_cmd_{};
  z1::JointCmd last_cmd_[z1::kWireJoints]{};
  bool tracking_ = false;
  z1::ArmFsmState fsm_ = z1::ArmFsmState::kPassive;
  std::uint64_t commands_ = 0, states_ = 0;
};

}  // namespace clap::robot
