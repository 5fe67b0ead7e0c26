// eq. (9) on exact step sequences. The robot here is a scripted test double
// whose only job is to replay a contact-regime sequence step by step; the
// closed-loop behaviour on the MuJoCo arm is tested in src/eval/tests.
#include <gtest/gtest.h>

#include <vector>

#include "clap/runtime/chunk_executor.h"

namespace clap::runtime {
namespace {

class ReplayRobot final : public robot::Robot {
 public:
  explicit ReplayRobot(std::vector<ContactRegime> regimes) : regimes_(std::move(regimes)) {}
  robot::RobotSchema schema() const override { return {}; }
  robot::Observation observe() override {
    robot::Observation o;
    o.contact.regime = step_ == 0 ? ContactRegime::kOpen
                                  : regimes_[std::min<size_t>(step_ - 1, regimes_.size() - 1)];
    return o;
  }
  robot::StepResult step(const robot::Action& a) override {
    ++step_;
    applied.push_back(a);
    return {robot::StepStatus::kOk, a};
  }
  std::vector<robot::Action> applied;

 private:
  std::vector<ContactRegime> regimes_;
  size_t step_ = 0;
};

class ConstantPolicy final : public policy::Policy {
 public:
  explicit ConstantPolicy(SuctionCode code) : code_(code) {}
  policy::PolicyInfo info() const override { return {"constant", "", {}, 50}; }
  policy::ActionChunk infer(const robot::Observation&) override {
    ++calls;
    policy::ActionChunk c;
    c.actions.assign(policy::kChunkSize, robot::Action{{}, code_});
    return c;
  }
  int calls = 0;

