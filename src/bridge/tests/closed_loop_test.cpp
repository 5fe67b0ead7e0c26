// The real-arm path end to end on loopback, with both fakes standing in for
// hardware: Z1Robot (against the z1_ctrl emulator) -> Observation ->
// OpenPiClient (against the fake openpi server) -> first K/2 actions -> step().
// The fake policy's rule (actions[k] = q + 0.01 (k + 1), suction 0.8 for the
// first half) predicts where the arm must end up.
#include <gtest/gtest.h>

#include <cmath>

#include "clap/bridge/fake_openpi_server.h"
#include "clap/bridge/openpi_client.h"
#include "clap/robot/z1_emulator.h"
#include "clap/robot/z1_robot.h"

using namespace clap;

TEST(ClosedLoop, Z1EmulatorAndFakeOpenPiServer) {
  robot::Z1EmulatorConfig ec;
  ec.listen_port = 0;
  ec.reply_port = 0;
  robot::Z1Emulator emu(ec);
  emu.start();
  robot::Z1Config rc;
  rc.ctrl_port = emu.port();
  rc.state_port = 0;
  rc.instruction = "stack the blocks";
  rc.state_timeout_s = 0.25;  // not a link-loss test: tolerate a loaded machine
  robot::Z1Robot arm(rc);
  ASSERT_TRUE(arm.wait_for_state(1.0));

  bridge::FakeOpenPiServer server({});
  bridge::OpenPiConfig pc;
  pc.port = server.port();
  pc.timeout_s = 5.0;
  bridge::OpenPiClient policy(pc);

  const robot::Observation obs = arm.observe();
  const policy::ActionChunk chunk = policy.infer(obs);
  ASSERT_EQ(chunk.actions.size(), static_cast<std::size_t>(policy::kChunkSize));
  for (int k = 0; k < policy::kExecutedSteps; ++k) {
    const auto r = arm.step(chunk.actions[k]);
    ASSERT_EQ(r.status, robot::StepStatus::kOk) << "step " << k;
    EXPECT_EQ(r.applied.suction, SuctionCode::kSuck);  // eq. (7) on 0.8
  }
  // 25 steps of 0.01 rad at 30 Hz (0.3 rad/s) behind a 20 ms lag: within 0.02 rad.
  const JointVector q = arm.observe().q;
  for (int j = 0; j < kNumArmJoints; ++j)
    EXPECT_NEAR(q[j], static_cast<float>(obs.q[j]) + 0.25, 0.02) << "joint" << j + 1;
  EXPECT_EQ(server.last_request().at("prompt").as_str(), "stack the blocks");
}
