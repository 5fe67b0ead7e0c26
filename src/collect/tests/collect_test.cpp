// Acquisition in the MuJoCo simulation with the scripted expert and the
// human-like operator: reversed disassemblies end on the exact structure,
// forward demonstrations dwell at the target, patches are cut where they
// should be, and a killed collection leaves only complete episodes.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cmath>
#include <filesystem>
#include <thread>

#include "clap/collect/acquisition.h"
#include "clap/common/stop_request.h"
#include "clap/data/analysis.h"
#include "clap/data/conversion.h"
#include "clap/data/episode_io.h"
#include "clap/data/manifest.h"
#include "clap/kinematics/z1_kinematics.h"
#include "clap/tasks/task_layout.h"

namespace clap::collect {
namespace {
namespace fs = std::filesystem;

Vec3 tool(const JointVector& q) { return kinematics::forward_kinematics(q, kinematics::Frame::kTool).position; }

RecordOptions fast(Recording kind, std::uint64_t seed) {
  RecordOptions o;
  o.kind = kind;
  o.task = sim::Task::kP1;
  o.seed = seed;
  o.image_px = 0;          // no renderer needed: geometry only
  o.op.hunt_median_s = {3.0};  // short hunting keeps the test fast
  return o;
}

// Tries a few seeds: a seeded seal failure may make one demonstration fail.
RecordResult first_ok(Recording kind) {
  RecordResult r;
  for (std::uint64_t s = 1; s < 6 && !r.ok; ++s) r = record_demonstration(fast(kind, s));
  return r;
}

TEST(Operator, OffCentreLimitKeepsTheLipOnTheFace) {
  EXPECT_NEAR(off_centre_limit_m(0.016), 0.040 - 0.016, 1e-12);
  EXPECT_EQ(off_centre_limit_m(0.05), 0.0);
  EXPECT_LT(RecordOptions{}.off_centre_m, off_centre_limit_m(0.016));
}

TEST(Acquisition, ReversedDisassemblyEndsOnTheBuiltStructure) {
  const RecordResult r = first_ok(Recording::kReverseFull);
  ASSERT_TRUE(r.ok) << r.why;
  const data::Episode& e = r.episode;
  ASSERT_GT(e.length(), 30u);
  EXPECT_TRUE(e.meta.reversed);
  EXPECT_EQ(e.meta.direction, data::Direction::kReverse);
  // eq. (8): the training episode's first pose is the disassembly's last, and back.
  EXPECT_EQ(e.qpos.front(), r.raw.qpos.back());
  EXPECT_EQ(e.qpos.back(), r.raw.qpos.front());
  // The final frame shows the block where the hand built it: on the pad centre.
  const auto& last = e.privileged_state.back();
  const double dx = last[6] - last[3], dy = last[7] - last[4];
  EXPECT_LT(std::hypot(dx, dy), 0.003);
  // One placement in the training episode, released with the block sealed before.
  const auto placements = data::find_placements(e, tool);
  ASSERT_EQ(placements.size(), 1u);
  // Seal timing: no frame is sealed unless suck has been in force (conversion.h).
  for (std::size_t t = 1; t < e.length(); ++t) {
    if (e.contact_regime[t] == CLAP_REGIME_SEALED) {
      EXPECT_TRUE(e.suction_command[t] == 2 || e.suction_command[t - 1] == 2) << t;
    }
  }
  // "Suck" comes on just above the face: the seal follows once the press lands
  // (well under half a second); venting is fast. The reversed episode shows
  // the same delays (forward-consistent, conversion.h).
  const data::SealTiming raw_timing = data::measure_seal_timing(r.raw);
  const data::SealTiming rev_timing = data::measure_seal_timing(e);
  EXPECT_GE(raw_timing.seal_delay_frames, 1);
  EXPECT_LE(raw_timing.seal_delay_frames, 12);
  EXPECT_GE(raw_timing.vent_delay_frames, 0);
  EXPECT_LE(raw_timing.vent_delay_frames, 2);
  EXPECT_EQ(rev_timing.seal_delay_frames, raw_timing.seal_delay_frames);
  EXPECT_EQ(rev_timing.vent_delay_frames, raw_timing.vent_delay_frames);
  std::printf("seal delay %d frames, vent delay %d frames\n", raw_timing.seal_delay_frames,
              raw_timing.vent_delay_frames);
  // The recorded pressure stream covers the episode at ~300 Hz.
  const double span_s = double(e.pressure.t_us.back() - e.pressure.t_us.front()) * 1e-6;
  EXPECT_NEAR(double(e.pressure.t_us.size()) / span_s, 300.0, 15.0);
}

// Through eq. (8): a P4 disassembly that takes the second first-layer block
// out sideways (ExpertConfig::side_approach_m) becomes a demonstration that
// brings it down outside its slot and moves it in at the hover.
TEST(Acquisition, ReversedP4DemonstrationBringsTheSecondBlockDownOutsideWhenToldTo) {
  // In the training episode: block 1's distance from block 0 on the last
  // frame its centre is more than 12 mm above where it ends (the hover
  // leaves 8): the end of its way down into slot 1 (privileged_state: cup
  // tip xyz, pad x y yaw, then per block x y z yaw).
  auto apart_coming_down = [](double side_approach_m) {
    RecordResult r;
    for (std::uint64_t seed = 1; seed < 6 && !r.ok; ++seed) {
      RecordOptions o = fast(Recording::kReverseFull, seed);
      o.task = sim::Task::kP4;
      o.expert.side_approach_m = side_approach_m;
      r = record_demonstration(o);
    }
    EXPECT_TRUE(r.ok) << r.why;
    const auto& rows = r.episode.privileged_state;
    if (!r.ok || rows.empty()) return 0.0;
    const double end_z = rows.back()[6 + 4 + 2];
    double apart = 0.0;
    for (const auto& row : rows)
      if (row[6 + 4 + 2] - end_z > 0.012) apart = std::hypot(row[6 + 4] - row[6], row[6 + 4 + 1] - row[6 + 1]);
    return apart;
  };
  EXPECT_NEAR(apart_coming_down(0.0), 0.080, 0.003);    // straight down beside block 0
  EXPECT_NEAR(apart_coming_down(0.010), 0.090, 0.003);  // 10 mm outside, then in
}

TEST(Acquisition, ForwardDemonstrationsDwellLongerThanReversed) {
  const RecordResult f = first_ok(Recording::kForwardFull);
  const RecordResult r = first_ok(Recording::kReverseFull);
  ASSERT_TRUE(f.ok) << f.why;
  ASSERT_TRUE(r.ok) << r.why;
  const auto pf = data::find_placements(f.episode, tool);
  const auto pr = data::find_placements(r.episode, tool);
  ASSERT_EQ(pf.size(), 1u);
  ASSERT_EQ(pr.size(), 1u);
  // Hunting of ~3 s (median, this test's setting) against a lift straight off.
  EXPECT_GT(pf[0].dwell_s, 1.5);
  EXPECT_LT(pr[0].dwell_s, 1.2);
  EXPECT_GT(pf[0].dwell_s, 2.0 * pr[0].dwell_s);
}

TEST(Acquisition, PatchesAreCutAtTheirPhase) {
  const RecordResult pick = first_ok(Recording::kPickPatch);
  ASSERT_TRUE(pick.ok) << pick.why;
  EXPECT_EQ(pick.episode.meta.segment, data::SegmentKind::kPick);
  // Starts empty-handed and open; ends holding (sealed) the block.
  EXPECT_NE(pick.episode.contact_regime.front(), CLAP_REGIME_SEALED);
  EXPECT_EQ(pick.episode.contact_regime.back(), CLAP_REGIME_SEALED);
  RecordOptions o = fast(Recording::kPlacePatch, 3);
  o.placement = data::ContactPlacement::kOffCentre;
  RecordResult place;
  for (std::uint64_t s = 3; s < 8 && !place.ok; ++s) {
    o.seed = s;
    place = record_demonstration(o);
  }
  ASSERT_TRUE(place.ok) << place.why;
  const data::Episode& e = place.episode;
  EXPECT_EQ(e.meta.segment, data::SegmentKind::kPlace);
  // Reversed: starts holding in transit, ends released on the pad.
  EXPECT_EQ(e.contact_regime.front(), CLAP_REGIME_SEALED);
  EXPECT_NE(e.contact_regime.back(), CLAP_REGIME_SEALED);
  // Off centre: at release the cup is far from the block's top-face centre.
  const auto placements = data::find_placements(e, tool);
  ASSERT_EQ(placements.size(), 1u);
  const auto& row = e.privileged_state[placements[0].release_frame - 1];
  const double off = std::hypot(row[0] - row[6], row[1] - row[7]);
  EXPECT_GT(off, 0.012);
  EXPECT_LT(off, 0.030);
}

// How far the cup tip is from the first block's centre, horizontally, at frame t
// (privileged_state: cup tip xyz, pad x y yaw, then the blocks).
double cup_off_first_block(const data::Episode& e, std::size_t t) {
  const auto& row = e.privileged_state[t];
  return std::hypot(row[0] - row[6], row[1] - row[7]);
}

// A recovery patch starts on the missed press, a few frames before the cup
// lets go of it, and ends with the block sealed near the face's centre.
TEST(Acquisition, RecoveryPatchStartsOnTheMissAndSealsBackOverTheFace) {
  const RecordResult r = first_ok(Recording::kRecoveryPatch);
  ASSERT_TRUE(r.ok) << r.why;
  const data::Episode& e = r.episode;
  EXPECT_EQ(e.meta.segment, data::SegmentKind::kPick);
  ASSERT_GT(e.length(), std::size_t(kRecoveryLeadFrames) + 10);
  const auto lateral = [&](std::size_t t) { return cup_off_first_block(e, t); };
  // Frame 0: sucking on a press whose lip overhangs the edge, not sealed.
  EXPECT_EQ(e.suction_command.front(), std::uint8_t(SuctionCode::kSuck));
  EXPECT_NE(e.contact_regime.front(), CLAP_REGIME_SEALED);
  EXPECT_GT(lateral(0), kRecoveryMissMinM - 0.004);
  // Let go after kRecoveryLeadFrames sucking frames, within eq. (9)'s N = 4.
  for (int t = 0; t < kRecoveryLeadFrames; ++t)
    EXPECT_EQ(e.action_suction[std::size_t(t)], std::uint8_t(SuctionCode::kSuck)) << t;
  EXPECT_EQ(e.action_suction[kRecoveryLeadFrames], std::uint8_t(SuctionCode::kRelease));
  // The seal forms back over the centre, and the patch ends holding it.
  std::size_t sealed = 0;
  while (sealed < e.length() && e.contact_regime[sealed] != CLAP_REGIME_SEALED) ++sealed;
  ASSERT_LT(sealed, e.length());
  EXPECT_LT(lateral(sealed), 0.010);
  EXPECT_EQ(e.contact_regime.back(), CLAP_REGIME_SEALED);
}

// A correction patch starts just before the descent with the cup off the
// press point, closes the gap on the way down and ends holding the block.
TEST(Acquisition, CorrectionPatchStartsOffThePointAndCorrectsOnTheWayDown) {
  const RecordResult r = first_ok(Recording::kCorrectionPatch);
  ASSERT_TRUE(r.ok) << r.why;
  const data::Episode& e = r.episode;
  EXPECT_EQ(e.meta.segment, data::SegmentKind::kPick);
  ASSERT_GT(e.length(), std::size_t(kCorrectionLeadFrames) + 10);
  const auto lateral = [&](std::size_t t) { return cup_off_first_block(e, t); };
  // Frame 0: empty-handed above the block, off the point by the drawn offset.
  EXPECT_EQ(e.suction_command.front(), std::uint8_t(SuctionCode::kRelease));
  EXPECT_NE(e.contact_regime.front(), CLAP_REGIME_SEALED);
  EXPECT_GT(lateral(0), kCorrectionOffsetMinM - 0.003);
  EXPECT_LT(lateral(0), kCorrectionOffsetMaxM + 0.003);
  const double lip_height_at_start = e.privileged_state[0][2];
  // The first press comes down over the centre and seals there.
  std::size_t press = 0;
  while (press < e.length() && e.action_suction[press] != std::uint8_t(SuctionCode::kSuck)) ++press;
  ASSERT_LT(press, e.length());
  EXPECT_LT(lateral(press), 0.006);
  EXPECT_LT(e.privileged_state[press][2], lip_height_at_start - 0.02);  // it went down to get there
  EXPECT_EQ(e.contact_regime.back(), CLAP_REGIME_SEALED);
}

// The offsets are the caller's: drawn small, the approach ends a few
// millimetres off and still comes down over the centre.
TEST(Acquisition, CorrectionPatchOffsetsAreTheOnesAskedFor) {
  RecordResult r;
  for (std::uint64_t s = 1; s < 6 && !r.ok; ++s) {
    RecordOptions o = fast(Recording::kCorrectionPatch, s);
    o.correction_offset_min_m = 0.003, o.correction_offset_max_m = 0.004;
    r = record_demonstration(o);
  }
  ASSERT_TRUE(r.ok) << r.why;
  const data::Episode& e = r.episode;
  const auto lateral = [&](std::size_t t) { return cup_off_first_block(e, t); };
  // The hover, just before the descent (the first frames may still be closing on it).
  const std::size_t hover = kCorrectionLeadFrames - 1;
  EXPECT_LT(lateral(hover), 0.004 + 0.0015);  // the default draws 8-35 mm
  EXPECT_GT(lateral(hover), 0.003 - 0.0015);
  std::size_t press = 0;
  while (press < e.length() && e.action_suction[press] != std::uint8_t(SuctionCode::kSuck)) ++press;
  ASSERT_LT(press, e.length());
  EXPECT_LT(lateral(press), 0.006);
  RecordOptions bad = fast(Recording::kCorrectionPatch, 1);
  bad.correction_offset_min_m = 0.01, bad.correction_offset_max_m = 0.005;
  EXPECT_THROW(record_demonstration(bad), std::invalid_argument);
  bad.correction_offset_min_m = 0.0;
  EXPECT_THROW(record_demonstration(bad), std::invalid_argument);
}

// With a dwell, the correction patch's cup rests at its off hover before the
// descent moves it back; without one it is already going down and back there.
TEST(Acquisition, CorrectionPatchDwellRestsAtTheOffHoverFirst) {
  constexpr double kDwellS = 0.3;  // 9 frames
  const auto record = [](double dwell_s) {
    RecordResult r;
    for (std::uint64_t s = 1; s < 6 && !r.ok; ++s) {
      RecordOptions o = fast(Recording::kCorrectionPatch, s);
      o.correction_offset_min_m = o.correction_offset_max_m = 0.012;
      o.correction_dwell_s = dwell_s;
      r = record_demonstration(o);
    }
    return r;
  };
  const RecordResult rested = record(kDwellS), direct = record(0.0);
  ASSERT_TRUE(rested.ok) << rested.why;
  ASSERT_TRUE(direct.ok) << direct.why;
  ASSERT_EQ(rested.episode.meta.seed, direct.episode.meta.seed);
  // The leader arm's latency and the controller's lag let the rest, and the
  // move, show a few frames late: compare 10 frames on.
  const std::size_t hover = kCorrectionLeadFrames - 1, later = hover + 10;
  const auto lateral = [](const data::Episode& e, std::size_t t) { return cup_off_first_block(e, t); };
  const auto height = [](const data::Episode& e, std::size_t t) { return e.privileged_state[t][2]; };
  ASSERT_GT(rested.episode.length(), later);
  // At rest: still off by the offset and at the hover's height.
  EXPECT_GT(lateral(rested.episode, later), 0.012 - 0.002);
  EXPECT_NEAR(height(rested.episode, later), height(rested.episode, hover), 0.002);
  // No dwell: by then well on the way down and back.
  EXPECT_LT(lateral(direct.episode, later), lateral(rested.episode, later) - 0.003);
  EXPECT_LT(height(direct.episode, later), height(direct.episode, hover) - 0.005);
  // Either way the press is made over the point, and the rest adds its frames.
  for (const RecordResult* r : {&rested, &direct}) {
    const data::Episode& e = r->episode;
    std::size_t press = 0;
    while (press < e.length() && e.action_suction[press] != std::uint8_t(SuctionCode::kSuck)) ++press;
    ASSERT_LT(press, e.length());
    EXPECT_LT(lateral(e, press), 0.006);
  }
  EXPECT_GE(rested.episode.length(), direct.episode.length() + 6);
  RecordOptions bad = fast(Recording::kCorrectionPatch, 1);
  bad.correction_dwell_s = -0.1;
  EXPECT_THROW(record_demonstration(bad), std::invalid_argument);
}

// A placement correction patch starts holding the block above the pad but off
// the set-down point, moves back over it on the way down, and ends let go
// with the block on its goal.
TEST(Acquisition, PlaceCorrectionPatchStartsOffTheSlotAndCorrectsOnTheWayDown) {
  const RecordResult r = first_ok(Recording::kPlaceCorrectionPatch);
  ASSERT_TRUE(r.ok) << r.why;
  const data::Episode& e = r.episode;
  EXPECT_EQ(e.meta.segment, data::SegmentKind::kPlace);
  EXPECT_EQ(e.meta.direction, data::Direction::kForward);
  ASSERT_GT(e.length(), std::size_t(kCorrectionLeadFrames) + 10);
  // P1's goal is the pad's centre: the block's offset from it.
  const auto off_goal = [&](std::size_t t) {
    const auto& row = e.privileged_state[t];
    return std::hypot(row[6] - row[3], row[7] - row[4]);
  };
  // Frame 0: holding the block above the pad, off by the drawn offset.
  EXPECT_EQ(e.suction_command.front(), std::uint8_t(SuctionCode::kSuck));
  EXPECT_EQ(e.contact_regime.front(), CLAP_REGIME_SEALED);
  EXPECT_GT(off_goal(0), kCorrectionOffsetMinM - 0.004);
  EXPECT_LT(off_goal(0), kCorrectionOffsetMaxM + 0.004);
  const double block_height_at_start = e.privileged_state[0][8];
  // It is let go over the centre, after going down to get there.
  std::size_t release = 0;
  while (release < e.length() && e.action_suction[release] != std::uint8_t(SuctionCode::kRelease)) ++release;
  ASSERT_LT(release, e.length());
  EXPECT_LT(off_goal(release), 0.005);
  EXPECT_LT(e.privileged_state[release][8], block_height_at_start - 0.005);
  // The patch ends let go, the cup clear above the block.
  EXPECT_EQ(e.action_suction.back(), std::uint8_t(SuctionCode::kRelease));
  EXPECT_NE(e.contact_regime.back(), CLAP_REGIME_SEALED);
  EXPECT_GT(e.privileged_state.back()[2], e.privileged_state[release][2] + 0.01);
  EXPECT_LT(off_goal(e.length() - 1), 0.005);
}

// A placement correction onto a block, the blocks on the pad before it set
// down 10-15 mm off their slots, trying a few seeds.
RecordResult first_ok_onto_a_block_off_its_slot(sim::Task task) {
  RecordResult r;
  for (std::uint64_t s = 1; s < 6 && !r.ok; ++s) {
    RecordOptions o = fast(Recording::kPlaceCorrectionPatch, s);
    o.task = task;
    o.support_offset_min_m = 0.010;
    o.support_offset_max_m = 0.015;
    r = record_demonstration(o);
  }
  return r;
}

TEST(Acquisition, PlaceCorrectionOntoABlockOffItsSlotSetsDownOnTheBlockAsItStands) {
  const RecordResult r = first_ok_onto_a_block_off_its_slot(sim::Task::kP2);
  ASSERT_TRUE(r.ok) << r.why;
  const data::Episode& e = r.episode;
  // Privileged row: cup tip xyz, pad x y yaw, then block0 x y z yaw, block1 ...
  const auto& first = e.privileged_state.front();
  // The corrected placement is P2's second: block0 stands on the pad, 10-15 mm off the slot.
  const double bottom_off_slot = std::hypot(first[6] - first[3], first[7] - first[4]);
  EXPECT_GT(bottom_off_slot, 0.010 - 0.003);
  EXPECT_LT(bottom_off_slot, 0.015 + 0.003);
  EXPECT_LT(first[8], 0.06);  // on the pad, not held
  std::size_t release = 0;
  while (release < e.length() && e.action_suction[release] != std::uint8_t(SuctionCode::kRelease)) ++release;
  ASSERT_LT(release, e.length());
  // Let go over the block beneath, not over the slot.
  const auto& let_go = e.privileged_state[release];
  EXPECT_LT(std::hypot(let_go[10] - let_go[6], let_go[11] - let_go[7]), 0.005);
  EXPECT_GT(std::hypot(let_go[10] - let_go[3], let_go[11] - let_go[4]), 0.005);
}

TEST(Acquisition, P4sFirstLayerStandsOffItsSlotsButNeverTowardsTheStackBeside) {
  const RecordResult r = first_ok_onto_a_block_off_its_slot(sim::Task::kP4);
  ASSERT_TRUE(r.ok) << r.why;
  const data::Episode& e = r.episode;
  const auto& row = e.privileged_state.front();
  const double c = std::cos(row[5]), s = std::sin(row[5]);
  // Both first-layer blocks are on the pad before the corrected (second-layer)
  // placement: block i in slot i, at -x and +x half an edge along the pad.
  for (int i = 0; i < 2; ++i) {
    const double along = i == 0 ? -tasks::kHalfEdgeM : tasks::kHalfEdgeM;
    const double dx = row[6 + 4 * i] - (row[3] + c * along), dy = row[7 + 4 * i] - (row[4] + s * along);
    EXPECT_GT(std::hypot(dx, dy), 0.010 - 0.003) << "block " << i;
    EXPECT_LT(std::hypot(dx, dy), 0.015 + 0.003) << "block " << i;
    // Its offset along the pad's x points away from the slot beside.
    EXPECT_GT((dx * c + dy * s) * (i == 0 ? -1.0 : 1.0), -0.002) << "block " << i;
  }
  // The corrected block (held, highest) is let go over the one beneath it.
  const int held = row[8 + 4 * 2] > row[8 + 4 * 3] ? 2 : 3;
  std::size_t release = 0;
  while (release < e.length() && e.action_suction[release] != std::uint8_t(SuctionCode::kRelease)) ++release;
  ASSERT_LT(release, e.length());
  const auto& let_go = e.privileged_state[release];
  EXPECT_LT(std::hypot(let_go[6 + 4 * held] - let_go[6 + 4 * (held - 2)],
                       let_go[7 + 4 * held] - let_go[7 + 4 * (held - 2)]), 0.005);
}

TEST(Acquisition, SupportOffsetsNeedATaskThatStacksAndAnOrderedRange) {
  RecordOptions o = fast(Recording::kPlaceCorrectionPatch, 1);
  o.support_offset_max_m = 0.01;
  EXPECT_THROW(record_demonstration(o), std::invalid_argument);  // P1
  o.task = sim::Task::kP2;
  o.support_offset_min_m = 0.02;
  EXPECT_THROW(record_demonstration(o), std::invalid_argument);  // min > max
}

// A collection killed mid-episode leaves only complete, loadable episodes.
// A chunk that moves the cup top-down to `target` in 30 of its 50 steps
// (joint-space interpolation to an IK solution), every step commanding `suction`.
policy::ActionChunk chunk_towards(const robot::Observation& obs, const Vec3& target, SuctionCode suction) {
  const auto ik = kinematics::inverse_kinematics(
      kinematics::top_down_pose(target.x, target.y, target.z, std::atan2(target.y, target.x)), obs.q);
  policy::ActionChunk chunk;
  for (int k = 0; k < policy::kChunkSize; ++k) {
    robot::Action a;
    const double f = std::min(1.0, double(k + 1) / 30.0);
    for (int j = 0; j < kNumArmJoints; ++j) a.q_target[j] = obs.q[j] + f * (ik.q[j] - obs.q[j]);
    a.suction = suction;
    chunk.actions.push_back(a);
  }
  return chunk;
}

// A takeover of `kind` led by `lead`, trying a few seeds.
RecordResult first_ok_takeover(Recording kind, policy::Policy& lead, sim::Task task = sim::Task::kP1,
                               int block = 1) {
  RecordResult r;
  for (std::uint64_t s = 1; s < 6 && !r.ok; ++s) {
    RecordOptions o = fast(kind, s);
    o.task = task;
    o.takeover_block = block;
    o.lead_policy = &lead;
    o.lead_max_s = 20.0;
    r = record_demonstration(o);
  }
  return r;
}

// A stand-in for a learned policy that presses beside a block: it reads the
// block from the simulator's privileged row, brings the cup 20 mm off its
// centre, 3 mm over its face, and commands suction once there.
class PressesBesideTheBlock final : public policy::Policy {
 public:
  static constexpr double kOffM = 0.020;
  explicit PressesBesideTheBlock(int block = 0) : block_(block) {}
  policy::PolicyInfo info() const override { return {"presses-beside", "", policy::StateSemantics::kPressure}; }
  policy::ActionChunk infer(const robot::Observation& obs) override {
    const float* b = obs.ground_truth.data() + 6 + 4 * block_;  // cup tip xyz, pad x y yaw, per block x y z yaw
    const double top = b[2] + tasks::kHalfEdgeM;
    const Vec3 target{b[0] + kOffM, b[1], top + 0.003};
    const Vec3 tip = tool(obs.q);
    const bool there = std::hypot(tip.x - target.x, tip.y - target.y) < 0.004 && std::abs(tip.z - target.z) < 0.004;
    policy::ActionChunk chunk = chunk_towards(obs, target, SuctionCode::kRelease);
    for (std::size_t k = 3; there && k < chunk.actions.size(); ++k) chunk.actions[k].suction = SuctionCode::kSuck;
    return chunk;
  }

