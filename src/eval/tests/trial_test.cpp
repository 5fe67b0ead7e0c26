// Closed-loop trials on the MuJoCo arm: the executor, the simulator and the
// judge together.
#include <gtest/gtest.h>

#include "clap/eval/aim_probe.h"
#include "clap/eval/evaluate.h"
#include "clap/eval/trial.h"
#include "clap/kinematics/z1_kinematics.h"
#include "clap/sim/sim_robot.h"
#include "clap/tasks/expert.h"
#include "clap/tasks/scene_random.h"
#include "clap/tasks/task_layout.h"

namespace clap::eval {
namespace {

// A policy that never looks at the pressure: it replays, open loop, the
// actions of an earlier run by control tick (command semantics, eq. 2).
class OpenLoopReplay final : public policy::Policy {
 public:
  explicit OpenLoopReplay(std::vector<robot::Action> actions) : actions_(std::move(actions)) {}
  policy::PolicyInfo info() const override {
    return {"open-loop-replay", "no-all", policy::StateSemantics::kCommand, policy::kChunkSize};
  }
  void reset() override { tick_ = 0; }
  policy::ActionChunk infer(const robot::Observation& obs) override {
    tick_ = static_cast<std::size_t>(obs.time_s * kControlHz + 0.5);
    policy::ActionChunk c;
    for (int k = 0; k < policy::kChunkSize; ++k)
      c.actions.push_back(actions_[std::min(tick_ + k, actions_.size() - 1)]);
    return c;
  }

