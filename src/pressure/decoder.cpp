// FrameDecoder: a byte buffer scanned from head_. Invariant: bytes before
// head_ are consumed; the buffer is compacted when head_ passes half of it,
// and never holds more than one maximal frame of unparsed bytes after parse().
#include "clap/pressure/decoder.h"

#include <stdexcept>

namespace clap::pressure {

void FrameDecoder::reset_stream() {
  buf_.clear();
  head_ = 0;
  have_last_ = false;
  wraps_ = 0;
}

void FrameDecoder::feed(const std::uint8_t* data, std::size_t n) {
  stats_.bytes += n;
  // Parse in slices so a huge input never makes the buffer huge.
  constexpr std::size_t kSlice = 4096;
  while (n > 0) {
    const std::size_t take = n < kSlice ? n : kSlice;
    buf_.insert(buf_.end(), data, data + take);
    data += take;
    n -= take;
    parse();
  }
}

void FrameDecoder::parse() {
  for (;;) {
    const std::size_t avail = buf_.size() - head_;
    if (avail < 2) break;
    const std::uint8_t* p = buf_.data() + head_;
    if (p[0] != CLAP_FRAME_SYNC0 || p[1] != CLAP_FRAME_SYNC1) {
      ++head_;
      ++stats_.skipped_bytes;
      continue;
    }
    if (avail < CLAP_FRAME_HEADER_BYTES) break;
    const std::uint8_t len = p[3];
    if (len > CLAP_FRAME_MAX_PAYLOAD) {  // cannot be a frame: resync one byte on
      ++stats_.malformed;
      ++head_;
      continue;
    }
    const std::size_t total = CLAP_FRAME_HEADER_BYTES + len + CLAP_FRAME_CRC_BYTES;
    if (avail < total) break;
    const std::uint16_t crc = clap_crc16(p + 2, static_cast<std::size_t>(len) + 2u);
    if (crc != clap_get_u16(p + CLAP_FRAME_HEADER_BYTES + len)) {
      ++stats_.crc_errors;
      ++head_;  // a real sync may start inside this candidate
      continue;
    }
    dispatch(p[2], p + CLAP_FRAME_HEADER_BYTES, len);
    head_ += total;
  }
  if (head_ > 0 && head_ * 2 >= buf_.size()) {
    buf_.erase(buf_.begin(), buf_.begin() + static_cast<std::ptrdiff_t>(head_));
    head_ = 0;
  }
}

void FrameDecoder::dispatch(std::uint8_t type, const std::uint8_t* payload, std::uint8_t len) {
  if (type == CLAP_FRAME_SAMPLE && len == CLAP_SAMPLE_PAYLOAD) {
    clap_sample_frame f;
    clap_unpack_sample(payload, &f);
    if (f.regime > CLAP_REGIME_UNKNOWN || f.adc > CLAP_ADC_MAX) {
      ++stats_.malformed;
      return;
    }
    if (have_last_ && f.t_us < last_t_us_ && last_t_us_ - f.t_us <= 0x80000000u) {
      // Board time went backwards by less than half the range: the board
      // restarted (reset, replug), not a wrap. Continuity starts afresh.
      ++stats_.restarts;
      have_last_ = false;
      wraps_ = 0;
    }
    if (have_last_) {
      const auto expected = static_cast<std::uint16_t>(last_seq_ + 1u);
      if (f.seq != expected) {
        ++stats_.seq_gaps;
        stats_.samples_lost += static_cast<std::uint16_t>(f.seq - expected);
      }
      if (f.t_us < last_t_us_) ++wraps_;  // 32-bit clock wrapped (~71.6 min)
    }
    have_last_ = true;
    last_seq_ = f.seq;
    last_t_us_ = f.t_us;
    ++stats_.samples;
    if (on_sample_) {
      BoardSample s;
      s.seq = f.seq;
      s.t_us = f.t_us;
      s.board_time_us = wraps_ * (std::int64_t{1} << 32) + f.t_us;
      s.adc = f.adc;
      s.voltage_uv = clap_adc_to_uv(f.adc);
      s.regime = static_cast<ContactRegime>(f.regime);
      s.flags = f.flags;
      on_sample_(s);
    }
  } else if (type == CLAP_FRAME_STATUS && len == CLAP_STATUS_PAYLOAD) {
    clap_status_frame st;
    clap_unpack_status(payload, &st);
    ++stats_.statuses;
    if (on_status_) on_status_(st);
  } else {
    ++stats_.malformed;  // good CRC, unknown type or wrong length for its type
  }
}

std::vector<std::uint8_t> encode_sample(const clap_sample_frame& s) {
  std::vector<std::uint8_t> out(CLAP_FRAME_MAX_BYTES);
  out.resize(clap_pack_sample(&s, out.data()));
  return out;
}

std::vector<std::uint8_t> encode_set_thresholds(const clap_thresholds& t) {
  if (!clap_thresholds_valid(&t)) {
    throw std::invalid_argument("thresholds need 0 < tau_l < tau_h (got tau_l = " + std::to_string(t.tau_low_uv) +
                                " uV, tau_h = " + std::to_string(t.tau_high_uv) + " uV)");
  }
  std::vector<std::uint8_t> out(CLAP_FRAME_MAX_BYTES);
  out.resize(clap_pack_set_thresholds(&t, out.data()));
  return out;
}

std::vector<std::uint8_t> encode_get_status() {
  std::vector<std::uint8_t> out(CLAP_FRAME_MAX_BYTES);
  out.resize(clap_frame_pack(CLAP_FRAME_GET_STATUS, nullptr, 0, out.data()));
  return out;
}

}  // namespace clap::pressure