 private:
  int block_;
};

// A takeover patch keeps the expert's part alone: it starts where the lead
// policy brought the cup, low and beside the block, and moves over the face
// at that height (no climb to the transit height) to press, seal and lift.
TEST(Acquisition, TakeoverPatchStartsWhereThePolicyPressedAndCorrectsFromThere) {
  PressesBesideTheBlock lead;
  const RecordResult r = first_ok_takeover(Recording::kTakeoverPatch, lead);
  ASSERT_TRUE(r.ok) << r.why;
  const data::Episode& e = r.episode;
  EXPECT_EQ(e.meta.segment, data::SegmentKind::kPick);
  EXPECT_EQ(e.meta.direction, data::Direction::kForward);
  const auto top = [&](std::size_t t) { return double(e.privileged_state[t][8]) + tasks::kHalfEdgeM; };
  // Frame 0 is the lead policy's state: beside the block, near its face, no suction yet.
  EXPECT_GT(cup_off_first_block(e, 0), PressesBesideTheBlock::kOffM - 0.005);
  EXPECT_LT(e.privileged_state[0][2], top(0) + 0.012);
  EXPECT_GT(e.time_s.front(), 0.5);  // the lead-in ran and is not in the episode
  EXPECT_NEAR(r.handover_s, e.time_s.front(), 1e-6);
  EXPECT_NEAR(r.handover_offset_m, cup_off_first_block(e, 0), 0.002);
  EXPECT_EQ(e.suction_command.front(), std::uint8_t(SuctionCode::kRelease));
  std::size_t press = 0;
  while (press < e.length() && e.action_suction[press] != std::uint8_t(SuctionCode::kSuck)) ++press;
  ASSERT_LT(press, e.length());
  for (std::size_t t = 0; t < press; ++t)
    EXPECT_LT(e.privileged_state[t][2], top(t) + tasks::kHoverAboveTopM + 0.01) << t;
  EXPECT_LT(cup_off_first_block(e, press), 0.006);
  EXPECT_EQ(e.contact_regime.back(), CLAP_REGIME_SEALED);
}

// In a mono scene the expert serves the block the policy went for.
TEST(Acquisition, MonoTakeoverPatchPicksTheBlockThePolicyWentFor) {
  PressesBesideTheBlock lead(1);
  const RecordResult r = first_ok_takeover(Recording::kTakeoverPatch, lead, sim::Task::kP2);
  ASSERT_TRUE(r.ok) << r.why;
  const auto& first = r.episode.privileged_state.front();
  const auto& last = r.episode.privileged_state.back();
  EXPECT_GT(last[6 + 4 + 2] - first[6 + 4 + 2], 0.01);  // block 1 is lifted
  EXPECT_NEAR(last[6 + 2], first[6 + 2], 0.002);        // block 0 stays where it was
  EXPECT_EQ(r.episode.contact_regime.back(), CLAP_REGIME_SEALED);
}

// A stand-in for a learned policy that sets down beside the slot: it picks
// block 0 at its centre, carries it 60 mm up, lowers it beside the pad's
// centre (P1's slot) until its bottom is 10 mm over the table, and lets go.
class SetsDownBesideTheSlot final : public policy::Policy {
 public:
  static constexpr double kOffM = 0.030;
  policy::PolicyInfo info() const override { return {"sets-down-beside", "", policy::StateSemantics::kPressure}; }
  policy::ActionChunk infer(const robot::Observation& obs) override {
    const auto& row = obs.ground_truth;  // cup tip xyz, pad x y yaw, block 0 x y z yaw
    const Vec3 tip = tool(obs.q);
    const bool held = obs.contact.held();
    Vec3 target;
    SuctionCode suction = SuctionCode::kRelease;
    if (!held) {
      const double top = row[8] + tasks::kHalfEdgeM;
      target = {row[6], row[7], top - 0.004};
      const bool pressing = std::hypot(tip.x - row[6], tip.y - row[7]) < 0.003 && tip.z < top + 0.001;
      suction = pressing ? SuctionCode::kSuck : SuctionCode::kRelease;
    } else {
      const Vec3 beside{row[3] + kOffM, row[4], 2 * tasks::kHalfEdgeM + 0.010};
      const bool over = std::hypot(tip.x - beside.x, tip.y - beside.y) < 0.005;
      target = over ? beside : Vec3{beside.x, beside.y, 2 * tasks::kHalfEdgeM + 0.060};
      const bool down = over && std::abs(tip.z - beside.z) < 0.003;
      suction = down ? SuctionCode::kRelease : SuctionCode::kSuck;
    }
    return chunk_towards(obs, target, suction);
  }
};

// A placement takeover starts holding the block where the lead policy was
// about to let it go, and the expert carries it over its slot at that height
// (no climb to the carrying height), sets it down and lets go.
TEST(Acquisition, PlaceTakeoverPatchStartsWhereThePolicyLetGoAndSetsDownOnTheSlot) {
  SetsDownBesideTheSlot lead;
  const RecordResult r = first_ok_takeover(Recording::kPlaceTakeoverPatch, lead);
  ASSERT_TRUE(r.ok) << r.why;
  const data::Episode& e = r.episode;
  EXPECT_EQ(e.meta.segment, data::SegmentKind::kPlace);
  const auto from_slot = [&](std::size_t t) {
    const auto& row = e.privileged_state[t];
    return std::hypot(row[6] - row[3], row[7] - row[4]);
  };
  // Frame 0: sealed, the block beside the slot by the lead's offset.
  EXPECT_EQ(e.contact_regime.front(), CLAP_REGIME_SEALED);
  EXPECT_EQ(e.suction_command.front(), std::uint8_t(SuctionCode::kSuck));
  EXPECT_GT(from_slot(0), SetsDownBesideTheSlot::kOffM - 0.008);
  EXPECT_NEAR(r.handover_offset_m, from_slot(0), 0.003);
  std::size_t release = 0;
  while (release < e.length() && e.action_suction[release] != std::uint8_t(SuctionCode::kRelease)) ++release;
  ASSERT_LT(release, e.length());
  for (std::size_t t = 0; t < release; ++t)
    EXPECT_LT(e.privileged_state[t][2], e.privileged_state[0][2] + 0.03) << t;
  // Let go on the slot, and the episode ends with the cup clear of it.
  EXPECT_LT(from_slot(e.length() - 1), 0.008);
  EXPECT_NE(e.contact_regime.back(), CLAP_REGIME_SEALED);
}

// A stand-in for a learned policy that gets P2's first block right and the
// second wrong: it picks block 0 at its centre and sets it down on the pad's
// centre (P2's first slot), then presses 20 mm beside block 1 (kPress) or
// picks it and sets it down 25 mm beside block 0's top (kSetDown). Every move
// between blocks goes through a height clear of them.
class BuildsTheFirstBlock final : public policy::Policy {
 public:
  enum class Then { kPress, kSetDown };
  static constexpr double kPressOffM = 0.020, kSetOffM = 0.025;
  explicit BuildsTheFirstBlock(Then then) : then_(then) {}
  policy::PolicyInfo info() const override { return {"builds-the-first", "", policy::StateSemantics::kPressure}; }
  policy::ActionChunk infer(const robot::Observation& obs) override {
    const auto& row = obs.ground_truth;  // cup tip xyz, pad x y yaw, per block x y z yaw
    const Vec3 tip = tool(obs.q);
    const Vec3 b0{row[6], row[7], row[8]}, b1{row[10], row[11], row[12]};
    const auto under_cup = [&](const Vec3& b) {
      return std::hypot(b.x - tip.x, b.y - tip.y) < 0.03 && std::abs(b.z + tasks::kHalfEdgeM - tip.z) < 0.01;
    };
    const bool held = obs.contact.held();
    const bool placed0 = !(held && under_cup(b0)) && std::hypot(b0.x - row[3], b0.y - row[4]) < 0.01 &&
                         b0.z < tasks::kHalfEdgeM + 0.005;
    const double edge = 2 * tasks::kHalfEdgeM;
    if (held && under_cup(b0))  // set block 0 down on the pad's centre
      return place_at(obs, tip, {row[3], row[4], edge + 0.001});
    if (!placed0) return pick(obs, tip, b0, 0.0);
    if (!held) return pick(obs, tip, b1, then_ == Then::kPress ? kPressOffM : 0.0);
    return place_at(obs, tip, {b0.x + kSetOffM, b0.y, b0.z + tasks::kHalfEdgeM + 0.010 + edge});
  }

