#include "clap/common/progress.h"

#include <unistd.h>

#include <cstdio>

namespace clap {

namespace {
std::string format_duration(double s) {
  if (s < 0 || s > 1e7) return "--:--";
  const int total = static_cast<int>(s + 0.5);
  char buf[32];
  if (total >= 3600)
    std::snprintf(buf, sizeof buf, "%d:%02d:%02d", total / 3600, (total / 60) % 60, total % 60);
  else
    std::snprintf(buf, sizeof buf, "%02d:%02d", total / 60, total % 60);
  return buf;
}
}  // namespace

Progress::Progress(std::string label, std::int64_t total, std::int64_t start)
    : label_(std::move(label)),
      total_(total),
      start_count_(start),
      done_(start),
      tty_(::isatty(STDERR_FILENO) != 0),
      start_(std::chrono::steady_clock::now()),
      last_draw_(start_ - std::chrono::seconds(10)) {}

Progress::~Progress() {
  if (!finished_ && done_ > start_count_) finish();
}

void Progress::update(std::int64_t done, const std::string& detail) {
  done_ = done;
  draw(detail, false);
}

void Progress::finish(const std::string& detail) {
  if (finished_) return;
  finished_ = true;
  draw(detail, true);
  if (tty_) std::fputc('\n', stderr);
}

void Progress::draw(const std::string& detail, bool force) {
  const auto now = std::chrono::steady_clock::now();
  // Non-terminals get a line every 10 s so logs stay readable.
  const auto min_gap = tty_ ? std::chrono::milliseconds(100) : std::chrono::milliseconds(10000);
  if (!force && now - last_draw_ < min_gap) return;
  last_draw_ = now;
  const double elapsed = std::chrono::duration<double>(now - start_).count();
  const double rate = elapsed > 0 ? double(done_ - start_count_) / elapsed : 0.0;
  const double eta = rate > 0 ? (total_ - done_) / rate : -1;
  const double frac = total_ > 0 ? double(done_) / total_ : 0.0;
  char bar[21];
  const int filled = static_cast<int>(frac * 20 + 0.5);
  for (int i = 0; i < 20; ++i) bar[i] = i < filled ? '#' : '.';
  bar[20] = 0;
  std::fprintf(stderr, "%s%s [%s] %lld/%lld %5.1f%%  %.2f/s  elapsed %s  eta %s  %s%s",
               tty_ ? "\r\033[K" : "", label_.c_str(), bar, static_cast<long long>(done_),
               static_cast<long long>(total_), frac * 100, rate, format_duration(elapsed).c_str(),
               format_duration(eta).c_str(), detail.c_str(), tty_ ? "" : "\n");
  std::fflush(stderr);
}

}  // namespace clap
