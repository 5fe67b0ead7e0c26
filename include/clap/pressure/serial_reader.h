// The board's serial stream on the host: a termios port in raw mode, a reader
// thread that timestamps every read with the host's steady clock, decodes
// frames and hands each sample to a callback. The port is reopened if it
// disappears (USB replug); while it is gone no samples arrive, which the
// health rules (contact_state.h) turn into `unknown` within 20 ms.
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <functional>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "clap/pressure/decoder.h"

namespace clap::pressure {

using SteadyClock = std::chrono::steady_clock;

// Host steady-clock time in seconds (the clock every PressureSource speaks).
inline double steady_seconds(SteadyClock::time_point t) {
  return std::chrono::duration<double>(t.time_since_epoch()).count();
}
inline double steady_now_s() { return steady_seconds(SteadyClock::now()); }

// A decoded sample with the host time its bytes were read (seconds, steady clock).
struct TimedSample {
  BoardSample sample;
  double host_time_s = 0.0;
};

struct SerialOptions {
  std::string device;        // e.g. /dev/ttyACM0 or a pty slave
  int baud = CLAP_BOARD_BAUD;  // one of the standard termios rates (9600 .. 4000000)
  bool reopen = true;        // try to reopen every 100 ms after EOF/HUP/error
};

class SerialReader final {
 public:
  using SampleFn = std::function<void(const TimedSample&)>;
  using StatusFn = std::function<void(const clap_status_frame&)>;
  using CrcErrorFn = std::function<void(double host_time_s, std::uint64_t new_errors)>;

  // Callbacks run on the reader thread, in stream order, with the reader's
  // lock held: they must be quick and must not call back into this reader.
  // Opens and configures the port and starts the reader thread. Throws
  // std::runtime_error naming the device (missing, not a tty) or the baud.
  SerialReader(SerialOptions options, SampleFn on_sample, StatusFn on_status = {}, CrcErrorFn on_crc_error = {});
  ~SerialReader();
  SerialReader(const SerialReader&) = delete;
  SerialReader& operator=(const SerialReader&) = delete;

  // Writes bytes (a command frame); returns false if the port is closed.
  bool write(const std::vector<std::uint8_t>& bytes);
  bool connected() const { return fd_.load() >= 0; }
  DecoderStats stats() const;
  std::uint64_t disconnects() const { return disconnects_.load(); }

 private:
  void run();
  int open_port() const;

  SerialOptions options_;
  SampleFn on_sample_;
  StatusFn on_status_;
  CrcErrorFn on_crc_error_;
  std::atomic<int> fd_{-1};
  std::atomic<bool> stop_{false};
  std::atomic<std::uint64_t> disconnects_{0};
  mutable std::mutex mu_;  // guards decoder_ stats and writes
  FrameDecoder decoder_;
  std::thread thread_;
};

// The termios speed constant for a baud rate; throws std::invalid_argument if unsupported.
unsigned baud_to_termios(int baud);

}  // namespace clap::pressure