 private:
  static constexpr double kClearZ = 0.26;
  // Up, across at kClearZ, down: the next target on the way to `target`
  // (a joint-space descent drifts a few millimetres).
  static Vec3 via_clear_height(const Vec3& tip, const Vec3& target) {
    if (std::hypot(tip.x - target.x, tip.y - target.y) < 0.02) return target;
    if (tip.z < kClearZ - 0.01) return {tip.x, tip.y, kClearZ};
    return {target.x, target.y, kClearZ};
  }
  static policy::ActionChunk pick(const robot::Observation& obs, const Vec3& tip, const Vec3& block, double off) {
    const double top = block.z + tasks::kHalfEdgeM;
    const Vec3 target{block.x + off, block.y, off > 0 ? top + 0.003 : top - 0.004};
    const bool there = std::hypot(tip.x - target.x, tip.y - target.y) < 0.004 && tip.z < top + 0.006;
    policy::ActionChunk chunk = chunk_towards(obs, via_clear_height(tip, target), SuctionCode::kRelease);
    for (std::size_t k = 3; there && k < chunk.actions.size(); ++k) chunk.actions[k].suction = SuctionCode::kSuck;
    return chunk;
  }
  static policy::ActionChunk place_at(const robot::Observation& obs, const Vec3& tip, const Vec3& lip) {
    const bool down = std::hypot(tip.x - lip.x, tip.y - lip.y) < 0.004 && std::abs(tip.z - lip.z) < 0.003;
    return chunk_towards(obs, via_clear_height(tip, lip), down ? SuctionCode::kRelease : SuctionCode::kSuck);
  }
  Then then_;
};

// At the task's second block the lead builds the first, and the expert
// takes over at its press beside the second: it leaves block 0 standing in
// its slot and presses, seals and lifts block 1.
TEST(Acquisition, TakeoverAtTheSecondBlockGoesOnFromTheLeadsFirst) {
  BuildsTheFirstBlock lead(BuildsTheFirstBlock::Then::kPress);
  const RecordResult r = first_ok_takeover(Recording::kTakeoverPatch, lead, sim::Task::kP2, 2);
  ASSERT_TRUE(r.ok) << r.why;
  EXPECT_EQ(r.handover_block, 2);
  const auto& first = r.episode.privileged_state.front();
  const auto& last = r.episode.privileged_state.back();
  EXPECT_LT(std::hypot(first[6] - first[3], first[7] - first[4]), 0.01);  // block 0 on the pad
  EXPECT_NEAR(r.handover_offset_m, std::hypot(first[0] - first[10], first[1] - first[11]), 0.002);
  EXPECT_GT(r.handover_offset_m, BuildsTheFirstBlock::kPressOffM - 0.006);
  EXPECT_GT(last[12] - first[12], 0.01);                                  // block 1 is lifted
  for (int i = 6; i < 9; ++i) EXPECT_NEAR(last[i], first[i], 0.002) << i;  // block 0 stays
  EXPECT_EQ(r.episode.contact_regime.back(), CLAP_REGIME_SEALED);
}

// The same at the set-down: the expert takes block 1 over from a lead about
// to let it go beside block 0, and sets it down on block 0 as it stands.
TEST(Acquisition, PlaceTakeoverAtTheSecondBlockSetsDownOnTheFirst) {
  BuildsTheFirstBlock lead(BuildsTheFirstBlock::Then::kSetDown);
  const RecordResult r = first_ok_takeover(Recording::kPlaceTakeoverPatch, lead, sim::Task::kP2, 2);
  ASSERT_TRUE(r.ok) << r.why;
  EXPECT_EQ(r.handover_block, 2);
  const auto& first = r.episode.privileged_state.front();
  const auto& last = r.episode.privileged_state.back();
  EXPECT_EQ(r.episode.contact_regime.front(), CLAP_REGIME_SEALED);
  EXPECT_GT(std::hypot(first[10] - first[6], first[11] - first[7]), BuildsTheFirstBlock::kSetOffM - 0.008);
  EXPECT_LT(std::hypot(last[10] - last[6], last[11] - last[7]), 0.006);  // on block 0 where it stands
  EXPECT_NEAR(last[12] - last[8], 2 * tasks::kHalfEdgeM, 0.005);
  EXPECT_NE(r.episode.contact_regime.back(), CLAP_REGIME_SEALED);
}

// A lead that cannot build P2's first block (it holds still until block 0
// stands on the pad, then goes on as BuildsTheFirstBlock's set-down): led
// from the start its takes fail; with the expert building the first block
// they start, as the lead's own would, with block 1 held beside block 0.
class OnlyTheSecondBlock final : public policy::Policy {
 public:
  policy::PolicyInfo info() const override { return {"only-the-second", "", policy::StateSemantics::kPressure}; }
  policy::ActionChunk infer(const robot::Observation& obs) override {
    const auto& row = obs.ground_truth;
    if (std::hypot(row[6] - row[3], row[7] - row[4]) < 0.01 && row[8] < tasks::kHalfEdgeM + 0.005)
      return then_.infer(obs);
    policy::ActionChunk still;
    robot::Action a;
    for (int j = 0; j < kNumArmJoints; ++j) a.q_target[j] = obs.q[j];
    still.actions.assign(policy::kChunkSize, a);
    return still;
  }

