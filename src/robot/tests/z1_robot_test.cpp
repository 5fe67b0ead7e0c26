// Z1Robot against the loopback z1_ctrl emulator (127.0.0.1, ephemeral ports):
// tracking, joint-limit clipping, velocity limiting, link loss, the first-
// command rule, contact synchronisation, and the serial suction driver on a pty.
#include <gtest/gtest.h>
#include <pty.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <thread>

#include "clap/pressure/source.h"
#include "clap/robot/pressure_contact.h"
#include "clap/robot/z1_emulator.h"
#include "clap/robot/z1_robot.h"

using namespace clap;
using namespace clap::robot;

namespace {

double now_s() { return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count(); }

struct Loopback {
  Z1Emulator emu;
  std::unique_ptr<Z1Robot> arm;
  // Tests that are not about the 50 ms link-loss rule use a longer timeout so
  // a loaded CI machine that starves a thread for a moment does not fault them.
  static Z1Config tolerant() {
    Z1Config c;
    c.state_timeout_s = 0.25;
    return c;
  }
  explicit Loopback(Z1Config cfg = tolerant()) : emu(make_emu()) {
    emu.start();
    cfg.ctrl_port = emu.port();
    cfg.state_port = 0;
    arm = std::make_unique<Z1Robot>(std::move(cfg));
    EXPECT_TRUE(arm->wait_for_state(1.0));
  }
  static Z1EmulatorConfig make_emu() {
    Z1EmulatorConfig e;
    e.listen_port = 0;
    e.reply_port = 0;  // reply to the sender: both ports ephemeral
    e.tau_s = 0.02;
    return e;
  }
};

double max_abs_diff(const JointVector& a, const JointVector& b) {
  double m = 0;
  for (int j = 0; j < kNumArmJoints; ++j) m = std::max(m, std::abs(a[j] - b[j]));
  return m;
}

}  // namespace

TEST(Z1Robot, ConfigValidationNamesTheField) {
  Z1Config c;
  c.mode = z1::ArmFsmState::kCartesian;
  try {
    Z1Robot r(c);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("mode"), std::string::npos);
  }
  Z1Config h;
  h.host = "not-an-ip";
  h.state_port = 0;
  EXPECT_THROW(Z1Robot r(h), std::invalid_argument);
}

TEST(Z1Robot, TracksAJointTargetVelocityLimited) {
  Loopback lb;
  const JointVector q0 = lb.arm->observe().q;
  EXPECT_LT(max_abs_diff(q0, JointVector{0.0, 1.0, -1.0, 0.0, 0.0, 0.0}), 1e-5);
  Action a;
  a.q_target = q0;
  a.q_target[0] += 0.25;
  a.q_target[3] -= 0.25;
  a.suction = SuctionCode::kSuck;
  auto r = lb.arm->step(a);
  ASSERT_EQ(r.status, StepStatus::kOk);
  // One period moves at most 3.1415 rad/s * 1/30 s.
  EXPECT_NEAR(r.applied.q_target[0] - q0[0], 3.1415 / 30.0, 1e-6);
  EXPECT_NEAR(r.applied.q_target[3] - q0[3], -3.1415 / 30.0, 1e-6);
  const double t_start = now_s();
  for (int i = 0; i < 14; ++i) ASSERT_EQ(lb.arm->step(a).status, StepStatus::kOk);
  // step() paces itself against the wall clock: 14 more periods cannot take less.
  EXPECT_GE(now_s() - t_start, 13.0 / 30.0);
  EXPECT_LT(max_abs_diff(lb.emu.q(), a.q_target), 0.005);
  EXPECT_LT(max_abs_diff(lb.arm->observe().q, a.q_target), 0.005);
  EXPECT_EQ(lb.arm->observe().suction_command, SuctionCode::kSuck);
  EXPECT_EQ(lb.emu.fsm_state(), z1::ArmFsmState::kLowCmd);
  // The I/O loop runs far above the 30 Hz step rate (500 Hz nominal; >100 over ~0.5 s
  // leaves room for a loaded CI machine).
  auto s = lb.arm->stats();
  EXPECT_GT(s.commands_sent, 100u);
  EXPECT_GT(s.states_received, 100u);
  EXPECT_LE(s.step_overruns, 2u);  // back-to-back steps keep their absolute schedule
}

TEST(Z1Robot, ClippingIsReportedAndApplied) {
  Loopback lb;
  const JointVector q0 = lb.arm->observe().q;
  Action a;
  a.q_target = q0;
  ASSERT_EQ(lb.arm->step(a).status, StepStatus::kOk);
  a.q_target[2] = 0.5;  // joint3 upper limit is 0
  auto r = lb.arm->step(a);
  EXPECT_EQ(r.status, StepStatus::kClipped);
  EXPECT_LE(r.applied.q_target[2], 0.0);
  for (int i = 0; i < 20; ++i) lb.arm->step(a);
  EXPECT_NEAR(lb.emu.q()[2], 0.0, 0.005);  // went to the limit, not past it
}

