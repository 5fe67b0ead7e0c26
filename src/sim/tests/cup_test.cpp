// The cup and the vacuum line (DESIGN.md §3): regimes from geometry, the persistent leak,
// the first-order rise, holding, loss in transit. Every reading goes through the module
// transfer and the eq. (1) decoder, as on the real board.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "clap/sim/sim_robot.h"
#include "sim_harness.h"

namespace clap::sim {
namespace {

using testing::dist;
using testing::move_lip;
using testing::one_block_scene;
using testing::quiet_config;

constexpr double kBx = 0.35, kBy = 0.0, kTop = kBlockEdgeM;  // block centre x, y; top face z

// Approach above (x, y) with suction on, then press 4 mm into the face. Returns the index
// of the control step after which the cup was physically sealed (-1 if never), and fills
// `readings` with the decoded regime after each pressing step.
int press_at(SimRobot& robot, double x, double y, std::vector<ContactRegime>* readings, int press_steps = 8) {
  move_lip(robot, x, y, kTop + 0.03, 0.0, SuctionCode::kRelease, 30, 5);
  move_lip(robot, x, y, kTop + 0.006, 0.0, SuctionCode::kSuck, 10, 2);
  int sealed_at = -1, k = 0;
  move_lip(robot, x, y, kTop - 0.004, 0.0, SuctionCode::kSuck, press_steps, 0, [&] {
    if (sealed_at < 0 && robot.seal_state() == SealState::kSealed) sealed_at = k;
    if (readings) readings->push_back(robot.observe().contact.regime);
    ++k;
  });
  return sealed_at;
}

TEST(Cup, FreeAirAndReleaseReadOpen) {
  SimRobot robot(one_block_scene(), quiet_config());
  EXPECT_EQ(robot.observe().contact.regime, ContactRegime::kOpen);  // reset: ambient
  for (int k = 0; k < 15; ++k) robot.step({home_joints(), SuctionCode::kSuck});
  EXPECT_EQ(robot.seal_state(), SealState::kOpen);
  EXPECT_EQ(robot.observe().contact.regime, ContactRegime::kOpen);
  EXPECT_GT(robot.observe().contact.voltage_v, 0.22);  // v >= tau_h
  for (int k = 0; k < 15; ++k) robot.step({home_joints(), SuctionCode::kRelease});
  EXPECT_EQ(robot.observe().contact.regime, ContactRegime::kOpen);
  EXPECT_NEAR(robot.line_vacuum(), 0.0, 1e-3);
}

TEST(Cup, FlushCentredPressSealsWithinTwoControlSteps) {
  SimRobot robot(one_block_scene(kBx, kBy), quiet_config());
  std::vector<ContactRegime> readings;
  const int sealed_at = press_at(robot, kBx, kBy, &readings);
  ASSERT_GE(sealed_at, 0) << "a flush, centred press must seal";
  ASSERT_GT(static_cast<int>(readings.size()), sealed_at + 2);
  EXPECT_EQ(readings[sealed_at + 2], ContactRegime::kSealed) << "the line reaches tau_l within two control steps";
  EXPECT_NE(readings[sealed_at], ContactRegime::kSealed) << "and not before the first-order rise";
  EXPECT_EQ(robot.held_block(), 0);
  // Holding at the pump limit stays sealed (noise never crosses tau_l at this margin).
  for (int k = 0; k < 15; ++k) {
    robot.step(robot.last_applied());
    EXPECT_TRUE(robot.observe().contact.held());
  }
}

TEST(Cup, WeldActivatesWithoutAJump) {
  SimRobot robot(one_block_scene(kBx, kBy), quiet_config());
  Pose before;
  int k = 0;
  move_lip(robot, kBx, kBy, kTop + 0.03, 0.0, SuctionCode::kRelease, 30, 5);
  move_lip(robot, kBx, kBy, kTop + 0.006, 0.0, SuctionCode::kSuck, 10, 2);
  bool checked = false;
  move_lip(robot, kBx, kBy, kTop - 0.004, 0.0, SuctionCode::kSuck, 8, 0, [&] {
    if (!checked && robot.held_block() == 0) {
      EXPECT_LT(dist(robot.block_pose(0).position, before.position), 5e-4);
      checked = true;
    }
    before = robot.block_pose(0);
    ++k;
  });
  EXPECT_TRUE(checked);
}

TEST(Cup, HalfOverTheEdgeLeaksAndStaysLeakingWhilePressed) {
  SimRobot robot(one_block_scene(kBx, kBy), quiet_config());
  // Lip centre on the block's edge: half the lip hangs in the air.
  std::vector<ContactRegime> readings;
  EXPECT_LT(press_at(robot, kBx + kBlockEdgeM / 2, kBy, &readings), 0);
  for (int k = 0; k < 60; ++k) {  // 2 s pressed
    robot.step(robot.last_applied());
    const auto c = robot.observe().contact;
    EXPECT_EQ(c.regime, ContactRegime::kLeaking) << "at " << k;
    EXPECT_FALSE(c.held());
  }
  EXPECT_EQ(robot.held_block(), -1);
  EXPECT_GT(robot.lip_coverage(), 0.3);
  EXPECT_LT(robot.lip_coverage(), 0.7);
}

TEST(Cup, TiltedPressLeaks) {
  SimRobot robot(one_block_scene(kBx, kBy), quiet_config());
  move_lip(robot, kBx, kBy, kTop + 0.03, 0.0, SuctionCode::kRelease, 30, 5);
  // 8 degrees off vertical about the base y axis.
  const JointVector from = robot.last_applied().q_target;
  auto target = kinematics::top_down_pose(kBx, kBy, kTop - 0.002, 0.0);
  const double t = 8 * M_PI / 180;
  const kinematics::Mat3 tilt{{{std::cos(t), 0, std::sin(t)}, {0, 1, 0}, {-std::sin(t), 0, std::cos(t)}}};
  kinematics::Mat3 r{};
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      for (int k = 0; k < 3; ++k) r[i][j] += tilt[i][k] * target.rotation[k][j];
  target.rotation = r;
  const auto ik = kinematics::inverse_kinematics(target, from);
  ASSERT_TRUE(ik.success);
  for (int k = 1; k <= 40; ++k) {
    const double a = std::min(1.0, k / 20.0);
    robot::Action act;
    for (int i = 0; i < kNumArmJoints; ++i) act.q_target[i] = from[i] + a * (ik.q[i] - from[i]);
    act.suction = SuctionCode::kSuck;
    robot.step(act);
  }
  EXPECT_EQ(robot.seal_state(), SealState::kLeaking);
  EXPECT_EQ(robot.observe().contact.regime, ContactRegime::kLeaking);
  EXPECT_EQ(robot.held_block(), -1);
}

TEST(Cup, AFailedSealPersistsUntilLiftedAndPressedAgain) {
  // seal_failure_probability 1: every press leaks; lifting clears the latch (and the retry
  // also fails here); with probability 0 after the lift, the retry seals.
  SimConfig cfg = quiet_config(1.0);
  SimRobot robot(one_block_scene(kBx, kBy), cfg);
  EXPECT_LT(press_at(robot, kBx, kBy, nullptr), 0);
  for (int k = 0; k < 30; ++k) robot.step(robot.last_applied());
  EXPECT_EQ(robot.observe().contact.regime, ContactRegime::kLeaking);
  EXPECT_EQ(robot.seal_state(), SealState::kLeaking);
  // Lift 2 cm: free air -> open.
  move_lip(robot, kBx, kBy, kTop + 0.02, 0.0, SuctionCode::kSuck, 6, 6);
  EXPECT_EQ(robot.seal_state(), SealState::kOpen);
  EXPECT_EQ(robot.observe().contact.regime, ContactRegime::kOpen);
}

TEST(Cup, ALeakPersistsUntilARetryLiftsAndPressesAgain) {
  // p = 0.5: find a seed whose first press leaks (deterministic per seed), hold it pressed
  // for 2 s (it stays leaking), then lift clear and press again until a retry seals.
  for (std::uint64_t seed = 0; seed < 20; ++seed) {
    SimConfig cfg = quiet_config(0.5);
    cfg.seed = seed;
    SimRobot robot(one_block_scene(kBx, kBy), cfg);
    if (press_at(robot, kBx, kBy, nullptr) >= 0) continue;
    for (int k = 0; k < 60; ++k) {
      robot.step(robot.last_applied());
      ASSERT_EQ(robot.observe().contact.regime, ContactRegime::kLeaking) << "the leak persists while pressed";
    }
    bool sealed = false;
    for (int retry = 0; retry < 8 && !sealed; ++retry) {
      move_lip(robot, kBx, kBy, kTop + 0.012, 0.0, SuctionCode::kSuck, 6, 3);
      EXPECT_EQ(robot.seal_state(), SealState::kOpen) << "lifted clear, the cup is in free air";
      move_lip(robot, kBx, kBy, kTop - 0.004, 0.0, SuctionCode::kSuck, 6, 3);
      sealed = robot.observe().contact.held();
    }
    EXPECT_TRUE(sealed) << "a retry must be able to seal";
    EXPECT_EQ(robot.held_block(), 0);
    return;
  }
  FAIL() << "no seed in 0..19 leaked on the first press at p = 0.5";
}

TEST(Cup, ReleaseBreaksTheVacuumAndLetsGoWithinAControlStep) {
  SimRobot robot(one_block_scene(kBx, kBy), quiet_config());
  ASSERT_GE(press_at(robot, kBx, kBy, nullptr), 0);
  for (int k = 0; k < 5; ++k) robot.step(robot.last_applied());
  ASSERT_TRUE(robot.observe().contact.held());
  robot::Action release = robot.last_applied();
  release.suction = SuctionCode::kRelease;
  robot.step(release);
  EXPECT_EQ(robot.held_block(), -1);
  robot.step(release);
  EXPECT_EQ(robot.observe().contact.regime, ContactRegime::kOpen);
}

// Presses the same flush, centred spot `n` times (lifting clear in between) and returns
// which presses sealed.
std::vector<bool> repeated_presses(std::uint64_t seed, double p, int n) {
  SimConfig cfg = quiet_config(p);
  cfg.seed = seed;
  SimRobot robot(one_block_scene(kBx, kBy), cfg);
  std::vector<bool> sealed;
  move_lip(robot, kBx, kBy, kTop + 0.012, 0.0, SuctionCode::kRelease, 30, 3);
  for (int i = 0; i < n; ++i) {
    move_lip(robot, kBx, kBy, kTop - 0.004, 0.0, SuctionCode::kSuck, 5, 1);
    sealed.push_back(robot.held_block() == 0);
    // Release (a seal would otherwise carry the block up) and lift clear: the
    // contact's seeded outcome is drawn once and redrawn only after the lift.
    move_lip(robot, kBx, kBy, kTop - 0.004, 0.0, SuctionCode::kRelease, 1, 1);
    move_lip(robot, kBx, kBy, kTop + 0.012, 0.0, SuctionCode::kRelease, 5, 1);
  }
  return sealed;
}

TEST(Cup, SealFailureProbabilityIsSeededAndNearItsValue) {
  // p = 0.3 over 30 flush presses: about 9 leak (binomial 3-sigma band 3..17), and the
  // same seed repeats the same outcomes while another seed does not.
  const auto a = repeated_presses(11, 0.3, 30);
  const int failures = static_cast<int>(std::count(a.begin(), a.end(), false));
  EXPECT_GE(failures, 3);
  EXPECT_LE(failures, 17);
  EXPECT_EQ(repeated_presses(11, 0.3, 8), std::vector<bool>(a.begin(), a.begin() + 8));
  EXPECT_NE(repeated_presses(12, 0.3, 30), a);
  // p = 0: every flush press seals.
  const auto sure = repeated_presses(11, 0.0, 4);
  EXPECT_EQ(std::count(sure.begin(), sure.end(), true), 4);
}

// A cup resting on a face keeps the outcome of its contact: releasing and
// sucking again without lifting never re-rolls the seeded seal failure.
TEST(Cup, ASealOutcomeIsDrawnOncePerContact) {
  for (std::uint64_t seed : {3u, 4u, 5u, 6u}) {
    SimConfig cfg = quiet_config(0.5);
    cfg.seed = seed;
    SimRobot robot(one_block_scene(kBx, kBy), cfg);
    move_lip(robot, kBx, kBy, kTop + 0.012, 0.0, SuctionCode::kRelease, 30, 3);
    move_lip(robot, kBx, kBy, kTop - 0.004, 0.0, SuctionCode::kRelease, 10, 2);
    move_lip(robot, kBx, kBy, kTop - 0.004, 0.0, SuctionCode::kSuck, 5, 1);
    const bool first = robot.held_block() == 0;
    for (int i = 0; i < 6; ++i) {
      move_lip(robot, kBx, kBy, kTop - 0.004, 0.0, SuctionCode::kRelease, 2, 1);
      move_lip(robot, kBx, kBy, kTop - 0.004, 0.0, SuctionCode::kSuck, 5, 1);
      EXPECT_EQ(robot.held_block() == 0, first) << "seed " << seed << ", re-suck " << i;
    }
  }
}

TEST(Cup, ALiftedSealedBlockComesUpWithTheCup) {
  SimRobot robot(one_block_scene(kBx, kBy), quiet_config());
  ASSERT_GE(press_at(robot, kBx, kBy, nullptr), 0);
  const Vec3 lip0 = robot.tool_pose().position, b0 = robot.block_pose(0).position;
  move_lip(robot, kBx, kBy, kTop + 0.10, 0.0, SuctionCode::kSuck, 30, 10);
  const Vec3 lip1 = robot.tool_pose().position, b1 = robot.block_pose(0).position;
  EXPECT_GT(b1.z - b0.z, 0.09);
  EXPECT_LT(std::abs((b1.z - lip1.z) - (b0.z - lip0.z)), 3e-3) << "the block hangs where it was sealed";
  EXPECT_EQ(robot.held_block(), 0);
  EXPECT_TRUE(robot.observe().contact.held());
  EXPECT_LT(robot.seal_load(), 1.0);
}

TEST(Cup, AReleasedBlockStaysWhereItWasPut) {
  SimRobot robot(one_block_scene(kBx, kBy), quiet_config());
  ASSERT_GE(press_at(robot, kBx, kBy, nullptr), 0);
  move_lip(robot, kBx, kBy, kTop + 0.06, 0.0, SuctionCode::kSuck, 20, 5);
  move_lip(robot, kBx - 0.05, kBy + 0.08, kTop + 0.06, 0.0, SuctionCode::kSuck, 25, 5);
  move_lip(robot, kBx - 0.05, kBy + 0.08, kTop + 0.001, 0.0, SuctionCode::kSuck, 20, 10);
  // Release, wait, lift away.
  move_lip(robot, kBx - 0.05, kBy + 0.08, kTop + 0.001, 0.0, SuctionCode::kRelease, 1, 6);
  EXPECT_EQ(robot.held_block(), -1);
  EXPECT_EQ(robot.observe().contact.regime, ContactRegime::kOpen);
  const Pose put = robot.block_pose(0);
  move_lip(robot, kBx - 0.05, kBy + 0.08, kTop + 0.08, 0.0, SuctionCode::kRelease, 20, 5);
  robot.settle(1.0);
  const Pose later = robot.block_pose(0);
  EXPECT_LT(dist(put.position, later.position), 2e-3);
  EXPECT_NEAR(later.position.z, kBlockEdgeM / 2, 2e-3);
  EXPECT_NEAR(later.position.x, kBx - 0.05, 6e-3);
  EXPECT_NEAR(later.position.y, kBy + 0.08, 6e-3);
}

// Grasp `offset` metres off the face centre (along +x), lift 10 cm and hold still (the
// static tilt), then optionally carry it 15 cm toward -x in 0.5 s: the start of
// that move accelerates the block so that its peel moment adds to the static one.
struct Transit {
  bool lost_lifting = false;
  bool lost_in_transit = false;
  double static_tilt_deg = 0;
};
Transit off_centre_transit(double offset, bool carry) {
  SimRobot robot(one_block_scene(kBx, kBy), quiet_config());
  Transit t;
  if (press_at(robot, kBx + offset, kBy, nullptr) < 0) {
    ADD_FAILURE() << "the off-centre press did not seal";
    return t;
  }
  move_lip(robot, kBx + offset, kBy, kTop + 0.10, 0.0, SuctionCode::kSuck, 30, 20);
  t.lost_lifting = robot.held_block() < 0;
  const auto r = kinematics::from_pose(robot.block_pose(0)).rotation;
  t.static_tilt_deg = std::acos(std::clamp(r[2][2], -1.0, 1.0)) * 180 / M_PI;
  if (carry) {
    move_lip(robot, kBx + offset - 0.15, kBy, kTop + 0.10, 0.0, SuctionCode::kSuck, 15, 10);
    t.lost_in_transit = robot.held_block() < 0;
    if (t.lost_in_transit) {
      EXPECT_FALSE(robot.observe().contact.held());
      EXPECT_LT(robot.block_pose(0).position.z, kBlockEdgeM / 2 + 0.01) << "the lost block fell";
    }
  }
  return t;
}

TEST(Cup, AHeavilyOffCentreGraspIsLostInTransitACentredOneIsNot) {
  const Transit centred = off_centre_transit(0.0, true);
  EXPECT_FALSE(centred.lost_lifting);
  EXPECT_FALSE(centred.lost_in_transit);
  const Transit heavy = off_centre_transit(0.022, true);  // lip 2 mm inside the face edge
  EXPECT_FALSE(heavy.lost_lifting) << "held still, it hangs (static load below capacity)";
  EXPECT_TRUE(heavy.lost_in_transit) << "peel moment beyond the cup's capacity must break the seal";
}

TEST(Cup, AnOffCentreHoldTiltsTheBlock) {
  const Transit centred = off_centre_transit(0.0, false);
  const Transit mild = off_centre_transit(0.012, false);
  EXPECT_FALSE(mild.lost_lifting);
  EXPECT_LT(centred.static_tilt_deg, 0.3);
  EXPECT_GT(mild.static_tilt_deg, 1.0) << "the compliant weld lets the block sag about the lip";
  EXPECT_LT(mild.static_tilt_deg, 10.0);
  RecordProperty("tilt_deg_centred", std::to_string(centred.static_tilt_deg));
  RecordProperty("tilt_deg_12mm", std::to_string(mild.static_tilt_deg));
}

TEST(Cup, UnknownIsNeverHeld) {
  EXPECT_FALSE(robot::ContactReading{}.held());
  EXPECT_FALSE(is_held(ContactRegime::kUnknown));
  // The simulated board never emits kUnknown, and a sealed reading needs v < tau_l.
  SimRobot robot(one_block_scene(kBx, kBy), quiet_config());
  ASSERT_GE(press_at(robot, kBx, kBy, nullptr), 0);
  for (int k = 0; k < 10; ++k) robot.step(robot.last_applied());
  const auto& cfg = robot.config().circuit;
  for (const auto& s : robot.pressure_samples()) {
    EXPECT_NE(s.regime, ContactRegime::kUnknown);
    if (s.regime == ContactRegime::kSealed) {
      EXPECT_LT(s.voltage_v * 1e6, cfg.thresholds.tau_low_uv);
    }
  }
}

}  // namespace
}  // namespace clap::sim