 private:
  SuctionCode code_;
};

std::vector<ContactRegime> sealed_then_lost(int sealed_steps) {
  std::vector<ContactRegime> r(sealed_steps, ContactRegime::kSealed);
  r.resize(60, ContactRegime::kLeaking);
  return r;
}

TEST(AbortMonitor, CountsOnlyUnheldUnderSuck) {
  AbortMonitor m(4);
  EXPECT_FALSE(m.update(SuctionCode::kSuck, ContactRegime::kOpen));
  EXPECT_FALSE(m.update(SuctionCode::kSuck, ContactRegime::kLeaking));
  EXPECT_FALSE(m.update(SuctionCode::kSuck, ContactRegime::kSealed));  // run broken
  EXPECT_EQ(m.consecutive(), 0);
  EXPECT_FALSE(m.update(SuctionCode::kSuck, ContactRegime::kOpen));
  EXPECT_FALSE(m.update(SuctionCode::kSuck, ContactRegime::kUnknown));  // unknown is unheld
  EXPECT_FALSE(m.update(SuctionCode::kSuck, ContactRegime::kOpen));
  EXPECT_TRUE(m.update(SuctionCode::kSuck, ContactRegime::kOpen));
  m.reset();
  for (int i = 0; i < 10; ++i) EXPECT_FALSE(m.update(SuctionCode::kRelease, ContactRegime::kOpen));
}

TEST(ChunkExecutor, AbortsExactlyAtTheNthUnheldStep) {
  // Sealed for steps 1..6, lost from step 7: d_k reaches 4 at k* = 10.
  ReplayRobot robot(sealed_then_lost(6));
  ConstantPolicy policy(SuctionCode::kSuck);
  ChunkExecutor exec(policy, robot, {});
  robot::Observation obs = robot.observe();
  const ChunkReport r = exec.run_chunk(obs);
  EXPECT_EQ(r.end, ChunkEnd::kAborted);
  EXPECT_EQ(r.steps_executed, 10);
  EXPECT_EQ(r.unheld_run_start, 7);
  EXPECT_EQ(robot.applied.size(), 10u);
}

TEST(ChunkExecutor, NeverAbortsUnderRelease) {
  ReplayRobot robot(std::vector<ContactRegime>(60, ContactRegime::kOpen));
  ConstantPolicy policy(SuctionCode::kRelease);
  ChunkExecutor exec(policy, robot, {});
  robot::Observation obs = robot.observe();
  const ChunkReport r = exec.run_chunk(obs);
  EXPECT_EQ(r.end, ChunkEnd::kCompleted);
  EXPECT_EQ(r.steps_executed, 25);
}

TEST(ChunkExecutor, TreatsUnknownAsUnheld) {
  ReplayRobot robot(std::vector<ContactRegime>(60, ContactRegime::kUnknown));
  ConstantPolicy policy(SuctionCode::kSuck);
  ChunkExecutor exec(policy, robot, {});
  robot::Observation obs = robot.observe();
  const ChunkReport r = exec.run_chunk(obs);
  EXPECT_EQ(r.end, ChunkEnd::kAborted);
  EXPECT_EQ(r.steps_executed, 4);
}

TEST(ChunkExecutor, RunsTheHalfChunkWhenNothingHappens) {
  ReplayRobot robot(std::vector<ContactRegime>(60, ContactRegime::kSealed));
  ConstantPolicy policy(SuctionCode::kSuck);
  ChunkExecutor exec(policy, robot, {});
  robot::Observation obs = robot.observe();
  const ChunkReport r = exec.run_chunk(obs);
  EXPECT_EQ(r.end, ChunkEnd::kCompleted);
  EXPECT_EQ(r.steps_executed, 25);
  EXPECT_EQ(policy.calls, 1);
}

// A chunk that releases until step `switch_at` (1-based) and sucks from there.
policy::ActionChunk suck_from(int switch_at) {
  policy::ActionChunk c;
  for (int k = 1; k <= policy::kChunkSize; ++k)
    c.actions.push_back({{}, k < switch_at ? SuctionCode::kRelease : SuctionCode::kSuck});
  return c;
}

TEST(ExecutedHorizon, ReplansNearContactOnlyWhenAsked) {
  ExecutorConfig paper;
  EXPECT_EQ(executed_horizon(suck_from(20), paper), 25);  // off: the paper's K/2
  ExecutorConfig near = paper;
  near.contact_steps = 10;
  EXPECT_EQ(executed_horizon(suck_from(20), near), 10);  // the change is far: come closer first
  EXPECT_EQ(executed_horizon(suck_from(11), near), 10);
  EXPECT_EQ(executed_horizon(suck_from(10), near), 25);  // near enough: run through it
  EXPECT_EQ(executed_horizon(suck_from(2), near), 25);
  EXPECT_EQ(executed_horizon(suck_from(1), near), 25);   // no change inside the chunk
  EXPECT_EQ(executed_horizon(suck_from(26), near), 25);  // the change is past the executed steps
  near.executed_steps = 8;  // contact_steps at or past the horizon changes nothing
  EXPECT_EQ(executed_horizon(suck_from(5), near), 8);
}

// A chunk that sucks until step `switch_at` (1-based) and releases from there.
policy::ActionChunk release_from(int switch_at) {
  policy::ActionChunk c = suck_from(1);
  for (int k = switch_at; k <= policy::kChunkSize; ++k) c.actions[std::size_t(k) - 1].suction = SuctionCode::kRelease;
  return c;
}

TEST(ExecutedHorizon, RunsThroughAReleasePlannedPastTheExecutedStepsOnlyWhenAsked) {
  ExecutorConfig short_chunks;
  short_chunks.executed_steps = 10;
  EXPECT_EQ(executed_horizon(release_from(18), short_chunks), 10);  // off
  short_chunks.release_steps = 25;
  EXPECT_EQ(executed_horizon(release_from(18), short_chunks), 18);  // through the release, then re-infer
  EXPECT_EQ(executed_horizon(release_from(25), short_chunks), 25);
  EXPECT_EQ(executed_horizon(release_from(26), short_chunks), 10);  // past the look-ahead
  EXPECT_EQ(executed_horizon(release_from(7), short_chunks), 10);   // within the executed steps: as usual
  EXPECT_EQ(executed_horizon(suck_from(18), short_chunks), 10);     // a press is not a release
  EXPECT_EQ(executed_horizon(suck_from(1), short_chunks), 10);      // no change at all
  policy::ActionChunk pressed_then_released = suck_from(15);
  for (int k = 20; k <= policy::kChunkSize; ++k)
    pressed_then_released.actions[std::size_t(k) - 1].suction = SuctionCode::kRelease;
  EXPECT_EQ(executed_horizon(pressed_then_released, short_chunks), 10);  // the first change past them is a press
  ExecutorConfig bad;
  bad.release_steps = -1;
  ReplayRobot robot(std::vector<ContactRegime>(2, ContactRegime::kOpen));
  ConstantPolicy policy(SuctionCode::kSuck);
  EXPECT_THROW(ChunkExecutor(policy, robot, bad), std::invalid_argument);
}

class SwitchingPolicy final : public policy::Policy {
 public:
  policy::PolicyInfo info() const override { return {"switching", "", {}, 50}; }
  policy::ActionChunk infer(const robot::Observation&) override { return suck_from(18); }
};

TEST(ChunkExecutor, RunsContactStepsBeforeAFarSuctionChange) {
  ReplayRobot robot(std::vector<ContactRegime>(60, ContactRegime::kOpen));
  SwitchingPolicy policy;
  ExecutorConfig config;
  config.contact_steps = 10;
  ChunkExecutor exec(policy, robot, config);
  robot::Observation obs = robot.observe();
  const ChunkReport r = exec.run_chunk(obs);
  EXPECT_EQ(r.end, ChunkEnd::kCompleted);
  EXPECT_EQ(r.steps_executed, 10);
  for (const auto& a : robot.applied) EXPECT_EQ(a.suction, SuctionCode::kRelease);
  config.contact_steps = -1;
  EXPECT_THROW(ChunkExecutor(policy, robot, config), std::invalid_argument);
}

class StepPolicy final : public policy::Policy {
 public:
  policy::PolicyInfo info() const override { return {"step", "", {}, 50}; }
  policy::ActionChunk infer(const robot::Observation&) override {
    robot::Action a{{}, SuctionCode::kSuck};
    a.q_target[0] = 1.0;  // a 1 rad step from the measured 0
    policy::ActionChunk c;
    c.actions.assign(policy::kChunkSize, a);
    return c;
  }
};

TEST(ChunkExecutor, SmoothingTurnsATargetStepIntoAMonotoneApproach) {
  ReplayRobot raw_robot(std::vector<ContactRegime>(60, ContactRegime::kSealed));
  ReplayRobot smooth_robot(std::vector<ContactRegime>(60, ContactRegime::kSealed));
  StepPolicy policy;
  ExecutorConfig smooth;
  smooth.target_smoothing_s = 0.05;
  ChunkExecutor raw_exec(policy, raw_robot, {}), smooth_exec(policy, smooth_robot, smooth);
  robot::Observation a = raw_robot.observe(), b = smooth_robot.observe();
  raw_exec.run_chunk(a);
  smooth_exec.run_chunk(b);
  ASSERT_EQ(smooth_robot.applied.size(), 25u);
  EXPECT_EQ(raw_robot.applied.front().q_target[0], 1.0);  // off: the step as predicted
  double last = 0.0;
  for (const robot::Action& act : smooth_robot.applied) {
    EXPECT_GT(act.q_target[0], last);  // moving towards the target ...
    EXPECT_LT(act.q_target[0], 1.0);   // ... without overshoot
    EXPECT_EQ(act.suction, SuctionCode::kSuck);  // the command is not filtered
    last = act.q_target[0];
  }
  EXPECT_LT(smooth_robot.applied[0].q_target[0], 0.25);  // a quarter of the step at most in the first period
  EXPECT_GT(last, 0.99);  // settled within the half-chunk (0.83 s, 16 time constants)
}

TEST(ChunkExecutor, NoInterruptRunsThroughALostSeal) {
  ReplayRobot robot(sealed_then_lost(3));
  ConstantPolicy policy(SuctionCode::kSuck);
  ExecutorConfig cfg;
  cfg.abort_enabled = false;  // `no-interrupt`: correction waits for the chunk to end
  ChunkExecutor exec(policy, robot, cfg);
  robot::Observation obs = robot.observe();
  const ChunkReport r = exec.run_chunk(obs);
  EXPECT_EQ(r.end, ChunkEnd::kCompleted);
  EXPECT_EQ(r.steps_executed, 25);
}

TEST(ChunkExecutor, ASealThatFormsWithinTwoStepsDoesNotAbort) {
  // Suck pressed on a face: leaking for 2 steps, then sealed (the physics
  // behind N = 4: a seal that will form does so within one or two steps).
  std::vector<ContactRegime> r = {ContactRegime::kLeaking, ContactRegime::kLeaking};
  r.resize(60, ContactRegime::kSealed);
  ReplayRobot robot(r);
  ConstantPolicy policy(SuctionCode::kSuck);
  ChunkExecutor exec(policy, robot, {});
  robot::Observation obs = robot.observe();
  EXPECT_EQ(exec.run_chunk(obs).end, ChunkEnd::kCompleted);
}

class ThrowingPolicy final : public policy::Policy {
 public:
  policy::PolicyInfo info() const override { return {"throwing", "", {}, 50}; }
  policy::ActionChunk infer(const robot::Observation&) override {
    throw std::runtime_error("server at 127.0.0.1:8000 closed the connection");
  }
};

TEST(ChunkExecutor, APolicyThatThrowsEndsTheChunkWithoutMoving) {
  ReplayRobot robot(std::vector<ContactRegime>(60, ContactRegime::kSealed));
  ThrowingPolicy policy;
  ChunkExecutor exec(policy, robot, {});
  robot::Observation obs = robot.observe();
  const ChunkReport r = exec.run_chunk(obs);
  EXPECT_EQ(r.end, ChunkEnd::kPolicyFault);
  EXPECT_EQ(r.steps_executed, 0);
  EXPECT_TRUE(robot.applied.empty());
  EXPECT_NE(r.error.find("8000"), std::string::npos);
}

}  // namespace
}  // namespace clap::runtime