TEST(Z1Robot, FarFirstCommandIsRefusedNotJumpedTo) {
  Loopback lb;
  const JointVector q0 = lb.arm->observe().q;
  Action far;
  far.q_target = q0;
  far.q_target[1] += 0.5;
  auto r = lb.arm->step(far);
  EXPECT_EQ(r.status, StepStatus::kFault);
  EXPECT_LT(max_abs_diff(r.applied.q_target, q0), 1e-5);  // still holding where measured
  std::this_thread::sleep_for(std::chrono::milliseconds(60));
  EXPECT_LT(max_abs_diff(lb.emu.q(), q0), 1e-4);
  EXPECT_FALSE(lb.arm->faulted());  // refusal is not a latched fault
  Action near = far;
  near.q_target[1] = q0[1] + 0.2;
  EXPECT_EQ(lb.arm->step(near).status, StepStatus::kOk);
}

TEST(Z1Robot, LinkLossFaultsWithin100msAndHolds) {
  Loopback lb(Z1Config{});  // the default 50 ms rule
  Action a;
  a.q_target = lb.arm->observe().q;
  ASSERT_EQ(lb.arm->step(a).status, StepStatus::kOk);
  lb.emu.stop();
  const double t0 = now_s();
  // The I/O thread latches the fault on its own (50 ms without a state), not
  // only when step() is next called.
  while (!lb.arm->faulted() && now_s() - t0 < 0.5) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  EXPECT_TRUE(lb.arm->faulted());
  EXPECT_LT(now_s() - t0, 0.100);
  EXPECT_GE(now_s() - t0, 0.040);  // and not before the timeout
  EXPECT_EQ(lb.arm->step(a).status, StepStatus::kFault);
  EXPECT_FALSE(lb.arm->clear_fault());  // still no states
  // The link comes back: fresh states let the fault clear.
  lb.emu.start();
  ASSERT_TRUE(lb.arm->wait_for_state(1.0));
  std::this_thread::sleep_for(std::chrono::milliseconds(20));
  // While latched the arm is held at the last setpoint with the damping gains.
  const auto held = lb.emu.last_joint_command(1);
  EXPECT_EQ(held.K_P, Z1Config{}.hold_kp[1]);
  EXPECT_EQ(held.K_W, Z1Config{}.hold_kw[1]);
  EXPECT_LT(held.K_P, Z1Config{}.kp[1]);  // softer than tracking
  EXPECT_NEAR(held.Pos, a.q_target[1], 1e-6);
  EXPECT_EQ(lb.emu.last_joint_command(6).K_P, 0.0f);  // the gripper joint is never driven
  EXPECT_TRUE(lb.arm->clear_fault());
  EXPECT_EQ(lb.arm->step(a).status, StepStatus::kOk);
}

TEST(Z1Robot, NoControllerMeansFaultAndUnknownContact) {
  Z1Config c;
  c.ctrl_port = 9;  // nothing listens: no states ever
  c.state_port = 0;
  c.state_timeout_s = 0.02;
  Z1Robot arm(c);
  EXPECT_FALSE(arm.wait_for_state(0.05));
  Action a;
  EXPECT_EQ(arm.step(a).status, StepStatus::kFault);
  auto o = arm.observe();
  EXPECT_EQ(o.contact.regime, ContactRegime::kUnknown);
  EXPECT_FALSE(o.contact.held());
  EXPECT_TRUE(o.third_person.empty());
}

TEST(Z1Robot, ContactIsSampledAtTheObservationTime) {
  Z1Config c = Loopback::tolerant();
  double asked = -1;
  c.contact = [&](double t) {
    asked = t;
    return ContactReading{ContactRegime::kSealed, 0.005, 0.001};
  };
  Loopback lb(c);
  const double before = now_s();
  auto o = lb.arm->observe();
  EXPECT_EQ(asked, o.time_s);
  EXPECT_GE(o.time_s, before);
  EXPECT_TRUE(o.contact.held());
}

