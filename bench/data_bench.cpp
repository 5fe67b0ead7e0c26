// Data throughput: eq. (8) conversion, subsampling, and HDF5 episode writes and
// reads at the default image size (two cameras, 96 px). With clap_collect
// linked (CLAP_BENCH_COLLECT), also collection speed in simulation.
#include <benchmark/benchmark.h>
#include <unistd.h>

#include <filesystem>
#include <random>

#include "clap/data/conversion.h"
#include "clap/data/episode_io.h"
#if CLAP_BENCH_COLLECT
#include "clap/collect/acquisition.h"
#endif

namespace {
using namespace clap;
using namespace clap::data;

// A 30 s episode (900 frames) with two 96 px cameras and a 300 Hz stream.
Episode synthetic_episode(std::size_t T = 900, int px = 96) {
  Episode e;
  e.meta.task = "P2";
  e.meta.direction = Direction::kReverse;
  std::mt19937 rng(1);
  for (std::size_t t = 0; t < T; ++t) {
    e.time_s.push_back(double(t) / kControlHz);
    JointVector q{};
    for (int j = 0; j < kNumArmJoints; ++j) q[j] = 0.001 * double(t) + j;
    e.qpos.push_back(q);
    e.action_arm.push_back(q);
    const bool suck = t > T / 4 && t < T / 2;
    e.action_suction.push_back(suck ? 2 : 1);
    e.suction_command.push_back(suck ? 2 : 1);
    e.contact_regime.push_back(suck && t > T / 4 + 2 ? 0 : 2);
    e.u.push_back(suck ? 0.f : 1.f);
    e.privileged_state.push_back(std::vector<float>(14, float(t)));
    for (int k = 0; k < 10; ++k) {
      e.pressure.t_us.push_back(std::int64_t(t) * 33333 + k * 3333);
      e.pressure.voltage_v.push_back(0.1f);
      e.pressure.regime.push_back(2);
    }
  }
  for (const char* cam : {"third_person", "wrist"}) {
    ImageSequence s;
    s.width = s.height = px;
    s.frames.resize(T * px * px * 3);
    // Flat shaded regions that move from frame to frame, like a render without
    // shadows (renders carry no sensor noise), and a few noisy pixels.
    for (std::size_t t = 0; t < T; ++t)
      for (int y = 0; y < px; ++y)
        for (int x = 0; x < px; ++x)
          for (int c = 0; c < 3; ++c) {
            const std::size_t i = ((t * px + std::size_t(y)) * px + std::size_t(x)) * 3 + std::size_t(c);
            const int region = ((x + int(t)) / 16 + y / 16) % 5;
            s.frames[i] = std::uint8_t(40 * region + 30 * c + (rng() % 64 == 0 ? rng() % 32 : 0));
          }
    e.images[cam] = std::move(s);
  }
  return e;
}

std::filesystem::path bench_dir() {
  auto d = std::filesystem::temp_directory_path() / ("clap_data_bench_" + std::to_string(::getpid()));
  std::filesystem::create_directories(d);
  return d;
}

void BM_ReverseEpisode(benchmark::State& state) {
  const Episode e = synthetic_episode();
  for (auto _ : state) benchmark::DoNotOptimize(reverse_episode(e));
  state.counters["frames/s"] = benchmark::Counter(double(e.length()) * double(state.iterations()),
                                                  benchmark::Counter::kIsRate);
}
BENCHMARK(BM_ReverseEpisode)->Unit(benchmark::kMillisecond);

void BM_Subsample(benchmark::State& state) {
  const Episode e = synthetic_episode();
  for (auto _ : state) benchmark::DoNotOptimize(subsample_episode(e, 2));
  state.counters["frames/s"] = benchmark::Counter(double(e.length()) * double(state.iterations()),
                                                  benchmark::Counter::kIsRate);
}
BENCHMARK(BM_Subsample)->Unit(benchmark::kMillisecond);

void BM_WriteEpisode(benchmark::State& state) {
  const Episode e = synthetic_episode();
  const auto dir = bench_dir();
  for (auto _ : state) write_episode(dir / "e.hdf5", e);
  state.counters["frames/s"] = benchmark::Counter(double(e.length()) * double(state.iterations()),
                                                  benchmark::Counter::kIsRate);
  state.counters["MB"] = double(std::filesystem::file_size(dir / "e.hdf5")) / 1e6;
  std::filesystem::remove_all(dir);
}
BENCHMARK(BM_WriteEpisode)->Unit(benchmark::kMillisecond);

// The whole offline conversion of one file: read, eq. (8), write.
void BM_ConvertFile(benchmark::State& state) {
  const auto dir = bench_dir();
  write_episode(dir / "in.hdf5", synthetic_episode());
  std::size_t frames = 0;
  for (auto _ : state) {
    const Episode e = read_episode(dir / "in.hdf5");
    write_episode(dir / "out.hdf5", reverse_episode(e));
    frames += e.length();
  }
  state.counters["frames/s"] = benchmark::Counter(double(frames), benchmark::Counter::kIsRate);
  std::filesystem::remove_all(dir);
}
BENCHMARK(BM_ConvertFile)->Unit(benchmark::kMillisecond);

#if CLAP_BENCH_COLLECT
// Collection speed in simulation: one reversed P1 demonstration per iteration
// (scripted expert + human-like operator, MuJoCo, eq. 8), both cameras
// rendered at the argument's size (0 = no rendering). Reports episodes/min and
// simulated seconds per wall second (x real time).
void BM_CollectReverseP1(benchmark::State& state) {
  collect::RecordOptions o;
  o.kind = collect::Recording::kReverseFull;
  o.task = sim::Task::kP1;
  o.image_px = int(state.range(0));
  std::uint64_t seed = 1;
  double sim_s = 0;
  int episodes = 0;
  for (auto _ : state) {
    o.seed = seed++;
    const collect::RecordResult r = collect::record_demonstration(o);
    sim_s += r.sim_seconds;
    episodes += r.ok ? 1 : 0;
  }
  state.counters["episodes/min"] = benchmark::Counter(60.0 * episodes, benchmark::Counter::kIsRate);
  state.counters["x_real_time"] = benchmark::Counter(sim_s, benchmark::Counter::kIsRate);
}
BENCHMARK(BM_CollectReverseP1)->Arg(0)->Arg(96)->Unit(benchmark::kMillisecond)->UseRealTime();
#endif

}  // namespace

BENCHMARK_MAIN();
