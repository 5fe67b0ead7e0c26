// What the bridge adds to every pi0.5 round trip on the client side: resizing
// two camera frames to 224 x 224 and packing the request, and decoding a
// 50 x 32 action reply. Compare with openpi's ~86 ms inference (FACTS §4).
#include <benchmark/benchmark.h>

#include "clap/bridge/ndarray.h"
#include "clap/bridge/openpi_client.h"

using namespace clap;
using namespace clap::bridge;

namespace {
robot::Observation camera_observation(int w, int h) {
  robot::Observation o;
  for (auto* im : {&o.third_person, &o.wrist}) {
    im->width = w;
    im->height = h;
    im->rgb.resize(static_cast<std::size_t>(w) * h * 3);
    for (std::size_t i = 0; i < im->rgb.size(); ++i) im->rgb[i] = static_cast<std::uint8_t>(i * 7);
  }
  o.instruction = "stack the blocks";
  return o;
}
}  // namespace

static void BM_BuildAndPackRequest(benchmark::State& state) {
  const auto obs = camera_observation(static_cast<int>(state.range(0)), static_cast<int>(state.range(1)));
  OpenPiConfig cfg;
  for (auto _ : state) benchmark::DoNotOptimize(pack(build_request(obs, cfg)));
}
BENCHMARK(BM_BuildAndPackRequest)->Args({224, 224})->Args({640, 480})->Unit(benchmark::kMillisecond);

static void BM_DecodeActionReply(benchmark::State& state) {
  Map reply;
  reply.emplace_back(Value("actions"), to_value(make_f32({50, 32}, std::vector<float>(50 * 32, 0.25f))));
  const Bytes wire = pack(Value(std::move(reply)));
  const robot::Observation obs;
  OpenPiConfig cfg;
  for (auto _ : state) benchmark::DoNotOptimize(parse_actions(unpack(wire), obs, cfg));
}
BENCHMARK(BM_DecodeActionReply)->Unit(benchmark::kMicrosecond);

BENCHMARK_MAIN();
