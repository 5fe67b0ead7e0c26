// The z1 wire format: sizes equal the SDK's packed structs, fields sit at the
// offsets the SDK's layout implies, and a round trip is exact.
#include <gtest/gtest.h>

#include <cstddef>
#include <cstring>

#include "clap/robot/z1_protocol.h"

namespace z1 = clap::robot::z1;

TEST(Z1Protocol, SizesMatchTheSdk) {
  EXPECT_EQ(z1::kSendCmdLength, 147u);   // 2 + 4 + 1 + union(7 * 20, TrajCmd 128, name 10)
  EXPECT_EQ(z1::kRecvStateLength, 208u); // 2 + 4 + 7 * 22 + 48
  EXPECT_EQ(offsetof(z1::SendCmd, state), 2u);
  EXPECT_EQ(offsetof(z1::SendCmd, track), 6u);
  EXPECT_EQ(offsetof(z1::SendCmd, value), 7u);
  EXPECT_EQ(offsetof(z1::RecvState, joint_state), 6u);
  EXPECT_EQ(offsetof(z1::RecvState, cartesian_state), 160u);
  EXPECT_EQ(static_cast<int>(z1::ArmFsmState::kLowCmd), 16);
  EXPECT_EQ(static_cast<int>(z1::ArmFsmState::kJointCtrl), 2);
}

TEST(Z1Protocol, CommandRoundTripAndWireBytes) {
  auto c = z1::make_command(z1::ArmFsmState::kLowCmd, true);
  c.value.joint_cmd[3].Pos = 0.75f;
  c.value.joint_cmd[3].K_P = 20.0f;
  auto bytes = z1::encode(c);
  ASSERT_EQ(bytes.size(), 147u);
  EXPECT_EQ(bytes[0], 0xFE);
  EXPECT_EQ(bytes[1], 0xFF);
  EXPECT_EQ(bytes[2], 16);  // LOWCMD, little-endian int32
  EXPECT_EQ(bytes[6], 1);   // track
  float pos;
  std::memcpy(&pos, bytes.data() + 7 + 3 * 20 + 8, 4);  // joint 4, third float
  EXPECT_EQ(pos, 0.75f);
  auto back = z1::decode_command(bytes);
  ASSERT_TRUE(back);
  EXPECT_EQ(back->value.joint_cmd[3].Pos, 0.75f);
  EXPECT_EQ(back->value.joint_cmd[3].K_P, 20.0f);
}

TEST(Z1Protocol, StateRoundTripAndRejections) {
  auto s = z1::make_state(z1::ArmFsmState::kJointCtrl);
  s.joint_state[5].Pos = -1.25f;
  s.cartesian_state.z = 0.4;
  auto bytes = z1::encode(s);
  auto back = z1::decode_state(bytes);
  ASSERT_TRUE(back);
  EXPECT_EQ(back->joint_state[5].Pos, -1.25f);
  EXPECT_EQ(back->cartesian_state.z, 0.4);
  EXPECT_EQ(back->state, z1::ArmFsmState::kJointCtrl);
  auto shorter = bytes;
  shorter.pop_back();
  EXPECT_FALSE(z1::decode_state(shorter));
  bytes[0] = 0x00;
  EXPECT_TRUE(z1::decode_state(bytes));  // a state is recognised by length alone
  auto cmd_bytes = z1::encode(z1::make_command(z1::ArmFsmState::kPassive, false));
  EXPECT_TRUE(z1::decode_command(cmd_bytes));
  cmd_bytes[1] = 0x00;
  EXPECT_FALSE(z1::decode_command(cmd_bytes));  // a command must carry 0xFE 0xFF
  EXPECT_FALSE(z1::decode_command(z1::encode(s)));  // a state is not a command
}