 private:
  std::vector<robot::Action> actions_;
  std::size_t tick_ = 0;
};

sim::SceneSpec p1_scene() {
  return tasks::evaluation_scenes(sim::Task::kP1, sim::Colours::kMono, 1, 11).front().spec;
}

TrialOptions fast_options() {
  TrialOptions o;
  o.sim.image_width = o.sim.image_height = 0;  // the judge needs no pixels
  o.sim.cup.seal_failure_probability = 0.0;
  return o;
}

// The actions of a sealed, successful expert run on the P1 scene (empty if
// the expert did not finish).
std::vector<robot::Action> successful_expert_run() {
  std::vector<robot::Action> recorded;
  const TrialOptions o = fast_options();
  sim::SimRobot robot(p1_scene(), o.sim);
  robot.reset();
  tasks::ScriptedExpert ex(robot);
  runtime::ChunkExecutor exec(ex, robot, o.executor);
  exec.set_step_callback([&](const robot::Action& a, const robot::Observation&) {
    recorded.push_back(a);
  });
  robot::Observation obs = robot.observe();
  while (!ex.done() && robot.time_s() < 30) exec.run_chunk(obs);
  if (!ex.done()) recorded.clear();
  return recorded;
}

TEST(Trial, ExpertCompletesP1ThroughTheChunkExecutor) {
  std::unique_ptr<tasks::ScriptedExpert> expert;
  const TrialOutcome out = run_trial(
      [&](const sim::SimRobot& robot) -> policy::Policy& {
        expert = std::make_unique<tasks::ScriptedExpert>(robot);
        return *expert;
      },
      p1_scene(), fast_options());
  EXPECT_TRUE(out.result.success) << out.verdict.reason;
  EXPECT_LT(out.result.error_mm, 20.0);
  EXPECT_GT(out.stats.chunks, 1);
  EXPECT_EQ(out.result.failure_class, '-');
  EXPECT_EQ(out.result.slots, 1);
  EXPECT_EQ(out.result.slots_filled, 1);
  EXPECT_EQ(out.result.slots_filled_most, 1);
  EXPECT_TRUE(out.result.slots_lost.empty());
  // Its press comes down from above onto the face centre and seals.
  EXPECT_GE(out.result.central_presses, 1);
  EXPECT_EQ(out.result.central_presses_sealed, out.result.central_presses);
  EXPECT_EQ(out.result.central_presses_lifted_sealed, out.result.central_presses);
  EXPECT_EQ(out.result.central_presses_pressed, out.result.central_presses);
  // Its targets go 4 mm into the face (ExpertConfig::press_depth_m); the face
  // stops the lip short of them, but in it.
  ASSERT_EQ(out.result.central_press_lowest_commanded_mm.size(),
            static_cast<std::size_t>(out.result.central_presses));
  for (std::size_t i = 0; i < out.result.central_press_lowest_mm.size(); ++i) {
    EXPECT_LT(out.result.central_press_lowest_commanded_mm[i], -2.5);
    EXPECT_LT(out.result.central_press_lowest_mm[i], 0.0);
    EXPECT_GT(out.result.central_press_lowest_mm[i], out.result.central_press_lowest_commanded_mm[i]);
  }
}

// Issue: "a trial with the seal forced to fail is classified N for a
// no-abort, command-semantics policy". The replayed motion is a successful
// expert run; with every seal failing it is flown empty-handed.
// The scripted expert on P1 without cameras, quietly: the cheapest real setting.
struct QuietExpertSetting {
  PolicySource expert;
  SettingSpec setting;
  ArtefactOptions quiet;
  QuietExpertSetting() {
    expert.expert = true;
    setting.task = sim::Task::kP1;
    setting.trials = 1;
    setting.image_size = 0;
    quiet.progress = false;
  }
};

TEST(Evaluate, RunsTheExecutedHorizonItIsGiven) {
  // The expert works at any horizon: fewer executed steps, more chunks for the same task.
  auto [expert, setting, quiet] = QuietExpertSetting();
  const auto paper = evaluate_setting(expert, setting, quiet);
  setting.executed_steps = 10;
  const auto short_horizon = evaluate_setting(expert, setting, quiet);
  ASSERT_TRUE(paper.trials.at(0).success);
  ASSERT_TRUE(short_horizon.trials.at(0).success);
  // Ten steps a chunk against 25: about 2.5 times the chunks.
  EXPECT_GT(short_horizon.trials[0].chunks, 2 * paper.trials[0].chunks);
}

TEST(Evaluate, OneTrialRunsAloneAsItRunsAmongTheOthers) {
  auto [expert, setting, quiet] = QuietExpertSetting();
  setting.trials = 3;
  setting.seed = 4;
  const auto all = evaluate_setting(expert, setting, quiet);
  ASSERT_EQ(all.trials.size(), 3u);
  setting.only_trial = 2;
  const auto alone = evaluate_setting(expert, setting, quiet);
  ASSERT_EQ(alone.trials.size(), 1u);
  EXPECT_EQ(alone.trials[0].scene_seed, all.trials[2].scene_seed);
  EXPECT_NE(alone.trials[0].scene_seed, all.trials[0].scene_seed);
  EXPECT_EQ(alone.trials[0].success, all.trials[2].success);
  EXPECT_EQ(alone.trials[0].steps, all.trials[2].steps);
  EXPECT_EQ(alone.trials[0].chunks, all.trials[2].chunks);
  EXPECT_EQ(alone.trials[0].error_mm, all.trials[2].error_mm);
  setting.only_trial = 3;
  EXPECT_THROW(evaluate_setting(expert, setting, quiet), std::invalid_argument);
  setting.only_trial = -1;
  EXPECT_THROW(evaluate_setting(expert, setting, quiet), std::invalid_argument);
}

TEST(Trial, ForcedSealFailureWithoutFeedbackIsClassifiedN) {
  const std::vector<robot::Action> recorded = successful_expert_run();
  ASSERT_FALSE(recorded.empty());
  OpenLoopReplay blind(recorded);
  TrialOptions o = fast_options();
  o.sim.cup.seal_failure_probability = 1.0;  // every press leaks
  o.executor.abort_enabled = false;          // and nothing interrupts the chunk
  o.max_seconds = recorded.size() / kControlHz + 1.0;
  const TrialOutcome out = run_trial(blind, p1_scene(), o);
  EXPECT_FALSE(out.result.success);
  EXPECT_EQ(out.result.failure_class, 'N') << out.verdict.reason;
  EXPECT_EQ(out.result.slots, 1);
  EXPECT_EQ(out.result.slots_filled_most, 0);  // the block never left the table
  EXPECT_EQ(out.stats.aborts, 0);
  EXPECT_GE(out.result.central_presses, 1);  // the same central press, and it leaks
  EXPECT_EQ(out.result.central_presses_sealed, 0);
}

// With abort on, the same missed grasp stops the chunk N = 4 steps after the
// seal should have formed, and the next chunk starts within N + 1 steps.
TEST(Trial, AbortReactsWithinNPlusOneSteps) {
  const std::vector<robot::Action> recorded = successful_expert_run();
  ASSERT_FALSE(recorded.empty());
  OpenLoopReplay blind(recorded);
  TrialOptions o = fast_options();
  o.sim.cup.seal_failure_probability = 1.0;
  o.max_seconds = recorded.size() / kControlHz + 1.0;
  const TrialOutcome out = run_trial(blind, p1_scene(), o);
  ASSERT_GT(out.stats.aborts, 0);
  for (int steps : out.abort_reaction_steps) EXPECT_LE(steps, o.executor.abort_after_steps + 1);
}

// trials.jsonl carries where the presses landed and the blocks were let go,
// and a line written before those fields existed still reads back, without them.
// Acts where the cup already is: holds the measured joints and switches
// suction from `before` to `from_step_3` at step 3.
class SwitchesBelowItself final : public policy::Policy {
 public:
  SwitchesBelowItself(SuctionCode before, SuctionCode from_step_3) : before_(before), after_(from_step_3) {}
  policy::PolicyInfo info() const override { return {"below-itself", "full", policy::StateSemantics::kPressure, policy::kChunkSize}; }
  policy::ActionChunk infer(const robot::Observation& obs) override {
    policy::ActionChunk c;
    for (int k = 0; k < policy::kChunkSize; ++k) c.actions.push_back({obs.q, k >= 3 ? after_ : before_});
    return c;
  }

