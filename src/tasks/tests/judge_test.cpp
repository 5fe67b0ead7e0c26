// The judge on hand-made poses: exact geometry, no simulator.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <tuple>

#include "clap/tasks/judge.h"
#include "clap/tasks/scene_random.h"
#include "clap/tasks/task_layout.h"

namespace clap::tasks {
namespace {

using sim::Colours;
using sim::Task;

sim::SceneSpec scene_with_pad(Task task, Colours colours, double x, double y, double yaw) {
  sim::SceneSpec s = random_scene(task, colours, 21).spec;
  s.pad.position = {x, y};
  s.pad.yaw = yaw;
  return s;
}

Pose shifted(Pose p, double dx, double dy, double dz = 0) {
  p.position.x += dx;
  p.position.y += dy;
  p.position.z += dz;
  return p;
}

TEST(Judge, PerfectP2StackSucceedsWithZeroError) {
  const auto s = scene_with_pad(Task::kP2, Colours::kPoly, 0.35, -0.05, 0.4);
  const auto goals = goal_poses(s);
  const Verdict v = judge_structure(s, goals, goals);
  EXPECT_TRUE(v.success) << v.reason;
  EXPECT_NEAR(v.error_mm, 0.0, 1e-9);
  EXPECT_NEAR(v.max_overhang_mm, 0.0, 1e-9);
}

TEST(Judge, StackErrorIsTheTopBlockShift) {
  const auto s = scene_with_pad(Task::kP2, Colours::kPoly, 0.35, 0.0, 0.0);
  auto blocks = goal_poses(s);
  blocks[1] = shifted(blocks[1], 0.012, 0.0);
  const Verdict v = judge_structure(s, blocks, blocks);
  EXPECT_NEAR(v.error_mm, 12.0, 1e-6);
  EXPECT_TRUE(v.success) << v.reason;
}

TEST(Judge, TopBlockShifted25mmFailsAsC) {
  const auto s = scene_with_pad(Task::kP2, Colours::kPoly, 0.35, 0.1, -1.0);
  auto blocks = goal_poses(s);
  blocks[1] = shifted(blocks[1], 0.025 * std::cos(-1.0), 0.025 * std::sin(-1.0));
  const Verdict v = judge_structure(s, blocks, blocks);
  EXPECT_FALSE(v.success);
  EXPECT_GT(v.error_mm, 20.0);
  EXPECT_NEAR(v.error_mm, 25.0, 1e-6);
  TrialRecord r;
  r.scene = s;
  r.withdrawn = blocks;
  r.settled = blocks;
  EXPECT_EQ(classify_failure(r, v), FailureClass::kC);
}

TEST(Judge, RotatedTopBlockErrorIsTheCornerArc) {
  const auto s = scene_with_pad(Task::kP2, Colours::kMono, 0.35, 0.0, 0.0);
  auto blocks = goal_poses(s);
  const double a = 10.0 * M_PI / 180.0;
  blocks[1] = pose_from_xyz_yaw(blocks[1].position.x, blocks[1].position.y,
                                blocks[1].position.z, a);
  const Verdict v = judge_structure(s, blocks, blocks);
  // A corner at radius 40*sqrt(2) mm turned by a: chord 2 r sin(a/2).
  EXPECT_NEAR(v.error_mm, 2 * 40 * std::sqrt(2.0) * std::sin(a / 2), 1e-6);
  // 90 degrees is the same square: no error (four-fold symmetry).
  blocks[1] = pose_from_xyz_yaw(blocks[1].position.x, blocks[1].position.y,
                                blocks[1].position.z, M_PI / 2);
  EXPECT_NEAR(judge_structure(s, blocks, blocks).error_mm, 0.0, 1e-6);
}

TEST(Judge, OverhangDetected) {
  const auto s = scene_with_pad(Task::kP1, Colours::kMono, 0.30, 0.0, 0.7);
  auto blocks = goal_poses(s);
  // 8 mm along the pad's x: still inside (10 mm margin).
  auto inside = blocks;
  inside[0] = shifted(inside[0], 0.008 * std::cos(0.7), 0.008 * std::sin(0.7));
  Verdict v = judge_structure(s, inside, inside);
  EXPECT_TRUE(v.no_overhang);
  EXPECT_TRUE(v.success) << v.reason;
  EXPECT_NEAR(v.error_mm, 8.0, 1e-6);  // P1: against the goal footprint, for information
  // 13 mm: 3 mm over the edge.
  auto over = blocks;
  over[0] = shifted(over[0], 0.013 * std::cos(0.7), 0.013 * std::sin(0.7));
  v = judge_structure(s, over, over);
  EXPECT_FALSE(v.no_overhang);
  EXPECT_FALSE(v.success);
  EXPECT_NEAR(v.max_overhang_mm, 3.0, 1e-6);
  // A 45-degree turn puts the corners 56.6 mm out on a 50 mm half-pad.
  auto turned = blocks;
  turned[0] = pose_from_xyz_yaw(turned[0].position.x, turned[0].position.y,
                                turned[0].position.z, 0.7 + M_PI / 4);
  v = judge_structure(s, turned, turned);
  EXPECT_FALSE(v.no_overhang);
  EXPECT_NEAR(v.max_overhang_mm, 40 * std::sqrt(2.0) - 50.0, 1e-6);
}

TEST(Judge, WrongOrderIsWInPolyAndNotAFailureInMono) {
  for (Colours c : {Colours::kPoly, Colours::kMono}) {
    const auto s = scene_with_pad(Task::kP2, c, 0.32, 0.08, 1.2);
    auto goals = goal_poses(s);
    std::vector<Pose> swapped = {goals[1], goals[0]};  // block1 below, block0 on top
    const Verdict v = judge_structure(s, swapped, swapped);
    TrialRecord r;
    r.scene = s;
    r.settled = swapped;
    if (c == Colours::kPoly) {
      EXPECT_FALSE(v.success);
      EXPECT_FALSE(v.order_correct);
      EXPECT_EQ(classify_failure(r, v), FailureClass::kW);
    } else {
      EXPECT_TRUE(v.success) << v.reason;  // identical blocks: no order to get wrong
    }
  }
}

TEST(Judge, P4SideBySidePairsCount) {
  const auto s = scene_with_pad(Task::kP4, Colours::kPoly, 0.36, -0.1, 2.0);
  auto blocks = goal_poses(s);
  Verdict v = judge_structure(s, blocks, blocks);
  EXPECT_TRUE(v.success) << v.reason;
  EXPECT_NEAR(v.error_mm, 0.0, 1e-9);
  // Right stack pulled 30 mm apart along the pad: both layers' side pairs open
  // by 30 mm, its bottom block now 20 mm over the pad end.
  const double ax = std::cos(2.0), ay = std::sin(2.0);
  blocks[1] = shifted(blocks[1], 0.030 * ax, 0.030 * ay);
  blocks[3] = shifted(blocks[3], 0.030 * ax, 0.030 * ay);
  v = judge_structure(s, blocks, blocks);
  EXPECT_NEAR(v.error_mm, 30.0, 1e-6);
  EXPECT_TRUE(v.within_tolerance);  // 40 mm for P4
  EXPECT_FALSE(v.no_overhang);
  EXPECT_NEAR(v.max_overhang_mm, 20.0, 1e-6);
  EXPECT_FALSE(v.success);
  // Only the top-right block shifted sideways 45 mm: beyond the P4 tolerance.
  blocks = goal_poses(s);
  blocks[3] = shifted(blocks[3], -0.045 * ay, 0.045 * ax);
  v = judge_structure(s, blocks, blocks);
  EXPECT_GT(v.error_mm, 40.0);
  EXPECT_FALSE(v.within_tolerance);
}

TEST(Judge, FallingDuringTheSettleFails) {
  const auto s = scene_with_pad(Task::kP2, Colours::kPoly, 0.35, 0.0, 0.0);
  const auto goals = goal_poses(s);
  auto after = goals;
  after[1] = shifted(after[1], 0.0, 0.0, -0.006);
  const Verdict v = judge_structure(s, goals, after);
  EXPECT_FALSE(v.stands);
  EXPECT_FALSE(v.success);
}

TEST(Judge, BlockLeftOnTheTableIsNoSuccess) {
  const auto s = scene_with_pad(Task::kP1, Colours::kMono, 0.35, 0.0, 0.0);
  std::vector<Pose> blocks = {pose_from_xyz_yaw(0.30, 0.2, kHalfEdgeM, 0.0)};
  const Verdict v = judge_structure(s, blocks, blocks);
  EXPECT_FALSE(v.success);
}

TEST(Judge, WrongPoseCountThrows) {
  const auto s = scene_with_pad(Task::kP2, Colours::kPoly, 0.35, 0.0, 0.0);
  EXPECT_THROW(judge_structure(s, {}, {}), std::invalid_argument);
}

// What a partly built structure fills: slots count in stacking order, an
// upper slot only on a filled support, the held block never; mono lets any
// block fill any slot, poly only its own.
TEST(FilledSlots, CountsWhatStandsInItsSlotOnItsSupport) {
  const auto s = scene_with_pad(Task::kP4, Colours::kMono, 0.35, 0.0, 0.3);
  const auto goals = goal_poses(s);
  const Pose away = pose_from_xyz_yaw(0.25, 0.25, kHalfEdgeM, 0.0);
  // Block 3 in slot 1 (30 mm off it), block 2 on top of it in slot 3; 0 and 1 away.
  std::vector<Pose> blocks = {away, shifted(away, 0.0, -0.12), goals[3], shifted(goals[1], 0.03, 0.0)};
  EXPECT_EQ(filled_slots(s, blocks), (std::vector<FilledSlot>{{3, 1}, {2, 3}}));
  EXPECT_EQ(filled_slots(s, blocks, 3), std::vector<FilledSlot>{});  // held: nothing stands under block 2
  blocks[3] = shifted(goals[1], 0.045, 0.0);                           // past the capture radius
  EXPECT_EQ(filled_slots(s, blocks), std::vector<FilledSlot>{});
  // Poly: block 3 in slot 1 is not block 1's slot; block 0 in slot 0 is its own.
  auto poly = s;
  poly.colours = Colours::kPoly;
  blocks = {goals[0], away, shifted(away, 0.0, -0.12), goals[1]};
  EXPECT_EQ(filled_slots(poly, blocks), (std::vector<FilledSlot>{{0, 0}}));
  EXPECT_EQ(filled_slots(s, blocks), (std::vector<FilledSlot>{{0, 0}, {3, 1}}));
  EXPECT_THROW(filled_slots(s, {away}), std::invalid_argument);
}

// A trajectory for the failure classes: the cup visits block0, presses with
// suction on, then either seals (and the block is knocked later) or not.
TrialRecord trial(const sim::SceneSpec& s, bool seals, bool keeps_sucking) {
  TrialRecord r;
  r.scene = s;
  std::vector<Pose> blocks;
  for (const auto& b : s.blocks)
    blocks.push_back(pose_from_xyz_yaw(b.position[0], b.position[1], b.position[2], b.yaw));
  const Vec3 top{blocks[0].position.x, blocks[0].position.y, blocks[0].position.z + kHalfEdgeM};
  for (int t = 0; t < 60; ++t) {
    TrialStep st;
    st.time_s = t / 30.0;
    st.blocks = blocks;
    st.tool.position = {top.x, top.y, top.z + (t < 20 ? 0.1 - 0.005 * t : 0.005 * (t - 20))};
    st.suction = t >= 15 && (t < 25 || keeps_sucking) ? SuctionCode::kSuck : SuctionCode::kRelease;
    st.regime = st.suction == SuctionCode::kSuck
                    ? (seals && t >= 20 ? ContactRegime::kSealed : ContactRegime::kLeaking)
                    : ContactRegime::kOpen;
    r.steps.push_back(st);
  }
  r.withdrawn = blocks;
  r.settled = blocks;
  return r;
}

TEST(FailureClass, MissedGraspCarriedOnIsN) {
  const auto s = random_scene(Task::kP1, Colours::kMono, 4).spec;
  const auto r = trial(s, /*seals=*/false, /*keeps_sucking=*/true);
  const Verdict v = judge_structure(s, r.withdrawn, r.settled);
  ASSERT_FALSE(v.success);
  EXPECT_EQ(classify_failure(r, v), FailureClass::kN);
}

TEST(FailureClass, NeverNearABlockIsF) {
  const auto s = random_scene(Task::kP1, Colours::kMono, 4).spec;
  auto r = trial(s, false, true);
  for (auto& st : r.steps) st.tool.position.z += 0.3;  // always far above
  const Verdict v = judge_structure(s, r.withdrawn, r.settled);
  EXPECT_EQ(classify_failure(r, v), FailureClass::kF);
}

TEST(FailureClass, PlacedBlockKnockedIsE) {
  auto s = scene_with_pad(Task::kP2, Colours::kPoly, 0.35, 0.0, 0.0);
  const auto goals = goal_poses(s);
  TrialRecord r;
  r.scene = s;
  std::vector<Pose> blocks = {goals[0],
                              pose_from_xyz_yaw(0.3, 0.25, kHalfEdgeM, 0.0)};
  for (int t = 0; t < 40; ++t) {
    TrialStep st;
    st.blocks = blocks;
    st.held_block = t < 10 ? 0 : -1;  // block0 released on its slot at t = 10
    st.regime = t < 10 ? ContactRegime::kSealed : ContactRegime::kOpen;
    if (t >= 30) st.blocks[0] = shifted(goals[0], 0.03, 0.0);  // then pushed 30 mm
    st.tool.position = {0.3, 0.0, 0.3};
    r.steps.push_back(st);
  }
  r.settled = r.steps.back().blocks;
  r.withdrawn = r.settled;
  const Verdict v = judge_structure(s, r.withdrawn, r.settled);
  ASSERT_FALSE(v.success);
  EXPECT_EQ(classify_failure(r, v), FailureClass::kE);
}

TEST(SetDownGeometry, EachLetGoIsMeasuredFromTheNearestSlot) {
  // P2: two slots stacked on the pad. Block 0 is carried and let go 15 mm in y
  // off the first slot and 4 mm above it under the release command; block 1 is
  // carried over the second slot and lost while the cup still sucks.
  auto s = scene_with_pad(Task::kP2, Colours::kMono, 0.35, 0.0, 0.0);
  const auto goals = goal_poses(s);
  TrialRecord r;
  r.scene = s;
  const Pose aside = pose_from_xyz_yaw(0.3, 0.25, kHalfEdgeM, 0.0);
  for (int t = 0; t < 30; ++t) {
    TrialStep st;
    st.time_s = t / 30.0;
    st.blocks = {shifted(goals[0], 0.0, 0.015), aside};
    st.blocks[0].position.z += 0.004;
    const double turn = t < 5 ? 0.3 : 0.2;  // picked up 0.3 rad off, turned to 0.2 by the let-go
    st.blocks[0].quat_wxyz = {std::cos(0.5 * turn), 0.0, 0.0, std::sin(0.5 * turn)};
    if (t < 5) {  // and carried 0.05 rad round the base to its let-go place
      const double x = st.blocks[0].position.x, y = st.blocks[0].position.y, c = std::cos(-0.05), sn = std::sin(-0.05);
      st.blocks[0].position.x = c * x - sn * y;
      st.blocks[0].position.y = sn * x + c * y;
    }
    st.suction = SuctionCode::kSuck;
    st.held_block = t < 10 ? 0 : -1;
    if (t == 10) st.suction = SuctionCode::kRelease;
    if (t >= 15) {
      st.blocks[1] = shifted(goals[1], 0.002, 0.0);
      st.held_block = t < 20 ? 1 : -1;
    }
    r.steps.push_back(st);
  }
  const std::vector<SetDownGeometry> set_downs = set_down_geometry(r);
  ASSERT_EQ(set_downs.size(), 2u);
  EXPECT_EQ(set_downs[0].block, 0);
  EXPECT_NEAR(set_downs[0].time_s, 10 / 30.0, 1e-9);
  EXPECT_TRUE(set_downs[0].released);
  EXPECT_NEAR(set_downs[0].lateral_mm, 15.0, 1e-6);
  // 15 mm along +y with the pad straight out along +x: across, anticlockwise.
  EXPECT_NEAR(set_downs[0].radial_mm, 0.0, 1e-6);
  EXPECT_NEAR(set_downs[0].tangential_mm, 15.0, 1e-6);
  EXPECT_NEAR(set_downs[0].height_mm, 4.0, 1e-6);
  EXPECT_NEAR(set_downs[0].yaw_deg, 0.2 * 180.0 / 3.14159265358979323846, 1e-6);
  EXPECT_NEAR(set_downs[0].grasp_yaw_deg, 0.3 * 180.0 / 3.14159265358979323846, 1e-6);
  EXPECT_NEAR(set_downs[0].carry_turn_deg, -0.1 * 180.0 / 3.14159265358979323846, 1e-6);
  EXPECT_NEAR(set_downs[0].carry_azimuth_deg, 0.05 * 180.0 / 3.14159265358979323846, 1e-6);
  EXPECT_NEAR(set_downs[1].carry_turn_deg, 0.0, 1e-9);
  EXPECT_NEAR(set_downs[1].yaw_deg, 0.0, 1e-6);
  EXPECT_NEAR(set_downs[1].grasp_yaw_deg, 0.0, 1e-6);
  EXPECT_EQ(set_downs[1].block, 1);
  EXPECT_FALSE(set_downs[1].released);
  EXPECT_NEAR(set_downs[1].lateral_mm, 2.0, 1e-6);
  EXPECT_NEAR(set_downs[1].radial_mm, 2.0, 1e-6);  // the pad is straight out along +x: beyond it
  EXPECT_NEAR(set_downs[1].tangential_mm, 0.0, 1e-6);
  EXPECT_NEAR(set_downs[1].height_mm, 0.0, 1e-6);  // the upper slot, not the pad's
  EXPECT_EQ(set_downs[0].taken_again_s, -1.0);  // neither is held again
  EXPECT_EQ(set_downs[1].taken_again_s, -1.0);
}

// P4 with its pad turned a quarter turn (its long side along +y): a block let
// go 10 mm beyond the second slot in x and 3 mm past it in y is 3 mm along the
// pad and 10 mm across it (to the pad's right), from slot 1.
TEST(SetDownGeometry, TheOffsetIsAlsoGivenInThePadsFrameFromTheNearestSlot) {
  auto s = scene_with_pad(Task::kP4, Colours::kMono, 0.35, 0.0, 0.5 * 3.14159265358979323846);
  const auto goals = goal_poses(s);
  ASSERT_EQ(goals.size(), 4u);
  TrialRecord r;
  r.scene = s;
  const Pose aside = pose_from_xyz_yaw(0.3, 0.25, kHalfEdgeM, 0.0);
  for (int t = 0; t < 20; ++t) {
    TrialStep st;
    st.time_s = t / 30.0;
    st.blocks = {shifted(goals[1], 0.010, 0.003), aside, aside, aside};
    st.suction = t < 10 ? SuctionCode::kSuck : SuctionCode::kRelease;
    st.held_block = t < 10 ? 0 : -1;
    r.steps.push_back(st);
  }
  const std::vector<SetDownGeometry> set_downs = set_down_geometry(r);
  ASSERT_EQ(set_downs.size(), 1u);
  EXPECT_EQ(set_downs[0].slot, 1);
  EXPECT_NEAR(set_downs[0].along_pad_mm, 3.0, 1e-6);
  EXPECT_NEAR(set_downs[0].across_pad_mm, -10.0, 1e-6);
  EXPECT_NEAR(set_downs[0].lateral_mm, std::hypot(10.0, 3.0), 1e-6);
}

// P1: the block is let go on the pad and taken again where it lies 0.5 s
// later; set down again, it is pushed 20 mm before the cup takes it a third
// time, which is a pick of a moved block, not the same set-down taken again.
TEST(SetDownGeometry, ABlockHeldAgainWhereItWasLetGoIsTakenAgain) {
  auto s = scene_with_pad(Task::kP1, Colours::kMono, 0.35, 0.0, 0.0);
  const Pose slot = goal_poses(s)[0];
  TrialRecord r;
  r.scene = s;
  for (int t = 0; t < 90; ++t) {
    TrialStep st;
    st.time_s = t / 30.0;
    st.blocks = {t < 60 ? shifted(slot, 0.0, 0.008) : shifted(slot, 0.02, 0.008)};
    const bool held = t < 10 || (t >= 25 && t < 40) || t >= 75;
    st.held_block = held ? 0 : -1;
    st.suction = held ? SuctionCode::kSuck : SuctionCode::kRelease;
    r.steps.push_back(st);
  }
  const std::vector<SetDownGeometry> set_downs = set_down_geometry(r);
  ASSERT_EQ(set_downs.size(), 2u);
  EXPECT_NEAR(set_downs[0].taken_again_s, 15 / 30.0, 1e-9);
  EXPECT_EQ(set_downs[1].taken_again_s, -1.0);
  EXPECT_NEAR(set_downs[1].lateral_mm, 8.0, 1e-6);
}

// Two set-downs: after the first the lip stays on the block and suction comes
// back 0.2 s later; after the second it rises 60 mm over 0.5 s and holds
// there, released, past the window.
TEST(SetDownGeometry, WhatTheCupDoesAfterTheLetGoIsMeasuredUntilItSucksAgain) {
  auto s = scene_with_pad(Task::kP1, Colours::kMono, 0.35, 0.0, 0.0);
  const Pose slot = goal_poses(s)[0];
  TrialRecord r;
  r.scene = s;
  const double lip_z = slot.position.z + kHalfEdgeM;
  for (int t = 0; t < 120; ++t) {
    TrialStep st;
    st.time_s = t / 30.0;
    st.blocks = {slot};
    const bool held = t < 10 || (t >= 16 && t < 50);
    st.held_block = held ? 0 : -1;
    st.suction = held ? SuctionCode::kSuck : SuctionCode::kRelease;
    st.tool.position = {slot.position.x, slot.position.y, lip_z};
    if (t > 50) st.tool.position.z += 0.06 * std::min(1.0, (t - 50) / 15.0);
    r.steps.push_back(st);
  }
  const std::vector<SetDownGeometry> set_downs = set_down_geometry(r);
  ASSERT_EQ(set_downs.size(), 2u);
  EXPECT_NEAR(set_downs[0].suck_again_s, 6 / 30.0, 1e-9);
  EXPECT_NEAR(set_downs[0].withdrawal_mm, 0.0, 1e-9);
  EXPECT_NEAR(set_downs[0].taken_again_s, 6 / 30.0, 1e-9);
  EXPECT_EQ(set_downs[1].suck_again_s, -1.0);
  EXPECT_NEAR(set_downs[1].withdrawal_mm, 60.0, 1e-6);
  // A trial that ends half a second after the second let-go (as a successful
  // one does once the lip is clear) did not see its second out: not measured.
  r.steps.resize(65);
  const std::vector<SetDownGeometry> cut = set_down_geometry(r);
  ASSERT_EQ(cut.size(), 2u);
  EXPECT_NEAR(cut[0].suck_again_s, 6 / 30.0, 1e-9);
  EXPECT_EQ(cut[1].withdrawal_mm, -1.0);
  EXPECT_EQ(cut[1].suck_again_s, -1.0);
}

// P4, poly: one loss of each cause, in turn. Block 1 is pushed out of its
// slot by the block the cup carries (90 mm away), block 2 set down on block
// 0 and picked off again, set down again and then block 0 slides out from
// under it with nothing near; last, block 1 back in its slot is pushed out by
// the empty cup, its lip 60 mm off.
TEST(SlotLosses, EachLossIsTracedToWhatCameNear) {
  auto s = scene_with_pad(Task::kP4, Colours::kPoly, 0.35, 0.0, 0.0);
  const auto goals = goal_poses(s);
  TrialRecord r;
  r.scene = s;
  const Vec3 far{0.1, 0.35, 0.35};
  const Pose aside = pose_from_xyz_yaw(0.1, -0.3, kHalfEdgeM, 0.0);
  const Vec3 beside_1 = shifted(goals[1], 0.0, 0.09).position;
  for (int t = 0; t < 320; ++t) {
    TrialStep st;
    st.time_s = t / 30.0;
    st.blocks = {goals[0], goals[1], pose_from_xyz_yaw(far.x, far.y, far.z - kHalfEdgeM, 0.0), aside};
    st.held_block = 2;
    st.tool.position = far;
    if (t >= 40 && t < 80) st.blocks[2].position = beside_1;   // carried beside block 1 ...
    if (t >= 45) st.blocks[1] = shifted(goals[1], 0.05, 0.0);  // ... which leaves its slot
    if (t >= 80 && t < 120) st.blocks[2] = goals[2], st.held_block = -1;  // set down on block 0
    if (t >= 160) st.blocks[2] = goals[2], st.held_block = -1;            // and again, after a pick
    if (t >= 200) st.blocks[0] = shifted(goals[0], 0.0, -0.05), st.blocks[2] = shifted(goals[2], 0.0, -0.05);
    if (t >= 240) st.blocks[1] = goals[1];
    if (t >= 280) st.tool.position = shifted(goals[1], 0.0, 0.06).position;
    if (t >= 285) st.blocks[1] = shifted(goals[1], 0.05, 0.0);
    r.steps.push_back(st);
  }
  const std::vector<SlotLoss> losses = slot_losses(r);
  ASSERT_EQ(losses.size(), 5u);
  const std::vector<std::tuple<int, int, SlotLossCause>> expected = {
      {45, 1, SlotLossCause::kHeldBlock}, {120, 2, SlotLossCause::kPickedUp}, {200, 0, SlotLossCause::kOther},
      {200, 2, SlotLossCause::kSupportLost}, {285, 1, SlotLossCause::kCup}};
  for (std::size_t i = 0; i < losses.size(); ++i) {
    const auto [tick, slot, cause] = expected[i];
    EXPECT_NEAR(losses[i].time_s, tick / 30.0, 1e-9) << i;
    EXPECT_EQ(losses[i].slot, slot) << i;
    EXPECT_EQ(losses[i].block, slot) << i;  // poly: slot i holds block i
    EXPECT_EQ(losses[i].cause, cause) << i << ": " << to_string(losses[i].cause);
  }
  EXPECT_NEAR(losses[0].nearest_mm, 90.0, 1e-6);
  EXPECT_NEAR(losses[4].nearest_mm, 60.0, 1e-6);
  EXPECT_STREQ(to_string(SlotLossCause::kSupportLost), "support_lost");
}

TEST(SlotLosses, SayWhereWhatCameNearestCameFrom) {
  auto s = scene_with_pad(Task::kP4, Colours::kPoly, 0.35, 0.0, 0.0);
  const auto goals = goal_poses(s);
  TrialRecord r;
  r.scene = s;
  const Pose aside = pose_from_xyz_yaw(0.1, -0.3, kHalfEdgeM, 0.0);
  const Pose set_aside = pose_from_xyz_yaw(0.1, 0.3, kHalfEdgeM, 0.0);
  for (int t = 0; t < 100; ++t) {
    TrialStep st;
    st.time_s = t / 30.0;
    st.blocks = {goals[0], goals[1], goals[1], aside};
    if (t < 40) {
      // Block 2 carried straight down onto block 1 at 10 mm a tick, coming to
      // rest on it at t = 20; block 1 leaves its slot at t = 22.
      st.held_block = 2;
      st.blocks[2].position.z += 0.08 + 0.01 * std::max(0, 20 - t);
      st.tool.position = st.blocks[2].position;
      st.tool.position.z += kHalfEdgeM;
    } else {
      // Then set aside, and the empty cup's lip swept across block 0's top
      // face at 5 mm a tick (150 mm/s): it goes on the tick after the lip
      // came 20 mm short of its centre (t = 76), at t = 77.
      st.blocks[2] = set_aside;
      st.tool.position = goals[0].position;
      st.tool.position.y += -0.2 + 0.005 * (t - 40);
      st.tool.position.z += kHalfEdgeM;
    }
    if (t >= 22) st.blocks[1].position.x += 0.05;
    if (t >= 77) st.blocks[0].position.y += 0.05;
    r.steps.push_back(st);
  }
  const std::vector<SlotLoss> losses = slot_losses(r);
  ASSERT_EQ(losses.size(), 2u);
  EXPECT_EQ(losses[0].slot, 1);
  EXPECT_EQ(losses[0].cause, SlotLossCause::kHeldBlock);
  EXPECT_NEAR(losses[0].time_s, 22 / 30.0, 1e-9);
  EXPECT_NEAR(losses[0].nearest_mm, 80.0, 1e-6);
  EXPECT_NEAR(losses[0].nearest_above_mm, 80.0, 1e-6);  // resting on it ...
  EXPECT_NEAR(losses[0].nearest_aside_mm, 0.0, 1e-6);
  EXPECT_NEAR(losses[0].nearest_vz_mm_s, -300.0, 1e-6);  // ... arrived coming down
  EXPECT_NEAR(losses[0].nearest_vxy_mm_s, 0.0, 1e-6);
  EXPECT_EQ(losses[1].slot, 0);
  EXPECT_EQ(losses[1].cause, SlotLossCause::kCup);
  EXPECT_NEAR(losses[1].time_s, 77 / 30.0, 1e-9);
  EXPECT_NEAR(losses[1].nearest_above_mm, 40.0, 1e-6);  // on its top face ...
  EXPECT_NEAR(losses[1].nearest_aside_mm, 20.0, 1e-6);
  EXPECT_NEAR(losses[1].nearest_vz_mm_s, 0.0, 1e-6);
  EXPECT_NEAR(losses[1].nearest_vxy_mm_s, 150.0, 1e-6);  // ... swept across it
}

TEST(PressGeometry, OneEntryPerSuctionOnsetMeasuredOnTheTopFace) {
  const auto s = random_scene(Task::kP1, Colours::kMono, 4).spec;
  TrialRecord r = trial(s, /*seals=*/false, /*keeps_sucking=*/false);
  // Move the lip 12 mm sideways (in x) and 3 mm above the face for the press at
  // t = 15, tilt the cup 5 degrees off vertical, and press a second time at t = 40.
  // The cup axis is the tool's x: 90 degrees about y points it down, 5 more tilt it.
  const double tilt = 95.0 * 3.14159265358979323846 / 180.0;
  for (int t = 0; t < 60; ++t) {
    TrialStep& st = r.steps[static_cast<std::size_t>(t)];
    st.tool.position.x += 0.012;
    st.tool.quat_wxyz = {std::cos(tilt / 2), 0.0, std::sin(tilt / 2), 0.0};
    if (t == 15) st.tool.position.z = st.blocks[0].position.z + kHalfEdgeM + 0.003;
    if (t >= 40 && t < 45) st.suction = SuctionCode::kSuck;
  }
  r.steps[42].held_block = 0;
  r.steps[41].pressed = true;
  const std::vector<PressGeometry> presses = press_geometry(r);
  ASSERT_EQ(presses.size(), 2u);
  EXPECT_EQ(presses[0].block, 0);
  EXPECT_NEAR(presses[0].time_s, 15 / 30.0, 1e-9);
  EXPECT_NEAR(presses[0].lateral_mm, 12.0, 1e-6);
  EXPECT_NEAR(presses[0].height_mm, 3.0, 1e-6);
  EXPECT_NEAR(presses[0].tilt_deg, 5.0, 1e-6);
  EXPECT_FALSE(presses[0].sealed);
  EXPECT_FALSE(presses[0].pressed);
  EXPECT_NEAR(presses[1].time_s, 40 / 30.0, 1e-9);
  EXPECT_TRUE(presses[1].sealed);
  EXPECT_TRUE(presses[1].pressed);
}

// One tick: a single block, and the cup pointing straight down (its axis,
// the tool's x, turned 90 degrees about y) with the lip centre at `lip`.
TrialStep cup_over_block(const Pose& block, const Vec3& lip, SuctionCode suction) {
  TrialStep st;
  st.blocks = {block};
  st.tool.position = lip;
  st.tool.quat_wxyz = {std::cos(0.7853981633974483), 0.0, std::sin(0.7853981633974483), 0.0};
  st.suction = suction;
  return st;
}

TEST(PressGeometry, AToppledBlockIsMeasuredOnTheFaceThatNowPointsUp) {
  TrialRecord r;
  // Block rolled 90 degrees about x: its local y now points up.
  Pose block;
  block.position = {0.3, 0.0, kHalfEdgeM};
  block.quat_wxyz = {std::cos(0.7853981633974483), std::sin(0.7853981633974483), 0.0, 0.0};
  r.steps.push_back(cup_over_block(block, {0.3, 0.005, 2 * kHalfEdgeM + 0.001}, SuctionCode::kSuck));
  const std::vector<PressGeometry> presses = press_geometry(r);
  ASSERT_EQ(presses.size(), 1u);
  EXPECT_NEAR(presses[0].lateral_mm, 5.0, 1e-6);
  EXPECT_NEAR(presses[0].height_mm, 1.0, 1e-6);
  EXPECT_NEAR(presses[0].tilt_deg, 0.0, 1e-6);
}

TEST(PressGeometry, SaysHowTheLipCameToThePress) {
  TrialRecord r;
  Pose block;
  block.position = {0.3, 0.0, kHalfEdgeM};
  block.quat_wxyz = {1.0, 0.0, 0.0, 0.0};
  // 30 Hz: the lip slides along +y at 60 mm/s, 1 mm above the face, and sucks
  // at tick 30 (1 s), 5 mm past the face centre.
  for (int k = 0; k <= 30; ++k) {
    TrialStep st = cup_over_block(block, {0.3, 0.005 - 0.002 * (30 - k), 2 * kHalfEdgeM + 0.001},
                                  k == 30 ? SuctionCode::kSuck : SuctionCode::kRelease);
    st.time_s = k / 30.0;
    r.steps.push_back(st);
  }
  auto presses = press_geometry(r);
  ASSERT_EQ(presses.size(), 1u);
  EXPECT_NEAR(presses[0].lateral_mm, 5.0, 1e-6);
  EXPECT_NEAR(presses[0].lateral_speed_mm_s, 60.0, 1e-6);
  EXPECT_NEAR(presses[0].lateral_before_mm, 25.0, 1e-6);  // 0.5 s earlier: 30 mm back, 25 mm short
  // At rest off centre: no speed, the same offset before.
  for (auto& st : r.steps) st.tool.position.y = 0.005;
  presses = press_geometry(r);
  EXPECT_NEAR(presses.at(0).lateral_speed_mm_s, 0.0, 1e-6);
  EXPECT_NEAR(presses[0].lateral_before_mm, 5.0, 1e-6);
  // Kept off: the targets asked for the face centre, 3 mm into the face; aimed off: 12 mm beside it.
  r.steps.back().commanded_tool.position = {0.3, 0.0, 2 * kHalfEdgeM - 0.003};
  EXPECT_NEAR(press_geometry(r).at(0).lateral_commanded_mm, 0.0, 1e-6);
  r.steps.back().commanded_tool.position = {0.312, 0.0, 2 * kHalfEdgeM + 0.02};
  EXPECT_NEAR(press_geometry(r).at(0).lateral_commanded_mm, 12.0, 1e-6);
}

// An upright block on the table at x = 0.3 m, and its top face's height.
Pose table_block() {
  Pose block;
  block.position = {0.3, 0.0, kHalfEdgeM};
  return block;
}
constexpr double kTableBlockFaceZ = 2 * kHalfEdgeM;

TEST(PressGeometry, RiseIsHowHighTheLipWentSinceThePreviousOnset) {
  TrialRecord r;
  const Pose block = table_block();
  const double face_z = kTableBlockFaceZ;
  // Lip heights above the face and the suction command, tick by tick: a first
  // press from 50 mm up, a retry that rises 2 mm, one that rises 9 mm.
  const std::vector<std::pair<double, SuctionCode>> ticks = {
      {0.050, SuctionCode::kRelease}, {0.000, SuctionCode::kSuck},    {0.000, SuctionCode::kRelease},
      {0.002, SuctionCode::kRelease}, {0.000, SuctionCode::kSuck},    {0.001, SuctionCode::kRelease},
      {0.009, SuctionCode::kRelease}, {0.003, SuctionCode::kRelease}, {0.001, SuctionCode::kSuck}};
  for (const auto& [above, suction] : ticks)
    r.steps.push_back(cup_over_block(block, {0.3, 0.0, face_z + above}, suction));
  const std::vector<PressGeometry> presses = press_geometry(r);
  ASSERT_EQ(presses.size(), 3u);
  EXPECT_NEAR(presses[0].rise_mm, 50.0, 1e-6);
  EXPECT_NEAR(presses[1].rise_mm, 2.0, 1e-6);
  EXPECT_NEAR(presses[2].rise_mm, 9.0, 1e-6);
  EXPECT_NEAR(presses[2].height_mm, 1.0, 1e-6);
}

TEST(PressGeometry, LowestLipAndLowestTargetWhileSucking) {
  TrialRecord r;
  const Pose block = table_block();
  const double face_z = kTableBlockFaceZ;
  // (lip, target) above the face and the command: the targets go 3 mm in
  // while the lip stops 0.5 mm in; lower targets before and after the suck
  // run do not count.
  const std::vector<std::tuple<double, double, SuctionCode>> ticks = {
      {0.004, -0.010, SuctionCode::kRelease}, {0.001, -0.002, SuctionCode::kSuck},
      {-0.0005, -0.003, SuctionCode::kSuck},  {0.0, -0.001, SuctionCode::kSuck},
      {0.002, -0.008, SuctionCode::kRelease}};
  for (const auto& [lip, target, suction] : ticks) {
    TrialStep st = cup_over_block(block, {0.3, 0.0, face_z + lip}, suction);
    st.commanded_tool = st.tool;
    st.commanded_tool.position.z = face_z + target;
    r.steps.push_back(st);
  }
  const std::vector<PressGeometry> presses = press_geometry(r);
  ASSERT_EQ(presses.size(), 1u);
  EXPECT_NEAR(presses[0].height_mm, 1.0, 1e-6);
  EXPECT_NEAR(presses[0].lowest_mm, -0.5, 1e-6);
  EXPECT_NEAR(presses[0].lowest_commanded_mm, -3.0, 1e-6);
}

TEST(FailureClass, SuccessIsNone) {
  const auto s = scene_with_pad(Task::kP1, Colours::kMono, 0.35, 0.0, 0.0);
  const auto goals = goal_poses(s);
  TrialRecord r;
  r.scene = s;
  r.settled = r.withdrawn = goals;
  EXPECT_EQ(classify_failure(r, judge_structure(s, goals, goals)), FailureClass::kNone);
}

}  // namespace
}  // namespace clap::tasks
