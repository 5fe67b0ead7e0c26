// From the 300 Hz board stream to the contact field of a 30 Hz observation.
//
//   ContactState   c_t (eq. 1), h_t, u_t = 1 - h_t (eq. 2), voltage, age, health.
//   ClockMap       board clock -> host steady clock (offset + drift).
//   Synchroniser   keeps recent samples; state_at(t) answers for a camera time.
//
// Health rules (any one makes the regime kUnknown, which is never held):
//   stale      the newest sample is older than kStaleAfterS (20 ms = 6 frames)
//              at the query time, or no sample has arrived yet;
//   rail       the sample carries CLAP_FLAG_AT_RAIL / CLAP_FLAG_RAIL_FAULT;
//   crc burst  >= kCrcBurstCount CRC failures within kCrcBurstWindowS, until
//              kCrcBurstWindowS passes without one.
// Times are host steady-clock seconds (serial_reader.h: steady_now_s()).
#pragma once

#include <cstdint>
#include <deque>
#include <mutex>
#include <optional>
#include <string_view>
#include <vector>

#include "clap/common/types.h"
#include "clap/pressure/serial_reader.h"
#include "clap/robot/robot.h"

namespace clap::pressure {

inline constexpr double kStaleAfterS = 0.020;
inline constexpr int kCrcBurstCount = 3;
inline constexpr double kCrcBurstWindowS = 0.100;

enum class Health : std::uint8_t { kOk, kNoData, kStale, kRail, kCrcBurst };
std::string_view to_string(Health h);

struct ContactState {
  ContactRegime regime = ContactRegime::kUnknown;  // c_t, or kUnknown when health != kOk
  Health health = Health::kNoData;
  double voltage_v = 0.0;       // board signal of the sample used
  double age_s = 1e9;           // query time minus the sample's (mapped) host time
  double sample_time_s = 0.0;   // host time of the sample used
  std::uint16_t seq = 0;
  bool held() const { return is_held(regime); }          // h_t
  double u() const { return u_from_regime(regime); }     // u_t = 1 - h_t, eq. (2)
  robot::ContactReading reading() const { return {regime, voltage_v, age_s}; }
};

// Applies the health rules to one sample seen at `query_time_s`.
ContactState assess(const BoardSample& s, double sample_time_s, double query_time_s, bool crc_burst);

// Board clock -> host clock. Each frame gives host_rx = board + offset +
// latency, latency >= 0 and variable (USB polling, scheduling). The lower
// envelope of (host_rx - board) is the latency-free offset: per bin of
// kBinS of board time the minimum is kept, and a least-squares line through
// the bin minima gives offset and drift (ppm-level crystal error). Keeps the
// last kWindowS of board time.
class ClockMap {
 public:
  static constexpr double kBinS = 0.25;
  static constexpr double kWindowS = 20.0;
  void add(double board_s, double host_s);
  // Host time of a board time; requires at least one add() (else returns board_s).
  double to_host(double board_s) const;
  double drift() const;   // d(host)/d(board) - 1
  double offset_at(double board_s) const;
  void clear();

 private:
  struct Bin {
    double board_s;  // board time of the minimum
    double offset_s; // minimum host - board in the bin
    std::int64_t index;
  };
  void fit() const;
  std::deque<Bin> bins_;
  mutable bool dirty_ = true;
  mutable double a_ = 0, b_ = 0, t0_ = 0;  // offset(board) = a + b * (board - t0)
};

// Sample at a camera timestamp. Rule: the latest sample taken at or before
// the camera time (board time mapped onto the host clock). Why not a vote
// over the 33 ms window: the board has already classified every sample with
// eq. (1), so there is no noise to average, the regime is a persistent state
// (a leak lasts seconds, Sec. III-A), and a vote would delay the detection of
// a seal or a loss by half a window and need a tie rule for unknown. The
// latest-before rule is causal: the runtime sees exactly what a recording
// replays. Its age is at most one board period plus jitter; beyond
// kStaleAfterS it is unknown.
class Synchroniser {
 public:
  static constexpr std::size_t kKeep = 1200;  // 4 s of samples at 300 Hz
  void push(const TimedSample& s);
  void note_crc_error(double host_time_s);
  ContactState state_at(double host_time_s) const;
  ContactState latest(double now_s) const;
  const ClockMap& clock() const { return clock_; }
  std::size_t size() const { return samples_.size(); }

 private:
  struct Entry {
    BoardSample sample;
    double mapped_s;  // board time mapped to host time at push
  };
  bool crc_burst_at(double t) const;
  std::deque<Entry> samples_;
  std::deque<double> crc_times_;
  ClockMap clock_;
};

}  // namespace clap::pressure
