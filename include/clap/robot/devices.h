// The real cell's devices that are not the arm: the vacuum driver and the
// cameras. Each is its own device on its own link, so each is its own
// interface; robot::Z1Robot takes them as dependencies.
#pragma once

#include <memory>
#include <optional>
#include <string>

#include "clap/robot/robot.h"
#include "clap/sim/camera_geometry.h"

namespace clap::robot {

// The vacuum driver: takes eq. (7)'s codes, 2 = suck, 1 = release.
// apply() is called from the control loop: it reports failure, never throws.
class SuctionDriver {
 public:
  virtual ~SuctionDriver() = default;
  virtual bool apply(SuctionCode code) = 0;
  virtual std::string describe() const = 0;
};

// Serial stub. ASSUMPTION (no driver protocol documented for the cell's
// vacuum controller): the device takes the code as a single raw byte (0x01 or
// 0x02) on a tty at `baud`, 8N1, no reply. Replace write_code() once the real
// driver's framing is known. Throws std::runtime_error naming the device if it
// cannot be opened or configured.
class SerialSuctionDriver final : public SuctionDriver {
 public:
  explicit SerialSuctionDriver(const std::string& device, int baud = 115200);
  ~SerialSuctionDriver() override;
  SerialSuctionDriver(const SerialSuctionDriver&) = delete;
  SerialSuctionDriver& operator=(const SerialSuctionDriver&) = delete;
  bool apply(SuctionCode code) override;
  std::string describe() const override { return "serial suction driver on " + device_; }

 private:
  std::string device_;
  int fd_ = -1;
};

// A camera. latest() returns the newest frame and its host steady-clock
// exposure time (s), or nullopt when none has arrived. No RealSense SDK is
// packaged for Debian: the D435 backend is future work; until then an
// observation carries empty images.
struct StampedImage {
  Image image;
  double time_s = 0.0;
};
class ImageSource {
 public:
  virtual ~ImageSource() = default;
  virtual std::optional<StampedImage> latest() = 0;
  virtual std::string describe() const = 0;
};

// The window of a frame (sim/camera_geometry.h's coordinates: y spans the
// height from -1 at the top to +1 at the bottom, x the same scale about the
// centre column) resampled bilinearly to px x px: the real arm's fovea, cut
// from the head camera's full-resolution frame. Pixels past the frame's
// edges repeat the edge. Throws std::invalid_argument on an empty image, px
// < 1 or a half_size outside (0, 1].
Image crop_window(const Image& image, const sim::ImageWindow& window, int px);

}  // namespace clap::robot
