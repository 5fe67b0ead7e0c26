// PressureSource backends.
#include "clap/pressure/source.h"

#include <algorithm>

namespace clap::pressure {

SerialPressureSource::SerialPressureSource(SerialOptions options) : device_(options.device) {
  reader_ = std::make_unique<SerialReader>(
      std::move(options),
      [this](const TimedSample& s) {
        std::lock_guard<std::mutex> lock(mu_);
        sync_.push(s);
        pending_.push_back(s);
        if (pending_.size() > 300u * 60u) pending_.erase(pending_.begin(), pending_.begin() + 300);  // unread: cap a minute
      },
      [this](const clap_status_frame& st) {
        std::lock_guard<std::mutex> lock(mu_);
        status_ = st;
      },
      [this](double host_time_s, std::uint64_t n) {
        std::lock_guard<std::mutex> lock(mu_);
        for (std::uint64_t i = 0; i < n; ++i) sync_.note_crc_error(host_time_s);
      });
}

ContactState SerialPressureSource::sample_at(double host_time_s) {
  std::lock_guard<std::mutex> lock(mu_);
  return sync_.state_at(host_time_s);
}

ContactState SerialPressureSource::latest() { return sample_at(steady_now_s()); }

std::string SerialPressureSource::describe() const { return "pressure board on " + device_; }

DecoderStats SerialPressureSource::stats() const { return reader_->stats(); }

bool SerialPressureSource::set_thresholds(const clap_thresholds& t) {
  return reader_->write(encode_set_thresholds(t));
}

std::optional<clap_status_frame> SerialPressureSource::last_status() const {
  std::lock_guard<std::mutex> lock(mu_);
  return status_;
}

std::vector<TimedSample> SerialPressureSource::drain() {
  std::lock_guard<std::mutex> lock(mu_);
  std::vector<TimedSample> out;
  out.swap(pending_);
  return out;
}

ReplayPressureSource::ReplayPressureSource(const std::string& path) : ReplayPressureSource(read_recording(path)) {}

ReplayPressureSource::ReplayPressureSource(std::vector<TimedSample> samples) : samples_(std::move(samples)) {
  std::stable_sort(samples_.begin(), samples_.end(),
                   [](const TimedSample& a, const TimedSample& b) { return a.host_time_s < b.host_time_s; });
  now_s_ = samples_.empty() ? 0.0 : samples_.back().host_time_s;
}

ContactState ReplayPressureSource::sample_at(double host_time_s) {
  // Same rule as the live path: the latest sample at or before the time.
  auto it = std::upper_bound(samples_.begin(), samples_.end(), host_time_s,
                             [](double t, const TimedSample& s) { return t < s.host_time_s; });
  if (it == samples_.begin()) return ContactState{};  // kNoData, kUnknown
  --it;
  return assess(it->sample, it->host_time_s, host_time_s, false);
}

}  // namespace clap::pressure
