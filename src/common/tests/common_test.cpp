#include <gtest/gtest.h>

#include <csignal>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <atomic>
#include <chrono>
#include <mutex>
#include <set>
#include <stdexcept>
#include <thread>

#include "clap/common/cpu.h"
#include "clap/common/files.h"
#include "clap/common/parallel.h"
#include "clap/common/rng.h"
#include "clap/common/stop_request.h"
#include "clap/common/types.h"

namespace clap {
namespace {

// cpuid agrees with the kernel's own reading of the CPU's flags.
// The first SIGINT or SIGTERM asks for a stop instead of killing, and puts
// the default action back, so that a second one kills work that does not stop.
TEST(StopRequest, ASignalAsksForAStopAndTheNextOneKills) {
  clear_stop_request();
  stop_on_signals();
  EXPECT_FALSE(stop_requested());
  std::raise(SIGTERM);
  EXPECT_TRUE(stop_requested());
  struct sigaction now {};
  ::sigaction(SIGINT, nullptr, &now);
  EXPECT_EQ(now.sa_handler, SIG_DFL);
  ::sigaction(SIGTERM, nullptr, &now);
  EXPECT_EQ(now.sa_handler, SIG_DFL);
  clear_stop_request();
  EXPECT_FALSE(stop_requested());
}

TEST(Cpu, NativeBf16AsTheKernelListsIt) {
  std::ifstream cpuinfo("/proc/cpuinfo");
  std::string line;
  while (std::getline(cpuinfo, line) && line.rfind("flags", 0) != 0) {
  }
  const auto native = cpu_has_native_bf16();
  if (line.empty() || !native) GTEST_SKIP() << "no /proc/cpuinfo flags, or not x86-64";
  std::istringstream words(line);
  bool listed = false;
  for (std::string w; words >> w;) listed = listed || w == "avx512_bf16" || w == "amx_bf16";
  EXPECT_EQ(*native, listed);
}

TEST(Regime, Eq1BoundariesAreHalfOpen) {
  const clap_thresholds t = clap_default_thresholds();
  EXPECT_EQ(clap_classify_uv(9999, &t), CLAP_REGIME_SEALED);
  EXPECT_EQ(clap_classify_uv(10000, &t), CLAP_REGIME_LEAKING);
  EXPECT_EQ(clap_classify_uv(219999, &t), CLAP_REGIME_LEAKING);
  EXPECT_EQ(clap_classify_uv(220000, &t), CLAP_REGIME_OPEN);
}

TEST(Regime, UnknownIsNeverHeld) {
  EXPECT_TRUE(is_held(ContactRegime::kSealed));
  EXPECT_FALSE(is_held(ContactRegime::kUnknown));
  EXPECT_FALSE(is_held(ContactRegime::kLeaking));
  EXPECT_EQ(u_from_regime(ContactRegime::kUnknown), 1.0);
  EXPECT_EQ(u_from_regime(ContactRegime::kSealed), 0.0);
  EXPECT_EQ(u_from_command(SuctionCode::kSuck), 0.0);
}

TEST(Rng, StreamsAreIndependentAndReproducible) {
  EXPECT_EQ(derive_seed(7, "scene"), derive_seed(7, "scene"));
  EXPECT_NE(derive_seed(7, "scene"), derive_seed(7, "operator"));
  EXPECT_NE(derive_seed(7, "scene"), derive_seed(8, "scene"));
  auto a = make_rng(1, "x");
  auto b = make_rng(1, "x");
  EXPECT_EQ(a(), b());
}

TEST(Files, AtomicWriteLeavesNoTemporaryOnFailure) {
  const auto dir = std::filesystem::temp_directory_path() / "clap_files_test";
  std::filesystem::remove_all(dir);
  const auto target = dir / "out.txt";
  write_text_atomically(target, "one");
  EXPECT_EQ(read_text(target), "one");
  EXPECT_THROW(write_atomically(target,
                                [](const std::filesystem::path&) {
                                  throw std::runtime_error("killed mid-write");
                                }),
               std::runtime_error);
  EXPECT_EQ(read_text(target), "one");  // old content intact
  int files = 0;
  for (auto& e : std::filesystem::directory_iterator(dir)) (void)e, ++files;
  EXPECT_EQ(files, 1);
  std::filesystem::remove_all(dir);
}

// Two workers run two jobs at once: each job waits until both have started,
// which one worker alone could never satisfy.
TEST(RunInParallel, TwoWorkersRunTwoJobsAtOnceAndEveryJobRunsOnce) {
  std::atomic<int> started{0};
  std::atomic<int> met{0};
  std::mutex m;
  std::multiset<int> ran;
  std::vector<std::function<void()>> jobs;
  for (int i = 0; i < 6; ++i)
    jobs.push_back([&, i] {
      if (i < 2) {
        ++started;
        const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(10);
        while (started.load() < 2 && std::chrono::steady_clock::now() < deadline) std::this_thread::yield();
        if (started.load() >= 2) ++met;
      }
      std::lock_guard lock(m);
      ran.insert(i);
    });
  run_in_parallel(jobs, 2);
  EXPECT_EQ(met.load(), 2);
  EXPECT_EQ(ran, (std::multiset<int>{0, 1, 2, 3, 4, 5}));
}

// One worker runs the jobs in order on the calling thread.
TEST(RunInParallel, OneWorkerRunsInOrderOnTheCallingThread) {
  std::vector<int> order;
  const auto caller = std::this_thread::get_id();
  bool same_thread = true;
  std::vector<std::function<void()>> jobs;
  for (int i = 0; i < 4; ++i)
    jobs.push_back([&, i] {
      order.push_back(i);
      same_thread = same_thread && std::this_thread::get_id() == caller;
    });
  run_in_parallel(jobs, 1);
  EXPECT_EQ(order, (std::vector<int>{0, 1, 2, 3}));
  EXPECT_TRUE(same_thread);
}

// A job that throws: its error reaches the caller, the job running beside it
// ends, and no job starts after it.
TEST(RunInParallel, TheFirstErrorIsRethrownAndNoJobStartsAfterIt) {
  std::atomic<bool> neighbour_started{false}, neighbour_ended{false}, throwing{false};
  std::atomic<int> later{0};
  std::vector<std::function<void()>> jobs;
  jobs.push_back([&] {
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(10);
    while (!neighbour_started.load() && std::chrono::steady_clock::now() < deadline) std::this_thread::yield();
    throwing = true;
    throw std::runtime_error("job 0 failed");
  });
  jobs.push_back([&] {
    neighbour_started = true;
    // Ends well after job 0 has thrown, so its worker sees the failure.
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(10);
    while (!throwing.load() && std::chrono::steady_clock::now() < deadline) std::this_thread::yield();
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
    neighbour_ended = true;
  });
  for (int i = 0; i < 8; ++i) jobs.push_back([&] { ++later; });
  try {
    run_in_parallel(jobs, 2);
    ADD_FAILURE() << "no exception";
  } catch (const std::runtime_error& e) {
    EXPECT_STREQ(e.what(), "job 0 failed");
  }
  EXPECT_TRUE(neighbour_ended.load());
  EXPECT_EQ(later.load(), 0);
}

}  // namespace
}  // namespace clap
