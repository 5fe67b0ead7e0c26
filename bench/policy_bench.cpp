// Speed of the native policy on this CPU (DESIGN §4 goals):
//   inference, observation -> 50-step chunk, default model:      goal <= 33 ms
//   a training step (samples/s) end to end and on cached tokens
//   estimated wall time of the quick and paper presets:           goal paper <= 60 min
// The training benchmarks run the real trainer for a few steps on synthetic
// 96 px episodes and report its own loop timing (data building excluded).
#include <benchmark/benchmark.h>

#include <filesystem>
#include <unistd.h>

#include "clap/common/cpu.h"
#include "clap/policy/native_policy.h"
#include "clap/policy/transforms.h"
#include "clap/policy/synthetic.h"

namespace {

using namespace clap::policy;
namespace fs = std::filesystem;

fs::path bench_dir(const std::string& name) {
  auto p = fs::temp_directory_path() / ("clap_policy_bench_" + std::to_string(::getpid()) + "_" + name);
  fs::remove_all(p);
  return p;
}

std::vector<clap::data::Episode> episodes(int n) {
  std::vector<clap::data::Episode> eps;
  for (int i = 0; i < n; ++i) eps.push_back(synthetic_episode(100 + i, 120, 96));
  return eps;
}

TrainOptions options(const fs::path& out, int threads) {
  TrainOptions o;
  o.config = train_preset("quick");
  o.config.threads = threads;
  o.config.stride = 1;
  o.config.pretrain_steps = 5;
  o.config.checkpoint_every = 1 << 30;
  o.out_dir = out;
  o.show_progress = false;
  return o;
}

// args: threads
void BM_Inference(benchmark::State& state) {
  const int threads = static_cast<int>(state.range(0));
  const auto out = bench_dir("infer");
  auto o = options(out, threads);
  o.config.steps = 1;
  const auto eps = episodes(1);
  (void)train_on_episodes(o, eps);
  auto policy = NativePolicy::load(out, {.threads = threads});
  const auto obs = observation_from_episode(eps[0], 30);
  for (auto _ : state) benchmark::DoNotOptimize(policy->infer(obs));
  state.counters["params"] = static_cast<double>(policy->summary().parameters);
  fs::remove_all(out);
}
BENCHMARK(BM_Inference)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->MinTime(2.0);

// args: batch, encoder (0 end-to-end, 1 pretrained + cached tokens), bf16, threads
void BM_TrainStep(benchmark::State& state) {
  const auto out = bench_dir("train");
  auto o = options(out, static_cast<int>(state.range(3)));
  o.config.batch = static_cast<int>(state.range(0));
  o.config.encoder = state.range(1) ? EncoderMode::kPretrained : EncoderMode::kEndToEnd;
  o.config.bf16 = state.range(2) != 0;
  if (o.config.bf16 && clap::cpu_has_native_bf16() == false) {
    // The trainer would run these in fp32 (trainer.cpp); bf16:0 rows are the figure here.
    state.SkipWithError("no native bf16 on this CPU: the trainer trains in fp32");
    return;
  }
  const std::int64_t steps = 40;
  o.config.steps = steps;
  const auto eps = episodes(2);
  double step_s = 0;
  TrainReport r;
  for (auto _ : state) {
    fs::remove_all(out);
    r = train_on_episodes(o, eps);
    step_s = r.median_step_seconds;
    state.SetIterationTime(step_s);
  }
  state.counters["ms_per_step"] = step_s * 1e3;
  state.counters["samples_per_s"] = o.config.batch / step_s;
  state.counters["trainable"] = static_cast<double>(r.trainable_parameters);
  // The presets' counts at this batch size: quick 3k steps @ 32, paper 30k @ 96.
  const auto quick = train_preset("quick"), paper = train_preset("paper");
  if (o.config.batch == quick.batch) state.counters["est_quick_min"] = step_s * quick.steps / 60;
  if (o.config.batch == paper.batch) state.counters["est_paper_min"] = step_s * paper.steps / 60;
  fs::remove_all(out);
}
BENCHMARK(BM_TrainStep)
    ->ArgNames({"batch", "pretrained", "bf16", "threads"})
    ->Args({32, 0, 1, 1})
    ->Args({32, 1, 1, 1})
    ->Args({32, 0, 0, 1})
    ->Args({96, 0, 1, 1})
    ->Args({96, 1, 1, 1})
    ->Args({96, 1, 1, 2})
    ->Args({96, 1, 0, 2})
    ->Iterations(1)
    ->UseManualTime()
    ->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
