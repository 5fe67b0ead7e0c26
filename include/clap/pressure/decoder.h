// Streaming decoder for the board's frames (frame.h). Feed it any bytes in
// any chunking: it finds sync, checks length and CRC-16, resynchronises one
// byte past a bad candidate (so a sync hidden inside a corrupt frame is still
// found), counts what it dropped, and detects sequence gaps. No byte sequence
// makes it throw, crash or grow without bound (src/pressure/fuzz/).
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <vector>

#include "clap/common/types.h"
#include "clap/pressure/frame.h"

namespace clap::pressure {

// One SAMPLE frame, decoded.
struct BoardSample {
  std::uint16_t seq = 0;
  std::uint32_t t_us = 0;         // board clock as sent (wraps every 2^32 us)
  std::int64_t board_time_us = 0; // the same, unwrapped (monotonic across wraps)
  std::uint16_t adc = 0;          // raw 10-bit count
  std::int32_t voltage_uv = 0;    // clap_adc_to_uv(adc)
  ContactRegime regime = ContactRegime::kUnknown;  // the board's eq. (1) decision
  std::uint8_t flags = 0;         // CLAP_FLAG_*
  bool at_rail() const { return (flags & (CLAP_FLAG_AT_RAIL | CLAP_FLAG_RAIL_FAULT)) != 0; }
};

struct DecoderStats {
  std::uint64_t bytes = 0;           // bytes fed
  std::uint64_t samples = 0;         // good SAMPLE frames
  std::uint64_t statuses = 0;        // good STATUS frames
  std::uint64_t crc_errors = 0;      // candidates whose CRC failed
  std::uint64_t malformed = 0;       // good CRC but a length/type/field that makes no sense
  std::uint64_t skipped_bytes = 0;   // bytes discarded while hunting for sync
  std::uint64_t seq_gaps = 0;        // times seq did not follow the previous one
  std::uint64_t samples_lost = 0;    // sum of the gaps' sizes
  std::uint64_t restarts = 0;        // board clock went backwards: the board rebooted
};

class FrameDecoder {
 public:
  using SampleFn = std::function<void(const BoardSample&)>;
  using StatusFn = std::function<void(const clap_status_frame&)>;

  FrameDecoder() = default;
  void on_sample(SampleFn fn) { on_sample_ = std::move(fn); }
  void on_status(StatusFn fn) { on_status_ = std::move(fn); }

  // Consumes bytes; calls the callbacks for every complete good frame, in order.
  void feed(const std::uint8_t* data, std::size_t n);
  void feed(const std::vector<std::uint8_t>& bytes) { feed(bytes.data(), bytes.size()); }

  const DecoderStats& stats() const { return stats_; }
  // Forget partial frames and sequence/clock continuity (after a reconnect).
  void reset_stream();

 private:
  void parse();
  void dispatch(std::uint8_t type, const std::uint8_t* payload, std::uint8_t len);

  std::vector<std::uint8_t> buf_;
  std::size_t head_ = 0;  // first unconsumed byte of buf_
  DecoderStats stats_;
  bool have_last_ = false;
  std::uint16_t last_seq_ = 0;
  std::uint32_t last_t_us_ = 0;
  std::int64_t wraps_ = 0;
  SampleFn on_sample_;
  StatusFn on_status_;
};

// Encodes a SAMPLE frame (tests, the simulated line, recordings re-streamed).
std::vector<std::uint8_t> encode_sample(const clap_sample_frame& s);
// Encodes a SET_THRESHOLDS command; throws std::invalid_argument unless 0 < tau_l < tau_h.
std::vector<std::uint8_t> encode_set_thresholds(const clap_thresholds& t);
std::vector<std::uint8_t> encode_get_status();

}  // namespace clap::pressure
