// A terminal progress line with rate and ETA for long work (collection,
// training, evaluation). Writes to stderr, redraws at most 10 times a second,
// and prints plain lines instead when stderr is not a terminal.
#pragma once

#include <chrono>
#include <cstdint>
#include <string>

namespace clap {

class Progress {
 public:
  // `start`: items already done before this run (a resumed job), so that
  // the rate and the time left count only what this run does.
  Progress(std::string label, std::int64_t total, std::int64_t start = 0);
  ~Progress();
  Progress(const Progress&) = delete;
  Progress& operator=(const Progress&) = delete;

  // Advances to `done` items and shows `detail` (e.g. "loss 0.031").
  void update(std::int64_t done, const std::string& detail = "");
  void finish(const std::string& detail = "");

 private:
  std::string label_;
  std::int64_t total_;
  std::int64_t start_count_;
  std::int64_t done_;
  bool tty_;
  bool finished_ = false;
  std::chrono::steady_clock::time_point start_;
  std::chrono::steady_clock::time_point last_draw_;
  void draw(const std::string& detail, bool force);
};

}  // namespace clap
