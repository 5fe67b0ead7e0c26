// Pressure path speed: decoder throughput (frames/s) and pty end-to-end
// latency, writer -> SerialReader callback (p50/p99 reported as counters).
//   ./build/bench/pressure_bench
#include <benchmark/benchmark.h>
#include <pty.h>
#include <termios.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <mutex>
#include <thread>
#include <vector>

#include "clap/pressure/decoder.h"
#include "clap/pressure/serial_reader.h"

namespace {

using clap::pressure::FrameDecoder;

std::vector<std::uint8_t> stream_of(int frames) {
  std::vector<std::uint8_t> out;
  for (int i = 0; i < frames; ++i) {
    auto f = clap::pressure::encode_sample({static_cast<std::uint16_t>(i), static_cast<std::uint32_t>(i * 3333),
                                            static_cast<std::uint16_t>(i % 1000 + 1), CLAP_REGIME_LEAKING, 0});
    out.insert(out.end(), f.begin(), f.end());
  }
  return out;
}

void BM_DecodeFrames(benchmark::State& state) {
  const int frames = 10000;
  const auto bytes = stream_of(frames);
  const auto chunk = static_cast<std::size_t>(state.range(0));
  std::uint64_t got = 0;
  for (auto _ : state) {
    FrameDecoder d;
    d.on_sample([&](const clap::pressure::BoardSample& s) { got += s.adc; });
    for (std::size_t i = 0; i < bytes.size(); i += chunk) d.feed(bytes.data() + i, std::min(chunk, bytes.size() - i));
    benchmark::DoNotOptimize(got);
  }
  state.counters["frames/s"] = benchmark::Counter(static_cast<double>(frames) * state.iterations(),
                                                  benchmark::Counter::kIsRate);
  state.SetBytesProcessed(static_cast<std::int64_t>(bytes.size()) * state.iterations());
}
BENCHMARK(BM_DecodeFrames)->Arg(1)->Arg(64)->Arg(4096);

// One frame written to a pty master; latency until the reader's callback.
void BM_PtyLatency(benchmark::State& state) {
  int master = -1, slave = -1;
  char name[256];
  if (openpty(&master, &slave, name, nullptr, nullptr) != 0) {
    state.SkipWithError("openpty failed");
    return;
  }
  termios t{};
  tcgetattr(slave, &t);
  cfmakeraw(&t);
  tcsetattr(slave, TCSANOW, &t);
  std::atomic<double> received{0.0};
  std::atomic<int> count{0};
  clap::pressure::SerialReader reader({name, 115200}, [&](const clap::pressure::TimedSample& s) {
    received = s.host_time_s;
    count.fetch_add(1);
  });
  std::vector<double> lat;
  std::uint16_t seq = 0;
  for (auto _ : state) {
    const auto f = clap::pressure::encode_sample({seq++, 0, 100, CLAP_REGIME_OPEN, 0});
    const int before = count.load();
    const double sent = clap::pressure::steady_now_s();
    if (::write(master, f.data(), f.size()) != static_cast<ssize_t>(f.size())) {
      state.SkipWithError("write failed");
      break;
    }
    while (count.load() == before) std::this_thread::yield();  // leave the core to the reader thread
    lat.push_back(received.load() - sent);
  }
  std::sort(lat.begin(), lat.end());
  if (!lat.empty()) {
    state.counters["p50_us"] = lat[lat.size() / 2] * 1e6;
    state.counters["p99_us"] = lat[std::min(lat.size() - 1, lat.size() * 99 / 100)] * 1e6;
  }
  ::close(master);
  ::close(slave);
}
BENCHMARK(BM_PtyLatency)->Iterations(2000)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
