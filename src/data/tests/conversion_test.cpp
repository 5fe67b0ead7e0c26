// eq. (8) on exact indices, the seal-timing rule, and subsampling.
#include <gtest/gtest.h>

#include <cmath>

#include "clap/data/conversion.h"
#include "test_episodes.h"

namespace clap::data {
namespace {

constexpr std::uint8_t S = CLAP_REGIME_SEALED, O = CLAP_REGIME_OPEN, L = CLAP_REGIME_LEAKING;

// A disassembly of 12 frames (q_0 .. q_11, so T = 11 in eq. 8): suck in force
// on frames 3..7, the line sealed on 5..8 (seal delay 2, vent delay 1).
Episode disassembly() {
  Episode e = testing::make_episode(12, 2, 2, 3, 1);
  e.suction_command = {1, 1, 1, 2, 2, 2, 2, 2, 1, 1, 1, 1};
  e.contact_regime = {O, O, O, O, O, S, S, S, S, O, O, O};
  for (std::size_t t = 0; t < 12; ++t) {
    e.action_suction[t] = t + 1 < 12 ? e.suction_command[t + 1] : e.suction_command[t];
    e.u[t] = e.contact_regime[t] == S ? 0.f : 1.f;
    e.action_arm[t] = e.qpos[std::min<std::size_t>(t + 1, 11)];
  }
  return e;
}

TEST(Reversal, Eq8OnExactIndices) {
  const Episode e = disassembly();
  const Episode r = reverse_episode(e);
  ASSERT_EQ(r.length(), 12u);
  EXPECT_TRUE(r.meta.reversed);
  for (std::size_t i = 0; i < 12; ++i) {
    // q~_i = q_{T-i}: qpos[t][0] == t in the hand-made episode.
    EXPECT_DOUBLE_EQ(r.qpos[i][0], 11.0 - double(i));
    EXPECT_DOUBLE_EQ(r.qpos[i][5], 11.0 - double(i) + 0.5);
    // a_arm_i = q~_{i+1}; the last frame holds its own pose.
    const double target = i < 11 ? 10.0 - double(i) : 0.0;
    EXPECT_DOUBLE_EQ(r.action_arm[i][0], target) << i;
    // Time runs forward on the same clock.
    EXPECT_NEAR(r.time_s[i], double(i) / 30.0, 1e-12);
    // Privileged row i is the original row T - i.
    EXPECT_FLOAT_EQ(r.privileged_state[i][0], float(11 - i) * 100.f);
  }
  EXPECT_DOUBLE_EQ(r.qpos.front()[0], 11.0);
  EXPECT_DOUBLE_EQ(r.qpos.back()[0], 0.0);
  // Images: reversed frame 0 is recorded frame 11, and the last is frame 0.
  const auto& a = e.images.at("wrist");
  const auto& b = r.images.at("wrist");
  const std::size_t n = 2 * 2 * 3;
  for (std::size_t k = 0; k < n; ++k) {
    EXPECT_EQ(b.frames[k], a.frames[11 * n + k]);
    EXPECT_EQ(b.frames[11 * n + k], a.frames[k]);
  }
  // The pressure stream reverses and its clock is mirrored onto the frames'.
  ASSERT_EQ(r.pressure.t_us.size(), e.pressure.t_us.size());
  const std::int64_t mirror = std::llround(11.0 / 30.0 * 1e6);
  EXPECT_EQ(r.pressure.t_us.front(), mirror - e.pressure.t_us.back());
  EXPECT_EQ(r.pressure.voltage_v.front(), e.pressure.voltage_v.back());
  for (std::size_t k = 1; k < r.pressure.t_us.size(); ++k) EXPECT_GT(r.pressure.t_us[k], r.pressure.t_us[k - 1]);
}

TEST(Reversal, MeasuresTheForwardSealAndVentDelays) {
  const SealTiming st = measure_seal_timing(disassembly());
  EXPECT_EQ(st.seal_delay_frames, 2);
  EXPECT_EQ(st.vent_delay_frames, 1);
}

TEST(Reversal, SealTimingRuleOnExactIndices) {
  const Episode r = reverse_episode(disassembly());
  // Naively reversed, "sealed" (recorded 5..8 -> 3..6) would start at frame 3
  // while "suck" (recorded 3..7 -> 4..8) only comes into force at frame 4, and
  // suck would stay on two frames after the seal ended. The rule keeps the
  // regime and moves the command: suck on 3 - 2 .. 6 - 1 = 1..5.
  const std::vector<std::uint8_t> command = {1, 2, 2, 2, 2, 2, 1, 1, 1, 1, 1, 1};
  const std::vector<std::uint8_t> regime = {O, O, O, S, S, S, S, O, O, O, O, O};
  const std::vector<std::uint8_t> action = {2, 2, 2, 2, 2, 1, 1, 1, 1, 1, 1, 1};
  EXPECT_EQ(r.suction_command, command);
  EXPECT_EQ(r.contact_regime, regime);
  EXPECT_EQ(r.action_suction, action);
  for (std::size_t i = 0; i < 12; ++i) EXPECT_EQ(r.u[i], regime[i] == S ? 0.f : 1.f) << i;
  // Forward-consistent: the reversed episode shows the same delays as the recording.
  const SealTiming st = measure_seal_timing(r);
  EXPECT_EQ(st.seal_delay_frames, 2);
  EXPECT_EQ(st.vent_delay_frames, 1);
  // Never "sealed" unless suck came into force at least d_seal frames before.
  for (std::size_t i = 0; i < 12; ++i) {
    if (r.contact_regime[i] == S) {
      EXPECT_TRUE(i >= 2 && r.suction_command[i - 2] == 2) << i;
    }
  }
}

TEST(Reversal, SealTimingRuleAtTheEpisodeEdges) {
  // Held from the first frame (sealed 0..3, release in force from 4, vent 1):
  // reversed, the run reaches the last frame and keeps suck to the end.
  Episode e = testing::make_episode(8, 2, 2, 1, 1);
  e.suction_command = {2, 2, 2, 2, 1, 1, 1, 1};
  e.contact_regime = {S, S, S, S, S, O, O, O};
  for (std::size_t t = 0; t < 8; ++t) e.action_suction[t] = e.suction_command[std::min<std::size_t>(t + 1, 7)];
  ReversalConfig cfg;
  cfg.default_seal_delay_frames = 3;  // no suck onset in the recording: the default is used
  const Episode r = reverse_episode(e, cfg);
  EXPECT_EQ(r.contact_regime, (std::vector<std::uint8_t>{O, O, O, S, S, S, S, S}));
  EXPECT_EQ(r.suction_command, (std::vector<std::uint8_t>{2, 2, 2, 2, 2, 2, 2, 2}));  // 3 - 3 = 0 .. end
  EXPECT_EQ(r.action_suction.back(), 2);
}

TEST(Reversal, PlainEq8ReusesTheCodesAsRecorded) {
  ReversalConfig plain;
  plain.rederive_seal_timing = false;
  const Episode r = reverse_episode(disassembly(), plain);
  const std::vector<std::uint8_t> command = {1, 1, 1, 1, 2, 2, 2, 2, 2, 1, 1, 1};
  const std::vector<std::uint8_t> regime = {O, O, O, S, S, S, S, O, O, O, O, O};
  EXPECT_EQ(r.suction_command, command);
  EXPECT_EQ(r.contact_regime, regime);
}

TEST(Reversal, ReversedTwiceEqualsTheOriginal) {
  const Episode e = disassembly();
  ReversalConfig plain;
  plain.rederive_seal_timing = false;
  for (const ReversalConfig& cfg : {plain, ReversalConfig{}}) {
    const Episode rr = reverse_episode(reverse_episode(e, cfg), cfg);
    EXPECT_EQ(rr.meta.reversed, e.meta.reversed);
    EXPECT_EQ(rr.qpos, e.qpos);
    EXPECT_EQ(rr.action_arm, e.action_arm);
    EXPECT_EQ(rr.privileged_state, e.privileged_state);
    EXPECT_EQ(rr.images.at("third_person").frames, e.images.at("third_person").frames);
    EXPECT_EQ(rr.pressure.t_us, e.pressure.t_us);
    EXPECT_EQ(rr.pressure.voltage_v, e.pressure.voltage_v);
    for (std::size_t t = 0; t < e.length(); ++t) EXPECT_NEAR(rr.time_s[t], e.time_s[t], 1e-12);
  }
  for (const ReversalConfig& cfg : {plain, ReversalConfig{}}) {
    const Episode rr = reverse_episode(reverse_episode(e, cfg), cfg);
    EXPECT_EQ(rr.suction_command, e.suction_command);
    EXPECT_EQ(rr.contact_regime, e.contact_regime);
    EXPECT_EQ(rr.action_suction, e.action_suction);
    EXPECT_EQ(rr.u, e.u);
  }
}

TEST(Reversal, RefusesAnInconsistentEpisode) {
  Episode e = disassembly();
  e.u.pop_back();
  EXPECT_THROW(reverse_episode(e), std::invalid_argument);
}

TEST(Subsample, KeepsEveryStrideFrameAndRetargetsTheArm) {
  const Episode e = disassembly();
  const Episode s = subsample_episode(e, 3);
  ASSERT_EQ(s.length(), 4u);  // frames 0, 3, 6, 9
  EXPECT_EQ(subsampled_length(12, 3), 4u);
  EXPECT_EQ(subsampled_length(13, 3), 5u);
  for (std::size_t i = 0; i < 4; ++i) EXPECT_DOUBLE_EQ(s.qpos[i][0], 3.0 * double(i));
  EXPECT_DOUBLE_EQ(s.action_arm[0][0], 3.0);
  EXPECT_DOUBLE_EQ(s.action_arm[2][0], 9.0);
  EXPECT_DOUBLE_EQ(s.action_arm[3][0], 9.0);  // the last holds
  // Suck is in force at kept frames 3 and 6, so the actions before them say suck.
  EXPECT_EQ(s.action_suction, (std::vector<std::uint8_t>{2, 2, 1, 1}));
  EXPECT_EQ(s.suction_command, (std::vector<std::uint8_t>{1, 2, 2, 1}));
  const std::size_t n = 2 * 2 * 3;
  const auto& src = e.images.at("wrist").frames;
  const auto& dst = s.images.at("wrist").frames;
  ASSERT_EQ(dst.size(), 4 * n);
  for (std::size_t k = 0; k < n; ++k) EXPECT_EQ(dst[2 * n + k], src[6 * n + k]);
  EXPECT_THROW(subsample_episode(e, 0), std::invalid_argument);
}

}  // namespace
}  // namespace clap::data
