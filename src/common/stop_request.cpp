#include "clap/common/stop_request.h"

#include <atomic>
#include <csignal>

namespace clap {

namespace {

// Lock-free, so the handler may touch it (a volatile sig_atomic_t would do
// for the handler alone; the flag is also read from worker threads).
std::atomic<bool> g_stop{false};
static_assert(std::atomic<bool>::is_always_lock_free);

extern "C" void on_stop_signal(int signal_number) {
  g_stop.store(true);
  // The second signal takes the default action: kill.
  std::signal(signal_number, SIG_DFL);
  std::signal(signal_number == SIGINT ? SIGTERM : SIGINT, SIG_DFL);
}

}  // namespace

void stop_on_signals() {
  std::signal(SIGINT, on_stop_signal);
  std::signal(SIGTERM, on_stop_signal);
}

bool stop_requested() { return g_stop.load(); }

void request_stop() { g_stop.store(true); }

void clear_stop_request() { g_stop.store(false); }

}  // namespace clap