 private:
  SuctionCode before_, after_;
};
// Presses where the cup already is (sucks from step 3).
SwitchesBelowItself press_below_itself() { return {SuctionCode::kRelease, SuctionCode::kSuck}; }
// Lets the held block go where it hangs (releases from step 3).
SwitchesBelowItself let_go_below_itself() { return {SuctionCode::kSuck, SuctionCode::kRelease}; }

// One scene probed with the scripted expert and with press_below_itself().
AimProbeSpec one_scene_probe(AimMove move) {
  AimProbeSpec spec;
  spec.scenes = 1;
  spec.seed = 11;
  spec.move = move;
  spec.sim.image_width = spec.sim.image_height = 32;
  return spec;
}
AimProbeResult probe_expert(const AimProbeSpec& spec) {
  std::unique_ptr<tasks::ScriptedExpert> expert;
  return probe_aim(
      [&](const sim::SimRobot& robot) -> policy::Policy& {
        expert = std::make_unique<tasks::ScriptedExpert>(robot);
        return *expert;
      },
      spec);
}

// The probe tells the two apart: the expert aims at the block from anywhere
// (follow 0), a policy that presses below itself moves its press with the
// arm (follow 1). Both press on the expert's own hover.
TEST(AimProbe, FollowIsZeroForAimAndOneForPressingBelowTheCup) {
  AimProbeSpec spec = one_scene_probe(AimMove::kCup);
  const auto expert_result = probe_expert(spec);
  SwitchesBelowItself below = press_below_itself();
  const auto below_result = probe_aim([&](const sim::SimRobot&) -> policy::Policy& { return below; }, spec);
  for (const auto* r : {&expert_result, &below_result}) {
    EXPECT_EQ(r->scenes_without_press, 0);
    EXPECT_EQ(r->unreachable, 0);
    ASSERT_EQ(r->samples.size(), 5u);  // the hover and four moves
    ASSERT_EQ(r->follow().size(), 4u);
    // The expert's hover: 10 frames before its press, the lip within millimetres of the centre.
    EXPECT_LT(std::hypot(r->samples[0].cup.x, r->samples[0].cup.y), 0.003);
    for (const auto& s : r->samples) {
      ASSERT_TRUE(s.planned_press);
      EXPECT_NEAR(s.cup.x - r->samples[0].cup.x, s.offset.x, 0.002);  // the cup came to rest moved
      EXPECT_NEAR(s.cup.y - r->samples[0].cup.y, s.offset.y, 0.002);
    }
  }
  for (double f : expert_result.follow()) EXPECT_NEAR(f, 0.0, 0.05);
  for (double f : below_result.follow()) EXPECT_NEAR(f, 1.0, 0.1);
  for (double d : expert_result.press_lateral(true)) EXPECT_LT(d, 0.002);
  for (double d : below_result.press_lateral(true)) EXPECT_GT(d, 0.012);
  EXPECT_EQ(below_result.samples[0].press_step, 3);
  spec.lead = 0;
  EXPECT_THROW(probe_aim([&](const sim::SimRobot&) -> policy::Policy& { return below; }, spec), std::invalid_argument);
}

// Moving the block instead of the cup turns the ratio round: the expert's
// press follows the block it sees (1), a press below the cup stays (0).
TEST(AimProbe, MovingTheBlockTellsAimFromPressingBelowTheCupTheOtherWayRound) {
  const AimProbeSpec spec = one_scene_probe(AimMove::kBlock);
  const auto expert_result = probe_expert(spec);
  SwitchesBelowItself below = press_below_itself();
  const auto below_result = probe_aim([&](const sim::SimRobot&) -> policy::Policy& { return below; }, spec);
  for (const auto* r : {&expert_result, &below_result}) {
    EXPECT_EQ(r->unreachable, 0);
    ASSERT_EQ(r->samples.size(), 5u);
    ASSERT_EQ(r->follow().size(), 4u);
    for (const auto& s : r->samples) {
      EXPECT_NEAR(s.face_shift.x, s.offset.x, 0.002);  // the block lies moved
      EXPECT_NEAR(s.face_shift.y, s.offset.y, 0.002);
      EXPECT_NEAR(s.cup.x + s.face_shift.x, r->samples[0].cup.x, 0.002);  // the cup did not move
      EXPECT_NEAR(s.cup.y + s.face_shift.y, r->samples[0].cup.y, 0.002);
    }
  }
  for (double f : expert_result.follow()) EXPECT_NEAR(f, 1.0, 0.1);
  for (double f : below_result.follow()) EXPECT_NEAR(f, 0.0, 0.1);
  for (double d : expert_result.press_lateral(true)) EXPECT_LT(d, 0.002);
  for (double d : below_result.press_lateral(true)) EXPECT_GT(d, 0.012);
  EXPECT_EQ(aim_move_from_string("block"), AimMove::kBlock);
  EXPECT_THROW(aim_move_from_string("pad"), std::invalid_argument);
}

// Aims the set-down: moves the cup so that the held block comes over the
// nearest goal slot (read from the simulator: over the block beneath for a
// slot on a block, or with `on_the_pad` where the slot is on the pad's
// layout whatever stands beneath), and releases from step 10.
class LetGoOnTheSlot final : public policy::Policy {
 public:
  explicit LetGoOnTheSlot(const sim::SimRobot& robot, bool on_the_pad = false) : robot_(robot), on_the_pad_(on_the_pad) {}
  policy::PolicyInfo info() const override { return {"let-go-on-slot", "full", policy::StateSemantics::kPressure, policy::kChunkSize}; }
  policy::ActionChunk infer(const robot::Observation& obs) override {
    const Vec3 block = robot_.block_pose(robot_.held_block()).position;
    Vec3 slot;
    double nearest = 1e9;
    for (const Pose& g : tasks::goal_poses(robot_.scene())) {
      const double d = std::hypot(g.position.x - block.x, g.position.y - block.y) + std::abs(g.position.z - block.z);
      if (d < nearest) nearest = d, slot = g.position;
    }
    if (slot.z > sim::kBlockEdgeM && !on_the_pad_) {  // on a block: over the one nearest beneath
      nearest = 1e9;
      const auto poses = robot_.block_poses();
      for (int b = 0; b < static_cast<int>(poses.size()); ++b) {
        const double d = std::hypot(poses[b].position.x - slot.x, poses[b].position.y - slot.y);
        if (b != robot_.held_block() && d < nearest) nearest = d, slot.x = poses[b].position.x, slot.y = poses[b].position.y;
      }
    }
    kinematics::IkOptions ik;
    ik.tool = robot_.config().tool;
    kinematics::Transform over = kinematics::forward_kinematics(obs.q, kinematics::Frame::kTool, ik.tool);
    over.position.x += slot.x - block.x;
    over.position.y += slot.y - block.y;
    const JointVector q = kinematics::inverse_kinematics(over, obs.q, ik).q;
    policy::ActionChunk c;
    for (int k = 0; k < policy::kChunkSize; ++k)
      c.actions.push_back({q, k >= 10 ? SuctionCode::kRelease : SuctionCode::kSuck});
    return c;
  }

