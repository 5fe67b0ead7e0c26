// One type for every consumer of pressure (runtime, recorder, monitor): a
// PressureSource answers the contact state now and at a past host time.
// Backends: the board over serial, a replayed recording; the simulator
// produces the same robot::ContactReading through ContactState::reading().
// Lifecycle: construct (configuration errors throw) -> query from any one
// thread -> destroy. Queries never throw: bad data reads kUnknown.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "clap/pressure/contact_state.h"
#include "clap/pressure/recording.h"

namespace clap::pressure {

class PressureSource {
 public:
  virtual ~PressureSource() = default;
  virtual ContactState latest() = 0;                   // at the source's "now"
  virtual ContactState sample_at(double host_time_s) = 0;  // eq. (1) state at a camera time
  virtual std::string describe() const = 0;
};

// The pressure board on a serial port.
class SerialPressureSource final : public PressureSource {
 public:
  explicit SerialPressureSource(SerialOptions options);  // throws like SerialReader
  ContactState latest() override;
  ContactState sample_at(double host_time_s) override;
  std::string describe() const override;
  DecoderStats stats() const;
  bool connected() const { return reader_->connected(); }
  // Sends SET_THRESHOLDS; the board answers with a STATUS frame (last_status()).
  bool set_thresholds(const clap_thresholds& t);
  std::optional<clap_status_frame> last_status() const;
  // All samples received since the last call (for recording).
  std::vector<TimedSample> drain();

 private:
  mutable std::mutex mu_;
  Synchroniser sync_;
  std::vector<TimedSample> pending_;
  std::optional<clap_status_frame> status_;
  std::string device_;
  std::unique_ptr<SerialReader> reader_;
};

// A recording (CSV or HDF5) replayed on its own host clock: "now" is the
// recording's last sample unless set with seek().
class ReplayPressureSource final : public PressureSource {
 public:
  explicit ReplayPressureSource(const std::string& path);  // throws on a bad file
  explicit ReplayPressureSource(std::vector<TimedSample> samples);
  ContactState latest() override { return sample_at(now_s_); }
  ContactState sample_at(double host_time_s) override;
  std::string describe() const override { return "replay of " + std::to_string(samples_.size()) + " samples"; }
  void seek(double host_time_s) { now_s_ = host_time_s; }
  const std::vector<TimedSample>& samples() const { return samples_; }

 private:
  std::vector<TimedSample> samples_;
  double now_s_ = 0;
};

}  // namespace clap::pressure
