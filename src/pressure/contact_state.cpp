// Health rules, the board->host clock map and the 300 Hz -> 30 Hz rule
// (contact_state.h says why the latest sample before the camera time).
#include "clap/pressure/contact_state.h"

#include <algorithm>
#include <cmath>

namespace clap::pressure {

std::string_view to_string(Health h) {
  switch (h) {
    case Health::kOk: return "ok";
    case Health::kNoData: return "no-data";
    case Health::kStale: return "stale";
    case Health::kRail: return "rail";
    case Health::kCrcBurst: return "crc-burst";
  }
  return "?";
}

ContactState assess(const BoardSample& s, double sample_time_s, double query_time_s, bool crc_burst) {
  ContactState c;
  c.voltage_v = s.voltage_uv * 1e-6;
  c.sample_time_s = sample_time_s;
  c.age_s = query_time_s - sample_time_s;
  c.seq = s.seq;
  if (s.at_rail()) {
    c.health = Health::kRail;
  } else if (crc_burst) {
    c.health = Health::kCrcBurst;
  } else if (c.age_s > kStaleAfterS) {
    c.health = Health::kStale;
  } else {
    c.health = Health::kOk;
  }
  // Only a healthy sample keeps the board's eq. (1) regime; unknown is never held.
  c.regime = c.health == Health::kOk ? s.regime : ContactRegime::kUnknown;
  return c;
}

// ---- ClockMap ----

void ClockMap::clear() {
  bins_.clear();
  dirty_ = true;
}

void ClockMap::add(double board_s, double host_s) {
  const double off = host_s - board_s;
  const auto index = static_cast<std::int64_t>(std::floor(board_s / kBinS));
  if (!bins_.empty() && index < bins_.back().index) clear();  // board clock restarted
  if (bins_.empty() || bins_.back().index != index) {
    bins_.push_back({board_s, off, index});
  } else if (off < bins_.back().offset_s) {
    bins_.back().board_s = board_s;
    bins_.back().offset_s = off;
  } else {
    return;
  }
  while (!bins_.empty() && bins_.back().board_s - bins_.front().board_s > kWindowS) bins_.pop_front();
  dirty_ = true;
}

void ClockMap::fit() const {
  if (!dirty_) return;
  dirty_ = false;
  a_ = b_ = 0;
  if (bins_.empty()) return;
  // The newest bin may still be filling: its minimum is an upper bound only,
  // so it is used only while there are too few completed bins.
  std::size_t n = bins_.size() >= 3 ? bins_.size() - 1 : bins_.size();
  t0_ = bins_[n - 1].board_s;
  if (n == 1) {
    a_ = bins_[0].offset_s;
    return;
  }
  double sx = 0, sy = 0, sxx = 0, sxy = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const double x = bins_[i].board_s - t0_;
    const double y = bins_[i].offset_s;
    sx += x;
    sy += y;
    sxx += x * x;
    sxy += x * y;
  }
  const double denom = n * sxx - sx * sx;
  b_ = std::abs(denom) > 1e-12 ? (n * sxy - sx * sy) / denom : 0.0;
  a_ = (sy - b_ * sx) / n;
}

double ClockMap::offset_at(double board_s) const {
  fit();
  return a_ + b_ * (board_s - t0_);
}

double ClockMap::to_host(double board_s) const { return board_s + offset_at(board_s); }

double ClockMap::drift() const {
  fit();
  return b_;
}

// ---- Synchroniser ----

void Synchroniser::push(const TimedSample& s) {
  const double board_s = s.sample.board_time_us * 1e-6;
  if (!samples_.empty() && s.sample.board_time_us < samples_.back().sample.board_time_us) {
    samples_.clear();  // the board restarted: its old clock no longer maps
  }
  clock_.add(board_s, s.host_time_s);
  samples_.push_back({s.sample, clock_.to_host(board_s)});
  while (samples_.size() > kKeep) samples_.pop_front();
}

void Synchroniser::note_crc_error(double host_time_s) {
  crc_times_.push_back(host_time_s);
  while (crc_times_.size() > static_cast<std::size_t>(kCrcBurstCount) * 4) crc_times_.pop_front();
}

bool Synchroniser::crc_burst_at(double t) const {
  // A burst: kCrcBurstCount errors within kCrcBurstWindowS, ending less than
  // kCrcBurstWindowS before t.
  const std::size_t k = static_cast<std::size_t>(kCrcBurstCount);
  for (std::size_t i = 0; i + k <= crc_times_.size(); ++i) {
    const double first = crc_times_[i];
    const double last = crc_times_[i + k - 1];
    if (last <= t && last - first <= kCrcBurstWindowS && t - last < kCrcBurstWindowS) return true;
  }
  return false;
}

ContactState Synchroniser::state_at(double host_time_s) const {
  // Latest sample with mapped time <= host_time_s (mapped times are
  // re-derived with the current clock fit, which improves as frames arrive).
  const Entry* best = nullptr;
  double best_t = 0;
  for (auto it = samples_.rbegin(); it != samples_.rend(); ++it) {
    const double t = clock_.to_host(it->sample.board_time_us * 1e-6);
    if (t <= host_time_s + 1e-9) {
      best = &*it;
      best_t = t;
      break;
    }
  }
  if (best == nullptr) {
    ContactState none;
    none.health = Health::kNoData;
    return none;
  }
  return assess(best->sample, best_t, host_time_s, crc_burst_at(host_time_s));
}

ContactState Synchroniser::latest(double now_s) const { return state_at(now_s); }

}  // namespace clap::pressure
