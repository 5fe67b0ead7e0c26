// What the real-arm backend costs inside its budgets: the 500 Hz I/O tick
// (2 ms) encodes one command and decodes one state; the 30 Hz loop (33 ms)
// calls observe(). Measured against the loopback emulator.
#include <benchmark/benchmark.h>

#include "clap/robot/z1_emulator.h"
#include "clap/robot/z1_protocol.h"
#include "clap/robot/z1_robot.h"

using namespace clap::robot;

static void BM_Z1EncodeCommandDecodeState(benchmark::State& state) {
  auto cmd = z1::make_command(z1::ArmFsmState::kLowCmd, true);
  const auto st_bytes = z1::encode(z1::make_state(z1::ArmFsmState::kLowCmd));
  for (auto _ : state) {
    cmd.value.joint_cmd[0].Pos += 1e-6f;
    benchmark::DoNotOptimize(z1::encode(cmd));
    benchmark::DoNotOptimize(z1::decode_state(st_bytes));
  }
}
BENCHMARK(BM_Z1EncodeCommandDecodeState);

static void BM_Z1ObserveAgainstEmulator(benchmark::State& state) {
  Z1EmulatorConfig ec;
  ec.listen_port = 0;
  ec.reply_port = 0;
  Z1Emulator emu(ec);
  emu.start();
  Z1Config rc;
  rc.ctrl_port = emu.port();
  rc.state_port = 0;
  Z1Robot arm(rc);
  if (!arm.wait_for_state(1.0)) {
    state.SkipWithError("no state from the emulator");
    return;
  }
  for (auto _ : state) benchmark::DoNotOptimize(arm.observe());
  state.counters["io_overruns"] = static_cast<double>(arm.stats().io_overruns);
}
BENCHMARK(BM_Z1ObserveAgainstEmulator)->Unit(benchmark::kMicrosecond);

BENCHMARK_MAIN();
