// Simulation speed: raw physics steps with four resting blocks (goal >= 20,000 steps/s
// single-threaded), one 30 Hz control step without cameras, and with both cameras when
// the renderer is built in.
#include <benchmark/benchmark.h>
#include <mujoco/mujoco.h>

#include "clap/sim/sim_robot.h"

namespace {

using namespace clap;

sim::SceneSpec four_blocks() {
  sim::SceneSpec s;
  s.task = sim::Task::kP4;
  s.pad.position = {0.35, 0.0};
  s.pad.size = {sim::kPadLongM[0], sim::kPadLongM[1]};
  const double z = sim::kBlockEdgeM / 2;
  s.blocks = {{"block0", {0.30, -0.25, z}, 0.2, {0.8f, 0.2f, 0.2f}},
              {"block1", {0.40, -0.25, z}, 0.5, {0.2f, 0.8f, 0.2f}},
              {"block2", {0.30, 0.25, z}, 0.9, {0.2f, 0.2f, 0.8f}},
              {"block3", {0.40, 0.25, z}, 1.3, {0.8f, 0.8f, 0.2f}}};
  return s;
}

sim::SimConfig config(int image) {
  sim::SimConfig c;
  c.image_width = c.image_height = image;
  return c;
}

// Bare mj_step on the SimRobot's model, four blocks resting (the cup model not included).
void BM_PhysicsStepFourBlocks(benchmark::State& state) {
  sim::SimRobot robot(four_blocks(), config(0));
  robot.settle(0.5);
  mjModel* m = mj_copyModel(nullptr, robot.model());
  mjData* d = mj_makeData(m);
  mj_copyData(d, m, robot.data());
  for (auto _ : state) mj_step(m, d);
  state.SetItemsProcessed(state.iterations());
  mj_deleteData(d);
  mj_deleteModel(m);
}
BENCHMARK(BM_PhysicsStepFourBlocks)->Unit(benchmark::kMicrosecond);

// SimRobot physics steps with suction on in free air: mj_step plus the cup geometry, gravity
// compensation and the 300 Hz line (100 steps an iteration; one mj_forward closes each).
void BM_SimRobotPhysicsStepFourBlocks(benchmark::State& state) {
  sim::SimRobot robot(four_blocks(), config(0));
  robot.step({sim::home_joints(), SuctionCode::kSuck});
  const double dt = robot.config().timestep_s;
  for (auto _ : state) robot.settle(100 * dt);
  state.SetItemsProcessed(100 * state.iterations());
}
BENCHMARK(BM_SimRobotPhysicsStepFourBlocks)->Unit(benchmark::kMicrosecond);

// One control period (20 physics steps) plus observe(), no cameras.
void BM_ControlStepNoCameras(benchmark::State& state) {
  sim::SimRobot robot(four_blocks(), config(0));
  robot::Action a{sim::home_joints(), SuctionCode::kSuck};
  for (auto _ : state) {
    robot.step(a);
    benchmark::DoNotOptimize(robot.observe());
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_ControlStepNoCameras)->Unit(benchmark::kMillisecond);

#ifdef CLAP_SIM_WITH_RENDER
// The same with both 96 x 96 cameras rendered each period.
void BM_ControlStepTwoCameras96(benchmark::State& state) {
  std::unique_ptr<sim::SimRobot> robot;
  try {
    robot = std::make_unique<sim::SimRobot>(four_blocks(), config(96));
  } catch (const std::exception& e) {
    state.SkipWithError(e.what());
    return;
  }
  robot::Action a{sim::home_joints(), SuctionCode::kSuck};
  for (auto _ : state) {
    robot->step(a);
    benchmark::DoNotOptimize(robot->observe());
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_ControlStepTwoCameras96)->Unit(benchmark::kMillisecond);
#endif

}  // namespace

BENCHMARK_MAIN();