 private:
  BuildsTheFirstBlock then_{BuildsTheFirstBlock::Then::kSetDown};
};

TEST(Acquisition, PlaceTakeoverWithTheExpertBuildingTheBlocksBeforeLeadsOneBlockOnly) {
  OnlyTheSecondBlock lead;
  RecordOptions o = fast(Recording::kPlaceTakeoverPatch, 1);
  o.task = sim::Task::kP2;
  o.takeover_block = 2;
  o.lead_policy = &lead;
  o.lead_max_s = 20.0;
  const RecordResult led = record_demonstration(o);
  EXPECT_FALSE(led.ok);
  EXPECT_NE(led.why.find("built 0 of the 1 blocks before block 2"), std::string::npos) << led.why;

  o.expert_builds_before = true;
  RecordResult r;
  for (std::uint64_t s = 1; s < 6 && !r.ok; ++s) {
    o.seed = s;
    r = record_demonstration(o);
  }
  ASSERT_TRUE(r.ok) << r.why;
  const auto& first = r.episode.privileged_state.front();
  const auto& last = r.episode.privileged_state.back();
  EXPECT_LT(std::hypot(first[6] - first[3], first[7] - first[4]), 0.01);  // the expert's block 0 on the pad
  EXPECT_EQ(r.episode.contact_regime.front(), CLAP_REGIME_SEALED);
  EXPECT_GT(std::hypot(first[10] - first[6], first[11] - first[7]), BuildsTheFirstBlock::kSetOffM - 0.008);
  EXPECT_LT(std::hypot(last[10] - last[6], last[11] - last[7]), 0.006);  // block 1 set down on block 0
  EXPECT_NEAR(last[12] - last[8], 2 * tasks::kHalfEdgeM, 0.005);
}

// A lead that never builds the blocks before the handover fails the take,
// saying so; a block past the task's is refused.
TEST(Acquisition, TakeoverPastTheFirstBlockNeedsTheLeadToBuildTheOnesBefore) {
  PressesBesideTheBlock lead;
  RecordOptions o = fast(Recording::kTakeoverPatch, 1);
  o.task = sim::Task::kP2;
  o.lead_policy = &lead;
  o.lead_max_s = 3.0;
  o.takeover_block = 2;
  const RecordResult r = record_demonstration(o);
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.why.find("built 0 of the 1 blocks before block 2"), std::string::npos) << r.why;
  o.takeover_block = 3;
  EXPECT_THROW(record_demonstration(o), std::invalid_argument);
}

TEST(Acquisition, TakeoverPatchNeedsALeadPolicy) {
  EXPECT_THROW(record_demonstration(fast(Recording::kTakeoverPatch, 1)), std::invalid_argument);
}

TEST(Acquisition, KilledCollectionLeavesOnlyCompleteEpisodes) {
  const fs::path dir = fs::temp_directory_path() / ("clap_collect_kill_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    CollectOptions c;
    c.record = fast(Recording::kReverseFull, 11);
    c.episodes = 50;
    c.progress = false;
    collect(c, directory_sink(dir));
    ::_exit(0);
  }
  // Wait for the first complete episode, then kill somewhere inside a later one.
  const auto t0 = std::chrono::steady_clock::now();
  while (data::list_episode_files(dir).empty() &&
         std::chrono::steady_clock::now() - t0 < std::chrono::seconds(120))
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  std::this_thread::sleep_for(std::chrono::milliseconds(700));
  ::kill(child, SIGKILL);
  int status = 0;
  ::waitpid(child, &status, 0);
  ASSERT_TRUE(WIFSIGNALED(status)) << "the collection finished before it was killed";
  const auto files = data::list_episode_files(dir);
  ASSERT_FALSE(files.empty());
  for (const auto& f : files) {
    const data::Episode e = data::read_episode(f);  // throws on a partial file
    EXPECT_TRUE(e.meta.reversed);
  }
  if (fs::exists(dir / "raw")) {
    for (const auto& f : data::list_episode_files(dir / "raw")) EXPECT_NO_THROW(data::read_episode(f));
  }
  fs::remove_all(dir);
}

// A stop asked for mid-collection (Ctrl-C, SIGTERM) ends it after the
// episode in hand: that one is written whole, no later one is tried, and the
// summary says it stopped rather than that episodes were given up.
TEST(Acquisition, AStopRequestEndsTheCollectionAfterTheEpisodeInHand) {
  CollectOptions c;
  c.record = fast(Recording::kPickPatch, 21);
  c.episodes = 4;
  c.progress = false;
  int sunk = 0;
  const CollectSummary s = collect(c, [&](const std::string&, const RecordResult& r) {
    EXPECT_TRUE(r.ok);
    ++sunk;
    request_stop();
  });
  clear_stop_request();
  EXPECT_TRUE(s.stopped);
  EXPECT_EQ(sunk, 1);
  EXPECT_EQ(s.written, 1);
  EXPECT_EQ(s.gave_up, 0);
  const CollectSummary again = collect(c, [&](const std::string&, const RecordResult&) { ++sunk; });
  EXPECT_FALSE(again.stopped);
  EXPECT_EQ(again.written, 4);
}

TEST(Presets, UnknownNameSuggestsTheClosest) {
  EXPECT_EQ(corpus_preset("paper").reverse_per_task * 3, 375);
  EXPECT_EQ(corpus_preset("paper").picks_per_task + corpus_preset("paper").placements_per_task, 64);
  try {
    corpus_preset("quik");
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("'quick'"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace clap::collect