 private:
  const sim::SimRobot& robot_;
  bool on_the_pad_ = false;
};

// The set-down probed with the two stand-ins: let_go_below_itself() and LetGoOnTheSlot.
std::pair<AimProbeResult, AimProbeResult> probe_set_down_stand_ins(const AimProbeSpec& spec) {
  SwitchesBelowItself below = let_go_below_itself();
  std::unique_ptr<LetGoOnTheSlot> aims;
  AimProbeResult below_result = probe_aim([&](const sim::SimRobot&) -> policy::Policy& { return below; }, spec);
  AimProbeResult aims_result = probe_aim(
      [&](const sim::SimRobot& robot) -> policy::Policy& {
        aims = std::make_unique<LetGoOnTheSlot>(robot);
        return *aims;
      },
      spec);
  return {std::move(below_result), std::move(aims_result)};
}

// The set-down probed the same way: a let-go where the block already hangs
// moves with the arm (follow 1), one aimed at the slot stays on it (0).
TEST(AimProbe, TellsASetDownAimedAtTheSlotFromOneBelowTheCup) {
  AimProbeSpec spec = one_scene_probe(AimMove::kCup);
  spec.phase = AimPhase::kSetDown;
  const auto [below_result, aims_result] = probe_set_down_stand_ins(spec);
  SwitchesBelowItself below = let_go_below_itself();
  for (const auto* r : {&below_result, &aims_result}) {
    EXPECT_EQ(r->scenes_without_press, 0);
    EXPECT_EQ(r->unreachable, 0);
    ASSERT_EQ(r->samples.size(), 5u);
    ASSERT_EQ(r->follow().size(), 4u);
    // The expert's carry, 10 frames before it lets go: the block over its slot.
    EXPECT_LT(std::hypot(r->samples[0].cup.x, r->samples[0].cup.y), 0.003);
    for (const auto& s : r->samples) {
      ASSERT_TRUE(s.planned_press);
      EXPECT_NEAR(s.cup.x - r->samples[0].cup.x, s.offset.x, 0.003);  // the block came to rest moved with the cup
      EXPECT_NEAR(s.cup.y - r->samples[0].cup.y, s.offset.y, 0.003);
    }
  }
  EXPECT_EQ(below_result.samples[0].press_step, 3);
  EXPECT_EQ(aims_result.samples[0].press_step, 10);
  for (double f : below_result.follow()) EXPECT_NEAR(f, 1.0, 0.1);
  for (double f : aims_result.follow()) EXPECT_NEAR(f, 0.0, 0.1);
  for (double d : below_result.press_lateral(true)) EXPECT_GT(d, 0.012);
  for (double d : aims_result.press_lateral(true)) EXPECT_LT(d, 0.003);
  EXPECT_EQ(aim_phase_from_string("set-down"), AimPhase::kSetDown);
  EXPECT_THROW(aim_phase_from_string("carry"), std::invalid_argument);
  spec.move = AimMove::kBlock;  // the set-down moves the cup or the slot
  EXPECT_THROW(probe_aim([&](const sim::SimRobot&) -> policy::Policy& { return below; }, spec), std::invalid_argument);
}

// Moving the slot turns the set-down's ratio round: a let-go aimed at the
// slot follows it (1), one below the cup stays (0). P1's slot moves with the
// pad; P2's second set-down's with the block it rests on.
TEST(AimProbe, MovingTheSlotTellsAnAimedSetDownFromOneBelowTheCup) {
  for (const auto& [task, set_down] : {std::pair{sim::Task::kP1, 1}, std::pair{sim::Task::kP2, 2}}) {
    SCOPED_TRACE(sim::to_string(task));
    AimProbeSpec spec = one_scene_probe(AimMove::kSlot);
    spec.phase = AimPhase::kSetDown;
    spec.task = task;
    spec.set_down = set_down;
    const auto [below_result, aims_result] = probe_set_down_stand_ins(spec);
    for (const auto* r : {&below_result, &aims_result}) {
      EXPECT_EQ(r->scenes_without_press, 0);
      EXPECT_EQ(r->unreachable, 0);
      ASSERT_EQ(r->samples.size(), 5u);
      ASSERT_EQ(r->follow().size(), 4u);
      EXPECT_LT(std::hypot(r->samples[0].cup.x, r->samples[0].cup.y), 0.003);  // over its slot
      for (const auto& s : r->samples) {
        ASSERT_TRUE(s.planned_press);
        EXPECT_NEAR(s.face_shift.x, s.offset.x, 0.003);  // the slot lies moved
        EXPECT_NEAR(s.face_shift.y, s.offset.y, 0.003);
        EXPECT_NEAR(s.cup.x + s.face_shift.x, r->samples[0].cup.x, 0.002);  // the carry did not move
        EXPECT_NEAR(s.cup.y + s.face_shift.y, r->samples[0].cup.y, 0.002);
      }
    }
    for (double f : below_result.follow()) EXPECT_NEAR(f, 0.0, 0.1);
    for (double f : aims_result.follow()) EXPECT_NEAR(f, 1.0, 0.1);
    for (double d : below_result.press_lateral(true)) EXPECT_GT(d, 0.012);
    for (double d : aims_result.press_lateral(true)) EXPECT_LT(d, 0.003);
  }
  EXPECT_EQ(aim_move_from_string("slot"), AimMove::kSlot);
  AimProbeSpec press = one_scene_probe(AimMove::kSlot);  // the press has no slot to move
  SwitchesBelowItself below = press_below_itself();
  EXPECT_THROW(probe_aim([&](const sim::SimRobot&) -> policy::Policy& { return below; }, press), std::invalid_argument);
  press.move = AimMove::kCup;
  press.set_down = 0;
  EXPECT_THROW(probe_aim([&](const sim::SimRobot&) -> policy::Policy& { return below; }, press), std::invalid_argument);
}

// Moving the pad and the block beneath together: the stand-in aiming at the
// block beneath follows (1), the one letting go below the cup stays (0), and
// the slot lies moved on a moved pad.
TEST(AimProbe, MovingTheStructureMovesThePadAndTheBlockBeneath) {
  AimProbeSpec spec = one_scene_probe(AimMove::kStructure);
  spec.phase = AimPhase::kSetDown;
  spec.task = sim::Task::kP2;
  spec.set_down = 2;
  const auto [below_result, aims_result] = probe_set_down_stand_ins(spec);
  for (const auto* r : {&below_result, &aims_result}) {
    EXPECT_EQ(r->unreachable, 0);
    ASSERT_EQ(r->samples.size(), 5u);
    for (const auto& s : r->samples) {
      ASSERT_TRUE(s.planned_press);
      EXPECT_NEAR(s.face_shift.x, s.offset.x, 0.003);
      EXPECT_NEAR(s.face_shift.y, s.offset.y, 0.003);
    }
  }
  for (double f : below_result.follow()) EXPECT_NEAR(f, 0.0, 0.1);
  for (double f : aims_result.follow()) EXPECT_NEAR(f, 1.0, 0.1);
  // A let-go aimed at the pad's layout follows the structure and not the block alone.
  std::unique_ptr<LetGoOnTheSlot> pad_aimer;
  const PolicyProvider on_the_pad = [&](const sim::SimRobot& robot) -> policy::Policy& {
    pad_aimer = std::make_unique<LetGoOnTheSlot>(robot, true);
    return *pad_aimer;
  };
  const auto with_the_structure = probe_aim(on_the_pad, spec).follow();
  ASSERT_EQ(with_the_structure.size(), 4u);
  for (double f : with_the_structure) EXPECT_NEAR(f, 1.0, 0.1);
  spec.move = AimMove::kSlot;
  const auto with_the_block = probe_aim(on_the_pad, spec).follow();
  ASSERT_EQ(with_the_block.size(), 4u);
  for (double f : with_the_block) EXPECT_NEAR(f, 0.0, 0.1);
  EXPECT_EQ(aim_move_from_string("structure"), AimMove::kStructure);
  EXPECT_STREQ(to_string(AimMove::kStructure), "structure");
}

// Run closed loop, the set-down is taken where the block is let go: the
// stand-in that moves over the slot and lets go at step 10 gets there
// through the executor's smoothing (follow near 1), the one that lets go
// where the block hangs stays below the cup (0), and lets go at step 3 as
// planned.
TEST(AimProbe, ClosedLoopTakesTheLetGoWhereTheBlockWasReleased) {
  AimProbeSpec spec = one_scene_probe(AimMove::kSlot);
  spec.phase = AimPhase::kSetDown;
  spec.closed_loop_s = 2.0;
  spec.executor.target_smoothing_s = runtime::kDefaultTargetSmoothingS;
  const auto [below_result, aims_result] = probe_set_down_stand_ins(spec);
  for (const auto* r : {&below_result, &aims_result}) {
    EXPECT_EQ(r->unreachable, 0);
    ASSERT_EQ(r->samples.size(), 5u);
    for (const auto& s : r->samples) ASSERT_TRUE(s.planned_press);
  }
  EXPECT_EQ(below_result.samples[0].press_step, 3);
  EXPECT_EQ(aims_result.samples[0].press_step, 10);
  for (double f : below_result.follow()) EXPECT_NEAR(f, 0.0, 0.1);
  for (double f : aims_result.follow()) EXPECT_GT(f, 0.8);
  for (double d : aims_result.press_lateral(true)) EXPECT_LT(d, 0.004);
  // Too short a run to let go in: nothing to measure.
  spec.closed_loop_s = 2.0 / kControlHz;
  const auto [short_below, short_aims] = probe_set_down_stand_ins(spec);
  ASSERT_EQ(short_aims.samples.size(), 5u);
  for (const auto& s : short_aims.samples) EXPECT_FALSE(s.planned_press);
  spec.closed_loop_s = -1.0;
  SwitchesBelowItself below = let_go_below_itself();
  EXPECT_THROW(probe_aim([&](const sim::SimRobot&) -> policy::Policy& { return below; }, spec), std::invalid_argument);
  spec.closed_loop_s = 1.0;
  spec.phase = AimPhase::kPress;  // the press is probed by its plan
  spec.move = AimMove::kCup;
  EXPECT_THROW(probe_aim([&](const sim::SimRobot&) -> policy::Policy& { return below; }, spec), std::invalid_argument);
}

TEST(TrialJson, PressFieldsRoundTripAndOldLinesReadWithout) {
  TrialResult t;
  t.method = "full";
  t.regime = "multi";
  t.task = "P2";
  t.colours = "mono";
  t.failure_class = 'N';
  t.presses = 3;
  t.first_press_lateral_mm = 31.5;
  t.first_press_height_mm = -0.25;
  t.first_press_tilt_deg = 1.5;
  t.best_press_lateral_mm = 9.0;
  t.first_press_lateral_speed_mm_s = 42.0;
  t.first_press_lateral_before_mm = 55.5;
  t.first_press_lateral_commanded_mm = 12.5;
  t.central_presses = 4, t.central_presses_sealed = 1, t.central_presses_lifted = 2, t.central_presses_lifted_sealed = 1;
  t.central_presses_pressed = 3;
  t.central_press_lowest_mm = {-0.5, 4.0, 1.0, -1.5};
  t.central_press_lowest_commanded_mm = {-1.0, 4.0, 0.5, -3.5};
  t.set_down_lateral_mm = {48.0, 3.5};
  t.set_down_radial_mm = {-40.0, 3.0};
  t.set_down_tangential_mm = {26.5, -1.8};
  t.set_down_along_pad_mm = {12.0, -3.5};
  t.set_down_across_pad_mm = {-7.0, 0.5};
  t.set_down_slot = {1, 0};
  t.set_down_height_mm = {12.0, 0.5};
  t.set_down_yaw_deg = {20.0, 1.0};
  t.set_down_grasp_yaw_deg = {21.0, 30.0};
  t.set_down_carry_turn_deg = {-19.0, 0.5};
  t.set_down_carry_azimuth_deg = {-24.0, 1.0};
  t.drops = 2;
  t.slots = 4, t.slots_filled = 1, t.slots_filled_most = 2;
  t.slots_lost = {"held_block", "support_lost"};
  t.slots_lost_s = {12.5, 12.5};
  t.slots_lost_slot = {1, 3};
  t.slots_lost_nearest_mm = {85.0, 85.0};
  t.slots_lost_above_mm = {78.0, 1.5};
  t.slots_lost_aside_mm = {12.0, 84.0};
  t.slots_lost_vz_mm_s = {-210.0, 0.0};
  t.slots_lost_vxy_mm_s = {35.0, 0.0};
  const TrialResult back = trial_from_json(to_json(t));
  EXPECT_EQ(back.central_presses, 4);
  EXPECT_EQ(back.central_presses_sealed, 1);
  EXPECT_EQ(back.central_presses_lifted, 2);
  EXPECT_EQ(back.central_presses_lifted_sealed, 1);
  EXPECT_EQ(back.central_presses_pressed, 3);
  EXPECT_EQ(back.central_press_lowest_mm, t.central_press_lowest_mm);
  EXPECT_EQ(back.central_press_lowest_commanded_mm, t.central_press_lowest_commanded_mm);
  EXPECT_EQ(back.set_down_lateral_mm, t.set_down_lateral_mm);
  EXPECT_EQ(back.set_down_radial_mm, t.set_down_radial_mm);
  EXPECT_EQ(back.set_down_tangential_mm, t.set_down_tangential_mm);
  EXPECT_EQ(back.set_down_along_pad_mm, t.set_down_along_pad_mm);
  EXPECT_EQ(back.set_down_across_pad_mm, t.set_down_across_pad_mm);
  EXPECT_EQ(back.set_down_slot, t.set_down_slot);
  EXPECT_EQ(back.set_down_height_mm, t.set_down_height_mm);
  EXPECT_EQ(back.set_down_yaw_deg, t.set_down_yaw_deg);
  EXPECT_EQ(back.set_down_grasp_yaw_deg, t.set_down_grasp_yaw_deg);
  EXPECT_EQ(back.set_down_carry_turn_deg, t.set_down_carry_turn_deg);
  EXPECT_EQ(back.set_down_carry_azimuth_deg, t.set_down_carry_azimuth_deg);
  EXPECT_EQ(back.drops, 2);
  EXPECT_EQ(back.slots, 4);
  EXPECT_EQ(back.slots_filled, 1);
  EXPECT_EQ(back.slots_filled_most, 2);
  EXPECT_EQ(back.slots_lost, t.slots_lost);
  EXPECT_EQ(back.slots_lost_s, t.slots_lost_s);
  EXPECT_EQ(back.slots_lost_slot, t.slots_lost_slot);
  EXPECT_EQ(back.slots_lost_nearest_mm, t.slots_lost_nearest_mm);
  EXPECT_EQ(back.slots_lost_above_mm, t.slots_lost_above_mm);
  EXPECT_EQ(back.slots_lost_aside_mm, t.slots_lost_aside_mm);
  EXPECT_EQ(back.slots_lost_vz_mm_s, t.slots_lost_vz_mm_s);
  EXPECT_EQ(back.slots_lost_vxy_mm_s, t.slots_lost_vxy_mm_s);
  EXPECT_EQ(back.presses, 3);
  EXPECT_EQ(back.first_press_lateral_mm, 31.5);
  EXPECT_EQ(back.first_press_height_mm, -0.25);
  EXPECT_EQ(back.first_press_tilt_deg, 1.5);
  EXPECT_EQ(back.best_press_lateral_mm, 9.0);
  EXPECT_EQ(back.first_press_lateral_speed_mm_s, 42.0);
  EXPECT_EQ(back.first_press_lateral_before_mm, 55.5);
  EXPECT_EQ(back.first_press_lateral_commanded_mm, 12.5);
  nlohmann::json old = to_json(TrialResult{});
  for (const char* key : {"presses", "first_press_lateral_mm", "first_press_height_mm",
                          "first_press_tilt_deg", "best_press_lateral_mm", "first_press_lateral_speed_mm_s",
                          "first_press_lateral_before_mm", "first_press_lateral_commanded_mm", "central_presses",
                          "central_presses_sealed", "central_presses_lifted_clear",
                          "central_presses_lifted_clear_sealed", "central_presses_pressed",
                          "central_press_lowest_mm", "central_press_lowest_commanded_mm",
                          "set_down_lateral_mm", "set_down_height_mm", "set_down_yaw_deg", "set_down_grasp_yaw_deg",
                          "set_down_withdrawal_mm", "set_down_suck_again_s", "drops",
                          "slots", "slots_filled", "slots_filled_most", "slots_lost", "slots_lost_s",
                          "slots_lost_slot", "slots_lost_nearest_mm", "slots_lost_above_mm",
                          "slots_lost_aside_mm", "slots_lost_vz_mm_s", "slots_lost_vxy_mm_s"})
    old.erase(key);
  const TrialResult from_old = trial_from_json(old);
  EXPECT_EQ(from_old.presses, 0);
  EXPECT_FALSE(from_old.first_press_lateral_mm.has_value());
  EXPECT_FALSE(from_old.best_press_lateral_mm.has_value());
  EXPECT_FALSE(from_old.first_press_lateral_speed_mm_s.has_value());
  EXPECT_TRUE(from_old.central_press_lowest_mm.empty());
  EXPECT_TRUE(from_old.set_down_lateral_mm.empty());
  EXPECT_TRUE(from_old.set_down_withdrawal_mm.empty());
  EXPECT_TRUE(from_old.set_down_suck_again_s.empty());
  EXPECT_EQ(from_old.drops, 0);
  EXPECT_TRUE(from_old.slots_lost.empty());
  EXPECT_TRUE(from_old.slots_lost_above_mm.empty());
}

}  // namespace
}  // namespace clap::eval
