// The scripted expert in the MuJoCo scene, judged: it completes P1, P2 and P4
// forward from seeded scenes and takes a built structure apart in reverse.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "clap/sim/sim_robot.h"
#include "clap/kinematics/z1_kinematics.h"
#include "clap/tasks/scene_random.h"
#include "clap/tasks/trial.h"

namespace clap::tasks {
namespace {

ExpertTrialOptions fast_options() {
  ExpertTrialOptions o;
  o.sim.image_width = 0;  // no cameras: the expert reads poses and pressure only
  o.sim.image_height = 0;
  return o;
}

ExpertTrialOptions fast_disassembly_options() {
  ExpertTrialOptions o = fast_options();
  o.expert.mode = ExpertMode::kDisassemble;
  return o;
}

// The P4 structure of scene seed 3, built by hand (reverse-order acquisition).
sim::SceneSpec built_p4() { return built_structure(random_scene(sim::Task::kP4, sim::Colours::kPoly, 3).spec); }

void expect_success(sim::Task task, std::uint64_t seed) {
  const auto scene = random_scene(task, sim::Colours::kPoly, seed).spec;
  auto opt = fast_options();
  opt.sim.seed = seed;
  const ExpertTrialOutcome out = run_expert_trial(scene, opt);
  EXPECT_TRUE(out.expert_finished);
  EXPECT_TRUE(out.verdict.success) << sim::to_string(task) << " seed " << seed << ": "
                                   << out.verdict.reason << " error " << out.verdict.error_mm
                                   << " mm, class " << to_string(out.failure);
  if (task != sim::Task::kP1) {
    EXPECT_LT(out.verdict.error_mm, 1000.0 * corner_tolerance_m(task));
  }
  // The pressure trace saw a seal for every block (eq. 1 through the decoder).
  int seals = 0;
  for (std::size_t i = 1; i < out.trace.size(); ++i)
    seals += out.trace[i].regime == ContactRegime::kSealed &&
             out.trace[i - 1].regime != ContactRegime::kSealed;
  EXPECT_GE(seals, static_cast<int>(scene.blocks.size()));
}

TEST(ScriptedExpert, CompletesP1) {
  for (std::uint64_t seed : {1u, 2u}) expect_success(sim::Task::kP1, seed);
}
TEST(ScriptedExpert, CompletesP2) {
  for (std::uint64_t seed : {1u, 2u}) expect_success(sim::Task::kP2, seed);
}
TEST(ScriptedExpert, CompletesP4) {
  for (std::uint64_t seed : {1u, 2u}) expect_success(sim::Task::kP4, seed);
}

// Mono: any block fits any slot, so the expert can start with the block a
// policy went for and fill the slots in the order it serves them.
TEST(ScriptedExpert, MonoAssemblyCanStartWithAnyBlock) {
  const auto scene = random_scene(sim::Task::kP4, sim::Colours::kMono, 3).spec;
  auto opt = fast_options();
  opt.sim.seed = 3;
  opt.expert.first_block = 2;
  const ExpertTrialOutcome out = run_expert_trial(scene, opt);
  EXPECT_TRUE(out.verdict.success) << out.verdict.reason;
  const auto first_held = std::find_if(out.trace.begin(), out.trace.end(), [](const ExpertTick& t) { return t.held_block >= 0; });
  ASSERT_NE(first_held, out.trace.end());
  EXPECT_EQ(first_held->held_block, 2);
  // Block 2 fills slot 0, and block 0 the slot block 2 would have filled.
  const auto goals = goal_poses(scene);
  const auto near_slot = [&](int block, int slot) {
    const Pose& p = out.record.settled[static_cast<std::size_t>(block)];
    const Pose& g = goals[static_cast<std::size_t>(slot)];
    return std::hypot(p.position.x - g.position.x, p.position.y - g.position.y) < 0.02;
  };
  EXPECT_TRUE(near_slot(2, 0));
  EXPECT_TRUE(near_slot(0, 1));
}

TEST(ScriptedExpert, MonoAssemblyCanStartWithAnyFirstLayerSlot) {
  const auto scene = random_scene(sim::Task::kP4, sim::Colours::kMono, 4).spec;
  const auto slots = goal_slots(scene.task);
  int other = -1;  // the first-layer slot that is not slot 0
  for (std::size_t i = 1; i < slots.size(); ++i)
    if (slots[i].support < 0) other = static_cast<int>(i);
  ASSERT_GT(other, 0);
  auto opt = fast_options();
  opt.sim.seed = 4;
  opt.expert.first_slot = other;
  const ExpertTrialOutcome out = run_expert_trial(scene, opt);
  EXPECT_TRUE(out.verdict.success) << out.verdict.reason;
  const Pose& first = out.record.settled[0];  // block 0 is served first
  const Pose goal = goal_poses(scene)[static_cast<std::size_t>(other)];
  EXPECT_LT(std::hypot(first.position.x - goal.position.x, first.position.y - goal.position.y), 0.02);
}

TEST(ScriptedExpert, AFirstBlockIsRefusedWhereBlocksHaveTheirSlots) {
  sim::SimRobot robot(random_scene(sim::Task::kP2, sim::Colours::kPoly, 1).spec, fast_options().sim);
  ExpertConfig c;
  c.first_block = 1;
  EXPECT_THROW(ScriptedExpert(robot, c), std::invalid_argument);
  c.first_block = 5;
  sim::SimRobot mono(random_scene(sim::Task::kP2, sim::Colours::kMono, 1).spec, fast_options().sim);
  EXPECT_THROW(ScriptedExpert(mono, c), std::invalid_argument);
  c.first_block = -1;
  c.first_slot = 1;  // P2's slot 1 rests on slot 0
  EXPECT_THROW(ScriptedExpert(mono, c), std::invalid_argument);
}

// Handed an arm mid-task, the expert leaves what is built as it stands and
// stacks the rest on it: P2 with block 1 already on the pad, 15 mm off its
// slot, so block 0 goes on top of block 1 where it actually is.
TEST(ScriptedExpert, GoesOnFromAPartlyBuiltStructure) {
  auto scene = random_scene(sim::Task::kP2, sim::Colours::kMono, 5).spec;
  const auto goals = goal_poses(scene);
  Pose first = goals[0];
  first.position.x += 0.015;
  scene.blocks[1].position = {first.position.x, first.position.y, first.position.z};
  scene.blocks[1].yaw = yaw_of(first);
  const auto& spawn = scene.blocks[0];
  const Pose free = pose_from_xyz_yaw(spawn.position[0], spawn.position[1], spawn.position[2], spawn.yaw);
  ASSERT_EQ(filled_slots(scene, {free, first}), (std::vector<FilledSlot>{{1, 0}}));
  auto opt = fast_options();
  opt.sim.seed = 5;
  opt.expert.built = {{1, 0}};
  const ExpertTrialOutcome out = run_expert_trial(scene, opt);
  EXPECT_TRUE(out.expert_finished);
  for (const ExpertTick& t : out.trace) ASSERT_NE(t.held_block, 1) << "the built block was picked up";
  const Pose& base = out.record.settled[1];
  const Pose& top = out.record.settled[0];
  EXPECT_LT(std::hypot(base.position.x - first.position.x, base.position.y - first.position.y), 0.002);
  EXPECT_LT(std::hypot(top.position.x - base.position.x, top.position.y - base.position.y), 0.005);
  EXPECT_NEAR(top.position.z - base.position.z, sim::kBlockEdgeM, 0.005);
  // The whole structure built: the expert only goes home.
  opt.expert.built = {{1, 0}, {0, 1}};
  scene.blocks[0].position = {first.position.x, first.position.y, first.position.z + sim::kBlockEdgeM};
  scene.blocks[0].yaw = yaw_of(first);
  const ExpertTrialOutcome done = run_expert_trial(scene, opt);
  EXPECT_TRUE(done.expert_finished);
  for (const ExpertTick& t : done.trace) ASSERT_NE(t.command, SuctionCode::kSuck);
}

TEST(ScriptedExpert, ABuiltStructureMustBeOneTheTaskCanStand) {
  sim::SimRobot mono(random_scene(sim::Task::kP4, sim::Colours::kMono, 1).spec, fast_options().sim);
  ExpertConfig c;
  c.built = {{0, 2}};  // slot 2 rests on slot 0, which is not built
  EXPECT_THROW(ScriptedExpert(mono, c), std::invalid_argument);
  c.built = {{0, 0}, {0, 1}};  // one block in two slots
  EXPECT_THROW(ScriptedExpert(mono, c), std::invalid_argument);
  c.built = {{0, 0}};
  c.first_block = 0;  // built already
  EXPECT_THROW(ScriptedExpert(mono, c), std::invalid_argument);
  c.first_block = -1;
  c.first_slot = 2;  // on the built slot 0: open
  EXPECT_NO_THROW(ScriptedExpert(mono, c));
  c.first_slot = 3;  // on slot 1, not built
  EXPECT_THROW(ScriptedExpert(mono, c), std::invalid_argument);
  sim::SimRobot poly(random_scene(sim::Task::kP4, sim::Colours::kPoly, 1).spec, fast_options().sim);
  ExpertConfig p;
  p.built = {{1, 0}};  // block 1 belongs in slot 1
  EXPECT_THROW(ScriptedExpert(poly, p), std::invalid_argument);
  p.built = {{1, 1}};
  EXPECT_NO_THROW(ScriptedExpert(poly, p));
  p.mode = ExpertMode::kDisassemble;
  EXPECT_THROW(ScriptedExpert(poly, p), std::invalid_argument);
}

TEST(ScriptedExpert, RetriesAPressThatDidNotSeal) {
  // Every good press fails to seal with probability 0.6: the expert must
  // notice it from the pressure (leaking, never sealed) and press again.
  int retried_trials = 0;
  for (std::uint64_t seed = 1; seed <= 4; ++seed) {
    const auto scene = random_scene(sim::Task::kP1, sim::Colours::kMono, seed).spec;
    auto opt = fast_options();
    opt.sim.cup.seal_failure_probability = 0.6;
    opt.sim.seed = seed;
    opt.expert.max_grasp_attempts = 12;
    const ExpertTrialOutcome out = run_expert_trial(scene, opt);
    retried_trials += out.grasp_attempts > 1;
    EXPECT_TRUE(out.verdict.success) << "seed " << seed << ": " << out.verdict.reason;
  }
  EXPECT_GT(retried_trials, 0);
}

TEST(ScriptedExpert, SetsTheBlockDownAsFarOffAsItSeesWrong) {
  // P1: the block lands off its slot by the goal layout's error less the
  // block's (the cup takes the block off centre by the block's, unseen).
  const auto scene = random_scene(sim::Task::kP1, sim::Colours::kMono, 3).spec;
  auto opt = fast_options();
  opt.sim.seed = 3;
  const ExpertTrialOutcome exact = run_expert_trial(scene, opt);
  ASSERT_TRUE(exact.verdict.success) << exact.verdict.reason;
  EXPECT_EQ(exact.goal_perception_error.x, 0.0);
  opt.expert.perception_error_m = 0.006;
  const ExpertTrialOutcome off = run_expert_trial(scene, opt);
  ASSERT_EQ(off.block_perception_errors.size(), 1u);
  const Vec3 g = off.goal_perception_error, b = off.block_perception_errors[0];
  const double seen_mm = 1000.0 * std::hypot(g.x - b.x, g.y - b.y);
  EXPECT_GT(std::hypot(g.x, g.y) + std::hypot(b.x, b.y), 0.001);  // drawn
  EXPECT_NEAR(off.verdict.error_mm, seen_mm, exact.verdict.error_mm + 1.0)
      << "exact " << exact.verdict.error_mm << " mm";
  // The same seed sees the same.
  EXPECT_EQ(run_expert_trial(scene, opt).goal_perception_error.x, g.x);
}

TEST(ScriptedExpert, LeavesTheGapItIsToldBetweenP4sStacks) {
  const auto scene = random_scene(sim::Task::kP4, sim::Colours::kPoly, 1).spec;
  auto opt = fast_options();
  opt.sim.seed = 1;
  opt.expert.side_gap_m = 0.010;
  const ExpertTrialOutcome out = run_expert_trial(scene, opt);
  ASSERT_TRUE(out.verdict.success) << out.verdict.reason;
  // The first-layer blocks (slots 0 and 1) stand 10 mm further apart than
  // the slots' 80 mm, and the corner pairs across the gap say so.
  const auto& settled = out.record.settled;
  const double apart = std::hypot(settled[0].position.x - settled[1].position.x,
                                  settled[0].position.y - settled[1].position.y);
  EXPECT_NEAR(apart, 0.090, 0.003);
  EXPECT_NEAR(out.verdict.error_mm, 10.0, 3.0);
}

TEST(ScriptedExpert, BringsP4sSecondBlockDownOutsideItsSlotWhenToldTo) {
  const auto scene = random_scene(sim::Task::kP4, sim::Colours::kPoly, 1).spec;
  auto opt = fast_options();
  opt.sim.seed = 1;
  // How far the carried block was from the one standing beside its slot
  // (on the same support) when its bottom came down to within 12 mm of that
  // support (the hover leaves 8), on its way there.
  auto apart_near_the_support = [&](const ExpertTrialOutcome& out, int carried_block, int standing_block) {
    bool carried_above = false;  // the carry, on its way from the pick
    for (const TrialStep& st : out.record.steps) {
      if (st.held_block != carried_block) continue;
      const Pose& carried = st.blocks[static_cast<std::size_t>(carried_block)];
      const Pose& standing = st.blocks[static_cast<std::size_t>(standing_block)];
      const double over_support = carried.position.z - standing.position.z;  // both bottoms
      if (carried_above && over_support < 0.012)
        return std::hypot(carried.position.x - standing.position.x, carried.position.y - standing.position.y);
      carried_above = carried_above || over_support > 0.015;
    }
    ADD_FAILURE() << "block " << carried_block << " never came down beside block " << standing_block;
    return 0.0;
  };
  const ExpertTrialOutcome straight = run_expert_trial(scene, opt);
  ASSERT_TRUE(straight.verdict.success) << straight.verdict.reason;
  EXPECT_NEAR(apart_near_the_support(straight, 1, 0), 0.080, 0.003);  // the slots' 80 mm
  opt.expert.side_approach_m = 0.010;
  const ExpertTrialOutcome outside = run_expert_trial(scene, opt);
  ASSERT_TRUE(outside.verdict.success) << outside.verdict.reason;
  EXPECT_NEAR(apart_near_the_support(outside, 1, 0), 0.090, 0.003);  // ... plus the 10 mm
  // The second layer's last block (slot 3, beside block 2) still comes straight down.
  EXPECT_NEAR(apart_near_the_support(outside, 3, 2), 0.080, 0.003);
}

// Where a carried block first rose 12 mm above where it stood at the start
// (the hover height is 8), on its way up: its horizontal distance from where
// block `from` stood at the start (itself, or the block beside it).
double where_it_rose_from(const ExpertTrialOutcome& out, int block, int from) {
  const auto b = static_cast<std::size_t>(block);
  const Pose& start = out.record.steps.front().blocks[b];
  const Pose& reference = out.record.steps.front().blocks[static_cast<std::size_t>(from)];
  for (const TrialStep& st : out.record.steps) {
    const Pose& p = st.blocks[b];
    if (st.held_block == block && p.position.z - start.position.z > 0.012)
      return std::hypot(p.position.x - reference.position.x, p.position.y - reference.position.y);
  }
  ADD_FAILURE() << "block " << block << " never rose from where it stood";
  return 0.0;
}

// The disassembly mirrors the assembly's approach from outside, so that the
// reversed demonstration (eq. 8) shows it.
TEST(ScriptedExpert, TakesP4sSecondBlockOutOfItsSlotSidewaysWhenToldTo) {
  const auto built = built_p4();
  auto opt = fast_disassembly_options();
  const ExpertTrialOutcome straight = run_expert_trial(built, opt);
  ASSERT_TRUE(straight.disassembled);
  EXPECT_NEAR(where_it_rose_from(straight, 1, 0), 0.080, 0.003);  // straight up: the slots' 80 mm
  opt.expert.side_approach_m = 0.010;
  const ExpertTrialOutcome sideways = run_expert_trial(built, opt);
  ASSERT_TRUE(sideways.disassembled);
  EXPECT_NEAR(where_it_rose_from(sideways, 1, 0), 0.090, 0.003);  // out 10 mm first
  // The second layer's block beside another (slot 3, beside block 2) still
  // rises straight up, and so does the first-layer block taken last, with
  // nothing left beside it.
  EXPECT_NEAR(where_it_rose_from(sideways, 3, 2), 0.080, 0.003);
  EXPECT_LT(where_it_rose_from(sideways, 0, 0), 0.003);
}

TEST(ScriptedExpert, DisassemblesABuiltStructureInReverseOrder) {
  const auto built = built_p4();
  auto opt = fast_disassembly_options();
  const ExpertTrialOutcome out = run_expert_trial(built, opt);
  EXPECT_TRUE(out.disassembled);
  // Strict reverse order: the first time each block is held.
  std::vector<int> first_held;
  for (const auto& t : out.trace)
    if (t.held_block >= 0 &&
        std::find(first_held.begin(), first_held.end(), t.held_block) == first_held.end())
      first_held.push_back(t.held_block);
  EXPECT_EQ(first_held, (std::vector<int>{3, 2, 1, 0}));
}

// The wrist's turn (the cup's yaw less its azimuth about the base, modulo
// 90 deg, degrees) at each let-go of a disassembly: what the reversed
// demonstration (eq. 8) meets that block with.
std::vector<double> wrist_turn_at_each_let_go(bool turns_at_pick) {
  const auto built = built_p4();
  auto opt = fast_disassembly_options();
  opt.expert.disassembly_turns_at_pick = turns_at_pick;
  std::vector<double> turns;
  int held = -1;
  const auto out = run_expert_trial(built, opt, [&](const sim::SimRobot& robot, const ExpertTick& tick) {
    if (held >= 0 && tick.held_block < 0) {
      const Pose tool = robot.tool_pose();
      const Vec3 z = kinematics::from_pose(tool).axis_z();  // top-down: the cup's yaw in the table plane
      const double turn = symmetric_yaw_residual(std::atan2(tool.position.y, tool.position.x),
                                                 std::atan2(z.y, z.x), 4);
      turns.push_back(turn * 180.0 / M_PI);
    }
    held = tick.held_block;
  });
  EXPECT_TRUE(out.disassembled);
  return turns;
}

TEST(ScriptedExpert, DisassemblyTurnsTheWristAtThePickSoReversedItTurnsWhileCarrying) {
  const auto turned_at_pick = wrist_turn_at_each_let_go(true);
  ASSERT_EQ(turned_at_pick.size(), 4u);
  for (const double turn : turned_at_pick) EXPECT_NEAR(turn, 0.0, 3.0);
  // Picking unturned instead, the disassembly lets go turned to each table
  // target's yaw, which the reversed approach would have to read.
  double largest = 0.0;
  for (const double turn : wrist_turn_at_each_let_go(false)) largest = std::max(largest, std::fabs(turn));
  EXPECT_GT(largest, 10.0);
}

}  // namespace
}  // namespace clap::tasks
