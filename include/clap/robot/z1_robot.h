// robot::Z1Robot: the real Unitree Z1 behind robot::Robot, talking the z1_sdk
// UDP protocol (z1_protocol.h) to a `z1_ctrl` process (or the loopback
// emulator, emulator/z1_emulator.h).
//
// Threads and timing:
//   - an I/O thread at io_hz (500 Hz, the SDK's rate) paced by absolute
//     steady-clock deadlines (overruns counted, never relative sleeps). Each
//     tick it sends one command and reads every state that arrived;
//   - step() is called at 30 Hz; it blocks until the end of its control
//     period (absolute deadlines, overruns counted) while the I/O thread
//     interpolates the joint setpoint linearly from the previous target to
//     the new one over that period.
//
// What step() applies (StepResult::applied, the thing to log):
//   target clipped to the joint limits (FACTS §2; status kClipped), then
//   velocity-limited to max_joint_speed (3.1415 rad/s): the setpoint reached at
//   the end of the period. Joint 7 (the stock gripper) is never driven: the
//   suction cup has its own driver (devices.h).
//
// Safety (status values, never exceptions, in the loop):
//   - no state for > state_timeout_s (50 ms): kFault, latched; the I/O thread
//     then holds the last setpoint with damping gains (hold_kp, hold_kw) until
//     clear_fault() succeeds on fresh states;
//   - the first command after construction / clear_fault() that is farther
//     than max_first_offset_rad (0.3 rad) from the measured joints is refused
//     (kFault, not latched) rather than jumped to;
//   - a suction driver that fails to take the code: kFault.
// Before the first accepted command the arm is held where it was measured.
//
// Destruction stops streaming without sending PASSIVE (which would drop the
// arm under gravity): z1_ctrl keeps its last command.
//
// Construction throws std::runtime_error / std::invalid_argument for bad
// configuration (bad address, port in use); nothing else throws.
#pragma once

#include <array>
#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

#include "clap/robot/devices.h"
#include "clap/robot/robot.h"
#include "clap/robot/z1_protocol.h"

namespace clap::robot {

namespace detail {
class UdpSocket;
}

// The contact reading at a host steady-clock time (s). A PressureSource's
// sample_at(t).reading() fits; an empty function reads kUnknown, never held.
using ContactFn = std::function<ContactReading(double host_time_s)>;

struct Z1Config {
  std::string host = "127.0.0.1";              // where z1_ctrl runs (it talks to the arm itself)
  std::uint16_t ctrl_port = z1::kCtrlPort;     // z1_ctrl's command port (8071; arm 2: 8073)
  std::string bind_host = "127.0.0.1";         // our state socket's address
  std::uint16_t state_port = z1::kSdkPort;     // our state port (8072; arm 2: 8074; 0 = ephemeral)
  z1::ArmFsmState mode = z1::ArmFsmState::kLowCmd;  // LOWCMD or JOINTCTRL joint-position streaming
  double io_hz = 500.0;                        // SDK loop rate (dt 0.002)
  double control_hz = kControlHz;              // step() period
  double state_timeout_s = 0.050;              // no state for longer => kFault
  double max_first_offset_rad = 0.3;           // farther first command => refused
  double max_joint_speed = 3.1415;             // rad/s, every joint (FACTS §2)
  double connect_timeout_s = 1.0;              // wait_for_state() default
  // Joint gains in the SDK's own units: the defaults of z1_sdk's
  // LowlevelCmd::setControlGain() (KP 20/30/30/20/15/10, KW 2000 per joint).
  std::array<float, kNumArmJoints> kp{20, 30, 30, 20, 15, 10};
  std::array<float, kNumArmJoints> kw{2000, 2000, 2000, 2000, 2000, 2000};
  // While holding after a fault: half the stiffness, the same damping.
  std::array<float, kNumArmJoints> hold_kp{10, 15, 15, 10, 7.5f, 5};
  std::array<float, kNumArmJoints> hold_kw{2000, 2000, 2000, 2000, 2000, 2000};
  JointVector q_min{-2.6179939, 0.0, -2.8797933, -1.5184364, -1.3439035, -2.7925268};
  JointVector q_max{2.6179939, 2.9670597, 0.0, 1.5184364, 1.3439035, 2.7925268};
  ContactFn contact;                           // pressure board reading; empty => kUnknown
  std::shared_ptr<SuctionDriver> suction;      // may be null (codes only logged)
  std::shared_ptr<ImageSource> third_person;   // may be null => empty images
  std::shared_ptr<ImageSource> wrist;
  // > 0: each observation also carries the fovea (sim/fovea.h), cut from the
  // third-person frame around where forward kinematics puts the cup, at
  // fovea_px. It assumes the head camera stands where sim::kHeadCameraPose
  // says, as the policy trained in simulation does.
  double fovea_zoom = 0.0;
  int fovea_px = 96;
  std::string instruction;                     // copied into every observation
  // Throws std::invalid_argument naming the first bad field.
  void validate() const;
};

struct Z1Stats {
  std::uint64_t commands_sent = 0;
  std::uint64_t states_received = 0;
  std::uint64_t bad_datagrams = 0;
  std::uint64_t io_overruns = 0;     // I/O ticks whose deadline had passed when they were scheduled
  std::uint64_t step_overruns = 0;   // step() calls that found their deadline passed
  double last_state_age_s = 1e9;
  z1::ArmFsmState reported_state = z1::ArmFsmState::kInvalid;
};

class Z1Robot final : public Robot {
 public:
  explicit Z1Robot(Z1Config config);
  ~Z1Robot() override;