TEST(Z1Robot, ObservationIsStampedAtTheCameraExposure) {
  // A fixed-frame camera: the stamp it reports must become the observation
  // time, and the contact reading must be asked for at that time.
  struct FixedCamera final : ImageSource {
    double stamp;
    explicit FixedCamera(double t) : stamp(t) {}
    std::optional<StampedImage> latest() override {
      StampedImage s;
      s.image.width = 2;
      s.image.height = 1;
      s.image.rgb = {1, 2, 3, 4, 5, 6};
      s.time_s = stamp;
      return s;
    }
    std::string describe() const override { return "fixed"; }
  };
  Z1Config c = Loopback::tolerant();
  const double exposure = now_s() - 0.010;
  c.third_person = std::make_shared<FixedCamera>(exposure);
  double asked = -1;
  c.contact = [&](double t) {
    asked = t;
    return ContactReading{};
  };
  Loopback lb(c);
  const auto o = lb.arm->observe();
  EXPECT_EQ(o.time_s, exposure);
  EXPECT_EQ(asked, exposure);
  EXPECT_EQ(o.third_person.rgb.size(), 6u);
  EXPECT_TRUE(o.wrist.empty());
  EXPECT_FALSE(o.contact.held());  // a default reading is kUnknown, never held
}

TEST(Z1Robot, PressureSourceReadingIsSynchronisedAndStaleIsUnknown) {
  // A replayed 300 Hz board stream, sealed throughout, from t = 100.0 to 100.1 s.
  std::vector<pressure::TimedSample> samples;
  for (int i = 0; i <= 30; ++i) {
    pressure::TimedSample s;
    s.sample.seq = static_cast<std::uint16_t>(i);
    s.sample.t_us = static_cast<std::uint32_t>(i * 3333);
    s.sample.board_time_us = i * 3333;
    s.sample.voltage_uv = 5000;  // below tau_l = 0.01 V
    s.sample.regime = ContactRegime::kSealed;
    s.host_time_s = 100.0 + i / 300.0;
    samples.push_back(s);
  }
  auto replay = std::make_shared<pressure::ReplayPressureSource>(samples);
  struct StampCamera final : ImageSource {
    double stamp = 0;
    std::optional<StampedImage> latest() override { return StampedImage{{}, stamp}; }
    std::string describe() const override { return "stamp"; }
  };
  auto cam = std::make_shared<StampCamera>();
  Z1Config c = Loopback::tolerant();
  c.contact = contact_from(replay);
  c.third_person = cam;
  Loopback lb(c);
  cam->stamp = 100.05;
  EXPECT_EQ(lb.arm->observe().contact.regime, ContactRegime::kSealed);
  cam->stamp = 100.2;  // 100 ms after the last sample: stale
  const auto stale = lb.arm->observe().contact;
  EXPECT_EQ(stale.regime, ContactRegime::kUnknown);
  EXPECT_FALSE(stale.held());
}

TEST(Z1Robot, JointsAreInterpolatedAtTheCameraExposure) {
  struct StampCamera final : ImageSource {
    double stamp = 0;
    std::optional<StampedImage> latest() override { return StampedImage{{}, stamp}; }
    std::string describe() const override { return "stamp"; }
  };
  auto cam = std::make_shared<StampCamera>();
  Z1Config c = Loopback::tolerant();
  c.third_person = cam;
  Loopback lb(c);
  cam->stamp = now_s();
  const JointVector q0 = lb.arm->observe().q;
  const double before = now_s();
  Action a;
  a.q_target = q0;
  a.q_target[0] += 0.25;
  for (int i = 0; i < 4; ++i) ASSERT_EQ(lb.arm->step(a).status, StepStatus::kOk);
  cam->stamp = now_s();
  EXPECT_GT(lb.arm->observe().q[0] - q0[0], 0.2);  // the arm has moved...
  cam->stamp = before;
  EXPECT_NEAR(lb.arm->observe().q[0], q0[0], 0.01);  // ...but at the earlier exposure it had not
}

TEST(SerialSuctionDriver, WritesTheCodeByteToATty) {
  int master = -1, slave = -1;
  char name[128];
  ASSERT_EQ(openpty(&master, &slave, name, nullptr, nullptr), 0);
  {
    SerialSuctionDriver d(name);
    EXPECT_TRUE(d.apply(SuctionCode::kSuck));
    EXPECT_TRUE(d.apply(SuctionCode::kRelease));
    std::uint8_t buf[4] = {};
    std::size_t got = 0;
    for (int i = 0; i < 100 && got < 2; ++i) {  // a pty may hand the bytes over one at a time
      const ssize_t n = ::read(master, buf + got, 2 - got);
      if (n > 0) got += static_cast<std::size_t>(n);
      else std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    ASSERT_EQ(got, 2u);
    EXPECT_EQ(buf[0], 2);
    EXPECT_EQ(buf[1], 1);
  }
  ::close(slave);
  ::close(master);
  EXPECT_THROW(SerialSuctionDriver("/dev/does-not-exist"), std::runtime_error);
}