  RobotSchema schema() const override;
  // time_s is the third-person camera's exposure stamp (else the wrist's,
  // else now); q is interpolated at time_s from the last 0.25 s of states and
  // the contact reading is sampled at time_s, so all three describe one instant.
  Observation observe() override;
  StepResult step(const Action& action) override;

  // Waits until a state has arrived (true) or timeout_s passes (false).
  bool wait_for_state(double timeout_s);
  // Clears a latched fault if states are fresh again; re-arms the first-command check.
  bool clear_fault();
  bool faulted() const { return fault_.load(); }
  Z1Stats stats() const;
  std::uint16_t state_port() const;  // the bound port (useful with state_port = 0)
  // The latest measured state datagram and its host receive time (s).
  z1::RecvState last_state(double* receive_time_s = nullptr) const;

 private:
  void io_loop();
  bool state_fresh(double now_s) const;
  JointVector setpoint_at(double now_s) const;  // under mu_
  void latch_fault(double now_s);               // under mu_
  JointVector q_at(double t) const;             // under mu_, have_state_

  Z1Config cfg_;
  std::unique_ptr<detail::UdpSocket> socket_;
  std::thread io_thread_;
  std::atomic<bool> running_{true};
  std::atomic<bool> fault_{false};

  mutable std::mutex mu_;
  bool have_state_ = false;
  z1::RecvState state_{};
  double state_time_s_ = -1e9;
  Z1Stats stats_;
  // The setpoint segment the I/O thread follows: from seg_from_ at seg_t0_
  // to seg_to_ at seg_t0_ + period. Valid once have_setpoint_.
  bool have_setpoint_ = false;
  bool armed_ = false;  // a first command has been accepted
  JointVector seg_from_{}, seg_to_{};
  double seg_t0_ = 0.0;
  float gripper_pos_ = 0.0f;
  // The last kHistory measured joint vectors (0.25 s at 500 Hz), so an
  // observation stamped at a camera exposure carries q at that time.
  struct TimedQ {
    double time_s = 0.0;
    JointVector q{};
  };
  static constexpr std::size_t kHistory = 128;
  std::array<TimedQ, kHistory> history_{};
  std::size_t history_next_ = 0;
  Action last_applied_{};
  double next_step_deadline_s_ = 0.0;
};

}  // namespace clap::robot
